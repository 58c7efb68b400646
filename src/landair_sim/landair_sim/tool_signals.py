"""Signals and teardown of the bag tools (``record``, ``replay``), used by their ``main``
(rclpy is imported by ``close`` only, so the module imports without it). The tools spin their
own loop (not landair_common.shutdown's guard), so a signal sets their own stop flag.

``ToolSignals(signals)`` keeps the handlers in force before; ``catch(handler)`` installs the
tool's; ``ignore()`` holds off a second signal while the tool finishes its file (finishing is
bounded by the tool itself); ``close(node)`` destroys the node (if any), shuts rclpy down and
puts the previous handlers back.
"""
import signal


class ToolSignals:
    """The signal handlers of one tool run (see the module docstring)."""

    def __init__(self, signals):
        self.previous = {sig: signal.getsignal(sig) for sig in signals}

    def catch(self, handler):
        for sig in self.previous:
            signal.signal(sig, handler)

    def ignore(self):
        for sig in self.previous:
            signal.signal(sig, signal.SIG_IGN)

    def close(self, node):
        import rclpy
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in self.previous.items():
            signal.signal(sig, handler)
