"""config/foxglove/landair_layout.json, the Foxglove layout of the README: every panel of the
mosaic is configured, the 3-D panel follows base_link (a link of the generated URDF), and every
plotted message path names a recorded topic and fields its message type has."""
import json
import os
import re
import xml.etree.ElementTree as ET

import pytest

from landair_bringup.orchestra import TOPIC_TYPES
from landair_model.params import load_plant_params
from landair_sim.robot_model import robot_model

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..'))
LAYOUT = os.path.join(ROOT, 'config', 'foxglove', 'landair_layout.json')


@pytest.fixture(scope='module')
def layout():
    with open(LAYOUT, encoding='utf-8') as f:
        return json.load(f)


def _panels(node):
    if isinstance(node, str):
        return [node]
    return _panels(node['first']) + _panels(node['second'])


def test_every_panel_in_the_mosaic_is_configured(layout):
    assert sorted(_panels(layout['layout'])) == sorted(layout['configById'])


def test_the_3d_panel_follows_base_link_with_the_robot_description(layout):
    (panel,) = [v for k, v in layout['configById'].items() if k.startswith('3D!')]
    links = {link.get('name') for link in ET.fromstring(
        robot_model(load_plant_params(None)).urdf()).findall('link')}
    assert panel['followTf'] == 'base_link' and panel['followTf'] in links
    assert panel['followMode'] == 'follow-pose'
    assert panel['topics']['/robot_description']['visible']
    assert panel['layers']['grid']['frameId'] == 'odom'


def _check_path(path):
    """Raise AssertionError unless path is /topic.field[.field|[i]]* [.@function]* of a
    recorded topic and fields of its message type."""
    topic, _, rest = path.partition('.')
    assert topic in TOPIC_TYPES, f'{path}: {topic} is not a topic of the stack'
    cls = TOPIC_TYPES[topic][0]
    fields = [f for f in rest.split('.') if not f.startswith('@')]
    functions = [f for f in rest.split('.') if f.startswith('@')]
    assert functions == [f for f in rest.split('.')[len(fields):]], f'{path}: @ in the middle'
    for name in fields:
        match = re.fullmatch(r'([a-z_0-9]+)(?:\[(\d+)\])?', name)
        assert match, f'{path}: bad element {name!r}'
        field, index = match.groups()
        types = cls.get_fields_and_field_types()
        assert field in types, f'{path}: {cls.__name__} has no field {field!r}'
        kind = types[field]
        if index is not None:
            size = re.search(r'\[(\d+)\]$', kind)
            assert size and int(index) < int(size.group(1)), f'{path}: {field} is {kind}'
            kind = kind[:kind.index('[')]
        if '/' in kind:
            package, name_ = kind.split('/')
            module = __import__(f'{package}.msg', fromlist=[name_])
            cls = getattr(module, name_)
        else:
            cls = None
    if '@rpy' in functions:
        assert cls is not None and cls.__name__ == 'Quaternion', path


def test_every_plotted_path_resolves(layout):
    plots = [v for k, v in layout['configById'].items() if k.startswith('Plot!')]
    assert {p['title'].split(' [')[0].split(' (')[0] for p in plots} >= {
        'pitch and roll', 'height above ground', 'mode', 'arm fold angle', 'rotor speed'}
    paths = [p['value'] for plot in plots for p in plot['paths']]
    for path in paths:
        _check_path(path.replace('.@rpy.pitch', '.@rpy').replace('.@rpy.roll', '.@rpy'))
    assert len(paths) >= 13
