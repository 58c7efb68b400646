"""Topic names of the landair stack (SPEC section 6). Nodes and tests import them from here."""
import re


CLOCK = '/clock'
ODOM = '/landair/odom'
JOINT_STATES = '/landair/joint_states'
IMU = '/landair/imu'
DISTURBANCE = '/landair/disturbance'
PLANT_STATE = '/landair/plant_state'
SERVO_FEEDBACK = '/landair/servo_feedback'
ACTUATOR_COMMAND = '/landair/actuator_command'
SERVO_COMMAND = '/landair/servo_command'
MODE = '/landair/mode'
TRAJECTORY = '/landair/trajectory'
PLANNER_STATUS = '/landair/planner_status'
DIAGNOSTICS = '/diagnostics'
MARKERS = '/landair/markers'
MISSION_ACTION = '/landair/mission'
TF = '/tf'
TF_STATIC = '/tf_static'
ROBOT_DESCRIPTION = '/robot_description'

# Every topic the stack publishes, recorded by default.
ALL = (CLOCK, ODOM, JOINT_STATES, IMU, DISTURBANCE, PLANT_STATE, SERVO_FEEDBACK,
       ACTUATOR_COMMAND, SERVO_COMMAND, MODE, TRAJECTORY, PLANNER_STATUS, DIAGNOSTICS, MARKERS,
       TF, TF_STATIC, ROBOT_DESCRIPTION)

# -- namespaces ----------------------------------------------------------------------------------
# The names above are those of a robot in the root namespace, the default (what every bag of a
# default run holds). The nodes create their endpoints with ``relative(name)``: the stack's own
# topics and the mission action relative ('landair/odom'), so that ``--ros-args -r __ns:=/r2``
# moves them to /r2/landair/odom, as MAVROS' topics move to /<uav>/mavros/...; the five topics
# where standard tools look (GLOBAL) stay absolute, and a robot that shares its domain with
# another also remaps them into its namespace (``namespace_args``): two lockstep plants on one
# /clock, or two robots' odom -> base_link on one /tf, would mix.
ROOT = '/'
GLOBAL = (CLOCK, DIAGNOSTICS, TF, TF_STATIC, ROBOT_DESCRIPTION)
_NS_TOKEN = re.compile(r'[A-Za-z_][A-Za-z0-9_]*\Z')


def relative(name):
    """The name a node creates its endpoint with: '/landair/odom' -> 'landair/odom' (rcl resolves
    it against the node's namespace); a GLOBAL name, or a name the stack does not own, is
    returned unchanged."""
    if name in GLOBAL or not name.startswith('/landair/'):
        return name
    return name[1:]


def check_namespace(namespace):
    """``namespace`` as a normalised absolute ROS namespace ('/r2', or '/' for the root);
    ValueError naming what is wrong (the rules of rcl's namespace validation)."""
    if not isinstance(namespace, str) or not namespace.startswith('/'):
        raise ValueError(f'namespace {namespace!r} must be absolute (start with "/")')
    if namespace == ROOT:
        return ROOT
    tokens = namespace.rstrip('/').split('/')[1:]
    bad = [t for t in tokens if not _NS_TOKEN.match(t)]
    if bad:
        raise ValueError(f'namespace {namespace!r}: {bad[0]!r} is not a valid name token '
                         '(letters, digits and _, not starting with a digit)')
    return '/' + '/'.join(tokens)


def in_namespace(name, namespace=ROOT):
    """Full name of the default topic ``name`` for a robot started with
    ``namespace_args(namespace)``: '/landair/odom' -> '/r2/landair/odom', '/clock' ->
    '/r2/clock'; unchanged in the root namespace."""
    namespace = check_namespace(namespace)
    return name if namespace == ROOT else namespace + name


def namespace_args(namespace=ROOT):
    """``--ros-args`` rules (without the '--ros-args' itself) that move a whole robot into
    ``namespace``: ``-r __ns:=<namespace>`` and each GLOBAL topic remapped to its relative name
    (/clock -> <namespace>/clock). [] for the root namespace."""
    namespace = check_namespace(namespace)
    if namespace == ROOT:
        return []
    args = ['-r', f'__ns:={namespace}']
    for name in GLOBAL:
        args += ['-r', f'{name}:={name[1:]}']
    return args


def default_name(name, namespace=ROOT):
    """Inverse of ``in_namespace``: '/r2/landair/odom' -> '/landair/odom' for namespace '/r2';
    None for a name outside the namespace."""
    namespace = check_namespace(namespace)
    if namespace == ROOT:
        return name
    return name[len(namespace):] if name.startswith(namespace + '/') else None
