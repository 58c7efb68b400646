"""System-test fixtures: every test process runs in a private ROS domain on loopback only."""
import pytest

from landair_sim.testing import DomainLease


@pytest.fixture(scope='session', autouse=True)
def ros_domain():
    """Lease a domain id for the whole session and set it in this process's environment."""
    with DomainLease() as lease:
        lease.apply()
        yield lease
