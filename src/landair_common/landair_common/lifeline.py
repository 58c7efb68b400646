"""Children that die with their parent (Linux). Pure: no rclpy.

Every process the orchestration, the experiments and the tests start goes through
``child_popen_kwargs()`` (ManagedProcess does it itself): the child asks the kernel, between fork
and exec, for a signal when the thread that started it ends (``prctl(PR_SET_PDEATHSIG)``), and
checks that its parent did not already die before the request took effect. The signal is
SIGTERM, so a node still runs its own clean shutdown (the recorder finishes its bag); the
nodes' shutdown guard (landair_common.shutdown) ends the process by itself when that clean
shutdown overruns its deadline, so nothing is left after a few seconds.

The same call keeps the ROS domain leases of this process open in the child
(``pass_fds``): a lease (landair_common.testing.DomainLease, an ``flock``) is then released by
the kernel only when the parent *and* every child holding it are gone, so a SIGKILLed
orchestrator's domain cannot be leased again while its nodes still run in it.

PR_SET_PDEATHSIG fires when the *thread* that forked the child exits, not the process: start
children from a thread that lives as long as they should (the main thread, in this project).
"""
import ctypes
import ctypes.util
import functools
import os
import signal
import sys

PR_SET_PDEATHSIG = 1
_LIBC = None
_HELD_FDS = set()     # file descriptors of the leases this process holds (DomainLease)


def _libc():
    global _LIBC
    if _LIBC is None and sys.platform.startswith('linux'):
        _LIBC = ctypes.CDLL(ctypes.util.find_library('c') or 'libc.so.6', use_errno=True)
    return _LIBC


def hold_fd(fd):
    """Children started from now on inherit ``fd`` (a lease's lock file)."""
    _HELD_FDS.add(int(fd))


def drop_fd(fd):
    _HELD_FDS.discard(int(fd))


def held_fds():
    return tuple(sorted(_HELD_FDS))


def die_with_parent(parent, sig=signal.SIGTERM):
    """Ask for ``sig`` when the parent dies, and end now with it if ``parent`` (the pid that
    started this process) is already gone: in a forked child before exec (parent_death_preexec)
    or in a child started without preexec_fn (a multiprocessing worker). Nothing off Linux."""
    libc = _libc()
    if libc is None:
        return
    libc.prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0)
    if os.getppid() != parent:
        os.kill(os.getpid(), int(sig))


def parent_death_preexec(sig=signal.SIGTERM):
    """A ``preexec_fn`` for subprocess.Popen: the child gets ``sig`` when its parent dies
    (die_with_parent, run in the forked child before exec). None off Linux."""
    if _libc() is None:   # loaded here, in the parent: no dlopen between fork and exec
        return None
    return functools.partial(die_with_parent, os.getpid(), int(sig))


def child_popen_kwargs(sig=signal.SIGTERM, new_session=True, pass_fds=()):
    """Keyword arguments for subprocess.Popen / subprocess.run that start a child which dies
    with this process (``sig`` on parent death), keeps this process's domain leases open and,
    with ``new_session``, runs in its own session (a Ctrl-C in the terminal reaches only the
    parent, which stops its children in order)."""
    kwargs = {'pass_fds': tuple(sorted(set(held_fds()) | set(pass_fds))),
              'start_new_session': bool(new_session)}
    preexec = parent_death_preexec(sig)
    if preexec is not None:
        kwargs['preexec_fn'] = preexec
    return kwargs


def parent_death_signal():
    """The parent-death signal of this process (0 = none), read back from the kernel."""
    libc = _libc()
    if libc is None:
        return 0
    PR_GET_PDEATHSIG = 2
    out = ctypes.c_int(0)
    libc.prctl(PR_GET_PDEATHSIG, ctypes.byref(out), 0, 0, 0)
    return out.value
