"""What a node offers, declared once: its topics (``Topic``) next to its parameters (``Param``),
and the ``--help`` text generated from both (pure: no rclpy import; the QoS profiles and message
classes are only read).

Each node module lists ``TOPICS``, a tuple of ``Topic`` entries naming every topic it publishes
or subscribes to (and the action it serves) with the message type and the QoS profile of
landair_common.qos it uses; tests/test_node_help.py builds every node and checks the endpoints
it really creates are exactly the ones listed. ``help_text`` turns the node's docstring, its
``Param`` table and ``TOPICS`` into the text ``--help`` prints (landair_common.node_main).
"""
import dataclasses
import re

from landair_common import topics
from landair_common.params_ros import interval_text

DIRECTIONS = ('publishes', 'subscribes', 'action server', 'action client', 'service server')
# A trailing ", <unit>" of a parameter description: short, no word of more than four letters
# (", Hz", ", m", ", N m", ", rad/s", ", m/s^2", ", deg"), so ", built-in" is no unit.
_UNIT_RE = re.compile(r',\s*([A-Za-z0-9/^*.\-]{1,8}(?: [A-Za-z0-9/^*.\-]{1,8})?)\s*$')
_HELP_FLAGS = ('-h', '--help')


@dataclasses.dataclass(frozen=True)
class Topic:
    """One endpoint of a node. direction: one of DIRECTIONS; name: the topic (or action) name;
    msg_type: the message (or action) class; qos: a QoSProfile (None: rclpy's default for an
    action, whose services and topics it sets up); description: what flows there."""
    direction: str
    name: str
    msg_type: type
    qos: object
    description: str

    def __post_init__(self):
        if self.direction not in DIRECTIONS:
            raise ValueError(f'Topic {self.name}: direction {self.direction!r} is not one of '
                             f'{", ".join(DIRECTIONS)}')

    @property
    def type_name(self):
        """``pkg/msg/Name`` (or ``pkg/action/Name``) of msg_type."""
        module = self.msg_type.__module__.split('.')
        return f'{module[0]}/{module[1].lstrip("_")}/{self.msg_type.__name__}'


def sim_time_topics():
    """The endpoints every StackNode on simulation time and in the lockstep has besides its
    own: rclpy's /clock subscription (use_sim_time) and StackNode.start_answering's lockstep
    counters on /diagnostics."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rosgraph_msgs.msg import Clock

    from landair_common import qos, topics
    return (Topic('subscribes', topics.CLOCK, Clock, qos.SIM_TIME,
                  "simulation time (rclpy's time source, use_sim_time)"),
            Topic('publishes', topics.DIAGNOSTICS, DiagnosticArray, qos.EVENTS,
                  'lockstep counters (foreign or stale states), only when they change'))


def qos_text(profile):
    """'reliable, transient_local, keep_last 100' for a QoSProfile (None: 'action defaults')."""
    if profile is None:
        return 'action defaults'
    history = profile.history.name.lower()
    if history == 'keep_last':
        history = f'keep_last {profile.depth}'
    return f'{profile.reliability.name.lower()}, {profile.durability.name.lower()}, {history}'


def unit_of(param):
    """The unit of a Param: its description's trailing ', <unit>' (see _UNIT_RE), 's (wall)' /
    's (sim)' / 's' for a description in wall / simulated seconds, 'choice' for a parameter with
    choices, '-' otherwise (a flag, a path, a count, a ratio)."""
    text = param.description
    match = _UNIT_RE.search(text)
    if match and not any(len(w) > 4 for w in re.findall(r'[A-Za-z]+', match.group(1))):
        return match.group(1)
    for words, unit in (('wall seconds', 's (wall)'), ('simulated seconds', 's (sim)'),
                        ('simulation seconds', 's (sim)'), ('seconds', 's')):
        if words in text:
            return unit
    return 'choice' if param.choices else '-'


def range_text(param):
    """'[lo, hi]', 'one of: a, b' or '-' of a Param."""
    if param.choices is not None:
        return 'one of: ' + ', '.join(map(str, param.choices))
    if param.min is not None or param.max is not None:
        return interval_text(param.min, param.max)
    return '-'


def _type_name(default):
    if isinstance(default, bool):
        return 'bool'
    if isinstance(default, (list, tuple)):
        inner = type(default[0]).__name__ if default else 'str'
        return f'{inner}[]'
    return type(default).__name__


def wants_help(args):
    """True when the user arguments (before any --ros-args) ask for help (-h or --help)."""
    user = []
    for a in args or ():
        if a == '--ros-args':
            break
        user.append(a)
    return any(a in _HELP_FLAGS for a in user[1:] if isinstance(a, str))


def help_text(executable, docstring, params, topic_table, extra_params=()):
    """The ``--help`` text of a node: usage, the docstring's first paragraph, every Param (name,
    type, unit, default, range, description), every ``extra_params`` entry (name, type, default,
    description) and every Topic (direction, name, type, QoS, description)."""
    summary = ' '.join((docstring or '').strip().split('\n\n')[0].split())
    lines = [f'usage: {executable} [-h] [--ros-args [-r FROM:=TO ...] [-p NAME:=VALUE ...] '
             '[--params-file FILE]]', '', summary, '',
             'parameters (-p NAME:=VALUE; a parameter this node does not have, or a value out '
             'of range, stops it with exit status 2):']
    rows = [('name', 'type', 'unit', 'default', 'range', 'description')]
    for p in params:
        rows.append((p.name, _type_name(p.default), unit_of(p), repr(p.ros_default), range_text(p),
                     p.description))
    for name, default, description in extra_params:
        rows.append((name, _type_name(default), '-', repr(default), '-', description))
    lines += _table(rows)
    lines += ['', "topics (besides rclpy's own /rosout and /parameter_events; names without a "
              "leading / are relative to the node's namespace, the root by default: "
              "'-r __ns:=/r2' moves them to /r2/landair/...):"]
    lines += _table([('direction', 'name', 'type', 'qos', 'description')]
                    + [(t.direction, topics.relative(t.name), t.type_name, qos_text(t.qos),
                        t.description) for t in topic_table])
    return '\n'.join(lines) + '\n'


def _table(rows):
    """Rows of strings as aligned columns (the last column free)."""
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]) - 1)]
    return ['  ' + '  '.join(c.ljust(w) for c, w in zip(r, widths)) + '  ' + r[-1]
            for r in rows]
