"""What a PIL run reports: the trajectory and metrics as ``simulate`` writes them, and pil.json
(instructions per step, stack, flash, RAM, share of the control period, throughput, and the
equivalence with the host C loop of the same bundle sources, precision and sensing; SPEC §13).
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from .. import metrics
from ..problem import Problem, controller_gains
from ..scenario import Scenario
from ..simulate import Trajectory, to_trajectory
from .loop import Run

EQUAL_Q = 1e-6            # rad over the horizon (SPEC §13), laws without a sign function
EQUAL_REL = 0.01          # settling, peak torque, tracking RMS: within 1 % (settling: or two samples)
# laws whose control switches with sign(s) (SPEC §6): last-bit differences of atan/pow flip it
SIGN_LAWS = ("nftsmc", "ftntsmc", "ntsmc")
COUNTED_BY = ("QEMU TCG plugin pil_icount (runtime/csrc/pil_icount.c): every guest instruction executed "
              "from ftsmc_step's entry to its return, callees included; instructions, not cycles "
              "(QEMU does not model timing)")
TRANSPORT = ("Arm semihosting SYS_READ/SYS_WRITE on two host FIFOs (pil.in, pil.out), one frame each way "
             "per control period, Adler-32 checked; the host build reads the same FIFOs by C stdio")


def trajectory(prob: Problem, run: Run, case: int, plant: dict) -> Trajectory:
    return replace(to_trajectory(prob, run.log, case), plant=plant)


def run_metrics(scen: Scenario, controller: str, traj: Trajectory) -> dict:
    m = metrics.compute(traj, scen.settle_tol, controller_gains(scen, controller))
    m["tracking_rms"] = np.sqrt(np.mean(traj.e1 ** 2, axis=0)).tolist()
    m["joints"] = scen.robot.joints
    return m


def _compare(a: list, b: list, slack: float = 0.0) -> dict:
    """Per-joint values of two runs, the largest relative difference, and whether every joint is
    within EQUAL_REL (or ``slack`` absolute); a joint settled in one run only is a difference."""
    rel, ok = 0.0, True
    for x, y in zip(a, b):
        if x is None or y is None:
            ok = ok and x is None and y is None
            continue
        d, top = abs(x - y), max(abs(x), abs(y))
        rel = max(rel, d / top if top > 0 else 0.0)
        ok = ok and (d <= EQUAL_REL * top or d <= slack)
    return {"pil": a, "host": b, "max_rel_diff": rel, "within": ok}


def equivalence(controller: str, precision: str, pil: Trajectory, host: Trajectory, m_pil: dict, m_host: dict,
                h: float) -> dict:
    """SPEC §13's comparison of a PIL run with the host C loop of the same sources: q within
    EQUAL_Q over the horizon (double, laws without a sign function; else reported, not required),
    settling, peak torque and tracking RMS within EQUAL_REL (every law and precision)."""
    dq = np.abs(pil.q - host.q).max(axis=1)
    over = np.nonzero(dq > EQUAL_Q)[0]
    first = None if not len(over) else {"sample": int(over[0]), "t": float(pil.t[over[0]])}
    out = {"reference": "host C loop: the same bundle sources built by gcc for the host, same precision, "
                        "sensing, plant and frames",
           "max_abs_dq_rad": float(dq.max()), "tolerance_rad": EQUAL_Q, "first_divergence": first,
           "settling_time": _compare(m_pil["settling_time"], m_host["settling_time"], 2 * h),
           "peak_tau": _compare(m_pil["peak_tau"], m_host["peak_tau"]),
           "tracking_rms": _compare(m_pil["tracking_rms"], m_host["tracking_rms"]),
           "sign_function": controller in SIGN_LAWS,
           "q_bound_applies": precision == "double" and controller not in SIGN_LAWS}
    within = all(out[k]["within"] for k in ("settling_time", "peak_tau", "tracking_rms"))
    out["holds"] = bool(within and (not out["q_bound_applies"] or first is None))
    return out


def pil_json(*, core: str, machine: str, cpu: str, precision: str, baked: bool, controller: str, model: str,
             case: int, plant: str, prob: Problem, counts: np.ndarray, sizes: dict, clock_mhz: float,
             run: Run, equiv: dict, sensing: dict) -> dict:
    period = clock_mhz * 1e6 * prob.h          # instructions one period holds at one per cycle
    return {
        "core": core, "cpu": cpu, "machine": machine, "precision": precision, "baked": baked,
        "controller": controller, "model": model, "case": case, "plant": plant, "sensing": sensing,
        "steps": int(prob.n_steps), "h": prob.h,
        "instructions": {"min": int(counts.min()), "mean": float(counts.mean()), "max": int(counts.max()),
                         "counted_by": COUNTED_BY},
        "stack_bytes": run.stack_bytes,
        "stack_note": "high-water mark of the whole program's stack (reset, main, ftsmc_step and callees), "
                      "by painting the free RAM before the run",
        **{k: sizes[k] for k in ("flash_bytes", "ram_bytes", "text", "data", "bss")},
        "size_note": "arm-none-eabi-size of the linked PIL firmware: flash = text + data, RAM = data + bss "
                     "(static; the stack apart); the PIL program and board included",
        "clock_mhz": clock_mhz,
        "period_share": {"mean": float(counts.mean()) / period, "max": float(counts.max()) / period,
                         "note": "instructions per step / (clock x h): a lower bound on the share of cycles"},
        "throughput_periods_per_s": prob.n_steps / run.wall_s if run.wall_s > 0 else None,
        "transport": TRANSPORT,
        "equivalence": equiv,
    }
