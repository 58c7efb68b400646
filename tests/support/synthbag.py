"""Synthetic landair bags with known answers, written with the recorder's own code.

Messages are real ROS messages serialized by rclpy (CDR, as the middleware delivers them) and
written by landair_sim.recorder.McapRecorder with the complete definitions of
landair_sim.msgdefs, plus the recorder's stats document, so the metrics reader sees exactly the
file format of a recorded run. The trajectories are closed-form, so every metric has an exact
expected value (see ``LandingTruth``).
"""
import dataclasses
import math

import numpy as np
from geometry_msgs.msg import Point
from landair_msgs.msg import ActuatorCommand, Mode, PlantState, ServoCommand, Trajectory
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from landair_common import topics
from landair_common.messages import time_msg
from landair_sim.conversions import FOLD_JOINTS, JOINT_NAMES, LOCK_JOINTS
from landair_sim.msgdefs import DefinitionSource
from landair_sim.recorder import McapRecorder, RecorderConfig, resolve_output

DT = 0.004
NAMES = ('STATIC', 'TRANSFORM', 'DRIVE', 'TAKEOFF', 'FLYING', 'HOVERING', 'TRAJECTORY_PLANNING',
         'LANDING')
TYPES = {topics.PLANT_STATE: (PlantState, 'landair_msgs/msg/PlantState'),
         topics.MODE: (Mode, 'landair_msgs/msg/Mode'),
         topics.TRAJECTORY: (Trajectory, 'landair_msgs/msg/Trajectory'),
         topics.JOINT_STATES: (JointState, 'sensor_msgs/msg/JointState'),
         topics.ACTUATOR_COMMAND: (ActuatorCommand, 'landair_msgs/msg/ActuatorCommand'),
         topics.SERVO_COMMAND: (ServoCommand, 'landair_msgs/msg/ServoCommand')}


class BagWriter:
    """Write messages through McapRecorder; close() stores the recorder's stats document."""

    def __init__(self, path):
        self.rec = McapRecorder(resolve_output(str(path), overwrite=True), RecorderConfig())
        defs = DefinitionSource()
        self.channels = {t: self.rec.add_channel(t, name, defs.full_text(name))
                         for t, (_, name) in TYPES.items()}
        self.path = self.rec.paths.final

    def write(self, topic, msg, t, step=None, count=True, record=True):
        ch = self.channels[topic]
        ns = int(round(t * 1e9))
        if count:
            self.rec.count_received(ch.id, step)
        if record:
            self.rec.write(ch.id, serialize_message(msg), ns, ns)

    def close(self):
        self.rec.close({'format': 'landair_record_stats/1', 'topics': self.rec.topic_stats()})
        return self.path


def quat_pitch(theta):
    """[x, y, z, w] of a rotation by theta about body y (ZYX pitch theta, yaw 0)."""
    return (0.0, math.sin(theta / 2.0), 0.0, math.cos(theta / 2.0))


@dataclasses.dataclass(frozen=True)
class LandingTruth:
    """The closed-form landing of ``landing_bag`` and its exact metrics.

    Slope rising along +x from x = 0 (h = tan(s) x); touchdown point P on the slope; the CoM
    descends on a straight line to P + d + ride n (d an in-plane offset) with constant velocity
    v_td; then pitch = -s + A exp(-tau / T) and every stroke = s0 + B exp(-tau / Ts), while the
    CoM slides ``slide`` m straight down the slope over the first second (0: it stays).
    """
    slope_deg: float = 10.0
    t_plan: float = 1.0
    t_touch: float = 3.0
    t_end: float = 10.0
    touchdown_x: float = 4.0
    along: float = 0.12           # m, in-plane offset along the slope (uphill)
    lateral: float = 0.05         # m, in-plane offset along y
    ride: float = 0.3             # m, CoM height above the ground along n
    v_td: tuple = (0.2, 0.0, -0.6)
    pitch_amp_deg: float = 3.0
    pitch_tau: float = 0.25
    stroke_static: float = 0.03
    stroke_amp: float = 0.02
    stroke_tau: float = 0.2
    settle_window: float = 5.0
    pitch_band_deg: float = 0.5
    stroke_band: float = 0.002
    slide: float = 0.0

    @property
    def s(self):
        return math.radians(self.slope_deg)

    @property
    def normal(self):
        return np.array([-math.sin(self.s), 0.0, math.cos(self.s)])

    @property
    def touchdown_point(self):
        x = self.touchdown_x
        return np.array([x, 0.0, math.tan(self.s) * x])

    @property
    def in_plane(self):
        uphill = np.array([math.cos(self.s), 0.0, math.sin(self.s)])
        return self.along * uphill + np.array([0.0, self.lateral, 0.0])

    @property
    def com_touch(self):
        return self.touchdown_point + self.in_plane + self.ride * self.normal

    # Exact metrics (the window ends at t_touch + settle_window, before t_end).
    @property
    def landing_time(self):
        return self.t_touch - self.t_plan

    @property
    def offset(self):
        return math.hypot(self.along, self.lateral)

    @property
    def offset_horizontal(self):
        return float(np.linalg.norm((self.com_touch - self.touchdown_point)[:2]))

    @property
    def pitch_settle(self):
        return self.pitch_tau * math.log(self.pitch_amp_deg / self.pitch_band_deg)

    @property
    def stroke_settle(self):
        return self.stroke_tau * math.log(self.stroke_amp / self.stroke_band)


def _state(k, t, pos, vel, theta, contact, stroke, normal, folds=(0.0,) * 4, pins=(1.0,) * 4,
           rotor_z=None):
    m = PlantState()
    m.header.stamp = time_msg(t)
    m.header.frame_id = 'odom'
    m.step = k
    m.pose.position = Point(x=float(pos[0]), y=float(pos[1]), z=float(pos[2]))
    q = quat_pitch(theta)
    m.pose.orientation.x, m.pose.orientation.y = q[0], q[1]
    m.pose.orientation.z, m.pose.orientation.w = q[2], q[3]
    m.velocity_world.x, m.velocity_world.y, m.velocity_world.z = (float(v) for v in vel)
    m.arm_fold_angle = np.array(folds, dtype=float)
    m.lock_pin = np.array(pins, dtype=float)
    m.wheel_contact = [bool(c) for c in contact]
    m.suspension_stroke = np.array(stroke, dtype=float)
    m.terrain_normal.x, m.terrain_normal.y, m.terrain_normal.z = (float(v) for v in normal)
    rz = rotor_z if rotor_z is not None else [pos[2]] * 4
    m.rotor_position = [Point(x=0.0, y=0.0, z=float(z)) for z in rz]
    return m


def _mode(k, t, mode, goal_id=1, fault=''):
    return Mode(header=_state_header(t), step=k, mode=mode, name=NAMES[mode], goal_id=goal_id,
                fault=fault)


def _state_header(t):
    from std_msgs.msg import Header
    return Header(stamp=time_msg(t), frame_id='odom')


def _joints(t, folds, pins):
    j = JointState()
    j.header.stamp = time_msg(t)
    j.name = list(JOINT_NAMES)
    j.position = [float(a) for a in folds] + [float(p) for p in pins] + [0.0] * 6
    return j


def landing_bag(path, truth=LandingTruth(), drop_steps=(), fault_at=None, pin_dip_at=None):
    """Write the closed-form landing. drop_steps: steps whose actuator command is received but
    not written (a recorder loss); fault_at: time from which the mode carries a fault;
    pin_dip_at: time at which one joint state shows the RL pin at 0.9 while HOVERING."""
    w = BagWriter(path)
    n_steps = int(round(truth.t_end / DT))
    start = truth.com_touch - np.array(truth.v_td) * (truth.t_touch - truth.t_plan)
    for k in range(n_steps + 1):
        t = k * DT
        if t < truth.t_plan:
            pos, vel, theta = start, np.zeros(3), 0.0
            mode = 5
        elif t < truth.t_touch:
            pos = truth.com_touch - np.array(truth.v_td) * (truth.t_touch - t)
            vel, theta = np.array(truth.v_td), 0.0
            mode = 6 if t < truth.t_touch - 0.5 else 7
        else:
            tau = t - truth.t_touch
            uphill = np.array([math.cos(truth.s), 0.0, math.sin(truth.s)])
            pos = truth.com_touch - truth.slide * min(1.0, tau) * uphill
            vel = (np.array(truth.v_td) if k == round(truth.t_touch / DT) else np.zeros(3))
            theta = -truth.s + math.radians(truth.pitch_amp_deg) * math.exp(-tau / truth.pitch_tau)
            mode = 7 if tau < 1.0 else 0
        if k == round(truth.t_touch / DT):
            vel = np.array(truth.v_td)
        # One wheel touches 0.1 s before the others: "all four" must wait for the last one.
        first = t >= truth.t_touch - 0.1 - 1e-9
        allw = t >= truth.t_touch - 1e-9
        contact = (first, allw, allw, allw)
        stroke = ([0.0] * 4 if not allw else
                  [truth.stroke_static + truth.stroke_amp * math.exp(
                      -(t - truth.t_touch) / truth.stroke_tau)] * 4)
        fault = 'synthetic fault' if fault_at is not None and t >= fault_at else ''
        w.write(topics.PLANT_STATE, _state(k, t, pos, vel, theta, contact, stroke,
                                           truth.normal), t, k)
        w.write(topics.MODE, _mode(k, t, mode, fault=fault), t, k)
        pins = [1.0] * 4
        if pin_dip_at is not None and abs(t - pin_dip_at) < DT / 2:
            pins[2] = 0.9
        w.write(topics.JOINT_STATES, _joints(t, [0.0] * 4, pins), t)
        w.write(topics.ACTUATOR_COMMAND, ActuatorCommand(step=k), t, k,
                record=k not in drop_steps)
        w.write(topics.SERVO_COMMAND, ServoCommand(step=k), t, k)
        if abs(t - truth.t_plan) < DT / 2 or abs(t - (truth.t_plan + 0.5)) < DT / 2:
            tr = Trajectory(revision=1 if t < truth.t_plan + 0.25 else 2, goal_id=1,
                            feasible=True)
            tr.header = _state_header(t)
            # The second (replanned) trajectory is the one in force at touchdown.
            p = truth.touchdown_point + (0.0 if tr.revision == 2 else 1.0)
            tr.touchdown_point = Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))
            w.write(topics.TRAJECTORY, tr, t)
    return w.close()


@dataclasses.dataclass(frozen=True)
class FoldTruth:
    """An unfold (front pair, then rear) at t in [1, 3] and a fold (rear, then front) at
    t in [12, 14], flight modes in between; mode DRIVE outside."""
    folded: float = 1.57


def fold_bag(path, wrong_order=False, unlocked_while='', truth=FoldTruth()):
    """Arms: unfold FL/FR over [1.0, 1.8], RL/RR over [2.0, 2.8]; fold RL/RR over [12, 12.8],
    FL/FR over [13, 13.8] (wrong_order: the fold moves the front pair first). Modes: DRIVE
    until 1, TRANSFORM [1, 3), TAKEOFF [3, 4), FLYING [4, 6), HOVERING [6, 8),
    TRAJECTORY_PLANNING [8, 9), LANDING [9, 10), STATIC [10, 11.9), TRANSFORM [11.9, 14),
    DRIVE after. unlocked_while: a mode name during which one pin reads 0.5 for 0.1 s."""
    w = BagWriter(path)
    a = truth.folded

    def ramp(t, t0, t1, frm, to):
        if t <= t0:
            return frm
        if t >= t1:
            return to
        return frm + (to - frm) * (t - t0) / (t1 - t0)
    spans = [(1.0, 2), (3.0, 1), (4.0, 3), (6.0, 4), (8.0, 5), (9.0, 6), (10.0, 7),
             (11.9, 0), (14.0, 1), (1e9, 2)]
    # The fold moves the rear pair first (or, wrong_order, the front pair first).
    first_fold, second_fold = ((13.0, 12.0) if wrong_order else (12.0, 13.0))
    for k in range(int(round(16.0 / DT)) + 1):
        t = k * DT
        mode = next(m for end, m in spans if t < end)
        if t < 5.0:
            front, rear = ramp(t, 1.0, 1.8, a, 0.0), ramp(t, 2.0, 2.8, a, 0.0)
        else:
            front = ramp(t, second_fold, second_fold + 0.8, 0.0, a)
            rear = ramp(t, first_fold, first_fold + 0.8, 0.0, a)
        folds = [front, front, rear, rear]
        pins = [1.0] * 4
        if 1.0 <= t < 3.0 or 11.9 <= t < 14.0:
            # Pins out while an arm is away from both end positions (enough for these tests).
            pins = [0.0 if 1e-9 < f < a - 1e-9 else 1.0 for f in folds]
        w.write(topics.PLANT_STATE, _state(k, t, (0.0, 0.0, 0.3), (0.0, 0.0, 0.0), 0.0,
                                           (True,) * 4, (0.03,) * 4, (0.0, 0.0, 1.0),
                                           folds, pins), t, k)
        w.write(topics.MODE, _mode(k, t, mode), t, k)
        if unlocked_while and NAMES[mode] == unlocked_while:
            pins = list(pins)
            pins[3] = 0.5
        w.write(topics.JOINT_STATES, _joints(t, folds, pins), t)
    return w.close()


def drive_bag(path, amplitude=(0.004, 0.006, 0.008, 0.010), freq=2.0, climb=0.1,
              t_drive=(1.0, 13.0), skip=2.0):
    """DRIVE for t in [1, 13] s; rotor heights z_i = 0.5 + climb t + A_i cos(2 pi f (t - t0))
    with t0 = t_drive[0] + skip, so the measured window holds whole periods. Expected
    motor_vertical_disp_each_mm = 1000 * 2 A_i / pi (mean |cos| over whole periods)."""
    w = BagWriter(path)
    t0 = t_drive[0] + skip
    for k in range(int(round(15.0 / DT)) + 1):
        t = k * DT
        mode = 2 if t_drive[0] <= t < t_drive[1] else 0
        zs = [0.5 + climb * t + amp * math.cos(2 * math.pi * freq * (t - t0))
              for amp in amplitude]
        w.write(topics.PLANT_STATE, _state(k, t, (t, 0.0, 0.3 + climb * t), (1.0, 0.0, climb),
                                           0.0, (True,) * 4, (0.03,) * 4, (0.0, 0.0, 1.0),
                                           rotor_z=zs), t, k)
        w.write(topics.MODE, _mode(k, t, mode), t, k)
    return w.close()


__all__ = ['landing_bag', 'fold_bag', 'drive_bag', 'LandingTruth', 'FOLD_JOINTS', 'LOCK_JOINTS']
