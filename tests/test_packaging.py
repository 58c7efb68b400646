"""Packaging: executables where `ros2 run` finds them, pure cores free of rclpy, lint.

- Every executable of the ament_python packages is found through the ament index
  (package prefix + lib/<package>/), starts, answers (its node shows up in the ROS graph, or a
  command prints its usage) and exits with status 0 on SIGINT.
- Every pure-core module imports in a fresh interpreter in which importing rclpy fails.
- flake8 at the ament default of 99 columns is clean over all Python of the repository.
"""
import os
import pkgutil
import signal
import sys

import pytest
import rclpy

from landair_common.process import run as run_child
from landair_common.process import ManagedProcess, executable_path, wait_until
from landair_common.testing import run_without_rclpy

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..'))
PACKAGES = ('landair_sim', 'landair_fsm', 'landair_control', 'landair_bringup')
# Packages with no executables whose modules are checked for rclpy too.
LIBRARIES = ('landair_model', 'landair_common')

# Every executable each package installs, and how it answers: a ROS node name that appears in
# the graph, or 'cli' for a command that prints its usage with --help and exits 0.
EXECUTABLES = {
    ('landair_sim', 'plant'): 'plant',
    ('landair_sim', 'record'): 'record',
    ('landair_sim', 'replay'): 'cli',
    ('landair_sim', 'recover'): 'cli',
    ('landair_sim', 'viz'): 'viz',
    ('landair_fsm', 'fsm'): 'fsm',
    ('landair_control', 'planner'): 'planner',
    ('landair_control', 'controller'): 'controller',
    ('landair_bringup', 'control_container'): 'planner',   # hosts fsm, planner, controller
    ('landair_bringup', 'run'): 'cli',
    ('landair_bringup', 'experiments'): 'cli',
}

# Modules that are ROS adapters (they may import rclpy); every other module is pure core.
ROS_ADAPTERS = {'qos', 'conversions', 'params_ros', 'node_main', 'stack_node', 'messages',
                'intra', 'orchestra', 'mission', 'compose', 'control_container', 'execute',
                'run'}


def installed_executables():
    found = set()
    for pkg in PACKAGES:
        lib = os.path.dirname(executable_path(pkg, EXECUTABLES_BY_PKG[pkg][0]))
        found |= {(pkg, f) for f in os.listdir(lib) if os.access(os.path.join(lib, f), os.X_OK)}
    return found


EXECUTABLES_BY_PKG = {pkg: [e for p, e in EXECUTABLES if p == pkg] for pkg in PACKAGES}


def test_installed_executables_are_exactly_the_declared_ones():
    assert installed_executables() == set(EXECUTABLES)


@pytest.mark.parametrize('package,executable', sorted(EXECUTABLES))
def test_executable_starts_answers_and_exits_on_sigint(package, executable, tmp_path,
                                                       ros_domain):
    path = executable_path(package, executable)
    answer = EXECUTABLES[(package, executable)]
    if answer == 'cli':
        done = run_child([path, '--help'], env=ros_domain.env(), capture_output=True,
                         text=True, timeout=60)
        assert done.returncode == 0, done.stderr
        assert 'usage' in done.stdout.lower()
        return
    proc = ManagedProcess(executable, [path], env=ros_domain.env(), cwd=str(tmp_path),
                          log_path=str(tmp_path / 'out.log'))
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('packaging_probe', context=context)
    try:
        proc.start()
        wait_until(lambda: answer in node.get_node_names() or not proc.running(), 30.0,
                   f"node '{answer}' in the ROS graph")
        assert proc.running(), f'{executable} exited early:\n{proc.read_log()}'
        proc.signal(signal.SIGINT)
        status = wait_until(lambda: proc.poll() is not None, 20.0,
                            f'{executable} to exit on SIGINT') and proc.poll()
        assert status == 0, f'{executable} exited with {status}:\n{proc.read_log()}'
    finally:
        proc.stop()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def core_modules():
    modules = []
    for pkg in PACKAGES + LIBRARIES:
        pkg_dir = os.path.join(ROOT, 'src', pkg, pkg)
        for info in pkgutil.iter_modules([pkg_dir]):
            name = info.name
            if name.endswith('_node') or name in ROS_ADAPTERS:
                continue
            modules.append(f'{pkg}.{name}')
    return modules


def test_core_modules_import_without_rclpy():
    modules = core_modules()
    assert len(modules) >= 3
    done = run_without_rclpy(modules, "print('imported', len(sys.argv) - 1)")
    assert done.returncode == 0, done.stderr
    assert f'imported {len(modules)}' in done.stdout


def test_blocker_really_blocks_rclpy():
    done = run_without_rclpy(['landair_common.qos'])
    assert done.returncode != 0 and 'rclpy is unavailable' in done.stderr


def test_flake8_clean():
    done = run_child([sys.executable, '-m', 'flake8', 'src', 'tests', 'bench', 'scripts'],
                     cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
