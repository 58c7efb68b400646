"""Fusion's landing additions of issue 18, checked against their definitions without a plant:
the disturbance observer (a first-order filter of accelerometer force minus rotor thrust), the
slope normal of a setpoint, the attitude it holds on the ground, the hold brake and the config
checks. (The closed-loop effects are measured in landair_bringup's tests and the sweeps.)"""
import math

import numpy as np
import pytest

from landair_control import flatness
from landair_control.controller import (Controller, ControllerConfig, ControllerConfigError,
                                        ControllerInputError, Setpoint, StateView,
                                        _slope_normal)
from landair_model import aero
from landair_model.modes import Mode
from landair_model.params import load_plant_params

P = load_plant_params(None)
DT = 0.004


def _view(params, rotor=314.16, specific_force=None, quaternion=(0.0, 0.0, 0.0, 1.0),
          contact=(False,) * 4, height=3.0):
    return StateView(
        t=0.0, step=0, position=np.array([0.0, 0.0, height]),
        quaternion=np.array(quaternion, dtype=float), velocity_world=np.zeros(3),
        angular_velocity_body=np.zeros(3), arm_fold_angle=np.zeros(4), lock_pin=np.ones(4),
        rotor_speed=np.full(4, rotor), rotor_height=np.full(4, height + 0.1),
        wheel_contact=np.array(contact), height_above_ground=height, terrain_height=0.0,
        terrain_normal=np.array([0.0, 0.0, 1.0]),
        specific_force=None if specific_force is None else np.array(specific_force))


def _thrust(params, rotor, height):
    k = aero.ground_effect_ratio(height + 0.1, 0.0, params.rotor_radius,
                                 params.hover_induced_velocity,
                                 params.rotors.ground_effect_z_min)
    return 4.0 * params.c_T * rotor * rotor * k


def test_observer_is_the_first_order_filter_of_force_minus_thrust():
    """A constant external force F (world) on a level robot: the accelerometer reads (F + T e_z)
    / m; the estimate after k steps is F (1 - (1 - dt / tau)^k), component by component."""
    ctrl = Controller(ControllerConfig(kind='fusion', fusion_observer_time=0.1), P)
    force = np.array([30.0, -40.0, 12.0])
    rotor = 314.16
    f_sp = (force + np.array([0.0, 0.0, _thrust(P, rotor, 3.0)])) / P.mass
    view = _view(P, rotor, f_sp)
    sp = Setpoint(position=(0.0, 0.0, 3.0))
    for k in range(1, 51):
        ctrl.step(k * DT, DT, view, Mode.HOVERING, sp)
        expected = force * (1.0 - (1.0 - DT / 0.1) ** k)
        assert ctrl.external_force == pytest.approx(expected, rel=1e-9, abs=1e-9)


def test_observer_rotates_body_force_into_the_world():
    """Yawed by 90 deg, a body-x accelerometer force is a world-y force."""
    ctrl = Controller(ControllerConfig(kind='fusion', fusion_observer_time=DT), P)
    half = math.pi / 4.0
    q = (0.0, 0.0, math.sin(half), math.cos(half))
    rotor = 314.16
    f_sp = np.array([10.0 / P.mass, 0.0, _thrust(P, rotor, 3.0) / P.mass])
    ctrl.step(DT, DT, _view(P, rotor, f_sp, quaternion=q), Mode.HOVERING,
              Setpoint(position=(0.0, 0.0, 3.0)))
    assert ctrl.external_force == pytest.approx((0.0, 10.0, 0.0), abs=1e-9)


def test_observer_holds_in_contact_rests_on_the_ground_and_off_for_pid():
    rotor = 314.16
    f_sp = (np.array([20.0, 0.0, 0.0]) + [0.0, 0.0, _thrust(P, rotor, 3.0)]) / P.mass
    sp = Setpoint(position=(0.0, 0.0, 3.0))
    ctrl = Controller(ControllerConfig(kind='fusion', fusion_observer_time=DT), P)
    ctrl.step(DT, DT, _view(P, rotor, f_sp), Mode.HOVERING, sp)
    assert ctrl.external_force[0] == pytest.approx(20.0)
    # A wheel on the ground: the ground's forces are not a disturbance; the estimate is held.
    touching = _view(P, rotor, f_sp * 3.0, contact=(True, False, False, False))
    ctrl.step(2 * DT, DT, touching, Mode.HOVERING, sp)
    assert ctrl.external_force[0] == pytest.approx(20.0)
    ctrl.step(3 * DT, DT, _view(P, rotor, f_sp), Mode.STATIC, sp)
    assert ctrl.external_force == (0.0, 0.0, 0.0)
    pid = Controller(ControllerConfig(kind='pid'), P)
    pid.step(DT, DT, _view(P, rotor, f_sp), Mode.HOVERING, sp)
    assert pid.external_force == (0.0, 0.0, 0.0)
    # Not measured: nothing to estimate from.
    quiet = Controller(ControllerConfig(kind='fusion'), P)
    quiet.step(DT, DT, _view(P, rotor, None), Mode.HOVERING, sp)
    assert quiet.external_force == (0.0, 0.0, 0.0)


def test_observer_names_a_non_finite_accelerometer():
    ctrl = Controller(ControllerConfig(kind='fusion'), P)
    with pytest.raises(ControllerInputError, match='specific_force'):
        ctrl.step(DT, DT, _view(P, specific_force=[0.0, math.nan, 9.81]), Mode.HOVERING,
                  Setpoint(position=(0.0, 0.0, 3.0)))


@pytest.mark.parametrize('angle_deg, heading_deg', [(0.0, 0.0), (10.0, 0.0), (30.0, 0.0),
                                                    (30.0, 90.0), (25.0, -135.0)])
def test_slope_normal_is_the_unit_normal_leaning_against_the_uphill_heading(angle_deg,
                                                                            heading_deg):
    a, h = math.radians(angle_deg), math.radians(heading_deg)
    n = np.array(_slope_normal(Setpoint(slope_angle=a, slope_heading=h)))
    uphill = np.array([math.cos(h) * math.cos(a), math.sin(h) * math.cos(a), math.sin(a)])
    across = np.array([-math.sin(h), math.cos(h), 0.0])
    assert np.linalg.norm(n) == pytest.approx(1.0)
    assert n @ uphill == pytest.approx(0.0, abs=1e-12)
    assert n @ across == pytest.approx(0.0, abs=1e-12)
    assert n[2] == pytest.approx(math.cos(a))
    # The body z of the attitude held on the ground is that normal, at any heading.
    r = flatness.rotation_from_thrust(n, 0.7)
    assert r[:, 2] == pytest.approx(n)


def test_hold_brake_when_not_driving_and_full_brake_in_the_safe_command():
    ctrl = Controller(ControllerConfig(kind='fusion', hold_brake=0.6), P)
    cmd = ctrl.step(DT, DT, _view(P, height=0.3), Mode.STATIC, Setpoint())
    assert cmd.brake == 0.6
    assert ctrl.safe_command().brake == 1.0
    flying = ctrl.step(2 * DT, DT, _view(P), Mode.HOVERING, Setpoint(position=(0.0, 0.0, 3.0)))
    assert flying.brake == 0.6


@pytest.mark.parametrize('field, value', [('fusion_observer_time', -0.1),
                                          ('fusion_observer_time', math.nan),
                                          ('hold_brake', 1.5), ('hold_brake', -0.1),
                                          ('fusion_attitude_blend', -1.0),
                                          ('fusion_blend_max_slope', 2.0),
                                          ('fusion_lean_release', -0.1),
                                          ('fusion_lean_release', math.inf)])
def test_bad_landing_parameters_are_named(field, value):
    with pytest.raises(ControllerConfigError, match=field):
        ControllerConfig(**{field: value})


def _standing(velocity):
    """A level robot standing on all four wheels at ride height, body rates zero, its CoM
    moving at ``velocity`` (3,) m/s (sliding on its tires)."""
    view = _view(P, rotor=150.0, contact=(True,) * 4, height=0.35)
    return StateView(**dict(vars(view), velocity_world=np.array(velocity, dtype=float)))


def _hover_reference(height):
    from landair_control.controller import TrajectoryRef
    from landair_control.segments import JerkSegments
    segs = JerkSegments(t_start=[0.0], duration=[0.5], position=[[0.0, 0.0, height]],
                        velocity=[[0.0, 0.0, 0.0]], acceleration=[[0.0, 0.0, 0.0]],
                        jerk=[[0.0, 0.0, 0.0]])
    return TrajectoryRef(segs, start_time=0.0)


def test_fusion_keeps_the_lqr_on_while_the_robot_still_slides_on_its_wheels():
    """All four wheels down and no body rate, but the CoM moving at 1 m/s: the collective is
    released (the tires then carry the whole weight) but the LQR stays on, no touchdown, for as
    long as the robot slides; once the speed is below fusion_settle_speed the rotors idle at
    the next step."""
    cfg = ControllerConfig(kind='fusion', fusion_settle_speed=0.3)
    ctrl = Controller(cfg, P)
    traj = _hover_reference(0.35)
    sp = Setpoint(position=(0.0, 0.0, 0.0))
    sliding = _standing((1.0, 0.0, 0.0))
    steps = round(1.5 / DT)       # 1.5 s sliding, several times settle + release time
    assert steps * DT > 3 * (cfg.fusion_settle_time + cfg.fusion_release_time)
    for k in range(1, steps + 1):
        ctrl.step(k * DT, DT, sliding, Mode.LANDING, sp, traj)
        assert ctrl.status.law == 'lqr-contact'
    # Released by now: the collective the LQR is given is zero.
    assert ctrl._contact_collective(200.0, 0.0) == 0.0
    stopped = _standing((0.2, 0.0, 0.0))      # below the settle speed
    cmd = ctrl.step((steps + 1) * DT, DT, stopped, Mode.LANDING, sp, traj)
    assert ctrl.status.law == 'touchdown'
    assert cmd.rotor_speed == (0.0,) * 4


def test_fusion_releases_a_robot_at_rest_after_settle_and_release_time():
    cfg = ControllerConfig(kind='fusion')
    ctrl = Controller(cfg, P)
    traj = _hover_reference(0.35)
    sp = Setpoint(position=(0.0, 0.0, 0.0))
    rest = _standing((0.0, 0.0, 0.0))
    for k in range(1, 200):
        ctrl.step(k * DT, DT, rest, Mode.LANDING, sp, traj)
        if ctrl.status.law == 'touchdown':
            break
    # settled for fusion_settle_time, then released over fusion_release_time
    assert ctrl.status.law == 'touchdown'
    assert (k - 1) * DT == pytest.approx(cfg.fusion_settle_time + cfg.fusion_release_time,
                                         abs=2.5 * DT)


def test_settle_speed_must_be_positive():
    with pytest.raises(ControllerConfigError, match='fusion_settle_speed'):
        ControllerConfig(fusion_settle_speed=0.0)


@pytest.mark.parametrize('heading_deg', [0.0, 90.0, -135.0])
def test_lean_release_fades_only_the_cross_slope_part_on_steep_slopes(heading_deg):
    """The observer's force compensated: all of it until fusion_lean_release before the plan's
    end; then, on a slope steeper than fusion_blend_max_slope, the component across the slope
    fades linearly to zero at the end (and stays zero after it), the along-slope and vertical
    components untouched; on a gentle slope nothing fades."""
    cfg = ControllerConfig(kind='fusion', fusion_lean_release=0.3)
    ctrl = Controller(cfg, P)
    h = math.radians(heading_deg)
    uphill = np.array([math.cos(h), math.sin(h), 0.0])
    across = np.array([-math.sin(h), math.cos(h), 0.0])
    force = 30.0 * uphill + 50.0 * across + np.array([0.0, 0.0, -12.0])
    ctrl._f_ext = tuple(force.tolist())
    traj = _hover_reference(1.0)          # ends at t = 0.5 s
    steep = Setpoint(slope_angle=math.radians(30.0), slope_heading=h)
    gentle = Setpoint(slope_angle=math.radians(10.0), slope_heading=h)
    for now, kept in ((0.1, 1.0), (0.2, 1.0), (0.35, 0.5), (0.5, 0.0), (0.8, 0.0)):
        f = np.array(ctrl._compensated_force(now, steep, traj))
        assert f @ across == pytest.approx(50.0 * kept, abs=1e-9)
        assert f @ uphill == pytest.approx(30.0, abs=1e-9)
        assert f[2] == -12.0
        assert ctrl._compensated_force(now, gentle, traj) == pytest.approx(tuple(force))
    off = Controller(ControllerConfig(kind='fusion', fusion_lean_release=0.0), P)
    off._f_ext = tuple(force.tolist())
    assert off._compensated_force(0.5, steep, traj) == pytest.approx(tuple(force))


def test_rotors_idle_while_the_fsm_holds_them_after_an_arm_fault():
    """Mode.rotors_held_idle (issue 14): hovering with the arms unfolded and locked, the
    controller idles the rotors while the FSM holds them, and flies again once it does not."""
    ctrl = Controller(ControllerConfig(kind='fusion'), P)
    view = _view(P)
    held = ctrl.step(DT, DT, view, Mode.HOVERING,
                     Setpoint(position=(0.0, 0.0, 3.0), rotors_held_idle=True))
    assert held.rotor_speed == (0.0,) * 4 and ctrl.status.law == 'idle'
    assert 'holds the rotors idle' in ctrl.status.reason
    flying = ctrl.step(2 * DT, DT, view, Mode.HOVERING, Setpoint(position=(0.0, 0.0, 3.0)))
    assert min(flying.rotor_speed) > 0.0
