"""The robot's command and input data types, shared by the plant and the controllers. Pure: no
rclpy, no simulator code.

``ActuatorInput`` is landair_msgs/ActuatorCommand without its header, ``ServoInput``
landair_msgs/ServoCommand without its header, ``Disturbance`` an external wrench on the robot.
Their fields are validated where they enter a node or the plant (landair_sim.command_check), not
here: these are plain frozen records.
"""
import dataclasses

# drive_mode values, as in landair_msgs/ActuatorCommand.msg
DRIVE_TORQUE = 0
DRIVE_WHEEL_SPEED = 1
# rad, accepted overshoot of fold targets beyond [0, folded angle]
FOLD_SLACK = 1e-9


@dataclasses.dataclass(frozen=True)
class ActuatorInput:
    """Actuator command for one control period (landair_msgs/ActuatorCommand without header).

    rotor_speed (4,) rad/s in [0, max_rotor_speed]; drive_mode DRIVE_TORQUE or
    DRIVE_WHEEL_SPEED; drive_torque N m (total rear axle) in [-drive_torque_max, +max];
    wheel_speed rad/s (rear target) in [-drive_no_load_speed, +...]; steering_angle rad (bicycle,
    + = left) in [-max_steering_angle, +...]; brake in [0, 1].
    """
    rotor_speed: tuple = (0.0, 0.0, 0.0, 0.0)
    drive_mode: int = DRIVE_TORQUE
    drive_torque: float = 0.0
    wheel_speed: float = 0.0
    steering_angle: float = 0.0
    brake: float = 0.0

    @classmethod
    def idle(cls):
        """Rotors stopped, no drive torque, no steering, brakes released."""
        return cls()


@dataclasses.dataclass(frozen=True)
class ServoInput:
    """Arm servo command (landair_msgs/ServoCommand without header): fold_target (4,) rad in
    [0, folded_angle] (+-FOLD_SLACK), lock_engage (4,) bool."""
    fold_target: tuple = (0.0, 0.0, 0.0, 0.0)
    lock_engage: tuple = (True, True, True, True)

    @classmethod
    def hold(cls, angles):
        """Hold the given fold angles (4,) with all pins engaged."""
        return cls(tuple(float(a) for a in angles), (True, True, True, True))


@dataclasses.dataclass(frozen=True)
class Disturbance:
    """External force (3,) N at the centre of mass in the world frame, torque (3,) N m in body."""
    force: tuple = (0.0, 0.0, 0.0)
    torque: tuple = (0.0, 0.0, 0.0)

    @classmethod
    def none(cls):
        return cls()
