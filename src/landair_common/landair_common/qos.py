"""QoS profiles of the landair stack, named by role (one place for every node and the recorder).

- ``STATE``: plant state streams (odom, imu, joint states, full state). Reliable keep-last: in
  lockstep every state is consumed exactly once, and the recorder must count zero drops, so a
  best-effort stream would lose data under load. Depth covers a few control periods of backlog.
- ``COMMAND``: actuator and servo commands, reliable keep-last; nodes that consume them watch
  their age against a configured timeout (the plant's command timeout) and go to a safe idle.
- ``LATCHED``: the FSM mode, the trajectory and other data a late subscriber needs now: transient
  local. Depth 100, not 1: the mode is published every lockstep step, and with depth 1 a busy
  reliable subscriber (the recorder) loses a sample that the next one overwrote before it was
  acknowledged. A late subscriber gets up to the last 100 samples, newest last; every consumer
  keys them by step or revision, so the newest is the one in force.
- ``CLOCK``: /clock, reliable keep-last, as rclpy's time source subscribes to it; depth 100 for
  the same reason (the recorder's log time is the latest /clock).
- ``TF``: /tf, tf2's dynamic broadcaster QoS (reliable, volatile, keep-last 100).
- ``STATIC``: /tf_static and /robot_description, as tf2's static broadcaster and
  robot_state_publisher offer them: reliable, transient local, keep-last 1 (published once; a
  late subscriber, the recorder or Foxglove, gets it).
- ``SIM_TIME``: what rclpy's time source subscribes to /clock with (best effort, depth 1).
- ``EVENTS``: diagnostics and sporadic events, reliable, a small history.
- ``REQUESTS``: the mission action's goal, cancel and result services: reliable keep-all.
  rclpy's default (keep-last 10) silently dropped the requests of a burst beyond ten goals
  (their clients waited for ever); with keep-all every request is taken and answered (the FSM
  accepts or refuses each goal with a reason).
"""
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy)


def _keep_last(depth, durability=DurabilityPolicy.VOLATILE):
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE, durability=durability)


STATE = _keep_last(50)
COMMAND = _keep_last(50)
LATCHED = _keep_last(100, DurabilityPolicy.TRANSIENT_LOCAL)
CLOCK = _keep_last(100)
TF = _keep_last(100)
# rclpy's TimeSource subscribes to /clock with this profile (use_sim_time); not the stack's choice,
# listed so a node's --help shows what it really uses.
SIM_TIME = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                      reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)
STATIC = _keep_last(1, DurabilityPolicy.TRANSIENT_LOCAL)
EVENTS = _keep_last(20)
REQUESTS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
