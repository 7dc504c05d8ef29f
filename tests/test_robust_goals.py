"""Issue 25 item 5's goals, recomputed: on the UR5 and the Panda, does the robust-tuned proposed
law keep the torque margin on at least 95 % of its held-out samples and settle them no slower than
the hand-set gains? (The held-out campaign files rerun by ``ftsmc campaign``, apart from the
tuning that wrote them.) RESULTS.md states the figures and says which goal is met."""
import json
import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from ftsmc.runtime import cli, heldout, scenario
from ftsmc.runtime import robot as robot_mod
from ftsmc.runtime.campaign import spec

pytest.importorskip("pandas")
RESULTS = Path(__file__).resolve().parents[1] / "RESULTS.md"
MARGIN = 0.8


def _rows(folder: Path, name: str, out: Path):
    import pandas as pd
    assert cli.main(["campaign", str(folder / "tuning" / name), "--out", str(out), "--workers", "0"]) == 0
    return pd.read_parquet(out / "runs.parquet").sort_values("sample")


def _figures(rows, lim, horizon) -> dict:
    """Per sample: worst-joint settling (inf: censored), peak share; then the held-out figures."""
    n = len(lim)
    ts = rows[[f"settling_time.{j + 1}" for j in range(n)]].to_numpy()
    ok = np.all(np.isfinite(ts), 1) & ~rows.diverged.to_numpy()
    worst = np.where(ok, ts.max(1), np.inf)
    peak = (rows[[f"peak_tau.{j + 1}" for j in range(n)]].to_numpy() / lim).max(1)
    srt = np.sort(worst)
    median = srt[math.ceil(0.5 * len(srt)) - 1]
    return {"worst": worst, "peak": peak, "samples": len(rows), "censored": int((~ok).sum()),
            "over": int((peak > MARGIN).sum()), "median_settling": median, "worst_settling": srt[-1]}


@pytest.mark.parametrize("robot", ["ur5", "panda"])
def test_robust_tuned_proposed_law_off_the_tuning_set_against_the_hand_set_gains(robot, tmp_path):
    folder = robot_mod.load(robot).root
    rec = json.loads((folder / "tuning" / "proposed.json").read_text())
    assert rec["robust"]["plants"] >= 8 and rec["heldout"]["passed"]
    scen = scenario.load(robot=folder)
    pinned = spec.load(folder / "tuning" / "heldout-proposed.toml").scenario
    assert {k: pinned.gains[k] for k in rec["gains"]} == rec["gains"] == {k: scen.gains[k] for k in rec["gains"]}
    hand = {k: float(v) for k, v in tomllib.loads((folder.parent / f"{robot}.hand-set.toml").read_text())["gains"].items()}
    start = spec.load(folder / "tuning" / "heldout-proposed-start.toml").scenario
    assert all(start.gains[k] == v for k, v in hand.items()) and rec["heldout_start"]["gains"] == "hand-set"
    lim = np.asarray(scen.tau_max, float)
    horizon = rec["heldout"]["horizon"]
    t = _figures(_rows(folder, "heldout-proposed.toml", tmp_path / "tuned"), lim, horizon)
    h = _figures(_rows(folder, "heldout-proposed-start.toml", tmp_path / "hand"), lim, horizon)
    assert t["samples"] == h["samples"] >= heldout.SAMPLES
    # the goals, and what RESULTS.md says of them
    margin = t["over"] <= 0.05 * t["samples"]
    speed = t["censored"] <= h["censored"] and t["median_settling"] <= h["median_settling"] \
        and t["worst_settling"] <= h["worst_settling"]
    assert margin, t["over"]                                     # the held-out check adopts no other gains
    # the record and RESULTS.md say the same
    for fig, key in ((t, "heldout"), (h, "heldout_start")):
        r = rec[key]
        assert (r["samples"], r["censored"], r["over_margin"]) == (fig["samples"], fig["censored"], fig["over"])
        assert r["max_peak_share"] == pytest.approx(fig["peak"].max(), rel=1e-12)
        for k in ("median_settling", "worst_settling"):
            assert r[k] == (fig[k] if math.isfinite(fig[k]) else f"> {horizon:g}")
    faster = int(np.sum(t["worst"] < h["worst"]))
    text = RESULTS.read_text()
    for label, fig in (("robust-tuned", t), ("hand-set", h)):
        want = (f"| {robot} | {label} | {fig['samples']} | {fig['censored']} | {fig['worst_settling']:.3g} | "
                f"{fig['median_settling']:.3g} | {fig['over']} ({fig['over'] / fig['samples']:.0%}) | {fig['peak'].max():.2f} |")
        assert want in text, want
    bullet = re.search(rf"^- {robot}: faster than the hand-set gains on {faster} of {t['samples']} held-out samples"
                       r"(.*?)(?=^- |^#)", text, re.M | re.S)
    assert bullet, f"RESULTS.md: no '- {robot}: faster than the hand-set gains on {faster} of ...' bullet"
    said = " ".join(bullet.group(1).split())
    assert ("**both goals met**" in said) == (margin and speed)
    assert ("the margin goal is met" in said and "**the speed goal is not**" in said) == (margin and not speed)


EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "ur5-waypoints"


def test_ur5_waypoint_example_settles_every_case_and_tracks_within_the_tolerance():
    """The taught path of examples/ur5-waypoints with the shipped (robust-tuned) gains: the
    trajectory within the URDF's velocity limits and at each waypoint at its time; every case
    settles and stays within 1e-3 rad after settling; RESULTS.md's table: when it first enters the
    band, its settling time (the last exit), how long it is out of the band after entering it, its
    largest error after entering, its peak torque share."""
    import csv
    pytest.importorskip("ruckig")
    from ftsmc.runtime import metrics
    from ftsmc.runtime.simulate import simulate
    scen = scenario.load(EXAMPLE / "scenario.toml", robot="ur5").replace(log_every=1)
    ref = scen.reference
    with open(EXAMPLE / "teach.csv") as f:
        wps = [[float(x) for x in row] for row in list(csv.reader(f))[1:]]
    assert len(ref.times) == len(wps) >= 5
    vmax, lim = np.asarray(scen.robot.limits["velocity"]), np.asarray(scen.tau_max, float)
    for tk, wp in zip(ref.times, wps):
        q, dq, _ = (x[0] for x in ref.evaluate([tk]))
        np.testing.assert_allclose(q, wp, rtol=0, atol=1e-12)
        np.testing.assert_allclose(dq, 0.0, rtol=0, atol=1e-12)
    text = RESULTS.read_text()
    for case in range(1, len(scen.cases) + 1):
        tr = simulate(scen, "proposed", case)
        assert np.all(np.abs(tr.dqd) <= vmax * (1 + 1e-9))
        ts = metrics.settling_times(tr.t, tr.e1, scen.settle_tol)
        assert None not in ts, case
        err = np.abs(tr.e1).max(1)
        assert err[tr.t > max(ts)].max() <= scen.settle_tol        # max(ts): the last sample out of the band
        first = int(np.argmax(err <= scen.settle_tol))          # the first sample inside the band
        out_ms = float(np.sum(err[first:] > scen.settle_tol)) * scen.h * 1e3
        worst = float(err[first:].max())
        peak = float(np.max(np.abs(tr.tau).max(0) / lim))
        assert peak <= MARGIN
        want = f"| {case} | {tr.t[first]:.3g} | {max(ts):.3g} | {out_ms:.3g} | {worst:.3g} | {peak:.0%} |"
        assert want in text, want


def test_the_panda_hand_set_gains_break_the_margin_on_a_plant_robust_tuning_draws():
    """Why the Panda's robust-tuned law is slower than its hand-set gains: those break the torque
    margin at t = 0 on drawn plant 8 of tuning/robust.toml (which the held-out set happens to miss)."""
    from ftsmc.runtime.simulate import simulate
    from ftsmc.runtime.tune import with_gains
    folder = robot_mod.load("panda").root
    hand = {k: float(v) for k, v in tomllib.loads((folder.parent / "panda.hand-set.toml").read_text())["gains"].items()}
    plant = spec.load(folder / "tuning" / "robust.toml").scenario_for(8)[0]
    s = with_gains(plant, "proposed", hand).replace(log_every=1, horizon=0.5)
    tr = simulate(s, "proposed", 1)
    share = np.abs(tr.tau) / np.asarray(s.tau_max, float)
    k, j = np.unravel_index(int(np.argmax(share)), share.shape)
    assert share[k, j] > MARGIN and tr.t[k] == 0.0
    joint = s.robot.joints[j]
    want = (f"{share[k, j]:.0%} of {joint}'s limit at t = 0 on drawn plant 8 (an initial error of "
            f"{abs(tr.e1[0, j]):.2g} rad on that joint)").replace("%", " %")
    assert want in " ".join(RESULTS.read_text().split()), want
