"""Unit-quaternion helpers shared by the plant, the controller and the FSM. Pure: no rclpy.

Quaternions are [x, y, z, w] (ROS order), rotating body -> world; plain floats in and out.
"""
import math


def rotation(qx, qy, qz, qw):
    """9-tuple (r00, r01, r02, r10, r11, r12, r20, r21, r22), the rotation matrix body ->
    world (rows) of the unit quaternion [x, y, z, w]."""
    xx, yy, zz = qx * qx, qy * qy, qz * qz
    xy, xz, yz = qx * qy, qx * qz, qy * qz
    xw, yw, zw = qx * qw, qy * qw, qz * qw
    return (1.0 - 2.0 * (yy + zz), 2.0 * (xy - zw), 2.0 * (xz + yw),
            2.0 * (xy + zw), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - xw),
            2.0 * (xz - yw), 2.0 * (yz + xw), 1.0 - 2.0 * (xx + yy))


def yaw(qx, qy, qz, qw):
    """rad, the heading (ZYX Euler yaw) of the unit quaternion [x, y, z, w]."""
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
