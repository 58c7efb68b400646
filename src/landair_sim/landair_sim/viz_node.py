"""The `viz` executable: robot and terrain as a visualization_msgs/MarkerArray for Foxglove.

Wiring only: parameters -> one frozen config -> the plant geometry and the terrain -> a
subscription to /landair/plant_state and a publisher of /landair/markers. The shapes come from
landair_sim.markers (pure); this module copies them into messages.

Every published MarkerArray is stamped with the simulation time of the PlantState it shows. The
robot's 13 markers (body, 4 arms, 4 rotor discs, 4 wheels) are in the robot's frame
``base_link`` (markers.in_body_frame of the state's pose: a 3-D panel following base_link shows
them rigidly attached, placed by the plant's /tf at the same stamp); the terrain mesh is in
``odom``. The robot's markers go out at
most once per 1/rate_hz of simulation time; the terrain mesh joins the array on the first state
and then once per terrain_period of simulation time (and again whenever the state's time jumps
backwards), so a recorded bag shows it in Foxglove's 3-D panel with no project code. Namespaces
and ids are stable, lifetimes are zero (markers never expire) and frame_locked is false.
"""
import dataclasses

import numpy as np
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point
from rclpy.parameter import Parameter
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from landair_msgs.msg import PlantState
from landair_common.node_main import run_node
from landair_common import qos, topics
from landair_common.interface import Topic, help_text, sim_time_topics
from landair_sim import markers, terrain_params
from landair_sim.conversions import BODY_FRAME, WORLD_FRAME
from landair_model.params import ParameterError, load_plant_params
from landair_common.params_ros import ConfigError, Param, declare
from landair_common.stack_node import StackNode
from landair_model.terrain import terrain_from_values

NODE_NAME = 'viz'
KIND = {markers.CUBE: Marker.CUBE, markers.CYLINDER: Marker.CYLINDER,
        markers.TRIANGLE_LIST: Marker.TRIANGLE_LIST}

# The terrain parameters carry the plant node's names, ranges and defaults, so one YAML or one
# set of -p overrides configures both the same way.
PARAMS = (
    Param('plant_config', '', 'plant parameter YAML (plant: ros__parameters:); "" = built-in'),
    Param('rate_hz', 25.0, 'robot marker rate in simulation time, Hz', 0.1, 1000.0),
    Param('terrain_period', 1.0, 'simulation seconds between terrain re-publications', 0.01,
          3600.0),
    Param('terrain_extent', 15.0, 'half side of the square terrain patch, m', 0.5, 500.0),
    Param('terrain_center_x', 0.0, 'centre of the terrain patch, odom x, m', -1000.0, 1000.0),
    Param('terrain_center_y', 0.0, 'centre of the terrain patch, odom y, m', -1000.0, 1000.0),
    Param('terrain_resolution', 0.5, 'mesh spacing on rough terrain, m', 0.02, 50.0),
    *terrain_params.SHAPE,
    Param('pin_engaged_min', 1.0, 'lock-pin travel counted as engaged (rotor colour)', 0.0,
          1.0),
)

# Every endpoint of the node (tests/test_node_help.py checks the node creates exactly these).
TOPICS = (
    Topic('publishes', topics.MARKERS, MarkerArray, qos.STATE,
          'robot (13 markers, frame base_link) and terrain mesh (frame odom)'),
    Topic('subscribes', topics.PLANT_STATE, PlantState, qos.STATE, 'the state to draw'),
    *sim_time_topics()[:1],
)


def node_help():
    """The ``viz --help`` text, from PARAMS and TOPICS."""
    return help_text(NODE_NAME, __doc__, PARAMS, TOPICS)


@dataclasses.dataclass(frozen=True)
class VizConfig:
    plant_config: str
    rate_hz: float
    terrain_period: float
    terrain_extent: float
    terrain_center_x: float
    terrain_center_y: float
    terrain_resolution: float
    seed: int
    slope_deg: float
    slope_heading: float
    slope_start: float
    roughness_class: str
    pin_engaged_min: float


def _color(rgba):
    return ColorRGBA(r=float(rgba[0]), g=float(rgba[1]), b=float(rgba[2]), a=float(rgba[3]))


def marker_msg(spec, stamp, frame_id=WORLD_FRAME):
    """markers.MarkerSpec -> visualization_msgs/Marker (ADD, no lifetime, not frame-locked)."""
    m = Marker()
    m.header.stamp = stamp
    m.header.frame_id = frame_id
    m.ns = spec.ns
    m.id = int(spec.id)
    m.type = KIND[spec.kind]
    m.action = Marker.ADD
    p, q, s = spec.position, spec.orientation, spec.scale
    m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in p)
    (m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z,
     m.pose.orientation.w) = (float(v) for v in q)
    m.scale.x, m.scale.y, m.scale.z = (float(v) for v in s)
    m.color = _color(spec.color)
    m.lifetime = Duration(sec=0, nanosec=0)
    m.frame_locked = False
    if spec.points is not None:
        m.points = [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in spec.points]
    if spec.colors is not None:
        m.colors = [_color(c) for c in spec.colors]
    return m


class VizNode(StackNode):
    """Subscribes to PlantState, publishes MarkerArray (see the module docstring)."""

    def __init__(self, **kwargs):
        # The node runs on simulation time; its stamps come from the states in any case.
        overrides = [Parameter('use_sim_time', value=True)]
        overrides += list(kwargs.pop('parameter_overrides', None) or [])
        super().__init__(NODE_NAME, parameter_overrides=overrides, **kwargs)
        self.cfg = VizConfig(**declare(self, PARAMS))
        cfg = self.cfg
        try:
            self.params = load_plant_params(cfg.plant_config or None)
        except (ParameterError, OSError) as exc:
            raise ConfigError(f"plant_config '{cfg.plant_config}': {exc}") from exc
        self.style = markers.MarkerStyle(pin_engaged_min=cfg.pin_engaged_min)
        self.terrain = terrain_from_values(dataclasses.asdict(cfg))
        try:
            self.terrain_spec = markers.terrain_marker(
                self.terrain, cfg.terrain_extent, cfg.terrain_resolution,
                (cfg.terrain_center_x, cfg.terrain_center_y), self.style)
        except markers.MarkerInputError as exc:
            raise ConfigError(f'terrain_extent / terrain_resolution: {exc}') from exc
        # Built once (tens of thousands of points on rough ground); only its stamp changes.
        self.terrain_msg = marker_msg(self.terrain_spec, Time())
        self.robot_due = markers.SimTimeDecimator(1.0 / cfg.rate_hz)
        self.terrain_due = markers.SimTimeDecimator(cfg.terrain_period)
        self.states_received = 0
        self.arrays_published = 0
        self.rejected = 0

        self.pub = self.create_publisher(MarkerArray, topics.MARKERS, qos.STATE)
        self.create_subscription(PlantState, topics.PLANT_STATE, self.on_state, qos.STATE)
        self.get_logger().info(
            f'viz up: {cfg.rate_hz:g} Hz of sim time, terrain every {cfg.terrain_period:g} s '
            f'({len(self.terrain_spec.points) // 3} triangles), slope {cfg.slope_deg:g} deg')

    def on_state(self, msg):
        self.states_received += 1
        stamp = msg.header.stamp
        t_ns = stamp.sec * 1_000_000_000 + stamp.nanosec
        if not self.robot_due.due(t_ns):
            return
        try:
            specs = self.robot_specs(msg)
        except markers.MarkerInputError as exc:
            self.rejected += 1
            self.get_logger().error(f'plant state at step {msg.step} not shown: {exc}',
                                    throttle_duration_sec=1.0)
            return
        array = MarkerArray(markers=[marker_msg(s, stamp, BODY_FRAME) for s in specs])
        self.robot_due.take(t_ns)
        if self.terrain_due.due(t_ns):
            self.terrain_due.take(t_ns)
            self.terrain_msg.header.stamp = stamp
            array.markers.append(self.terrain_msg)
        self.pub.publish(array)
        self.arrays_published += 1

    def robot_specs(self, msg):
        """PlantState -> the robot's MarkerSpecs in base_link (raises markers.MarkerInputError)."""
        p, o = msg.pose.position, msg.pose.orientation
        position, orientation = (p.x, p.y, p.z), (o.x, o.y, o.z, o.w)
        world = markers.robot_markers(
            self.params, position, orientation, np.asarray(msg.arm_fold_angle),
            np.asarray(msg.lock_pin), np.asarray(msg.front_wheel_steer),
            np.asarray(msg.suspension_stroke), wheel_contact=list(msg.wheel_contact),
            rotor_position=[(r.x, r.y, r.z) for r in msg.rotor_position], style=self.style)
        return markers.in_body_frame(world, position, orientation)


def main(args=None):
    return run_node(VizNode, NODE_NAME, args, config_errors=(ConfigError, ParameterError),
                    help=node_help)


if __name__ == '__main__':
    raise SystemExit(main())
