"""Nodes describe themselves: ``--help`` on every installed executable exits 0 and prints its
usage; a node's help lists every parameter the node really declares (read from a live node)
and every topic it really creates, with type and QoS (its TOPICS table, checked here against
the node's own publishers, subscriptions and action server)."""
import importlib

import pytest
import rclpy

from landair_common import topics
from landair_common.interface import qos_text
from landair_common.process import executable_path
from landair_common.process import run as run_child

# node executables: (package, executable) -> node module
NODES = {
    ('landair_sim', 'plant'): ('landair_sim.plant_node', 'PlantNode'),
    ('landair_sim', 'viz'): ('landair_sim.viz_node', 'VizNode'),
    ('landair_fsm', 'fsm'): ('landair_fsm.fsm_node', 'FsmNode'),
    ('landair_control', 'planner'): ('landair_control.planner_node', 'PlannerNode'),
    ('landair_control', 'controller'): ('landair_control.controller_node', 'ControllerNode'),
}
CLIS = (('landair_sim', 'record'), ('landair_sim', 'replay'), ('landair_sim', 'recover'),
        ('landair_bringup', 'run'), ('landair_bringup', 'experiments'),
        ('landair_bringup', 'control_container'))
# Parameters rclpy declares on every node by itself.
ROS_OWN = {'use_sim_time', 'start_type_description_service'}
# Topics rclpy creates on every node by itself.
ROS_OWN_TOPICS = {'/parameter_events', '/rosout'}
# Services rclpy creates on every node by itself (parameters, type descriptions).
ROS_OWN_SERVICES = {'describe_parameters', 'get_parameter_types', 'get_parameters',
                    'list_parameters', 'set_parameters', 'set_parameters_atomically',
                    'get_type_description'}


def _live_node(module, cls, context):
    node_cls = getattr(importlib.import_module(module), cls)
    return node_cls(context=context)


@pytest.fixture
def context(ros_domain):
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


@pytest.mark.parametrize('key', sorted(NODES))
def test_help_lists_what_the_live_node_declares_and_creates(key, context):
    module_name, cls = NODES[key]
    module = importlib.import_module(module_name)
    node = _live_node(module_name, cls, context)
    try:
        declared = {n for n in node._parameters if n not in ROS_OWN}
        created = {('publishes', p.topic_name, p.msg_type, qos_text(p.qos_profile))
                   for p in node.publishers if p.topic_name not in ROS_OWN_TOPICS}
        created |= {('subscribes', s.topic_name, s.msg_type, qos_text(s.qos_profile))
                    for s in node.subscriptions}
        # The action's name lives in rcl only: read it back from the graph (own entities are
        # in the local graph cache at once).
        from rclpy.action.graph import get_action_server_names_and_types_by_node
        servers = {(name, types[0]) for name, types in get_action_server_names_and_types_by_node(
            node, node.get_name(), node.get_namespace())}
        services = {(s.srv_name, s.srv_type, qos_text(s.qos_profile)) for s in node.services
                    if s.srv_name.rsplit('/', 1)[-1] not in ROS_OWN_SERVICES}
        listed_services = {(t.name, t.msg_type, qos_text(t.qos))
                           for t in module.TOPICS if t.direction == 'service server'}
    finally:
        node.destroy_node()
    assert services == listed_services
    table = {(t.direction, t.name, t.msg_type, qos_text(t.qos)) for t in module.TOPICS
             if not t.direction.startswith(('action', 'service'))}
    assert created == table, (f'{key[1]}: created but not in TOPICS: {created - table}; in '
                              f'TOPICS but not created: {table - created}')
    actions = {(t.name, t.type_name) for t in module.TOPICS if t.direction == 'action server'}
    assert servers == actions
    text = module.node_help()
    listed = {line.split()[0] for line in text.split('\ntopics')[0].splitlines()
              if line.startswith('  ')}
    assert declared and declared <= listed, f'not in {key[1]} --help: {declared - listed}'
    for t in module.TOPICS:
        assert topics.relative(t.name) in text and t.type_name in text and qos_text(t.qos) in text


@pytest.mark.parametrize('key', sorted(NODES))
def test_node_executable_help_exits_0_with_the_generated_text(key, ros_domain):
    module = importlib.import_module(NODES[key][0])
    done = run_child([executable_path(*key), '--help'], env=ros_domain.env(),
                     capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout == module.node_help()
    assert done.stdout.startswith(f'usage: {key[1]} ')
    for p in module.PARAMS if hasattr(module, 'PARAMS') else module.ALL_PARAMS:
        assert f'  {p.name} ' in done.stdout


@pytest.mark.parametrize('key', CLIS)
def test_cli_help_exits_0(key, ros_domain):
    done = run_child([executable_path(*key), '--help'], env=ros_domain.env(),
                     capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith('usage:')


def test_record_help_lists_every_parameter(ros_domain):
    from landair_sim.record_node import PARAMETERS
    done = run_child([executable_path('landair_sim', 'record'), '--help'],
                     env=ros_domain.env(), capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    for name in PARAMETERS:
        assert f'  {name} ' in done.stdout, name
    assert '--include-hidden-topics' in done.stdout


def test_a_bad_parameter_still_exits_2_naming_it(ros_domain):
    done = run_child([executable_path('landair_sim', 'viz'), '--ros-args', '-p',
                      'no_such_parameter:=1.0'], env=ros_domain.env(), capture_output=True,
                     text=True, timeout=120)
    assert done.returncode == 2
    assert 'no_such_parameter' in done.stdout + done.stderr


def test_every_controller_parameter_says_what_it_is_and_its_unit():
    """The controller's table comes from its config dataclasses: every scalar field carries a
    description (landair_model.params.described) that is more than its name, with a unit
    where it has one; a PID gain's unit is in its loop's units."""
    import dataclasses

    from landair_control import controller_step
    from landair_control.controller import ControllerConfig
    from landair_control.lqr import LqrConfig
    from landair_control.pid import CascadeConfig, PidGains
    from landair_common.interface import unit_of
    for cls in (ControllerConfig, CascadeConfig, LqrConfig, PidGains):
        for f in dataclasses.fields(cls):
            if f.name not in controller_step.SKIP:
                assert f.metadata.get('doc'), f'{cls.__name__}.{f.name} has no description'
    table = {p.name: p for p in controller_step.ALL_PARAMS}
    for p in table.values():
        assert p.description and p.description != p.name.rsplit('.', 1)[-1], p.name
    units = {'fusion_observer_time': 's', 'fusion_settle_speed': 'm/s', 'lqr.dev_thrust': 'N',
             'cascade.max_tilt': 'rad', 'cascade.vel_xy.kp': '1/s', 'cascade.vel_xy.ki': '1/s^2',
             'cascade.vel_z.out_limit': 'm/s^2', 'cascade.rate_yaw.i_limit': 'rad/s^2',
             'cascade.pos_z.d_tau': 's', 'hold_brake': '-'}
    assert {name: unit_of(table[name]) for name in units} == units


def test_the_control_container_refuses_a_bad_parameter_of_a_hosted_node(ros_domain, tmp_path):
    """Each hosted node checks its own key of the file: a typo in the planner's parameters
    exits 2 with one line naming it, and a file without the controller's key is refused."""
    import yaml
    bad = tmp_path / 'bad.yaml'
    bad.write_text(yaml.safe_dump({n: {'ros__parameters': {}} for n in ('fsm', 'controller')}
                                  | {'planner': {'ros__parameters': {'replan_sise': 1}}}))
    done = run_child([executable_path('landair_bringup', 'control_container'), '--ros-args',
                      '--params-file', str(bad)], env=ros_domain.env(), capture_output=True,
                     text=True, timeout=120)
    assert done.returncode == 2, done.stdout + done.stderr
    assert 'replan_sise' in done.stdout + done.stderr
    partial = tmp_path / 'partial.yaml'
    partial.write_text(yaml.safe_dump({n: {'ros__parameters': {}} for n in ('fsm', 'planner')}))
    done = run_child([executable_path('landair_bringup', 'control_container'), '--ros-args',
                      '--params-file', str(partial)], env=ros_domain.env(),
                     capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stdout + done.stderr
    assert "'controller'" in done.stderr, done.stderr
