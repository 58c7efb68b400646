"""Rotor aerodynamics: thrust, drag torque and the ground effect. Pure: no rclpy.

Ground effect (Cheeseman-Bennett with the forward-speed correction, SPEC section 2):

    T_IGE / T_OGE = 1 / (1 - (R / (4 z))^2 / (1 + (V / v_i)^2))

z is the rotor hub's height above the terrain directly below it (along world z), V the vehicle's
speed, v_i the hover induced velocity sqrt(T_hover / (2 rho A)). The formula is singular at
z = R/4; z is clamped from below at z_min > R/4 (params.rotors.ground_effect_z_min, default
0.15 m = R/2.2, ratio 1.43 at V = 0), which is below any height the hub reaches with the wheels on
the ground, so the clamp only guards against a rotor driven into the terrain.

The plant passes the *horizontal* speed as V: the speed term models the wake being swept back in
forward flight; a vertical descent does not sweep the wake away from the ground.
"""
import math


def ground_effect_ratio(z, speed, radius, v_induced, z_min):
    """1, T_IGE / T_OGE for one rotor.

    z: m, hub height above the terrain below it; speed: m/s (>= 0 is used as |speed|);
    radius: m, rotor radius R; v_induced: m/s, hover induced velocity (> 0);
    z_min: m, clamp height, must exceed R/4.
    """
    if not z_min > radius / 4.0:
        raise ValueError(f'z_min = {z_min} m must exceed radius/4 = {radius / 4.0} m')
    if not v_induced > 0.0:
        raise ValueError(f'v_induced = {v_induced} m/s must be > 0')
    s = speed / v_induced
    return ground_effect_ratio_s2(z, s * s, radius, z_min)


# The plant's scalar-fast entry points: the same law without the argument checks (the plant
# validated its parameters once), with the speed term precomputed once per physics step. The
# plant calls these, so the law the tests check is the one that runs. ground_effect_ratio_s2 is
# ground_effect_ratio's own evaluation; ground_effect_ratio_sq is the integrator's evaluation
# order, which rounds differently (agrees to ~1e-16 relative, tested); both are kept as they
# are so that the plant's results stay bit for bit what they were.

def ground_effect_ratio_s2(z, s2, radius, z_min):
    """1, T_IGE / T_OGE = 1 / (1 - (R / 4z)^2 / (1 + s2)) with z clamped at z_min from below.

    z: m, hub height above the terrain; s2: 1, (V / v_i)^2 (>= 0); radius: m, R; z_min: m
    (> R/4, not checked). Evaluated as ground_effect_ratio does (q = R / (4 z), q q).
    """
    if z < z_min:
        z = z_min
    q = radius / (4.0 * z)
    return 1.0 / (1.0 - q * q / (1.0 + s2))


def ground_effect_ratio_sq(z, r4_sq, wake, z_min):
    """1, T_IGE / T_OGE in the physics step's evaluation order: 1 / (1 - (R/4)^2 / z^2 / wake).

    z: m, hub height above the terrain (clamped at z_min, m, > R/4, not checked); r4_sq: m^2,
    (R / 4)^2; wake: 1, 1 + V^2 / v_i^2 (the forward-speed term, computed once per step).
    """
    if z < z_min:
        z = z_min
    return 1.0 / (1.0 - r4_sq / (z * z) / wake)


def hover_induced_velocity(thrust, air_density, radius):
    """m/s, v_i = sqrt(T / (2 rho pi R^2)) for a rotor producing thrust T (N)."""
    return math.sqrt(thrust / (2.0 * air_density * math.pi * radius * radius))


def rotor_thrust(c_t, omega):
    """N, out-of-ground-effect thrust c_T Omega^2, evaluated (c_T Omega) Omega."""
    return c_t * omega * omega


def rotor_drag_torque(c_q, omega):
    """N m, aerodynamic drag torque c_Q Omega^2 (opposes the spin), evaluated (c_Q Omega) Omega
    (the rotor loop's order)."""
    return c_q * omega * omega


def rotor_drag_torque_pow(c_q, omega):
    """N m, the same c_Q Omega^2 evaluated c_Q (Omega^2): the order of the arm joints' reaction
    moment (landair_sim.arms); differs from rotor_drag_torque by rounding only."""
    return c_q * omega ** 2
