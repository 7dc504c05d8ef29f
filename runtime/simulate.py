"""Closed-loop simulation of SPEC §5: the generated step and plant dynamics run in a C loop.

``simulate(scen, controller, case)`` returns a :class:`Trajectory` of NumPy arrays. The C loop is
compiled once per (model, controller) and cached; without a C compiler the same discrete scheme
runs in Python over the serialized CasADi Functions (slower, same numbers).
"""
from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass, replace
from functools import cache
from importlib import resources
from pathlib import Path

import numpy as np

from . import scenario as scenario_mod
from .build import BuildError, check_sources, function_entry, generated_dir, load_function, manifest, open_shared

MAX_LOG_BYTES = 2**30      # one run's in-memory log
CONTROLLER_IDS = ("proposed", "ftdo", "sto", "ndo", "nftsmc", "ftntsmc", "ntsmc")   # SPEC §6
VARIANT_IDS = ("nftsmc_bl", "ftntsmc_bl", "ntsmc_bl")   # boundary layer: sat(s/phi) for sign(s)
ALL_IDS = CONTROLLER_IDS + VARIANT_IDS


class SimulationError(RuntimeError):
    """The closed loop produced a non-finite torque or state, at time ``t`` (s)."""

    def __init__(self, message: str, t: float = math.nan):
        super().__init__(message)
        self.t = t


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

    @property
    def e1(self) -> np.ndarray:
        return self.q - self.qd


@dataclass(frozen=True)
class Problem:
    """Everything one run needs, as flat arrays in the manifest's order."""

    model: str
    controller: str
    nq: int
    n_steps: int
    log_every: int
    h: float
    p_ctrl: np.ndarray
    p_nom: np.ndarray
    p_plant: np.ndarray
    p_fric: np.ndarray
    q0: np.ndarray
    dq0: np.ndarray
    ref: tuple[int, np.ndarray]
    dist: tuple[int, np.ndarray]
    tau_max: np.ndarray        # actuator limits (SPEC §9), +inf where a joint has none


def _ordered(values: dict, names: list[str], where: str) -> np.ndarray:
    missing = [n for n in names if n not in values]
    if missing:
        raise scenario_mod.ScenarioError(f"{where}: parameter {missing[0]} is not set in the scenario")
    return np.array([values[n] for n in names], dtype=float)


def _sines(section: dict, nq: int, where: str) -> tuple[int, np.ndarray]:
    """[offset (nq), freq, sin, cos (nq x K each, row-major), chirp (nq)] for the C loop.
    ``chirp`` (disturbance only, default 0): frequency growth r_i, phase w t + r_i t^2 / 2."""
    try:
        off = np.asarray(section["offset"], float).reshape(nq)
        parts = [np.asarray(section[k], float) for k in ("freq", "sin", "cos")]
        chirp = np.asarray(section.get("chirp", [0.0] * nq), float).reshape(nq)
    except (KeyError, ValueError) as e:
        raise scenario_mod.ScenarioError(f"{where} needs offset, freq, sin, cos for {nq} joints ({e})") from None
    K = max(p.shape[1] if p.ndim == 2 else 0 for p in parts)
    if any(p.shape != (nq, K) for p in parts):
        raise scenario_mod.ScenarioError(f"{where}.freq, sin and cos must all be {nq} x K lists")
    return K, np.concatenate([off] + [p.ravel() for p in parts] + [chirp if where == "disturbance" else 0 * chirp])


def log_bytes(scen: dict, log_every: int) -> int:
    """Bytes a run of ``scen`` logs when it keeps every ``log_every``-th sample (an upper bound:
    1 + 8 nq doubles per row)."""
    n_steps = int(round(scen["horizon"] / scen["h"]))
    return -(-n_steps // log_every) * (1 + 8 * scenario_mod.n_joints(scen)) * 8


def controller_gains(scen: dict, controller: str) -> dict[str, float]:
    """The controller's own parameters by name (its step's ``p`` entries: nominal arm, gains, h),
    e.g. for metrics.compute: a law without kap1/kap2 gets no reach bound."""
    values = scenario_mod.controller_values(scen, controller)
    port = _port(function_entry(f"{scen['model']}_{controller}_step"), "p")
    return {n: values[n] for n in port["entries"] if n in values}


def check_conditions(entry: dict, values: dict) -> None:
    """The gain conditions recorded in the manifest (e.g. ``1 < b < 2``), checked by name."""
    import ast
    import operator as op
    ops = {ast.Add: op.add, ast.Sub: op.sub, ast.Mult: op.mul, ast.Div: op.truediv, ast.USub: op.neg}

    def ev(node):
        if isinstance(node, ast.Expression):
            return ev(node.body)
        if isinstance(node, ast.Constant):
            return float(node.value)
        if isinstance(node, ast.Name):
            return values[node.id]
        if isinstance(node, ast.BinOp):
            return ops[type(node.op)](ev(node.left), ev(node.right))
        if isinstance(node, ast.UnaryOp):
            return ops[type(node.op)](ev(node.operand))
        raise ValueError(f"unsupported condition {ast.dump(node)}")

    for c in entry.get("conditions", []):
        v = ev(ast.parse(c["expr"], mode="eval"))
        hi = c["high"]
        if not (c["low"] < v and (hi is None or v < hi)):
            rng = f"{c['expr']} > {c['low']:g}" if hi is None else f"{c['low']:g} < {c['expr']} < {hi:g}"
            raise scenario_mod.ScenarioError(f"{c['expr']} = {v:g} violates {rng}")


def problem(scen: dict, controller: str = "proposed", case: int = 1) -> Problem:
    """Resolve a scenario into the arrays of one run, validating what the C code would not."""
    scenario_mod.validate(scen)
    if controller not in ALL_IDS:
        raise scenario_mod.ScenarioError(f"controller must be one of {', '.join(ALL_IDS)} (got {controller!r})")
    model = scen["model"]
    if model not in manifest()["models"] or controller not in manifest()["models"][model]["controllers"]:
        raise scenario_mod.ScenarioError(f"model {model!r} has no generated {controller} step (run derive-all)")
    cases = scen.get("cases", [])
    if not isinstance(case, int) or not 1 <= case <= len(cases):
        raise scenario_mod.ScenarioError(f"case must be an integer in 1..{len(cases)} (got {case!r})")
    nq = manifest()["models"][model]["n"]
    step = function_entry(f"{model}_{controller}_step")
    fwd = function_entry(f"{model}_dynamics_forward")
    values = scenario_mod.controller_values(scen, controller)
    p_ctrl = _ordered(values, _port(step, "p")["entries"], f"controller {controller}")
    check_conditions(step, values)
    arm_names = fwd["inputs"][3]["entries"]
    if manifest()["models"][model].get("source") != "urdf":        # URDF robots: runtime.robots.validate
        _known_entries(scen, "nominal", arm_names, model)
        _known_entries(scen, "plant", arm_names + fwd["inputs"][4]["entries"], model)
    plant = scenario_mod.plant_values(scen)
    h, horizon = float(scen["h"]), float(scen["horizon"])       # types and signs: scenario.validate
    c = cases[case - 1]
    q0, dq0 = np.asarray(c["q0"], float), np.asarray(c["dq0"], float)
    if q0.shape != (nq,):
        raise scenario_mod.ScenarioError(f"model {model} has {nq} joints; the scenario has {q0.size}")
    n_steps = int(round(horizon / h))
    size = log_bytes(scen, scen["log_every"])
    if size > MAX_LOG_BYTES:
        raise scenario_mod.ScenarioError(
            f"the log would take {size / 2**30:.3g} GiB ({n_steps} samples, log_every = {scen['log_every']}), "
            f"over the limit of {MAX_LOG_BYTES / 2**30:g} GiB (simulate.MAX_LOG_BYTES); raise log_every")
    return Problem(model, controller, nq, n_steps, scen["log_every"], h, p_ctrl,
                   _ordered(values, arm_names, "nominal"), _ordered(plant, arm_names, "plant"),
                   _ordered(plant, fwd["inputs"][4]["entries"], "plant friction"), q0, dq0,
                   _sines(scen["reference"], nq, "reference"), _sines(scen["disturbance"], nq, "disturbance"),
                   np.asarray(scenario_mod.tau_max(scen, nq), float))


def _known_entries(scen: dict, section: str, names: list[str], model: str) -> None:
    """Every key of [nominal] / [plant] must name parameters of the model (m = [..] -> m1, m2, ...)."""
    bases = {n.rstrip("0123456789") or n for n in names}
    for key, value in scen[section].items():
        expanded = [f"{key}{i + 1}" for i in range(len(value))] if isinstance(value, list) else [key]
        if not all(e in names for e in expanded):
            err = scenario_mod.unknown(key, f"{section}.{key}", bases)
            raise scenario_mod.ScenarioError(f"{err} (model {model})")


def _port(entry: dict, name: str) -> dict:
    return next(p for p in entry["inputs"] if p["name"] == name)


def _k3_index(model: str, controller: str) -> int:
    names = _port(function_entry(f"{model}_{controller}_step"), "x").get("entries", [])
    return names.index("k3_1") if "k3_1" in names else -1


@cache
def _loop_lib(model: str, controller: str) -> ctypes.CDLL:
    step, fwd = f"{model}_{controller}_step", f"{model}_dynamics_forward"
    e_step = function_entry(step)
    nq = manifest()["models"][model]["n"]
    nx = _port(e_step, "x")["shape"][0]
    defs = {"NQ": nq, "NX": nx, "NP": _port(e_step, "p")["shape"][0],
            "NF": function_entry(fwd)["inputs"][4]["shape"][0], "K3_INDEX": _k3_index(model, controller),
            "STEP": step, "FD": fwd, "STEP_H": f'"{step}.h"', "FD_H": f'"{fwd}.h"'}
    csrc = Path(str(resources.files("ftsmc.runtime") / "csrc"))
    gen = generated_dir()
    sources = [csrc / "loop.c"] + check_sources(e_step) + check_sources(function_entry(fwd))
    lib = open_shared(sources, [gen / model], tuple(f"-D{k}={v}" for k, v in defs.items()), tag=f"loop-{model}-{controller}")
    dp = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
    lib.ftsmc_closed_loop.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_double] + [dp] * 8 + [
        ctypes.c_int, dp, ctypes.c_int, dp, dp]
    lib.ftsmc_closed_loop.restype = ctypes.c_int
    lib.ftsmc_ncols.restype = ctypes.c_int
    return lib


def initial_state(prob: Problem) -> np.ndarray:
    """x0 from the generated init function (z1 = q'(0), z2 = 0, k3 = k3, u_eq = 0, ...)."""
    f = load_function(f"{prob.model}_{prob.controller}_init")
    return np.asarray(f(prob.q0, prob.dq0, prob.p_ctrl).full(), float).ravel()


def run_c(prob: Problem) -> np.ndarray:
    """The C loop; returns the log (rows x columns: t, q, dq, qd, tau, s, D, D_hat[, k3]);
    tau is the applied (saturated) torque."""
    lib = _loop_lib(prob.model, prob.controller)
    rows = -(-prob.n_steps // prob.log_every)
    log = np.zeros((rows, lib.ftsmc_ncols()))
    x0 = initial_state(prob)
    c = np.ascontiguousarray
    rc = lib.ftsmc_closed_loop(prob.n_steps, prob.log_every, prob.h, c(prob.p_ctrl), c(prob.tau_max),
                               c(prob.p_nom), c(prob.p_plant),
                               c(prob.p_fric), c(x0 if x0.size else np.zeros(1)), c(prob.q0), c(prob.dq0),
                               prob.ref[0], c(prob.ref[1]), prob.dist[0], c(prob.dist[1]), log)
    if rc:
        t = (rc - 1) * prob.h
        raise SimulationError(f"{prob.controller}: torque or state not finite at t = {t:.4f} s", t)
    return log


def _sines_rate(K, spec, nq, t: np.ndarray) -> np.ndarray:
    """d/dt of the sums of sines at every time of ``t`` (rows x nq): the reference velocity of a log."""
    w, a, b = spec[nq:nq * (1 + 3 * K)].reshape(3, nq, K)
    wt = w[None] * t[:, None, None]
    return (w[None] * (a[None] * np.cos(wt) - b[None] * np.sin(wt))).sum(-1)


def _sines_eval(K, spec, nq, t):
    """sines() of loop.c at t, term by term in its order, so that both loops agree bit for bit
    (value, and for chirp = 0 its two derivatives; spec as ``_sines``)."""
    off, (w, a, b), r = spec[:nq], spec[nq:nq * (1 + 3 * K)].reshape(3, nq, K), spec[nq * (1 + 3 * K):]
    x, dx, ddx = off.copy(), np.zeros(nq), np.zeros(nq)
    for j in range(K):
        phi = w[:, j] * t + (0.5 * r * t * t if np.any(r) else 0.0)
        sn, cs = np.sin(phi), np.cos(phi)
        x = x + (a[:, j] * sn + b[:, j] * cs)
        dx = dx + w[:, j] * (a[:, j] * cs - b[:, j] * sn)
        ddx = ddx - w[:, j] * w[:, j] * (a[:, j] * sn + b[:, j] * cs)
    return x, dx, ddx


def run_python(prob: Problem, step=None, forward=None) -> np.ndarray:
    """The same discrete scheme in Python; ``step``/``forward`` default to the CasADi Functions.

    Any callables with the generated signatures work (used by the benchmarks with ctypes calls)."""
    if step is None:
        f = load_function(f"{prob.model}_{prob.controller}_step")
        step = lambda *a: [np.asarray(v.full(), float).ravel() for v in f(*a)]
    if forward is None:
        g = load_function(f"{prob.model}_dynamics_forward")
        forward = lambda *a: np.asarray(g(*a).full(), float).ravel()
    nq, h = prob.nq, prob.h
    k3i = _k3_index(prob.model, prob.controller)
    zero_f = np.zeros(len(prob.p_fric)); zero_f[nq] = 1.0
    q, dq, x = prob.q0.copy(), prob.dq0.copy(), initial_state(prob)
    rows = []
    for k in range(prob.n_steps):
        t = k * h
        qd, dqd, ddqd = _sines_eval(*prob.ref, nq, t)
        tau, xn, s, dhat, tau_cmd = (np.asarray(v, float).ravel()
                                     for v in step(q, dq, qd, dqd, ddqd, x, prob.p_ctrl, prob.tau_max))
        if not (np.all(np.isfinite(tau)) and np.all(np.isfinite(xn))) or np.any(np.isnan(tau_cmd)):
            raise SimulationError(f"{prob.controller}: torque or state not finite at t = {t:.4f} s", t)
        if k % prob.log_every == 0:
            td = _sines_eval(*prob.dist, nq, t)[0]
            D = forward(q, dq, tau + td, prob.p_plant, prob.p_fric) - forward(q, dq, tau, prob.p_nom, zero_f)
            rows.append(np.concatenate([[t], q, dq, qd, tau, s, D, dhat] + ([x[k3i:k3i + nq]] if k3i >= 0 else [])))
        x = xn

        def accel(tt, qq, vv):
            return np.asarray(forward(qq, vv, tau + _sines_eval(*prob.dist, nq, tt)[0], prob.p_plant, prob.p_fric)).ravel()
        k1q, k1v = dq, accel(t, q, dq)
        k2q, k2v = dq + h / 2 * k1v, accel(t + h / 2, q + h / 2 * k1q, dq + h / 2 * k1v)
        k3q, k3v = dq + h / 2 * k2v, accel(t + h / 2, q + h / 2 * k2q, dq + h / 2 * k2v)
        k4q, k4v = dq + h * k3v, accel((k + 1) * h, q + h * k3q, dq + h * k3v)   # t_(i+1), as the C loop
        q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        dq = dq + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return np.array(rows)


def to_trajectory(prob: Problem, log: np.ndarray, case: int) -> Trajectory:
    n = prob.nq
    cols = lambda k: log[:, 1 + k * n:1 + (k + 1) * n]
    k3 = cols(7) if log.shape[1] > 1 + 7 * n else None
    dqd = _sines_rate(*prob.ref, n, log[:, 0]) if len(log) else None
    return Trajectory(prob.controller, case, log[:, 0], cols(0), cols(1), cols(2), cols(3), cols(4), cols(5),
                      cols(6), k3, prob.h * prob.log_every, dqd=dqd)


PLANTS = ("generated", "mujoco")


def plant_entries(prob: Problem) -> dict[str, float]:
    """The true plant's parameters of a run by name (arm, then friction), as the generated plant gets them."""
    fwd = function_entry(f"{prob.model}_dynamics_forward")
    names = fwd["inputs"][3]["entries"] + fwd["inputs"][4]["entries"]
    return {n: float(v) for n, v in zip(names, np.concatenate([prob.p_plant, prob.p_fric]))}


def simulate(scen: dict | None = None, controller: str = "proposed", case: int = 1,
             backend: str = "auto", plant: str = "generated") -> Trajectory:
    """Run one closed loop. ``backend``: "c", "python" (CasADi Functions) or "auto" (C if a compiler
    exists). ``plant``: "generated" (RK4 of the generated forward dynamics) or "mujoco" (a URDF
    robot simulated by MuJoCo, runtime.mujoco_plant; the controller is the same generated C step)."""
    scen = scenario_mod.load() if scen is None else scen
    if plant not in PLANTS:
        raise ValueError(f"--plant must be generated or mujoco (got {plant!r})")
    prob = problem(scen, controller, case)
    if backend not in ("auto", "c", "python"):
        raise ValueError(f"backend must be auto, c or python (got {backend!r})")
    if plant == "mujoco":
        if manifest()["models"][prob.model].get("source") != "urdf":
            raise ValueError(f"--plant mujoco needs a URDF robot (model {prob.model} is planar; try --robot ur5)")
        from . import mujoco_plant
        log, entries = mujoco_plant.run(prob)
    elif backend == "auto":
        try:
            log = run_c(prob)
        except BuildError as e:
            if "no C compiler" not in str(e):
                raise
            log = run_python(prob)
    else:
        log = run_c(prob) if backend == "c" else run_python(prob)
    if plant == "generated":
        entries = plant_entries(prob)
    return replace(to_trajectory(prob, log, case), plant={"engine": plant, "model": prob.model, "entries": entries})
