"""One run end to end on a chosen backend, and its metrics from the bag it produced.

Backends:
- ``processes`` (default): every node a separate process (mission.run_stack).
- ``container``: processes too, the fsm, planner and controller nodes in one control container
  (landair_bringup.control_container; mission.run_stack with layout 'container').
- ``compose``: every node in one process on one executor (compose.run_composed).
- ``pure``: the pure-core loop, no ROS at all while simulating (pure_loop.run_pure); its
  messages are then serialized (landair_bringup.cdr.MessageEncoder, no middleware) into an MCAP
  file with the recorder's own writer, so the metrics come from a bag in every case.

``execute_run(run, out_dir, backend)`` returns ``(row, data, result)``: the summary row
(report.summary_row), the BagData read back from the bag (None without one) and the backend's
result object (mission.RunResult or pure_loop.PureResult).

``execute_together(runs, out_dirs, namespaces)`` runs several runs at the same time in one ROS
domain, each robot in its own namespace (processes backend): two robots sharing a domain.
"""
import math
import os
import threading

from landair_bringup import metrics as bagmetrics
from landair_bringup.report import summary_row

BACKENDS = ('processes', 'container', 'compose', 'pure')
PROCESS_BACKENDS = ('processes', 'container')   # mission.run_stack, layout separate / container


def undisturbed_touchdown_time(run, say=print):
    """s, simulation time of the first state with all four wheels in contact in
    TRAJECTORY_PLANNING or LANDING of ``run`` without its disturbance (pure loop, which a
    lockstep ROS run reproduces bit for bit); None without a touchdown."""
    from landair_bringup.pure_loop import run_pure
    twin = run.with_node_params('plant', disturbance_force=0.0)
    result = run_pure(twin, say=lambda _text: None)
    for rec in result.records:
        if rec.mode.mode in (6, 7) and all(rec.output.wheel_contact):
            return float(rec.output.t)
    say('undisturbed twin: no touchdown')
    return None


def resolve_disturbance(run, say=print):
    """The run with its plant disturbance_start resolved: for disturbance_lead_s > 0, the first
    control period starting at or after (undisturbed touchdown - lead), mid-period like a goal's
    start (scenario docstring). Other runs are returned as they are."""
    if run.disturbance_lead_s <= 0.0 or run.disturbance_n <= 0.0:
        return run
    t_td = undisturbed_touchdown_time(run, say)
    if t_td is None:
        return run
    dt = 1.0 / run.node_params('plant').get('control_rate_hz', 250.0)
    start = (math.ceil((t_td - run.disturbance_lead_s) / dt - 1e-6) - 0.5) * dt
    say(f'disturbance onset {start:.3f} s: {run.disturbance_lead_s:g} s before the undisturbed '
        f'touchdown at {t_td:.3f} s')
    return run.with_node_params('plant', disturbance_start=max(0.0, start))


def execute_run(run, out_dir, backend='processes', say=print, with_viz=True, kill=None,
                **placement):
    """(row, data, result) of one run (module docstring). placement: ``namespace``, ``lease``
    and ``stop`` of mission.run_stack (PROCESS_BACKENDS only)."""
    if backend not in BACKENDS:
        raise ValueError(f'backend {backend!r} is not one of {", ".join(BACKENDS)}')
    if placement and backend not in PROCESS_BACKENDS:
        raise ValueError(f'{", ".join(sorted(placement))}: only with the '
                         f'{" or ".join(PROCESS_BACKENDS)} backend')
    os.makedirs(out_dir, exist_ok=True)
    run = resolve_disturbance(run, say)
    if backend in PROCESS_BACKENDS:
        from landair_bringup.mission import run_stack
        result = run_stack(run, out_dir, say=say, with_viz=with_viz, kill=kill,
                           layout='container' if backend == 'container' else 'separate',
                           **placement)
    elif backend == 'compose':
        from landair_bringup.compose import run_composed
        result = run_composed(run, out_dir, say=say, with_viz=with_viz)
    else:
        from landair_bringup.pure_loop import run_pure
        result = run_pure(run, say=say)
        result.bag = write_bag(result, os.path.join(out_dir, f'{run.run_id}.mcap'),
                               _plant_params(run), run.node_params('plant').get('tf_every'))
        result.out_dir = out_dir
    data, m = None, None
    if result.bag and os.path.exists(result.bag):
        try:
            data = bagmetrics.read_bag(result.bag)
            if result.end_s is not None:      # a ROS stack steps on while it is stopped
                data = bagmetrics.until(data, result.end_s)
            m = bagmetrics.run_metrics(data, run.kind,
                                       bagmetrics.MetricsConfig.from_scenario(run.metrics))
        except bagmetrics.MetricsError as exc:
            say(f'metrics: {exc}')
            m = {'problems': [str(exc)]}
    row = summary_row(run, result, m, result.bag)
    return row, data, result


def _plant_params(run):
    """The PlantParams the plant node of ``run`` would load (its plant_config, or built-in)."""
    from landair_model.params import load_plant_params
    return load_plant_params(run.node_params('plant').get('plant_config') or None)


# Topic, message of a StepRecord, in the order the nodes publish them within one step, after
# the step's /clock (write_bag writes that one from the stamp). model, wheel_angles: the plant
# node's RobotModel and WheelAngles (fed every step, as the node feeds them); None, None: without
# the view derived from the state (no /tf, wheel positions 0), the messages of the commits before
# issue 15 (bench/pure_digest.py stays comparable with them).
def _record_messages(rec, model=None, wheel_angles=None, tf_every=1):
    from landair_sim import conversions as sconv
    from landair_common import topics
    out = rec.output
    stamp = rec.state.header.stamp
    wheels = None if wheel_angles is None else wheel_angles.update(out.step, out.t,
                                                                   out.wheel_speed)
    yield topics.SERVO_FEEDBACK, sconv.servo_feedback_msg(out, stamp)
    yield topics.ODOM, sconv.odometry_msg(out, stamp)
    yield topics.IMU, sconv.imu_msg(out, stamp)
    yield topics.JOINT_STATES, sconv.joint_state_msg(out, stamp, wheels)
    if model is not None and out.step % tf_every == 0:
        yield topics.TF, sconv.tf_msg(out, model, wheels, stamp)
    yield topics.PLANT_STATE, rec.state
    yield topics.MODE, rec.mode
    yield topics.SERVO_COMMAND, rec.servo
    if rec.trajectory is not None:
        yield topics.TRAJECTORY, rec.trajectory
    yield topics.PLANNER_STATUS, rec.status
    yield topics.ACTUATOR_COMMAND, rec.command


def write_bag(result, path, plant_params=None, tf_every=None):
    """Write a pure run's messages into an MCAP file with the recorder's writer: the same file
    layout as a recorded run (complete definitions, CDR from landair_bringup.cdr.MessageEncoder,
    compiled from the channel's own schema text: the bytes rclpy's serializer writes except the
    alignment padding, zero here, and rclpy's trailing bytes; for /clock the same bytes from
    recorder.clock_cdr; log time = the step's simulation time, the recorder's stats document).
    (rclpy's serializer was ~40 % of the time of writing a bag; the encoder is several times
    faster.) The plant node's latched /robot_description and /tf_static come first, at log time
    0, from the RobotModel of ``plant_params`` (a landair_model PlantParams; None: the built-in
    parameters), then per step /clock and the step's messages (/tf on the steps that are
    multiples of ``tf_every``, the plant node's parameter; None: its default).
    Returns the path."""
    from landair_bringup.cdr import MessageEncoder
    from landair_bringup.orchestra import TOPIC_TYPES
    from landair_common import topics
    from landair_model.params import load_plant_params
    from landair_sim import conversions as sconv
    from landair_sim.msgdefs import DefinitionSource
    from landair_sim.recorder import (McapRecorder, RecorderConfig, clock_cdr, qos_dict,
                                      qos_yaml, resolve_output)
    from landair_sim.robot_model import TF_EVERY, WheelAngles, robot_model
    tf_every = tf_every or TF_EVERY
    rec = McapRecorder(resolve_output(path, overwrite=True), RecorderConfig())
    defs = DefinitionSource()
    channels = {}
    for topic, (msg_type, profile) in TOPIC_TYPES.items():
        name = msg_type.__module__.split('.')[0] + '/msg/' + msg_type.__name__
        text = defs.full_text(name)
        ch = rec.add_channel(topic, name, text, qos_yaml([qos_dict(profile)]),
                             defs.type_hash(name))
        channels[topic] = ch.id, ch.layout.step_of, MessageEncoder(text, name, slots=True).encode
    clock_id, clock_step_of, _ = channels[topics.CLOCK]
    write, count_received = rec.write, rec.count_received
    model = robot_model(plant_params or load_plant_params(None))
    wheel_angles = WheelAngles()
    for topic, msg in ((topics.ROBOT_DESCRIPTION, sconv.robot_description_msg(model)),
                       (topics.TF_STATIC, sconv.tf_static_msg(model, sconv.time_msg(0.0)))):
        cid, step_of, encode = channels[topic]
        data = encode(msg)
        count_received(cid, step_of(data))
        write(cid, data, 0, 0)
    for r in result.records:
        ns = r.state.header.stamp.sec * 1_000_000_000 + r.state.header.stamp.nanosec
        # /clock: clock_cdr packs the bytes rclpy serializes Clock(clock=stamp) to (no padding;
        # test_record_core checks them equal) without building and serializing a message
        data = clock_cdr(ns)
        count_received(clock_id, clock_step_of(data))
        write(clock_id, data, ns, ns)
        for topic, msg in _record_messages(r, model, wheel_angles, tf_every):
            cid, step_of, encode = channels[topic]
            data = encode(msg)
            count_received(cid, step_of(data))
            write(cid, data, ns, ns)
    rec.close({'format': 'landair_record_stats/1', 'complete': True, 'source': 'pure_loop',
               'topics': rec.topic_stats()})
    return rec.paths.final


def execute_together(runs, out_dirs, namespaces, say_for=lambda i: print, with_viz=True,
                     backend='processes'):
    """Run ``runs`` at the same time in one ROS domain, run i's robot in ``namespaces[i]``
    (landair_common.topics.namespace_args: its topics, /clock, /tf and its parameter keys moved
    under the namespace), each its own processes (``backend``: one of PROCESS_BACKENDS) with its
    own recorder and bag in ``out_dirs[i]``. Returns [(row, data, result)] in the order of
    ``runs``.

    say_for(i): the progress printer of run i. Each run is watched from a thread of its own
    (its nodes are started from it and carry its parent-death signal, landair_common.lifeline);
    a Ctrl-C or SIGTERM in the calling (main) thread ends every run as INTERRUPTED, its nodes
    stopped in order and its bag finished, and is then raised again. ValueError for a bad or
    repeated namespace or mismatched lengths."""
    from landair_common import topics
    from landair_common.testing import DomainLease
    if backend not in PROCESS_BACKENDS:
        raise ValueError(f'backend {backend!r}: robots in one domain need one of '
                         f'{", ".join(PROCESS_BACKENDS)}')
    namespaces = [topics.check_namespace(ns) for ns in namespaces]
    if not (len(runs) == len(out_dirs) == len(namespaces)):
        raise ValueError(f'{len(runs)} runs, {len(out_dirs)} output folders and '
                         f'{len(namespaces)} namespaces: one of each per robot')
    if len(set(namespaces)) != len(namespaces):
        raise ValueError(f'the namespaces must differ, got {namespaces}')
    out = [None] * len(runs)
    errors = [None] * len(runs)
    done = [threading.Event() for _ in runs]
    stop = threading.Event()
    with DomainLease() as lease:
        def work(i):
            try:
                out[i] = execute_run(runs[i], out_dirs[i], backend, say=say_for(i),
                                     with_viz=with_viz, namespace=namespaces[i], lease=lease,
                                     stop=stop)
            except BaseException as exc:  # noqa: B902 - re-raised in the calling thread
                errors[i] = exc
            finally:
                done[i].set()

        def wait_all():
            # Event.wait, not Thread.join: a join that a Ctrl-C interrupts can leave CPython
            # believing the thread has ended (seen here: the process exited before a run had
            # written its result).
            for event in done:
                while not event.wait(0.2):
                    pass
        for i in range(len(runs)):
            threading.Thread(target=work, args=(i,), name=f'robot{namespaces[i]}').start()
        try:
            wait_all()
        except BaseException:
            stop.set()
            wait_all()
            for i, exc in enumerate(errors):
                if exc is not None and not isinstance(exc, KeyboardInterrupt):
                    say_for(i)(f'stopped with {type(exc).__name__}: {exc}')
            raise
    for exc in errors:
        if exc is not None:
            raise exc
    return out
