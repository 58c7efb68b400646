"""``StackNode``: the rclpy Node the landair stack's nodes derive from (a ROS adapter, not core).

Topic names: the stack's own topics (landair_common.topics, '/landair/...') are created
relative ('landair/...', ``topics.relative``), so ``--ros-args -r __ns:=/r2`` moves the node's
endpoints to /r2/landair/...; /clock, /tf, /tf_static, /robot_description and /diagnostics stay
absolute unless remapped (``topics.namespace_args``).

It also differs from ``rclpy.node.Node`` in one default: publishers and subscriptions are created
without rclpy's default QoS event handlers unless the caller passes ``event_callbacks``. rclpy
gives every publisher and subscription two of them (a logged warning on incompatible QoS and on
an incompatible type); each is a waitable the executor adds to its wait set and checks on every
wake-up, several wake-ups per lockstep step, so in the full lockstep stack they cost about a
fifth of the CPU per control step (bench/README.md, same-session A/B). The default covers the
subscriptions rclpy creates itself, such as the sim-time ``/clock`` subscription of the node's
TimeSource.

Where a publisher from outside the stack plugs in (the plant's command inputs), the node asks
for ``incompatible_qos_warning``: the same warning as rclpy's default, with one handler.

``given_parameters()`` and ``default_to_sim_time()`` hold the stack's only use of an rclpy
internal: rclpy 7 (Jazzy) keeps the parameter values of the command line and the parameter
files in ``Node._parameter_overrides`` and has no public call that tells a value the user gave
from a default (``get_parameter('use_sim_time')`` is False both when unset and when set false).
"""
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, qos_policy_name_from_kind

from landair_common import qos, topics
from landair_common.intra import LocalPublisher, LocalSubscription
from landair_common.lockstep import RunFollower, incarnation

QUIET_PUBLISHER = PublisherEventCallbacks(use_default_callbacks=False)
QUIET_SUBSCRIPTION = SubscriptionEventCallbacks(use_default_callbacks=False)


class StackNode(Node):
    """rclpy Node whose publishers and subscriptions have no event handlers by default."""

    exit_status = None     # set by request_exit: run_node's spin ends and returns it

    def __init__(self, node_name, *args, intra=None, **kwargs):
        """rclpy Node ``node_name``; intra: the container's landair_common.intra.IntraProcess
        when the node shares a process with other stack nodes (None: a node of its own)."""
        self._intra = intra     # before Node.__init__, which creates its first publishers
        super().__init__(node_name, *args, **kwargs)

    def request_exit(self, status):
        """End the node with exit status ``status`` once the running callback returns
        (landair_common.node_main.run_node: the spin loop stops, the node is destroyed as after
        a signal). A callback must not raise SystemExit: rclpy's EventsExecutor reports any
        exception of a callback as an error, with its traceback."""
        self.exit_status = int(status)

    def create_publisher(self, msg_type, topic, qos_profile, *args, event_callbacks=None,
                         **kwargs):
        pub = super().create_publisher(msg_type, topics.relative(topic), qos_profile, *args,
                                       event_callbacks=event_callbacks or QUIET_PUBLISHER,
                                       **kwargs)
        if self._intra is None:
            return pub
        return self._intra.publisher(msg_type, pub.topic_name, _profile(pub.qos_profile), pub)

    def destroy_publisher(self, publisher):
        if isinstance(publisher, LocalPublisher):
            publisher.detach()
            publisher = publisher.wrapped
        return super().destroy_publisher(publisher)

    def create_subscription(self, msg_type, topic, callback, qos_profile, *args,
                            event_callbacks=None, **kwargs):
        def create(cb):
            return super(StackNode, self).create_subscription(
                msg_type, name, cb, qos_profile, *args,
                event_callbacks=event_callbacks or QUIET_SUBSCRIPTION, **kwargs)
        name = topics.relative(topic)
        if self._intra is None:
            return create(callback)
        resolved = self.resolve_topic_name(name)
        return self._intra.subscription(msg_type, resolved, _profile(qos_profile), callback,
                                        create)

    def destroy_subscription(self, subscription):
        if isinstance(subscription, LocalSubscription):
            subscription.destroy()
            return True
        return super().destroy_subscription(subscription)

    def incompatible_qos_warning(self, topic):
        """SubscriptionEventCallbacks with only rclpy's incompatible-QoS warning for ``topic``."""
        logger = self.get_logger()

        def warn(event):
            policy = qos_policy_name_from_kind(event.last_policy_kind)
            logger.warning(f"New publisher discovered on topic '{topic}', offering incompatible "
                           f'QoS. No messages will be received from it. Last incompatible '
                           f'policy: {policy}')
        return SubscriptionEventCallbacks(incompatible_qos=warn, use_default_callbacks=False)

    def given_parameters(self):
        """{name: Parameter} the user gave this node (command line, --params-file)."""
        return dict(getattr(self, '_parameter_overrides', None) or {})

    def default_to_sim_time(self):
        """Run on simulation time (the plant's /clock) unless the user set use_sim_time."""
        if 'use_sim_time' not in self.given_parameters():
            self.set_parameters([Parameter('use_sim_time', Parameter.Type.BOOL, True)])

    # -- answering the lockstep ----------------------------------------------------------------
    def start_answering(self, diagnostics_period=1.0):
        """Before the first step: nothing answered yet (last_step -1, no cached answer). The
        node's lockstep counters (the run followed, states of other runs and stale states
        ignored) go to /diagnostics at most every ``diagnostics_period`` wall seconds, and only
        when they changed: a clean run publishes none (its bags stay the same). Wall time on
        purpose: those states arrive between steps, possibly while the lockstep is stalled,
        when simulated time stands still and a sim-time timer would never report them."""
        self._pub_lockstep_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                                        qos.EVENTS)
        self.create_timer(diagnostics_period, self.publish_lockstep_diagnostics,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.last_step = -1
        self.cache = None
        self.run = RunFollower()
        self.source_id = incarnation()
        self.stale_states = 0
        self._diag_counts = (0, 0)

    def is_new_state(self, msg, publisher):
        """For a PlantState: True when its step is new to this node. A step answered already
        (the plant re-sends state k while it waits) gets the cached answer again on
        ``publisher``; an older step is stale and logged (throttled); a state of another run
        (a stray plant, a replay) is ignored, counted and logged (throttled)."""
        if not self.run.follows(msg.run_id):
            self.get_logger().error(self.run.describe(), throttle_duration_sec=1.0)
            return False
        step = int(msg.step)
        if step == self.last_step and self.cache is not None:
            publisher.publish(self.cache)
            return False
        if step < self.last_step:
            self.stale_states += 1
            self.get_logger().error(f'stale PlantState step {step} (answered {self.last_step})',
                                    throttle_duration_sec=1.0)
            return False
        return True

    def publish_lockstep_diagnostics(self):
        counts = (self.run.foreign, self.stale_states)
        if counts == self._diag_counts:
            return
        self._diag_counts = counts
        status = DiagnosticStatus(name=f'landair {self.get_name()} lockstep',
                                  hardware_id=self.get_name())
        bad = self.run.foreign or self.stale_states
        status.level = DiagnosticStatus.WARN if bad else DiagnosticStatus.OK
        status.message = self.run.describe() if self.run.foreign else (
            f'{self.stale_states} stale PlantState ignored' if bad else 'ok')
        run = self.run.run_id
        values = {'run_id': 'none' if run is None else f'{run:#010x}',
                  'foreign_states': str(self.run.foreign), 'stale_states': str(self.stale_states),
                  'last_step': str(self.last_step), 'source_id': f'{self.source_id:#010x}'}
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        self._pub_lockstep_diag.publish(DiagnosticArray(status=[status]))

    def answer(self, step, msg, publisher):
        """Publish the answer of ``step`` and keep it for re-sends. A command (a message with
        run_id and source_id) is stamped with the run followed and this node's incarnation."""
        if hasattr(msg, '_source_id'):
            msg._run_id = self.run.run_id or 0
            msg._source_id = self.source_id
        publisher.publish(msg)
        self.cache = msg
        self.last_step = step


def _profile(qos_profile):
    """A QoSProfile of what create_subscription accepts (a profile or a history depth)."""
    return qos_profile if isinstance(qos_profile, QoSProfile) else QoSProfile(depth=qos_profile)
