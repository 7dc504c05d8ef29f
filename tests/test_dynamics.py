"""Arm dynamics: closed form for the paper's arm, structure and energy for n = 3, 4."""
import numpy as np
import pytest
import sympy as sp

from ftsmc.derive.robots import ModelError, planar_arm
from ftsmc.runtime.build import CFunction


def _closed_form(arm):
    """SPEC §1's 2-link point-mass N, B, G, written in the arm's own symbols."""
    (q1, q2), (dq1, dq2) = arm.q, arm.dq
    m1, m2, l1, l2, g = arm.params
    N = sp.Matrix([[(m1 + m2) * l1**2 + m2 * l2**2 + 2 * m2 * l1 * l2 * sp.cos(q2), m2 * l2**2 + m2 * l1 * l2 * sp.cos(q2)],
                   [m2 * l2**2 + m2 * l1 * l2 * sp.cos(q2), m2 * l2**2]])
    B = m2 * l1 * l2 * sp.sin(q2) * sp.Matrix([[-dq2, -(dq1 + dq2)], [dq1, 0]])
    G = sp.Matrix([(m1 + m2) * l1 * g * sp.cos(q1) + m2 * l2 * g * sp.cos(q1 + q2), m2 * l2 * g * sp.cos(q1 + q2)])
    return N, B, G


def test_two_link_point_mass_matches_closed_form():
    arm = planar_arm(2, point_mass=True)
    for derived, expected in zip((arm.N, arm.B, arm.G), _closed_form(arm)):
        assert sp.simplify(derived - expected) == sp.zeros(*expected.shape)


def test_generated_c_matches_closed_form_numbers():
    arm = planar_arm(2, point_mass=True)
    N, B, G = _closed_form(arm)
    f = {k: sp.lambdify([arm.q, arm.dq, arm.params], v) for k, v in (("N", N), ("B", B), ("G", G))}
    mass, cor, grav = (CFunction(f"arm2pm_dynamics_{k}") for k in ("mass", "coriolis", "gravity"))
    rng = np.random.default_rng(1)
    for _ in range(20):
        q, dq = rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2)
        p = np.concatenate([rng.uniform(0.5, 2, 4), [9.81]])
        np.testing.assert_allclose(mass(q, p)[0], f["N"](q, dq, p), rtol=1e-12)
        np.testing.assert_allclose(cor(q, dq, p)[0], f["B"](q, dq, p), rtol=1e-12, atol=1e-13)
        np.testing.assert_allclose(grav(q, p)[0].ravel(), np.ravel(f["G"](q, dq, p)), rtol=1e-12, atol=1e-13)


@pytest.fixture(scope="module", params=[3, 4])
def arm(request):
    return planar_arm(request.param, point_mass=False)


def test_mass_matrix_symmetric_positive_definite(arm):
    assert sp.expand(arm.N - arm.N.T) == sp.zeros(arm.n, arm.n)
    f = sp.lambdify([arm.q, arm.params], arm.N)
    rng = np.random.default_rng(arm.n)
    for _ in range(50):
        p = np.concatenate([rng.uniform(0.2, 3, 4 * arm.n), [9.81]])
        assert np.linalg.eigvalsh(np.array(f(rng.uniform(-np.pi, np.pi, arm.n), p), float)).min() > 0


def test_Ndot_minus_2B_is_skew_symmetric(arm):
    Ndot = sum((arm.N.diff(qi) * dqi for qi, dqi in zip(arm.q, arm.dq)), sp.zeros(arm.n, arm.n))
    S = Ndot - 2 * arm.B
    assert sp.expand(S + S.T) == sp.zeros(arm.n, arm.n)
    # the property is not automatic: a Christoffel sum with a wrong sign breaks it
    dN = [arm.N.diff(qi) for qi in arm.q]
    B_bad = sp.Matrix(arm.n, arm.n, lambda k, j: sum(
        (dN[i][k, j] + dN[j][k, i] + dN[k][i, j]) * arm.dq[i] / 2 for i in range(arm.n)))
    S_bad = Ndot - 2 * B_bad
    assert sp.expand(S_bad + S_bad.T) != sp.zeros(arm.n, arm.n)


def _energy_drift(arm, h, T_end=2.0):
    """Max |E(t) - E(0)| / E(0) for tau = 0, no friction, RK4 with step h."""
    rhs = sp.Matrix(-arm.B * sp.Matrix(arm.dq) - arm.G)
    fN = sp.lambdify([arm.q, arm.dq, arm.params], arm.N)
    fr = sp.lambdify([arm.q, arm.dq, arm.params], rhs)
    fE = sp.lambdify([arm.q, arm.dq, arm.params], arm.T + arm.V)
    rng = np.random.default_rng(7)
    p = np.concatenate([rng.uniform(0.5, 1.5, 4 * arm.n), [9.81]])
    n = arm.n

    def f(x):
        q, dq = x[:n], x[n:]
        return np.concatenate([dq, np.linalg.solve(np.array(fN(q, dq, p), float), np.array(fr(q, dq, p), float).ravel())])

    x = np.concatenate([rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)])
    E0 = fE(x[:n], x[n:], p)
    scale = abs(E0) + sum(p[:n]) * 9.81 * sum(p[n:2 * n])   # energy scale independent of the V origin
    drift = 0.0
    for _ in range(int(round(T_end / h))):
        k1 = f(x); k2 = f(x + h / 2 * k1); k3 = f(x + h / 2 * k2); k4 = f(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        drift = max(drift, abs(fE(x[:n], x[n:], p) - E0) / scale)
    return drift


def test_energy_conserved_without_torque_and_friction(arm):
    coarse, fine = _energy_drift(arm, 4e-3), _energy_drift(arm, 2e-3)
    assert fine < 1e-6
    assert fine < coarse / 8          # RK4: the drift shrinks like h^4 (ratio ~16)


@pytest.mark.parametrize("bad", [0, -2, 1.5, True])
def test_bad_link_count_is_refused(bad):
    with pytest.raises(ModelError, match="n_links"):
        planar_arm(bad)


@pytest.mark.parametrize("n,point_mass", [(1, True), (2, True), (3, False), (4, False)])
def test_planar_params_are_the_arms_parameters(n, point_mass):
    """derive-all checks a scenario's gains against planar_params before any arm is derived."""
    from ftsmc.derive.robots import planar_params
    assert planar_params(n, point_mass) == planar_arm(n, point_mass=point_mass).params
