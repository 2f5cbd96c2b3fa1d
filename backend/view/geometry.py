"""Pure-numpy geometry of the ring scene (model.md §1), in metres in the ring frame.

The ring frame has its origin at the lumen centre, z up, and bellow i on the ray at angle
θ_i = 2πi/5 from +x. A bellow's tip sits at radius r = R0 − x (R0 = 26 mm, x positive inward);
its base is fixed to the ring frame at BASE_RADIUS_M, so the drawn body spans [R0 − x, base].
Everything here maps arrays to arrays; the viser view only assigns the results to scene nodes.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

N_BELLOWS = 5
#: Relaxed lumen radius, half of D0 = 52 mm (model.md §1).
LUMEN_RADIUS_M = 26e-3
#: Where the bellow bases are mounted on the ring frame: outside the furthest retraction (−3 mm).
BASE_RADIUS_M = LUMEN_RADIUS_M + 15e-3
#: Bellow cross-section, the 6.5 mm base of model.md §2.
BELLOW_WIDTH_M = 6.5e-3


def bellow_angles_rad(n: int = N_BELLOWS) -> FloatArray:
    """θ_i = 2πi/n (rad), i = 0..n−1."""
    return 2.0 * math.pi * np.arange(n) / n


def radial_units(angles_rad: ArrayLike) -> FloatArray:
    """Unit vectors (cos θ, sin θ, 0), shape (n, 3)."""
    a = np.asarray(angles_rad, dtype=float)
    return np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=-1)


def yaw_wxyz(angles_rad: ArrayLike) -> FloatArray:
    """Quaternions (w, x, y, z) of rotations by θ about +z, shape (n, 4): local +x → the ray."""
    half = 0.5 * np.asarray(angles_rad, dtype=float)
    zeros = np.zeros_like(half)
    return np.stack([np.cos(half), zeros, zeros, np.sin(half)], axis=-1)


def tip_radius_m(disp_m: ArrayLike) -> FloatArray:
    """Radius of each bellow tip: r = R0 − x (m)."""
    return LUMEN_RADIUS_M - np.asarray(disp_m, dtype=float)


def tip_points_m(disp_m: ArrayLike, z_m: float = 0.0) -> FloatArray:
    """Tip positions (R0 − x_i)·(cos θ_i, sin θ_i) at height z_m, shape (5, 3) (m)."""
    r = tip_radius_m(disp_m)
    points = r[:, None] * radial_units(bellow_angles_rad(r.size))
    points[:, 2] = z_m
    return points


def bellow_bodies_m(disp_m: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Centres (5, 3) and radial lengths (5,) of the bellow bodies from tip to base (m).

    The body spans radius [R0 − x, BASE_RADIUS_M]: length BASE − R0 + x, centre at the mid radius.
    Displacements beyond the base are clipped to a zero-length body at the base.
    """
    r_tip = np.minimum(tip_radius_m(disp_m), BASE_RADIUS_M)
    length = BASE_RADIUS_M - r_tip
    mid = 0.5 * (r_tip + BASE_RADIUS_M)
    centres = mid[:, None] * radial_units(bellow_angles_rad(mid.size))
    return centres, length


def force_arrows_m(
    disp_m: ArrayLike, force_n: ArrayLike, length_per_n_m: float, z_m: float
) -> FloatArray:
    """Arrow start/end points (5, 2, 3) (m): from each tip, outward, length ∝ force (≥ 0).

    The measured force pushes the tip outward (model.md §2), so the arrow points along +r̂_i with
    length length_per_n_m · max(F_i, 0); it is lifted to z_m so the bellow body does not hide it.
    """
    force = np.maximum(np.asarray(force_n, dtype=float), 0.0)
    start = tip_points_m(disp_m, z_m)
    end = start + (length_per_n_m * force)[:, None] * radial_units(bellow_angles_rad(force.size))
    return np.stack([start, end], axis=1)


def periodic_weights(n_nodes: int, angles_rad: ArrayLike) -> FloatArray:
    """Trigonometric interpolation weights W (m, n) so that f(φ) = W @ f_nodes, periodic in 2π.

    For n odd nodes at θ_i = 2πi/n, the unique interpolant of degree (n−1)/2 is
    f(φ) = Σ_i f_i D(φ − θ_i) with the Dirichlet kernel D(u) = sin(n u/2) / (n sin(u/2)), D(0) = 1.
    It passes through every node, is smooth and periodic, and reproduces cos kφ, sin kφ (k ≤ 2)
    exactly.
    """
    if n_nodes < 1 or n_nodes % 2 == 0:
        raise ValueError(f"n_nodes must be odd and >= 1, got {n_nodes}")
    u = np.asarray(angles_rad, dtype=float)[:, None] - bellow_angles_rad(n_nodes)[None, :]
    half = 0.5 * u
    denominator = n_nodes * np.sin(half)
    near_node = np.abs(denominator) < 1e-12
    safe = np.where(near_node, 1.0, denominator)
    # At u = 2πk the kernel's limit is cos(nπk)/cos(πk) = 1 for odd n.
    return np.where(near_node, 1.0, np.sin(n_nodes * half) / safe)


def object_mesh_m(
    contact_m: ArrayLike, n_lat: int = 12, n_lon: int = 40
) -> tuple[FloatArray, NDArray[np.uint32]]:
    """A closed star-shaped mesh of the object touched by bellow i at x_c,i (m).

    Its radius along azimuth φ is ρ(φ) = R0 − x_c(φ), with x_c interpolated periodically between
    the five bellows, and every vertex is ρ(φ)·(sin ϑ cos φ, sin ϑ sin φ, cos ϑ): a sphere of
    radius R0 − x_c when all five are equal, an irregular blob that each bellow touches at its own
    x_c,i otherwise. Returns vertices (2 + (n_lat − 1)·n_lon, 3) and outward faces (F, 3).
    """
    contact = np.broadcast_to(np.asarray(contact_m, dtype=float), (N_BELLOWS,))
    phi = 2.0 * math.pi * np.arange(n_lon) / n_lon
    rho = LUMEN_RADIUS_M - periodic_weights(N_BELLOWS, phi) @ contact
    if np.any(rho <= 0):
        raise ValueError(f"contact_m must be < {LUMEN_RADIUS_M} m (the lumen radius)")
    polar = math.pi * np.arange(1, n_lat) / n_lat
    ring = (
        np.stack(
            [
                np.sin(polar)[:, None] * np.cos(phi)[None, :],
                np.sin(polar)[:, None] * np.sin(phi)[None, :],
                np.broadcast_to(np.cos(polar)[:, None], (polar.size, n_lon)),
            ],
            axis=-1,
        )
        * rho[None, :, None]
    )
    # The poles take the mean radius, the limit of ρ(φ)·cos ϑ shrinking to one point.
    pole = float(np.mean(rho))
    vertices = np.vstack([[0.0, 0.0, pole], ring.reshape(-1, 3), [0.0, 0.0, -pole]])
    return vertices, _uv_sphere_faces(n_lat, n_lon)


def _uv_sphere_faces(n_lat: int, n_lon: int) -> NDArray[np.uint32]:
    """Faces of a UV sphere: north pole 0, rings 1.. of n_lon, south pole last; outward winding."""
    south = 1 + (n_lat - 1) * n_lon
    j = np.arange(n_lon)
    jn = (j + 1) % n_lon
    faces = [np.stack([np.zeros(n_lon, int), 1 + j, 1 + jn], axis=1)]
    for ring in range(n_lat - 2):
        a, b = 1 + ring * n_lon + j, 1 + ring * n_lon + jn
        c, d = a + n_lon, b + n_lon
        faces += [np.stack([a, c, d], axis=1), np.stack([a, d, b], axis=1)]
    last = 1 + (n_lat - 2) * n_lon
    faces.append(np.stack([np.full(n_lon, south), last + jn, last + j], axis=1))
    return np.vstack(faces).astype(np.uint32)


def circle_segments_m(radius_m: float, n: int = 60, z_m: float = 0.0) -> FloatArray:
    """A circle of radius_m in the plane z = z_m as n line segments, shape (n, 2, 3) (m)."""
    a = 2.0 * math.pi * np.arange(n + 1) / n
    points = radius_m * radial_units(a)
    points[:, 2] = z_m
    return np.stack([points[:-1], points[1:]], axis=1)
