"""The pure-core loop reproduces a lockstep ROS run, and the pure modules need no rclpy.

The ROS run is the short full mission with the fusion controller (tests/support/mission_runs.py,
shared with test_mission.py: it runs once per session), in both process layouts: every node its
own process, and fsm, planner and controller in one control container. The pure loop runs the
same RunSpec with the same core objects; every recorded PlantState of the ROS run (each step
once) must equal the pure loop's state of that step bit for bit (float64 goes through CDR
unchanged and lockstep makes the run deterministic), and so must the FSM modes and the
controller's commands.
"""
import dataclasses
import os
import sys

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from landair_common.process import run as run_child
from landair_bringup.pure_loop import FSM_NODE_DEFAULTS, PureLoopError, run_pure
from support.mission_runs import mission_run, short_mission

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FIELDS = ('position', 'quaternion', 'velocity_world', 'angular_velocity', 'arm_fold_angle',
          'lock_pin', 'suspension_stroke', 'tire_normal_force', 'wheel_contact', 'rotor_z',
          'height_above_ground')


@pytest.fixture(scope='module')
def pure_run():
    return run_pure(short_mission().runs(controllers=['fusion'])[0], say=lambda text: None)


@pytest.fixture(scope='module', params=['separate', 'container'])
def both(request, tmp_path_factory, pure_run):
    """The ROS run in each process layout (every node its own process; fsm, planner and
    controller in the control container, passing messages as objects) against one pure run."""
    root = str(tmp_path_factory.getbasetemp() / 'missions')
    run, result = mission_run('fusion', root, request.param)
    assert result.bag, result.error
    return run, result, pure_run


def _pure_series(pure):
    recs = pure.records
    st = [r.state for r in recs]
    return {
        'step': np.array([m.step for m in st]),
        'position': np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z]
                              for m in st]),
        'quaternion': np.array([[m.pose.orientation.x, m.pose.orientation.y,
                                 m.pose.orientation.z, m.pose.orientation.w] for m in st]),
        'velocity_world': np.array([[m.velocity_world.x, m.velocity_world.y,
                                     m.velocity_world.z] for m in st]),
        'angular_velocity': np.array([[m.twist.angular.x, m.twist.angular.y,
                                       m.twist.angular.z] for m in st]),
        'arm_fold_angle': np.array([list(m.arm_fold_angle) for m in st]),
        'lock_pin': np.array([list(m.lock_pin) for m in st]),
        'suspension_stroke': np.array([list(m.suspension_stroke) for m in st]),
        'tire_normal_force': np.array([list(m.tire_normal_force) for m in st]),
        'wheel_contact': np.array([list(m.wheel_contact) for m in st]),
        'rotor_z': np.array([[p.z for p in m.rotor_position] for m in st]),
        'height_above_ground': np.array([m.height_above_ground for m in st]),
        'mode': np.array([r.mode.mode for r in recs]),
        'command': np.array([list(r.command.rotor_speed) + [r.command.drive_torque,
                                                            r.command.wheel_speed,
                                                            r.command.steering_angle,
                                                            r.command.brake] for r in recs]),
    }


def _bag_commands(path):
    """{step: (rotor speeds..., torque, wheel speed, steering, brake)} of the ROS bag."""
    out = {}
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, _, _, m in reader.iter_decoded_messages(topics=['/landair/actuator_command']):
            out.setdefault(int(m.step), list(m.rotor_speed) + [
                m.drive_torque, m.wheel_speed, m.steering_angle, m.brake])
    return out


def test_pure_loop_reproduces_the_lockstep_ros_run_bit_for_bit(both):
    from landair_bringup.metrics import read_bag
    run, result, pure = both
    ros = read_bag(result.bag)
    p = _pure_series(pure)
    # Every ROS step the pure loop also reached (the ROS recording runs a little longer).
    common = np.intersect1d(ros.step, p['step'])
    assert len(common) > 0.95 * len(p['step']), (len(common), len(p['step']))
    ri = np.searchsorted(ros.step, common)
    pi = np.searchsorted(p['step'], common)
    worst = {}
    for name in FIELDS:
        a = np.asarray(getattr(ros, name))[ri]
        b = p[name][pi]
        worst[name] = float(np.max(np.abs(a.astype(float) - b.astype(float))))
    assert all(v == 0.0 for v in worst.values()), f'largest differences: {worst}'
    modes = ros.mode_at(ros.t[ri])
    assert np.array_equal(modes, p['mode'][pi])
    cmds = _bag_commands(result.bag)
    # The stack is stopped between two steps: the last recorded state may have no answer yet.
    answered = [int(k) in cmds for k in common]
    assert all(answered[:-1]), 'a command is missing from the ROS bag'
    ros_cmd = np.array([cmds[int(k)] for k in common if int(k) in cmds])
    assert np.array_equal(ros_cmd, p['command'][pi][answered])
    # The same mission outcome, goal by goal, with the same simulated start times.
    assert pure.outcome == result.outcome
    assert [(g.type, g.outcome, g.start_s) for g in pure.goals] == [
        (g.type, g.outcome, g.start_s) for g in result.goals]


def _with_params(run, node, values):
    params = dict(run.params)
    params[node] = tuple(dict(params.get(node, ()), **values).items())
    return dataclasses.replace(run, params=tuple(params.items()))


def test_the_pure_loop_configures_planner_and_controller_as_the_nodes_do():
    """Every planner and controller parameter reaches the pure loop's cores as it reaches the
    nodes' (the same step cores, configured by the same functions from the same tables)."""
    import rclpy
    from rclpy.parameter import Parameter

    from landair_bringup.pure_loop import PureStack
    from landair_control.controller import ControllerConfig
    from landair_control.controller_node import ControllerNode
    from landair_control.planner import planner_config_for
    from landair_control.planner_node import PlannerNode
    from landair_fsm import fsm_node
    planner_p = {'max_jerk_xy': 9.0, 'jerk_scales': [1.0, 0.5], 'touchdown_modes': ['glide']}
    ctrl_p = {'cascade.pos_xy.kp': 2.0, 'lqr.heights': [0.3, 0.6, 1.2, 2.0]}
    run = short_mission().runs(controllers=['pid'])[0]
    default = PureStack(run)
    stack = PureStack(_with_params(_with_params(run, 'planner', planner_p), 'controller',
                                   ctrl_p))
    context = rclpy.Context()
    rclpy.init(context=context)
    nodes = []
    try:
        for cls, values in ((PlannerNode, planner_p), (ControllerNode, dict(ctrl_p, mode='pid'))):
            nodes.append(cls(context=context, parameter_overrides=[
                Parameter(k, value=v) for k, v in values.items()]))
        planner, controller = nodes
        assert stack.planner.planner.config == planner.cfg.planner
        assert stack.controller.controller.config == controller.controller.config
        assert stack.controller.dt == controller.dt
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
    assert stack.planner.planner.config != default.planner.planner.config
    assert stack.controller.controller.config.cascade.pos_xy.kp == 2.0
    # the defaults: the node tables agree with the cores' own defaults
    assert default.planner.planner.config == planner_config_for(default.params)
    assert default.controller.controller.config == ControllerConfig(kind='pid')
    node_defaults = {p.name: p.default for p in fsm_node.NODE_PARAMS}
    for name, value in FSM_NODE_DEFAULTS.items():
        assert node_defaults[name] == value, name


@pytest.mark.parametrize('node,values,named', [
    ('controller', {'cascade.pos_xy.kpp': 2.0}, 'cascade.pos_xy.kpp'),
    ('controller', {'control_rate_hz': 5.0}, 'control_rate_hz'),
    ('planner', {'max_jerk_xy': -1.0}, 'max_jerk_xy'),
    ('planner', {'jerk_scales': ['fast']}, 'jerk_scales'),
])
def test_bad_planner_and_controller_parameters_are_refused_by_name(node, values, named):
    run = _with_params(short_mission().runs(controllers=['pid'])[0], node, values)
    with pytest.raises(PureLoopError, match=named):
        run_pure(run, say=lambda text: None)


def test_pure_modules_import_without_rclpy():
    code = ('import sys; sys.modules["rclpy"] = None\n'
            'import landair_bringup.scenario, landair_bringup.metrics, '
            'landair_bringup.report, landair_bringup.pure_loop\n'
            'print("ok")')
    proc = run_child([sys.executable, '-c', code], capture_output=True, text=True,
                     timeout=120)
    assert proc.returncode == 0 and 'ok' in proc.stdout, proc.stderr


def test_run_pure_pauses_the_garbage_collector_and_restores_it_on_error(monkeypatch):
    import gc

    from landair_bringup import pure_loop
    seen = []

    def failing(run, say, keep_records):
        seen.append(gc.isenabled())
        raise RuntimeError('boom')

    monkeypatch.setattr(pure_loop, '_run_pure', failing)
    assert gc.isenabled()
    with pytest.raises(RuntimeError, match='boom'):
        pure_loop.run_pure(None)
    assert seen == [False] and gc.isenabled()
