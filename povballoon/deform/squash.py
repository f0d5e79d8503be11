"""Squash: a finger (a sphere) presses a dent — the thesis' "inverse dynamics" (3.2.2).

Thesis 3.2.2: "the part of the skin touching the sphere must sink into the
shape of the sphere ... from the change of position of the pressed points the
external force each must bear is computed back, and then the effect of these
forces on the whole balloon ... the deformation is largest where the force acts
and smaller the farther from it ... and by the balance of forces an equal
deformation is made at the corresponding place of the other hemisphere."

Our steps, per dent (a :class:`Dent`; the mirrored one is a second dent):

1. **Place the sphere.**  The press line runs through the axis point
   c = base + at * d along u (the indenter direction with its axial part
   removed, normalised; the finger comes *from* the +u side).  A ray from far
   out on +u toward c meets the skin at p = c + t_hit u; the sphere's nearest
   point sits ``depth`` past it, so its centre is c + (t_hit - depth + radius) u.
2. **Contact.**  A skin point inside the sphere is pushed along -u (the way the
   finger moves) onto the sphere's far side:  x' = x - delta0 u with
   delta0 = (w . u) + sqrt((w . u)^2 - |w|^2 + r^2),  w = x - centre.
3. **Forces back** (invert the puff law d = gain * atan(F / M)):
   F_i = M_i tan(delta0_i / gain).
4. **Spread** their effect over the skin around, fading with distance ("the
   farther from the pressed centre, the smaller the deformation"): the force of
   pressed point i reaches skin point j as F_i K(|x_j - x_i| / h), with the
   Wendland C2 kernel K(q) = (1 - q)^4 (4 q + 1) on q < 1 (K(0) = 1, smooth,
   compact) and h = SPREAD * radius; j follows the strongest force reaching it,
   turned back into a displacement by the puff law:
   delta_j = max(delta0_j, gain * atan(max_i F_i K_ij / M_j)), capped at ``depth``.
   Near the rim the spread wins over the sphere: the skin leaves the finger
   smoothly and falls back to its old place over about h — a rounded
   shoulder, not a crease — while the middle of the dent lies on the sphere.
   Only skin within graph distance 2h of the contact (Dijkstra on the mesh
   edges) takes part, so the far side of a thin balloon is never pulled along.
   A few projected Jacobi sweeps of the membrane's obstacle problem,
   delta <- max(delta0, (delta + mean of the neighbours' delta) / 2), then smooth
   the seam where sphere and spread meet (the skin leaves the finger tangentially).
5. **Never inside.**  Every point still inside a sphere is pushed onto it again.

Beyond the thesis — **volume**: the air has nowhere else to go, so (unless
``conserve_volume`` is off) the skin away from the dents bulges out along its
normals by beta * b * M_min / M.  b = smoothstep(g / (2 h)) of the graph
distance g to the contact is 0 at the dent and 1 far from it; 1 / M because
the skin answers the risen pressure as it answers a puff (atan(P / M),
linearised): soft skin gives, a stiff neck hardly moves.  beta is the amount
for which the enclosed volume equals the volume before the squeeze — a few
secant steps on V(beta), each followed by step 5, so the end result both keeps
its volume and leaves no point inside a sphere.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.checks import volume
from ..geometry.surface import Surface, vertex_areas
from ._mesh import edge_graph, edges_of, faces_of, ray_hits, surface_volume
from .puff import four_neighbour_normals

#: kernel support of the force spread, times the indenter radius
SPREAD = 1.5
#: projected-Jacobi sweeps smoothing the seam between the dent and its spread, and their step
RELAX_SWEEPS = 15
RELAX = 0.5
#: the largest push the inverse law is asked for, as a fraction of gain * pi / 2
#: (tan blows up at pi / 2: deeper pushes still happen, their force saturates)
MAX_ANGLE = 0.98
#: relative volume error at which the bulge's secant iteration stops, and its step limit
VOLUME_RTOL = 1e-4
VOLUME_MAX_ITER = 8
#: re-projection passes onto the spheres (two dents can push a point into each other)
REPROJECT_PASSES = 3


@dataclass(frozen=True)
class Dent:
    """One finger press.

    centre:    (3,) float  the sphere's centre
    radius:    float
    direction: (3,) float  unit u; the finger comes from +u and moves along -u
    contact:   (3,) float  where the press line met the skin before the squeeze
    depth:     float       how far the sphere's nearest point is past ``contact``
    """

    centre: np.ndarray
    radius: float
    direction: np.ndarray
    contact: np.ndarray
    depth: float


def press_direction(direction, axis_direction) -> np.ndarray:
    """The indenter direction with its component along the axis removed, unit: (3,)."""
    u = np.asarray(direction, dtype=np.float64)
    d = np.asarray(axis_direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    u = u - (u @ d) * d
    n = np.linalg.norm(u)
    if n < 1e-12:
        raise ValueError("indenter direction is parallel to the axis")
    return u / n


def press_line(at: float, base, axis_direction, spine=None) -> tuple[np.ndarray, np.ndarray]:
    """(base, unit direction) of the straight line :func:`dents` measures ``at`` along:
    the axis itself, or on a curved spine the tangent line at arc length ``at``,
    placed so that base + at * direction is the spine point there (the finger comes
    from across the local tangent: docs/contract.md#curved-spines)."""
    if spine is None:
        d = np.asarray(axis_direction, dtype=np.float64)
        return np.asarray(base, dtype=np.float64), d / np.linalg.norm(d)
    point, tangent, _, _ = spine.frames(float(at))
    return point - float(at) * tangent, tangent


def press_hit(vertices: np.ndarray, faces: np.ndarray, point: np.ndarray, u: np.ndarray) -> float | None:
    """Distance t from ``point`` along +u where a ray coming from far out on +u
    first meets the mesh (so the hit is point + t u), or None if it misses.

    vertices: (n, 3), faces: (m, 3), point: (3,), u: (3,) unit.
    """
    far = 2.0 * float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0))) \
        + float(np.linalg.norm(vertices - point, axis=1).max())
    hits = ray_hits(vertices, faces, point + far * u, -u)
    return None if hits.size == 0 else far - float(hits[0])


def dents(surface: Surface, radius: float, direction, at: float, depth: float, mirror: bool,
          base, axis_direction) -> list[Dent]:
    """The dents a squeeze makes on ``surface`` (the skin as it stands before the squeeze).

    direction: (3,) indenter side; at: distance along the axis from ``base``;
    axis_direction: (3,) any length.  One dent, or two with ``mirror`` (the
    second from -u, the same depth past the skin on that side).  A press line
    that misses the skin makes no dent.
    """
    d = np.asarray(axis_direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    point = np.asarray(base, dtype=np.float64) + float(at) * d
    u = press_direction(direction, d)
    x, faces = surface.vertices, faces_of(surface)
    out = []
    for side in ((u, -u) if mirror else (u,)):
        t_hit = press_hit(x, faces, point, side)
        if t_hit is None:
            continue
        contact = point + t_hit * side
        centre = point + (t_hit - depth + radius) * side
        out.append(Dent(centre, float(radius), side, contact, float(depth)))
    return out


def push_out(x: np.ndarray, dent: Dent) -> np.ndarray:
    """How far each point must move along -u to leave the sphere: (n,) float, 0 if outside.

    x: (n, 3).  Solves |x - s u - centre| = r for the larger root
    s = (w . u) + sqrt((w . u)^2 - |w|^2 + r^2), w = x - centre (inside: |w| < r, so s > 0).
    """
    w = x - dent.centre
    wu = w @ dent.direction
    ww = np.einsum("ij,ij->i", w, w)
    inside = ww < dent.radius ** 2
    disc = np.maximum(wu * wu - ww + dent.radius ** 2, 0.0)
    return np.where(inside, wu + np.sqrt(disc), 0.0)


def reproject(x: np.ndarray, dent_list: list[Dent]) -> np.ndarray:
    """Points inside any sphere pushed along that sphere's -u onto it: (n, 3) float."""
    x = x.copy()
    for _ in range(REPROJECT_PASSES):
        moved = False
        for dent in dent_list:
            s = push_out(x, dent)
            if s.any():
                x -= s[:, None] * dent.direction
                moved = True
        if not moved:
            break
    return x


def _wendland(q: np.ndarray) -> np.ndarray:
    """Wendland C2 kernel (1 - q)^4 (4 q + 1) on [0, 1), 0 beyond."""
    q = np.minimum(q, 1.0)
    return (1.0 - q) ** 4 * (4.0 * q + 1.0)


def _smoothstep(t: np.ndarray) -> np.ndarray:
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def dent_displacement(surface: Surface, dent: Dent, gain: float = 1.0,
                      graph=None) -> tuple[np.ndarray, np.ndarray]:
    """One dent's push on every vertex, and the graph distance to its contact.

    Returns (delta (n,) float — the move along -u, g (n,) float — graph distance
    to the nearest contact vertex, inf where farther than 2h or without contact).
    """
    x = surface.vertices
    n = len(x)
    h = SPREAD * dent.radius
    delta0 = push_out(x, dent)
    contact = np.flatnonzero(delta0 > 0)
    if contact.size == 0:
        return np.zeros(n), np.full(n, np.inf)
    if graph is None:
        graph = edge_graph(x, edges_of(surface))
    import scipy.sparse.csgraph          # here: start-up time

    g = scipy.sparse.csgraph.dijkstra(graph, directed=False, indices=contact, limit=2.0 * h,
                                      min_only=True)
    near = np.flatnonzero(np.isfinite(g))

    moduli = surface.vertex_moduli
    angle = np.minimum(delta0[contact] / gain, MAX_ANGLE * np.pi / 2)
    force = moduli[contact] * np.tan(angle)                      # F = M tan(d / gain)
    dist = np.linalg.norm(x[near, None, :] - x[None, contact, :], axis=-1)   # (near, contact)
    spread = (_wendland(dist / h) * force).max(axis=1)        # strongest force reaching j
    delta_spread = np.minimum(gain * np.arctan(spread / moduli[near]), dent.depth)
    delta = np.zeros(n)
    delta[near] = np.maximum(delta0[near], delta_spread)

    # Relax the seam between the sphere and the spread (step 4b): projected
    # Jacobi sweeps of the membrane's obstacle problem, delta <- max(delta0,
    # mean of itself and its neighbours), weights 1 / |edge|^2 (the umbrella
    # Laplacian); the skin stays on or past the sphere, the middle stays at
    # ``depth``, only the kink where the two meet is smoothed out.
    weights = graph.copy()
    weights.data = 1.0 / weights.data ** 2
    total = np.asarray(weights.sum(axis=1)).ravel()
    inside = np.isfinite(g)
    for _ in range(RELAX_SWEEPS):
        mean = weights @ delta / total
        relaxed = np.maximum(delta0, (1.0 - RELAX) * delta + RELAX * mean)
        delta = np.where(inside, np.minimum(relaxed, dent.depth), 0.0)
    return delta, g


def squash(surface: Surface, dent_list: list[Dent], *, conserve_volume: bool = True,
           gain: float = 1.0) -> Surface:
    """The skin pressed by ``dent_list`` (see the module docstring); no dents: ``surface``."""
    if not dent_list:
        return surface
    x = surface.vertices
    graph = edge_graph(x, edges_of(surface))
    areas = vertex_areas(x, faces_of(surface))
    moved = x.copy()
    g_min = np.full(len(x), np.inf)
    h_max = 0.0
    for dent in dent_list:
        delta, g = dent_displacement(surface, dent, gain, graph)
        moved -= delta[:, None] * dent.direction
        g_min = np.minimum(g_min, g)
        h_max = max(h_max, SPREAD * dent.radius)
    moved = reproject(moved, dent_list)
    if not conserve_volume or not np.isfinite(g_min).any():
        return surface.with_vertices(moved)

    faces = faces_of(surface)
    target = surface_volume(surface)
    # The squeeze raises the pressure inside; the skin answers as it does to a
    # puff, linearised: in proportion to 1 / M, so a stiff neck hardly moves.
    moduli = surface.vertex_moduli
    weight = np.where(np.isfinite(g_min), _smoothstep(g_min / (2.0 * h_max)), 1.0) * (moduli.min() / moduli)
    normals = four_neighbour_normals(surface)
    bulge = weight[:, None] * normals

    def shape(beta: float) -> np.ndarray:
        return reproject(moved + beta * bulge, dent_list)

    def error(beta: float) -> tuple[float, np.ndarray]:
        y = shape(beta)
        return volume(y, faces) - target, y

    # Secant on V(beta) - V0, started from the linear estimate dV = beta * sum(b * area).
    b0, (e0, y) = 0.0, error(0.0)
    free_area = float(np.sum(weight * areas))
    if free_area <= 0.0:
        # the dents cover the whole skin: there is nowhere left to bulge
        return surface.with_vertices(y)
    b1 = -e0 / free_area
    for _ in range(VOLUME_MAX_ITER):
        e1, y = error(b1)
        if abs(e1) <= VOLUME_RTOL * target or e1 == e0:
            break
        b0, e0, b1 = b1, e1, b1 - e1 * (b1 - b0) / (e1 - e0)
    return surface.with_vertices(y)


def squeeze(surface: Surface, radius: float, direction, at: float, depth: float, *,
            base, axis_direction, mirror: bool = True, conserve_volume: bool = True,
            gain: float = 1.0) -> Surface:
    """Place the dents of one squeeze and press them (:func:`dents` then :func:`squash`)."""
    dent_list = dents(surface, radius, direction, at, depth, mirror, base, axis_direction)
    return squash(surface, dent_list, conserve_volume=conserve_volume, gain=gain)


__all__ = ["Dent", "dents", "press_direction", "press_hit", "push_out", "reproject",
           "dent_displacement", "squash", "squeeze"]
