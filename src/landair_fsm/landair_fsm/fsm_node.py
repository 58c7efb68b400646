"""The `fsm` executable: the mode state machine as a ROS 2 node taking part in the lockstep.

Wiring only: parameters -> one frozen config -> the core ModeMachine -> publishers,
subscriptions, the Mission action server and two steady-clock timers (stream watchdog,
diagnostics between ticks). The logic is in
landair_fsm.machine, .sequencer, .land_detector and .goals.

Lockstep part: every PlantState with step k (sim time t_k in its stamp) is one tick at t_k; the
node answers with landair_msgs/Mode (latched) and landair_msgs/ServoCommand, both tagged step k.
A PlantState of a step already answered (the plant re-sends state k while it waits) gets the
cached answers again, without a second tick.

Servo feedback (``servo_feedback_source``): ``plant_state`` (default) reads arm angle, rate and
pin travel of the PlantState itself (pins engaged / retracted by ``pin_engaged_threshold`` /
``pin_retracted_threshold``): the sample is exactly that of step k, so runs are reproducible.
``servo_feedback`` uses the newest /landair/servo_feedback message stamped at or before t_k (its
own pin_engaged / pin_retracted flags), as on hardware; its age is judged by the core
(``servo_feedback_timeout``); until the first one arrives the PlantState is used. ServoFeedback
is always subscribed: its saturation flags go to /diagnostics.

Mission action: every goal is accepted by the action server; its goal, cancel and result
services keep every request (qos.REQUESTS, keep-all: a burst of goals is never dropped by the
middleware, each client gets an answer). The core holds one active and one waiting goal; a goal
beyond those is refused with the reason. A goal the core refuses (invalid,
or not allowed in the state it starts in) is finished at once with action status ABORTED and
result outcome REFUSED with the reason; the FSM state is unchanged. Results of the other
outcomes: SUCCEEDED (status succeeded), FAILED and ABORTED (status aborted, or canceled after a
cancel request).

Diagnostics: /diagnostics every ``diagnostics_period`` simulated seconds, from the tick (and
at a tick whose fault changed), so a clean run's bag holds the same number of them whatever the
machine load (a wall-time period made the count follow the load: 229 against 166 in two
recordings of one seed). What changes between ticks (states of another run or stale ones, a
lost stream: the lockstep may be stalled then, and simulated time with it) is published from a
steady-clock check every ``diagnostics_period`` wall seconds, only when it changed.

Stream loss: a steady-clock timer checks that PlantState messages keep arriving; after
``state_timeout`` wall seconds without one (while a goal exists or after the first state) the
core latches the fault, aborts the goals and goes to its safe state; the Mode is re-published
with the fault.
"""
import dataclasses
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from landair_msgs.action import Mission
from landair_msgs.msg import Mode as ModeMsg
from landair_msgs.msg import PlantState, ServoCommand, ServoFeedback
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.clock import Clock, ClockType

from landair_fsm import config as core_config
from landair_fsm.errors import ConfigError as CoreConfigError
from landair_fsm.errors import GoalRefused, InputError
from landair_fsm.conversions import (goal_from_request, mode_msg, result_msg,
                                     sample_from_feedback, sample_from_plant_state,
                                     servo_msg, tick_input)
from landair_fsm.goals import GoalOutcome
from landair_fsm.machine import ModeMachine
from landair_common.lockstep import RunFollower, incarnation
from landair_common.node_main import run_node
from landair_common import qos, topics
from landair_common.interface import Topic, help_text, sim_time_topics
from landair_common.messages import time_msg, time_of
from landair_common.params_ros import ConfigError, Param, declare
from landair_common.stack_node import StackNode

NODE_PARAMS = (
    Param('servo_feedback_source', 'plant_state',
          'where the sequencer reads servo feedback: the PlantState (reproducible) or '
          '/landair/servo_feedback', choices=('plant_state', 'servo_feedback')),
    Param('pin_engaged_threshold', 1.0,
          'plant_state source: pin travel at or above which a pin counts as engaged, 1 (the '
          "plant's own pin_engaged is travel >= 1)", 0.5, 1.0),
    Param('pin_retracted_threshold', 0.0,
          'plant_state source: pin travel at or below which a pin counts as retracted, 1 (the '
          "plant's own pin_retracted is travel <= 0)", 0.0, 0.5),
    # Why 10 s: the fsm README, "Stream loss".
    Param('state_timeout', 10.0,
          'wall seconds without a PlantState before the stream counts as lost', 0.05, 3600.0),
    Param('feedback_period', 0.1,
          'simulated seconds between Mission feedback messages (and on every mode change)', 0.0,
          3600.0),
    Param('diagnostics_period', 1.0,
          'simulated seconds between /diagnostics messages (wall seconds between checks for '
          'changes off the tick)', 0.05, 3600.0),
)


CORE_PARAMS = tuple(core_config.SPECS.values())
PARAMS = CORE_PARAMS + NODE_PARAMS


@dataclasses.dataclass(frozen=True)
class NodeConfig:
    """Every parameter of the node: the core's (validated FsmConfig) and the node's own."""
    core: core_config.FsmConfig
    servo_feedback_source: str
    pin_engaged_threshold: float
    pin_retracted_threshold: float
    state_timeout: float
    feedback_period: float
    diagnostics_period: float


class FsmNode(StackNode):

    def __init__(self, **kwargs):
        super().__init__('fsm', **kwargs)
        self.default_to_sim_time()
        values = declare(self, PARAMS)
        try:
            core = core_config.FsmConfig.make(
                **{k: v for k, v in values.items() if k in core_config.SPECS})
        except CoreConfigError as exc:
            raise ConfigError(str(exc)) from exc
        self.cfg = NodeConfig(core=core, **{p.name: values[p.name] for p in NODE_PARAMS})
        self.machine = ModeMachine(self.cfg.core)

        self._feedback = []          # recent ServoFeedback samples, oldest first
        self._saturated = [False] * 4
        self._last_step = None
        self._last_stamp = None
        self._last_out = None
        self._cache = None           # (Mode, ServoCommand) of the last answered step
        self._resends = 0
        self._ticks = 0
        self._run = RunFollower()        # the plant run followed (landair_common.lockstep)
        self._source_id = incarnation()  # this FSM's incarnation, on every ServoCommand
        self._stale_states = 0
        self._started_wall = time.monotonic()
        self._last_state_wall = None
        self._stream_lost = False
        self._stream_fault = ''
        self._next_feedback = 0.0
        self._next_diagnostics = 0.0   # simulated s of the next periodic /diagnostics
        # _diag_state() of the last /diagnostics; a clean start says nothing off the tick
        self._diag_published = ('', 0, 0)
        self._next_key = 1
        self._handles = {}           # key -> ServerGoalHandle
        self._keys = {}              # goal uuid bytes -> key
        self._results = {}           # key -> Mission.Result waiting for delivery

        self.pub_mode = self.create_publisher(ModeMsg, topics.MODE, qos.LATCHED)
        self.pub_servo = self.create_publisher(ServoCommand, topics.SERVO_COMMAND, qos.COMMAND)
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.EVENTS)
        self.create_subscription(PlantState, topics.PLANT_STATE, self.on_plant_state, qos.STATE)
        self.create_subscription(ServoFeedback, topics.SERVO_FEEDBACK, self.on_servo_feedback,
                                 qos.STATE)
        self.action = ActionServer(
            self, Mission, topics.relative(topics.MISSION_ACTION),
            execute_callback=self._deliver_result,
            goal_callback=lambda request: GoalResponse.ACCEPT,
            handle_accepted_callback=self.on_goal_accepted, cancel_callback=self.on_cancel,
            goal_service_qos_profile=qos.REQUESTS, result_service_qos_profile=qos.REQUESTS,
            cancel_service_qos_profile=qos.REQUESTS)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(min(0.25, self.cfg.state_timeout / 4.0), self.check_stream,
                          clock=steady)
        self.create_timer(self.cfg.diagnostics_period, self.check_diagnostics, clock=steady)
        self.get_logger().info(
            f'fsm up: servo feedback from {self.cfg.servo_feedback_source}, initial mode '
            f'{self.cfg.core.mission.initial_mode}, state timeout {self.cfg.state_timeout:g} s')

    # -- plant streams ------------------------------------------------------------------------
    def on_servo_feedback(self, msg):
        self._saturated = [bool(b) for b in msg.fold_saturated]
        if self.cfg.servo_feedback_source != 'servo_feedback':
            return
        try:
            sample = sample_from_feedback(msg)
        except InputError as exc:
            self.get_logger().error(f'ignored bad ServoFeedback: {exc}', throttle_duration_sec=1.0)
            return
        self._feedback.append(sample)
        del self._feedback[:-64]

    def on_plant_state(self, msg):
        if not self._run.follows(msg.run_id):
            # A stray state (a second plant, a replay): never adopted, never feeds the watchdog.
            self.get_logger().error(self._run.describe(), throttle_duration_sec=1.0)
            return
        step = int(msg.step)
        if self._last_step is not None and step < self._last_step:
            # Out of order within the run followed: stale, ignored (the watchdog is not fed).
            self._stale_states += 1
            self.get_logger().error(f'stale PlantState step {step} after step '
                                    f'{self._last_step} ignored', throttle_duration_sec=1.0)
            return
        self._last_state_wall = time.monotonic()
        self._stream_lost = False
        if step == self._last_step:
            if self._cache is not None:
                self._resends += 1
                self.pub_mode.publish(self._cache[0])
                self.pub_servo.publish(self._cache[1])
            return
        now = time_of(msg.header.stamp)
        try:
            out = self.machine.tick(now, tick_input(msg, self._sample_for(msg, now)))
        except InputError as exc:
            out, events = self.machine.external_fault(f'bad plant state at step {step}: {exc}')
            self.get_logger().error(out.fault if out else str(exc), throttle_duration_sec=1.0)
            self._finish_events(events)
            if out is None:
                return
        self._ticks += 1
        self._last_step, self._last_stamp, self._last_out = step, msg.header.stamp, out
        mode = mode_msg(out, step, msg.header.stamp)
        servo = servo_msg(out, step, msg.header.stamp, self._run.run_id, self._source_id)
        self._cache = (mode, servo)
        self.pub_mode.publish(mode)
        self.pub_servo.publish(servo)
        for tr in out.transitions:
            self.get_logger().info(f'{tr.text} at t={tr.time:.3f} s: {tr.reason}')
        self._publish_feedback(out)
        self._finish_events(out.events)
        if now >= self._next_diagnostics or self._diag_state() != self._diag_published:
            if now >= self._next_diagnostics:
                self._next_diagnostics = now + self.cfg.diagnostics_period
            self.publish_diagnostics()

    def _sample_for(self, msg, now):
        if self.cfg.servo_feedback_source == 'servo_feedback':
            fitting = [s for s in self._feedback if s.stamp <= now + 1e-9]
            if fitting:
                return fitting[-1]
        return sample_from_plant_state(msg, self.cfg.pin_engaged_threshold,
                                       self.cfg.pin_retracted_threshold)

    def check_stream(self):
        """Steady-clock watchdog: a lost plant state stream is a fault, never a silent wait."""
        if self._stream_lost:
            return
        ref = self._last_state_wall if self._last_state_wall is not None else self._started_wall
        silent = time.monotonic() - ref
        waiting = self.machine.active_key is not None or self.machine.pending_key is not None
        if silent <= self.cfg.state_timeout or (self._last_state_wall is None and not waiting):
            return
        self._stream_lost = True
        what = 'lost' if self._last_state_wall is not None else 'never received'
        reason = (f'plant state stream {what}: no PlantState for {silent:.1f} s (wall, '
                  f'state_timeout {self.cfg.state_timeout:g} s)')
        self.get_logger().error(reason)
        self._stream_fault = reason
        out, events = self.machine.external_fault(reason)
        if out is not None:
            self._last_out = out
            mode = mode_msg(out, self._last_step, self._last_stamp)
            self._cache = (mode, self._cache[1]) if self._cache else None
            self.pub_mode.publish(mode)
        self._finish_events(events)

    # -- mission action -----------------------------------------------------------------------
    def on_goal_accepted(self, goal_handle):
        key = self._next_key
        self._next_key += 1
        self._keys[bytes(goal_handle.goal_id.uuid)] = key
        self._handles[key] = goal_handle
        try:
            self.machine.submit_goal(key, goal_from_request(goal_handle.request))
        except GoalRefused as exc:
            mode = self._last_out.mode if self._last_out is not None else 0
            self._deliver(key, Mission.Result(outcome=int(GoalOutcome.REFUSED), reason=str(exc),
                                              final_mode=int(mode)))

    def on_cancel(self, goal_handle):
        key = self._keys.get(bytes(goal_handle.goal_id.uuid))
        if key is not None and self.machine.cancel_goal(key):
            return CancelResponse.ACCEPT
        return CancelResponse.REJECT

    def _finish_events(self, events):
        for ev in events:
            self._deliver(ev.key, result_msg(ev))
            text = (f'goal {ev.goal_id or ev.key} {ev.goal_type.name} {ev.outcome.name}: '
                    f'{ev.reason}')
            # rclpy fixes the severity of a call site at its first call: one site per severity.
            if ev.outcome == GoalOutcome.SUCCEEDED:
                self.get_logger().info(text)
            else:
                self.get_logger().warning(text)

    def _deliver(self, key, result):
        handle = self._handles.pop(key, None)
        if handle is None:
            return
        self._results[key] = result
        handle.execute()  # runs _deliver_result, which sets the terminal state

    def _deliver_result(self, goal_handle):
        key = self._keys.pop(bytes(goal_handle.goal_id.uuid), None)
        result = self._results.pop(key, None)
        if result is None:
            goal_handle.abort()
            return Mission.Result(outcome=int(GoalOutcome.ABORTED), reason='no result recorded')
        if result.outcome == GoalOutcome.SUCCEEDED:
            goal_handle.succeed()
        elif goal_handle.is_cancel_requested:
            goal_handle.canceled()
        else:
            goal_handle.abort()
        return result

    def _publish_feedback(self, out):
        fb = out.feedback
        if fb is None or fb.key not in self._handles:
            return
        if out.now < self._next_feedback and not out.transitions:
            return
        self._next_feedback = out.now + self.cfg.feedback_period
        self._handles[fb.key].publish_feedback(Mission.Feedback(
            mode=int(out.mode), mode_name=out.mode.name, transform_step=out.transform_step,
            distance_to_target=fb.distance_to_target, elapsed=fb.elapsed))

    # -- diagnostics --------------------------------------------------------------------------
    def _diag_state(self):
        """What a /diagnostics message must not leave unsaid for long: the fault and the
        counts of states ignored (not the re-sends, which follow the load)."""
        fault = self._last_out.fault if self._last_out is not None else self._stream_fault
        return fault, self._run.foreign, self._stale_states

    def check_diagnostics(self):
        """Steady clock: publish what changed off the tick (the lockstep may be stalled)."""
        if self._diag_state() != self._diag_published:
            self.publish_diagnostics()

    def publish_diagnostics(self):
        out = self._last_out
        self._diag_published = self._diag_state()
        status = DiagnosticStatus(name='landair fsm', hardware_id='landair_fsm')
        if out is None and self._stream_fault:
            status.level, status.message = DiagnosticStatus.ERROR, self._stream_fault
        elif out is None:
            status.level, status.message = DiagnosticStatus.WARN, 'no plant state yet'
        elif out.fault:
            status.level, status.message = DiagnosticStatus.ERROR, out.fault
        else:
            status.level, status.message = DiagnosticStatus.OK, out.mode.name
        values = {'ticks': str(self._ticks), 'resent_answers': str(self._resends),
                  'last_step': str(self._last_step),
                  'run_id': 'none' if self._run.run_id is None else f'{self._run.run_id:#010x}',
                  'foreign_states': str(self._run.foreign),
                  'stale_states': str(self._stale_states),
                  'source_id': f'{self._source_id:#010x}',
                  'servo_feedback_source': self.cfg.servo_feedback_source,
                  'fold_saturated': ','.join(str(b).lower() for b in self._saturated)}
        if out is not None:
            values.update({'mode': out.mode.name, 'arm_configuration': out.arm_configuration.name,
                           'arm_detail': out.arm_detail, 'transform_step': out.transform_step,
                           'land_stage': out.land_stage.name, 'goal_id': str(out.goal_id),
                           'goal_status': out.goal_status.name,
                           'rotors_enabled': str(out.rotors_enabled).lower(),
                           'drive_enabled': str(out.drive_enabled).lower(),
                           'last_transition': out.last_transition})
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self._last_stamp or time_msg(0.0)
        self.pub_diag.publish(msg)


# Every endpoint of the node (tests/test_node_help.py checks the node creates exactly these).
TOPICS = (
    Topic('publishes', topics.MODE, ModeMsg, qos.LATCHED, 'mode k, goal id, transform phase'),
    Topic('publishes', topics.SERVO_COMMAND, ServoCommand, qos.COMMAND,
          'fold targets and lock pins, step k (answers the lockstep)'),
    Topic('publishes', topics.DIAGNOSTICS, DiagnosticArray, qos.EVENTS,
          'stream loss, saturated servos, goals'),
    Topic('subscribes', topics.PLANT_STATE, PlantState, qos.STATE, 'plant state k (one tick)'),
    Topic('subscribes', topics.SERVO_FEEDBACK, ServoFeedback, qos.STATE,
          'servo and pin feedback (servo_feedback_source)'),
    Topic('action server', topics.MISSION_ACTION, Mission, qos.REQUESTS,
          'mission goals DRIVE_TO, TAKEOFF, FLY_TO, HOVER, LAND (goal, cancel and result '
          'services keep-all)'),
    *sim_time_topics()[:1],
)


def node_help():
    """The ``fsm --help`` text, from PARAMS and TOPICS."""
    return help_text('fsm', __doc__, PARAMS, TOPICS)


def main(args=None):
    return run_node(FsmNode, 'fsm', args, help=node_help)


if __name__ == '__main__':
    raise SystemExit(main())
