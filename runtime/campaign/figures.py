"""Figures of a campaign, drawn from its rows (runs.parquet) and the sweeps of ``summary``.

Figure kinds (a campaign file's ``figures`` list):

- ``scaling``: worst settling time (max over joints and draws; a point where some draw did not
  settle is drawn at the horizon with an open marker) and peak |tau| against the initial error
  scale c, per controller (log axes), with the top-decade slope of the fixed-time test (SPEC §12)
  in the legend;
- ``ecdf``: Kaplan-Meier CDF of the worst-joint settling time per controller (runs censored at the
  horizon keep the curve below 1; their number is in the legend);
- ``pareto``: worst settling time against peak |tau| along a gain sweep, per controller, its Pareto
  front marked;
- ``sensing``: worst settling time against the first grid dimension (an encoder's counts; 0, the
  exact encoder, drawn right of the finest and labelled so), a panel per value of the second
  (columns) and per combination of the others (rows), a line per controller; a point that did not
  settle is drawn at the horizon with an open marker;
- ``observers``: observer RMS error against the high-pass chattering measure along a gain sweep
  (one line per value of the further grid dimensions that act on the observer, e.g. beta_a of the
  AFTDO; a marker per grid point, the first and last labelled with their value).

"Worst" is the max over joints; a run that did not settle (or diverged) counts as not settled.
"""
from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from .. import files
from ..verdicts import censored, fixed_time
from ..verdicts.dominance import front
from .execute import worst
from .spec import Campaign
from .summary import per_point, sweep_key, sweep_lines, value_text

_STYLES = ("-", "--", ":", "-.")


def _fig(ncols: int = 1, nrows: int = 1, w: float = 6.0, h: float = 4.0):
    from matplotlib.figure import Figure
    fig = Figure(figsize=(w * ncols, h * nrows), layout="constrained")
    return fig, fig.subplots(nrows, ncols, squeeze=False)


def _ecdf(camp: Campaign, rows, ax) -> None:
    from ..plots import controller_color, controller_style
    H = float(camp.base["horizon"])
    for k, (metric, tol) in enumerate((("settling_time", "1e-3"), ("settling_time_1e-2", "1e-2"))):
        for i, c in enumerate(camp.controllers):
            st = worst(rows[rows.controller == c], metric)
            t, f = censored.curve(st, H)
            n_cens = censored.split(st)[1]
            style = controller_style(c, i)
            every = (int(t.size * i / (8 * len(camp.controllers))), max(1, t.size // 8))   # offset per law: no overlap
            ax[0, k].step(t, f, where="post", label=f"{c} ({n_cens} censored)", color=controller_color(c, i),
                          ls=style["ls"], marker=style["marker"], markevery=every, ms=5, mfc="none" if i else None,
                          zorder=2 + len(camp.controllers) - i)
        ax[0, k].set(xlabel=f"settling time to {tol} rad, worst joint (s)", ylabel="fraction settled (Kaplan-Meier)",
                     title=f"{camp.name}: CDF at {tol} rad\n{camp.n_runs} samples per controller, censored at {H:g} s")


def _sweeps(camp: Campaign, rows, kind: str, ax) -> None:
    from ..plots import controller_color, controller_style
    key = sweep_key(camp)
    H = float(camp.base["horizon"])
    n_c = len(camp.controllers)
    drawn = {}                                            # peak-torque curves drawn so far, by label
    for i, c in enumerate(camp.controllers):
        sw = per_point(camp, rows, c)
        col, style = controller_color(c, i), controller_style(c, i)
        z = 2 + n_c - i                                   # the first controller (proposed) on top,
        hollow = {"mfc": "none"} if i else {}             # the others' markers hollow: coinciding points stay visible
        for n, (rest, pts) in enumerate(sweep_lines(camp, sw)):
            label = c + "".join(f", {k.rsplit('.', 1)[-1]} = {value_text(v)}" for k, v in rest.items())
            ls = _STYLES[n % len(_STYLES)] if rest else style["ls"]
            st = np.array([np.nan if p["settling_worst"] is None else p["settling_worst"] for p in pts])
            if kind == "scaling":
                x = np.array([p[key] for p in pts], float)
                fit = fixed_time.top_decade_slope(x, st, H, camp.base["h"])
                slope = "n/a" if fit["slope"] is None else ("≥ " if fit["kind"] == "lower bound" else "") + f"{fit['slope']:.2f}"
                ax[0, 0].plot(x, st, ls=ls, marker=style["marker"], color=col, label=f"{label} (slope {slope})",
                              ms=5, zorder=z, **hollow)
                cens = np.isnan(st)
                if cens.any():
                    ax[0, 0].plot(x[cens], np.full(cens.sum(), H), ls="none", marker=style["marker"], mfc="none",
                                  color=col, ms=7, zorder=z)
                tau = np.array([np.nan if p["peak_tau"] is None else p["peak_tau"] for p in pts], float)
                same = [k for k, v in drawn.items() if v.shape == tau.shape and np.allclose(v, tau, rtol=0.01, equal_nan=True)]
                drawn[label] = tau
                ax[0, 1].plot(x, tau, ls=ls, marker=style["marker"], color=col, ms=5, zorder=z, **hollow,
                              label=label + (f" (within 1 % of {same[0]}: under it)" if same else ""))
            elif kind == "observers":
                xs, ys = [p["chattering_hp"] for p in pts], [p["observer_rms"] for p in pts]
                ax[0, 0].plot(xs, ys, ls=ls, marker=style["marker"], color=col, label=label, ms=6, zorder=z, **hollow)
                for p, xv, yv in ((pts[0], xs[0], ys[0]), (pts[-1], xs[-1], ys[-1])):
                    ax[0, 0].annotate(f"×{value_text(p[key])}", (xv, yv), xytext=(4, 3), textcoords="offset points",
                                      fontsize=7, color=col)
        if kind == "pareto":
            ax[0, 0].plot([p["peak_tau"] for p in sw], [np.nan if p["settling_worst"] is None else p["settling_worst"]
                                                        for p in sw], ls="none", marker=style["marker"], color=col,
                          ms=3, alpha=0.5)
            pareto = front([(p["peak_tau"], p["settling_worst"]) for p in sw])
            if pareto:
                ax[0, 0].plot(*zip(*pareto), ls=style["ls"], marker=style["marker"], color=col, ms=5, mfc="none",
                              label=c, zorder=z)
    if kind == "scaling":
        top = max(v for v in camp.grid[0][1]) / 10
        ax[0, 0].axvspan(top, max(camp.grid[0][1]), color="0.9", zorder=0, label="top decade (slope fit)")
        ax[0, 0].axhline(H, color="0.5", ls=":", lw=0.8, label=f"horizon {H:g} s (open: not settled)")
        ax[0, 0].set(xlabel="initial error scale c (rad)", ylabel="worst settling time (s)",
                     title="settling time (max over joints and directions)")
        ax[0, 1].set(xlabel="initial error scale c (rad)", ylabel="peak |tau| (N m)",
                     title="peak torque (max over joints and directions)")
    elif kind == "pareto":
        ax[0, 0].set(xlabel="peak |tau|, max over joints and draws (N m)", ylabel="worst settling time (s)",
                     title=f"{camp.name}: {key} swept; lines: Pareto fronts")
    else:
        ax[0, 0].set(xlabel="chattering_hp, median (N m)", ylabel="observer RMS error, median (rad/s²)",
                     title=f"{camp.name}: sweep of {key} (×: its value at the ends)")
    for a in ax.ravel():
        _log_where_positive(a)


def _sensing(camp: Campaign, rows):
    import itertools
    from ..plots import controller_color, controller_style
    H = float(camp.base["horizon"])
    key, xs = camp.grid[0]
    cols = camp.grid[1] if len(camp.grid) > 1 else ("", (None,))
    others = list(itertools.product(*(v for _, v in camp.grid[2:])))
    fig, ax = _fig(len(cols[1]), len(others), w=3.6, h=2.6)
    pos = {v: float(v) for v in xs if v}
    exact = max(pos.values(), default=1.0) * 4                # where 0 (exact) is drawn
    for i, c in enumerate(camp.controllers):
        style, col = controller_style(c, i), controller_color(c, i)
        sweep = per_point(camp, rows, c)
        for r, rest in enumerate(others):
            for k, cv in enumerate(cols[1]):
                pts = [p for p in sweep if (cv is None or p[cols[0]] == cv)
                       and all(p[kk] == vv for (kk, _), vv in zip(camp.grid[2:], rest))]
                pts.sort(key=lambda p: pos.get(p[key], exact))
                x = np.array([pos.get(p[key], exact) for p in pts])
                t = np.array([np.nan if p["settling_worst"] is None else p["settling_worst"] for p in pts])
                a = ax[r, k]
                a.plot(x, t, ls=style["ls"], marker=style["marker"], color=col, ms=4, label=c if not (r or k) else None,
                       mfc="none" if i else None, zorder=2 + len(camp.controllers) - i)
                cens = np.isnan(t)
                a.plot(x[cens], np.full(cens.sum(), H), ls="none", marker=style["marker"], mfc="none", color=col, ms=6)
                a.set_xscale("log", base=2)
                a.set_xticks(sorted(set(x.tolist())), [("exact" if v == exact else f"2^{int(round(np.log2(v)))}")
                                                        for v in sorted(set(x.tolist()))], fontsize=6)
                a.axhline(H, color="0.5", ls=":", lw=0.8)
                a.set_ylim(0, H * 1.05)
                a.set_title(", ".join([f"{cols[0]} = {value_text(cv)}"] * (cv is not None)
                                      + [f"{kk} = {value_text(vv)}" for (kk, _), vv in zip(camp.grid[2:], rest)]),
                            fontsize=7)
                if k == 0:
                    a.set_ylabel("worst settling time (s)", fontsize=7)
                if r == len(others) - 1:
                    a.set_xlabel(key, fontsize=7)
    handles, labels = ax[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=len(labels), fontsize=7)
    fig.suptitle(f"{camp.name}: settling to {camp.base.get('settle_tol', 1e-3):g} rad (dotted: the horizon "
                 f"{H:g} s; open markers: not settled)", fontsize=9)
    return fig, ax


def _log_where_positive(ax) -> None:
    """Log axes where the plotted data has positive values; otherwise linear and a note (e.g. no
    run settled at any grid point: every settling time is NaN)."""
    for axis, get in (("x", "get_xdata"), ("y", "get_ydata")):
        v = np.concatenate([np.asarray(getattr(ln, get)(), float) for ln in ax.get_lines()] or [np.zeros(0)])
        if (np.isfinite(v) & (v > 0)).any():
            ax.set(**{f"{axis}scale": "log"})
        elif axis == "y":
            ax.text(0.5, 0.5, "nothing to plot (no run settled?)", transform=ax.transAxes, ha="center")


def draw(camp: Campaign, rows, out: Path) -> list[Path]:
    """Every figure kind the campaign asks for; returns the PNG paths."""
    out = Path(out)
    paths = []
    for kind in camp.figures:
        if kind == "ecdf":
            fig, ax = _fig(2)
            _ecdf(camp, rows, ax)
        elif kind == "sensing" and sweep_key(camp):
            fig, ax = _sensing(camp, rows)
        elif kind in ("scaling", "pareto", "observers") and sweep_key(camp):
            fig, ax = _fig(2 if kind == "scaling" else 1, w=7.0 if kind == "observers" else 6.0)
            _sweeps(camp, rows, kind, ax)
        else:
            continue
        for a in ax.ravel():
            a.grid(alpha=0.3, which="both")
            if a.get_legend_handles_labels()[0] and kind != "sensing":           # its legend is the figure's
                a.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))    # beside, not over, the data
        path = out / f"{camp.name}_{kind}.png"
        png = io.BytesIO()
        fig.savefig(png, dpi=120, format="png")
        files.write_atomic(path, png.getvalue())
        paths.append(path)
    return paths
