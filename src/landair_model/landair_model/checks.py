"""Input checks shared by the cores that take values from outside (mission goals, commands).
Pure: no rclpy."""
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
