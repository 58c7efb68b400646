"""Piecewise-constant-jerk trajectories: the representation the planner publishes and the
controller samples (landair_msgs/JerkSegment semantics). Pure: no rclpy.

Segment i covers [t_start[i], t_start[i] + duration[i]) (s, relative to the trajectory's start) and
on it, with tau = t - t_start[i]:

    p(t) = p0 + v0 tau + a0 tau^2 / 2 + j tau^3 / 6,  v = v0 + a0 tau + j tau^2 / 2,
    a = a0 + j tau,  jerk = j.

Outside the covered interval ``sample`` does not extrapolate: before 0 it returns the initial
state, from the end on the final state (p(T), v(T), a(T)), always with zero jerk. A consumer that
wants to continue a non-zero final velocity (the landing approach) does so itself.
"""
from bisect import bisect_right
from dataclasses import dataclass

import numpy as np

# Relative tolerance of the contiguity check (segment i ends where i + 1 starts).
_CONTIGUITY_TOL = 1e-9


class SegmentError(ValueError):
    """Malformed segment arrays (shape, finiteness, ordering)."""


def _frozen(array, shape, name):
    out = np.array(array, dtype=float)
    if out.shape != shape:
        raise SegmentError(f'{name} must have shape {shape}, got {out.shape}')
    if not np.isfinite(out).all():
        raise SegmentError(f'{name} must be finite')
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class JerkSegments:
    """N contiguous constant-jerk segments of a 3-axis trajectory (odom frame).

    Attributes (read-only arrays):
        t_start: (N,) s, start of each segment relative to the trajectory start (t_start[0] = 0).
        duration: (N,) s, > 0.
        position, velocity, acceleration: (N, 3) state at each segment start, m, m/s, m/s^2.
        jerk: (N, 3) m/s^3, constant on the segment.
    """

    t_start: np.ndarray
    duration: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray

    def __post_init__(self):
        t_start = np.asarray(self.t_start, dtype=float).reshape(-1)
        n = t_start.shape[0]
        if n == 0:
            raise SegmentError('segments: at least one segment is required')
        object.__setattr__(self, 't_start', _frozen(t_start, (n,), 't_start'))
        object.__setattr__(self, 'duration', _frozen(self.duration, (n,), 'duration'))
        for name in ('position', 'velocity', 'acceleration', 'jerk'):
            object.__setattr__(self, name, _frozen(getattr(self, name), (n, 3), name))
        if (self.duration <= 0.0).any():
            raise SegmentError('duration: every segment must last > 0 s')
        if abs(self.t_start[0]) > _CONTIGUITY_TOL:
            raise SegmentError(f't_start[0] must be 0, got {self.t_start[0]}')
        ends = self.t_start + self.duration
        gap = np.abs(ends[:-1] - self.t_start[1:])
        if (gap > _CONTIGUITY_TOL * max(1.0, float(ends[-1]))).any():
            raise SegmentError('t_start: segments must be contiguous (each starts where the '
                               'previous one ends)')

    def __len__(self):
        return self.t_start.shape[0]

    @property
    def end_time(self):
        """s, total duration T."""
        return float(self.t_start[-1] + self.duration[-1])

    def final_state(self):
        """(p, v, a) at t = T, each (3,)."""
        return _evaluate(self, len(self) - 1, self.duration[-1])[:3]

    def jerk_cost(self):
        """m^2/s^6, J = (1/T) integral of |j(t)|^2 dt, exact for piecewise-constant jerk."""
        return float(np.sum(self.duration * np.sum(self.jerk ** 2, axis=1)) / self.end_time)

    def boundary_times(self):
        """(N + 1,) s, segment start times and the end time."""
        return np.append(self.t_start, self.end_time)


def _evaluate(segments, index, tau):
    p0 = segments.position[index]
    v0 = segments.velocity[index]
    a0 = segments.acceleration[index]
    j = segments.jerk[index]
    p = p0 + tau * (v0 + tau * (a0 / 2.0 + tau * j / 6.0))
    v = v0 + tau * (a0 + tau * j / 2.0)
    a = a0 + tau * j
    return p, v, a, j


def _rows(segments):
    """The segments as Python floats, built once per JerkSegments and kept on it (the arrays are
    read-only): (t_start list, end_time, rows of (p0, v0, a0, j) tuples, final (p, v, a))."""
    rows = segments.__dict__.get('_float_rows')
    if rows is None:
        rows = (segments.t_start.tolist(), segments.end_time,
                tuple(zip(map(tuple, segments.position.tolist()),
                          map(tuple, segments.velocity.tolist()),
                          map(tuple, segments.acceleration.tolist()),
                          map(tuple, segments.jerk.tolist()))),
                tuple(tuple(x.tolist()) for x in segments.final_state()))
        object.__setattr__(segments, '_float_rows', rows)
    return rows


def _evaluate_floats(row, tau):
    # The same operations, in the same order, as _evaluate on numpy arrays: identical results.
    (p0x, p0y, p0z), (v0x, v0y, v0z), (a0x, a0y, a0z), j = row
    jx, jy, jz = j
    p = (p0x + tau * (v0x + tau * (a0x / 2.0 + tau * jx / 6.0)),
         p0y + tau * (v0y + tau * (a0y / 2.0 + tau * jy / 6.0)),
         p0z + tau * (v0z + tau * (a0z / 2.0 + tau * jz / 6.0)))
    v = (v0x + tau * (a0x + tau * jx / 2.0),
         v0y + tau * (a0y + tau * jy / 2.0),
         v0z + tau * (a0z + tau * jz / 2.0))
    a = (a0x + tau * jx, a0y + tau * jy, a0z + tau * jz)
    return p, v, a, j


_ZERO3 = (0.0, 0.0, 0.0)


def sample_floats(segments, t):
    """``sample`` with tuples of Python floats instead of arrays (the controller's per-tick
    path: no array is allocated). Same values, bit for bit."""
    t = float(t)
    if not (t - t == 0.0):
        raise SegmentError(f't must be finite, got {t}')
    t_start, end_time, rows, final = _rows(segments)
    if t <= 0.0:
        p0, v0, a0, _ = rows[0]
        return p0, v0, a0, _ZERO3
    if t >= end_time:
        p, v, a = final
        return p, v, a, _ZERO3
    index = bisect_right(t_start, t) - 1
    return _evaluate_floats(rows[index], t - t_start[index])


def end_floats(segments):
    """(end_time s, (p, v, a) at the end as tuples of floats), cached like sample_floats."""
    rows = _rows(segments)
    return rows[1], rows[3]


def sample(segments, t):
    """State of the trajectory at time t (s from its start).

    Returns (p, v, a, j), each (3,): m, m/s, m/s^2, m/s^3. Before 0 the initial state and after
    the end the final state are returned, both with zero jerk (no extrapolation).
    """
    return tuple(np.array(x) for x in sample_floats(segments, t))


def sample_many(segments, times):
    """Vectorised ``sample`` for times (M,): returns p, v, a, j each (M, 3)."""
    times = np.asarray(times, dtype=float).reshape(-1)
    if not np.all(np.isfinite(times)):
        raise SegmentError('times must be finite')
    t_end = segments.end_time
    clipped = np.clip(times, 0.0, t_end)
    index = np.clip(np.searchsorted(segments.t_start, clipped, side='right') - 1, 0,
                    len(segments) - 1)
    tau = (clipped - segments.t_start[index])[:, None]
    p0 = segments.position[index]
    v0 = segments.velocity[index]
    a0 = segments.acceleration[index]
    j = segments.jerk[index].copy()
    p = p0 + tau * (v0 + tau * (a0 / 2.0 + tau * j / 6.0))
    v = v0 + tau * (a0 + tau * j / 2.0)
    a = a0 + tau * j
    outside = (times <= 0.0) | (times >= t_end)
    j[outside] = 0.0
    return p, v, a, j


def from_phases(p0, v0, a0, durations, jerks):
    """Build segments by integrating constant-jerk phases from an initial state.

    p0, v0, a0: (3,) initial state; durations: (N,) s (zero-length phases are dropped);
    jerks: (N, 3) m/s^3. Used by tests and for hand-made profiles.
    """
    durations = np.asarray(durations, dtype=float).reshape(-1)
    jerks = np.asarray(jerks, dtype=float).reshape(-1, 3)
    if jerks.shape[0] != durations.shape[0]:
        raise SegmentError('jerks must have one row per duration')
    keep = durations > 0.0
    durations, jerks = durations[keep], jerks[keep]
    n = durations.shape[0]
    pos, vel, acc = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))
    p, v, a = (np.asarray(x, dtype=float).copy() for x in (p0, v0, a0))
    for i in range(n):
        pos[i], vel[i], acc[i] = p, v, a
        d, j = durations[i], jerks[i]
        p = p + d * (v + d * (a / 2.0 + d * j / 6.0))
        v = v + d * (a + d * j / 2.0)
        a = a + d * j
    t_start = np.concatenate(([0.0], np.cumsum(durations)[:-1]))
    return JerkSegments(t_start, durations, pos, vel, acc, jerks)
