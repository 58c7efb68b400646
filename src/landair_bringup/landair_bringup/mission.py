"""The mission client (landair_msgs/action/Mission goals) and the run sequence of one run.

``MissionClient`` is a facade in the shape of nav2's BasicNavigator (send a goal, ask whether it
is complete, get feedback and the result, cancel) without its copy-pasted waits: every wait goes
through ``Orchestra.spin_until`` (a deadline, and the stack's health checked on every pass), and
results are ``GoalResult`` dataclasses with a ``GoalOutcome`` enum.

Timing of goals (lockstep determinism): goal i+1 carries ``start_time`` = end of goal i +
after_s, where the end of goal i is its start (the stamp of the first /landair/mode message with
its goal id) + the result's ``elapsed``, rounded to its control step and placed mid-period; a
goal after a HOVER that holds until replaced (hover_time 0) is sent while the HOVER runs, with
start_time = HOVER start + after_s; ``at_s`` gives an absolute start. The first goal is sent
after the FSM has answered the plant's first state and before the plant may take its first step:
the plant is started paused (``start_paused``) and the orchestra calls its ``~/start`` once the
goal is accepted, so it is waiting in the FSM before step 0 is integrated. A goal that starts
later than its start_time (it reached the FSM too late) is reported (``late_starts``): such a
run would not be reproducible step for step.

Start sequence (``_run``): the recorder, primed with the plant's topics; fsm, planner, viz and
controller; the recorder subscribed to their topics (it discovered them) and the action server
up; then the plant, whose state 0 waits until the stack's subscribers (the recorder's too) have
matched it. The run's recorder stats are checked once stepping: a run whose recorder still
missed the first steps of a lockstep topic is started again (``run_stack``'s ``attempts``).

``run_stack`` runs one RunSpec end to end: params file, recorder primed, nodes started, the
goals, ordered shutdown; returns a ``RunResult``.
"""
import contextlib
import dataclasses
import enum
import functools
import json
import math
import os
import signal
import time

from geometry_msgs.msg import Point
from landair_msgs.action import Mission
from rclpy.action import ActionClient
from std_srvs.srv import Trigger

from landair_bringup import control_container
from landair_bringup.orchestra import (MODE_NAMES, Heartbeat, NodeExited, NodeStalled,
                                       Orchestra, RunOutcome, StackError, StackMonitor,
                                       TOPIC_TYPES, ros_node, write_params_file)
from landair_common import qos, topics
from landair_common.testing import DomainLease

GOAL_TYPES = {'DRIVE_TO': Mission.Goal.DRIVE_TO, 'TAKEOFF': Mission.Goal.TAKEOFF,
              'FLY_TO': Mission.Goal.FLY_TO, 'HOVER': Mission.Goal.HOVER,
              'LAND': Mission.Goal.LAND}


class GoalTimeout(RuntimeError):
    """A goal did not finish within its simulated timeout (a mission result, not a fault)."""


class GoalOutcome(enum.IntEnum):
    """Mission.action result outcomes, plus what the client itself can conclude."""
    SUCCEEDED = 0
    REFUSED = 1
    FAILED = 2
    ABORTED = 3
    REJECTED = 10        # the action server did not accept the goal
    TIMED_OUT = 11       # no result within the goal's timeout (client side)


@dataclasses.dataclass(frozen=True)
class GoalResult:
    """Result of one goal. start_s: simulation time it started (None if it never did);
    end_s = start_s + elapsed_s; final_mode: mode name."""
    index: int
    type: str
    outcome: GoalOutcome
    reason: str
    final_mode: str
    final_position: tuple
    elapsed_s: float
    start_time_s: float
    start_s: float = None
    goal_id: int = 0

    @property
    def end_s(self):
        return None if self.start_s is None else self.start_s + self.elapsed_s

    @property
    def succeeded(self):
        return self.outcome == GoalOutcome.SUCCEEDED


class GoalTicket:
    """A sent goal: its handle future, its result future, feedback."""

    def __init__(self, index, goal, start_time):
        self.index = index
        self.goal = goal
        self.start_time = start_time
        self.send_future = None
        self.handle = None
        self.result_future = None
        self.feedback = None


class MissionClient:
    """Mission action client on the monitor's node (BasicNavigator shape, bounded waits)."""

    def __init__(self, orchestra):
        self.orchestra = orchestra
        self.monitor = orchestra.monitor
        self.client = ActionClient(self.monitor.node, Mission,
                                   topics.relative(topics.MISSION_ACTION),
                                   goal_service_qos_profile=qos.REQUESTS,
                                   result_service_qos_profile=qos.REQUESTS,
                                   cancel_service_qos_profile=qos.REQUESTS)
        self.plant_start = self.monitor.node.create_client(Trigger, PLANT_START_SERVICE,
                                                           qos_profile=qos.REQUESTS)

    def start_plant(self, timeout, retry=1.0):
        """Call the paused plant's ~/start (start_paused); TimeoutError, or StackError naming
        the plant with its answer if it was not paused. The call is repeated every ``retry``
        wall seconds until answered (a repeated call is answered 'already started'): a server
        whose response writer has not yet matched this client's reader drops its answer, which
        left two-robot runs waiting 60 s for it (2 of 7 runs of tests/test_two_robots.py, both
        right after tests/test_reliability.py)."""
        self.orchestra.spin_until(self.plant_start.service_is_ready, timeout,
                                  f'the plant service {PLANT_START_SERVICE}')
        deadline = time.monotonic() + timeout
        while True:
            future = self.plant_start.call_async(Trigger.Request())
            left = deadline - time.monotonic()
            try:
                self.orchestra.spin_until(future.done, min(retry, max(left, 0.0)),
                                          f'the plant to answer {PLANT_START_SERVICE}')
                break
            except TimeoutError:
                self.plant_start.remove_pending_request(future)
                if self.orchestra.say:
                    self.orchestra.say(f'no answer from {PLANT_START_SERVICE} after {retry:g} s; '
                                       'calling again')
                if time.monotonic() >= deadline:
                    raise TimeoutError(f'timed out after {timeout:g} s waiting for the plant '
                                       f'to answer {PLANT_START_SERVICE}') from None
        answer = future.result()
        if not answer.success:
            raise StackError('plant', f'{PLANT_START_SERVICE}: {answer.message}')

    def wait_until_ready(self, timeout):
        """Wait for the action server; TimeoutError / StackError otherwise."""
        self.orchestra.spin_until(self.client.server_is_ready, timeout,
                                  f'the mission action server {topics.MISSION_ACTION}')

    def send(self, index, goal, start_time, timeout=10.0):
        """Send a resolved scenario Goal with ``start_time`` (s); wait for acceptance."""
        msg = Mission.Goal()
        msg.type = GOAL_TYPES[goal.type]
        msg.target = Point(x=goal.target[0], y=goal.target[1], z=goal.target[2])
        msg.yaw = goal.yaw
        msg.speed = goal.speed
        msg.altitude = goal.altitude
        msg.slope_angle = goal.slope_angle
        msg.slope_heading = goal.slope_heading
        msg.hover_time = goal.hover_time
        msg.start_time = float(start_time)
        ticket = GoalTicket(index, goal, start_time)

        def on_feedback(fb):
            ticket.feedback = fb.feedback
        ticket.send_future = self.client.send_goal_async(msg, feedback_callback=on_feedback)
        self.orchestra.spin_until(ticket.send_future.done, timeout,
                                  f'goal {index} {goal.type} to be accepted or rejected')
        ticket.handle = ticket.send_future.result()
        if ticket.handle.accepted:
            ticket.result_future = ticket.handle.get_result_async()
        return ticket

    def is_complete(self, ticket):
        return ticket.handle is None or not ticket.handle.accepted or (
            ticket.result_future is not None and ticket.result_future.done())

    def result(self, ticket, start_s=None, goal_id=0):
        """GoalResult of a completed ticket."""
        goal = ticket.goal
        if not ticket.handle.accepted:
            return GoalResult(ticket.index, goal.type, GoalOutcome.REJECTED,
                              'the action server rejected the goal', '', (), 0.0,
                              ticket.start_time)
        res = ticket.result_future.result().result
        p = res.final_position
        mode = MODE_NAMES[res.final_mode] if res.final_mode < len(MODE_NAMES) else str(
            res.final_mode)
        return GoalResult(ticket.index, goal.type, GoalOutcome(res.outcome), res.reason, mode,
                          (p.x, p.y, p.z), float(res.elapsed), ticket.start_time, start_s,
                          goal_id)

    def cancel(self, ticket, timeout=5.0):
        """Ask the server to cancel; waits (bounded) for the answer."""
        if ticket.handle is None or not ticket.handle.accepted or self.is_complete(ticket):
            return False
        future = ticket.handle.cancel_goal_async()
        self.orchestra.spin_until(future.done, timeout, f'goal {ticket.index} to be canceled',
                                  check=False)
        return bool(future.result().goals_canceling)


@dataclasses.dataclass
class RunResult:
    """What one run produced. outcome RunOutcome; error: the message of a failure; goals: list
    of GoalResult; exit_status {node: status}; orphans: PIDs that had to be killed; bag: MCAP
    path or None; late_starts: goal indices that started after their start_time; end_s: the
    run's end (the last goal's end + limits.tail_s, s of simulation time) once all its goals
    ended, else None: the first state at or after it is the run's last (metrics.until)."""
    run_id: str
    outcome: RunOutcome
    error: str = ''
    failed_node: str = ''
    goals: list = dataclasses.field(default_factory=list)
    exit_status: dict = dataclasses.field(default_factory=dict)
    orphans: list = dataclasses.field(default_factory=list)
    pids: dict = dataclasses.field(default_factory=dict)
    bag: str = None
    out_dir: str = ''
    sim_time_s: float = float('nan')
    wall_time_s: float = float('nan')
    late_starts: list = dataclasses.field(default_factory=list)
    modes_seen: list = dataclasses.field(default_factory=list)
    domain_id: int = None
    attempts: int = 1
    end_s: float = None

    @property
    def succeeded(self):
        return self.outcome == RunOutcome.SUCCEEDED

    def to_dict(self):
        d = dataclasses.asdict(self)
        d['outcome'] = self.outcome.value
        d['goals'] = [dict(dataclasses.asdict(g), outcome=g.outcome.name, end_s=g.end_s)
                      for g in self.goals]
        return d


# The paused plant's start service (landair_sim.plant_node.START_SERVICE, relative to the
# robot's namespace, where the monitor's node is).
PLANT_START_SERVICE = 'plant/start'

# Controller node parameter that selects the controller ('fusion' | 'pid').
CONTROLLER_PARAMETER = 'mode'
LOCKSTEP_CHAIN = ('plant', 'fsm', 'planner', 'controller')


def node_params(run):
    """{node: {parameter: value}} of a RunSpec, with the orchestra's own settings."""
    params = {n: run.node_params(n) for n in ('plant', 'fsm', 'planner', 'controller', 'viz',
                                              'record')}
    plant = params['plant']
    # resend_period: the plant starts last; its state 0 waits until the stack's subscribers
    # have matched it (stack_specs), and is sent again after 1.5 s should it still be lost
    # (the FSM's state_timeout is 10 s). start_paused: step 0 waits for the first goal, until
    # _run calls the plant's ~/start (every backend calls it).
    params['plant'] = dict({'stepping': 'lockstep', 'resend_period': 1.5}, **plant)
    params['plant']['start_paused'] = True
    params['controller'] = dict({CONTROLLER_PARAMETER: run.controller}, **params['controller'])
    viz = {k: plant[k] for k in ('slope_deg', 'slope_heading', 'slope_start',
                                 'roughness_class', 'seed') if k in plant}
    params['viz'] = dict(viz, **params['viz'])
    for n in ('planner', 'controller', 'viz'):
        params[n].setdefault('use_sim_time', True)
    return params


# Each node of the stack: (its module, its node class, its parameter table); the composition
# (compose.node_class) builds the classes, the scenario check (known_parameters) reads the tables.
NODE_MODULES = {
    'plant': ('landair_sim.plant_node', 'PlantNode', 'PARAMS'),
    'fsm': ('landair_fsm.fsm_node', 'FsmNode', 'PARAMS'),
    'planner': ('landair_control.planner_node', 'PlannerNode', 'PARAMS'),
    'controller': ('landair_control.controller_node', 'ControllerNode', 'PARAMS'),
    'viz': ('landair_sim.viz_node', 'VizNode', 'PARAMS'),
    'record': ('landair_sim.record_node', 'RecordNode', 'PARAMETERS'),
}


def known_parameters():
    """{node: {parameter: default}} from the nodes' own parameter tables (nodes whose module
    cannot be imported are left out: their parameters are then checked by the node itself)."""
    import importlib
    out = {}
    for node, (module, _cls, attr) in NODE_MODULES.items():
        try:
            table = getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError):
            continue
        if isinstance(table, dict):
            out[node] = {k: v[0] for k, v in table.items()}
        else:
            out[node] = {p.name: p.default for p in table}
        out[node]['use_sim_time'] = False
    return out


def check_parameters(scenario):
    """Refuse (ScenarioError naming the key) node_parameters the nodes do not declare."""
    from landair_bringup.scenario import check_node_parameters
    check_node_parameters(scenario, known_parameters())


def stack_heartbeats():
    """{node: Heartbeat} of the lockstep participants: the plant's /clock, the FSM's Mode, the
    planner's PlannerStatus and the controller's ActuatorCommand (each tagged with its step)."""
    return {
        'plant': Heartbeat(topics.CLOCK, *TOPIC_TYPES[topics.CLOCK], clock=True),
        'fsm': Heartbeat(topics.MODE, TOPIC_TYPES[topics.MODE][0], qos.STATE, step=True),
        'planner': Heartbeat(topics.PLANNER_STATUS, *TOPIC_TYPES[topics.PLANNER_STATUS],
                             step=True),
        'controller': Heartbeat(topics.ACTUATOR_COMMAND, *TOPIC_TYPES[topics.ACTUATOR_COMMAND],
                                step=True),
    }


# Process layouts of the ROS stack: every node its own process, or the fsm, planner and
# controller nodes in one control container (landair_bringup.control_container).
LAYOUTS = ('separate', 'container')
CONTAINER = 'control'
CONTAINED = control_container.HOSTED


def plant_state_subscribers(layout, with_viz, recording):
    """The subscriptions to /landair/plant_state of a stack in ``layout`` (the TOPICS tables of
    fsm, planner, controller and viz, and the recorder's primed topics; the control container
    takes the state once for its three nodes): the plant's start_subscribers, so that its state
    0 waits until every one has matched (the recorder discovers the plant last as often as not,
    and missed its first steps)."""
    return (1 if layout == 'container' else 3) + int(bool(with_viz)) + int(bool(recording))


def stack_specs(run, params_file, bag_path, with_viz=True, stats_path=None,
                namespace=topics.ROOT, layout='separate'):
    """NodeSpecs of the stack for one run, in start order (recorder first). stats_path: the
    recorder's live stats file (refreshed every 0.2 s; the orchestra reads its counts);
    namespace: the robot's (every node moved by landair_common.topics.namespace_args);
    layout: one of LAYOUTS ('container': one process ``control`` hosting CONTAINED, each node
    still watched by its own heartbeat)."""
    if layout not in LAYOUTS:
        raise ValueError(f'layout must be one of {", ".join(LAYOUTS)}, got {layout!r}')
    beats = stack_heartbeats()
    specs = []
    if run.record['enabled']:
        args = ('--output', bag_path, '--compression', run.record['compression'])
        if stats_path:
            args += ('--stats', stats_path, '--stats-interval', '0.2')
        specs.append(ros_node('record', 'landair_sim', 'record', params_file, extra_args=args,
                              stop_timeouts=(60.0, 10.0), namespace=namespace))
    plant_gate = () if 'start_subscribers' in run.node_params('plant') else (
        ('start_subscribers', plant_state_subscribers(layout, with_viz, run.record['enabled'])),)
    specs.append(ros_node('plant', 'landair_sim', 'plant', params_file, heartbeat=beats['plant'],
                          namespace=namespace, parameters=plant_gate))
    if layout == 'container':
        specs.append(ros_node(CONTAINER, 'landair_bringup', 'control_container', params_file,
                              namespace=namespace,
                              hosted=tuple((n, beats[n]) for n in CONTAINED)))
    else:
        for name, package in (('fsm', 'landair_fsm'), ('planner', 'landair_control')):
            specs.append(ros_node(name, package, name, params_file, heartbeat=beats[name],
                                  namespace=namespace))
    if with_viz:
        specs.append(ros_node('viz', 'landair_sim', 'viz', params_file, namespace=namespace))
    if layout == 'separate':
        specs.append(ros_node('controller', 'landair_control', 'controller', params_file,
                              heartbeat=beats['controller'], namespace=namespace))
    return specs


def mid_period(t, dt):
    """The middle of the control period holding time ``t`` (s): a goal with this start_time
    starts at the next tick whatever the last bits of the arithmetic that produced ``t``."""
    return (math.floor(t / dt + 1e-6) + 0.5) * dt


def goal_start_time(index, goal, prev_result, prev_start, dt):
    """start_time (s) of goal ``index`` (see module docstring): at_s; or after_s after the
    previous goal's end (start + elapsed, rounded to its tick); or after_s after the start of a
    previous HOVER that holds until replaced (prev_result None); the first goal: after_s."""
    if goal.at_s is not None:
        return mid_period(goal.at_s, dt)
    if index == 0:
        base = 0.0
    elif prev_result is None:
        base = prev_start
    else:
        base = prev_result.end_s
        if base is None:    # its start was never seen: its start_time stands in for it
            base = prev_start + prev_result.elapsed_s
    return (round(base / dt) + round(goal.after_s / dt) + 0.5) * dt


def _holds_until_replaced(goal):
    return goal.type == 'HOVER' and goal.hover_time == 0.0


def run_goals(run, orchestra, client, say=print, start_rest=None):
    """Send the run's goals in order; returns (list of GoalResult, late start indices).

    start_rest: callable run once the first goal is accepted (waits for the stepping)."""
    mon = orchestra.monitor
    starts = mon.goal_starts
    results, late = [], []
    dt = 1.0 / run.node_params('plant').get('control_rate_hz', 250.0)
    max_sim = run.limits['max_sim_time_s']
    goals = run.goals
    prev_result, prev_start = None, 0.0
    pre_sent = None
    for i, goal in enumerate(goals):
        if pre_sent is not None:
            ticket, start_time = pre_sent, pre_sent.start_time
            pre_sent = None
        else:
            start_time = goal_start_time(i, goal, prev_result, prev_start, dt)
            if mon.sim_time is not None and mon.sim_time > start_time:
                late.append(i)
            ticket = client.send(i, goal, start_time)
            say(f'goal {i} {goal.type} sent, start_time {start_time:.3f} s')
        if not ticket.handle.accepted:
            results.append(client.result(ticket))
            break
        if i == 0 and start_rest is not None:
            start_rest()
        goal_id = [None]

        def seen():
            # The goal's id: the first id seen with a start at or after this goal's start_time.
            for gid, t in sorted(starts.items()):
                if gid > (results[-1].goal_id if results else 0) and t >= start_time - 1e-9:
                    goal_id[0] = gid
                    return True
            return False

        def started():
            return seen() or client.is_complete(ticket)
        budget_wall = run.limits['wall_timeout_s']
        orchestra.spin_until(started, budget_wall, f'goal {i} {goal.type} to start')
        if goal_id[0] is None:
            # The result came before the monitor took the Modes that carry the goal's id (seen
            # on a loaded machine: the executor served the action first). They are queued:
            # give them a bounded moment instead of losing the goal's start time.
            try:
                orchestra.spin_until(seen, 10.0, f'the Mode of goal {i} {goal.type}')
            except TimeoutError:
                pass
        start_s = starts.get(goal_id[0]) if goal_id[0] else None
        if start_s is not None and start_s > start_time + dt + 1e-9:
            late.append(i)
        nxt = goals[i + 1] if i + 1 < len(goals) else None
        if _holds_until_replaced(goal) and nxt is not None and start_s is not None:
            # Queue the next goal now: it replaces the HOVER at its start_time.
            nst = goal_start_time(i + 1, nxt, None, start_s, dt)
            pre_sent = client.send(i + 1, nxt, nst)
            say(f'goal {i + 1} {nxt.type} sent, start_time {nst:.3f} s (replaces the hover)')
            orchestra.spin_until(lambda: client.is_complete(ticket), budget_wall,
                                 f'goal {i} {goal.type} to be replaced')
        else:
            deadline_sim = (start_s or start_time) + goal.timeout_s

            def done():
                if client.is_complete(ticket):
                    return True
                if mon.sim_time is not None and (mon.sim_time > deadline_sim
                                                 or mon.sim_time > max_sim):
                    raise GoalTimeout(
                        f'goal {i} {goal.type} took longer than its timeout {goal.timeout_s:g} s '
                        f'of simulation time' if mon.sim_time > deadline_sim else
                        f'simulation time passed max_sim_time_s {max_sim:g} s')
                return False
            orchestra.spin_until(done, budget_wall, f'goal {i} {goal.type} to finish')
        res = client.result(ticket, start_s, goal_id[0] or 0)
        results.append(res)
        say(f'goal {i} {goal.type}: {res.outcome.name} ({res.reason}) after {res.elapsed_s:.2f} s')
        if not res.succeeded and not (res.outcome == GoalOutcome.ABORTED and _holds_until_replaced(
                goal) and 'replaced' in res.reason):
            break
        prev_result = res if not _holds_until_replaced(goal) else None
        prev_start = start_s if start_s is not None else start_time
    return results, late


class RecordingStartMissed(RuntimeError):
    """The recorder missed the first steps of a topic (its DDS discovery of a node was slower
    than that node's first messages); the run is restarted (it is deterministic)."""


def process_orchestra(run, out_dir, lease, mon, params, params_file, bag, say, with_viz,
                      layout='separate'):
    """The Orchestra of processes for one run (run_stack's default), in the monitor's
    namespace; layout: one of LAYOUTS (stack_specs)."""
    stats_path = os.path.join(out_dir, 'record_stats.json')
    specs = stack_specs(run, params_file, bag, with_viz, stats_path=stats_path,
                        namespace=mon.namespace, layout=layout)
    return Orchestra(specs, lease.env(), os.path.join(out_dir, 'logs'), monitor=mon,
                     chain=LOCKSTEP_CHAIN, stall_timeout=run.limits['stall_timeout_s'], say=say,
                     stats_path=stats_path)


def run_stack(run, out_dir, say=print, with_viz=True, kill=None, make_orchestra=None,
              attempts=5, namespace=topics.ROOT, lease=None, stop=None, layout='separate'):
    """Run one RunSpec with the real nodes (separate processes by default). Returns a RunResult.

    layout: the processes' layout (LAYOUTS: 'separate', or 'container' for the fsm, planner
    and controller in one control_container process); with a container, kill names its process
    (CONTAINER), not a node inside it.

    namespace: the robot's ROS namespace (landair_common.topics.namespace_args); lease: a held
    DomainLease to run in (several robots in one domain, execute.execute_together), None for a
    domain of the run's own; stop: a threading.Event that, once set, ends the run as a Ctrl-C
    would (INTERRUPTED, nodes stopped in order, bag finished), for runs in other threads.

    kill: optional (node name, simulated time s), fault injection: SIGKILL that node by its PID
    once the simulation passes that time (the run must then fail naming it), armed once the
    stack steps and the recorder is confirmed recording every lockstep topic from step 0 (at
    once if that comes later than the time).
    make_orchestra: factory with process_orchestra's signature (compose.py passes its own).
    attempts: a run whose recorder missed the first steps of a topic is started again from
    scratch, at most this many times in all (see RecordingStartMissed), after a pause of 2 s per
    attempt so far (at most 6 s: a slow DDS discovery is usually a busy machine; the pause is
    wall time only, the run itself is deterministic)."""
    os.makedirs(out_dir, exist_ok=True)
    if make_orchestra is None:
        make_orchestra = functools.partial(process_orchestra, layout=layout)
    for attempt in range(1, attempts + 1):
        result = _attempt(run, out_dir, say, with_viz, kill, make_orchestra, namespace, lease,
                          stop)
        if result.outcome != RunOutcome.TIMEOUT or 'recorder missed' not in result.error or (
                attempt == attempts):
            break
        say(f'{result.error}; starting the run again (attempt {attempt + 1} of {attempts})')
        time.sleep(min(2.0 * attempt, 6.0))
        keep = os.path.join(out_dir, f'attempt{attempt}')
        os.makedirs(keep, exist_ok=True)
        for name in os.listdir(out_dir):
            if not name.startswith('attempt'):
                os.replace(os.path.join(out_dir, name), os.path.join(keep, name))
    result.attempts = attempt
    with open(os.path.join(out_dir, 'run_result.json'), 'w', encoding='utf-8') as f:
        json.dump(result.to_dict(), f, indent=1, default=str)
    return result


def _interrupt_when(stop):
    def hook():
        if stop.is_set():
            raise KeyboardInterrupt('stopped')
    return hook


def _attempt(run, out_dir, say, with_viz, kill, make_orchestra, namespace=topics.ROOT,
             lease=None, stop=None):
    bag = os.path.join(out_dir, f'{run.run_id}.mcap')
    params = node_params(run)
    params_file = write_params_file(os.path.join(out_dir, 'params.yaml'), params, namespace)
    result = RunResult(run.run_id, RunOutcome.SUCCEEDED, out_dir=out_dir)
    wall0 = time.monotonic()
    make_orchestra = make_orchestra or process_orchestra
    with contextlib.nullcontext(lease) if lease is not None else DomainLease() as lease:
        result.domain_id = lease.domain_id
        mon = StackMonitor(lease.domain_id, params['plant'].get('control_rate_hz', 250.0),
                           say=say, namespace=namespace)
        orch = make_orchestra(run, out_dir, lease, mon, params, params_file, bag, say,
                              with_viz)
        if stop is not None:
            orch.on_spin.append(_interrupt_when(stop))
        specs = list(orch.specs.values())
        try:
            _run(run, orch, mon, specs, result, say, kill)
        except KeyboardInterrupt:
            result.outcome, result.error = RunOutcome.INTERRUPTED, 'interrupted'
        except StackError as exc:
            result.outcome, result.error, result.failed_node = (RunOutcome.NODE_FAILED, str(exc),
                                                                exc.node)
        except GoalTimeout as exc:
            result.outcome, result.error = RunOutcome.GOAL_FAILED, str(exc)
        except (TimeoutError, RecordingStartMissed) as exc:
            result.outcome, result.error = RunOutcome.TIMEOUT, str(exc)
        finally:
            result.pids = orch.pids()
            result.sim_time_s = mon.sim_time if mon.sim_time is not None else float('nan')
            result.modes_seen = list(mon.modes_seen)
            say('stopping the stack (recorder last)')
            try:
                result.exit_status = orch.shutdown()
            finally:
                mon.close()
            # Every node shuts down cleanly (landair_common.shutdown): a non-zero status at the
            # stop is a fault worth a line, not a silent entry in exit_status.
            victim = kill[0] if kill else None
            for name, status in sorted(result.exit_status.items()):
                if status not in (0, None) and name != victim:
                    say(f'WARNING: node {name} exited with status {status} when stopped '
                        f'(see logs/{name}.log)')
            result.orphans = list(orch.orphans_killed)
    result.wall_time_s = time.monotonic() - wall0
    if run.record['enabled']:
        result.bag = _finished_bag(bag, say)
    return result


# The plant's topics: the recorder is primed with them (the plant starts last, see _run).
PLANT_TOPICS = (topics.CLOCK, topics.PLANT_STATE, topics.ODOM, topics.IMU, topics.JOINT_STATES,
                topics.SERVO_FEEDBACK, topics.DIAGNOSTICS, topics.TF, topics.TF_STATIC,
                topics.ROBOT_DESCRIPTION)
# Topics the recorder must have subscribed to (having discovered their publishers) before the
# plant starts: the other lockstep participants' and the viz node's.
PARTICIPANT_TOPICS = (topics.MODE, topics.SERVO_COMMAND, topics.PLANNER_STATUS, topics.TRAJECTORY,
                      topics.ACTUATOR_COMMAND)
STEP_TOPICS = (topics.PLANT_STATE, topics.MODE, topics.SERVO_COMMAND, topics.PLANNER_STATUS,
               topics.ACTUATOR_COMMAND)


def _not_subscribed(orch, topic_list):
    stats = orch.recording_stats()
    return [t for t in topic_list if t not in stats]


def _check_recording_start(orch):
    """Raise RecordingStartMissed if the recorder's first step of a lockstep topic is not 0."""
    stats = orch.recording_stats()
    late = {t: stats[t]['first_step'] for t in STEP_TOPICS
            if t in stats and stats[t].get('first_step') not in (None, 0)}
    if late:
        raise RecordingStartMissed(
            'the recorder missed the first steps of ' + ', '.join(
                f'{t} (first recorded step {k})' for t, k in sorted(late.items())))


def _run(run, orch, mon, specs, result, say, kill):
    """The start sequence (module docstring of orchestra and README): recorder primed with the
    plant's topics; fsm, planner, viz and controller; wait until the recorder has subscribed to
    their topics (it has discovered them) and the action server is up; then the plant, whose
    state 0 waits until every subscriber of the stack, the recorder among them, has matched it
    (start_subscribers, plant_state_subscribers), and which is paused: step 0 is integrated once
    the first goal is accepted and the orchestra has called the plant's ~/start."""
    limits = run.limits
    names = [s.name for s in specs]
    recording = 'record' in names
    if recording:
        orch.prime_recorder(limits['ready_timeout_s'],
                            {t: TOPIC_TYPES[t] for t in PLANT_TOPICS})
    orch.start([n for n in names if n not in ('record', 'plant')])
    client = MissionClient(orch)
    client.wait_until_ready(limits['ready_timeout_s'])
    if recording:
        wanted = [t for t in PARTICIPANT_TOPICS] + ([topics.MARKERS] if 'viz' in names else [])
        orch.spin_until(lambda: not _not_subscribed(orch, wanted), limits['ready_timeout_s'],
                        'the recorder to subscribe to ' + ', '.join(wanted))
    orch.start(['plant'])
    # The FSM answers state 0 (re-sent every resend_period until everyone has answered): from
    # then on the FSM sees the plant, and a goal sent now is waiting before step 0 is integrated
    # (the plant is paused until started()).
    orch.spin_until(lambda: mon.mode is not None, limits['ready_timeout_s'],
                    f'the FSM to answer the first plant state (the latched {topics.MODE})')
    say(f'stack ready, mode {mon.mode.name}; starting the mission')

    def started():
        # Goal 0 is at the FSM (accepted): now step 0 may be integrated.
        client.start_plant(limits['ready_timeout_s'])
        orch.spin_until(lambda: mon.sim_time is not None and mon.sim_time > 0.0,
                        limits['ready_timeout_s'], 'the lockstep to start stepping')
        if recording:
            orch.spin_until(lambda: all(orch.recording_stats().get(t, {}).get('received', 0)
                                        for t in STEP_TOPICS), limits['ready_timeout_s'],
                            'the recorder to receive every lockstep topic')
            _check_recording_start(orch)
            say('recording every lockstep topic from step 0')
        # Armed only now: a fault injected before the start check passed would end an attempt
        # that the check may still find missing its first steps (then it is started again), and
        # leave a bag without the plant's topics (a recorder that matched the plant late).
        if kill is not None:
            _arm_kill(orch, mon, kill)
    goals, late = run_goals(run, orch, client, say, start_rest=started)
    result.goals = goals
    result.late_starts = late
    if late:
        say(f'warning: goals {late} started after their start_time (not reproducible)')
    if len(goals) < len(run.goals) or not all(
            g.succeeded or (g.outcome == GoalOutcome.ABORTED and 'replaced' in g.reason)
            for g in goals):
        bad = next((g for g in goals if not g.succeeded and not (
            g.outcome == GoalOutcome.ABORTED and 'replaced' in g.reason)), None)
        result.outcome = RunOutcome.GOAL_FAILED
        result.error = (f'goal {bad.index} {bad.type} {bad.outcome.name}: {bad.reason}'
                        if bad else 'not every goal ran')
        # A node that died explains a failed goal better than the goal's reason.
        orch.check()
        return
    # The tail: record limits.tail_s simulated seconds after the last goal ended.
    last = goals[-1]
    end = (last.end_s if last.end_s is not None else mon.sim_time) + limits['tail_s']
    result.end_s = end
    orch.spin_until(lambda: mon.sim_time >= end - 1e-9, limits['wall_timeout_s'],
                    f'the tail of {limits["tail_s"]:g} s after the last goal')


def _arm_kill(orch, mon, kill):
    """Fault injection: SIGKILL ``kill[0]`` by its PID once simulated time reaches ``kill[1]``."""
    name, at = kill
    fired = []

    def maybe_kill():
        proc = orch.procs.get(name)
        if not fired and proc is not None and proc.running() and mon.sim_time is not None and (
                mon.sim_time >= at):
            fired.append(mon.sim_time)   # once: the victim stays 'running' until reaped
            proc.signal(signal.SIGKILL)
            if orch.say:
                orch.say(f'fault injection: SIGKILL to {name} (pid {proc.pid}) at '
                         f'{mon.sim_time:.3f} s')
    orch.on_spin.append(maybe_kill)


def _finished_bag(bag, say):
    """The bag path if finished, else rebuild it from the .part file (landair_sim.recover)."""
    if os.path.exists(bag):
        return bag
    part = bag + '.part'
    if os.path.exists(part):
        from landair_sim.recover import RecoverError, recover
        try:
            report = recover(part)
        except RecoverError as exc:
            say(f'the recorder did not finish the bag and recover failed: {exc}')
            return None
        say('the recorder did not finish the bag; ' + report.lines()[0])
        return report.output
    return None


def describe(result):
    """One line per goal and the outcome, for the console."""
    error = f' - {result.error}' if result.error else ''
    lines = [f'{result.run_id}: {result.outcome.value}{error}']
    for g in result.goals:
        start = f'{g.start_s:.2f}' if g.start_s is not None else '-'
        lines.append(f'  goal {g.index} {g.type:<8} {g.outcome.name:<9} start {start} s, '
                     f'{g.elapsed_s:6.2f} s: {g.reason}')
    if math.isfinite(result.sim_time_s) and math.isfinite(result.wall_time_s):
        lines.append(f'  {result.sim_time_s:.1f} s simulated in {result.wall_time_s:.1f} s wall')
    return '\n'.join(lines)


__all__ = ['GoalOutcome', 'GoalResult', 'MissionClient', 'RunResult', 'run_stack',
           'NodeExited', 'NodeStalled']
