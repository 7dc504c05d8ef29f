"""The lockstep loop: one control period per exchange between the host's world and a firmware.

Per sample k (t = k h): the encoder reads the plant's q (runtime.sensing.World.sense), the
reference at t is computed, one STEP frame (q~, q' only when the bundle reads it, qd, qd', qd'')
goes to the firmware and its answer (the saturated command, s, D_hat, the velocity the step used
and the controller state) comes back; the world's actuator turns the command into the torque
the plant gets, and the plant advances one period. The log has simulate's columns (t, q, dq,
qd, tau, s, D, D_hat[, k3]) and, beside them, what the controller read (qm, rounded to the
bundle's precision), the velocity it used (dqm: the q' it was sent, or its own estimate) and
what it commanded (tau_cmd).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..problem import Problem, k3_index
from .transport import END, INIT, STEP, Link, PILError

STEP_CODES = {1: "FTSMC_ERR_INPUT", 2: "FTSMC_ERR_OUTPUT", 3: "FTSMC_ERR_EVAL", 4: "FTSMC_ERR_INIT",
              5: "FTSMC_ERR_RESET", -1: "a malformed frame"}


@dataclass
class Run:
    """One closed loop with a firmware: the log (simulate's columns, qm, dqm and tau_cmd last, so
    an AFTDO law's k3 is found as in simulate), the readings and commands,
    the firmware's stack high-water mark (0: not measured) and the wall time of the steps."""

    log: np.ndarray
    qm: np.ndarray
    dqm: np.ndarray
    tau_cmd: np.ndarray
    stack_bytes: int
    wall_s: float


def lockstep(link: Link, prob: Problem, plant, reads_velocity: bool = True) -> Run:
    """Run ``prob.n_steps`` periods of ``plant`` (its ``world``: the scenario's sensing) against
    the firmware behind ``link``. The frame carries q' only when the bundle reads it."""
    nq, h = prob.nq, prob.h
    real, world = link.real, plant.world
    rc, aux, _ = link.request(INIT, 0, np.concatenate([prob.q0, prob.dq0]))
    if rc != 0:
        raise PILError(f"{link.name}: ftsmc_init returned {rc}" + (f" (parameter index {aux - 1})" if aux else ""))
    k3i = k3_index(prob)
    rows, qms, dqms, cmds = [], [], [], []
    start = time.perf_counter()
    with plant:
        for k in range(prob.n_steps):
            qd, dqd, ddqd = plant.reference(k)
            q, dq = plant.q.copy(), plant.dq.copy()
            qm = world.sense(k, q)
            sent = [qm] + ([dq] if reads_velocity else []) + [qd, dqd, ddqd]
            rc, _, out = link.request(STEP, k, np.concatenate(sent))
            if rc != 0:
                raise PILError(f"{link.name}: ftsmc_step returned {rc} ({STEP_CODES.get(rc, 'unknown')}) "
                               f"at t = {k * h:.4f} s")
            tau_cmd, s, dhat, dqm, x = (out[:nq], out[nq:2 * nq], out[2 * nq:3 * nq], out[3 * nq:4 * nq],
                                        out[4 * nq:])
            applied, D = plant.period(k, tau_cmd)
            qms.append(np.asarray(qm, real))
            rows.append(np.concatenate([[k * h], q, dq, qd, applied, s, D, dhat]
                                       + ([x[k3i:k3i + nq]] if k3i >= 0 else []) + [qms[-1], dqm, tau_cmd]))
            dqms.append(dqm)
            cmds.append(tau_cmd)
    wall = time.perf_counter() - start
    _, stack, _ = link.request(END, prob.n_steps)
    link.finish()
    return Run(np.array(rows), np.array(qms, float), np.array(dqms, float), np.array(cmds), int(stack), wall)
