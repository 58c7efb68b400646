"""The `plant` executable: the coupled-dynamics plant as a ROS 2 node that owns /clock.

Wiring only: parameters -> one frozen config -> the core Plant -> publishers, subscriptions and
timers. Physics lives in landair_sim.plant; message building in landair_sim.conversions; command
validation in landair_sim.command_check; the lockstep bookkeeping in landair_common.lockstep.

What a viewer needs, as robot_state_publisher would give it: the URDF generated from the plant
parameters (landair_sim.robot_model) latched on /robot_description, its fixed joints latched on
/tf_static, and on /tf (every ``tf_every`` steps) odom -> base_link and the moving joints from the
joint states, whose wheel positions are the integrated wheel angles. None of it is read back into
the physics: the lockstep results are the same bit for bit (tests/test_pure_loop.py).

Stepping modes (parameter ``stepping``):
- ``lockstep``: the plant publishes state k (and /clock = t_k), then integrates [t_k, t_k+1) only
  when the actuator command and the servo command tagged step k have arrived (the inputs listed
  in ``lockstep_inputs``). While waiting it re-publishes state k every ``resend_period`` wall
  seconds. A run is then the same whatever the machine load. With ``start_subscribers`` N > 0
  state 0 itself waits (commands are rejected until then, field ``step``) until
  /landair/plant_state has matched N subscriptions, at most ``start_wait`` wall seconds: the
  orchestra sets N to the stack's subscribers, the recorder among them, so that none misses the
  first steps (only /landair/plant_state is counted). With ``start_paused`` step 0 is
  integrated only after a call of the ``~/start`` service (std_srvs/Trigger), so that a first
  goal sent on the FSM's answer to state 0 is waiting in the FSM before step 0.
- ``free_run``: a steady-clock timer steps the plant at ``rate_factor`` x real time with the
  latest valid commands.
In both modes a rejected command is counted per field, logged (throttled) and the last valid
command is held; after ``command_timeout`` simulated seconds without a valid command the
actuators go to safe idle (rotors stopped, drive torque zero, full brake; servos hold and keep the
pins as they are). A /landair/disturbance wrench is in force for ``disturbance_timeout``
simulated seconds after it arrived (0 = until the next one), like a command.

Run identity and command sources (landair_common.lockstep): every PlantState carries the
plant's ``run_id`` (random per start unless set). A command stamped with another nonzero run_id
is rejected (field ``run_id``) and does not answer the step. On each command topic the plant
follows one source: the first nonzero ``source_id`` that answers the step in progress (the
FSM's or the controller's incarnation); any other source, a hand tool's 0 included, is then
rejected (field ``source_id``), counted, and named on /diagnostics with the nodes publishing on
the topic. In lockstep a command tagged with a step the plant has not reached is rejected
(field ``step``) before anything of it is used: no participant can have seen that state, so it
is a stray or garbled command (e.g. bytes of another CDR encoding, which Fast CDR decodes into
other values), and it never becomes the input in force nor the source followed. The command
topics are taken raw and deserialized by the node: malformed CDR (cut short, a bad length) is
rejected and counted (field ``cdr``; a typed subscription would have it dropped by rmw_fastrtps
without a trace); an empty payload never arrives at all (README, Reliability). This
stops a second local publisher (a stray tool, a second FSM) from moving the arms or rotors; a
hostile process that copies the source_id is stopped only by SROS2 access control, which is not
on the registries here. With ``answer_timeout`` > 0 the lockstep plant exits (status 1) after
that many wall seconds without any command: it never spins on alone.
"""
import dataclasses
import functools
import math
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from landair_msgs.msg import ActuatorCommand, PlantState, ServoCommand, ServoFeedback
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger
from tf2_msgs.msg import TFMessage

from landair_common import qos, topics
from landair_common.interface import Topic, help_text
from landair_sim import conversions, physical_params, terrain_params
from landair_sim.robot_model import TF_EVERY, WheelAngles, robot_model
from landair_sim.command_check import CommandRejected, check_disturbance
from landair_sim.held_inputs import HeldInputs
from landair_common.lockstep import LockstepError, StepGate, incarnation
from landair_common.node_main import run_node
from landair_model.params import ParameterError
from landair_common.params_ros import ConfigError, Param, declare
from landair_sim.plant import ActuatorInput, Disturbance, Plant
from landair_common.stack_node import StackNode
from landair_model.terrain import terrain_from_values

# Called (std_srvs/Trigger) to let a plant started with start_paused integrate step 0.
START_SERVICE = '~/start'

PARAMS = (
    Param('plant_config', '', 'plant parameter YAML (plant: ros__parameters:); "" = built-in'),
    Param('physics_rate_hz', 1000.0, 'physics integration rate, Hz', 50.0, 20000.0),
    Param('control_rate_hz', 250.0, 'control (step protocol) rate, Hz', 10.0, 2000.0),
    Param('stepping', 'lockstep', 'stepping mode', choices=('lockstep', 'free_run')),
    Param('lockstep_inputs', 'actuator,servo', 'answers awaited per step in lockstep',
          choices=('actuator,servo', 'actuator', 'servo')),
    Param('rate_factor', 1.0, 'free-run speed as a multiple of real time', 0.01, 1000.0),
    Param('resend_period', 0.5, 'lockstep: wall seconds before state k is sent again', 0.01,
          60.0),
    Param('start_subscribers', 0,
          'lockstep: the first state waits until /landair/plant_state has this many matched '
          'subscriptions (0 = at once)', 0, 1000),
    Param('start_wait', 20.0,
          'lockstep: wall seconds start_subscribers is waited for, then the plant starts anyway '
          '(warned)', 0.0, 3600.0),
    Param('start_paused', False,
          'lockstep: step 0 is integrated only after a call of ~/start (state 0 is published '
          'and answered as always)'),
    Param('command_timeout', 0.5, 'simulated seconds without a valid command before idle', 0.0,
          3600.0),
    Param('disturbance_timeout', 0.5,
          'simulated seconds a /landair/disturbance wrench stays in force (0 = until the next)',
          0.0, 3600.0),
    Param('run_id', 0, 'run identity on every PlantState (0 = a random one at start)', 0,
          2 ** 32 - 1),
    Param('answer_timeout', 300.0,
          'lockstep: wall seconds without any command before the plant exits (0 = never)', 0.0,
          1e6),
    Param('duration', 0.0, 'simulated seconds to run, then hold (0 = no limit)', 0.0, 1e6),
    Param('publish_every', 1, 'publish odom, imu and joint states every N steps', 1, 1000),
    Param('tf_every', TF_EVERY, 'publish /tf on the steps that are multiples of N', 1, 1000),
    Param('diagnostics_period', 1.0, 'simulated seconds between diagnostics', 0.01, 3600.0),
    *terrain_params.SHAPE,
    *terrain_params.FRICTION,
    Param('initial_x', 0.0, 'initial CoM x in odom, m', -1000.0, 1000.0),
    Param('initial_y', 0.0, 'initial CoM y in odom, m', -1000.0, 1000.0),
    Param('initial_yaw', 0.0, 'initial yaw, rad', -math.pi, math.pi),
    Param('initial_arms', 'folded', 'initial arm configuration', choices=('folded', 'unfolded')),
    Param('disturbance_force', 0.0, 'scenario disturbance magnitude at the CoM, N', 0.0, 500.0),
    Param('disturbance_start', 0.0, 'simulated time the scenario disturbance starts, s', 0.0,
          1e6),
    Param('disturbance_duration', 0.0, 'its duration, s (0 = until the end)', 0.0, 1e6),
    Param('disturbance_until_touchdown', False,
          'the scenario disturbance also ends at the first step with all four wheels in contact'),
    Param('max_disturbance_force', 500.0, 'largest accepted /landair/disturbance force, N', 0.0,
          1e4),
    Param('max_disturbance_torque', 200.0, 'largest accepted disturbance torque, N m', 0.0, 1e4),
)

# Every endpoint of the node (tests/test_node_help.py checks the node creates exactly these).
TOPICS = (
    Topic('publishes', topics.CLOCK, ClockMsg, qos.CLOCK, 'simulation time t_k, every step'),
    Topic('publishes', topics.PLANT_STATE, PlantState, qos.STATE,
          'full plant state k (the lockstep protocol), every step and every re-send'),
    Topic('publishes', topics.ODOM, Odometry, qos.STATE, 'CoM pose in odom, body twist'),
    Topic('publishes', topics.IMU, Imu, qos.STATE, 'ideal IMU at the CoM, frame base_link'),
    Topic('publishes', topics.JOINT_STATES, JointState, qos.STATE,
          'fold angles, lock pins, integrated wheel angles, steering'),
    Topic('publishes', topics.SERVO_FEEDBACK, ServoFeedback, qos.STATE, 'servo and pin state'),
    Topic('publishes', topics.DIAGNOSTICS, DiagnosticArray, qos.EVENTS,
          'rejected commands, sources followed, faults'),
    Topic('publishes', topics.TF, TFMessage, qos.TF,
          'odom -> base_link and the moving joints of the URDF, every tf_every steps'),
    Topic('publishes', topics.TF_STATIC, TFMessage, qos.STATIC, 'the fixed joints, once'),
    Topic('publishes', topics.ROBOT_DESCRIPTION, String, qos.STATIC,
          'URDF generated from the plant parameters, once'),
    Topic('subscribes', topics.ACTUATOR_COMMAND, ActuatorCommand, qos.COMMAND,
          'rotor speeds, drive, steering, brake (answers step k)'),
    Topic('subscribes', topics.SERVO_COMMAND, ServoCommand, qos.COMMAND,
          'fold targets and lock pins (answers step k)'),
    Topic('subscribes', topics.DISTURBANCE, WrenchStamped, qos.COMMAND,
          'external wrench at the CoM (frame odom or base_link)'),
    Topic('service server', START_SERVICE, Trigger, qos.REQUESTS,
          'with start_paused: integrate step 0 once it is answered (again: success, already '
          'started; success false without start_paused)'),
)


def node_help():
    """The ``plant --help`` text, from PARAMS and TOPICS."""
    return help_text('plant', __doc__, PARAMS + physical_params.PARAMS, TOPICS)


@dataclasses.dataclass(frozen=True)
class PlantNodeConfig:
    plant_config: str
    physics_rate_hz: float
    control_rate_hz: float
    stepping: str
    lockstep_inputs: str
    rate_factor: float
    resend_period: float
    start_subscribers: int
    start_wait: float
    start_paused: bool
    command_timeout: float
    disturbance_timeout: float
    run_id: int
    answer_timeout: float
    duration: float
    publish_every: int
    tf_every: int
    diagnostics_period: float
    seed: int
    slope_deg: float
    slope_heading: float
    slope_start: float
    roughness_class: str
    friction_flat: float
    friction_slope: float
    initial_x: float
    initial_y: float
    initial_yaw: float
    initial_arms: str
    disturbance_force: float
    disturbance_start: float
    disturbance_duration: float
    disturbance_until_touchdown: bool
    max_disturbance_force: float
    max_disturbance_torque: float


class RejectionCounter:
    """Counts rejected commands per field (published on /diagnostics)."""

    def __init__(self):
        self.by_field = {}
        self.total = 0

    def add(self, topic, field):
        key = f'{topic}.{field}'
        self.by_field[key] = self.by_field.get(key, 0) + 1
        self.total += 1


class PlantNode(StackNode):

    def __init__(self, **kwargs):
        super().__init__('plant', **kwargs)
        values = declare(self, PARAMS + physical_params.PARAMS)
        self.cfg = PlantNodeConfig(**{p.name: values[p.name] for p in PARAMS})
        cfg = self.cfg
        # physical parameters: the ones given on this node over the plant_config file
        given = {name: values[name] for name in self.given_parameters()
                 if name in physical_params.NAMES}
        try:
            self.params = physical_params.plant_params(cfg.plant_config, given)
        except (ValueError, OSError) as exc:   # ParameterError, UnicodeDecodeError, YAML
            raise ConfigError(f"plant_config '{cfg.plant_config}': {exc}") from exc
        try:
            terrain = terrain_from_values(dataclasses.asdict(cfg))
            self.plant = Plant(self.params, terrain, physics_rate_hz=cfg.physics_rate_hz,
                               control_rate_hz=cfg.control_rate_hz)
            self.plant.reset(position=(cfg.initial_x, cfg.initial_y, None), yaw=cfg.initial_yaw,
                             arms=cfg.initial_arms, on_ground=True)
        except ValueError as exc:   # ParameterError too: rates, terrain, initial pose
            raise ConfigError(str(exc)) from exc
        out = self.plant.output()
        self.inputs = HeldInputs(self.params, out.arm_fold_angle, cfg.seed, cfg.disturbance_force,
                                 cfg.disturbance_start, cfg.disturbance_duration,
                                 cfg.disturbance_until_touchdown)
        self.last_valid = {'actuator': 0.0, 'servo': 0.0}   # sim s of the last valid command
        self.topic_force = np.zeros(3)
        self.topic_torque = np.zeros(3)
        self.topic_wrench_time = 0.0     # sim s the /landair/disturbance wrench arrived
        self.run_id = cfg.run_id or incarnation()
        self.sources = {}                # command topic -> source_id followed
        self.rogues = {}                 # command topic -> source_ids rejected
        self.last_answer_wall = time.monotonic()
        self.rejected = RejectionCounter()
        self.fault = ''
        self.gate = StepGate(cfg.lockstep_inputs.split(','))
        self.next_diagnostics = 0.0
        self.done = False
        # What a viewer needs (robot_state_publisher's outputs, from the same joint positions):
        # the URDF and the fixed joints once, latched; /tf with the joint states. Nothing of it
        # is read back into the physics.
        self.model = robot_model(self.params)
        self.wheel_angles = WheelAngles()

        self.pub_clock = self.create_publisher(ClockMsg, topics.CLOCK, qos.CLOCK)
        self.pub_state = self.create_publisher(PlantState, topics.PLANT_STATE, qos.STATE)
        self.pub_odom = self.create_publisher(Odometry, topics.ODOM, qos.STATE)
        self.pub_imu = self.create_publisher(Imu, topics.IMU, qos.STATE)
        self.pub_joints = self.create_publisher(JointState, topics.JOINT_STATES, qos.STATE)
        self.pub_servo = self.create_publisher(ServoFeedback, topics.SERVO_FEEDBACK, qos.STATE)
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.EVENTS)
        self.pub_tf = self.create_publisher(TFMessage, topics.TF, qos.TF)
        self.pub_tf_static = self.create_publisher(TFMessage, topics.TF_STATIC, qos.STATIC)
        self.pub_description = self.create_publisher(String, topics.ROBOT_DESCRIPTION,
                                                     qos.STATIC)
        self.pub_description.publish(conversions.robot_description_msg(self.model))
        self.pub_tf_static.publish(conversions.tf_static_msg(self.model,
                                                             conversions.time_msg(0.0)))
        # Command inputs: where a user's own controller plugs in, a QoS mismatch is warned about
        # (StackNode creates everything else without event handlers). They are taken raw and
        # deserialized here, so that malformed CDR is rejected and counted (field ``cdr``)
        # instead of being dropped by the rmw without a trace.
        for msg_type, topic, role, callback in (
                (ActuatorCommand, topics.ACTUATOR_COMMAND, 'actuator_command',
                 functools.partial(self.on_command, 'actuator')),
                (ServoCommand, topics.SERVO_COMMAND, 'servo_command',
                 functools.partial(self.on_command, 'servo')),
                (WrenchStamped, topics.DISTURBANCE, 'disturbance', self.on_disturbance)):
            self.create_subscription(msg_type, topic, self.decoded(msg_type, role, callback),
                                     qos.COMMAND, raw=True,
                                     event_callbacks=self.incompatible_qos_warning(topic))
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        if cfg.stepping == 'lockstep':
            self.create_timer(cfg.resend_period, self.resend, clock=steady)
            if cfg.answer_timeout > 0:
                self.create_timer(min(1.0, cfg.answer_timeout / 4.0), self.check_answers,
                                  clock=steady)
        else:
            self.create_timer(self.plant.dt_control / cfg.rate_factor, self.free_run_tick,
                              clock=steady)
        self.started = not (cfg.stepping == 'lockstep' and cfg.start_subscribers > 0)
        self.paused = cfg.stepping == 'lockstep' and cfg.start_paused
        self.create_service(Trigger, START_SERVICE, self.on_start, qos_profile=qos.REQUESTS)
        if self.started:
            self.publish_output(self.plant.output())
        else:
            self.start_since = time.monotonic()
            self.start_timer = self.create_timer(0.01, self.start_when_subscribed, clock=steady)
        self.get_logger().info(
            f'plant up: {cfg.stepping}, physics {cfg.physics_rate_hz:g} Hz, control '
            f'{cfg.control_rate_hz:g} Hz ({self.plant.substeps} substeps), slope '
            f'{cfg.slope_deg:g} deg, arms {cfg.initial_arms}, run_id {self.run_id:#010x}'
            + ('' if self.started else f'; state 0 waits for {cfg.start_subscribers} '
               f'subscriptions to {topics.PLANT_STATE} (at most {cfg.start_wait:g} s)')
            + ('; paused until ~/start' if self.paused else ''))

    def start_when_subscribed(self):
        """Lockstep with start_subscribers: publish state 0 once /landair/plant_state has
        matched that many subscriptions (a recorder that matched after state 0 would miss the
        first steps), or after start_wait wall seconds with a warning naming the count."""
        if self.started:
            return
        matched = self.pub_state.get_subscription_count()
        waited = time.monotonic() - self.start_since
        if matched < self.cfg.start_subscribers and waited < self.cfg.start_wait:
            return
        if matched < self.cfg.start_subscribers:
            self.get_logger().warning(
                f'{topics.PLANT_STATE} has {matched} of the {self.cfg.start_subscribers} '
                f'subscriptions awaited after {waited:.1f} s (start_wait): starting anyway')
        self.started = True
        self.start_timer.cancel()
        self.last_answer_wall = time.monotonic()
        self.publish_output(self.plant.output())
        self.get_logger().info(f'state 0 published, {matched} subscriptions to '
                               f'{topics.PLANT_STATE} after {waited:.2f} s')

    # -- inputs -------------------------------------------------------------------------------
    def decoded(self, msg_type, role, callback):
        """A raw-bytes callback: ``callback(message)`` for CDR that deserializes as
        ``msg_type``, else a rejection of field ``cdr`` naming the size and rmw's reason."""
        def on_raw(data):
            try:
                msg = deserialize_message(data, msg_type)
            except Exception as exc:   # noqa: B902 - RMWError naming the type; nothing else
                reason = ' '.join(str(exc).split())
                self.reject(role, CommandRejected('cdr', f'malformed CDR ({len(data)} bytes): '
                                                  f'{reason}'))
                return
            callback(msg)
        return on_raw

    def reject(self, topic, exc):
        self.rejected.add(topic, exc.field)
        self.get_logger().error(f'rejected {topic} (held the last valid command): {exc}',
                                throttle_duration_sec=1.0)

    def stale(self, step):
        """Lockstep: an answer for a step already integrated (a re-sent duplicate) is ignored, so
        it can never replace the command of the step in progress."""
        if self.cfg.stepping == 'lockstep' and step < self.gate.step:
            self.gate.late += 1
            return True
        return False

    def foreign(self, topic, msg):
        """True (rejected, counted, logged) for a command of another run or source."""
        run, source = int(msg.run_id), int(msg.source_id)
        if run and run != self.run_id:
            self.rejected.add(topic, 'run_id')
            self.get_logger().error(f'rejected {topic} of run {run:#010x} (this run is '
                                    f'{self.run_id:#010x})', throttle_duration_sec=1.0)
            return True
        followed = self.sources.get(topic)
        if followed is None:
            if source:
                self.sources[topic] = source
                self.get_logger().info(f'{topic}: following source {source:#010x}')
            return False
        if source == followed:
            return False
        self.rejected.add(topic, 'source_id')
        self.rogues.setdefault(topic, set()).add(source)
        self.get_logger().error(f'rejected {topic} from source {source:#010x} (following '
                                f'{followed:#010x})', throttle_duration_sec=1.0)
        return True

    def premature(self, topic, msg):
        """True (rejected, counted, logged) for a lockstep command of a step not reached yet,
        whatever its run or source: none of it is used (not its values, not its source)."""
        if self.cfg.stepping != 'lockstep':
            return False
        if not self.started:
            self.reject(topic, CommandRejected('step', f'step {int(msg.step)}: the plant has not '
                                               'published its first state yet'))
            return True
        if int(msg.step) <= self.gate.step:
            return False
        self.reject(topic, CommandRejected('step', f'step {int(msg.step)} is ahead of the plant '
                                           f'(at step {self.gate.step})'))
        return True

    def check_answers(self):
        silent = time.monotonic() - self.last_answer_wall
        if not self.done and silent > self.cfg.answer_timeout:
            self.get_logger().fatal(f'no lockstep command for {silent:.0f} s (answer_timeout '
                                    f'{self.cfg.answer_timeout:g} s): exiting')
            self.request_exit(1)

    def check_stamp(self, msg):
        """Lockstep: a stamped command answering step k must carry t_k (a stale or future
        stamp is rejected like a bad field: the last valid command is held, the step is
        answered). An all-zero stamp is a hand tool's and is not checked."""
        stamp = msg.header.stamp
        if self.cfg.stepping != 'lockstep' or (stamp.sec == 0 and stamp.nanosec == 0):
            return
        t = stamp.sec + stamp.nanosec * 1e-9
        if int(msg.step) == self.gate.step and abs(t - self.plant.time) > 1e-6:
            raise CommandRejected('header.stamp', f'{t:.6f} s is not the time of step '
                                  f'{self.gate.step} ({self.plant.time:.6f} s)')

    def on_command(self, kind, msg):
        """An ActuatorCommand (kind 'actuator') or ServoCommand ('servo'): ignored when it is
        early, of another run or source, or of a step already answered; otherwise checked and
        held as the input in force (a bad one is rejected and the last valid one held), and it
        answers its step either way."""
        topic = f'{kind}_command'
        if self.premature(topic, msg) or self.foreign(topic, msg) or self.stale(msg.step):
            return
        self.last_answer_wall = time.monotonic()
        try:
            self.check_stamp(msg)
            if kind == 'actuator':
                self.inputs.accept_actuator(msg)
            else:
                self.inputs.accept_servo(msg)
        except CommandRejected as exc:
            self.reject(topic, exc)
        else:
            self.last_valid[kind] = self.plant.time
        self.answer(kind, msg.step)

    def on_disturbance(self, msg):
        w = msg.wrench
        try:
            force, torque = check_disturbance(
                (w.force.x, w.force.y, w.force.z), (w.torque.x, w.torque.y, w.torque.z),
                msg.header.frame_id, self.cfg.max_disturbance_force,
                self.cfg.max_disturbance_torque)
        except CommandRejected as exc:
            self.reject('disturbance', exc)
            return
        self.topic_force = np.array(force)
        self.topic_torque = np.array(torque)
        self.topic_wrench_time = self.plant.time

    def answer(self, name, step):
        if self.cfg.stepping != 'lockstep' or name not in self.gate.required or self.done:
            return
        try:
            complete = self.gate.offer(name, step, True)
        except LockstepError as exc:
            self.get_logger().error(str(exc), throttle_duration_sec=1.0)
            return
        if complete and not self.paused:
            self.gate.take()
            self.advance()

    def on_start(self, request, response):
        """~/start (start_paused): integrate step 0 as soon as it is answered."""
        if not self.cfg.start_paused or self.cfg.stepping != 'lockstep':
            response.success = False
            response.message = 'not paused (start_paused is false, or not in lockstep)'
            return response
        if not self.paused:
            # A repeated call (the caller lost the first answer) succeeds too, and says so.
            response.success = True
            response.message = f'already started (at step {self.gate.step})'
            return response
        self.paused = False
        answered = self.gate.complete()
        response.success = True
        response.message = 'started' + ('' if answered else ': step 0 waits for its answers')
        self.get_logger().info(f'~/start: {response.message}')
        if answered:
            self.gate.take()
            self.advance()
        return response

    def take_failed(self, exc):
        self.rejected.add('message', 'take')
        self.get_logger().error(f'a received message could not be taken: {exc}',
                                throttle_duration_sec=1.0)

    # -- stepping -----------------------------------------------------------------------------
    def inputs_in_force(self):
        t = self.plant.time
        timeout = self.cfg.command_timeout
        actuator = self.inputs.actuator
        if timeout > 0.0 and t - self.last_valid['actuator'] > timeout:
            actuator = ActuatorInput.idle()
        topic_force, topic_torque = self.topic_force, self.topic_torque
        if (self.cfg.disturbance_timeout > 0.0
                and t - self.topic_wrench_time > self.cfg.disturbance_timeout):
            topic_force, topic_torque = np.zeros(3), np.zeros(3)
        force = topic_force + self.inputs.scenario_force(t, self.plant.output().wheel_contact)
        return actuator, self.inputs.servo, Disturbance(force=force, torque=topic_torque.copy())

    def advance(self):
        if self.done or self.fault:
            return
        actuator, servo, disturbance = self.inputs_in_force()
        try:
            out = self.plant.step(actuator, servo, disturbance)
        except (ValueError, FloatingPointError) as exc:
            self.fault = f'plant integration failed at t={self.plant.time:.3f} s: {exc}'
            self.get_logger().fatal(self.fault)
            self.publish_diagnostics()
            return
        if self.cfg.duration and self.plant.time >= self.cfg.duration - 1e-12:
            self.done = True
            self.get_logger().info(f'reached duration {self.cfg.duration:g} s; holding')
        self.publish_output(out)

    def free_run_tick(self):
        self.advance()

    def resend(self):
        if self.started and not self.done and not self.fault and self.gate.missing():
            self.publish_output(self.plant.output(), only_state=True)

    # -- outputs ------------------------------------------------------------------------------
    def publish_output(self, out, only_state=False):
        stamp = conversions.time_msg(out.t)
        self.pub_clock.publish(ClockMsg(clock=stamp))
        if not only_state:
            wheels = self.wheel_angles.update(out.step, out.t, out.wheel_speed)
            self.pub_servo.publish(conversions.servo_feedback_msg(out, stamp))
            if out.step % self.cfg.publish_every == 0:
                self.pub_odom.publish(conversions.odometry_msg(out, stamp))
                self.pub_imu.publish(conversions.imu_msg(out, stamp))
                self.pub_joints.publish(conversions.joint_state_msg(out, stamp, wheels))
            if out.step % self.cfg.tf_every == 0:
                self.pub_tf.publish(conversions.tf_msg(out, self.model, wheels, stamp))
        self.pub_state.publish(conversions.plant_state_msg(out, stamp, self.run_id))
        if out.t >= self.next_diagnostics:
            self.next_diagnostics = out.t + self.cfg.diagnostics_period
            self.publish_diagnostics()

    def publish_diagnostics(self):
        status = DiagnosticStatus(name='landair plant', hardware_id='landair_sim')
        if self.fault:
            status.level, status.message = DiagnosticStatus.ERROR, self.fault
        elif self.rejected.total:
            status.level = DiagnosticStatus.WARN
            status.message = f'{self.rejected.total} commands rejected'
        else:
            status.level, status.message = DiagnosticStatus.OK, 'ok'
        values = {'time': f'{self.plant.time:.3f}', 'step': str(self.plant.step_index),
                  'stepping': self.cfg.stepping, 'rejected_total': str(self.rejected.total),
                  'late_answers': str(self.gate.late), 'run_id': f'{self.run_id:#010x}'}
        for topic, source in sorted(self.sources.items()):
            values[f'source.{topic}'] = f'{source:#010x}'
        for topic, rogues in sorted(self.rogues.items()):
            values[f'rogue_sources.{topic}'] = ', '.join(f'{r:#010x}' for r in sorted(rogues))
            nodes = sorted(f'{i.node_namespace.rstrip("/")}/{i.node_name}'
                           for i in self.get_publishers_info_by_topic(
                               self.resolve_topic_name(topics.relative(
                                   getattr(topics, topic.upper())))))
            values[f'publishers.{topic}'] = ', '.join(nodes)
            if status.level == DiagnosticStatus.WARN:
                status.message += f'; {topic} from foreign sources rejected'
        values.update({f'rejected.{k}': str(v) for k, v in sorted(self.rejected.by_field.items())})
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = conversions.time_msg(self.plant.time)
        self.pub_diag.publish(msg)


def main(args=None):
    # A message rclpy fails to take is counted, not fatal (seen intermittently: 'Unable to
    # convert call argument'): bad input, the plant keeps stepping. Shutdown noise (a publish
    # on a context going away) never gets here: landair_common.shutdown ends the loop first.
    return run_node(PlantNode, 'plant', args, config_errors=(ConfigError, ParameterError),
                    on_error=_take_failed, help=node_help)


def _take_failed(node, exc):
    if not isinstance(exc, RuntimeError):
        raise exc
    node.take_failed(exc)


if __name__ == '__main__':
    raise SystemExit(main())
