"""Closed-loop simulation of SPEC §5: the generated step against a plant, logged as a Trajectory.

``simulate(scen, controller, case, plant=...)`` runs one closed loop. Plants share one interface,
``run(prob) -> (log, plant entries)`` over a :class:`~ftsmc.runtime.problem.Problem`:
``generated`` (this module: RK4 of the generated forward dynamics, in a C loop compiled once per
(model, controller) and cached; without a C compiler the same scheme in Python over the serialized
CasADi Functions, slower, same numbers) and ``mujoco`` (runtime.mujoco_plant, URDF robots).
"""
from __future__ import annotations

import ctypes
import importlib
from dataclasses import dataclass, replace
from functools import cache
from importlib import resources
from pathlib import Path

import numpy as np

from .build import BuildError, open_shared
from .problem import (ALL_IDS, CONTROLLER_IDS, MAX_LOG_BYTES, VARIANT_IDS, Problem, SimulationError,  # noqa: F401
                      check_conditions, controller_gains, initial_state, k3_index, log_bytes, no_friction, problem,
                      reference_at, sines_eval, sines_rate)
from .scenario import Scenario, load
from .sensing import plant_period

@dataclass(frozen=True)
class Trajectory:
    """Logged samples (every ``log_every``-th step): arrays of shape (rows,) or (rows, n)."""

    controller: str
    case: int
    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    s: np.ndarray
    D: np.ndarray
    D_hat: np.ndarray
    k3: np.ndarray | None      # adaptive gain (AFTDO only)
    dt: float                  # time between rows
    plant: dict | None = None  # {"engine": "generated"|"mujoco", "entries": {SPEC §8 name: value}} as simulated
    dqd: np.ndarray | None = None   # reference velocity (exact, from the reference's sines)
    qm: np.ndarray | None = None    # what the controller read as q (the encoder, SPEC §13)
    dqm: np.ndarray | None = None   # the velocity it used (measured, or estimated from qm)
    tau_cmd: np.ndarray | None = None   # what it commanded, after saturation (tau: what the plant got)

    @property
    def e1(self) -> np.ndarray:
        return self.q - self.qd


@cache
def _loop_lib(robot, controller: str) -> ctypes.CDLL:
    """The compiled C loop of (robot, controller), once per process (a Robot is keyed by its folder
    and model name)."""
    model = robot.name
    step, fwd = f"{model}_{controller}_step", f"{model}_dynamics_forward"
    defs = {"NQ": robot.n, "NX": robot.port(f"{controller}_step", "x")["shape"][0],
            "NP": robot.port(f"{controller}_step", "p")["shape"][0],
            "NF": robot.port("dynamics_forward", "p_friction")["shape"][0], "K3_INDEX": k3_index(robot, controller),
            "STEP": step, "FD": fwd, "STEP_H": f'"{step}.h"', "FD_H": f'"{fwd}.h"'}
    csrc = Path(str(resources.files("ftsmc.runtime") / "csrc"))
    sources = [csrc / "loop.c"] + robot.sources(f"{controller}_step") + robot.sources("dynamics_forward")
    lib = open_shared(sources, [robot.root / model], tuple(f"-D{k}={v}" for k, v in defs.items()), tag=f"loop-{model}-{controller}")
    dp = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
    lib.ftsmc_closed_loop.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_double] + [dp] * 8 + [
        ctypes.c_int, dp, ctypes.c_int, dp, dp, dp, dp, dp, ctypes.c_void_p]
    lib.ftsmc_closed_loop.restype = ctypes.c_int
    lib.ftsmc_ncols.restype = ctypes.c_int
    return lib


def run_c(prob: Problem) -> np.ndarray:
    """The C loop; returns the log (rows x columns: t, q, dq, qd, tau, s, D, D_hat[, k3], qm, dqm,
    tau_cmd); tau is the applied torque, tau_cmd the saturated command (the same when the drive
    is ideal)."""
    lib = _loop_lib(prob.robot, prob.controller)
    rows = -(-prob.n_steps // prob.log_every)
    log = np.zeros((rows, lib.ftsmc_ncols()))
    x0 = initial_state(prob)
    c = np.ascontiguousarray
    world, noise, line = prob.packed_world()
    rc = lib.ftsmc_closed_loop(prob.n_steps, prob.log_every, prob.h, c(prob.p_ctrl), c(prob.tau_max),
                               c(prob.p_nom), c(prob.p_plant),
                               c(prob.p_fric), c(x0 if x0.size else np.zeros(1)), c(prob.q0), c(prob.dq0),
                               prob.ref[0], c(prob.ref[1]), prob.dist[0], c(prob.dist[1]), log, world, noise, line,
                               None if prob.ref_table is None else prob.ref_table.ctypes.data)
    if rc:
        t = (rc - 1) * prob.h
        raise SimulationError(f"{prob.controller}: torque or state not finite at t = {t:.4f} s", t)
    return log


def run_python(prob: Problem, step=None, forward=None) -> np.ndarray:
    """The same discrete scheme in Python (the drive's world by runtime.sensing's models);
    ``step``/``forward`` default to the CasADi Functions.

    Any callables with the generated signatures work (used by the benchmarks with ctypes calls)."""
    if step is None:
        f = prob.robot.casadi(f"{prob.controller}_step")
        step = lambda *a: [np.asarray(v.full(), float).ravel() for v in f(*a)]
    if forward is None:
        g = prob.robot.casadi("dynamics_forward")
        forward = lambda *a: np.asarray(g(*a).full(), float).ravel()
    nq, h = prob.nq, prob.h
    k3i = k3_index(prob)
    zero_f = no_friction(prob.robot)
    q, dq, x = prob.q0.copy(), prob.dq0.copy(), initial_state(prob)
    world = prob.world()
    substeps = world.drive.substeps
    rows = []

    def accel(tt, qq, vv, tau):
        return np.asarray(forward(qq, vv, tau + sines_eval(*prob.dist, nq, tt)[0], prob.p_plant, prob.p_fric)).ravel()

    for k in range(prob.n_steps):
        t = k * h
        qd, dqd, ddqd = reference_at(prob, k)
        qm, dqm = world.read(k, q, dq)
        tau, xn, s, dhat, tau_raw = (np.asarray(v, float).ravel()
                                     for v in step(qm, dqm, qd, dqd, ddqd, x, prob.p_ctrl, prob.tau_max))
        if not (np.all(np.isfinite(tau)) and np.all(np.isfinite(xn))) or np.any(np.isnan(tau_raw)):
            raise SimulationError(f"{prob.controller}: torque or state not finite at t = {t:.4f} s", t)
        u = world.actuate(tau)
        if k % prob.log_every == 0:
            applied = world.applied(u).copy()
            td = sines_eval(*prob.dist, nq, t)[0]
            D = forward(q, dq, applied + td, prob.p_plant, prob.p_fric) - forward(q, dq, tau, prob.p_nom, zero_f)
            rows.append(np.concatenate([[t], q, dq, qd, applied, s, D, dhat] + ([x[k3i:k3i + nq]] if k3i >= 0 else [])
                                       + [qm, dqm, tau]))
        x = xn
        q, dq = plant_period(q, dq, u, t, k, h, substeps, accel, world.lag)
    return np.array(rows)


def to_trajectory(prob: Problem, log: np.ndarray, case: int) -> Trajectory:
    n = prob.nq
    cols = lambda k: log[:, 1 + k * n:1 + (k + 1) * n]
    has_k3 = log.shape[1] == 1 + 11 * n
    k3 = cols(7) if has_k3 else None
    if prob.ref_table is not None:
        dqd = prob.ref_table[np.rint(log[:, 0] / prob.h).astype(int), n:2 * n]     # the rows of the log's samples
    else:
        dqd = sines_rate(*prob.ref, n, log[:, 0]) if len(log) else None
    m = 8 if has_k3 else 7                                   # qm, dqm, tau_cmd after D_hat[, k3]
    return Trajectory(prob.controller, case, log[:, 0], cols(0), cols(1), cols(2), cols(3), cols(4), cols(5),
                      cols(6), k3, prob.h * prob.log_every, dqd=dqd, qm=cols(m), dqm=cols(m + 1), tau_cmd=cols(m + 2))


def run_generated(prob: Problem, backend: str = "auto") -> tuple[np.ndarray, dict]:
    """The generated plant: RK4 of the generated forward dynamics (C loop, or Python over the
    CasADi Functions: ``backend`` auto|c|python); returns (log, plant entries)."""
    if backend == "auto":
        try:
            log = run_c(prob)
        except BuildError as e:
            if "no C compiler" not in str(e):
                raise
            log = run_python(prob)
    else:
        log = run_c(prob) if backend == "c" else run_python(prob)
    return log, prob.plant_entries()


def _run_mujoco(prob: Problem, backend: str) -> tuple[np.ndarray, dict]:
    if not prob.robot.is_urdf:
        raise ValueError(f"--plant mujoco needs a URDF robot (model {prob.model} is planar; try --robot ur5)")
    return importlib.import_module("ftsmc.runtime.mujoco_plant").run(prob)


PLANTS = {"generated": run_generated, "mujoco": _run_mujoco}    # name -> run(prob, backend) -> (log, entries)


def simulate(scen: Scenario | None = None, controller: str = "proposed", case: int = 1,
             backend: str = "auto", plant: str = "generated") -> Trajectory:
    """Run one closed loop of ``scen`` (default: the paper's scenario). ``backend``: "c",
    "python" (CasADi Functions) or "auto" (C if a compiler exists), for the generated plant.
    ``plant``: "generated" or "mujoco" (a URDF robot simulated by MuJoCo; the controller is the
    same generated C step)."""
    scen = load() if scen is None else scen
    if plant not in PLANTS:
        raise ValueError(f"--plant must be generated or mujoco (got {plant!r})")
    if backend not in ("auto", "c", "python"):
        raise ValueError(f"backend must be auto, c or python (got {backend!r})")
    prob = problem(scen, controller, case)
    log, entries = PLANTS[plant](prob, backend)
    info = {"engine": plant, "model": prob.model, "entries": entries}
    if scen.drive is not None:                   # what the loop's sensing and actuation were (SPEC §13)
        info["sensing"] = scen.drive.describe()
    return replace(to_trajectory(prob, log, case), plant=info)
