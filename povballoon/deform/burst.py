"""Burst: the skin tears into shreds that fly off (thesis 3.2.1; Reeves' particle systems, 2.2).

"If still more air is blown in, the balloon goes on deforming until somewhere
the pressure it must bear exceeds the limit of the membrane's tension, and it
bursts" (thesis 3.2.1).  A burst is shown as a pop, not a cut: from the burst
frame on, the skin is a particle system (Reeves 1983) whose particles are small
pieces of the skin itself.

**Pieces.**  PIECES_PER_AREA * area seeds (at least MIN_PIECES) are drawn on
the skin, area-weighted; every triangle joins the nearest seed, its distance
jittered by a seeded amount so the torn edges are ragged (a noisy Voronoi
partition of the skin).  Each piece keeps its triangles, smooth normals and
the skin's material.

**Motion** of piece p, at t_p = max(0, tau - delay_p) seconds after the burst
(the tear runs from the rupture point at TEAR_SPEED, so the far side lets go a
little later):

    travel    s(t) = T_DRAG (1 - exp(-t / T_DRAG))       air drag slows the pieces
    centre    c_p + v_p s(t) + 1/2 g t^2                  v_p outward, seeded spread
    spin      R(omega_p, |omega_p| s(t))                 seeded axis and rate (tumble)
    size      scale(t) = (SNAP + (1 - SNAP) exp(-t / T_SNAP)) (1 - (t / life_p)^2)
                                                          rubber snaps back, then dwindles
    x'        centre + scale R (x - c_p)

A piece is gone once t_p >= life_p; every life is at most MAX_LIFE seconds, so
nothing of the balloon is left MAX_LIFE + the tear time after the burst.
Speeds are in balloon sizes per second (the skin's bounding-box diagonal L), so
any balloon pops alike.  Every random number comes from
``numpy.random.default_rng(seed)``'s uniform doubles: deterministic, never the clock.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..geometry.checks import triangle_areas
from ..geometry.surface import Surface, unit, vertex_normals
from ._mesh import faces_of

#: pieces per unit of skin area (scene units^2), and the fewest pieces of any balloon
PIECES_PER_AREA = 4.0
MIN_PIECES = 24
MAX_PIECES = 90
#: jitter of the Voronoi distance, times the mean seed spacing (ragged torn edges)
JAG = 0.12
#: launch speed, in balloon sizes L per second, and its seeded spread (+- fraction)
SPEED = 2.2
SPEED_SPREAD = 0.45
#: how much of the launch direction is the piece's own normal (the rest: away from the centre)
NORMAL_SHARE = 0.6
#: air drag time constant (s): a piece travels at most SPEED * L * T_DRAG
T_DRAG = 0.22
#: tumble rate range (radians per second of drag-limited travel)
SPIN = (8.0, 26.0)
#: rubber snaps back to SNAP of its stretched size within about T_SNAP seconds
SNAP = 0.45
T_SNAP = 0.05
#: lifetimes (s): every piece is gone by MAX_LIFE after it lets go
MIN_LIFE = 0.28
MAX_LIFE = 0.45
#: the tear's speed over the skin, in balloon sizes per second (whole skin torn in ~1/40 s)
TEAR_SPEED = 40.0
#: gravity, balloon sizes per second^2, world -y
GRAVITY = 1.2
#: the time after which nothing is left, whatever the shape (s): MAX_LIFE + the tear time
GONE_AFTER = MAX_LIFE + 1.0 / TEAR_SPEED


@dataclass(frozen=True, eq=False)
class Pieces:
    """A skin cut into pieces, and every piece's seeded motion (time-independent).

    labels:   (m,) int     piece of every triangle of the skin's triangulation
    centres:  (k, 3) float area-weighted centre of every piece
    velocity: (k, 3) float launch velocity (scene units / s)
    spin:     (k, 3) float rotation vector per second of drag-limited travel (rad)
    life:     (k,) float   seconds a piece lasts once it lets go
    delay:    (k,) float   seconds after the burst the tear reaches it
    size:     float        the balloon's size L (bounding-box diagonal)
    """

    labels: np.ndarray
    centres: np.ndarray
    velocity: np.ndarray
    spin: np.ndarray
    life: np.ndarray
    delay: np.ndarray
    size: float


@dataclass(frozen=True, eq=False)
class Shreds:
    """The flying pieces at one moment, as one open triangle mesh.

    vertices: (n, 3) float; normals: (n, 3) float unit; faces: (f, 3) int;
    pieces: how many pieces are still there; age: seconds since the burst.
    """

    vertices: np.ndarray
    normals: np.ndarray
    faces: np.ndarray
    pieces: int
    age: float


def _unit_vectors(rng: np.random.Generator, k: int) -> np.ndarray:
    """k directions uniform on the sphere, from uniform doubles: (k, 3)."""
    z = 2.0 * rng.random(k) - 1.0
    phi = 2.0 * np.pi * rng.random(k)
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def cut_pieces(surface: Surface, seed: int, rupture: np.ndarray | None = None) -> Pieces:
    """Cut ``surface`` into pieces and give each its motion (see the module docstring).

    rupture: (3,) where the skin tears first (default: the top pole).
    """
    rng = np.random.default_rng(seed)
    x = surface.vertices
    faces = faces_of(surface)
    area = triangle_areas(x, faces)
    centroid = x[faces].mean(axis=1)                                  # (m, 3)
    total = float(area.sum())
    k = int(np.clip(round(PIECES_PER_AREA * total), MIN_PIECES, MAX_PIECES))

    # Seeds: faces drawn with probability ~ area (inverse CDF of uniform doubles).
    cdf = np.cumsum(area) / total
    seed_faces = np.minimum(np.searchsorted(cdf, rng.random(k)), len(faces) - 1)
    seeds = centroid[seed_faces]
    spacing = np.sqrt(total / k)
    dist = np.linalg.norm(centroid[:, None, :] - seeds[None, :, :], axis=-1)      # (m, k)
    dist += JAG * spacing * rng.random(dist.shape)
    labels = np.argmin(dist, axis=1)
    used, labels = np.unique(labels, return_inverse=True)             # drop empty pieces
    k = len(used)

    weight = np.bincount(labels, area, k)
    centres = np.stack([np.bincount(labels, area * centroid[:, c], k) for c in range(3)], axis=1)
    centres /= weight[:, None]
    fn = np.cross(x[faces[:, 1]] - x[faces[:, 0]], x[faces[:, 2]] - x[faces[:, 0]])
    normal = unit(np.stack([np.bincount(labels, fn[:, c], k) for c in range(3)], axis=1))

    size = float(np.linalg.norm(x.max(axis=0) - x.min(axis=0)))
    middle = x.mean(axis=0)
    outward = unit(NORMAL_SHARE * normal + (1 - NORMAL_SHARE) * unit(centres - middle))
    speed = SPEED * size * (1.0 + SPEED_SPREAD * (2.0 * rng.random(k) - 1.0))
    velocity = outward * speed[:, None] + 0.15 * SPEED * size * _unit_vectors(rng, k)
    spin = _unit_vectors(rng, k) * (SPIN[0] + (SPIN[1] - SPIN[0]) * rng.random(k))[:, None]
    life = MIN_LIFE + (MAX_LIFE - MIN_LIFE) * rng.random(k)
    start = surface.poles[1] if rupture is None else np.asarray(rupture, dtype=np.float64)
    delay = np.linalg.norm(centres - start, axis=1) / (TEAR_SPEED * size)
    return Pieces(labels, centres, velocity, spin, life, delay, size)


def carried(surface: Surface, pieces: Pieces, velocities: np.ndarray) -> Pieces:
    """The pieces launched from a skin that was moving: each piece's launch velocity plus the
    area-weighted mean velocity of its triangles (``velocities``: (n, 3), the skin's vertices',
    scene units / s), so the shreds fly on with the momentum the skin had (the air then takes
    it as it takes their launch, over T_DRAG)."""
    x = surface.vertices
    faces = faces_of(surface)
    area = triangle_areas(x, faces)
    face_velocity = np.asarray(velocities, dtype=np.float64)[faces].mean(axis=1)         # (m, 3)
    k = len(pieces.centres)
    weight = np.bincount(pieces.labels, area, k)
    mean = np.stack([np.bincount(pieces.labels, area * face_velocity[:, c], k) for c in range(3)], axis=1)
    return replace(pieces, velocity=pieces.velocity + mean / np.maximum(weight, 1e-300)[:, None])


def _rotations(rotvec: np.ndarray) -> np.ndarray:
    """Rotation matrices of rotation vectors (Rodrigues): (k, 3) -> (k, 3, 3)."""
    angle = np.linalg.norm(rotvec, axis=1)
    axis = unit(rotvec)
    kx, ky, kz = axis.T
    zero = np.zeros_like(kx)
    K = np.stack([np.stack([zero, -kz, ky], 1), np.stack([kz, zero, -kx], 1),
                  np.stack([-ky, kx, zero], 1)], 1)                  # (k, 3, 3) cross-product matrix
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3)[None] + s * K + (1 - c) * (K @ K)


def shreds_at(surface: Surface, pieces: Pieces, age: float) -> Shreds | None:
    """The pieces ``age`` seconds after the burst, or None when all are gone.

    surface: the intact skin at the burst (the pieces' rest places).
    """
    t = np.maximum(0.0, age - pieces.delay)                           # (k,)
    alive = t < pieces.life
    if not alive.any():
        return None
    faces = faces_of(surface)
    keep = alive[pieces.labels]
    face_piece = pieces.labels[keep]
    kept = faces[keep]                                                # (f, 3)

    # One vertex per (piece, skin vertex) pair: pieces share no vertices.
    n = len(surface.vertices)
    key = face_piece[:, None] * n + kept                              # (f, 3)
    uniq, inverse = np.unique(key.ravel(), return_inverse=True)
    v_piece, v_index = uniq // n, uniq % n

    travel = T_DRAG * (1.0 - np.exp(-t / T_DRAG))                     # (k,)
    gravity = np.array([0.0, -0.5 * GRAVITY * pieces.size, 0.0])
    centre = pieces.centres + pieces.velocity * travel[:, None] + gravity * (t * t)[:, None]
    scale = (SNAP + (1.0 - SNAP) * np.exp(-t / T_SNAP)) * (1.0 - (t / pieces.life) ** 2)
    rot = _rotations(pieces.spin * travel[:, None])                   # (k, 3, 3)

    x = surface.vertices
    rest_normals = vertex_normals(x, faces)
    rel = x[v_index] - pieces.centres[v_piece]
    R = rot[v_piece]
    vertices = centre[v_piece] + scale[v_piece, None] * np.einsum("nij,nj->ni", R, rel)
    normals = np.einsum("nij,nj->ni", R, rest_normals[v_index])
    return Shreds(vertices, normals, inverse.reshape(-1, 3).astype(np.int64),
                  int(alive.sum()), float(age))


__all__ = ["GONE_AFTER", "Pieces", "Shreds", "cut_pieces", "shreds_at"]
