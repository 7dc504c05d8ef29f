"""Performance metrics of SPEC §5, per joint, from a logged trajectory.

IAE = int |e1| dt, ITAE = int t |e1| dt, ISV = int tau^2 dt (trapezoid rule over the log);
settling time = last time |e1| > settle_tol (None if still above it at the end);
chattering = total variation of tau per second over the last half of the run;
observer error = max |D - D_hat| after the joint settled (None if it did not).
Metrics are only as fine as the log: experiments log every sample for them.
"""
from __future__ import annotations

import numpy as np

KEYS = ("IAE", "ITAE", "ISV", "settling_time", "chattering", "observer_error")


def settling_times(t: np.ndarray, e1: np.ndarray, tol: float) -> list[float | None]:
    out = []
    for j in range(e1.shape[1]):
        above = np.nonzero(np.abs(e1[:, j]) > tol)[0]
        if above.size and above[-1] == len(t) - 1:
            out.append(None)
        else:
            out.append(float(t[above[-1]]) if above.size else 0.0)
    return out


def compute(traj, settle_tol: float = 1e-3) -> dict[str, list]:
    """The SPEC §5 metrics of ``traj`` as ``{name: [value per joint]}``."""
    t, e1, tau = traj.t, traj.e1, traj.tau
    if len(t) < 2:
        raise ValueError("trajectory needs at least two samples")
    ts = settling_times(t, e1, settle_tol)
    half = t >= t[-1] / 2
    span = t[half][-1] - t[half][0]
    obs = []
    for j, tj in enumerate(ts):
        after = t > tj if tj is not None else np.zeros_like(t, bool)
        obs.append(float(np.max(np.abs(traj.D[after, j] - traj.D_hat[after, j]))) if after.any() else None)
    return {
        "IAE": np.trapezoid(np.abs(e1), t, axis=0).tolist(),
        "ITAE": np.trapezoid(t[:, None] * np.abs(e1), t, axis=0).tolist(),
        "ISV": np.trapezoid(tau**2, t, axis=0).tolist(),
        "settling_time": ts,
        "chattering": (np.abs(np.diff(tau[half], axis=0)).sum(0) / span).tolist(),
        "observer_error": obs,
    }
