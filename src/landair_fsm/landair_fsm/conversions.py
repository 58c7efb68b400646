"""Conversions between landair_msgs and the FSM core's values (no rclpy: the fsm node and the
pure-core loop of the orchestration build the same messages with the same functions)."""
import numpy as np
from geometry_msgs.msg import Point
from landair_msgs.action import Mission
from landair_msgs.msg import Mode as ModeMsg
from landair_msgs.msg import ServoCommand

from landair_fsm.goals import Goal
from landair_fsm.machine import TickInput
from landair_fsm.sequencer import ServoSample
from landair_common.messages import header_msg, new_message, time_of

# Mode and ServoCommand (one of each per control step) are built as landair_sim.conversions
# builds the plant's messages: new_message (no generated __init__, whose eager defaults cost more
# than filling the message), then every field's slot written with exactly what the generated
# setter stores: the value itself for numbers, strings, nested messages and bool[N] lists, a new
# numpy float64 array for double[N]. test/test_speed_equivalence.py checks the slot layout and
# compares every message, field by field and type by type, with one built through the
# constructor and setters.
_F64 = np.float64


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
    w = msg.twist.angular
    return TickInput(position=(p.x, p.y, p.z), velocity=(v.x, v.y, v.z),
                     orientation=(q.x, q.y, q.z, q.w),
                     height_above_ground=msg.height_above_ground,
                     terrain_height=msg.terrain_height, wheel_contact=list(msg.wheel_contact),
                     suspension_stroke=msg.suspension_stroke, servo=sample,
                     body_rate=(w.x, w.y, w.z))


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
    target = new_message(Point)
    target._x, target._y, target._z = position[0], position[1], position[2]
    msg = new_message(ModeMsg)
    msg._header = header_msg(stamp, 'odom')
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
    msg._rotors_held_idle = bool(out.rotors_held_idle)
    return msg


def servo_msg(out, step, stamp, run_id=0, source_id=0):
    """TickOutput -> landair_msgs/ServoCommand for step ``step`` (header frame_id empty);
    run_id: of the PlantState answered, source_id: the FSM's incarnation."""
    msg = new_message(ServoCommand)
    msg._header = header_msg(stamp, '')
    msg._step = step
    msg._run_id = run_id
    msg._source_id = source_id
    msg._fold_target = np.array([float(a) for a in out.fold_target], _F64)
    msg._lock_engage = [bool(b) for b in out.lock_engage]
    return msg


def result_msg(event):
    p = event.final_position
    return Mission.Result(outcome=int(event.outcome), reason=event.reason,
                          final_mode=int(event.final_mode),
                          final_position=Point(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                          elapsed=float(event.elapsed))
