"""Robot namespaces (landair_common.topics) and parameter-file keys for namespaced nodes
(landair_common.params_files), checked against rcl's own name resolution and rclpy's own
parameter-file matching."""
import pytest
import rclpy
import yaml
from rclpy.node import Node

from landair_common import topics
from landair_common.params_files import ParamsFileError, check_params_files, node_namespace


def test_stack_topics_are_relative_and_the_global_ones_absolute():
    assert topics.relative(topics.ODOM) == 'landair/odom'
    assert topics.relative(topics.MISSION_ACTION) == 'landair/mission'
    for name in topics.GLOBAL:
        assert topics.relative(name) == name
    assert topics.relative('/other/topic') == '/other/topic'
    assert set(topics.GLOBAL) <= set(topics.ALL)


@pytest.mark.parametrize('bad', ['r2', '/2r', '/a b', '/a//b', '', None])
def test_a_bad_namespace_is_refused_naming_it(bad):
    with pytest.raises(ValueError, match='namespace'):
        topics.check_namespace(bad)


def test_namespace_normalisation_and_the_inverse_mapping():
    assert topics.check_namespace('/r2/') == '/r2'
    assert topics.check_namespace('/') == '/'
    for ns in ('/', '/r2', '/fleet/a_1'):
        for name in topics.ALL + (topics.MISSION_ACTION,):
            full = topics.in_namespace(name, ns)
            assert topics.default_name(full, ns) == name
    assert topics.in_namespace(topics.ODOM, '/r2') == '/r2/landair/odom'
    assert topics.in_namespace(topics.CLOCK, '/r2') == '/r2/clock'
    assert topics.default_name('/r3/landair/odom', '/r2') is None
    assert topics.namespace_args('/') == []


@pytest.mark.parametrize('namespace', ['/', '/r2', '/fleet/a_1'])
def test_rcl_resolves_every_stack_topic_where_in_namespace_says(namespace, ros_domain):
    """The node's relative names and the GLOBAL remaps of namespace_args, resolved by rcl, land
    exactly on in_namespace(): what the orchestration, the recorder and the bag readers use."""
    context = rclpy.Context()
    moved = topics.namespace_args(namespace)
    rclpy.init(context=context, args=['--ros-args', *moved] if moved else None,
               domain_id=ros_domain.domain_id)
    try:
        node = Node('plant', context=context)
        try:
            assert node.get_namespace() == namespace
            for name in topics.ALL + (topics.MISSION_ACTION,):
                assert node.resolve_topic_name(topics.relative(name)) == topics.in_namespace(
                    name, namespace), name
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def _file(tmp_path, key):
    path = tmp_path / 'p.yaml'
    path.write_text(yaml.safe_dump({key: {'ros__parameters': {'answer_timeout': 7.0}}}))
    return str(path)


def test_node_namespace_reads_the_ns_remap_rules():
    assert node_namespace(['--ros-args', '-r', '__ns:=/r2'], 'fsm') == '/r2'
    assert node_namespace(['--ros-args', '-r', 'fsm:__ns:=/a'], 'fsm') == '/a'
    assert node_namespace(['--ros-args', '-r', 'plant:__ns:=/a'], 'fsm') == '/'
    assert node_namespace(['-r', '__ns:=/r2'], 'fsm') == '/'      # not a ROS argument
    assert node_namespace(['--ros-args', '-r', '__ns:=/a', '-r', '__ns:=/b'], 'fsm') == '/b'


@pytest.mark.parametrize('key, namespace, applies', [
    ('plant', '/', True), ('/plant', '/', True), ('/**', '/r2', True),
    ('/**/plant', '/', True), ('/**/plant', '/r2', True), ('/r2/plant', '/r2', True),
    ('/*/plant', '/r2', True), ('plant', '/r2', False), ('/r2/plant', '/', False),
    ('/*/plant', '/', False)])
def test_params_file_keys_match_as_rclpy_matches_them(key, namespace, applies, tmp_path,
                                                      ros_domain):
    """The check refuses exactly the files whose parameters rcl would ignore: the same key,
    namespace and file given to a real rclpy node."""
    path = _file(tmp_path, key)
    args = ['--ros-args', '--params-file', path] + (
        ['-r', f'__ns:={namespace}'] if namespace != '/' else [])
    context = rclpy.Context()
    rclpy.init(context=context, args=args, domain_id=ros_domain.domain_id)
    try:
        node = Node('plant', context=context)
        given = 'answer_timeout' in node._parameter_overrides
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    assert given == applies
    if applies:
        check_params_files(args, 'plant')
    else:
        with pytest.raises(ParamsFileError, match='has no parameters for node'):
            check_params_files(args, 'plant')


def test_a_key_for_another_namespace_gets_a_hint(tmp_path):
    args = ['--ros-args', '--params-file', _file(tmp_path, 'fsm'), '-r', '__ns:=/r2']
    with pytest.raises(ParamsFileError, match=r"this node is /r2/fsm \(key '/r2/fsm' or "
                                              r"'/\*\*/fsm'\)"):
        check_params_files(args, 'fsm')
