"""Conversions between the plant core's arrays and ROS messages (a ROS adapter, not core).

Everything here is "arrays in, message out" or the reverse, with no physics. The plant node,
the pure-core/ROS equivalence test and the metrics reader use the same functions.
"""
from array import array

import numpy as np
from geometry_msgs.msg import (Point, Pose, PoseWithCovariance, Quaternion, Transform,
                               TransformStamped, Twist, TwistWithCovariance, Vector3)
from landair_common.messages import header_msg, new_message, time_msg, time_of  # noqa: F401
from landair_msgs.msg import PlantState, ServoFeedback
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

ARMS = ('fl', 'fr', 'rl', 'rr')
FOLD_JOINTS = tuple(f'arm_{a}_fold' for a in ARMS)
LOCK_JOINTS = tuple(f'arm_{a}_lock' for a in ARMS)
WHEEL_JOINTS = tuple(f'wheel_{a}_spin' for a in ARMS)
STEER_JOINTS = ('wheel_fl_steer', 'wheel_fr_steer')
JOINT_NAMES = FOLD_JOINTS + LOCK_JOINTS + WHEEL_JOINTS + STEER_JOINTS
WORLD_FRAME = 'odom'
BODY_FRAME = 'base_link'
_F64 = np.float64


def _vec(v, cls=Vector3):
    """(3,) float array -> Vector3 or Point."""
    msg = new_message(cls)
    msg._x, msg._y, msg._z = v.tolist()
    return msg


def _quat(q):
    """(4,) float array xyzw -> Quaternion."""
    msg = new_message(Quaternion)
    msg._x, msg._y, msg._z, msg._w = q.tolist()
    return msg


def _pose(out):
    msg = new_message(Pose)
    msg._position = _vec(out.position, Point)
    msg._orientation = _quat(out.quaternion)
    return msg


def _twist(out):
    msg = new_message(Twist)
    msg._linear = _vec(out.velocity_body)
    msg._angular = _vec(out.angular_velocity_body)
    return msg


def clock_msg(t):
    """Simulation time in seconds -> rosgraph_msgs/Clock."""
    msg = new_message(Clock)
    msg._clock = time_msg(t)
    return msg


def plant_state_msg(out, stamp=None, run_id=0):
    """PlantOutput -> landair_msgs/PlantState (the arrays are copied, the stamp is not);
    run_id: the plant's incarnation."""
    msg = new_message(PlantState)
    msg._header = header_msg(stamp or time_msg(out.t), WORLD_FRAME)
    msg._step = int(out.step)
    msg._run_id = int(run_id)
    msg._pose = _pose(out)
    msg._twist = _twist(out)
    msg._velocity_world = _vec(out.velocity_world)
    msg._specific_force = _vec(out.specific_force)
    msg._arm_fold_angle = np.array(out.arm_fold_angle, _F64)
    msg._arm_fold_rate = np.array(out.arm_fold_rate, _F64)
    msg._arm_servo_torque = np.array(out.arm_servo_torque, _F64)
    msg._lock_pin = np.array(out.lock_pin, _F64)
    msg._rotor_speed = np.array(out.rotor_speed, _F64)
    msg._rotor_thrust = np.array(out.rotor_thrust, _F64)
    msg._rotor_height = np.array(out.rotor_height, _F64)
    msg._ground_effect_ratio = np.array(out.ground_effect_ratio, _F64)
    msg._rotor_position = [_vec(p, Point) for p in out.rotor_position]
    msg._wheel_speed = np.array(out.wheel_speed, _F64)
    msg._steering_angle = float(out.steering_angle)
    msg._front_wheel_steer = np.array(out.front_wheel_steer, _F64)
    msg._suspension_stroke = np.array(out.suspension_stroke, _F64)
    msg._suspension_rate = np.array(out.suspension_rate, _F64)
    msg._tire_normal_force = np.array(out.tire_normal_force, _F64)
    msg._wheel_contact = [bool(c) for c in out.wheel_contact]
    msg._height_above_ground = float(out.height_above_ground)
    msg._terrain_height = float(out.terrain_height)
    msg._terrain_normal = _vec(out.terrain_normal)
    msg._span = float(out.span)
    msg._projected_area = float(out.projected_area)
    msg._total_mass = float(out.total_mass)
    msg._disturbance_force = _vec(out.disturbance_force)
    msg._disturbance_torque = _vec(out.disturbance_torque)
    return msg


def odometry_msg(out, stamp=None):
    """PlantOutput -> nav_msgs/Odometry: pose in odom, twist in base_link (as the msg defines);
    covariances unknown = 0."""
    msg = new_message(Odometry)
    msg._header = header_msg(stamp or time_msg(out.t), WORLD_FRAME)
    msg._child_frame_id = BODY_FRAME
    pose = msg._pose = new_message(PoseWithCovariance)
    pose._pose = _pose(out)
    pose._covariance = np.zeros(36, _F64)
    twist = msg._twist = new_message(TwistWithCovariance)
    twist._twist = _twist(out)
    twist._covariance = np.zeros(36, _F64)
    return msg


def imu_msg(out, stamp=None):
    """PlantOutput -> sensor_msgs/Imu (ideal sensor at the CoM; covariances unknown = 0)."""
    msg = new_message(Imu)
    msg._header = header_msg(stamp or time_msg(out.t), BODY_FRAME)
    msg._orientation = _quat(out.quaternion)
    msg._orientation_covariance = np.zeros(9, _F64)
    msg._angular_velocity = _vec(out.angular_velocity_body)
    msg._angular_velocity_covariance = np.zeros(9, _F64)
    msg._linear_acceleration = _vec(out.specific_force)
    msg._linear_acceleration_covariance = np.zeros(9, _F64)
    return msg


_ZEROS4, _ZEROS2, _ZEROS10 = [0.0] * 4, [0.0] * 2, [0.0] * 10


def joint_state_msg(out, stamp=None, wheel_angles=None):
    """PlantOutput -> sensor_msgs/JointState with the joint names of SPEC section 6.

    Positions: fold angles rad (0 = unfolded), lock pins as normalized travel (1 = engaged),
    wheel spin angles rad (``wheel_angles`` (4,), integrated from the wheel speeds by
    landair_sim.robot_model.WheelAngles; 0 when None) and the steering joints' Ackermann angles.
    """
    msg = new_message(JointState)
    msg._header = header_msg(stamp or time_msg(out.t), '')
    msg._name = list(JOINT_NAMES)
    wheels = _ZEROS4 if wheel_angles is None else [float(a) for a in wheel_angles]
    msg._position = array('d', out.arm_fold_angle.tolist() + out.lock_pin.tolist() + wheels
                          + out.front_wheel_steer.tolist())
    msg._velocity = array('d', out.arm_fold_rate.tolist() + _ZEROS4 + out.wheel_speed.tolist()
                          + _ZEROS2)
    msg._effort = array('d', out.arm_servo_torque.tolist() + _ZEROS10)
    return msg


def joint_positions(out, wheel_angles):
    """{joint name: rad} of a PlantOutput for RobotModel.transforms: fold angles, wheel spin
    angles (4,) rad, front steering angles."""
    pos = dict(zip(FOLD_JOINTS, out.arm_fold_angle.tolist()))
    pos.update(zip(WHEEL_JOINTS, (float(a) for a in wheel_angles)))
    pos.update(zip(STEER_JOINTS, out.front_wheel_steer.tolist()))
    return pos


def _transform_stamped(stamp, parent, child, xyz, quat):
    msg = new_message(TransformStamped)
    msg._header = header_msg(stamp, parent)
    msg._child_frame_id = child
    tf = msg._transform = new_message(Transform)
    v = tf._translation = new_message(Vector3)
    v._x, v._y, v._z = (float(c) for c in xyz)
    q = tf._rotation = new_message(Quaternion)
    q._x, q._y, q._z, q._w = (float(c) for c in quat)
    return msg


def tf_msg(out, model, wheel_angles, stamp=None):
    """PlantOutput -> tf2_msgs/TFMessage for /tf: odom -> base_link (the PlantState pose) and one
    transform per moving joint of ``model`` (landair_sim.robot_model.RobotModel), parent ->
    child, as robot_state_publisher would publish from the joint states (wheel_angles (4,) rad:
    the wheel spin positions)."""
    stamp = stamp or time_msg(out.t)
    msg = new_message(TFMessage)
    items = [_transform_stamped(stamp, WORLD_FRAME, BODY_FRAME, out.position.tolist(),
                                out.quaternion.tolist())]
    items += [_transform_stamped(stamp, *t)
              for t in model.transforms(joint_positions(out, wheel_angles))]
    msg._transforms = items
    return msg


def tf_static_msg(model, stamp):
    """tf2_msgs/TFMessage for /tf_static: the fixed joints of ``model``, stamped ``stamp``."""
    msg = new_message(TFMessage)
    msg._transforms = [_transform_stamped(stamp, *t) for t in model.transforms({}, fixed=True)]
    return msg


def robot_description_msg(model):
    """std_msgs/String with ``model``'s URDF, for /robot_description."""
    msg = new_message(String)
    msg._data = model.urdf()
    return msg


def servo_feedback_msg(out, stamp=None):
    """PlantOutput -> landair_msgs/ServoFeedback (fold servos and lock pins)."""
    msg = new_message(ServoFeedback)
    msg._header = header_msg(stamp or time_msg(out.t), '')
    msg._fold_angle = np.array(out.arm_fold_angle, _F64)
    msg._fold_rate = np.array(out.arm_fold_rate, _F64)
    msg._fold_torque = np.array(out.arm_servo_torque, _F64)
    msg._fold_saturated = [bool(b) for b in out.fold_saturated]
    msg._lock_pin = np.array(out.lock_pin, _F64)
    msg._pin_engaged = [bool(b) for b in out.pin_engaged]
    msg._pin_retracted = [bool(b) for b in out.pin_retracted]
    return msg
