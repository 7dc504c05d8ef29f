"""Group 6 of ``ftsmc bench``: campaign throughput on dask.distributed (issue 11).

The same N runs (controller ``proposed``, default scenario, random initial states) three ways:
in-process (``campaign.execute.run_one`` in a plain loop: the C loop and the metrics, nothing
else), a campaign on a LocalCluster with one worker and with two (started and warmed by one run
per worker beforehand, as the in-process loop is; the time from submission to runs.parquet),
alternated five times, the best time of each kept. ``overhead`` = t(1 worker) / t(in-process) - 1: scheduling,
transfer, chunk files and the Parquet write. Then the built-in Monte-Carlo campaign with 1000
samples of one controller, cluster start included.
"""
from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path

from .harness import Modes, not_measured, say

CONTROLLER = "proposed"
REPEATS = 5


def _campaign_file(folder: Path, n: int, horizon: float) -> Path:
    f = folder / "bench.toml"
    f.write_text(f'name = "bench"\ncontrollers = ["{CONTROLLER}"]\nseed = 3\nsamples = {n}\nchunk = 8\n'
                 f'[set]\nhorizon = {horizon}\n[initial]\ndirection = "random"\n'
                 '[sample]\nc = {uniform = [0.1, 1.0]}\n')
    return f


def _warm(camp) -> None:
    """One chunk of one run on a worker: its imports and the compiled loop loaded before the clock starts."""
    from ..campaign import execute
    execute.run_chunk(camp, CONTROLLER, 0, 1)


def bench_campaign(modes: Modes) -> dict:
    """``{"runs_per_s": {"w1", "w2", "in_process"}, "overhead", "speedup_w2", "montecarlo_1000_s", ...}``."""
    try:
        import distributed
        import pandas  # noqa: F401
        import pyarrow  # noqa: F401
    except ImportError as e:
        return not_measured(f"needs the campaign extra ({e.name} missing: pip install 'ftsmc[campaign]')")
    from ..campaign import execute, spec
    n, horizon = (16, 2.0) if modes.quick else (128, 10.0)
    out = {"runs": n, "horizon_s": horizon}
    with tempfile.TemporaryDirectory(prefix="ftsmc-bench-campaign-") as tmp:
        tmp = Path(tmp)
        camp = spec.load(_campaign_file(tmp, n, horizon))
        execute.run_one(camp, CONTROLLER, 0)                 # compile / load outside the timings
        best = {"in": math.inf, 1: math.inf, 2: math.inf}
        reps = 2 if modes.quick else REPEATS
        for rep in range(reps):                              # alternated, best of each: a busy spell
            say(f"campaign: {n} runs of {horizon:g} s in process ({rep + 1}/{reps})")   # hits all modes alike
            t0 = time.perf_counter()
            for i in range(n):
                execute.run_one(camp, CONTROLLER, i)
            best["in"] = min(best["in"], time.perf_counter() - t0)
            for w in (1, 2):
                with execute.local_cluster(w) as cluster:
                    with distributed.Client(cluster) as client:    # as the in-process loop: imports and
                        client.run(_warm, camp)                    # the compiled loop loaded beforehand
                    say(f"campaign: {n} runs on {w} worker(s) ({rep + 1}/{reps})")
                    t0 = time.perf_counter()
                    execute.run(camp, tmp / f"w{w}-{rep}", scheduler=cluster.scheduler_address, progress=False)
                    best[w] = min(best[w], time.perf_counter() - t0)
        t_in, walls = best["in"], best
        out["repeats"] = reps
        out["runs_per_s"] = {"in_process": n / t_in, "w1": n / walls[1], "w2": n / walls[2]}
        out["overhead"] = walls[1] / t_in - 1.0
        out["speedup_w2"] = walls[1] / walls[2]
        mc_n = 100 if modes.quick else 1000
        say(f"campaign: montecarlo, {mc_n} samples of {CONTROLLER}, 2 workers (cluster start included)")
        mc = spec.load("montecarlo", samples=mc_n, controllers=[CONTROLLER])
        t0 = time.perf_counter()
        execute.run(mc, tmp / "mc", workers=2, progress=False)
        t_mc = time.perf_counter() - t0
        out["montecarlo_samples"] = mc_n
        out["montecarlo_s"] = t_mc
        out["montecarlo_1000_s"] = t_mc * 1000 / mc_n
        out["extrapolated"] = mc_n != 1000
    return out


def markdown(fig: dict) -> list[str]:
    """The BENCHMARKS.md section."""
    L = ["## 6. Campaigns on Dask (`ftsmc campaign`, issue 11)", ""]
    if "not_measured" in fig:
        return L + [f"Not measured: {fig['not_measured']}.", ""]
    r = fig["runs_per_s"]
    L += [f"{fig['runs']} runs of the `{CONTROLLER}` controller ({fig['horizon_s']:g} s horizon, h = 2e-4, "
          "metrics from the full-rate log, random initial states), chunks of 8 runs per task; the clusters are "
          "started, and each worker has done one run (imports, compiled loop loaded), before the clock starts; "
          f"the three ways alternate {fig['repeats']} times and each keeps its best time.", "",
          "| how | runs/s | vs in-process |", "|---|---:|---:|",
          f"| in-process loop (`campaign.execute.run_one`) | {r['in_process']:.2f} | 1 |",
          f"| campaign, 1 Dask worker | {r['w1']:.2f} | {r['w1'] / r['in_process']:.3f} |",
          f"| campaign, 2 Dask workers | {r['w2']:.2f} | {r['w2'] / r['in_process']:.3f} |", "",
          f"Overhead of 1 worker against the in-process loop: {fig['overhead']:+.1%}; 2-worker speed-up over "
          f"1 worker: {fig['speedup_w2']:.2f}x. Built-in `montecarlo` (6 s horizon) with {fig['montecarlo_samples']} "
          f"samples of one controller on 2 workers, cluster start included: {fig['montecarlo_s']:.1f} s"
          + (f" (extrapolated to 1000: {fig['montecarlo_1000_s']:.1f} s)" if fig["extrapolated"] else "") + ".", ""]
    return L
