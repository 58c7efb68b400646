"""pytest fixtures shared by the packages' tests and the system tests (import them in conftest)."""
import pytest

from landair_sim.testing import DomainLease


@pytest.fixture(scope='session', autouse=True)
def ros_domain():
    """Lease a private ROS domain for the whole test session, loopback only, in os.environ."""
    with DomainLease() as lease:
        lease.apply()
        yield lease
