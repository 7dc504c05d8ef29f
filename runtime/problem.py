"""One closed-loop run of SPEC §5 resolved into flat arrays: what every plant (runtime.simulate's
generated plant, runtime.mujoco_plant) and the benchmarks take.

``problem(scen, controller, case)`` checks what the C code would not (the controller exists, its
gain conditions from the manifest hold, the log fits in memory) and orders every parameter by the
generated functions' entry names.
"""
from __future__ import annotations

import ast
import math
import operator as op
from dataclasses import dataclass

import numpy as np

from .robot import Robot
from .scenario import Sampled, Scenario, ScenarioError
from .sensing import Drive, World, ideal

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
class Problem:
    """Everything one run needs, as flat arrays in the manifest's order."""

    robot: Robot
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
    ref_table: np.ndarray | None = None   # a file's reference: (n_steps, 3 nq) qd, qd', qd'' per sample; None: ref's sines
    drive: Drive | None = None  # sensing and actuation (SPEC §13); None: ideal
    case: int = 1               # seeds the encoder noise with the drive's seed

    @property
    def model(self) -> str:
        return self.robot.name

    def world(self) -> World:
        """A fresh physical world of this run (encoder, velocity filter, delay, actuator)."""
        drive = self.drive or ideal(self.nq, self.h)
        return World(drive, self.dq0, drive.noise(self.case, self.n_steps))

    def packed_world(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(world vector, noise, delay-line storage) for the C loop."""
        drive = self.drive or ideal(self.nq, self.h)
        noise = drive.noise(self.case, self.n_steps)
        line = np.zeros(max(1, drive.sensing.delay) * self.nq)
        return drive.packed(), np.zeros(1) if noise is None else np.ascontiguousarray(noise.ravel()), line

    def plant_entries(self) -> dict[str, float]:
        """The true plant's parameters by name (arm, then friction), as the generated plant gets them."""
        names = self.robot.entries("dynamics_forward", "p_arm") + self.robot.entries("dynamics_forward", "p_friction")
        return {n: float(v) for n, v in zip(names, np.concatenate([self.p_plant, self.p_fric]))}


def _ordered(values: dict, names: list[str], where: str) -> np.ndarray:
    missing = [n for n in names if n not in values]
    if missing:
        raise ScenarioError(f"{where}: parameter {missing[0]} is not set in the scenario")
    return np.array([values[n] for n in names], dtype=float)


def log_bytes(scen: Scenario, log_every: int) -> int:
    """Bytes a run of ``scen`` logs when it keeps every ``log_every``-th sample (an upper bound:
    1 + 11 nq doubles per row), plus its encoder noise (nq doubles per sample) if any."""
    noise = scen.n_steps * scen.n * 8 if scen.drive is not None and any(scen.drive.sensing.noise) else 0
    return -(-scen.n_steps // log_every) * (1 + 11 * scen.n) * 8 + noise


def controller_gains(scen: Scenario, controller: str) -> dict[str, float]:
    """The controller's own parameters by name (its step's ``p`` entries: nominal arm, gains, h),
    e.g. for metrics.compute: a law without kap1/kap2 gets no reach bound."""
    values = scen.controller_values(controller)
    return {n: values[n] for n in scen.robot.entries(f"{controller}_step", "p") if n in values}


def check_conditions(entry: dict, values: dict) -> None:
    """The gain conditions recorded in the manifest (e.g. ``1 < b < 2``), checked by name."""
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
            raise ScenarioError(f"{c['expr']} = {v:g} violates {rng}")


def problem(scen: Scenario, controller: str = "proposed", case: int = 1) -> Problem:
    """Resolve a scenario into the arrays of one run, validating what the C code would not."""
    robot = scen.robot
    if controller not in ALL_IDS:
        raise ScenarioError(f"controller must be one of {', '.join(ALL_IDS)} (got {controller!r})")
    if controller not in robot.controllers:
        raise ScenarioError(f"model {robot.name!r} has no generated {controller} step (run derive-all)")
    if isinstance(case, bool) or not isinstance(case, int) or not 1 <= case <= len(scen.cases):
        raise ScenarioError(f"case must be an integer in 1..{len(scen.cases)} (got {case!r})")
    values = scen.controller_values(controller)
    p_ctrl = _ordered(values, robot.entries(f"{controller}_step", "p"), f"controller {controller}")
    check_conditions(robot.function(f"{controller}_step"), values)
    arm, fric = robot.entries("dynamics_forward", "p_arm"), robot.entries("dynamics_forward", "p_friction")
    size = log_bytes(scen, scen.log_every)
    if size > MAX_LOG_BYTES:
        raise ScenarioError(
            f"the log would take {size / 2**30:.3g} GiB ({scen.n_steps} samples, log_every = {scen.log_every}), "
            f"over the limit of {MAX_LOG_BYTES / 2**30:g} GiB (simulate.MAX_LOG_BYTES); raise log_every")
    c = scen.cases[case - 1]
    sampled = isinstance(scen.reference, Sampled)
    ref = (0, np.zeros(robot.n)) if sampled else scen.reference.packed()
    return Problem(robot, controller, robot.n, scen.n_steps, scen.log_every, scen.h, p_ctrl,
                   _ordered(values, arm, "nominal"), _ordered(scen.plant, arm, "plant"),
                   _ordered(scen.plant, fric, "plant friction"), np.asarray(c.q0, float), np.asarray(c.dq0, float),
                   ref, scen.disturbance.packed(), np.asarray(scen.tau_max, float),
                   scen.reference.table(scen.h, scen.n_steps) if sampled else None, scen.drive, case)


def no_friction(robot: Robot) -> np.ndarray:
    """A p_friction vector without friction (every Fc, Fv = 0; vs = 1, any positive value)."""
    return np.array([1.0 if n == "vs" else 0.0 for n in robot.entries("dynamics_forward", "p_friction")])


def initial_state(prob: Problem) -> np.ndarray:
    """x0 from the generated init function (z1 = q'(0), z2 = 0, k3 = k3, u_eq = 0, ...)."""
    f = prob.robot.casadi(f"{prob.controller}_init")
    return np.asarray(f(prob.q0, prob.dq0, prob.p_ctrl).full(), float).ravel()


def k3_index(prob_or_robot, controller: str | None = None) -> int:
    """Where the adaptive gain k3 sits in the controller state (-1: no AFTDO)."""
    robot, cid = (prob_or_robot.robot, prob_or_robot.controller) if controller is None else (prob_or_robot, controller)
    names = robot.entries(f"{cid}_step", "x")
    return names.index("k3_1") if "k3_1" in names else -1


def reference_at(prob: Problem, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """qd, qd', qd'' of sample k (t = k h): the file reference's table row, else the sines."""
    if prob.ref_table is not None:
        row = prob.ref_table[k]
        return row[:prob.nq], row[prob.nq:2 * prob.nq], row[2 * prob.nq:]
    return sines_eval(*prob.ref, prob.nq, k * prob.h)


def reference_start(scen: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """qd, qd', qd'' at t = 0 (the sines term by term, as the C loop)."""
    if isinstance(scen.reference, Sampled):
        return scen.reference.start()
    return sines_eval(*scen.reference.packed(), scen.n, 0.0)


def sines_eval(K, spec, nq, t):
    """The C loop's sines() at t, term by term in its order, so that both loops agree bit for bit
    (value, and for chirp = 0 its two derivatives; spec as Sines.packed)."""
    off, (w, a, b), r = spec[:nq], spec[nq:nq * (1 + 3 * K)].reshape(3, nq, K), spec[nq * (1 + 3 * K):]
    x, dx, ddx = off.copy(), np.zeros(nq), np.zeros(nq)
    for j in range(K):
        phi = w[:, j] * t + (0.5 * r * t * t if np.any(r) else 0.0)
        sn, cs = np.sin(phi), np.cos(phi)
        x = x + (a[:, j] * sn + b[:, j] * cs)
        dx = dx + w[:, j] * (a[:, j] * cs - b[:, j] * sn)
        ddx = ddx - w[:, j] * w[:, j] * (a[:, j] * sn + b[:, j] * cs)
    return x, dx, ddx


def sines_rate(K, spec, nq, t: np.ndarray) -> np.ndarray:
    """d/dt of the sums of sines at every time of ``t`` (rows x nq): the reference velocity of a log."""
    w, a, b = spec[nq:nq * (1 + 3 * K)].reshape(3, nq, K)
    wt = w[None] * t[:, None, None]
    return (w[None] * (a[None] * np.cos(wt) - b[None] * np.sin(wt))).sum(-1)
