"""Surfaces, the non-singular u_eq, observers and the controller steps."""
import numpy as np
import pytest
import sympy as sp

from ftsmc.derive import surfaces
from ftsmc.derive.controllers import CONTROLLER_IDS
from ftsmc.derive.symbolic import SingularError, nonsingular, sig
from ftsmc.runtime import scenario
from ftsmc.runtime.build import CFunction, manifest

SURFACES = [surfaces.arctan_nftsm, surfaces.linear_nftsm, surfaces.ntsm]
GAINS = {"lam1": 1.0, "lam2": 0.25, "a": 2.0, "b": 1.5, "d1": 1.0, "d2": 0.25, "h1": 2.0, "h2": 1.5,
         "beta": 4.0, "p": 3.0, "q": 2.0}


def _num(expr, surf):
    return sp.lambdify([surfaces.E1, surfaces.E2, surfaces.DE2],
                       expr.subs({s: GAINS[s.name] for s in surf.params}),
                       modules=[{"sig": lambda x, r: np.sign(x) * np.abs(x) ** r}, "numpy"])


@pytest.mark.parametrize("make", SURFACES)
def test_surface_derivative_matches_finite_differences(make):
    surf = make()
    s, ds = _num(surf.s, surf), _num(surf.ds, surf)
    t = np.linspace(0.1, 3, 40)
    e1 = lambda t: 0.4 * np.sin(2 * t) - 0.1           # e2 = e1', de2 = e1'' (crosses zero)
    e2 = lambda t: 0.8 * np.cos(2 * t)
    de2 = lambda t: -1.6 * np.sin(2 * t)
    eps = 1e-6
    fd = (s(e1(t + eps), e2(t + eps), 0) - s(e1(t - eps), e2(t - eps), 0)) / (2 * eps)
    np.testing.assert_allclose(ds(e1(t), e2(t), de2(t)), fd, rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("make", SURFACES)
def test_u_eq_cancels_the_e1_terms_of_s_dot(make):
    """With e2' = u_eq + w the surface moves only through w: s' = (ds/de2) w (SPEC §3)."""
    surf = make()
    w = 0.37
    lhs = _num(surf.ds.subs(surfaces.DE2, surf.u_eq + w), surf)
    rhs = _num(surf.ds_de2 * w, surf)
    rng = np.random.default_rng(3)
    e1, e2 = rng.uniform(-2, 2, 200), rng.uniform(-2, 2, 200)
    np.testing.assert_allclose(lhs(e1, e2, 0), rhs(e1, e2, 0), rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("make", SURFACES)
def test_u_eq_has_no_negative_power_of_e2(make):
    surf = make()
    for node in sp.preorder_traversal(surf.u_eq):
        if isinstance(node, sp.Pow) and node.base == sp.Abs(surfaces.E2):
            assert False, f"|e2|^{node.exp} in u_eq"
        if isinstance(node, sig) and node.args[0] == surfaces.E2:
            k = node.args[1].subs({s: GAINS[s.name] for s in surf.params})
            assert k > 0
    assert _num(surf.u_eq, surf)(0.3, 0.0, 0) == 0.0


def test_singular_surface_is_refused():
    e2, r = sp.Symbol("e2", real=True), sp.Symbol("r", positive=True)
    raw = -e2 / (r * sp.Abs(e2) ** (r - 1))
    assert nonsingular(raw, e2, {r: (1, 2)}) == -sig(e2, 2 - r) / r
    with pytest.raises(SingularError):
        nonsingular(raw, e2, {r: (1, 3)})         # r > 2 would leave |e2|^(2 - r) with 2 - r < 0


def test_observer_uses_nominal_forward_dynamics_of_the_applied_torque():
    """The step takes f0(q, q', tau) = u (since tau = N0 u + B0 q' + G0). Check it numerically:
    the FTDO's z1 update with eta = 0 reveals f0, compared with N0^-1 (tau - B0 q' - G0)."""
    entry = manifest()["functions"]["arm2pm_ftdo_step"]
    p = _values("ftdo", entry)
    h = p[-1]
    mass, cor, grav = (CFunction(f"arm2pm_dynamics_{k}") for k in ("mass", "coriolis", "gravity"))
    step = CFunction("arm2pm_ftdo_step")
    rng = np.random.default_rng(5)
    for _ in range(10):
        q, dq, qd, dqd, ddqd = (rng.uniform(-1, 1, 2) for _ in range(5))
        z2 = rng.uniform(-1, 1, 2)
        tau, x_next, _, _, tau_cmd = step(q, dq, qd, dqd, ddqd, np.concatenate([dq, z2]), p, [np.inf] * 2)
        np.testing.assert_array_equal(tau, tau_cmd)
        f0_step = (x_next.ravel()[:2] - dq) / h - z2
        pa = p[:5]
        f0 = np.linalg.solve(mass(q, pa)[0], tau.ravel() - cor(q, dq, pa)[0] @ dq - grav(q, pa)[0].ravel())
        np.testing.assert_allclose(f0_step, f0, rtol=1e-7, atol=1e-7)


def _entries(entry, port):
    return next(p for p in entry["inputs"] if p["name"] == port)["entries"]


def _values(cid, entry):
    vals = scenario.load().controller_values(cid)
    return np.array([vals[n] for n in _entries(entry, "p")])


@pytest.mark.parametrize("precision", ["double", "float"])
@pytest.mark.parametrize("cid", CONTROLLER_IDS)
def test_step_finite_at_zero_errors(cid, precision):
    """e1 = e2 = 0, hence s = 0, and eta = 0 (z1 = q'): the non-singular design must stay finite."""
    name = f"arm2pm_{cid}_step"
    entry = manifest()["functions"][name]
    step, init = CFunction(name, precision), CFunction(f"arm2pm_{cid}_init", precision)
    p = _values(cid, entry)
    for q, dq in (([0.3, -1.2], [0.0, 0.0]), ([0.0, 0.0], [0.5, -0.2])):
        x0 = init(q, dq, p)[0]
        tau, x_next, s, d, _ = step(q, dq, q, dq, [0.0, 0.0], x0, p, [50.0, 50.0])
        for v in (tau, x_next, s, d):
            assert np.all(np.isfinite(v))
        assert np.all(s == 0)


def test_aftdo_k3_kept_above_k3_min():
    entry = manifest()["functions"]["arm2pm_proposed_step"]
    p = _values("proposed", entry)
    names = _entries(entry, "p")
    p[names.index("k3")] = 1.0
    step, init = CFunction("arm2pm_proposed_step"), CFunction("arm2pm_proposed_init")
    x = init([0, 0], [0, 0], p)[0]
    xn = _entries(entry, "x")
    x[xn.index("uf_1")] = 50.0                      # large |u_eq| pushes delta < 0: k3 grows
    x[xn.index("k3_2")] = 1.0
    x[xn.index("uf_2")] = 0.0                       # delta > 0 on joint 2: k3 shrinks, clamped
    p[names.index("h")] = 0.5
    x_next = step([0.1, 0.1], [0, 0], [0, 0], [0, 0], [0, 0], x, p, [np.inf] * 2)[1].ravel()
    assert x_next[xn.index("k3_1")] > 1.0
    assert x_next[xn.index("k3_2")] == pytest.approx(p[names.index("k3_min")])
