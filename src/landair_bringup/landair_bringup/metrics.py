"""Metrics of a run, recomputed from its MCAP recording alone. Pure: no rclpy, no landair code.

The reader is independent of the stack: ``mcap`` reads the file and landair_bringup.cdr (a
self-contained XCDR1 decoder, the standard library only) decodes every message from
the ``ros2msg`` definitions stored in the file itself, so anyone with ``mcap`` and these two
modules can recompute these numbers from a bag. (mcap_ros2's DecoderFactory gives the same
values, tests/test_cdr.py checks it on every message of a run's bag, at about 5x the cost.)

Definitions (times are simulation seconds from the message stamps; "state" = one
/landair/plant_state message per control step, re-sent duplicates of a step dropped; the sweep
first cuts a bag at its run's end with ``until``, since a ROS stack steps on while it is being
stopped and its bag may end a state or two later than the run):

- t_plan: the stamp of the first /landair/mode message of the last entry into
  TRAJECTORY_PLANNING.
- touchdown t_td: the first state at or after t_plan with ``wheel_contact`` true on all four
  wheels.
- landing_time_s = t_td - t_plan.
- planned touchdown point P: ``touchdown_point`` of the last /landair/trajectory stamped at or
  before t_td (and at or after t_plan), n_P the terrain normal in the state at t_td.
- landing_offset_m: distance, in the landing plane (through P, normal n), between P and the
  projection of the CoM at t_td onto that plane along n. Zero for a perfect landing whatever the
  slope (the CoM sits ride-height above P along n). landing_offset_horizontal_m: the horizontal
  distance between P and the CoM at t_td (it includes ride_height * sin(slope) by geometry).
- touchdown_vz_mps: world vertical CoM velocity at t_td (negative = descending).
  touchdown_vn_mps: the CoM velocity along the terrain normal at t_td (negative = into the slope).
- settling window W = [t_td, t_end], t_end the earliest of t_td + settle_window_s, the first
  mode after t_td that is neither LANDING nor STATIC (the robot moves on), and the last state.
- pitch: ZYX Euler pitch of the body quaternion (rad; nose down positive, REP 103). pitch_final:
  mean pitch over the last 0.5 s of W (the last fifth of W if W is shorter than 2.5 s).
- max_pitch_osc_deg = max over W of |pitch - pitch_final|.
- pitch_settle_s: time from t_td to the last instant in W with |pitch - pitch_final| >
  pitch_band_deg (0 when it never leaves the band).
- max_suspension_stroke_m: the largest suspension stroke (compression from full extension) of any
  corner in [t_plan, t_end].
- suspension_settle_s: time from t_td to the last instant in W at which any corner's stroke
  differs from its own final value (mean over the same final interval) by more than
  stroke_band_m.
- final_pitch_deg = pitch_final in degrees; final_tilt_deg: angle between the body z axis and
  world z, mean over the same final interval.
- Static settling apart from oscillation (issue 18): rest_tilt_from_normal_deg: angle between
  the body z axis and the terrain normal, mean over the final interval (the static load-transfer
  sag past the slope). pitch_reach_s: time from t_td to the first state in W at which pitch
  reaches pitch_final (pitch - pitch_final changes sign or is zero; NaN when it never does: a
  monotonic approach). pitch_overshoot_deg: max over [t_reach, t_end] of |pitch - pitch_final|
  (0 without t_reach): the oscillation about the final resting attitude, without the approach
  to it. pitch_p2p_deg: max - min of pitch over [t_reach, t_end] (0 without t_reach).
  rest_stroke_m: the largest final stroke of the four corners (the static sag). For each corner
  the same reach instant of its own final stroke; stroke_overshoot_m: the largest |stroke -
  final| of any corner after its reach instant (0 for a corner that never reaches it).
- slide_m: distance, in the landing plane, between the CoM at t_td and its mean over the final
  interval of W (how far the robot moved after all four wheels were down: a slide down the
  slope or a tip-over). held: slide_m <= max_slide_m and landing_offset_m <= max_offset_m (the
  robot stayed where it touched down, and that was near the planned point).
- Disturbance (from the plant states' disturbance_force): disturbance_onset_s: the first state
  with a non-zero force, disturbance_end_s: the first state after it with none again (NaN while
  it lasts to the end); disturbance_magnitude_n and disturbance_direction (unit vector, world)
  at the onset; disturbance_lead_s = t_td - onset (how long before the touchdown it started).
- motor_vertical_disp_mm (driving runs): over the DRIVE interval (the longest run of
  consecutive DRIVE-mode states, its first drive_skip_s seconds skipped), for each of the four
  rotor hubs the mean absolute deviation of its world height from its own least-squares straight
  line in time (removes a constant slope climb), averaged over the four hubs, in mm. Also
  per-motor values, and centre pitch/roll standard deviations (deg) over the same interval.
- success (bag side): for landing runs, a touchdown exists, a planned touchdown point exists,
  the landing held (above) and no /landair/mode message carries a fault; for driving runs, a
  DRIVE interval exists and no fault. The run's success also needs every mission goal to
  have succeeded (orchestra side).
"""
import dataclasses
import json
import math
import os
import struct

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Chunk
from mcap.stream_reader import get_chunk_data_stream

from landair_bringup.cdr import CdrError, MessageDecoder
from landair_model.params import ranged

PLANT_STATE = '/landair/plant_state'
MODE = '/landair/mode'
TRAJECTORY = '/landair/trajectory'
JOINT_STATES = '/landair/joint_states'
ACTUATOR_COMMAND = '/landair/actuator_command'
SERVO_COMMAND = '/landair/servo_command'
PLANNER_STATUS = '/landair/planner_status'
STATS_METADATA = 'landair_record_stats'
# Topics whose messages answer one lockstep step each (header followed by uint64 step).
STEP_TOPICS = (PLANT_STATE, MODE, SERVO_COMMAND, PLANNER_STATUS, ACTUATOR_COMMAND)
READ_TOPICS = STEP_TOPICS + (TRAJECTORY, JOINT_STATES)
MODE_NAMES = ('STATIC', 'TRANSFORM', 'DRIVE', 'TAKEOFF', 'FLYING', 'HOVERING',
              'TRAJECTORY_PLANNING', 'LANDING')
ARMS = ('fl', 'fr', 'rl', 'rr')


class MetricsError(ValueError):
    """A bag cannot give the metrics asked for (missing topic, unreadable file)."""


def _t(stamp):
    """(sec, nanosec) of a decoded builtin_interfaces/Time -> seconds."""
    sec, nanosec = stamp
    return sec + nanosec * 1e-9


@dataclasses.dataclass
class BagData:
    """Time series read from a bag. Arrays are indexed by state sample (N) unless named.

    t (N,) s; step (N,); position (N, 3) m; quaternion (N, 4) x y z w; velocity_world (N, 3)
    m/s; angular_velocity (N, 3) rad/s body; arm_fold_angle, lock_pin, suspension_stroke,
    tire_normal_force (N, 4); wheel_contact (N, 4) bool; rotor_z (N, 4) m; terrain_normal (N, 3);
    height_above_ground (N,) m; disturbance_force (N, 3) N; rotor_speed (N, 4) rad/s;
    rotor_thrust (N, 4) N; rotor_world (N, 4, 3) m (hub positions in odom).
    modes: list of (t, step, mode, name, fault, last_transition); trajectories: list of dicts;
    joints: (t (M,), names tuple, position (M, J)); steps: {topic: sorted list of steps};
    counts: {topic: messages in the file}; stats: recorder document or None.
    """
    path: str
    t: np.ndarray
    step: np.ndarray
    position: np.ndarray
    quaternion: np.ndarray
    velocity_world: np.ndarray
    angular_velocity: np.ndarray
    arm_fold_angle: np.ndarray
    lock_pin: np.ndarray
    suspension_stroke: np.ndarray
    tire_normal_force: np.ndarray
    wheel_contact: np.ndarray
    rotor_z: np.ndarray
    terrain_normal: np.ndarray
    height_above_ground: np.ndarray
    disturbance_force: np.ndarray
    modes: list
    trajectories: list
    joints: tuple
    steps: dict
    counts: dict
    stats: dict
    rotor_speed: np.ndarray = None
    rotor_thrust: np.ndarray = None
    rotor_world: np.ndarray = None

    @property
    def pitch(self):
        x, y, z, w = self.quaternion.T
        return np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))

    @property
    def roll(self):
        x, y, z, w = self.quaternion.T
        return np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))

    @property
    def tilt(self):
        """rad, angle between body z and world z."""
        x, y, z, w = self.quaternion.T
        zz = 1.0 - 2.0 * (x * x + y * y)
        return np.arccos(np.clip(zz, -1.0, 1.0))

    def mode_at(self, times):
        """Mode value in force at each time (the latest /landair/mode stamped <= t; -1 before)."""
        if not self.modes:
            return np.full(len(times), -1)
        mt = np.array([m[0] for m in self.modes])
        mv = np.array([m[2] for m in self.modes])
        idx = np.searchsorted(mt, times, side='right') - 1
        return np.where(idx >= 0, mv[np.clip(idx, 0, None)], -1)


def until(data, t_end):
    """``data`` cut at the run's end: its states up to the first one at or after ``t_end`` (s;
    RunResult.end_s, the last goal's end + limits.tail_s, where both the pure loop and the
    orchestra end a run), and the modes, trajectories, joint samples and step lists up to that
    state. A ROS stack still steps while it is being stopped, so its bag may hold a state or two
    more than the run, by timing; metrics that look at the last state (the settling window) then
    differ from the pure run's. ``data`` itself when nothing comes after that state."""
    after = np.nonzero(data.t >= t_end - 1e-9)[0]
    if not len(after) or int(after[0]) == len(data.t) - 1:
        return data
    n = int(after[0]) + 1
    t_last, step_last = float(data.t[n - 1]), int(data.step[n - 1])
    cut = {}
    for f in dataclasses.fields(data):
        value = getattr(data, f.name)
        if isinstance(value, np.ndarray) and value.shape[:1] == data.t.shape:
            value = value[:n]
        cut[f.name] = value
    cut['modes'] = [m for m in data.modes if m[0] <= t_last + 1e-9]
    cut['trajectories'] = [tr for tr in data.trajectories if tr['t'] <= t_last + 1e-9]
    jt, names, position = data.joints
    keep = np.asarray(jt) <= t_last + 1e-9
    cut['joints'] = (np.asarray(jt)[keep], names, np.asarray(position)[keep])
    cut['steps'] = {topic: [k for k in steps if k <= step_last]
                    for topic, steps in data.steps.items()}
    return BagData(**cut)


def robot_prefix(topic_names, path='the bag'):
    """The namespace of the robot a bag holds, as a topic prefix: '' for a robot in the root
    namespace (its /landair/plant_state), '/r2' for one started in /r2 (/r2/landair/...,
    landair_common.topics.namespace_args). MetricsError when several robots are in the bag."""
    if PLANT_STATE in topic_names:
        return ''
    found = sorted(t[:-len(PLANT_STATE)] for t in topic_names if t.endswith(PLANT_STATE))
    if len(found) > 1:
        raise MetricsError(f'{path}: holds the states of several robots ({", ".join(found)}); '
                           'the metrics read one robot per bag')
    return found[0] if found else ''


def _own(topic, prefix):
    """``topic`` without the robot's ``prefix`` (robot_prefix), None if it is not under it."""
    return topic[len(prefix):] if topic.startswith(prefix + '/') else None


def read_bag(path):
    """Read a finished MCAP (file, or a rosbag2 folder holding one) into BagData, by the
    root-namespace topic names whatever namespace its robot ran in (``robot_prefix``)."""
    path = _mcap_file(os.fspath(path))
    prefix = ''
    raw = {topic: [] for topic in READ_TOPICS}
    decoders = {}
    counts = {}
    stats = None
    try:
        with open(path, 'rb') as f:
            reader = make_reader(f)
            for meta in reader.iter_metadata():
                if meta.name == STATS_METADATA and 'json' in meta.metadata:
                    stats = json.loads(meta.metadata['json'])
            summary = reader.get_summary()
            prefix = '' if summary is None else robot_prefix(
                [ch.topic for ch in summary.channels.values()], path)
            if summary is not None and summary.statistics is not None:
                names = {cid: own for cid, ch in summary.channels.items()
                         if (own := _own(ch.topic, prefix))}
                counts = {names[cid]: n for cid, n in
                          summary.statistics.channel_message_counts.items() if cid in names}
            # Only the topics the metrics need are decoded.
            for schema, channel, data in _messages(f, reader, summary,
                                                   [prefix + t for t in READ_TOPICS]):
                topic = channel.topic[len(prefix):]
                if topic not in decoders:
                    decoders[topic] = _decoder(topic, schema, channel)
                raw[topic].append(decoders[topic].decode(data))
    except (MetricsError, CdrError) as exc:
        raise MetricsError(f'{path}: {exc}') from None
    except Exception as exc:  # noqa: BLE001 - mcap raises many types for a damaged file
        raise MetricsError(f'{path}: cannot read as MCAP ({type(exc).__name__}: {exc}); '
                           'if its recorder was killed, run recover on it') from None
    if not raw[PLANT_STATE]:
        raise MetricsError(f'{path}: no {PLANT_STATE} messages')
    if prefix and stats is not None and isinstance(stats.get('topics'), dict):
        stats = dict(stats, topics={_own(t, prefix) or t: v for t, v in stats['topics'].items()})
    steps = {}
    for topic in STEP_TOPICS:
        if raw[topic]:
            at = decoders[topic].field('step').start
            steps[topic] = sorted(int(m[at]) for m in raw[topic])
        else:
            steps[topic] = []
    modes = []
    if raw[MODE]:
        get = _getter(decoders[MODE], 'header.stamp', 'step', 'mode', 'name', 'fault',
                      'last_transition')
        for m in raw[MODE]:
            stamp, step, mode, name, fault, last = get(m)
            modes.append((_t(stamp), int(step), int(mode), name, fault, last))
    trajectories = []
    if raw[TRAJECTORY]:
        get = _getter(decoders[TRAJECTORY], 'header.stamp', 'revision', 'goal_id', 'feasible',
                      'touchdown_point', 'touchdown_pitch', 'duration', 'start_time')
        for m in raw[TRAJECTORY]:
            stamp, rev, goal, feasible, point, pitch, duration, start = get(m)
            trajectories.append({
                't': _t(stamp), 'revision': int(rev), 'goal_id': int(goal),
                'feasible': bool(feasible), 'touchdown_point': tuple(point),
                'touchdown_pitch': float(pitch), 'duration': float(duration),
                'start_time': _t(start)})
    joint_rows, joint_names = [], None
    if raw[JOINT_STATES]:
        get = _getter(decoders[JOINT_STATES], 'header.stamp', 'name', 'position')
        for m in raw[JOINT_STATES]:
            stamp, name, position = get(m)
            if joint_names is None:
                joint_names = name
            if name == joint_names:
                joint_rows.append((_t(stamp), list(position)))
    # One state per step: the first message of a step (re-sent duplicates dropped).
    dec = decoders[PLANT_STATE]
    at = dec.field('step').start
    states = {}
    for m in raw[PLANT_STATE]:
        states.setdefault(int(m[at]), m)
    order = sorted(states)
    rows = [states[k] for k in order]

    def arr(name, dtype=float):
        sl = dec.field(name)
        if sl.stop - sl.start == 1:
            return np.array([r[sl.start] for r in rows], dtype=dtype)
        return np.array([r[sl] for r in rows], dtype=dtype)

    sec, nanosec = dec.field('header.stamp.sec').start, dec.field('header.stamp.nanosec').start
    rotor = dec.field('rotor_position')
    modes.sort(key=lambda m: (m[0], m[1]))
    trajectories.sort(key=lambda d: d['t'])
    joint_rows.sort(key=lambda r: r[0])
    return BagData(
        path=path,
        t=np.array([r[sec] + r[nanosec] * 1e-9 for r in rows], dtype=float),
        step=np.array(order, dtype=np.int64),
        position=arr('pose.position'),
        quaternion=arr('pose.orientation'),
        velocity_world=arr('velocity_world'),
        angular_velocity=arr('twist.angular'),
        arm_fold_angle=arr('arm_fold_angle'),
        lock_pin=arr('lock_pin'),
        suspension_stroke=arr('suspension_stroke'),
        tire_normal_force=arr('tire_normal_force'),
        wheel_contact=arr('wheel_contact', bool),
        rotor_z=np.array([r[rotor.start + 2:rotor.stop:3] for r in rows], dtype=float),
        terrain_normal=arr('terrain_normal'),
        height_above_ground=arr('height_above_ground'),
        disturbance_force=arr('disturbance_force'),
        rotor_speed=arr('rotor_speed'),
        rotor_thrust=arr('rotor_thrust'),
        rotor_world=np.array([r[rotor] for r in rows], dtype=float).reshape(len(rows), 4, 3),
        modes=modes, trajectories=trajectories,
        joints=(np.array([r[0] for r in joint_rows]), joint_names or (),
                np.array([r[1] for r in joint_rows], dtype=float)),
        steps=steps, counts=counts, stats=stats)


def _messages(f, reader, summary, topics):
    """(schema, channel, payload) of the messages on ``topics`` in file order.

    With a summary and chunk indexes (every finished or recovered landair bag), the chunks are
    read and decompressed with mcap's own Chunk reader, and the Message records inside picked
    out directly by channel id: mcap's breakup_chunk parses every record of every topic field by
    field, most of the cost of a reader that decodes only 7 of 11 topics. Otherwise mcap's
    iter_messages reads the file."""
    if summary is None or not summary.chunk_indexes:
        for schema, channel, message in reader.iter_messages(topics=list(topics),
                                                             log_time_order=False):
            yield schema, channel, message.data
        return
    wanted = {cid: (summary.schemas.get(ch.schema_id), ch)
              for cid, ch in summary.channels.items() if ch.topic in topics}
    header = struct.Struct('<BQ')
    message_head = struct.Struct('<H')
    for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        if not any(cid in wanted for cid in index.message_index_offsets):
            continue
        f.seek(index.chunk_start_offset + 1 + 8)
        stream, size = get_chunk_data_stream(Chunk.read(ReadDataStream(f)))
        buf = memoryview(stream.read(size))
        pos = 0
        while pos < size:
            opcode, length = header.unpack_from(buf, pos)
            pos += 9
            if opcode == Opcode.MESSAGE:
                (cid,) = message_head.unpack_from(buf, pos)
                if cid in wanted:
                    schema, channel = wanted[cid]
                    # channel id u16, sequence u32, log time u64, publish time u64, data
                    yield schema, channel, buf[pos + 22:pos + length]
            pos += length
        if pos != size:
            raise MetricsError(f'a chunk at byte {index.chunk_start_offset} ends inside a '
                               'record')


def _decoder(topic, schema, channel):
    if channel.message_encoding != 'cdr' or schema is None or schema.encoding != 'ros2msg':
        raise MetricsError(f'{topic}: expected CDR messages with a ros2msg schema, got '
                           f'{channel.message_encoding!r} / '
                           f'{getattr(schema, "encoding", None)!r}')
    return MessageDecoder(schema.data.decode('utf-8'), schema.name)


def _getter(decoder, *names):
    """Function of a decoded tuple -> its fields: the value of a one-element field (a scalar, a
    string or a sequence), the tuple of a wider one."""
    slices = [decoder.field(n) for n in names]
    index = [sl.start if sl.stop - sl.start == 1 else sl for sl in slices]
    return lambda m: [m[i] for i in index]


def _mcap_file(path):
    if os.path.isdir(path):
        files = sorted(f for f in os.listdir(path) if f.endswith('.mcap'))
        if len(files) != 1:
            raise MetricsError(f'{path}: expected one .mcap file, found {len(files)}')
        return os.path.join(path, files[0])
    if not os.path.exists(path):
        raise MetricsError(f'{path}: no such file')
    return path


@dataclasses.dataclass(frozen=True)
class MetricsConfig:
    """Windows and bands of the metric definitions (module docstring).

    settle_window_s s; pitch_band_deg deg; stroke_band_m m; drive_skip_s s; final_interval_s s;
    max_slide_m m (a robot that moves more than this after its four wheels are down slid or
    tipped: 0.5 m, a little less than its 0.56 m wheelbase); max_offset_m m (touchdown within
    this of the planned point, about the 1.25 m span of the robot).
    """
    settle_window_s: float = ranged(5.0, 0.5, 600.0, 's')
    pitch_band_deg: float = ranged(0.5, 0.01, 10.0, 'deg')
    stroke_band_m: float = ranged(0.002, 1e-5, 0.1, 'm')
    drive_skip_s: float = ranged(2.0, 0.0, 600.0, 's')
    final_interval_s: float = ranged(0.5, 0.01, 60.0, 's')
    max_slide_m: float = ranged(0.5, 0.0, 100.0, 'm')
    max_offset_m: float = ranged(1.0, 0.0, 100.0, 'm')

    def __post_init__(self):
        for f in dataclasses.fields(self):
            lo, hi = f.metadata['range']
            v = getattr(self, f.name)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or not lo <= v <= hi:
                raise MetricsError(f'metrics parameter {f.name} = {v!r} must be in [{lo}, {hi}]')

    @classmethod
    def from_scenario(cls, metrics):
        return cls(**{k: metrics[k] for k in ('settle_window_s', 'pitch_band_deg',
                                              'stroke_band_m', 'drive_skip_s')})


def _mode_entries(data, mode):
    """Stamps of the /landair/mode messages where ``mode`` begins (previous message differs)."""
    out = []
    prev = None
    for t, _, m, *_ in data.modes:
        if m == mode and prev != mode:
            out.append(t)
        prev = m
    return out


def mode_sequence(data):
    """Names of the modes in the order visited (consecutive repeats merged)."""
    seq = []
    for _, _, m, name, *_ in data.modes:
        label = MODE_NAMES[m] if 0 <= m < len(MODE_NAMES) else name
        if not seq or seq[-1] != label:
            seq.append(label)
    return seq


def faults(data):
    """Distinct non-empty fault strings of /landair/mode, in order of appearance."""
    out = []
    for m in data.modes:
        if m[4] and m[4] not in out:
            out.append(m[4])
    return out


def _final_mask(t, t0, t1, final_interval):
    span = t1 - t0
    length = final_interval if span >= 5.0 * final_interval else span / 5.0
    return (t >= t1 - length) & (t <= t1)


def _settle(t, dev, band, t0):
    """Time from t0 to the last sample with |dev| > band (0 when none)."""
    out = np.nonzero(np.abs(dev) > band)[0]
    return float(t[out[-1]] - t0) if len(out) else 0.0


def _reach_index(dev):
    """Index of the first sample at which dev (deviation from a final value) is zero or has
    changed sign from dev[0]; None when it never does."""
    if not len(dev):
        return None
    if dev[0] == 0.0:
        return 0
    crossed = np.nonzero(np.sign(dev) != np.sign(dev[0]))[0]
    return int(crossed[0]) if len(crossed) else None


def _body_z(q):
    """(N, 3) body z axes in the world of (N, 4) quaternions x y z w."""
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack([2.0 * (x * z + w * y), 2.0 * (y * z - w * x),
                     1.0 - 2.0 * (x * x + y * y)], axis=1)


def _disturbance(data, out):
    """Onset, end, magnitude and direction of the scenario force (module docstring)."""
    f = data.disturbance_force
    if f is None or not len(f):
        return
    mag = np.linalg.norm(f, axis=1)
    on = np.nonzero(mag > 0.0)[0]
    if not len(on):
        return
    k = int(on[0])
    out['disturbance_onset_s'] = float(data.t[k])
    out['disturbance_magnitude_n'] = float(mag[k])
    out['disturbance_direction'] = [float(c) for c in f[k] / mag[k]]
    off = np.nonzero(mag[k:] == 0.0)[0]
    if len(off):
        out['disturbance_end_s'] = float(data.t[k + int(off[0])])


def landing_metrics(data, cfg=None):
    """Landing metrics of the last landing in the bag (module docstring). Returns a dict; the
    values are NaN when the event they need is missing (and success is False)."""
    cfg = cfg or MetricsConfig()
    nan = float('nan')
    out = {k: nan for k in (
        'landing_time_s', 'landing_offset_m', 'landing_offset_horizontal_m', 'touchdown_vz_mps',
        'touchdown_vn_mps', 'max_pitch_osc_deg', 'pitch_settle_s', 'max_suspension_stroke_m',
        'suspension_settle_s', 'final_pitch_deg', 'final_tilt_deg', 't_plan_s',
        't_touchdown_s', 'rest_tilt_from_normal_deg', 'pitch_reach_s', 'pitch_overshoot_deg',
        'pitch_p2p_deg', 'rest_stroke_m', 'stroke_overshoot_m', 'disturbance_onset_s',
        'disturbance_end_s', 'disturbance_magnitude_n', 'disturbance_lead_s', 'slide_m')}
    out['held'] = False
    out['disturbance_direction'] = None
    _disturbance(data, out)
    out['landing_found'] = False
    entries = _mode_entries(data, MODE_NAMES.index('TRAJECTORY_PLANNING'))
    problems = []
    if not entries:
        out['problems'] = ['the FSM never entered TRAJECTORY_PLANNING']
        return out
    t_plan = entries[-1]
    out['t_plan_s'] = t_plan
    t = data.t
    contact = data.wheel_contact.all(axis=1) & (t >= t_plan)
    idx = np.nonzero(contact)[0]
    if not len(idx):
        out['problems'] = ['no touchdown (all four wheels in contact) after TRAJECTORY_PLANNING']
        return out
    k = int(idx[0])
    t_td = float(t[k])
    out['t_touchdown_s'] = t_td
    out['landing_time_s'] = t_td - t_plan
    if math.isfinite(out['disturbance_onset_s']):
        out['disturbance_lead_s'] = t_td - out['disturbance_onset_s']
    p = data.position[k]
    v = data.velocity_world[k]
    n = data.terrain_normal[k] / np.linalg.norm(data.terrain_normal[k])
    out['touchdown_vz_mps'] = float(v[2])
    out['touchdown_vn_mps'] = float(v @ n)
    plans = [tr for tr in data.trajectories if t_plan - 1e-9 <= tr['t'] <= t_td + 1e-9]
    if plans:
        tp = np.array(plans[-1]['touchdown_point'])
        foot = p - ((p - tp) @ n) * n
        out['landing_offset_m'] = float(np.linalg.norm(foot - tp))
        out['landing_offset_horizontal_m'] = float(np.linalg.norm(p[:2] - tp[:2]))
        out['planned_touchdown'] = [float(c) for c in tp]
    else:
        problems.append('no /landair/trajectory between TRAJECTORY_PLANNING and touchdown')
    t_end = min(t_td + cfg.settle_window_s, float(t[-1]))
    moving_on = [m[0] for m in data.modes if m[0] > t_td and MODE_NAMES[m[2]] not in (
        'LANDING', 'STATIC')] if data.modes else []
    if moving_on:
        t_end = min(t_end, moving_on[0])
    out['t_window_end_s'] = t_end
    win = (t >= t_td) & (t <= t_end)
    tw = t[win]
    fin = _final_mask(tw, t_td, t_end, cfg.final_interval_s)
    if win.sum() >= 2 and fin.any():
        pitch = data.pitch[win]
        pitch_final = float(np.mean(pitch[fin]))
        dev = np.degrees(pitch - pitch_final)
        out['max_pitch_osc_deg'] = float(np.max(np.abs(dev)))
        out['pitch_settle_s'] = _settle(tw, dev, cfg.pitch_band_deg, t_td)
        out['final_pitch_deg'] = math.degrees(pitch_final)
        out['final_tilt_deg'] = float(np.degrees(np.mean(data.tilt[win][fin])))
        reach = _reach_index(dev)
        if reach is None:
            out['pitch_overshoot_deg'] = out['pitch_p2p_deg'] = 0.0
        else:
            out['pitch_reach_s'] = float(tw[reach] - t_td)
            out['pitch_overshoot_deg'] = float(np.max(np.abs(dev[reach:])))
            out['pitch_p2p_deg'] = float(np.ptp(dev[reach:]))
        q = data.quaternion[win][fin]
        z_body = _body_z(q)
        normal = data.terrain_normal[win][fin]
        normal = normal / np.linalg.norm(normal, axis=1)[:, None]
        cosang = np.clip(np.sum(z_body * normal, axis=1), -1.0, 1.0)
        out['rest_tilt_from_normal_deg'] = float(np.degrees(np.mean(np.arccos(cosang))))
        stroke = data.suspension_stroke[win]
        final_stroke = stroke[fin].mean(axis=0)
        worst = np.max(np.abs(stroke - final_stroke), axis=1)
        out['rest_stroke_m'] = float(np.max(final_stroke))
        over = 0.0
        for c in range(stroke.shape[1]):
            dev_c = stroke[:, c] - final_stroke[c]
            r = _reach_index(dev_c)
            if r is not None:
                over = max(over, float(np.max(np.abs(dev_c[r:]))))
        out['stroke_overshoot_m'] = over
        out['suspension_settle_s'] = _settle(tw, worst, cfg.stroke_band_m, t_td)
        span = (t >= t_plan) & (t <= t_end)
        out['max_suspension_stroke_m'] = float(np.max(data.suspension_stroke[span]))
        moved = data.position[win][fin].mean(axis=0) - p
        out['slide_m'] = float(np.linalg.norm(moved - (moved @ n) * n))
        out['held'] = bool(out['slide_m'] <= cfg.max_slide_m
                           and out['landing_offset_m'] <= cfg.max_offset_m)
        if not out['held']:
            problems.append(f'the landing did not hold: slide {out["slide_m"]:.2f} m after '
                            f'touchdown (limit {cfg.max_slide_m:g}), touchdown '
                            f'{out["landing_offset_m"]:.2f} m from the planned point (limit '
                            f'{cfg.max_offset_m:g})')
        out['landing_found'] = bool(plans)
    else:
        problems.append('fewer than two states after touchdown')
    out['problems'] = problems
    return out


def _longest_run(mask):
    """(start, stop) indices of the longest run of True in mask (stop exclusive), or None."""
    best = None
    i = 0
    n = len(mask)
    while i < n:
        if mask[i]:
            j = i
            while j < n and mask[j]:
                j += 1
            if best is None or j - i > best[1] - best[0]:
                best = (i, j)
            i = j
        else:
            i += 1
    return best


def driving_metrics(data, cfg=None):
    """Vibration metrics of the longest DRIVE interval (module docstring)."""
    cfg = cfg or MetricsConfig()
    nan = float('nan')
    out = {'motor_vertical_disp_mm': nan, 'motor_vertical_disp_each_mm': [nan] * 4,
           'centre_pitch_std_deg': nan, 'centre_roll_std_deg': nan, 'drive_mean_speed_mps': nan,
           'drive_interval_s': [nan, nan], 'drive_found': False}
    drive = data.mode_at(data.t) == MODE_NAMES.index('DRIVE')
    run = _longest_run(drive)
    if run is None:
        out['problems'] = ['no DRIVE interval']
        return out
    t = data.t[run[0]:run[1]]
    sel = t >= t[0] + cfg.drive_skip_s
    if sel.sum() < 10:
        out['problems'] = [f'DRIVE interval of {t[-1] - t[0]:.2f} s is too short after skipping '
                           f'{cfg.drive_skip_s:g} s']
        return out
    tt = t[sel]
    z = data.rotor_z[run[0]:run[1]][sel]
    each = []
    for i in range(4):
        coef = np.polyfit(tt - tt[0], z[:, i], 1)
        resid = z[:, i] - np.polyval(coef, tt - tt[0])
        each.append(1000.0 * float(np.mean(np.abs(resid))))
    out['motor_vertical_disp_each_mm'] = each
    out['motor_vertical_disp_mm'] = float(np.mean(each))
    out['centre_pitch_std_deg'] = float(np.degrees(np.std(data.pitch[run[0]:run[1]][sel])))
    out['centre_roll_std_deg'] = float(np.degrees(np.std(data.roll[run[0]:run[1]][sel])))
    v = data.velocity_world[run[0]:run[1]][sel]
    out['drive_mean_speed_mps'] = float(np.mean(np.linalg.norm(v[:, :2], axis=1)))
    out['drive_interval_s'] = [float(tt[0]), float(tt[-1])]
    out['drive_found'] = True
    out['problems'] = []
    return out


def fold_events(data, tolerance=0.05):
    """Arm movements from /landair/joint_states: a list of dicts {arm, direction, start, end}.

    Each sample of an arm is 'unfolded' (within ``tolerance`` rad of 0), 'folded' (within it of
    the arm's largest recorded angle) or moving. A movement runs from the first moving sample
    after one stable state to the first sample of the other (direction 'fold' or 'unfold');
    end is None when the bag ends mid-movement. A movement that returns to where it started is
    not listed."""
    t, names, pos = data.joints
    if not len(t):
        return []
    events = []
    for arm in ARMS:
        name = f'arm_{arm}_fold'
        if name not in names:
            raise MetricsError(f'joint {name} missing from {JOINT_STATES}')
        a = pos[:, names.index(name)]
        folded_angle = float(np.max(a))
        if folded_angle < 2 * tolerance:
            continue   # never folded in this bag
        stable = np.where(np.abs(a) <= tolerance, 0, np.where(
            np.abs(a - folded_angle) <= tolerance, 1, -1))
        last, start = None, None
        for j, s in enumerate(stable):
            if s < 0:
                if start is None and last is not None:
                    start = j
                continue
            if start is not None and s != last:
                events.append({'arm': arm, 'direction': 'fold' if s == 1 else 'unfold',
                               'start': float(t[start]), 'end': float(t[j])})
            start = None
            last = s
        if start is not None:
            events.append({'arm': arm, 'direction': 'fold' if last == 0 else 'unfold',
                           'start': float(t[start]), 'end': None})
    events.sort(key=lambda e: e['start'])
    return events


def fold_order_violations(data, tolerance=0.05):
    """SPEC section 1: folding moves the rear arms first, then the front; unfolding the front
    first, then the rear. Returns a list of violation strings (empty = order respected): within
    each transform, every arm of the second pair must start after every arm of the first pair
    has ended."""
    events = fold_events(data, tolerance)
    problems = []
    for direction, first, second in (('fold', ('rl', 'rr'), ('fl', 'fr')),
                                     ('unfold', ('fl', 'fr'), ('rl', 'rr'))):
        evs = [e for e in events if e['direction'] == direction]
        # Group into transforms: one event per arm per transform, in time order.
        groups = []
        for e in evs:
            if not groups or any(g['arm'] == e['arm'] for g in groups[-1]):
                groups.append([])
            groups[-1].append(e)
        for g in groups:
            firsts = [e for e in g if e['arm'] in first]
            seconds = [e for e in g if e['arm'] in second]
            if not firsts or not seconds:
                continue
            done = max(e['end'] if e['end'] is not None else math.inf for e in firsts)
            begin = min(e['start'] for e in seconds)
            if begin < done:
                problems.append(f'{direction}: {"/".join(second).upper()} started at '
                                f'{begin:.3f} s before {"/".join(first).upper()} finished at '
                                f'{done:.3f} s')
    return problems


def lock_violations(data, modes=('FLYING', 'HOVERING', 'TRAJECTORY_PLANNING'), tol=1e-9):
    """Joint-state samples whose mode in force is one of ``modes`` while a lock pin is below
    1.0 - tol. Returns (samples checked, list of (t, mode name, pins))."""
    t, names, pos = data.joints
    if not len(t):
        return 0, []
    cols = [names.index(f'arm_{a}_lock') for a in ARMS]
    codes = {MODE_NAMES.index(m) for m in modes}
    in_force = data.mode_at(t)
    bad = []
    checked = 0
    for i, m in enumerate(in_force):
        if m in codes:
            checked += 1
            pins = pos[i, cols]
            if np.any(pins < 1.0 - tol):
                bad.append((float(t[i]), MODE_NAMES[m], [float(p) for p in pins]))
    return checked, bad


def drop_report(data):
    """Dropped-message check: per lockstep topic, the steps missing from the bag between its
    first and last step, and the recorder's own counters (received vs written, lost, step gaps).
    Returns {'missing': {topic: [steps]}, 'recorder': {topic: problem}, 'ok': bool}."""
    missing = {}
    last_state = max(data.steps.get(PLANT_STATE) or [0])
    for topic, steps in data.steps.items():
        if not steps:
            continue
        have = set(steps)
        hi = steps[-1] if topic == PLANT_STATE else min(steps[-1], last_state)
        gaps = [k for k in range(steps[0], hi + 1) if k not in have]
        if gaps:
            missing[topic] = gaps
    recorder = {}
    stats = (data.stats or {}).get('topics', {})
    for topic, st in stats.items():
        issues = []
        if st.get('lost', 0):
            issues.append(f"lost {st['lost']}")
        if st.get('received', 0) != st.get('written', 0):
            issues.append(f"received {st.get('received')} != written {st.get('written')}")
        if topic in STEP_TOPICS and st.get('step_gaps', 0):
            issues.append(f"{st['step_gaps']} step gaps")
        if st.get('written') is not None and st.get('written') != data.counts.get(topic, 0):
            issues.append(f"written {st['written']} != {data.counts.get(topic, 0)} in the file")
        if issues:
            recorder[topic] = ', '.join(issues)
    return {'missing': missing, 'recorder': recorder, 'ok': not missing and not recorder,
            'recorder_stats': data.stats is not None}


def run_metrics(data, kind, cfg=None):
    """All metrics of one bag for a run of ``kind`` ('mission', 'landing', 'driving')."""
    cfg = cfg or MetricsConfig()
    out = {}
    problems = []
    if kind in ('mission', 'landing'):
        land = landing_metrics(data, cfg)
        problems += land.pop('problems')
        out.update(land)
    if kind in ('mission', 'driving'):
        drive = driving_metrics(data, cfg)
        problems += drive.pop('problems') if kind == 'driving' else []
        drive.pop('problems', None)
        if kind == 'driving' or drive['drive_found']:
            out.update(drive)
    fault_list = faults(data)
    problems += [f'FSM fault: {f}' for f in fault_list]
    out['mode_sequence'] = mode_sequence(data)
    out['sim_time_s'] = float(data.t[-1])
    out['steps'] = int(data.step[-1])
    drops = drop_report(data)
    out['dropped'] = {'missing_steps': {k: len(v) for k, v in drops['missing'].items()},
                      'recorder': drops['recorder'], 'ok': drops['ok']}
    found = out.get('landing_found', True) and out.get('drive_found', True)
    out['bag_success'] = bool(found and out.get('held', True) and not fault_list)
    out['problems'] = problems
    return out
