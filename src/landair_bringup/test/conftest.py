"""Private loopback-only ROS domain for every test process."""
from landair_common.testing import session_domain_fixture

ros_domain, ros_domain_applied = session_domain_fixture()
