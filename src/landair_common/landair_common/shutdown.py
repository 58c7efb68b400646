"""The one shutdown path of every landair node (a ROS adapter: it spins an rclpy executor).

``ShutdownGuard`` replaces rclpy's signal handlers (rclpy.init with SignalHandlerOptions.NO):
SIGINT, SIGTERM and SIGHUP are blocked in every thread and taken by one thread of the guard's
(``sigwait``), so they are seen even while the main thread is stuck inside a C call (seen: a
participant that never finished creating ignored SIGINT for good). They only *request* the stop:
the spin loop sees the request within one wait (``poll`` s) and returns; only then is the node
destroyed and the context shut down. No callback ever runs on a context that is already shut down,
which is what made fsm and planner exit 1 with "context is not valid" when rclpy's handler shut the
context down under a running callback. A second or third signal changes nothing (it is counted). If
the clean shutdown overruns ``deadline`` wall seconds after the first signal, a watchdog thread
ends the process with status 1 and one line on stderr, so a node never needs a SIGKILL (and a child
whose parent died, which gets SIGTERM from landair_common.lifeline, is gone within the deadline).

``spin(node)`` is the loop: the executor's spin_once (``default_executor``: rclpy's
EventsExecutor, or its SingleThreadedExecutor with LANDAIR_EXECUTOR=single) until the guard
trips or the context ends (ExternalShutdownException included); an error raised by a callback
*after* the stop was requested is shutdown noise and ends the loop; before it,
``on_error(exc)`` decides (default: re-raise).
"""
import os
import signal
import sys
import threading

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
DEFAULT_DEADLINE = 5.0   # wall s from the first signal to the forced exit


class ShutdownGuard:
    """Turns SIGINT/SIGTERM/SIGHUP into a stop request (see module docstring)."""

    def __init__(self, name, deadline=None, signals=SIGNALS):
        self.name = name
        env = os.environ.get('LANDAIR_SHUTDOWN_DEADLINE')
        self.deadline = float(deadline if deadline is not None else
                              env if env else DEFAULT_DEADLINE)
        self.signals = tuple(signals)
        self.signum = None        # the first signal received
        self.count = 0            # signals received
        self.finished = threading.Event()
        self._previous = None
        self._handlers = {}

    @property
    def requested(self):
        return self.signum is not None

    def install(self):
        """Block the signals (threads started later inherit the mask) and take them in a
        daemon thread. Call before rclpy.init, so the middleware's threads block them too."""
        # Python-level handlers as well: threads started before install (numpy's BLAS pool at
        # import) do not block the signals, and the kernel may hand a process signal to one of
        # them; without a handler SIGTERM would then kill the process at once.
        self._handlers = {sig: signal.signal(sig, self._on_signal) for sig in self.signals}
        self._previous = signal.pthread_sigmask(signal.SIG_BLOCK, self.signals)
        threading.Thread(target=self._take_signals, name=f'{self.name}-signals',
                         daemon=True).start()
        return self

    def _take_signals(self):
        while True:
            self._on_signal(signal.sigwait(self.signals), None)

    def restore(self):
        """Unblock the signals again (the process is about to exit, or a test goes on)."""
        if self._previous is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, self._previous)
            self._previous = None
        for sig, handler in self._handlers.items():
            signal.signal(sig, handler)
        self._handlers = {}

    def request(self, signum=signal.SIGINT):
        """Request the stop as a signal would (for callers without a signal)."""
        self._on_signal(signum, None)

    def _on_signal(self, signum, _frame):
        self.count += 1
        if self.signum is not None:
            return
        self.signum = signum
        if self.deadline > 0:
            threading.Thread(target=self._watchdog, name=f'{self.name}-shutdown-watchdog',
                             daemon=True).start()

    def _watchdog(self):
        if self.finished.wait(self.deadline):
            return
        try:
            os.write(2, (f'{self.name}: clean shutdown overran {self.deadline:g} s after '
                         f'{signal.Signals(self.signum).name}; exiting\n').encode())
        finally:
            os._exit(1)

    def done(self):
        """The clean shutdown is complete: the watchdog stands down and the signals are
        ignored from now on. (Python's finalization resets its handlers to the default, and a
        late SIGTERM handed to a thread that does not block it would then kill the process
        that already shut down cleanly; an ignored signal stays ignored.)"""
        self.finished.set()
        for sig in self.signals:
            signal.signal(sig, signal.SIG_IGN)

    def spin(self, node, executor=None, on_error=None, poll=0.1):
        """Spin ``node`` (or a list of nodes of one context, on one executor) until the stop is
        requested, their context ends or one of them asks to exit (StackNode.request_exit)."""
        from rclpy.executors import ExternalShutdownException
        nodes = list(node) if isinstance(node, (list, tuple)) else [node]
        if executor is None:
            executor = default_executor(nodes[0].context)
            for n in nodes:
                executor.add_node(n)
        context = nodes[0].context
        while not self.requested and context.ok() and all(
                getattr(n, 'exit_status', None) is None for n in nodes):
            try:
                executor.spin_once(timeout_sec=poll)
            except ExternalShutdownException:
                break
            except Exception as exc:   # noqa: B902 - a callback's error, judged below
                if self.requested or not context.ok():
                    break   # shutdown noise: a publish on a context going away
                if on_error is None:
                    raise
                on_error(exc)


EXECUTORS = ('events', 'single')


def executor_choice():
    """'events' or 'single' from LANDAIR_EXECUTOR (default 'events'); ValueError naming a value
    that is neither."""
    choice = os.environ.get('LANDAIR_EXECUTOR', 'events') or 'events'
    if choice not in EXECUTORS:
        raise ValueError(f"LANDAIR_EXECUTOR={choice!r}: must be one of {', '.join(EXECUTORS)}")
    return choice


def default_executor(context):
    """The executor a node spins on: rclpy's EventsExecutor (``rclpy.experimental``; it waits
    on rmw event callbacks instead of rebuilding a wait set on every wake-up), unless
    ``LANDAIR_EXECUTOR=single`` asks for rclpy's SingleThreadedExecutor. In the lockstep stack
    the events executor costs 0.6-0.8x the CPU per control step of each node (bench/README.md,
    issue 17) with the same results (tests/test_pure_loop.py: the lockstep run equals the pure
    loop bit for bit on either). A value not in EXECUTORS raises ValueError naming it."""
    if executor_choice() == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    from rclpy.executors import SingleThreadedExecutor
    return SingleThreadedExecutor(context=context)


def exit_message(name, text):
    """One line on stderr, for the refusals that happen before a logger exists."""
    print(f'{name}: {text}', file=sys.stderr, flush=True)
