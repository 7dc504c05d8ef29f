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
    err = bench._max_rel_err(_generated(model), lambda *a: np.asarray(aba(*a)).ravel(), _cases(n, pm))
    assert err < 1e-10


@pytest.mark.parametrize("model,n,pm", ARMS)
def test_numpy_baseline_matches_generated(model, n, pm):
    err = bench._max_rel_err(_generated(model), bench.numpy_forward(n, pm), _cases(n, pm))
    assert err < 1e-10


def test_numpy_jacobian_form_also_covers_the_point_mass_arm():
    # n = 2 point mass is timed in the closed form of SPEC §1; the general path must agree too
    err = bench._max_rel_err(_generated("arm2pm"), bench.numpy_forward(2, True, closed_form=False), _cases(2, True))
    assert err < 1e-10


@pytest.mark.parametrize("model,n,pm", ARMS)
def test_generator_ablations_match_generated(model, n, pm):
    ref = _generated(model)
    for key in bench.ABLATIONS:
        f = bench.ablation(n, pm, key)
        assert bench._max_rel_err(ref, lambda *a: np.asarray(f(*a)).ravel(), _cases(n, pm, 10)) < 1e-10


def test_pinocchio_python_binding_matches_generated():
    pytest.importorskip("pinocchio")
    pin = bench.PinocchioPython()

    def call(q, dq, tau, p, pf):
        pin.build(3, False, p)
        return pin(q, dq, tau, p, pf)
    assert bench._max_rel_err(_generated("arm3dm"), call, _cases(3, False, 10)) < 1e-10


def test_numpy_loop_matches_c_loop():
    prob = dataclasses.replace(simulate.problem(scenario.load(), "proposed", 1), n_steps=600)
    c, py = simulate.run_c(prob), bench.numpy_loop(prob)
    assert c.shape == py.shape
    assert np.max(np.abs(c - py)) < 1e-9


def test_import_keeps_sympy_out():
    code = "import sys, ftsmc.runtime.bench; assert 'sympy' not in sys.modules, 'sympy imported'"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_quick_run_reports_every_key(tmp_path):
    """The whole command, quick: Pinocchio through its Python binding when installed (the C++
    harness is a one-off build of about a minute), firmware skipped (tests/test_firmware.py)."""
    md = tmp_path / "BENCHMARKS.md"
    proc = subprocess.run([sys.executable, "-m", "ftsmc.runtime.cli", "bench", "--quick", "--json",
                           "--md", str(md), "--pinocchio", "python", "--no-firmware"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    res = json.loads(proc.stdout)
    for path in ("fd_ns.n2.ftsmc", "fd_ns.n2.casadi_recursive", "fd_ns.n2.pinocchio", "fd_ns.n2.lambdify",
                 "fd_ns.n2.numpy", "fd_ns.n6.ftsmc", "fd_ns.n6.casadi_recursive", "fd_ns.n6.pinocchio",
                 "fd_ns.n6.lambdify", "fd_ns.n6.numpy", "loop_s.c", "loop_s.python_c", "loop_s.numpy",
                 "compare_s", "derive_s.default", "derive_s.n2", "derive_s.n3", "derive_s.n4", "derive_s.n6",
                 "code_size.n6", "firmware", "machine.cpu", "goals.fd_n6_vs_recursive"):
        node = res
        for part in path.split("."):
            assert part in node, path
            node = node[part]
    for cid in simulate.CONTROLLER_IDS:
        assert bench.measured(res["step_ns"][cid]["double"]) and bench.measured(res["step_ns"][cid]["float"])
    for key in ("ftsmc", "casadi_recursive", "lambdify", "numpy"):
        for n in ("n2", "n6"):
            assert bench.measured(res["fd_ns"][n][key]), (n, key, res["fd_ns"][n][key])
            assert res["fd_check"][n].get(key, 0.0) < 1e-10
    assert res["loop_s"]["python_c"]["extrapolated"] and res["loop_check"]["numpy"] < 1e-9
    assert res["firmware"] == {"not_measured": "disabled (--no-firmware)"}
    text = md.read_text()
    for heading in ("## Machine", "## Goals", "## 1. Forward dynamics", "## 2. Controller step",
                    "## 3. Closed loop", "## 4. `derive-all`", "## Firmware (Cortex-M4F, QEMU mps2-an386)"):
        assert heading in text
