"""Tuning a robot folder (``ftsmc tune``, and ``ftsmc new`` after it has made the folder): every
controller of SPEC §6 with the same budget (runtime.tune; ``--robust N``: over N drawn plants too),
each tuning checked on a held-out Monte-Carlo set (runtime.heldout), the records, the scenario and
the report written into the folder and recorded in its marker (:mod:`.folder`'s rules: nothing ftsmc
did not write is overwritten).
"""
from __future__ import annotations

import json
import time
from pathlib import Path

from . import folder as _folder
from .folder import (DEFAULT_TRIALS, SCENARIO, TUNING, MARKER, FolderError, _check_budget, _check_ours, _own,
                     _write_marker, read_marker, tuned_records)

WORLD_KEYS = ("sensing.", "actuator.", "plant.substeps")    # what ftsmc tune --set may change


def tune_folder(folder, controller: str = "all", trials: int = DEFAULT_TRIALS, workers: int | None = None,
                scheduler: str | None = None, seed: int = 0, say=print, overrides=(), robust: int = 0,
                heldout_horizon: float | None = None) -> list:
    """Tune ``controller`` (or all of SPEC §6) of the robot folder; writes tuning/ and the scenario,
    each file recorded in the marker as it is written; the folder is locked meanwhile.
    ``overrides``: ``sensing.*``, ``actuator.*``, ``plant.substeps`` (SPEC §13) for the closed loops
    of the tuning, its robust plants and its held-out check (not written into the scenario; each
    record says which sensing it assumed). ``robust`` N > 0: every trial scored over the cases and
    N drawn plants (runtime.tune). After each controller, the held-out check (runtime.heldout):
    gains that fail it are recorded but not adopted, and the call fails once all are done;
    ``heldout_horizon``: its runs' length, s (default: the scenario's horizon, at most heldout.HORIZON)."""
    from ftsmc.runtime import files, heldout, robot as robot_mod, scenario, tune
    folder = Path(folder)
    marker = read_marker(folder)
    if marker is None:
        raise FolderError(f"--robot {folder}: not a robot folder made by ftsmc new (no {MARKER})")
    if not isinstance(controller, str):
        raise FolderError(f"--controller must be a controller id or all (got {controller!r})")
    ids = list(tune.ALL) if controller == "all" else [controller]
    for cid in ids:
        if cid not in tune.SPACE:
            raise FolderError(f"--controller must be one of {', '.join(tune.SPACE)} or all (got {cid!r})")
    _check_budget(trials, workers, robust)
    tune.require_optuna()
    for item in overrides:
        if not item.partition("=")[0].strip().startswith(WORLD_KEYS):
            raise FolderError(f"tune --set takes sensing.*, actuator.* and plant.substeps (the drive the gains are "
                              f"tuned for; got {item!r}); hand-set other values with ftsmc new --set")
    owned = [f"{TUNING}/{c}.json" for c in ids] + [f"{TUNING}/heldout-{c}.toml" for c in ids] + \
        ([f"{TUNING}/robust.toml"] + [f"{TUNING}/heldout-{c}-start.toml" for c in ids] if robust else [])
    journals = {f"{TUNING}/{c}-robust{robust}.journal" if robust else f"{TUNING}/{c}.journal" for c in ids}
    with files.Lock(folder, "ftsmc new or tune"):
        marker = read_marker(folder)                     # as the holder of the lock sees it
        for rel in [SCENARIO, f"{TUNING}/report.md", f"{TUNING}/front.png"] + owned:
            _check_ours(folder, marker, rel)                 # before the long work
        tuned_records(folder, marker)
        robot = robot_mod.from_folder(folder)
        scen = scenario.load(robot=robot, overrides=overrides)
        _check_heldout_horizon(heldout_horizon, scen)
        marker["journals"] = sorted(set(marker.get("journals", [])) | journals)
        _write_marker(folder, marker)
        outcomes, failed = [], []
        extra = _robust_plants(folder, marker, scen, robust, seed, overrides)
        ex = _executor(scen, workers, scheduler, extra)
        with ex as evaluator:
            for cid in ids:
                t0 = time.perf_counter()
                try:
                    o = tune.run(scen, cid, folder / TUNING, trials, seed, evaluator,
                                 progress=lambda k, n, c=cid: say(f"tune {c}: {k}/{n} trials"), extra=extra,
                                 hand=_hand_gains(marker, cid) if robust else None)
                except tune.TuneError as e:
                    if controller != "all":
                        raise
                    say(f"warning: {e}; {cid} keeps its gains")          # the others are still tuned
                    continue
                say(f"tune {cid}: {o.comment()}; held-out check ...")
                held = _heldout(folder, marker, scen, cid, o.gains, seed, ex.client, overrides, heldout_horizon)
                rec = {**tune.record(o), "heldout": held, "comment": f"{o.comment()}; {heldout.describe(held)}",
                       "sensing": scen.world.describe()}
                if robust:                  # the gains it started from, on the same held-out samples
                    hand = _hand_gains(marker, cid)
                    rec["heldout_start"] = {**_heldout(folder, marker, scen, cid, {**o.start_gains, **hand}, seed,
                                                       ex.client, overrides, heldout_horizon, "-start"),
                                            "gains": "hand-set" if hand else "start"}
                rec["seconds"] = round(time.perf_counter() - t0, 1)
                _own(folder, marker, f"{TUNING}/{cid}.json", (json.dumps(rec, indent=1, sort_keys=True) + "\n").encode())
                outcomes.append(o)
                say(f"tune {cid}: {heldout.describe(held)}" + ("" if held["passed"] else " -- FAILED: gains not adopted"))
                if not held["passed"]:
                    failed.append(f"{cid}: {held['over_margin']} of {held['samples']} held-out samples "
                                  f"({held['over_margin_share']:.0%}) peak over {held['margin']:.0%} of a limit "
                                  f"(max {held['max_peak_share']:.3g}), {held['censored']} censored")
        tuned = tuned_records(folder, marker)
        _own(folder, marker, SCENARIO, _folder.scenario_text(robot, marker, tuned).encode())
        _report(folder, marker, robot, tuned, outcomes)
        _write_marker(folder, marker)
    if failed:
        raise FolderError(f"held-out check failed (more than {heldout.MAX_OVER_SHARE:.0%} of the samples break the "
                          f"torque margin; those gains are recorded in {folder / TUNING} but not adopted): " + "; ".join(failed))
    return outcomes


def _hand_gains(marker: dict, cid: str) -> dict:
    """The folder's hand-set gains of ``cid`` (robust tuning starts from them too)."""
    over = marker.get("overrides") or {}
    table = over.get("gains", {}) if cid == "proposed" else over.get("controllers", {}).get(cid, {})
    return {k: float(v) for k, v in table.items()}


def _robust_plants(folder: Path, marker: dict, scen, robust: int, seed: int, sets=()) -> tuple:
    """Robust tuning's N drawn plants (one-case scenarios), from tuning/robust.toml (written here;
    ``sets``: tune --set's sensing, which the plants run with too)."""
    if not robust:
        return ()
    from ftsmc.runtime import heldout
    from ftsmc.runtime.campaign import spec
    rel = f"{TUNING}/robust.toml"
    _own(folder, marker, rel, heldout.campaign_text(scen, "proposed", {}, seed, robust, robust=True,
                                                        sets=sets).encode())
    camp = spec.load(folder / rel)
    return tuple(camp.scenario_for(k)[0] for k in range(robust))


def _check_heldout_horizon(value, scen) -> None:
    import math
    if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value)
                              or not 0 < value <= scen.horizon):
        raise FolderError(f"--heldout-horizon must be a number of seconds in (0, {scen.horizon:g}] (the scenario's "
                          f"horizon; got {value!r})")


def _heldout(folder: Path, marker: dict, scen, cid: str, gains: dict, seed: int, client, sets=(), horizon=None,
             suffix: str = "") -> dict:
    """Write tuning/heldout-<cid><suffix>.toml (a campaign file) for ``gains`` (and tune --set's
    sensing) and run it."""
    from ftsmc.runtime import heldout, tune
    rel = f"{TUNING}/heldout-{cid}{suffix}.toml"
    _own(folder, marker, rel, heldout.campaign_text(scen, cid, gains, seed, sets=sets, horizon=horizon).encode())
    return heldout.run(folder / rel, cid, scen.tau_max, tune.TORQUE_MARGIN, client)


class _executor:
    """The campaign executor's Dask cluster for the trials (``workers`` 0: in this process)."""

    def __init__(self, scen, workers, scheduler, extra=()):
        self.scen, self.workers, self.scheduler, self.extra = scen, workers, scheduler, extra
        self.client = self.cluster = None

    def __enter__(self):
        from ftsmc.runtime import tune
        if self.workers == 0 and self.scheduler is None:
            return None
        from ftsmc.runtime.campaign import execute
        distributed = execute.require("distributed")
        if self.scheduler is not None:
            self.client = distributed.Client(self.scheduler)
        else:
            import os
            self.cluster = execute.local_cluster(self.workers or os.cpu_count() or 1)
            self.client = distributed.Client(self.cluster)
        return tune.dask_evaluator(self.scen, self.client, self.extra)

    def __exit__(self, *exc):
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        return False


def _report(folder: Path, marker: dict, robot, tuned: dict, outcomes: list) -> None:
    """tuning/report.md (every tuned controller, the settling-time bounds of the tuned proposed
    gains) and tuning/front.png."""
    from ftsmc.derive import bounds
    from ftsmc.runtime import heldout, scenario, tune
    scen = scenario.load(robot=robot)
    L = [f"# Tuning of {robot.name}", "", "SPEC §11: minimise the worst settling time (1e-3 rad) over the five cases "
         "and the chattering (high-pass RMS of tau / tau_max), subject to the gain conditions, peak |tau_i| <= "
         f"{tune.TORQUE_MARGIN} tau_max,i and every case settling; Optuna's TPE (seeded), the same number of "
         "trials for each controller; chosen: the fastest feasible point, checked over the full horizon.", "",
         "| controller | trials (feasible) | worst settling (s) | peak / limit | chattering | gains |",
         "|---|---:|---:|---:|---:|---|"]
    for cid, r in tuned.items():
        c = r["check"]
        L.append(f"| {cid} | {r['trials']} ({r['feasible_trials']}) | {c['settling']:.3g} | "
                 f"{c['peak_ratio'] * tune.TORQUE_MARGIN:.0%} | {c['chatter']:.3g} | "
                 + ", ".join(f"{k} = {v:.4g}" for k, v in sorted(r["gains"].items())) + " |")
    held = {c: r["heldout"] for c, r in tuned.items() if "heldout" in r}
    if held:
        fmt = lambda v: v if isinstance(v, str) else ("-" if v is None else f"{v:.3g}")      # noqa: E731
        L += ["", f"Held-out verification (runtime/heldout.py; `ftsmc campaign {TUNING}/heldout-<controller>.toml` "
              "reruns it): a Monte-Carlo set the search never saw (plant ratios, friction, disturbance, initial "
              f"errors up to the scenario's largest); the gains are adopted when at most "
              f"{heldout.MAX_OVER_SHARE:.0%} of its samples break the torque margin.", "",
              "| controller | seed | samples | censored | worst settling (s) | median settling (s) | over margin | "
              "max peak / limit | chattering median / max | adopted |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
        for cid, h in held.items():
            rows = [(cid, h, "yes" if h["passed"] else "no")]
            if "heldout_start" in tuned[cid]:           # robust tuning: the gains it started from, same samples
                s = tuned[cid]["heldout_start"]
                rows.append((f"{cid} ({s['gains']})", s, "-"))
            for label, x, ok in rows:
                L.append(f"| {label} | {x['seed']} | {x['samples']} | {x['censored']} | {fmt(x['worst_settling'])} | "
                         f"{fmt(x['median_settling'])} | {x['over_margin']} ({x['over_margin_share']:.0%}) | "
                         f"{fmt(x['max_peak_share'])} | {fmt(x['chattering_median'])} / {fmt(x['chattering_max'])} | {ok} |")
    drives = {cid: r["sensing"] for cid, r in tuned.items() if not r.get("sensing", {"ideal": True})["ideal"]}
    if drives:
        from ftsmc.runtime.sensing import text
        L += ["", "Tuned for a drive's sensing and actuation (SPEC §13, `ftsmc tune --set`; the scenario itself "
              "keeps exact sensing): " + "; ".join(f"{cid}: {text(d)}" for cid, d in drives.items()) + "."]
    untuned = [c for c in tune.ALL if c not in tuned]
    if untuned:
        L += ["", f"Not tuned (no feasible trial within the budget, or not asked): {', '.join(untuned)}."]
    L += ["", "Settling time per case (s, worst joint; '-': not settled) of the gains tuning started from (the "
          "scenario's, hand-set or the paper's) and of the chosen ones, over the full horizon:", "",
          "| controller | gains | " + " | ".join(f"case {k}" for k in range(1, len(scen.cases) + 1)) + " | peak / limit |",
          "|---|---|" + "---:|" * (len(scen.cases) + 1)]
    for cid, r in tuned.items():
        for label, c in (("start", r.get("start")), ("tuned", r["check"])):
            if c is None:
                continue
            per = c["per_case"][:len(scen.cases)]                 # robust tuning: the drawn plants follow
            cells = [f"{v:.3g}" for v in per] + ["-"] * (len(scen.cases) - len(per))
            L.append(f"| {cid} | {label} | " + " | ".join(cells) + f" | {c['peak_ratio'] * tune.TORQUE_MARGIN:.0%} |")
    gains, n = bounds.scenario_gains(scen)
    d = bounds.design(gains, n)
    L += ["", f"Settling-time bounds of the proposed gains (SPEC §4, `settling-time design --robot {folder}`; "
          f"reaching with rho_min = {d.reaching.rho_min:g}):",
          "", f"- reaching: T = {d.reach.T_classical:.4g} s (least {d.reach.T_least:.4g} s)",
          f"- sliding: T_s = {d.slide.Ts_closed:.4g} s (exact worst case {d.slide.Ts_exact:.4g} s)",
          f"- total (without the observer stage): {d.total_classical:.4g} s (least {d.total_least:.4g} s)"]
    if "proposed" in tuned:
        L.append(f"- observed worst settling of the tuned proposed law: {tuned['proposed']['check']['settling']:.4g} s")
    L.append("")
    _own(folder, marker, f"{TUNING}/report.md", "\n".join(L).encode())
    if outcomes:
        import tempfile
        with tempfile.TemporaryDirectory() as tmp:
            tune.front_figure(outcomes, Path(tmp) / "front.png")
            _own(folder, marker, f"{TUNING}/front.png", (Path(tmp) / "front.png").read_bytes())
