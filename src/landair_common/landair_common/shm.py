"""Fast DDS shared-memory files left by dead processes, found and removed (Linux). Pure: no rclpy.

Why: every landair process talks through Fast DDS's shared-memory transport (the loopback
profile's, landair_common.loopback) besides UDP on 127.0.0.1. A participant that ends without
its clean shutdown (SIGKILL, a crash) leaves its files in /dev/shm: its data segments and the
port it listened on, named after the domain and participant id (``fastrtps_port<N>``, N = 7411 +
250 * domain + 2 * participant id). The next process of that domain that gets the same
participant id reuses the port's name, and Fast DDS's own repair of such a "zombie" port races
with the writers that open it (eProsima/Fast-DDS issues 5053, 5469, pull 4728). Seen here once:
in 64 runs of ``tests/test_reliability.py``'s lockstep recording started 0.5-2.6 s after a
SIGKILLed plant and recorder of the same domain, one recorder received the plant's first 3 steps
and nothing after, with no loss reported by the middleware, while the test's own messages kept
arriving; the same signature as two fresh-clone CI failures of test_a_bag_does_not_depend_on_load
(a session's tests share one domain, and earlier tests SIGKILL nodes in it). That these files
cause it is plausible, not proven: too rare to show a difference with and without the cleaning.
Each killed process also leaves its data segments (0.55 MB each), which nothing else removes.

``clean(domain_id)`` removes what Fast DDS's ``fastdds shm clean`` removes (every file is paired
with an ``_el`` or ``_sl`` lock file that its living owner holds with ``flock``; a lock nobody
holds marks a dead owner): dead data segments (random names, never reused) wherever they come
from, and dead ports of one domain only. It leaves alone the ports Fast DDS numbers 7000, 7001,
... machine-wide for each process, whatever its domain (the processes of other domains may be
starting on them), and any lock file younger than ``min_age`` seconds (a process may be
between creating its lock file and locking it). Unlinking a file a living process still maps
does not unmap it. The domain leases of this project call it when they take a domain
(landair_common.testing.DomainLease), and the test suite before each test, so no run starts on
a port that a killed process of an earlier run left.
"""
import fcntl
import os
import re
import time

SHM_DIR = '/dev/shm'
PORT_BASE, DOMAIN_GAIN = 7400, 250
_SEGMENT_LOCK = re.compile(r'^fastrtps_[0-9a-z]{16}_(el|sl)$')
_PORT_LOCK = re.compile(r'^fastrtps_port(\d{1,5})_(el|sl)$')


def domain_ports(domain_id):
    """The range of shared-memory port numbers of one ROS domain (RTPS's well-known ports:
    user multicast 7401 + 250 d, user unicast 7411 + 250 d + 2 p, below the next domain's)."""
    if not 0 <= int(domain_id) <= 232:
        raise ValueError(f'ROS domain id {domain_id!r} out of range [0, 232]')
    start = PORT_BASE + DOMAIN_GAIN * int(domain_id)
    return range(start, start + DOMAIN_GAIN)


def is_locked(path):
    """True when some process holds a lock on ``path`` (exclusive or shared ``flock``), or
    the file cannot be opened; False when nobody does (the owner is dead)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except FileNotFoundError:
        return False
    except OSError:
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return True
    finally:
        os.close(fd)      # closing drops the lock just taken
    return False


def zombies(domain_id, shm_dir=SHM_DIR, min_age=2.0, now=None):
    """Files of dead participants: every data segment whose lock nobody holds, and every port of
    ``domain_id`` whose lock files nobody holds, each as (name, files to remove, lock files last),
    when every lock file of it is older than ``min_age`` s. [] when ``shm_dir`` does not exist
    (not Linux)."""
    try:
        names = os.listdir(shm_dir)
    except FileNotFoundError:
        return []
    ports = domain_ports(domain_id)
    now = time.time() if now is None else now
    groups = {}           # base name -> (lock file names, files to remove)
    for name in sorted(names):
        port = _PORT_LOCK.match(name)
        if port:
            if int(port.group(1)) not in ports:
                continue
            base = name[:-3]
            files = (base, f'sem.{base}_mutex')
        elif _SEGMENT_LOCK.match(name):
            base = name[:-3]
            files = (base,)
        else:
            continue
        locks, _ = groups.setdefault(base, ([], files))
        locks.append(name)
    found = []
    for base, (locks, files) in groups.items():
        paths = [os.path.join(shm_dir, n) for n in locks]
        try:
            if any(now - os.stat(p).st_mtime < min_age for p in paths):
                continue
        except FileNotFoundError:
            continue
        # A port may have an exclusive and a shared lock file: dead only if nobody holds either.
        if not any(is_locked(p) for p in paths):
            found.append((base, tuple(os.path.join(shm_dir, f) for f in files) + tuple(paths)))
    return found


def clean(domain_id, shm_dir=SHM_DIR, min_age=2.0):
    """Remove the ``zombies`` of ``domain_id``; returns the number of ports and segments removed.
    Never raises for a file that is gone or cannot be removed (another cleaner, permissions)."""
    removed = 0
    for _name, files in zombies(domain_id, shm_dir, min_age):
        for path in files:
            try:
                os.remove(path)
            except OSError:
                pass
        removed += 1
    return removed
