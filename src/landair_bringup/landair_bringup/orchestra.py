"""Launch-free orchestration: a set of ROS processes started, watched and stopped in order.

No ``ros2 launch``: each node is a child process (landair_common.process.ManagedProcess, its own
session, stopped by PID with SIGINT -> SIGTERM -> SIGKILL and deadlines), found the way
``ros2 run`` finds it (executable_path), with its ROS parameters in a generated params YAML
(``--ros-args --params-file``), all in one DomainLease's ROS_DOMAIN_ID with loopback-only
discovery. The orchestrator itself joins the same domain through ``StackMonitor``: one rclpy
node in a private context (signal handlers off: the orchestrator handles Ctrl-C) that

- pre-announces topics (publishers with the role QoS of landair_common.qos that never publish), so
  the recorder subscribes before the real publisher exists (the plant's topics: the plant is
  started last); the announcers are removed once the recorder is subscribed;
- watches heartbeats: per node a topic whose messages must keep coming while the run is live;
  the lockstep participants carry a step, so a stall is blamed on the first participant of the
  lockstep chain (plant -> fsm -> planner -> controller) that has not answered the plant's step;
- reports progress (mode changes, simulation time, real-time factor).

Every wait is bounded (``Orchestra.spin_until``: deadline, TimeoutError naming what was awaited)
and checks health on every pass: a child that exits raises ``NodeExited`` naming it, its PID,
its exit status and the tail of its log; a stalled one ``NodeStalled``. ``Orchestra.shutdown``
stops the children in reverse start order with the recorder last (so the bag is finished), then
checks that no process of any child's session is left (``orphans``); survivors are killed by PID
and reported.
"""
import dataclasses
import enum
import json
import os
import signal
import time

import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from landair_msgs.msg import (ActuatorCommand, Mode, PlannerStatus, PlantState, ServoCommand,
                              ServoFeedback, Trajectory)
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import MarkerArray

from landair_bringup import progress
from landair_common import loopback, qos, topics
from landair_common.messages import time_of
from landair_common.process import (ManagedProcess, executable_path, proc_text, proc_texts,
                                    stat_fields)

# Type and QoS role of every topic the stack publishes (what the recorder is primed with).
TOPIC_TYPES = {
    topics.CLOCK: (Clock, qos.CLOCK),
    topics.PLANT_STATE: (PlantState, qos.STATE),
    topics.ODOM: (Odometry, qos.STATE),
    topics.IMU: (Imu, qos.STATE),
    topics.JOINT_STATES: (JointState, qos.STATE),
    topics.SERVO_FEEDBACK: (ServoFeedback, qos.STATE),
    topics.ACTUATOR_COMMAND: (ActuatorCommand, qos.COMMAND),
    topics.SERVO_COMMAND: (ServoCommand, qos.COMMAND),
    topics.MODE: (Mode, qos.LATCHED),
    topics.TRAJECTORY: (Trajectory, qos.LATCHED),
    topics.PLANNER_STATUS: (PlannerStatus, qos.COMMAND),
    topics.DIAGNOSTICS: (DiagnosticArray, qos.EVENTS),
    topics.MARKERS: (MarkerArray, qos.STATE),
    topics.TF: (TFMessage, qos.TF),
    topics.TF_STATIC: (TFMessage, qos.STATIC),
    topics.ROBOT_DESCRIPTION: (String, qos.STATIC),
}
RECORDER = 'record'
# The monitor reads every Mode message (goal start times are taken from them): transient local
# to get the latched one, with a history deep enough that none is overwritten unread.
MODE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=500,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)
MODE_NAMES = ('STATIC', 'TRANSFORM', 'DRIVE', 'TAKEOFF', 'FLYING', 'HOVERING',
              'TRAJECTORY_PLANNING', 'LANDING')


class RunOutcome(enum.Enum):
    """How a run ended (the process exit status of run.py follows from it)."""
    SUCCEEDED = 'succeeded'          # every goal succeeded
    GOAL_FAILED = 'goal_failed'      # a goal was refused, failed, aborted or timed out
    NODE_FAILED = 'node_failed'      # a node exited or stopped answering
    TIMEOUT = 'timeout'              # a wall-clock deadline (readiness, start-up) passed
    INTERRUPTED = 'interrupted'      # Ctrl-C / SIGTERM to the orchestrator
    CONFIG_ERROR = 'config_error'    # refused before anything started


class StackError(RuntimeError):
    """A node of the stack failed. ``node`` names it; the message says how."""

    def __init__(self, node, message):
        super().__init__(message)
        self.node = node


class NodeExited(StackError):
    """A child process ended while the run needed it."""


class NodeStalled(StackError):
    """A node is alive but stopped publishing (or answering the lockstep)."""


@dataclasses.dataclass(frozen=True)
class Heartbeat:
    """A topic a node must keep publishing. msg_type, qos: how to subscribe; step: the message
    has a lockstep ``step`` field; clock: it is /clock (the plant's step from its time)."""
    topic: str
    msg_type: type
    qos: object
    step: bool = False
    clock: bool = False


@dataclasses.dataclass(frozen=True)
class NodeSpec:
    """One child process. argv: the full command line (see ``ros_node``); heartbeat: or None;
    critical: the run fails when it exits; stop_timeouts: (SIGINT, SIGTERM) deadlines in s;
    hosted: ((node name, Heartbeat or None), ...) of the nodes a container process hosts, each
    watched under its own name (a lockstep chain names them, not the process)."""
    name: str
    argv: tuple
    heartbeat: Heartbeat = None
    critical: bool = True
    stop_timeouts: tuple = (10.0, 5.0)
    hosted: tuple = ()


def ros_node(name, package, executable, params_file=None, extra_args=(), heartbeat=None,
             critical=True, stop_timeouts=(10.0, 5.0), namespace=topics.ROOT, hosted=(),
             parameters=()):
    """NodeSpec of an installed executable (the ros2-run lookup), parameters from a file and
    then ``parameters`` ((name, value) pairs, ``-p name:=value``, over the file's), the
    whole node (or every node of a container, ``hosted``) moved into ``namespace``
    (landair_common.topics.namespace_args)."""
    argv = [executable_path(package, executable), *extra_args]
    ros_args = (['--params-file', params_file] if params_file else []) + [
        a for name, value in parameters for a in ('-p', f'{name}:={value}')] + (
        topics.namespace_args(namespace))
    if ros_args:
        argv += ['--ros-args', *ros_args]
    return NodeSpec(name, tuple(argv), heartbeat, critical, tuple(stop_timeouts), tuple(hosted))


def write_params_file(path, params, namespace=topics.ROOT):
    """Write {node: {name: value}} as a ROS params YAML (``<node>: ros__parameters:``; keys
    ``/<namespace>/<node>`` for a robot in another namespace than the root). Every node gets its
    key, even with no parameters: a node refuses a file without its key (another node's file,
    landair_common.params_files)."""
    namespace = topics.check_namespace(namespace)
    prefix = '' if namespace == topics.ROOT else namespace + '/'
    doc = {prefix + node: {'ros__parameters': dict(values)} for node, values in params.items()}
    with open(path, 'w', encoding='utf-8') as f:
        yaml.safe_dump(doc, f, sort_keys=True)
    return path


def session_members(sid):
    """PIDs of live processes whose session id is ``sid`` (Linux /proc)."""
    out = []
    for pid, stat in proc_texts('stat'):
        rest = stat_fields(stat)        # state ppid pgrp session ...
        if len(rest) > 3 and rest[0] != 'Z' and int(rest[3]) == sid:
            out.append(pid)
    return out


def pid_alive(pid):
    """True while ``pid`` exists and is not a zombie."""
    stat = proc_text(pid, 'stat')
    return stat is not None and stat_fields(stat)[0] != 'Z'


def log_tail(text, lines=12):
    tail = [ln for ln in text.strip().splitlines()][-lines:]
    return '\n'.join('    ' + ln for ln in tail)


class StackMonitor:
    """The orchestrator's own ROS node (private context, the run's domain). Not thread-safe.

    domain_id: the lease's id; control_hz: the plant's step rate (step of a /clock time);
    say: progress printer (callable taking a string) or None; namespace: the robot's
    (landair_common.topics.namespace_args, given to the monitor's context too: the methods take
    and give the root-namespace names of landair_common.topics).
    """

    def __init__(self, domain_id, control_hz=250.0, say=None, name='landair_bringup',
                 namespace=topics.ROOT):
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        loopback.apply_default()     # the loopback-bound Fast DDS profile, as in the nodes
        self.namespace = topics.check_namespace(namespace)
        self.context = rclpy.Context()
        moved = topics.namespace_args(self.namespace)
        rclpy.init(context=self.context, domain_id=int(domain_id),
                   args=['--ros-args', *moved] if moved else None,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.control_hz = float(control_hz)
        self.say = say
        self._announcers = []
        self.beats = {}             # node name -> dict(last_wall, last_step, count, topic)
        self.sim_time = None        # s, latest /clock
        self.mode = None            # latest Mode message
        self.modes_seen = []        # (t, name) of every mode change
        self._wall0 = None
        self._sim0 = None
        self._next_status = 0.0
        self.goal_starts = {}       # goal id -> simulation time it first appears in a Mode
        self._callbacks = {}
        self.listen(topics.CLOCK, Clock, qos.CLOCK, self._on_clock)
        self.listen(topics.MODE, Mode, MODE_QOS, self._on_mode)

    def listen(self, topic, msg_type, profile, callback):
        """Call ``callback(msg)`` for every message on ``topic``: one subscription per topic
        (the first caller's type and QoS), however many listeners."""
        if topic not in self._callbacks:
            callbacks = self._callbacks[topic] = []

            def dispatch(msg):
                for cb in callbacks:
                    cb(msg)
            self.node.create_subscription(msg_type, topics.relative(topic), dispatch, profile)
        self._callbacks[topic].append(callback)

    # -- recorder priming ---------------------------------------------------------------------
    def announce(self, topic_types=None):
        """Create a never-publishing publisher per topic (type and QoS role)."""
        for topic, (msg_type, profile) in (topic_types or TOPIC_TYPES).items():
            self._announcers.append(self.node.create_publisher(msg_type, topics.relative(topic),
                                                               profile))

    def retract(self):
        for pub in self._announcers:
            self.node.destroy_publisher(pub)
        self._announcers = []

    def subscribed_by(self, node_name, topic_list):
        """Topics of ``topic_list`` that ``node_name`` does not subscribe to yet."""
        missing = []
        for topic in topic_list:
            infos = self.node.get_subscriptions_info_by_topic(
                self.node.resolve_topic_name(topics.relative(topic)))
            if not any(i.node_name == node_name for i in infos):
                missing.append(topic)
        return missing

    # -- heartbeats ---------------------------------------------------------------------------
    def watch(self, node_name, beat):
        """Track ``beat`` (a Heartbeat) as the liveness signal of ``node_name``."""
        box = {'topic': beat.topic, 'last_wall': None, 'last_step': None, 'count': 0}
        self.beats[node_name] = box

        def on_msg(msg):
            box['last_wall'] = time.monotonic()
            box['count'] += 1
            if beat.step:
                box['last_step'] = int(msg.step)
            elif beat.clock:
                box['last_step'] = int(round(time_of(msg.clock) * self.control_hz))
        self.listen(beat.topic, beat.msg_type, beat.qos, on_msg)

    def stalled(self, timeout, chain=()):
        """(node, reason) of a stalled node, or None.

        A node is stale when its heartbeat came before but not for ``timeout`` wall seconds.
        chain: lockstep participants in answer order, the plant first; when they are stale the
        first one behind the plant's step is blamed (or the plant, when all answered it)."""
        now = time.monotonic()
        stale = {n: b for n, b in self.beats.items()
                 if b['last_wall'] is not None and now - b['last_wall'] > timeout}
        if not stale:
            return None
        in_chain = [n for n in chain if n in self.beats]
        plant = self.beats[in_chain[0]] if in_chain else None
        if plant is not None and plant['last_step'] is not None and any(
                n in stale for n in in_chain):
            k = plant['last_step']
            for n in in_chain[1:]:
                b = self.beats[n]
                if b['last_step'] is None or b['last_step'] < k:
                    last = 'none' if b['last_step'] is None else b['last_step']
                    ago = '' if b['last_wall'] is None else (
                        f' ({now - b["last_wall"]:.1f} s ago)')
                    return n, (f"node '{n}' stopped answering the lockstep: the plant is at step "
                               f"{k}, the last {b['topic']} answered step {last}{ago}")
            n = in_chain[0]
            return n, (f"node '{n}' stopped stepping: every participant answered step {k} but "
                       f'no new state for {now - plant["last_wall"]:.1f} s')
        n, b = sorted(stale.items())[0]
        return n, (f"node '{n}' stopped publishing {b['topic']}: nothing for "
                   f'{now - b["last_wall"]:.1f} s (after {b["count"]} messages)')

    # -- progress -----------------------------------------------------------------------------
    def _on_clock(self, msg):
        t = time_of(msg.clock)
        if self._wall0 is None and t > 0.0:
            self._wall0, self._sim0 = time.monotonic(), t
        self.sim_time = t

    def real_time_factor(self):
        if self._wall0 is None or self.sim_time is None:
            return float('nan')
        wall = time.monotonic() - self._wall0
        return (self.sim_time - self._sim0) / wall if wall > 0 else float('nan')

    def _on_mode(self, msg):
        prev = self.mode
        self.mode = msg
        if msg.goal_id and msg.goal_id not in self.goal_starts:
            self.goal_starts[msg.goal_id] = time_of(msg.header.stamp)
        if prev is None or prev.mode != msg.mode:
            t = time_of(msg.header.stamp)
            self.modes_seen.append((t, msg.name))
            if self.say:
                self.say(progress.mode_line(t, self.real_time_factor(), msg.name,
                                            msg.last_transition_reason, msg.fault))

    def status_line(self, every=5.0):
        """Print sim time and real-time factor every ``every`` wall seconds."""
        now = time.monotonic()
        if self.say and self.sim_time is not None and now >= self._next_status:
            self._next_status = now + every
            mode = self.mode.name if self.mode is not None else '?'
            self.say(f'{progress.stamp(self.sim_time, self.real_time_factor())} {mode}')

    def spin_once(self, timeout=0.01):
        self.executor.spin_once(timeout_sec=timeout)

    def close(self):
        try:
            self.executor.shutdown()
            self.node.destroy_node()
        finally:
            rclpy.try_shutdown(context=self.context)


class Orchestra:
    """Start, watch and stop a set of NodeSpecs (see module docstring).

    env: the child environment (DomainLease.env()); log_dir: one ``<name>.log`` per child;
    monitor: a StackMonitor or None (no ROS-side checks); chain: lockstep participant names in
    answer order; stall_timeout: wall seconds of heartbeat silence that fail the run.
    """

    def __init__(self, specs, env, log_dir, monitor=None, chain=(), stall_timeout=20.0,
                 say=None, stats_path=None):
        names = [s.name for s in specs]
        if len(set(names)) != len(names):
            raise ValueError(f'node names must be unique, got {names}')
        self.specs = {s.name: s for s in specs}
        self.env = dict(env)
        self.log_dir = log_dir
        self.monitor = monitor
        self.chain = tuple(chain)
        self.stall_timeout = float(stall_timeout)
        self.say = say
        self.procs = {}            # name -> ManagedProcess, in start order
        self.exit_status = {}      # name -> status at shutdown
        self.sessions = []         # session ids (= child PIDs) ever started
        self.orphans_killed = []
        self.on_spin = []          # callables run on every spin_until pass (fault injection)
        self.stats_path = stats_path   # the recorder's live stats file (record --stats)
        os.makedirs(log_dir, exist_ok=True)
        if monitor is not None:
            for s in specs:
                for name, beat in ((s.name, s.heartbeat), *s.hosted):
                    if beat is not None:
                        monitor.watch(name, beat)

    def start(self, names):
        """Start the named children (in the given order)."""
        for name in names:
            if name in self.procs:
                raise RuntimeError(f'{name} already started')
            spec = self.specs[name]
            proc = ManagedProcess(name, spec.argv, env=self.env,
                                  log_path=os.path.join(self.log_dir, f'{name}.log'))
            proc.start()
            self.procs[name] = proc
            self.sessions.append(proc.pid)
            if self.say:
                self.say(f'started {name} (pid {proc.pid})')

    def pids(self):
        return {n: p.pid for n, p in self.procs.items()}

    def check(self):
        """Raise NodeExited / NodeStalled if a needed node is gone or silent."""
        for name, proc in self.procs.items():
            status = proc.poll()
            if status is not None and self.specs[name].critical:
                how = (f'was killed by signal {-status} '
                       f'({signal.Signals(-status).name})' if status < 0 else
                       f'exited with status {status}')
                raise NodeExited(name, f"node '{name}' (pid {proc.pid}) {how}; last log lines:\n"
                                 + log_tail(proc.read_log()))
        if self.monitor is not None:
            stalled = self.monitor.stalled(self.stall_timeout, self.chain)
            if stalled is not None:
                raise NodeStalled(*stalled)

    def spin_until(self, predicate, timeout, what, check=True):
        """Spin the monitor (if any) until ``predicate()`` is truthy; health-checked each pass.

        Returns the value; TimeoutError('timed out after Xs waiting for <what>')."""
        deadline = time.monotonic() + timeout
        while True:
            for hook in self.on_spin:
                hook()
            value = predicate()
            if value:
                return value
            if check:
                self.check()
            if time.monotonic() >= deadline:
                raise TimeoutError(f'timed out after {timeout:g} s waiting for {what}')
            if self.monitor is not None:
                self.monitor.spin_once(0.01)
                self.monitor.status_line()
            else:
                time.sleep(0.01)

    def wait_heartbeats(self, names, timeout):
        """Wait until every named node's heartbeat has been heard at least once."""
        beats = self.monitor.beats

        def silent():
            return [n for n in names if beats[n]['count'] == 0]
        self.spin_until(lambda: not silent(), timeout,
                        'the first heartbeat of ' + ', '.join(silent()))

    def prime_recorder(self, timeout, topic_types=None):
        """Announce the topics, start the recorder, wait until it subscribed to all of them."""
        mon = self.monitor
        topic_types = topic_types or TOPIC_TYPES
        mon.announce(topic_types)
        try:
            self.start([RECORDER])
            self.spin_until(lambda: not mon.subscribed_by(RECORDER, list(topic_types)), timeout,
                            'the recorder to subscribe to ' + ', '.join(
                                mon.subscribed_by(RECORDER, list(topic_types))))
        finally:
            mon.retract()

    def shutdown(self, order=None):
        """Stop every child: reverse start order, the recorder last; then kill and report any
        process left in a child's session. Returns {name: exit status}."""
        names = list(order) if order is not None else list(reversed(list(self.procs)))
        if RECORDER in names:
            names.remove(RECORDER)
            names.append(RECORDER)
        for name in names:
            proc = self.procs.get(name)
            if proc is None or name in self.exit_status:
                continue
            sigint, sigterm = self.specs[name].stop_timeouts
            self.exit_status[name] = proc.stop(sigint_timeout=sigint, sigterm_timeout=sigterm)
        for sid in self.sessions:
            for pid in session_members(sid):
                if pid == os.getpid():
                    continue
                try:
                    os.kill(pid, signal.SIGKILL)
                    self.orphans_killed.append(pid)
                except ProcessLookupError:
                    pass
        # SIGKILL is asynchronous: wait (bounded) until the killed orphans are gone.
        deadline = time.monotonic() + 5.0
        while any(pid_alive(p) for p in self.orphans_killed) and time.monotonic() < deadline:
            time.sleep(0.01)
        if self.orphans_killed and self.say:
            self.say(f'killed orphan processes {self.orphans_killed} left by the children')
        return dict(self.exit_status)

    def orphans(self):
        """PIDs still alive of any child's session (should be empty after shutdown)."""
        return [pid for sid in self.sessions for pid in session_members(sid)]

    def read_log(self, name):
        proc = self.procs.get(name)
        return proc.read_log() if proc else ''

    def recording_stats(self):
        """{topic: counters} of the recorder's live stats file ({} before its first write), by
        root-namespace name (landair_common.topics) whatever the monitor's namespace."""
        if not self.stats_path:
            return {}
        try:
            with open(self.stats_path, encoding='utf-8') as f:
                stats = json.load(f).get('topics', {})
        except (OSError, ValueError):
            return {}
        namespace = self.monitor.namespace if self.monitor is not None else topics.ROOT
        return {topics.default_name(t, namespace) or t: v for t, v in stats.items()}
