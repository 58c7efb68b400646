"""Common ROS plumbing of the landair nodes: rclpy and message types, no robot model or node logic.

- ``topics``, ``qos``: topic names and QoS profiles by role.
- ``lockstep``: the step bookkeeping of the lockstep protocol (StepJoin).
- ``stack_node``: StackNode, the nodes' base class; ``node_main``: the entry point helper.
- ``params_ros``: declared, validated node parameters (Param, declare, ConfigError).
- ``messages``: building messages without the generated constructors, time helpers.
- ``process``: starting and stopping child processes by PID; ``testing``: private loopback-only
  ROS domains (DomainLease) and message checks for tests.
"""
