"""``record``: records the landair stack's topics into an MCAP file (ROS adapter of recorder.py).

    record [--output PATH] [--folder] [--topics T ...] [--compression zstd|lz4|none]
           [--chunk-size BYTES] [--max-chunk-interval S] [--stats PATH] [--overwrite]
           [--duration S] [--log-time clock|stamp] [--keep-resends] [--include-hidden-topics]
           [--ros-args -p name:=value ...]

Every option is also a ROS parameter of the node ``record`` (same name, underscores). Topics are
found by discovery every ``discovery_period`` s: by default landair_common.topics.ALL, anything
under /landair, /clock and /diagnostics (as the node's namespace and remaps resolve them: with
``-r __ns:=/r2`` and landair_common.topics.namespace_args, /r2/landair/... and /r2/clock, and
nothing of another robot), except hidden topics (a path element starting with
``_``, such as the mission action's ``/landair/mission/_action/feedback``: rosbag2 leaves them out
unless ``--include-hidden-topics``, and readers such as mcap-ros2-support refuse their
action-internal type names); with ``topics`` exactly that list. Each topic gets a raw
subscription whose QoS matches its publishers (rosbag2's rule: reliable / transient local only if
every publisher offers it), so latched topics such as /landair/mode are recorded with their last
sample. The lockstep re-sends (a re-sent topic's message with the step and size of the one before
it, and a /clock that does not advance) are not recorded unless ``keep_resends``: bags of one seed
do not depend on machine load. SIGINT or SIGTERM (or ``duration``) finishes the file with summary,
index and stats, and the process exits 0. Exit status 2: bad parameters or existing output; 1: the
writer failed.
"""
import argparse
import dataclasses
import datetime
import json
import os
import signal
import sys
import time

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.exceptions import ParameterException, ParameterUninitializedException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from rclpy.utilities import remove_ros_args

from landair_common import loopback
from landair_common import topics as stack_topics
from landair_common.params_files import ParamsFileError, check_params_files
from landair_common.params_ros import ROS_OWN
from landair_common.shutdown import default_executor, executor_choice
from landair_sim.msgdefs import DefinitionError, DefinitionSource, import_type
from landair_sim.recorder import (CHUNK_INTERVAL_RANGE, CHUNK_SIZE_RANGE, COMPRESSIONS,
                                  DEFAULT_CHUNK_SIZE, DEFAULT_MAX_CHUNK_INTERVAL,
                                  LOG_TIME_SOURCES, STATS_FORMAT, LogClock, McapRecorder,
                                  QueuedRecorder, RecorderConfig, RecorderConfigError,
                                  RecorderError, adapt_qos, clock_ns, is_stack_topic, qos_dict,
                                  qos_yaml, resolve_output, write_text_atomic)
from landair_sim.tool_signals import ToolSignals

NODE_NAME = 'record'
DRAIN_MAX = 64
_RELIABILITY = {'reliable': ReliabilityPolicy.RELIABLE,
                'best_effort': ReliabilityPolicy.BEST_EFFORT}
_DURABILITY = {'transient_local': DurabilityPolicy.TRANSIENT_LOCAL,
               'volatile': DurabilityPolicy.VOLATILE}


@dataclasses.dataclass(frozen=True)
class RecordNodeConfig:
    """Parameters of the record node (units in the names' descriptions, see PARAMETERS)."""

    output: str = ''
    topics: tuple = ()
    folder: bool = False
    overwrite: bool = False
    stats: str = ''
    stats_interval: float = 1.0
    queue_depth: int = 0
    warn_depth: int = 2000
    discovery_period: float = 0.2
    duration: float = 0.0
    keep_resends: bool = False
    include_hidden_topics: bool = False
    recorder: RecorderConfig = RecorderConfig()

    def __post_init__(self):
        for name, lo, hi in (('stats_interval', 0.05, 3600.0), ('discovery_period', 0.01, 60.0),
                             ('duration', 0.0, 1e7)):
            value = getattr(self, name)
            if not (lo <= value <= hi):
                raise RecorderConfigError(f'{name} {value!r} s must be in [{lo}, {hi}]')
        for name, lo, hi in (('queue_depth', 0, 1_000_000), ('warn_depth', 1, 100_000_000)):
            value = getattr(self, name)
            if not (lo <= value <= hi):
                raise RecorderConfigError(f'{name} {value!r} must be an integer in [{lo}, {hi}]')
        bad = [t for t in self.topics if not t.startswith('/')]
        if bad:
            raise RecorderConfigError(f'topics must be absolute names starting with "/": {bad}')


def _float_range(lo, hi):
    return [FloatingPointRange(from_value=float(lo), to_value=float(hi))]


def _int_range(lo, hi):
    return [IntegerRange(from_value=int(lo), to_value=int(hi))]


# name: (default, description, descriptor extras)
PARAMETERS = {
    'output': ('', 'output file or folder; "" = landair_<date>.mcap in the working directory',
               {}),
    'topics': (Parameter.Type.STRING_ARRAY, 'topics to record; unset/empty = the stack\'s', {}),
    'folder': (False, 'write a rosbag2-style folder (metadata.yaml + <name>_0.mcap)', {}),
    'overwrite': (False, 'replace an existing output', {}),
    'compression': ('zstd', f'chunk compression: {", ".join(sorted(COMPRESSIONS))}', {}),
    'chunk_size': (DEFAULT_CHUNK_SIZE, 'bytes of messages that close a chunk',
                   {'integer_range': _int_range(*CHUNK_SIZE_RANGE)}),
    'max_chunk_interval': (DEFAULT_MAX_CHUNK_INTERVAL, 's (wall) after which a chunk closes',
                           {'floating_point_range': _float_range(*CHUNK_INTERVAL_RANGE)}),
    'fsync': (False, 'fsync after every chunk (power-loss safety)', {}),
    'log_time': ('clock', 'log_time source: clock (latest /clock) or stamp (header stamp)', {}),
    'stats': ('', 'JSON stats file, refreshed every stats_interval and at the end', {}),
    'stats_interval': (1.0, 's (wall) between live stats and lag checks',
                       {'floating_point_range': _float_range(0.05, 3600.0)}),
    'queue_depth': (0, 'history depth of every subscription (0 = keep all)',
                    {'integer_range': _int_range(0, 1_000_000)}),
    'warn_depth': (2000, 'messages waiting for the writer before a falling-behind warning',
                   {'integer_range': _int_range(1, 100_000_000)}),
    'discovery_period': (0.2, 's (wall) between topic discovery passes',
                         {'floating_point_range': _float_range(0.01, 60.0)}),
    'duration': (0.0, 's (wall) to record, 0 = until SIGINT/SIGTERM',
                 {'floating_point_range': _float_range(0.0, 1e7)}),
    'keep_resends': (False, 'record the lockstep re-sends too (by default a message of a '
                     're-sent topic with the step and size of the one before is dropped, and '
                     '/clock is kept strictly increasing)', {}),
    'include_hidden_topics': (False, 'also record hidden topics (a path element starting with '
                              '"_", e.g. the mission action\'s /landair/mission/_action/*), as '
                              'rosbag2\'s --include-hidden-topics; topics named in "topics" are '
                              'recorded either way', {}),
}
# The topics the lockstep re-sends while the plant waits (state k, and each participant's cached
# answer to it): their count depended on machine load, so two runs of one seed gave different
# bags. A re-send is the same step with the same serialized size as the message before it.
RESENT_TOPICS = (stack_topics.PLANT_STATE, stack_topics.MODE, stack_topics.SERVO_COMMAND,
                 stack_topics.PLANNER_STATUS, stack_topics.ACTUATOR_COMMAND)


def default_output(now=None):
    stamp = (now or datetime.datetime.now()).strftime('%Y%m%d_%H%M%S')
    return os.path.abspath(f'landair_{stamp}.mcap')


class RecordNode(Node):
    """Discovers the selected topics and records them through a QueuedRecorder."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        unknown = sorted(set(getattr(self, '_parameter_overrides', None) or {})
                         - set(PARAMETERS) - set(ROS_OWN))
        if unknown:
            raise RecorderConfigError(
                f"{', '.join(repr(n) for n in unknown)}: not a parameter of node "
                f"'{NODE_NAME}' (its parameters: {', '.join(sorted(PARAMETERS))})")
        for name, (default, description, extra) in PARAMETERS.items():
            self.declare_parameter(name, default, ParameterDescriptor(
                description=description, **extra))
        self.config = self._read_config()
        out = self.config.output or default_output()
        self.paths = resolve_output(out, self.config.folder, self.config.overwrite)
        self._definitions = DefinitionSource()
        self._clock_times = LogClock(self.config.recorder.log_time_source)
        self.writer = QueuedRecorder(McapRecorder(self.paths, self.config.recorder,
                                                  now=time.monotonic()),
                                     warn_depth=self.config.warn_depth)
        # The stack's topics as this node's namespace and remaps resolve them ({full name:
        # default name}; '/r2/landair/odom': '/landair/odom' under -r __ns:=/r2).
        self._stack_names = {self.resolve_topic_name(stack_topics.relative(t)): t
                             for t in stack_topics.ALL}
        self._stack_prefix = self.resolve_topic_name('landair') + '/'
        self._subscriptions_by_topic = {}
        self._drains = {}      # topic -> ([subscription], msg_type, process): finish's last take
        self.resends_dropped = {}        # topic -> lockstep re-sends not recorded
        self._skipped = {}
        self._warned_lag = False
        self._wall_start = time.time()
        self.done = Future()
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(self.config.discovery_period, self.discover, clock=steady)
        self.create_timer(self.config.stats_interval, self.check, clock=steady)
        if self.config.duration > 0:
            self._deadline = time.monotonic() + self.config.duration
        else:
            self._deadline = None
        self.get_logger().info(
            f'recording to {self.paths.part} (renamed to {self.paths.final} when finished); '
            f'topics: {", ".join(self.config.topics) or "the stack default"}')
        self.discover()

    def _read_config(self):
        p = {name: self._value(name) for name in PARAMETERS}
        recorder = RecorderConfig(
            compression=p['compression'], chunk_size=p['chunk_size'],
            max_chunk_interval=float(p['max_chunk_interval']), fsync=p['fsync'],
            log_time_source=p['log_time'])
        return RecordNodeConfig(
            output=p['output'], topics=tuple(p['topics'] or ()), folder=p['folder'],
            overwrite=p['overwrite'], stats=p['stats'],
            stats_interval=float(p['stats_interval']), queue_depth=p['queue_depth'],
            warn_depth=p['warn_depth'], discovery_period=float(p['discovery_period']),
            duration=float(p['duration']), keep_resends=bool(p['keep_resends']),
            include_hidden_topics=bool(p['include_hidden_topics']), recorder=recorder)

    def _value(self, name):
        try:
            return self.get_parameter(name).value
        except ParameterUninitializedException:   # typed parameter without default, not set
            return None

    def default_name(self, topic):
        """The root-namespace name ('/landair/odom') of a topic of this recorder's robot (its
        namespace, ``-r __ns:=``, and the GLOBAL remaps of landair_common.topics), or None for
        a topic of no robot's stack or of another robot."""
        if topic in self._stack_names:
            return self._stack_names[topic]
        if topic.startswith(self._stack_prefix):
            return '/landair/' + topic[len(self._stack_prefix):]
        return None

    def _wanted(self, topic):
        if self.config.topics:
            return topic in self.config.topics
        default = self.default_name(topic)
        return default is not None and is_stack_topic(default, self.config.include_hidden_topics)

    def discover(self):
        """One discovery pass: subscribe to every wanted topic that now has publishers."""
        for topic, _types in self.get_topic_names_and_types():
            if topic in self._subscriptions_by_topic or topic in self._skipped:
                continue
            if not self._wanted(topic):
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if infos:
                self._subscribe(topic, infos)

    def _skip(self, topic, reason):
        self._skipped[topic] = reason
        self.get_logger().warning(f'not recording {topic}: {reason}')

    def _subscribe(self, topic, infos):
        types = sorted({i.topic_type for i in infos})
        if len(types) != 1:
            self._skip(topic, f'publishers disagree on its type: {types}')
            return
        type_name = types[0]
        try:
            msg_type = import_type(type_name)
        except DefinitionError as exc:
            self._skip(topic, str(exc))
            return
        try:
            definition = self._definitions.full_text(type_name)
        except DefinitionError as exc:
            self.get_logger().warning(f'{topic}: {exc}; recorded without definition')
            definition = ''
        type_hash = str(infos[0].topic_type_hash)
        if not type_hash.startswith('RIHS'):
            type_hash = self._definitions.type_hash(type_name)
        offered = [qos_dict(i.qos_profile) for i in infos]
        reliability, durability = adapt_qos(offered)
        channel = self.writer.add_channel(topic, type_name, definition, qos_yaml(offered),
                                          type_hash)
        keep_all = self.config.queue_depth == 0
        qos = QoSProfile(history=HistoryPolicy.KEEP_ALL if keep_all else HistoryPolicy.KEEP_LAST,
                         depth=max(1, self.config.queue_depth),
                         reliability=_RELIABILITY[reliability],
                         durability=_DURABILITY[durability])
        # Only the loss event: every event handler is one more entity the executor walks on
        # every wake-up, which is most of the recorder's CPU (the QoS already matches).
        events = SubscriptionEventCallbacks(
            message_lost=lambda info, t=topic, c=channel.id: self._on_lost(t, c, info),
            use_default_callbacks=False)
        holder = []
        sub = self.create_subscription(msg_type, topic,
                                       self._callback(topic, channel, msg_type, holder), qos,
                                       raw=True, event_callbacks=events)
        holder.append(sub)
        self._subscriptions_by_topic[topic] = sub
        self.get_logger().info(f'recording {topic} [{type_name}] ({reliability}, {durability})')

    def _callback(self, topic, channel, msg_type, holder):
        """Raw-bytes callback of one topic. After the message the executor handed over, it
        takes up to DRAIN_MAX more that are already waiting on the same subscription: the
        executor's per-callback cost (most of the recorder's CPU) is then paid per burst."""
        submit = self.writer.submit
        times = self._clock_times.times
        layout = channel.layout
        cid = channel.id
        dropped = self.resends_dropped
        last = [None, None]      # step (or /clock ns) and size of the last message written
        dedup = not self.config.keep_resends
        role = self.default_name(topic) or topic
        if role == stack_topics.CLOCK:
            observe = self._clock_times.observe_clock

            def process(data):
                ns = clock_ns(data)
                observe(ns)
                t = ns or 0              # clock_ns gives None for t = 0
                if dedup and last[0] is not None and t <= last[0]:
                    dropped[topic] = dropped.get(topic, 0) + 1
                    return
                last[0] = t
                log, pub = times(ns)
                submit(cid, data, log, pub)
        elif dedup and role in RESENT_TOPICS:
            def process(data):
                step = layout.step_of(data)
                if step is not None and step == last[0] and len(data) == last[1]:
                    dropped[topic] = dropped.get(topic, 0) + 1
                    return
                last[0], last[1] = step, len(data)
                log, pub = times(layout.stamp_ns(data))
                submit(cid, data, log, pub, step)
        else:
            def process(data):
                log, pub = times(layout.stamp_ns(data))
                submit(cid, data, log, pub, layout.step_of(data))

        def on_message(data):
            process(data)
            _take_waiting(holder[0], msg_type, process, DRAIN_MAX)
        self._drains[topic] = (holder, msg_type, process)
        return on_message

    def _on_lost(self, topic, channel_id, info):
        self.writer.recorder.stats[channel_id].lost = info.total_count
        self.get_logger().warning(
            f'{topic}: the middleware lost {info.total_count_change} message(s) '
            f'({info.total_count} in total): the recorder is falling behind')

    def check(self):
        """Periodic: writer failure, falling-behind warning, live stats, duration."""
        if self.writer.error is not None:
            self.get_logger().error(f'writer failed: {self.writer.error}')
            if not self.done.done():
                self.done.set_result(1)
            return
        depth = self.writer.depth
        if self.writer.lagging():
            self.get_logger().warning(
                f'recorder falling behind: {depth} messages waiting for the writer '
                f'(max {self.writer.max_depth}, lag {self.writer.last_lag:.3f} s)')
            self._warned_lag = True
        elif self._warned_lag and depth == 0:
            self.get_logger().info('recorder caught up (writer queue empty)')
            self._warned_lag = False
        if self.config.stats:
            write_text_atomic(self.config.stats, json.dumps(
                self.document(self.writer.snapshot(), complete=False), indent=1,
                sort_keys=True))
        if self._deadline is not None and time.monotonic() >= self._deadline:
            if not self.done.done():
                self.done.set_result(0)

    def document(self, snapshot, complete):
        """The stats document: per-topic counts, queue figures, topics asked for but unseen."""
        unseen = [t for t in self.config.topics if t not in self._subscriptions_by_topic
                  and t not in self._skipped]
        total = sum(t['written'] for t in snapshot['topics'].values())
        return {
            'format': STATS_FORMAT,
            'complete': complete,
            'output': self.paths.final,
            'wall_start': self._wall_start,
            'wall_duration_s': time.time() - self._wall_start,
            'message_count': total,
            'topics': snapshot['topics'],
            'flushed_messages': snapshot['flushed_messages'],
            'chunks_flushed': snapshot['chunks_flushed'],
            'queue': snapshot['queue'],
            'selected_not_seen': unseen,
            'skipped': dict(self._skipped),
            'resends_dropped': dict(self.resends_dropped),
            'config': {'compression': self.config.recorder.compression,
                       'chunk_size': self.config.recorder.chunk_size,
                       'max_chunk_interval': self.config.recorder.max_chunk_interval,
                       'log_time': self.config.recorder.log_time_source,
                       'queue_depth': self.config.queue_depth},
        }

    def finish(self):
        """Take what the middleware still holds for each subscription (delivered, not yet
        taken when the stop came), stop receiving, drain the writer, close the file; returns
        the final document."""
        for topic, sub in list(self._subscriptions_by_topic.items()):
            holder, msg_type, process = self._drains.get(topic, (None, None, None))
            if holder:
                _take_waiting(holder[0], msg_type, process, None)
            self.destroy_subscription(sub)
        doc = self.writer.close(lambda snap: self.document(snap, complete=True))
        if self.config.stats:
            write_text_atomic(self.config.stats, json.dumps(doc, indent=1, sort_keys=True))
        log = self.get_logger()
        for topic, t in sorted(doc['topics'].items()):
            steps = ''
            if t['first_step'] is not None:
                steps = (f', steps {t["first_step"]}..{t["last_step"]} gaps {t["step_gaps"]} '
                         f'repeats {t["step_repeats"]} backwards {t["step_backwards"]}')
            log.info(f'{topic}: received {t["received"]}, written {t["written"]}, '
                     f'lost {t["lost"]}{steps}')
        for topic, n in sorted(doc['resends_dropped'].items()):
            log.info(f'{topic}: {n} lockstep re-sends not recorded')
        for topic in doc['selected_not_seen']:
            log.warning(f'{topic}: asked for, but no publisher was ever seen')
        log.info(f'wrote {doc["message_count"]} messages to {self.paths.final} '
                 f'(max writer queue {doc["queue"]["max_depth"]}, '
                 f'max lag {doc["queue"]["max_lag_s"]:.3f} s)')
        return doc


def _take_waiting(sub, msg_type, process, limit):
    """``process`` every raw message waiting on ``sub`` (at most ``limit``; None: all)."""
    handle = sub.handle
    with handle:
        n = 0
        while limit is None or n < limit:
            taken = handle.take_message(msg_type, True)
            if taken is None:
                return
            process(taken[0])
            n += 1


def parameters_help():
    """The parameter and topic part of ``record --help``, generated from PARAMETERS."""
    rows = [('name', 'type', 'default', 'range', 'description')]
    for name, (default, description, extra) in PARAMETERS.items():
        kind = 'str[]' if default is Parameter.Type.STRING_ARRAY else type(default).__name__
        shown = '(unset)' if default is Parameter.Type.STRING_ARRAY else repr(default)
        bounds = extra.get('floating_point_range') or extra.get('integer_range')
        span = f'[{bounds[0].from_value:g}, {bounds[0].to_value:g}]' if bounds else '-'
        rows.append((name, kind, shown, span, description))
    widths = [max(len(r[i]) for r in rows) for i in range(4)]
    lines = ['ROS parameters of node "record" (also --ros-args -p NAME:=VALUE; units in the '
             'descriptions):']
    lines += ['  ' + '  '.join(c.ljust(w) for c, w in zip(r, widths)) + '  ' + r[-1]
              for r in rows]
    lines += ['', 'topics: subscribes (raw CDR) to every selected topic once it has publishers, '
              'with the reliability and durability all of them offer (rosbag2\'s rule; '
              'keep-all unless queue_depth); publishes nothing.']
    return '\n'.join(lines)


def build_parser():
    parser = argparse.ArgumentParser(
        prog='record', description='Record the landair stack\'s topics into an MCAP file '
        '(ros2 profile, full message definitions, cdr). Options are also ROS parameters.',
        epilog=parameters_help(), formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('-o', '--output', help='output file (.mcap) or, with --folder, folder')
    parser.add_argument('--folder', action='store_true', default=None,
                        help='rosbag2-style folder with metadata.yaml')
    parser.add_argument('--topics', nargs='+', metavar='TOPIC', help='record exactly these')
    parser.add_argument('--compression', choices=sorted(COMPRESSIONS))
    parser.add_argument('--chunk-size', type=int, metavar='BYTES')
    parser.add_argument('--max-chunk-interval', type=float, metavar='S')
    parser.add_argument('--fsync', action='store_true', default=None)
    parser.add_argument('--log-time', choices=LOG_TIME_SOURCES)
    parser.add_argument('--stats', metavar='PATH', help='JSON stats file (live and final)')
    parser.add_argument('--stats-interval', type=float, metavar='S')
    parser.add_argument('--queue-depth', type=int, metavar='N')
    parser.add_argument('--warn-depth', type=int, metavar='N')
    parser.add_argument('--discovery-period', type=float, metavar='S')
    parser.add_argument('--duration', type=float, metavar='S')
    parser.add_argument('--keep-resends', action='store_true', default=None,
                        help='record the lockstep re-sends too')
    parser.add_argument('--include-hidden-topics', action='store_true', default=None,
                        help='also record hidden topics (a path element starting with "_")')
    parser.add_argument('--overwrite', action='store_true', default=None)
    return parser


def parameter_overrides(opts):
    """ROS parameters from the command-line options that were given."""
    out = []
    for name in PARAMETERS:
        value = getattr(opts, name, None)
        if value is None:
            continue
        if isinstance(value, list):
            value = [str(v) for v in value]
        out.append(Parameter(name, value=value))
    return out


def main(args=None):
    argv = sys.argv if args is None else ['record', *args]
    opts = build_parser().parse_args(remove_ros_args(argv)[1:])
    # Own SIGINT/SIGTERM/SIGHUP handling: the node must still be able to log and finish the
    # file after the signal, so rclpy's handlers (which shut the context down at once) are not
    # installed. Loopback by default and the parameter files checked before rclpy.init, whose
    # refusals are one line and exit 2 (landair_common.node_main does the same for the nodes).
    loopback.apply_default()
    try:
        check_params_files(argv, NODE_NAME)
        executor_choice()          # a bad LANDAIR_EXECUTOR: one line and exit 2, like the nodes
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:   # noqa: B902 - ParamsFileError, ValueError, rcl's RCLError
        text = ' '.join(str(exc).split())
        what = '' if isinstance(exc, (ParamsFileError, ValueError)) else (
            'rclpy.init refused the arguments: ')
        print(f'record: error: {what}{text}', file=sys.stderr)
        return 2
    node = None
    status = 0
    signals = ToolSignals((signal.SIGINT, signal.SIGTERM, signal.SIGHUP))
    try:
        node = RecordNode(parameter_overrides=parameter_overrides(opts))

        # No guard condition to wake the executor (the EventsExecutor takes none): the loop
        # below sees the stop when its spin_once returns, within 0.1 s.
        def stop(signum, _frame):
            node.get_logger().info(f'{signal.Signals(signum).name}: finishing the recording')
            if not node.done.done():
                node.done.set_result(0)
        signals.catch(stop)
        # The stack nodes' executor (rclpy's EventsExecutor unless LANDAIR_EXECUTOR=single):
        # half the recorder's CPU per step of the SingleThreadedExecutor. The start misses it
        # was blamed for (bench/README.md, issue 17) were the recorder matching the plant late,
        # which the plant's start gate (start_subscribers) now waits for.
        executor = default_executor(node.context)
        executor.add_node(node)
        while not node.done.done():
            executor.spin_once(timeout_sec=0.1)
        status = node.done.result() if node.done.done() else 0
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (RecorderConfigError, RecorderError, OSError, ParameterException) as exc:
        # OSError: FileExistsError, or an output directory that does not exist / is not
        # writable (it was a traceback and exit 1).
        text = ' '.join(str(exc).split())
        print(f'record: error: {text}', file=sys.stderr)
        status = 2 if node is None else 1   # refused at start, or the writer failed later
    finally:
        # A second signal must not cut the summary short; finishing is bounded by the drain.
        signals.ignore()
        if node is not None:
            try:
                node.finish()
            except RecorderError as exc:
                print(f'record: error: {exc}', file=sys.stderr)
                status = 1
        signals.close(node)
    return status


if __name__ == '__main__':
    sys.exit(main())
