"""The executor a node spins on (landair_common.shutdown.default_executor): rclpy's
EventsExecutor by default, its SingleThreadedExecutor with LANDAIR_EXECUTOR=single, a clear
ValueError otherwise; either spins a node's timer callbacks."""
import pytest
import rclpy
from rclpy.node import Node

from landair_common.shutdown import default_executor, executor_choice


# rclpy.experimental.EventsExecutor is a factory of the C++ _rclpy_pybind11.EventsExecutor.
@pytest.mark.parametrize('value, kind', [(None, 'EventsExecutor'), ('', 'EventsExecutor'),
                                         ('events', 'EventsExecutor'),
                                         ('single', 'SingleThreadedExecutor')])
def test_the_choice_and_the_executor_it_builds_spin_a_node(value, kind, monkeypatch,
                                                           ros_domain):
    if value is None:
        monkeypatch.delenv('LANDAIR_EXECUTOR', raising=False)
    else:
        monkeypatch.setenv('LANDAIR_EXECUTOR', value)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain.domain_id)
    try:
        executor = default_executor(context)
        assert type(executor).__name__ == kind
        node = Node('executor_probe', context=context)
        ticks = []
        node.create_timer(0.01, lambda: ticks.append(1))
        executor.add_node(node)
        for _ in range(500):
            executor.spin_once(timeout_sec=0.05)
            if len(ticks) >= 3:
                break
        assert len(ticks) >= 3
        executor.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def test_an_unknown_choice_is_refused_naming_it(monkeypatch):
    monkeypatch.setenv('LANDAIR_EXECUTOR', 'multi')
    with pytest.raises(ValueError, match="LANDAIR_EXECUTOR='multi': must be one of events"):
        executor_choice()
