"""System tests of the real `plant` executable (started through its ros2-run path).

- Lockstep: the test answers every state k with an actuator and a servo command tagged k; the
  plant advances exactly one control period per answered step, and every topic it publishes
  carries monotonic simulation time.
- Free-run: the plant steps on its own; /clock and the state stream advance monotonically.
- Bad commands (NaN, negative rotor speed, out of range) are rejected, counted per field on
  /diagnostics, and the node keeps running and stepping.
"""
import math
import os
import re
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from landair_msgs.msg import ActuatorCommand, PlantState, ServoCommand, ServoFeedback
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_srvs.srv import Trigger

from landair_common import qos, topics
from landair_common.messages import time_of
from landair_sim.conversions import FOLD_JOINTS, LOCK_JOINTS
from landair_common.process import ManagedProcess, executable_path, wait_until
from landair_common.testing import Probe

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..', '..'))

STREAMS = {
    topics.CLOCK: (Clock, qos.CLOCK, lambda m: time_of(m.clock)),
    topics.PLANT_STATE: (PlantState, qos.STATE, lambda m: time_of(m.header.stamp)),
    topics.ODOM: (Odometry, qos.STATE, lambda m: time_of(m.header.stamp)),
    topics.IMU: (Imu, qos.STATE, lambda m: time_of(m.header.stamp)),
    topics.JOINT_STATES: (JointState, qos.STATE, lambda m: time_of(m.header.stamp)),
    topics.SERVO_FEEDBACK: (ServoFeedback, qos.STATE, lambda m: time_of(m.header.stamp)),
}


@pytest.fixture
def plant(tmp_path, ros_domain, request):
    params = getattr(request, 'param', [])
    argv = [executable_path('landair_sim', 'plant'), '--ros-args', '-p', 'initial_arms:=folded']
    for p in params:
        argv += ['-p', p]
    proc = ManagedProcess('plant', argv, env=ros_domain.env(),
                          log_path=str(tmp_path / 'plant.log'))
    probe = Probe('plant_test')
    try:
        for topic, (msg_type, profile, _) in STREAMS.items():
            probe.collect(msg_type, topic, profile)
        probe.collect(DiagnosticArray, topics.DIAGNOSTICS, qos.EVENTS)
        proc.start()
        yield proc, probe
    finally:
        status = proc.stop()
        probe.close()
        assert status == 0, f'plant exited with {status}:\n{proc.read_log()}'


def answer_steps(proc, probe, n_steps, actuator_for=None):
    """Act as controller and FSM: answer each new state k with commands tagged k."""
    act_pub = probe.node.create_publisher(ActuatorCommand, topics.ACTUATOR_COMMAND, qos.COMMAND)
    servo_pub = probe.node.create_publisher(ServoCommand, topics.SERVO_COMMAND, qos.COMMAND)
    states = probe.received[topics.PLANT_STATE]
    answered = set()

    def answer_new():
        for s in states:
            if s.step not in answered or s is states[-1]:
                answered.add(s.step)
                cmd = actuator_for(s.step) if actuator_for else ActuatorCommand(brake=1.0)
                cmd.step = s.step
                cmd.header.stamp = s.header.stamp
                servo = ServoCommand(step=s.step, header=s.header)
                servo.fold_target = np.array(s.arm_fold_angle)
                servo.lock_engage = [True] * 4
                act_pub.publish(cmd)
                servo_pub.publish(servo)
        return states and states[-1].step >= n_steps or not proc.running()

    probe.spin_until(answer_new, 60.0, f'{n_steps} lockstep steps')
    assert proc.running(), proc.read_log()


def assert_monotonic(probe):
    for topic, (_, _, stamp_of) in STREAMS.items():
        stamps = [stamp_of(m) for m in probe.received[topic]]
        assert len(stamps) >= 2, f'too few messages on {topic}'
        assert all(b >= a for a, b in zip(stamps, stamps[1:])), f'{topic} went back in time'
        assert stamps[-1] > stamps[0], f'{topic} did not advance'


def test_lockstep_steps_once_per_answer_with_monotonic_sim_time(plant):
    proc, probe = plant
    answer_steps(proc, probe, 50)
    states = probe.received[topics.PLANT_STATE]
    steps = sorted({s.step for s in states})
    assert steps == list(range(steps[-1] + 1)), 'a step was skipped'
    for s in states:   # t_k = k / 250 Hz exactly (integer step count, no float accumulation)
        assert time_of(s.header.stamp) == pytest.approx(s.step / 250.0, abs=1e-9)
    assert_monotonic(probe)
    joints = probe.received[topics.JOINT_STATES][-1]
    for name in FOLD_JOINTS + LOCK_JOINTS:
        assert name in joints.name
    locks = [joints.position[joints.name.index(n)] for n in LOCK_JOINTS]
    assert locks == pytest.approx([1.0] * 4)


def test_lockstep_waits_without_answers(plant):
    proc, probe = plant
    probe.spin_until(lambda: probe.received[topics.PLANT_STATE], 30.0, 'the first state')
    probe.spin_for(1.5)   # nobody answers: the plant must not advance (it re-sends state 0)
    assert {s.step for s in probe.received[topics.PLANT_STATE]} == {0}
    assert len(probe.received[topics.PLANT_STATE]) >= 2, 'state 0 was not re-sent'


@pytest.mark.parametrize('plant', [['start_subscribers:=2', 'resend_period:=0.1']],
                         indirect=True)
def test_state_0_waits_for_start_subscribers_and_a_late_subscriber_gets_step_0(plant):
    proc, probe = plant
    # The probe's one subscription to the state of the two awaited: nothing is published, not
    # even /clock (re-sends included), and the plant says what it waits for.
    probe.spin_until(lambda: 'state 0 waits for 2 subscriptions' in proc.read_log(), 30.0,
                     'the plant to start')
    probe.spin_for(2.0)
    assert probe.received[topics.PLANT_STATE] == [] and probe.received[topics.CLOCK] == []
    # A second subscription (as a recorder started with the stack would be): it too gets state
    # 0, so a bag would begin at step 0, and the lockstep then runs as always.
    late = []
    probe.node.create_subscription(PlantState, topics.PLANT_STATE, late.append, qos.STATE)
    answer_steps(proc, probe, 20)
    assert late and late[0].step == 0, [m.step for m in late[:3]]
    assert probe.received[topics.PLANT_STATE][0].step == 0
    assert time_of(probe.received[topics.CLOCK][0].clock) == 0.0
    assert 'state 0 published, 2 subscriptions' in proc.read_log()


@pytest.mark.parametrize('plant', [['start_paused:=true', 'resend_period:=0.1']], indirect=True)
def test_a_paused_plant_integrates_step_0_only_after_its_start_service(plant):
    proc, probe = plant
    probe.spin_until(lambda: probe.received[topics.PLANT_STATE], 30.0, 'state 0')
    client = probe.node.create_client(Trigger, '/plant/start', qos_profile=qos.REQUESTS)
    act_pub = probe.node.create_publisher(ActuatorCommand, topics.ACTUATOR_COMMAND, qos.COMMAND)
    servo_pub = probe.node.create_publisher(ServoCommand, topics.SERVO_COMMAND, qos.COMMAND)
    state = probe.received[topics.PLANT_STATE][0]
    servo = ServoCommand(step=0, header=state.header, lock_engage=[True] * 4)
    servo.fold_target = np.array(state.arm_fold_angle)
    # Step 0 answered (again and again): still no step 1 while paused.
    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline:
        act_pub.publish(ActuatorCommand(step=0, header=state.header, brake=1.0))
        servo_pub.publish(servo)
        probe.spin_for(0.1)
    assert {s.step for s in probe.received[topics.PLANT_STATE]} == {0}
    probe.spin_until(client.service_is_ready, 30.0, 'the plant start service')

    def call():
        future = client.call_async(Trigger.Request())
        probe.spin_until(future.done, 30.0, '~/start to answer')
        return future.result()
    first = call()
    assert first.success and first.message == 'started', first.message
    answer_steps(proc, probe, 10)
    # A repeated call (its caller lost the first answer) changes nothing and says so.
    again = call()
    assert again.success and again.message.startswith('already started'), again.message


@pytest.mark.parametrize('plant', [[]], indirect=True)
def test_the_start_service_of_a_plant_not_paused_says_so(plant):
    proc, probe = plant
    client = probe.node.create_client(Trigger, '/plant/start', qos_profile=qos.REQUESTS)
    probe.spin_until(client.service_is_ready, 30.0, 'the plant start service')
    future = client.call_async(Trigger.Request())
    probe.spin_until(future.done, 30.0, '~/start to answer')
    assert not future.result().success
    assert 'start_paused is false' in future.result().message
    answer_steps(proc, probe, 5)


@pytest.mark.parametrize('plant', [['start_subscribers:=50', 'start_wait:=1.0']], indirect=True)
def test_a_start_subscribers_count_never_reached_starts_after_start_wait_with_a_warning(plant):
    proc, probe = plant
    answer_steps(proc, probe, 5)
    log = proc.read_log()
    # 0 or 1: the probe may not have matched yet after 1 s of discovery
    assert re.search(r'has [01] of the 50 subscriptions awaited after 1\.\d s \(start_wait\): '
                     'starting anyway', log), log


@pytest.mark.parametrize('plant', [['stepping:=free_run', 'rate_factor:=4.0']], indirect=True)
def test_free_run_advances_with_monotonic_sim_time(plant):
    proc, probe = plant
    probe.spin_until(lambda: len(probe.received[topics.PLANT_STATE]) > 100, 60.0,
                     '100 free-run states')
    assert_monotonic(probe)
    steps = [s.step for s in probe.received[topics.PLANT_STATE]]
    assert steps == sorted(steps) and len(set(steps)) == len(steps)


def bad_command(step):
    cmd = ActuatorCommand(brake=1.0)
    if step % 10 == 3:
        cmd.rotor_speed = [0.0, math.nan, 0.0, 0.0]
    elif step % 10 == 6:
        cmd.rotor_speed = [0.0, 0.0, -5.0, 0.0]
    elif step % 10 == 9:
        cmd.brake = 7.0
    return cmd


def test_bad_commands_are_rejected_counted_and_the_plant_keeps_running(plant):
    proc, probe = plant
    # 300 steps = 1.2 s: past the plant's 1 s diagnostics period.
    answer_steps(proc, probe, 300, actuator_for=bad_command)
    probe.spin_until(lambda: any(_rejections(d) for d in probe.received[topics.DIAGNOSTICS]),
                     20.0, 'diagnostics with rejections')
    counts = _rejections(probe.received[topics.DIAGNOSTICS][-1])
    assert counts.get('actuator_command.rotor_speed[1]', 0) >= 20
    assert counts.get('actuator_command.rotor_speed[2]', 0) >= 20
    assert counts.get('actuator_command.brake', 0) >= 20
    last = probe.received[topics.PLANT_STATE][-1]
    assert all(math.isfinite(w) for w in last.rotor_speed)
    assert 'rejected actuator_command' in proc.read_log()


def _rejections(diag):
    out = {}
    for status in diag.status:
        for kv in status.values:
            if kv.key.startswith('rejected.'):
                out[kv.key[len('rejected.'):]] = int(kv.value)
    return out


def _plant(tmp_path, ros_domain, *ros_args):
    """The plant executable with these --ros-args, its output in tmp_path/plant.log."""
    return ManagedProcess('plant', [executable_path('landair_sim', 'plant'), '--ros-args',
                                    *ros_args], env=ros_domain.env(),
                          log_path=str(tmp_path / 'plant.log'))


def _exit_of(proc):
    """Start proc, wait (bounded) for it to exit by itself; (exit status, its log)."""
    proc.start()
    try:
        status = proc.proc.wait(timeout=60)
    finally:
        proc.stop()
    return status, proc.read_log()


def _started(proc):
    """Start proc, wait (bounded) for the plant's start-up line, stop it; (exit status, log)."""
    proc.start()
    try:
        wait_until(lambda: 'plant up' in proc.read_log() or not proc.running(), 60.0,
                   "the plant's start-up line")
        log = proc.read_log()
    finally:
        status = proc.stop()
    return status, log


@pytest.mark.parametrize('override,expected', [
    ('slope_deg:=50.0', 'slope_deg'),
    ('stepping:=sometimes', 'stepping'),
    ('control_rate_hz:=300.0', 'rate'),   # 1000 Hz physics is not an integer multiple of 300 Hz
    ('slope_dge:=30.0', "'slope_dge': not a parameter of node 'plant'"),   # a typo
])
def test_bad_node_parameter_stops_the_plant_naming_it(override, expected, tmp_path, ros_domain):
    status, log = _exit_of(_plant(tmp_path, ros_domain, '-p', override))
    assert status == 2, log
    assert expected in log and 'Traceback' not in log, log


def test_bad_plant_parameter_file_stops_the_plant_naming_it(tmp_path, ros_domain):
    bad = tmp_path / 'plant.yaml'
    bad.write_text('plant:\n  ros__parameters:\n    rotors:\n      c_T: -1.0\n')
    status, log = _exit_of(_plant(tmp_path, ros_domain, '-p', f'plant_config:={bad}'))
    assert status == 2, log
    assert 'rotors.c_T' in log and 'Traceback' not in log, log


def test_terrain_yaml_is_a_params_file_of_the_plant(tmp_path, ros_domain):
    text = open(os.path.join(ROOT, 'config', 'terrain.yaml'), encoding='utf-8').read()
    assert '    slope_deg: 0.0' in text
    custom = tmp_path / 'terrain.yaml'
    custom.write_text(text.replace('    slope_deg: 0.0', '    slope_deg: 20.0'))
    status, log = _started(_plant(tmp_path, ros_domain, '--params-file', str(custom), '-p',
                                  'stepping:=free_run'))
    assert 'plant up' in log and 'slope 20 deg' in log, log
    assert status == 0, log


def test_another_nodes_parameters_are_refused_naming_them(tmp_path, ros_domain):
    # an fsm parameter under the plant's key (a file meant for another node, relabelled)
    wrong = tmp_path / 'wrong.yaml'
    wrong.write_text('plant:\n  ros__parameters:\n    settle_time: 0.2\n')
    status, log = _exit_of(_plant(tmp_path, ros_domain, '--params-file', str(wrong)))
    assert status == 2, log
    assert "not a parameter of node 'plant'" in log and "'settle_time'" in log, log
    assert 'Traceback' not in log, log


def test_plant_yaml_is_a_params_file_of_the_plant(tmp_path, ros_domain):
    # config/plant.yaml loads like the other node files; a value given on the node overrides it
    # (a plant too heavy for its rotors stops the node naming the parameter).
    status, log = _exit_of(_plant(tmp_path, ros_domain, '--params-file',
                                  os.path.join(ROOT, 'config', 'plant.yaml'),
                                  '-p', 'body.total_mass:=60.0'))
    assert status == 2, log
    assert 'rotors.max_speed' in log and 'thrust-to-weight' in log, log
    status, log = _started(_plant(tmp_path, ros_domain, '--params-file',
                                  os.path.join(ROOT, 'config', 'plant.yaml'),
                                  '-p', 'stepping:=free_run'))
    assert 'plant up' in log and status == 0, log
