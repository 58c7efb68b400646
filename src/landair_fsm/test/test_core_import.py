"""Every pure module of landair_fsm imports, and the machine runs a tick, in a fresh interpreter
in which importing rclpy raises ImportError (a sys.meta_path finder)."""
import os
import pkgutil

from landair_common.testing import run_without_rclpy
import landair_fsm

TICK = '''
from landair_fsm.config import FsmConfig
from landair_fsm.goals import Goal, GoalType
from landair_fsm.machine import ModeMachine
from landair_fsm.servo_model import HeadlessRig, KinematicRobot, ServoModel
rig = HeadlessRig(ModeMachine(FsmConfig.make()), ServoModel(folded=True), KinematicRobot())
rig.machine.submit_goal(1, Goal(GoalType.TAKEOFF, altitude=2.0))
out = rig.run_until(lambda o: o.name == 'TAKEOFF', 20.0, 'takeoff')
print('ok', len(sys.argv) - 1, out.name)
'''


def pure_modules():
    pkg_dir = os.path.dirname(landair_fsm.__file__)
    return sorted(f'landair_fsm.{m.name}' for m in pkgutil.iter_modules([pkg_dir])
                  if not m.name.endswith('_node'))


def run_blocked(modules):
    return run_without_rclpy(modules, TICK)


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
