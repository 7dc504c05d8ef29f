"""Running a campaign: chunks of samples per controller, serially or on dask.distributed.

A task is one chunk (``chunk`` consecutive samples of one controller), so each worker process loads
the compiled loop once and scheduling stays a small fraction of the work. Finished chunks are
written atomically to ``DIR/chunks/``; a rerun of the same campaign into the same folder keeps
them and runs only the rest. ``DIR/runs.parquet`` is assembled from the chunks at the end.
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

from .. import files, metrics, scenario as scenario_mod
from ..simulate import SimulationError, controller_gains, simulate
from .spec import Campaign, CampaignError

INSTALL = "pip install 'ftsmc[campaign]'"


def require(module: str):
    """Import an optional dependency of the campaign extra, or a one-line CampaignError."""
    import importlib
    try:
        return importlib.import_module(module)
    except ImportError:
        what = "Dask (dask.distributed)" if module.startswith(("dask", "distributed")) else module
        hint = "; --workers 0 runs serially without it" if what.startswith("Dask") else ""
        raise CampaignError(f"campaigns need {what}: {INSTALL}{hint}") from None


def run_one(camp: Campaign, controller: str, i: int) -> dict:
    """One row: run index, sample (draw) index, controller, inputs, resolved initial state, metrics per
    joint, divergence."""
    scen, inputs = camp.scenario_for(i)
    scen = scen.replace(log_every=1)
    n = camp.n_joints
    row = {"run": i, "sample": i % camp.samples, "controller": controller, **inputs}
    case = scen.cases[0]
    row.update({f"q0.{j + 1}": float(case.q0[j]) for j in range(n)})
    row.update({f"dq0.{j + 1}": float(case.dq0[j]) for j in range(n)})
    try:
        traj = simulate(scen, controller, 1)
        m = metrics.compute(traj, scen.settle_tol, controller_gains(scen, controller), list(scen.tau_max))
        row["diverged"] = False
        row["diverged_at"] = math.nan
    except SimulationError as e:
        m = {k: [None] * n for k in metrics.KEYS}
        row["diverged"] = True
        row["diverged_at"] = e.t
    for k in metrics.KEYS:
        for j, v in enumerate(m[k]):
            row[f"{k}.{j + 1}"] = math.nan if v is None else float(v)
    return row


def run_chunk(camp: Campaign, controller: str, start: int, stop: int) -> list[dict]:
    """Rows of samples start..stop-1 of one controller, as plain dicts (a worker needs no pandas:
    its import would cost a short campaign more than the scheduling)."""
    return [run_one(camp, controller, i) for i in range(start, stop)]


def chunks(camp: Campaign) -> list[tuple[str, int, int]]:
    """(controller, start, stop) of every task; fixed by the campaign alone (so resume works with
    any number of workers). Sample-major: an interrupted campaign has kept the same samples of
    every controller."""
    n, k = camp.n_runs, camp.chunk
    return [(c, a, min(a + k, n)) for a in range(0, n, k) for c in camp.controllers]


def _chunk_path(out: Path, task) -> Path:
    c, a, b = task
    return out / "chunks" / f"{c}-{a:07d}-{b:07d}.parquet"


def _write_parquet(df, path: Path) -> None:
    files.write_atomic(path, df.to_parquet(index=False))


def prepare(camp: Campaign, out: Path) -> None:
    """Create DIR, or check that it holds this campaign (resume) and nothing we did not write."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "chunks").mkdir(exist_ok=True)
    stamp = out / "campaign.json"
    if stamp.exists():
        try:
            old = json.loads(stamp.read_text()).get("fingerprint")
        except (json.JSONDecodeError, AttributeError):
            raise CampaignError(f"--out {out}: campaign.json is not ours; choose another folder") from None
        if old != camp.fingerprint():
            raise CampaignError(f"--out {out} holds a different campaign; choose another folder")
    elif (out / "runs.parquet").exists():
        raise CampaignError(f"--out {out} has a runs.parquet this campaign did not write; choose another folder")
    else:
        files.write_atomic(stamp, json.dumps({"name": camp.name, "fingerprint": camp.fingerprint()}, indent=1) + "\n")


def _prebuild(camp: Campaign) -> None:
    """Compile each controller's loop once here, so local workers only load it from the cache."""
    scen, _ = camp.scenario_for(0)
    for c in camp.controllers:
        simulate(scen.replace(horizon=scen.h * scenario_mod.MIN_STEPS), c, 1)


def run(camp: Campaign, out: Path, workers: int | None = None, scheduler: str | None = None,
        progress: bool = True):
    """Run every unfinished chunk; return the rows (DataFrame, controllers in campaign order, runs ascending).

    ``workers`` = 0 runs serially in this process; otherwise a LocalCluster with that many worker
    processes (default: one per core), or the existing cluster at ``scheduler``."""
    pd = require("pandas")
    require("pyarrow")
    from tqdm import tqdm
    out = Path(out)
    prepare(camp, out)
    todo = [t for t in chunks(camp) if not _chunk_path(out, t).exists()]
    total = camp.n_runs * len(camp.controllers)
    done = total - sum(b - a for _, a, b in todo)
    bar = tqdm(total=total, initial=done, desc=f"campaign {camp.name}", unit="run", disable=not progress)
    try:
        if todo:
            _prebuild(camp)
            if workers == 0 and scheduler is None:
                for task in todo:
                    _write_parquet(pd.DataFrame(run_chunk(camp, *task)), _chunk_path(out, task))
                    bar.update(task[2] - task[1])
            else:
                _run_dask(camp, todo, out, workers, scheduler, bar)
    except KeyboardInterrupt:
        bar.close()
        kept = len(list((out / "chunks").glob("*.parquet")))
        raise CampaignError(f"interrupted: {kept} of {len(chunks(camp))} chunks kept in {out / 'chunks'}; "
                            "rerun the same command to resume") from None
    bar.close()
    frames = [pd.read_parquet(_chunk_path(out, t)) for t in sorted(chunks(camp), key=lambda t: camp.controllers.index(t[0]))]
    rows = pd.concat(frames, ignore_index=True)
    _write_parquet(rows, out / "runs.parquet")
    return rows


def local_cluster(workers: int):
    """A LocalCluster of ``workers`` single-threaded worker processes for campaigns.

    Dask starts workers with MALLOC_TRIM_THRESHOLD_=65536 (against memory creep in long-lived
    workers); with a full-rate log of some MB per run that returns and refaults every buffer, about
    a quarter of the run time in page faults here, so our workers keep glibc's adaptive default."""
    dask, distributed = require("dask"), require("distributed")
    import logging
    import warnings
    with dask.config.set({"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}), \
            warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Port .* is already in use")     # no dashboard is asked for
        return distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                        dashboard_address=None, silence_logs=logging.ERROR)


def _run_dask(camp: Campaign, todo, out: Path, workers, scheduler, bar) -> None:
    distributed, pd = require("distributed"), require("pandas")
    if scheduler is not None:
        client, cluster = distributed.Client(scheduler), None
    else:
        cluster = local_cluster(workers or os.cpu_count() or 1)
        client = distributed.Client(cluster)
    try:
        shared = client.scatter(camp, broadcast=True)
        futures = {client.submit(run_chunk, shared, *t, pure=False): t for t in todo}
        for fut in distributed.as_completed(futures):
            task = futures[fut]
            _write_parquet(pd.DataFrame(fut.result()), _chunk_path(out, task))
            bar.update(task[2] - task[1])
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def joint_columns(rows, metric: str) -> list[str]:
    """Per-joint columns of a metric, e.g. settling_time.1, settling_time.2."""
    return [c for c in rows.columns if c.rsplit(".", 1)[0] == metric and c.rsplit(".", 1)[-1].isdigit()]


def worst(rows, metric: str) -> np.ndarray:
    """Max over joints (NaN when any joint is NaN: not settled / not defined)."""
    return rows[joint_columns(rows, metric)].to_numpy(float).max(1)
