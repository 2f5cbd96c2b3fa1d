"""The ring view's pure-numpy geometry: angles, radii, arrows, colours, object mesh, surface."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh.resources
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from backend.view import geometry as geo
from backend.view.colormap import viridis_rgb
from backend.view.spacetime import (
    SampleHistory,
    SurfaceLayout,
    data_span_s,
    front_wall,
    surface_faces,
    surface_geometry,
)

DISP = arrays(np.float64, 5, elements=st.floats(-3e-3, 31.2e-3))
FORCE = arrays(np.float64, 5, elements=st.floats(-0.1, 5.0))


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """v rotated by the unit quaternion q = (w, x, y, z): v + 2w(u×v) + 2u×(u×v)."""
    w, u = q[0], q[1:]
    return v + 2 * w * np.cross(u, v) + 2 * np.cross(u, np.cross(u, v))


def test_bellow_angles_are_two_pi_i_over_five():
    expected = [0.0, 0.4 * math.pi, 0.8 * math.pi, 1.2 * math.pi, 1.6 * math.pi]
    np.testing.assert_allclose(geo.bellow_angles_rad(), expected)


def test_yaw_quaternion_turns_local_x_onto_each_ray():
    angles = geo.bellow_angles_rad()
    for q, ray in zip(geo.yaw_wxyz(angles), geo.radial_units(angles), strict=True):
        np.testing.assert_allclose(np.linalg.norm(q), 1.0)
        np.testing.assert_allclose(rotate(q, np.array([1.0, 0, 0])), ray, atol=1e-12)


def test_tip_radius_at_the_paper_displacements():
    # Relaxed: the 52 mm lumen; 80 % occlusion at 20.8 mm leaves 10.4 mm across (model.md §1).
    r = geo.tip_radius_m(np.array([0.0, 20.8e-3, 31.2e-3, -2e-3, 14.75e-3]))
    np.testing.assert_allclose(r, [26e-3, 5.2e-3, -5.2e-3, 28e-3, 11.25e-3], atol=1e-15)


@given(DISP)
def test_tips_lie_on_their_rays_at_r0_minus_x(disp):
    tips = geo.tip_points_m(disp, z_m=1e-3)
    radius = np.hypot(tips[:, 0], tips[:, 1])
    r_expected = 26e-3 - disp
    np.testing.assert_allclose(np.where(r_expected >= 0, radius, -radius), r_expected, atol=1e-15)
    ahead = r_expected > 1e-6
    angle = np.mod(np.arctan2(tips[:, 1], tips[:, 0]), 2 * math.pi)
    np.testing.assert_allclose(angle[ahead], geo.bellow_angles_rad()[ahead], atol=1e-9)
    assert np.all(tips[:, 2] == 1e-3)


@given(DISP)
def test_bellow_body_spans_tip_to_base(disp):
    centres, lengths = geo.bellow_bodies_m(disp)
    rays = geo.radial_units(geo.bellow_angles_rad())
    inner = centres - 0.5 * lengths[:, None] * rays
    outer = centres + 0.5 * lengths[:, None] * rays
    np.testing.assert_allclose(outer, geo.BASE_RADIUS_M * rays, atol=1e-15)
    np.testing.assert_allclose(inner, geo.tip_points_m(disp), atol=1e-15)
    np.testing.assert_allclose(lengths, geo.BASE_RADIUS_M - 26e-3 + disp, atol=1e-15)


@given(DISP, FORCE)
def test_force_arrows_point_outward_with_length_proportional_to_force(disp, force):
    arrows = geo.force_arrows_m(disp, force, 0.02, z_m=5e-3)
    start, end = arrows[:, 0], arrows[:, 1]
    np.testing.assert_allclose(start[:, :2], geo.tip_points_m(disp)[:, :2], atol=1e-15)
    assert np.all(arrows[:, :, 2] == 5e-3)
    rays = geo.radial_units(geo.bellow_angles_rad())
    expected = 0.02 * np.maximum(force, 0)[:, None] * rays
    np.testing.assert_allclose(end - start, expected, atol=1e-15)


def test_colormap_endpoints_and_clipping():
    rgb = viridis_rgb([-1.0, 0.0, 0.5, 1.0, 7.0, np.nan], vmax=1.0)
    assert tuple(rgb[1]) == (68, 1, 84) and tuple(rgb[0]) == (68, 1, 84)
    assert tuple(rgb[3]) == (253, 231, 37) and tuple(rgb[4]) == (253, 231, 37)
    assert tuple(rgb[5]) == (68, 1, 84)
    assert rgb.dtype == np.uint8 and rgb.shape == (6, 3)
    np.testing.assert_array_equal(viridis_rgb([0.0, 2.5], vmax=5.0), viridis_rgb([0, 0.5], 1.0))
    with pytest.raises(ValueError, match="vmax"):
        viridis_rgb([0.0], vmax=0.0)


def test_colormap_matches_the_full_viridis_table():
    # An independent reference: trimesh (a dependency of viser) ships matplotlib's 256 entries.
    table = np.array(trimesh.resources.get_json("color_map.json.gzip")["viridis"])[:, :3] * 255
    ours = viridis_rgb(np.linspace(0, 1, table.shape[0]), 1.0).astype(float)
    assert np.abs(ours - table).max() <= 7.0


def test_colormap_lightness_rises_monotonically():
    rgb = viridis_rgb(np.linspace(0, 1, 200), 1.0).astype(float) / 255
    luminance = rgb @ np.array([0.2126, 0.7152, 0.0722])
    assert np.all(np.diff(luminance) >= -1e-3)
    assert luminance[-1] - luminance[0] > 0.7


def test_periodic_weights_interpolate_through_the_bellows():
    at_nodes = geo.periodic_weights(5, geo.bellow_angles_rad())
    np.testing.assert_allclose(at_nodes, np.eye(5), atol=1e-12)
    phi = np.linspace(-7, 7, 101)
    W = geo.periodic_weights(5, phi)
    np.testing.assert_allclose(W.sum(axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(W, geo.periodic_weights(5, phi + 2 * math.pi), atol=1e-12)
    with pytest.raises(ValueError, match="odd"):
        geo.periodic_weights(4, phi)


@given(arrays(np.float64, 5, elements=st.floats(-1, 1)))
def test_periodic_weights_reproduce_band_limited_signals(c):
    # Degree-2 trigonometric polynomials are reproduced exactly between the five nodes.
    def f(p):
        return (
            c[0] + c[1] * np.cos(p) + c[2] * np.sin(p) + c[3] * np.cos(2 * p) + c[4] * np.sin(2 * p)
        )

    phi = np.linspace(0, 2 * math.pi, 37)
    W = geo.periodic_weights(5, phi)
    np.testing.assert_allclose(W @ f(geo.bellow_angles_rad()), f(phi), atol=1e-12)


def _edge_counts(faces: np.ndarray) -> dict[tuple[int, int], int]:
    counts: dict[tuple[int, int], int] = {}
    for a, b, c in faces.tolist():
        for e in ((a, b), (b, c), (c, a)):
            counts[e] = counts.get(e, 0) + 1
    return counts


def _signed_volume(v: np.ndarray, f: np.ndarray) -> float:
    return float(np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum() / 6)


def test_round_object_is_a_closed_sphere_of_its_size():
    # Round gelatin, 22.5 mm across: touched at x_c = (52 − 22.5)/2 = 14.75 mm.
    v, f = geo.object_mesh_m(14.75e-3)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 11.25e-3, rtol=1e-12)
    counts = _edge_counts(f)
    # Closed and consistently oriented: each directed edge once, its reverse once.
    assert all(n == 1 for n in counts.values())
    assert all((b, a) in counts for a, b in counts)
    volume = _signed_volume(v, f)
    assert 0.95 < volume / (4 / 3 * math.pi * 11.25e-3**3) < 1.0


def test_irregular_object_touches_each_bellow_at_its_own_contact():
    contact = np.array([15.4e-3, 16.0e-3, 16.9e-3, 16.3e-3, 16.4e-3])
    v, f = geo.object_mesh_m(contact, n_lat=12, n_lon=40)
    rays = geo.radial_units(geo.bellow_angles_rad())
    equator = v[1 + 5 * 40 : 1 + 6 * 40]  # ring 5 of 11 is at polar angle π/2
    np.testing.assert_allclose(equator[:, 2], 0.0, atol=1e-15)
    for i in range(5):
        # The equator vertex on bellow i's ray (every 8th of 40) sits at R0 − x_c,i ...
        np.testing.assert_allclose(equator[8 * i], (26e-3 - contact[i]) * rays[i], atol=1e-15)
        # ... and the blob bulges past that plane by less than 0.1 mm elsewhere (the mesh is
        # star-shaped, not convex, so a neighbour vertex can reach a little further).
        assert (v @ rays[i]).max() <= 26e-3 - contact[i] + 1e-4
    assert _signed_volume(v, f) > 0
    with pytest.raises(ValueError, match="contact_m"):
        geo.object_mesh_m(30e-3)


def test_surface_shape_seam_and_bellow_columns():
    lay = SurfaceLayout(window_s=3.0, history_hz=10.0, cols_per_bellow=4)
    t = np.arange(40) * 0.1
    rng = np.random.default_rng(1)
    disp, force = rng.uniform(0, 20e-3, (40, 5)), rng.uniform(-0.1, 1, (40, 5))
    vertices, f_vertex = surface_geometry(lay, t, disp, force)
    assert vertices.shape == (lay.n_rows * lay.n_cols, 3) and lay.n_rows == 31
    grid = vertices.reshape(lay.n_rows, lay.n_cols, 3)
    z0 = lay.origin_m[2]
    # The rows of the last 3 s, oldest first; bellow i's column carries its own displacement.
    for i in range(5):
        np.testing.assert_allclose(
            (grid[:, 4 * i, 2] - z0) / lay.height_per_m, disp[-31:, i], atol=1e-12
        )
    np.testing.assert_allclose(grid[:, 0, 2], grid[:, -1, 2], atol=1e-12)  # periodic seam
    np.testing.assert_allclose(grid[-1, :, 1], lay.origin_m[1])  # now: the front edge
    np.testing.assert_allclose(grid[0, :, 1], lay.origin_m[1] + lay.depth_m)  # 3 s ago: the back
    np.testing.assert_allclose(np.diff(grid[:, 0, 1]), -lay.depth_m / 30)  # evenly, by time
    np.testing.assert_allclose(grid[:, -1, 0] - grid[:, 0, 0], lay.width_m)
    assert f_vertex.min() >= 0
    np.testing.assert_allclose(f_vertex.reshape(31, -1)[:, 8], np.maximum(force[-31:, 2], 0))


def test_surface_draws_only_the_rows_it_has_at_their_own_times():
    lay = SurfaceLayout(window_s=1.0, history_hz=10.0, cols_per_bellow=2)
    disp = np.array([[1e-3] * 5, [2e-3] * 5, [3e-3] * 5])
    vertices, _ = surface_geometry(lay, [0.0, 0.1, 0.25], disp, np.zeros((3, 5)))
    grid = vertices.reshape(3, -1, 3)  # no padding: three rows, no collapsed strips
    np.testing.assert_allclose(grid[:, 0, 2], lay.height_per_m * np.array([1e-3, 2e-3, 3e-3]))
    ages = np.array([0.25, 0.15, 0.0])  # a gap in time is a longer cell, not a hole
    # 0.25 s of rows: the time axis spans a third of the 1 s window (the data, not the window)
    assert data_span_s(lay, [0.0, 0.1, 0.25]) == pytest.approx(1 / 3)
    np.testing.assert_allclose(grid[:, 0, 1], lay.origin_m[1] + lay.depth_m * ages * 3.0)
    full, _ = surface_geometry(lay, [0.0, 0.1, 0.25], disp, np.zeros((3, 5)), span_s=1.0)
    np.testing.assert_allclose(
        full.reshape(3, -1, 3)[:, 0, 1], lay.origin_m[1] + lay.depth_m * ages
    )
    with pytest.raises(ValueError, match="at least one"):
        surface_geometry(lay, [], np.zeros((0, 5)), np.zeros((0, 5)))


def test_the_front_wall_stands_the_newest_row_on_the_base():
    lay = SurfaceLayout(window_s=1.0, history_hz=10.0, cols_per_bellow=2)
    disp = np.array([[1e-3] * 5, [4e-3] * 5])
    vertices, _ = surface_geometry(lay, [0.0, 0.1], disp, np.zeros((2, 5)))
    wall = front_wall(lay, vertices).reshape(2, lay.n_cols, 3)
    front = vertices.reshape(2, lay.n_cols, 3)[-1]
    np.testing.assert_allclose(wall[0], front)  # from the front edge ...
    np.testing.assert_allclose(wall[1, :, :2], front[:, :2])  # ... straight down ...
    np.testing.assert_allclose(wall[1, :, 2], lay.origin_m[2])  # ... to the base


def test_surface_faces_cover_the_grid_once_and_face_up():
    n_rows, n_cols = 6, 11
    faces = surface_faces(n_rows, n_cols)
    assert faces.shape == (2 * (n_rows - 1) * (n_cols - 1), 3)
    assert faces.min() == 0 and faces.max() == n_rows * n_cols - 1
    x, y = np.meshgrid(np.arange(n_cols), np.arange(n_rows))
    v = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1).astype(float)
    normals = np.cross(v[faces[:, 1]] - v[faces[:, 0]], v[faces[:, 2]] - v[faces[:, 0]])
    np.testing.assert_allclose(normals[:, 2], 0.5 * 2)  # each triangle half a unit cell, +z
    assert all(n == 1 for n in _edge_counts(faces).values())


@settings(max_examples=50)
@given(st.lists(st.floats(0.0, 0.3), min_size=1, max_size=200), st.integers(1, 12))
def test_history_keeps_one_row_per_interval_like_a_reference(steps, capacity):
    history = SampleHistory(capacity, 0.1)
    kept: list[float] = []
    t = 0.0
    for k, step in enumerate(steps):
        t += step
        row = np.full(5, float(k))
        if history.offer(t, row * 1e-3, row):
            kept.append(t)
    times = np.cumsum(steps)
    reference = [times[0]]
    for s in times[1:]:
        if s - reference[-1] >= 0.1 - 1e-9:
            reference.append(s)
    np.testing.assert_allclose(kept, reference)
    t_rows, disp_rows, force_rows = history.snapshot()
    np.testing.assert_allclose(t_rows, reference[-capacity:])
    np.testing.assert_allclose(disp_rows * 1e3, force_rows)
    assert len(history) == min(capacity, len(reference))


def test_history_starts_over_when_the_clock_goes_back():
    history = SampleHistory(5, 0.1)
    for k in range(4):
        history.offer(1.0 + 0.1 * k, np.zeros(5), np.zeros(5))
    version = history.version
    assert history.offer(0.0, np.ones(5), np.ones(5))
    t_rows, disp_rows, _ = history.snapshot()
    np.testing.assert_array_equal(t_rows, [0.0])
    np.testing.assert_array_equal(disp_rows, np.ones((1, 5)))
    assert history.version > version
