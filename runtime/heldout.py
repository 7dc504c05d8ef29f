"""Held-out verification of tuned gains (issue 25 item 3): after every tuning, a Monte-Carlo set
the search never saw, drawn as SPEC §10's campaigns draw (it is one: ``tuning/heldout-<cid>.toml``,
run by the campaign code, so ``ftsmc campaign`` of that file gives the same rows).

Per sample k (``SeedSequence([seed, k])``, seed = :data:`SEED_OFFSET` + the tuning's seed): every
body's inertia (a planar arm: every mass) times a ratio in :data:`RATIO`, friction (Coulomb and
viscous, every joint) times a factor in :data:`FRICTION`, the disturbance's amplitude and
frequencies times factors in :data:`DIST_AMP` and :data:`DIST_FREQ`, and an initial error of
random direction and size up to the largest of the scenario's cases (position and velocity, each
measured from the reference's start). Statistics: samples, censored (not settled by the horizon,
or diverged), worst and median settling time (Kaplan-Meier, SPEC §12), the share of samples whose
peak |tau_i| exceeds the torque margin on some joint (a diverged sample counts as over), the
largest peak share, chattering. The gains pass when at most :data:`MAX_OVER_SHARE` of the
samples break the margin.
"""
from __future__ import annotations

import math

import numpy as np

from .problem import reference_start
from .scenario import Scenario, parse_value

SAMPLES = 50                  # at least this many held-out samples
SEED_OFFSET = 1_000_000       # held-out seed = SEED_OFFSET + the tuning's seed
HORIZON = 6.0                 # s, at most (a run not settled by then is censored)
RATIO = (0.7, 1.3)
FRICTION = (0.7, 1.3)
DIST_AMP = (0.5, 1.5)
DIST_FREQ = (0.7, 1.3)
MAX_OVER_SHARE = 0.05


def largest_errors(scen: Scenario) -> tuple[float, float]:
    """The largest |q(0) - qd(0)| and |q'(0) - qd'(0)| (Euclidean, over the cases)."""
    qd, dqd, _ = reference_start(scen)
    c = max(float(np.linalg.norm(np.subtract(k.q0, qd))) for k in scen.cases)
    cv = max(float(np.linalg.norm(np.subtract(k.dq0, dqd))) for k in scen.cases)
    return c, cv


def draws(scen: Scenario) -> dict:
    """The [sample] table of the held-out set (SPEC §10 dimensions), in file order."""
    robot = scen.robot
    out = {}
    if robot.is_urdf:
        out.update({f"ratio.{b}": {"uniform": list(RATIO)} for b in robot.bodies()})
    else:
        out.update({f"ratio.m{j + 1}": {"uniform": list(RATIO)} for j in range(robot.n)})
    out["friction"] = {"uniform": list(FRICTION)}
    out["dist.amp"] = {"uniform": list(DIST_AMP)}
    out["dist.freq"] = {"uniform": list(DIST_FREQ)}
    c, cv = largest_errors(scen)
    out["c"] = {"uniform": [0.0, c]}
    if cv > 0:
        out["cv"] = {"uniform": [0.0, cv]}
    return out


def gain_paths(cid: str, gains: dict) -> dict:
    """[set] entries that put ``gains`` into the scenario for controller ``cid``."""
    table = "gains" if cid == "proposed" else f"controllers.{cid}"
    return {f"{table}.{k}": float(v) for k, v in sorted(gains.items())}


def campaign_text(scen: Scenario, cid: str, gains: dict, seed: int, samples: int = SAMPLES, robot: str = "..",
                  robust: bool = False, sets=(), horizon: float | None = None) -> str:
    """The held-out campaign file (``robot`` relative to the file: the robot folder); ``robust``:
    the plants robust tuning scores its trials on, the same draws with the tuning's own seed;
    ``sets``: ``key=value`` scenario changes the tuning ran with (``ftsmc tune --set``: the drive's
    sensing), into [set] so that every sample runs with them too; ``horizon``: the runs' length
    (default: the scenario's, at most :data:`HORIZON`)."""
    camp = {"name": "robust" if robust else f"heldout-{cid}", "robot": robot, "controllers": [cid],
            "seed": seed if robust else SEED_OFFSET + seed, "samples": samples, "chunk": 5}
    lines = ["# The plants robust tuning scored every trial on (runtime/tune.py), drawn as the held-out set",
             "# (runtime/heldout.py) with the tuning's own seed."] if robust else [
             "# Held-out verification of the tuned gains (runtime/heldout.py): a Monte-Carlo set the search never",
             "# saw. Rerun it with: ftsmc campaign <this file> --out DIR"]
    lines += [f"{k} = {_toml(v)}" for k, v in camp.items()]
    lines += ["", "[set]", f"horizon = {_toml(float(min(scen.horizon, HORIZON) if horizon is None else horizon))}"]
    lines += [f'"{k}" = {_toml(v)}' for k, v in gain_paths(cid, gains).items()]
    for item in sets:
        key, _, value = item.partition("=")
        lines.append(f"{_toml(key.strip())} = {_toml(parse_value(value.strip()))}")
    lines += ["", "[initial]", 'direction = "random"', 'velocity_direction = "random"', "", "[sample]"]
    lines += [f'"{k}" = {{{next(iter(v))} = {_toml(next(iter(v.values())))}}}' for k, v in draws(scen).items()]
    return "\n".join(lines) + "\n"


def _toml(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ("inf" if v > 0 else "-inf")
    return str(v)


def statistics(rows: list[dict], tau_max, horizon: float, margin: float) -> dict:
    """The held-out figures of ``rows`` (campaign rows of one controller, execute.run_one)."""
    from .verdicts import censored
    n = len(tau_max)
    lim = np.asarray(tau_max, float)
    settle, peak, chat = [], [], []
    for r in rows:
        ts = [r[f"settling_time.{j + 1}"] for j in range(n)]
        pk = np.array([r[f"peak_tau.{j + 1}"] for j in range(n)], float)
        hp = np.array([r[f"chattering_hp.{j + 1}"] for j in range(n)], float)
        bad = r["diverged"] or not all(math.isfinite(t) for t in ts)
        settle.append(math.nan if bad else max(ts))
        scale = np.where(np.isfinite(lim), lim, np.maximum(pk, 1e-9))
        peak.append(math.inf if r["diverged"] else float(np.max(pk / scale)))
        chat.append(math.nan if r["diverged"] else float(np.max(hp / scale)))
    peak, chat = np.array(peak), np.array(chat)
    summ = censored.summary(settle, horizon)
    over = int(np.sum(peak > margin))
    finite = chat[np.isfinite(chat)]
    return {"samples": len(rows), "censored": summ["censored"], "worst_settling": summ["max"],
            "median_settling": summ["median"], "over_margin": over, "over_margin_share": over / max(len(rows), 1),
            "max_peak_share": float(np.max(peak)) if len(peak) else None, "margin": margin,
            "chattering_median": float(np.median(finite)) if finite.size else None,
            "chattering_max": float(np.max(finite)) if finite.size else None, "horizon": horizon,
            "passed": over / max(len(rows), 1) <= MAX_OVER_SHARE}


def describe(s: dict) -> str:
    """One line of the held-out figures."""
    fmt = lambda v: v if isinstance(v, str) else ("-" if v is None else f"{v:.3g}")    # noqa: E731
    return (f"held-out {s['samples']} samples (seed {s.get('seed', '?')}): {s['censored']} censored, settling worst "
            f"{fmt(s['worst_settling'])} s, median {fmt(s['median_settling'])} s; peak over {s['margin']:.0%} of a limit in "
            f"{s['over_margin']} ({s['over_margin_share']:.0%}), max peak {fmt(s['max_peak_share'])} of a limit; "
            f"chattering median {fmt(s['chattering_median'])}, max {fmt(s['chattering_max'])}")


def run(campaign_file, cid: str, tau_max, margin: float, client=None) -> dict:
    """Run the held-out campaign file (serially, or on a Dask ``client``) and return its figures."""
    from .campaign import execute, spec
    camp = spec.load(campaign_file)
    tasks = [t for t in execute.chunks(camp)]
    if client is None:
        rows = [r for t in tasks for r in execute.run_chunk(camp, *t)]
    else:
        shared = client.scatter(camp, broadcast=True)
        futures = [client.submit(execute.run_chunk, shared, *t, pure=False) for t in tasks]
        rows = [r for part in client.gather(futures) for r in part]
    out = statistics(rows, tau_max, camp.scenario.horizon, margin)
    out["seed"] = camp.seed
    return out
