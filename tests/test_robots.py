"""URDF robots in closed loop (issue 10): default scenarios of the UR5 and the Panda, their
resolution to SPEC §8 names, the C loop against the Python/CasADi loop, settling on all cases, CLI."""
import json
import subprocess
import sys

import numpy as np
import pytest

from ftsmc.runtime import scenario
from ftsmc.runtime.build import manifest
from ftsmc.runtime.robot import INERTIAL
from ftsmc.runtime.simulate import problem, run_c, run_python, simulate, to_trajectory

ROBOTS = ("ur5", "panda")


def _sines(sec, t):
    w, a, b = (np.asarray(getattr(sec, k), float) for k in ("freq", "sin", "cos"))
    off = np.asarray(sec.offset, float)
    return off[None, :] + (a[None] * np.sin(w[None] * t[:, None, None]) + b[None] * np.cos(w[None] * t[:, None, None])).sum(2)


@pytest.mark.parametrize("robot", ROBOTS)
def test_default_scenario_respects_the_urdf(robot):
    """Limits = URDF <limit effort>; reference and initial states inside the joint limits (0.1 rad margin)."""
    scen = scenario.load(robot=robot)
    model = manifest()["models"][robot]
    lim = model["limits"]
    assert scen.model == robot and scen.n == model["n"]
    assert list(scen.tau_max) == lim["effort"]
    lo, hi = np.array(lim["lower"]) + 0.1, np.array(lim["upper"]) - 0.1
    qd = _sines(scen.reference, np.linspace(0, scen.horizon, 20001))
    assert np.all(qd >= lo) and np.all(qd <= hi)
    assert len(scen.cases) == 5
    for c in scen.cases:
        assert np.all(np.array(c.q0) >= lo) and np.all(np.array(c.q0) <= hi)


@pytest.mark.parametrize("robot", ROBOTS)
def test_scale_multiplies_each_body_and_keeps_it_physical(robot):
    scen = scenario.load(robot=robot)
    model = manifest()["models"][robot]
    nominal, plant = scen.controller_values("proposed"), scen.plant
    scale = scen.raw["plant"]["scale"]
    assert set(scale) <= set(scen.robot.bodies()) and len(set(scale.values())) > 1
    for body in scen.robot.bodies():
        v = [plant[f"{body}.{k}"] for k in INERTIAL]
        v0 = [model["defaults"][f"{body}.{k}"] for k in INERTIAL]
        assert [nominal[f"{body}.{k}"] for k in INERTIAL] == v0
        np.testing.assert_allclose(v, np.array(v0) * scale.get(body, 1.0), rtol=1e-15)
        m, c = v[0], np.array(v[1:4]) / v[0]
        I = np.array([[v[4], v[5], v[7]], [v[5], v[6], v[8]], [v[7], v[8], v[9]]])
        Ic = I - m * (c @ c * np.eye(3) - np.outer(c, c))              # about the centre of mass
        ev = np.linalg.eigvalsh(Ic)
        assert m > 0 and ev.min() > 0 and ev.max() <= ev.sum() - ev.max() + 1e-12   # triangle inequality
    for i, j in enumerate(model["joints"]):
        assert plant[f"Fc.{j}"] == scen.raw["plant"]["Fc"][i] and plant[f"Fv.{j}"] == scen.raw["plant"]["Fv"][i]


@pytest.mark.parametrize("robot", ROBOTS)
def test_c_loop_equals_python_casadi_loop_bit_for_bit(robot):
    """The same discrete scheme twice: ctypes C loop and the Python loop over the CasADi Functions,
    with limits low enough to bind on several joints (SPEC §9)."""
    n = manifest()["models"][robot]["n"]
    scen = scenario.load(robot=robot, overrides=["horizon=0.04", "log_every=1",
                                                 f"limits.tau_max={[5.0] * (n - 1) + [0.05]}"])
    for controller in ("proposed", "nftsmc"):
        prob = problem(scen, controller, 5)
        c, py = run_c(prob), run_python(prob)
        tr = to_trajectory(prob, c, 5)
        assert np.any(np.abs(tr.tau) == 5.0) and np.any(np.abs(tr.tau[:, -1]) == 0.05)
        assert c.shape == py.shape and np.array_equal(c, py), np.abs(c - py).max()


@pytest.fixture(scope="module", params=ROBOTS)
def five_cases(request):
    scen = scenario.load(robot=request.param, overrides=["log_every=1"])
    return scen, [simulate(scen, "proposed", k) for k in range(1, 6)]


def test_proposed_settles_every_joint_on_every_case(five_cases):
    from ftsmc.runtime import metrics
    scen, trajs = five_cases
    tol, tau_max = scen.settle_tol, np.array(scen.tau_max)
    for tr in trajs:
        st = metrics.compute(tr, tol)["settling_time"]
        assert None not in st and max(st) < 1.5, st
        assert np.abs(tr.e1[tr.t > 1.5]).max() < tol
        assert np.all(np.abs(tr.tau) <= tau_max)


def test_cli_simulate_robot_writes_joint_names(tmp_path):
    r = subprocess.run([sys.executable, "-m", "ftsmc.runtime.cli", "simulate", "--robot", "panda", "--set",
                        "horizon=0.2", "--out", str(tmp_path), "--no-figures"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["joints"] == manifest()["models"]["panda"]["joints"] and len(m["IAE"]) == 7
    header = (tmp_path / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[:8] == ["t"] + [f"q{j}" for j in range(1, 8)] and "k37" in header


@pytest.mark.parametrize("args, needle", [
    (["--robot", "ur6"], "--robot must be a robot folder (made by ftsmc new) or one of panda, ur5"),
    (["--robot", "ur5", "--set", "plant.scale.wrist_4_link=1.1"], "plant.scale.wrist_4_link"),
    (["--robot", "ur5", "--set", "plant.scale.wrist_3_link=-1"], "plant.scale.wrist_3_link must be > 0"),
    (["--robot", "ur5", "--set", "nominal.m=[1.0]"], "unknown scenario key 'nominal.m'"),
    (["--robot", "ur5", "--set", "model=panda"], "model = 'panda' but the robot is ur5"),
    (["--robot", "panda", "--set", "plant.Fc=[0.1, 0.1]"], "plant.Fc must be a list of 7 numbers"),
    (["--robot", "panda", "--set", "plant.vs=0"], "plant.vs must be > 0"),
])
def test_cli_robot_bad_input_one_line_exit_2(tmp_path, args, needle):
    r = subprocess.run([sys.executable, "-m", "ftsmc.runtime.cli", "simulate", *args, "--out", str(tmp_path / "o"),
                        "--no-figures"], capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and needle in r.stderr, r.stderr


def test_cli_compare_robot_tables_per_index_and_norm_figure(tmp_path):
    r = subprocess.run([sys.executable, "-m", "ftsmc.runtime.cli", "compare", "--robot", "ur5", "--set", "horizon=0.2",
                        "--out", str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    md = (tmp_path / "table.md").read_text()
    joints = manifest()["models"]["ur5"]["joints"]
    assert all(f"**{k}**" in md for k in ("IAE", "ITAE", "ISV", "settling_time", "chattering", "observer_error"))
    assert "| controller | 1 | 2 | 3 | 4 | 5 | 6 | max |" in md and all(j in md for j in joints)
    assert (tmp_path / "fig19_compare_norms.png").stat().st_size > 10_000
    assert json.loads((tmp_path / "plant.json").read_text())["engine"] == "generated"


@pytest.mark.parametrize("robot", ROBOTS)
def test_shipped_robots_are_folders_made_by_ftsmc_new(robot):
    """robots/<name>: the marker of ftsmc new, the hand-set values it was made with, and its
    scenario.toml exactly what the folder code renders from them and the tuning records."""
    from ftsmc import folder as folder_mod
    from ftsmc.runtime import robot as robot_mod
    rb = robot_mod.load(robot)
    marker = folder_mod.read_marker(rb.root)
    assert marker["generator"] == "ftsmc new" and marker["name"] == robot
    import tomllib
    hand = tomllib.loads((rb.root.parent / f"{robot}.hand-set.toml").read_text())
    assert marker["overrides"] == hand
    tuned = {c: r for c in folder_mod.tuned_ids(rb.root) if (r := folder_mod._record(rb.root, c))}
    assert "proposed" in tuned
    assert (rb.root / "scenario.toml").read_text() == folder_mod.scenario_text(rb, marker, tuned)


@pytest.mark.parametrize("robot", ROBOTS)
def test_tuned_proposed_law_against_the_hand_set_gains_case_by_case(robot):
    """Issue 16's table, recomputed: the shipped scenario's (robust-tuned, issue 25) proposed gains
    and the hand-set ones they started from (issue 10's hand tuning), case by case over the full
    horizon, the tuned ones within 80 % of every torque limit and equal to the tuning record;
    RESULTS.md quotes both rows and says, per robot, whether the tuned gains are faster on every case."""
    import re
    import tomllib
    from pathlib import Path
    from ftsmc.runtime import robot as robot_mod, tune
    rb = robot_mod.load(robot)
    scen = scenario.load(robot=rb)
    hand = tomllib.loads((rb.root.parent / f"{robot}.hand-set.toml").read_text())["gains"]
    tuned, start = tune.evaluate(scen, "proposed", {}), tune.evaluate(scen, "proposed", hand)
    rec = json.loads((rb.root / "tuning" / "proposed.json").read_text())
    np.testing.assert_allclose(tuned["per_case"], rec["check"]["per_case"][:5], rtol=0, atol=1e-9)
    assert tune.feasible(tuned) and len(tuned["per_case"]) == 5
    text = (Path(__file__).resolve().parents[1] / "RESULTS.md").read_text()
    for label, r in (("hand-set (start)", start), ("tuned", tuned)):
        row = f"| {robot} | {label} | " + " | ".join(f"{v:.3g}" for v in r["per_case"]) + f" | {r['peak_ratio'] * 0.8:.0%} |"
        assert row in text, row
    faster = all(t < h for t, h in zip(tuned["per_case"], start["per_case"]))
    slower = all(t > h for t, h in zip(tuned["per_case"], start["per_case"]))
    word = "faster" if faster else ("slower" if slower else "mixed")
    assert re.search(rf"\b{robot}: tuned {word} on every case" if word != "mixed" else rf"\b{robot}: mixed", text), word
