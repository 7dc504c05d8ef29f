"""Issue 23 item 1 (SPEC §13): a drive's sensing and actuation in the closed loop. The logged
encoder reading, velocity estimate and delayed, quantised, lagged torque recomputed with NumPy
from the log; off by default (the ideal loop logs exactly what it read and commanded, and an
explicitly ideal drive is the default run bit for bit); the drive preset's values; bad values
refused in one line; runtime.sensing's Python world equals loop.c; MuJoCo with a drive agrees
with the generated plant; an exported bundle with velocity by difference reads q alone and
reproduces the C loop's commands."""
import ctypes
import math
import re
import subprocess
import sys

import numpy as np
import pytest

from ftsmc.runtime import build, export, scenario, sensing
from ftsmc.runtime.simulate import problem, run_c, run_python, simulate, to_trajectory

LIMITS = "limits.tau_max=[60.0, 40.0]"
DRIVE = [LIMITS, 'sensing.preset="drive"']


def _load(*overrides, robot=None):
    return scenario.load(overrides=list(overrides), robot=robot)


def _traj(scen, controller="proposed", case=1):
    prob = problem(scen, controller, case)
    return prob, to_trajectory(prob, run_c(prob), case)


# --- off by default ------------------------------------------------------------------------------
def test_default_is_ideal_and_logs_what_it_read_and_commanded():
    scen = _load("horizon=0.2", LIMITS)
    assert scen.drive is None and scen.world.ideal
    _, tr = _traj(scen)
    assert np.array_equal(tr.qm, tr.q) and np.array_equal(tr.dqm, tr.dq) and np.array_equal(tr.tau_cmd, tr.tau)
    assert np.abs(tr.tau).max() > 1.0


def test_explicitly_ideal_drive_is_the_default_run_bit_for_bit():
    base = _load("horizon=0.2", LIMITS)
    off = _load("horizon=0.2", LIMITS, "sensing.counts=0", "sensing.noise=0.0", 'sensing.velocity="exact"',
                "sensing.delay=0", "actuator.resolution=0.0", "plant.substeps=1")
    assert off.drive is None
    for case in (1, 4):
        assert np.array_equal(run_c(problem(base, "proposed", case)), run_c(problem(off, "proposed", case)))


# --- the drive preset ----------------------------------------------------------------------------
def test_drive_preset_values():
    d = _load(*DRIVE).drive
    h = 2e-4
    assert d.sensing.counts == (2**17,) * 2 and d.sensing.noise == (0.0, 0.0)
    assert d.sensing.velocity == "difference" and d.sensing.cutoff_hz == pytest.approx(0.1 / h, rel=1e-15)
    assert d.sensing.delay == 1 and d.substeps == 1
    assert d.actuator.resolution == (pytest.approx(0.06), pytest.approx(0.04))
    assert d.actuator.bandwidth_hz == pytest.approx(0.2 / h, rel=1e-15)
    assert d.steps() == pytest.approx([2 * math.pi / 2**17] * 2, rel=1e-15)
    assert d.alpha == pytest.approx(1 - math.exp(-2 * math.pi * 500 * h), rel=1e-14)
    given = _load(*DRIVE, "sensing.delay=2", 'sensing.velocity="exact"', "actuator.resolution=0.0").drive
    assert (given.sensing.delay, given.sensing.velocity, given.sensing.cutoff_hz) == (2, "exact", None)
    assert given.actuator.resolution == (0.0, 0.0) and given.sensing.counts == (2**17,) * 2


# --- bad values ----------------------------------------------------------------------------------
@pytest.mark.parametrize("setting, needle", [
    ("sensing.counts=-1", "sensing.counts must be an integer in 0..2^40"),
    ("sensing.counts=[4096, 1.5]", "sensing.counts[1] must be an integer"),
    ("sensing.counts=[4096]", "sensing.counts must be a number or a list of 2"),
    ("sensing.noise=-1e-3", "sensing.noise must be >= 0"),
    ('sensing.velocity="fast"', "sensing.velocity must be exact or difference"),
    ('sensing.velocity="difference"', "sensing.cutoff_hz is not set"),
    ("sensing.cutoff_hz=100.0", "sensing.cutoff_hz is set but sensing.velocity is exact"),
    ("sensing.delay=-1", "sensing.delay must be an integer in 0..10000"),
    ("sensing.delay=1.5", "sensing.delay must be an integer"),
    ("sensing.delayy=1", "unknown scenario key 'sensing.delayy'; did you mean 'delay'?"),
    ("actuator.bandwidth_hz=0", "actuator.bandwidth_hz must be > 0"),
    ("actuator.resolution=-0.1", "actuator.resolution must be >= 0"),
    ("actuator.resolution=100.0", "actuator.resolution[0] = 100 must be below limits.tau_max[0] = 60"),
    ("actuator.gain=1", "unknown scenario key 'actuator.gain'"),
    ("plant.substeps=0", "plant.substeps must be an integer in 1..1000"),
    ("plant.substeps=2.5", "plant.substeps must be an integer"),
    ('sensing.preset="servo"', "sensing.preset must be one of drive"),
])
def test_bad_values_refused(setting, needle):
    with pytest.raises(scenario.ScenarioError, match=re.escape(needle)):
        _load(LIMITS, setting)


def test_cutoff_above_nyquist_and_preset_without_limits_refused():
    with pytest.raises(scenario.ScenarioError, match=re.escape("must be below the Nyquist frequency 1 / (2 h) = 2500 Hz")):
        _load('sensing.velocity="difference"', "sensing.cutoff_hz=2500.0")
    with pytest.raises(scenario.ScenarioError, match="limits.tau_max is not set on every joint"):
        _load('sensing.preset="drive"')


def test_cli_refuses_in_one_line_and_writes_nothing(tmp_path):
    r = subprocess.run([sys.executable, "-m", "ftsmc.runtime.cli", "simulate", "--set", "sensing.delay=-2",
                        "--out", str(tmp_path / "o"), "--no-figures"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "sensing.delay must be" in r.stderr, r.stderr
    assert not (tmp_path / "o").exists()


# --- the world recomputed from the log -----------------------------------------------------------
def test_logged_encoder_velocity_and_torque_recomputed_from_the_log():
    """Drive preset, encoder noise and two plant substeps; every sample logged. Independently of
    runtime.sensing: the noise from the (seed, case) generator, the encoder's rounding, the
    filter's recursion, the one-sample delay, the torque's rounding and the lag's exact solution."""
    h, sigma, seed, case, sub = 2e-4, 2e-5, 7, 3, 2
    scen = _load("horizon=0.06", "log_every=1", *DRIVE, "limits.tau_max=[20.0, 25.0]", f"sensing.noise={sigma}",
                 f"sensing.seed={seed}", f"plant.substeps={sub}")
    prob, tr = _traj(scen, case=case)
    n = len(tr.t)
    noise = np.random.default_rng(np.random.SeedSequence([seed, case])).standard_normal((n, 2)) * sigma
    step = 2 * np.pi / 2**17
    assert np.array_equal(tr.qm, step * np.round((tr.q + noise) / step))
    assert 0 < np.abs(tr.qm - tr.q).max() < 6 * sigma + step
    alpha, v = 1 - np.exp(-2 * np.pi * (0.1 / h) * h), np.array(scen.cases[case - 1].dq0, float)
    for k in range(n):
        if k:
            v = v + alpha * ((tr.qm[k] - tr.qm[k - 1]) / h - v)
        assert np.array_equal(tr.dqm[k], v), k
    lim = np.array([20.0, 25.0])
    res = 1e-3 * lim
    assert np.all(np.abs(tr.tau_cmd) <= lim) and np.any(np.abs(tr.tau_cmd) == lim)      # saturated somewhere
    u = np.vstack([np.zeros(2), res * np.round(tr.tau_cmd[:-1] / res)])                 # delay 1, quantised
    ta, e = np.zeros(2), np.exp(-2 * np.pi * (0.2 / h) * h / sub)
    for k in range(n):
        np.testing.assert_allclose(tr.tau[k], ta, rtol=1e-12, atol=1e-12)
        for _ in range(sub):
            ta = u[k] + (ta - u[k]) * e


def test_python_world_equals_the_c_loop():
    """runtime.sensing's models (run_python) and loop.c: the same operations, the same log."""
    scen = _load("horizon=0.02", "log_every=1", *DRIVE, "sensing.noise=1e-5", "plant.substeps=3", "sensing.delay=2")
    prob = problem(scen, "proposed", 2)
    c, py = run_c(prob), run_python(prob)
    assert c.shape == py.shape
    assert np.max(np.abs(c - py)) <= 1e-12 * max(1.0, np.abs(c).max())


def test_simulate_writes_the_new_columns_and_the_sensing(tmp_path):
    from ftsmc.runtime import cli
    out = tmp_path / "run"
    assert cli.main(["simulate", "--set", "horizon=0.01", "--set", LIMITS, "--set", 'sensing.preset="drive"',
                     "--no-figures", "--out", str(out)]) == 0
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[-6:] == ["qm1", "qm2", "dqm1", "dqm2", "tau_cmd1", "tau_cmd2"]
    import json
    assert json.loads((out / "plant.json").read_text())["sensing"]["preset"] == "drive"


# --- the MuJoCo plant ----------------------------------------------------------------------------
def test_mujoco_with_a_drive_agrees_with_the_generated_plant():
    """UR5, drive preset and two substeps, 0.3 s: MuJoCo's q within 1e-6 rad of the generated
    plant's (the tolerance of test_mujoco's ideal loops), the same encoder readings and torques
    up to the last sample where they round alike."""
    pytest.importorskip("mujoco")
    from ftsmc.runtime import mujoco_plant
    scen = _load("horizon=0.3", "log_every=1", 'sensing.preset="drive"', "plant.substeps=2", robot="ur5")
    prob = problem(scen, "proposed", 1)
    gen, (mj, _) = run_c(prob), mujoco_plant.run(prob)
    n = prob.nq
    assert gen.shape == mj.shape
    assert np.abs(gen[:, 1:1 + n] - mj[:, 1:1 + n]).max() < 1e-6
    assert np.abs(gen[:, -3 * n:-2 * n] - mj[:, -3 * n:-2 * n]).max() <= 2 * np.pi / 2**17     # qm: a count at most
    assert np.all(np.ptp(gen[:, 1:1 + n], axis=0) > 1e-3)


# --- export: the estimator in the bundle ---------------------------------------------------------
SIZEOF_C = '#include "ftsmc.h"\nint sens_sizeof(void) { return (int)sizeof(ftsmc_t); }\n'


def test_exported_difference_bundle_reads_q_alone_and_matches_the_loop(tmp_path):
    """A double runtime bundle with velocity by difference, fed the loop's encoder readings (dq
    NULL): the commands of run_c's log (the same estimator and step in double)."""
    sets = [LIMITS, 'sensing.velocity="difference"', "sensing.cutoff_hz=400.0", "sensing.counts=65536"]
    b = export.export_bundle(tmp_path / "fw", "proposed", "double", overrides=sets)
    header = (b / "include" / "ftsmc.h").read_text()
    assert "#define FTSMC_READS_VELOCITY 0" in header and "FTSMC_VELOCITY_CUTOFF_HZ 400.0" in header
    exact = export.export_bundle(tmp_path / "fw1", "proposed", "double", overrides=[LIMITS])
    assert "#define FTSMC_READS_VELOCITY 1" in (exact / "include" / "ftsmc.h").read_text()
    (b / "sizeof.c").write_text(SIZEOF_C)
    src = sorted((b / "src").glob("*.c")) + [b / "sizeof.c"]
    try:
        lib = build.open_shared(src, [b / "include", b / "src"], tag="sens-bundle")
    except build.BuildError as e:
        pytest.skip(str(e))
    scen = _load("horizon=0.04", "log_every=1", *sets)
    prob, tr = _traj(scen)
    ctrl = ctypes.create_string_buffer(lib.sens_sizeof())
    dp = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
    lib.ftsmc_init.argtypes = [ctypes.c_void_p, dp, dp, dp]
    lib.ftsmc_step.argtypes = [ctypes.c_void_p, dp, ctypes.c_void_p, dp, dp, dp, dp]
    c = np.ascontiguousarray
    assert lib.ftsmc_init(ctrl, c(prob.p_ctrl), c(prob.q0), c(prob.dq0)) == 0
    tau = np.zeros(2)
    from ftsmc.runtime.problem import sines_eval
    for k in range(len(tr.t)):
        qd, dqd, ddqd = sines_eval(*prob.ref, 2, tr.t[k])
        assert lib.ftsmc_step(ctrl, c(tr.qm[k]), None, c(qd), c(dqd), c(ddqd), tau) == 0
        np.testing.assert_allclose(tau, tr.tau_cmd[k], rtol=1e-12, atol=1e-12 * 60)
    assert np.abs(tr.dqm - tr.dq).max() > 1e-3          # the estimate is not the true velocity
    p = prob.p_ctrl.copy()
    p[prob.robot.entries("proposed_step", "p").index("h")] = 1e-4       # not the estimator's h
    assert lib.ftsmc_init(ctrl, c(p), c(prob.q0), c(prob.dq0)) == 3


# --- tune ----------------------------------------------------------------------------------------
def test_tune_set_takes_only_the_drive_and_records_it(tmp_path, monkeypatch):
    """``ftsmc tune --set``: only sensing/actuator/substeps; the trials' scenario has the drive and
    the record says so (the study and the scenario's rendering faked: they are test_new_robot's)."""
    import json
    import shutil
    from ftsmc import folder as folder_mod, tuning as tuning_mod
    from ftsmc.runtime import robot as robot_mod, tune
    folder = tmp_path / "ur5"
    shutil.copytree(robot_mod.load("ur5").root, folder)
    with pytest.raises(folder_mod.FolderError, match=r"tune --set takes sensing\.\*"):
        tuning_mod.tune_folder(folder, "proposed", overrides=["gains.kap1=3"])
    seen = []

    def fake_run(scen, cid, out, *a, **k):
        seen.append(scen)
        check = {"settling": 0.5, "peak_ratio": 0.5, "chatter": 0.1, "per_case": [0.5] * len(scen.cases)}
        return tune.Outcome(cid, {"kap1": 3.0}, check, check, 1, 1, [], check)
    monkeypatch.setattr(tune, "run", fake_run)
    text = (folder / "scenario.toml").read_text()                   # the rules' centre search: slow, not ours
    monkeypatch.setattr(folder_mod, "scenario_text", lambda *a: text)
    tuning_mod.tune_folder(folder, "proposed", workers=0, overrides=["sensing.preset=drive"], say=lambda m: None)
    assert seen[0].drive is not None and seen[0].drive.sensing.preset == "drive"
    rec = json.loads((folder / "tuning" / "proposed.json").read_text())
    assert rec["sensing"]["preset"] == "drive" and rec["sensing"]["counts"] == [2**17] * 6
    assert rec["sensing"]["velocity"] == "difference" and rec["sensing"]["delay"] == 1
    assert "Tuned for a drive's sensing" in (folder / "tuning" / "report.md").read_text()



def test_robust_tune_for_a_drive_draws_its_plants_and_holds_out_with_the_drive(tmp_path, monkeypatch):
    """``ftsmc tune --robust N --set sensing.*``: the N drawn plants and both held-out sets (the tuned
    gains and the start's) run with the drive (the study faked as above)."""
    import json
    import shutil
    from ftsmc import folder as folder_mod, tuning as tuning_mod
    from ftsmc.runtime import robot as robot_mod, tune
    from ftsmc.runtime.campaign import spec
    folder = tmp_path / "ur5"
    shutil.copytree(robot_mod.load("ur5").root, folder, ignore=shutil.ignore_patterns("*.journal", ".ftsmc-lock*"))
    seen = {}

    def fake_run(scen, cid, out, *a, extra=(), **k):
        seen["extra"] = extra
        check = {"settling": 0.5, "peak_ratio": 0.5, "chatter": 0.1, "per_case": [0.5] * len(scen.cases)}
        return tune.Outcome(cid, {"kap1": 3.0}, check, check, 1, 1, [], check)
    monkeypatch.setattr(tune, "run", fake_run)
    text = (folder / "scenario.toml").read_text()
    monkeypatch.setattr(folder_mod, "scenario_text", lambda *a: text)
    tuning_mod.tune_folder(folder, "proposed", workers=0, overrides=["sensing.preset=drive"], say=lambda m: None,
                           robust=2, heldout_horizon=0.05)
    assert len(seen["extra"]) == 2 and all(x.drive is not None and x.drive.sensing.preset == "drive" for x in seen["extra"])
    for name in ("robust.toml", "heldout-proposed.toml", "heldout-proposed-start.toml"):
        camp = spec.load(folder / "tuning" / name)
        assert camp.scenario.drive is not None and camp.scenario.drive.sensing.preset == "drive", name
    rec = json.loads((folder / "tuning" / "proposed.json").read_text())
    assert rec["heldout_start"]["gains"] == "hand-set" and rec["heldout_start"]["seed"] == rec["heldout"]["seed"]

# --- campaigns -----------------------------------------------------------------------------------
def test_campaign_dimension_sets_sensing_without_a_table():
    from ftsmc.runtime import robot as robot_mod
    from ftsmc.runtime.campaign import spec
    rob = robot_mod.load(None)
    raw = scenario.base(rob)
    assert "sensing" not in raw
    spec.assign(raw, "sensing.counts", 4096, None, rob)
    spec.assign(raw, "actuator.bandwidth_hz", 300.0, None, rob)
    d = scenario.parse(raw, rob).drive
    assert d.sensing.counts == (4096, 4096) and d.actuator.bandwidth_hz == 300.0
    with pytest.raises(spec.CampaignError, match="the scenario has no table sensor"):
        spec.assign(raw, "sensor.counts", 4096, None, rob)
