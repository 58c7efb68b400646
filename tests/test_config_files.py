"""Every node parameter file in config/ names only parameters its node declares, with the node's
built-in defaults: a key the node lacks would stop it (params_ros.declare), and a value that
differs would make the file and the defaults two truths. (config/plant.yaml is the plant's
physical-parameter file, checked against PlantParams in src/landair_sim/test/test_params.py.)
"""
import os

import pytest
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _tables():
    """{file: (node name, {parameter: default})}, from the nodes' own tables."""
    from landair_control import controller_node, planner_node
    from landair_control.lqr import LqrConfig
    from landair_fsm import fsm_node
    from landair_sim import plant_node, viz_node

    def names(params):
        return {p.name: p.default for p in params}
    planner = names(planner_node.PARAMS)
    planner.update({n: d for n, d, _ in planner_node.LIST_PARAMS + planner_node.MODE_PARAMS})
    controller = names(controller_node.BASE_PARAMS + controller_node.CONTROLLER_PARAMS
                       + controller_node.CASCADE_PARAMS + controller_node.LQR_PARAMS)
    controller['lqr.heights'] = list(LqrConfig().heights)
    return {
        'terrain.yaml': ('plant', names(plant_node.PARAMS)),
        'fsm.yaml': ('fsm', names(fsm_node.PARAMS)),
        'planner.yaml': ('planner', planner),
        'controller.yaml': ('controller', controller),
        'viz.yaml': ('viz', names(viz_node.PARAMS)),
    }


def _flat(tree, prefix=''):
    out = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            out.update(_flat(value, f'{prefix}{key}.'))
        else:
            out[prefix + key] = value
    return out


def _number(value):
    # PyYAML (YAML 1.1) reads '1.0e9' as a string; ROS's parser reads it as a double.
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return value
    return value


@pytest.mark.parametrize('name', ['terrain.yaml', 'fsm.yaml', 'planner.yaml', 'controller.yaml',
                                  'viz.yaml'])
def test_node_parameter_file_matches_the_nodes_table(name):
    node, table = _tables()[name]
    with open(os.path.join(ROOT, 'config', name), encoding='utf-8') as f:
        doc = yaml.safe_load(f)
    assert list(doc) == [node], f'{name}: top-level key must be the node name {node!r}'
    values = _flat(doc[node]['ros__parameters'])
    from landair_common.params_ros import ROS_OWN
    unknown = sorted(set(values) - set(table) - set(ROS_OWN))
    assert not unknown, f'{name}: not parameters of node {node!r}: {unknown}'
    for key, value in values.items():
        if key in ROS_OWN:
            continue
        default = table[key]
        value = _number(value)
        if isinstance(default, (list, tuple)):
            assert list(value) == list(default), (name, key)
        else:
            assert value == default, (name, key, value, default)
