"""Complete message definitions (landair_sim.msgdefs) against rosbag2's layout and real types.

- Layout: on a hand-made share tree, the text is exactly what rosbag2's
  LocalMessageDefinitionSource produces (top level first; dependencies sorted, depth first, each
  once, each after "\\n", 80 '=' and "MSG: pkg/Name"; relative names resolved in the package).
- Structure: for every type the stack records, an independent implementation (rosbags) parses
  the text and computes the RIHS01 type hash, which must equal the hash rosidl generated for
  the installed type. A hash covers every field name, type, array bound and nested type, so
  equality means the text describes exactly the type on the wire. The Mission action's parts
  are checked the same way.
- Errors are typed and name the type; bad names raise TypeNameError.
"""
import pytest
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from landair_sim.msgdefs import (DELIMITER, DefinitionError, DefinitionSource, TypeNameError,
                                 full_definition, import_type, normalize_type_name,
                                 parse_dependencies, split_full_definition, split_type_name)

STACK_TYPES = [
    'landair_msgs/msg/PlantState', 'landair_msgs/msg/ActuatorCommand',
    'landair_msgs/msg/ServoCommand', 'landair_msgs/msg/ServoFeedback', 'landair_msgs/msg/Mode',
    'landair_msgs/msg/Trajectory', 'landair_msgs/msg/JerkSegment',
    'landair_msgs/msg/PlannerStatus', 'rosgraph_msgs/msg/Clock', 'nav_msgs/msg/Odometry',
    'sensor_msgs/msg/JointState', 'sensor_msgs/msg/Imu', 'geometry_msgs/msg/WrenchStamped',
    'diagnostic_msgs/msg/DiagnosticArray', 'visualization_msgs/msg/MarkerArray',
    'action_msgs/msg/GoalStatusArray',
]
ACTION_TYPES = ['landair_msgs/action/Mission_Goal', 'landair_msgs/action/Mission_Result',
                'landair_msgs/action/Mission_Feedback',
                'landair_msgs/action/Mission_FeedbackMessage']


@pytest.fixture
def share_tree(tmp_path):
    """Two fake packages: pkg_a/Outer uses a relative pkg_a type, pkg_b and builtin types."""
    files = {
        'pkg_a/msg/Outer.msg': ('# outer\nuint8 KIND=1\nInner[] items\npkg_b/Leaf leaf\n'
                                'builtin_interfaces/Time t  # a comment naming pkg_c/Nope\n'
                                'string<=8 name\nfloat64[4] v\n'),
        'pkg_a/msg/Inner.msg': 'pkg_b/Leaf[<=3] leaves\nint32 i\n',
        'pkg_b/msg/Leaf.msg': 'float32 x\n',
        'builtin_interfaces/msg/Time.msg': 'int32 sec\nuint32 nanosec\n',
    }
    for rel, text in files.items():
        path = tmp_path / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    shares = {p: str(tmp_path / p) for p in ('pkg_a', 'pkg_b', 'builtin_interfaces')}
    return files, shares.get


def test_layout_is_rosbag2s(share_tree):
    files, locate = share_tree
    outer, inner = files['pkg_a/msg/Outer.msg'], files['pkg_a/msg/Inner.msg']
    leaf, time_ = files['pkg_b/msg/Leaf.msg'], files['builtin_interfaces/msg/Time.msg']
    sep = '\n' + '=' * 80 + '\n'
    # Outer's dependencies in sorted order: builtin_interfaces/Time, pkg_a/Inner, pkg_b/Leaf;
    # Leaf is first reached through Inner (depth first) and then not repeated.
    expected = (outer + sep + 'MSG: builtin_interfaces/Time\n' + time_
                + sep + 'MSG: pkg_a/Inner\n' + inner + sep + 'MSG: pkg_b/Leaf\n' + leaf)
    assert full_definition('pkg_a/msg/Outer', locate) == expected
    assert full_definition('pkg_a/Outer', locate) == expected
    assert DELIMITER == '=' * 80 + '\n'


def test_split_full_definition_returns_every_section(share_tree):
    _, locate = share_tree
    parts = split_full_definition(full_definition('pkg_a/msg/Outer', locate))
    assert [name for name, _ in parts] == [None, 'builtin_interfaces/Time', 'pkg_a/Inner',
                                           'pkg_b/Leaf']


def test_dependencies_skip_primitives_constants_and_comments():
    text = 'uint8 A=1\nstring s  # geometry_msgs/Point\nwstring w\nbool[] b\nFoo f\nx/Y[2] y\n'
    assert parse_dependencies(text, 'p') == ['p/Foo', 'x/Y']
    assert parse_dependencies('Foo f\n', 'p', 'action') == ['p/action/Foo']


@pytest.mark.parametrize('type_name', STACK_TYPES + ACTION_TYPES)
def test_definition_hash_equals_rosidl_hash(type_name):
    source = DefinitionSource()
    text = source.full_text(type_name)
    store = get_typestore(Stores.EMPTY)     # nothing bundled: only the text counts
    store.register(get_types_from_msg(text, type_name))
    expected = source.type_hash(type_name)
    assert expected.startswith('RIHS01_')
    assert store.hash_rihs01(type_name) == expected


@pytest.mark.parametrize('type_name', STACK_TYPES)
def test_definition_fields_equal_the_python_type(type_name):
    """Field names of the top-level section are those of the generated Python class."""
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(full_definition(type_name), type_name))
    fields = [name for name, _ in store.fielddefs[type_name][1]]
    assert fields == list(import_type(type_name).get_fields_and_field_types())


def test_action_feedback_message_layout():
    text = full_definition('landair_msgs/action/Mission_FeedbackMessage')
    names = [name for name, _ in split_full_definition(text)]
    assert names == [None, 'landair_msgs/action/Mission_Feedback', 'unique_identifier_msgs/UUID']
    assert import_type('landair_msgs/action/Mission_FeedbackMessage').__name__ == (
        'Mission_FeedbackMessage')
    assert import_type('landair_msgs/action/Mission_Goal').__name__ == 'Mission_Goal'


def test_unknown_type_and_package_raise_typed_errors():
    with pytest.raises(DefinitionError, match='landair_msgs/msg/NoSuchThing'):
        full_definition('landair_msgs/msg/NoSuchThing')
    with pytest.raises(DefinitionError, match='no_such_pkg'):
        full_definition('no_such_pkg/msg/X')
    with pytest.raises(DefinitionError, match='not importable'):
        import_type('landair_msgs/msg/NoSuchThing')


@pytest.mark.parametrize('bad', ['', 'Name', 'pkg/', '/pkg/Name', 'pkg/msg/Name/x', '1pkg/N', 3])
def test_bad_type_names_raise(bad):
    with pytest.raises(TypeNameError, match='type_name'):
        split_type_name(bad)


def test_normalize():
    assert normalize_type_name('std_msgs/Header') == 'std_msgs/msg/Header'
    assert normalize_type_name('landair_msgs/action/Mission_Goal') == (
        'landair_msgs/action/Mission_Goal')


def test_a_cycle_terminates_like_rosbag2(tmp_path):
    (tmp_path / 'loop' / 'msg').mkdir(parents=True)
    (tmp_path / 'loop' / 'msg' / 'A.msg').write_text('B b\n')
    (tmp_path / 'loop' / 'msg' / 'B.msg').write_text('A a\n')
    # rosbag2 does not mark the root as seen, so it reappears once under its dependency; then
    # the walk stops (a real cycle is not a valid ROS type anyway).
    text = full_definition('loop/A', {'loop': str(tmp_path / 'loop')}.get)
    assert [n for n, _ in split_full_definition(text)] == [None, 'loop/B', 'loop/A']
