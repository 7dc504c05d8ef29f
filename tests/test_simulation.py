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


@pytest.mark.parametrize("case", [1, 5])
def test_c_loop_equals_independent_numpy(case, numpy_loop):
    scen = scenario.load(overrides=["horizon=0.3", "log_every=1"])
    tr = simulate(scen, "proposed", case, backend="c")
    ref = numpy_loop(scen, case)
    got = np.column_stack([tr.t, tr.q, tr.tau, tr.s, tr.D, tr.D_hat, tr.k3])
    assert got.shape == ref.shape
    scale = np.maximum(1.0, np.abs(ref).max(0))
    assert np.max(np.abs(got - ref) / scale) < 1e-9


def test_c_loop_with_actuator_limits_equals_independent_numpy(numpy_loop):
    """SPEC §9: limits that bind on both joints for most of the first 0.3 s (unlimited peaks 23 and 30 N m)."""
    scen = scenario.load(overrides=["horizon=0.3", "log_every=1", "limits.tau_max=[10.0, 20.0]"])
    tr = simulate(scen, "proposed", 1, backend="c")
    ref = numpy_loop(scen, 1)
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
    g = scen.gains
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
    assert header[:3] == ["t", "q1", "q2"] and "D_hat2" in header and header[15:17] == ["k31", "k32"]
    assert header[17:] == ["qm1", "qm2", "dqm1", "dqm2", "tau_cmd1", "tau_cmd2"]     # SPEC §13: read, commanded
