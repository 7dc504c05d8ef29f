"""Issue 25 items 2-3: the held-out verification after every tuning (its figures recomputed from an
independent campaign of the same seed and draws), its failure (exit 2, the numbers, the gains not
adopted), and metrics.json's time_saturated counting a torque clipped from t = 0."""
import csv
import json
import math

import numpy as np
import pytest

from ftsmc.runtime import cli, heldout, scenario

pytest.importorskip("optuna")
pytest.importorskip("pandas")


@pytest.fixture(scope="module")
def tuned(own_arm, tmp_path_factory):
    """A copy of the own arm's folder with the proposed law tuned (8 trials, in process)."""
    import shutil
    folder = tmp_path_factory.mktemp("tuned") / "arm"
    shutil.copytree(own_arm[0], folder)
    assert cli.main(["tune", "--robot", str(folder), "--controller", "proposed", "--trials", "8", "--workers", "0"]) == 0
    return folder


def _independent_campaign(folder, path, seed, samples, horizon, c, cv):
    """The held-out draws written by hand (SPEC §10 dimensions, in the order heldout.py documents)."""
    bodies = scenario.load(robot=folder).robot.bodies()
    lines = [f'name = "check"\nrobot = "{folder}"\ncontrollers = ["proposed"]\nseed = {seed}\nsamples = {samples}',
             f"[set]\nhorizon = {horizon}", '[initial]\ndirection = "random"\nvelocity_direction = "random"', "[sample]"]
    lines += [f'"ratio.{b}" = {{uniform = [0.7, 1.3]}}' for b in bodies]
    lines += ['friction = {uniform = [0.7, 1.3]}', '"dist.amp" = {uniform = [0.5, 1.5]}',
              '"dist.freq" = {uniform = [0.7, 1.3]}', f"c = {{uniform = [0.0, {c!r}]}}", f"cv = {{uniform = [0.0, {cv!r}]}}"]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_heldout_figures_match_an_independent_campaign_of_the_same_seed(tuned, tmp_path):
    rec = json.loads((tuned / "tuning" / "proposed.json").read_text())
    h = rec["heldout"]
    assert h["samples"] >= 50 and h["seed"] == heldout.SEED_OFFSET + 0 and h["passed"]
    scen = scenario.load(robot=tuned)
    assert {k: scen.gains[k] for k in rec["gains"]} == rec["gains"]          # the scenario took the gains
    # the largest initial errors of the cases, from the reference's start (sines: offset + cos, w sin)
    ref = scen.reference
    qd0 = np.asarray(ref.offset) + np.asarray(ref.cos).sum(1)
    dqd0 = (np.asarray(ref.freq) * np.asarray(ref.sin)).sum(1)
    c = max(np.linalg.norm(np.subtract(k.q0, qd0)) for k in scen.cases)
    cv = max(np.linalg.norm(np.subtract(k.dq0, dqd0)) for k in scen.cases)
    f = _independent_campaign(tuned, tmp_path / "check.toml", h["seed"], h["samples"], h["horizon"], float(c), float(cv))
    assert cli.main(["campaign", str(f), "--out", str(tmp_path / "out"), "--workers", "0"]) == 0
    import pandas as pd
    rows = pd.read_parquet(tmp_path / "out" / "runs.parquet")
    n, lim = scen.n, np.asarray(scen.tau_max)
    ts = rows[[f"settling_time.{j + 1}" for j in range(n)]].to_numpy()
    settled = np.all(np.isfinite(ts), 1) & ~rows.diverged.to_numpy()
    worst = np.where(settled, ts.max(1), np.inf)
    peak = rows[[f"peak_tau.{j + 1}" for j in range(n)]].to_numpy() / lim
    chat = (rows[[f"chattering_hp.{j + 1}" for j in range(n)]].to_numpy() / lim).max(1)
    assert h["censored"] == int((~settled).sum())
    srt = np.sort(worst)
    median = srt[math.ceil(0.5 * len(srt)) - 1]                 # the smallest t with F(t) >= 1/2
    assert h["median_settling"] == (median if np.isfinite(median) else f"> {h['horizon']:g}")
    assert h["worst_settling"] == (srt[-1] if np.isfinite(srt[-1]) else f"> {h['horizon']:g}")
    assert h["over_margin"] == int((peak.max(1) > 0.8).sum())
    assert h["max_peak_share"] == pytest.approx(peak.max(), rel=1e-12)
    assert h["chattering_median"] == pytest.approx(np.median(chat), rel=1e-12)
    report = (tuned / "tuning" / "report.md").read_text()
    assert "Held-out verification" in report and f"| proposed | {h['seed']} | {h['samples']} |" in report


def test_a_failed_heldout_check_is_one_line_with_the_numbers_and_keeps_the_gains(own_arm, tmp_path, monkeypatch, capsys):
    import shutil
    folder = tmp_path / "arm"
    shutil.copytree(own_arm[0], folder)
    before = scenario.load(robot=folder).controller_values("ndo")
    monkeypatch.setattr(heldout, "MAX_OVER_SHARE", -1.0)                 # every set "breaks" it
    rc = cli.main(["tune", "--robot", str(folder), "--controller", "ndo", "--trials", "4", "--workers", "0"])
    err = capsys.readouterr().err.strip().splitlines()[-1]
    rec = json.loads((folder / "tuning" / "ndo.json").read_text())
    h = rec["heldout"]
    assert h["passed"] is False
    assert rc == 2 and "held-out check failed" in err, err
    assert f"ndo: {h['over_margin']} of 50 held-out samples ({h['over_margin_share']:.0%}) peak over 80% of a limit " \
           f"(max {h['max_peak_share']:.3g}), {h['censored']} censored" in err, err
    assert scenario.load(robot=folder).controller_values("ndo") == before      # not adopted
    assert "| ndo |" in (folder / "tuning" / "report.md").read_text()


def test_time_saturated_counts_a_torque_clipped_from_t0(tmp_path):
    out = tmp_path / "run"
    assert cli.main(["simulate", "--no-figures", "--out", str(out), "--set", "limits.tau_max=[5.0, 5.0]",
                     "--set", "horizon=0.2", "--set", "log_every=1"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    with open(out / "trajectory.csv") as f:
        rows = list(csv.DictReader(f))
    tau = np.array([[float(r["tau1"]), float(r["tau2"])] for r in rows])
    assert np.any(np.abs(tau[0]) == 5.0)                                 # clipped at t = 0
    dt = float(rows[1]["t"]) - float(rows[0]["t"])
    for j in range(2):
        assert m["time_saturated"][j] == pytest.approx(np.sum(np.abs(tau[:, j]) >= 5.0) * dt, rel=1e-6)
    assert m["time_saturated"][0] > 0


def test_robust_tuning_scores_the_worst_case_over_the_cases_and_the_drawn_plants(own_arm, tmp_path):
    """tune --robust 3: the chosen gains' check is the worst over the five cases and the 3 plants of
    tuning/robust.toml, recomputed here by simulate and by ftsmc campaign of that file; its
    chattering within 2 x the start gains', its margin on every one."""
    import shutil
    import pandas as pd
    from ftsmc.runtime import metrics, simulate, tune
    folder = tmp_path / "arm"
    shutil.copytree(own_arm[0], folder)
    assert cli.main(["tune", "--robot", str(folder), "--controller", "proposed", "--trials", "4", "--workers", "0",
                     "--robust", "3"]) == 0
    rec = json.loads((folder / "tuning" / "proposed.json").read_text())
    chk, rob = rec["check"], rec["robust"]
    assert rob["plants"] == 3 and rob["objective"].startswith("worst case") and chk["cases"] == 5 + 3
    assert chk["chatter"] <= tune.CHATTER_FACTOR * rec["start"]["chatter"] and chk["peak_ratio"] <= tune.HEADROOM
    sets = [f"gains.{k}={v!r}" for k, v in rec["gains"].items()]
    scen = scenario.load(robot=folder).replace(log_every=1)
    lim = np.asarray(scen.tau_max)
    settle, peak = [], []
    for case in range(1, 6):
        m = metrics.compute(simulate.simulate(scen, "proposed", case), scen.settle_tol, None, lim)
        settle.append(max(m["settling_time"]))
        peak.append(max(np.asarray(m["peak_tau"]) / (0.8 * lim)))
    out = tmp_path / "plants"
    args = ["campaign", str(folder / "tuning" / "robust.toml"), "--out", str(out), "--workers", "0",
            "--set", f"horizon={scen.horizon}"]
    for s_ in sets:
        args += ["--set", s_]
    assert cli.main(args) == 0
    rows = pd.read_parquet(out / "runs.parquet")
    n = scen.n
    settle += list(rows[[f"settling_time.{j + 1}" for j in range(n)]].to_numpy().max(1))
    peak += list((rows[[f"peak_tau.{j + 1}" for j in range(n)]].to_numpy() / (0.8 * lim)).max(1))
    assert chk["settling"] == pytest.approx(max(settle), rel=1e-12)
    assert chk["peak_ratio"] == pytest.approx(max(peak), rel=1e-12)
    assert max(settle[5:]) > 0                                             # the plants were run, not skipped
    # the gains it started from ran on the same held-out samples: the file pins them (not the adopted ones)
    from ftsmc.runtime.campaign import spec
    hs, h = rec["heldout_start"], rec["heldout"]
    assert hs["gains"] == "start" and (hs["seed"], hs["samples"], hs["horizon"]) == (h["seed"], h["samples"], h["horizon"])
    before = scenario.load(robot=own_arm[0])
    pinned = spec.load(folder / "tuning" / "heldout-proposed-start.toml").scenario
    assert {k: pinned.gains[k] for k in tune.current_gains(before, "proposed")} == tune.current_gains(before, "proposed")
    assert any(pinned.gains[k] != v for k, v in rec["gains"].items())
    report = (folder / "tuning" / "report.md").read_text()
    assert f"| proposed (start) | {hs['seed']} | {hs['samples']} |" in report


def test_a_resumed_study_scales_the_observer_from_the_gains_it_began_with(own_arm, tmp_path):
    """k_obs multiplies the observer gains the study began from (kept in its journal), not the
    scenario's, which the study's first run may already have changed: resumed after the scenario's
    k1 became 99, a trial with factor x still runs k1 = x times the first k1."""
    from ftsmc.runtime import tune
    scen = scenario.load(robot=own_arm[0])
    k1 = scen.gains["k1"]
    seen = []

    def fake(batch):                       # every trial infeasible: no closed loop is run
        seen.extend(g for _, g, _ in batch)
        return [{"settling": 1.0, "chatter": 0.0, "peak_ratio": 2.0, "unsettled": 1, "conditions": 0.0,
                 "cases": 0, "per_case": []} for _ in batch]
    with pytest.raises(tune.TuneError):
        tune.run(scen, "proposed", tmp_path, trials=tune.BATCH, evaluator=fake)
    moved = tune.with_gains(scen, "proposed", {"k1": 99.0, "k2": 99.0, "k4": 99.0, "k5": 99.0})
    seen.clear()
    with pytest.raises(tune.TuneError):
        tune.run(moved, "proposed", tmp_path, trials=2 * tune.BATCH, evaluator=fake)
    import optuna
    study = optuna.load_study(study_name="proposed", storage=optuna.storages.JournalStorage(
        optuna.storages.journal.JournalFileBackend(str(tmp_path / "proposed.journal"))))
    factors = [t.params["k_obs"] for t in study.trials[tune.BATCH:]]
    assert len(seen) == tune.BATCH and any(abs(f - 1) > 1e-3 for f in factors)
    assert [g["k1"] for g in seen] == pytest.approx([k1 * f for f in factors], rel=1e-12)
