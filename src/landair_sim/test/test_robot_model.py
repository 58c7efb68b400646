"""The generated URDF and its forward kinematics (landair_sim.robot_model, pure).

The URDF is read with a standard XML parser; the tree is checked like a URDF loader does (one
root, every joint between known links, each link with one parent); the forward kinematics of the
published transforms put every rotor hub where landair_model.geometry puts it, folded, unfolded
and in between, so a viewer fed /tf draws the arms where the plant has them."""
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from landair_model import geometry
from landair_model.params import load_plant_params
from landair_sim.conversions import FOLD_JOINTS, STEER_JOINTS, WHEEL_JOINTS
from landair_sim.robot_model import (BASE_LINK, WheelAngles, quaternion_from_rpy,
                                     quaternion_multiply, robot_model)

PARAMS = load_plant_params(None)
MODEL = robot_model(PARAMS)


def _rotate(q, v):
    x, y, z, w = q
    m = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    return m @ np.asarray(v, float)


def _frames(positions):
    """{link: (position (3,), quaternion)} in base_link by chaining /tf and /tf_static."""
    edges = {child: (parent, xyz, q) for parent, child, xyz, q in
             MODEL.transforms(positions) + MODEL.transforms({}, fixed=True)}
    out = {BASE_LINK: (np.zeros(3), (0.0, 0.0, 0.0, 1.0))}

    def resolve(link):
        if link not in out:
            parent, xyz, q = edges[link]
            p_pos, p_q = resolve(parent)
            out[link] = (p_pos + _rotate(p_q, xyz), quaternion_multiply(p_q, q))
        return out[link]
    for link in edges:
        resolve(link)
    return out


def _positions(fold, wheels=(0.0,) * 4, steer=(0.0, 0.0)):
    pos = dict(zip(FOLD_JOINTS, fold))
    pos.update(zip(WHEEL_JOINTS, wheels))
    pos.update(zip(STEER_JOINTS, steer))
    return pos


def test_urdf_parses_with_four_arm_and_four_wheel_joints_and_one_tree():
    root = ET.fromstring(MODEL.urdf())
    assert root.tag == 'robot' and root.get('name') == 'landair'
    links = {link.get('name') for link in root.findall('link')}
    joints = {j.get('name'): j for j in root.findall('joint')}
    assert {f'arm_{a}_fold' for a in ('fl', 'fr', 'rl', 'rr')} <= set(joints)
    assert {f'wheel_{a}_spin' for a in ('fl', 'fr', 'rl', 'rr')} <= set(joints)
    assert all(joints[n].get('type') == 'revolute' for n in FOLD_JOINTS)
    assert all(joints[n].get('type') == 'continuous' for n in WHEEL_JOINTS)
    children = [j.find('child').get('link') for j in joints.values()]
    parents = {j.find('parent').get('link') for j in joints.values()}
    assert len(children) == len(set(children)), 'a link with two parents'
    assert set(children) | parents <= links
    assert links - set(children) == {BASE_LINK}, 'not a single tree rooted at base_link'
    # the staggered folding: the front arms tilt with the fold, the rear ones do not
    mimic = {n: float(joints[n].find('mimic').get('multiplier'))
             for n in joints if n.endswith('_tilt')}
    assert mimic['arm_fl_tilt'] > 0.0 and mimic['arm_fr_tilt'] > 0.0
    assert mimic['arm_rl_tilt'] == 0.0 and mimic['arm_rr_tilt'] == 0.0
    # the JointState names a viewer needs are the model's moving joints
    assert set(MODEL.moving_joints) == set(FOLD_JOINTS + WHEEL_JOINTS + STEER_JOINTS)


def test_tf_frames_are_the_urdf_links():
    links = {link.get('name') for link in ET.fromstring(MODEL.urdf()).findall('link')}
    moving = MODEL.transforms(_positions([0.0] * 4))
    fixed = MODEL.transforms({}, fixed=True)
    frames = {c for _, c, _, _ in moving + fixed} | {p for p, _, _, _ in moving + fixed}
    assert frames == links
    assert len(moving) + len(fixed) == len(MODEL.joints)


@pytest.mark.parametrize('fraction', [0.0, 0.37, 1.0])
def test_forward_kinematics_puts_the_rotors_where_the_model_does(fraction):
    fold = np.array(PARAMS.folded_angles) * fraction
    frames = _frames(_positions(fold))
    com = geometry.reference_com_chassis(PARAMS)
    expected = geometry.tip_positions_chassis(PARAMS, fold) - com
    for i, a in enumerate(('fl', 'fr', 'rl', 'rr')):
        pos, q = frames[f'rotor_{a}_link']
        assert np.allclose(pos, expected[i], atol=1e-9), a
        # the rotor disc's axis is the model's rotor axis
        axis = geometry._arm_frames(PARAMS, fold, None)[2][i]
        assert np.allclose(_rotate(q, (0, 0, 1)), axis, atol=1e-9), a


def test_wheels_sit_on_the_suspension_and_spin_about_their_axle():
    frames = _frames(_positions([0.0] * 4, wheels=(0.5, 0.0, 0.0, 0.0), steer=(0.2, 0.1)))
    attach = geometry.wheel_positions_body(PARAMS)
    for i, a in enumerate(('fl', 'fr', 'rl', 'rr')):
        pos, q = frames[f'wheel_{a}_link']
        assert np.allclose(pos[:2], attach[i][:2], atol=1e-9)
        assert pos[2] < attach[i][2]     # below its strut attachment
    _, q = frames['wheel_fl_link']
    # steered 0.2 rad about z, then turned 0.5 rad about its own y: the axle stays horizontal
    assert np.allclose(_rotate(q, (0, 1, 0)), (-math.sin(0.2), math.cos(0.2), 0.0), atol=1e-9)
    ref = quaternion_multiply(quaternion_from_rpy(0, 0, 0.2), quaternion_from_rpy(0, 0.5, 0))
    assert np.allclose(q, ref, atol=1e-12)


def test_a_missing_joint_position_is_named():
    pos = _positions([0.0] * 4)
    del pos['wheel_rr_spin']
    with pytest.raises(KeyError, match='wheel_rr_spin'):
        MODEL.transforms(pos)


def test_wheel_angles_integrate_the_speeds_and_ignore_a_repeated_step():
    w = WheelAngles()
    assert w.update(0, 0.0, (0.0, 1.0, 2.0, -2.0)) == (0.0, 0.0, 0.0, 0.0)
    assert w.update(1, 0.004, (2.0, 1.0, 2.0, -2.0)) == pytest.approx(
        (0.004, 0.004, 0.008, -0.008))
    assert w.update(1, 0.004, (9.0, 9.0, 9.0, 9.0)) == pytest.approx(
        (0.004, 0.004, 0.008, -0.008))
    # 5.7 rad/s for 1 s: 5.7 rad
    for k in range(2, 252):
        angles = w.update(k, k * 0.004, (5.7,) * 4)
    assert angles[0] == pytest.approx(0.004 + 0.5 * (2.0 + 5.7) * 0.004 + 5.7 * 0.996)
