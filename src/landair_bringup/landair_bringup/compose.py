"""All nodes of the stack in one process, on one executor (the orchestrator's monitor's).

The node classes are the executables' own (PlantNode, FsmNode, the planner and controller
nodes, VizNode, RecordNode), constructed with ``parameter_overrides`` from the run's parameters
in the monitor's private context, and added to its single-threaded executor; the run sequence is
mission.run_stack's, with ``ComposedOrchestra`` in place of the process orchestra: "starting" a
node constructs it, health checks see a node whose construction or callbacks raised, and
shutdown destroys the nodes in reverse order, the recorder last (finishing its file).
"""
import importlib
import os

from rclpy.parameter import Parameter

from landair_bringup.mission import LOCKSTEP_CHAIN, NODE_MODULES, run_stack, stack_heartbeats
from landair_bringup.orchestra import (RECORDER, NodeSpec, NodeStalled, Orchestra,
                                       StackError)


def node_class(name):
    """The node class of stack node ``name`` (mission.NODE_MODULES)."""
    module, cls, _table = NODE_MODULES[name]
    return getattr(importlib.import_module(module), cls)


class ComposedOrchestra(Orchestra):
    """An Orchestra whose "children" are node objects on the monitor's executor."""

    def __init__(self, names, params, monitor, log_dir, stall_timeout, say=None,
                 record_args=None):
        specs = [NodeSpec(n, (), stack_heartbeats().get(n)) for n in names]
        super().__init__(specs, {}, log_dir, monitor=monitor, chain=LOCKSTEP_CHAIN,
                         stall_timeout=stall_timeout, say=say)
        self.params = params
        self.record_args = dict(record_args or {})
        self.nodes = {}

    def start(self, names):
        for name in names:
            values = dict(self.params.get(name, {}))
            if name == RECORDER:
                values.update(self.record_args)
            overrides = [Parameter(k, value=v) for k, v in values.items()]
            try:
                node = node_class(name)(context=self.monitor.context,
                                        parameter_overrides=overrides)
            except Exception as exc:  # noqa: BLE001 - a node that cannot start fails the run
                raise StackError(name, f"node '{name}' failed to start: {exc}") from exc
            self.nodes[name] = node
            self.monitor.executor.add_node(node)
            if self.say:
                self.say(f'composed {name}')

    def pids(self):
        return {n: os.getpid() for n in self.nodes}

    def recording_stats(self):
        node = self.nodes.get(RECORDER)
        return node.writer.snapshot()['topics'] if node is not None else {}

    def check(self):
        if self.monitor is not None:
            stalled = self.monitor.stalled(self.stall_timeout, self.chain)
            if stalled is not None:
                raise NodeStalled(*stalled)

    def shutdown(self, order=None):
        names = [n for n in reversed(list(self.nodes)) if n != RECORDER]
        if RECORDER in self.nodes:
            names.append(RECORDER)
        for name in names:
            node = self.nodes.pop(name)
            status = 0
            try:
                if name == RECORDER:
                    node.finish()
                self.monitor.executor.remove_node(node)
                node.destroy_node()
            except Exception as exc:  # noqa: BLE001 - reported as a failed stop
                status = 1
                if self.say:
                    self.say(f'{name}: stop failed: {exc}')
            self.exit_status[name] = status
        return dict(self.exit_status)

    def read_log(self, name):
        return ''


def run_composed(run, out_dir, say=print, with_viz=True):
    """run_stack with every node in this process on one executor. Returns a RunResult."""
    def make(run, out_dir, lease, mon, params, params_file, bag, say, with_viz):
        names = (['record'] if run.record['enabled'] else []) + ['plant', 'fsm', 'planner'] + (
            ['viz'] if with_viz else []) + ['controller']
        return ComposedOrchestra(names, params, mon, os.path.join(out_dir, 'logs'),
                                 run.limits['stall_timeout_s'], say,
                                 record_args={'output': bag,
                                              'compression': run.record['compression']})
    return run_stack(run, out_dir, say=say, with_viz=with_viz, make_orchestra=make)
