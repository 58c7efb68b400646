"""Private loopback-only ROS domain for every test process."""
from landair_sim.test_fixtures import ros_domain  # noqa: F401
