"""Group 3 of ``ftsmc bench``: the closed loop of SPEC §5 in C, in Python over the compiled
functions and in hand-written NumPy, and the whole comparison (7 controllers x 5 cases)."""
from __future__ import annotations

import dataclasses

import numpy as np

from .. import simulate
from .harness import Modes, say, stats, timed
from .planar import two_link_forward, two_link_nbg
from .steps import CTRL_MODEL


def numpy_loop(prob: simulate.Problem) -> np.ndarray:
    """Hand-written NumPy closed loop of SPEC §5: controller ``proposed`` (surface [40], u_r of
    [43]-[45], AFTDO [17], [28], [29], one explicit Euler step) on the 2-link point-mass arm of
    SPEC §1 (closed-form N, B, G, friction, tau_d, RK4 with the torque held). Same log as
    :func:`ftsmc.runtime.simulate.run_c` (t, q, dq, qd, tau, s, D, D_hat, k3, qm, dqm, tau_cmd)."""
    if prob.controller != "proposed" or prob.model != CTRL_MODEL:
        raise ValueError("numpy_loop implements controller proposed on arm2pm only")
    names = prob.robot.entries("proposed_step", "p")
    P = dict(zip(names, prob.p_ctrl))
    lam1, lam2, a, b = P["lam1"], P["lam2"], P["a"], P["b"]
    kap1, kap2, nu1, nu2 = P["kap1"], P["kap2"], P["nu1"], P["nu2"]
    k1, k2, k4, k5 = P["k1"], P["k2"], P["k4"], P["k5"]
    tau_f, beta_a, ups, rho0, rho1, rho2 = P["tau_f"], P["beta_a"], P["upsilon_a"], P["rho0"], P["rho1"], P["rho2"]
    c1, c2, k3_min, h = P["c1"], P["c2"], P["k3_min"], prob.h
    sig = lambda x, r: np.sign(x) * np.abs(x) ** r

    nominal, plant = prob.p_nom, prob.p_plant
    nq = prob.nq
    no_friction = np.zeros_like(prob.p_fric)
    no_friction[nq] = 1.0
    accel = lambda pa, q, dq, tau, friction=True: two_link_forward(q, dq, tau, pa, prob.p_fric if friction else no_friction)

    q, dq = prob.q0.copy(), prob.dq0.copy()
    z1, z2, k3, uf = dq.copy(), np.zeros(nq), np.full(nq, P["k3"]), np.zeros(nq)
    rows = []
    for k in range(prob.n_steps):
        t = k * h
        qd, dqd, ddqd = simulate.sines_eval(*prob.ref, nq, t)
        e1, e2 = q - qd, dq - dqd
        s = np.arctan(e1) + lam1 * sig(e1, a) + lam2 * sig(e2, b)
        u_eq = -sig(e2, 2 - b) * (1 / (1 + e1 * e1) + lam1 * a * np.abs(e1) ** (a - 1)) / (lam2 * b)
        u = ddqd - z2 + u_eq - kap1 * sig(s, nu1) - kap2 * sig(s, nu2)
        (n11, n12, n22), Bdq0, G0 = two_link_nbg(q, dq, nominal)
        tau = np.array([n11 * u[0] + n12 * u[1], n12 * u[0] + n22 * u[1]]) + Bdq0 + G0
        eta = dq - z1
        sg = np.sign(eta)
        delta = k3 - np.abs(uf) / beta_a - ups
        z1n = z1 + h * (u + z2 + k1 * sig(eta, 0.5) + k2 * sig(eta, 1.5))
        z2n = z2 + h * (k3 * sg + k4 * eta + k5 * eta * np.abs(eta))
        k3n = np.maximum(k3 - h * (rho0 + rho1 * np.abs(delta) ** c1 + rho2 * np.abs(delta) ** c2) * np.sign(delta), k3_min)
        ufn = uf + h * (k3 * sg - uf) / tau_f
        if not (np.all(np.isfinite(tau)) and np.all(np.isfinite(z1n))):
            raise simulate.SimulationError(f"numpy loop: not finite at t = {t:.4f} s", t)
        if k % prob.log_every == 0:
            td = simulate.sines_eval(*prob.dist, nq, t)[0]
            D = accel(plant, q, dq, tau + td) - accel(nominal, q, dq, tau, friction=False)
            rows.append(np.concatenate([[t], q, dq, qd, tau, s, D, z2, k3, q, dq, tau]))   # qm, dqm, tau_cmd: exact sensing
        z1, z2, k3, uf = z1n, z2n, k3n, ufn

        def f(tt, qq, vv):
            return accel(plant, qq, vv, tau + simulate.sines_eval(*prob.dist, nq, tt)[0])
        k1q, k1v = dq, f(t, q, dq)
        k2q, k2v = dq + h / 2 * k1v, f(t + h / 2, q + h / 2 * k1q, dq + h / 2 * k1v)
        k3q, k3v = dq + h / 2 * k2v, f(t + h / 2, q + h / 2 * k2q, dq + h / 2 * k2v)
        k4q, k4v = dq + h * k3v, f(t + h, q + h * k3q, dq + h * k3v)
        q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        dq = dq + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return np.array(rows)


def _python_c_loop(prob: simulate.Problem) -> np.ndarray:
    """run_python over the compiled step and forward dynamics (ctypes CFunction calls)."""
    from ..build import CFunction
    step = CFunction(f"{prob.model}_{prob.controller}_step")
    fwd = CFunction(f"{prob.model}_dynamics_forward")
    return simulate.run_python(prob, step=lambda *a: [v.ravel() for v in step(*a)],
                               forward=lambda *a: fwd(*a)[0].ravel())

def bench_loop(modes: Modes, scen) -> tuple[dict, dict]:
    """loop_s: seconds for the whole 10 s horizon (the Python loops extrapolated from a shorter run
    with --quick), in rounds of C, Python-over-C and NumPy; and the largest log difference to C."""
    prob = simulate.problem(scen, "proposed", 1)
    full = prob.n_steps
    steps = full if modes.py_loop_steps is None else min(full, modes.py_loop_steps)
    short = dataclasses.replace(prob, n_steps=steps)
    runs = {"c": (simulate.run_c, prob, full), "python_c": (_python_c_loop, short, steps),
            "numpy": (numpy_loop, short, steps)}
    simulate.run_c(prob)                                     # compile / load outside the timing
    samples, logs = {k: [] for k in runs}, {}
    for r in range(max(5, modes.loop_repeats)):
        for key, (fn, pr, n) in runs.items():
            if key != "c" and r >= modes.loop_repeats:
                continue
            dt, logs[key] = timed(fn, pr)
            samples[key].append(dt * full / n)
            if key != "c":
                say(f"loop {key}: {dt:.2f} s for {n} samples")
    out = {k: {**stats(v), "steps_run": runs[k][2], "extrapolated": runs[k][2] != full} for k, v in samples.items()}
    check = {"steps": full}
    for key in ("python_c", "numpy"):
        rows = min(len(logs[key]), len(logs["c"]))
        check[key] = float(np.max(np.abs(logs[key][:rows, 1:] - logs["c"][:rows, 1:])))
    return out, check


def bench_compare(modes: Modes, scen) -> dict:
    """The whole comparison: 7 controllers x 5 cases through run_c, in process (libraries warm)."""
    cases = range(1, len(scen.cases) + 1)

    def everything():
        for cid in simulate.CONTROLLER_IDS:
            for case in cases:
                prob = simulate.problem(scen, cid, case)
                simulate.to_trajectory(prob, simulate.run_c(prob), case)

    everything()                                             # compile every loop library once
    samples = [timed(everything)[0] for _ in range(modes.compare_repeats)]
    return {**stats(samples), "runs": len(simulate.CONTROLLER_IDS) * len(cases)}

