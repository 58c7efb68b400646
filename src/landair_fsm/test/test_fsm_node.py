"""The fsm node in-process: a private rclpy Context, the test acting as the plant in lockstep.

The test publishes PlantState k (built from the kinematic servo model and point robot) and waits,
deadline-bounded, for the Mode and ServoCommand tagged k before it steps its models with that
command, as the plant does. Checked:
- one Mode and one ServoCommand per step, with the step's index and stamp; a re-sent state gets
  the cached answers without a second tick; the Mode is latched (a late subscriber gets it);
- refused goals through the Mission action: invalid (at once, no tick needed) and not allowed in
  the current state (at its first tick), with outcome REFUSED, the reason, and the state unchanged;
- a DRIVE_TO through the action folds the arms rear pair first (visible in the ServoCommands),
  drives and succeeds, with feedback on the way;
- loss of the plant state stream aborts the goal and latches the fault;
- the servo_feedback source reads /landair/servo_feedback, and feedback that stops fails a
  transform;
- a malformed PlantState is a fault, and the step is still answered.
"""
import math

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from landair_msgs.action import Mission
from landair_msgs.msg import Mode as ModeMsg
from landair_msgs.msg import PlantState, ServoCommand, ServoFeedback
from rclpy.action import ActionClient
from rclpy.parameter import Parameter

from landair_fsm.fsm_node import FsmNode
from landair_fsm.goals import GoalType
from landair_fsm.servo_model import KinematicRobot, ServoModel
from landair_common import qos, topics
from landair_common.messages import time_msg, time_of
from landair_common.testing import NodeHarness, private_context

DT = 0.02


def plant_state(k, servo, robot):
    msg = PlantState()
    msg.header.stamp = time_msg(k * DT)
    msg.header.frame_id = 'odom'
    msg.step = k
    p, v = robot.position, robot.velocity
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = map(float, p)
    msg.pose.orientation.w = 1.0
    msg.velocity_world.x, msg.velocity_world.y, msg.velocity_world.z = map(float, v)
    msg.arm_fold_angle = servo.angle.astype(float)
    msg.arm_fold_rate = servo.rate.astype(float)
    msg.lock_pin = servo.pin.astype(float)
    contact = robot.position[2] - robot.terrain <= robot.rest_height + 1e-9
    msg.wheel_contact = [bool(contact)] * 4
    msg.suspension_stroke = np.full(4, 0.02 if contact else 0.0)
    msg.height_above_ground = float(robot.position[2] - robot.terrain)
    msg.terrain_height = float(robot.terrain)
    return msg


def servo_feedback(k, servo, engaged=None):
    msg = ServoFeedback()
    msg.header.stamp = time_msg(k * DT)
    msg.fold_angle = servo.angle.astype(float)
    msg.fold_rate = servo.rate.astype(float)
    msg.lock_pin = servo.pin.astype(float)
    msg.pin_engaged = [bool(b) for b in (servo.pin >= 1.0 if engaged is None else engaged)]
    msg.pin_retracted = [bool(b) for b in servo.pin <= 0.0]
    return msg


class Harness(NodeHarness):
    """The fsm node and a test node in one private context and executor."""

    def __init__(self, folded=True, **params):
        super().__init__('fsm_node_test')
        overrides = [Parameter(k, value=v) for k, v in params.items()]
        self.fsm = self.add(FsmNode(context=self.context, parameter_overrides=overrides))
        self.pub_state = self.node.create_publisher(PlantState, topics.PLANT_STATE, qos.STATE)
        self.pub_feedback = self.node.create_publisher(ServoFeedback, topics.SERVO_FEEDBACK,
                                                       qos.STATE)
        self.modes, self.servos, self.feedback = [], [], []
        self.node.create_subscription(ModeMsg, topics.MODE, self.modes.append, qos.LATCHED)
        self.node.create_subscription(ServoCommand, topics.SERVO_COMMAND, self.servos.append,
                                      qos.COMMAND)
        self.client = ActionClient(self.node, Mission, topics.MISSION_ACTION)
        self.servo = ServoModel(folded=folded)
        self.robot = KinematicRobot()
        self.k = 0
        self.spin_until(lambda: self.fsm.count_subscribers(topics.SERVO_COMMAND) >= 1
                        and self.pub_state.get_subscription_count() >= 1
                        and self.client.server_is_ready(), 20.0, 'discovery')

    def answer(self, k):
        """Spin until the Mode and ServoCommand of step k have arrived; return them."""
        def found():
            mode = next((m for m in reversed(self.modes) if m.step == k), None)
            servo = next((s for s in reversed(self.servos) if s.step == k), None)
            return (mode, servo) if mode and servo else None
        return self.spin_until(found, 10.0, f'answers to step {k}')

    def lockstep(self, with_feedback=False):
        """One plant step: publish state k, wait for its answers, apply them, advance."""
        k = self.k
        if with_feedback:
            self.pub_feedback.publish(servo_feedback(k, self.servo))
        self.pub_state.publish(plant_state(k, self.servo, self.robot))
        mode, servo = self.answer(k)
        self.servo.command(servo.fold_target, servo.lock_engage)
        self.servo.step(DT)
        self.robot.step(self.fsm._last_out, DT)
        self.k += 1
        return mode, servo

    def send_goal(self, **fields):
        goal = Mission.Goal(**fields)
        feedback = []
        future = self.client.send_goal_async(goal, feedback_callback=feedback.append)
        handle = self.spin_until(lambda: future.done() and future.result(), 10.0,
                                 'goal response')
        assert handle.accepted
        return handle, handle.get_result_async(), feedback

    def close(self):
        self.client.destroy()
        super().close()


@pytest.fixture
def harness(request, ros_domain):
    params = getattr(request, 'param', {})
    h = Harness(**params)
    try:
        yield h
    finally:
        h.close()


def test_one_mode_and_servo_command_per_step_and_mode_is_latched(harness):
    h = harness
    for k in range(20):
        mode, servo = h.lockstep()
        assert mode.step == k and servo.step == k
        assert time_of(mode.header.stamp) == pytest.approx(k * DT)
        assert time_of(servo.header.stamp) == pytest.approx(k * DT)
        assert mode.mode == ModeMsg.STATIC and mode.name == 'STATIC'
        assert mode.arm_configuration == ModeMsg.ARMS_FOLDED and mode.fault == ''
        assert list(servo.lock_engage) == [True] * 4
        np.testing.assert_allclose(servo.fold_target, h.servo.folded)
    assert [m.step for m in h.modes] == list(range(20))
    assert h.fsm._ticks == 20

    # The plant re-sends state 19 while it waits: the cached answers again, no second tick.
    n_modes, n_servos = len(h.modes), len(h.servos)
    h.pub_state.publish(plant_state(19, h.servo, h.robot))
    h.spin_until(lambda: len(h.modes) > n_modes and len(h.servos) > n_servos, 10.0, 'resend')
    assert h.modes[-1].step == 19 and h.servos[-1].step == 19 and h.fsm._ticks == 20

    # A late subscriber gets the latched history (qos.LATCHED keeps the last 100), newest last:
    # the Mode in force is the last one it receives.
    late = []
    h.node.create_subscription(ModeMsg, topics.MODE, late.append, qos.LATCHED)
    h.spin_until(lambda: late and late[-1].step == 19, 10.0,
                 'the latched Mode for a late subscriber')
    assert late[-1].name == 'STATIC'
    assert [m.step for m in late] == sorted(m.step for m in late)


def test_refused_goals_through_the_action(harness):
    h = harness
    # Invalid on its own: refused at once, before any plant state.
    handle, result, _ = h.send_goal(type=GoalType.DRIVE_TO, target=_point(math.nan, 0, 0))
    res = h.spin_until(lambda: result.done() and result.result(), 10.0, 'refusal')
    assert res.status == GoalStatus.STATUS_ABORTED
    assert res.result.outcome == Mission.Result.REFUSED
    assert res.result.reason.startswith('target.x: not finite')

    h.lockstep()
    handle, result, _ = h.send_goal(type=GoalType.FLY_TO, target=_point(3, 0, 0), altitude=2.0)
    mode, _ = h.lockstep()
    res = h.spin_until(lambda: result.done() and result.result(), 10.0, 'refusal')
    assert res.result.outcome == Mission.Result.REFUSED
    assert 'FLY_TO is not allowed in STATIC' in res.result.reason
    assert res.result.final_mode == ModeMsg.STATIC
    assert mode.mode == ModeMsg.STATIC and mode.goal_id == 0 and mode.last_transition == ''


def _point(x, y, z):
    from geometry_msgs.msg import Point
    return Point(x=float(x), y=float(y), z=float(z))


@pytest.mark.parametrize('harness', [{'folded': False}], indirect=True)
def test_drive_to_folds_rear_first_drives_and_succeeds(harness):
    h = harness
    h.lockstep()
    handle, result, feedback = h.send_goal(type=GoalType.DRIVE_TO, target=_point(3, 0, 0),
                                           start_time=(h.k + 1) * DT)
    answers = []
    while not result.done():
        answers.append(h.lockstep())
        assert h.k < 2000, 'DRIVE_TO did not finish'
    res = h.spin_until(lambda: result.result(), 10.0, 'result')
    assert res.status == GoalStatus.STATUS_SUCCEEDED
    assert res.result.outcome == Mission.Result.SUCCEEDED and res.result.final_mode == 0
    assert abs(res.result.final_position.x - 3.0) < 0.5
    names = [m.name for m, _ in answers]
    visited = [n for i, n in enumerate(names) if i == 0 or names[i - 1] != n]
    assert visited == ['STATIC', 'TRANSFORM', 'DRIVE', 'STATIC']
    first_rear = next(i for i, (_, s) in enumerate(answers) if not all(s.lock_engage[2:]))
    first_front = next(i for i, (_, s) in enumerate(answers) if not all(s.lock_engage[:2]))
    assert first_rear < first_front
    assert all(s.lock_engage[2] and s.lock_engage[3] for _, s in answers[first_front:])
    drive = next(m for m, _ in answers if m.name == 'DRIVE')
    assert drive.arm_configuration == ModeMsg.ARMS_FOLDED and drive.target_position.x == 3.0
    assert drive.target_speed == 1.0 and drive.goal_id == 1
    steps = {f.feedback.transform_step for f in feedback}
    assert 'fold RL+RR' in steps and {'TRANSFORM', 'DRIVE'} <= {f.feedback.mode_name
                                                                for f in feedback}


@pytest.mark.parametrize('harness', [{'state_timeout': 0.5}], indirect=True)
def test_stream_loss_aborts_the_goal_and_latches_the_fault(harness):
    h = harness
    h.lockstep()
    handle, result, _ = h.send_goal(type=GoalType.DRIVE_TO, target=_point(10, 0, 0))
    mode, _ = h.lockstep()
    mode, _ = h.lockstep()
    assert mode.name == 'DRIVE'
    res = h.spin_until(lambda: result.done() and result.result(), 10.0, 'abort on stream loss')
    assert res.status == GoalStatus.STATUS_ABORTED
    assert res.result.outcome == Mission.Result.ABORTED
    assert res.result.reason.startswith('plant state stream lost')
    last = h.modes[-1]
    assert last.fault.startswith('plant state stream lost') and last.name == 'STATIC'
    assert last.last_transition == 'DRIVE -> STATIC'


@pytest.mark.parametrize('harness', [{'servo_feedback_source': 'servo_feedback'}],
                         indirect=True)
def test_servo_feedback_source_and_feedback_that_stops(harness):
    h = harness
    # The ServoFeedback says RL's pin is out; the PlantState's travel says all are in.
    h.pub_feedback.publish(servo_feedback(0, h.servo, engaged=[True, True, False, True]))
    h.spin_until(lambda: h.fsm._feedback, 10.0, 'servo feedback received')
    h.pub_state.publish(plant_state(0, h.servo, h.robot))
    mode, servo = h.answer(0)
    assert mode.arm_configuration == ModeMsg.ARMS_MOVING
    h.k = 1
    h.lockstep(with_feedback=True)
    mode, _ = h.lockstep(with_feedback=True)
    assert mode.arm_configuration == ModeMsg.ARMS_FOLDED

    handle, result, _ = h.send_goal(type=GoalType.TAKEOFF, altitude=2.0)
    while not h.modes[-1].transform_step.startswith('unfold'):
        h.lockstep(with_feedback=True)
        assert h.k < 500
    # The feedback stream stops; the plant state goes on.
    for _ in range(20):
        mode, servo = h.lockstep(with_feedback=False)
        if result.done():
            break
    res = h.spin_until(lambda: result.done() and result.result(), 10.0, 'transform failure')
    assert res.result.outcome == Mission.Result.FAILED
    assert 'servo feedback lost' in res.result.reason
    assert mode.fault == res.result.reason and mode.name == 'STATIC'
    assert all(servo.lock_engage)


def test_malformed_plant_state_is_a_fault_and_still_answered(harness):
    h = harness
    h.lockstep()
    bad = plant_state(1, h.servo, h.robot)
    bad.pose.position.x = math.nan
    h.pub_state.publish(bad)
    mode, servo = h.answer(1)
    assert mode.fault.startswith('bad plant state at step 1: position must be finite')
    assert all(servo.lock_engage) and mode.name == 'STATIC'


def test_cancel_through_the_action_stops_the_drive(harness):
    h = harness
    h.lockstep()
    handle, result, _ = h.send_goal(type=GoalType.DRIVE_TO, target=_point(10, 0, 0))
    for _ in range(5):
        mode, _ = h.lockstep()
    assert mode.name == 'DRIVE'
    cancel = handle.cancel_goal_async()
    h.spin_until(lambda: cancel.done(), 10.0, 'cancel response')
    assert len(cancel.result().goals_canceling) == 1
    while not result.done():
        mode, _ = h.lockstep()
        assert h.k < 100
    res = h.spin_until(lambda: result.result(), 10.0, 'result')
    assert res.status == GoalStatus.STATUS_CANCELED
    assert res.result.outcome == Mission.Result.ABORTED
    assert res.result.reason == 'canceled by the client'
    assert mode.name == 'STATIC' and mode.last_transition_reason == 'canceled by the client'


@pytest.mark.parametrize('overrides,words', [
    ({'settle_time': -1.0}, "parameter 'settle_time'"),
    ({'folded_angles': [2.0, 2.0, 2.0]}, "parameter 'folded_angles' must have 4 values"),
    ({'servo_feedback_source': 'imu'}, "'servo_feedback_source' = 'imu' is not one of"),
    ({'min_altitude': 0.3}, "'min_altitude' = 0.3 m must exceed 'takeoff_height'"),
])
def test_bad_parameters_stop_the_node_naming_the_parameter(overrides, words, ros_domain):
    from landair_common.params_ros import ConfigError
    with private_context() as context:
        with pytest.raises(ConfigError) as info:
            FsmNode(context=context, parameter_overrides=[Parameter(k, value=v)
                                                          for k, v in overrides.items()])
        assert words in str(info.value), str(info.value)


def test_sim_time_by_default_unless_overridden(ros_domain):
    with private_context() as context:
        default = FsmNode(context=context)
        assert default.get_parameter('use_sim_time').value is True
        default.destroy_node()
        wall = FsmNode(context=context,
                       parameter_overrides=[Parameter('use_sim_time', value=False)])
        assert wall.get_parameter('use_sim_time').value is False
        wall.destroy_node()


def test_a_failed_goal_after_a_succeeded_one_keeps_the_node_alive(harness):
    """rclpy fixes a log call site's severity at its first call; a site that logged a success at
    info and then a refusal at warning raised inside the callback and killed the node."""
    h = harness
    h.lockstep()
    _, result, _ = h.send_goal(type=GoalType.DRIVE_TO, target=_point(0.5, 0, 0),
                               start_time=(h.k + 1) * DT)
    while not result.done():
        h.lockstep()
        assert h.k < 2000, 'DRIVE_TO did not finish'
    assert h.spin_until(lambda: result.result(), 10.0, 'result').result.outcome == (
        Mission.Result.SUCCEEDED)
    _, result, _ = h.send_goal(type=GoalType.FLY_TO, target=_point(3, 0, 0), altitude=2.0)
    for _ in range(3):
        h.lockstep()
    res = h.spin_until(lambda: result.done() and result.result(), 10.0, 'refusal')
    assert res.result.outcome == Mission.Result.REFUSED
    mode, servo = h.lockstep()
    assert mode.step == servo.step == h.k - 1


def test_a_stray_plant_state_of_another_run_is_ignored_and_counted(harness):
    # Issue 14.1: one PlantState with a higher step from another plant (a second plant, a
    # replay) used to be adopted: every real state after it was 'stale' and the stack stalled.
    h = harness
    for _ in range(5):
        h.lockstep()
    stray = plant_state(10_000, h.servo, h.robot)
    stray.run_id = 0xDEAD
    h.pub_state.publish(stray)
    h.spin_until(lambda: h.fsm._run.foreign == 1, 10.0, 'the stray state to be counted')
    for _ in range(5):
        mode, servo = h.lockstep()            # the real run goes on, step by step
    assert mode.step == 9 and servo.step == 9 and servo.run_id == 0
    assert servo.source_id == h.fsm._source_id != 0
    assert not any(m.step == 10_000 for m in h.modes)
    assert '1 PlantState of other runs ignored (0x0000dead)' in h.fsm._run.describe()


def test_a_burst_of_100_goals_gets_an_answer_for_every_goal(harness):
    # Issue 14.3: with rclpy's default service queue (keep-last 10) only about ten of a burst
    # of goals got any answer; the other clients hung. Every goal must be accepted or refused.
    h = harness
    h.lockstep()
    client = ActionClient(h.node, Mission, topics.MISSION_ACTION,
                          goal_service_qos_profile=qos.REQUESTS,
                          result_service_qos_profile=qos.REQUESTS,
                          cancel_service_qos_profile=qos.REQUESTS)
    try:
        h.spin_until(client.server_is_ready, 20.0, 'the action server')
        sent = [client.send_goal_async(Mission.Goal(type=GoalType.DRIVE_TO,
                                                    target=_point(2.0 + i, 0, 0)))
                for i in range(100)]
        h.spin_until(lambda: all(f.done() for f in sent), 120.0, 'an answer to every goal')
        handles = [f.result() for f in sent]
        assert all(handle.accepted for handle in handles)
        results = [handle.get_result_async() for handle in handles]
        # The first goal waits for its start (the next tick); one waiting goal at a time, so
        # the 99 others are refused, each with the reason.
        h.spin_until(lambda: sum(r.done() for r in results) == 99, 120.0, '99 refusals')
        assert not results[0].done()
        for r in results[1:]:
            assert r.result().result.outcome == Mission.Result.REFUSED
            assert 'one waiting goal at a time' in r.result().result.reason
        cancel = handles[0].cancel_goal_async()
        h.spin_until(cancel.done, 20.0, 'the cancel response')
        h.lockstep()
        h.lockstep()
        res = h.spin_until(lambda: results[0].done() and results[0].result(), 20.0,
                           'the result of the canceled first goal')
        assert res.status == GoalStatus.STATUS_CANCELED
    finally:
        client.destroy()
