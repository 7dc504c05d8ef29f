"""The issue-19 parts of ``ftsmc bench``: Pinocchio on CasADi SX against Pinocchio's Python
binding, the derivatives' contenders against each other, the growth chains, and the report."""
import math

import numpy as np
import pytest

from ftsmc.runtime import bench
from ftsmc.runtime.bench import derivatives, growth, pinocchio_casadi, report_peers, robots
from ftsmc.runtime.bench.harness import Skip
from ftsmc.runtime.build import BuildError, generated_dir, manifest

pin = pytest.importorskip("pinocchio", reason="Pinocchio is the reference: pip install 'ftsmc[bench]'")
ROBOTS = ("ur5", "panda")


def _model(robot):
    """Pinocchio's own model of the shipped URDF (fingers locked), gravity 9.81, and the manifest entry."""
    entry = manifest()["models"][robot]
    full = pin.buildModelFromUrdf(str(generated_dir() / entry["urdf"]))
    lock = [i for i in range(1, full.njoints) if full.names[i] not in {j["joint"] for j in entry["chain"]}]
    model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
    model.gravity.linear[:] = [0, 0, -9.81]
    return model, entry


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    return tmp_path_factory.mktemp("bench19")


@pytest.mark.parametrize("robot", ROBOTS)
def test_pinocchio_on_casadi_matches_pinocchio_python(robot, work):
    """The C++ generator's SX functions (baked and symbolic) = pinocchio.aba, rnea, derivatives."""
    model, entry = _model(robot)
    p = np.concatenate([model.inertias[i].toDynamicParameters() for i in range(1, model.njoints)] + [[9.81]])
    try:
        f = pinocchio_casadi.generate(entry["chain"], p, entry["gravity"], work)
    except BuildError as e:                                   # the bench skips with this reason
        pytest.skip(f"Pinocchio on CasADi cannot be built here: {e}")
    data, n = model.createData(), model.nv
    rng = np.random.default_rng(2)
    scaled = model.copy()
    s = rng.uniform(0.5, 2.0, n)
    p2 = np.r_[np.repeat(s, 10) * p[:-1], 9.81]
    for i in range(n):
        scaled.inertias[i + 1] = pin.Inertia.FromDynamicParameters(p2[10 * i:10 * i + 10])
    d2 = scaled.createData()
    for _ in range(3):
        q, dq, x = (rng.uniform(-2, 2, n) for _ in range(3))
        np.testing.assert_allclose(np.array(f["aba_baked"](q, dq, x)).ravel(), pin.aba(model, data, q, dq, x), atol=1e-9)
        np.testing.assert_allclose(np.array(f["aba"](q, dq, x, p2)).ravel(), pin.aba(scaled, d2, q, dq, x), atol=1e-9)
        np.testing.assert_allclose(np.array(f["rnea"](q, dq, x, p2)).ravel(), pin.rnea(scaled, d2, q, dq, x), atol=1e-9)
        got = [np.array(v) for v in f["aba_derivatives_baked"](q, dq, x)]
        want = pin.computeABADerivatives(model, data, q, dq, x)
        for g, w in zip(got[1:], want):
            np.testing.assert_allclose(g, w, atol=1e-8, rtol=1e-8)
        got = [np.array(v) for v in f["rnea_derivatives"](q, dq, x, p2)]
        want = list(pin.computeRNEADerivatives(scaled, d2, q, dq, x))
        want[2] = np.triu(want[2]) + np.triu(want[2], 1).T
        for g, w in zip(got, want):
            np.testing.assert_allclose(g, w, atol=1e-8, rtol=1e-8)


def test_friction_wrappers_take_friction_off_tau(work):
    """forward/dforward of pinocchio_casadi with friction = Pinocchio at tau - F, dq''/dq' - N^-1 dF/dq'."""
    model, entry = _model("ur5")
    p = np.concatenate([model.inertias[i].toDynamicParameters() for i in range(1, model.njoints)] + [[9.81]])
    try:
        f = pinocchio_casadi.generate(entry["chain"], p, entry["gravity"], work)
    except BuildError as e:
        pytest.skip(f"Pinocchio on CasADi cannot be built here: {e}")
    n = model.nv
    pf = np.r_[np.full(n, 0.3), 0.07, np.full(n, 0.2)]                # Fc, vs, Fv (SPEC §7 order)
    fwd = pinocchio_casadi.forward(f, n, "t_fwd", None)
    dfd = pinocchio_casadi.dforward(f, n, "t_dfd", None, pf)
    data, rng = model.createData(), np.random.default_rng(4)
    q, dq, tau = (rng.uniform(-2, 2, n) for _ in range(3))
    F = pf[:n] * np.tanh(dq / pf[n]) + pf[n + 1:] * dq
    dF = pf[:n] * (1 - np.tanh(dq / pf[n]) ** 2) / pf[n] + pf[n + 1:]
    np.testing.assert_allclose(np.array(fwd(q, dq, tau, p, pf)).ravel(), pin.aba(model, data, q, dq, tau - F), atol=1e-9)
    ddq, _, d_dv, d_dtau = (np.array(v) for v in dfd(q, dq, tau))
    a_dq, a_dv, a_dt = pin.computeABADerivatives(model, data, q, dq, tau - F)
    np.testing.assert_allclose(d_dv, a_dv - a_dt @ np.diag(dF), atol=1e-8)
    np.testing.assert_allclose(d_dtau, a_dt, atol=1e-9)


def test_derivative_contenders_agree_and_c_matrices_are_column_major(work):
    """Every dfd/did contender of the bench gives the same numbers (the C writes matrices
    column-major; Pinocchio's C++ outputs are turned so before comparing)."""
    got, skipped, ops = derivatives.contenders("ur5", "auto", work)
    rng = np.random.default_rng(8)
    cases = [[rng.uniform(-2, 2, 6) for _ in range(3)] for _ in range(3)]
    for kind in ("dfd", "did"):
        assert {"ftsmc", "ftsmc_baked"} <= set(got[kind]), skipped[kind]
        errs, ok = robots.agreement(got[kind], cases)
        assert sorted(ok) == sorted(got[kind]), errs
        assert ops[kind]["ftsmc"] > ops[kind]["ftsmc_baked"] > 0
    ref = got["dfd"]["ftsmc"](*cases[0])
    jq = ref[6:42].reshape(6, 6, order="F")                         # ddq_dq, column j = d q''/d q_j
    assert np.allclose(jq[:, 0], 0.0) and not np.allclose(jq[0], 0.0)   # q_1 (vertical axis) moves nothing


def test_growth_chains_are_read_and_counted(tmp_path):
    """The bench's random chains are valid URDF of n joints; the generated form is the cheaper one,
    and the recursion wins at 12 joints."""
    from ftsmc.derive.robots import from_urdf
    rng = np.random.default_rng(1)
    rows = {}
    for n in (3, 12):
        (tmp_path / f"c{n}.urdf").write_text(growth.chain_urdf(n, rng))
        robot = from_urdf(tmp_path / f"c{n}.urdf")
        assert robot.n == n and sum(j.type == "prismatic" for j in robot.chain.joints) == (n + 2) // 4
        rows[n] = growth.counts(robot)
        assert rows[n]["ftsmc"] == min(rows[n]["crba"], rows[n]["aba"])
        assert rows[n]["ftsmc_baked"] == min(rows[n]["crba_baked"], rows[n]["aba_baked"])
    assert rows[12]["aba"] < rows[12]["crba"] and rows[3]["crba"] < rows[3]["aba"]


def test_growth_without_pinocchio_says_why(tmp_path):
    res = growth.bench_growth(bench.harness.Modes(True), "off", tmp_path)
    assert res["n"] == list(growth.QUICK_SIZES) and res["pinocchio_casadi"] == {"not_measured": "disabled (--pinocchio off)"}
    assert "pinocchio_casadi" not in res["counts"] and 0.9 < res["exponent"]["aba"] < 1.4
    assert res["exponent"]["crba"] > 1.4


def _fig(ns):
    return {"median": ns * 1.1, "min": ns, "max": ns * 1.5, "n": 10}


def test_report_states_goals_and_why_they_are_missed():
    res = {"fd_ns": {"ur5": {"ftsmc": _fig(270), "ftsmc_baked": _fig(190), "pinocchio_casadi": _fig(320),
                             "pinocchio_casadi_baked": _fig(200), "pinocchio_cxx": _fig(1800)},
                     "panda": {"ftsmc": {"not_measured": "x"}}},
           "dfd_ns": {"ur5": {"ftsmc": _fig(2000), "pinocchio_cxx": _fig(5000)}},
           "robot_ops": {"ur5": {"fd": {"ftsmc": 1709, "ftsmc_baked": 1069, "pinocchio_casadi_baked": 1348}}}}
    g = {}
    report_peers.goals(res, lambda key, value, target, better, what: g.__setitem__(
        key, {"value": value, "target": target, "what": what,
              "met": None if value is None else (value <= target if better == "lower" else value >= target)}))
    assert g["fd_ur5_baked_vs_pinocchio_casadi"]["value"] == pytest.approx(0.95) and not g["fd_ur5_baked_vs_pinocchio_casadi"]["met"]
    assert g["fd_ur5_baked_vs_pinocchio"]["met"] and g["dfd_ur5_vs_pinocchio"]["met"]
    assert g["fd_panda_vs_pinocchio_casadi"]["met"] is None
    res["goals"] = g
    text = "\n".join(report_peers.section(res))
    assert "## 7. Dynamics for optimal control" in text
    why = [line for line in text.splitlines() if line.startswith("- ur5: baked forward / Pinocchio-on-CasADi")]
    assert len(why) == 1 and "19% over the target 0.8" in why[0] and "<= 160 ns" in why[0], why
    assert "1,069 against 1,348" in why[0] and "37%" in why[0]
    assert math.isclose(g["fd_ur5_baked_vs_pinocchio"]["value"], 1800 / 190)


def test_cxx_contenders_skip_with_a_reason():
    from ftsmc.runtime.bench.peers import cxx_allowed
    for choice, needle in (("off", "disabled"), ("python", r"built in C\+\+ only")):
        with pytest.raises(Skip, match=needle):
            cxx_allowed(choice)
