"""In-process tests of the `viz` node: PlantState in, MarkerArray out.

A feeder node and the VizNode share a private rclpy Context and one executor; every wait is a
deadline-bounded spin loop. The states are built from the plant geometry (rotor positions from
geometry.rotor_positions_body, as the plant publishes them), so the checks are:

- one MarkerArray per 1/rate_hz of simulation time, each stamped with the time of the state it
  shows (the 250 Hz states at multiples of 40 ms for 25 Hz), the robot's markers in frame
  'base_link' and the terrain in 'odom', with zero lifetime and frame_locked false;
- 13 robot markers per array, plus the terrain mesh on the first state and once per
  terrain_period; the arms, placed in odom with the state's pose (the plant's odom -> base_link
  transform), end where the state says the rotors are, while the arms fold;
- the terrain mesh's vertex heights are those of the plant's Terrain for the same parameters;
- a malformed state is skipped and counted, the node keeps going; bad parameters raise
  ConfigError naming the parameter; the node is called 'viz' and runs on sim time.
"""
import os

import numpy as np
import pytest
import yaml
from geometry_msgs.msg import Point
from rclpy.parameter import Parameter
from scipy.spatial.transform import Rotation
from visualization_msgs.msg import Marker, MarkerArray

from landair_msgs.msg import PlantState
from landair_common import qos, topics
from landair_model import geometry
from landair_sim import markers
from landair_common.messages import time_msg, time_of
from landair_model.params import PlantParams
from landair_common.params_ros import ConfigError
from landair_model.terrain import Terrain, TerrainParams
from landair_sim.viz_node import PARAMS as VIZ_PARAMS, VizNode
from landair_common.testing import NodeHarness, private_context

PARAMS = PlantParams()
FOLDED = np.array(PARAMS.folded_angles)
SLOPE = dict(slope_deg=12.0, slope_heading=0.4, slope_start=3.0)


class Harness(NodeHarness):
    """A private context with the viz node, a feeder/collector node and one executor."""

    def __init__(self, overrides):
        super().__init__('viz_test_feeder')
        self.arrays = []
        self.node.create_subscription(MarkerArray, topics.MARKERS, self.arrays.append, qos.STATE)
        self.pub = self.node.create_publisher(PlantState, topics.PLANT_STATE, qos.STATE)
        self.viz = self.add(VizNode(context=self.context, parameter_overrides=[
            Parameter(k, value=v) for k, v in overrides.items()]))

    def connect(self):
        self.spin_until(lambda: self.pub.get_subscription_count() >= 1
                        and self.viz.pub.get_subscription_count() >= 1, 20.0, 'discovery')

    def feed(self, msg):
        """Publish one state and spin until the viz node has taken it."""
        before = self.viz.states_received
        self.pub.publish(msg)
        self.spin_until(lambda: self.viz.states_received > before, 10.0,
                        f'viz to receive state {msg.step}')


@pytest.fixture
def harness():
    made = []

    def make(**overrides):
        h = Harness({**SLOPE, **overrides})
        made.append(h)
        h.connect()
        return h
    try:
        yield make
    finally:
        for h in made:
            h.close()


def state(step, t, angles, position=(1.0, 0.5, 0.6), yaw=0.3, pins=np.ones(4)):
    """A PlantState as the plant publishes it, rotor positions from the geometry."""
    msg = PlantState()
    msg.header.stamp = time_msg(t)
    msg.header.frame_id = 'odom'
    msg.step = step
    q = Rotation.from_euler('z', yaw).as_quat()
    msg.pose.position = Point(x=position[0], y=position[1], z=position[2])
    (msg.pose.orientation.x, msg.pose.orientation.y, msg.pose.orientation.z,
     msg.pose.orientation.w) = (float(v) for v in q)
    msg.arm_fold_angle = np.asarray(angles, dtype=float)
    msg.lock_pin = np.asarray(pins, dtype=float)
    hubs = np.asarray(position) + Rotation.from_quat(q).apply(
        geometry.rotor_positions_body(PARAMS, np.asarray(angles, dtype=float)))
    msg.rotor_position = [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in hubs]
    msg.front_wheel_steer = np.array([0.1, 0.08])
    msg.suspension_stroke = np.full(4, 0.02)
    msg.wheel_contact = [True] * 4
    return msg


def arm_tip(marker):
    q = marker.pose.orientation
    half = Rotation.from_quat([q.x, q.y, q.z, q.w]).apply([0.5 * marker.scale.x, 0.0, 0.0])
    p = marker.pose.position
    return np.array([p.x, p.y, p.z]) + half


def test_marker_arrays_follow_the_states_in_sim_time(harness):
    h = harness(rate_hz=25.0, terrain_period=0.2)
    assert h.viz.get_name() == 'viz'
    assert h.viz.get_parameter('use_sim_time').value is True
    n_states, dt = 125, 0.004  # 0.5 s of 250 Hz states, the arms folding all the while
    sent = {}
    for k in range(n_states):
        msg = state(k, k * dt, FOLDED * k / (n_states - 1))
        sent[k] = msg
        h.feed(msg)
    expected_times = [round(0.04 * j, 9) for j in range(13)]  # 0, 40, ..., 480 ms
    h.spin_until(lambda: len(h.arrays) >= len(expected_times), 10.0, 'all marker arrays')
    assert h.viz.arrays_published == len(expected_times) == len(h.arrays)
    by_time = {round(time_of(s.header.stamp), 9): s for s in sent.values()}
    terrain_times = []
    for array in h.arrays:
        stamps = {(m.header.stamp.sec, m.header.stamp.nanosec) for m in array.markers}
        assert len(stamps) == 1
        t = round(time_of(array.markers[0].header.stamp), 9)
        assert all(m.header.frame_id == 'base_link' for m in array.markers[:13])
        assert all(m.header.frame_id == 'odom' for m in array.markers[13:])
        assert all(m.lifetime.sec == 0 and m.lifetime.nanosec == 0 for m in array.markers)
        assert not any(m.frame_locked for m in array.markers)
        assert all(m.action == Marker.ADD for m in array.markers)
        keys = [(m.ns, m.id) for m in array.markers]
        robot_keys = [('body', 0)] + [(ns, i) for ns in ('arm', 'rotor', 'wheel')
                                      for i in range(4)]
        assert keys[:13] == robot_keys
        assert len(array.markers) in (13, 14)
        if len(array.markers) == 14:
            assert keys[13] == ('terrain', 0)
            assert array.markers[13].type == Marker.TRIANGLE_LIST
            terrain_times.append(t)
        # The arms end at the rotor positions (odom) of the state this array shows.
        shown = by_time[t]
        p, o = shown.pose.position, shown.pose.orientation
        pose = Rotation.from_quat([o.x, o.y, o.z, o.w])
        for i in range(4):
            rp = shown.rotor_position[i]
            tip = np.array([p.x, p.y, p.z]) + pose.apply(arm_tip(array.markers[1 + i]))
            np.testing.assert_allclose(tip, [rp.x, rp.y, rp.z], atol=1e-9)
    assert [round(t, 9) for t in (time_of(a.markers[0].header.stamp) for a in h.arrays)] == \
        expected_times
    assert terrain_times == [0.0, 0.2, 0.4]


def test_terrain_mesh_matches_the_plant_terrain(harness):
    h = harness(terrain_extent=6.0)
    h.feed(state(0, 0.0, np.zeros(4)))
    h.spin_until(lambda: h.arrays, 10.0, 'the first marker array')
    terrain_marker = h.arrays[0].markers[-1]
    assert (terrain_marker.ns, terrain_marker.type) == ('terrain', Marker.TRIANGLE_LIST)
    assert len(terrain_marker.points) % 3 == 0 and len(terrain_marker.points) == len(
        terrain_marker.colors)
    terrain = Terrain(TerrainParams(**SLOPE))
    pts = np.array([[p.x, p.y, p.z] for p in terrain_marker.points])
    assert np.abs(pts[:, :2]).max() > 5.0
    for x, y, z in pts:
        assert z == pytest.approx(terrain.height(x, y), abs=1e-12)
    normals = markers.triangle_normals(pts, np.arange(len(pts)).reshape(-1, 3))
    slopes = np.degrees(np.arccos(normals[:, 2]))
    assert set(np.round(slopes, 9)) == {0.0, SLOPE['slope_deg']}


def test_bad_state_is_skipped_and_the_node_keeps_going(harness):
    h = harness()
    bad = state(0, 0.0, np.zeros(4))
    bad.pose.orientation.w = 3.0  # not a unit quaternion
    h.feed(bad)
    h.feed(state(1, 0.004, np.zeros(4), pins=[1.0, 1.0, 0.0, 0.0]))
    h.spin_until(lambda: h.arrays, 10.0, 'a marker array after the bad state')
    assert h.viz.rejected == 1 and h.viz.arrays_published == 1
    (array,) = h.arrays
    assert time_of(array.markers[0].header.stamp) == pytest.approx(0.004)
    style = markers.MarkerStyle()
    colors = [(m.color.r, m.color.g, m.color.b, m.color.a) for m in array.markers[5:9]]
    np.testing.assert_allclose(colors, [style.rotor_pin_engaged_color] * 2
                               + [style.rotor_unlocked_color] * 2, atol=1e-6)


@pytest.mark.parametrize('name,value', [('rate_hz', 0.0), ('slope_deg', 40.0),
                                        ('roughness_class', 'Z'), ('terrain_period', -1.0)])
def test_bad_parameter_raises_config_error_naming_it(name, value):
    with private_context() as context:
        with pytest.raises(ConfigError, match=name):
            VizNode(context=context, parameter_overrides=[Parameter(name, value=value)])


def test_oversized_terrain_mesh_is_a_config_error():
    with private_context() as context:
        with pytest.raises(ConfigError, match='terrain_resolution'):
            VizNode(context=context, parameter_overrides=[
                Parameter('roughness_class', value='A'), Parameter('terrain_extent', value=100.0),
                Parameter('terrain_resolution', value=0.05)])


def test_config_file_holds_the_built_in_defaults():
    path = os.path.join(os.path.dirname(__file__), '..', '..', '..', 'config', 'viz.yaml')
    with open(path) as f:
        values = yaml.safe_load(f)['viz']['ros__parameters']
    assert values == {p.name: p.default for p in VIZ_PARAMS}
