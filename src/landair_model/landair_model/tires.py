"""Pacejka magic-formula tire forces with a friction circle and a relaxation-length (bristle)
model. Pure: no rclpy; plain floats (called in the plant's inner loop).

Magic formula (pure slip), with peak D = mu F_N:

    F(x) = D sin(C atan(B x - E (B x - atan(B x))))

x is the slip ratio kappa (longitudinal, 1) or the slip angle alpha (lateral, rad). The peak
F = D lies where C atan(...) = pi/2, i.e. B x - E (B x - atan(B x)) = tan(pi / (2 C)) (for C > 1).

Transient slip (Pacejka, Tire and Vehicle Dynamics, ch. 7): the plant integrates a longitudinal
and a lateral carcass deflection u, v per wheel,

    du/dt = V_sx - |V_x| u / sigma_x,   V_sx = omega r - V_x
    dv/dt = -V_y - |V_x| v / sigma_y

and evaluates the formula at kappa' = u / sigma_x and alpha' = atan(v / sigma_y). In steady state
kappa' and alpha' equal the usual slip ratio (omega r - V_x) / |V_x| and slip angle
atan(-V_y / |V_x|), but at standstill the deflections stay finite, so a parked car is a spring on
its tires instead of a 0/0 slip: no jitter, and a braked car on a slope holds without creeping. A
low-speed damping c (V_sx, -V_y), faded out linearly by |V_x| / low_speed, damps that spring.

Combination: |F_x| <= mu F_N, then |F_y| <= sqrt((mu F_N)^2 - F_x^2) (friction circle).
"""
import math


def magic_formula(x, b, c, e):
    """1, the unit magic-formula curve sin(C atan(B x - E (B x - atan(B x)))) (D = 1)."""
    return magic_formula_scaled(b * x, c, e)


def magic_formula_scaled(bx, c, e):
    """1, the unit curve at a given stiffness-scaled slip bx = B x: sin(C atan(bx - E (bx -
    atan(bx)))). For callers that form B x in their own order (see deflection_forces)."""
    return math.sin(c * math.atan(bx - e * (bx - math.atan(bx))))


def magic_formula_peak_slip(b, c, e):
    """Slip x > 0 at which the curve peaks (value 1), for 1 < C < 2; found by bisection on
    B x - E (B x - atan(B x)) = tan(pi / (2 C)), whose left side grows monotonically for E < 1."""
    if not 1.0 < c < 2.0:
        raise ValueError(f'C = {c} must lie in (1, 2) for an interior peak')
    target = math.tan(math.pi / (2.0 * c))
    lo, hi = 0.0, 1.0
    while (b * hi - e * (b * hi - math.atan(b * hi))) < target:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if (b * mid - e * (b * mid - math.atan(b * mid))) < target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def combined_forces(kappa, alpha, normal_force, mu, tp, damp_x=0.0, damp_y=0.0):
    """(F_x, F_y) N in the wheel's longitudinal / lateral directions.

    kappa: 1, slip ratio; alpha: rad, slip angle (positive gives +F_y); normal_force: N (>= 0);
    mu: 1; tp: TireParams; damp_x, damp_y: N, low-speed damping forces added before the
    friction circle.
    """
    d = mu * normal_force
    fx = d * magic_formula(kappa, tp.B_x, tp.C_x, tp.E_x) + damp_x
    fy = d * magic_formula(alpha, tp.B_y, tp.C_y, tp.E_y) + damp_y
    return friction_circle(fx, fy, d)


def friction_circle(fx, fy, d):
    """(F_x, F_y) N limited by the friction circle of radius d = mu F_N (N, >= 0): first
    |F_x| <= d, then |F_y| <= sqrt(d^2 - F_x^2)."""
    if fx > d:
        fx = d
    elif fx < -d:
        fx = -d
    lim = d * d - fx * fx
    lim = math.sqrt(lim) if lim > 0.0 else 0.0
    if fy > lim:
        fy = lim
    elif fy < -lim:
        fy = -lim
    return fx, fy


def deflection_forces(u, v, d, tc):
    """(F_x, F_y) N, pure-slip forces from the carcass deflections (transient slip, see the
    module docstring): the magic formula at kappa' = u / sigma_x and alpha' = atan(v / sigma_y)
    with peak d = mu F_N (N). u, v: m, longitudinal and lateral deflection; tc: (B_x, C_x, E_x,
    B_y, C_y, E_y, sigma_x, sigma_y) (TireParams values, sigma in m). B kappa' is formed as
    B_x u / sigma_x (the plant's order since the first version); no friction circle here."""
    b_x, c_x, e_x, b_y, c_y, e_y, sig_x, sig_y = tc
    return (d * magic_formula_scaled(b_x * u / sig_x, c_x, e_x),
            d * magic_formula_scaled(b_y * math.atan(v / sig_y), c_y, e_y))


def lateral_force(alpha, normal_force, mu, tp):
    """N, pure-slip steady lateral force at slip angle alpha (rad)."""
    return mu * normal_force * magic_formula(alpha, tp.B_y, tp.C_y, tp.E_y)


def longitudinal_force(kappa, normal_force, mu, tp):
    """N, pure-slip steady longitudinal force at slip ratio kappa."""
    return mu * normal_force * magic_formula(kappa, tp.B_x, tp.C_x, tp.E_x)
