"""Helpers for tests and scripts that start ROS processes (loopback-only DDS in a private domain)
and message checks shared by the packages' tests.

Every process of the project that starts rclpy must run with ROS_AUTOMATIC_DISCOVERY_RANGE set to
LOCALHOST and an explicit ROS_DOMAIN_ID. ``DomainLease`` hands out a domain id that no other
landair process on this machine holds (an exclusive ``flock`` on a file per id, released by the
kernel when the holder and the children that inherited it are gone), so two test runs or two
experiment workers never see each other. Taking a lease removes the Fast DDS shared-memory files
that killed processes left in that domain (landair_common.shm), and so does the test fixture
before each test.
This module imports neither rclpy nor pytest at import time (pytest is a test dependency only:
``session_domain_fixture`` imports it when a conftest asks for the fixture).
"""
import contextlib
import fcntl
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from landair_common import lifeline, shm
from landair_common.process import wait_until

# Domain ids 0..101 and 215..232 are safe with Fast DDS's default port mapping; keep clear of 0
# (the default every stray ROS process uses) and leave 1..9 for users.
DOMAIN_RANGE = range(10, 101)
_LOCK_DIR = os.path.join(tempfile.gettempdir(), 'landair-domains')


class DomainLease:
    """An exclusively held ROS_DOMAIN_ID. Use as a context manager, or call release()."""

    def __init__(self, preferred=None):
        self._fd = None
        os.makedirs(_LOCK_DIR, exist_ok=True)
        start = DOMAIN_RANGE.index(preferred) if preferred in DOMAIN_RANGE else (
            os.getpid() % len(DOMAIN_RANGE))
        ids = list(DOMAIN_RANGE)
        for domain in ids[start:] + ids[:start]:
            fd = os.open(os.path.join(_LOCK_DIR, f'{domain}.lock'), os.O_CREAT | os.O_RDWR, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                continue
            self.domain_id = domain
            self._fd = fd
            # Children started while the lease is held keep it open: the domain is free again
            # only once this process and all of them are gone (landair_common.lifeline).
            lifeline.hold_fd(fd)
            # No process of the domain runs now: the shared-memory ports that killed ones left
            # in it go before a new participant reuses their names (landair_common.shm).
            shm.clean(domain)
            return
        raise RuntimeError('no free ROS domain id in '
                           f'{DOMAIN_RANGE.start}..{DOMAIN_RANGE.stop - 1}')

    def env(self, base=None):
        """Return a copy of ``base`` (default os.environ) set to this domain on loopback only."""
        env = dict(os.environ if base is None else base)
        env['ROS_DOMAIN_ID'] = str(self.domain_id)
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        env.pop('ROS_STATIC_PEERS', None)
        return env

    def apply(self):
        """Set this process's environment to the domain (before rclpy.init)."""
        os.environ.update(self.env())

    def release(self):
        if self._fd is not None:
            lifeline.drop_fd(self._fd)
            os.close(self._fd)
            self._fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()


def spin_until(executor, predicate, timeout, what):
    """Spin ``executor`` (spin_once, 10 ms) until ``predicate()`` is truthy; return its value.
    Raises TimeoutError('timed out after Xs waiting for <what>') after ``timeout`` wall seconds
    (tests' deadlines are generous: they bound a wait, they never measure speed)."""
    return wait_until(predicate, timeout, what,
                      idle=lambda: executor.spin_once(timeout_sec=0.01))


def spin_for(executor, seconds):
    """Spin ``executor`` for a wall-time budget (where the absence of something is the check)."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)


@contextlib.contextmanager
def private_context():
    """An initialised rclpy Context of its own for the block (nodes built in it, e.g. to check
    that a bad parameter stops one), shut down on leaving. rclpy is imported on entry."""
    import rclpy
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


class NodeHarness:
    """A test-side node (``node``) with one SingleThreadedExecutor in a private rclpy context:
    the frame of the in-process node tests and of the system tests' probe. ``add(node)`` spins a
    node under test with it; ``close()`` shuts the executor down, destroys the nodes added, then
    its own, and shuts the context down. rclpy is imported on construction, not with this
    module."""

    def __init__(self, name):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._added = []

    def add(self, node):
        self.executor.add_node(node)
        self._added.append(node)
        return node

    def spin_until(self, predicate, timeout, what):
        return spin_until(self.executor, predicate, timeout, what)

    def spin_for(self, seconds):
        """Spin for a wall-time budget (where the absence of something is the check)."""
        spin_for(self.executor, seconds)

    def close(self):
        import rclpy
        self.executor.shutdown()
        for node in self._added:
            node.destroy_node()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class Probe(NodeHarness):
    """A test-side node that talks to real executables: ``collect`` subscribes and appends every
    message to ``received[topic]``; it publishes through ``node``; it spins until a predicate
    holds or a deadline passes (TimeoutError naming what was awaited)."""

    def __init__(self, name='probe'):
        super().__init__(name)
        self.received = {}

    def collect(self, msg_type, topic, qos, callback=None):
        """Subscribe; messages are appended to self.received[topic] (and passed to callback)."""
        box = self.received.setdefault(topic, [])

        def on_msg(msg):
            box.append(msg)
            if callback is not None:
                callback(msg)
        self.node.create_subscription(msg_type, topic, on_msg, qos)
        return box


_BLOCK_RCLPY = """
import importlib, sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name == 'rclpy' or name.startswith('rclpy.'):
            raise ImportError('rclpy is unavailable in this test')
sys.meta_path.insert(0, Block())
for name in sys.argv[1:]:
    importlib.import_module(name)
"""


def run_without_rclpy(modules, code='', timeout=120):
    """Import ``modules`` (names) and run ``code`` in a fresh interpreter in which importing
    rclpy raises ImportError (a sys.meta_path finder), then check that no rclpy module was
    loaded. Returns the subprocess.CompletedProcess (text output)."""
    script = _BLOCK_RCLPY + code + (
        "\nassert not any(m == 'rclpy' or m.startswith('rclpy.') for m in sys.modules)\n")
    return subprocess.run([sys.executable, '-c', script, *modules], capture_output=True,
                          text=True, timeout=timeout)


def session_domain_fixture():
    """Two pytest fixtures for a conftest: ``ros_domain, ros_domain_applied =
    session_domain_fixture()``. ``ros_domain`` (session scope, autouse) leases a private ROS
    domain, loopback only, for the tests below that conftest; ``ros_domain_applied`` (autouse,
    every test) sets os.environ to that lease before the test. Each folder keeps its own domain,
    and with test files of several folders interleaved on the command line rclpy in this
    process (which reads os.environ) and the children started with ``ros_domain.env()`` still
    meet in one domain: os.environ used to keep the domain of whichever folder's lease was
    applied last."""
    import pytest

    @pytest.fixture(scope='session', autouse=True)
    def ros_domain():
        with DomainLease() as lease:
            lease.apply()
            yield lease

    @pytest.fixture(autouse=True)
    def ros_domain_applied(ros_domain):
        ros_domain.apply()
        # The last test's processes are gone; what a killed one left in shared memory is
        # removed before this test's participants reuse its port names (landair_common.shm).
        shm.clean(ros_domain.domain_id)
    return ros_domain, ros_domain_applied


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
