"""Every pure module of landair_fsm imports, and the machine runs a tick, in a fresh interpreter
in which importing rclpy raises ImportError (a sys.meta_path finder)."""
import os
import pkgutil
import subprocess
import sys

import landair_fsm

BLOCKED_RUN = '''
import importlib, sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name == 'rclpy' or name.startswith('rclpy.'):
            raise ImportError('rclpy is unavailable in this test')
sys.meta_path.insert(0, Block())
for name in sys.argv[1:]:
    importlib.import_module(name)
from landair_fsm.config import FsmConfig
from landair_fsm.goals import Goal, GoalType
from landair_fsm.machine import ModeMachine
from landair_fsm.servo_model import HeadlessRig, KinematicRobot, ServoModel
rig = HeadlessRig(ModeMachine(FsmConfig.make()), ServoModel(folded=True), KinematicRobot())
rig.machine.submit_goal(1, Goal(GoalType.TAKEOFF, altitude=2.0))
out = rig.run_until(lambda o: o.name == 'TAKEOFF', 20.0, 'takeoff')
assert not any(m == 'rclpy' or m.startswith('rclpy.') for m in sys.modules)
print('ok', len(sys.argv) - 1, out.name)
'''


def pure_modules():
    pkg_dir = os.path.dirname(landair_fsm.__file__)
    return sorted(f'landair_fsm.{m.name}' for m in pkgutil.iter_modules([pkg_dir])
                  if not m.name.endswith('_node'))


def run_blocked(modules):
    return subprocess.run([sys.executable, '-c', BLOCKED_RUN, *modules], capture_output=True,
                          text=True, timeout=120)


def test_pure_modules_import_and_run_without_rclpy():
    modules = pure_modules()
    assert {'landair_fsm.machine', 'landair_fsm.sequencer', 'landair_fsm.land_detector',
            'landair_fsm.goals', 'landair_fsm.config'} <= set(modules)
    done = run_blocked(modules)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ['ok', str(len(modules)), 'TAKEOFF']


def test_the_blocker_really_blocks():
    done = run_blocked(['landair_fsm.fsm_node'])
    assert done.returncode != 0 and 'rclpy is unavailable' in done.stderr
