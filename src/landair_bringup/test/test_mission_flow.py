"""Whole missions through the FSM core, and both transforms against the real plant core.

- The goal list of the issue 7 mission test (DRIVE_TO, TAKEOFF, FLY_TO, LAND, then DRIVE_TO
  again) with the kinematic robot: every goal succeeds and the modes DRIVE, TRANSFORM, TAKEOFF,
  FLYING, HOVERING, TRAJECTORY_PLANNING, LANDING are visited in that order, then the robot folds
  and drives on.
- Unfold (for TAKEOFF) and fold (for DRIVE_TO) against landair_sim.plant.Plant, whose servos are
  torque- and rate-limited and whose pins only pass a lock hole within the chamfer tolerance:
  the sequence completes, each arm ends at its lock angle with its pin fully in, the pairs move
  in the order of SPEC section 1, and a pin of the plant is never driven while its arm moves.
"""
import numpy as np
import pytest

from landair_fsm.config import FsmConfig
from landair_fsm.goals import Goal, GoalOutcome, GoalType
from landair_fsm.machine import ModeMachine, TickInput
from landair_model.modes import ArmConfiguration, Mode
from landair_fsm.sequencer import ServoSample
from landair_fsm.servo_model import HeadlessRig, KinematicRobot, ServoModel

ORDER = ['DRIVE', 'TRANSFORM', 'TAKEOFF', 'FLYING', 'HOVERING', 'TRAJECTORY_PLANNING', 'LANDING']


def is_subsequence(needle, haystack):
    it = iter(haystack)
    return all(any(x == y for y in it) for x in needle)


@pytest.mark.parametrize('start_folded', [False, True])
def test_issue7_goal_list_visits_the_modes_in_order(start_folded):
    rig = HeadlessRig(ModeMachine(FsmConfig.make()), ServoModel(folded=start_folded),
                      KinematicRobot())
    goals = [Goal(GoalType.DRIVE_TO, (5.0, 0.0, 0.0)), Goal(GoalType.TAKEOFF, altitude=3.0),
             Goal(GoalType.FLY_TO, (8.0, 2.0, 0.0), altitude=4.0),
             Goal(GoalType.LAND, (9.0, 2.0, 0.0)), Goal(GoalType.DRIVE_TO, (12.0, 2.0, 0.0))]
    for key, goal in enumerate(goals):
        rig.machine.submit_goal(key, goal)
        out = rig.run_until(lambda o: bool(o.events), 60.0, f'goal {key}')
        (ev,) = out.events
        assert ev.outcome == GoalOutcome.SUCCEEDED, ev.reason
        assert ev.goal_id == key + 1
    modes = [o.mode.name for _, o, _ in rig.history]
    visited = [m for i, m in enumerate(modes) if i == 0 or modes[i - 1] != m]
    assert is_subsequence(ORDER, visited), visited
    assert visited[-3:] == ['TRANSFORM', 'DRIVE', 'STATIC']   # folds and drives on
    assert np.allclose(rig.robot.position[:2], (12.0, 2.0), atol=0.5)
    final = rig.history[-1][1]
    assert final.arm_configuration == ArmConfiguration.FOLDED and final.fault == ''


# -- against the real plant core -------------------------------------------------------------
plant_mod = pytest.importorskip('landair_sim.plant')
from landair_model.params import load_plant_params  # noqa: E402
from landair_model.terrain import Terrain, TerrainParams  # noqa: E402


def plant_tick_input(out):
    """What the node builds from a PlantState, here straight from the PlantOutput."""
    sample = ServoSample(out.t, out.arm_fold_angle, out.arm_fold_rate, out.pin_engaged,
                         out.pin_retracted)
    return TickInput(position=out.position, velocity=out.velocity_world,
                     orientation=out.quaternion, height_above_ground=out.height_above_ground,
                     terrain_height=out.terrain_height, wheel_contact=out.wheel_contact,
                     suspension_stroke=out.suspension_stroke, servo=sample)


@pytest.fixture
def plant():
    params = load_plant_params(None)
    p = plant_mod.Plant(params, Terrain(TerrainParams()), physics_rate_hz=1000.0,
                        control_rate_hz=100.0)
    p.reset(position=(0.0, 0.0, None), yaw=0.0, arms='folded', on_ground=True)
    return p, params


def run_with_plant(plant, machine, until, max_steps, log):
    """Lockstep: tick on output k, apply the servo command for period k; brake, rotors off."""
    out = plant.output()
    for _ in range(max_steps):
        fsm = machine.tick(out.t, plant_tick_input(out))
        log.append((out, fsm))
        if until(fsm):
            return fsm
        out = plant.step(plant_mod.ActuatorInput(brake=1.0),
                         plant_mod.ServoInput(fsm.fold_target, fsm.lock_engage),
                         plant_mod.Disturbance.none())
    raise AssertionError(f'not reached in {max_steps} steps; last mode {fsm.mode.name} '
                         f'step {fsm.transform_step!r} fault {fsm.fault!r}')


def check_pairs_and_pins(log, first, second, goal_angles):
    """Order of the pairs and pins never driven while their arm moves, from the plant side."""
    unlock = [i for i, (_, f) in enumerate(log) if not all(f.lock_engage)]
    first_out = [i for i in unlock if not all(log[i][1].lock_engage[a] for a in first)]
    second_out = [i for i in unlock if not all(log[i][1].lock_engage[a] for a in second)]
    assert first_out and second_out and max(first_out) < min(second_out)
    for out, f in log:
        for arm in range(4):
            moving = abs(out.arm_fold_rate[arm]) > 0.05
            if f.lock_engage[arm] and out.lock_pin[arm] < 1.0 and moving:
                # a pin being driven in while the arm still swings would be a sequencing error
                raise AssertionError(f'pin {arm} commanded in while the arm moves at '
                                     f'{out.arm_fold_rate[arm]:.3f} rad/s (t={out.t:.2f})')
    final = log[-1][0]
    np.testing.assert_allclose(final.arm_fold_angle, goal_angles, atol=0.03)
    assert np.all(final.pin_engaged)


def test_unfold_and_fold_with_the_real_plant(plant):
    p, params = plant
    cfg = FsmConfig.make(folded_angles=list(params.folded_angles))
    machine = ModeMachine(cfg)
    log = []
    # TAKEOFF from folded: the unfold runs against the plant; stop when TAKEOFF is entered
    # (this test has no flight controller, so the rotors stay off).
    machine.submit_goal('takeoff', Goal(GoalType.TAKEOFF, altitude=2.0))
    out = run_with_plant(p, machine, lambda f: f.mode == Mode.TAKEOFF, 2000, log)
    assert out.arm_configuration == ArmConfiguration.UNFOLDED and out.rotors_enabled
    check_pairs_and_pins(log, (0, 1), (2, 3), np.zeros(4))
    t_unfold = log[-1][0].t
    assert 1.0 < t_unfold < 15.0
    machine.cancel_goal('takeoff')
    run_with_plant(p, machine, lambda f: f.mode == Mode.STATIC, 300, log)

    # DRIVE_TO from unfolded: the fold runs against the plant until DRIVE is entered.
    log = []
    machine.submit_goal('drive', Goal(GoalType.DRIVE_TO, (5.0, 0.0, 0.0)))
    out = run_with_plant(p, machine, lambda f: f.mode == Mode.DRIVE, 2000, log)
    assert out.arm_configuration == ArmConfiguration.FOLDED and out.drive_enabled
    check_pairs_and_pins(log, (2, 3), (0, 1), np.array(params.folded_angles))
    assert all(f.fault == '' for _, f in log)
