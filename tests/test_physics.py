"""Membrane physics: laws by finite differences, elements by finite differences,
the inflated sphere against its closed-form pressure curves, mesh refinement."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from povballoon.geometry.surface import grid_faces
from povballoon.physics import Finger, Law, Membrane, VolumeSolver
from povballoon.physics import linear
from povballoon.physics.laws import energy_td, uniaxial
from povballoon.physics.membrane import MODEL_MIN_AREA, MODEL_SHARE, SLACK, TAUT, WRINKLED

LAWS = [Law("neo-hookean", 1.3), Law("mooney-rivlin", 1.3, alpha=0.1), Law("gent", 1.3, jm=30.0)]


def uv_sphere(rings: int, around: int, radius: float = 1.0):
    """(vertices, faces) of a ring-grid sphere in the surface module's vertex order."""
    theta = np.linspace(0.0, np.pi, rings + 2)[1:-1]
    phi = np.linspace(0.0, 2.0 * np.pi, around, endpoint=False)
    ring_points = np.stack([np.sin(theta)[:, None] * np.cos(phi), np.sin(theta)[:, None] * np.sin(phi),
                            np.broadcast_to(-np.cos(theta)[:, None], (rings, around))], axis=-1)
    vertices = radius * np.concatenate([[[0.0, 0.0, -1.0]], ring_points.reshape(-1, 3), [[0.0, 0.0, 1.0]]])
    return vertices, grid_faces(rings, around)


def _energy_derivatives(m, x, h: float = 1e-6):
    """The membrane's gradient and Hessian at x, and both by central differences: (g, k, fd_g, fd_k)."""
    g = m.energy_gradient(x).ravel()
    k = m.energy_hessian(x).toarray()
    fd_g, fd_k = np.empty_like(g), np.empty_like(k)
    for i in range(len(g)):
        e = np.zeros(len(g))
        e[i] = h
        xp, xm = x + e.reshape(-1, 3), x - e.reshape(-1, 3)
        fd_g[i] = (m.energy(xp) - m.energy(xm)) / (2 * h)
        fd_k[:, i] = (m.energy_gradient(xp).ravel() - m.energy_gradient(xm).ravel()) / (2 * h)
    return g, k, fd_g, fd_k


@pytest.mark.parametrize("law", LAWS, ids=lambda l: l.model)
def test_law_derivatives_match_finite_differences(law):
    rng = np.random.default_rng(1)
    t = rng.uniform(2.1, 4.0, 20)
    d = rng.uniform(1.05, 3.0, 20)          # t >= 2 sqrt(d) is not needed for the algebra
    h = 1e-6
    psi, (wt, wd), (wtt, wtd, wdd) = energy_td(law, t, d)
    f = lambda tt, dd: energy_td(law, tt, dd)  # noqa: E731
    np.testing.assert_allclose(wt, (f(t + h, d)[0] - f(t - h, d)[0]) / (2 * h), rtol=1e-6)
    np.testing.assert_allclose(wd, (f(t, d + h)[0] - f(t, d - h)[0]) / (2 * h), rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(wtt, (f(t + h, d)[1][0] - f(t - h, d)[1][0]) / (2 * h), rtol=1e-5, atol=1e-8)
    np.testing.assert_allclose(wtd, (f(t, d + h)[1][0] - f(t, d - h)[1][0]) / (2 * h), rtol=1e-5, atol=1e-8)
    np.testing.assert_allclose(wdd, (f(t, d + h)[1][1] - f(t, d - h)[1][1]) / (2 * h), rtol=1e-5, atol=1e-8)


def test_neo_hookean_law_is_the_textbook_energy():
    # equibiaxial stretch l: I1 = 2 l^2 + l^-4
    law = Law("neo-hookean", 2.0)
    l = 1.3
    psi, _, _ = energy_td(law, np.array([2 * l * l]), np.array([l ** 4]))
    assert psi[0] == pytest.approx(0.5 * 2.0 * (2 * l * l + l ** -4 - 3.0), rel=1e-14)


@pytest.fixture(scope="module")
def perturbed():
    vertices, faces = uv_sphere(4, 6)
    rng = np.random.default_rng(7)
    x = vertices * 1.3 + rng.normal(scale=0.05, size=vertices.shape)
    return vertices, faces, x


@pytest.mark.parametrize("law", LAWS, ids=lambda l: l.model)
def test_element_gradient_and_hessian_match_finite_differences(law, perturbed):
    rest, faces, x = perturbed
    m = Membrane(rest, faces, np.linspace(0.01, 0.02, len(faces)), law)
    g, k, fd_g, fd_k = _energy_derivatives(m, x)
    scale = np.max(np.abs(g))
    np.testing.assert_allclose(g, fd_g, atol=1e-7 * scale)
    np.testing.assert_allclose(k, fd_k, atol=1e-6 * np.max(np.abs(k)))
    np.testing.assert_allclose(k, k.T, atol=1e-12 * np.max(np.abs(k)))


@pytest.mark.parametrize("law", LAWS, ids=lambda l: l.model)
def test_uniaxial_energy_is_the_law_at_the_natural_width(law):
    """w(s) is psi at l1 = sqrt(s), l2 = l1^-1/2 (the width at which the tension across is
    zero: psi is stationary in l2 there), and its derivatives match finite differences."""
    s = np.linspace(1.05, 4.0, 9)
    l1 = np.sqrt(s)

    def psi(l2):
        return energy_td(law, l1 ** 2 + l2 ** 2, (l1 * l2) ** 2)[0]
    nu = l1 ** -0.5
    w, w1, w2 = uniaxial(law, s)
    np.testing.assert_allclose(w, psi(nu), rtol=1e-12)
    h = 1e-6
    np.testing.assert_allclose((psi(nu + h) - psi(nu - h)) / (2 * h), 0.0, atol=1e-8)    # stationary
    assert np.all(psi(nu * 1.01) > w) and np.all(psi(nu * 0.99) > w)                   # ... a minimum
    np.testing.assert_allclose(w1, (uniaxial(law, s + h)[0] - uniaxial(law, s - h)[0]) / (2 * h), rtol=1e-6)
    np.testing.assert_allclose(w2, (uniaxial(law, s + h)[1] - uniaxial(law, s - h)[1]) / (2 * h), rtol=1e-5)
    assert np.all(w1 > 0)                                   # a wrinkled skin is in tension along l1


def _three_regimes(rest):
    """A state with taut, wrinkled and slack elements: the unit sphere stretched along x,
    squeezed along z, a little shaken, and its lower cap shrunk to 70%."""
    rng = np.random.default_rng(3)
    x = rest * np.array([1.5, 1.1, 0.8]) + rng.normal(scale=0.04, size=rest.shape)
    low = rest[:, 2] < -0.45
    x[low] = 0.7 * rest[low]
    return x


@pytest.mark.parametrize("law", LAWS, ids=lambda l: l.model)
def test_relaxed_energy_gradient_and_hessian_match_finite_differences(law):
    """The tension-field energy (``laws.py``) in all three regimes at once, against central
    differences of itself; no element softens (each element's Hessian is positive
    semi-definite), and a slack element has no energy at all."""
    rest, faces = uv_sphere(4, 6)
    m = Membrane(rest, faces, np.linspace(0.01, 0.02, len(faces)), law, relaxed=True)
    x = _three_regimes(rest)
    regime = m.regimes(x)
    assert {TAUT, WRINKLED, SLACK} <= set(regime.tolist())
    g, k, fd_g, fd_k = _energy_derivatives(m, x)
    np.testing.assert_allclose(g, fd_g, atol=1e-7 * np.max(np.abs(g)))
    np.testing.assert_allclose(k, fd_k, atol=1e-6 * np.max(np.abs(k)))
    blocks = m.element_hessians(x)
    eig = np.linalg.eigvalsh(blocks)
    assert np.all(eig >= -1e-12 * np.max(np.abs(eig)))
    slack = regime == SLACK
    assert np.all(np.abs(blocks[slack]) == 0.0)
    # the relaxed energy never exceeds the law's, and equals it on taut elements
    full = Membrane(rest, faces, np.linspace(0.01, 0.02, len(faces)), law)
    t, d = full.invariants(x)
    psi_law = energy_td(law, t, d)[0]
    psi_rel, _ = m._response(m.gradients(x))
    assert np.all(psi_rel <= psi_law * (1 + 1e-12))
    np.testing.assert_allclose(psi_rel[regime == TAUT], psi_law[regime == TAUT], rtol=1e-12)


@pytest.mark.parametrize("law", LAWS, ids=lambda l: l.model)
def test_the_law_softens_only_where_the_skin_is_compressed(law):
    """The Newton matrix projects only elements that are not taut: the law's own element
    Hessians are positive semi-definite wherever both principal tensions are >= 0, over many
    random states."""
    rest, faces = uv_sphere(4, 6)
    m = Membrane(rest, faces, 0.01, law)
    rng = np.random.default_rng(5)
    seen = 0
    for _ in range(60):
        x = rest * rng.uniform(0.6, 2.0, size=(1, 3)) + rng.normal(scale=0.15, size=rest.shape)
        if not m.admissible(x):
            continue
        taut = m._regimes(*m.invariants(x), relaxed=True) == TAUT
        eig = np.linalg.eigvalsh(m.element_hessians(x)[taut])
        assert np.all(eig[:, 0] >= -1e-10 * np.abs(eig).max(axis=1))
        seen += int(taut.sum())
    assert seen > 500


@pytest.mark.parametrize("relaxed", [False, True], ids=["law", "relaxed"])
def test_the_newton_matrix_is_the_lagrangian_hessian_with_pinned_dofs_as_the_identity(relaxed):
    """K = d2(E - p V) + diag(shift), pinned rows and columns the identity's, in both dof orders
    (CSC, its pattern symmetric), against the Hessians assembled apart; projected, the taut
    elements are as they were, and the matrix is that of the blocks projected one by one."""
    law = LAWS[1]
    rest, faces = uv_sphere(4, 6)
    m = Membrane(rest, faces, np.linspace(0.01, 0.02, len(faces)), law, relaxed=relaxed)
    x = _three_regimes(rest)
    rng = np.random.default_rng(2)
    free = np.ones(m.n_dofs)
    free[rng.choice(m.n_dofs, 5, replace=False)] = 0.0
    shift = rng.uniform(0.0, 1e-3, m.n_dofs)
    p = 0.37
    lagrangian = (m.energy_hessian(x) - p * m.volume_hessian(x)).toarray()
    expected = lagrangian * free[:, None] * free[None, :] + np.diag((1.0 - free) + shift)
    for natural in (True, False):
        k = m.newton_matrix(x, p, free, shift, natural=natural)
        assert isinstance(k, sp.csc_matrix) and k.has_sorted_indices
        order = np.arange(m.n_dofs) if natural else m.solve_order
        np.testing.assert_allclose(k.toarray(), expected[np.ix_(order, order)], rtol=0,
                                   atol=1e-13 * np.abs(expected).max())
    # projected: each element's own block, its negative eigenvalues clamped where the skin is
    # not taut (and, relaxed, a share of it beside the relaxed block), summed
    blocks = m.element_hessians(x, relaxed=False)
    t, d = m.invariants(x)
    loose = m._regimes(t, d, relaxed=True) != TAUT
    w, v = np.linalg.eigh(blocks)
    clamped = np.matmul(v * np.maximum(w, 0.0)[:, None, :], np.transpose(v, (0, 2, 1)))
    if relaxed:
        modelled = loose & (np.sqrt(d) > MODEL_MIN_AREA)
        own = m.element_hessians(x)
        own[modelled] += MODEL_SHARE * (clamped[modelled] - own[modelled])
    else:
        own = np.where(loose[:, None, None], clamped, blocks)
    assert loose.any()
    projected = (m._natural.matrix(own) - p * m.volume_hessian(x)).toarray()
    expected = projected * free[:, None] * free[None, :] + np.diag((1.0 - free) + shift)
    k = m.newton_matrix(x, p, free, shift, project=True, natural=True).toarray()
    np.testing.assert_allclose(k, expected, rtol=0, atol=1e-12 * np.abs(expected).max())


def _clamp_9(blocks):
    """The reference: each 9 x 9 block's negative eigenvalues clamped to zero by its own eigh."""
    w, v = np.linalg.eigh(blocks)
    return np.matmul(v * np.maximum(w, 0.0)[:, None, :], np.transpose(v, (0, 2, 1)))


def test_the_projection_in_the_range_of_g_is_the_nine_by_nine_clamp():
    """positive_part (membrane.py) clamps a block that annihilates the translations in the 6 x 6
    reduction Q^T K Q: the same clamp as the 9 x 9 eigh's, within rounding, on random reduced
    blocks (indefinite, definite, rank-deficient, exactly singular, zero) and on the membrane's
    own blocks (taut, wrinkled, slack, the law's own where the skin is compressed), each of
    which does annihilate the translations; a block that does not (a pressure's volume Hessian
    added) takes the 9 x 9 eigh itself, to the bit."""
    from povballoon.physics.membrane import _Q, _QT, NULL_TOLERANCE, _definite, positive_part

    def moved(b):                      # |K t| of the translations t, the largest entry a block
        return np.abs(b[:, :, 0:3] + b[:, :, 3:6] + b[:, :, 6:9]).max(axis=(1, 2))

    def close(a, b, tol=1e-13):
        scale = np.maximum(np.abs(b).max(axis=(1, 2)), 1e-300)
        return np.abs(a - b).max(axis=(1, 2)) <= tol * scale

    rng = np.random.default_rng(19)
    c = rng.standard_normal((300, 6, 6))
    c = c + np.transpose(c, (0, 2, 1))                                         # indefinite
    c[:60] = np.matmul(c[:60], np.transpose(c[:60], (0, 2, 1)))                # definite
    r = rng.standard_normal((60, 6, 2))
    c[60:120] = np.matmul(r, np.transpose(r, (0, 2, 1)))                       # rank 2, semi-definite
    c[120:140] = np.diag([2.0, 0.0, -1.0, 0.0, 3.0, 0.0])                      # exactly singular
    c[140:150] = np.diag([1.0, 2.0, 3.0, 4.0, 5.0, 0.0])                       # singular, semi-definite
    c[150:160] = 0.0
    k = np.matmul(np.matmul(_Q, c), _Q.T)
    k = 0.5 * (k + np.transpose(k, (0, 2, 1)))
    projected = positive_part(k)
    assert np.all(close(projected, _clamp_9(k)))
    assert np.all(np.abs(projected[150:160]) == 0.0)
    np.testing.assert_array_equal(projected[:60], k[:60])                    # definite: as it was
    assert np.all(np.linalg.eigvalsh(projected) >= -1e-13 * np.abs(k).max(axis=(1, 2))[:, None])

    rest, faces = uv_sphere(4, 6)
    seen = {TAUT: 0, WRINKLED: 0, SLACK: 0}
    indefinite = 0                                     # the law's own blocks that take the 6 x 6 eigh
    for law in LAWS:
        for relaxed in (False, True):
            m = Membrane(rest, faces, np.linspace(0.01, 0.02, len(faces)), law, relaxed=relaxed)
            states = [_three_regimes(rest)]
            states += [rest * rng.uniform(0.6, 1.3, size=(1, 3)) + rng.normal(scale=0.1, size=rest.shape)
                       for _ in range(6)]
            for x in states:
                if not m.admissible(x):
                    continue
                blocks = m.element_hessians(x)
                for regime in seen:
                    seen[regime] += int(np.sum(m.regimes(x) == regime)) if relaxed else 0
                assert np.all(moved(blocks) <= 1e-14 * np.abs(blocks).max(axis=(1, 2)))
                projected = positive_part(blocks)
                assert np.all(close(projected, _clamp_9(blocks)))
                indefinite += int(np.sum(~_definite(np.matmul(np.matmul(_QT, blocks), _Q))))
                # with -p d2V added the blocks do not annihilate the translations: the 9 x 9 path
                pressured = blocks - 0.37 * m.element_volume_hessians(x)
                assert np.all(moved(pressured) > NULL_TOLERANCE * np.abs(pressured).max(axis=(1, 2)))
                np.testing.assert_array_equal(positive_part(pressured), _clamp_9(pressured))
    assert min(seen.values()) > 0 and indefinite > 0


def test_volume_gradient_and_hessian_match_finite_differences(perturbed):
    rest, faces, x = perturbed
    m = Membrane(rest, faces, 0.01, LAWS[0])
    g = m.volume_gradient(x).ravel()
    k = m.volume_hessian(x).toarray()
    h = 1e-6
    for i in range(len(g)):
        e = np.zeros(len(g))
        e[i] = h
        xp, xm = x + e.reshape(-1, 3), x - e.reshape(-1, 3)
        assert g[i] == pytest.approx((m.volume(xp) - m.volume(xm)) / (2 * h), abs=1e-8)
        np.testing.assert_allclose(k[:, i], (m.volume_gradient(xp).ravel() - m.volume_gradient(xm).ravel())
                                   / (2 * h), atol=1e-8)


def test_the_volume_by_area_vectors_holds_on_closed_meshes_and_open_ones_take_the_products(perturbed):
    """On a closed mesh dV/dx sums each face's area vector to its corners (``Membrane.closed``:
    one product per face), and V(x + s y) is the cubic of V and dV at x and at y; on an open
    one (a few faces taken out) the gradient takes b x c per corner, and both agree with
    finite differences and with V along the line."""
    rest, faces, x = perturbed
    y = np.random.default_rng(11).normal(size=x.shape)
    for kept, closed in ((faces, True), (faces[3:], False)):
        m = Membrane(rest, kept, 0.01, LAWS[0])
        assert m.closed == closed
        g, h = m.volume_gradient(x).ravel(), 1e-6
        for i in range(0, len(g), 7):
            e = np.zeros(len(g))
            e[i] = h
            fd = (m.volume(x + e.reshape(-1, 3)) - m.volume(x - e.reshape(-1, 3))) / (2 * h)
            assert g[i] == pytest.approx(fd, abs=1e-8)
        c0, c1, c2, c3 = m.volume_along(x, y)
        for t in (-0.7, 0.3, 1.9):
            assert c0 + t * (c1 + t * (c2 + t * c3)) == pytest.approx(m.volume(x + t * y), rel=1e-12, abs=1e-12)


def test_unit_sphere_volume_and_rest_is_stress_free():
    rest, faces = uv_sphere(24, 48)
    m = Membrane(rest, faces, 0.01, LAWS[0])
    assert m.volume(rest) == pytest.approx(4.0 / 3.0 * np.pi, rel=0.01)
    assert np.max(np.abs(m.energy_gradient(rest))) < 1e-14
    np.testing.assert_allclose(m.principal_stretches(1.7 * rest), 1.7, rtol=1e-7)  # sqrt of a ~0 discriminant


def sphere_curve(law: Law, rings: int, around: int, stretches, thickness: float = 0.01, stretch_rtol=0.02,
                 relaxed: bool = False, linear_solver: str | None = None):
    """FEM (stretch, pressure) of a sphere inflated by volume, and its H/R.

    The stretch is the volume's, l = (V / V0)^(1/3), and R the radius of the
    sphere of the mesh's rest volume (the mesh's own sphere)."""
    rest, faces = uv_sphere(rings, around)
    m = Membrane(rest, faces, thickness, law, relaxed=relaxed)
    fixed = np.zeros(len(rest), dtype=bool)
    fixed[0] = True
    solver = VolumeSolver(m, fixed, linear=linear_solver)
    state = solver.rest_state()
    v0 = state.volume
    radius = (3.0 * v0 / (4.0 * np.pi)) ** (1.0 / 3.0)
    out = []
    for l in stretches:
        state = solver.advance(state, v0 * l ** 3)
        out.append(state.pressure)
        # the solve stays a sphere: every element stretched by l in both directions
        np.testing.assert_allclose(m.principal_stretches(state.x), l, rtol=stretch_rtol)
    return np.array(out), thickness / radius


STRETCHES = np.array([1.05, 1.1, 1.2, 1.3, 1.383, 1.5, 1.75, 2.0, 2.5, 3.0])


@pytest.mark.parametrize("relaxed", [False, True], ids=["law", "relaxed"])
@pytest.mark.parametrize("law", [Law("neo-hookean", 1.0), Law("mooney-rivlin", 1.0, alpha=0.12),
                                 Law("gent", 1.0, jm=40.0)], ids=lambda l: l.model)
def test_sphere_pressure_curve_matches_closed_form(law, relaxed):
    """Blown by volume through its pressure peak, the sphere follows each law's closed-form
    curve; the relaxed (tension-field) energy coincides with the law in biaxial tension, so
    its curve is the same one."""
    pressure, h_over_r = sphere_curve(law, 16, 32, STRETCHES, relaxed=relaxed)
    exact = law.sphere_pressure(STRETCHES, h_over_r)
    np.testing.assert_allclose(pressure, exact, rtol=0.02)
    if law.model == "neo-hookean":     # the contract's formula, written out
        np.testing.assert_allclose(exact, 2.0 * h_over_r * (1 / STRETCHES - STRETCHES ** -7), rtol=1e-14)


def test_neo_hookean_sphere_pressure_peaks_at_seventh_root():
    stretches = np.linspace(1.30, 1.47, 12)
    pressure, _ = sphere_curve(Law("neo-hookean", 1.0), 16, 32, stretches)
    a, b, _ = np.polyfit(stretches, pressure, 2)
    peak = -b / (2 * a)
    assert peak == pytest.approx(7 ** (1 / 6), rel=0.02)
    assert np.argmax(pressure) not in (0, len(pressure) - 1)   # the solve went through the peak


def test_sphere_mesh_refinement_converges():
    law = Law("neo-hookean", 1.0)
    l = np.array([1.2, 2.0])
    errors = []
    for rings, around in ((6, 12), (12, 24), (24, 48)):
        pressure, h_over_r = sphere_curve(law, rings, around, l, stretch_rtol=0.05)
        errors.append(np.max(np.abs(pressure / law.sphere_pressure(l, h_over_r) - 1.0)))
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 0.005
    assert errors[1] / errors[2] > 2.5          # about second order in the mesh size


@pytest.mark.skipif("cholmod" not in linear.available(), reason="scikit-sparse (CHOLMOD) is not installed")
def test_cholmod_and_superlu_reach_the_same_equilibria():
    """The sparse Cholesky (L L^T before the pressure peak, L D L^T past it, where K has one
    negative eigenvalue the volume holds) and SuperLU give the same pressures."""
    stretches = np.array([1.2, 1.5, 2.0])            # before and past the peak (7^(1/6) = 1.38)
    law = Law("neo-hookean", 1.0)
    cholmod, _ = sphere_curve(law, 8, 16, stretches, linear_solver="cholmod", stretch_rtol=0.05)
    superlu, _ = sphere_curve(law, 8, 16, stretches, linear_solver="superlu", stretch_rtol=0.05)
    np.testing.assert_allclose(cholmod, superlu, rtol=1e-7)


def test_past_the_peak_the_newton_matrix_has_one_negative_eigenvalue_the_volume_holds():
    """The inertia the solver reads (``solver._reduced_positive``): before the pressure peak K
    is positive definite; past it one pivot is negative and g^T K^-1 g < 0, as for a state the
    prescribed volume keeps stable."""
    if "cholmod" not in linear.available():
        pytest.skip("scikit-sparse (CHOLMOD) is not installed")
    rest, faces = uv_sphere(8, 16)
    fixed = np.zeros(len(rest), dtype=bool)
    fixed[:1 + 16] = True                   # a ring held: no turn about the pole to blur the count
    m = Membrane(rest, faces, 0.01, Law("neo-hookean", 1.0))
    solver = VolumeSolver(m, fixed, linear="cholmod")
    state = solver.rest_state()
    v0 = state.volume
    for l, negative in ((1.2, 0), (1.8, 1)):
        state = solver.advance(state, v0 * l ** 3)
        factor = linear.Factoriser("cholmod").factor(
            m.newton_matrix(state.x, state.pressure, solver.free, 1e-9 * solver.diag, natural=True))
        g = m.volume_gradient(state.x).ravel() * solver.free
        assert factor.negative == negative
        assert solver._reduced_positive(factor, float(g @ factor(g)))


def test_the_small_factoriser_tells_definite_from_indefinite_as_the_eigenvalues_do():
    """The dynamics' factoriser (``small``: simplicial L D L^T on an AMD order) refuses an
    indefinite matrix as its definite test, solves a definite one, and factorises either
    otherwise, its negative pivots the matrix's negative eigenvalues (Sylvester)."""
    if "cholmod" not in linear.available():
        pytest.skip("scikit-sparse (CHOLMOD) is not installed")
    rest, faces = uv_sphere(6, 10)
    m = Membrane(rest, faces, 0.01, Law("neo-hookean", 1.0))
    free = np.ones(3 * len(rest))
    K = m.newton_matrix(rest * 1.3, 0.0, free, np.zeros(len(free)), natural=True)
    rhs = np.random.default_rng(1).normal(size=K.shape[0])
    seen = []
    for shift in (1e-3, -0.02):
        A = sp.csc_matrix(K + shift * sp.identity(K.shape[0]))
        A.sort_indices()
        negative = int(np.sum(np.linalg.eigvalsh(A.toarray()) < 0.0))
        seen.append(negative)
        small = linear.Factoriser("cholmod", small=True)
        definite = small.definite(A)
        factor = small.factor(A)
        assert (definite is None) == (negative > 0)
        assert factor.negative == negative
        assert np.abs(A @ factor(rhs) - rhs).max() < 1e-8 * np.abs(rhs).max() * max(1.0, abs(1.0 / shift))
    assert seen[0] == 0 and seen[1] > 0


def _held_sphere(pressure_stretch: float):
    """A small neo-Hookean sphere held along a ring (no free turn), its solver (CHOLMOD) and the
    equilibrium at the stretch ``pressure_stretch`` (the pressure peaks at 7^(1/6) = 1.38)."""
    rest, faces = uv_sphere(8, 16)
    fixed = np.zeros(len(rest), dtype=bool)
    fixed[:1 + 16] = True
    solver = VolumeSolver(Membrane(rest, faces, 0.01, Law("neo-hookean", 1.0)), fixed, linear="cholmod")
    state = solver.rest_state()
    return solver, solver.advance(state, state.volume * pressure_stretch ** 3)


def test_past_the_peak_the_schur_path_solves_as_l_d_l_t_at_the_cost_of_l_l_t():
    """An indefinite K (one negative eigenvalue: the blowing mode past the peak) is solved by
    L L^T of K with a few vertices held and the Schur complement on them (``linear.py``): the
    same solutions as the simplicial L D L^T, the same count of negative eigenvalues, and
    the held dofs, carried to a fresh factoriser, give the very same bits.  (Just past the
    peak, as a balloon blown to three times its volume is: far past it the blowing mode is
    stiff enough in the negative to swell the skin around four held vertices, and L D L^T
    stays.)"""
    if "cholmod" not in linear.available():
        pytest.skip("scikit-sparse (CHOLMOD) is not installed")
    solver, state = _held_sphere(1.4)
    m = solver.membrane
    K = m.newton_matrix(state.x, state.pressure, solver.free, 1e-9 * solver.diag, natural=True)
    plain = linear.Factoriser("cholmod").factor(K)
    assert plain.kind == "cholmod-simplicial" and plain.negative == 1
    factoriser = linear.Factoriser("cholmod", schur=True)
    first, again = factoriser.factor(K), factoriser.factor(K)
    assert first.kind == again.kind == "cholmod-schur" and first.negative == again.negative == 1
    assert len(first.held) == 3 * linear.SCHUR_VERTICES and np.all(solver.free[first.held] == 1.0)
    rhs = np.random.default_rng(3).standard_normal((K.shape[0], 2)) * solver.free[:, None]
    np.testing.assert_allclose(first(rhs), plain(rhs), rtol=0, atol=1e-9 * np.max(np.abs(plain(rhs))))
    np.testing.assert_allclose(K @ first(rhs), rhs, rtol=0, atol=1e-10 * np.max(np.abs(rhs)))
    carried = linear.Factoriser("cholmod", schur=True)
    carried.carry(first.held)
    assert np.array_equal(carried.factor(K)(rhs), first(rhs))
    # held where the blowing mode does not move the skin (the held ring), K_FF keeps its
    # negative eigenvalue: no L L^T, and the path says so rather than solve wrongly
    assert factoriser._schur(K, np.arange(3, 3 + 3 * linear.SCHUR_VERTICES)) is None


def test_a_solve_started_from_past_the_peak_factorises_once_on_the_schur_path(monkeypatch):
    """``VolumeSolver.start_from`` (a press's first frame, from the unpressed chain's state): an
    equilibrium past the pressure peak (its pressure fell as its volume grew) tells the next
    solver that K has the blowing mode, and the path's tangent where it moves the skin, so the
    first factorisation is the Schur path at once -- one supernodal L L^T, where a cold start
    paid an L L^T failed at the negative pivot and an L D L^T to find the held vertices -- with
    the same inertia; before the peak, plain L L^T."""
    if "cholmod" not in linear.available():
        pytest.skip("scikit-sparse (CHOLMOD) is not installed")
    modes = []
    cholmod = linear.Factoriser._cholmod

    def counted(self, matrix, mode, negative_directions=False):
        modes.append(mode)
        return cholmod(self, matrix, mode, negative_directions)
    monkeypatch.setattr(linear.Factoriser, "_cholmod", counted)
    for stretch, kinds, kind in ((1.42, ["supernodal"], "cholmod-schur"),
                                 (1.2, ["supernodal"], "cholmod-supernodal")):
        solver, state = _held_sphere(stretch - 0.02)
        state = solver.advance(state, state.volume * (stretch / (stretch - 0.02)) ** 3)
        for start_from in (False, True):
            fresh = VolumeSolver(solver.membrane, solver.pinned, linear="cholmod")
            if start_from:
                fresh.start_from(state)
            modes.clear()
            factor = fresh._factor(state.x, state.pressure, 1e-9)
            assert factor.negative == (1 if kind == "cholmod-schur" else 0)
            if start_from or kind == "cholmod-supernodal":
                assert (factor.kind, modes) == (kind, kinds)
            else:                            # cold: L L^T failed, L D L^T, then the Schur path
                assert modes == ["supernodal", "simplicial", "supernodal"]


def test_a_warm_start_without_l_l_t_gives_way_to_the_next_and_is_tried_last(monkeypatch):
    """The NotDefinite fallback (``VolumeSolver._substep``): a probed warm start whose Newton
    matrix has no L L^T (here: the pressure twenty times too high, K = d2E - p d2V with several
    negative eigenvalues) raises NotDefinite before any L D L^T is paid for; the next start
    solves; and where every other start fails the refused one is solved in full (L D L^T), to
    the same equilibrium."""
    from povballoon.errors import NotDefinite, SolveError

    if "cholmod" not in linear.available():
        pytest.skip("scikit-sparse (CHOLMOD) is not installed")
    solver, state = _held_sphere(1.2)                      # before the peak: K definite there
    target = state.volume * 1.05
    expected = solver.advance(state, target)
    bad = (state.x, 20.0 * state.pressure)
    solver._lu = None
    with pytest.raises(NotDefinite):
        solver.solve(*bad, target, probe=True)
    kinds = []
    factor = linear.Factoriser.factor

    def counted(self, matrix, order=None, definite_only=False):
        out = factor(self, matrix, order, definite_only)
        kinds.append(None if out is None else out.kind)
        return out
    monkeypatch.setattr(linear.Factoriser, "factor", counted)
    # the only warm start is the bad one; the last start tried is the state itself, not probed
    good = (state.x, state.pressure)
    # (its pressure as given: not fitted to its forces, which would mend it)
    monkeypatch.setattr(VolumeSolver, "_predictors", lambda self, s, t: iter([bad + (False,)]))
    solver._lu = None
    given_way = solver._substep(state, target)
    assert kinds[0] is None and "cholmod-simplicial" not in kinds     # refused, then L L^T only
    np.testing.assert_allclose(given_way.x, expected.x, atol=1e-6)
    # the good start fails (a stand-in for a start too far off): the refused one is solved in full
    solve = VolumeSolver.solve

    def failing(self, x, p, target, probe=False):
        if p == good[1]:
            raise SolveError("this start fails")
        return solve(self, x, p, target, probe)
    monkeypatch.setattr(VolumeSolver, "solve", failing)
    kinds.clear()
    solver._lu = None
    last_resort = solver._substep(state, target)
    assert kinds[0] is None and "cholmod-simplicial" in kinds
    np.testing.assert_allclose(last_resort.x, expected.x, atol=1e-6)
    np.testing.assert_allclose(last_resort.pressure, expected.pressure, rtol=1e-6)


def test_reused_factorisations_reach_the_full_newton_equilibrium(monkeypatch):
    """Modified Newton (an older factorisation reused across iterations and targets, Anderson
    mixing, polynomial warm starts) meets the same exact-residual tolerance as refactorising at
    every iteration: the two land on the same states, and the reuse really saves factorisations."""
    import povballoon.physics.solver as solver_module

    def inflate(chord_rate: float, chord_limit: float):
        monkeypatch.setattr(solver_module, "CHORD_RATE", chord_rate)
        monkeypatch.setattr(solver_module, "CHORD_LIMIT", chord_limit)
        rest, faces = uv_sphere(12, 24)
        fixed = np.zeros(len(rest), dtype=bool)
        fixed[0] = True
        # (a tolerance below the default: a sphere held at one pole has soft modes -- its other
        # pole moves along the axis against the tension alone -- where states within the
        # default tolerance differ by a few 1e-6 radii)
        solver = VolumeSolver(Membrane(rest, faces, 0.01, Law("neo-hookean", 1.0)), fixed, force_tol=1e-9)
        state = solver.rest_state()
        v0, states = state.volume, []
        for ratio in np.linspace(1.2, 3.0, 10):          # through the pressure peak (ratio 7^(1/2) ~ 2.65)
            state = solver.advance(state, v0 * ratio)
            states.append(state)
        return solver.membrane, states, solver.factorisations

    m, reused, reused_count = inflate(solver_module.CHORD_RATE, solver_module.CHORD_LIMIT)
    _, full, full_count = inflate(0.0, 0.0)              # no reused step is ever good enough
    assert reused_count < 0.7 * full_count
    for a, b in zip(reused, full):
        # equal up to a turn about the axis through the held pole (no energy; only the
        # solver's tiny Levenberg term pins it): every element stretched alike, every vertex
        # as far from the pole, within 1e-6 radii of the unit sphere
        np.testing.assert_allclose(m.principal_stretches(a.x), m.principal_stretches(b.x), rtol=1e-6)
        np.testing.assert_allclose(np.linalg.norm(a.x - a.x[0], axis=1), np.linalg.norm(b.x - b.x[0], axis=1),
                                   atol=1e-6)
        assert a.pressure == pytest.approx(b.pressure, rel=1e-6)


def _pinch(depths, volume_ratio=1.5, rings=16, around=32):
    """A sphere held by its first ring, blown to ``volume_ratio`` and pinched between two
    balls (radius 0.6 R) from +-x: [(depth / R, state)], the solver, the membrane, R."""
    rest, faces = uv_sphere(rings, around)
    fixed = np.zeros(len(rest), dtype=bool)
    fixed[:1 + around] = True                             # the neck, gripped
    m = Membrane(rest, faces, 0.01, Law("neo-hookean", 1.0))
    solver = VolumeSolver(m, fixed)
    gas = volume_ratio * solver.rest_state().volume
    state = solver.advance(solver.rest_state(), gas)
    centre = state.x.mean(axis=0)
    radius = float(np.mean(np.linalg.norm(state.x - centre, axis=1)))
    finger = 0.6 * radius

    def fingers(depth):
        e = np.array([radius + finger - depth * radius, 0.0, 0.0])
        return Finger(centre + e, finger), Finger(centre - e, finger)

    out, before = [(0.0, state)], fingers(0.0)
    for depth in depths:
        state = solver.press(state, before, fingers(depth), gas)
        out.append((depth, state))
        before = fingers(depth)
    return out, fingers, m, radius, gas


def test_a_pinch_raises_the_pressure_at_a_fixed_gas_amount_and_letting_go_undoes_it():
    """Two fingers grip the skin (active-set contact): the gas keeps its volume, no vertex is
    inside a finger, the held ones lie on it, the pressure rises with every step in (the rest
    of the skin stretches further), the stretch stays spread (no runaway at the held rim), and
    taking the fingers back out peels the skin off and gives back the unpressed state."""
    depths = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.45, 0.3, 0.15, 0.0]
    states, fingers, m, radius, gas = _pinch(depths)
    pressures = [state.pressure for _, state in states]
    for depth, state in states[1:]:
        assert state.volume == pytest.approx(gas, rel=1e-9)
        for finger in fingers(depth):
            distance = np.linalg.norm(state.x - finger.centre, axis=1)
            assert distance.min() >= finger.radius * (1.0 - 1e-9)
        held = state.held >= 0
        on = [np.abs(np.linalg.norm(state.x[held] - fingers(depth)[i].centre, axis=1) - 0.6 * radius)
              for i in (0, 1)]
        assert np.all(np.minimum(*on) < 1e-9 * radius)
    assert np.all(np.diff(pressures[:7]) > 0)                 # in: rising, +40% at 0.6 R
    assert pressures[6] > 1.3 * pressures[0]
    assert np.all(np.diff(pressures[6:]) < 0)                 # out: falling back
    assert m.principal_stretches(states[6][1].x)[:, 0].max() < 1.7
    assert pressures[-1] == pytest.approx(pressures[0], rel=1e-6)
    assert not np.any(states[-1][1].held >= 0)                # every vertex let go
    np.testing.assert_allclose(states[-1][1].x, states[0][1].x, atol=1e-5 * radius)


def test_the_pinch_converges_with_the_mesh():
    """The pinched pressure rise at 0.4 R on two meshes agrees within 3%."""
    rises = []
    for rings, around in ((16, 32), (32, 64)):
        states, *_ = _pinch([0.2, 0.4], rings=rings, around=around)
        rises.append(states[-1][1].pressure / states[0][1].pressure - 1.0)
    assert rises[0] > 0.15 and rises[1] > 0.15
    assert rises[0] == pytest.approx(rises[1], rel=0.03)


# --- the first frame from rest, from the coarse twin (physics/balloon.py) -------------------------


def _membrane_balloon(around: int, along: int):
    from dataclasses import replace
    from pathlib import Path

    from povballoon.storyboard import load

    board = load(Path(__file__).resolve().parent.parent / "specs" / "membrane.yaml")
    balloon = board.balloons[0]
    return replace(balloon, resolution=replace(balloon.resolution, around=around, along=along))


def test_a_field_carried_from_the_coarse_twin_is_the_fine_one():
    """carried() takes a field from one sweep of a balloon to another through (u, v): a constant
    exactly, the rest positions themselves to well within the coarse mesh's spacing."""
    from povballoon.geometry.sweep import sweep
    from povballoon.physics.balloon import BalloonPhysics, carried

    fine = BalloonPhysics(_membrane_balloon(48, 36), sweep(_membrane_balloon(48, 36)))
    coarse = fine.coarse()
    assert (coarse.rest.n_around, coarse.coarse()) == (24, None)                   # 48 / 3 -> 24 (COARSEST), no twin below
    shift = np.array([0.3, -0.2, 0.1])
    moved = carried(coarse.rest, np.broadcast_to(shift, coarse.membrane.rest.shape), fine.rest)
    np.testing.assert_allclose(moved, np.broadcast_to(shift, fine.membrane.rest.shape), atol=1e-15)
    spacing = coarse.solver.length
    err = np.linalg.norm(carried(coarse.rest, coarse.membrane.rest, fine.rest) - fine.membrane.rest, axis=1)
    assert err.max() < 0.3 * spacing and err.mean() < 0.1 * spacing      # (measured: 0.19, 0.048)


def test_the_first_frame_from_the_coarse_twin_is_the_continuations_equilibrium():
    """From rest, a solve started at the coarse twin's equilibrium reaches the equilibrium the
    plain continuation reaches (to the solver's tolerance), in fewer iterations on the fine mesh."""
    from povballoon.geometry.sweep import sweep
    from povballoon.physics.balloon import BalloonPhysics

    balloon = _membrane_balloon(48, 36)
    with_twin, without = BalloonPhysics(balloon, sweep(balloon)), BalloonPhysics(balloon, sweep(balloon))
    without._coarse = None                                  # no twin: the continuation from rest
    ratio = 1.15
    a, _ = with_twin.advance(with_twin.rest_state(), ratio, 2)
    b, _ = without.advance(without.rest_state(), ratio, 2)
    assert a.eq.iterations < b.eq.iterations
    length = with_twin.solver.length
    assert np.max(np.linalg.norm(a.eq.x - b.eq.x, axis=1)) < 1e-5 * length
    assert a.eq.pressure == pytest.approx(b.eq.pressure, rel=1e-6)
    assert a.eq.volume == pytest.approx(ratio * with_twin.rest_volume, rel=1e-8)


def test_the_natural_pattern_is_np_unique_s():
    """The element entries' CSR slots in the natural dof order, made from the vertex pairs
    (``membrane._natural_slots``), are those np.unique of the dof pairs gives, and the CSC slots
    the CSR slots of the transposed entries -- in the nested-dissection order too."""
    from povballoon.physics.membrane import _Pattern
    from povballoon.physics.ordering import dof_order, nested_dissection

    rest, faces = uv_sphere(5, 9)
    m = Membrane(rest, faces, 0.01, Law("neo-hookean", 1.0))
    n = m.n_dofs
    for order in (np.arange(n), dof_order(nested_dissection(rest, faces))):
        position = np.empty(n, dtype=np.int64)
        position[order] = np.arange(n)
        placed = position[m._dofs]
        rows, cols = np.repeat(placed, 9, axis=1).ravel(), np.tile(placed, (1, 9)).ravel()
        key, slot = np.unique(rows * n + cols, return_inverse=True)
        pattern = _Pattern(m._dofs, order)
        assert np.array_equal(pattern.slot, slot)
        assert np.array_equal(pattern.rows, key // n) and np.array_equal(pattern.indices, key % n)
        assert np.array_equal(pattern.slot_csc, np.searchsorted(key, cols * n + rows))


def test_a_solve_from_a_far_start_owes_the_tangent_at_its_equilibrium():
    """advance from a given start (``balloon.py``'s coarse twin's) makes its factorisation at
    that start and converges on chord steps; the tangent dx/dV* at the equilibrium it reached
    (an L L^T more there) is owed (``Equilibrium.refresh``), made by ``refreshed`` (or the next
    solve from the state), as a continuation's is: it agrees with the secant of two equilibria
    close by (the start's K: 1.8% off here)."""
    if "cholmod" not in linear.available():
        pytest.skip("scikit-sparse (CHOLMOD) is not installed")
    solver, state = _held_sphere(1.15)
    target = state.volume * 1.05
    exact = solver.advance(state, target)
    far = (state.x + 0.5 * (exact.x - state.x), state.pressure)      # half of the way there
    fresh = VolumeSolver(solver.membrane, solver.pinned, linear="cholmod")
    solved = fresh.advance(state, target, start=far)
    np.testing.assert_allclose(solved.x, exact.x, atol=1e-7)
    assert fresh.factorisations == 1 and solved.refresh is not None     # at the start; one owed
    other = VolumeSolver(solver.membrane, solver.pinned, linear="cholmod")
    theirs = other.refreshed(solved)                   # another solver's use: a helper makes it
    solved = fresh.refreshed(solved)
    assert fresh.factorisations == 2 and solved.refresh is None         # ... and at the equilibrium
    assert fresh.warm().x is solved.x                                   # kept for the next solve
    assert np.array_equal(theirs.tangent, solved.tangent) and other.warm() is None
    dv = 1e-5 * target
    ahead = VolumeSolver(solver.membrane, solver.pinned, linear="cholmod").advance(exact, target + dv)
    secant = (ahead.x - exact.x) / dv
    scale = np.abs(secant).max()
    assert np.abs(solved.tangent - secant).max() < 2e-3 * scale


def test_the_polynomial_start_s_pressure_is_fitted_where_the_pressure_still_rises():
    """``VolumeSolver._rising``: early in the blowing (d ln p / d ln V well above FIT_SLOPE) the
    polynomial warm start's pressure is fitted to its forces, and the fitted one is nearer the
    equilibrium's than the extrapolated one; near the pressure peak (stretch 7^(1/6) = 1.38 on
    a sphere) it is not fitted."""
    if "cholmod" not in linear.available():
        pytest.skip("scikit-sparse (CHOLMOD) is not installed")
    solver, early = _held_sphere(1.04)
    state = solver.advance(early, early.volume * 1.06)
    target = state.volume * 1.06
    (guess, p, fitted), *_ = solver._predictors(state, target)
    assert fitted
    rx, _, g = solver._residual(guess, p, target)
    p_fit = p + float(np.dot(rx, g) / np.dot(g, g))
    exact = solver.advance(state, target).pressure
    assert abs(p_fit - exact) < 0.5 * abs(p - exact)
    solver, near = _held_sphere(1.36)
    state = solver.advance(near, near.volume * 1.02)
    assert not next(solver._predictors(state, state.volume * 1.02))[2]
