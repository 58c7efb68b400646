"""Terrain height field: a flat area, a ramp, optional ISO 8608 road roughness. Pure: no rclpy.

Height (world ENU, m):

    h(x, y) = tan(slope) * max(0, d - slope_start) + r(x, y),   d = x cos(heading) + y sin(heading)

so the ground is flat (h = 0) up to the line d = slope_start and rises with the slope angle beyond
it, uphill along the heading. Friction is friction_flat where d <= slope_start, friction_slope
beyond.

Roughness r(x, y) (roughness_class 'A'..'H', None for smooth ground) is generated once from the
seed on a periodic square grid (roughness_grid_points^2 points, roughness_resolution apart, tiled
over the plane) by FFT synthesis of an isotropic Gaussian field whose straight-line sections have
the ISO 8608 one-sided displacement PSD

    G_d(n) = G_d(n0) (n / n0)^-2,  n0 = 0.1 cycles/m,  G_d(n0) = 16e-6 * 4^k m^3 (A: k=0 .. H: 7)

(the geometric-mean class values). An isotropic 2-D spectrum S(rho) = G_d(n0) n0^2 / (4 rho^3)
(two-sided, m^4) gives exactly that section PSD, because the integral of (n^2 + m^2)^(-3/2)
over m is 2 / n^2. The spectrum is band-limited to [1 / period, roughness_n_max] cycles/m
(ISO 8608's band ends at 2.83 cycles/m); between grid points the height is bilinear.
"""
import dataclasses
import math

import numpy as np

from landair_model.params import ParameterError, ranged, read_ros_yaml, validate_ranges

ISO_CLASSES = 'ABCDEFGH'
ISO_N0 = 0.1  # cycles/m, reference spatial frequency of ISO 8608


def iso8608_gd0(roughness_class):
    """m^3, G_d(n0) of an ISO 8608 class (geometric mean of the class)."""
    if roughness_class not in tuple(ISO_CLASSES):
        raise ParameterError(f"terrain parameter 'terrain.roughness_class' = {roughness_class!r}"
                             " must be one of A..H or none")
    return 16e-6 * 4.0 ** ISO_CLASSES.index(roughness_class)


def iso8608_psd(n, roughness_class):
    """m^3, one-sided ISO 8608 displacement PSD at spatial frequency n (cycles/m)."""
    return iso8608_gd0(roughness_class) * (np.asarray(n, dtype=float) / ISO_N0) ** -2


@dataclasses.dataclass(frozen=True)
class TerrainParams:
    """Terrain description; every field validated (ParameterError names it and its range)."""
    slope_deg: float = ranged(0.0, 0.0, 35.0, 'deg')
    slope_heading: float = ranged(0.0, -math.pi, math.pi, 'rad')
    slope_start: float = ranged(5.0, -1000.0, 1000.0, 'm')
    roughness_class: object = None
    friction_flat: float = ranged(0.9, 0.0, 2.0, '1')
    friction_slope: float = ranged(0.9, 0.0, 2.0, '1')
    seed: int = ranged(0, 0, 2 ** 32 - 1, '1', integer=True)
    roughness_resolution: float = ranged(0.05, 0.005, 1.0, 'm')
    roughness_grid_points: int = ranged(1024, 16, 4096, '1', integer=True)
    roughness_n_max: float = ranged(2.83, 0.1, 50.0, 'cycles/m')

    def __post_init__(self):
        validate_ranges(self, 'terrain.', 'terrain')
        n = self.roughness_grid_points
        if n & (n - 1):
            raise ParameterError(f"terrain parameter 'terrain.roughness_grid_points' = {n} must "
                                 'be a power of two in [16, 4096]')
        rc = self.roughness_class
        if isinstance(rc, str) and rc.strip().lower() in ('', 'none'):
            rc = None
        if rc is not None:
            if not isinstance(rc, str) or rc.strip().upper() not in tuple(ISO_CLASSES):
                raise ParameterError(f"terrain parameter 'terrain.roughness_class' = {rc!r} "
                                     'must be one of A..H or none')
            rc = rc.strip().upper()
        object.__setattr__(self, 'roughness_class', rc)


def terrain_from_values(values):
    """Terrain from values named as the plant and viz node parameters: seed, slope_deg (deg),
    slope_heading (rad), slope_start (m), roughness_class ('none' or an ISO 8608 class A-H),
    friction_flat, friction_slope. A missing name takes the TerrainParams default, the only owner
    of each default."""
    d = TerrainParams()
    rc = values.get('roughness_class', 'none')
    return Terrain(TerrainParams(
        slope_deg=values.get('slope_deg', d.slope_deg),
        slope_heading=values.get('slope_heading', d.slope_heading),
        slope_start=values.get('slope_start', d.slope_start),
        roughness_class=None if rc in ('none', None) else rc,
        friction_flat=values.get('friction_flat', d.friction_flat),
        friction_slope=values.get('friction_slope', d.friction_slope),
        seed=values.get('seed', d.seed)))


def terrain_params_from_flat(flat):
    """TerrainParams from a dict keyed 'slope_deg' or 'terrain.slope_deg'; unknown keys raise."""
    names = {f.name for f in dataclasses.fields(TerrainParams)}
    values = {}
    for key in sorted(flat):
        name = key[len('terrain.'):] if key.startswith('terrain.') else key
        if name not in names:
            raise ParameterError(f'unknown terrain parameter {key!r}; known: '
                                 + ', '.join(sorted(names)))
        values[name] = flat[key]
    return TerrainParams(**values)


def load_terrain_params(path=None, overrides=None):
    """TerrainParams from defaults, then the plant node's YAML file: its terrain parameters
    ({'plant': {'ros__parameters': {'slope_deg': ..., ...}}}, the names the plant node
    declares, as in config/terrain.yaml) or a 'terrain' sub-tree (nested or dotted); other
    parameters of the node in the file are not terrain and are left out. Then overrides."""
    names = {f.name for f in dataclasses.fields(TerrainParams)}
    flat = {}
    if path is not None:
        for key, value in read_ros_yaml(path).items():
            if key.startswith('terrain.') or key in names:
                flat[key] = value
    if overrides:
        if not isinstance(overrides, dict):
            raise ParameterError('terrain parameter overrides must be a dict')
        for key, value in overrides.items():
            if isinstance(value, dict):
                for k2, v2 in value.items():
                    flat[f'{key}.{k2}'] = v2
            else:
                flat[key if key.startswith('terrain.') else 'terrain.' + key] = value
    return terrain_params_from_flat(flat)


def roughness_grid(params):
    """(N, N) m, periodic roughness heights on the grid (row = y index, column = x index)."""
    n = params.roughness_grid_points
    dx = params.roughness_resolution
    if params.roughness_class is None:
        return np.zeros((n, n))
    rng = np.random.default_rng(params.seed)
    white = rng.standard_normal((n, n))
    freq = np.fft.fftfreq(n, dx)
    fx, fy = np.meshgrid(freq, freq)
    rho = np.hypot(fx, fy)
    dn = 1.0 / (n * dx)
    c = iso8608_gd0(params.roughness_class) * ISO_N0 ** 2 / 4.0
    spec = np.zeros_like(rho)
    band = (rho >= dn * (1.0 - 1e-9)) & (rho <= params.roughness_n_max)
    spec[band] = c * rho[band] ** -3
    amplitude = np.sqrt(n * n * spec * dn * dn)
    return np.real(np.fft.ifft2(np.fft.fft2(white) * amplitude))


class Terrain:
    """Height field with height(), normal(), friction(), slope_at() at world (x, y) in m.

    The scalar methods take and return plain floats (fast path for the plant); normal() returns a
    (3,) numpy array. height_gradient() returns (h, dh/dx, dh/dy) for the plant's contact model.
    """

    def __init__(self, params=None):
        self.params = TerrainParams() if params is None else params
        if not isinstance(self.params, TerrainParams):
            raise ParameterError('Terrain needs a TerrainParams')
        p = self.params
        self._tan = math.tan(math.radians(p.slope_deg))
        self._ch = math.cos(p.slope_heading)
        self._sh = math.sin(p.slope_heading)
        self._d0 = p.slope_start
        self._mu_flat = p.friction_flat
        self._mu_slope = p.friction_slope
        self._rough = p.roughness_class is not None
        self._n = p.roughness_grid_points
        self._dx = p.roughness_resolution
        self.grid = roughness_grid(p)
        self.grid.setflags(write=False)
        self._flat = self.grid.ravel().tolist() if self._rough else None
        self.surface = self._surface_rough if self._rough else self._surface_smooth

    def _roughness(self, x, y):
        """(r, dr/dx, dr/dy), bilinear on the periodic grid."""
        n, dx, g = self._n, self._dx, self._flat
        u = x / dx
        v = y / dx
        iu = math.floor(u)
        iv = math.floor(v)
        fu = u - iu
        fv = v - iv
        i0 = iu % n
        j0 = iv % n
        i1 = (i0 + 1) % n
        j1 = (j0 + 1) % n
        h00 = g[j0 * n + i0]
        h10 = g[j0 * n + i1]
        h01 = g[j1 * n + i0]
        h11 = g[j1 * n + i1]
        a = h10 - h00
        b = h01 - h00
        c = h11 - h10 - h01 + h00
        r = h00 + a * fu + b * fv + c * fu * fv
        return r, (a + c * fv) / dx, (b + c * fu) / dx

    def height_gradient(self, x, y):
        """(h, dh/dx, dh/dy) at (x, y): m, 1, 1."""
        d = x * self._ch + y * self._sh - self._d0
        if d > 0.0:
            h = self._tan * d
            gx = self._tan * self._ch
            gy = self._tan * self._sh
        else:
            h = gx = gy = 0.0
        if self._rough:
            r, rx, ry = self._roughness(x, y)
            return h + r, gx + rx, gy + ry
        return h, gx, gy

    def surface(self, x, y):
        """(h, dh/dx, dh/dy, mu) at (x, y) in one call (the plant's contact model); plain
        floats in and out. Replaced per instance by a smooth or a rough fast path."""
        h, gx, gy = self.height_gradient(x, y)
        d = x * self._ch + y * self._sh - self._d0
        return h, gx, gy, (self._mu_slope if d > 0.0 else self._mu_flat)

    def _surface_smooth(self, x, y):
        d = x * self._ch + y * self._sh - self._d0
        if d > 0.0:
            t = self._tan
            return t * d, t * self._ch, t * self._sh, self._mu_slope
        return 0.0, 0.0, 0.0, self._mu_flat

    def _surface_rough(self, x, y):
        # ramp + bilinear roughness, inlined: the interpolation of height_gradient, but its
        # cross term c summed in another order, so the two agree to rounding (test_terrain:
        # rel 1e-12), not bit for bit
        n, dx, g = self._n, self._dx, self._flat
        u = x / dx
        v = y / dx
        iu = math.floor(u)
        iv = math.floor(v)
        fu = u - iu
        fv = v - iv
        i0 = iu % n
        j0 = (iv % n) * n
        i1 = (i0 + 1) % n
        j1 = (j0 + n) % (n * n)
        h00 = g[j0 + i0]
        a = g[j0 + i1] - h00
        b = g[j1 + i0] - h00
        c = g[j1 + i1] - h00 - a - b
        h = h00 + a * fu + b * fv + c * fu * fv
        gx = (a + c * fv) / dx
        gy = (b + c * fu) / dx
        d = x * self._ch + y * self._sh - self._d0
        if d > 0.0:
            t = self._tan
            return h + t * d, gx + t * self._ch, gy + t * self._sh, self._mu_slope
        return h, gx, gy, self._mu_flat

    def planar(self):
        """None on rough ground; on smooth ground the constants of its two planar pieces,
        (cos(heading), sin(heading), slope_start, tan(slope), friction_flat, friction_slope):
        with d = x cos(heading) + y sin(heading) - slope_start, the surface is h = tan(slope) d,
        gradient tan(slope) (cos, sin), friction_slope where d > 0, else h = 0, gradient 0,
        friction_flat (what surface() computes, in the same float operations). The plant
        inlines this evaluation in its physics step."""
        if self._rough:
            return None
        return self._ch, self._sh, self._d0, self._tan, self._mu_flat, self._mu_slope

    def bounding_planes(self):
        """Planes that bound the terrain from above: a tuple of (a, b, c) with
        h(x, y) <= max over the planes of (a x + b y + c) everywhere (a, b: 1, c: m).

        The ramp is the maximum of the flat plane and the slope plane; roughness (bilinear
        between grid points, so within the grid's range) lifts both by the grid maximum. The
        plant's body contact skips every point that lies above all of them. The first plane is
        the flat one (a = b = 0), the second, if present, the ramp's.
        """
        top = max(0.0, float(self.grid.max())) if self._rough else 0.0
        planes = [(0.0, 0.0, top)]
        if self._tan > 0.0:
            t = self._tan
            planes.append((t * self._ch, t * self._sh, top - t * self._d0))
        return tuple(planes)

    def height(self, x, y):
        """m, terrain height at (x, y)."""
        return self.height_gradient(float(x), float(y))[0]

    def normal(self, x, y):
        """(3,) unit upward terrain normal at (x, y)."""
        _, gx, gy = self.height_gradient(float(x), float(y))
        inv = 1.0 / math.sqrt(gx * gx + gy * gy + 1.0)
        return np.array([-gx * inv, -gy * inv, inv])

    def friction(self, x, y):
        """1, friction coefficient of the surface at (x, y)."""
        d = float(x) * self._ch + float(y) * self._sh - self._d0
        return self._mu_slope if d > 0.0 else self._mu_flat

    def slope_at(self, x, y):
        """rad, angle between the local terrain normal and world z."""
        _, gx, gy = self.height_gradient(float(x), float(y))
        return math.atan(math.sqrt(gx * gx + gy * gy))
