"""The lockstep bookkeeping: a step completes only with every answer for exactly that step."""
import pytest

from landair_common.lockstep import LockstepError, StepGate, StepJoin


def test_gate_completes_only_with_all_answers_of_the_step():
    gate = StepGate(('actuator', 'servo'))
    assert not gate.offer('actuator', 0, 'a0')
    assert gate.missing() == ['servo']
    assert gate.offer('servo', 0, 's0')
    assert gate.take() == {'actuator': 'a0', 'servo': 's0'}
    assert gate.step == 1 and gate.missing() == ['actuator', 'servo']


def test_gate_ignores_and_counts_late_duplicates():
    gate = StepGate(('actuator',))
    assert gate.offer('actuator', 0, 1)
    gate.take()
    assert not gate.offer('actuator', 0, 1)
    assert gate.late == 1 and gate.step == 1


def test_gate_refuses_answers_from_the_future_and_unknown_inputs():
    gate = StepGate(('actuator',))
    with pytest.raises(LockstepError, match='step 3 while the plant is at step 0'):
        gate.offer('actuator', 3, 1)
    with pytest.raises(ValueError, match="'servo' is not a lockstep input"):
        gate.offer('servo', 0, 1)
    with pytest.raises(LockstepError, match='missing actuator'):
        gate.take()


def test_join_fires_once_per_step_with_inputs_of_that_step():
    join = StepJoin(('state', 'mode'))
    assert join.offer('state', 0, 's0') is None
    assert join.offer('state', 1, 's1') is None      # a fast topic runs ahead
    assert join.offer('mode', 0, 'm0') == {'state': 's0', 'mode': 'm0'}
    assert join.offer('mode', 0, 'm0 again') is None  # each step fires once
    assert join.offer('mode', 1, 'm1') == {'state': 's1', 'mode': 'm1'}
    assert join.offer('state', 0, 'old') is None


def test_join_bounds_its_memory():
    join = StepJoin(('state', 'mode'), keep=4)
    for k in range(100):
        join.offer('state', k, k)
    assert len(join._pending) <= 5
