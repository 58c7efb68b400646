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
    if z < z_min:
        z = z_min
    q = radius / (4.0 * z)
    s = speed / v_induced
    return 1.0 / (1.0 - q * q / (1.0 + s * s))


def hover_induced_velocity(thrust, air_density, radius):
    """m/s, v_i = sqrt(T / (2 rho pi R^2)) for a rotor producing thrust T (N)."""
    return math.sqrt(thrust / (2.0 * air_density * math.pi * radius * radius))


def rotor_thrust(c_t, omega):
    """N, out-of-ground-effect thrust c_T Omega^2."""
    return c_t * omega * omega


def rotor_drag_torque(c_q, omega):
    """N m, aerodynamic drag torque c_Q Omega^2 (opposes the spin)."""
    return c_q * omega * omega
