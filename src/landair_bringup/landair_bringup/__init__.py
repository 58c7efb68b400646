"""Launch-free orchestration, scenarios, the mission client, experiments and bag metrics.

Modules (the pure ones never import rclpy):

- ``scenario`` (pure): the scenario YAML schema, validation, expansion into runs.
- ``orchestra``: starts the stack as separate processes, readiness, health, ordered shutdown.
- ``mission``: the Mission action client facade and the run sequence of one scenario run.
- ``pure_loop`` (pure): the same core objects in a plain loop, no ROS.
- ``compose``: all nodes in one process on one executor.
- ``metrics`` (pure): metrics recomputed from a recorded MCAP with an independent decoder.
- ``report`` (pure): summary.json, report.md and plots.
"""
