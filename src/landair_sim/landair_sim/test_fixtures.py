"""pytest fixtures and checks shared by the packages' tests and the system tests (import the
fixtures in conftest)."""
import numpy as np
import pytest

from landair_sim.testing import DomainLease


@pytest.fixture(scope='session', autouse=True)
def ros_domain():
    """Lease a private ROS domain for the whole test session, loopback only, in os.environ."""
    with DomainLease() as lease:
        lease.apply()
        yield lease


def message_key(msg):
    """Every field of a message, recursively, as (name, type, exact value): numpy arrays by
    dtype, shape and bytes, floats by repr (bit-exact). Raises if a slot was never written."""
    if hasattr(msg, 'get_fields_and_field_types'):
        return (type(msg).__name__,) + tuple(
            (name, message_key(getattr(msg, '_' + name)))
            for name in msg.get_fields_and_field_types())
    if isinstance(msg, np.ndarray):
        return ('ndarray', msg.dtype.str, msg.shape, msg.tobytes())
    if isinstance(msg, (list, tuple)):
        return (type(msg).__name__,) + tuple(message_key(v) for v in msg)
    return (type(msg).__name__, repr(msg))


def assert_same_message(fast, ref, serialize=True):
    """``fast`` (built without the generated __init__) is ``ref`` (built with the constructor
    and setters): equal, field by field and Python type by type, and with ``serialize`` it
    serializes to as many bytes and reads back equal (the CDR padding bytes rclpy writes are
    not initialized, so the bytes themselves are not compared)."""
    assert fast == ref
    assert message_key(fast) == message_key(ref)
    assert fast._check_fields == ref._check_fields
    if serialize:
        from rclpy.serialization import deserialize_message, serialize_message
        data = serialize_message(fast)
        assert len(data) == len(serialize_message(ref))
        assert deserialize_message(data, type(ref)) == ref
