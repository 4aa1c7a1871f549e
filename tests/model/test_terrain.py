"""Tests for rehearsal.model.terrain: grid mapping, bilinear queries, normals, generators,
files (npz, meshes), Golombek rock statistics and every TerrainError."""
from __future__ import annotations

import dataclasses
import math
import pickle

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from rehearsal.errors import TerrainError
from rehearsal.model.terrain import Terrain, bilinear, bilinear_many, surface_normal
from rehearsal.model.terrain.generators import fractal_surface
from rehearsal.model.terrain.rocks import (
    cumulative_fractional_area, golombek_cfa, golombek_number_density, golombek_q, rock_elevation, sample_rocks,
)

finite = st.floats(-2.0, 2.0, allow_nan=False)


def plane_terrain(a, b, c, shape=(21, 31), res=0.1, origin=(-1.0, -1.5)):
    """Samples of h = a + b x + c y on a grid."""
    x = origin[0] + res * np.arange(shape[0])
    y = origin[1] + res * np.arange(shape[1])
    return Terrain.from_array(a + b * x[:, None] + c * y[None, :], res, origin)


# --- grid mapping -----------------------------------------------------------------------


def test_from_array_index_to_site_coordinates():
    elev = 10.0 * np.arange(4)[:, None] + np.arange(5)[None, :]  # h[i, j] = 10 i + j
    T = Terrain.from_array(elev, 0.5, origin=(1.0, 2.0))
    assert T.shape == (4, 5)
    assert T.bounds == ((1.0, 2.5), (2.0, 4.0))
    np.testing.assert_allclose(T.x, [1.0, 1.5, 2.0, 2.5])
    np.testing.assert_allclose(T.y, [2.0, 2.5, 3.0, 3.5, 4.0])
    for i in range(4):
        for j in range(5):
            assert T.elevation_at(1.0 + 0.5 * i, 2.0 + 0.5 * j) == pytest.approx(10 * i + j, abs=1e-12)
    # x is north along rows: one step north raises h by 10 -> dh/dx = 10/0.5
    assert T.gradient_at(1.7, 2.7) == pytest.approx((20.0, 2.0))
    assert T.name == T.source == "<array>" and T.rocks is None


def test_terrain_is_immutable_and_copies_input():
    elev = np.zeros((3, 3), dtype=np.float32)
    T = Terrain.from_array(elev, 1.0)
    elev[1, 1] = 5.0
    assert T.elevation[1, 1] == 0.0
    assert T.elevation.dtype == np.float64 and T.elevation.flags.c_contiguous
    with pytest.raises(ValueError):
        T.elevation[0, 0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        T.resolution = 2.0
    U = pickle.loads(pickle.dumps(T))
    assert np.array_equal(U.elevation, T.elevation) and not U.elevation.flags.writeable


def test_queries_broadcast():
    T = plane_terrain(0.0, 1.0, 2.0)
    h = T.elevation_at(np.array([[0.0], [0.5]]), np.array([0.0, 0.1, 0.2]))
    assert h.shape == (2, 3)
    np.testing.assert_allclose(h, [[0.0, 0.2, 0.4], [0.5, 0.7, 0.9]], atol=1e-12)
    gx, gy = T.gradient_at(np.zeros(4), np.zeros(4))
    assert gx.shape == gy.shape == (4,)
    assert T.normal_at(np.zeros((2, 3)), 0.0).shape == (2, 3, 3)
    assert isinstance(T.elevation_at(0.1, 0.1), float)


# --- bilinear interpolation -------------------------------------------------------------


@settings(max_examples=40, deadline=None)
@given(a=finite, b=finite, c=finite, u=st.floats(0, 1), v=st.floats(0, 1))
def test_bilinear_exact_on_planes(a, b, c, u, v):
    T = plane_terrain(a, b, c)
    (x0, x1), (y0, y1) = T.bounds
    x, y = x0 + u * (x1 - x0), y0 + v * (y1 - y0)
    assert T.elevation_at(x, y) == pytest.approx(a + b * x + c * y, abs=1e-12)
    gx, gy = T.gradient_at(x, y)
    assert gx == pytest.approx(b, abs=1e-11) and gy == pytest.approx(c, abs=1e-11)


def test_bilinear_exact_on_saddle_and_compiled_matches_python():
    # h = x y is bilinear, so interpolation is exact inside each cell.
    res, origin = 0.25, (-1.0, -1.0)
    x = origin[0] + res * np.arange(9)
    y = origin[1] + res * np.arange(9)
    T = Terrain.from_array(x[:, None] * y[None, :], res, origin)
    rng = np.random.default_rng(1)
    px, py = rng.uniform(-1, 1, 200), rng.uniform(-1, 1, 200)
    np.testing.assert_allclose(T.elevation_at(px, py), px * py, atol=1e-12)
    for k in range(20):
        compiled = bilinear(*T.kernel_args, px[k], py[k])
        python = bilinear.py_func(*T.kernel_args, px[k], py[k])
        np.testing.assert_allclose(compiled, python, atol=1e-14)
    h, gx, gy = bilinear_many(*T.kernel_args, px, py)
    np.testing.assert_allclose(h, px * py, atol=1e-12)


def test_off_map_clamps_to_edge_and_contains_says_so():
    T = plane_terrain(0.3, 1.0, -2.0)  # x in [-1, 1], y in [-1.5, 1.5]
    assert T.contains(1.0, 1.5) and T.contains(-1.0, -1.5) and T.contains(0.0, 0.0)
    assert not T.contains(1.01, 0.0) and not T.contains(0.0, -1.6) and not T.contains(np.nan, 0.0)
    np.testing.assert_array_equal(T.contains(np.array([0.0, 5.0]), 0.0), [True, False])
    assert T.elevation_at(3.0, 0.5) == pytest.approx(T.elevation_at(1.0, 0.5))
    assert T.gradient_at(3.0, 0.5) == pytest.approx((0.0, -2.0))   # x clamped: no x slope
    assert T.gradient_at(-3.0, 9.0) == pytest.approx((0.0, 0.0))
    assert T.gradient_at(1.0, 0.5) == pytest.approx((1.0, -2.0))   # on the edge: one-sided slope
    assert math.isnan(T.elevation_at(np.nan, 0.0))


def test_contains_all_is_contains_of_every_point():
    """contains_all (Python numbers, deep-sim's per-update test) against contains."""
    T = plane_terrain(0.3, 1.0, -2.0)  # x in [-1, 1], y in [-1.5, 1.5]
    rng = np.random.default_rng(5)
    edges = [-1.0, 1.0, -1.5, 1.5, np.nextafter(1.0, 2.0), np.nextafter(-1.5, -2.0), np.nan]
    for _ in range(300):
        pts = rng.uniform(-1.2, 1.2, (6, 3)) * [1.0, 1.5, 1.0]
        for k in rng.integers(0, 6, rng.integers(0, 3)):
            pts[k, rng.integers(0, 2)] = edges[rng.integers(len(edges))]
        expected = bool(np.all(T.contains(pts[:, 0], pts[:, 1])))
        assert T.contains_all(pts) is expected and T.contains_all(pts.tolist()) is expected
    assert T.contains_all(np.zeros((0, 3)))


# --- normals (site frame, z down) -------------------------------------------------------


@pytest.mark.parametrize("slope_deg", [0.0, 5.0, 20.0, 35.0])
@pytest.mark.parametrize("aspect_deg", [0.0, 45.0, 90.0, 200.0, 315.0])
def test_normal_of_tilted_plane(slope_deg, aspect_deg):
    s, a = math.radians(slope_deg), math.radians(aspect_deg)
    # Plane descending towards azimuth a: h = -tan(s) (x cos a + y sin a).
    T = plane_terrain(0.0, -math.tan(s) * math.cos(a), -math.tan(s) * math.sin(a))
    n = T.normal_at(0.13, -0.41)
    np.testing.assert_allclose(n, [math.sin(s) * math.cos(a), math.sin(s) * math.sin(a), -math.cos(s)], atol=1e-12)
    assert np.linalg.norm(n) == pytest.approx(1.0) and n[2] < 0.0
    # Perpendicular to both surface tangents; a site point on the ground is (x, y, -h).
    gx, gy = T.gradient_at(0.13, -0.41)
    assert np.dot(n, [1.0, 0.0, -gx]) == pytest.approx(0.0, abs=1e-12)
    assert np.dot(n, [0.0, 1.0, -gy]) == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(surface_normal(gx, gy), n, atol=1e-12)


# --- generator specs --------------------------------------------------------------------


@pytest.mark.parametrize("aspect_deg", [0.0, 90.0, 135.0, 270.0])
def test_plane_spec_faces_downhill_towards_aspect(aspect_deg):
    T = Terrain.load(f"plane:slope=20,aspect={aspect_deg},size=4,resolution=0.1")
    np.testing.assert_allclose(T.bounds, [[-2.0, 2.0], [-2.0, 2.0]], atol=1e-12)
    assert T.elevation_at(0.0, 0.0) == pytest.approx(0.0, abs=1e-12)
    a = math.radians(aspect_deg)
    down = np.array([math.cos(a), math.sin(a)])  # (north, east) of the aspect azimuth
    drop = T.elevation_at(0.0, 0.0) - T.elevation_at(*down)
    assert drop == pytest.approx(math.tan(math.radians(20.0)), abs=1e-12)
    gx, gy = T.gradient_at(0.3, 0.2)
    np.testing.assert_allclose(-np.array([gx, gy]) / math.hypot(gx, gy), down, atol=1e-12)
    n = T.normal_at(0.3, 0.2)
    np.testing.assert_allclose(n[:2] / np.linalg.norm(n[:2]), down, atol=1e-12)  # normal leans downhill


def test_plane_east_facing_example():
    T = Terrain.load("plane:slope=20,aspect=90")
    t = math.tan(math.radians(20.0))
    assert T.elevation_at(0.0, 1.0) == pytest.approx(-t)   # lower to the east
    assert T.elevation_at(0.0, -1.0) == pytest.approx(t)
    assert T.elevation_at(1.0, 0.0) == pytest.approx(0.0, abs=1e-12)
    assert T.shape == (201, 201) and T.resolution == 0.05 and T.name == "plane:slope=20,aspect=90"
    assert Terrain.load("plane").elevation.max() == 0.0  # bare name, all defaults


def test_step_shape():
    T = Terrain.load("step:height=0.25,x=1.0,resolution=0.05")
    res = T.resolution
    assert np.all(T.elevation[T.x < 1.0 - 1e-9] == 0.0)
    assert np.all(T.elevation[T.x > 1.0 + 1e-9] == 0.25)
    assert T.elevation_at(1.0 - 1.5 * res, 0.3) == 0.0
    assert T.elevation_at(1.0 + 1.5 * res, -0.3) == 0.25
    D = Terrain.load("step")
    assert D.elevation_at(0.9, 0.0) == 0.0 and D.elevation_at(1.1, 0.0) == pytest.approx(0.2)


def test_ramp_shape():
    T = Terrain.load("ramp:slope=15,start=0.5,length=2,size=8,resolution=0.05")
    t = math.tan(math.radians(15.0))
    assert T.elevation_at(-2.0, 1.0) == 0.0 and T.elevation_at(0.5, 0.0) == pytest.approx(0.0, abs=1e-12)
    for x in [0.7, 1.3, 2.2]:
        assert T.elevation_at(x, 0.4) == pytest.approx(t * (x - 0.5), abs=1e-12)
        assert T.gradient_at(x, 0.4) == pytest.approx((t, 0.0), abs=1e-9)
    assert T.elevation_at(3.5, 0.0) == pytest.approx(2.0 * t) and T.gradient_at(3.5, 0.0) == pytest.approx((0.0, 0.0))


def test_fractal_rms_and_hurst():
    T = Terrain.load("fractal:rms=0.04,hurst=0.7,seed=3,size=25.6,resolution=0.05")
    h = T.elevation
    assert h.mean() == pytest.approx(0.0, abs=1e-12)
    assert np.sqrt(np.mean(h * h)) == pytest.approx(0.04, rel=1e-9)
    for hurst in (0.5, 0.8):  # structure function ~ lag^(2H)
        f = fractal_surface((512, 512), 0.05, 0.02, hurst, np.random.default_rng(7))
        lags = np.array([1, 2, 4, 8, 16])
        S = [np.mean((f[l:] - f[:-l]) ** 2) + np.mean((f[:, l:] - f[:, :-l]) ** 2) for l in lags]
        assert np.polyfit(np.log(lags), np.log(S), 1)[0] / 2 == pytest.approx(hurst, abs=0.12)
    assert np.array_equal(Terrain.load("fractal:seed=3").elevation, Terrain.load("fractal:seed=3").elevation)
    assert not np.array_equal(Terrain.load("fractal:seed=3").elevation, Terrain.load("fractal:seed=4").elevation)


def test_roughness_adds_to_any_generator():
    base = Terrain.load("plane:slope=10,aspect=30,size=12.8")
    rough = Terrain.load("plane:slope=10,aspect=30,size=12.8,roughness=0.01,seed=5")
    d = rough.elevation - base.elevation
    assert np.sqrt(np.mean(d * d)) == pytest.approx(0.01, rel=1e-9)
    r0 = Terrain.load("rocks:k=0.1,seed=2,size=10")
    r1 = Terrain.load("rocks:k=0.1,seed=2,size=10,roughness=0.005")
    assert np.array_equal(r0.rocks, r1.rocks)  # independent random streams


# --- Golombek rock model ----------------------------------------------------------------


def _cfa_relative_std(k, D, area):
    """Relative standard deviation of the measured fractional area of rocks >= D over
    ``area`` (compound Poisson: var = area * int_D^inf -F'(x) * pi x^2/4 dx / area^2)."""
    q = float(golombek_q(k))
    var = quad(lambda x: k * q * math.exp(-q * x) * math.pi * x * x / 4.0, D, math.inf)[0] / area
    return math.sqrt(var) / float(golombek_cfa(k, D))


def test_number_density_closed_form_matches_integral():
    for k in (0.05, 0.2):
        q = float(golombek_q(k))
        n = lambda x: 4 * k * q * math.exp(-q * x) / (math.pi * x * x)  # -F'(D) / (pi D^2/4)
        for D in (0.1, 0.3, 1.0):
            assert golombek_number_density(k, D) == pytest.approx(quad(n, D, math.inf)[0], rel=1e-8)


@pytest.mark.parametrize("k", [0.05, 0.20])
def test_rock_field_follows_golombek_cumulative_area(k):
    diameters = np.array([0.1, 0.2, 0.3, 0.5])
    side, fields = 50.0, 40
    bounds = ((-side / 2, side / 2), (-side / 2, side / 2))
    rng = np.random.default_rng(12345)
    rock_lists = [sample_rocks(k, bounds, rng, dmin=0.1) for _ in range(fields)]
    # Pooled over 40 fields of 50 m x 50 m: worst relative std (k=0.05, D=0.5) is ~3 %.
    pooled = cumulative_fractional_area(np.vstack(rock_lists), fields * side * side, diameters)
    np.testing.assert_allclose(pooled, golombek_cfa(k, diameters), rtol=0.10)
    # One 50 m x 50 m field: within 10 %, widened to 3 sigma where one field is too small
    # for 10 % to be meaningful (k=0.05: sigma is 3.7 % at D=0.1, 20 % at D=0.5).
    one = cumulative_fractional_area(rock_lists[0], side * side, diameters)
    rtol = np.array([max(0.10, 3 * _cfa_relative_std(k, D, side * side)) for D in diameters])
    assert np.all(np.abs(one / golombek_cfa(k, diameters) - 1.0) < rtol)
    # Rock count is Poisson with the implied number density.
    expected = golombek_number_density(k, 0.1) * side * side
    counts = np.array([len(r) for r in rock_lists])
    assert abs(counts.mean() - expected) < 4 * math.sqrt(expected / fields)
    assert all(np.all(r[:, 2] >= 0.1) for r in rock_lists)


def test_rocks_spec_keeps_its_rock_list_and_rock_stats():
    T = Terrain.load("rocks:k=0.2,seed=9,size=50,resolution=0.25")
    assert T.rocks.shape[1] == 3 and not T.rocks.flags.writeable
    (x0, x1), (y0, y1) = T.bounds
    assert np.all((T.rocks[:, 0] >= x0) & (T.rocks[:, 0] <= x1) & (T.rocks[:, 1] >= y0) & (T.rocks[:, 1] <= y1))
    D = np.array([0.1, 0.2, 0.3])
    np.testing.assert_allclose(T.rock_stats(D), golombek_cfa(0.2, D), rtol=0.10)
    # The rock list does not depend on the raster resolution (statistics need no fine raster).
    assert np.array_equal(T.rocks, Terrain.load("rocks:k=0.2,seed=9,size=50,resolution=0.5").rocks)
    assert len(Terrain.load("rocks:k=0.2,seed=10,size=50,resolution=0.5").rocks) != len(T.rocks)
    assert len(Terrain.load("rocks:k=0,size=5").rocks) == 0


def test_rock_raster_coverage_matches_poisson_discs():
    # Discs placed at random cover 1 - exp(-F_total) of the ground (Boolean model).
    T = Terrain.load("rocks:k=0.2,seed=4,size=30,resolution=0.05")
    covered = np.mean(T.elevation > 0.0)
    total = cumulative_fractional_area(T.rocks, 30.0 * 30.0, [0.0])[0]
    assert covered == pytest.approx(1.0 - math.exp(-total), rel=0.05)
    assert T.elevation.max() <= 0.5 * T.rocks[:, 2].max() + 1e-12


def test_rock_shape_is_half_ellipsoid():
    rock = np.array([[0.0, 0.0, 0.4]])
    h = rock_elevation((81, 81), 0.01, (-0.4, -0.4), rock)
    T = Terrain.from_array(h, 0.01, (-0.4, -0.4))
    assert T.elevation_at(0.0, 0.0) == pytest.approx(0.2)               # height 0.5 D
    assert T.elevation_at(0.1, 0.0) == pytest.approx(0.2 * math.sqrt(0.75))
    assert T.elevation_at(0.0, 0.21) == 0.0
    flat = rock_elevation((81, 81), 0.01, (-0.4, -0.4), rock, height_ratio=0.25)
    assert flat.max() == pytest.approx(0.1)
    two = rock_elevation((81, 81), 0.01, (-0.4, -0.4), np.array([[0.0, 0.0, 0.4], [0.05, 0.0, 0.2]]))
    assert np.array_equal(two, np.maximum(h, rock_elevation((81, 81), 0.01, (-0.4, -0.4), [[0.05, 0.0, 0.2]])))


# --- files -------------------------------------------------------------------------------


def test_npz_round_trip(tmp_path):
    T = Terrain.load("rocks:k=0.1,seed=1,size=4,roughness=0.003")
    path = T.save(tmp_path / "t.npz")
    U = Terrain.load(path)
    assert np.array_equal(U.elevation, T.elevation) and U.resolution == T.resolution
    assert U.origin == T.origin and np.array_equal(U.rocks, T.rocks)
    assert U.name == str(path)
    V = Terrain.load(str(Terrain.from_array(np.ones((3, 4)), 0.2, (5.0, 6.0)).save(tmp_path / "u.npz")))
    assert V.origin == (5.0, 6.0) and V.rocks is None
    np.savez(tmp_path / "no_origin.npz", elevation=np.ones((2, 2)), resolution=0.5)
    assert Terrain.load(tmp_path / "no_origin.npz").origin == (0.0, 0.0)
    assert Terrain.load(T) is T


def _plane_mesh(h, xs, ys):
    """A triangulated grid over xs x ys with z = h(x, y) (mesh axes: x north, y east, z up)."""
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    v = np.column_stack([X.ravel(), Y.ravel(), h(X, Y).ravel()])
    ny = len(ys)
    faces = []
    for i in range(len(xs) - 1):
        for j in range(ny - 1):
            a, b, c, d = i * ny + j, (i + 1) * ny + j, (i + 1) * ny + j + 1, i * ny + j + 1
            faces += [[a, b, c], [a, c, d]]
    return trimesh.Trimesh(v, np.array(faces), process=False)


def tilted(x, y):
    return 0.1 + 0.2 * x - 0.15 * y


@pytest.mark.parametrize("ext", [".obj", ".ply", ".stl", ".glb"])
def test_mesh_rasterisation_recovers_plane(tmp_path, ext):
    path = tmp_path / f"plane{ext}"
    _plane_mesh(tilted, np.linspace(0, 2, 5), np.linspace(0, 3, 7)).export(path)
    T = Terrain.load(path)
    assert T.origin == pytest.approx((0.0, 0.0), abs=1e-6) and T.shape == (41, 61) and T.resolution == 0.05
    X, Y = np.meshgrid(T.x, T.y, indexing="ij")
    assert np.max(np.abs(T.elevation - tilted(X, Y))) < 1e-3
    C = Terrain.from_mesh(path, resolution=0.1)
    assert C.shape == (21, 31)
    assert abs(C.elevation_at(1.234, 2.1) - tilted(1.234, 2.1)) < 1e-3


def test_mesh_rasterisation_tilted_box_top(tmp_path):
    R = trimesh.transformations.rotation_matrix(math.radians(10.0), [0, 1, 0])
    box = trimesh.creation.box(extents=(2.0, 3.0, 0.5), transform=R)
    box.apply_translation([5.0, -1.0, 1.0])
    path = tmp_path / "box.stl"
    box.export(path)
    T = Terrain.load(path, resolution=0.02)
    n = R[:3, :3] @ [0.0, 0.0, 1.0]
    p = R[:3, :3] @ [0.0, 0.0, 0.25] + [5.0, -1.0, 1.0]
    X, Y = np.meshgrid(T.x, T.y, indexing="ij")
    top = p[2] - (n[0] * (X - p[0]) + n[1] * (Y - p[1])) / n[2]
    inner = (np.abs(X - 5.0) < 0.8) & (np.abs(Y + 1.0) < 1.3)
    assert np.max(np.abs(T.elevation - top)[inner]) < 1e-3
    assert T.elevation_at(5.0, -1.0) == pytest.approx(1.0 + 0.25 / math.cos(math.radians(10.0)), abs=1e-3)


def test_mesh_frames_and_small_holes(tmp_path):
    mesh = _plane_mesh(tilted, np.linspace(0, 2, 41), np.linspace(0, 3, 61))
    mirrored = mesh.copy()
    mirrored.vertices[:, 1] *= -1.0  # MuJoCo world axes: y west
    mirrored.export(tmp_path / "mj.ply")
    T = Terrain.from_mesh(tmp_path / "mj.ply", resolution=0.05, frame="mujoco")
    X, Y = np.meshgrid(T.x, T.y, indexing="ij")
    assert np.max(np.abs(T.elevation - tilted(X, Y))) < 1e-6  # PLY stores float32
    holed = trimesh.Trimesh(mesh.vertices, np.delete(mesh.faces, [1000, 1001], axis=0), process=False)
    holed.export(tmp_path / "holed.ply")
    H = Terrain.from_mesh(tmp_path / "holed.ply", resolution=0.02)  # a few points filled by nearest
    X, Y = np.meshgrid(H.x, H.y, indexing="ij")
    assert np.all(np.isfinite(H.elevation)) and np.max(np.abs(H.elevation - tilted(X, Y))) < 0.02


# --- bad input: every TerrainError names what is wrong -----------------------------------


@pytest.mark.parametrize("elevation, resolution, origin, words", [
    (np.array([[0.0, np.nan], [1.0, 2.0]]), 0.1, (0, 0), ["NaN/inf", "(0, 1)"]),
    (np.array([[0.0, np.inf], [1.0, 2.0]]), 0.1, (0, 0), ["NaN/inf"]),
    (np.zeros((1, 5)), 0.1, (0, 0), ["1x5", "2x2"]),
    (np.zeros((3, 3, 3)), 0.1, (0, 0), ["2-D", "(3, 3, 3)"]),
    (np.zeros(4), 0.1, (0, 0), ["2-D"]),
    ([["a", "b"], ["c", "d"]], 0.1, (0, 0), ["numeric"]),
    (np.zeros((3, 3)), 0.0, (0, 0), ["resolution", "0.0"]),
    (np.zeros((3, 3)), -0.5, (0, 0), ["resolution", "-0.5"]),
    (np.zeros((3, 3)), float("nan"), (0, 0), ["resolution", "nan"]),
    (np.zeros((3, 3)), float("inf"), (0, 0), ["resolution", "inf"]),
    (np.zeros((3, 3)), "fine", (0, 0), ["resolution", "'fine'"]),
    (np.zeros((3, 3)), True, (0, 0), ["resolution", "True"]),
    (np.zeros((3, 3)), 0.1, (0, 0, 0), ["origin"]),
    (np.zeros((3, 3)), 0.1, (np.nan, 0), ["origin"]),
])
def test_bad_arrays(elevation, resolution, origin, words):
    with pytest.raises(TerrainError) as e:
        Terrain.from_array(elevation, resolution, origin, name="mymap")
    for w in ["mymap", *words]:
        assert w in str(e.value)


@pytest.mark.parametrize("spec, words", [
    ("hills:height=2", ["unknown terrain generator 'hills'", "hills:height=2", "plane"]),
    ("plane:slop=3", ["unknown key 'slop'", "plane:slop=3", "slope"]),
    ("plane:slope=abc", ["'abc'", "'slope'", "not a number", "plane:slope=abc"]),
    ("plane:slope", ["'slope'", "not key=value"]),
    ("plane:slope=3,slope=4", ["'slope' given twice"]),
    ("plane:slope=95", ["'95'", "(-90, 90)"]),
    ("plane:slope=nan", ["'nan'", "slope"]),
    ("rocks:seed=1.5", ["'1.5'", "'seed'", "integer"]),
    ("rocks:seed=-1", ["'-1'", "'seed'"]),
    ("rocks:k=2", ["'2'", "'k'", "[0, 1]"]),
    ("rocks:dmin=0.5,dmax=0.2", ["dmax", "dmin", "rocks:dmin=0.5,dmax=0.2"]),
    ("fractal:hurst=1.5", ["'hurst'", "(0, 1)"]),
    ("step:resolution=0", ["'resolution'", "> 0"]),
    ("step:size=0.01,resolution=0.05", ["fewer than 2", "step:size=0.01"]),
    ("step:size=1000,resolution=0.01", ["more than", "coarser"]),
])
def test_bad_specs(spec, words):
    with pytest.raises(TerrainError) as e:
        Terrain.load(spec)
    for w in words:
        assert w in str(e.value)


def test_bad_files(tmp_path):
    cases = []
    cases.append((tmp_path / "missing.npz", ["not found", "missing.npz"]))
    cases.append((tmp_path / "missing.obj", ["not found", "missing.obj"]))
    cases.append((str(tmp_path / "nothing_here"), ["not found", "nothing_here"]))
    (tmp_path / "map.txt").write_text("1 2 3")
    cases.append((tmp_path / "map.txt", ["unsupported", "'.txt'", "map.txt"]))
    np.savez(tmp_path / "noelev.npz", height=np.zeros((3, 3)), resolution=0.1)
    cases.append((tmp_path / "noelev.npz", ["no 'elevation'", "height", "noelev.npz"]))
    np.savez(tmp_path / "nores.npz", elevation=np.zeros((3, 3)))
    cases.append((tmp_path / "nores.npz", ["no 'resolution'", "nores.npz"]))
    np.savez(tmp_path / "nanmap.npz", elevation=np.full((3, 3), np.nan), resolution=0.1)
    cases.append((tmp_path / "nanmap.npz", ["NaN/inf", "nanmap.npz"]))
    (tmp_path / "corrupt.npz").write_bytes(b"not a zip file")
    cases.append((tmp_path / "corrupt.npz", ["not an .npz archive", "corrupt.npz"]))
    (tmp_path / "garbage.stl").write_text("garbage")
    cases.append((tmp_path / "garbage.stl", ["garbage.stl"]))
    (tmp_path / "garbage.glb").write_bytes(b"\x00\x01garbage")
    cases.append((tmp_path / "garbage.glb", ["garbage.glb"]))
    mesh = _plane_mesh(tilted, np.linspace(0, 2, 41), np.linspace(0, 3, 61))
    centre = mesh.triangles_center
    keep = ~((np.abs(centre[:, 0] - 1.0) < 0.5) & (np.abs(centre[:, 1] - 1.5) < 0.5))
    trimesh.Trimesh(mesh.vertices, mesh.faces[keep], process=False).export(tmp_path / "holed.ply")
    cases.append((tmp_path / "holed.ply", ["does not cover", "holed.ply", "%"]))
    for source, words in cases:
        with pytest.raises(TerrainError) as e:
            Terrain.load(source)
        for w in words:
            assert w in str(e.value), (source, str(e.value))


def test_other_bad_calls(tmp_path):
    mesh = tmp_path / "p.obj"
    _plane_mesh(tilted, np.linspace(0, 2, 5), np.linspace(0, 3, 7)).export(mesh)
    with pytest.raises(TerrainError, match="does not cover"):
        Terrain.from_mesh(mesh, bounds=((0.0, 4.0), (0.0, 3.0)))
    with pytest.raises(TerrainError, match="resolution"):
        Terrain.from_mesh(mesh, resolution=-1.0)
    with pytest.raises(TerrainError, match="unknown mesh frame"):
        Terrain.from_mesh(mesh, frame="enu")
    with pytest.raises(TerrainError, match="only applies to mesh"):
        Terrain.load("plane:slope=3", resolution=0.1)
    with pytest.raises(TerrainError, match="no rock list"):
        Terrain.load("plane").rock_stats([0.1])
    with pytest.raises(TerrainError, match=r"\.npz"):
        Terrain.load("plane").save(tmp_path / "t.json")
    with pytest.raises(TerrainError, match="cannot write"):
        Terrain.load("plane").save(tmp_path / "no_dir" / "t.npz")
    with pytest.raises(TerrainError, match="cannot make a terrain"):
        Terrain.load(42)
    assert issubclass(TerrainError, ValueError)
