"""Input checks shared by the cores that take values from outside (mission goals, commands) and
by their configuration dataclasses. Pure: no rclpy."""
import math


def finite_number(field, value, error):
    """float(value) if it is a finite number, else ``error(field, reason)`` raised: ``error`` is
    the caller's exception class taking (field, reason), e.g. GoalRefused or CommandRejected."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise error(field, f'not a number ({value!r})') from None
    if not math.isfinite(value):
        raise error(field, f'not finite ({value})')
    return value


def positive_fields(obj, names, error):
    """Check that each attribute of obj named in names is a finite number > 0 (a bool is not);
    else raise ``error(message)`` naming it, the config's own exception class."""
    for name in names:
        v = getattr(obj, name)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                math.isfinite(v) and v > 0.0):
            raise error(f'{name} must be a finite number > 0, got {v!r}')


def fields_in_ranges(obj, ranges, error):
    """Check that each attribute of obj named in ranges ((name, lo, hi, unit), ...) is a finite
    number in [lo, hi]; else raise ``error(message)`` naming it, the range and the unit."""
    for name, lo, hi, unit in ranges:
        v = getattr(obj, name)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and lo <= v <= hi):
            raise error(f'{name} must be in [{lo:g}, {hi:g}]{" " + unit if unit else ""}, '
                        f'got {v!r}')
