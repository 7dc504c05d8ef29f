"""Running a campaign: chunks of samples per controller, serially or on dask.distributed.

A task is one chunk (``chunk`` consecutive samples of one controller), so each worker process loads
the compiled loop once and scheduling stays a small fraction of the work. Finished chunks are
written atomically to ``DIR/chunks/``; a rerun of the same campaign into the same folder keeps
them and runs only the rest. ``DIR/runs.parquet`` is assembled from the chunks at the end. The
folder is claimed first (runtime.files.Claim): its marker ``.ftsmc-campaign`` holds the
campaign's fingerprint and lists every output before the first run; one campaign at a time.
"""
from __future__ import annotations

import hashlib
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


WORKER_MB = 130              # resident memory of one local worker process (Python, NumPy, Dask, a compiled loop)


def check_workers(workers) -> None:
    """``--workers`` of a local cluster: at most one per core (each a process of about WORKER_MB)."""
    cores = os.cpu_count() or 1
    if workers is not None and not isinstance(workers, bool) and isinstance(workers, int) and workers > cores:
        raise CampaignError(f"--workers must be at most the {cores} cores of this machine (got {workers}: about "
                            f"{workers * WORKER_MB / 1000:.3g} GB of worker processes at {WORKER_MB} MB each)")


def run_one(camp: Campaign, controller: str, i: int) -> dict:
    """One row: run index, sample (draw) index, controller, inputs, resolved initial state, metrics per
    joint, divergence."""
    inputs = camp.inputs(i)
    try:
        scen = camp.scenario_of(inputs)
    except (scenario_mod.ScenarioError, CampaignError) as e:       # a condition joining two dimensions
        shown = ", ".join(f"{k} = {v:.6g}" if isinstance(v, float) else f"{k} = {v!r}" for k, v in inputs.items())
        raise CampaignError(f"run {i} ({shown}): {e}") from None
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


MARKER = ".ftsmc-campaign"        # the campaign's fingerprint and the files it owns in --out (runtime.files)


def _chunk(task) -> str:
    c, a, b = task
    return f"chunks/{c}-{a:07d}-{b:07d}.parquet"


def outputs(camp: Campaign) -> list[str]:
    """Everything a campaign may write into its folder (listed in its marker before the first run)."""
    return ["chunks/", "runs.parquet", "summary.json", "summary.md"] + [f"{camp.name}_{k}.png" for k in camp.figures]


def claim(camp: Campaign, out, force: bool = False) -> files.Claim:
    """The campaign's hold on ``out`` (files.Claim): new, empty, or this campaign's (resume); a
    folder held by a running campaign, another campaign's, or one whose chunks ran other generated
    code (:attr:`Robot.code_sha256`: derive-all changed the model since), is refused."""
    fp = hashlib.sha256(camp.fingerprint().encode()).hexdigest()
    code = camp.robot.code_sha256

    def refuse(old: dict) -> str | None:
        if old.get("fingerprint", fp) != fp:
            return f"holds a different campaign ({old.get('name')!r}); choose another folder"
        if old.get("code", code) != code and any((Path(out) / "chunks").glob("*.parquet")):
            # its chunks ran other generated code: not a resume (without chunks, as committed, all rerun)
            return (f"holds runs of {camp.name} made with other generated code for {camp.robot.name} (derive-all "
                    f"has changed it since); remove {Path(out) / 'chunks'} to run it again")
        return None
    return files.Claim(out, MARKER, outputs(camp), force, {"generator": "ftsmc campaign", "name": camp.name,
                                                           "fingerprint": fp, "code": code}, refuse=refuse)


def connect(scheduler: str):
    """A client of the existing cluster at ``scheduler`` (one line naming --scheduler if it fails)."""
    distributed = require("distributed")
    try:
        return distributed.Client(scheduler)
    except (OSError, ValueError, TypeError) as e:
        raise CampaignError(f"--scheduler {scheduler}: cannot connect ({str(e).splitlines()[0] if str(e) else type(e).__name__})") from None


def _prebuild(camp: Campaign) -> None:
    """Compile each controller's loop once here, so local workers only load it from the cache (a
    diverging run is recorded as such by its chunk, not here)."""
    scen, _ = camp.scenario_for(0)
    for c in camp.controllers:
        try:
            simulate(scen.replace(horizon=scen.h * scenario_mod.MIN_STEPS), c, 1)
        except SimulationError:
            pass


def run(camp: Campaign, out: Path, workers: int | None = None, scheduler: str | None = None,
        progress: bool = True, force: bool = False):
    """Run every unfinished chunk into ``out``; return the rows (see :func:`run_in`)."""
    client = connect(scheduler) if scheduler is not None else None     # before the folder is touched
    try:
        with claim(camp, out, force) as folder:
            return run_in(camp, folder, workers, client, progress)
    finally:
        if client is not None:
            client.close()


def run_in(camp: Campaign, folder: files.Claim, workers: int | None = None, client=None, progress: bool = True):
    """Run every chunk not yet in ``folder``; write and return the rows (DataFrame, controllers in
    campaign order, runs ascending).

    ``workers`` = 0 (and no ``client``) runs serially in this process; otherwise on ``client``'s
    cluster, or a LocalCluster with that many worker processes (default: one per core)."""
    pd = require("pandas")
    require("pyarrow")
    from tqdm import tqdm
    out = folder.folder
    todo = [t for t in chunks(camp) if not (out / _chunk(t)).exists()]
    total = camp.n_runs * len(camp.controllers)
    done = total - sum(b - a for _, a, b in todo)
    bar = tqdm(total=total, initial=done, desc=f"campaign {camp.name}", unit="run", disable=not progress)

    def save(task, rows) -> None:
        folder.write(_chunk(task), pd.DataFrame(rows).to_parquet(index=False))
        folder.keep()
        bar.update(task[2] - task[1])
    try:
        if todo:
            _prebuild(camp)
            if workers == 0 and client is None:
                for task in todo:
                    save(task, run_chunk(camp, *task))
            else:
                _run_dask(camp, todo, workers, client, save)
    except KeyboardInterrupt:
        bar.close()
        kept = len(list((out / "chunks").glob("*.parquet")))
        raise CampaignError(f"interrupted: {kept} of {len(chunks(camp))} chunks kept in {out / 'chunks'}; "
                            "rerun the same command to resume") from None
    bar.close()
    frames = [pd.read_parquet(out / _chunk(t)) for t in sorted(chunks(camp), key=lambda t: camp.controllers.index(t[0]))]
    rows = pd.concat(frames, ignore_index=True)
    folder.write("runs.parquet", rows.to_parquet(index=False))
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


def _run_dask(camp: Campaign, todo, workers, client, save) -> None:
    distributed = require("distributed")
    cluster = None
    if client is None:
        cluster = local_cluster(workers or os.cpu_count() or 1)
        client = distributed.Client(cluster)
    try:
        shared = client.scatter(camp, broadcast=True)
        futures = {client.submit(run_chunk, shared, *t, pure=False): t for t in todo}
        for fut in distributed.as_completed(futures):
            save(futures[fut], fut.result())
    finally:
        if cluster is not None:
            client.close()
            cluster.close()


def joint_columns(rows, metric: str) -> list[str]:
    """Per-joint columns of a metric, e.g. settling_time.1, settling_time.2."""
    return [c for c in rows.columns if c.rsplit(".", 1)[0] == metric and c.rsplit(".", 1)[-1].isdigit()]


def worst(rows, metric: str) -> np.ndarray:
    """Max over joints (NaN when any joint is NaN: not settled / not defined)."""
    return rows[joint_columns(rows, metric)].to_numpy(float).max(1)
