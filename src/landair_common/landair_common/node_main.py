"""The Jazzy entry-point shape every landair node uses (a ROS adapter, not core).

``run_node(factory, name)``: loopback by default (landair_common.loopback, before rclpy.init),
the parameter files checked (landair_common.params_files), rclpy.init, build the node, spin
until a signal or an external shutdown (landair_common.shutdown: one clean path for every
node, bounded by a deadline; rclpy's EventsExecutor unless LANDAIR_EXECUTOR=single), then
destroy the node and shut rclpy down.

``-h`` / ``--help`` (before any ``--ros-args``) prints the node's help (``help``: a callable
returning the text, landair_common.interface.help_text of the node's own tables) and exits 0
without initializing rclpy.

Exit status 2 with one line for a bad configuration: a missing, unreadable or non-YAML
``--params-file``, a file without this node's key or with a key that names no node of the
stack, an argument rclpy.init refuses, or one of ``config_errors`` raised by the constructor
(logged as fatal, naming the parameter). 0 after a signal or an external shutdown.
"""
import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.signals import SignalHandlerOptions

from landair_common import loopback
from landair_common.interface import wants_help
from landair_common.params_files import ParamsFileError, check_params_files
from landair_common.params_ros import ConfigError
from landair_common.shutdown import ShutdownGuard, executor_choice, exit_message


def _init(args, name):
    """rclpy.init inside the error handling: a refused argument is a ConfigError."""
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:   # noqa: B902 - RCLError and friends: rcl's own message
        text = ' '.join(str(exc).split())
        raise ConfigError(f'rclpy.init refused the arguments: {text}') from exc


def run_node(factory, name, args=None, config_errors=(ConfigError,), spin=None,
             on_error=None, help=None):
    """Run the node ``factory()`` builds; return the exit status (0, or 2 on bad config).

    help: None or a callable returning the ``--help`` text (printed, exit 0, nothing started).
    spin: None (the guard's loop) or ``spin(node, guard)``, which must return once
    ``guard.requested``; on_error: ``on_error(node, exc)`` for an exception a callback raised
    while running (default: it ends the node with a traceback)."""
    return run_nodes([factory], name, args, config_errors, spin, on_error, help, hosts=(name,))


def run_nodes(factories, name, args=None, config_errors=(ConfigError,), spin=None,
              on_error=None, help=None, hosts=None):
    """run_node for a process of several nodes (a container): each of ``factories`` builds one,
    in order, all spun on one executor and destroyed in reverse order. ``name``: the process's
    name in its messages; ``hosts``: the node names whose parameter-file keys are checked
    (default: ``name``). ``spin(nodes, guard)`` and ``on_error(nodes, exc)`` get the list
    (run_node passes its single node)."""
    if help is not None and wants_help(sys.argv if args is None else args):
        sys.stdout.write(help())
        return 0
    single = len(factories) == 1
    guard = ShutdownGuard(name).install()
    try:
        loopback.apply_default()
        try:
            for host in hosts or (name,):
                check_params_files(args, host)
            try:
                executor_choice()
            except ValueError as exc:
                raise ConfigError(str(exc)) from None
            _init(args, name)
        except (ConfigError, ParamsFileError) as exc:
            exit_message(name, f'bad configuration: {exc}')
            return 2
        nodes = []
        try:
            for factory in factories:
                nodes.append(factory())
            target = nodes[0] if single else nodes
            if spin is not None:
                spin(target, guard)
            else:
                guard.spin(target, on_error=None if on_error is None else (
                    lambda exc: on_error(target, exc)))
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        except config_errors as exc:
            text = ' '.join(str(exc).split())   # one line
            rclpy.logging.get_logger(name).fatal(f'bad configuration: {text}')
            return 2
        finally:
            for node in reversed(nodes):
                node.destroy_node()
            rclpy.try_shutdown()
        statuses = [getattr(n, 'exit_status', None) for n in nodes]   # StackNode.request_exit
        return next((s for s in statuses if s is not None), 0)
    finally:
        # The signals stay blocked (taken by the guard's thread) until the process exits: a
        # late SIGTERM after the clean shutdown must not turn exit 0 into death by signal.
        guard.done()
