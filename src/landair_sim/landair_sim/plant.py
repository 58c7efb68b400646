"""The coupled land-air plant (SPEC section 2): one deterministic model integrated at a fixed
physics step, sub-stepped inside one control period. Pure: no rclpy.

State (SI, world ENU, body FLU): centre-of-mass position p (3,) and velocity v (3,) in the world,
attitude quaternion q = [x, y, z, w] (body to world, renormalised every step), body angular
velocity w (3,); per rotor its speed Omega (4,); per corner the suspension stroke s and rate,
the wheel spin omega and the tire carcass deflections (longitudinal u, lateral v, see
landair_model.tires); the actual steering angle; the wheel-speed loop integrator; per arm the fold
angle and rate, the tilt angle and rate (dual-axis servo) and the lock-pin travel.

Model (every parameter in landair_model.params, units there; the forces are computed by the
modules of landair_sim.forces, which the physics step calls: rotors, chassis, suspension,
contact, arms, rigid_body, with the laws of landair_model.aero and landair_model.tires):

- Rigid body: Newton-Euler of the whole robot about its centre of mass, with the inertia tensor and
  the centre of mass of the current arm configuration (landair_model.geometry). While the arms
  move, the rotor positions and axes and the centre of mass follow them every control period;
  the inertia tensor once an arm moved by GEOMETRY_TOLERANCE = 0.01 rad (every ~7 ms at the
  1.5 rad/s servo rate) and exactly when the arms come to rest. The arms' relative angular
  momentum about their pivots is neglected in the Euler equation.
- Unsprung masses (quarter car per corner): each wheel (mass m_u) slides along its strut (body
  z through the attachment point); the strut pushes body and wheel apart with k s + c s' (plus
  stiff end stops at s = 0, full extension, and s = stroke_max). Generalised coordinates: centre
  of mass translation, body rotation and the four strokes; the mass matrix is
  [[m I, 0, m_u z], [0, I, m_u c_i], [m_u z^T, m_u c_i^T, m_u]] with c_i = r_i x z, and the
  strokes are eliminated exactly (a constant 4x4 block in body axes, inverted when the geometry
  is refreshed), with the Coriolis terms of the stroke motion. So along the struts the body
  carries the sprung mass, across them the whole mass, and the suspension forces are internal.
  The inertia and centre of mass take the wheels at full extension (the strokes move the centre
  of mass by < 5 mm). The tire is a spring-damper between wheel and terrain along the terrain
  normal, normal force k_t delta + c_t delta' >= 0, zero when the wheel is off the ground; the
  whole tire force acts at the contact point (the wheel centre's foot on the terrain), its
  component along the strut also on the stroke.
  A wheel is in contact (wheel_contact) while its tire normal force is positive.
- Body contact: the eight corners of the body box (params.body length x width x height about
  the chassis origin) and the four rotor hubs are penalty contact points against the terrain
  height field: penetration along the local terrain normal, normal force k pen - c v_n >= 0
  (params.contact), regularized Coulomb friction -mu fn v_t / sqrt(|v_t|^2 + eps^2) with mu =
  contact.friction_factor * terrain friction and eps = max(contact.friction_speed, mu fn dt /
  m_lim) (m_lim: a lower bound of the body's effective mass at any contact point, so the
  viscous slope of the friction stays inside the explicit step's stability limit; at rest on
  a slope the regularization lets the body creep at ~eps tan(slope) / mu). The forces act on
  the rigid body (also for a hub on an unlocked arm; the arm's own joint does not feel them).
  Cost: one bounding-box test of all twelve points against the terrain's bounding planes
  (Terrain.bounding_planes) per step; the points are checked one by one only when the box
  reaches below a plane, so flight and driving upright pay a few float operations.
- Rotors: T = c_T Omega^2 * ground-effect ratio (landair_model.aero, per rotor from its own height
  above the terrain below it and the horizontal speed), Q = c_Q Omega^2, first-order lag to the
  command limited by the motor torque (|Q + J_r Omega'| <= motor_torque_max), reaction torque
  -dir (Q + J_r Omega') n on the body, gyroscopic torque -w x sum(J_r dir Omega n).
- Aero: linear damping -D v in body axes and -D_rot w, quadratic drag -1/2 rho c_w A |v| v.
- Chassis: Ackermann front steering (rate-limited bicycle angle), rear-wheel drive torque split
  equally (open differential), fading to zero at drive_no_load_speed; wheel-speed mode: a PI loop
  on the mean rear wheel speed; brakes on all four wheels as a stiction model (a braked wheel that
  can be held within one step is held exactly, so a parked car does not creep); rolling resistance
  -c_rr F_N r tanh(omega r / v_eps) on each wheel. Magic-formula tires (landair_model.tires).
- Arms: fold about a vertical axis and tilt about the horizontal axis across the arm, each driven
  by the servo's velocity loop within +-torque_max and +-rate_max, with end stops. The tilt target
  follows the fold angle (staggered folding). Thrust acts on the tilt axis with lever L (an
  unlocked arm with a spinning rotor is pushed up when T L exceeds the servo torque plus the arm's
  weight moment); drag torque and apparent gravity act too. A lock pin whose travel exceeds
  pin_block_travel makes the arm rigid. The pin moves at 1 / pin_stroke_time; it passes the block
  travel only if the arm is within lock_tolerance of a lock position (unfolded, or folded with its
  folded tilt; the pin's chamfer then centres the arm exactly), otherwise it stalls there.

Integrator: semi-implicit (symplectic) Euler at dt_physics: forces from the state at step n,
velocities to n+1, then positions and deflections from the new velocities (the tire deflections
use the contact-point velocities recomputed with the new body and wheel velocities). It costs one
force evaluation per step (RK4 would cost four, and the speed target allows one), is symplectic
(bounded energy error for the undamped springs, see the energy test) and is stable for w dt < 2;
the stiffest mode, a wheel on tire spring + suspension + end stop, has w = sqrt((k_t + k_s +
k_stop) / m_u) = 298 rad/s, so w dt = 0.30 at 1 kHz (margin 6.7). The constructor refuses a
physics rate with w dt > 1. The rotor lag uses the exact discrete first-order response.

Determinism: plain float arithmetic in a fixed order, no clocks, no hashing-dependent iteration.
"""
import dataclasses
import math

import numpy as np

from landair_model import aero, geometry
from landair_model.commands import (DRIVE_TORQUE, DRIVE_WHEEL_SPEED, FOLD_SLACK,  # noqa: F401
                                    ActuatorInput, Disturbance, ServoInput)
from landair_model.params import PlantParams
from landair_model.terrain import Terrain
from landair_sim import forces

# rad, arm motion after which the arm-dependent geometry is recomputed (see _refresh_geometry)
GEOMETRY_TOLERANCE = 0.01
# rad, largest tilt of body z from the terrain normal that counts as upright: beyond the
# static tipping angles on the wheels (atan(half track / ride height) ~ 33 deg sideways,
# ~ 43 deg over the front axle) a robot cannot come back onto its wheels by itself
UPRIGHT_TILT = math.radians(45.0)


def _vec(value, n, name, dtype=float):
    """Validated (n,) numpy array (used outside the hot path)."""
    try:
        arr = np.asarray(value, dtype=dtype)
    except (TypeError, ValueError) as exc:
        raise ValueError(f'{name} must be a sequence of {n} numbers, got {value!r}') from exc
    if arr.shape != (n,):
        raise ValueError(f'{name} must have shape ({n},), got shape {arr.shape}')
    if dtype is float and not np.all(np.isfinite(arr)):
        raise ValueError(f'{name} must be finite, got {value!r}')
    return arr


def _floats(value, n, name):
    """list of n finite floats from a list, tuple or (n,) array; ValueError naming the field."""
    t = type(value)
    if (t is tuple or t is list) and len(value) == n:
        # fast path (every control step): n plain finite floats
        for f in value:
            if type(f) is not float or f - f != 0.0:
                break
        else:
            return list(value)
    return _floats_checked(value, n, name)


def _floats_checked(value, n, name):
    if isinstance(value, np.ndarray):
        if value.shape != (n,):
            raise ValueError(f'{name} must have shape ({n},), got shape {value.shape}')
        items = value.tolist()
    elif isinstance(value, (list, tuple)):
        if len(value) != n:
            raise ValueError(f'{name} must have shape ({n},), got length {len(value)}')
        items = value
    else:
        raise ValueError(f'{name} must be a sequence of {n} numbers, got {value!r}')
    out = []
    for item in items:
        if isinstance(item, float):
            f = item
        elif isinstance(item, (int, np.number)) and not isinstance(item, (bool, np.bool_)):
            f = float(item)
        else:
            raise ValueError(f'{name} must hold {n} numbers, got {value!r}')
        if f - f != 0.0:
            raise ValueError(f'{name} must be finite, got {value!r}')
        out.append(f)
    return out


def _scalar(value, name):
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
        raise ValueError(f'{name} must be a number, got {value!r}')
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f'{name} must be finite, got {value!r}')
    return v


def _in_range(value, lo, hi, name, unit):
    if not lo <= value <= hi:
        raise ValueError(f'{name} = {value!r} outside allowed range [{lo}, {hi}] {unit}')


def _bounded(value, lo, hi, name, unit):
    """value as a finite float in [lo, hi]; ValueError naming the field otherwise. A plain
    finite float in range passes without a further call (x - x is 0 only for finite x): this
    runs for every input of every control step."""
    if type(value) is not float or value - value != 0.0:
        value = _scalar(value, name)
    if not lo <= value <= hi:
        _in_range(value, lo, hi, name, unit)
    return value


def random_disturbance(rng, magnitude):
    """(3,) N, a force of the given magnitude (N >= 0) in a direction uniform on the sphere."""
    if not isinstance(rng, np.random.Generator):
        raise ValueError('rng must be a numpy.random.Generator')
    mag = _scalar(magnitude, 'magnitude')
    _in_range(mag, 0.0, math.inf, 'magnitude', 'N')
    while True:
        d = rng.standard_normal(3)
        norm = float(np.linalg.norm(d))
        if norm > 1e-9:
            return mag * d / norm


@dataclasses.dataclass(slots=True)
class PlantOutput:
    """Plant state at one instant; names mirror landair_msgs/PlantState.msg where they exist.

    t s; step int; position (3,) m (centre of mass, world); quaternion (4,) xyzw body->world;
    velocity_body (3,) m/s; angular_velocity_body (3,) rad/s; velocity_world (3,) m/s;
    specific_force (3,) m/s^2 body (accelerometer); per arm (4,): arm_fold_angle rad,
    arm_fold_rate rad/s, arm_servo_torque N m (fold axis), lock_pin 1; per rotor (4,):
    rotor_speed rad/s, rotor_thrust N, rotor_height m, ground_effect_ratio 1; rotor_position
    (4,3) m world; per wheel (4,): wheel_speed rad/s, suspension_stroke m, suspension_rate m/s,
    tire_normal_force N, wheel_contact bool; steering_angle rad; front_wheel_steer (2,) rad;
    height_above_ground m; terrain_height m; terrain_normal (3,); span m; projected_area m^2;
    total_mass kg; disturbance_force (3,) N world; disturbance_torque (3,) N m body; roll, pitch,
    yaw rad (ZYX Euler, output only); pin_engaged, pin_retracted, fold_saturated (4,) bool; extra:
    arm_tilt_angle, arm_tilt_rate, arm_tilt_servo_torque (4,), wheel_position (4,3) m world
    (wheel centres); body_contact bool (a body box corner or a rotor hub presses on the
    terrain), body_contact_force N (magnitude of the total body/hub contact force, normal and
    friction); tilt rad (angle between body z and the terrain normal under the CoM, 0..pi);
    upright bool (tilt < UPRIGHT_TILT). Body contact and the tire forces are those of the last
    physics step.
    """
    t: float
    step: int
    position: np.ndarray
    quaternion: np.ndarray
    velocity_body: np.ndarray
    angular_velocity_body: np.ndarray
    velocity_world: np.ndarray
    specific_force: np.ndarray
    arm_fold_angle: np.ndarray
    arm_fold_rate: np.ndarray
    arm_servo_torque: np.ndarray
    lock_pin: np.ndarray
    rotor_speed: np.ndarray
    rotor_thrust: np.ndarray
    rotor_height: np.ndarray
    ground_effect_ratio: np.ndarray
    rotor_position: np.ndarray
    wheel_speed: np.ndarray
    steering_angle: float
    front_wheel_steer: np.ndarray
    suspension_stroke: np.ndarray
    suspension_rate: np.ndarray
    tire_normal_force: np.ndarray
    wheel_contact: np.ndarray
    height_above_ground: float
    terrain_height: float
    terrain_normal: np.ndarray
    span: float
    projected_area: float
    total_mass: float
    disturbance_force: np.ndarray
    disturbance_torque: np.ndarray
    roll: float
    pitch: float
    yaw: float
    pin_engaged: np.ndarray
    pin_retracted: np.ndarray
    fold_saturated: np.ndarray
    arm_tilt_angle: np.ndarray
    arm_tilt_rate: np.ndarray
    arm_tilt_servo_torque: np.ndarray
    wheel_position: np.ndarray
    body_contact: bool
    body_contact_force: float
    tilt: float
    upright: bool


def _quat_from_matrix(m):
    """[x, y, z, w] of a rotation matrix (3,3) (Shepperd's method)."""
    tr = m[0][0] + m[1][1] + m[2][2]
    if tr > 0.0:
        s = math.sqrt(tr + 1.0) * 2.0
        q = [(m[2][1] - m[1][2]) / s, (m[0][2] - m[2][0]) / s, (m[1][0] - m[0][1]) / s, 0.25 * s]
    elif m[0][0] > m[1][1] and m[0][0] > m[2][2]:
        s = math.sqrt(1.0 + m[0][0] - m[1][1] - m[2][2]) * 2.0
        q = [0.25 * s, (m[0][1] + m[1][0]) / s, (m[0][2] + m[2][0]) / s, (m[2][1] - m[1][2]) / s]
    elif m[1][1] > m[2][2]:
        s = math.sqrt(1.0 + m[1][1] - m[0][0] - m[2][2]) * 2.0
        q = [(m[0][1] + m[1][0]) / s, 0.25 * s, (m[1][2] + m[2][1]) / s, (m[0][2] - m[2][0]) / s]
    else:
        s = math.sqrt(1.0 + m[2][2] - m[0][0] - m[1][1]) * 2.0
        q = [(m[0][2] + m[2][0]) / s, (m[1][2] + m[2][1]) / s, 0.25 * s, (m[1][0] - m[0][1]) / s]
    n = math.sqrt(sum(c * c for c in q))
    return [c / n for c in q]


def _rot(q):
    """Rotation matrix (list of rows) of q = [x, y, z, w]."""
    x, y, z, w = q
    return [[1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w)],
            [2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w)],
            [2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y)]]


def _rotate_body(q, ax, ay):
    """q [x, y, z, w] turned by the small rotation vector (ax, ay, 0) rad in body axes."""
    th = math.hypot(ax, ay)
    if th > 0.0:
        k = math.sin(0.5 * th) / th
        dx, dy, dz, dw = ax * k, ay * k, 0.0, math.cos(0.5 * th)
    else:
        return list(q)
    qx, qy, qz, qw = q
    return [qw * dx + qx * dw + qy * dz - qz * dy,
            qw * dy - qx * dz + qy * dw + qz * dx,
            qw * dz + qx * dy - qy * dx + qz * dw,
            qw * dw - qx * dx - qy * dy - qz * dz]


def _newton(residual, n, feasible=None, tol=1e-10, iterations=25):
    """Solve residual(x) = 0 (x, residual: n floats) from x = 0 by Newton's method with a
    forward-difference Jacobian and step halving (the contacts are piecewise smooth).
    Returns (x (n,), converged): converged when max |residual| < tol, or < 1e-6 where no step
    reduces it any more (round-off floor); feasible(x) False stops the iteration."""
    x = np.zeros(n)
    f = np.array(residual(x.tolist()))
    for _ in range(iterations):
        norm = np.abs(f).max()
        if norm < tol:
            return x, True
        jac = np.empty((n, n))
        for j in range(n):
            xj = x.copy()
            xj[j] += 1e-7
            jac[:, j] = (np.array(residual(xj.tolist())) - f) / 1e-7
        try:
            step = np.linalg.solve(jac, -f)
        except np.linalg.LinAlgError:
            return x, bool(norm < 1e-6)
        for _ in range(12):
            f_new = np.array(residual((x + step).tolist()))
            if np.abs(f_new).max() < norm:
                break
            step = 0.5 * step
        else:
            return x, bool(norm < 1e-6)       # at the round-off floor, or stuck
        x, f = x + step, f_new
        if feasible is not None and not feasible(x):
            return x, False
    return x, bool(np.abs(f).max() < 1e-6)


def _point_mass_bound(mass, inertia, points):
    """kg, a lower bound of the effective mass of the rigid body at any of the points in any
    direction, 1 / (1/m + r_max^2 / lambda_min(I)), with lambda_min bounded from below by
    Gershgorin's circles (eigenvalues by numpy only if that bound is not positive)."""
    (i00, i01, i02), (i10, i11, i12), (i20, i21, i22) = inertia
    lam = min(i00 - (abs(i01) + abs(i02)), i11 - (abs(i10) + abs(i12)),
              i22 - (abs(i20) + abs(i21)))
    if lam <= 0.0:
        lam = float(np.linalg.eigvalsh(np.array(inertia))[0])
    r2 = 0.0
    for x, y, z in points:
        d = x * x + y * y + z * z
        if d > r2:
            r2 = d
    return 1.0 / (1.0 / mass + r2 / lam)


class Plant:
    """The coupled plant. See the module docstring for the model and the integrator."""

    def __init__(self, params, terrain, physics_rate_hz=1000.0, control_rate_hz=250.0):
        if not isinstance(params, PlantParams):
            raise ValueError('params must be a landair_model.params.PlantParams')
        if not isinstance(terrain, Terrain):
            raise ValueError('terrain must be a landair_model.terrain.Terrain')
        fp = _scalar(physics_rate_hz, 'physics_rate_hz')
        fc = _scalar(control_rate_hz, 'control_rate_hz')
        if not (fp > 0.0 and fc > 0.0):
            raise ValueError(f'physics_rate_hz = {fp} and control_rate_hz = {fc} must be > 0')
        ratio = fp / fc
        n = int(round(ratio))
        if n < 1 or abs(ratio - n) > 1e-9 * ratio:
            raise ValueError(f'physics_rate_hz = {fp} Hz must be an integer multiple of '
                             f'control_rate_hz = {fc} Hz (ratio {ratio})')
        self.params = params
        self.terrain = terrain
        self.physics_rate_hz = fp
        self.control_rate_hz = fc
        self.substeps = n
        self.dt_control = 1.0 / fc
        self.dt_physics = self.dt_control / n
        sp = params.suspension
        stiff = math.sqrt((params.tires.vertical_stiffness + sp.stiffness + sp.stop_stiffness)
                          / sp.unsprung_mass)
        if stiff * self.dt_physics > 1.0:
            raise ValueError(
                f'physics_rate_hz = {fp} Hz is too low for the stiffest mode (wheel on tire, '
                f'suspension and stop springs, {stiff:.0f} rad/s): need omega*dt <= 1, i.e. '
                f'physics_rate_hz >= {stiff:.0f}')
        self._setup_constants()
        # body contact: spring and damper on the smallest effective point mass (both arm
        # configurations) must also be resolved by the explicit step
        cp = params.contact
        for arms in ((0.0,) * 4, params.folded_angles):
            cfg = geometry.arm_configuration(params, np.array(arms))
            pts = [tuple(np.array(c) - cfg.com) for c in self._corners]
            pts += [tuple(r) for r in cfg.rotor_positions]
            m_lim = _point_mass_bound(params.mass, cfg.inertia.tolist(), pts)
            w_b = math.sqrt(cp.stiffness / m_lim)
            if w_b * self.dt_physics > 1.0 or cp.damping * self.dt_physics / m_lim > 1.0:
                raise ValueError(
                    f'physics_rate_hz = {fp} Hz is too low for the body contact (contact.'
                    f'stiffness = {cp.stiffness} N/m, contact.damping = {cp.damping} N s/m on '
                    f'{m_lim:.2f} kg): need sqrt(k/m)*dt <= 1 and c*dt/m <= 1, i.e. '
                    f'physics_rate_hz >= {max(w_b, cp.damping / m_lim):.0f}')
        self.reset()

    # ------------------------------------------------------------------ set-up
    def _setup_constants(self):
        p = self.params
        self._m = p.mass
        self._ms = p.sprung_mass
        self._mu = p.suspension.unsprung_mass
        self._g = p.gravity
        self._folded = list(p.folded_angles)
        self._folded_tilt = list(p.folded_tilts)
        self._L = geometry.arm_length(p)
        self._J_arm = geometry.arm_inertia_about_pivot(p)
        self._psi0 = [float(a) for a in geometry.unfolded_azimuths(p)]
        self._v_i = p.hover_induced_velocity
        self._spin = list(p.rotors.spin_direction)
        ch, ae = p.chassis, p.aero
        self._input_limits = (p.rotors.max_speed, ch.drive_torque_max, ch.drive_no_load_speed,
                              ch.max_steering_angle)
        # the force modules (landair_sim.forces), each with its constants
        dt = self.dt_physics
        self._ground = forces.ground.Ground(self.terrain)
        self._rotors = forces.rotors.Rotors(p.rotors, dt, self._ground)
        self._chassis = forces.chassis.Chassis(p, dt)
        self._cars = forces.suspension.QuarterCars(p, dt, self._ground)
        self._body_contact_model = forces.contact.BodyContact(p.contact, self._ground)
        # per arm: index, folded angle and tilt, fold sign, unfolded azimuth, -spin direction
        self._arms = forces.arms.Arms(p, self._L, self._J_arm, zip(
            range(4), self._folded, self._folded_tilt, geometry.FOLD_SIGN, self._psi0,
            [-sgn for sgn in self._spin]))
        # what _integrate reads besides the modules: physics step, gravity, linear and
        # quadratic aerodynamic drag, 1 / v_i^2 for the ground effect's speed term
        self._ic = (dt, self._g, (ae.linear_drag_xy, ae.linear_drag_z, ae.rotational_damping,
                                  0.5 * ae.air_density * ae.drag_coefficient * ae.frontal_area),
                    1.0 / (self._v_i * self._v_i), ch.brake_torque_max)
        # per rotor for _refresh_geometry: -spin direction, J_r * spin direction
        self._spin_jr = tuple((-sgn, p.rotors.rotor_inertia * sgn) for sgn in self._spin)
        self._setup_mass_constants()

    def _setup_mass_constants(self):
        """Arm-independent parts of the geometry: body box corners, pivots, strut attachment
        points, the fixed first and second mass moments, the own inertias of body and arms."""
        p = self.params
        # body box corners in the chassis frame (footprint length x width, body height)
        hx, hy, hz = p.body.length / 2.0, p.body.width / 2.0, p.body.height / 2.0
        self._box_half = (hx, hy, hz)
        self._corners = [(sx * hx, sy * hy, sz * hz)
                         for sx in (1.0, -1.0) for sy in (1.0, -1.0) for sz in (1.0, -1.0)]
        # arm-independent mass moment (chassis frame): body cuboid at the origin, unsprung
        # masses at the wheel centres with the struts fully extended
        self._pivots = geometry.pivot_positions_chassis(p).tolist()
        self._attach = geometry.wheel_attach_chassis(p).tolist()
        mu = p.suspension.unsprung_mass
        strut = p.suspension.strut_length
        wheels = [(a[0], a[1], a[2] - strut) for a in self._attach]
        # and the body core (chassis + battery) body.core_com_z above the chassis origin
        core, cz0 = p.body_core_mass, p.body.core_com_z
        self._fixed_moment = tuple(mu * sum(w[k] for w in wheels) + (core * cz0 if k == 2 else 0.0)
                                   for k in range(3))
        # ... and its second moment sum(m p p^T), plus the body cuboid's own inertia (diagonal),
        # for the inertia tensor in floats (same sums as geometry.inertia_tensor)
        self._fixed_second = [[mu * sum(w[r] * w[c] for w in wheels)
                               + (core * cz0 * cz0 if r == c == 2 else 0.0) for c in range(3)]
                              for r in range(3)]
        mb = p.body_core_mass + p.body.flight_electronics_mass
        lx, ly, lz = p.body.length, p.body.width, p.body.height
        self._body_local = (mb / 12.0 * (ly * ly + lz * lz), mb / 12.0 * (lx * lx + lz * lz),
                            mb / 12.0 * (lx * lx + ly * ly))
        # arm cuboid's own principal inertia along (arm, across, rotor axis)
        ma, L = p.arms.arm_mass, self._L
        sw, sh = p.arms.section_width, p.arms.section_height
        self._arm_local = (ma / 12.0 * (sw * sw + sh * sh), ma / 12.0 * (L * L + sh * sh),
                           ma / 12.0 * (L * L + sw * sw))

    def _refresh_geometry(self, force=False):
        """Bring the arm-dependent geometry up to date after the arms moved.

        Kinematics (rotor hubs and axes, strut attachment points relative to the centre of mass,
        span, projected area) are recomputed whenever an arm moved, so every output is
        consistent with its own arm angles. The inertia tensor and the mass-matrix block are
        recomputed once an arm moved by GEOMETRY_TOLERANCE since their last refresh, or when the
        arms have come to rest (a locked configuration is exact). All in plain floats (the
        inertia as geometry.inertia_tensor computes it, to float rounding) except the 4x4
        inverse.
        """
        if not (self._arms_dirty or force):
            return
        self._arms_dirty = False
        tips, axes, frames, com = self._arm_kinematics()
        c0, c1, c2 = com
        self._rp = rp = [[tx - c0, ty - c1, tz - c2] for tx, ty, tz in tips]
        self._ra = axes
        # per rotor for _integrate: hub, axis, -spin direction, J_r * spin direction
        self._rotor_geo = tuple((*r, *n, *sj) for r, n, sj in zip(rp, axes, self._spin_jr))
        self._wa = [[ax - c0, ay - c1, az - c2] for ax, ay, az in self._attach]
        # per wheel for _integrate: attachment point, index
        self._wheel_idx = tuple(zip(self._wa, range(4)))
        # body contact points relative to the CoM: the body box corners and the rotor hubs,
        # and their bounding box (centre, half extents) for the quick all-clear test
        # (the points themselves are listed only when needed: _contact_points)
        self._com = com
        self._cpts = None
        self._cbox = self._contact_box(rp, com)
        self._span, self._area = self._footprint(tips)
        if not self._inertia_due(force):
            return
        self._I = inertia = self._inertia(frames, axes, com)
        self._m_lim = _point_mass_bound(self._m, inertia, self._contact_points())
        self._Kinv = self._stroke_block_inverse(inertia)

    def _arm_kinematics(self):
        """(tips, axes, frames, com) of the current arm angles in the chassis frame: rotor hubs
        (4,3) m, rotor axes (4,3), per arm (d_x, d_y, d_z, lat_x, lat_y) (the arm direction and
        the horizontal direction across it), the centre of mass (3,) m."""
        p = self.params
        phi, beta = self._phi, self._beta
        L, m = self._L, self._m
        ma, mt = p.arms.arm_mass, p.arms.tip_mass
        w_arm, lev = ma + mt, 0.5 * ma + mt
        cx, cy, cz = self._fixed_moment
        cos, sin = math.cos, math.sin
        tips, axes, frames = [], [], []
        for i in range(4):
            px_, py_, pz_ = self._pivots[i]
            psi = self._psi0[i] + geometry.FOLD_SIGN[i] * phi[i]
            cp, sp_, cb, sb = cos(psi), sin(psi), cos(beta[i]), sin(beta[i])
            dx, dy, dz = cb * cp, cb * sp_, sb
            tips.append((px_ + L * dx, py_ + L * dy, pz_ + L * dz))
            axes.append([-sb * cp, -sb * sp_, cb])
            frames.append((dx, dy, dz, -sp_, cp))
            cx += w_arm * px_ + lev * L * dx
            cy += w_arm * py_ + lev * L * dy
            cz += w_arm * pz_ + lev * L * dz
        return tips, axes, frames, (cx / m, cy / m, cz / m)

    def _contact_box(self, rp, com):
        """((3,) centre, (3,) half extents) m, body axes rel. CoM: the bounding box of the body
        box corners and the rotor hubs rp (4,3) m (rel. CoM) for the quick all-clear test."""
        c0, c1, c2 = com
        centre, half_ext = [], []
        (r0x, r0y, r0z), (r1x, r1y, r1z), (r2x, r2y, r2z), (r3x, r3y, r3z) = rp
        for vals, half, ck in (((r0x, r1x, r2x, r3x), self._box_half[0], c0),
                               ((r0y, r1y, r2y, r3y), self._box_half[1], c1),
                               ((r0z, r1z, r2z, r3z), self._box_half[2], c2)):
            lo = min(min(vals), -half - ck)
            hi = max(max(vals), half - ck)
            centre.append(0.5 * (lo + hi))
            half_ext.append(0.5 * (hi - lo))
        return tuple(centre), tuple(half_ext)

    def _footprint(self, tips):
        """(span m, projected area m^2) of the body footprint and the rotor hubs tips (4,3) m
        (chassis frame) seen from above."""
        p = self.params
        hx, hy = p.body.length / 2.0, p.body.width / 2.0
        (t0x, t0y, _), (t1x, t1y, _), (t2x, t2y, _), (t3x, t3y, _) = tips
        xs = (hx, -hx, t0x, t1x, t2x, t3x)
        ys = (hy, -hy, t0y, t1y, t2y, t3y)
        span = max(max(xs) - min(xs), max(ys) - min(ys))
        area = geometry.hull_area_floats(
            [(hx, hy), (hx, -hy), (-hx, -hy), (-hx, hy), (t0x, t0y), (t1x, t1y), (t2x, t2y),
             (t3x, t3y)])
        return span, area

    def _inertia_due(self, force):
        """True (and the arm angles noted) when the inertia is to be recomputed: forced, first
        time, an arm moved by GEOMETRY_TOLERANCE since the last time, or the arms came to rest
        after moving."""
        key = tuple(self._phi) + tuple(self._beta)
        old_key = self._geom_key
        if old_key is not None and not force:
            moved = 0.0
            for a, b in zip(key, old_key):
                d = abs(a - b)
                if d > moved:
                    moved = d
            if moved < GEOMETRY_TOLERANCE and not (moved > 0.0 and not any(self._phid)
                                                   and not any(self._betad)):
                return False
        self._geom_key = key
        return True

    def _inertia(self, frames, axes, com):
        """(3,3) kg m^2 (list of rows), the inertia about the CoM: own inertias + second moment
        about the chassis origin, shifted to the CoM (parallel-axis theorem),
        I = sum(local) + tr(S) E - S. frames, axes, com as _arm_kinematics returns them."""
        p = self.params
        L, m = self._L, self._m
        ma, mt = p.arms.arm_mass, p.arms.tip_mass
        (s00, s01, s02), (_, s11, s12), (_, _, s22) = self._fixed_second
        l00, l11, l22 = self._body_local
        l01 = l02 = l12 = 0.0
        a1, a2, a3 = self._arm_local
        for i in range(4):
            px_, py_, pz_ = self._pivots[i]
            dx, dy, dz, tx, ty = frames[i]
            nx, ny, nz = axes[i]
            for mass, f in ((ma, 0.5 * L), (mt, L)):
                qx, qy, qz = px_ + f * dx, py_ + f * dy, pz_ + f * dz
                s00 += mass * qx * qx
                s01 += mass * qx * qy
                s02 += mass * qx * qz
                s11 += mass * qy * qy
                s12 += mass * qy * qz
                s22 += mass * qz * qz
            # arm cuboid: R diag(a) R^T with R = [d, lat, n], lat = (tx, ty, 0)
            l00 += a1 * dx * dx + a2 * tx * tx + a3 * nx * nx
            l01 += a1 * dx * dy + a2 * tx * ty + a3 * nx * ny
            l02 += a1 * dx * dz + a3 * nx * nz
            l11 += a1 * dy * dy + a2 * ty * ty + a3 * ny * ny
            l12 += a1 * dy * dz + a3 * ny * nz
            l22 += a1 * dz * dz + a3 * nz * nz
        c0, c1, c2 = com
        s00 -= m * c0 * c0
        s01 -= m * c0 * c1
        s02 -= m * c0 * c2
        s11 -= m * c1 * c1
        s12 -= m * c1 * c2
        s22 -= m * c2 * c2
        tr = s00 + s11 + s22
        i01, i02, i12 = l01 - s01, l02 - s02, l12 - s12
        return [[l00 + tr - s00, i01, i02], [i01, l11 + tr - s11, i12],
                [i02, i12, l22 + tr - s22]]

    def _stroke_block_inverse(self, inertia):
        """(4,4) list, the inverse of the body-z translation + rotation block of the mass
        matrix with the strokes eliminated: [[m - 4 m_u, -m_u sum(c_i)^T], [-m_u sum(c_i),
        I - m_u sum(c_i c_i^T)]], c_i = r_i x z = (y_i, -x_i, 0) (inertia (3,3) kg m^2)."""
        m, mu = self._m, self.params.suspension.unsprung_mass
        sy = sum(w[1] for w in self._wa)
        sx = sum(w[0] for w in self._wa)
        syy = sum(w[1] * w[1] for w in self._wa)
        sxy = sum(w[0] * w[1] for w in self._wa)
        sxx = sum(w[0] * w[0] for w in self._wa)
        k = [[m - 4.0 * mu, -mu * sy, mu * sx, 0.0],
             [-mu * sy, inertia[0][0] - mu * syy, inertia[0][1] + mu * sxy, inertia[0][2]],
             [mu * sx, inertia[1][0] + mu * sxy, inertia[1][1] - mu * sxx, inertia[1][2]],
             [0.0, inertia[2][0], inertia[2][1], inertia[2][2]]]
        return np.linalg.inv(np.array(k)).tolist()

    def _contact_points(self):
        """The 12 body contact points (x, y, z) m, body frame relative to the CoM: the body box
        corners (+-x, +-y, +-z in that order of nesting), then the rotor hubs FL, FR, RL, RR."""
        if self._cpts is None:
            c0, c1, c2 = self._com
            cpts = [(x - c0, y - c1, z - c2) for x, y, z in self._corners]
            cpts += [tuple(r) for r in self._rp]
            self._cpts = cpts
        return self._cpts

    def contact_points_body(self):
        """(12,3) m: the body contact points in the body frame relative to the centre of mass,
        for the current arm configuration: the eight body box corners (x, y, z signs nested
        + before -), then the four rotor hubs FL, FR, RL, RR."""
        return np.array(self._contact_points())

    def _lock_positions(self, i):
        return ((0.0, 0.0), (self._folded[i], self._folded_tilt[i]))

    # ------------------------------------------------------------------ reset
    def reset(self, position=(0.0, 0.0, None), yaw=0.0, arms='unfolded', on_ground=True,
              rotor_speed=None):
        """Start a new run at step 0.

        position: (x, y, z) m of the centre of mass; z must be None when on_ground (the robot is
        placed on its wheels at the model's static equilibrium, see _settle_on_ground: body z
        close to the terrain normal, the tires preloaded to hold it on a slope, so it stays with
        the brakes applied and rolls off without) and a number otherwise (wheels hanging at full
        extension). The returned output is computed from the model's forces in that state
        (contact, tire forces, thrust, specific force: +g along the local vertical at rest).
        yaw: rad, heading of body x (on a slope: projected on the terrain plane). arms:
        'unfolded', 'folded' or (4,) fold angles rad (tilts follow the servo schedule); pins are
        engaged on arms at a lock position, retracted otherwise. rotor_speed: None (stopped) or
        (4,) rad/s initial rotor speeds.
        Returns the PlantOutput at t = 0.
        """
        p = self.params
        if isinstance(position, (str, bytes)) or len(position) != 3:
            raise ValueError(f'position must be (x, y, z or None), got {position!r}')
        x = _scalar(position[0], 'position[0]')
        y = _scalar(position[1], 'position[1]')
        yaw = _scalar(yaw, 'yaw')
        if isinstance(arms, str):
            if arms == 'unfolded':
                phi = [0.0] * 4
            elif arms == 'folded':
                phi = list(self._folded)
            else:
                raise ValueError(f"arms must be 'unfolded', 'folded' or (4,) angles, got {arms!r}")
        else:
            phi = _vec(arms, 4, 'arms').tolist()
            for i, a in enumerate(phi):
                _in_range(a, 0.0, self._folded[i], f'arms[{i}]', 'rad')
        self._phi = phi
        self._beta = [self._folded_tilt[i] * min(max(phi[i] / self._folded[i], 0.0), 1.0)
                      for i in range(4)]
        self._phid = [0.0] * 4
        self._betad = [0.0] * 4
        self._fold_target = list(phi)
        self._pin = []
        for i in range(4):
            at_lock = any(abs(phi[i] - a) < 1e-12 and abs(self._beta[i] - b) < 1e-12
                          for a, b in self._lock_positions(i))
            self._pin.append(1.0 if at_lock else 0.0)
        self._geom_key = None
        self._arms_dirty = True
        self._refresh_geometry(force=True)

        if rotor_speed is None:
            self._om = [0.0] * 4
        else:
            self._om = _vec(rotor_speed, 4, 'rotor_speed').tolist()
            for i, w in enumerate(self._om):
                _in_range(w, 0.0, p.rotors.max_speed, f'rotor_speed[{i}]', 'rad/s')
        self._omd = [0.0] * 4
        self._thrust = [0.0] * 4
        self._wv = [0.0] * 3
        self._v = [0.0] * 3
        self._wheel = [0.0] * 4
        self._u = [0.0] * 4
        self._yb = [0.0] * 4
        self._sd = [0.0] * 4
        self._delta = 0.0
        self._steer = (0.0, 0.0)
        self._wheel_int = 0.0
        self._fn = [0.0] * 4
        self._contact = [False] * 4
        self._body_contact = False
        self._body_force = 0.0
        self._dist_f = [0.0] * 3
        self._dist_t = [0.0] * 3
        self.step_index = 0

        if on_ground:
            if position[2] is not None:
                raise ValueError('position z must be None when on_ground=True (the plant '
                                 'places the wheels on the terrain)')
            self._place_on_ground(x, y, yaw)
        else:
            if position[2] is None:
                raise ValueError('position z is required when on_ground=False')
            z = _scalar(position[2], 'position[2]')
            self._p = [x, y, z]
            self._q = [0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)]
            self._s = [0.0] * 4
        if on_ground:
            self._settle_on_ground()
        else:
            self._settle_struts()
        # the output at t = 0 from the model's forces in this state, as after a step
        self._evaluate()
        self._out = self._make_output()
        return self._out

    def _evaluate(self):
        """Forces of the current state, nothing advanced (see _integrate): rotors held at their
        speed, no drive, brakes or steering motion, the current disturbance."""
        cmd = (list(self._om), DRIVE_TORQUE, 0.0, 0.0, self._delta, 0.0, list(self._phi),
               [True] * 4, list(self._dist_f), list(self._dist_t))
        return self._integrate(1, cmd, evaluate=True)

    def _settle_on_ground(self):
        """From the lever-rule placement, Newton's method to the model's static equilibrium.

        Unknowns: CoM height, a small rotation of the body about its x and y axes, the four
        strokes, and the tire carcass deflections (one longitudinal for all wheels, one lateral
        per axle) with which the tires hold the robot against the pull along the terrain.
        Residuals: the body's linear and angular accelerations and the four stroke
        accelerations (10 x 10). Where friction cannot hold the robot (or the iteration does
        not converge) the tangential unknowns are dropped and only the normal balance (height,
        rotation, strokes) is solved: it starts sliding. If that fails too (no four-wheel
        stance, e.g. a cross slope beyond tipping), the lever-rule placement stays.
        """
        base_p, base_q, base_s = list(self._p), list(self._q), list(self._s)
        tp = self.params.tires
        u_lim = tp.relaxation_length_x * tp.max_slip_ratio
        y_lim = tp.relaxation_length_y * math.tan(tp.max_slip_angle)

        def apply(x):
            self._p = [base_p[0], base_p[1], base_p[2] + x[0]]
            self._q = _rotate_body(base_q, x[1], x[2])
            self._s = [base_s[i] + x[3 + i] for i in range(4)]
            if len(x) > 7:
                self._u = [x[7]] * 4
                self._yb = [x[8], x[8], x[9], x[9]]
            else:
                self._u = [0.0] * 4
                self._yb = [0.0] * 4

        def residual(x):
            apply(x)
            (abx, aby, abz, dwx, dwy, dwz), sdd = self._evaluate()
            if len(x) > 7:
                return [abx, aby, abz, dwx, dwy, dwz] + sdd
            return [abz, dwx, dwy] + sdd

        def feasible(x):
            return abs(x[7]) <= u_lim and max(abs(x[8]), abs(x[9])) <= y_lim

        x, ok = _newton(residual, 10, feasible)
        if not ok:
            x, ok = _newton(residual, 7)
        apply(x.tolist() if ok else [0.0] * 7)

    def _settle_struts(self):
        """In the air: strokes at which the hanging wheels move with the body (their stroke
        accelerations vanish), e.g. resting on the rebound stops under thrust. Not when a wheel
        already touches the terrain: then the struts stay at full extension."""
        base_s = list(self._s)
        self._evaluate()
        if any(self._contact):
            return

        def residual(x):
            self._s = [base_s[i] + x[i] for i in range(4)]
            return self._evaluate()[1]

        x, ok = _newton(residual, 4)
        # plain floats: numpy scalars in the state would slow every later step down 2x
        self._s = [base_s[i] + (float(x[i]) if ok else 0.0) for i in range(4)]

    def _place_on_ground(self, x, y, yaw):
        """Lever-rule placement, the start of _settle_on_ground: body z along the normal of
        the plane through the terrain under the four wheels (least squares; on a smooth ramp
        the ramp's plane), loads split by the lever arms, strokes and tire deflections from
        them, the body pitched and rolled so that the four corners reach the ground."""
        p = self.params
        surface = self.terrain.surface
        h, gx, gy, _ = surface(x, y)
        plane = (gx, gy, h - gx * x - gy * y)         # z = a x + b y + c
        for _ in range(3):
            a, b, c = plane
            inv = 1.0 / math.sqrt(1.0 + a * a + b * b)
            n = [-a * inv, -b * inv, inv]
            hd = [math.cos(yaw), math.sin(yaw), 0.0]
            hn = sum(u * v for u, v in zip(hd, n))
            xb = [hd[k] - hn * n[k] for k in range(3)]
            nx = math.sqrt(sum(u * u for u in xb))
            xb = [u / nx for u in xb]
            yb = [n[1] * xb[2] - n[2] * xb[1], n[2] * xb[0] - n[0] * xb[2],
                  n[0] * xb[1] - n[1] * xb[0]]
            # terrain heights under the wheels (attachment points projected along n)
            pts = []
            for w in self._wa:
                wx_ = x + xb[0] * w[0] + yb[0] * w[1]
                wy_ = y + xb[1] * w[0] + yb[1] * w[1]
                pts.append((wx_, wy_, surface(wx_, wy_)[0]))
            sol = np.linalg.lstsq(np.array([[u, v, 1.0] for u, v, _ in pts]),
                                  np.array([z for _, _, z in pts]), rcond=None)[0]
            plane = tuple(float(v) for v in sol)
        a, b, c = plane
        h = a * x + b * y + c
        m = [[xb[k], yb[k], n[k]] for k in range(3)]
        self._q = _quat_from_matrix(m)
        # Static split of the weight along the normal: tire loads front/rear by the lever arms
        # about the centre of mass (moment balance), springs carry them less the wheel's weight.
        wa = self._wa
        xf = 0.5 * (wa[0][0] + wa[1][0])
        xr = 0.5 * (wa[2][0] + wa[3][0])
        weight = self._m * self._g * n[2]
        share = [-xr / (xf - xr) / 2.0] * 2 + [xf / (xf - xr) / 2.0] * 2
        sp, tp = p.suspension, p.tires
        self._s = []
        heights = []
        for i in range(4):
            fn = weight * share[i]
            fs = fn - self._mu * self._g * n[2]
            s = min(max(fs / sp.stiffness, 0.0), sp.stroke_max)
            self._s.append(s)
            self._fn[i] = fn
            self._contact[i] = True
            delta = fn / tp.vertical_stiffness
            # normal distance of the centre of mass above the terrain for this corner
            heights.append(p.chassis.wheel_radius - delta + (sp.strut_length - s) - wa[i][2])
        # body rotated by small pitch theta and roll phi so the corners' heights agree:
        # heights_i + x_i theta - y_i phi = hc (least squares; exact without warp)
        fit = np.linalg.lstsq(np.array([[1.0, -w[0], w[1]] for w in wa]), np.array(heights),
                              rcond=None)[0]
        hc, theta, phi = (float(v) for v in fit)
        self._q = _rotate_body(self._q, phi, theta)
        self._p = [x, y, h + hc / n[2]]

    # ------------------------------------------------------------------ stepping
    def _check_inputs(self, actuator, servo, disturbance):
        if type(actuator) is not ActuatorInput and not isinstance(actuator, ActuatorInput):
            raise ValueError('actuator must be an ActuatorInput')
        if type(servo) is not ServoInput and not isinstance(servo, ServoInput):
            raise ValueError('servo must be a ServoInput')
        if type(disturbance) is not Disturbance and not isinstance(disturbance, Disturbance):
            raise ValueError('disturbance must be a Disturbance')
        w_max, torque_max, no_load, steer_max = self._input_limits
        om = _floats(actuator.rotor_speed, 4, 'actuator.rotor_speed')
        for i, w in enumerate(om):
            if not 0.0 <= w <= w_max:         # (the message only on failure: runs every step)
                _in_range(w, 0.0, w_max, f'actuator.rotor_speed[{i}]', 'rad/s')
        mode = actuator.drive_mode
        if isinstance(mode, bool) or mode not in (DRIVE_TORQUE, DRIVE_WHEEL_SPEED):
            raise ValueError(f'actuator.drive_mode = {mode!r} must be {DRIVE_TORQUE} '
                             f'(DRIVE_TORQUE) or {DRIVE_WHEEL_SPEED} (DRIVE_WHEEL_SPEED)')
        torque = _bounded(actuator.drive_torque, -torque_max, torque_max,
                          'actuator.drive_torque', 'N m')
        wspeed = _bounded(actuator.wheel_speed, -no_load, no_load, 'actuator.wheel_speed',
                          'rad/s')
        steer = _bounded(actuator.steering_angle, -steer_max, steer_max,
                         'actuator.steering_angle', 'rad')
        brake = _bounded(actuator.brake, 0.0, 1.0, 'actuator.brake', '1')
        target = _floats(servo.fold_target, 4, 'servo.fold_target')
        folded = self._folded
        for i, a in enumerate(target):
            # 1 nrad slack for values that went through a message or a float round trip
            f_end = folded[i]
            if 0.0 <= a <= f_end:
                continue
            if not -FOLD_SLACK <= a <= f_end + FOLD_SLACK:
                _in_range(a, -FOLD_SLACK, f_end + FOLD_SLACK, f'servo.fold_target[{i}]', 'rad')
            target[i] = 0.0 if a < 0.0 else f_end
        lock = servo.lock_engage
        if type(lock) is tuple and len(lock) == 4 and type(lock[0]) is bool and \
                type(lock[1]) is bool and type(lock[2]) is bool and type(lock[3]) is bool:
            lock = list(lock)
        else:
            if isinstance(lock, np.ndarray):
                lock = lock.tolist()
            if not isinstance(lock, (list, tuple)) or len(lock) != 4 or \
                    not all(isinstance(b, (bool, np.bool_)) for b in lock):
                raise ValueError('servo.lock_engage must be 4 booleans, got '
                                 f'{servo.lock_engage!r}')
            lock = [bool(b) for b in lock]
        force = _floats(disturbance.force, 3, 'disturbance.force')
        torque_d = _floats(disturbance.torque, 3, 'disturbance.torque')
        return om, int(mode), torque, wspeed, steer, brake, target, lock, force, torque_d

    def step(self, actuator, servo, disturbance):
        """Advance exactly one control period (substeps physics steps); return the new output.

        Raises ValueError naming the field for wrong-shape, non-finite or out-of-range input.
        """
        cmd = self._check_inputs(actuator, servo, disturbance)
        self._dist_f = cmd[8]
        self._fold_target = cmd[6]
        self._dist_t = cmd[9]
        self._integrate(self.substeps, cmd)
        self.step_index += 1
        self._refresh_geometry()          # so the output matches its own arm angles
        self._out = self._make_output()
        return self._out

    def output(self):
        """The PlantOutput of the current state (as returned by the last step or reset)."""
        return self._out

    @property
    def time(self):
        """s, step_index * dt_control (no float accumulation)."""
        return self.step_index * self.dt_control

    # ------------------------------------------------------------------ physics
    def _integrate(self, n_sub, cmd, evaluate=False):
        """n_sub physics steps with the command tuple of _check_inputs. evaluate=True: evaluate
        the forces of the current state only (contact flags, tire normal forces, thrust, body
        contact, specific force are set; nothing is advanced) and return the body-frame
        accelerations (abx, aby, abz, dwx, dwy, dwz) and the four stroke accelerations.

        Each physics step: aerodynamic drag and the disturbance, the rotors (forces.rotors),
        steering and drive torque (forces.chassis), the four quarter cars (forces.suspension),
        the body contact points (forces.contact), the coupled accelerations
        (forces.rigid_body); then velocities, wheel spins, strokes and tire deflections
        (_advance_corners), positions and attitude, the arms (forces.arms). The state is held
        in plain floats and (4,) lists for the period; the float operations and their order
        are those of the model's equations (see the equivalence note in the README's
        Performance section).
        """
        (om_cmd, mode, torque_cmd, wspeed_cmd, steer_cmd, brake, fold_target, lock_engage,
         dist_f, dist_t) = cmd
        dt, g, drag, inv_vi2, brake_max = self._ic
        rotor_model, chassis, cars = self._rotors, self._chassis, self._cars
        contact_model = self._body_contact_model
        t_brake = brake * brake_max
        arms_static = all(lock_engage) and all(pv >= 1.0 for pv in self._pin)
        om, omd, thrust = self._om, self._omd, self._thrust
        rotors = self._active_rotors(om_cmd)
        body = self._body_constants()
        wheels = self._wheel_idx
        px, py, pz = self._p
        vx, vy, vz = self._v
        q = tuple(self._q)
        wx, wy, wz = self._wv
        delta = self._delta
        steer = self._steer
        steer_cs = (math.cos(steer[0]), math.sin(steer[0]), math.cos(steer[1]),
                    math.sin(steer[1]))
        wint = self._wheel_int
        # per-wheel state and scratch of the step (see forces.suspension.QuarterCars)
        st = (self._s, self._sd, self._wheel, self._u, self._yb, self._fn, self._contact,
              [0.0] * 4, [0.0] * 4, [None] * 4)
        arm_st = (self._pin, self._phi, self._beta, self._phid, self._betad, om, omd, thrust)
        box = self._cbox
        eps_gain = dt / self._m_lim
        zero3 = (0.0, 0.0, 0.0)
        rb = forces.rigid_body
        rotation, loads, accelerations, rotate = rb.rotation, rb.loads, rb.accelerations, rb.rotate
        advance_corners = self._advance_corners
        for _ in range(n_sub):
            r = rotation(*q)
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
            p, v, w = (px, py, pz), (vx, vy, vz), (wx, wy, wz)
            # world angular velocity
            ow = (r00 * wx + r01 * wy + r02 * wz, r10 * wx + r11 * wy + r12 * wz,
                  r20 * wx + r21 * wy + r22 * wz)
            fb, mb, fw = loads(r, v, w, dist_f, dist_t, drag)
            fb, mb = rotor_model.forces(rotors, om, omd, thrust, p, r,
                                        1.0 + (vx * vx + vy * vy) * inv_vi2, w, fb, mb,
                                        not evaluate)
            if delta != steer_cmd:
                delta, steer, steer_cs = chassis.steer(delta, steer_cmd)
            wheel = st[2]
            t_drive, wint = chassis.drive_torque(mode, 0.5 * (wheel[2] + wheel[3]), torque_cmd,
                                                 wspeed_cmd, wint)
            fw, mw, qs = cars.forces(wheels, st, p, v, r, ow, w, wx * wx + wy * wy + wz * wz,
                                     steer_cs, fw, zero3)
            if contact_model.clear(p, r, box):
                bc, n_body = zero3, 0
            else:
                fw, mw, bc, n_body = contact_model.forces(self._contact_points(), p, v, r, ow,
                                                          eps_gain, fw, mw)
            abx, aby, abz, dwx, dwy, dwz = accelerations(fb, mb, fw, mw, r, w, st[1], qs, body)
            if evaluate:
                self._set_step_outputs((abx, aby, abz), r, bc, n_body)
                return ((abx, aby, abz, dwx, dwy, dwz),
                        list(rb.stroke_accelerations(st[8], self._mu, (abz, dwx, dwy),
                                                     self._wa)))
            ax_ = r00 * abx + r01 * aby + r02 * abz
            ay_ = r10 * abx + r11 * aby + r12 * abz
            az_ = r20 * abx + r21 * aby + r22 * abz
            # ---- velocities n -> n+1
            vx += ax_ * dt
            vy += ay_ * dt
            vz += az_ * dt
            wx += dwx * dt
            wy += dwy * dt
            wz += dwz * dt
            wr2 = wx * wx + wy * wy + wz * wz
            advance_corners(st, (abz, dwx, dwy), t_drive, t_brake, (vx, vy, vz), r,
                            (wx, wy, wz))
            # ---- positions n -> n+1
            px += vx * dt
            py += vy * dt
            pz += vz * dt
            q = rotate(q, (wx, wy, wz), wr2, dt)
            # ---- arms and lock pins, under the apparent gravity in body axes
            if not arms_static:
                gab = (-(r00 * ax_ + r10 * ay_ + r20 * (az_ + g)),
                       -(r01 * ax_ + r11 * ay_ + r21 * (az_ + g)),
                       -(r02 * ax_ + r12 * ay_ + r22 * (az_ + g)))
                if self._arms.step(dt, fold_target, lock_engage, gab, arm_st):
                    self._arms_dirty = True
        self._set_step_outputs((abx, aby, abz), r, bc, n_body)
        self._p = [px, py, pz]
        self._v = [vx, vy, vz]
        self._q = list(q)
        self._wv = [wx, wy, wz]
        self._delta = delta
        self._steer = steer
        self._wheel_int = wint

    def _active_rotors(self, om_cmd):
        """((geometry tuple, target rad/s, index), ...) of the rotors to evaluate this control
        period (forces.rotors.Rotors.forces); none when all are stopped and commanded to stay
        stopped (their accelerations and thrusts are then zeroed)."""
        if any(om_cmd) or any(self._om):
            return tuple(zip(self._rotor_geo, om_cmd, range(4)))
        self._omd[:] = [0.0] * 4
        self._thrust[:] = [0.0] * 4
        return ()

    def _body_constants(self):
        """The rigid_body.accelerations constants of the current geometry: m, m g, m_u, the
        strut attachment points' x, y, the inertia tensor and the 4x4 block inverse (flat)."""
        (a0x, a0y, _), (a1x, a1y, _), (a2x, a2y, _), (a3x, a3y, _) = self._wa
        return (self._m, self._m * self._g, self._mu, a0x, a0y, a1x, a1y, a2x, a2y, a3x, a3y,
                *self._I[0], *self._I[1], *self._I[2], *self._Kinv[0], *self._Kinv[1],
                *self._Kinv[2], *self._Kinv[3])

    def _set_step_outputs(self, ab, r, bc, n_body):
        """Note what the output reports of the last physics step: the specific force
        (accelerometer, body axes, a - g) from the body acceleration ab (3,) m/s^2 and the
        rotation r, and the body contact (total force bc (3,) N, n_body pressing points)."""
        g = self._g
        self._f_spec = [ab[0] + g * r[6], ab[1] + g * r[7], ab[2] + g * r[8]]
        self._body_contact = n_body > 0
        self._body_force = math.sqrt(bc[0] * bc[0] + bc[1] * bc[1] + bc[2] * bc[2])

    def _advance_corners(self, st, acc, t_drive, t_brake, v, r, w):
        """Advance the four corners by one step after the body velocities: strokes (rate from
        the stroke acceleration, then position), wheel spins (forces.chassis) and the tire
        carcass deflections from the new contact-point velocities (forces.suspension).

        st: the per-wheel lists (forces.suspension.QuarterCars.forces); acc: (a_z m/s^2,
        dw_x, dw_y rad/s^2) body axes; t_drive: N m rear axle; t_brake: N m per wheel; v: (3,)
        m/s new CoM velocity; r: 9-tuple of the step; w: (3,) rad/s new body angular velocity.
        """
        s, sd, wheel, _, _, fn_out, contact, fx_w, q_l, _ = st
        dt = self._ic[0]
        sdd = forces.rigid_body.stroke_accelerations(q_l, self._mu, acc, self._wa)
        for i in range(4):
            sdi = sd[i] + sdd[i] * dt
            sd[i] = sdi
            s[i] += sdi * dt
        self._chassis.spin(wheel, fx_w, fn_out, contact, t_drive, t_brake)
        wx, wy, wz = w
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
        ow = (r00 * wx + r01 * wy + r02 * wz, r10 * wx + r11 * wy + r12 * wz,
              r20 * wx + r21 * wy + r22 * wz)
        self._cars.update_deflections(st, v, ow, (r02, r12, r22))

    # ------------------------------------------------------------------ outputs
    def _servo_outputs(self):
        """(fold torques (4,), tilt torques (4,), saturated (4,) bool): what the servo loops
        (forces.arms.servo_torques) command now, also while the pin holds the arm."""
        sv = self.params.servos
        gains = (sv.position_gain, sv.velocity_gain, sv.rate_max, sv.torque_max)
        t_max = sv.torque_max
        servo = forces.arms.servo_torques
        fold_tau, tilt_tau, saturated = [], [], []
        for phi, phid, beta, betad, target, f_end, f_tilt in zip(
                self._phi, self._phid, self._beta, self._betad, self._fold_target, self._folded,
                self._folded_tilt):
            tau_f, tau_t = servo(target, phi, phid, beta, betad, f_end, f_tilt, gains)
            fold_tau.append(tau_f)
            tilt_tau.append(tau_t)
            saturated.append(abs(tau_f) >= t_max or abs(tau_t) >= t_max)
        return fold_tau, tilt_tau, saturated

    def _rotor_outputs(self, r):
        """(hub positions (12,) m world flat, heights above the terrain below them (4,) m,
        ground-effect ratios (4,), thrusts (4,) N) of the current state (rotation r 9-tuple)."""
        rp_ = self.params.rotors
        px, py, pz = self._p
        vx, vy, _ = self._v
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
        height = self._ground.height
        rotor_pos, rotor_h, ge, thrust = [], [], [], []
        s2 = (vx * vx + vy * vy) / (self._v_i * self._v_i)
        for (rx, ry, rz), om in zip(self._rp, self._om):
            wx = px + r00 * rx + r01 * ry + r02 * rz
            wy = py + r10 * rx + r11 * ry + r12 * rz
            wz = pz + r20 * rx + r21 * ry + r22 * rz
            rotor_pos += (wx, wy, wz)
            zr = wz - height(wx, wy)
            rotor_h.append(zr)
            ratio = aero.ground_effect_ratio_s2(zr, s2, rp_.radius, rp_.ground_effect_z_min)
            ge.append(ratio)
            thrust.append(aero.rotor_thrust(rp_.c_T, om) * ratio)
        return rotor_pos, rotor_h, ge, thrust

    def _wheel_positions(self, r):
        """(12,) m world, the wheel centres (flat) of the current state (rotation r 9-tuple)."""
        px, py, pz = self._p
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
        strut = self.params.suspension.strut_length
        out = []
        for (ax, ay, az), si in zip(self._wa, self._s):
            cz = az - (strut - si)
            out += (px + r00 * ax + r01 * ay + r02 * cz, py + r10 * ax + r11 * ay + r12 * cz,
                    pz + r20 * ax + r21 * ay + r22 * cz)
        return out

    def _make_output(self):
        """The PlantOutput of the current state (see PlantOutput)."""
        P = self.params
        px, py, pz = self._p
        q = self._q
        rows = _rot(q)
        r = (*rows[0], *rows[1], *rows[2])
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rows
        vx, vy, vz = self._v
        fold_tau, tilt_tau, saturated = self._servo_outputs()
        rotor_pos, rotor_h, ge, thrust = self._rotor_outputs(r)
        h, gx, gy, _ = self.terrain.surface(px, py)
        inv = 1.0 / math.sqrt(1.0 + gx * gx + gy * gy)
        pin = self._pin
        # one flat list of every float field in PlantOutput order of the views below
        flat = [*self._phi, *self._phid, *fold_tau, *pin, *self._om, *thrust, *rotor_h, *ge,
                *self._wheel, *self._s, *self._sd, *self._fn, *self._beta, *self._betad,
                *tilt_tau, *self._p,
                r00 * vx + r10 * vy + r20 * vz, r01 * vx + r11 * vy + r21 * vz,
                r02 * vx + r12 * vy + r22 * vz,
                *self._wv, *self._v, *self._f_spec, -gx * inv, -gy * inv, inv, *self._dist_f,
                *self._dist_t, *q, *self._steer, *rotor_pos, *self._wheel_positions(r)]
        cos_tilt = (-gx * r02 - gy * r12 + r22) * inv
        tilt = math.acos(max(-1.0, min(1.0, cos_tilt)))
        # One flat float array and one bool array, the fields are views into them (slices:
        # numpy builds the array from a list of floats fastest with fromiter, and a basic
        # slice is the cheapest view)
        a = np.fromiter(flat, float, 114)
        p0, p1, p2, p3 = pin
        b = np.array([*self._contact, p0 >= 1.0, p1 >= 1.0, p2 >= 1.0, p3 >= 1.0,
                      p0 <= 0.0, p1 <= 0.0, p2 <= 0.0, p3 <= 0.0, *saturated])
        # positional, in PlantOutput's field order (a keyword call of the 46-field dataclass
        # costs ~7 us more)
        return PlantOutput(
            self.time, self.step_index,
            a[60:63], a[84:88],                     # position, quaternion
            a[63:66], a[66:69],                     # velocity_body, angular_velocity_body
            a[69:72], a[72:75],                     # velocity_world, specific_force
            a[0:4], a[4:8],                         # arm_fold_angle, arm_fold_rate
            a[8:12], a[12:16],                      # arm_servo_torque, lock_pin
            a[16:20], a[20:24],                     # rotor_speed, rotor_thrust
            a[24:28], a[28:32],                     # rotor_height, ground_effect_ratio
            a[90:102].reshape(4, 3),                # rotor_position
            a[32:36],                               # wheel_speed
            self._delta, a[88:90],                  # steering_angle, front_wheel_steer
            a[36:40], a[40:44],                     # suspension_stroke, suspension_rate
            a[44:48], b[0:4],                       # tire_normal_force, wheel_contact
            pz - h, h,                              # height_above_ground, terrain_height
            a[75:78],                               # terrain_normal
            self._span, self._area, P.mass,         # span, projected_area, total_mass
            a[78:81], a[81:84],                     # disturbance_force, disturbance_torque
            math.atan2(r21, r22),                   # roll (ZYX Euler angles from R)
            math.asin(max(-1.0, min(1.0, -r20))),   # pitch
            math.atan2(r10, r00),                   # yaw
            b[4:8], b[8:12], b[12:16],              # pin_engaged, pin_retracted, fold_saturated
            a[48:52], a[52:56],                     # arm_tilt_angle, arm_tilt_rate
            a[56:60],                               # arm_tilt_servo_torque
            a[102:114].reshape(4, 3),               # wheel_position
            self._body_contact, self._body_force,   # body_contact, body_contact_force
            tilt, tilt < UPRIGHT_TILT)              # tilt, upright

    # ------------------------------------------------------------------ energy
    def energy(self):
        """(kinetic, potential, elastic) J of the current state.

        kinetic: 1/2 v^T M v with the mass matrix of the body and the four strokes (see
        _integrate), wheel and rotor spin, arm joint motion. potential: gravity of
        the whole robot (unsprung masses at their actual strut positions), zero at z = 0.
        elastic: suspension springs and end stops, tire vertical springs, body/hub contact
        springs. The tires' tangential carcass springs are not included (zero when friction is
        switched off).
        """
        P = self.params
        R = _rot(self._q)
        e = [R[0][2], R[1][2], R[2][2]]
        vx, vy, vz = self._v
        ve = vx * e[0] + vy * e[1] + vz * e[2]
        v2 = vx * vx + vy * vy + vz * vz
        w = self._wv
        kin = 0.5 * self._m * v2
        for a, sdi in zip(self._wa, self._sd):
            # stroke motion relative to the body, and its cross term with the body motion
            kin += self._mu * sdi * (ve + a[1] * w[0] - a[0] * w[1]) + 0.5 * self._mu * sdi ** 2
        iw = [sum(self._I[r][c] * w[c] for c in range(3)) for r in range(3)]
        kin += 0.5 * sum(w[k] * iw[k] for k in range(3))
        kin += sum(0.5 * P.chassis.wheel_inertia * x * x for x in self._wheel)
        kin += sum(0.5 * P.rotors.rotor_inertia * x * x for x in self._om)
        kin += sum(0.5 * self._J_arm * (a * a + b * b) for a, b in zip(self._phid, self._betad))
        pot = self._m * self._g * self._p[2] + sum(self._mu * self._g * e[2] * si
                                                   for si in self._s)
        sp = P.suspension
        ela = 0.0
        for i in range(4):
            si = self._s[i]
            ela += 0.5 * sp.stiffness * si * si
            if si < 0.0:
                ela += 0.5 * sp.stop_stiffness * si * si
            elif si > sp.stroke_max:
                ela += 0.5 * sp.stop_stiffness * (si - sp.stroke_max) ** 2
        for i, wp in enumerate(self._wheel_centres(R)):
            h, gx, gy, _ = self.terrain.surface(wp[0], wp[1])
            inv = 1.0 / math.sqrt(1.0 + gx * gx + gy * gy)
            pen = P.chassis.wheel_radius - (wp[2] - h) * inv
            if pen > 0.0:
                ela += 0.5 * P.tires.vertical_stiffness * pen * pen
        k_b = P.contact.stiffness
        for c in self._contact_points():
            wp = [self._p[k] + R[k][0] * c[0] + R[k][1] * c[1] + R[k][2] * c[2]
                  for k in range(3)]
            h, gx, gy, _ = self.terrain.surface(wp[0], wp[1])
            pen = (h - wp[2]) / math.sqrt(1.0 + gx * gx + gy * gy)
            if pen > 0.0:
                ela += 0.5 * k_b * pen * pen
        return kin, pot, ela

    def _wheel_centres(self, R):
        out = []
        for i in range(4):
            a = self._wa[i]
            c = (a[0], a[1], a[2] - (self.params.suspension.strut_length - self._s[i]))
            out.append([self._p[k] + R[k][0] * c[0] + R[k][1] * c[1] + R[k][2] * c[2]
                        for k in range(3)])
        return out
