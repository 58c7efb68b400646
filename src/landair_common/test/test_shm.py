"""landair_common.shm: the shared-memory files of dead Fast DDS participants, found by their
locks (files laid out as Fast DDS names them, locks held as its processes hold them), and the
real files a SIGKILLed node leaves."""
import fcntl
import os
import signal
import sys
import time

import pytest

from landair_common import shm
from landair_common.process import ManagedProcess, wait_until

OLD = 100.0          # s: the age of a lock file of a long-dead process


def _touch(directory, name, age=OLD):
    path = os.path.join(directory, name)
    with open(path, 'w'):
        pass
    t = time.time() - age
    os.utime(path, (t, t))
    return path


def _hold(path, how=fcntl.LOCK_EX):
    """A living owner: an open file description holding ``flock`` on ``path``."""
    fd = os.open(path, os.O_RDONLY)
    fcntl.flock(fd, how | fcntl.LOCK_NB)
    return fd


def _port(directory, number, locks=('_el',), age=OLD):
    base = f'fastrtps_port{number}'
    for name in (base, f'sem.{base}_mutex'):
        _touch(directory, name, age)
    return [_touch(directory, base + lock, age) for lock in locks]


def test_domain_ports_are_the_rtps_ports_of_one_domain():
    assert shm.domain_ports(0) == range(7400, 7650)
    assert 7411 + 250 * 17 + 2 * 3 in shm.domain_ports(17)
    assert 7411 + 250 * 18 not in shm.domain_ports(17)
    with pytest.raises(ValueError, match='233 out of range'):
        shm.domain_ports(233)


def test_only_the_files_of_dead_owners_of_the_domain_are_removed(tmp_path):
    d = str(tmp_path)
    domain = 12
    p0 = 7411 + 250 * domain
    dead = _port(d, p0)                                   # participant 0: killed
    live = _port(d, p0 + 2)                               # participant 1: running
    half = _port(d, p0 + 4, locks=('_el', '_sl'))         # a reader still holds the shared lock
    young = _port(d, p0 + 6, age=0.0)                     # its owner is starting right now
    other = _port(d, p0 + 250)                            # the next domain's participant 0: dead
    _touch(d, 'fastrtps_0123456789abcdef')
    dead_segment = _touch(d, 'fastrtps_0123456789abcdef_el')
    _touch(d, 'fastrtps_fedcba9876543210')
    live_segment = _touch(d, 'fastrtps_fedcba9876543210_el')
    _touch(d, 'unrelated_el')
    held = [_hold(live[0]), _hold(half[1], fcntl.LOCK_SH), _hold(live_segment)]
    try:
        found = {name for name, _ in shm.zombies(domain, d)}
        assert found == {f'fastrtps_port{p0}', 'fastrtps_0123456789abcdef'}, found
        assert shm.clean(domain, d) == 2
        left = set(os.listdir(d))
        for gone in (f'fastrtps_port{p0}', f'fastrtps_port{p0}_el',
                     f'sem.fastrtps_port{p0}_mutex', 'fastrtps_0123456789abcdef',
                     os.path.basename(dead_segment)):
            assert gone not in left, gone
        for kept in live + half + young + other + [live_segment]:
            assert os.path.basename(kept) in left, kept
        assert 'unrelated_el' in left and not os.path.exists(dead[0])
        assert shm.clean(domain, d) == 0          # nothing left to do
    finally:
        for fd in held:
            os.close(fd)
    # Once its owners are gone, the port that was live is dead too; not the young one.
    assert {name for name, _ in shm.zombies(domain, d)} == {
        f'fastrtps_port{p0 + 2}', f'fastrtps_port{p0 + 4}', 'fastrtps_fedcba9876543210'}
    assert shm.zombies(domain, str(tmp_path / 'absent')) == []   # no such directory: not Linux


NODE = '''
import rclpy, sys
rclpy.init()
node = rclpy.create_node('shm_probe')
from std_msgs.msg import String
pub = node.create_publisher(String, 'shm_probe', 10)
print('up', flush=True)
rclpy.spin(node)
'''


def _shm_files_held(pid):
    """The /dev/shm files process ``pid`` has open (its lock files)."""
    fd_dir = f'/proc/{pid}/fd'
    names = set()
    for fd in os.listdir(fd_dir):
        try:
            target = os.readlink(os.path.join(fd_dir, fd))
        except OSError:
            continue
        if target.startswith(shm.SHM_DIR + '/'):
            names.add(os.path.basename(target))
    return names


@pytest.mark.skipif(not os.path.isdir(shm.SHM_DIR), reason='no /dev/shm (not Linux)')
def test_a_sigkilled_node_leaves_files_that_clean_removes_and_a_living_one_keeps(
        tmp_path, ros_domain):
    """Real Fast DDS files: the domain port and the data segments of a SIGKILLed participant
    are found and removed; the files of a participant still running in the domain are not."""
    domain = ros_domain.domain_id
    procs = [ManagedProcess(f'node{i}', [sys.executable, '-c', NODE], env=ros_domain.env(),
                            log_path=str(tmp_path / f'node{i}.log')) for i in (0, 1)]
    try:
        held = []
        for p in procs:
            p.start()
            wait_until(lambda: 'up' in p.read_log(), 60.0, f'{p.name} to start')
            held.append({n[:-3] for n in _shm_files_held(p.pid) if n.endswith('_el')})
        in_domain = [{n for n in h if n.startswith('fastrtps_port')
                      and int(n[len('fastrtps_port'):]) in shm.domain_ports(domain)}
                     for h in held]
        assert all(len(ports) == 1 for ports in in_domain), held
        segments = [{n for n in h if not n.startswith('fastrtps_port')} for h in held]
        assert all(segments), held
        os.kill(procs[0].pid, signal.SIGKILL)
        procs[0].stop()
        found = {name for name, _ in shm.zombies(domain, min_age=0.0)}
        assert in_domain[0] | segments[0] <= found, (found, held[0])
        assert not found & held[1], found & held[1]
        shm.clean(domain, min_age=0.0)
        left = set(os.listdir(shm.SHM_DIR))
        assert not (in_domain[0] | segments[0]) & left
        assert held[1] <= left and {n + '_el' for n in held[1]} <= left
    finally:
        for p in procs:
            p.stop()
