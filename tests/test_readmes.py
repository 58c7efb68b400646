"""Each node's package README documents every parameter the node declares."""
import os

import pytest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..'))


def _names(params):
    return [p if isinstance(p, str) else p[0] if isinstance(p, tuple) else p.name for p in params]


def node_params():
    from landair_control import controller_node, planner_node
    from landair_fsm import fsm_node
    from landair_sim import plant_node, record_node, viz_node
    yield 'landair_sim', 'plant', _names(plant_node.PARAMS)
    yield 'landair_sim', 'viz', _names(viz_node.PARAMS)
    yield 'landair_sim', 'record', _names(record_node.PARAMETERS)
    yield 'landair_fsm', 'fsm', _names(fsm_node.PARAMS)
    yield 'landair_control', 'planner', _names(
        planner_node.PARAMS + planner_node.LIST_PARAMS + planner_node.MODE_PARAMS)
    yield 'landair_control', 'controller', _names(
        controller_node.BASE_PARAMS + controller_node.CONTROLLER_PARAMS
        + controller_node.CASCADE_PARAMS + controller_node.LQR_PARAMS)


@pytest.mark.parametrize('package,node,params', list(node_params()),
                         ids=lambda v: v if isinstance(v, str) else '')
def test_package_readme_lists_every_parameter(package, node, params):
    with open(os.path.join(ROOT, 'src', package, 'README.md')) as f:
        text = f.read()
    missing = [name for name in params if f'`{name}`' not in text]
    assert not missing, f'{package}/README.md does not document {node} parameters {missing}'
