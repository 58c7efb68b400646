"""The terrain as the plant's force modules evaluate it. Pure: no rclpy.

On smooth ground (Terrain.planar gives the flat area and the ramp as planes, and
Terrain.surface is the class's own evaluation) height, normal and friction are computed inline
from the planar pieces, bit-identical to Terrain.surface (test_plant_fastpaths); otherwise
Terrain.surface is called.
"""
import math

from landair_model.terrain import Terrain


class Ground:
    """Terrain look-ups for the force modules.

    Attributes: planar bool (inline evaluation); flat0 bool (flat everywhere, h = 0: heights
    need no look-up); planes: Terrain.bounding_planes() ((a, b, c): z = a x + b y + c, the flat
    plane first); flat_c, slope_c: (1 / sqrt(1 + |grad h|^2), n_x, n_y, n_z, mu) of the flat
    area and the ramp; t_ch, t_sh, t_d0, t_tan: the ramp's pieces (Terrain.planar).
    """
    __slots__ = ('surface', 'planar', 'flat0', 'planes', 'flat_c', 'slope_c', 't_ch', 't_sh',
                 't_d0', 't_tan')

    def __init__(self, terrain):
        pieces = terrain.planar()
        # Terrain.surface must be the class's own (smooth or rough) evaluation for the inline
        # copy to be exact
        own = getattr(terrain.surface, '__func__', None) in (
            Terrain._surface_smooth, Terrain._surface_rough)
        planar = pieces is not None and own
        if planar:
            t_ch, t_sh, t_d0, t_tan, mu_flat, mu_slope = pieces
        else:
            t_ch = t_sh = t_d0 = t_tan = 0.0
            mu_flat = mu_slope = 0.0
        self.surface = terrain.surface
        self.planar = planar
        self.flat0 = planar and t_tan == 0.0
        self.planes = terrain.bounding_planes()
        self.flat_c = _normal(0.0, 0.0, mu_flat)
        self.slope_c = _normal(t_tan * t_ch, t_tan * t_sh, mu_slope)
        self.t_ch, self.t_sh, self.t_d0, self.t_tan = t_ch, t_sh, t_d0, t_tan

    def height(self, x, y):
        """m, terrain height h(x, y) at the world point (x, y) m."""
        if self.planar:
            d = x * self.t_ch + y * self.t_sh - self.t_d0
            return self.t_tan * d if d > 0.0 else 0.0
        return self.surface(x, y)[0]

    def below(self, x, y):
        """(h m, inv, n_x, n_y, n_z, mu) at (x, y) m: height, 1 / sqrt(1 + |grad h|^2) (the
        normal's z component), the unit terrain normal and the friction coefficient."""
        if self.planar:
            d = x * self.t_ch + y * self.t_sh - self.t_d0
            if d > 0.0:
                return (self.t_tan * d, *self.slope_c)
            return (0.0, *self.flat_c)
        h, gx, gy, mu = self.surface(x, y)
        inv = 1.0 / math.sqrt(1.0 + gx * gx + gy * gy)
        return h, inv, -gx * inv, -gy * inv, inv, mu


def _normal(gx, gy, mu):
    """(1 / sqrt(1 + |grad h|^2), unit normal (3 floats), friction) of a plane of gradient
    (gx, gy)."""
    inv = 1.0 / math.sqrt(1.0 + gx * gx + gy * gy)
    return inv, -gx * inv, -gy * inv, inv, mu
