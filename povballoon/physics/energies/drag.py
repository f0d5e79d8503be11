"""Quadratic air drag, face by face: F = -1/2 rho_air C_d A |v| v.

A is the area the skin turns to the motion.  Each face f (area a_f, outward
normal n_f, velocity v_f the mean of its corners') takes the share of it that
faces its own motion, a_f (n_f . v_f/|v_f|)+, so for a skin moving as a whole
the faces' forces sum to exactly -1/2 rho C_d A |v| v with A its projected
(frontal) area; a swinging or wobbling skin gets the drag of each part's own
motion.  The facing weights c_f = 1/2 rho C_d a_f (n_f . v_f/|v_f|)+ are taken
at the step's start (lagged, as IPC lags friction), which makes the force a
gradient in v:

    P(v) = sum_f c_f |v_f|^3 / 3,    dP/dv_f = c_f |v_f| v_f,
    d2P/dv_f2 = c_f (|v_f| I + v_f v_f^T / |v_f|)        (positive semi-definite),

and each corner carries a third of its face's (v_f = (v_a + v_b + v_c) / 3).
"""

from __future__ import annotations

import numpy as np

from .base import Dissipation, Last, Velocity, corner_dofs, element_matrix, scatter_rows


def facing_weights(x: np.ndarray, v: np.ndarray, faces: np.ndarray, half_rho_cd: float) -> np.ndarray:
    """c_f = 1/2 rho C_d a_f (n_f . v_f/|v_f|)+ at positions x, velocities v: (m,) float."""
    a, b, c = (x[faces[:, k]] for k in range(3))
    area_normal = 0.5 * np.cross(b - a, c - a)                       # a_f n_f
    vf = v[faces].mean(axis=1)
    speed = np.linalg.norm(vf, axis=1)
    facing = np.einsum("mi,mi->m", area_normal, vf) / np.maximum(speed, 1e-300)
    return half_rho_cd * np.maximum(facing, 0.0)


class Drag(Dissipation):
    """faces: (m, 3) int (global vertex indices, outward); weights: (m,) c_f (kg/m)."""

    def __init__(self, faces: np.ndarray, n_total: int, weights: np.ndarray, velocity: Velocity, weight: float):
        super().__init__(velocity, weight)
        self.faces, self.n_total, self.c = np.asarray(faces, dtype=np.int64), n_total, weights
        self._dofs = corner_dofs(self.faces)
        self._at = Last()                             # _face_velocities of the last v

    def _face_velocities(self, v):
        """(vf, |vf|) per face (the last v's kept: the line search's accepted trial is where the next
        gradient and Hessian are asked; read only)."""
        def make():
            # the corners' mean, summed in np.mean's order (the same bits, without its reduction: twice as fast)
            vf = (v[self.faces[:, 0]] + v[self.faces[:, 1]] + v[self.faces[:, 2]]) / 3.0
            return vf, np.linalg.norm(vf, axis=1)
        return self._at.of(v, make)

    def power(self, v):
        _, speed = self._face_velocities(v)
        return float(np.dot(self.c, speed ** 3)) / 3.0

    def power_gradient(self, v):
        vf, speed = self._face_velocities(v)
        per_face = (self.c * speed)[:, None] * vf / 3.0
        return scatter_rows(self.faces.ravel(), np.repeat(per_face, 3, axis=0), self.n_total)

    def power_hessian(self, v):
        return element_matrix(self.power_blocks(v), 3 * self.n_total)

    def power_blocks(self, v):
        return self._dofs, np.tile(self._face_block(v), (1, 3, 3))               # (m, 9, 9): every corner pair

    def _face_block(self, v):
        """(m, 3, 3): each face's d2P/dvf2 / 9, a corner pair's block."""
        vf, speed = self._face_velocities(v)
        unit = vf / np.maximum(speed, 1e-300)[:, None]
        h = self.c[:, None, None] * (speed[:, None, None] * np.eye(3) + speed[:, None, None] * unit[:, :, None] * unit[:, None, :])
        return h / 9.0

    def element_blocks(self, x):
        """Dissipation.element_blocks' numbers, each face's block scaled before it is tiled to its
        nine corner pairs (a ninth of the products)."""
        if np.ndim(self.velocity.rate) != 0:
            return None
        return self._dofs, np.tile((self.velocity.rate ** 2) * self._face_block(self.velocity(x)) * self.weight, (1, 3, 3))
