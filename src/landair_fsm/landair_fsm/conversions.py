"""Conversions between landair_msgs and the FSM core's values (no rclpy: the fsm node and the
pure-core loop of the orchestration build the same messages with the same functions)."""
from geometry_msgs.msg import Point
from landair_msgs.action import Mission
from landair_msgs.msg import Mode as ModeMsg
from landair_msgs.msg import ServoCommand

from landair_fsm.goals import Goal
from landair_fsm.machine import TickInput
from landair_fsm.sequencer import ServoSample
from landair_sim.conversions import time_of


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
    msg = ModeMsg()
    msg.header.stamp = stamp
    msg.header.frame_id = 'odom'
    msg.step = step
    msg.mode = int(out.mode)
    msg.name = out.mode.name
    msg.arm_configuration = int(out.arm_configuration)
    msg.transform_step = out.transform_step
    msg.previous_mode = int(out.previous_mode)
    msg.last_transition = out.last_transition
    msg.last_transition_reason = out.last_transition_reason
    msg.fault = out.fault
    msg.goal_id = out.goal_id
    sp = out.setpoint
    msg.target_position = Point(x=sp.position[0], y=sp.position[1], z=sp.position[2])
    msg.target_yaw = sp.yaw
    msg.target_speed = sp.speed
    msg.slope_angle = sp.slope_angle
    msg.slope_heading = sp.slope_heading
    return msg


def servo_msg(out, step, stamp):
    msg = ServoCommand()
    msg.header.stamp = stamp
    msg.step = step
    msg.fold_target = [float(a) for a in out.fold_target]
    msg.lock_engage = [bool(b) for b in out.lock_engage]
    return msg


def result_msg(event):
    p = event.final_position
    return Mission.Result(outcome=int(event.outcome), reason=event.reason,
                          final_mode=int(event.final_mode),
                          final_position=Point(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                          elapsed=float(event.elapsed))
