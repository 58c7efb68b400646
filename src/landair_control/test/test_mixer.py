"""Mixer: inverts its own allocation for the current arm geometry, refuses folded arms, keeps the
saturation priorities (collective, then roll/pitch, then yaw), and the yaw sign is physical."""
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from landair_control.mixer import AllocationError, Mixer, effectiveness
from landair_model import geometry
from landair_model.params import load_plant_params


@pytest.fixture(scope='module')
def params():
    return load_plant_params()


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(5.0, 100.0), min_size=4, max_size=4),
       st.lists(st.floats(-0.015, 0.015), min_size=4, max_size=4))
def test_allocation_inverts_the_effectiveness_of_the_current_geometry(params, thrust, angles):
    mixer = Mixer.from_plant(params, angles)
    thrust = np.asarray(thrust)
    w = mixer.wrench(thrust)
    out = mixer.allocate(w[0], w[1:])
    np.testing.assert_allclose(out.thrust, thrust, atol=1e-9)
    assert out.roll_pitch_scale == 1.0 and out.yaw_scale == 1.0
    # Independent reference for the wrench: sum of r x F and rotor reaction torques.
    r = geometry.rotor_positions_body(params, np.asarray(angles))
    n = geometry.rotor_axes_body(params, np.asarray(angles))
    force = (thrust[:, None] * n).sum(axis=0)
    torque = sum(np.cross(r[i], thrust[i] * n[i]) - params.spin_direction[i]
                 * params.c_Q / params.c_T * thrust[i] * n[i] for i in range(4))
    np.testing.assert_allclose(w, [force[2], *torque], atol=1e-9)


def test_folded_or_moving_arms_are_refused(params):
    with pytest.raises(AllocationError, match=r'arm_fold_angle\[0\]'):
        Mixer.from_plant(params, params.folded_angles)
    with pytest.raises(AllocationError, match=r'arm_fold_angle\[2\]'):
        Mixer.from_plant(params, [0.0, 0.0, 0.3, 0.0])


def test_degenerate_geometry_is_reported():
    # All rotors on one point: no torque authority, the matrix is singular.
    with pytest.raises(AllocationError, match='singular'):
        Mixer(np.zeros((4, 3)), np.tile([0.0, 0.0, 1.0], (4, 1)), [1, -1, -1, 1], 0.04,
              5e-4, 100.0)


def test_yaw_torque_comes_from_the_clockwise_rotors(params):
    mixer = Mixer.from_plant(params, np.zeros(4))
    out = mixer.allocate(params.mass * params.gravity, np.array([0.0, 0.0, 1.0]))
    hover = params.mass * params.gravity / 4.0
    spin = np.asarray(params.spin_direction)
    # Positive yaw (counter-clockwise torque on the body) = faster clockwise (s = -1) rotors.
    assert np.all(out.thrust[spin < 0] > hover) and np.all(out.thrust[spin > 0] < hover)


def test_saturation_keeps_collective_and_roll_pitch_before_yaw(params):
    mixer = Mixer.from_plant(params, np.zeros(4))
    weight = params.mass * params.gravity
    # Enormous yaw demand with moderate roll: collective and roll kept, yaw reduced.
    out = mixer.allocate(weight, np.array([5.0, 0.0, 500.0]))
    assert out.wrench[0] == pytest.approx(weight, rel=1e-9)
    assert out.wrench[1] == pytest.approx(5.0, rel=1e-9)
    assert 0.0 < out.yaw_scale < 1.0
    assert np.all(out.thrust <= mixer.t_max + 1e-9) and np.all(out.thrust >= 0.0)
    # A roll demand beyond authority at high collective: the collective gives way a little
    # (bounded shift), roll is scaled as little as possible, every rotor stays in bounds.
    out = mixer.allocate(0.95 * 4.0 * mixer.t_max, np.array([200.0, 0.0, 0.0]))
    assert np.all(out.thrust <= mixer.t_max + 1e-9) and np.all(out.thrust >= -1e-9)
    assert out.wrench[0] >= (1.0 - mixer.collective_shift) * 0.95 * 4.0 * mixer.t_max - 1e-6
    assert out.roll_pitch_scale < 1.0
    assert out.wrench[1] == pytest.approx(200.0 * out.roll_pitch_scale, rel=1e-6)
    # An impossible collective is clipped to the rotors' maximum.
    out = mixer.allocate(1e4, np.zeros(3))
    np.testing.assert_allclose(out.thrust, mixer.t_max)


def test_rotor_speeds_invert_thrust_and_compensate_ground_effect(params):
    mixer = Mixer.from_plant(params, np.zeros(4))
    thrust = np.array([40.0, 50.0, 60.0, 45.0])
    speeds = mixer.rotor_speeds(thrust)
    np.testing.assert_allclose(params.c_T * speeds ** 2, thrust)
    kappa = np.array([1.05, 1.1, 1.0, 1.2])
    np.testing.assert_allclose(params.c_T * mixer.rotor_speeds(thrust, kappa) ** 2 * kappa,
                               thrust)


def test_effectiveness_columns_by_hand():
    e = effectiveness([[1.0, 1.0, 0.0]], [[0.0, 0.0, 1.0]], [1.0], 0.1)
    # r x n = (1, -1, 0), reaction -s k_q n = (0, 0, -0.1).
    np.testing.assert_allclose(e[:, 0], [1.0, 1.0, -1.0, -0.1])
