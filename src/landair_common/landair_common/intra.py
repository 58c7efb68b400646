"""In-process delivery between the nodes of one container process (a ROS adapter, not core).

rclpy has no intra-process communication: two nodes in one process that talk over a topic pay
for it as two processes would (serialize, hand to the middleware, take, deserialize, one
executor wake-up per message). ``IntraProcess`` is the container's switchboard, in the spirit of
rclcpp's intra-process manager, for the nodes built with ``StackNode(..., intra=bus)``:

- **Local topics.** A subscription to a topic that a node of the container already publishes
  (same resolved name and type) gets the publisher's message objects directly: no middleware
  subscription is created for it. Every publication still goes to the middleware too, so the
  recorder, the viewers and ``ros2 topic echo`` see the topic as before. A local subscription
  therefore hears only the container's publishers of that topic, never another process's
  (the stack has one publisher of each lockstep topic). A latched (transient-local) topic keeps
  its last ``depth`` messages for a local subscription created later, as the middleware would.
- **Shared subscriptions.** Subscriptions of several nodes of the container to the same outside
  topic with the same type and QoS (the plant's state, ``/clock`` of every node's time source)
  share one middleware subscription, created on the first node that asked (and destroyed with
  it): one take and one deserialization per message, handed to every node's callback.
- **Order.** Deliveries are queued and run one after the other, never inside another callback:
  a message taken from the middleware is handed to every sharing callback in the order the
  subscriptions were created, and what those callbacks publish locally is delivered after them,
  breadth first, before the executor callback returns. A publication outside any delivery (a
  timer, an action callback) is delivered within its ``publish`` call. Receivers get the
  publisher's object and must not change it (the stack's nodes build a new message for every
  publication, as the pure loop that shares objects between the cores relies on too).

Not thread-safe: the container spins its nodes on one single-threaded executor.
"""
import collections

from rclpy.qos import DurabilityPolicy


class LocalSubscription:
    """The handle ``create_subscription`` returns for a delivery without a middleware
    subscription of its own (``destroy()`` detaches it; ``StackNode.destroy_subscription``)."""

    def __init__(self, bus, key, callback):
        self.bus = bus
        self.key = key
        self.callback = callback
        self.topic_name = key[0]
        self.msg_type = key[1]

    def destroy(self):
        self.bus._detach(self)


class LocalPublisher:
    """A middleware publisher that also hands each message to the container's local
    subscriptions of its topic (see the module docstring). Everything else is the wrapped
    rclpy Publisher's (``getattr`` passes through)."""

    def __init__(self, bus, key, publisher, depth, latched):
        self._bus = bus
        self._key = key
        self._publisher = publisher
        self._history = collections.deque(maxlen=max(1, depth)) if latched else None

    @property
    def wrapped(self):
        """The rclpy Publisher."""
        return self._publisher

    def detach(self):
        """No more local deliveries from this publisher (before it is destroyed)."""
        self._bus._publishers[self._key].remove(self)

    def publish(self, msg):
        self._publisher.publish(msg)
        if self._history is not None:
            self._history.append(msg)
        self._bus._publish_local(self._key, msg)

    def __getattr__(self, name):
        return getattr(self._publisher, name)


class IntraProcess:
    """The switchboard of one container process (module docstring). ``StackNode`` calls
    ``publisher`` and ``subscription``; counters ``local_deliveries`` (messages handed over
    without the middleware) and ``shared_deliveries`` (extra callbacks served by one take)."""

    def __init__(self):
        self._publishers = collections.defaultdict(list)   # key -> [LocalPublisher]
        self._local = collections.defaultdict(list)        # key -> [LocalSubscription]
        self._shared = {}        # (key, qos) -> [callback] of one middleware subscription
        self._queue = collections.deque()
        self._busy = 0
        self.local_deliveries = 0
        self.shared_deliveries = 0

    # -- what StackNode calls --------------------------------------------------------------------
    def publisher(self, msg_type, topic, qos, publisher):
        """Wrap rclpy ``publisher`` (of resolved ``topic``) as a LocalPublisher."""
        key = (topic, msg_type)
        latched = qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
        wrapped = LocalPublisher(self, key, publisher, qos.depth, latched)
        self._publishers[key].append(wrapped)
        return wrapped

    def subscription(self, msg_type, topic, qos, callback, create):
        """Subscribe ``callback`` to resolved ``topic``: a LocalSubscription when the container
        publishes it, else a share of one middleware subscription, made with
        ``create(fan_out)`` (the node's own rclpy create_subscription) by the first asker."""
        key = (topic, msg_type)
        if self._publishers.get(key):
            sub = LocalSubscription(self, key, callback)
            self._local[key].append(sub)
            for pub in self._publishers[key]:
                for msg in list(pub._history or ()):
                    self._queue.append((callback, msg))
            self._drain()
            return sub
        share = (key, _qos_key(qos))
        members = self._shared.get(share)
        if members is not None:
            members.append(callback)
            return LocalSubscription(self, share, callback)
        members = self._shared[share] = [callback]

        def fan_out(msg):
            self.shared_deliveries += len(members) - 1
            self._queue.extend((cb, msg) for cb in members)
            self._drain()
        return create(fan_out)

    # -- delivery -------------------------------------------------------------------------------
    def _publish_local(self, key, msg):
        subs = self._local.get(key)
        if not subs:
            return
        self.local_deliveries += len(subs)
        self._queue.extend((s.callback, msg) for s in subs)
        self._drain()

    def _drain(self):
        """Run the queued deliveries in order (a delivery's own publications join the queue;
        inside a delivery this returns at once and the running drain takes them)."""
        if self._busy:
            return
        self._busy += 1
        try:
            while self._queue:
                callback, msg = self._queue.popleft()
                callback(msg)
        finally:
            self._busy -= 1

    def _detach(self, sub):
        key = sub.key
        if key in self._local and sub in self._local[key]:
            self._local[key].remove(sub)
            return
        members = self._shared.get(key)
        if members is not None and sub.callback in members:
            members.remove(sub.callback)


def _qos_key(qos):
    """The policies that decide whether two subscriptions may share one middleware reader."""
    return (qos.history, qos.depth, qos.reliability, qos.durability, qos.deadline.nanoseconds,
            qos.lifespan.nanoseconds, qos.liveliness, qos.liveliness_lease_duration.nanoseconds)
