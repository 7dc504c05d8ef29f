"""ftsmc bench (issue #6): its baselines compute what the generated code computes, and the
quick run produces every figure under its stable key. Timings are never asserted."""
from __future__ import annotations

import dataclasses
import importlib.util
import json
import subprocess
import sys
import tempfile
from pathlib import Path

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
              "code_size.n6", "firmware", "machine.cpu", "goals.fd_n6_vs_recursive",
              *(f"{kind}.{robot}.{who}" for robot in ("ur5", "panda") for kind in ("fd_ns", "id_ns")
                for who in ("ftsmc", "casadi_recursive", "pinocchio_cxx")),
              "derive_s.ur5", "derive_s.panda", "goals.fd_ur5_vs_recursive", "goals.fd_panda_vs_pinocchio",
              "goals.id_panda_vs_recursive", "goals.derive_7dof_s",
              *(f"fd_ns.{robot}.{who}" for robot in ("ur5", "panda")                          # issue 19
                for who in ("ftsmc_baked", "pinocchio_casadi_baked", "pinocchio_casadi")),
              *(f"{kind}.{robot}.{who}" for robot in ("ur5", "panda") for kind in ("dfd_ns", "did_ns")
                for who in ("ftsmc", "ftsmc_baked", "pinocchio_cxx")),
              "growth.counts.ftsmc", "growth.counts.crba", "growth.counts.aba", "growth.exponent.ftsmc",
              "growth.counts.dforward_baked", "growth.fit.dforward_baked", "knee.points", "knee.sincos_ns", "knee.extra_sizes",   # issue 26
              "ops.iiwa.baked_dforward", "fd_ns.iiwa.ftsmc_baked", "dfd_ns.iiwa.casadi_jacobian_baked",
              "dfd_ns.ur5.casadi_jacobian", "goals.limit_knee", "goals.limit_dfd_iiwa_baked_vs_jacobian",
              "goals.limit_derive_iiwa_s", "machine.cpu_mhz", "wall_s",
              "goals.fd_ur5_baked_vs_pinocchio_casadi", "goals.dfd_panda_vs_pinocchio",
              "onboard.new_s", "onboard.controllers.proposed", "goals.new_7_joint_arm_s") + (
    ("campaign.runs_per_s.w1", "campaign.runs_per_s.w2", "campaign.overhead")
    if all(importlib.util.find_spec(m) for m in ("distributed", "pandas", "pyarrow")) else ())   # campaign extra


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
    harness is a one-off build), firmware skipped (tests/test_firmware.py)."""
    md = tmp_path / "BENCHMARKS.md"
    proc = subprocess.run([sys.executable, "-m", "ftsmc.runtime.cli", "bench", "--quick", "--json",
                           "--md", str(md), "--pinocchio", "python", "--no-firmware"],
                          capture_output=True, text=True, timeout=900)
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
                    "## 3. Closed loop", "## 4. `derive-all`", "## 5. Robots from URDF", "## 6. Campaigns on Dask",
                    "## 7. Dynamics for optimal control", "## 8. A robot of one's own", "## 9. Operation counts", "## 10. The dynamics' limit",
                    "## Firmware (Cortex-M4F, QEMU mps2-an386)"):
        assert heading in text


# --- robots from URDF (issue 9 item 7) --------------------------------------------------------------
ROBOTS = ("ur5", "panda")


def _erd_urdf(robot):
    """example-robot-data's URDF of the robot (the development copy before generated/ ships one)."""
    import glob
    import os
    hits = glob.glob(os.path.join(sys.prefix, "lib", "python3*", "site-packages", "cmeel.prefix", "share",
                                  "example-robot-data", "robots",
                                  {"ur5": "ur_description/urdf/ur5_robot.urdf",
                                   "panda": "panda_description/urdf/panda.urdf"}[robot]))
    return hits[0] if hits else None


def _robot(robot, as_meant):
    """(chain, gravity, p_arm, Pinocchio model built from the URDF, manifest model entry or None).

    With the robot in generated/manifest.json: its chain and URDF (Pinocchio parses the URDF on its
    own, joints off the chain locked at 0). Otherwise example-robot-data's URDF, the chain read off
    Pinocchio's model (the fallback tests the bench's code only)."""
    pin = pytest.importorskip("pinocchio")
    from ftsmc.runtime.build import manifest
    entry = manifest()["models"].get(robot)
    if entry and "chain" in entry:
        with tempfile.TemporaryDirectory() as tmp:          # the file as ftsmc reads it (conftest)
            full = pin.buildModelFromUrdf(str(as_meant(bench.robots.urdf_path(robot), Path(tmp))))
        keep, q_lock = {j["joint"] for j in entry["chain"]}, pin.neutral(full)
        for joint, value in entry.get("locked", {}).items():
            q_lock[full.idx_qs[full.getJointId(joint)]] = value
        lock = [i for i in range(1, full.njoints) if full.names[i] not in keep]
        model = pin.buildReducedModel(full, lock, q_lock) if lock else full
        assert [model.names[i] for i in range(1, model.njoints)] == [j["joint"] for j in entry["chain"]]
        chain, gravity = entry["chain"], entry["gravity"]
    else:
        path = _erd_urdf(robot)
        if path is None:
            pytest.skip("example-robot-data not installed and the robot not in generated/")
        full = pin.buildModelFromUrdf(path)
        lock = [i for i in range(1, full.njoints) if "finger" in full.names[i]]
        model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
        chain, gravity, entry = _chain_of(model), [0.0, 0.0, -1.0], None
    p_arm = np.concatenate([model.inertias[i].toDynamicParameters() for i in range(1, model.njoints)] + [[9.81]])
    return chain, gravity, p_arm, model, entry


def _chain_of(model):
    """The manifest's chain layout read off a Pinocchio model (joint placement, axis, type)."""
    axes = {"X": [1.0, 0.0, 0.0], "Y": [0.0, 1.0, 0.0], "Z": [0.0, 0.0, 1.0]}
    chain = []
    for i in range(1, model.njoints):
        short, M = model.joints[i].shortname(), model.jointPlacements[i]
        kind = "revolute" if short.startswith("JointModelR") else "prismatic"
        axis = list(model.joints[i].extract().axis) if short.endswith("Unaligned") else axes[short[-1]]
        chain.append({"joint": model.names[i], "type": kind, "R": M.rotation.tolist(), "p": M.translation.tolist(),
                      "axis": axis, "body": model.names[i]})
    return chain


def _pin_cases(model, p_arm, k=20, seed=5):
    """Random states, inertias scaled per body (physically consistent), friction; and a Pinocchio
    model with those inertias for each."""
    import pinocchio as pin
    rng, n, out = np.random.default_rng(seed), model.nq, []
    for _ in range(k):
        s = rng.uniform(0.5, 2.0, n)
        p = np.r_[np.repeat(s, 10) * p_arm[:-1], p_arm[-1]]
        m = model.copy()
        for i in range(n):
            m.inertias[i + 1] = pin.Inertia.FromDynamicParameters(p[10 * i:10 * i + 10])
        pf = np.r_[rng.uniform(0, 0.5, n), rng.uniform(0.03, 0.1), rng.uniform(0, 0.3, n)]
        out.append((m, rng.uniform(-np.pi, np.pi, n), rng.uniform(-2, 2, n), rng.uniform(-5, 5, n), p, pf))
    return out


def _pin_forward(m, q, dq, tau, pf):
    import pinocchio as pin
    n = m.nq
    return pin.aba(m, m.createData(), q, dq, tau - (pf[:n] * np.tanh(dq / pf[n]) + pf[n + 1:] * dq))


def _pin_inverse(m, q, dq, a):
    import pinocchio as pin
    return pin.rnea(m, m.createData(), q, dq, a)


def _worst(pairs):
    """max |a - b| / max(1, |a|) over (reference, other) pairs; NaN or inf anywhere -> inf."""
    return bench.max_rel_err(lambda k: pairs[k][0], lambda k: pairs[k][1], [[k] for k in range(len(pairs))])


@pytest.mark.parametrize("robot", ROBOTS)
def test_recursive_aba_and_rnea_match_pinocchio(robot, as_meant):
    chain, gravity, p_arm, model, _ = _robot(robot, as_meant)
    aba, rnea = bench.spatial.aba(chain, gravity), bench.spatial.rnea(chain, gravity)
    fd, inv = [], []
    for m, q, dq, x, p, pf in _pin_cases(model, p_arm):
        fd.append((_pin_forward(m, q, dq, x, pf), np.asarray(aba(q, dq, x, p, pf)).ravel()))
        inv.append((_pin_inverse(m, q, dq, x), np.asarray(rnea(q, dq, x, p)).ravel()))
    assert _worst(fd) < 1e-10 and _worst(inv) < 1e-10


@pytest.mark.parametrize("robot", ROBOTS)
def test_generated_robot_dynamics_match_pinocchio(robot, as_meant):
    """ftsmc's generated forward and inverse C against Pinocchio's aba/rnea on the shipped URDF."""
    chain, gravity, p_arm, model, entry = _robot(robot, as_meant)
    if entry is None:
        pytest.skip(f"{robot} is not in generated/manifest.json yet")
    fe, ie = bench.robots.dynamics_entry(robot, "forward"), bench.robots.dynamics_entry(robot, "inverse")
    fwd, inv = CFunction(fe["files"]["double"]["symbol"]), CFunction(ie["files"]["double"]["symbol"])
    fidx = bench.robots.friction_index(fe, chain)
    assert np.allclose(bench.robots.defaults(fe, "p_arm"), p_arm, rtol=1e-12, atol=1e-12)
    fd, iv = [], []
    for m, q, dq, x, p, pf in _pin_cases(model, p_arm, k=10):
        pf_gen = np.empty_like(pf)
        pf_gen[fidx] = pf
        fd.append((_pin_forward(m, q, dq, x, pf), fwd(q, dq, x, p, pf_gen)[0].ravel()))
        iv.append((_pin_inverse(m, q, dq, x), inv(q, dq, x, p)[0].ravel()))
    assert _worst(fd) < 1e-10, "generated forward dynamics disagrees with pinocchio.aba"
    assert _worst(iv) < 1e-10, "generated inverse dynamics disagrees with pinocchio.rnea"


@pytest.mark.parametrize("robot", ROBOTS)
def test_pinocchio_chain_harness_matches_python(robot, as_meant):
    """The bench's C++ harness builds the chain as Pinocchio's own URDF parser does."""
    chain, gravity, p_arm, model, _ = _robot(robot, as_meant)
    try:
        harness = bench.pinocchio_chain.PinocchioChain(chain, gravity, p_arm)
    except bench.robots.BuildError as e:
        pytest.skip(f"Pinocchio C++ harness not buildable: {str(e).splitlines()[0]}")
    m, q, dq, x, _, pf = _pin_cases(model, p_arm, k=1)[0]
    assert _worst([(_pin_forward(model, q, dq, x, pf), harness.forward(q, dq, x, pf)),
                   (_pin_inverse(model, q, dq, x), harness.inverse(q, dq, x))]) < 1e-10


def test_agreement_times_only_contenders_that_agree():
    good = lambda *a: np.array([1.0, 2.0])
    calls = {"a": good, "b": good, "c": lambda *a: np.array([1.0, 2.5]), "d": lambda *a: np.array([np.nan, 2.0])}
    errs, ok = bench.robots.agreement(calls, [[0]] * 2)
    assert ok == ["a", "b"] and errs["a~b"] == 0.0 and errs["a~d"] == float("inf")
    assert bench.robots.agreement({"a": good, "d": calls["d"]}, [[0]])[1] == []       # two that disagree
    assert bench.robots.agreement({"a": good, "c": calls["c"]}, [[0]])[1] == []
    assert bench.robots.agreement({"a": good, "b": good, "c": calls["c"]}, [[0]])[1] == ["a", "b"]


def test_bench_takes_scenario_and_set(tmp_path):
    """Like every run command: --set reaches the scenario (a mistyped key is one line, exit 2,
    before anything is measured), --scenario names a file that must exist."""
    run = lambda *a: subprocess.run([sys.executable, "-m", "ftsmc.runtime.cli", "bench", "--no-md", *a],
                                    capture_output=True, text=True, timeout=120)
    bad = run("--set", "gains.kapp1=3")
    assert bad.returncode == 2 and "kapp1" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1
    missing = run("--scenario", str(tmp_path / "none.toml"))
    assert missing.returncode == 2 and "none.toml" in missing.stderr and len(missing.stderr.strip().splitlines()) == 1
