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
    bx = b * x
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
    if fx > d:
        fx = d
    elif fx < -d:
        fx = -d
    lim = math.sqrt(max(d * d - fx * fx, 0.0))
    if fy > lim:
        fy = lim
    elif fy < -lim:
        fy = -lim
    return fx, fy


def lateral_force(alpha, normal_force, mu, tp):
    """N, pure-slip steady lateral force at slip angle alpha (rad)."""
    return mu * normal_force * magic_formula(alpha, tp.B_y, tp.C_y, tp.E_y)


def longitudinal_force(kappa, normal_force, mu, tp):
    """N, pure-slip steady longitudinal force at slip ratio kappa."""
    return mu * normal_force * magic_formula(kappa, tp.B_x, tp.C_x, tp.E_x)
