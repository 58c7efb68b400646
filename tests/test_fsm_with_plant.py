"""The real `fsm` and `plant` executables in lockstep: both transforms complete, and the
recorded /landair/joint_states (read back from the MCAP file with mcap-ros2-support, using only the
definitions stored in the file) show the fold order of SPEC section 1:

- flight -> drive: the rear arms fold (and lock) before a front arm leaves its position;
- drive -> flight: the front arms unfold (and lock) before a rear arm leaves its position;
and every arm moves only while its pin is retracted (unlock before move, lock after move).

The test process stands in for the controller: it answers every state with a braked, rotors-idle
ActuatorCommand, so the run is the FSM's servo sequencing against the real arm physics.
"""
import os

import pytest
from landair_msgs.action import Mission
from landair_msgs.msg import ActuatorCommand, Mode, PlantState
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.action import ActionClient

from landair_common import qos, topics
from landair_sim.conversions import FOLD_JOINTS, LOCK_JOINTS
from landair_common.process import ManagedProcess, executable_path
from landair_common.testing import Probe

MOVE_EPS = 0.02   # rad: an arm counts as having left a position beyond this


@pytest.fixture
def stack(tmp_path, ros_domain):
    env = ros_domain.env()
    bag = tmp_path / 'transforms.mcap'
    procs = [
        ManagedProcess('plant', [executable_path('landair_sim', 'plant'), '--ros-args',
                                 '-p', 'initial_arms:=unfolded'],
                       env=env, log_path=str(tmp_path / 'plant.log')),
        ManagedProcess('fsm', [executable_path('landair_fsm', 'fsm')], env=env,
                       log_path=str(tmp_path / 'fsm.log')),
        ManagedProcess('record', [executable_path('landair_sim', 'record'), '--output', str(bag),
                                  '--topics', topics.JOINT_STATES, topics.MODE,
                                  topics.PLANT_STATE],
                       env=env, log_path=str(tmp_path / 'record.log')),
    ]
    probe = Probe('transform_test')
    try:
        for p in procs:
            p.start()
        yield procs, probe, bag
    finally:
        probe.close()
        statuses = {p.name: p.stop() for p in reversed(procs)}
        logs = '\n'.join(f'--- {p.name}\n{p.read_log()[-3000:]}' for p in procs)
        assert all(s == 0 for s in statuses.values()), f'{statuses}\n{logs}'


def send_goal(probe, client, goal):
    probe.spin_until(client.server_is_ready, 30.0, 'the mission action server')
    future = client.send_goal_async(goal)
    probe.spin_until(future.done, 30.0, 'goal acceptance')
    return future.result()


def test_both_transforms_complete_in_the_order_of_spec(stack):
    procs, probe, bag = stack
    modes = probe.collect(Mode, topics.MODE, qos.LATCHED)
    act = probe.node.create_publisher(ActuatorCommand, topics.ACTUATOR_COMMAND, qos.COMMAND)

    def answer(state):
        act.publish(ActuatorCommand(step=state.step, header=state.header, brake=1.0))
    states = probe.collect(PlantState, topics.PLANT_STATE, qos.STATE, callback=answer)
    client = ActionClient(probe.node, Mission, topics.MISSION_ACTION)
    probe.spin_until(lambda: states and modes, 30.0, 'the first state and mode')

    def alive():
        dead = [p.name for p in procs if not p.running()]
        assert not dead, f'{dead} exited early'
        return True

    # Fold while standing: DRIVE_TO the spot it stands on.
    here = states[-1].pose.position
    goal = Mission.Goal(type=Mission.Goal.DRIVE_TO)
    goal.target.x, goal.target.y = here.x, here.y
    handle = send_goal(probe, client, goal)
    assert handle.accepted
    result = handle.get_result_async()
    probe.spin_until(lambda: alive() and result.done(), 120.0, 'the fold (DRIVE_TO) to finish')
    assert result.result().result.outcome == Mission.Result.SUCCEEDED, result.result().result
    # Unfold: TAKEOFF. Nobody spins the rotors here, so stop once TAKEOFF is reached.
    goal = Mission.Goal(type=Mission.Goal.TAKEOFF, altitude=2.0)
    assert send_goal(probe, client, goal).accepted
    probe.spin_until(lambda: alive() and modes[-1].mode == Mode.TAKEOFF, 120.0,
                     'the unfold to finish (mode TAKEOFF)')
    visited = [m.name for m in modes]
    visited = [v for i, v in enumerate(visited) if i == 0 or v != visited[i - 1]]
    assert visited[0] == 'STATIC' and visited[-1] == 'TAKEOFF', visited
    assert visited.count('TRANSFORM') == 2, visited
    record = next(p for p in procs if p.name == 'record')
    assert record.stop() == 0, record.read_log()
    check_fold_order_in_bag(str(bag))


def joint_series(bag):
    rows = []
    with open(bag, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, _, _, msg in reader.iter_decoded_messages(topics=[topics.JOINT_STATES]):
            pos = dict(zip(msg.name, msg.position))
            rows.append(([pos[j] for j in FOLD_JOINTS], [pos[j] for j in LOCK_JOINTS]))
    return rows


def check_fold_order_in_bag(bag):
    assert os.path.getsize(bag) > 0
    rows = joint_series(bag)
    assert len(rows) > 100, 'too few joint states recorded'
    folded = max(max(a) for a, _ in rows)
    front, rear = (0, 1), (2, 3)

    def first(pred):
        return next(i for i, row in enumerate(rows) if pred(*row))
    # Fold (flight -> drive): rear arms locked at folded before a front arm moves.
    rear_folded = first(lambda a, lk: all(abs(a[i] - folded) < MOVE_EPS and lk[i] == 1.0
                                          for i in rear))
    front_moves = first(lambda a, lk: any(a[i] > MOVE_EPS for i in front))
    rear_moves = first(lambda a, lk: any(a[i] > MOVE_EPS for i in rear))
    assert rear_moves < rear_folded <= front_moves, 'fold order: rear first, then front'
    all_folded = first(lambda a, lk: all(abs(x - folded) < MOVE_EPS for x in a)
                       and all(x == 1.0 for x in lk))
    # Unfold (drive -> flight): front arms locked at 0 before a rear arm moves.
    rest = rows[all_folded:]
    front_unfolded = next(i for i, (a, lk) in enumerate(rest)
                          if all(a[j] < MOVE_EPS and lk[j] == 1.0 for j in front))
    rear_leaves = next(i for i, (a, lk) in enumerate(rest)
                       if any(a[j] < folded - MOVE_EPS for j in rear))
    front_leaves = next(i for i, (a, lk) in enumerate(rest)
                        if any(a[j] < folded - MOVE_EPS for j in front))
    assert front_leaves < front_unfolded <= rear_leaves, 'unfold order: front first, then rear'
    assert all(x < MOVE_EPS for x in rest[-1][0]), 'all arms unfolded at the end'
    # An arm moves only with its pin retracted: between two rows in which the angle changed,
    # that arm's pin is not engaged.
    for (a0, _), (a1, lk1) in zip(rows, rows[1:]):
        for i in range(4):
            if abs(a1[i] - a0[i]) > 1e-3:
                assert lk1[i] < 1.0, f'arm {FOLD_JOINTS[i]} moved with its pin engaged'
