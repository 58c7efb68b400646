"""Jerk-limited trajectory (JLT) planner of the centre of mass. Pure: no rclpy.

Each axis is a triple integrator. The community ``ruckig`` library computes a time-optimal,
time-synchronised, jerk-limited trajectory from the current state to a single target state
(``Ruckig.calculate`` with ``InputParameter``/``Trajectory``, no intermediate waypoints, offline:
nothing is sent anywhere). Several candidates are computed (approach speeds, velocity and jerk
limit scalings, duration stretches); each one is checked along its whole length and scored:

- thrust: f_min <= f(t) <= f_max with f = m |a + g e_z|. On a segment a(t) = a0 + j t, so
  |c(t)|^2 is a convex quadratic: the maximum is at a segment end, the minimum at an end or at the
  vertex t* = -(c0 . j) / |j|^2. The check is exact.
- body rate: |omega| = |c x j| / |c|^2 (see flatness). On a segment c x j = c0 x j is constant,
  so the maximum is at the minimum of |c|, the same t*. Exact as well.
- clearance (landings): the CoM stays at least ``touchdown_height - clearance_tolerance`` above
  the
  landing plane and above the flat ground (if its height is given); the distance to a plane is a
  cubic on each segment, checked exactly at the segment ends and its interior extrema.
- wheel clearance (landings): the robot's lowest points (wheel bottoms, struts extended) placed
  with the attitude the flat outputs give stay at least ``wheel_clearance`` above the terrain
  planes until the settle segment begins (sampled every ``clearance_step``): a trajectory that
  skims the slope with the attitude not yet aligned would touch down early with one axle.
- duration <= max_duration.
- jerk cost J = (1/T) sum_i d_i |j_i|^2, exact for piecewise-constant jerk.

Selection (time first, smoothness among comparable durations, as the paper frames it: T is the
preferred duration, J ranks trajectories of comparable duration): the shortest feasible
duration T_min is found by checking the candidates in order of duration; then the feasible
candidate with the smallest J among those no longer than T_min (1 + duration_window) wins.
J alone is no selection rule: for one manoeuvre it falls roughly as T^-6 (jerk-limited
durations scale as j_max^(-1/3), J as j_max^2), so it always prefers the slowest candidate
(on 30 deg a 7.9 s plan with a 6 m back-off over a feasible 3.0 s one). Every check stays
exact; only the order in which candidates are checked and the rule that picks the winner
changed. An infeasible goal gives a Plan with feasible=False and a reason naming the failed
checks; bad *arguments* (non-finite state, bad config) raise.

Slope landing target: the CoM at ``touchdown_height`` above the touchdown point along the slope
normal n, velocity ``-approach_speed * n`` (into the slope), and an acceleration
a_f = lambda n - g e_z, so that the thrust direction a_f + g e_z, and with it the body z axis and
pitch, is parallel to n. Its tangential part is always g sin(angle) down the slope; lambda sets
the normal part (flatness.touchdown_acceleration): 'glide' (lambda = g cos(angle), no normal
acceleration, the smallest |a_f|) or 'level' (lambda = g / cos(angle), no vertical acceleration:
the robot descends at a constant rate and brakes horizontally with the pitch of the slope, which
steepens the final approach; without it a steep-slope approach skims along the surface).

A ruckig profile generally ends inside a jerk phase, so the thrust direction would still turn at
touchdown (|omega| = |c x j| / |c|^2 up to j_max / |c|): the robot would hit the slope rotating,
and a robot with a high centre of mass tips over on a steep slope. Each landing candidate
therefore ends with a zero-jerk *settle* segment of ``settle_time`` s: ruckig plans (single
target) to the state tau = settle_time before touchdown on the constant-acceleration arc through
the touchdown state,

    p_pre = p_T - v_T tau + a_f tau^2 / 2,   v_pre = v_T - a_f tau,   a_pre = a_f,

and the segment p(t) = p_pre + v_pre t + a_f t^2 / 2 follows, analytic and exact. On it the jerk
and the body rate are zero and the attitude matches the slope; for 'glide' (a_f . n = 0) the
approach along the normal runs at exactly the touchdown speed, for 'level' (a_f . e_z = 0) the
descent rate is constant while the normal speed grows to the touchdown speed.
"""
from dataclasses import dataclass, field
import math

import numpy as np
from ruckig import InputParameter, Result, Ruckig, RuckigError, Trajectory

from landair_control import flatness
from landair_control.segments import JerkSegments
from landair_model import geometry
from landair_model.checks import fields_in_ranges

_MERGE_TOL = 1e-9  # s, breakpoints closer than this are the same instant
_NOT_CHECKED = 'not checked: the winner was found without it'


class PlannerConfigError(ValueError):
    """A planner parameter is outside its allowed range (the message names it)."""


class PlanningInputError(ValueError):
    """A planning request carries a non-finite or malformed state or goal."""


def _vec3(value, name, positive=False):
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise PlannerConfigError(f'{name} must be 3 finite numbers, got {value!r}')
    if positive and np.any(arr <= 0.0):
        raise PlannerConfigError(f'{name} must be > 0 on every axis, got {value!r}')
    return tuple(float(v) for v in arr)


def _scales(value, name, low, high):
    vals = tuple(float(v) for v in value)
    if not vals or not all(math.isfinite(v) and low <= v <= high for v in vals):
        raise PlannerConfigError(f'{name} must be a non-empty list of numbers in '
                                 f'[{low}, {high}], got {value!r}')
    return vals


@dataclass(frozen=True)
class PlannerConfig:
    """Limits and candidate set of the JLT planner (SI units; per-axis tuples are x, y, z).

    mass: kg; gravity: m/s^2; min_thrust / max_thrust: N, collective thrust bounds;
    max_velocity / min_velocity: m/s (min is negative: -1.5 on z = at most 1.5 m/s down);
    max_acceleration / min_acceleration: m/s^2; max_jerk: m/s^3 (> 0);
    max_body_rate: rad/s; touchdown_height: m, CoM height above the ground (along the normal) at
    the instant the wheels touch: struts fully extended, tires undeflected (the static ride height
    is lower by the static suspension and tire compression, about 3 cm; aiming at the static
    height would make the wheels touch early, while the robot still slides along the slope);
    approach_speeds: m/s, candidate touchdown speeds along the normal;
    settle_times: s, candidate durations of the final zero-jerk segment of a landing;
    touchdown_modes: candidate terminal accelerations of a landing ('level': zero vertical
    acceleration, 'glide': zero normal acceleration; see flatness.touchdown_acceleration);
    velocity_scales / jerk_scales: candidate scalings of the velocity and jerk limits;
    duration_scales: candidate stretches of the time-optimal duration (>= 1);
    duration_window: 1, the selection window: the shortest feasible duration T_min is the
    preferred duration, and the jerk cost ranks the feasible candidates no longer than
    T_min (1 + duration_window) (0 = time-optimal only; a large value = the cheapest feasible
    candidate overall, the jerk cost alone);
    max_duration: s; clearance_tolerance: m, allowed dip below ride height before touchdown;
    contact_points: (K, 3) m, lowest points of the robot in flight (wheel bottoms with the struts
    extended) relative to the CoM, body axes; wheel_clearance: m, the least distance they must
    keep from the terrain planes until the settle segment; clearance_step: s, sampling step of
    that check;
    check_all_candidates: run the checks on every candidate, not only up to the winner (same
    winner; more complete reports; slower).
    """

    mass: float = 20.62
    gravity: float = 9.81
    min_thrust: float = 60.0
    max_thrust: float = 450.0
    max_velocity: tuple = (6.0, 6.0, 1.5)
    min_velocity: tuple = (-6.0, -6.0, -1.5)
    max_acceleration: tuple = (7.0, 7.0, 3.0)
    min_acceleration: tuple = (-7.0, -7.0, -4.0)
    max_jerk: tuple = (12.0, 12.0, 8.0)
    max_body_rate: float = 2.0
    touchdown_height: float = 0.337
    approach_speeds: tuple = (0.2, 0.3)
    settle_times: tuple = (0.4,)
    touchdown_modes: tuple = ('level', 'glide')
    velocity_scales: tuple = (1.0, 0.6)
    jerk_scales: tuple = (1.0, 0.5, 0.25)
    duration_scales: tuple = (1.0, 1.5)
    duration_window: float = 0.15
    max_duration: float = 30.0
    clearance_tolerance: float = 0.02
    contact_points: tuple = ((0.271, 0.2, -0.337), (0.271, -0.2, -0.337),
                             (-0.289, 0.2, -0.337), (-0.289, -0.2, -0.337))
    wheel_clearance: float = 0.03
    clearance_step: float = 0.05
    check_all_candidates: bool = False

    def __post_init__(self):
        for name in ('mass', 'gravity', 'max_thrust', 'max_body_rate', 'touchdown_height',
                     'max_duration'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise PlannerConfigError(f'{name} must be finite and > 0, got {v!r}')
        if not (math.isfinite(self.min_thrust) and 0.0 <= self.min_thrust < self.max_thrust):
            raise PlannerConfigError(f'min_thrust must be in [0, max_thrust={self.max_thrust}), '
                                     f'got {self.min_thrust!r}')
        pts = np.asarray(self.contact_points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 1 or not np.all(
                np.isfinite(pts)):
            raise PlannerConfigError(f'contact_points must be (K >= 1, 3) finite numbers (m), '
                                     f'got {self.contact_points!r}')
        object.__setattr__(self, 'contact_points', tuple(map(tuple, pts.tolist())))
        for name in ('wheel_clearance',):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise PlannerConfigError(f'{name} must be finite and >= 0, got {v!r}')
        if not (math.isfinite(self.clearance_step) and 0.0 < self.clearance_step <= 1.0):
            raise PlannerConfigError(f'clearance_step must be in (0, 1] s, got '
                                     f'{self.clearance_step!r}')
        fields_in_ranges(self, (('duration_window', 0.0, 10.0, ''),), PlannerConfigError)
        if not (math.isfinite(self.clearance_tolerance) and self.clearance_tolerance >= 0.0):
            raise PlannerConfigError('clearance_tolerance must be finite and >= 0, got '
                                     f'{self.clearance_tolerance!r}')
        for name in ('max_velocity', 'max_acceleration', 'max_jerk'):
            object.__setattr__(self, name, _vec3(getattr(self, name), name, positive=True))
        for name in ('min_velocity', 'min_acceleration'):
            arr = _vec3(getattr(self, name), name)
            if any(v >= 0.0 for v in arr):
                raise PlannerConfigError(f'{name} must be < 0 on every axis, got {arr!r}')
            object.__setattr__(self, name, arr)
        object.__setattr__(self, 'approach_speeds',
                           _scales(self.approach_speeds, 'approach_speeds', 0.0, 3.0))
        object.__setattr__(self, 'settle_times',
                           _scales(self.settle_times, 'settle_times', 0.0, 5.0))
        modes = tuple(self.touchdown_modes)
        if not modes or any(m not in flatness.TOUCHDOWN_MODES for m in modes):
            raise PlannerConfigError(f'touchdown_modes must be a non-empty list of '
                                     f'{flatness.TOUCHDOWN_MODES}, got {self.touchdown_modes!r}')
        object.__setattr__(self, 'touchdown_modes', modes)
        object.__setattr__(self, 'velocity_scales',
                           _scales(self.velocity_scales, 'velocity_scales', 0.05, 1.0))
        object.__setattr__(self, 'jerk_scales', _scales(self.jerk_scales, 'jerk_scales',
                                                        0.05, 1.0))
        object.__setattr__(self, 'duration_scales',
                           _scales(self.duration_scales, 'duration_scales', 1.0, 10.0))

    @property
    def hover_thrust(self):
        return self.mass * self.gravity


@dataclass(frozen=True)
class KinematicState:
    """Start state of a plan: position m, velocity m/s, acceleration m/s^2, each (3,), odom."""

    position: np.ndarray
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    acceleration: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self):
        for name in ('position', 'velocity', 'acceleration'):
            arr = np.array(getattr(self, name), dtype=float).reshape(-1)
            if arr.shape != (3,) or not np.all(np.isfinite(arr)):
                raise PlanningInputError(f'start.{name} must be 3 finite numbers, got '
                                         f'{getattr(self, name)!r}')
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)


@dataclass(frozen=True)
class CandidateReport:
    """Outcome of one candidate: its knobs, its checks and its cost (see Plan for units)."""

    label: str
    feasible: bool
    reason: str
    duration: float = math.nan
    jerk_cost: float = math.nan
    min_thrust: float = math.nan
    max_thrust: float = math.nan
    max_body_rate: float = math.nan
    min_clearance: float = math.nan
    checked: bool = False

    @classmethod
    def _quick(cls, label, feasible, reason, duration=math.nan, jerk_cost=math.nan,
               checked=False):
        """The same report as the constructor gives, without the frozen dataclass's per-field
        ``object.__setattr__`` (a plan makes dozens of these)."""
        report = object.__new__(cls)
        report.__dict__.update(label=label, feasible=feasible, reason=reason, duration=duration,
                               jerk_cost=jerk_cost, min_thrust=math.nan, max_thrust=math.nan,
                               max_body_rate=math.nan, min_clearance=math.nan, checked=checked)
        return report


@dataclass(frozen=True, eq=False)
class Plan:
    """Result of planning (never raised for an infeasible goal: see ``feasible`` / ``reason``).

    segments: JerkSegments of the winner (None when no candidate is feasible).
    duration s; jerk_cost m^2/s^6; min_thrust / max_thrust N; max_body_rate rad/s.
    target_position / target_velocity / target_acceleration: (3,) the target state.
    touchdown_point: (3,) terrain point of a landing (NaN otherwise); touchdown_pitch rad, body
    pitch implied at the end for the goal yaw; candidates: how many were evaluated;
    reports: one CandidateReport each; label: the winner's candidate label ('' if none).
    """

    feasible: bool
    reason: str
    segments: object
    duration: float
    jerk_cost: float
    thrust_ok: bool
    body_rate_ok: bool
    min_thrust: float
    max_thrust: float
    max_body_rate: float
    target_position: np.ndarray
    target_velocity: np.ndarray
    target_acceleration: np.ndarray
    touchdown_point: np.ndarray
    touchdown_pitch: float
    yaw: float
    candidates: int
    reports: tuple
    label: str = ''

    @property
    def family(self):
        """The winner's label without its duration variant ('/T...'): touchdown mode,
        approach speed, settle time, velocity and jerk scalings ('' when infeasible)."""
        return self.label.rsplit('/T', 1)[0] if self.label else ''


def ruckig_phases(trajectory):
    """Per-axis constant-jerk phases of a calculated ruckig Trajectory(3).

    Returns three lists of (duration s, jerk m/s^3): (pre-)brake phases, the 7-phase main profile
    and (post-)accel phases, zero-length phases dropped; an axis that finishes before the common
    duration rests with zero jerk for the remainder.
    """
    return raw_phases(ruckig_raw(trajectory), trajectory.duration)


def ruckig_raw(trajectory):
    """Per axis (durations, jerks) of a calculated ruckig Trajectory(3) as read from it: the
    brake, main and accel phases in order, zero-length ones included. What the planner keeps of
    every candidate (the Trajectory object is reused); ``raw_phases`` makes phases of it."""
    axes = []
    for profile in trajectory.profiles[0]:
        brake, accel = profile.brake, profile.accel
        if brake.duration > 0.0 or accel.duration > 0.0:
            axes.append((brake.t + profile.t + accel.t, brake.j + profile.j + accel.j))
        else:  # the usual case: only the main profile (nanobind attribute access is costly)
            axes.append((profile.t, profile.j))
    return axes


def raw_phases(raw, total):
    """ruckig_phases from ruckig_raw and the trajectory's duration."""
    axes = []
    for ts, js in raw:
        phases = [(d, j) for d, j in zip(ts, js) if d > 0.0]
        pad = total - math.fsum(d for d, _ in phases)
        if pad > _MERGE_TOL:
            phases.append((pad, 0.0))
        axes.append(phases)
    return axes


def raw_jerk_cost(raw, total):
    """phases_jerk_cost(raw_phases(raw, ...), total) without building the phases: the same
    terms summed in the same order (the zero-jerk padding adds exact zeros)."""
    return sum(d * j * j for ts, js in raw for d, j in zip(ts, js) if d > 0.0) / total


def phases_jerk_cost(axes, total):
    """J = (1/T) integral |j|^2 dt = (1/T) sum over axes and phases of d j^2 (axes separate)."""
    return sum(d * j * j for phases in axes for d, j in phases) / total


def merge_phases(axes, total, start, tail=0.0):
    """Merge per-axis phases into common 3-axis constant-jerk segments.

    The union of all axes' breakpoints gives segments on which every axis has constant jerk;
    neighbours whose jerk is equal on every axis are merged. ``tail`` (s) appends a zero-jerk
    segment after ``total``. Returns JerkSegments integrated from the start state
    (KinematicState).
    """
    starts, jerks = [], []
    ax0, ax1, ax2 = axes
    n0, n1, n2 = len(ax0), len(ax1), len(ax2)
    i0 = i1 = i2 = 0
    inf = math.inf
    e0 = ax0[0][0] if n0 else inf
    e1 = ax1[0][0] if n1 else inf
    e2 = ax2[0][0] if n2 else inf
    last = None
    t = 0.0
    stop = total - _MERGE_TOL
    while t < stop:
        jerk = (ax0[i0][1] if i0 < n0 else 0.0, ax1[i1][1] if i1 < n1 else 0.0,
                ax2[i2][1] if i2 < n2 else 0.0)
        if jerk != last:
            starts.append(t)
            jerks.append(jerk)
            last = jerk
        t = min(e0, e1, e2, total)
        reach = t + _MERGE_TOL
        # Advance every axis whose phase ends at t (within the merge tolerance).
        while i0 < n0 and e0 <= reach:
            i0 += 1
            e0 = e0 + ax0[i0][0] if i0 < n0 else inf
        while i1 < n1 and e1 <= reach:
            i1 += 1
            e1 = e1 + ax1[i1][0] if i1 < n1 else inf
        while i2 < n2 and e2 <= reach:
            i2 += 1
            e2 = e2 + ax2[i2][0] if i2 < n2 else inf
    durations = [b - a for a, b in zip(starts, starts[1:] + [total])]
    if tail > 0.0:
        if jerks and jerks[-1] == (0.0, 0.0, 0.0):
            durations[-1] += tail
        else:
            starts.append(total)
            jerks.append((0.0, 0.0, 0.0))
            durations.append(tail)
    pos, vel, acc = [], [], []
    px, py, pz = start.position.tolist()
    vx, vy, vz = start.velocity.tolist()
    ax, ay, az = start.acceleration.tolist()
    for d, (jx, jy, jz) in zip(durations, jerks):
        pos.append((px, py, pz))
        vel.append((vx, vy, vz))
        acc.append((ax, ay, az))
        px += d * (vx + d * (ax / 2.0 + d * jx / 6.0))
        py += d * (vy + d * (ay / 2.0 + d * jy / 6.0))
        pz += d * (vz + d * (az / 2.0 + d * jz / 6.0))
        vx += d * (ax + d * jx / 2.0)
        vy += d * (ay + d * jy / 2.0)
        vz += d * (az + d * jz / 2.0)
        ax += d * jx
        ay += d * jy
        az += d * jz
    return JerkSegments(starts, durations, pos, vel, acc, jerks)


def segments_from_ruckig(trajectory, start):
    """JerkSegments of a calculated ruckig Trajectory(3) that started at ``start``."""
    return merge_phases(ruckig_phases(trajectory), trajectory.duration, start)


def _cubic_min(s0, sv, sa, sj, d):
    """Smallest value of s0 + sv t + sa t^2/2 + sj t^3/6 on [0, d] (ends and interior roots)."""
    best = min(s0, s0 + d * (sv + d * (sa / 2.0 + d * sj / 6.0)))
    roots = ()
    if abs(sj) > 1e-12:
        disc = sa * sa - 2.0 * sj * sv
        if disc >= 0.0:
            sq = math.sqrt(disc)
            roots = ((-sa + sq) / sj, (-sa - sq) / sj)
    elif abs(sa) > 1e-12:
        roots = (-sv / sa,)
    for t in roots:
        if 0.0 < t < d:
            best = min(best, s0 + t * (sv + t * (sa / 2.0 + t * sj / 6.0)))
    return best


def check_segments(segments, mass, gravity, planes=()):
    """Exact extrema along a trajectory (see the module docstring).

    planes: sequence of (point (3,), unit normal (3,)) the CoM must stay above.
    Returns (min_thrust N, max_thrust N, max_body_rate rad/s, min_clearance m), the clearance
    being the smallest signed distance of the CoM to any of the planes (NaN without planes).
    Plain floats: the arrays are a few dozen numbers, where numpy's per-call overhead would
    dominate.
    """
    n_min_all = math.inf
    n_max_all = 0.0
    max_rate = 0.0
    planes = [(tuple(float(x) for x in q), tuple(float(x) for x in n)) for q, n in planes]
    clearance = math.inf if planes else math.nan
    for d, (ax, ay, az), (jx, jy, jz), (px, py, pz), (vx, vy, vz) in zip(
            segments.duration.tolist(), segments.acceleration.tolist(),
            segments.jerk.tolist(), segments.position.tolist(), segments.velocity.tolist()):
        cx, cy, cz = ax, ay, az + gravity
        jj = jx * jx + jy * jy + jz * jz
        n0 = cx * cx + cy * cy + cz * cz
        ex, ey, ez = cx + jx * d, cy + jy * d, cz + jz * d
        n1 = ex * ex + ey * ey + ez * ez
        n_lo = min(n0, n1)
        if jj > 0.0:
            ts = -(cx * jx + cy * jy + cz * jz) / jj
            if 0.0 < ts < d:
                sx, sy, sz = cx + jx * ts, cy + jy * ts, cz + jz * ts
                n_lo = min(n_lo, sx * sx + sy * sy + sz * sz)
            # |c x j| is constant on the segment: the largest rate is at the smallest |c|.
            kx, ky, kz = cy * jz - cz * jy, cz * jx - cx * jz, cx * jy - cy * jx
            cross = math.sqrt(kx * kx + ky * ky + kz * kz)
            rate = cross / n_lo if n_lo > 0.0 else math.inf
            max_rate = max(max_rate, rate)
        n_min_all = min(n_min_all, n_lo)
        n_max_all = max(n_max_all, n0, n1)
        for (qx, qy, qz), (nx, ny, nz) in planes:
            # Signed distance along the normal is a cubic in t on the segment.
            s0 = (px - qx) * nx + (py - qy) * ny + (pz - qz) * nz
            clearance = min(clearance, _cubic_min(
                s0, vx * nx + vy * ny + vz * nz, ax * nx + ay * ny + az * nz,
                jx * nx + jy * ny + jz * nz, d))
    return (mass * math.sqrt(n_min_all), mass * math.sqrt(n_max_all), max_rate, clearance)


def wheel_clearance(segments, planes, points, gravity, yaw, t_end, step):
    """m, least signed distance of the body points (K, 3) to the planes for t in [0, t_end].

    The attitude along the trajectory follows from the flat outputs (body z along a + g e_z,
    heading ``yaw``). Sampled every ``step`` s and at every segment boundary (not exact: the
    points move by at most speed * step / 2 between samples). Samples whose CoM is farther from
    every plane than the points reach (max |point|) are not expanded: for them the CoM distance
    minus that reach, a lower bound, stands in.
    """
    if t_end <= 0.0:
        return math.inf
    n = max(2, int(math.ceil(t_end / step)) + 1)
    t_start = segments.t_start
    times = np.concatenate([np.linspace(0.0, t_end, n), t_start[t_start < t_end]])
    # segments.sample_many's arithmetic for p (all samples) and a (the expanded ones only).
    # Its clipping of the times to [0, T] changes nothing unless t_end > T (or t_start[0],
    # allowed within 1e-9 of 0, is negative); its index clipping only lifts -1 to 0.
    if t_end > segments.end_time or t_start[0] < 0.0:
        times = np.clip(times, 0.0, segments.end_time)
    index = np.searchsorted(t_start, times, side='right') - 1
    np.maximum(index, 0, out=index)
    tau = (times - t_start[index])[:, None]
    jerk = segments.jerk[index]
    a0 = segments.acceleration[index]
    p = segments.position[index] + tau * (segments.velocity[index] + tau * (
        a0 / 2.0 + tau * jerk / 6.0))
    pts = np.asarray(points, dtype=float)
    # max |point| (the same sums as np.linalg.norm(pts, axis=1))
    reach = max(math.sqrt(x * x + y * y + z * z) for x, y, z in pts.tolist())
    qs = np.array([q for q, _ in planes], dtype=float)
    ns = np.array([nrm for _, nrm in planes], dtype=float)
    qn = (qs * ns).sum(axis=1)
    com = np.einsum('mk,pk->mp', p, ns) - qn   # (M, planes)
    near = com.min(axis=1) < reach + 0.5
    far = ~near
    best = float(com[far].min()) - reach if far.any() else math.inf
    if not near.any():
        return best
    p = p[near]
    c = a0[near] + tau[near] * jerk[near]
    c[:, 2] += gravity
    z = c / np.sqrt((c * c).sum(axis=1))[:, None]   # np.linalg.norm(c, axis=1)
    z0, z1, z2 = z[:, 0], z[:, 1], z[:, 2]
    cy, sy = math.cos(yaw), math.sin(yaw)
    # y = z x (cos yaw, sin yaw, 0), normalised; x = y x z.
    y = np.empty_like(z)
    y[:, 0] = -z2 * sy
    y[:, 1] = z2 * cy
    y[:, 2] = z0 * sy - z1 * cy
    y /= np.maximum(np.sqrt((y * y).sum(axis=1)), 1e-9)[:, None]
    y0, y1, y2 = y[:, 0], y[:, 1], y[:, 2]
    x = np.empty_like(z)
    x[:, 0] = y1 * z2 - y2 * z1
    x[:, 1] = y2 * z0 - y0 * z2
    x[:, 2] = y0 * z1 - y1 * z0
    # Distance of point k to plane j: (p + x b_x + y b_y + z b_z - q_j) . n_j.
    dist = (np.einsum('mk,pk->mp', p, ns)[:, None, :] - qn
            + pts[None, :, 0:1] * (x @ ns.T)[:, None, :]
            + pts[None, :, 1:2] * (y @ ns.T)[:, None, :]
            + pts[None, :, 2:3] * (z @ ns.T)[:, None, :])
    return min(best, float(dist.min()))


class JltPlanner:
    """Plans jerk-limited trajectories with ruckig; the cheapest feasible candidate within the
    duration window of the shortest feasible one wins (module docstring)."""

    def __init__(self, config):
        if not isinstance(config, PlannerConfig):
            raise PlannerConfigError(f'config must be a PlannerConfig, got {type(config)!r}')
        self.config = config
        self._otg = Ruckig(3)
        self._input = InputParameter(3)
        self._trajectory = Trajectory(3)
        self._yaw_now = 0.0
        self._limits_key = None
        self._target_key = None
        # Candidate labels (formatting them per plan costs more than some checks).
        cfg = config
        self._labels = {(mode, speed, tau): f'{mode}/approach{speed:g}/settle{tau:g}'
                        for mode in cfg.touchdown_modes for speed in cfg.approach_speeds
                        for tau in cfg.settle_times}
        self._suffixes = {(vs, js, ds): f'/v{vs:g}/j{js:g}/T{ds:g}'
                          for vs in cfg.velocity_scales for js in cfg.jerk_scales
                          for ds in cfg.duration_scales}

    # -- public API -------------------------------------------------------------------------
    def plan_to_point(self, start, target_position, yaw=0.0):
        """Rest-to-rest (at the target) trajectory from ``start`` to target_position (3,), m."""
        target = self._target_vec(target_position, 'target_position')
        zero = np.zeros(3)
        candidates = [(f'v{vs:g}/j{js:g}/T{ds:g}', target, zero, zero, vs, js, ds, 0.0,
                       (target, zero, zero))
                      for vs in self.config.velocity_scales
                      for js in self.config.jerk_scales
                      for ds in self.config.duration_scales]
        return self._choose(start, candidates, np.full(3, math.nan), (), self._yaw(yaw))

    def plan_landing(self, start, touchdown_point, slope_angle=0.0, slope_heading=0.0,
                     yaw=0.0, floor_height=None, preferred_duration=None, family=None):
        """Landing trajectory to the touchdown point (3,) on a slope (angle, heading in rad).

        The terrain is taken as SPEC section 2 describes it, a flat area and a slope: the CoM
        must stay ``touchdown_height`` above the landing plane and, if floor_height (m) is
        given, above the horizontal ground at that height (the flat area the slope rises from).
        preferred_duration (s, a replan: the time left of the plan in force): every candidate
        family also gets a variant stretched to that total duration, and the selection window
        starts at max(shortest feasible duration, preferred_duration) instead of the shortest
        feasible one, so a replan keeps the touchdown time of the plan it replaces when it can.
        family (a Plan.family): only that candidate family's duration variants are considered
        (a replan keeps the terminal state and the limits of the plan it replaces).
        """
        point = self._target_vec(touchdown_point, 'touchdown_point')
        if not (math.isfinite(slope_angle) and 0.0 <= slope_angle <= math.radians(45.0)):
            raise PlanningInputError(f'slope_angle must be in [0, {math.radians(45.0):.4f}] '
                                     f'rad, got {slope_angle!r}')
        if not math.isfinite(slope_heading):
            raise PlanningInputError(f'slope_heading must be finite, got {slope_heading!r}')
        cfg = self.config
        n = flatness.slope_normal(slope_angle, slope_heading)
        nx, ny, nz = n.tolist()
        h = cfg.touchdown_height
        px, py, pz = point.tolist()
        tpx, tpy, tpz = px + h * nx, py + h * ny, pz + h * nz  # point + h n
        target_p = np.array((tpx, tpy, tpz))
        targets = []
        # Element-wise on floats, the same operations as on the (3,) arrays.
        for mode in cfg.touchdown_modes:
            target_a = flatness.touchdown_acceleration(n, cfg.gravity, mode)
            tax, tay, taz = target_a.tolist()
            for speed in cfg.approach_speeds:
                vtx, vty, vtz = -speed * nx, -speed * ny, -speed * nz  # v_t = -speed n
                v_t = np.array((vtx, vty, vtz))
                for tau in cfg.settle_times:
                    # p_pre = target_p - v_t tau + a_t tau^2 / 2, v_pre = v_t - a_t tau
                    p_pre = np.array((tpx - vtx * tau + 0.5 * tax * tau * tau,
                                      tpy - vty * tau + 0.5 * tay * tau * tau,
                                      tpz - vtz * tau + 0.5 * taz * tau * tau))
                    v_pre = np.array((vtx - tax * tau, vty - tay * tau, vtz - taz * tau))
                    targets.append((self._labels[(mode, speed, tau)], p_pre, v_pre,
                                    target_a, tau, (target_p, v_t, target_a)))
        # Grouped by limit scalings: ruckig's limits are set once per group.
        suffix = self._suffixes
        pref = self._preferred(preferred_duration)
        candidates = [(label + suffix[(vs, js, ds)], p_pre, v_pre, a_t, vs, js, ds, tau, final)
                      for vs in cfg.velocity_scales for js in cfg.jerk_scales
                      for label, p_pre, v_pre, a_t, tau, final in targets
                      for ds in cfg.duration_scales]
        if pref is not None:  # ds < 0: stretched to the total duration -ds (see _generate)
            candidates += [(label + f'/v{vs:g}/j{js:g}/Tpref', p_pre, v_pre, a_t, vs, js, -pref,
                            tau, final)
                           for vs in cfg.velocity_scales for js in cfg.jerk_scales
                           for label, p_pre, v_pre, a_t, tau, final in targets]
        if family:
            candidates = [c for c in candidates if c[0].rsplit('/T', 1)[0] == family]
            if not candidates:
                raise PlanningInputError(f'family {family!r} is not a candidate family')
        planes = [(point, n)]
        if floor_height is not None:
            if not math.isfinite(floor_height) or floor_height > point[2] + 1e-9:
                raise PlanningInputError(f'floor_height must be finite and not above the '
                                         f'touchdown point ({point[2]:.3f} m), got '
                                         f'{floor_height!r}')
            planes.append((np.array([0.0, 0.0, floor_height]), flatness.E_Z))
        return self._choose(start, candidates, point, planes, self._yaw(yaw), pref)

    # -- internals --------------------------------------------------------------------------
    @staticmethod
    def _preferred(value):
        if value is None:
            return None
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
            raise PlanningInputError(f'preferred_duration must be finite and > 0 s, got '
                                     f'{value!r}')
        return float(value)

    @staticmethod
    def _target_vec(value, name):
        arr = np.array(value, dtype=float).reshape(-1)
        if arr.shape != (3,) or not np.all(np.isfinite(arr)):
            raise PlanningInputError(f'{name} must be 3 finite numbers, got {value!r}')
        return arr

    @staticmethod
    def _yaw(yaw):
        if not math.isfinite(yaw):
            raise PlanningInputError(f'yaw must be finite, got {yaw!r}')
        return float(yaw)

    def _set_start(self, start):
        inp = self._input
        inp.current_position = start.position.tolist()
        inp.current_velocity = start.velocity.tolist()
        inp.current_acceleration = start.acceleration.tolist()
        inp.max_acceleration = list(self.config.max_acceleration)
        inp.min_acceleration = list(self.config.min_acceleration)
        self._limits_key = None
        self._target_key = None

    def _calculate(self, p, v, a, vs, js, min_duration):
        """ruckig from the start set by _set_start; (trajectory, '') or (None, reason)."""
        cfg = self.config
        inp = self._input
        # A stretched variant follows its time-optimal base: the same target arrays (the key is
        # by identity, the arrays live as long as the candidate list, one _generate call).
        target_key = (id(p), id(v), id(a))
        if self._target_key != target_key:
            inp.target_position = p.tolist()
            inp.target_velocity = v.tolist()
            inp.target_acceleration = a.tolist()
            self._target_key = target_key
        if self._limits_key != (vs, js):  # candidates come grouped by their limit scalings
            inp.max_velocity = [vs * x for x in cfg.max_velocity]
            inp.min_velocity = [vs * x for x in cfg.min_velocity]
            inp.max_jerk = [js * x for x in cfg.max_jerk]
            self._limits_key = (vs, js)
        inp.minimum_duration = min_duration
        try:
            result = self._otg.calculate(inp, self._trajectory)
        except (RuckigError, RuntimeError) as exc:  # e.g. a target that must overshoot a limit
            return None, 'ruckig: ' + ' '.join(str(exc).replace('[ruckig]', '').split())
        if result not in (Result.Working, Result.Finished):
            return None, f'ruckig: {result.name}'
        return self._trajectory, ''

    def _target_within_limits(self, v, a, vs):
        cfg = self.config
        for axis in range(3):
            va, aa = float(v[axis]), float(a[axis])
            if not (vs * cfg.min_velocity[axis] <= va <= vs * cfg.max_velocity[axis]):
                return f'target velocity {va:.3f} m/s on axis {"xyz"[axis]} outside limits'
            if not (cfg.min_acceleration[axis] <= aa <= cfg.max_acceleration[axis]):
                return (f'target acceleration {aa:.3f} m/s^2 on axis {"xyz"[axis]} outside '
                        'limits')
        return ''

    def _generate(self, start, candidates):
        """ruckig for every candidate.

        Returns [(label, why, raw, ruckig duration, tail, cost, final target)], raw (ruckig_raw)
        None when ruckig gave no trajectory (why says so).
        """
        out = []
        append = out.append
        base = {}
        limits = {}
        self._set_start(start)
        calculate = self._calculate
        nan = math.nan
        for label, p, v, a, vs, js, ds, tail, final in candidates:
            lkey = (id(v), id(a), vs)  # the arrays outlive this call: identity is a safe key
            why = limits.get(lkey)
            if why is None:
                why = limits[lkey] = self._target_within_limits(v, a, vs)
            if why:
                append((label, why, None, nan, tail, nan, final))
                continue
            key = (p.tobytes(), v.tobytes(), a.tobytes(), vs, js)
            known = base.get(key)
            if known is None:  # the time-optimal duration, shared by the stretched variants
                traj, why = calculate(p, v, a, vs, js, None)
                known = base[key] = (why, None, None) if traj is None else (
                    why, traj.duration, ruckig_raw(traj))
            why, t_opt, raw = known
            if raw is not None and ds < 0.0:  # stretched to a total duration of -ds s
                if -ds - tail > t_opt + _MERGE_TOL:
                    traj, why = calculate(p, v, a, vs, js, -ds - tail)
                    if traj is None:
                        raw = t_opt = None
                    else:
                        raw, t_opt = ruckig_raw(traj), traj.duration
                else:
                    raw = None
                    why = 'the time-optimal duration is already longer than the preferred one'
            elif raw is not None and ds > 1.0:
                traj, why = calculate(p, v, a, vs, js, ds * t_opt)
                if traj is None:
                    raw = t_opt = None
                else:
                    raw, t_opt = ruckig_raw(traj), traj.duration
            if raw is not None and t_opt < _MERGE_TOL:
                raw, why = None, 'already at the target state (zero-length trajectory)'
            if raw is None:
                append((label, why, None, nan, tail, nan, final))
                continue
            # The zero-jerk tail adds time but no jerk to the cost.
            append((label, '', raw, t_opt, tail, raw_jerk_cost(raw, t_opt + tail), final))
        return out

    def _check(self, start, label, raw, duration, tail, cost, planes):
        cfg = self.config
        segments = merge_phases(raw_phases(raw, duration), duration, start, tail)
        duration = segments.end_time
        f_lo, f_hi, rate, clearance = check_segments(segments, cfg.mass, cfg.gravity, planes)
        failures = []
        if f_lo < cfg.min_thrust - 1e-9:
            failures.append(f'thrust {f_lo:.1f} N < f_min {cfg.min_thrust:.1f} N')
        if f_hi > cfg.max_thrust + 1e-9:
            failures.append(f'thrust {f_hi:.1f} N > f_max {cfg.max_thrust:.1f} N')
        if rate > cfg.max_body_rate + 1e-9:
            failures.append(f'body rate {rate:.2f} rad/s > omega_max {cfg.max_body_rate:.2f}')
        if duration > cfg.max_duration:
            failures.append(f'duration {duration:.1f} s > max_duration '
                            f'{cfg.max_duration:.1f} s')
        if planes and clearance < cfg.touchdown_height - cfg.clearance_tolerance:
            failures.append(f'clearance {clearance:.3f} m below ride height '
                            f'{cfg.touchdown_height:.3f} m')
        if planes and not failures:
            wheel = wheel_clearance(segments, planes, cfg.contact_points, cfg.gravity,
                                    self._yaw_now, segments.end_time - tail,
                                    cfg.clearance_step)
            if wheel < cfg.wheel_clearance:
                failures.append(f'wheel clearance {wheel:.3f} m < {cfg.wheel_clearance:.3f} m '
                                'before the settle segment')
        report = CandidateReport(label, not failures, '; '.join(failures) or 'ok',
                                 duration, cost, f_lo, f_hi, rate, clearance, True)
        return report, segments

    def _choose(self, start, candidates, touchdown, planes, yaw, preferred=None):
        if not isinstance(start, KinematicState):
            raise PlanningInputError(f'start must be a KinematicState, got {type(start)!r}')
        cfg = self.config
        self._yaw_now = yaw
        generated = self._generate(start, candidates)
        reports = [None] * len(generated)
        checked = {}

        def check(i):
            """The exact checks of candidate i, run once (report, segments)."""
            if i not in checked:
                label, _, phases, duration, tail, cost, _ = generated[i]
                checked[i] = self._check(start, label, phases, duration, tail, cost, planes)
                reports[i] = checked[i][0]
            return checked[i]

        valid = [i for i, g in enumerate(generated) if g[2] is not None]
        for i, g in enumerate(generated):
            if g[2] is None:
                reports[i] = CandidateReport._quick(g[0], False, g[1], checked=True)
        # 1. The preferred duration: the shortest feasible one (candidates in order of duration).
        t_min = None
        for i in sorted(valid, key=lambda i: (generated[i][3] + generated[i][4], i)):
            if check(i)[0].feasible:
                t_min = generated[i][3] + generated[i][4]
                break
        # 2. The jerk cost ranks the candidates of comparable duration: the cheapest feasible
        # one no longer than t_ref (1 + duration_window) wins, t_ref the shortest feasible
        # duration or, for a replan, the preferred one if that is longer.
        best = None
        if t_min is not None:
            t_ref = t_min if preferred is None else max(t_min, preferred)
            lower = t_ref - _MERGE_TOL if preferred is not None else 0.0
            limit = t_ref * (1.0 + cfg.duration_window) + _MERGE_TOL
            for low in ((lower, 0.0) if lower > 0.0 else (0.0,)):
                window = [i for i in valid if low <= generated[i][3] + generated[i][4] <= limit]
                for i in sorted(window, key=lambda i: (generated[i][5], i)):
                    report, segments = check(i)
                    if report.feasible:
                        best = (report, segments, generated[i][6])
                        break
                if best is not None:
                    break
        if cfg.check_all_candidates:
            for i in valid:
                check(i)
        for i in valid:
            if reports[i] is None:
                label, _, _, duration, tail, cost, _ = generated[i]
                reports[i] = CandidateReport._quick(label, False, _NOT_CHECKED, duration + tail,
                                                    cost, checked=False)
        reports = tuple(reports)
        if best is None:
            # Name the candidate that came closest (fewest failed checks, then cheapest).
            ranked = sorted((r for r in reports), key=lambda r: (
                not math.isfinite(r.jerk_cost), r.reason.count(';'),
                r.jerk_cost if math.isfinite(r.jerk_cost) else 0.0))
            first = ranked[0]
            p, v, a = generated[0][6]
            return Plan(False, f'no feasible candidate of {len(reports)}; closest '
                        f'{first.label}: {first.reason}', None, math.nan, math.nan,
                        False, False, first.min_thrust, first.max_thrust, first.max_body_rate,
                        p, v, a, touchdown, math.nan, yaw, len(reports), reports)
        report, segments, (p, v, a) = best
        z_end = flatness.thrust_vector(a, cfg.gravity)
        _, pitch = flatness.roll_pitch_from_z(z_end / np.linalg.norm(z_end), yaw)
        return Plan(True, f'won {report.label} of {len(reports)} candidates '
                    f'(J={report.jerk_cost:.3g} m^2/s^6, T={report.duration:.2f} s, '
                    f'shortest feasible T={t_min:.2f} s)',
                    segments, report.duration, report.jerk_cost, True, True,
                    report.min_thrust, report.max_thrust, report.max_body_rate,
                    p.copy(), v.copy(), a.copy(), touchdown, pitch, yaw, len(reports), reports,
                    report.label)


def planner_config_for(params, **overrides):
    """PlannerConfig with the mass, gravity, thrust bounds and touchdown geometry of PlantParams:
    f_max = 80 % of the rotors' out-of-ground-effect maximum (attitude control margin), f_min =
    30 % of the weight, the CoM height and wheel bottoms at first contact."""
    values = dict(mass=params.mass, gravity=params.gravity,
                  min_thrust=0.3 * params.mass * params.gravity,
                  max_thrust=0.8 * 4.0 * params.c_T * params.max_rotor_speed ** 2,
                  touchdown_height=geometry.contact_height(params),
                  contact_points=tuple(map(tuple, geometry.wheel_contact_points(params).tolist())))
    values.update(overrides)
    return PlannerConfig(**values)
