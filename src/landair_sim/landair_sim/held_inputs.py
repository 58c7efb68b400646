"""The plant's inputs as the plant node holds them, shared by the node and the pure-core loop
(landair_bringup.pure_loop), so both apply a command the same way. Pure: no rclpy.

- ``HeldInputs.accept_actuator(msg)`` / ``accept_servo(msg)``: a command (any object with the
  fields of landair_msgs ActuatorCommand / ServoCommand) passes landair_sim.command_check against
  the plant's limits and becomes the ActuatorInput / ServoInput in force; a rejected command
  raises CommandRejected naming the field and leaves the last valid one in force.
- ``HeldInputs.scenario_force(t)``: the scenario disturbance (world frame, N) in force at
  simulated time t: one random-direction force of the configured magnitude drawn from the run's
  seed (landair_sim.plant.random_disturbance), acting in [start, start + duration) (duration 0 =
  until the end); with ``until_touchdown`` it also ends at the first step at or after the start
  whose state has all four wheels in contact (the touchdown, whenever the controller gets there:
  every controller is disturbed over the same phase of its landing).
"""
import math

import numpy as np

from landair_sim.command_check import Limits, check_actuator, check_servo
from landair_sim.plant import ActuatorInput, ServoInput, random_disturbance


def plant_limits(params):
    """Limits of the commands a plant with PlantParams accepts."""
    return Limits(
        max_rotor_speed=params.max_rotor_speed,
        max_drive_torque=params.chassis.drive_torque_max,
        max_wheel_speed=params.chassis.drive_no_load_speed,
        max_steering_angle=params.chassis.max_steering_angle,
        max_fold_angle=float(np.max(params.folded_angles)) + 1e-9)


class HeldInputs:
    """Commands in force and the scenario disturbance schedule (see the module docstring).

    params: PlantParams; fold_angles (4,) rad: the arms' angles at start (the servo command in
    force until the first one arrives holds them, pins engaged); seed: the run's seed;
    disturbance_force N (0 = none), disturbance_start s, disturbance_duration s (0 = no end);
    until_touchdown: the force also ends at the touchdown (module docstring).
    """

    def __init__(self, params, fold_angles, seed=0, disturbance_force=0.0,
                 disturbance_start=0.0, disturbance_duration=0.0, until_touchdown=False):
        self.limits = plant_limits(params)
        rng = np.random.default_rng(seed)
        self._force = (random_disturbance(rng, disturbance_force) if disturbance_force > 0.0
                       else np.zeros(3))
        self.disturbance_start = float(disturbance_start)
        self.disturbance_end = (self.disturbance_start + disturbance_duration
                                if disturbance_duration else math.inf)
        self.until_touchdown = bool(until_touchdown)
        self.actuator = ActuatorInput.idle()
        self.servo = ServoInput(fold_target=np.array(fold_angles, dtype=float),
                                lock_engage=np.ones(4, dtype=bool))

    def accept_actuator(self, msg):
        """Check an ActuatorCommand-like message; it becomes the actuator input in force."""
        speeds, mode, torque, wheel, steer, brake = check_actuator(
            self.limits, msg.rotor_speed, msg.drive_mode, msg.drive_torque, msg.wheel_speed,
            msg.steering_angle, msg.brake)
        # rotor speeds as a tuple of the checked floats (Plant.step takes it without a
        # conversion; an array would be converted back to floats every step)
        self.actuator = ActuatorInput(rotor_speed=tuple(speeds), drive_mode=mode,
                                      drive_torque=torque, wheel_speed=wheel,
                                      steering_angle=steer, brake=brake)
        return self.actuator

    def accept_servo(self, msg):
        """Check a ServoCommand-like message; it becomes the servo input in force."""
        targets, locks = check_servo(self.limits, msg.fold_target, msg.lock_engage)
        self.servo = ServoInput(fold_target=np.array(targets),
                                lock_engage=np.array(locks, dtype=bool))
        return self.servo

    def scenario_force(self, t, wheel_contact=None):
        """(3,) N, the scenario force in force at simulated time t (s); wheel_contact (4,)
        bool of the state at t (used with until_touchdown: all four in contact at or after the
        start ends the force from t on)."""
        if (self.until_touchdown and wheel_contact is not None and self.disturbance_start <= t
                < self.disturbance_end and all(wheel_contact)):
            self.disturbance_end = t
        if self.disturbance_start <= t < self.disturbance_end:
            return self._force.copy()
        return np.zeros(3)
