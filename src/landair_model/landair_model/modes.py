"""The eight modes of SPEC section 3 and the arm configurations, with the values of
landair_msgs/Mode.msg (a test checks that they agree). Pure: no rclpy."""
import enum


class Mode(enum.IntEnum):
    STATIC = 0
    TRANSFORM = 1
    DRIVE = 2
    TAKEOFF = 3
    FLYING = 4
    HOVERING = 5
    TRAJECTORY_PLANNING = 6
    LANDING = 7


# Modes in which the robot may be airborne: rotors may spin, pins must stay engaged.
AIRBORNE_MODES = frozenset({Mode.TAKEOFF, Mode.FLYING, Mode.HOVERING,
                            Mode.TRAJECTORY_PLANNING, Mode.LANDING})


class ArmConfiguration(enum.IntEnum):
    UNFOLDED = 0
    FOLDED = 1
    MOVING = 2
    UNKNOWN = 3
