"""ftsmc bench (issue #6): its baselines compute what the generated code computes, and the
quick run produces every figure under its stable key. Timings are never asserted."""
from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from ftsmc.runtime import bench, scenario, simulate
from ftsmc.runtime.build import CFunction

ARMS = (("arm2pm", 2, True), ("arm3dm", 3, False))


def _cases(n, pm, k=25, seed=3):
    rng = np.random.default_rng(seed)
    return [bench.fd_inputs(n, pm, rng) for _ in range(k)]


def _generated(model):
    f = CFunction(f"{model}_dynamics_forward")
    return lambda *a: f(*a)[0].ravel()


@pytest.mark.parametrize("model,n,pm", ARMS)
def test_recursive_casadi_baseline_matches_generated(model, n, pm):
    aba = bench.casadi_recursive(n, pm)
    err = bench.max_rel_err(_generated(model), lambda *a: np.asarray(aba(*a)).ravel(), _cases(n, pm))
    assert err < 1e-10


@pytest.mark.parametrize("model,n,pm", ARMS)
def test_numpy_baseline_matches_generated(model, n, pm):
    err = bench.max_rel_err(_generated(model), bench.numpy_forward(n, pm), _cases(n, pm))
    assert err < 1e-10


def test_numpy_jacobian_form_also_covers_the_point_mass_arm():
    # n = 2 point mass is timed in the closed form of SPEC §1; the general path must agree too
    err = bench.max_rel_err(_generated("arm2pm"), bench.numpy_forward(2, True, closed_form=False), _cases(2, True))
    assert err < 1e-10


@pytest.mark.parametrize("model,n,pm", ARMS)
def test_generator_ablations_match_generated(model, n, pm):
    ref = _generated(model)
    for key in bench.ABLATIONS:
        f = bench.ablation(n, pm, key)
        assert bench.max_rel_err(ref, lambda *a: np.asarray(f(*a)).ravel(), _cases(n, pm, 10)) < 1e-10


def test_pinocchio_python_binding_matches_generated():
    pytest.importorskip("pinocchio")
    pin = bench.PinocchioPython()

    def call(q, dq, tau, p, pf):
        pin.build(3, False, p)
        return pin(q, dq, tau, p, pf)
    assert bench.max_rel_err(_generated("arm3dm"), call, _cases(3, False, 10)) < 1e-10


def test_numpy_loop_matches_c_loop():
    prob = dataclasses.replace(simulate.problem(scenario.load(), "proposed", 1), n_steps=600)
    c, py = simulate.run_c(prob), bench.numpy_loop(prob)
    assert c.shape == py.shape
    assert np.max(np.abs(c - py)) < 1e-9


def test_import_keeps_sympy_out():
    code = "import sys, ftsmc.runtime.bench; assert 'sympy' not in sys.modules, 'sympy imported'"
    subprocess.run([sys.executable, "-c", code], check=True)


QUICK_KEYS = ("fd_ns.n2.ftsmc", "fd_ns.n2.casadi_recursive", "fd_ns.n2.pinocchio", "fd_ns.n2.lambdify",
              "fd_ns.n2.numpy", "fd_ns.n6.ftsmc", "fd_ns.n6.casadi_recursive", "fd_ns.n6.pinocchio",
              "fd_ns.n6.lambdify", "fd_ns.n6.numpy", "loop_s.c", "loop_s.python_c", "loop_s.numpy",
              "compare_s", "derive_s.default", "derive_s.n2", "derive_s.n3", "derive_s.n4", "derive_s.n6",
              "code_size.n6", "firmware", "machine.cpu", "goals.fd_n6_vs_recursive")


def _missing(doc, paths) -> list[str]:
    """The dotted paths absent from the nested dicts of ``doc`` (a string or number on the way
    is absent too: ``"p" in "cpu"`` must not count as a key)."""
    out = []
    for path in paths:
        node = doc
        for part in path.split("."):
            if not isinstance(node, dict) or part not in node:
                out.append(path)
                break
            node = node[part]
    return out


def test_key_check_fails_on_a_missing_key():
    doc = {"fd_ns": {"n2": {"ftsmc": {"median": 1.0}}}, "machine": {"cpu": "a cpu"}}
    assert _missing(doc, ["fd_ns.n2.ftsmc", "machine.cpu"]) == []
    assert _missing(doc, ["fd_ns.n2.numpy", "fd_ns.n6.ftsmc", "loop_s.c"]) == ["fd_ns.n2.numpy", "fd_ns.n6.ftsmc",
                                                                                "loop_s.c"]
    assert _missing(doc, ["machine.cpu.a"]) == ["machine.cpu.a"]          # substring of a string value


def test_agreement_check_treats_nan_as_failure():
    """max(0.0, nan) is 0.0: a one-sided NaN result must not pass the check before timing."""
    ok = lambda *a: np.array([1.0, 2.0])
    nan = lambda *a: np.array([np.nan, np.nan])
    part = lambda *a: np.array([1.0, np.nan])
    cases = [[0.0]] * 3
    assert bench.max_rel_err(ok, ok, cases) == 0.0
    for ref, other in ((ok, nan), (nan, ok), (nan, nan), (ok, part), (part, ok),
                       (ok, lambda *a: np.array([1.0, np.inf])), (ok, lambda *a: np.array([1.0]))):
        err = bench.max_rel_err(ref, other, cases)
        assert not err <= bench.CHECK_TOL, err
    assert bench.max_rel_err(ok, lambda *a: np.array([1.0, 2.0 + 1e-6]), cases) == pytest.approx(5e-7)


def test_quick_run_reports_every_key(tmp_path):
    """The whole command, quick: Pinocchio through its Python binding when installed (the C++
    harness is a one-off build of about a minute), firmware skipped (tests/test_firmware.py)."""
    md = tmp_path / "BENCHMARKS.md"
    proc = subprocess.run([sys.executable, "-m", "ftsmc.runtime.cli", "bench", "--quick", "--json",
                           "--md", str(md), "--pinocchio", "python", "--no-firmware"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    res = json.loads(proc.stdout)
    assert _missing(res, QUICK_KEYS) == []
    assert _missing(res, [f"goals.{k}" for k in bench.report.GOALS if k != "fd_vs_pinocchio"]) == []
    for cid in simulate.CONTROLLER_IDS:
        assert bench.measured(res["step_ns"][cid]["double"]) and bench.measured(res["step_ns"][cid]["float"])
    timed = ("ftsmc", "casadi_recursive", "lambdify", "numpy") + (("pinocchio",) if bench.machine.version("pin") else ())
    for key in timed:
        for n in ("n2", "n6"):
            assert bench.measured(res["fd_ns"][n][key]), (n, key, res["fd_ns"][n][key])
            if key != "ftsmc":
                assert res["fd_check"][n][key] < 1e-10, (n, key)
    assert res["loop_s"]["python_c"]["extrapolated"] and res["loop_check"]["numpy"] < 1e-9
    assert res["firmware"] == {"not_measured": "disabled (--no-firmware)"}
    text = md.read_text()
    for heading in ("## Machine", "## Goals", "## 1. Forward dynamics", "## 2. Controller step",
                    "## 3. Closed loop", "## 4. `derive-all`", "## Firmware (Cortex-M4F, QEMU mps2-an386)"):
        assert heading in text
