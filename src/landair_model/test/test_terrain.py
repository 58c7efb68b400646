"""Terrain: ramp geometry against trigonometry, friction per surface, ISO 8608 roughness PSD."""
import math

import numpy as np
import pytest

from landair_model.terrain import (Terrain, TerrainParams, iso8608_gd0, iso8608_psd,
                                   roughness_grid)


@pytest.mark.parametrize('deg,heading,start', [(10.0, 0.0, 2.0), (30.0, 0.7, -1.0),
                                               (35.0, -2.5, 0.0), (0.0, 1.0, 3.0)])
def test_ramp_height_normal_and_angle(deg, heading, start):
    t = Terrain(TerrainParams(slope_deg=deg, slope_heading=heading, slope_start=start,
                              friction_flat=0.8, friction_slope=0.4))
    th = math.radians(deg)
    u = np.array([math.cos(heading), math.sin(heading)])
    side = np.array([-u[1], u[0]])
    for dist in (start - 3.0, start - 0.01, start + 0.01, start + 4.0):
        for lateral in (-2.0, 0.0, 5.0):
            x, y = dist * u + lateral * side
            on_ramp = dist > start
            expect = math.tan(th) * (dist - start) if on_ramp else 0.0
            assert t.height(x, y) == pytest.approx(expect, abs=1e-12)
            n = t.normal(x, y)
            if on_ramp:
                ref = [-math.sin(th) * u[0], -math.sin(th) * u[1], math.cos(th)]
                assert n == pytest.approx(ref, abs=1e-12)
                assert t.slope_at(x, y) == pytest.approx(th, abs=1e-12)
                assert t.friction(x, y) == 0.4
            else:
                assert n == pytest.approx([0.0, 0.0, 1.0])
                assert t.slope_at(x, y) == 0.0
                assert t.friction(x, y) == 0.8


def test_surface_bundles_height_gradient_and_friction():
    t = Terrain(TerrainParams(slope_deg=20.0, slope_start=1.0, friction_slope=0.5))
    h, gx, gy, mu = t.surface(3.0, 0.5)
    assert h == pytest.approx(2.0 * math.tan(math.radians(20.0)))
    assert (gx, gy) == pytest.approx((math.tan(math.radians(20.0)), 0.0))
    assert mu == 0.5


def test_iso_class_levels():
    assert iso8608_gd0('A') == pytest.approx(16e-6)
    assert iso8608_gd0('C') == pytest.approx(256e-6)
    assert iso8608_gd0('H') == pytest.approx(16e-6 * 4 ** 7)
    assert iso8608_psd(0.2, 'B') == pytest.approx(64e-6 / 4.0)


def section_psd(grid, dx):
    """One-sided periodogram of the rows (x sections), averaged over rows."""
    n = grid.shape[1]
    spec = np.fft.rfft(grid, axis=1)
    psd = 2.0 * dx / n * np.abs(spec) ** 2
    return np.fft.rfftfreq(n, dx)[1:-1], psd.mean(axis=0)[1:-1]


@pytest.mark.parametrize('cls', ['B', 'D'])
def test_roughness_sections_follow_the_iso_psd(cls):
    params = TerrainParams(roughness_class=cls, seed=7, roughness_grid_points=512,
                           roughness_resolution=0.05)
    grid = roughness_grid(params)
    n, psd = section_psd(grid, 0.05)
    band = (n >= 0.1) & (n <= 1.0)
    slope, intercept = np.polyfit(np.log(n[band]), np.log(psd[band]), 1)
    assert slope == pytest.approx(-2.0, abs=0.15)
    # level: mean of psd / G_d over the band, 512 rows averaged -> a few percent scatter
    ratio = np.mean(psd[band] / iso8608_psd(n[band], cls))
    assert ratio == pytest.approx(1.0, abs=0.12)
    # nothing above the band limit
    assert np.all(psd[n > params.roughness_n_max * 1.05] < 1e-6 * psd[band].max())


def test_roughness_amplitude_scales_with_the_class():
    # one class up is 4x G_d(n0), i.e. exactly 2x the heights for the same random phases
    grids = {c: roughness_grid(TerrainParams(roughness_class=c, seed=1,
                                             roughness_grid_points=128)) for c in 'ABCD'}
    for lo, hi in zip('ABC', 'BCD'):
        assert grids[hi] == pytest.approx(2.0 * grids[lo], rel=1e-9, abs=1e-15)
    assert abs(grids['C'].mean()) < 1e-12
    assert not roughness_grid(TerrainParams(roughness_grid_points=64)).any()


def test_roughness_is_seeded_and_deterministic():
    a = roughness_grid(TerrainParams(roughness_class='C', seed=5, roughness_grid_points=128))
    b = roughness_grid(TerrainParams(roughness_class='C', seed=5, roughness_grid_points=128))
    c = roughness_grid(TerrainParams(roughness_class='C', seed=6, roughness_grid_points=128))
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_rough_terrain_interpolates_the_grid_and_tiles_periodically():
    p = TerrainParams(roughness_class='D', seed=2, roughness_grid_points=64,
                      roughness_resolution=0.1)
    t = Terrain(p)
    g = t.grid
    assert t.height(0.3, 0.5) == pytest.approx(g[5, 3])        # row = y index, column = x
    assert t.height(0.35, 0.5) == pytest.approx(0.5 * (g[5, 3] + g[5, 4]))
    period = 6.4
    assert t.height(0.37 + period, 1.23 - 2 * period) == pytest.approx(t.height(0.37, 1.23))
    # the gradient is the bilinear patch's: compare with a central difference inside a cell
    h, gx, gy = t.height_gradient(0.34, 0.52)
    eps = 1e-6
    assert gx == pytest.approx((t.height(0.34 + eps, 0.52) - t.height(0.34 - eps, 0.52))
                               / (2 * eps), rel=1e-5)
    assert gy == pytest.approx((t.height(0.34, 0.52 + eps) - t.height(0.34, 0.52 - eps))
                               / (2 * eps), rel=1e-5)


def test_roughness_adds_to_the_ramp():
    flat = Terrain(TerrainParams(roughness_class='C', seed=3, roughness_grid_points=64))
    ramp = Terrain(TerrainParams(roughness_class='C', seed=3, roughness_grid_points=64,
                                 slope_deg=15.0, slope_start=0.0))
    for x, y in [(1.0, 0.2), (2.5, -1.0)]:
        assert ramp.height(x, y) == pytest.approx(flat.height(x, y)
                                                  + x * math.tan(math.radians(15.0)))


@pytest.mark.parametrize('params', [
    TerrainParams(roughness_class='D', seed=3, roughness_grid_points=64, slope_deg=12.0,
                  slope_start=1.0, slope_heading=0.4, friction_slope=0.3),
    TerrainParams(slope_deg=12.0, slope_start=1.0, slope_heading=0.4, friction_slope=0.3),
    TerrainParams()])
def test_fast_surface_paths_equal_the_reference_evaluation(params):
    t = Terrain(params)
    rng = np.random.default_rng(0)
    for x, y in rng.uniform(-40.0, 40.0, (500, 2)):
        h, gx, gy = t.height_gradient(x, y)
        assert t.surface(x, y) == pytest.approx((h, gx, gy, t.friction(x, y)), rel=1e-12,
                                                abs=1e-15)


@pytest.mark.parametrize('tp', [TerrainParams(), TerrainParams(slope_deg=30.0, slope_heading=0.7,
                                                               slope_start=2.0),
                                TerrainParams(slope_deg=12.0, slope_heading=-2.0,
                                              roughness_class='D', seed=4,
                                              roughness_grid_points=128)])
def test_bounding_planes_bound_the_height_field_from_above(tp):
    terrain = Terrain(tp)
    planes = terrain.bounding_planes()
    assert planes[0][:2] == (0.0, 0.0)                  # the flat plane comes first
    rng = np.random.default_rng(0)
    pts = rng.uniform(-20.0, 20.0, (4000, 2))
    gap = [max(a * x + b * y + c for a, b, c in planes) - terrain.height(x, y) for x, y in pts]
    assert min(gap) >= -1e-12
    if tp.roughness_class is None:
        assert min(gap) == pytest.approx(0.0, abs=1e-12)    # exact: the ramp is max of planes
    else:
        # lifted by the roughness maximum only
        assert min(gap) < 0.5 * (terrain.grid.max() - terrain.grid.min())
