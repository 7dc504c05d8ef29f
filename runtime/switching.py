"""The sign laws' switching budget (issue 25 item 4): why a law of SPEC §6 with ``-kw sign(s)``
cannot be tuned on a robot, in numbers.

Sliding needs the switching gain to exceed the lumped disturbance in every joint,
``kw >= max |D_i|`` (D in rad/s^2, as the log holds it: SPEC §5's q''_true - q''_nominal).
Measured along the proposed law's runs of the scenario's cases once it has settled (the arm on the
reference, so D is the reference's, whatever law tracks it), that is a lower bound on the kw any
law that settles must have. Sampled at h, a sliding sign(s) flips from step to step and the torque
``N0(q) u`` swings by up to ``kw sum_j |N0_ij|`` on joint i; it keeps the torque margin
(runtime.tune.TORQUE_MARGIN of each limit) whatever the signs when ``kw <= (margin tau_max,i -
|tau_i|) / sum_j |N0_ij|`` (tau: the proposed law's torque there, the reference's), and even the
most favourable signs need ``kw <= (margin tau_max,i - |tau_i|) / N0_ii``. ``needed > allowed``:
no kw both holds sliding and keeps the margin; the budget is the ratio.
"""
from __future__ import annotations

import numpy as np

from . import metrics
from .problem import problem
from .scenario import Scenario
from .simulate import simulate
from .tune import TORQUE_MARGIN

EVERY = 25          # samples: N0(q) is evaluated at every EVERY-th logged sample after settling


def budget(scen: Scenario) -> dict:
    """kw needed and allowed (module docstring), per joint and overall, over the scenario's cases."""
    robot = scen.robot
    mass = robot.casadi("dynamics_mass")
    lim = np.asarray(scen.tau_max, float)
    n = scen.n
    need = np.zeros(n)
    allow_sum = np.full(n, np.inf)
    allow_diag = np.full(n, np.inf)
    settled = []
    for case in range(1, len(scen.cases) + 1):
        traj = simulate(scen, "proposed", case)
        ts = metrics.settling_times(traj.t, traj.e1, scen.settle_tol)
        if None in ts:
            raise ValueError(f"the proposed law does not settle case {case}: the disturbance on the reference "
                             "is not measured")
        after = traj.t > max(ts)                       # settling time = the last sample out of the band
        settled.append(max(ts))
        need = np.maximum(need, np.abs(traj.D[after]).max(0))
        p_nom = problem(scen, "proposed", case).p_nom
        for k in np.flatnonzero(after)[::EVERY]:
            N0 = np.asarray(mass(traj.q[k], p_nom), float)
            room = TORQUE_MARGIN * lim - np.abs(traj.tau[k])
            allow_sum = np.minimum(allow_sum, room / np.abs(N0).sum(1))
            allow_diag = np.minimum(allow_diag, room / np.diag(N0))
    out = {"robot": robot.name, "joints": list(robot.joints), "margin": TORQUE_MARGIN,
           "needed": need.tolist(), "allowed": allow_sum.tolist(), "allowed_diagonal": allow_diag.tolist(),
           "kw_needed": float(need.max()), "kw_allowed": float(allow_sum.min()),
           "kw_allowed_diagonal": float(allow_diag.min()), "settled_from": settled}
    out["ratio"] = out["kw_needed"] / out["kw_allowed"]
    return out


def describe(b: dict) -> str:
    """One sentence of :func:`budget`'s figures."""
    worst = int(np.argmax(b["needed"]))
    tight = int(np.argmin(b["allowed"]))
    return (f"{b['robot']}: kw needed >= {b['kw_needed']:.3g} rad/s^2 (max |D|, joint {b['joints'][worst]}), "
            f"allowed <= {b['kw_allowed']:.3g} (joint {b['joints'][tight]}; {b['kw_allowed_diagonal']:.3g} with the "
            f"most favourable signs): needed / allowed = {b['ratio']:.2f}")


def _main(argv) -> int:
    from .errors import OneLineParser
    from .robot import from_folder
    from .scenario import load
    ap = OneLineParser(prog=PROG, description=__doc__.split("\n")[0])
    ap.add_argument("--robot", required=True, help="a robot folder made by ftsmc new")
    args = ap.parse_args(argv)
    print(describe(budget(load(robot=from_folder(args.robot)))))
    return 0


PROG = "python -m ftsmc.runtime.switching"


def main(argv=None) -> int:
    """``python -m ftsmc.runtime.switching --robot DIR``: the budget of a robot folder, one line."""
    from .errors import guarded
    return guarded(PROG, _main, argv)


if __name__ == "__main__":
    raise SystemExit(main())
