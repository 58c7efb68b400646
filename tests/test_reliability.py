"""Issue 14: faults that must not stall, orphan or crash the stack. Each test reproduces one
fault against the real executables and checks the new behaviour.

- Children die with their parent: a child of a SIGKILLed parent gets SIGTERM
  (landair_common.lifeline) and is gone; the parent's domain lease stays held while any child
  that inherited it is alive; SIGKILL of run.py ends every node it started.
- Bad configuration exits 2 with one line (no traceback), unknown parameters and parameter files
  of other nodes or with mistyped node keys included; ``--kill`` is validated.
- One clean shutdown path: repeated SIGINT / SIGTERM to every node of a stepping stack gives
  exit 0, no traceback, no "context is not valid".
- Lockstep and command sources: a stray PlantState of another run does not stall the plant's
  participants; commands of another run or a second source are rejected and named on
  /diagnostics; a /landair/disturbance wrench times out.
- Loopback: a node started without ROS_AUTOMATIC_DISCOVERY_RANGE runs with LOCALHOST and binds
  its receiving sockets on 127.0.0.1; off loopback only the send sockets of rmw_fastrtps's own
  UDPv4 transport (0.0.0.0 and the host address, ephemeral ports).
"""
import ipaddress
import math
import os
import signal
import socket
import struct
import sys
import time

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from landair_msgs.msg import ActuatorCommand, PlantState, ServoCommand

from landair_bringup.orchestra import pid_alive
from landair_common import qos, topics
from landair_common.process import (ManagedProcess, executable_path, proc_text, proc_texts,
                                    stat_fields, wait_until)
from landair_common.process import run as run_child
from landair_common.testing import Probe
from support.mission_runs import drive_scenario_file

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# -- (a) children that die with their parent ---------------------------------------------------
PARENT = """
import signal, sys, time
from landair_common.process import ManagedProcess
from landair_common.testing import DomainLease
lease = DomainLease()
code = ('import signal, time\\n'
        + ('signal.signal(signal.SIGTERM, signal.SIG_IGN)\\n' if sys.argv[1] == 'ignore' else '')
        + 'print("ready", flush=True)\\n'
        + 'time.sleep(600)')
child = ManagedProcess('child', [sys.executable, '-c', code]).start()
print(lease.domain_id, child.pid, flush=True)
time.sleep(600)
"""


def _lease_free(domain_id):
    import fcntl
    from landair_common.testing import _LOCK_DIR
    fd = os.open(os.path.join(_LOCK_DIR, f'{domain_id}.lock'), os.O_RDWR)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    finally:
        os.close(fd)   # closing drops the test's own lock at once
    return True


def _start_parent(mode):
    parent = ManagedProcess('parent', [sys.executable, '-c', PARENT, mode], pipes=True).start()
    # Two lines on the shared stdout: the parent's (lease, child pid), the child's 'ready'.
    lines = [parent.proc.stdout.readline().split() for _ in range(2)]
    line = next(ln for ln in lines if len(ln) == 2)
    assert ['ready'] in lines, lines
    return parent, int(line[0]), int(line[1])


def test_a_child_dies_with_its_sigkilled_parent():
    parent, _, child = _start_parent('normal')
    try:
        parent.proc.kill()                           # SIGKILL by PID: no cleanup at all
        parent.proc.wait(timeout=30)
        wait_until(lambda: not pid_alive(child), 10.0, f'the child {child} to die')
    finally:
        parent.stop()
        if pid_alive(child):
            os.kill(child, signal.SIGKILL)


def test_the_domain_lease_is_held_until_the_children_are_gone():
    # A child that ignores its parent-death SIGTERM outlives the parent: the domain must stay
    # leased (it used to be released with the parent, and the next run collided with it).
    parent, domain, child = _start_parent('ignore')
    try:
        parent.proc.kill()
        parent.proc.wait(timeout=30)
        assert pid_alive(child)
        assert not _lease_free(domain), 'the lease was released while its child still runs'
        os.kill(child, signal.SIGKILL)
        wait_until(lambda: not pid_alive(child), 10.0, f'the child {child} to die')
        wait_until(lambda: _lease_free(domain), 10.0, f'domain {domain} to be free again')
    finally:
        parent.stop()
        if pid_alive(child):
            os.kill(child, signal.SIGKILL)


def _children_of(pid):
    out = []
    for child, stat in proc_texts('stat'):
        rest = stat_fields(stat)        # state ppid ...
        if int(rest[1]) == pid and rest[0] != 'Z':
            out.append(child)
    return out


def _cmdline(pid):
    return (proc_text(pid, 'cmdline') or '').replace('\0', ' ')


# An ssh drop sends SIGHUP to a run.py that did not ask to ignore it; a test runner started under
# nohup would pass SIG_IGN down to it (an ignored disposition survives exec): the shim restores
# the default before it execs run.py in the same process.
SIGHUP_DEFAULT = ('import os, signal, sys; signal.signal(signal.SIGHUP, signal.SIG_DFL); '
                  'os.execv(sys.executable, [sys.executable] + sys.argv[1:])')


@pytest.mark.parametrize('sig', [signal.SIGKILL, signal.SIGHUP])
def test_killing_run_py_ends_every_node_it_started(tmp_path, ros_domain, sig):
    scenario = drive_scenario_file(tmp_path / 'drive.yaml', 'orphan_test', 60.0)
    run = ManagedProcess('run', [sys.executable, '-c', SIGHUP_DEFAULT, '-m',
                                 'landair_bringup.run', '--scenario',
                                 str(scenario), '--out', str(tmp_path / 'runs'),
                                 '--no-viz'], env=ros_domain.env(),
                         log_path=str(tmp_path / 'run.log')).start()
    nodes = []
    try:
        # run.py's default layout: fsm, planner and controller in the control container
        names = ('plant', 'control_container', 'record')

        def all_up():
            kids = {p: _cmdline(p) for p in _children_of(run.pid)}
            up = [p for p, cmd in kids.items() if any(f'/{n} ' in cmd + ' ' for n in names)]
            return up if len(up) == len(names) else None
        nodes[:] = wait_until(all_up, 180.0, 'the three node processes of run.py')
        # Let the lockstep run a little (the nodes are busy, not idle, when the parent dies).
        wait_until(lambda: 'mode DRIVE' in run.read_log(), 180.0, 'the DRIVE goal to start')
        os.kill(run.pid, sig)
        run.proc.wait(timeout=30)
        t0 = time.monotonic()
        wait_until(lambda: not any(pid_alive(p) for p in nodes), 20.0,
                   'every node to end after its parent died')
        print(f'nodes gone {time.monotonic() - t0:.2f} s after {signal.Signals(sig).name} '
              'of run.py')
    finally:
        run.stop()
        for p in nodes:
            if pid_alive(p):
                os.kill(p, signal.SIGKILL)


# -- (b) bad configuration: exit 2, one line ---------------------------------------------------
def _write(tmp_path, name, content):
    path = tmp_path / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    return str(path)


BINARY = bytes(range(256)) * 4


def _bad_config_cases(tmp_path):
    plant = executable_path('landair_sim', 'plant')
    fsm = executable_path('landair_fsm', 'fsm')
    planner = executable_path('landair_control', 'planner')
    record = executable_path('landair_sim', 'record')
    run = [sys.executable, '-m', 'landair_bringup.run']
    planner_file = _write(tmp_path, 'planner.yaml', yaml.safe_dump(
        {'planner': {'ros__parameters': {'use_sim_time': True}}}))
    typo_file = _write(tmp_path, 'typo.yaml', yaml.safe_dump(
        {'plant': {'ros__parameters': {'slope_deg': 10.0}},
         'planer': {'ros__parameters': {'use_sim_time': True}}}))
    return {
        'binary plant_config': (
            [plant, '--ros-args', '-p', f'plant_config:={_write(tmp_path, "b.bin", BINARY)}'],
            "plant_config"),
        'missing params file': (
            [plant, '--ros-args', '--params-file', str(tmp_path / 'missing.yaml')],
            'No such file'),
        'non-YAML params file': (
            [plant, '--ros-args', '--params-file', _write(tmp_path, 'x.yaml', 'a: [1, 2\n')],
            'is not YAML'),
        'binary params file': (
            [plant, '--ros-args', '--params-file', _write(tmp_path, 'y.yaml', BINARY)],
            'not UTF-8'),
        "another node's params file": (
            [fsm, '--ros-args', '--params-file', planner_file],
            "has no parameters for node 'fsm'"),
        'mistyped node key': (
            [plant, '--ros-args', '--params-file', typo_file],
            "node key 'planer' names no node"),
        'unknown parameter': (
            [planner, '--ros-args', '-p', 'replan_sise:=3'],
            "'replan_sise': not a parameter of node 'planner'"),
        'bad --ros-args': (
            [planner, '--ros-args', '-p', 'no_value'],
            'must be -p NAME:=VALUE'),
        'record output dir missing': (
            [record, '-o', '/nonexistent/dir/x.mcap'],
            '/nonexistent/dir'),
        'record unknown parameter': (
            [record, '--ros-args', '-p', 'chunk_sise:=5000'],
            "'chunk_sise': not a parameter of node 'record'"),
        'run.py binary scenario': (
            [*run, '--scenario', _write(tmp_path, 's.yaml', BINARY)], 'not UTF-8'),
        'run.py --kill unknown node': ([*run, '--kill', 'plnt@3'], 'NODE is one of'),
        'run.py --kill negative time': ([*run, '--kill', 'plant@-3'], 'finite and >= 0'),
        'run.py --kill nan': ([*run, '--kill', 'plant@nan'], 'finite and >= 0'),
        'unknown LANDAIR_EXECUTOR': (['env', 'LANDAIR_EXECUTOR=bogus', fsm],
                                     "LANDAIR_EXECUTOR='bogus': must be one of events, single"),
        'record unknown LANDAIR_EXECUTOR': (
            ['env', 'LANDAIR_EXECUTOR=bogus', record, '-o', str(tmp_path / 'e.mcap')],
            "LANDAIR_EXECUTOR='bogus': must be one of events, single"),
        'run.py --namespaces relative': ([*run, '--namespaces', 'fusion', '/pid'],
                                         "namespace 'fusion' must be absolute"),
        'run.py --namespaces one for two runs': ([*run, '--namespaces', '/a'],
                                                 '1 namespaces for 2 run(s): give one per run'),
    }


CASES = ('binary plant_config', 'missing params file', 'non-YAML params file',
         'binary params file', "another node's params file", 'mistyped node key',
         'unknown parameter', 'bad --ros-args', 'record output dir missing',
         'record unknown parameter', 'run.py binary scenario', 'run.py --kill unknown node',
         'run.py --kill negative time', 'run.py --kill nan', 'unknown LANDAIR_EXECUTOR',
         'record unknown LANDAIR_EXECUTOR', 'run.py --namespaces relative',
         'run.py --namespaces one for two runs')


@pytest.mark.parametrize('case', CASES)
def test_bad_configuration_exits_2_with_one_line(tmp_path, ros_domain, case):
    argv, needle = _bad_config_cases(tmp_path)[case]
    done = run_child(argv, env=ros_domain.env(), cwd=str(tmp_path), capture_output=True,
                     text=True, timeout=120)
    text = done.stdout + done.stderr
    assert done.returncode == 2, text
    assert 'Traceback' not in text, text
    lines = [ln for ln in text.splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0], text


# -- (c) one clean shutdown path ---------------------------------------------------------------
STACK = (('plant', 'landair_sim'), ('fsm', 'landair_fsm'), ('planner', 'landair_control'),
         ('controller', 'landair_control'), ('viz', 'landair_sim'))


@pytest.mark.parametrize('round_', range(2))
def test_repeated_sigint_and_sigterm_stop_every_node_cleanly(tmp_path, ros_domain, round_):
    """A stepping stack (plant, fsm, planner, controller, viz: all busy) gets SIGINT, SIGINT
    and SIGTERM in quick succession in every node: each exits 0, with no traceback and no
    'context is not valid' (fsm and planner used to exit 1 with it, intermittently)."""
    procs = [ManagedProcess(name, [executable_path(pkg, name)], env=ros_domain.env(),
                            log_path=str(tmp_path / f'{name}.log')) for name, pkg in STACK]
    probe = Probe('shutdown_test')
    try:
        states = probe.collect(PlantState, topics.PLANT_STATE, qos.STATE)
        for p in procs:
            p.start()
        probe.spin_until(lambda: states and states[-1].step >= 100, 180.0,
                         'the stack to step to 100')
        for sig in (signal.SIGINT, signal.SIGINT, signal.SIGTERM):
            for p in procs:
                p.signal(sig)
            time.sleep(0.02 * (1 + round_))
        for p in procs:
            p.proc.wait(timeout=30)
        for p in procs:
            log = p.read_log()
            assert p.poll() == 0, f'{p.name} exited {p.poll()}:\n{log}'
            assert 'Traceback' not in log and 'context is not valid' not in log, log
    finally:
        for p in procs:
            p.stop()
        probe.close()


# -- (f, i) lockstep identity, command sources, disturbance timeout ------------------------------
def _diag_values(probe, name='landair plant'):
    out = {}
    for msg in probe.received.get(topics.DIAGNOSTICS, []):
        for st in msg.status:
            if st.name == name:
                out = {kv.key: kv.value for kv in st.values}
    return out


@pytest.fixture
def lockstep_plant(tmp_path, ros_domain):
    proc = ManagedProcess('plant', [executable_path('landair_sim', 'plant'), '--ros-args',
                                    '-p', 'diagnostics_period:=0.02'], env=ros_domain.env(),
                          log_path=str(tmp_path / 'plant.log'))
    probe = Probe('lockstep_test')
    try:
        probe.collect(PlantState, topics.PLANT_STATE, qos.STATE)
        probe.collect(DiagnosticArray, topics.DIAGNOSTICS, qos.EVENTS)
        pubs = {'act': probe.node.create_publisher(ActuatorCommand, topics.ACTUATOR_COMMAND,
                                                   qos.COMMAND),
                'servo': probe.node.create_publisher(ServoCommand, topics.SERVO_COMMAND,
                                                     qos.COMMAND),
                'rogue': probe.node.create_publisher(ServoCommand, topics.SERVO_COMMAND,
                                                     qos.COMMAND),
                'wrench': probe.node.create_publisher(WrenchStamped, topics.DISTURBANCE,
                                                      qos.COMMAND)}
        proc.start()
        yield proc, probe, pubs
    finally:
        status = proc.stop()
        probe.close()
        assert status == 0, proc.read_log()


def _answer(probe, pubs, k, source=0x1234, run_id=None, rogue=None):
    """Answer state k as the stack does (run_id of the state, a fixed source_id); with
    ``rogue`` a second servo publisher answers k too (unlock all pins)."""
    states = probe.received[topics.PLANT_STATE]
    state = probe.spin_until(lambda: next((s for s in reversed(states) if s.step == k), None),
                             60.0, f'state {k}')
    run = state.run_id if run_id is None else run_id
    if rogue is not None:
        pubs['rogue'].publish(ServoCommand(step=k, header=state.header, run_id=run,
                                           source_id=rogue, lock_engage=[False] * 4))
    pubs['act'].publish(ActuatorCommand(step=k, header=state.header, run_id=run,
                                        source_id=source, brake=1.0))
    pubs['servo'].publish(ServoCommand(step=k, header=state.header, run_id=run,
                                       source_id=source, lock_engage=[True] * 4))
    return state


def test_commands_of_another_run_or_source_are_rejected_and_named(lockstep_plant):
    proc, probe, pubs = lockstep_plant
    for k in range(5):
        state = _answer(probe, pubs, k)
    assert state.run_id != 0
    # A second servo source answering every step (it would unlock the pins in flight).
    for k in range(5, 15):
        state = _answer(probe, pubs, k, rogue=0xBAD)
    # A command of another run does not answer the step: with the servo answer in, the plant
    # still waits at step 15 until the actuator command of its own run comes.
    states = probe.received[topics.PLANT_STATE]
    state = probe.spin_until(lambda: next((s for s in states if s.step == 15), None), 60.0,
                             'state 15')
    pubs['servo'].publish(ServoCommand(step=15, header=state.header, run_id=state.run_id,
                                       source_id=0x1234, lock_engage=[True] * 4))
    pubs['act'].publish(ActuatorCommand(step=15, header=state.header, run_id=state.run_id ^ 1,
                                        source_id=0x1234, brake=1.0))
    probe.spin_for(1.0)
    assert max(s.step for s in states) == 15
    for k in range(15, 25):
        _answer(probe, pubs, k)
    probe.spin_until(lambda: _diag_values(probe).get('rejected.actuator_command.run_id') == '1',
                     60.0, 'the command of another run on /diagnostics')
    values = probe.spin_until(lambda: (lambda v: v if int(
        v.get('rejected.servo_command.source_id', 0)) >= 10 else None)(_diag_values(probe)),
        60.0, 'the rogue source to be counted')
    assert values['source.servo_command'] == '0x00001234'
    assert values['rogue_sources.servo_command'] == '0x00000bad'
    assert 'lockstep_test' in values['publishers.servo_command']
    assert all(s.lock_pin.min() == 1.0 for s in states)   # the pins never moved


def test_malformed_or_garbled_commands_never_move_the_plant(lockstep_plant):
    """Issue 14.9, malformed CDR: bytes cut short, a sequence length of 0xff.. are taken raw
    by the plant, fail to deserialize and are rejected and counted (field ``cdr``: a typed
    subscription would have them dropped by rmw_fastrtps without a trace); an empty payload
    never arrives (tests/test_malformed_cdr.py); the plant steps on. A garbled command
    that does decode (plain CDR relabelled XCDR2: Fast CDR reads other values out of it, here a
    nonsense step and the run id as source_id) and any command of a step the plant has not
    reached are rejected (field ``step``) before their values or source are used: the source
    followed stays the stack's, the pins never move."""
    from rclpy.serialization import deserialize_message, serialize_message
    proc, probe, pubs = lockstep_plant
    states = probe.received[topics.PLANT_STATE]
    state = probe.spin_until(lambda: next((s for s in states if s.step == 0), None), 60.0,
                             'state 0')
    unlock = serialize_message(ServoCommand(step=0, header=state.header, run_id=state.run_id,
                                            source_id=0xBEEF, lock_engage=[False] * 4))
    garbled = b'\x00\x07' + unlock[2:]          # encapsulation id CDR_LE -> CDR2_LE
    decoded = deserialize_message(garbled, ServoCommand)
    assert decoded.step > 0 and decoded.run_id in (0, state.run_id), decoded
    assert decoded.source_id not in (0, 0x1234, 0xBEEF), decoded
    malformed = {'cut short': unlock[:len(unlock) // 2], 'header only': unlock[:4],
                 'bad lengths': unlock[:4] + b'\xff' * (len(unlock) - 4), 'empty': b''}
    # One publisher each: an empty payload also stalls the reliable writer that sent it.
    junk = {name: probe.node.create_publisher(ServoCommand, topics.SERVO_COMMAND, qos.COMMAND)
            for name in (*malformed, 'garbled', 'ahead')}
    probe.spin_until(lambda: all(p.get_subscription_count() for p in junk.values()), 60.0,
                     'the junk publishers to match the plant')
    ahead = ServoCommand(step=1000, header=state.header, run_id=state.run_id, source_id=0xBEEF,
                         lock_engage=[False] * 4)

    def rejected_step():
        return int(_diag_values(probe).get('rejected.servo_command.step', 0))
    # Sent with every step until the garbled, then the early command is counted (a writer the
    # plant's reader has not matched yet loses what it sends), the malformed ones with them.
    k = 0
    for name, msg in (('garbled', garbled), ('ahead', ahead)):
        before = rejected_step()
        while rejected_step() <= before:
            assert k < 500, f'the {name} command was never counted: {_diag_values(probe)}'
            for bad, data in malformed.items():
                junk[bad].publish(data)
            junk[name].publish(msg)
            _answer(probe, pubs, k)
            k += 1
    for k in range(k, k + 10):
        _answer(probe, pubs, k)
    values = probe.spin_until(lambda: (lambda v: v if int(v.get('step', 0)) >= k - 4 else None)(
        _diag_values(probe)), 60.0, f'diagnostics of step {k - 4}')
    assert values['source.servo_command'] == '0x00001234', values
    # Rejected: the garbled and the early commands (field step, each copy that arrived) and the
    # malformed ones (field cdr: the three kinds that arrive, each sent with every step until
    # the garbled and the early one were counted), nothing else, and no failed take.
    step, cdr = int(values['rejected.servo_command.step']), int(
        values.get('rejected.servo_command.cdr', 0))
    assert step >= 2 and cdr >= 3 and int(values['rejected_total']) == step + cdr, values
    assert 'rejected.message.take' not in values, values
    assert all(s.lock_pin.min() == 1.0 for s in states)
    assert proc.running()


def test_a_disturbance_wrench_times_out_like_a_command(lockstep_plant):
    proc, probe, pubs = lockstep_plant
    _answer(probe, pubs, 0)
    msg = WrenchStamped()
    msg.header.frame_id = 'odom'
    msg.wrench.force.x = 20.0
    pubs['wrench'].publish(msg)
    probe.spin_for(0.5)
    forces = {}
    for k in range(1, 250):       # 1 s of simulated time; disturbance_timeout is 0.5 s
        state = _answer(probe, pubs, k)
        forces[k] = state.disturbance_force.x
    on = [k for k, f in forces.items() if f == 20.0]
    assert on and forces[max(forces)] == 0.0, forces
    # In force from its arrival for 0.5 s of simulated time (125 steps at 250 Hz), then off.
    assert 120 <= max(on) - min(on) + 1 <= 127


def test_a_rogue_that_unlocks_the_pins_in_flight_then_stops_leaves_the_rotors_idle(
        tmp_path, ros_domain):
    """Issue 14.4 at ROS level, on the real plant, fsm, planner and controller. A rogue that
    copies the FSM's run_id and source_id off /landair/servo_command (what the plant's source
    check cannot stop; only SROS2 would) answers every step a second time with the pins out,
    after the FSM's answer and before the controller's (which waits for the FSM and the
    planner). It unlocks the pins in the hover at 2 m; the FSM latches rotors_held_idle and the
    robot falls. Once the rogue stops and the pins are back in, the FSM (still HOVERING, no
    goal) used to spin the rotors up and climb: now every command keeps them idle and the
    robot stays on the ground."""
    from landair_msgs.action import Mission
    from landair_msgs.msg import Mode
    from rclpy.action import ActionClient
    from landair_common.messages import time_of
    names = (('plant', 'landair_sim', ['-p', 'initial_arms:=unfolded']),
             ('fsm', 'landair_fsm', []), ('planner', 'landair_control', []),
             ('controller', 'landair_control', []))
    procs = [ManagedProcess(n, [executable_path(p, n), '--ros-args', *args],
                            env=ros_domain.env(), log_path=str(tmp_path / f'{n}.log'))
             for n, p, args in names]
    probe = Probe('rogue_test')
    try:
        rogue = probe.node.create_publisher(ServoCommand, topics.SERVO_COMMAND, qos.COMMAND)
        on = {'rogue': False, 'sent': 0}

        def copy_with_pins_out(msg):
            if on['rogue'] and msg.source_id and all(msg.lock_engage):
                rogue.publish(ServoCommand(header=msg.header, step=msg.step, run_id=msg.run_id,
                                           source_id=msg.source_id, fold_target=msg.fold_target,
                                           lock_engage=[False] * 4))
                on['sent'] += 1
        probe.collect(ServoCommand, topics.SERVO_COMMAND, qos.COMMAND, copy_with_pins_out)
        states = probe.collect(PlantState, topics.PLANT_STATE, qos.STATE)
        modes = probe.collect(Mode, topics.MODE, qos.LATCHED)
        act = probe.collect(ActuatorCommand, topics.ACTUATOR_COMMAND, qos.COMMAND)
        probe.collect(DiagnosticArray, topics.DIAGNOSTICS, qos.EVENTS)
        for p in procs:
            p.start()

        def alive():
            dead = [p.name for p in procs if not p.running()]
            assert not dead, f'{dead} exited early'
            return True
        client = ActionClient(probe.node, Mission, topics.MISSION_ACTION)
        probe.spin_until(lambda: alive() and client.server_is_ready() and states, 180.0,
                         'the stack and the mission action server')
        future = client.send_goal_async(Mission.Goal(type=Mission.Goal.TAKEOFF, altitude=2.0))
        probe.spin_until(future.done, 60.0, 'the TAKEOFF goal to be accepted')
        probe.spin_until(lambda: alive() and modes and modes[-1].mode == Mode.HOVERING
                         and states[-1].pose.position.z > 1.5, 300.0, 'the hover at 2 m')
        on['rogue'] = True
        arm_fault = 'HOVERING: arms not unfolded and locked'
        probe.spin_until(lambda: alive() and modes[-1].fault.startswith(arm_fault), 120.0,
                         'the FSM to see the pins come out')
        on['rogue'] = False
        fault_step = next(m.step for m in modes if m.fault.startswith(arm_fault))
        stop = states[-1]
        t_stop = time_of(stop.header.stamp)
        probe.spin_until(lambda: alive() and time_of(states[-1].header.stamp) > t_stop + 3.0,
                         300.0, '3 s of simulated time after the rogue stopped')
        after = [s for s in states if s.step > stop.step]
        assert on['sent'] > 0 and any(s.lock_pin.min() < 1.0 for s in states), 'no unlock'
        assert after[-1].lock_pin.min() == 1.0, 'the pins did not come back in'
        # The FSM holds: still HOVERING without a goal, the fault says what it does...
        later = [m for m in modes if m.step >= fault_step]
        assert all(m.rotors_held_idle and m.mode == Mode.HOVERING for m in later), later[-1]
        assert later[-1].fault.endswith('rotors held at idle until a new goal'), later[-1]
        # ... the controller obeys: idle rotors in every command, no spin-up, no climb.
        assert all(max(m.rotor_speed) == 0.0 for m in act if m.step > fault_step)
        # State fault_step + 1 is the last one integrated with a command of the hover (the
        # fault step's own); from it on the rotors (first-order motors) only slow down and the
        # robot does not climb. (The state the probe had last when it saw the fault may be one
        # step older, with the rotors still speeding up: a CI run compared against that one.)
        ref = next((s for s in states if s.step == fault_step + 1), None)
        assert ref is not None, f'no state of step {fault_step + 1}'
        held = [s for s in states if s.step > ref.step]
        assert max(max(s.rotor_speed) for s in held) <= max(ref.rotor_speed)
        assert max(s.pose.position.z for s in held) <= ref.pose.position.z + 0.05
        assert all(after[-1].wheel_contact) and after[-1].height_above_ground < 0.5, (
            'the robot did not stay down')
        # The copied source_id passed the plant's source check (the documented limit).
        plant_diag = _diag_values(probe)
        assert plant_diag and 'rogue_sources.servo_command' not in plant_diag, plant_diag
    finally:
        probe.close()
        statuses = {p.name: p.stop() for p in reversed(procs)}
        assert all(s == 0 for s in statuses.values()), statuses


def test_a_stray_plant_state_does_not_stall_the_participants(tmp_path, ros_domain):
    """The real fsm, planner and controller follow the run of the first PlantState they take;
    a stray state of another run with a higher step (a second plant, a replay) used to be
    adopted and stall the stack for good."""
    names = (('fsm', 'landair_fsm'), ('planner', 'landair_control'),
             ('controller', 'landair_control'))
    procs = [ManagedProcess(n, [executable_path(p, n)], env=ros_domain.env(),
                            log_path=str(tmp_path / f'{n}.log')) for n, p in names]
    probe = Probe('stray_test')
    try:
        act = probe.collect(ActuatorCommand, topics.ACTUATOR_COMMAND, qos.COMMAND)
        servo = probe.collect(ServoCommand, topics.SERVO_COMMAND, qos.COMMAND)
        probe.collect(DiagnosticArray, topics.DIAGNOSTICS, qos.EVENTS)
        pub = probe.node.create_publisher(PlantState, topics.PLANT_STATE, qos.STATE)
        for p in procs:
            p.start()
        # The robot at rest: the state of a plant at step 0, re-stamped for each step k.
        from landair_common.messages import time_msg
        from landair_model.params import load_plant_params
        from landair_model.terrain import terrain_from_values
        from landair_sim.conversions import plant_state_msg
        from landair_sim.plant import Plant
        plant = Plant(load_plant_params(), terrain_from_values({}), physics_rate_hz=1000.0,
                      control_rate_hz=250.0)
        plant.reset(position=(0.0, 0.0, None), yaw=0.0, arms='folded', on_ground=True)
        out = plant.output()
        run_id = 0x51C0FFEE

        def answered(k):
            return (any(m.step == k for m in act) and any(m.step == k for m in servo))

        def step(k):
            msg = plant_state_msg(out, time_msg(k / 250.0), run_id=run_id)
            msg.step = k
            # Published until answered: the first ones may go out before every match.
            probe.spin_until(lambda: (pub.publish(msg) or True) and answered(k), 120.0,
                             f'the answers to step {k}')
        probe.spin_until(lambda: pub.get_subscription_count() >= 3, 120.0, 'discovery')
        for k in range(3):
            step(k)
        stray = plant_state_msg(plant.output(), run_id=0xDEAD)
        stray.step = 10_000
        for _ in range(5):    # a few copies: keep-last queues of a busy node may drop one
            pub.publish(stray)
            probe.spin_for(0.05)
        for k in range(3, 8):
            step(k)
        assert all(m.run_id == run_id for m in act + servo)
        assert not any(m.step == 10_000 for m in act + servo)

        def counted():
            found = {}
            for msg in probe.received[topics.DIAGNOSTICS]:
                for st in msg.status:
                    for kv in st.values:
                        if kv.key == 'foreign_states' and int(kv.value) > 0:
                            found[st.name] = int(kv.value)
            return found if len(found) >= 3 else None
        try:
            found = probe.spin_until(counted, 60.0, 'the stray state on /diagnostics of all three')
        except TimeoutError:
            seen = {(st.name, kv.key, kv.value) for msg in probe.received[topics.DIAGNOSTICS]
                    for st in msg.status for kv in st.values if 'states' in kv.key}
            raise AssertionError(f'diagnostics seen: {sorted(seen)}') from None
        assert set(found) == {'landair fsm', 'landair planner lockstep',
                              'landair controller lockstep'}, found
    finally:
        for p in procs:
            p.stop()
        probe.close()


def test_a_plant_left_alone_exits_with_one_line(tmp_path, ros_domain):
    """Every participant gone (or never there): after answer_timeout wall seconds without a
    command the lockstep plant exits 1 with one fatal line, it never spins on alone (the
    default is 300 s; 2 s here)."""
    proc = ManagedProcess('plant', [executable_path('landair_sim', 'plant'), '--ros-args',
                                    '-p', 'answer_timeout:=2.0'], env=ros_domain.env(),
                          log_path=str(tmp_path / 'plant.log')).start()
    try:
        assert proc.proc.wait(timeout=120) == 1, proc.read_log()
        log = proc.read_log()
        fatal = [ln for ln in log.splitlines() if '[FATAL]' in ln]
        assert len(fatal) == 1 and 'answer_timeout 2 s' in fatal[0], log
        assert 'Traceback' not in log, log
    finally:
        proc.stop()


# -- (e) loopback by default ----------------------------------------------------------------------
def _sockets(pid):
    """[(proto, local ip, port)] of the sockets process ``pid`` holds (Linux /proc)."""
    inodes = set()
    for fd in os.listdir(f'/proc/{pid}/fd'):
        try:
            target = os.readlink(f'/proc/{pid}/fd/{fd}')
        except OSError:
            continue
        if target.startswith('socket:['):
            inodes.add(target[8:-1])
    out = []
    for proto in ('udp', 'tcp', 'udp6', 'tcp6'):
        with open(f'/proc/{pid}/net/{proto}') as f:
            next(f)
            for line in f:
                parts = line.split()
                if parts[9] not in inodes:
                    continue
                addr, port = parts[1].split(':')
                if len(addr) == 8:
                    ip = socket.inet_ntoa(struct.pack('<I', int(addr, 16)))
                else:
                    ip = socket.inet_ntop(socket.AF_INET6, struct.pack(
                        '<4I', *struct.unpack('>4I', bytes.fromhex(addr))))
                out.append((proto, ip, int(port, 16)))
    return out


def test_a_node_without_the_discovery_range_runs_on_loopback(tmp_path, ros_domain):
    env = ros_domain.env()
    env.pop('ROS_AUTOMATIC_DISCOVERY_RANGE')
    env.pop('FASTRTPS_DEFAULT_PROFILES_FILE', None)
    env['ROS_STATIC_PEERS'] = '192.0.2.77'
    proc = ManagedProcess('plant', [executable_path('landair_sim', 'plant')], env=env,
                          log_path=str(tmp_path / 'plant.log')).start()
    probe = Probe('loopback_test')
    try:
        states = probe.collect(PlantState, topics.PLANT_STATE, qos.STATE)
        probe.spin_until(lambda: states, 120.0, 'a PlantState over loopback')
        with open(f'/proc/{proc.pid}/environ', 'rb') as f:
            environ = f.read().split(b'\0')
        assert b'ROS_AUTOMATIC_DISCOVERY_RANGE' not in b' '.join(environ)   # not exported...
        socks = _sockets(proc.pid)
        domain = int(env['ROS_DOMAIN_ID'])
        # ... yet the participant's fixed ports (7400 + 250 d + 10 + 2 i, + 1) bind loopback.
        fixed = [s for s in socks if 7400 + 250 * domain <= s[2] < 7400 + 250 * (domain + 1)]
        assert fixed, socks
        assert all(ipaddress.ip_address(ip).is_loopback for _, ip, _ in fixed), socks
        # Every socket on another address is a send socket of the UDPv4 transport that
        # rmw_fastrtps adds itself with LOCALHOST, after the profile's (no allowlist: no XML
        # setting reaches it; loopback.py): one on 0.0.0.0 and one per other interface address,
        # each bound to port 0 (an ephemeral port) and never read. Anything more (a receiving
        # socket on 0.0.0.0, a fixed or unique-flow port off loopback) fails here.
        with open('/proc/sys/net/ipv4/ip_local_port_range') as f:
            low, high = (int(v) for v in f.read().split())
        others = [(ip, port) for _, ip, port in socks
                  if not ipaddress.ip_address(ip).is_loopback]
        assert all(low <= port <= high for _, port in others), socks
        assert len({ip for ip, _ in others}) == len(others), socks   # one per address
        print(f'plant sockets: {socks}; not on loopback: {others} (the rmw\'s send sockets)')
    finally:
        assert proc.stop() == 0, proc.read_log()
        probe.close()


def test_env_sh_clears_static_peers():
    done = run_child(['bash', '-c', 'export ROS_STATIC_PEERS=192.0.2.77; unset '
                      'LANDAIR_DISCOVERY_RANGE; source scripts/env.sh --no-workspace; '
                      'echo "peers=${ROS_STATIC_PEERS:-none} '
                      'range=$ROS_AUTOMATIC_DISCOVERY_RANGE"'],
                     cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert 'peers=none range=LOCALHOST' in done.stdout, done.stdout + done.stderr


def test_shutdown_guard_deadline_ends_a_stuck_process(tmp_path):
    """The guard takes signals in its own thread: a main thread stuck in a C call still gets
    its deadline exit (status 1, one line), never a hang that needs SIGKILL."""
    code = ('import time\n'
            'from landair_common.shutdown import ShutdownGuard\n'
            "g = ShutdownGuard('stuck', deadline=1.0).install()\n"
            "print('ready', flush=True)\n"
            'time.sleep(600)\n')     # time.sleep is one C call: no Python handler runs in it
    proc = ManagedProcess('stuck', [sys.executable, '-c', code], pipes=True).start()
    try:
        assert proc.proc.stdout.readline().strip() == 'ready'
        proc.signal(signal.SIGTERM)
        proc.signal(signal.SIGINT)
        assert proc.proc.wait(timeout=30) == 1
    finally:
        proc.stop()


def test_math_isfinite_guard_for_kill_time():
    # The --kill parser refuses what float() accepts but is no time (nan, inf).
    from landair_bringup.run import _kill_arg
    from landair_bringup.scenario import ScenarioError
    assert _kill_arg('planner@1.5') == ('planner', 1.5)
    for text in ('plant@inf', 'plant@nan', 'plant', 'viz@1'):
        with pytest.raises(ScenarioError):
            _kill_arg(text, with_viz=text != 'viz@1')
    assert not math.isnan(_kill_arg('record@0')[1])


# -- (g) bags that do not depend on load --------------------------------------------------------
REC_TOPICS = (topics.CLOCK, topics.PLANT_STATE, topics.ACTUATOR_COMMAND, topics.SERVO_COMMAND,
              topics.ODOM)


def _record_lockstep(tmp_path, env, name, slow_every, n_steps=60):
    """Plant + recorder, the test answering as the participants do (a re-sent state gets the
    cached answers again). With ``slow_every`` the first answer of every such step comes only
    after 0.12 s, so the plant (resend_period 0.02 s) re-sends that state several times: the
    wall timing of a loaded machine. Returns (bag path, stats document)."""
    import json
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock
    bag, stats = tmp_path / f'{name}.mcap', tmp_path / f'{name}.json'
    rec = ManagedProcess('record', [executable_path('landair_sim', 'record'), '-o', str(bag),
                                    '--stats', str(stats), '--stats-interval', '0.05',
                                    '--topics', *REC_TOPICS], env=env,
                         log_path=str(tmp_path / f'{name}-record.log'))
    plant = ManagedProcess('plant', [executable_path('landair_sim', 'plant'), '--ros-args', '-p',
                                     'resend_period:=0.02'], env=env,
                           log_path=str(tmp_path / f'{name}-plant.log'))
    probe = Probe(f'load_test_{name}')
    try:
        states = probe.collect(PlantState, topics.PLANT_STATE, qos.STATE)
        act = probe.node.create_publisher(ActuatorCommand, topics.ACTUATOR_COMMAND, qos.COMMAND)
        servo = probe.node.create_publisher(ServoCommand, topics.SERVO_COMMAND, qos.COMMAND)
        # Announce the plant's topics so the recorder subscribes before the plant exists.
        probe.node.create_publisher(Clock, topics.CLOCK, qos.CLOCK)
        probe.node.create_publisher(PlantState, topics.PLANT_STATE, qos.STATE)
        probe.node.create_publisher(Odometry, topics.ODOM, qos.STATE)
        rec.start()
        probe.spin_until(lambda: all(any(i.node_name == 'record' for i in
                                         probe.node.get_subscriptions_info_by_topic(t))
                                     for t in REC_TOPICS), 120.0, 'the recorder to subscribe')
        plant.start()
        cache, seen, held = {}, 0, {}

        def recorder_has(topic):
            try:
                with open(stats) as f:
                    return json.load(f)['topics'].get(topic, {}).get('received', 0) > 0
            except (OSError, ValueError):
                return False
        # The plant re-sends state 0 until it is answered: answer once the recorder has it too
        # (a volatile message sent before the recorder matched the plant is not recorded).
        probe.spin_until(lambda: recorder_has(topics.PLANT_STATE) and recorder_has(topics.CLOCK),
                         120.0, 'the recorder to receive the plant')

        def answer():
            nonlocal seen
            while seen < len(states):
                s = states[seen]
                seen += 1
                k = int(s.step)
                if k in cache:
                    for pub, msg in zip((act, servo), cache[k]):
                        pub.publish(msg)
                elif slow_every and k % slow_every == slow_every // 2 and k not in held:
                    held[k] = time.monotonic()
                elif k not in held or time.monotonic() - held[k] > 0.12:
                    cache[k] = (ActuatorCommand(step=k, header=s.header, brake=1.0),
                                ServoCommand(step=k, header=s.header, lock_engage=[True] * 4))
                    for pub, msg in zip((act, servo), cache[k]):
                        pub.publish(msg)
            return max(cache, default=-1) >= n_steps

        probe.spin_until(answer, 180.0, f'{n_steps} steps')
        assert plant.stop() == 0, plant.read_log()
        assert rec.stop() == 0, rec.read_log()
        with open(stats) as f:
            return bag, json.load(f)
    finally:
        plant.stop()
        rec.stop()
        probe.close()


def _bag_counts(path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    counts, clock, steps = {}, [], []
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == topics.CLOCK:
                clock.append(msg.clock.sec * 1_000_000_000 + msg.clock.nanosec)
            elif channel.topic == topics.PLANT_STATE:
                steps.append(msg.step)
    return counts, clock, steps


def test_a_bag_does_not_depend_on_load(tmp_path, ros_domain):
    """Issue 14.8: the plant re-sends state k (and /clock) while it waits and the participants
    re-send their answers; the recorder wrote the re-sends, so a bag's counts changed with
    machine load. Now one recording with re-sends forced and one without give the same counts
    per topic, one PlantState per step and a strictly increasing /clock."""
    env = ros_domain.env()
    bag_a, stats_a = _record_lockstep(tmp_path, env, 'quiet', slow_every=0)
    bag_b, stats_b = _record_lockstep(tmp_path, env, 'loaded', slow_every=10)
    counts_a, _, _ = _bag_counts(bag_a)
    counts_b, clock, steps = _bag_counts(bag_b)
    dropped = stats_b['resends_dropped']
    assert dropped.get(topics.PLANT_STATE, 0) >= 6, dropped
    assert dropped.get(topics.CLOCK, 0) >= 6, dropped
    assert dropped.get(topics.ACTUATOR_COMMAND, 0) >= 1, dropped
    # The plant stops between two steps: both bags end within a step of each other.
    for topic in REC_TOPICS:
        if topic != topics.ODOM:
            assert abs(counts_a[topic] - counts_b[topic]) <= 1, (topic, counts_a, counts_b)
    # Odometry is sent once per step, never re-sent: step 0's goes out as the plant starts and
    # is lost when the recorder's reader has not matched the plant yet (README, reliability),
    # so a bag holds one odometry per PlantState, or one fewer.
    for counts in (counts_a, counts_b):
        assert counts[topics.PLANT_STATE] - 1 <= counts[topics.ODOM] \
            <= counts[topics.PLANT_STATE], counts
    assert all(b > a for a, b in zip(clock, clock[1:])), 'the bag /clock went back or repeated'
    assert steps == list(range(len(steps))), 'a PlantState step repeated or is missing'


def test_the_fsm_diagnostics_follow_simulated_time(tmp_path, ros_domain):
    """The FSM's /diagnostics came from a wall-time timer, so a bag's count followed the load
    (229 against 166 in two `make run` bags of one seed). Now: one every diagnostics_period of
    simulated time, from the tick, however slowly the steps come; nothing between ticks in a
    clean run."""
    from landair_common.messages import time_msg, time_of
    from landair_model.params import load_plant_params
    from landair_model.terrain import terrain_from_values
    from landair_sim.conversions import plant_state_msg
    from landair_sim.plant import Plant
    fsm = ManagedProcess('fsm', [executable_path('landair_fsm', 'fsm'), '--ros-args', '-p',
                                 'diagnostics_period:=0.1'], env=ros_domain.env(),
                         log_path=str(tmp_path / 'fsm.log'))
    probe = Probe('fsm_diag_test')
    try:
        servo = probe.collect(ServoCommand, topics.SERVO_COMMAND, qos.COMMAND)
        probe.collect(DiagnosticArray, topics.DIAGNOSTICS, qos.EVENTS)
        pub = probe.node.create_publisher(PlantState, topics.PLANT_STATE, qos.STATE)
        fsm.start()
        plant = Plant(load_plant_params(), terrain_from_values({}), physics_rate_hz=1000.0,
                      control_rate_hz=250.0)
        plant.reset(position=(0.0, 0.0, None), yaw=0.0, arms='folded', on_ground=True)
        out = plant.output()
        probe.spin_until(lambda: pub.get_subscription_count() >= 1, 120.0, 'discovery')
        for k in range(60):        # 0.236 s simulated, several wall seconds
            msg = plant_state_msg(out, time_msg(k / 250.0), run_id=0x5EED)
            msg.step = k
            probe.spin_until(lambda: (pub.publish(msg) or True)
                             and any(m.step == k for m in servo), 120.0, f'the answer to {k}')
            probe.spin_for(0.05)
        probe.spin_for(1.0)       # no tick now: a clean run publishes nothing off the tick

        def fsm_stamps():
            return [round(time_of(m.header.stamp), 6) for m in probe.received[topics.DIAGNOSTICS]
                    if any(st.name == 'landair fsm' for st in m.status)]
        assert fsm_stamps() == [0.0, 0.1, 0.2], fsm_stamps()
    finally:
        assert fsm.stop() == 0, fsm.read_log()
        probe.close()


def test_a_value_just_out_of_range_is_reported_as_it_is():
    # Issue 14.9: 450.0001 was reported as '450 out of range [0, 450]'.
    from landair_sim.command_check import CommandRejected, _in_range
    with pytest.raises(CommandRejected, match=r'450\.0001 out of range \[0, 450\]'):
        _in_range('rotor_speed[0]', 450.0001, 0.0, 450.0)


def test_a_command_with_a_stale_or_future_stamp_is_rejected_and_still_answers(lockstep_plant):
    from landair_common.messages import time_msg, time_of
    proc, probe, pubs = lockstep_plant
    _answer(probe, pubs, 0)
    states = probe.received[topics.PLANT_STATE]
    state = probe.spin_until(lambda: next((s for s in states if s.step == 1), None), 60.0,
                             'state 1')
    future = ServoCommand(step=1, run_id=state.run_id, source_id=0x1234, lock_engage=[True] * 4)
    future.header.stamp = time_msg(time_of(state.header.stamp) + 1.0)
    pubs['servo'].publish(future)
    pubs['act'].publish(ActuatorCommand(step=1, header=state.header, run_id=state.run_id,
                                        source_id=0x1234, brake=1.0))
    for k in range(2, 12):     # the step was answered (held command): the plant goes on
        _answer(probe, pubs, k)
    probe.spin_until(lambda: _diag_values(probe).get('rejected.servo_command.header.stamp')
                     == '1', 60.0, 'the future stamp on /diagnostics')
