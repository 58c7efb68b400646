"""In-process tests of the `planner` and `controller` nodes in the lockstep protocol.

A probe node, the node under test and one executor share a private rclpy Context (on the
session's private, loopback-only domain); every wait is a deadline-bounded spin loop. The inputs
are real plant states (landair_sim.plant, converted by landair_sim.conversions as the plant node
does); the expected outputs come from independent instances of the cores fed the same inputs.
"""
import math

import numpy as np
import pytest
from geometry_msgs.msg import Point
from rclpy.parameter import Parameter

from landair_control.planner import planner_config_for
from landair_control.controller import Controller, ControllerConfig, Setpoint
from landair_control.controller_node import ControllerNode
from landair_control.conversions import segments_from_msg, state_from_msg, trajectory_msg
from landair_control.planner import JltPlanner, KinematicState
from landair_control.planner_node import PlannerNode
from landair_control.segments import sample
from landair_model.modes import Mode
from landair_msgs.msg import ActuatorCommand, PlannerStatus, PlantState, Trajectory
from landair_msgs.msg import Mode as ModeMsg
from landair_sim import conversions as sim_conv
from landair_common import qos, topics
from landair_model.params import load_plant_params
from landair_common.params_ros import ConfigError
from landair_sim.plant import Plant
from landair_model.terrain import Terrain, TerrainParams
from landair_common.testing import NodeHarness, private_context

PARAMS = load_plant_params()
TOUCHDOWN = (2.0, 0.0, 0.0)


def plant_state(z=3.0, step=0):
    plant = Plant(PARAMS, Terrain(TerrainParams(slope_deg=0.0)))
    out = plant.reset(position=(-1.0, 0.0, z), on_ground=False,
                      rotor_speed=[PARAMS.hover_rotor_speed] * 4)
    msg = sim_conv.plant_state_msg(out)
    msg.step = step
    msg.header.stamp = sim_conv.time_msg(step * 0.004)
    return msg


def mode_msg(step, mode, goal_id, target, slope=0.0):
    msg = ModeMsg()
    msg.header.stamp = sim_conv.time_msg(step * 0.004)
    msg.step = step
    msg.mode = int(mode)
    msg.name = mode.name
    msg.goal_id = goal_id
    msg.target_position = Point(x=float(target[0]), y=float(target[1]), z=float(target[2]))
    msg.slope_angle = slope
    return msg


class Harness(NodeHarness):
    """A planner or controller node (``tested``) and a probe node that plays the rest of the
    stack, in one private context and executor."""

    def __init__(self, node_cls):
        super().__init__('control_test_probe')
        self.got = {'traj': [], 'status': [], 'cmd': []}
        p = self.node
        p.create_subscription(Trajectory, topics.TRAJECTORY, self.got['traj'].append,
                              qos.LATCHED)
        p.create_subscription(PlannerStatus, topics.PLANNER_STATUS, self.got['status'].append,
                              qos.COMMAND)
        p.create_subscription(ActuatorCommand, topics.ACTUATOR_COMMAND, self.got['cmd'].append,
                              qos.COMMAND)
        self.pub_state = p.create_publisher(PlantState, topics.PLANT_STATE, qos.STATE)
        self.pub_mode = p.create_publisher(ModeMsg, topics.MODE, qos.LATCHED)
        self.pub_status = p.create_publisher(PlannerStatus, topics.PLANNER_STATUS, qos.COMMAND)
        self.pub_traj = p.create_publisher(Trajectory, topics.TRAJECTORY, qos.LATCHED)
        self.tested = self.add(node_cls(context=self.context))

    def connect(self, publishers, subscribed):
        self.spin_until(lambda: all(pub.get_subscription_count() >= 1 for pub in publishers)
                        and all(self.node.count_publishers(t) >= 1 for t in subscribed),
                        20.0, 'discovery')


@pytest.fixture
def planner_harness():
    h = Harness(PlannerNode)
    try:
        h.connect([h.pub_state, h.pub_mode], [topics.PLANNER_STATUS, topics.TRAJECTORY])
        yield h
    finally:
        h.close()


@pytest.fixture
def controller_harness():
    h = Harness(ControllerNode)
    try:
        h.connect([h.pub_state, h.pub_mode, h.pub_status, h.pub_traj],
                  [topics.ACTUATOR_COMMAND])
        yield h
    finally:
        h.close()


def test_planner_answers_each_step_and_plans_a_new_landing_goal(planner_harness):
    h = planner_harness
    state = plant_state(step=0)
    h.pub_state.publish(state)
    h.pub_mode.publish(mode_msg(0, Mode.HOVERING, 1, (-1.0, 0.0, 3.0)))
    h.spin_until(lambda: any(s.step == 0 for s in h.got['status']), 10.0, 'status 0')
    assert h.got['status'][-1].revision == 0 and not h.got['status'][-1].planning
    # Step 1: a LAND goal in TRAJECTORY_PLANNING -> a trajectory (revision 1), then status 1.
    state1 = plant_state(step=1)
    h.pub_state.publish(state1)
    h.pub_mode.publish(mode_msg(1, Mode.TRAJECTORY_PLANNING, 2, TOUCHDOWN))
    h.spin_until(lambda: h.got['traj'] and any(s.step == 1 for s in h.got['status']), 10.0,
                 'trajectory and status 1')
    status = [s for s in h.got['status'] if s.step == 1][0]
    traj = h.got['traj'][-1]
    assert status.revision == traj.revision == 1 and status.planning
    assert traj.feasible and traj.goal_id == 2 and traj.step == 1
    # The published segments are exactly those of an independent planner core on the same state.
    view = state_from_msg(state1)
    cfg = planner_config_for(PARAMS)
    plan = JltPlanner(cfg).plan_landing(KinematicState(view.position, view.velocity_world),
                                        TOUCHDOWN, 0.0, 0.0, 0.0,
                                        floor_height=min(view.terrain_height, TOUCHDOWN[2]))
    segs = segments_from_msg(traj)
    assert len(segs) == len(plan.segments)
    for t in np.linspace(0.0, plan.duration, 25):
        for x, y in zip(sample(segs, t), sample(plan.segments, t)):
            np.testing.assert_allclose(x, y, atol=1e-12)
    assert traj.jerk_cost == pytest.approx(plan.jerk_cost)
    # The same goal in LANDING keeps the revision; a re-sent state gets the cached answer.
    n = len(h.got['status'])
    h.pub_state.publish(state1)
    h.spin_until(lambda: len(h.got['status']) > n, 10.0, 'the re-sent answer')
    assert h.got['status'][-1].step == 1 and h.got['status'][-1].revision == 1
    h.pub_state.publish(plant_state(step=2))
    h.pub_mode.publish(mode_msg(2, Mode.LANDING, 2, TOUCHDOWN))
    h.spin_until(lambda: any(s.step == 2 for s in h.got['status']), 10.0, 'status 2')
    assert h.got['status'][-1].revision == 1 and len(h.got['traj']) == 1


def test_planner_refuses_non_finite_state(planner_harness):
    h = planner_harness
    bad = plant_state(step=0)
    bad.pose.position.x = math.nan
    h.pub_state.publish(bad)
    h.pub_mode.publish(mode_msg(0, Mode.TRAJECTORY_PLANNING, 2, TOUCHDOWN))
    h.spin_until(lambda: h.got['status'], 10.0, 'status 0')
    assert h.got['status'][-1].revision == 0 and 'refused' in h.got['status'][-1].reason
    assert not h.got['traj']


def status_msg(step, revision):
    msg = PlannerStatus()
    msg.header.stamp = sim_conv.time_msg(step * 0.004)
    msg.step = step
    msg.revision = revision
    msg.planning = revision > 0
    return msg


def test_controller_command_equals_the_core_and_waits_for_its_trajectory(controller_harness):
    h = controller_harness
    state = plant_state(step=0)
    h.pub_state.publish(state)
    h.pub_mode.publish(mode_msg(0, Mode.HOVERING, 1, (-1.0, 0.0, 3.0)))
    h.pub_status.publish(status_msg(0, 0))
    h.spin_until(lambda: h.got['cmd'], 10.0, 'command 0')
    cmd = h.got['cmd'][-1]
    core = Controller(ControllerConfig(kind='fusion'), PARAMS)
    view = state_from_msg(state)
    expected = core.step(view.t, 0.004, view, Mode.HOVERING,
                         Setpoint(position=(-1.0, 0.0, 3.0), goal_id=1))
    assert cmd.step == 0
    np.testing.assert_allclose(cmd.rotor_speed, expected.rotor_speed, rtol=1e-12)
    assert cmd.brake == expected.brake
    # Step 1 names revision 1 before its trajectory exists: no command until it arrives.
    plan = JltPlanner(planner_config_for(PARAMS)).plan_landing(
        KinematicState(view.position, view.velocity_world), TOUCHDOWN, 0.0, 0.0, 0.0, 0.0)
    traj = trajectory_msg(plan, 1, 2, 1, sim_conv.time_msg(0.004), 0.004)
    h.pub_state.publish(plant_state(step=1))
    h.pub_mode.publish(mode_msg(1, Mode.TRAJECTORY_PLANNING, 2, TOUCHDOWN))
    h.pub_status.publish(status_msg(1, 1))
    h.spin_for(0.5)
    assert all(c.step == 0 for c in h.got['cmd'])
    h.pub_traj.publish(traj)
    h.spin_until(lambda: any(c.step == 1 for c in h.got['cmd']), 10.0, 'command 1')
    assert max(h.got['cmd'][-1].rotor_speed) > 0.0


def test_controller_answers_non_finite_state_with_the_safe_command(controller_harness):
    h = controller_harness
    bad = plant_state(step=0)
    bad.velocity_world.z = math.inf
    h.pub_state.publish(bad)
    h.pub_mode.publish(mode_msg(0, Mode.HOVERING, 1, (-1.0, 0.0, 3.0)))
    h.pub_status.publish(status_msg(0, 0))
    h.spin_until(lambda: h.got['cmd'], 10.0, 'command 0')
    cmd = h.got['cmd'][-1]
    assert list(cmd.rotor_speed) == [0.0] * 4 and cmd.brake == 1.0
    assert h.tested.refused == 1


def test_bad_parameters_raise_config_error_naming_them():
    with private_context() as context:
        with pytest.raises(ConfigError, match='mode'):
            ControllerNode(context=context, parameter_overrides=[
                Parameter('mode', value='lqr')])
        with pytest.raises(ConfigError, match='max_tilt'):
            ControllerNode(context=context, parameter_overrides=[
                Parameter('cascade.max_tilt', value=3.0)])
        with pytest.raises(ConfigError, match='max_jerk_xy'):
            PlannerNode(context=context, parameter_overrides=[
                Parameter('max_jerk_xy', value=-1.0)])
