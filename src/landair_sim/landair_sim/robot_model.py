"""The robot's kinematic description from the model parameters: a URDF and its forward kinematics
(pure, no rclpy; what robot_state_publisher does, for the plant to publish /tf and /tf_static).

``robot_model(params)`` builds a ``RobotModel`` (links and joints) from a
landair_model.params.PlantParams; ``RobotModel.urdf()`` is its URDF text (no xacro), published
latched on /robot_description; ``RobotModel.transforms(positions)`` gives, like
robot_state_publisher, one transform per joint from its parent link to its child link: the
moving joints for /tf (with the joint positions of /landair/joint_states), the fixed ones for
/tf_static.

The tree (frames FLU, lengths in m, angles in rad; geometry as landair_model.geometry):

- ``base_link``: the body frame of the plant (its pose in ``odom`` is the PlantState pose), at
  the centre of mass of the robot with the arms unfolded. ``chassis_link``: the centre of the
  body cuboid, fixed at ``-reference_com_chassis`` (folding shifts the true centre of mass by up
  to ~2 cm; that shift is not drawn).
- per arm a in fl, fr, rl, rr: revolute ``arm_<a>_fold`` (chassis_link -> arm_<a>_swing_link) at
  the arm's pivot, turned to the unfolded azimuth, axis +-z by the fold direction
  (geometry.FOLD_SIGN): its position is the JointState fold angle (0 unfolded); revolute
  ``arm_<a>_tilt`` (-> arm_<a>_link, axis -y: up) that mimics the fold with the servo's
  schedule (multiplier folded_tilt / folded_angle: 20 deg at the fold for the front arms, 0 for
  the rear ones, the staggered folding); fixed ``rotor_<a>_mount`` (-> rotor_<a>_link) at the
  arm tip, the rotor disc in its x-y plane.
- wheels: front ``wheel_<a>_steer`` (revolute about z, chassis_link -> wheel_<a>_steer_link; the
  Ackermann angle) then continuous ``wheel_<a>_spin`` (-> wheel_<a>_link, axis +y: a positive
  angle rolls forward); rear: ``wheel_<a>_spin`` straight from chassis_link. The wheel centres
  sit at the suspension attachment minus the strut at its static stroke (the suspension stroke
  is not a joint).

The lock pins (``arm_<a>_lock`` in the joint states, normalized travel) are not joints of the
URDF: a travel of 1 is not a length.
"""
import dataclasses
import math
import xml.etree.ElementTree as ET

from landair_model import geometry

ARMS = ('fl', 'fr', 'rl', 'rr')
# /tf every this many control steps by default (50 Hz at 250 Hz): a 15-transform TFMessage costs
# about 1.6 ms to build and serialize in rclpy, 40 % of a lockstep step if sent every step.
TF_EVERY = 5
ROBOT_NAME = 'landair'
BASE_LINK = 'base_link'
CHASSIS_LINK = 'chassis_link'
JOINT_TYPES = ('fixed', 'revolute', 'continuous')


@dataclasses.dataclass(frozen=True)
class Visual:
    """A link's shape: 'box' (size (3,) m) or 'cylinder' (radius, length m, axis z), placed at
    origin xyz (3,) m / rpy (3,) rad in the link frame; rgba (4,) 0..1."""
    shape: str
    dims: tuple
    xyz: tuple = (0.0, 0.0, 0.0)
    rpy: tuple = (0.0, 0.0, 0.0)
    rgba: tuple = (0.6, 0.6, 0.6, 1.0)


@dataclasses.dataclass(frozen=True)
class Joint:
    """One URDF joint. kind in JOINT_TYPES; xyz (3,) m and rpy (3,) rad: the child frame at zero
    position in the parent's; axis (3,) unit; lower/upper rad (revolute); mimic: (joint name,
    multiplier) or None."""
    name: str
    kind: str
    parent: str
    child: str
    xyz: tuple
    rpy: tuple = (0.0, 0.0, 0.0)
    axis: tuple = (0.0, 0.0, 1.0)
    lower: float = 0.0
    upper: float = 0.0
    mimic: tuple = None


@dataclasses.dataclass(frozen=True)
class RobotModel:
    """Links {name: Visual or None} and joints (tuple of Joint, every parent before its
    children). See the module docstring for the tree."""
    name: str
    links: dict
    joints: tuple

    @property
    def moving_joints(self):
        """Names of the joints that take a position (not fixed, not mimic): the JointState names
        a viewer needs."""
        return tuple(j.name for j in self.joints if j.kind != 'fixed' and j.mimic is None)

    def urdf(self):
        """The URDF XML text (str, UTF-8 declaration, no xacro)."""
        robot = ET.Element('robot', name=self.name)
        for name, visual in self.links.items():
            link = ET.SubElement(robot, 'link', name=name)
            if visual is None:
                continue
            vis = ET.SubElement(link, 'visual')
            ET.SubElement(vis, 'origin', xyz=_fmt(visual.xyz), rpy=_fmt(visual.rpy))
            geom = ET.SubElement(vis, 'geometry')
            if visual.shape == 'box':
                ET.SubElement(geom, 'box', size=_fmt(visual.dims))
            else:
                ET.SubElement(geom, 'cylinder', radius=_fmt(visual.dims[:1]),
                              length=_fmt(visual.dims[1:]))
            mat = ET.SubElement(vis, 'material', name=f'{name}_material')
            ET.SubElement(mat, 'color', rgba=_fmt(visual.rgba))
        for j in self.joints:
            joint = ET.SubElement(robot, 'joint', name=j.name, type=j.kind)
            ET.SubElement(joint, 'parent', link=j.parent)
            ET.SubElement(joint, 'child', link=j.child)
            ET.SubElement(joint, 'origin', xyz=_fmt(j.xyz), rpy=_fmt(j.rpy))
            if j.kind != 'fixed':
                ET.SubElement(joint, 'axis', xyz=_fmt(j.axis))
            if j.kind == 'revolute':
                ET.SubElement(joint, 'limit', lower=_fmt((j.lower,)), upper=_fmt((j.upper,)),
                              effort='100', velocity='10')
            if j.mimic is not None:
                ET.SubElement(joint, 'mimic', joint=j.mimic[0], multiplier=_fmt(j.mimic[1:]),
                              offset='0')
        ET.indent(robot)
        return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding='unicode') + '\n'

    def transforms(self, positions, fixed=False):
        """[(parent, child, (x, y, z) m, (x, y, z, w) quaternion)] of the joints, one per joint,
        parent -> child as robot_state_publisher publishes them.

        fixed=False: the moving joints (revolute, continuous, mimic included) with
        ``positions`` {joint name: rad}: every moving, non-mimic joint must be given (KeyError
        naming it otherwise); a mimic joint takes multiplier x its master's position.
        fixed=True: the fixed joints (positions unused)."""
        out = []
        for j in self.joints:
            if (j.kind == 'fixed') != fixed:
                continue
            q_origin = quaternion_from_rpy(*j.rpy)
            if j.kind == 'fixed':
                out.append((j.parent, j.child, tuple(j.xyz), q_origin))
                continue
            if j.mimic is not None:
                angle = positions[j.mimic[0]] * j.mimic[1]
            else:
                try:
                    angle = positions[j.name]
                except KeyError:
                    raise KeyError(f'no position for joint {j.name!r}') from None
            out.append((j.parent, j.child, tuple(j.xyz),
                        quaternion_multiply(q_origin, quaternion_about(j.axis, angle))))
        return out


def _fmt(values):
    return ' '.join(f'{float(v):.9g}' for v in values)


def quaternion_from_rpy(roll, pitch, yaw):
    """(x, y, z, w) of URDF's rpy: fixed axes x, y, z in that order (R = Rz(yaw) Ry(pitch)
    Rx(roll))."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy)


def quaternion_about(axis, angle):
    """(x, y, z, w) of a rotation by angle rad about the unit axis (3,); NaN for an infinite
    angle (as for a NaN one: a view shows no pose instead of the publisher raising)."""
    if math.isinf(angle):
        angle = math.nan
    s = math.sin(angle / 2)
    return (axis[0] * s, axis[1] * s, axis[2] * s, math.cos(angle / 2))


def quaternion_multiply(a, b):
    """Hamilton product a * b of (x, y, z, w) quaternions (b applied first)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz)


def static_strokes(params):
    """(4,) m, suspension strokes at rest, unfolded, on flat ground (as
    geometry.static_ride_height computes them)."""
    sp = params.suspension
    loads = geometry.static_wheel_loads(params)
    return tuple(min(max((f - sp.unsprung_mass * params.gravity) / sp.stiffness, 0.0),
                     sp.stroke_max) for f in loads)


def robot_model(params):
    """RobotModel of PlantParams ``params`` (see the module docstring)."""
    com = geometry.reference_com_chassis(params)
    body, arms, ch = params.body, params.arms, params.chassis
    links = {BASE_LINK: None,
             CHASSIS_LINK: Visual('box', (body.length, body.width, body.height),
                                  rgba=(0.25, 0.3, 0.35, 1.0))}
    joints = [Joint('base_to_chassis', 'fixed', BASE_LINK, CHASSIS_LINK,
                    tuple(-float(c) for c in com))]
    length = geometry.arm_length(params)
    azimuths = geometry.unfolded_azimuths(params)
    pivots = geometry.pivot_positions_chassis(params)
    folded, tilts = params.folded_angles, params.folded_tilts
    for i, a in enumerate(ARMS):
        sign = geometry.FOLD_SIGN[i]
        swing, arm, rotor = f'arm_{a}_swing_link', f'arm_{a}_link', f'rotor_{a}_link'
        links[swing] = None
        links[arm] = Visual('box', (length, arms.section_width, arms.section_height),
                            xyz=(length / 2, 0.0, 0.0), rgba=(0.85, 0.45, 0.1, 1.0))
        links[rotor] = Visual('cylinder', (params.rotors.radius, 0.01),
                              rgba=(0.2, 0.2, 0.2, 0.5))
        joints.append(Joint(f'arm_{a}_fold', 'revolute', CHASSIS_LINK, swing,
                            tuple(float(v) for v in pivots[i]), (0.0, 0.0, float(azimuths[i])),
                            (0.0, 0.0, sign), 0.0, float(folded[i])))
        ratio = float(tilts[i]) / float(folded[i]) if folded[i] else 0.0
        joints.append(Joint(f'arm_{a}_tilt', 'revolute', swing, arm, (0.0, 0.0, 0.0),
                            axis=(0.0, -1.0, 0.0), lower=params.servos.tilt_min,
                            upper=params.servos.tilt_max, mimic=(f'arm_{a}_fold', ratio)))
        joints.append(Joint(f'rotor_{a}_mount', 'fixed', arm, rotor, (length, 0.0, 0.0)))
    attach = geometry.wheel_attach_chassis(params)
    strokes = static_strokes(params)
    wheel = Visual('cylinder', (ch.wheel_radius, 0.06), rpy=(math.pi / 2, 0.0, 0.0),
                   rgba=(0.1, 0.1, 0.1, 1.0))
    for i, a in enumerate(ARMS):
        centre = (float(attach[i][0]), float(attach[i][1]),
                  float(attach[i][2]) - (params.suspension.strut_length - strokes[i]))
        link = f'wheel_{a}_link'
        links[link] = wheel
        parent, xyz = CHASSIS_LINK, centre
        if i < 2:      # front wheels steer
            parent, xyz = f'wheel_{a}_steer_link', (0.0, 0.0, 0.0)
            links[parent] = None
            joints.append(Joint(f'wheel_{a}_steer', 'revolute', CHASSIS_LINK, parent, centre,
                                lower=-ch.max_steering_angle, upper=ch.max_steering_angle))
        joints.append(Joint(f'wheel_{a}_spin', 'continuous', parent, link, xyz,
                            axis=(0.0, 1.0, 0.0)))
    return RobotModel(ROBOT_NAME, links, tuple(joints))


class WheelAngles:
    """Integrated wheel spin angles (4,) rad from the plant's wheel speeds (rad/s), trapezoidal
    over each control step: the JointState positions of the ``wheel_<a>_spin`` joints, so a
    URDF view turns the wheels. Fed every plant output once, in step order (a repeated step is
    ignored); reads nothing back into the physics."""

    def __init__(self):
        self.angles = (0.0, 0.0, 0.0, 0.0)
        self._last = None      # (step, t s, speeds) of the last output

    def update(self, step, t, speeds):
        """Angles (4,) rad after the output of ``step`` at time ``t`` s with wheel ``speeds``
        (4,) rad/s."""
        speeds = tuple(float(w) for w in speeds)
        if self._last is not None:
            step0, t0, w0 = self._last
            if step == step0:
                return self.angles
            dt = t - t0
            self.angles = tuple(a + 0.5 * (p + c) * dt for a, p, c in zip(self.angles, w0,
                                                                          speeds))
        self._last = (step, t, speeds)
        return self.angles
