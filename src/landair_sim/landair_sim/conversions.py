"""Conversions between the plant core's arrays and ROS messages (a ROS adapter, not core).

Everything here is "arrays in, message out" or the reverse, with no physics. The plant node,
the pure-core/ROS equivalence test and the metrics reader use the same functions.
"""
import math

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Vector3
from landair_msgs.msg import PlantState, ServoFeedback
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState

ARMS = ('fl', 'fr', 'rl', 'rr')
FOLD_JOINTS = tuple(f'arm_{a}_fold' for a in ARMS)
LOCK_JOINTS = tuple(f'arm_{a}_lock' for a in ARMS)
WHEEL_JOINTS = tuple(f'wheel_{a}_spin' for a in ARMS)
STEER_JOINTS = ('wheel_fl_steer', 'wheel_fr_steer')
JOINT_NAMES = FOLD_JOINTS + LOCK_JOINTS + WHEEL_JOINTS + STEER_JOINTS
WORLD_FRAME = 'odom'
BODY_FRAME = 'base_link'


def time_msg(t):
    """Simulation time in seconds -> builtin_interfaces/Time (exact for integer nanoseconds)."""
    ns = int(round(t * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def time_of(stamp):
    """builtin_interfaces/Time -> seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def clock_msg(t):
    return Clock(clock=time_msg(t))


def _vec(v, cls=Vector3):
    return cls(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _fill_pose(pose, out):
    pose.position = _vec(out.position, Point)
    q = out.quaternion
    pose.orientation.x, pose.orientation.y = float(q[0]), float(q[1])
    pose.orientation.z, pose.orientation.w = float(q[2]), float(q[3])


def plant_state_msg(out, stamp=None):
    """PlantOutput -> landair_msgs/PlantState."""
    msg = PlantState()
    msg.header.stamp = stamp or time_msg(out.t)
    msg.header.frame_id = WORLD_FRAME
    msg.step = int(out.step)
    _fill_pose(msg.pose, out)
    msg.twist.linear = _vec(out.velocity_body)
    msg.twist.angular = _vec(out.angular_velocity_body)
    msg.velocity_world = _vec(out.velocity_world)
    msg.specific_force = _vec(out.specific_force)
    msg.arm_fold_angle = np.asarray(out.arm_fold_angle, dtype=float)
    msg.arm_fold_rate = np.asarray(out.arm_fold_rate, dtype=float)
    msg.arm_servo_torque = np.asarray(out.arm_servo_torque, dtype=float)
    msg.lock_pin = np.asarray(out.lock_pin, dtype=float)
    msg.rotor_speed = np.asarray(out.rotor_speed, dtype=float)
    msg.rotor_thrust = np.asarray(out.rotor_thrust, dtype=float)
    msg.rotor_height = np.asarray(out.rotor_height, dtype=float)
    msg.ground_effect_ratio = np.asarray(out.ground_effect_ratio, dtype=float)
    msg.rotor_position = [_vec(p, Point) for p in out.rotor_position]
    msg.wheel_speed = np.asarray(out.wheel_speed, dtype=float)
    msg.steering_angle = float(out.steering_angle)
    msg.front_wheel_steer = np.asarray(out.front_wheel_steer, dtype=float)
    msg.suspension_stroke = np.asarray(out.suspension_stroke, dtype=float)
    msg.suspension_rate = np.asarray(out.suspension_rate, dtype=float)
    msg.tire_normal_force = np.asarray(out.tire_normal_force, dtype=float)
    msg.wheel_contact = [bool(c) for c in out.wheel_contact]
    msg.height_above_ground = float(out.height_above_ground)
    msg.terrain_height = float(out.terrain_height)
    msg.terrain_normal = _vec(out.terrain_normal)
    msg.span = float(out.span)
    msg.projected_area = float(out.projected_area)
    msg.total_mass = float(out.total_mass)
    msg.disturbance_force = _vec(out.disturbance_force)
    msg.disturbance_torque = _vec(out.disturbance_torque)
    return msg


def odometry_msg(out, stamp=None):
    """PlantOutput -> nav_msgs/Odometry: pose in odom, twist in base_link (as the msg defines)."""
    msg = Odometry()
    msg.header.stamp = stamp or time_msg(out.t)
    msg.header.frame_id = WORLD_FRAME
    msg.child_frame_id = BODY_FRAME
    _fill_pose(msg.pose.pose, out)
    msg.twist.twist.linear = _vec(out.velocity_body)
    msg.twist.twist.angular = _vec(out.angular_velocity_body)
    return msg


def imu_msg(out, stamp=None):
    """PlantOutput -> sensor_msgs/Imu (ideal sensor at the CoM; covariances unknown = 0)."""
    msg = Imu()
    msg.header.stamp = stamp or time_msg(out.t)
    msg.header.frame_id = BODY_FRAME
    q = out.quaternion
    msg.orientation.x, msg.orientation.y = float(q[0]), float(q[1])
    msg.orientation.z, msg.orientation.w = float(q[2]), float(q[3])
    msg.angular_velocity = _vec(out.angular_velocity_body)
    msg.linear_acceleration = _vec(out.specific_force)
    return msg


def joint_state_msg(out, stamp=None):
    """PlantOutput -> sensor_msgs/JointState with the joint names of SPEC section 6.

    Positions: fold angles rad (0 = unfolded), lock pins as normalized travel (1 = engaged),
    wheel spin angles are not integrated by the plant, so wheels report velocity only
    (position 0) and steering joints report their Ackermann angles.
    """
    msg = JointState()
    msg.header.stamp = stamp or time_msg(out.t)
    msg.name = list(JOINT_NAMES)
    msg.position = ([float(a) for a in out.arm_fold_angle] + [float(p) for p in out.lock_pin]
                    + [0.0] * 4 + [float(s) for s in out.front_wheel_steer])
    msg.velocity = ([float(r) for r in out.arm_fold_rate] + [0.0] * 4
                    + [float(w) for w in out.wheel_speed] + [0.0, 0.0])
    msg.effort = ([float(e) for e in out.arm_servo_torque] + [0.0] * 10)
    return msg


def servo_feedback_msg(out, stamp=None):
    msg = ServoFeedback()
    msg.header.stamp = stamp or time_msg(out.t)
    msg.fold_angle = np.asarray(out.arm_fold_angle, dtype=float)
    msg.fold_rate = np.asarray(out.arm_fold_rate, dtype=float)
    msg.fold_torque = np.asarray(out.arm_servo_torque, dtype=float)
    msg.fold_saturated = [bool(b) for b in out.fold_saturated]
    msg.lock_pin = np.asarray(out.lock_pin, dtype=float)
    msg.pin_engaged = [bool(b) for b in out.pin_engaged]
    msg.pin_retracted = [bool(b) for b in out.pin_retracted]
    return msg


def quaternion_to_rpy(x, y, z, w):
    """Unit quaternion -> (roll, pitch, yaw) rad, ZYX convention."""
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw
