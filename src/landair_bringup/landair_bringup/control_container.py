"""The `control_container` executable: the fsm, planner and controller nodes in one process.

    ros2 run landair_bringup control_container --ros-args --params-file params.yaml

The three nodes are the executables' own classes (landair_fsm.fsm_node.FsmNode,
landair_control.planner_node.PlannerNode, landair_control.controller_node.ControllerNode), with
their names, parameters, topics, action and lockstep answers unchanged: each stays runnable alone
with ``ros2 run``, and a parameter file for them holds one key per node (``fsm:``,
``planner:``, ``controller:``; each is checked as the node alone would check it). They spin on
one executor and share one landair_common.intra.IntraProcess: the plant's state and ``/clock``
are taken once for all three, and Mode, ServoCommand, PlannerStatus and Trajectory pass between
them as objects, so a lockstep step is one round trip plant <-> container instead of a chain of
four processes. Every topic is still published to the middleware for the recorder and the
viewers. Within the container the planner and the controller hear only the container's FSM and
planner (no other process may stand in for them).

Bad configuration exits 2 with one line naming it, as each node does.
"""
from landair_common.intra import IntraProcess
from landair_common.node_main import run_nodes

NAME = 'control_container'
HOSTED = ('fsm', 'planner', 'controller')


def node_classes():
    """The hosted nodes' classes, in construction order (publishers before subscribers)."""
    from landair_control.controller_node import ControllerNode
    from landair_control.planner_node import PlannerNode
    from landair_fsm.fsm_node import FsmNode
    return (FsmNode, PlannerNode, ControllerNode)


def container_help():
    """The ``control_container --help`` text."""
    body = __doc__.split('\n\n', 2)[2]
    return (f'usage: {NAME} [--ros-args --params-file FILE ...]\n\n'
            + __doc__.split('\n\n', 1)[0] + '\n\n' + body
            + '\nThe nodes\' parameters and topics: fsm --help, planner --help, '
              'controller --help.\n')


def main(args=None):
    bus = IntraProcess()
    factories = [lambda cls=cls: cls(intra=bus) for cls in node_classes()]
    return run_nodes(factories, NAME, args, help=container_help, hosts=HOSTED)


if __name__ == '__main__':
    raise SystemExit(main())
