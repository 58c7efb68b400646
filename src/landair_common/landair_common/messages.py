"""Message building and time helpers shared by every node's conversions (a ROS adapter: it imports
message types, never rclpy)."""
from builtin_interfaces.msg import Time
from std_msgs.msg import Header


# Building messages fast. The rosidl-generated __init__ of a message constructs a default for
# every field (nested messages, numpy zeros) and runs every property setter, all of which the
# functions here would then overwrite: ~23 us for an empty PlantState, more than filling it.
# So the messages built here skip __init__ (new_message) and write each field's slot ('_' +
# field name, the generated classes' __slots__) directly, with exactly the Python type the
# generated setter would store: float for double, int for integers, str, a numpy float64 array
# (an own copy) for double[N], array.array('d') for sequence<double>, lists of bool for bool[N],
# a message of the field's class for nested messages. Every slot must be written (an unset one
# makes the serializer raise). With ROS_PYTHON_CHECK_FIELDS=1 the setters' checks are skipped,
# which is harmless: the values are of those types by construction.
# tests/test_conversions_speed.py guards the layout assumption (__slots__ = fields +
# _check_fields) and checks, for real and random plant outputs, that every message is the one
# built with the constructors and setters (serialized bytes outside the CDR padding, and field
# by field).
_CHECK_FIELDS = Time()._check_fields    # what __init__ sets: ROS_PYTHON_CHECK_FIELDS == '1'


def new_message(cls):
    """An instance of message class cls without running __init__: no field is set yet (the
    caller writes every slot; see above). Used by every package's conversions."""
    msg = cls.__new__(cls)
    msg._check_fields = _CHECK_FIELDS
    return msg


def header_msg(stamp, frame_id=''):
    """std_msgs/Header built as new_message builds (stamp: a builtin_interfaces/Time)."""
    msg = new_message(Header)
    msg._stamp = stamp
    msg._frame_id = frame_id
    return msg


def time_msg(t):
    """Simulation time in seconds -> builtin_interfaces/Time (exact for integer nanoseconds)."""
    sec, nanosec = divmod(int(round(t * 1e9)), 1_000_000_000)
    msg = new_message(Time)
    msg._sec = sec
    msg._nanosec = nanosec
    return msg


def time_of(stamp):
    """builtin_interfaces/Time -> seconds."""
    return stamp.sec + stamp.nanosec * 1e-9
