"""Performance metrics of SPEC §5 and §10, per joint, from a logged trajectory (one definition for
metrics.json, the comparison table and the campaigns' rows).

IAE = int |e1| dt, ITAE = int t |e1| dt, ISV = int tau^2 dt (trapezoid rule over the log);
settling time = last time |e1| > settle_tol (None if still above it at the end), and the same at
1e-2 rad; peak |tau|; time saturated = time with |tau| at the torque limit (0 without limits);
chattering = total variation of tau per second over the last half of the run; chattering_hp = RMS
over the last half of tau minus its 20 ms centred moving average (a high-pass measure: the smooth
torque that tracking the reference needs does not count); observer error = max |D - D_hat| after
the joint settled (None if it did not); observer_rms = RMS of D - D_hat over the last half.

Reaching phase (SPEC §10, needs the controller's gains): rho = ds/de2 along the run (lam2 b
|e2|^(b-1) for the arctan surface); reach_time = first time |s| < REACH_TOL; min_rho = min of rho
before it; reach_rescaled = int_0^reach_time rho dt; reach_ratio = reach_rescaled / T*, T* the least
reaching bound of SPEC §4 with rho_min = 1 (for laws with the kap1/kap2 power terms). The bound
holds in rescaled time when reach_ratio <= 1. Metrics are only as fine as the log: runs used for
metrics log every sample.
"""
from __future__ import annotations

import math

import numpy as np
from scipy import special
from scipy.ndimage import uniform_filter1d

KEYS = ("IAE", "ITAE", "ISV", "settling_time", "settling_time_1e-2", "peak_tau", "time_saturated",
        "chattering", "chattering_hp", "observer_error", "observer_rms", "min_rho", "reach_time", "reach_rescaled",
        "reach_ratio")
TABLE_KEYS = ("IAE", "ITAE", "ISV", "settling_time", "chattering", "chattering_hp", "observer_error")
"""The columns of Table II (the paper's indices plus the high-pass chattering measure)."""

REACH_TOL = 1e-3          # |s| below which the reaching phase counts as complete
HP_WINDOW = 0.02          # s, moving-average window of chattering_hp


def settling_times(t: np.ndarray, e1: np.ndarray, tol: float) -> list[float | None]:
    out = []
    for j in range(e1.shape[1]):
        above = np.nonzero(np.abs(e1[:, j]) > tol)[0]
        if above.size and above[-1] == len(t) - 1:
            out.append(None)
        else:
            out.append(float(t[above[-1]]) if above.size else 0.0)
    return out


def rho(controller: str, gains: dict, e2: np.ndarray) -> np.ndarray | None:
    """ds/de2 of the controller's surface along e2 (the factor between s' and the reaching law)."""
    if controller.startswith(("proposed", "ftdo", "sto", "ndo")):
        return gains["lam2"] * gains["b"] * np.abs(e2) ** (gains["b"] - 1)
    if controller.startswith("nftsmc"):
        return gains["d2"] * gains["h2"] * np.abs(e2) ** (gains["h2"] - 1)
    if controller.startswith(("ftntsmc", "ntsmc")):
        r = gains["p"] / gains["q"]
        return r / gains["beta"] * np.abs(e2) ** (r - 1)
    return None


def reach_least_time(kap1: float, kap2: float, nu1: float, nu2: float, n: int, rho_min: float = 1.0) -> float:
    """T* of the reaching phase (SPEC §4: Lemma 3 onto Lemma 1 with gamma = 1, Gamma form).

    Equal to derive.bounds.reaching_bound(...).T_least (a test checks); here without SymPy."""
    p, k = (1 + nu1) / 2, (1 + nu2) / 2
    alpha, beta = rho_min * kap1 * 2**p, rho_min * kap2 * n ** (1 - k) * 2**k
    m_p, m_k = (1 - p) / (k - p), (k - 1) / (k - p)
    return math.exp(special.gammaln(m_p) + special.gammaln(m_k) - math.log(alpha) - math.log(k - p)
                    + m_p * (math.log(alpha) - math.log(beta)))


def _reaching(traj, gains: dict | None) -> dict[str, list]:
    n = traj.q.shape[1]
    none = {k: [None] * n for k in ("min_rho", "reach_time", "reach_rescaled", "reach_ratio")}
    if gains is None:
        return none
    r = rho(traj.controller, gains, traj.dq - _dqd(traj))
    if r is None:
        return none
    has_power = all(k in gains for k in ("kap1", "kap2", "nu1", "nu2"))
    t_star = reach_least_time(gains["kap1"], gains["kap2"], gains["nu1"], gains["nu2"], n) if has_power else None
    out = {k: [] for k in none}
    for j in range(n):
        below = np.nonzero(np.abs(traj.s[:, j]) < REACH_TOL)[0]
        if not below.size:
            for k in out:
                out[k].append(None)
            continue
        i = int(below[0])
        out["reach_time"].append(float(traj.t[i]))
        out["min_rho"].append(float(r[:i, j].min()) if i else None)
        resc = float(np.trapezoid(r[:i + 1, j], traj.t[:i + 1])) if i else 0.0
        out["reach_rescaled"].append(resc)
        out["reach_ratio"].append(None if t_star is None else resc / t_star)
    return out


def _dqd(traj) -> np.ndarray:
    """qd' as logged (exact), else by differences of qd."""
    return traj.dqd if getattr(traj, "dqd", None) is not None else np.gradient(traj.qd, traj.t, axis=0)


def compute(traj, settle_tol: float = 1e-3, gains: dict | None = None,
            tau_max: np.ndarray | None = None) -> dict[str, list]:
    """The metrics of ``traj`` as ``{name: [value per joint]}`` (KEYS order).

    ``gains``: the controller's parameter values by name (for rho and the reach check; without
    them those four are None). ``tau_max``: torque limits per joint (None or inf: no limit)."""
    t, e1, tau = traj.t, traj.e1, traj.tau
    if len(t) < 2:
        raise ValueError("trajectory needs at least two samples")
    n = e1.shape[1]
    ts = settling_times(t, e1, settle_tol)
    half = t >= t[-1] / 2
    span = t[half][-1] - t[half][0]
    obs = []
    for j, tj in enumerate(ts):
        after = t > tj if tj is not None else np.zeros_like(t, bool)
        obs.append(float(np.max(np.abs(traj.D[after, j] - traj.D_hat[after, j]))) if after.any() else None)
    dt = np.diff(t, append=t[-1] + (t[-1] - t[-2]))
    if tau_max is None:
        sat = [0.0] * n
    else:
        lim = np.broadcast_to(np.asarray(tau_max, float), (n,))
        sat = [float(dt[np.abs(tau[:, j]) >= lim[j]].sum()) for j in range(n)]
    w = 2 * int(round(HP_WINDOW / traj.dt / 2)) + 1              # odd: centred
    smooth = uniform_filter1d(tau, size=w, axis=0, mode="nearest")
    full = half & (np.arange(len(t)) < len(t) - w // 2)          # windows inside the run only
    hp = np.sqrt(np.mean((tau - smooth)[full if full.any() else half] ** 2, axis=0))
    out = {
        "IAE": np.trapezoid(np.abs(e1), t, axis=0).tolist(),
        "ITAE": np.trapezoid(t[:, None] * np.abs(e1), t, axis=0).tolist(),
        "ISV": np.trapezoid(tau**2, t, axis=0).tolist(),
        "settling_time": ts,
        "settling_time_1e-2": settling_times(t, e1, 1e-2),
        "peak_tau": np.abs(tau).max(0).tolist(),
        "time_saturated": sat,
        "chattering": (np.abs(np.diff(tau[half], axis=0)).sum(0) / span).tolist(),
        "chattering_hp": hp.tolist(),
        "observer_error": obs,
        "observer_rms": np.sqrt(np.mean((traj.D - traj.D_hat)[half] ** 2, axis=0)).tolist(),
    }
    out.update(_reaching(traj, gains))
    return {k: out[k] for k in KEYS}
