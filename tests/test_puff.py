"""Puff law on analytic shapes: a sphere puffed by atan(P/M) has radius R + atan(P/M)."""

import math

import numpy as np
import pytest

from povballoon.deform import four_neighbour_normals, puff
from povballoon.geometry.surface import Surface
from povballoon.storyboard.timeline import LAWS


def uv_sphere(radius=1.0, rings=40, around=64, moduli=1.0):
    theta = np.arange(around) / around * 2 * np.pi
    phi = np.linspace(0, np.pi, rings + 2)[1:-1]
    r = radius * np.sin(phi)[:, None]
    y = -radius * np.cos(phi)[:, None] * np.ones((1, around))
    # section x = world x, section y = axis x x = -z for axis +y
    pts = np.stack([r * np.cos(theta), y, -r * np.sin(theta)], axis=-1)
    return Surface(pts, np.array([[0, -radius, 0], [0, radius, 0.0]]), np.arange(around) / around,
                   np.linspace(0, 1, rings + 2)[1:-1], np.full((rings, around), moduli), np.full(2, moduli))


def test_four_neighbour_normals_of_sphere_are_radial():
    s = uv_sphere(2.0)
    n = four_neighbour_normals(s)
    radial = s.vertices / np.linalg.norm(s.vertices, axis=1, keepdims=True)
    np.testing.assert_allclose(n, radial, atol=1e-12)


@pytest.mark.parametrize("law", sorted(LAWS))
@pytest.mark.parametrize("M", [0.7, 2.0])
def test_sphere_radius_grows_by_atan_p_over_m(law, M):
    R = 1.3
    s = uv_sphere(R, moduli=M)
    for fract in (0.0, 0.3, 0.75, 1.0):
        P = LAWS[law](fract)
        r = np.linalg.norm(puff(s, P).vertices, axis=1)
        np.testing.assert_allclose(r, R + math.atan(P / M), rtol=0, atol=1e-12)


def test_softer_skin_gives_first():
    s = uv_sphere(1.0)
    moduli = np.ones_like(s.moduli)
    moduli[:, : s.n_around // 2] = 0.5
    soft = Surface(s.rings, s.poles, s.u, s.v, moduli, s.pole_moduli)
    r = np.linalg.norm(puff(soft, 0.8).rings, axis=-1)
    assert r[:, : s.n_around // 2].min() > r[:, s.n_around // 2:].max()


def test_four_neighbour_normals_are_the_thesis_sum_of_four_cross_products_gh14():
    """N ∝ QA×QB + QB×QC + QC×QD + QD×QA, computed as the one product (A − C)×(B − D)."""
    rng = np.random.default_rng(14)
    s = uv_sphere(1.0, rings=10, around=12)
    s = s.with_vertices(s.vertices + 0.05 * rng.standard_normal(s.vertices.shape))
    rings, poles = s.rings, s.poles
    R, A = rings.shape[:2]
    up = np.concatenate([rings[1:], np.broadcast_to(poles[1], (1, A, 3))])
    down = np.concatenate([np.broadcast_to(poles[0], (1, A, 3)), rings[:-1]])
    qa, qb = np.roll(rings, -1, axis=1) - rings, up - rings
    qc, qd = np.roll(rings, 1, axis=1) - rings, down - rings
    n = np.cross(qa, qb) + np.cross(qb, qc) + np.cross(qc, qd) + np.cross(qd, qa)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    np.testing.assert_allclose(four_neighbour_normals(s)[1:-1], n.reshape(-1, 3), atol=1e-12)
