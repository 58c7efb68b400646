"""Arms, fold servos and lock pins: rigid when locked, pushed by thrust when not, torque- and
rate-limited servos, pins that only engage at a lock position."""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from landair_model import geometry
from landair_model.params import PlantParams
from landair_model.commands import ActuatorInput, Disturbance, ServoInput
from landair_sim.plant import Plant
from landair_model.terrain import Terrain

P = PlantParams()
FOLDED = tuple(P.folded_angles)
L = geometry.arm_length(P)
# weight moment of an arm about its tilt axis (cuboid centre at L/2, tip mass at L)
ARM_WEIGHT_MOMENT = (P.arms.arm_mass * L / 2 + P.arms.tip_mass * L) * P.gravity


def run(plant, n, act, servo):
    return [plant.step(act, servo, Disturbance.none()) for _ in range(n)]


def test_locked_arm_is_rigid_under_thrust_and_the_unlocked_one_is_pushed():
    plant = Plant(P, Terrain())
    plant.reset()
    # 80 % of hover speed: stays on the ground, T L above the 8 N m servo plus the arm's weight
    w = 0.8 * P.hover_rotor_speed
    thrust = P.c_T * w * w
    assert thrust * L > P.servos.torque_max + ARM_WEIGHT_MOMENT
    brake = ActuatorInput(rotor_speed=(w,) * 4, brake=1.0)
    servo = ServoInput((0.0,) * 4, (False, True, True, True))       # only FL unlocked
    outs = run(plant, 500, brake, servo)                            # 2 s
    last = outs[-1]
    assert last.pin_retracted[0] and last.pin_engaged[1:].all()
    # locked arms: exactly at their lock angles, no motion at all
    for o in outs:
        assert np.all(o.arm_fold_angle[1:] == 0.0) and np.all(o.arm_tilt_angle[1:] == 0.0)
        assert np.all(o.arm_fold_rate[1:] == 0.0)
    # the unlocked arm is pushed up against the servo to its tilt end stop
    assert last.arm_tilt_angle[0] > P.servos.tilt_max - 0.02
    assert last.arm_tilt_servo_torque[0] == pytest.approx(-P.servos.torque_max)
    assert last.fold_saturated[0] and not last.fold_saturated[1:].any()
    # ... which tilts its thrust: the FL rotor axis leans by that angle
    assert last.rotor_position[0][2] > last.rotor_position[1][2] + 0.2
    # and the pin cannot go back in: it stalls at the block travel
    outs = run(plant, 250, brake, ServoInput((0.0,) * 4, (True,) * 4))
    assert outs[-1].lock_pin[0] == pytest.approx(P.servos.pin_block_travel)
    assert not outs[-1].pin_engaged[0]


def test_unlocked_arm_with_weak_thrust_is_held_by_the_servo():
    plant = Plant(P, Terrain())
    plant.reset()
    w = 0.3 * P.hover_rotor_speed
    thrust = P.c_T * w * w
    assert abs(thrust * L - ARM_WEIGHT_MOMENT) < P.servos.torque_max
    outs = run(plant, 500, ActuatorInput(rotor_speed=(w,) * 4, brake=1.0),
               ServoInput((0.0,) * 4, (False,) * 4))
    last = outs[-1]
    # static balance of the servo's PD loop: Kp Kd * error = T L - weight moment
    expect = (thrust * L - ARM_WEIGHT_MOMENT) / (P.servos.position_gain
                                                 * P.servos.velocity_gain)
    assert last.arm_tilt_angle == pytest.approx([expect] * 4, rel=0.05, abs=2e-4)
    assert not last.fold_saturated.any()


def test_unlock_fold_lock_reaches_the_folded_geometry_within_servo_limits():
    plant = Plant(P, Terrain())
    plant.reset()
    idle = ActuatorInput.idle()
    outs = run(plant, 100, idle, ServoInput((0.0,) * 4, (False,) * 4))
    # pin retracts in pin_stroke_time
    t_out = next(o.t for o in outs if o.pin_retracted.all())
    assert t_out == pytest.approx(P.servos.pin_stroke_time, abs=plant.dt_control + 1e-9)
    outs = run(plant, 750, idle, ServoInput(FOLDED, (False,) * 4))   # 3 s
    rates = np.array([o.arm_fold_rate for o in outs])
    torques = np.array([o.arm_servo_torque for o in outs])
    assert np.abs(rates).max() <= P.servos.rate_max * 1.01
    assert np.abs(rates).max() > 0.9 * P.servos.rate_max
    assert np.abs(torques).max() <= P.servos.torque_max
    # the fold takes at least angle / rate_max
    t_done = next(o.t for o in outs if np.all(np.abs(o.arm_fold_angle - FOLDED) < 0.01))
    assert t_done - outs[0].t >= FOLDED[0] / P.servos.rate_max - 0.01
    # the tilt follows the fold: front arms up by ~20 deg (servo sag under the arm weight)
    assert outs[-1].arm_tilt_angle[:2] == pytest.approx([math.radians(20.0)] * 2, abs=0.05)
    outs = run(plant, 100, idle, ServoInput(FOLDED, (True,) * 4))
    last = outs[-1]
    assert last.pin_engaged.all()
    # the pin's chamfer centres the arm exactly in its lock position
    assert last.arm_fold_angle == pytest.approx(FOLDED, abs=1e-12)
    assert last.arm_tilt_angle == pytest.approx(P.folded_tilts, abs=1e-12)
    assert last.span == pytest.approx(0.70) and last.projected_area == pytest.approx(
        geometry.projected_area(P, np.array(FOLDED)))
    rot = Rotation.from_quat(last.quaternion).as_matrix()          # scipy: [x, y, z, w]
    assert (last.rotor_position - last.position) @ rot == pytest.approx(
        geometry.rotor_positions_body(P, np.array(FOLDED)), abs=1e-9)


def test_pin_does_not_engage_away_from_a_lock_position():
    plant = Plant(P, Terrain())
    plant.reset()
    idle = ActuatorInput.idle()
    run(plant, 100, idle, ServoInput((0.0,) * 4, (False,) * 4))
    outs = run(plant, 300, idle, ServoInput((1.0,) * 4, (False,) * 4))
    assert outs[-1].arm_fold_angle == pytest.approx([1.0] * 4, abs=0.01)
    outs = run(plant, 250, idle, ServoInput((1.0,) * 4, (True,) * 4))
    assert outs[-1].lock_pin == pytest.approx([P.servos.pin_block_travel] * 4)
    assert not outs[-1].pin_engaged.any() and not outs[-1].pin_retracted.any()
    # the arm can still move; once it reaches the folded position the pin goes in
    outs = run(plant, 750, idle, ServoInput(FOLDED, (True,) * 4))
    assert outs[-1].pin_engaged.all()
    assert outs[-1].arm_fold_angle == pytest.approx(FOLDED, abs=1e-12)


def test_locked_arm_commanded_to_move_stays_and_saturates_the_servo():
    plant = Plant(P, Terrain())
    plant.reset()
    outs = run(plant, 100, ActuatorInput.idle(), ServoInput(FOLDED, (True,) * 4))
    assert np.all(outs[-1].arm_fold_angle == 0.0)
    assert outs[-1].fold_saturated.all()
    assert outs[-1].arm_servo_torque == pytest.approx([P.servos.torque_max] * 4)


def test_folding_changes_the_inertia_the_body_feels():
    # a yaw torque spins the folded robot faster than the unfolded one, by the inertia ratio
    rates = []
    for arms, angles in (('unfolded', np.zeros(4)), ('folded', np.array(FOLDED))):
        plant = Plant(P, Terrain())
        plant.reset(position=(0.0, 0.0, 50.0), on_ground=False, arms=arms)
        servo = ServoInput.hold(angles)
        out = None
        for _ in range(25):
            out = plant.step(ActuatorInput.idle(), servo, Disturbance((0.0, 0.0, 0.0),
                                                                      (0.0, 0.0, 2.0)))
        inertia = geometry.inertia_tensor(P, angles)
        rates.append((out.angular_velocity_body[2], inertia[2, 2]))
    (w_u, i_u), (w_f, i_f) = rates
    assert w_f / w_u == pytest.approx(i_u / i_f, rel=0.02)
