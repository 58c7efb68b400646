"""Each node's package README documents every parameter the node declares."""
import os

import pytest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..'))


def node_params():
    from landair_sim import plant_node
    yield 'landair_sim', 'plant', plant_node.PARAMS


@pytest.mark.parametrize('package,node,params', list(node_params()),
                         ids=lambda v: v if isinstance(v, str) else '')
def test_package_readme_lists_every_parameter(package, node, params):
    with open(os.path.join(ROOT, 'src', package, 'README.md')) as f:
        text = f.read()
    missing = [p.name for p in params if f'`{p.name}`' not in text]
    assert not missing, f'{package}/README.md does not document {node} parameters {missing}'
