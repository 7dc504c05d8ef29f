"""``ftsmc tune`` (SPEC §11): a controller's gains chosen by closed loops, with Optuna.

Objectives, over the scenario's five cases: the worst settling time (1e-3 rad; a case that does not
settle counts as twice the horizon) and the chattering (high-pass RMS of tau, as a share of each
joint's limit). Constraints (Optuna's ``constraints_func``, feasible when <= 0): the manifest's gain
conditions, peak |tau_i| <= 0.8 tau_max,i, every case settling before the horizon. The sampler is
Optuna's multi-objective TPE, seeded; trials are asked in fixed batches and told in the order they
were asked, so a study depends on its seed alone, not on how many workers evaluated it. The study
lives in a journal file (resumable: a rerun continues it). Trials run as closed loops on the
campaign executor's Dask cluster (runtime.campaign.execute). The chosen point is the fastest of
the feasible front, checked again over the full horizon.

Robust tuning (``extra``: N one-case scenarios of drawn plants, runtime.heldout's draws with the
tuning's own seed): each trial is scored over the five cases and the N plants; the objective is
the worst case (the largest settling time over all of them), the torque margin holds on every one,
and the chattering is a constraint too: at most :data:`CHATTER_FACTOR` times that of the start
gains over the same set. The margin holds with :data:`HEADROOM` on the tuning samples (peak |tau_i|
<= 0.8 x 0.8 tau_max,i): a search that puts the worst of N samples at the margin itself leaves a
fresh sample over it with probability about 1/(N + 1) or more after the search's selection (the
UR5, N = 12, 96 trials without headroom: 4 of 38 fresh samples over the margin), and the held-out
check allows 5 %.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import files, metrics
from .problem import CONTROLLER_IDS, SimulationError, check_conditions, controller_gains
from .scenario import Scenario, parse
from .scenario_rules import as_written
from .simulate import simulate

INSTALL = "tuning needs Optuna: pip install 'ftsmc[tune]'"
TORQUE_MARGIN = 0.8          # peak |tau_i| <= TORQUE_MARGIN tau_max,i
TRIAL_HORIZON = 5.0          # s: trials run this long (settling ~1 s); the chosen point is checked over the full horizon
BATCH = 8                    # trials asked at once (fixed: the study must not depend on the workers)
OBSERVER = ("k1", "k2", "k4", "k5")      # scaled together by "k_obs" (the FTDO's ratios are kept)
CHATTER_FACTOR = 2.0         # robust tuning: chattering <= this x the start gains' over the same set
HEADROOM = 0.8               # robust tuning: peak <= HEADROOM x the margin on every tuning sample (see below)

# Searched parameters per controller: name -> (low, high); log-uniform. Every gain acts on the
# commanded acceleration u (tau = N0 u + ...), so the ranges do not depend on the robot's size.
_REACH = {"kap1": (1.0, 100.0), "kap2": (0.5, 50.0)}
_SURF = {"lam1": (0.2, 5.0), "lam2": (0.05, 1.0)}
SPACE = {
    "proposed": {**_SURF, **_REACH, "k3": (5.0, 200.0), "rho": (5.0, 1000.0), "k_obs": (0.25, 4.0)},
    "ftdo": {**_SURF, **_REACH, "k3": (5.0, 500.0), "k_obs": (0.25, 4.0)},
    "sto": {**_SURF, **_REACH, "k3": (5.0, 500.0), "k1": (5.0, 100.0)},
    "ndo": {**_SURF, **_REACH, "L": (10.0, 2000.0)},
    "nftsmc": {"d1": (0.2, 5.0), "d2": (0.05, 1.0), "ks": (1.0, 300.0), "kw": (0.05, 100.0)},
    "ftntsmc": {"beta": (0.5, 50.0), **_REACH, "kw": (0.05, 100.0)},
    "ntsmc": {"beta": (0.5, 50.0), "kw": (0.05, 100.0)},
}
# The sign laws' ranges reach down to kw = 0.05 and up to ks = 300, beta = 50 (issue 25: on the
# Panda and the xArm 7 the narrower ranges found no feasible point; runtime.switching says why).


class TuneError(ValueError):
    """Bad tuning input (one line, naming the option)."""


def require_optuna():
    try:
        import optuna
    except ImportError:
        raise TuneError(INSTALL) from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


def gains_of(scen: Scenario, cid: str, params: dict, base: dict | None = None) -> dict[str, float]:
    """The gains a trial's parameters set (``rho``: rho0 and rho1; ``k_obs``: k1, k2, k4, k5 times
    the factor, from ``base``: the observer gains its study began from; default the scenario's)."""
    base = base or scen.controller_values(cid)
    out = {}
    for name, v in params.items():
        if name == "rho":
            out.update(rho0=v, rho1=v)
        elif name == "k_obs":
            out.update({k: base[k] * v for k in OBSERVER})
        else:
            out[name] = v
    return out


def with_gains(scen: Scenario, cid: str, gains: dict) -> Scenario:
    """``scen`` with ``gains`` in [gains] (proposed) or [controllers.cid] (the others)."""
    raw = {k: v for k, v in scen.raw.items()}
    if cid == "proposed":
        raw["gains"] = {**raw["gains"], **gains}
    else:
        raw["controllers"] = {**raw.get("controllers", {}), cid: {**raw.get("controllers", {}).get(cid, {}), **gains}}
    return parse(raw, scen.robot)


def evaluate(scen: Scenario, cid: str, gains: dict, horizon: float | None = None, extra: tuple = ()) -> dict:
    """The closed loops of one trial: objectives and constraints (see the module docstring), over
    the scenario's cases then the one case of each scenario of ``extra`` (robust tuning). Stops at
    the first run that diverges or does not settle (the trial is infeasible either way)."""
    s = with_gains(scen, cid, gains)
    s = s.replace(log_every=1, horizon=horizon or s.horizon)
    runs = [(s, case) for case in range(1, len(s.cases) + 1)]
    runs += [(with_gains(x, cid, gains).replace(log_every=1, horizon=s.horizon), 1) for x in extra]
    try:
        check_conditions(s.robot.function(f"{cid}_step"), s.controller_values(cid))
        conditions = 0.0
    except ValueError:
        conditions = 1.0
    lim = np.asarray(s.tau_max, float)
    out = {"settling": 0.0, "chatter": 0.0, "peak_ratio": 0.0, "unsettled": 0, "conditions": conditions,
           "cases": 0, "per_case": []}
    if conditions > 0:
        out.update(settling=2 * s.horizon, unsettled=len(runs))
        return out
    for k, (si, case) in enumerate(runs, 1):
        try:
            traj = simulate(si, cid, case)
        except SimulationError:
            out.update(settling=2 * s.horizon, unsettled=len(runs) - k + 1, diverged=True)
            return out
        m = metrics.compute(traj, s.settle_tol, controller_gains(si, cid), lim)
        out["cases"] = k
        peak = np.asarray(m["peak_tau"], float)
        finite = np.isfinite(lim)
        out["peak_ratio"] = max(out["peak_ratio"], float(np.max(peak[finite] / (TORQUE_MARGIN * lim[finite]), initial=0.0)))
        scale = np.where(finite, lim, np.maximum(peak, 1e-9))
        out["chatter"] = max(out["chatter"], float(np.max(np.asarray(m["chattering_hp"], float) / scale)))
        if None in m["settling_time"]:
            out.update(settling=2 * s.horizon, unsettled=len(runs) - k + 1)
            return out
        out["settling"] = max(out["settling"], max(m["settling_time"]))
        out["per_case"].append(max(m["settling_time"]))
    return out


CONSTRAINTS = ("gain_conditions", "torque_margin", "unsettled_cases")


def constraints(result: dict) -> list[float]:
    """Optuna constraints, in CONSTRAINTS order (feasible when every value is <= 0); robust
    tuning adds the chattering's (``chatter_limit`` in the result)."""
    out = [result["conditions"], result["peak_ratio"] / result.get("headroom", 1.0) - 1.0, float(result["unsettled"])]
    if "chatter_limit" in result:
        out.append(result["chatter"] / result["chatter_limit"] - 1.0)
    return out


def feasible(result: dict) -> bool:
    return all(c <= 0 for c in constraints(result))


@dataclass
class Outcome:
    """What a tuning chose: the gains, their trial's result, the full-horizon check, the study size."""

    controller: str
    gains: dict
    result: dict
    check: dict
    trials: int
    feasible_trials: int
    front: list
    start: dict          # the gains the study began from (the scenario's then) checked over the full horizon
    robust: dict = field(default_factory=dict)     # robust tuning: what each trial was scored over
    start_gains: dict = field(default_factory=dict)   # those gains (each searched one), from the journal

    def comment(self) -> str:
        r = self.check
        return (f"tuned over {self.trials} trials ({self.feasible_trials} feasible): worst settling "
                f"{r['settling']:.3g} s, peak {r['peak_ratio'] * TORQUE_MARGIN:.0%} of the limit")


def _study(optuna, path: Path, cid: str, seed: int):
    storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(path)))
    sampler = optuna.samplers.TPESampler(seed=seed, constant_liar=True, multivariate=True,   # constraints:
                                         n_startup_trials=BATCH)                         # Trial.set_constraint
    return optuna.create_study(study_name=cid, storage=storage, sampler=sampler, load_if_exists=True,
                               directions=["minimize", "minimize"])


def _open_study(optuna, path: Path, cid: str, seed: int, space: dict):
    """The study of ``path``, trials killed mid-run failed (asked again); a journal Optuna cannot
    read (garbage, truncated, another study's) is one line naming it."""
    bad = lambda why: TuneError(f"{path}: not a readable tuning journal of {cid} ({why}); remove it to "  # noqa: E731
                                "tune this controller afresh")
    if path.is_file():
        try:
            lines = path.read_bytes().split(b"\n")
            for line in lines[:-1]:
                json.loads(line)
        except ValueError as e:                          # JSON and UnicodeDecodeError
            raise bad(type(e).__name__) from None
        if lines[-1]:
            raise bad("its last line is cut short: a tune killed while writing it")
    try:
        study = _study(optuna, path, cid, seed)
        trials = study.get_trials(deepcopy=False)
        for t in trials:
            if t.state == optuna.trial.TrialState.RUNNING:
                study.tell(t.number, state=optuna.trial.TrialState.FAIL)    # killed mid-trial: asked again
            elif t.state == optuna.trial.TrialState.COMPLETE:
                assert set(t.params) == set(space) and isinstance(t.user_attrs.get("result"), dict)
    except Exception as e:                              # optuna raises many kinds on a bad journal
        if isinstance(e, (KeyboardInterrupt, MemoryError)):
            raise
        raise bad(type(e).__name__) from None
    return study


def _suggest(trial, space: dict) -> dict:
    return {k: trial.suggest_float(k, lo, hi, log=True) for k, (lo, hi) in space.items()}


# The second start point: the scenario's gains with these factors, per controller (what
# hand-tuning the shipped robots found: a faster reaching law, an AFTDO adaptation fast enough for
# friction reversals, larger fixed observer and switching gains).
BOLD = {"proposed": {"kap1": 2.5, "rho": 10.0}, "ftdo": {"kap1": 2.5, "k3": 3.3}, "sto": {"kap1": 2.5, "k3": 3.3},
        "ndo": {"kap1": 2.5, "L": 3.0}, "nftsmc": {"kw": 1.7}, "ftntsmc": {"kap1": 2.5, "kw": 1.7}, "ntsmc": {"kw": 1.7}}


def _params_now(scen: Scenario, cid: str) -> dict[str, float]:
    """The search's parameters that give the scenario's own gains (k_obs = 1: the scenario's observer)."""
    v = scen.controller_values(cid)
    return {k: v["rho0"] if k == "rho" else (1.0 if k == "k_obs" else v[k]) for k in SPACE[cid]}


def current_gains(scen: Scenario, cid: str) -> dict[str, float]:
    """The scenario's values of every gain the search sets for ``cid`` (what a trial replaces)."""
    return gains_of(scen, cid, _params_now(scen, cid))


def _start_gains(study, path: Path, scen: Scenario, cid: str) -> dict[str, float]:
    """The gains the study began from (the scenario's then), kept in its journal: the start it is
    compared with, its chattering bound, and k_obs's reference. A resumed study must not take the
    gains it already put into the scenario for its start."""
    saved = study.user_attrs.get("start_gains")
    if saved is None:
        if study.trials:
            raise TuneError(f"{path}: a journal of {cid} without its start gains (made before ftsmc kept them); "
                            "remove it to tune this controller afresh")
        saved = current_gains(scen, cid)
        study.set_user_attr("start_gains", saved)
    return dict(saved)


def starts(scen: Scenario, cid: str, space: dict, hand: dict | None = None) -> list[dict]:
    """The first trials: the scenario's current gains, and the same with :data:`BOLD`'s factors
    (clipped into the space); with ``hand`` (gains by name), those too, third."""
    v = scen.controller_values(cid)
    now = _params_now(scen, cid)
    bold = {k: x * BOLD[cid].get(k, 1.0) for k, x in now.items()}
    points = [now, bold]
    if hand:
        h = {**v, **hand}
        points.append({k: h["rho0"] if k == "rho" else (h["k1"] / v["k1"] if k == "k_obs" else h[k]) for k in space})
    return [{k: float(min(max(x, space[k][0]), space[k][1])) for k, x in p.items()} for p in points]


def run(scen: Scenario, cid: str, folder: Path, trials: int = 40, seed: int = 0, evaluator=None,
        progress=None, extra: tuple = (), hand: dict | None = None) -> Outcome:
    """Tune ``cid`` on ``scen``: a study of ``trials`` trials in ``folder/<cid>.journal`` (a rerun
    continues it up to ``trials``), each over min(horizon, TRIAL_HORIZON), then the fastest feasible
    point of the front, checked over the full horizon. ``evaluator(list of (cid, gains, horizon))
    -> list of results`` runs a batch (default: in this process; with ``extra``, the evaluator
    must score over the same drawn plants). ``extra``: robust tuning (module docstring), a study of
    its own (``<cid>-robust<N>.journal``). ``hand``: hand-set gains, a third start point."""
    optuna = require_optuna()
    if cid not in SPACE:
        raise TuneError(f"--controller must be one of {', '.join(SPACE)} or all (got {cid!r})")
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise TuneError(f"--trials must be an integer >= 1 (got {trials!r})")
    space = SPACE[cid]
    folder.mkdir(parents=True, exist_ok=True)
    name = f"{cid}-robust{len(extra)}" if extra else cid
    study = _open_study(optuna, folder / f"{name}.journal", cid, seed, space)
    begun = _start_gains(study, folder / f"{name}.journal", scen, cid)
    base = {k: begun[k] for k in OBSERVER if k in begun} or None
    done = lambda: len(study.get_trials(deepcopy=False, states=[optuna.trial.TrialState.COMPLETE]))   # noqa: E731
    if not study.trials:
        for p in starts(scen, cid, space, hand):
            study.enqueue_trial(p)
    evaluator = evaluator or (lambda batch: [evaluate(scen, *job, extra=extra) for job in batch])
    horizon = min(scen.horizon, TRIAL_HORIZON)
    limit = _chatter_limit(evaluate(scen, cid, begun, horizon, extra)) if extra else None
    while done() < trials:
        asked = [study.ask() for _ in range(min(BATCH, trials - done()))]
        params = [_suggest(t, space) for t in asked]
        results = evaluator([(cid, gains_of(scen, cid, p, base), horizon) for p in params])
        for t, r in zip(asked, results):                                  # in the order asked
            if limit is not None:
                r.update(chatter_limit=limit, headroom=HEADROOM)
            for name, value in zip(CONSTRAINTS + ("chattering",), constraints(r)):
                t.set_constraint(name, value)
            t.set_user_attr("result", r)
            study.tell(t, [r["settling"], r["chatter"]])
        if progress:
            progress(done(), trials)
    complete = study.get_trials(deepcopy=False, states=[optuna.trial.TrialState.COMPLETE])
    ok = sorted((t for t in complete if feasible(t.user_attrs["result"])), key=lambda t: t.values[0])
    front = [{"settling": t.values[0], "chatter": t.values[1], "feasible": feasible(t.user_attrs["result"]),
              "params": t.params} for t in complete]
    start = evaluate(scen, cid, begun, None, extra)
    for t in ok:                                   # the fastest feasible point that holds over the horizon
        gains = {k: as_written(v) for k, v in gains_of(scen, cid, t.params, base).items()}   # as scenario.toml keeps them
        check = evaluate(scen, cid, gains, None, extra)
        if extra:
            check.update(chatter_limit=_chatter_limit(start), headroom=HEADROOM)
        if feasible(check):
            robust = {"plants": len(extra), "objective": "worst case: the largest settling time over the cases and "
                      "the drawn plants", "chatter_factor": CHATTER_FACTOR, "chatter_limit": check["chatter_limit"],
                      "headroom": HEADROOM,
                      "pruning": "none"} if extra else {}
            return Outcome(cid, gains, t.user_attrs["result"], check, len(complete), len(ok), front, start, robust, begun)
    raise TuneError(_infeasible(cid, [t.user_attrs["result"] for t in complete], len(extra)))


def _infeasible(cid: str, results: list[dict], plants: int) -> str:
    """Why no trial is feasible, in numbers: the least peak of the trials that settle every run, and
    how many of those that keep the torque bound leave a run unsettled."""
    where = "the scenario's cases" + (f" and {plants} drawn plants" if plants else "")
    bound = f"peak <= {TORQUE_MARGIN:.0%} of each torque limit" + (
        f" ({HEADROOM * TORQUE_MARGIN:.0%} on the drawn plants), chattering <= {CHATTER_FACTOR:g} x the start gains'"
        if plants else "")
    settled = [r for r in results if r["unsettled"] == 0]
    within = [r for r in results if r["peak_ratio"] <= r.get("headroom", 1.0)]
    a = (f"the {len(settled)} that settle every run peak at {min(r['peak_ratio'] for r in settled) * TORQUE_MARGIN:.0%} "
         "of a limit or more" if settled else "none settles every run")
    stuck = sum(1 for r in within if r["unsettled"] > 0)
    b = (f"{stuck} of the {len(within)} within the torque bound leave a run unsettled" if within
         else "none keeps the torque bound")
    return (f"tune {cid}: none of {len(results)} trials is feasible over {where} (every run settled, {bound}): "
            f"{a}; {b}; raise --trials, or the limits (limits.tau_max)")


def _chatter_limit(start: dict) -> float:
    """Robust tuning's chattering bound: CHATTER_FACTOR x the start gains' (inf when they measured none)."""
    return CHATTER_FACTOR * start["chatter"] if start["chatter"] > 0 else float("inf")


def dask_evaluator(scen: Scenario, client, extra: tuple = ()):
    """A batch evaluator on a Dask client: one task per trial, results in the order given."""
    shared = client.scatter(scen, broadcast=True)
    shared_extra = client.scatter(extra, broadcast=True) if extra else ()

    def evaluator(batch):
        futures = [client.submit(evaluate, shared, c, g, hz, shared_extra, pure=False) for c, g, hz in batch]
        return client.gather(futures)
    return evaluator


def front_figure(outcomes: list[Outcome], path: Path) -> None:
    """Settling time against chattering of every trial, per controller; the chosen points marked."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7.5, 4.8), dpi=110)
    for k, o in enumerate(outcomes):
        color = f"C{k}"
        pts = np.array([[p["chatter"], p["settling"]] for p in o.front if p["feasible"]])
        bad = np.array([[p["chatter"], p["settling"]] for p in o.front if not p["feasible"]])
        if len(bad):
            ax.scatter(bad[:, 0], bad[:, 1], s=10, marker="x", color=color, alpha=0.35)
        if len(pts):
            ax.scatter(pts[:, 0], pts[:, 1], s=16, color=color, label=f"{o.controller} (feasible)")
        ax.scatter([o.result["chatter"]], [o.result["settling"]], s=120, marker="*", color=color,
                   edgecolor="black", zorder=5, label=f"{o.controller} (chosen)")
    chat = [p["chatter"] for o in outcomes for p in o.front]
    ax.set_xscale("log" if chat and min(chat) > 0 else "linear")
    ax.set_yscale("log")
    ax.set_xlabel("chattering: high-pass RMS of tau / tau_max (max over joints and cases)")
    ax.set_ylabel("worst settling time over the cases (s;\n2 x the trial's horizon: a case did not settle)")
    ax.set_title("ftsmc tune: trials (x infeasible, dots feasible, star chosen)")
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    import io
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    files.write_atomic(path, buf.getvalue())


def record(o: Outcome) -> dict:
    """The JSON record of one controller's tuning."""
    return {"controller": o.controller, "gains": o.gains, "trial": o.result, "check": o.check,
            "trials": o.trials, "feasible_trials": o.feasible_trials, "start": o.start,
            **({"robust": o.robust} if o.robust else {})}


def load_record(folder: Path, cid: str) -> dict | None:
    p = folder / f"{cid}.json"
    return json.loads(p.read_text()) if p.is_file() else None


ALL = CONTROLLER_IDS
__all__ = ["SPACE", "run", "evaluate", "Outcome", "TuneError", "front_figure", "record", "dask_evaluator", "ALL"]
