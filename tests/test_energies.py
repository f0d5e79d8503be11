"""The terms of the dynamic step's incremental potential, each by finite differences of
its own value (gradient) and of its own gradient (Hessian, rank-one parts included)."""

from __future__ import annotations

import ipctk
import numpy as np
import pytest

from povballoon.geometry.surface import grid_faces
from povballoon.physics import Law, Membrane
from povballoon.physics.energies import (Contact, Drag, Elastic, Gravity, Inertia, Obstacle, PrescribedVolume, SealedGas, Tether,
                                         Velocity, Viscosity, VolumeConstraint, VolumeMoment)
from povballoon.physics.energies.drag import facing_weights
from povballoon.physics.energies.tether import stiffness_for


def uv_sphere(rings: int, around: int, radius: float, centre=(0.0, 0.0, 0.0)):
    theta = np.linspace(0.0, np.pi, rings + 2)[1:-1]
    phi = np.linspace(0.0, 2.0 * np.pi, around, endpoint=False)
    ring_points = np.stack([np.sin(theta)[:, None] * np.cos(phi), np.sin(theta)[:, None] * np.sin(phi),
                            np.broadcast_to(-np.cos(theta)[:, None], (rings, around))], axis=-1)
    v = radius * np.concatenate([[[0.0, 0.0, -1.0]], ring_points.reshape(-1, 3), [[0.0, 0.0, 1.0]]])
    return v + np.asarray(centre), np.asarray(grid_faces(rings, around))


RINGS, AROUND = 5, 8


@pytest.fixture
def system():
    """Two small skins side by side (SI units), stretched and jiggled: x (N, 3)."""
    rng = np.random.default_rng(7)
    rest_a, faces = uv_sphere(RINGS, AROUND, 0.05)
    rest_b, _ = uv_sphere(RINGS, AROUND, 0.04, centre=(0.2, 0.0, 0.0))
    law = Law("neo-hookean", 3e5)
    membranes = [Membrane(r, faces, np.full(len(faces), 2e-4), law) for r in (rest_a, rest_b)]
    n = len(rest_a)
    x = np.vstack([1.4 * rest_a, 1.3 * (rest_b - [0.2, 0, 0]) + [0.2, 0, 0]])
    x += rng.normal(scale=2e-3, size=x.shape)
    return membranes, x, n, faces


def check_derivatives(energy, x, rtol=1e-5, step=1e-7, rank_one=True):
    """Central differences of value -> gradient and of gradient -> Hessian (+ rank-one parts)."""
    rng = np.random.default_rng(3)
    d = rng.normal(size=x.shape)
    d /= np.linalg.norm(d)
    g = energy.gradient(x)
    fd = (energy.value(x + step * d) - energy.value(x - step * d)) / (2 * step)
    assert np.isclose(np.sum(g * d), fd, rtol=rtol, atol=1e-9 * max(1.0, abs(fd))), (np.sum(g * d), fd)
    h = energy.hessian(x) @ d.ravel()
    if rank_one:
        for c, u in energy.rank_one(x):
            h = h + c * u.ravel() * float(np.sum(u * d))
    fd_h = ((energy.gradient(x + step * d) - energy.gradient(x - step * d)) / (2 * step)).ravel()
    scale = np.max(np.abs(fd_h)) + 1e-30
    np.testing.assert_allclose(h / scale, fd_h / scale, atol=max(rtol, 1e-6) * 10)


def test_inertia_and_gravity(system):
    _, x, _, _ = system
    mass = np.linspace(1e-4, 2e-4, len(x))
    check_derivatives(Inertia(mass, x * 0.9, 4.0 * 24 ** 2), x)
    g = Gravity(mass, np.array([0.0, -9.81, 0.0]))
    check_derivatives(g, x)
    assert np.isclose(g.value(x + [0, 1.0, 0]) - g.value(x), 9.81 * mass.sum())


def test_elastic(system):
    membranes, x, n, _ = system
    check_derivatives(Elastic(membranes[1], n, 2 * n, project=False), x)


def test_sealed_gas_and_its_rank_one_part(system):
    membranes, x, n, _ = system
    v = membranes[0].volume(x[:n])
    for gamma in (1.4, 1.0):
        gas = SealedGas(membranes[0], 0, 2 * n, 101325.0 + 800.0, 0.9 * v, gamma, 101325.0)
        check_derivatives(gas, x, rtol=1e-6, step=1e-8)
        # dU/dV is minus the gauge pressure
        dv = 1e-9
        u = lambda vol: gas.potential(vol)  # noqa: E731
        assert np.isclose((u(v + dv) - u(v - dv)) / (2 * dv), 101325.0 - gas.pressure(v), rtol=1e-4)
    c = VolumeConstraint(membranes[0], 0, 2 * n, v)
    check_derivatives(c, x)
    check_derivatives(PrescribedVolume(membranes[0], 0, 2 * n, 0.8 * v, 700.0, 1e3 * 101325.0 / v), x,
                      rtol=2e-5, step=1e-8)


def test_volume_moment_is_buoyancy(system):
    membranes, x, n, faces = system
    g = np.array([0.0, -9.81, 0.0])
    both = np.vstack([faces, faces + n])
    b = VolumeMoment(both, 2 * n, 1.2, g)
    check_derivatives(b, x)
    # a translation changes it by the displaced air's weight: the force is rho V g, upward
    volume = membranes[0].volume(x[:n]) + membranes[1].volume(x[n:])
    assert np.isclose(b.value(x + [0.0, 0.3, 0.0]) - b.value(x), -1.2 * 9.81 * volume * 0.3, rtol=1e-10)
    force = -b.gradient(x).sum(axis=0)
    np.testing.assert_allclose(force, -1.2 * volume * g, rtol=1e-10, atol=1e-14)


def test_drag_sums_to_the_frontal_area_law(system):
    membranes, x, n, faces = system
    rng = np.random.default_rng(5)
    v0 = rng.normal(size=x.shape)
    velocity = Velocity(48.0, x - 0.01, v0)
    weights = facing_weights(x, velocity(x), faces, 0.5 * 1.2 * 0.47)
    check_derivatives(Drag(faces, 2 * n, weights, velocity, 1 / 48), x)
    # a skin moving as a whole: the faces' forces sum to 1/2 rho C_d A |v| v, A its projected area
    r, f = uv_sphere(24, 48, 0.1)
    u = np.array([0.0, 1.5, 0.0])
    vel = np.broadcast_to(u, r.shape)
    drag = Drag(f, len(r), facing_weights(r, vel, f, 0.5 * 1.2 * 0.47), Velocity(1.0, r, -vel), 1.0)
    force = drag.force(vel).sum(axis=0)
    a, b, c = (r[f[:, k]] for k in range(3))
    projected = np.sum(np.maximum(0.5 * np.cross(b - a, c - a) @ (u / np.linalg.norm(u)), 0.0))
    np.testing.assert_allclose(force, -0.5 * 1.2 * 0.47 * projected * np.linalg.norm(u) * u, rtol=1e-12)
    assert np.isclose(projected, np.pi * 0.1 ** 2, rtol=0.02)


def test_viscosity_damps_deformation_not_rigid_motion(system):
    membranes, x, n, _ = system
    rng = np.random.default_rng(9)
    velocity = Velocity(48.0, x - 0.001, rng.normal(size=x.shape))
    visc = Viscosity(membranes[0], 0, 2 * n, 0.002, x, velocity, 1 / 48)
    check_derivatives(visc, x)
    spin = np.cross([0.3, 1.0, -0.2], x)                     # a rigid rotation's velocities
    assert visc.power(spin + [1.0, 2.0, 3.0]) < 1e-12 * visc.power(rng.normal(size=x.shape))


def test_tether_barrier_and_its_step_limit(system):
    _, x, n, _ = system
    anchor = x[0] + np.array([0.0, -0.3, 0.0])
    length = np.linalg.norm(x[0] - anchor) + 1e-4
    tether = Tether(0, anchor, length, 1e-3, stiffness_for(0.1, 1e-3), 2 * n)
    check_derivatives(tether, x, step=1e-9)
    dx = np.zeros_like(x)
    dx[0] = [0.0, 0.01, 0.0]
    t = tether.max_step(x, dx)
    assert 0 < t < 1
    assert np.linalg.norm(x[0] + t * dx[0] - anchor) < length


def test_contact_barrier_ccd_and_friction(system):
    membranes, x, n, faces = system
    # push skin b against skin a so that a few pairs come within d_hat
    gap = (x[:n, 0].max()) - (x[n:, 0].min())
    x = x.copy()
    x[n:, 0] += gap + 5e-4
    both = np.vstack([faces, faces + n])
    floor = ((np.array([0.0, 1.0, 0.0]), np.array([0.0, x[:, 1].min() - 4e-4, 0.0])),)
    finger, finger_faces = uv_sphere(4, 6, 0.02, centre=(0.0, 0.0, x[:n, 2].max() + 0.0205))
    contact = Contact(np.vstack([x, finger]), both, 2 * n, (Obstacle(finger_faces, len(finger)),), floor, d_hat=2e-3)
    contact.kappa = 10.0
    contact.place_obstacles(finger)
    contact.projection = ipctk.PSDProjectionMethod.NONE
    assert contact.active(x) > 0
    check_derivatives(contact, x, rtol=1e-4, step=1e-9)
    # CCD: a step that would cross the floor is cut short of it
    dx = np.zeros_like(x)
    dx[:, 1] = -0.01
    t = contact.max_step(x, dx)
    assert 0 < t < 1 and not contact.intersects(x + t * dx)
    velocity = Velocity(48.0, x, np.zeros_like(x))
    friction = contact.friction(x, 0.5, 1e-3, velocity, 1 / 48, np.zeros_like(finger))
    assert len(friction) > 0
    xs = x + np.random.default_rng(2).normal(scale=1e-4, size=x.shape)
    check_derivatives(friction, xs, rtol=1e-4, step=1e-10)
    # its Hessian (Friction.power_hessian): ipctk's exact one at the first call, then positive
    # semi-definite, the exact one for the pairs whose slip goes on the same way, the majorising one
    # (whose quadratic never lies under the friction's power) for those whose slip turned back
    rng = np.random.default_rng(3)
    for scale in (3e-4, 3e-3, 3e-2):                      # inside, across and beyond the static zone
        v = rng.normal(scale=scale, size=x.shape)
        fresh = contact.friction(x, 0.5, 1e-3, velocity, 1 / 48, np.zeros_like(finger))
        exact = fresh.potential.hessian(fresh.tangential, contact.mesh, fresh._full(v),
                                        ipctk.PSDProjectionMethod.NONE)[:6 * n, :6 * n].toarray()
        fresh.power_hessian(0.5 * v)                       # the first call
        H = fresh.power_hessian(v).toarray()               # every pair's slip the same way: exact
        assert np.allclose(H, exact, rtol=1e-9, atol=1e-9 * np.abs(exact).max())
        assert np.linalg.eigvalsh(H).min() > -1e-9 * np.abs(H).max()
        H = fresh.power_hessian(-v).toarray()              # every pair's slip turned back: majorised
        assert np.linalg.eigvalsh(H).min() > -1e-9 * np.abs(H).max()
        p, g = fresh.power(-v), fresh.power_gradient(-v).ravel()
        for _ in range(5):
            d = rng.normal(scale=10 * scale, size=x.shape)
            model = p + g @ d.ravel() + 0.5 * d.ravel() @ H @ d.ravel()
            assert fresh.power(-v + d) <= model + 1e-12 * max(1.0, abs(model))
        first = contact.friction(x, 0.5, 1e-3, velocity, 1 / 48, np.zeros_like(finger))
        assert np.allclose(first.power_hessian(v).toarray(), exact, rtol=1e-9, atol=1e-12)   # ipctk's own
