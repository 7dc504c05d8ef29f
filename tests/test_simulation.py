"""Closed loop: the C loop against an independent NumPy implementation of SPEC §5, behaviour of
the proposed law, metrics on a synthetic trajectory, the SymPy-free runtime boundary, CLI errors."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from ftsmc.runtime import metrics, scenario
from ftsmc.runtime.simulate import Trajectory, simulate


def sig(x, r):
    return np.sign(x) * np.abs(x) ** r


def numpy_closed_loop(scen, case=1):
    """SPEC §5 with the proposed controller, written from the spec alone (closed-form 2-link arm);
    with ``limits.tau_max`` the applied torque is clipped and drives observer and plant (§9)."""
    tau_max = np.array(scen.get("limits", {}).get("tau_max", [np.inf, np.inf]), float)
    g = scen["gains"]
    h, n_steps = scen["h"], int(round(scen["horizon"] / scen["h"]))

    def arm(m, l, grav):
        m1, m2 = m; l1, l2 = l

        def NBG(q, dq):
            c2, s2 = np.cos(q[1]), np.sin(q[1])
            N = np.array([[(m1 + m2) * l1**2 + m2 * l2**2 + 2 * m2 * l1 * l2 * c2, m2 * l2**2 + m2 * l1 * l2 * c2],
                          [m2 * l2**2 + m2 * l1 * l2 * c2, m2 * l2**2]])
            B = m2 * l1 * l2 * s2 * np.array([[-dq[1], -(dq[0] + dq[1])], [dq[0], 0.0]])
            G = np.array([(m1 + m2) * l1 * grav * np.cos(q[0]) + m2 * l2 * grav * np.cos(q[0] + q[1]),
                          m2 * l2 * grav * np.cos(q[0] + q[1])])
            return N, B, G
        return NBG

    nom = arm(scen["nominal"]["m"], scen["nominal"]["l"], scen["nominal"]["g"])
    tru = arm(scen["plant"]["m"], scen["plant"]["l"], scen["plant"]["g"])
    pl = scen["plant"]
    fric = lambda dq: np.array(pl["Fc"]) * np.tanh(dq / pl["vs"]) + np.array(pl["Fv"]) * dq
    tau_d = lambda t: np.array([0.5 * np.sin(2 * t) + 0.3 * np.cos(3 * t), 0.4 * np.sin(3 * t) + 0.2])
    ref = lambda t: (np.array([np.sin(t), np.cos(t)]), np.array([np.cos(t), -np.sin(t)]), np.array([-np.sin(t), -np.cos(t)]))

    def accel(NBG, q, dq, tau, with_friction):
        N, B, G = NBG(q, dq)
        return np.linalg.solve(N, tau - B @ dq - G - (fric(dq) if with_friction else 0.0))

    c = scen["cases"][case - 1]
    q, dq = np.array(c["q0"], float), np.array(c["dq0"], float)
    z1, z2, k3, uf = dq.copy(), np.zeros(2), np.full(2, g["k3"]), np.zeros(2)
    rows = []
    for k in range(n_steps):
        t = k * h
        qd, dqd, ddqd = ref(t)
        e1, e2 = q - qd, dq - dqd
        s = np.arctan(e1) + g["lam1"] * sig(e1, g["a"]) + g["lam2"] * sig(e2, g["b"])
        u_eq = -(1 / (g["lam2"] * g["b"])) * sig(e2, 2 - g["b"]) * (1 / (1 + e1**2) + g["lam1"] * g["a"] * np.abs(e1) ** (g["a"] - 1))
        u_r = -g["kap1"] * sig(s, g["nu1"]) - g["kap2"] * sig(s, g["nu2"])
        u = ddqd - z2 + u_eq + u_r
        N0, B0, G0 = nom(q, dq)
        tau = np.clip(N0 @ u + B0 @ dq + G0, -tau_max, tau_max)
        D = accel(tru, q, dq, tau + tau_d(t), True) - accel(nom, q, dq, tau, False)
        rows.append(np.concatenate([[t], q, tau, s, D, z2, k3]))
        # observer and adaptation: one explicit Euler step with tau
        f0 = accel(nom, q, dq, tau, False)
        eta = dq - z1
        dz1 = f0 + z2 + g["k1"] * sig(eta, 0.5) + g["k2"] * sig(eta, 1.5)
        dz2 = k3 * np.sign(eta) + g["k4"] * eta + g["k5"] * sig(eta, 2)
        duf = (k3 * np.sign(eta) - uf) / g["tau_f"]
        delta = k3 - np.abs(uf) / g["beta_a"] - g["upsilon_a"]
        dk3 = -(g["rho0"] + g["rho1"] * np.abs(delta) ** g["c1"] + g["rho2"] * np.abs(delta) ** g["c2"]) * np.sign(delta)
        z1, z2, uf = z1 + h * dz1, z2 + h * dz2, uf + h * duf
        k3 = np.maximum(k3 + h * dk3, g["k3_min"])
        # plant: RK4 with tau held
        f = lambda tt, qq, vv: accel(tru, qq, vv, tau + tau_d(tt), True)
        a1 = f(t, q, dq); v1 = dq
        a2 = f(t + h / 2, q + h / 2 * v1, dq + h / 2 * a1); v2 = dq + h / 2 * a1
        a3 = f(t + h / 2, q + h / 2 * v2, dq + h / 2 * a2); v3 = dq + h / 2 * a2
        a4 = f(t + h, q + h * v3, dq + h * a3); v4 = dq + h * a3
        q = q + h / 6 * (v1 + 2 * v2 + 2 * v3 + v4)
        dq = dq + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
    return np.array(rows)


@pytest.mark.parametrize("case", [1, 5])
def test_c_loop_equals_independent_numpy(case):
    scen = scenario.load(overrides=["horizon=0.3", "log_every=1"])
    tr = simulate(scen, "proposed", case, backend="c")
    ref = numpy_closed_loop(scen, case)
    got = np.column_stack([tr.t, tr.q, tr.tau, tr.s, tr.D, tr.D_hat, tr.k3])
    assert got.shape == ref.shape
    scale = np.maximum(1.0, np.abs(ref).max(0))
    assert np.max(np.abs(got - ref) / scale) < 1e-9


def test_c_loop_with_actuator_limits_equals_independent_numpy():
    """SPEC §9: limits that bind on both joints for most of the first 0.3 s (unlimited peaks 23 and 30 N m)."""
    scen = scenario.load(overrides=["horizon=0.3", "log_every=1", "limits.tau_max=[10.0, 20.0]"])
    tr = simulate(scen, "proposed", 1, backend="c")
    ref = numpy_closed_loop(scen, 1)
    got = np.column_stack([tr.t, tr.q, tr.tau, tr.s, tr.D, tr.D_hat, tr.k3])
    assert np.mean(np.abs(tr.tau) >= [10.0, 20.0], axis=0).min() > 0.2      # both saturate for a while
    assert np.all(np.abs(tr.tau) <= [10.0, 20.0])
    scale = np.maximum(1.0, np.abs(ref).max(0))
    assert np.max(np.abs(got - ref) / scale) < 1e-9


def test_python_fallback_without_compiler_gives_same_numbers(tmp_path):
    code = ("import numpy as np\n"
            "from ftsmc.runtime import scenario\nfrom ftsmc.runtime.simulate import simulate\n"
            "s = scenario.load(overrides=['horizon=0.05'])\n"
            "t = simulate(s, 'proposed', 2)\nnp.save(r'%s', t.tau)\n")
    env = {**os.environ, "CC": "no-such-compiler-xyz", "FTSMC_CACHE": str(tmp_path / "cache")}
    subprocess.run([sys.executable, "-c", code % (tmp_path / "py.npy")], check=True, env=env)
    c = simulate(scenario.load(overrides=["horizon=0.05"]), "proposed", 2, backend="c")
    np.testing.assert_allclose(np.load(tmp_path / "py.npy"), c.tau, rtol=1e-12, atol=1e-12)


@pytest.fixture(scope="module")
def five_cases():
    scen = scenario.load(overrides=["log_every=1"])
    return [metrics.compute(simulate(scen, "proposed", k)) for k in range(1, 6)]


def test_proposed_settles_in_a_narrow_band_across_cases(five_cases):
    worst = [max(m["settling_time"]) for m in five_cases]
    assert all(w is not None and w < 1.5 for w in worst)
    assert max(worst) - min(worst) < 0.2


def test_proposed_torque_does_not_chatter_like_sign_laws():
    scen = scenario.load(overrides=["log_every=1", "horizon=4"])
    chat = {c: max(metrics.compute(simulate(scen, c))["chattering"]) for c in ("proposed", "nftsmc", "ftntsmc")}
    assert chat["proposed"] * 100 < min(chat["nftsmc"], chat["ftntsmc"])


def test_aftdo_gain_grows_then_settles_near_safety_margin():
    scen = scenario.load(overrides=["log_every=1"])
    g = scen["gains"]
    tr = simulate(scen, "proposed", 1)
    early = tr.t < 0.05
    assert np.all(tr.k3[early][-1] > g["k3"])                      # grows before the observer slides
    # after the transient: k3 follows |D'|/beta_a + upsilon_a (D' of the true D, smoothed by tau_f)
    w = int(round(g["tau_f"] / tr.dt))
    dD = np.gradient(tr.D, tr.t, axis=0)
    kernel = np.ones(w) / w
    margin = np.column_stack([np.convolve(np.abs(dD[:, j]), kernel, "same") for j in range(2)]) / g["beta_a"] + g["upsilon_a"]
    late = tr.t > 2.0
    ratio = np.median(tr.k3[late], axis=0) / np.median(margin[late], axis=0)
    assert np.all((ratio > 0.5) & (ratio < 2.0)), ratio


def test_metrics_on_synthetic_trajectory():
    t = np.linspace(0, 4, 4001)
    e = np.column_stack([np.exp(-3 * t), 0.5 * np.exp(-4 * t)])
    tau = np.column_stack([np.sin(t), np.where(np.arange(t.size) % 2, 1.0, -1.0)])
    D = np.column_stack([np.ones_like(t), t])
    D_hat = D - np.column_stack([0.1 * np.exp(-t), np.zeros_like(t)])
    z = np.zeros_like(e)
    tr = Trajectory("x", 1, t, e, z, z, tau, z, D, D_hat, None, t[1] - t[0])
    m = metrics.compute(tr, settle_tol=1e-3)
    np.testing.assert_allclose(m["IAE"], [(1 - np.exp(-12)) / 3, 0.5 * (1 - np.exp(-16)) / 4], rtol=1e-5)
    itae = [(1 - 13 * np.exp(-12)) / 9, 0.5 * (1 - 17 * np.exp(-16)) / 16]     # int_0^T t e^{-ct} dt
    np.testing.assert_allclose(m["ITAE"], itae, rtol=1e-5)
    np.testing.assert_allclose(m["ISV"][0], 2 - np.sin(8) / 4, rtol=1e-5)
    np.testing.assert_allclose(m["ISV"][1], 4.0, rtol=1e-9)
    assert m["settling_time"][0] == pytest.approx(np.log(1000) / 3, abs=1e-3)
    assert m["settling_time"][1] == pytest.approx(np.log(500) / 4, abs=1e-3)
    # joint 2 torque flips by 2 at every sample of the last half: TV/s = 2 per 1e-3 s
    assert m["chattering"][1] == pytest.approx(2000, rel=1e-2)
    assert m["observer_error"][0] == pytest.approx(0.1 * np.exp(-t[t > m["settling_time"][0]][0]), rel=1e-6)


def test_runtime_imports_and_runs_without_sympy(tmp_path):
    code = ("import sys\nsys.modules['sympy'] = None\n"
            "import ftsmc.runtime.cli, ftsmc.runtime.experiments, ftsmc.runtime.simulate, ftsmc.runtime.metrics\n"
            "from ftsmc.runtime import scenario\nfrom ftsmc.runtime.simulate import simulate\n"
            "simulate(scenario.load(overrides=['horizon=0.01']))\n"
            "assert 'sympy' not in [m.split('.')[0] for m, v in sys.modules.items() if v is not None]\n")
    subprocess.run([sys.executable, "-c", code], check=True)


def _ftsmc(*args):
    return subprocess.run([sys.executable, "-m", "ftsmc.runtime.cli", *args], capture_output=True, text=True)


@pytest.mark.parametrize("args, needle", [
    (["simulate", "--controller", "pid"], "controller must be one of"),
    (["simulate", "--case", "9"], "--case must be an integer in 1..5"),
    (["simulate", "--set", "gains.b=2.5"], "b = 2.5 violates 1 < b < 2"),
    (["simulate", "--set", "h=-1"], "h must be > 0"),
    (["simulate", "--set", "nominal.m=[-1.0, 1.0]"], "nominal.m[0] must be > 0"),
    (["simulate", "--set", "gains.kap1=abc"], "gains.kap1 must be a number"),
    (["simulate", "--set", "log_every=0"], "log_every must be an integer >= 1"),
    (["simulate", "--set", "cases=3"], "cases must be a non-empty list"),
    (["simulate", "--set", "gains.kap1=1e6"], "torque or state not finite"),
    (["compare", "--set", "gains.nu1=nan"], "must be finite"),
    (["simulate", "--scenario", "/nonexistent.toml"], "does not exist"),
])
def test_cli_bad_input_one_line_exit_2(tmp_path, args, needle):
    r = _ftsmc(*args, "--out", str(tmp_path / "o"), "--no-figures")
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr and needle in r.stderr, r.stderr


def test_cli_simulate_writes_csv_and_metrics(tmp_path):
    r = _ftsmc("simulate", "--out", str(tmp_path), "--set", "horizon=2", "--no-figures")
    assert r.returncode == 0, r.stderr
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert set(m) == set(metrics.KEYS) | {"joints"} and all(len(v) == 2 for v in m.values())
    assert m["joints"] == ["joint1", "joint2"]
    header = (tmp_path / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[:3] == ["t", "q1", "q2"] and "D_hat2" in header and header[-1] == "k32"
