"""Dynamics for optimal control (issue 19): baked functions, derivatives and the articulated-body
forward dynamics, against Pinocchio (computeABADerivatives, computeRNEADerivatives, aba), against
finite differences and against the unbaked functions.

The written chains are those of tests/test_urdf.py (its helpers, loaded from that file)."""
import importlib.util
import json
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from ftsmc.runtime.build import shipped_folders

pin = pytest.importorskip("pinocchio", reason="Pinocchio is the reference: pip install 'ftsmc[bench]'")


def _load_urdf_helpers():
    spec = importlib.util.spec_from_file_location("ftsmc_test_urdf_helpers", Path(__file__).with_name("test_urdf.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


U = _load_urdf_helpers()
SHIPPED = U.SHIPPED
BAKED = ("forward", "inverse", "mass", "coriolis", "gravity", "dforward", "dinverse")


class Functions:
    """Every function of one model in a derive-all output folder, by name, from its .casadi."""

    def __init__(self, folder: Path, model: str):
        self.manifest = json.loads((folder / "manifest.json").read_text())
        self.info = self.manifest["models"][model]
        self.model = model
        self.f = {name: ca.Function.load(str(folder / e["files"]["casadi"]["path"]))
                  for name, e in self.manifest["functions"].items() if e["model"] == model}

    def __call__(self, name, *args):
        out = self.f[f"{self.model}_{name}"](*args)
        return [np.array(o.full()) for o in out] if isinstance(out, tuple) else np.array(out.full())

    def defaults(self, port):
        e = self.manifest["functions"][f"{self.model}_dynamics_forward"]
        return np.array(next(p for p in e["inputs"] if p["name"] == port)["defaults"], float)


NO_FRICTION = lambda n: np.r_[np.zeros(n), 1.0, np.zeros(n)]          # noqa: E731  (Fc = Fv = 0, vs = 1)


def friction(fns: Functions, dq):
    """F(q') = Fc tanh(q'/vs) + Fv q' at the baked values, and dF/dq' (its diagonal)."""
    v = fns.info["baked"]
    Fc, Fv = (np.array([v[f"{k}.{j}"] for j in fns.info["joints"]]) for k in ("Fc", "Fv"))
    t = np.tanh(dq / v["vs"])
    return Fc * t + Fv * dq, Fc * (1 - t * t) / v["vs"] + Fv


def compare_derivatives(fns: Functions, model, p_arm, rng, baked=False, trials=4):
    """dforward = computeABADerivatives (with aba's q''), dinverse = computeRNEADerivatives, at
    random states; ``baked``: the <model>_baked_* functions at the model's baked values (their
    friction, e.g. the Panda's damping, taken off tau for Pinocchio and added to d q''/d q')."""
    data, n = model.createData(), model.nv
    for _ in range(trials):
        q, dq, tau, a = (rng.uniform(-2, 2, n) for _ in range(4))
        F, dF = friction(fns, dq) if baked else (np.zeros(n), np.zeros(n))
        if baked:
            ddq, dq_, dv_, dt_ = fns("baked_dforward", q, dq, tau)
            tq, tv, ta = fns("baked_dinverse", q, dq, a)
        else:
            ddq, dq_, dv_, dt_ = fns("dynamics_dforward", q, dq, tau, p_arm, NO_FRICTION(n))
            tq, tv, ta = fns("dynamics_dinverse", q, dq, a, p_arm)
        pdq, pdv, pdt = (np.array(x) for x in pin.computeABADerivatives(model, data, q, dq, tau - F))
        pdv = pdv - pdt @ np.diag(dF)
        np.testing.assert_allclose(ddq.ravel(), pin.aba(model, data, q, dq, tau - F), atol=1e-8, rtol=1e-8)
        for got, want in ((dq_, pdq), (dv_, pdv), (dt_, pdt)):
            np.testing.assert_allclose(got, want, atol=1e-7, rtol=1e-7)
        rq, rv, ra = pin.computeRNEADerivatives(model, data, q, dq, a)
        ra = np.triu(ra) + np.triu(ra, 1).T
        for got, want in ((tq, rq), (tv, rv), (ta, ra)):
            np.testing.assert_allclose(got, want, atol=1e-9, rtol=1e-9)


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_derivatives_match_pinocchio(name, as_meant):
    fns = Functions(shipped_folders()[name], name)
    model = U.pin_model(shipped_folders()[name] / fns.info["urdf"], SHIPPED[name], as_meant)
    rng = np.random.default_rng(19)
    compare_derivatives(fns, model, fns.defaults("p_arm"), rng)
    compare_derivatives(fns, model, None, rng, baked=True)              # baked at the URDF's values
    for k in range(1, model.njoints):                                     # random consistent inertias
        model.inertias[k] = pin.Inertia.Random()
    compare_derivatives(fns, model, U.pin_params(model), rng)


@pytest.mark.parametrize("name", SHIPPED)
def test_baked_functions_equal_the_unbaked_at_the_baked_values(name):
    fns = Functions(shipped_folders()[name], name)
    baked = fns.info["baked"]
    e = fns.manifest["functions"]
    entries = lambda port: next(p for p in e[f"{name}_dynamics_forward"]["inputs"] if p["name"] == port)["entries"]  # noqa: E731
    p, pf = (np.array([baked[k] for k in entries(port)]) for port in ("p_arm", "p_friction"))
    np.testing.assert_array_equal(p, fns.defaults("p_arm"))               # the default set bakes the URDF's values
    n = fns.info["n"]
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, dq, x = (rng.uniform(-2, 2, n) for _ in range(3))
        unbaked = {"forward": (q, dq, x, p, pf), "inverse": (q, dq, x, p), "mass": (q, p), "coriolis": (q, dq, p),
                   "gravity": (q, p), "dforward": (q, dq, x, p, pf), "dinverse": (q, dq, x, p)}
        for kind in BAKED:
            want = fns(f"dynamics_{kind}", *unbaked[kind])
            got = fns(f"baked_{kind}", *[a for a in unbaked[kind] if a is not p and a is not pf])
            for g, w in zip(got if isinstance(got, list) else [got], want if isinstance(want, list) else [want]):
                np.testing.assert_allclose(g, w, atol=1e-10 * max(1.0, np.abs(w).max()), rtol=1e-10, err_msg=kind)
    assert {f"{name}_baked_{k}" for k in BAKED} <= set(fns.f)
    for k in BAKED:                                                        # q, dq and tau or a only
        assert [p["name"] for p in e[f"{name}_baked_{k}"]["inputs"]] == \
            [x for x in ("q", "dq", "tau", "a") if x in {p["name"] for p in e[f"{name}_dynamics_{k}"]["inputs"]}]


def test_dforward_with_friction_matches_finite_differences():
    """Friction Fc tanh(q'/vs) + Fv q' enters d q''/d q'; central differences of the forward dynamics."""
    fns = Functions(shipped_folders()["panda"], "panda")
    n = fns.info["n"]
    rng = np.random.default_rng(8)
    p = fns.defaults("p_arm")
    pf = np.r_[rng.uniform(0.1, 0.5, n), 0.07, rng.uniform(0.1, 0.4, n)]
    fwd = lambda q, dq, tau: fns("dynamics_forward", q, dq, tau, p, pf).ravel()           # noqa: E731
    for _ in range(3):
        x = [rng.uniform(-1.5, 1.5, n) for _ in range(3)]
        ddq, *jac = fns("dynamics_dforward", *x, p, pf)
        np.testing.assert_allclose(ddq.ravel(), fwd(*x), atol=1e-10)
        for k, J in enumerate(jac):
            fd = np.zeros((n, n))
            for j in range(n):
                e = np.zeros(n)
                e[j] = 1e-6
                hi, lo = [list(x) for _ in range(2)]
                hi[k], lo[k] = x[k] + e, x[k] - e
                fd[:, j] = (fwd(*hi) - fwd(*lo)) / 2e-6
            np.testing.assert_allclose(J, fd, atol=1e-5 * max(1.0, np.abs(fd).max()), rtol=1e-5)
        assert np.abs(jac[1] - fns("dynamics_dforward", *x, p, NO_FRICTION(n))[2]).max() > 1e-2   # friction counts


@pytest.fixture(scope="module")
def chain_baked(tmp_path_factory):
    """The written chain of test_urdf (rotated origins, non-principal axes, prismatic and continuous
    joints, a fixed side branch with a locked joint), generated with --bake, and its Pinocchio twin."""
    tmp = tmp_path_factory.mktemp("chain19")
    model = U.derived_chain(tmp, "--bake")
    return Functions(tmp / "g", "rand"), model, tmp


def test_written_chain_derivatives_and_baked_match_pinocchio(chain_baked):
    fns, model, _ = chain_baked
    assert set(fns.info["baked"]) == set(fns.info["arm_params"]) | set(fns.info["friction_params"])
    rng = np.random.default_rng(23)
    compare_derivatives(fns, model, fns.defaults("p_arm"), rng)
    compare_derivatives(fns, model, None, rng, baked=True)
    data = model.createData()
    for _ in range(3):
        q, dq, tau = (rng.uniform(-2, 2, model.nv) for _ in range(3))
        np.testing.assert_allclose(fns("baked_forward", q, dq, tau).ravel(),
                                   pin.aba(model, data, q, dq, tau - friction(fns, dq)[0]), atol=1e-9)
        np.testing.assert_allclose(fns("baked_inverse", q, dq, tau).ravel(), pin.rnea(model, data, q, dq, tau), atol=1e-10)
        np.testing.assert_allclose(fns("baked_mass", q), np.triu(pin.crba(model, data, q)) + np.triu(pin.crba(model, data, q), 1).T,
                                   atol=1e-10)
        np.testing.assert_allclose(fns("baked_coriolis", q, dq), pin.computeCoriolisMatrix(model, data, q, dq), atol=1e-10)
        np.testing.assert_allclose(fns("baked_gravity", q).ravel(), pin.computeGeneralizedGravity(model, data, q), atol=1e-10)
    for k in range(1, model.njoints):
        model.inertias[k] = pin.Inertia.Random()
    compare_derivatives(fns, model, U.pin_params(model), rng)


def test_baked_specs_take_given_values_and_refuse_bad_ones(chain_baked):
    """baked_specs(robot, values) (what ``ftsmc new`` calls with a scenario's nominal values)."""
    from ftsmc.derive.baked import baked_specs, parameter_values
    from ftsmc.derive.bridge import to_casadi
    from ftsmc.derive.robots import ModelError, from_urdf
    fns, model, tmp = chain_baked
    robot = from_urdf(tmp / "rand.urdf", name="rand", tip="tip", lock={"off": 0.3})
    values = {"l2.m": 2.5, "g": 9.7, "Fv.j1": 0.2}
    specs = {s.name: s for s in baked_specs(robot, values)}
    assert sorted(specs) == sorted(f"rand_baked_{k}" for k in BAKED)
    full = parameter_values(robot, values)
    assert full["l2.m"] == 2.5 and full["Fc.j1"] == robot.defaults["Fc.j1"]
    p = np.array([full[s.name] for s in robot.params])
    pf = np.array([full[s.name] for s in robot.friction_params])
    rng = np.random.default_rng(1)
    fb = to_casadi(specs["rand_baked_forward"])
    for _ in range(3):
        q, dq, tau = (rng.uniform(-2, 2, 4) for _ in range(3))
        np.testing.assert_allclose(np.array(fb(q, dq, tau)).ravel(),
                                   fns("dynamics_forward", q, dq, tau, p, pf).ravel(), atol=1e-10)
    for bad, needle in (({"l9.m": 1.0}, "l9.m is not a parameter of rand"), ({"g": float("nan")}, "g must be finite"),
                        ({"g": "x"}, "g must be a number")):
        with pytest.raises(ModelError, match=needle):
            baked_specs(robot, bad)


def test_forward_forms_agree_and_the_fewest_is_chosen(chain_baked):
    """The articulated-body recursion and the composite-rigid-body solve give one forward dynamics
    (Pinocchio's aba); ``fewest`` keeps the one with fewer CasADi instructions."""
    from ftsmc.derive.bridge import to_casadi
    from ftsmc.derive.functions import forward_spec
    from ftsmc.derive.robots import from_urdf
    fns, model, tmp = chain_baked
    robot = from_urdf(tmp / "rand.urdf", name="rand", tip="tip", lock={"off": 0.3})
    f = {form: to_casadi(forward_spec(robot, form=form)) for form in ("crba", "aba", "fewest")}
    data = model.createData()
    rng = np.random.default_rng(4)
    p, n = U.pin_params(model), model.nv
    for _ in range(4):
        q, dq, tau = (rng.uniform(-2, 2, n) for _ in range(3))
        want = pin.aba(model, data, q, dq, tau)
        for form, fn in f.items():
            np.testing.assert_allclose(np.array(fn(q, dq, tau, p, NO_FRICTION(n))).ravel(), want, atol=1e-9, err_msg=form)
    assert f["fewest"].n_instructions() == min(f["crba"].n_instructions(), f["aba"].n_instructions())


def test_bake_must_follow_an_urdf(tmp_path):
    r = U.derive("--bake", "--out", str(tmp_path / "g"))
    assert r.returncode == 2 and "--bake must follow an --urdf" in r.stderr and r.stderr.count("\n") == 1, r.stderr
