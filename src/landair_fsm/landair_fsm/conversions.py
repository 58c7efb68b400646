"""Conversions between landair_msgs and the FSM core's values (no rclpy: the fsm node and the
pure-core loop of the orchestration build the same messages with the same functions)."""
import numpy as np
from geometry_msgs.msg import Point
from landair_msgs.action import Mission
from landair_msgs.msg import Mode as ModeMsg
from landair_msgs.msg import ServoCommand
from std_msgs.msg import Header

from landair_fsm.goals import Goal
from landair_fsm.machine import TickInput
from landair_fsm.sequencer import ServoSample
from landair_sim.conversions import time_of

# Building the Mode and ServoCommand messages fast (one of each per control step), as
# landair_sim.conversions builds the plant's. The rosidl-generated __init__ constructs a default
# for every field (Header, Time, Point, numpy zeros) and runs every setter, ~4.5 us per message,
# all of which mode_msg and servo_msg then overwrite. So they skip __init__ (_new) and write each
# field's slot ('_' + field name, the generated classes' __slots__) with exactly what the
# generated setter stores: the value itself for numbers, strings, nested messages and bool[N]
# lists, a new numpy float64 array for double[N]. Every slot must be written (the serializer
# raises on an unset one). The setters' type checks (ROS_PYTHON_CHECK_FIELDS=1 only) are skipped;
# the values have those types by construction. test/test_speed_equivalence.py checks the slot
# layout and compares every message, field by field and type by type, with one built through
# the constructor and setters.
_CHECK_FIELDS = ModeMsg()._check_fields     # what __init__ sets: ROS_PYTHON_CHECK_FIELDS == '1'
_F64 = np.float64


def _new(cls):
    """An instance of message class ``cls`` without running __init__: no field is set yet."""
    msg = cls.__new__(cls)
    msg._check_fields = _CHECK_FIELDS
    return msg


def _header(stamp, frame_id):
    msg = _new(Header)
    msg._stamp = stamp
    msg._frame_id = frame_id
    return msg


def sample_from_plant_state(msg, engaged_threshold, retracted_threshold):
    """Servo sample from a PlantState: pins engaged at travel >= engaged_threshold, retracted
    at travel <= retracted_threshold (the plant's own definitions are 1.0 and 0.0)."""
    return ServoSample.from_pin_travel(time_of(msg.header.stamp), msg.arm_fold_angle,
                                       msg.arm_fold_rate, msg.lock_pin,
                                       engaged_threshold, retracted_threshold)


def sample_from_feedback(msg):
    return ServoSample(stamp=time_of(msg.header.stamp), fold_angle=msg.fold_angle,
                       fold_rate=msg.fold_rate, pin_engaged=msg.pin_engaged,
                       pin_retracted=msg.pin_retracted)


def tick_input(msg, sample):
    p, v, q = msg.pose.position, msg.velocity_world, msg.pose.orientation
    return TickInput(position=(p.x, p.y, p.z), velocity=(v.x, v.y, v.z),
                     orientation=(q.x, q.y, q.z, q.w),
                     height_above_ground=msg.height_above_ground,
                     terrain_height=msg.terrain_height, wheel_contact=list(msg.wheel_contact),
                     suspension_stroke=msg.suspension_stroke, servo=sample)


def goal_from_request(req):
    t = req.target
    return Goal(type=req.type, target=(t.x, t.y, t.z), yaw=req.yaw, speed=req.speed,
                altitude=req.altitude, slope_angle=req.slope_angle,
                slope_heading=req.slope_heading, hover_time=req.hover_time,
                start_time=req.start_time)


def mode_msg(out, step, stamp):
    """TickOutput -> landair_msgs/Mode for step ``step`` (stamp: builtin_interfaces/Time)."""
    sp = out.setpoint
    position = sp.position
    target = _new(Point)
    target._x, target._y, target._z = position[0], position[1], position[2]
    msg = _new(ModeMsg)
    msg._header = _header(stamp, 'odom')
    msg._step = step
    msg._mode = int(out.mode)
    msg._name = out.mode.name
    msg._arm_configuration = int(out.arm_configuration)
    msg._transform_step = out.transform_step
    msg._previous_mode = int(out.previous_mode)
    msg._last_transition = out.last_transition
    msg._last_transition_reason = out.last_transition_reason
    msg._fault = out.fault
    msg._goal_id = out.goal_id
    msg._target_position = target
    msg._target_yaw = sp.yaw
    msg._target_speed = sp.speed
    msg._slope_angle = sp.slope_angle
    msg._slope_heading = sp.slope_heading
    return msg


def servo_msg(out, step, stamp):
    """TickOutput -> landair_msgs/ServoCommand for step ``step`` (header frame_id empty)."""
    msg = _new(ServoCommand)
    msg._header = _header(stamp, '')
    msg._step = step
    msg._fold_target = np.array([float(a) for a in out.fold_target], _F64)
    msg._lock_engage = [bool(b) for b in out.lock_engage]
    return msg


def result_msg(event):
    p = event.final_position
    return Mission.Result(outcome=int(event.outcome), reason=event.reason,
                          final_mode=int(event.final_mode),
                          final_position=Point(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                          elapsed=float(event.elapsed))
