"""A made modelling balloon settling on the floor under its weight (docs/twisting.md#settling-under-gravity).

Under ``scene.dynamics`` a modelling balloon, once made and put down on the floor
(``physics/twisting.py``), settles under gravity.  What moves it is the bubbles turning on their
joints, not the rubber giving: each bubble (a chamber between joints) moves as a rigid body
(:class:`RigidBubbles`), carrying its skin, and the settle is backward Euler in the bodies'
coordinates (a translation and a rotation vector each, the rotations composed exactly), each step
the minimum over them of

    W(x) + B(x) + D(x) + C(x) + S(x) + sum_i m_i |x_i - x_i^*|^2 / (2 h^2) + sum_joints ball/2 |copy - mean|^2,

x the skin the bodies carry, W the rubber's weight, B the floor's log barrier, D its friction
(:class:`FloorFriction`: the floor's forces are all along its normal, and without it nothing stops
a body spinning about the vertical), C the bubbles' contact (ipctk's barrier), S the joints'
springs, x^* the skin carried by the step's inertial
prediction (every body carried on at its last step's velocity and spin: the lumped vertex masses
about it are the bodies' masses and inertia tensors), and a joint's vertex (a twisted ring, a
lock's knot), carried by each body that meets there, held to their mean by a stiff spring (BALL
times the wound rope's stretch, :func:`rope_stretch`).  Every term is evaluated on the carried skin and pulled back
through the Jacobian, d x_i / d(t, w) = [I | -[r_i]x] (r_i the vertex's offset from its body's
centre): with ten bubbles a Newton on sixty unknowns, converging at the full step h where the
full skin's Newton, its linearisation holding over a small share of a joint's turn, was cut to
1/512-1/16 of it.  Each Newton step's turn is kept small enough that its chord leaves the arc by
TURN_CHORD of the contact's reach at most, and its length is bounded by the floor's and the
contact's collision-free share (CCD) of the carried skin's straight move.

Why rigid.  The rubber's own give under the weight is small against the joints' turning: the
pressed patch of a bubble on the floor carrying the whole dog's weight (0.072 N at 12 kPa, its
softest bubble's gauge pressure) is 1.4 mm in radius and flattens the bubble by
a^2 / (2 rho) = 36 um (0.007 mesh spacings, a thirtieth of the floor barrier's reach), where a turn
of one degree moves a 5 cm bubble's end 0.9 mm.  A rigid motion keeps each chamber's gas exactly
but for its joints' vertices, whose copies the ball springs hold within F / ball of each other
(the bubbles' contact at the joints pushes them apart: on the dog its chambers' volumes end within
1.4e-4 of their gas); the pressures stay the made balloon's.  No full-skin relaxation follows: it
would only find that 36 um, and the full skin's Newton is what cannot take the settling's step.

A frame carries the settling on by up to FRAME_STEPS steps of STEP (a second a frame: the settling
is shown faster than it happens), from rest at each frame's start.  The steps stop once a step
moves no vertex SETTLED_MOVE rest mesh spacings (a speed below SETTLED_MOVE L / h): the pose is at
rest, and the frames after hold it.

Units.  Under ``scene.dynamics`` lengths are storyboard units of ``unit`` metres and the
rubber's shear modulus is in Pa (docs/dynamics.md); the solver's energies are in Pa times cubic
storyboard units (J / unit^3), so a vertex of rubber volume v (storyboard units^3) weighs
rho v g unit and its inertia is rho v unit^2 / h^2 in them.

The joint's spring.  A bubble hangs on its twist as on a hinge: the skin's joint is one point,
and no force of the rubber holds the bubbles either side of it in line.  A real twist is stiff
because the two bubbles' ends bear on each other: the twist draws each end into the joint and
the gas presses the two ends flat on each other over a patch of radius a, with a force
F = p pi a^2 (p the lower of the two bubbles' pressures: the softer end yields).  Bending the
joint by theta rolls the two round ends (radii rho_1, rho_2) on each other, and the line of the
contact force, through both centres, moves off the joint by theta rho_1 rho_2 / (rho_1 + rho_2)
(a rocking body's restoring moment), so the joint's stiffness is

    k_bear = p pi a^2 rho_1 rho_2 / (rho_1 + rho_2),      a = PRESSED min(rho_1, rho_2),

plus the wound rubber's own: the rest ring's rubber (radius R, thickness H) gathered into a round
rope of the same cross-section, 2 pi R H, bent over the rest length ell it was gathered from (the
two rest spacings either side of the ring, whose elements the twist collapses), Young's modulus
3 mu (incompressible rubber):

    k_rope = 3 mu I / ell,    I = pi r^4 / 4 = pi (R H)^2   (r^2 = 2 R H).

PRESSED, the patch's radius over the bubble's, is the one figure not derived: where two blown
bubbles of a 260 meet at a twist their ends are pressed flat over about half their radius; the
stiffness goes as its square.  On the test tube of tests/test_twisting.py (8 around, 5 cm blown,
0.2 mm rubber of 0.3 MPa) the joints come out at 0.044-0.089 N m/rad (k_rope 3e-4 of it), where
the weight of its nose and of its body's end beyond the last joint need 2.4e-3 and 6.9e-3 to
hold within 10 degrees (docs/twisting.md#settling-under-gravity): PRESSED down to 0.2 would hold them.

The spring holds the whole turn of one bubble against the next, bending and twisting about its
axis alike (the pressed patch's friction holds the twist: a spring on the bend alone let a loop
spin about its bubbles' axes and the head swing down through it).  Its energy is
k/4 |F - F0|_F^2, F the far bubble's frame in the near one's (each bubble's frame: its direction
from the joint to the centroid of its ring SPRING_RING rings away, and a vertex of that ring made
square to it), F0 as put down: k/2 theta^2 for a small turn by theta about any axis, nothing for
a rigid motion of the whole.  Its Hessian is Gauss-Newton's (exact at the pose put down,
positive), its Jacobian analytic (:func:`relative_frame_jacobian`).

The floor is IPC's log barrier on every vertex's height over it, b(d) = -kappa (d - d_hat)^2
ln(d / d_hat) within d_hat (the twisting contact's reach; physics/skin_contact.py), each step cut
to keep every vertex at least a tenth of its height over the floor (a vertex meets a plane
before any face or edge of the skin can: the exact collision-free step); the put-down leaves the
lowest vertex d_hat / 2 above it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import SolveError
from ..lazy import lazy_module
from .linear import one_blas_thread

sp = lazy_module("scipy.sparse")   # at the first matrix (povballoon/lazy.py)

#: the settling's step (s): a frame at 24 fps
STEP = 1.0 / 24.0
#: a step that moves no vertex this many rest mesh spacings ends the settling: the pose is at rest
SETTLED_MOVE = 1e-3
#: settling steps a frame may take (the pose not at rest by then settles on in the next frame)
FRAME_STEPS = 24
#: the radius of the patch two bubbles' ends are pressed flat over at a twist, times the smaller
#: bubble's radius (module docstring)
PRESSED = 0.5
#: the rings either side of a joint whose centroids give the bubbles' directions
SPRING_RING = 2
#: the floor's barrier force at half its reach, times the balloon's whole weight (a leg's tip
#: carrying the weight stands about half the reach above the floor)
FLOOR_KAPPA = 1.0
#: a step may bring a vertex no nearer the floor than this share of its height over it
FLOOR_KEEP = 0.1
#: a rigid settling step's Newton has converged when its step moves no vertex this many rest spacings
NEWTON_MOVE = 1e-5
RIGID_ITERATIONS = 30
#: a Newton step turns no body so far that its chord leaves the arc by more than this share of the
#: contact's reach on any vertex (the continuous collision detection checks the chord)
TURN_CHORD = 0.05
#: the floor's friction coefficient (rubber on a hard floor: 0.5-1) and the slip, in rest spacings
#: a step, below which it holds as a drag (FloorFriction; on the dog 1e-4 and 1e-3 cut its steps to
#: 1/16 h and it did not settle in 24)
FRICTION = 0.5
SLIP = 1e-2
#: a joint's ball spring, times the wound rope's stretch (:func:`rope_stretch`): its copies are
#: one point, held by a penalty (on the dog the gas a rigid settle leaves off: 5e-4 at the rope's
#: own stiffness, 1.4e-4 at ten times it, 5.5e-5 at a hundred, whose Newton needs its steps halved)
BALL = 10.0


@dataclass(frozen=True)
class Gravity:
    """What the settling reads of ``scene.dynamics``: gravity (m/s^2, where the scene is seen),
    metres per storyboard unit, the rubber's density (kg/m^3)."""

    g: tuple[float, float, float]
    unit: float
    density: float


class Floor:
    """A plane's log barrier on the ``vertices``' heights d = x . normal + offset (module docstring)."""

    def __init__(self, normal: np.ndarray, offset: float, vertices: np.ndarray, d_hat: float, force: float):
        self.normal, self.offset, self.vertices, self.d_hat = normal, offset, vertices, d_hat
        # b'(d_hat / 2) = -kappa d_hat (ln 2 + 1/2): ``force`` there
        self.kappa = force / (d_hat * (np.log(2.0) + 0.5))

    def heights(self, x: np.ndarray) -> np.ndarray:
        return x[self.vertices] @ self.normal + self.offset

    def _near(self, x: np.ndarray):
        d = self.heights(x)
        near = d < self.d_hat
        return self.vertices[near], d[near]

    def value(self, x: np.ndarray) -> float:
        _, d = self._near(x)
        if np.any(d <= 0.0):
            return np.inf
        return float(np.sum(-self.kappa * (d - self.d_hat) ** 2 * np.log(d / self.d_hat)))

    def gradient(self, x: np.ndarray) -> np.ndarray:
        v, d = self._near(x)
        out = np.zeros_like(x)
        db = -self.kappa * (2.0 * (d - self.d_hat) * np.log(d / self.d_hat) + (d - self.d_hat) ** 2 / d)
        out[v] = db[:, None] * self.normal
        return out

    def hessian(self, x: np.ndarray):
        v, d = self._near(x)
        r = d - self.d_hat
        ddb = -self.kappa * (2.0 * np.log(d / self.d_hat) + 4.0 * r / d - r ** 2 / d ** 2)
        nn = np.outer(self.normal, self.normal)
        dofs = 3 * v[:, None] + np.arange(3)
        rows = np.repeat(dofs, 3, axis=1).ravel()
        cols = np.tile(dofs, (1, 3)).ravel()
        data = (ddb[:, None, None] * nn).ravel()
        return sp.csr_matrix((data, (rows, cols)), shape=(x.size, x.size))

    def max_step(self, x: np.ndarray, dx: np.ndarray) -> float:
        d = self.heights(x)
        closing = dx[self.vertices] @ self.normal
        down = closing < 0.0
        if not np.any(down):
            return 1.0
        return float(min(1.0, np.min((1.0 - FLOOR_KEEP) * d[down] / -closing[down])))


class FloorFriction:
    """The floor's friction as a term of the settle: IPC's lagged friction (Li et al. 2020) on
    every vertex the floor's barrier pushes, its normal force lam_v lagged at the step's start
    (:meth:`lag`), its slip u_v the tangential share of its move over the step:

        D(x) = FRICTION sum_v lam_v f0(|u_v|),   f0(y) = y^2 / eps - y^3 / (3 eps^2) + eps / 3 (y < eps), y after,

    eps = SLIP rest spacings (below it the friction is a drag, growing with the slip to its full
    FRICTION lam_v at eps), its Hessian
    the majoriser FRICTION lam_v (f1(y) / y) T (T the tangential projector: the same gradient and
    minimum, positive).  Without it nothing stops a body spinning or sliding on the floor (its
    forces are all normal to it)."""

    def __init__(self, floor: Floor, eps: float):
        self.floor, self.eps = floor, eps
        self.tangent = np.eye(3) - np.outer(floor.normal, floor.normal)
        self.start, self.lam = None, np.zeros(0)

    def lag(self, x: np.ndarray) -> None:
        """The step starts at x: the normal forces and the slip's origin from there."""
        self.start = x.copy()
        force = -(self.floor.gradient(x) @ self.floor.normal)
        self.vertices = np.flatnonzero(force > 0.0)
        self.lam = FRICTION * force[self.vertices]

    def _slip(self, x: np.ndarray):
        u = (x[self.vertices] - self.start[self.vertices]) @ self.tangent
        return u, np.linalg.norm(u, axis=1)

    def value(self, x: np.ndarray) -> float:
        if self.start is None or not len(self.vertices):
            return 0.0
        _, y = self._slip(x)
        e = self.eps
        f0 = np.where(y < e, y * y / e - y ** 3 / (3.0 * e * e) + e / 3.0, y)
        return float(np.sum(self.lam * f0))

    def _weights(self, y: np.ndarray) -> np.ndarray:
        """f1(y) / y."""
        e = self.eps
        return np.where(y < e, 2.0 / e - y / (e * e), 1.0 / np.maximum(y, 1e-300))

    def gradient(self, x: np.ndarray) -> np.ndarray:
        out = np.zeros_like(x)
        if self.start is None or not len(self.vertices):
            return out
        u, y = self._slip(x)
        out[self.vertices] = (self.lam * self._weights(y))[:, None] * u
        return out

    def hessian(self, x: np.ndarray):
        if self.start is None or not len(self.vertices):
            return sp.csr_matrix((x.size, x.size))
        _, y = self._slip(x)
        w = self.lam * self._weights(y)
        dofs = 3 * self.vertices[:, None] + np.arange(3)
        rows = np.repeat(dofs, 3, axis=1).ravel()
        cols = np.tile(dofs, (1, 3)).ravel()
        return sp.csr_matrix(((w[:, None, None] * self.tangent).ravel(), (rows, cols)), shape=(x.size, x.size))

    def max_step(self, x: np.ndarray, dx: np.ndarray) -> float:
        return 1.0


@dataclass(frozen=True)
class Spring:
    """One joint's spring: stiffness k, the joint's vertex, the near bubble's ring and the far one's
    (SPRING_RING rings from the joint), the far bubble's frame in the near one's as put down (9,)."""

    k: float
    joint: int
    near: np.ndarray
    far: np.ndarray
    rest: np.ndarray


def _frame(centre: np.ndarray, vertex: np.ndarray, joint: np.ndarray) -> np.ndarray:
    """(..., 3, 3) a bubble's frame at a joint: its direction from the joint (to its ring's
    centroid), and the direction to a vertex of that ring made square to it (and their cross)."""
    e1 = centre - joint
    e1 = e1 / np.linalg.norm(e1, axis=-1, keepdims=True)
    w = vertex - centre
    e2 = w - np.sum(w * e1, axis=-1, keepdims=True) * e1
    e2 = e2 / np.linalg.norm(e2, axis=-1, keepdims=True)
    return np.stack([e1, e2, np.cross(e1, e2)], axis=-2)


def relative_frame(q: np.ndarray) -> np.ndarray:
    """(..., 9) the far bubble's frame in the near one's, from (..., 15) coordinates: the joint,
    the near ring's centroid and a vertex of it, the far ring's centroid and a vertex of it."""
    j = q[..., 0:3]
    near = _frame(q[..., 3:6], q[..., 6:9], j)
    far = _frame(q[..., 9:12], q[..., 12:15], j)
    return np.matmul(near, np.swapaxes(far, -1, -2)).reshape(*q.shape[:-1], 9)


def _cross_matrix(v: np.ndarray) -> np.ndarray:
    """(..., 3, 3) [v]x."""
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2], out[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    return out - np.swapaxes(out, -1, -2)


def _frame_derivative(centre: np.ndarray, vertex: np.ndarray, joint: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(..., 3, 3) the frame (:func:`_frame`) and (..., 3, 3, 9) its derivative by (joint, centre,
    vertex): e1 = a / |a| (a = centre - joint) moves by (I - e1 e1^T) / |a| da; e2 = u / |u|, u = w -
    (w . e1) e1 (w = vertex - centre), by (I - e2 e2^T) / |u| du; e3 = e1 x e2 by de1 x e2 + e1 x de2."""
    eye = np.eye(3)
    a = centre - joint
    length = np.linalg.norm(a, axis=-1, keepdims=True)
    e1 = a / length
    p1 = (eye - e1[..., :, None] * e1[..., None, :]) / length[..., None]
    w = vertex - centre
    t = np.sum(w * e1, axis=-1, keepdims=True)
    u = w - t * e1
    size = np.linalg.norm(u, axis=-1, keepdims=True)
    e2 = u / size
    p2 = (eye - e2[..., :, None] * e2[..., None, :]) / size[..., None]
    du_da = -(e1[..., :, None] * w[..., None, :] + t[..., None] * eye) @ p1
    du_dw = eye - e1[..., :, None] * e1[..., None, :]
    d1 = np.concatenate([-p1, p1, np.zeros_like(p1)], axis=-1)                 # (..., 3, 9)
    d2 = p2 @ np.concatenate([-du_da, du_da - du_dw, du_dw], axis=-1)
    d3 = -_cross_matrix(e2) @ d1 + _cross_matrix(e1) @ d2
    return np.stack([e1, e2, np.cross(e1, e2)], axis=-2), np.stack([d1, d2, d3], axis=-3)


def relative_frame_jacobian(q: np.ndarray) -> np.ndarray:
    """(..., 9, 15) d(:func:`relative_frame`)/dq: the near frame N and the far one F differentiated
    (:func:`_frame_derivative`), d(N F^T) = dN F^T + N dF^T (the joint in both)."""
    j = q[..., 0:3]
    near, dnear = _frame_derivative(q[..., 3:6], q[..., 6:9], j)
    far, dfar = _frame_derivative(q[..., 9:12], q[..., 12:15], j)
    dn = np.zeros(dnear.shape[:-1] + (15,))
    dn[..., 0:9] = dnear
    df = np.zeros(dfar.shape[:-1] + (15,))
    df[..., 0:3], df[..., 9:15] = dfar[..., 0:3], dfar[..., 3:9]
    d = np.einsum("...akq,...bk->...abq", dn, far) + np.einsum("...ak,...bkq->...abq", near, df)
    return d.reshape(*q.shape[:-1], 9, 15)


class JointSprings:
    """The joints' springs as a term of the chamber solve (module docstring), all at once."""

    def __init__(self, springs: list[Spring], n: int):
        self.springs, self.n = springs, n
        self.k = np.array([s.k for s in springs], dtype=np.float64)
        self.rest = np.array([s.rest for s in springs], dtype=np.float64).reshape(-1, 9)
        # each coordinate point (joint, near centroid, near vertex, far centroid, far vertex) as a
        # weighted sum of vertices: (spring, point) -> vertices and weights
        self._vertices, self._weights, self._points = [], [], []
        for i, sp_ in enumerate(springs):
            for point, (vertices, weight) in enumerate((([sp_.joint], 1.0), (sp_.near, 1.0 / len(sp_.near)),
                                                         ([sp_.near[0]], 1.0), (sp_.far, 1.0 / len(sp_.far)),
                                                         ([sp_.far[0]], 1.0))):
                self._vertices += list(vertices)
                self._weights += [weight] * len(vertices)
                self._points += [5 * i + point] * len(vertices)
        self._vertices = np.array(self._vertices, dtype=np.int64)
        self._weights = np.array(self._weights)
        self._points = np.array(self._points, dtype=np.int64)

    def _coordinates(self, x: np.ndarray) -> np.ndarray:
        """(springs, 15) every spring's coordinates (:func:`relative_frame`)."""
        q = np.zeros((5 * len(self.springs), 3))
        np.add.at(q, self._points, self._weights[:, None] * x[self._vertices])
        return q.reshape(-1, 15)

    def _spread(self, dq: np.ndarray) -> np.ndarray:
        """(n, 3) a per-coordinate vector (springs, 15) taken back onto the vertices (the map's
        transpose)."""
        out = np.zeros((self.n, 3))
        np.add.at(out, self._vertices, self._weights[:, None] * dq.reshape(-1, 3)[self._points])
        return out

    def _residuals(self, q: np.ndarray) -> np.ndarray:
        """(springs, 9) the frames' differences, scaled so that k/2 |r|^2 is k/2 theta^2 for a small
        turn by theta (|R - I|_F^2 = 4 (1 - cos theta))."""
        return (relative_frame(q) - self.rest) / np.sqrt(2.0)

    def _jacobians(self, q: np.ndarray) -> np.ndarray:
        """(springs, 9, 15) d(residual)/dq (:func:`relative_frame_jacobian`)."""
        return relative_frame_jacobian(q) / np.sqrt(2.0)

    def value(self, x: np.ndarray) -> float:
        if not self.springs:
            return 0.0
        r = self._residuals(self._coordinates(x))
        return float(0.5 * np.sum(self.k * np.sum(r * r, axis=1)))

    def gradient(self, x: np.ndarray) -> np.ndarray:
        if not self.springs:
            return np.zeros((self.n, 3))
        q = self._coordinates(x)
        r = self._residuals(q)
        return self._spread(self.k[:, None] * np.einsum("sij,si->sj", self._jacobians(q), r))

    def hessian(self, x: np.ndarray):
        if not self.springs:
            return sp.csr_matrix((3 * self.n, 3 * self.n))
        q = self._coordinates(x)
        jac = self._jacobians(q)
        blocks = self.k[:, None, None] * np.einsum("sij,sik->sjk", jac, jac)        # (springs, 15, 15)
        # through the map: point a of spring s is sum_v w_v x_v, so the block of (v, u) is
        # w_v w_u blocks[s, 3a:3a+3, 3b:3b+3]
        rows, cols, data = [], [], []
        for s_ in range(len(self.springs)):
            mine = np.flatnonzero(self._points // 5 == s_)
            pts = self._points[mine] % 5
            dof = (3 * self._vertices[mine][:, None] + np.arange(3)).ravel()          # (m * 3,)
            idx = (3 * pts[:, None] + np.arange(3)).ravel()
            w = np.repeat(self._weights[mine], 3)
            block = blocks[s_][np.ix_(idx, idx)] * np.outer(w, w)
            rows.append(np.repeat(dof, len(dof)))
            cols.append(np.tile(dof, len(dof)))
            data.append(block.ravel())
        return sp.csr_matrix((np.concatenate(data), (np.concatenate(rows), np.concatenate(cols))),
                             shape=(3 * self.n, 3 * self.n))

    def max_step(self, x: np.ndarray, dx: np.ndarray) -> float:
        return 1.0

    def angles(self, x: np.ndarray) -> np.ndarray:
        """(springs,) each joint's turn from its pose as put down (radians)."""
        if not self.springs:
            return np.zeros(0)
        turn = relative_frame(self._coordinates(x)).reshape(-1, 3, 3) @ np.swapaxes(self.rest.reshape(-1, 3, 3), 1, 2)
        return np.arccos(np.clip(0.5 * (np.trace(turn, axis1=1, axis2=2) - 1.0), -1.0, 1.0))


def joint_stiffness(pressure: float, radii: tuple[float, float], mu: float, rest_radius: float,
                    thickness: float, gathered: float) -> tuple[float, float]:
    """(k_bear, k_rope): a twist joint's bending stiffness (module docstring), in the solver's
    units (pressure times length cubed).  pressure: the lower of its two bubbles'; radii: theirs;
    mu, rest_radius, thickness: the rubber and the rest tube; gathered: the rest length the twist
    gathered into its rope."""
    r1, r2 = radii
    a = PRESSED * min(r1, r2)
    bear = pressure * np.pi * a * a * r1 * r2 / (r1 + r2)
    rope = 3.0 * mu * np.pi * (rest_radius * thickness) ** 2 / gathered
    return float(bear), float(rope)


def rope_stretch(mu: float, rest_radius: float, thickness: float, gathered: float) -> float:
    """A twist joint's stiffness against its two bubbles' ends parting, in the solver's units
    (pressure times length): the wound rope's (cross-section 2 pi R H, gathered from the rest
    length ``gathered``, Young's modulus 3 mu) pulled along, 3 mu 2 pi R H / ell.  The settle's
    ball springs are BALL times it."""
    return float(3.0 * mu * 2.0 * np.pi * rest_radius * thickness / gathered)


def _rotations(v: np.ndarray) -> np.ndarray:
    """(k, 3, 3) the rotations by the rotation vectors ``v`` (k, 3) (Rodrigues)."""
    theta = np.linalg.norm(v, axis=1)
    k = np.where(theta[:, None] > 0.0, v / np.where(theta > 0.0, theta, 1.0)[:, None], 0.0)
    cross = np.zeros((len(v), 3, 3))
    cross[:, 0, 1], cross[:, 0, 2], cross[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    cross = cross - np.swapaxes(cross, 1, 2)
    s, c = np.sin(theta)[:, None, None], np.cos(theta)[:, None, None]
    return np.eye(3) + s * cross + (1.0 - c) * (cross @ cross)


def _rotation_vectors(r: np.ndarray) -> np.ndarray:
    """(k, 3) the rotation vectors of the rotations ``r`` (k, 3, 3) (turns under pi)."""
    cos = np.clip(0.5 * (np.trace(r, axis1=1, axis2=2) - 1.0), -1.0, 1.0)
    theta = np.arccos(cos)
    axial = 0.5 * np.stack([r[:, 2, 1] - r[:, 1, 2], r[:, 0, 2] - r[:, 2, 0], r[:, 1, 0] - r[:, 0, 1]], axis=1)
    sinc = np.where(theta > 1e-8, np.sin(theta) / np.where(theta > 1e-8, theta, 1.0), 1.0)
    return axial / sinc[:, None]


class RigidBubbles:
    """The made balloon's bubbles as rigid bodies on their joints (module docstring: the settle).

    x: (n, 3) the skin at rest, where the bodies' frames start (each body's rotation the identity,
    its centre its rubber's centre of mass); rep: (n,) the vertex each vertex follows; faces,
    chamber: the faces carrying rubber and each one's chamber (a body); mass: (n,) each vertex's
    rubber (on the representatives); ball: the joints' stiffness against their bubbles' ends
    parting; terms: the energies on the carried skin (value, gradient (n, 3), Hessian (3n, 3n),
    max_step; the contact also ``free``); inertia: (n,) each vertex's m / h^2; length: the rest
    mesh spacing.

    A vertex of one body's faces is carried by it; a joint's vertex (a ring twisted shut, or a
    lock's knot: faces of two bodies or more) is carried by each of them and seen at their mean,
    each body's copy held to the others by the ball spring (its energy ball/2 |copy - mean|^2)."""

    def __init__(self, x: np.ndarray, rep: np.ndarray, faces: np.ndarray, chamber: np.ndarray,
                 mass: np.ndarray, ball: float, terms: tuple, inertia: np.ndarray, length: float):
        n = len(x)
        self.n, self.terms, self.ball, self.length = n, terms, ball, length
        self.inertia = inertia
        incidence = np.unique(np.stack([rep[faces].ravel(), np.repeat(chamber, 3)], axis=1), axis=0)
        self.n_bodies = int(incidence[:, 1].max()) + 1
        count = np.bincount(incidence[:, 0], minlength=n)
        start = np.searchsorted(incidence[:, 0], np.arange(n))
        owner = rep.copy()
        lone = np.flatnonzero(count[owner] == 0)          # carrying no face: with the nearest that does
        if len(lone):
            used = np.flatnonzero(count > 0)
            owner[lone] = used[np.argmin(np.linalg.norm(x[lone, None] - x[None, used], axis=2), axis=1)]
        k = count[owner]
        self.pair_v = np.repeat(np.arange(n), k)
        first = np.repeat(start[owner], k)
        offset = np.arange(len(self.pair_v)) - np.repeat(np.cumsum(k) - k, k)
        self.pair_b = incidence[first + offset, 1]
        self.pair_w = 1.0 / np.repeat(k, k)
        m = self.pair_w * mass[self.pair_v]
        self.body_mass = np.bincount(self.pair_b, m, minlength=self.n_bodies)
        self.centre0 = np.stack([np.bincount(self.pair_b, m * x[self.pair_v, i], minlength=self.n_bodies)
                                 for i in range(3)], axis=1) / self.body_mass[:, None]
        self.r0 = x[self.pair_v] - self.centre0[self.pair_b]
        self.reach = np.zeros(self.n_bodies)              # each body's farthest vertex from its centre
        np.maximum.at(self.reach, self.pair_b, np.linalg.norm(self.r0, axis=1))
        # the joints' copies: pairs of a vertex of two bodies or more (itself a representative)
        self.shared = np.flatnonzero((k[self.pair_v] > 1) & (rep[self.pair_v] == self.pair_v))

    # --- the carried skin -----------------------------------------------------

    def copies(self, q: tuple) -> tuple[np.ndarray, np.ndarray]:
        """(pairs, 3) each (vertex, body) pair's copy of the vertex and its offset from the centre."""
        c, r = q
        u = np.einsum("pij,pj->pi", r[self.pair_b], self.r0)
        return c[self.pair_b] + u, u

    def skin(self, q: tuple) -> np.ndarray:
        """(n, 3) the skin the bodies carry in pose q = (centres (B, 3), rotations (B, 3, 3))."""
        p, _ = self.copies(q)
        return np.stack([np.bincount(self.pair_v, self.pair_w * p[:, i], minlength=self.n) for i in range(3)], axis=1)

    def jacobian(self, q: tuple) -> tuple[np.ndarray, np.ndarray]:
        """(3n, 6B) d(skin)/d(the bodies' moves: translation, then rotation vector, each), and
        (pairs, 3, 6) each pair's block [I | -[u]x]."""
        _, u = self.copies(q)
        block = np.zeros((len(u), 3, 6))
        block[:, :, :3] = np.eye(3)
        block[:, 0, 4], block[:, 0, 5] = u[:, 2], -u[:, 1]
        block[:, 1, 3], block[:, 1, 5] = -u[:, 2], u[:, 0]
        block[:, 2, 3], block[:, 2, 4] = u[:, 1], -u[:, 0]
        j = np.zeros((self.n, self.n_bodies, 3, 6))
        np.add.at(j, (self.pair_v, self.pair_b), self.pair_w[:, None, None] * block)
        return j.transpose(0, 2, 1, 3).reshape(3 * self.n, 6 * self.n_bodies), block

    def moved(self, q: tuple, d: np.ndarray, alpha: float = 1.0) -> tuple:
        """The pose q moved by alpha d ((B, 6): translations, rotation vectors), the turns composed exactly."""
        c, r = q
        return c + alpha * d[:, :3], _rotations(alpha * d[:, 3:]) @ r

    # --- the energy and its derivatives in the bodies' coordinates ------------

    def _ball(self, q: tuple, x: np.ndarray) -> tuple[float, np.ndarray]:
        """The ball springs' energy and each joint copy's difference from the vertex seen (k, 3)."""
        p, _ = self.copies(q)
        e = p[self.shared] - x[self.pair_v[self.shared]]
        return 0.5 * self.ball * float(np.sum(e * e)), e

    def energy(self, q: tuple, anchor: np.ndarray, x: np.ndarray | None = None,
               inertia: np.ndarray | None = None) -> float:
        """Every term on the carried skin, the inertia about the prediction ``anchor`` (n, 3) and the
        ball springs.  ``inertia``: (n,) the step's m / dt^2 a vertex (``self.inertia``, the full
        step's, if None)."""
        x = self.skin(q) if x is None else x
        inertia = self.inertia if inertia is None else inertia
        value = sum(term.value(x) for term in self.terms)
        value += 0.5 * float(np.sum(inertia[:, None] * (x - anchor) ** 2))
        return value + self._ball(q, x)[0]

    def newton_system(self, q: tuple, anchor: np.ndarray,
                      inertia: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(gradient (6B,), Hessian (6B, 6B), the skin's Jacobian (3n, 6B)) of :meth:`energy` at q
        (``inertia`` as there): the terms' gradients and Hessians pulled back through the Jacobian
        (Gauss-Newton: the rotations' own curvature left out), made positive on its eigenvalues."""
        inertia = self.inertia if inertia is None else inertia
        x = self.skin(q)
        jac, block = self.jacobian(q)
        g = sum(term.gradient(x) for term in self.terms) + inertia[:, None] * (x - anchor)
        h = self.terms[0].hessian(x)
        for term in self.terms[1:]:
            h = h + term.hessian(x)
        hj = h @ jac + np.repeat(inertia, 3)[:, None] * jac
        grad, hess = jac.T @ g.ravel(), jac.T @ hj
        _, e = self._ball(q, x)
        if len(e):
            # a copy's difference moves with its body's block less the vertex seen's row
            rows = (3 * self.pair_v[self.shared][:, None] + np.arange(3)).ravel()
            diff = -jac[rows].reshape(len(e), 3, -1)
            cols = 6 * self.pair_b[self.shared][:, None] + np.arange(6)
            np.add.at(diff, (np.arange(len(e))[:, None, None], np.arange(3)[None, :, None], cols[:, None, :]),
                      block[self.shared])
            diff = diff.reshape(3 * len(e), -1)
            grad = grad + self.ball * diff.T @ e.ravel()
            hess = hess + self.ball * diff.T @ diff
        hess = 0.5 * (hess + hess.T)
        w, v = np.linalg.eigh(hess)
        floor = 1e-12 * max(float(w[-1]), 1e-300)
        return grad, (v * np.maximum(w, floor)) @ v.T, jac


def _contact(terms: tuple):
    return next((t for t in terms if hasattr(t, "free")), None)


def _free_move(bubbles: RigidBubbles, x0: np.ndarray, x1: np.ndarray) -> bool:
    """The straight move x0 -> x1 keeps every vertex over the floor and passes no skin through another."""
    for term in bubbles.terms:
        if isinstance(term, Floor) and np.min(term.heights(x1)) <= FLOOR_KEEP * np.min(term.heights(x0)):
            return False
    contact = _contact(bubbles.terms)
    return contact is None or contact.free(x0, x1)


def _rigid_newton(bubbles: RigidBubbles, q: tuple, anchor: np.ndarray, d_hat: float,
                  inertia: np.ndarray) -> tuple[tuple, int]:
    """The backward-Euler step's pose (``inertia``: (n,) the step's m / dt^2 a vertex): Newton on
    the bodies' coordinates from q, each step's turn
    kept small (its chord off the arc by at most TURN_CHORD d_hat on any vertex) and its share
    bounded by the floor's and the contact's collision-free share of the carried skin's move,
    then backtracked to a decrease of the energy.  Converged when a step moves no vertex
    NEWTON_MOVE rest spacings.  Raises SolveError if a step is cut to nothing or the iterations
    run out."""
    contact = _contact(bubbles.terms)
    floors = [t for t in bubbles.terms if isinstance(t, Floor)]
    for it in range(1, RIGID_ITERATIONS + 1):
        x = bubbles.skin(q)
        grad, hess, jac = bubbles.newton_system(q, anchor, inertia)
        d = np.linalg.solve(hess, -grad).reshape(-1, 6)
        move = float(np.max(np.linalg.norm((jac @ d.ravel()).reshape(-1, 3), axis=1))) / bubbles.length
        if move <= NEWTON_MOVE:
            return q, it
        turn = np.linalg.norm(d[:, 3:], axis=1)
        allowed = np.sqrt(8.0 * TURN_CHORD * d_hat / np.maximum(bubbles.reach, 1e-300))
        scale = float(min(1.0, np.min(np.where(turn > 0.0, allowed / np.where(turn > 0.0, turn, 1.0), np.inf))))
        d = scale * d
        dx = bubbles.skin(bubbles.moved(q, d)) - x
        alpha = min([1.0] + [t.max_step(x, dx) for t in floors] + ([contact.max_step(x, dx)] if contact else []))
        e0, slope = bubbles.energy(q, anchor, x, inertia), float(grad @ d.ravel())
        while True:
            if alpha < 1e-8:
                raise SolveError("a settling step's line search came to nothing")
            trial = bubbles.moved(q, d, alpha)
            y = bubbles.skin(trial)
            if (all(np.min(t.heights(y)) > 0.0 for t in floors) and bubbles.energy(trial, anchor, y, inertia) <= e0 + 1e-4 * alpha * slope
                    and (contact is None or contact.free(x, y))):
                break
            alpha *= 0.5
        q = trial
    raise SolveError(f"no settling step converges in {RIGID_ITERATIONS} iterations")


def settle_rigid(bubbles: RigidBubbles, d_hat: float, steps: int = FRAME_STEPS, watch=None) -> tuple:
    """At most ``steps`` settling steps of the bubbles as rigid bodies from rest where they stand:
    backward Euler (each step the minimum of :meth:`RigidBubbles.energy` about the inertial
    prediction, the bodies carried on at the last step's velocities); a step whose Newton fails is
    taken again at half the time step.  Stops after a step that moves no vertex SETTLED_MOVE rest
    spacings.  ``watch``, if given, is called after each step taken with the bodies, the skin
    before and after it, its time step over h and Newton's iterations (bench/settling.py).
    Returns (the skin (n, 3), the steps taken, the last step's largest move over the rest spacing).
    BLAS runs on one thread (physics/linear.py): the Newton systems are 6B square and the pull-backs
    3n x 6B, and threads spinning on them cost (on the test tube of tests/test_twisting.py, at a
    load of 3-4 on 2 cores) 54 ms a product of 0.35 ms, and its frames 31-33's settle 37 CPU-s
    against 8."""
    with one_blas_thread():
        return _settle_rigid(bubbles, d_hat, steps, watch)


def _settle_rigid(bubbles: RigidBubbles, d_hat: float, steps: int, watch) -> tuple:
    q = (bubbles.centre0.copy(), np.repeat(np.eye(3)[None], bubbles.n_bodies, axis=0))
    velocity, spin = np.zeros((bubbles.n_bodies, 3)), np.zeros((bubbles.n_bodies, 3))   # per step h
    stiffness, taken, move = 1.0, 0, np.inf
    a = bubbles.skin(q)
    while taken < steps:
        dt = 1.0 / np.sqrt(stiffness)                    # the step, times h
        inertia = bubbles.inertia * stiffness            # m / (dt h)^2 a vertex
        predicted = (q[0] + dt * velocity, _rotations(dt * spin) @ q[1])
        anchor = bubbles.skin(predicted)
        for term in bubbles.terms:
            if isinstance(term, FloorFriction):
                term.lag(a)
        start = predicted if taken and _free_move(bubbles, a, anchor) else q
        try:
            after, iterations = _rigid_newton(bubbles, start, anchor, d_hat, inertia)
        except SolveError:
            stiffness *= 4.0
            if stiffness > 1e6:
                raise SolveError(f"no settling step converges (inertia {stiffness:.3g} times the mass's)") from None
            continue
        x = bubbles.skin(after)
        taken += 1
        if watch is not None:
            watch(bubbles, a, x, dt, iterations)
        move = float(np.max(np.linalg.norm(x - a, axis=1))) / bubbles.length
        velocity = (after[0] - q[0]) / dt
        spin = _rotation_vectors(after[1] @ np.swapaxes(q[1], 1, 2)) / dt
        q, a = after, x
        stiffness = max(1.0, stiffness / 4.0)
        if move <= SETTLED_MOVE:
            break
    return a, taken, move
