"""Staged land detector from wheel contact, suspension compression and vertical speed. Pure.

Modelled on PX4's land detector: each stage is a condition with a dwell time to enter and a
(release) dwell time to leave, so a bouncing wheel or a noisy speed does not flip the verdict.
Stages, from the air down:

- AIRBORNE: no wheel has been in contact for ``land_release_time``.
- GROUND_CONTACT: some wheel touched for ``land_contact_time``.
- MAYBE_LANDED: at least ``land_min_wheels`` wheels in contact (3 by default: on 30 deg a
  robot that turned during its touchdown may rest with its uphill wheel unloaded, the strut
  at full extension; the rate and speed rules below still exclude one that tips), the four
  suspensions compressed by at least ``land_min_stroke`` on average (weight on the wheels, not
  a grazing touch; on a slope the load transfer may top out an uphill strut while its tire
  still carries load, so the rule is on the mean, not on every corner), |vertical speed| at most
  ``land_max_vertical_speed`` and (when the body rate is given) the roll/pitch rate
  sqrt(p^2 + q^2) at most ``land_max_rotation_rate`` (PX4's LNDMC_ROT_MAX: a robot still
  rotating onto its last axle, or over it, has not landed), all for ``land_maybe_time``.
- LANDED: MAYBE_LANDED held for ``land_confirm_time``.

Thrust is deliberately not an input: a thrust heuristic confuses a hover in ground effect with a
touchdown. The takeoff threshold of SPEC section 1 (``takeoff_height``, 0.5 m) is reported
alongside as ``above_takeoff_height``.

The first sample initialises every stage from its instantaneous condition (a robot that starts
parked is LANDED at once, one that starts in the air is AIRBORNE at once); dwell times apply to
every later change. Time is an argument; nothing here reads a clock.
"""
import dataclasses
import enum
import math

import numpy as np

from landair_fsm.config import TIME_EPS
from landair_fsm.errors import InputError


class LandStage(enum.IntEnum):
    AIRBORNE = 0
    GROUND_CONTACT = 1
    MAYBE_LANDED = 2
    LANDED = 3


class Hysteresis:
    """A boolean that follows a condition only after it held for a dwell time.

    ``set_time`` (s) is the dwell to switch to True, ``clear_time`` (s) to switch to False.
    """

    def __init__(self, initial, set_time, clear_time):
        if set_time < 0.0 or clear_time < 0.0:
            raise ValueError(f'dwell times must be >= 0 s, got set_time={set_time}, '
                             f'clear_time={clear_time}')
        self.state = bool(initial)
        self.set_time = float(set_time)
        self.clear_time = float(clear_time)
        self._since = None  # time the condition started to differ from the state

    def update(self, now, condition):
        condition = bool(condition)
        if condition == self.state:
            self._since = None
            return self.state
        if self._since is None:
            self._since = now
        dwell = self.set_time if condition else self.clear_time
        if now - self._since >= dwell - TIME_EPS:
            self.state = condition
            self._since = None
        return self.state


@dataclasses.dataclass(frozen=True)
class LandReport:
    """Verdict of one update. ``stage`` is the deepest stage reached; flags for convenience."""
    stage: LandStage
    landed: bool
    ground_contact: bool
    above_takeoff_height: bool
    wheels_in_contact: int


def _vector(name, value, n, dtype=float):
    arr = np.asarray(value, dtype=dtype)
    if arr.shape != (n,):
        raise InputError(f'{name} must have shape ({n},), got {arr.shape}')
    # math.isfinite on the elements: np.all(np.isfinite(arr)) without numpy's per-call overhead.
    if dtype is float and not all(map(math.isfinite, arr.tolist())):
        raise InputError(f'{name} must be finite, got {arr.tolist()}')
    return arr


def _scalar(name, value):
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise InputError(f'{name} must be a number, got {value!r}') from None
    if not math.isfinite(value):
        raise InputError(f'{name} must be finite, got {value!r}')
    return value


class LandDetector:
    """Staged, hysteretic land detector (see module docstring)."""

    def __init__(self, config):
        self.config = config
        self._last_now = None
        self._contact = None
        self._maybe = None
        self._landed = None

    def update(self, now, wheel_contact, suspension_stroke, vertical_speed, height_above_ground,
               body_rate=None):
        """One sample at simulation time ``now`` (s).

        wheel_contact (4,) bool FL, FR, RL, RR; suspension_stroke (4,) m, + = compressed;
        vertical_speed m/s (odom z); height_above_ground m (centre of mass); body_rate (3,)
        rad/s body p, q, r or None (then the rotation-rate condition is not applied). Returns
        LandReport.
        """
        cfg = self.config
        now = _scalar('now', now)
        if self._last_now is not None and now < self._last_now:
            raise InputError(f'now = {now:.9f} s is before the previous sample '
                             f'({self._last_now:.9f} s); time must not go backwards')
        # Validated as arrays, then read as Python bools and floats: the same comparisons as
        # numpy's any/all, without its per-call overhead (this runs every control step).
        contact = _vector('wheel_contact', wheel_contact, 4, dtype=bool).tolist()
        stroke = _vector('suspension_stroke', suspension_stroke, 4).tolist()
        vz = _scalar('vertical_speed', vertical_speed)
        height = _scalar('height_above_ground', height_above_ground)
        rate_ok = True
        if body_rate is not None:
            p, q, _ = _vector('body_rate', body_rate, 3).tolist()
            rate_ok = math.sqrt(p * p + q * q) <= cfg.land_max_rotation_rate

        wheels = sum(contact)
        settled = (wheels >= cfg.land_min_wheels and sum(stroke) >= 4.0 * cfg.land_min_stroke
                   and abs(vz) <= cfg.land_max_vertical_speed and rate_ok)
        return self._staged(now, any(contact), settled, height > cfg.takeoff_height, wheels)

    def _staged(self, now, any_contact, settled, above_takeoff_height, wheels_in_contact):
        """The second half of update: one sample's conditions through the stages' hysteresis
        to the LandReport."""
        cfg = self.config
        if self._last_now is None:
            self._contact = Hysteresis(any_contact, cfg.land_contact_time, cfg.land_release_time)
            self._maybe = Hysteresis(settled, cfg.land_maybe_time, cfg.land_release_time)
            self._landed = Hysteresis(settled, cfg.land_confirm_time, cfg.land_release_time)
        self._last_now = now
        ground = self._contact.update(now, any_contact)
        maybe = self._maybe.update(now, settled and ground)
        landed = self._landed.update(now, maybe)
        if landed:
            stage = LandStage.LANDED
        elif maybe:
            stage = LandStage.MAYBE_LANDED
        elif ground:
            stage = LandStage.GROUND_CONTACT
        else:
            stage = LandStage.AIRBORNE
        return LandReport(stage=stage, landed=landed, ground_contact=ground,
                          above_takeoff_height=above_takeoff_height,
                          wheels_in_contact=wheels_in_contact)
