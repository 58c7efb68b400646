"""Messages <-> core objects of landair_control (a ROS adapter: it imports message types).

No logic beyond copying fields: PlantState -> StateView, Mode -> Setpoint, Plan -> Trajectory,
Trajectory -> TrajectoryRef, ActuatorInput -> ActuatorCommand.
"""
import math

import numpy as np
from geometry_msgs.msg import Point, Vector3
from landair_msgs.msg import ActuatorCommand, JerkSegment, PlannerStatus, Trajectory

from landair_control.controller import Setpoint, StateView, TrajectoryRef
from landair_control.segments import JerkSegments
from landair_common.messages import header_msg, new_message, time_msg, time_of

# The per-step messages (ActuatorCommand, PlannerStatus) are built as landair_sim.conversions
# builds the plant's messages: new_message (no generated __init__, whose eager defaults cost more
# than filling the message), then every field's slot written with exactly what the generated
# setter stores (the value itself for numbers, strings and nested messages, a new numpy float64
# array for double[N]). test/test_conversions_fast_messages.py checks the slot layout and
# compares the messages field by field and type by type with constructor-built ones.
_F64 = np.float64


def _xyz(v):
    return np.array([v.x, v.y, v.z], dtype=float)


def state_from_msg(msg):
    """landair_msgs/PlantState -> StateView (no validation: the cores check finiteness)."""
    o = msg.pose.orientation
    return StateView(
        t=time_of(msg.header.stamp), step=int(msg.step),
        position=_xyz(msg.pose.position),
        quaternion=np.array([o.x, o.y, o.z, o.w], dtype=float),
        velocity_world=_xyz(msg.velocity_world),
        angular_velocity_body=_xyz(msg.twist.angular),
        arm_fold_angle=np.array(msg.arm_fold_angle, dtype=float),
        lock_pin=np.array(msg.lock_pin, dtype=float),
        rotor_speed=np.array(msg.rotor_speed, dtype=float),
        rotor_height=np.array(msg.rotor_height, dtype=float),
        wheel_contact=np.array([bool(c) for c in msg.wheel_contact]),
        height_above_ground=float(msg.height_above_ground),
        terrain_height=float(msg.terrain_height),
        terrain_normal=_xyz(msg.terrain_normal),
        specific_force=_xyz(msg.specific_force))


def setpoint_from_mode(msg):
    """landair_msgs/Mode -> Setpoint (raises ControllerInputError for non-finite fields)."""
    p = msg.target_position
    return Setpoint(position=(p.x, p.y, p.z), yaw=float(msg.target_yaw),
                    speed=float(msg.target_speed), slope_angle=float(msg.slope_angle),
                    slope_heading=float(msg.slope_heading), goal_id=int(msg.goal_id),
                    rotors_held_idle=bool(msg.rotors_held_idle))


def _vec(a):
    return Vector3(x=float(a[0]), y=float(a[1]), z=float(a[2]))


def trajectory_msg(plan, revision, goal_id, step, stamp, start_time):
    """A planner Plan -> landair_msgs/Trajectory (empty segments when infeasible).

    stamp: builtin_interfaces/Time of planning; start_time: s, simulation time of t = 0.
    """
    msg = Trajectory()
    msg.header.stamp = stamp
    msg.header.frame_id = 'odom'
    msg.step = int(step)
    msg.revision = int(revision)
    msg.goal_id = int(goal_id)
    msg.start_time = time_msg(start_time)
    msg.feasible = bool(plan.feasible)
    msg.thrust_ok = bool(plan.thrust_ok)
    msg.body_rate_ok = bool(plan.body_rate_ok)
    msg.candidates = int(plan.candidates)
    msg.reason = plan.reason
    for name in ('duration', 'jerk_cost', 'min_thrust', 'max_thrust', 'max_body_rate',
                 'touchdown_pitch'):
        value = float(getattr(plan, name))
        setattr(msg, name, value if math.isfinite(value) else 0.0)
    td = plan.touchdown_point
    if np.all(np.isfinite(td)):
        msg.touchdown_point = Point(x=float(td[0]), y=float(td[1]), z=float(td[2]))
    if plan.segments is not None:
        s = plan.segments
        msg.segments = [JerkSegment(t_start=float(s.t_start[i]), duration=float(s.duration[i]),
                                    position=_vec(s.position[i]), velocity=_vec(s.velocity[i]),
                                    acceleration=_vec(s.acceleration[i]), jerk=_vec(s.jerk[i]))
                        for i in range(len(s))]
    return msg


def segments_from_msg(msg):
    """landair_msgs/Trajectory -> JerkSegments (raises SegmentError if malformed or empty)."""
    segs = msg.segments
    return JerkSegments(
        [s.t_start for s in segs], [s.duration for s in segs],
        [_xyz(s.position) for s in segs] or np.zeros((0, 3)),
        [_xyz(s.velocity) for s in segs] or np.zeros((0, 3)),
        [_xyz(s.acceleration) for s in segs] or np.zeros((0, 3)),
        [_xyz(s.jerk) for s in segs] or np.zeros((0, 3)))


def trajectory_ref_from_msg(msg, yaw):
    """landair_msgs/Trajectory -> TrajectoryRef, or None when it is not feasible."""
    if not msg.feasible or not msg.segments:
        return None
    return TrajectoryRef(segments_from_msg(msg), time_of(msg.start_time), int(msg.revision),
                         int(msg.goal_id), float(yaw))


class TrajectoryRefCache:
    """trajectory_ref_from_msg once per Trajectory message and yaw instead of once per control
    step (the controller node and the pure loop look the trajectory in force up every step; the
    conversion costs ~80 us, and the segments' cached floats would be rebuilt with it)."""

    def __init__(self):
        self._key = None
        self._ref = None

    def get(self, msg, yaw):
        """trajectory_ref_from_msg(msg, yaw), converted again only for another message object
        or another yaw."""
        yaw = float(yaw)
        if self._key is None or self._key[0] is not msg or self._key[1] != yaw:
            self._ref = trajectory_ref_from_msg(msg, yaw)
            self._key = (msg, yaw)
        return self._ref


def planner_status_msg(step, stamp, revision, planning, reason):
    msg = new_message(PlannerStatus)
    msg._header = header_msg(stamp)
    msg._step = int(step)
    msg._revision = int(revision)
    msg._planning = bool(planning)
    msg._reason = reason
    return msg


def actuator_msg(command, step, stamp):
    """landair_sim.plant.ActuatorInput -> landair_msgs/ActuatorCommand for step k."""
    msg = new_message(ActuatorCommand)
    msg._header = header_msg(stamp)
    msg._step = int(step)
    msg._run_id = 0       # the node's StackNode.answer sets run_id and source_id
    msg._source_id = 0
    msg._rotor_speed = np.array([float(w) for w in command.rotor_speed], _F64)
    msg._drive_mode = int(command.drive_mode)
    msg._drive_torque = float(command.drive_torque)
    msg._wheel_speed = float(command.wheel_speed)
    msg._steering_angle = float(command.steering_angle)
    msg._brake = float(command.brake)
    return msg
