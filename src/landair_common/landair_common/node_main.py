"""The Jazzy entry-point shape every landair node uses (a ROS adapter, not core).

``run_node(factory, name)``: rclpy.init, build the node, spin until Ctrl-C or an external shutdown,
then destroy the node and shut rclpy down. A configuration error (one of ``config_errors``,
raised by the constructor) is logged as fatal naming the parameter and gives exit status 2.
"""
import rclpy
from rclpy.executors import ExternalShutdownException

from landair_common.params_ros import ConfigError


def run_node(factory, name, args=None, config_errors=(ConfigError,), spin=rclpy.spin):
    """Run the node ``factory()`` builds; return the exit status (0, or 2 on bad config)."""
    rclpy.init(args=args)
    node = None
    try:
        node = factory()
        spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except config_errors as exc:
        rclpy.logging.get_logger(name).fatal(f'bad configuration: {exc}')
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
