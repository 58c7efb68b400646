"""Typed exceptions of the FSM core. Pure: no rclpy.

Every message names the bad field or parameter and, where there is one, the allowed range.
"""


class FsmError(Exception):
    """Base class of every error the FSM core raises on purpose."""


class ConfigError(FsmError, ValueError):
    """A configuration parameter is out of range, of the wrong type or inconsistent."""


class InputError(FsmError, ValueError):
    """A tick input (plant state, servo feedback, time) is malformed: wrong shape, NaN, ..."""


class TransitionError(FsmError):
    """The machine was asked for a transition its table does not declare."""

    def __init__(self, source, target, declared):
        names = ', '.join(sorted(m.name for m in declared)) or 'none'
        super().__init__(f'undeclared transition {source.name} -> {target.name} '
                         f'(declared from {source.name}: {names})')
        self.source = source
        self.target = target


class SequencerError(FsmError):
    """The transform sequencer was used out of order (e.g. started while running)."""


class GoalRefused(FsmError):
    """A mission goal is invalid or not allowed now. ``field`` names the culprit."""

    def __init__(self, field, reason):
        super().__init__(f'{field}: {reason}')
        self.field = field
        self.reason = reason
