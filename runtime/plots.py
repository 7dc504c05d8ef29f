"""Figures of the paper's Section IV (Figs. 3-18, Table II) from :class:`Trajectory` objects.

Matplotlib's object API only (``matplotlib.figure.Figure``, PNG through Agg): no pyplot, no screen,
and no change to the backend of whoever imports this module (a notebook keeps its inline backend).
Every function writes PNGs into ``out_dir`` (created if missing) and returns their paths.

File names and the paper figures they stand for (captions of Figs. 3-18 in the paper's text):

``single_run_figures(traj, out_dir)``: one run, the proposed controller, case 1

    fig03_position_tracking.png       Fig. 3   q vs qd per joint, inset zoom on 0-2 s
    fig04_velocity_tracking.png       Fig. 4   q' vs qd' per joint, inset zoom on 0-2 s
    fig05_tracking_errors.png         Fig. 5   e1 (inset near the settling time), |e1| on a log
                                               scale with the settle_tol threshold, e2 = q' - qd'
    fig06_control_torques.png         Fig. 6   tau per joint, inset detail of a steady-state window
    fig07_sliding_variables.png       Fig. 7   s per joint, inset near the settling time
    fig08_disturbance_estimation.png  Fig. 8   D vs D_hat, and the estimation error D - D_hat (inset)
    fig08b_adaptive_gain.png          (Remark 2; only when the run has an adaptive k3)  k3 per joint

``cases_figures(trajs, out_dir)``: the five initial states of the paper, overlaid

    fig09_cases_position_tracking.png Fig. 9   q per case and qd, inset zoom on 0-2 s
    fig10_cases_position_errors.png   Fig. 10  e1 per case (inset), |e1| log with the threshold
    fig11_cases_velocity_tracking.png Fig. 11  q' per case and qd'
    fig12_cases_velocity_errors.png   Fig. 12  e2 per case (inset)
    fig13_cases_control_torques.png   Fig. 13  tau per case (inset steady-state detail)
    fig13b_cases_settling_times.png   (beyond the paper) settling time per case and joint, bars

``compare_figures(trajs, out_dir)``: the controllers of SPEC section 6, overlaid

    fig14_compare_position_tracking.png  Fig. 14  q per controller and qd, inset zoom on 0-2 s
    fig15_compare_velocity_tracking.png  Fig. 15  q' per controller and qd'
    fig16_compare_position_errors.png    Fig. 16  e1 per controller (inset), |e1| log, threshold
    fig16b_compare_sliding_variables.png (beyond the paper) |s| per controller, log scale; the
                                         surfaces differ, so compare convergence, not values
    fig17_compare_control_torques.png    Fig. 17  tau, small multiples (controller x joint), each
                                         with an inset steady-state detail where chattering shows
    fig18_compare_observer_errors.png    Fig. 18  D - D_hat of the observer-based controllers
                                         (inset), |D - D_hat| on a log scale
    table2_compare_indices.png           Table II IAE, ITAE, ISV (+ settling time, chattering) bars

Units: q in rad, q' in rad/s, tau in N m, t in s; D and D_hat are accelerations
(q'' = f0 + D, SPEC (13)) in rad/s^2; s is the surface value (rad-like, no unit shown).
The velocity reference qd' is not logged; it is the derivative of the logged qd (second-order
central differences, error ~ dt^2 |qd'''| / 6, below 1e-6 rad/s for the default log step).

Indices (bar charts) come from the caller's ``metrics=`` argument when given (pass the
``metrics.compute`` results of full-rate runs when the trajectories plotted are decimated: the
chattering index depends on the sampling), else from ``metrics.compute`` on the trajectories given.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from . import metrics

__all__ = ["single_run_figures", "cases_figures", "compare_figures", "indices", "controller_color", "controller_style",
           "draw", "envelope", "styled",
           "case_label", "CONTROLLER_COLORS", "CONTROLLER_NAMES", "OBSERVER_IDS"]

#: One colour per controller id, the same in every figure.
CONTROLLER_COLORS = {
    "proposed": "#d62728",   # red: the paper's FTNFTSMC + AFTDO
    "ftdo": "#1f77b4",
    "sto": "#2ca02c",
    "ndo": "#9467bd",
    "nftsmc": "#ff7f0e",
    "ftntsmc": "#8c564b",
    "ntsmc": "#e377c2",
}
#: Legend names: the id plus what it is (SPEC section 6).
CONTROLLER_NAMES = {
    "proposed": "proposed (NFTSM + AFTDO)",
    "ftdo": "ftdo (NFTSM + FTDO)",
    "sto": "sto (NFTSM + STO)",
    "ndo": "ndo (NFTSM + NDO)",
    "nftsmc": "nftsmc",
    "ftntsmc": "ftntsmc",
    "ntsmc": "ntsmc",
}
#: One line style and marker per controller, so that overlapping curves stay visible.
CONTROLLER_STYLES = {
    "proposed": ("-", "o"),
    "ftdo": ("--", "s"),
    "sto": (":", "^"),
    "ndo": ("-.", "D"),
    "nftsmc": ((0, (5, 1, 1, 1)), "v"),
    "ftntsmc": ((0, (3, 1, 1, 1, 1, 1)), "P"),
    "ntsmc": ((0, (1, 1)), "X"),
}
OBSERVER_IDS = ("proposed", "ftdo", "sto", "ndo")
_CYCLE = ["#17becf", "#bcbd22", "#7f7f7f", "#393b79", "#637939", "#8c6d31", "#843c39"]
_CASE_COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2"]
_REF = dict(color="k", ls="--", lw=1.0)
_DPI = 120
_INSET_BOX = {"upper": [0.52, 0.56, 0.45, 0.36], "lower": [0.52, 0.2, 0.45, 0.36]}
_INSET_LABELS = 0.1        # of the axes height: the inset's own tick labels, below its box
ENVELOPE = "min/max per pixel column"


# ----------------------------------------------------------------------------------------------
# data helpers

def controller_color(cid: str, i: int = 0) -> str:
    return CONTROLLER_COLORS.get(cid, _CYCLE[i % len(_CYCLE)])


def controller_style(cid: str, i: int = 0) -> dict:
    """Line style and marker of a controller (a *_bl variant shares its base law's, thinner)."""
    ls, marker = CONTROLLER_STYLES.get(cid.removesuffix("_bl"), (_STYLES[i % len(_STYLES)], "o"))
    return {"ls": ls, "marker": marker}


_STYLES = ("-", "--", ":", "-.")


def envelope(t: np.ndarray, y: np.ndarray, t0: float, t1: float, columns: int):
    """(bin centres, min, max) of y over ``columns`` equal bins of [t0, t1]: every sample counts,
    so a signal that switches faster than the pixels is drawn as the band it fills, not aliased."""
    m = (t >= t0) & (t <= t1) & np.isfinite(y)
    t, y = t[m], y[m]
    if not t.size:
        return t, y, y
    k = np.minimum(((t - t0) / (t1 - t0) * columns).astype(int), columns - 1)
    edges = np.flatnonzero(np.diff(k)) + 1
    starts = np.concatenate([[0], edges])
    lo, hi = np.minimum.reduceat(y, starts), np.maximum.reduceat(y, starts)
    centre = t0 + (k[starts] + 0.5) * (t1 - t0) / columns
    return centre, lo, hi


def _columns(ax) -> int:
    """Pixel columns of an axes in the saved PNG (before layout: at least as many as after)."""
    fig = ax.get_figure()
    return max(8, int(np.ceil(ax.get_position().width * fig.get_figwidth() * _DPI)))


def _dqd(traj) -> np.ndarray:
    """qd' from the logged qd (see the module docstring)."""
    if len(traj.t) < 3:
        return np.zeros_like(traj.qd)
    return np.gradient(traj.qd, traj.t, axis=0, edge_order=2)


def _e2(traj) -> np.ndarray:
    return traj.dq - _dqd(traj)


def _horizon(traj) -> float:
    """End of the run: the last row's time plus one row interval."""
    return float(traj.t[-1] + traj.dt) if len(traj.t) else 0.0


def _settling(traj, tol: float) -> list[float]:
    """Settling time per joint (metrics.settling_times; NaN when not settled)."""
    return [np.nan if v is None else v for v in metrics.settling_times(traj.t, traj.e1, tol)]


def indices(traj, settle_tol: float = 1e-3) -> dict[str, list]:
    """IAE, ITAE, ISV, settling_time, chattering, observer_error per joint (metrics.compute)."""
    return metrics.compute(traj, settle_tol=settle_tol)


def case_label(traj, k: int | None = None) -> str:
    """"case k: q0=[..], dq0=[..]" from the first logged row (the initial state)."""
    k = traj.case if k is None else k
    fmt = lambda v: "[" + ", ".join(f"{x:g}" for x in v) + "]"
    if len(traj.t) == 0:
        return f"case {k}"
    return f"case {k}: q0={fmt(traj.q[0])}, dq0={fmt(traj.dq[0])}"


# ----------------------------------------------------------------------------------------------
# plotting helpers

def _figure(nrows: int, ncols: int, width: float = 5.2, height: float = 2.9) -> tuple[Figure, np.ndarray]:
    fig = Figure(figsize=(width * ncols, height * nrows), layout="constrained")
    return fig, fig.subplots(nrows, ncols, squeeze=False)


def _legend(fig: Figure, ncols: int = 4):
    """One legend for the figure, below the panels: every distinct label of its axes."""
    seen = {}
    for ax in fig.axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if not lab.startswith("_"):
                seen.setdefault(lab, h)
    if seen:
        fig.legend(list(seen.values()), list(seen), loc="outside lower center", ncols=min(ncols, len(seen)),
                   fontsize=8, frameon=False)


def _save(fig: Figure, out_dir: Path, name: str, legend: bool = True) -> Path:
    if legend:
        _legend(fig)
    path = out_dir / name
    fig.savefig(path, dpi=_DPI)
    return path


def draw(ax, series, log: bool = False, window=None):
    """series: list of (t, y, kwargs); on a log axis |y| is drawn. A series with ``envelope=True``
    in its kwargs is drawn as its min/max envelope per pixel column over ``window`` (default: its
    whole span) when it has more samples there than the axes has columns."""
    for t, y, kw in series:
        kw = dict(kw)
        v = np.abs(y) if log else y
        if kw.pop("envelope", False):
            t0, t1 = window if window is not None else (t[0], t[-1])
            cols = _columns(ax)
            if np.count_nonzero((t >= t0) & (t <= t1)) > cols:
                tc, lo, hi = envelope(t, v, t0, t1, cols)
                ax.fill_between(tc, lo, hi, step="mid", color=kw.get("color"), alpha=0.45, lw=0,
                                zorder=kw.get("zorder"))
                t, v = tc, (lo + hi) / 2                      # markers (if any) on the band's middle
                _markers(ax, t, v, kw)
                ax.plot(tc, hi, drawstyle="steps-mid", **{**kw, "lw": 0.6})
                ax.plot(tc, lo, drawstyle="steps-mid", **{**kw, "lw": 0.6, "label": "_"})
                continue
        _markers(ax, t, v, kw)
        ax.plot(t, v, **kw)


def _markers(ax, t, v, kw: dict) -> None:
    """Markers of a series with ``markevery=(start, step)`` (fractions of its samples) drawn on
    their own above every line, so that a curve hidden under another still shows; ``kw`` keeps
    one marker at the first sample (for the legend)."""
    if not isinstance(kw.get("markevery"), tuple):
        return
    a, b = kw.pop("markevery")
    k = slice(int(a * len(t)), None, max(1, int(b * len(t))))
    marks = {key: kw[key] for key in ("marker", "ms", "mfc") if key in kw}
    if "marker" in marks:
        ax.plot(t[k], v[k], ls="none", color=kw.get("color"), zorder=20, **marks)
        kw["markevery"] = [0]


def _window_limits(series, window, log: bool = False):
    lo, hi = np.inf, -np.inf
    for t, y, _ in series:
        m = (t >= window[0]) & (t <= window[1])
        if m.any():
            v = np.abs(y[m]) if log else y[m]
            v = v[np.isfinite(v)]
            if log:
                v = v[v > 0]
            if v.size:
                lo, hi = min(lo, v.min()), max(hi, v.max())
    if not np.isfinite(lo):
        return None
    if log:
        return lo / 1.5, hi * 1.5
    pad = 0.08 * (hi - lo) or 0.05 * max(abs(hi), 1e-12)
    return lo - pad, hi + pad


def _inset(ax, series, window, log: bool = False, where: str | None = None):
    """A zoom inset re-drawing ``series`` on ``window`` (t0, t1), y fitted to the data there.

    The inset goes in the right half of the axes, upper or lower; the main axes' y range is widened
    (the smaller widening of the two) so that no data point lies under the inset."""
    if window is None or window[1] <= window[0]:
        return None
    ylim = _window_limits(series, window, log)
    if ylim is None:
        return None
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    f = (lambda v: np.log10(np.maximum(v, 1e-300))) if log else (lambda v: v)
    inv = (lambda v: 10.0 ** v) if log else (lambda v: v)
    lo, hi = f(y0), f(y1)
    under = []                                   # data values in the insets' x span (right half)
    for t, y, _ in series:
        fx = (t - x0) / (x1 - x0)
        yy = np.abs(y) if log else y
        m = (fx >= _INSET_BOX["upper"][0] - 0.02) & np.isfinite(yy) & ((yy > 0) if log else True)
        under.append(f(yy[m]))
    under = np.concatenate(under) if under else np.array([])
    options = {}
    if under.size:
        top, bottom = under.max(), under.min()
        gap = 0.04                               # of the axes height, between data and inset
        ub = _INSET_BOX["upper"][1] - _INSET_LABELS - gap          # the upper inset's tick labels hang below it
        lb = _INSET_BOX["lower"][1] + _INSET_BOX["lower"][3] + gap
        options["upper"] = (lo, max(hi, lo + (top - lo) / ub))          # data below the upper inset
        options["lower"] = (min(lo, hi - (hi - bottom) / (1 - lb)), hi)  # data above the lower inset
    if where is None:
        where = min(options, key=lambda k: options[k][1] - options[k][0]) if options else "upper"
    if where in options:
        ax.set_ylim(inv(options[where][0]), inv(options[where][1]))
    ins = ax.inset_axes(_INSET_BOX[where])
    draw(ins, series, log, window)
    if log:
        ins.set_yscale("log")
    ins.set_xlim(*window)
    ins.set_ylim(*ylim)
    ins.tick_params(labelsize=7)
    ins.grid(True, alpha=0.3)
    ax.indicate_inset_zoom(ins, edgecolor="0.4")
    return ins


def _joint_panels(axes_row, traj_series, ylabel: str, *, title: str | None = None,
                  window=None, log: bool = False, tol: float | None = None):
    """One subplot per joint; ``traj_series(j)`` gives the series of joint j.

    Optional zoom inset on ``window``, log |y| scale, a dotted threshold line at ``tol``."""
    for j, ax in enumerate(axes_row):
        series = traj_series(j)
        draw(ax, series, log)
        if log:
            ax.set_yscale("log")
        if tol is not None:
            ax.axhline(tol, color="0.3", ls=":", lw=1.0, label=f"{tol:g} rad threshold")
        ax.set_xlabel("t (s)")
        ax.set_ylabel(ylabel.format(j=j + 1))
        ax.set_title(f"joint {j + 1}" + (f": {title}" if title else ""), fontsize=10)
        ax.grid(True, alpha=0.3)
        if series:
            ax.set_xlim(min(s[0][0] for s in series), max(s[0][-1] for s in series))
        if log:
            lim = _window_limits(series, (-np.inf, np.inf), log=True)
            if lim is not None:
                ax.set_ylim(max(lim[0], 1e-12), lim[1])
        if window is not None:
            _inset(ax, series, window(j) if callable(window) else window, log)


def _zoom_start(trajs) -> tuple[float, float]:
    T = max(_horizon(tr) for tr in trajs)
    return (0.0, min(2.0, T))


def _zoom_settle(trajs, tol):
    """Per joint, the span of the settling times: where the errors meet the threshold."""
    T = max(_horizon(tr) for tr in trajs)
    ts = np.array([_settling(tr, tol) for tr in trajs])     # runs x joints

    def window(j):
        lo, hi = ts[:, j].min(), ts[:, j].max()
        if hi <= 0:
            return _zoom_start(trajs)
        return (0.6 * lo, min(T, 1.25 * hi + 0.1))
    return window


def _zoom_detail(trajs) -> tuple[float, float]:
    """A steady-state window, 5 % of the horizon from its middle (5.0-5.5 s for 10 s)."""
    T = max(_horizon(tr) for tr in trajs)
    return (0.5 * T, 0.55 * T)


def _zoom_after(trajs) -> tuple[float, float]:
    T = max(_horizon(tr) for tr in trajs)
    return (min(0.5, 0.25 * T), T)


def _prepare(out_dir) -> Path:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return out


def _overlay(items, field, ref=None, envelope: bool = False):
    """Series for joint j of several labelled runs: items = [(label, colour, traj)] or
    [(label, colour, traj, style kwargs)] (line style, marker: see :func:`_styled`)."""
    def series(j):
        out = [(it[2].t, field(it[2])[:, j], dict(color=it[1], lw=1.2, label=it[0], envelope=envelope,
                                                  **(it[3] if len(it) > 3 else {})))
               for it in items]
        if ref is not None:
            tr = items[0][2]
            out.append((tr.t, ref(tr)[:, j], dict(_REF, label="reference")))
        return out
    return series


def styled(keys: list[str], n: int) -> list[dict]:
    """Per run: its controller's line style, a marker every tenth of the samples (offset per run,
    so that markers of overlapping curves do not coincide), the first drawn last (on top)."""
    out = []
    for i, k in enumerate(keys):
        st = controller_style(k, i)
        out.append({"ls": st["ls"], "marker": st["marker"], "ms": 4, "mfc": "none",
                    "markevery": (0.1 * i / max(n, 1), 0.1), "zorder": 2 + n - i})
    return out


def _sampling(traj) -> str:
    """How a torque panel is drawn, for the caption."""
    return f"tau: {ENVELOPE} of all samples, every {traj.dt * 1e3:.3g} ms"


def _fmt(v: float) -> str:
    if not np.isfinite(v):
        return "n/a"
    return f"{v:.3g}"


def _bars(ax, groups: list[str], values: np.ndarray, colors: list[str], joint_names: list[str], ylabel: str,
          nan_text: str = "n/a"):
    """Grouped bars: one group per entry of ``groups``, one bar per joint (hatched by joint)."""
    ng, nj = values.shape
    width = 0.8 / nj
    hatches = ["", "//", "..", "xx"]
    x = np.arange(ng)
    for j in range(nj):
        v = values[:, j]
        shown = np.where(np.isfinite(v), v, 0.0)
        bars = ax.bar(x + (j - (nj - 1) / 2) * width, shown, width, color=colors, edgecolor="k",
                      hatch=hatches[j % len(hatches)], label=joint_names[j], alpha=0.85)
        for b, val in zip(bars, v):
            x_mid = b.get_x() + b.get_width() / 2
            at = ((x_mid, b.get_height()), "data") if np.isfinite(val) else ((x_mid, 0.0), ("data", "axes fraction"))
            ax.annotate(_fmt(val) if np.isfinite(val) else nan_text, at[0], xycoords=at[1], ha="center", va="bottom", fontsize=6,
                        rotation=90 if ng > 5 else 0, xytext=(0, 2), textcoords="offset points")
    ax.set_xticks(x, groups, rotation=30 if ng > 5 else 0, ha="right" if ng > 5 else "center", fontsize=8)
    ax.set_ylabel(ylabel)
    ax.margins(y=0.25)
    ax.grid(True, axis="y", alpha=0.3)
    # legend by hatch only
    from matplotlib.patches import Patch
    ax.legend(handles=[Patch(facecolor="white", edgecolor="k", hatch=hatches[j % len(hatches)], label=joint_names[j])
                       for j in range(nj)], fontsize=7)


# ----------------------------------------------------------------------------------------------
# Figs. 3-8

def single_run_figures(traj, out_dir, settle_tol: float = 1e-3, metrics: dict | None = None) -> list[Path]:
    """Figs. 3-8 (+ 8b when the run has an adaptive gain) for one run.

    ``metrics``: metrics.compute of the full-rate run, for the settling times marked in Fig. 5
    (a decimated log would place them up to one log step early)."""
    out = _prepare(out_dir)
    n = traj.q.shape[1]
    t = traj.t
    name = CONTROLLER_NAMES.get(traj.controller, traj.controller)
    col = controller_color(traj.controller)
    paths = []
    suptitle = lambda what: f"{what} ({name}, case {traj.case})"

    fig, ax = _figure(1, n)
    _joint_panels(ax[0], lambda j: [(t, traj.q[:, j], dict(color=col, lw=1.4, label="q (measured)")),
                                    (t, traj.qd[:, j], dict(_REF, label="qd (reference)"))],
                  "position (rad)", window=_zoom_start([traj]))
    fig.suptitle(suptitle("Fig. 3: position tracking"))
    paths.append(_save(fig, out, "fig03_position_tracking.png"))

    dqd = _dqd(traj)
    fig, ax = _figure(1, n)
    _joint_panels(ax[0], lambda j: [(t, traj.dq[:, j], dict(color=col, lw=1.4, label="q' (measured)")),
                                    (t, dqd[:, j], dict(_REF, label="qd' (reference)"))],
                  "velocity (rad/s)", window=_zoom_start([traj]))
    fig.suptitle(suptitle("Fig. 4: velocity tracking"))
    paths.append(_save(fig, out, "fig04_velocity_tracking.png"))

    ts = (_settling(traj, settle_tol) if metrics is None
          else [np.nan if v is None else v for v in metrics["settling_time"]])
    e2 = _e2(traj)
    fig, ax = _figure(3, n)
    _joint_panels(ax[0], lambda j: [(t, traj.e1[:, j], dict(color=col, lw=1.2, label="e1 = q - qd"))],
                  "e1 (rad)", window=_zoom_settle([traj], settle_tol))
    _joint_panels(ax[1], lambda j: [(t, traj.e1[:, j], dict(color=col, lw=1.2, label="|e1|"))],
                  "|e1| (rad)", log=True, tol=settle_tol, title="log scale")
    for j in range(n):
        if not np.isfinite(ts[j]):
            ax[1, j].text(0.98, 0.95, f"not settled to {settle_tol:g} rad by the end of the run", ha="right",
                          va="top", fontsize=8, transform=ax[1, j].transAxes)
            continue
        ax[1, j].axvline(ts[j], color="0.3", ls="--", lw=0.8)
        ax[1, j].annotate(f"settled at {ts[j]:.3g} s", (ts[j], settle_tol), xytext=(5, 8),
                          textcoords="offset points", fontsize=8)
    _joint_panels(ax[2], lambda j: [(t, e2[:, j], dict(color=col, lw=1.2, label="e2 = q' - qd'"))],
                  "e2 (rad/s)", window=_zoom_settle([traj], settle_tol))
    fig.suptitle(suptitle("Fig. 5: tracking errors"))
    paths.append(_save(fig, out, "fig05_tracking_errors.png"))

    fig, ax = _figure(1, n)
    _joint_panels(ax[0], lambda j: [(t, traj.tau[:, j], dict(color=col, lw=1.0, label="tau", envelope=True))],
                  "torque (N m)", window=_zoom_detail([traj]))
    fig.suptitle(suptitle("Fig. 6: control torques (inset: steady-state detail)") + f"\n{_sampling(traj)}")
    paths.append(_save(fig, out, "fig06_control_torques.png"))

    fig, ax = _figure(2, n)
    _joint_panels(ax[0], lambda j: [(t, traj.s[:, j], dict(color=col, lw=1.2, label="s"))],
                  "s", window=_zoom_settle([traj], settle_tol))
    _joint_panels(ax[1], lambda j: [(t, traj.s[:, j], dict(color=col, lw=1.0, label="|s|"))],
                  "|s|", log=True, title="log scale")
    fig.suptitle(suptitle("Fig. 7: sliding variables"))
    paths.append(_save(fig, out, "fig07_sliding_variables.png"))

    err = traj.D - traj.D_hat
    fig, ax = _figure(2, n)
    _joint_panels(ax[0], lambda j: [(t, traj.D[:, j], dict(color="k", lw=1.2, label="D (true)")),
                                    (t, traj.D_hat[:, j], dict(color=col, lw=1.0, ls="--", label="D_hat (estimate)"))],
                  "D, D_hat (rad/s²)", window=_zoom_start([traj]))
    _joint_panels(ax[1], lambda j: [(t, err[:, j], dict(color=col, lw=1.0, label="D - D_hat"))],
                  "D - D_hat (rad/s²)", window=_zoom_after([traj]), title="estimation error")
    fig.suptitle(suptitle("Fig. 8: lumped disturbance and its estimate"))
    paths.append(_save(fig, out, "fig08_disturbance_estimation.png"))

    if traj.k3 is not None:
        fig, ax = _figure(1, n)
        _joint_panels(ax[0], lambda j: [(t, traj.k3[:, j], dict(color=col, lw=1.2, label="k3 (adaptive gain)"))],
                      "k3 (rad/s³)")
        fig.suptitle(suptitle("AFTDO adaptive gain k3 (Remark 2)"))
        paths.append(_save(fig, out, "fig08b_adaptive_gain.png"))
    return paths


# ----------------------------------------------------------------------------------------------
# Figs. 9-13

def cases_figures(trajs, out_dir, labels: list[str] | None = None, settle_tol: float = 1e-3,
                  metrics: list[dict] | None = None) -> list[Path]:
    """Figs. 9-13 and a settling-time bar chart for runs from different initial states.

    ``labels`` default to "case k: q0=[..], dq0=[..]" (from each run's first row); ``metrics``, one
    ``metrics.compute`` dict per run, replaces the indices computed here from the (maybe
    decimated) trajectories."""
    trajs = list(trajs)
    if not trajs:
        raise ValueError("cases_figures needs at least one trajectory")
    out = _prepare(out_dir)
    labels = list(labels) if labels is not None else [case_label(tr) for tr in trajs]
    if len(labels) != len(trajs):
        raise ValueError(f"{len(labels)} labels for {len(trajs)} trajectories")
    items = [(lab, _CASE_COLORS[i % len(_CASE_COLORS)], tr) for i, (lab, tr) in enumerate(zip(labels, trajs))]
    n = trajs[0].q.shape[1]
    name = CONTROLLER_NAMES.get(trajs[0].controller, trajs[0].controller)
    paths = []

    specs = [
        ("fig09_cases_position_tracking.png", "Fig. 9: position tracking", lambda tr: tr.q, lambda tr: tr.qd,
         "position (rad)", _zoom_start(trajs)),
        ("fig10_cases_position_errors.png", "Fig. 10: position tracking errors", lambda tr: tr.e1, None,
         "e1 (rad)", _zoom_settle(trajs, settle_tol)),
        ("fig11_cases_velocity_tracking.png", "Fig. 11: velocity tracking", lambda tr: tr.dq, _dqd,
         "velocity (rad/s)", _zoom_start(trajs)),
        ("fig12_cases_velocity_errors.png", "Fig. 12: velocity tracking errors", _e2, None,
         "e2 (rad/s)", _zoom_settle(trajs, settle_tol)),
        ("fig13_cases_control_torques.png", "Fig. 13: control torques (inset: steady-state detail)",
         lambda tr: tr.tau, None, "torque (N m)", _zoom_detail(trajs)),
    ]
    for fname, title, field, ref, ylabel, window in specs:
        log_row = fname.startswith("fig10")
        fig, ax = _figure(2 if log_row else 1, n, height=3.4)
        _joint_panels(ax[0], _overlay(items, field, ref, envelope=fname.startswith("fig13")), ylabel, window=window)
        if log_row:
            _joint_panels(ax[1], _overlay(items, field), "|e1| (rad)", log=True, tol=settle_tol,
                          title="log scale")
        fig.suptitle(f"{title} from {len(trajs)} initial states ({name})"
                     + (f"\n{_sampling(trajs[0])}" if fname.startswith("fig13") else ""))
        paths.append(_save(fig, out, fname))

    if metrics is not None and len(metrics) != len(trajs):
        raise ValueError(f"{len(metrics)} metrics for {len(trajs)} trajectories")
    idx = list(metrics) if metrics is not None else [indices(tr, settle_tol) for tr in trajs]
    ts = np.array([m["settling_time"] for m in idx], float)
    fig, ax = _figure(1, 1, width=1.2 * len(trajs) + 3.5, height=3.6)
    _bars(ax[0, 0], [lab.split(":")[0] for lab in labels], ts, [c for _, c, _ in items],
          [f"joint {j + 1}" for j in range(n)], "settling time (s)", nan_text="not settled")
    ax[0, 0].set_title(f"settling time (|e1| <= {settle_tol:g} rad from then on), {name}", fontsize=10)
    paths.append(_save(fig, out, "fig13b_cases_settling_times.png", legend=False))
    return paths


# ----------------------------------------------------------------------------------------------
# Figs. 14-18 and Table II

def compare_figures(trajs: dict, out_dir, settle_tol: float = 1e-3, metrics: dict | None = None) -> list[Path]:
    """Figs. 14-18 and the Table II bar chart for runs of different controllers (label -> run).

    ``metrics`` (label -> ``metrics.compute`` dict) replaces the indices computed here from the
    (maybe decimated) trajectories, so that the bars match a table computed at the full rate."""
    if not trajs:
        raise ValueError("compare_figures needs at least one trajectory")
    out = _prepare(out_dir)
    labels = list(trajs)
    runs = [trajs[k] for k in labels]
    colors = [controller_color(k if k in CONTROLLER_COLORS else tr.controller, i) for i, (k, tr) in enumerate(trajs.items())]
    items = [(CONTROLLER_NAMES.get(k, k), c, tr, st)
             for k, c, tr, st in zip(labels, colors, runs, styled([tr.controller if k not in CONTROLLER_COLORS else k
                                                                    for k, tr in zip(labels, runs)], len(runs)))]
    n = runs[0].q.shape[1]
    nc = len(runs)
    case = runs[0].case
    paths = []

    for fname, title, field, ref, ylabel, window in [
            ("fig14_compare_position_tracking.png", "Fig. 14: position tracking", lambda tr: tr.q, lambda tr: tr.qd,
             "position (rad)", _zoom_start(runs)),
            ("fig15_compare_velocity_tracking.png", "Fig. 15: velocity tracking", lambda tr: tr.dq, _dqd,
             "velocity (rad/s)", _zoom_start(runs))]:
        fig, ax = _figure(1, n, height=3.6)
        _joint_panels(ax[0], _overlay(items, field, ref), ylabel, window=window)
        fig.suptitle(f"{title}, {nc} controllers (case {case})")
        paths.append(_save(fig, out, fname))

    fig, ax = _figure(2, n, height=3.6)
    _joint_panels(ax[0], _overlay(items, lambda tr: tr.e1), "e1 (rad)", window=_zoom_settle(runs, settle_tol))
    _joint_panels(ax[1], _overlay(items, lambda tr: tr.e1), "|e1| (rad)", log=True, tol=settle_tol,
                  title="log scale")
    fig.suptitle(f"Fig. 16: position tracking errors, {nc} controllers (case {case})")
    paths.append(_save(fig, out, "fig16_compare_position_errors.png"))

    fig, ax = _figure(1, n, height=3.6)
    _joint_panels(ax[0], _overlay(items, lambda tr: tr.s), "|s|", log=True, title="log scale")
    fig.suptitle(f"sliding variables, {nc} controllers (each on its own surface; case {case})")
    paths.append(_save(fig, out, "fig16b_compare_sliding_variables.png"))

    fig, ax = _figure(nc, n, width=5.0, height=2.1)
    detail = _zoom_detail(runs)
    for i, (lab, c, tr, _) in enumerate(items):
        _joint_panels(ax[i], lambda j: [(tr.t, tr.tau[:, j], dict(color=c, lw=0.8, label=lab, envelope=True))],
                      "tau{j} (N m)", window=detail)
        for j in range(n):
            ax[i, j].set_title(f"{lab}, joint {j + 1}", fontsize=9)
            if i < nc - 1:
                ax[i, j].set_xlabel("")
    fig.suptitle(f"Fig. 17: control torques, case {case} (inset: {detail[0]:g}-{detail[1]:g} s)\n{_sampling(runs[0])}")
    paths.append(_save(fig, out, "fig17_compare_control_torques.png"))

    obs = [it for it, k in zip(items, labels) if (k in OBSERVER_IDS or it[2].controller in OBSERVER_IDS)]
    if obs:
        fig, ax = _figure(2, n, height=3.6)
        err = lambda tr: tr.D - tr.D_hat
        _joint_panels(ax[0], _overlay(obs, err), "D - D_hat (rad/s²)", window=_zoom_after(runs),
                      title="estimation error")
        _joint_panels(ax[1], _overlay(obs, err), "|D - D_hat| (rad/s²)", log=True, title="log scale")
        fig.suptitle(f"Fig. 18: disturbance estimation errors, {len(obs)} observers (case {case})")
        paths.append(_save(fig, out, "fig18_compare_observer_errors.png"))

    if metrics is not None and set(metrics) != set(labels):
        raise ValueError(f"metrics for {sorted(metrics)} but trajectories for {sorted(labels)}")
    idx = [metrics[k] for k in labels] if metrics is not None else [indices(tr, settle_tol) for tr in runs]
    panels = [("IAE", "IAE (rad s)"), ("ITAE", "ITAE (rad s²)"), ("ISV", "ISV (N² m² s)"),
              ("settling_time", "settling time (s)"), ("chattering", "chattering (N m/s, log)"),
              ("observer_error", "max |D - D_hat| after settling (rad/s², log)")]
    has_obs = [k in OBSERVER_IDS or tr.controller in OBSERVER_IDS for k, tr in zip(labels, runs)]
    fig, ax = _figure(2, 3, width=max(3.6, 0.6 * nc + 1.6), height=3.8)
    for a, (key, ylabel) in zip(ax.ravel(), panels):
        vals = np.array([m[key] for m in idx], float)
        if key == "observer_error":     # without an observer D_hat = 0: not an estimation error
            vals[~np.array(has_obs)] = np.nan
        _bars(a, labels, vals, colors, [f"joint {j + 1}" for j in range(n)], ylabel,
              nan_text="not settled" if key == "settling_time" else "n/a")
        finite = vals[np.isfinite(vals)]
        if ylabel.endswith("log)") and finite.size and (finite > 0).all():
            a.set_yscale("log")
            a.set_ylim(finite.min() / 3, finite.max() * 20)
        a.set_title(key + (" (observer-based only)" if key == "observer_error" else ""), fontsize=10)
    fig.suptitle(f"Table II: performance indices per controller and joint (case {case}; lower is better)")
    paths.append(_save(fig, out, "table2_compare_indices.png", legend=False))
    return paths
