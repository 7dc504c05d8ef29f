"""Figures for robots with many joints: norms over the joints, one panel per quantity.

The per-joint figures of runtime.plots get one panel per joint (wide for 6-7 joints); these put
every controller of a comparison into one readable panel: the worst joint's |e1| (log scale,
with the settle tolerance) and the largest |tau_j| / tau_max_j (1 = saturated), the latter drawn
as its min/max per pixel column of every logged sample (a switching torque does not alias).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from .plots import CONTROLLER_NAMES, ENVELOPE, controller_color, draw, styled


def norm_figures(trajs: dict, out_dir, settle_tol: float, tau_max, joints: list[str]) -> list[Path]:
    """fig19_compare_norms.png for ``trajs`` (controller id -> Trajectory of one case)."""
    tau_max = np.asarray(tau_max, float)
    fig = Figure(figsize=(12, 7.5), layout="constrained")
    ax = fig.subplots(2, 1, sharex=True)
    styles = styled(list(trajs), len(trajs))               # line style, markers; the first (proposed) on top
    for i, (cid, tr) in enumerate(trajs.items()):
        kw = dict(color=controller_color(cid, i), lw=1.0, label=CONTROLLER_NAMES.get(cid, cid), **styles[i])
        draw(ax[0], [(tr.t, np.abs(tr.e1).max(axis=1), kw)])
        ratio = np.abs(tr.tau) / np.where(np.isfinite(tau_max), tau_max, np.inf)
        draw(ax[1], [(tr.t, ratio.max(axis=1), dict(kw, envelope=True))])
    ax[0].axhline(settle_tol, color="0.3", ls=":", lw=1.0, label=f"{settle_tol:g} rad")
    ax[0].set_yscale("log")
    ax[0].set_ylabel("max over joints |e1| (rad)")
    ax[1].axhline(1.0, color="0.3", ls=":", lw=1.0, label="limit (saturated)")
    ax[1].set_ylabel("max over joints |tau| / tau_max")
    ax[1].set_title(f"{ENVELOPE} of all samples, every {next(iter(trajs.values())).dt * 1e3:.3g} ms", fontsize=9)
    ax[1].set_xlabel("t (s)")
    for a in ax:
        a.grid(True, alpha=0.3)
        h, lab = a.get_legend_handles_labels()
        order = sorted(range(len(lab)), key=lambda j: list(map(CONTROLLER_NAMES.get, trajs)).index(lab[j])
                       if lab[j] in CONTROLLER_NAMES.values() else len(lab))
        a.legend([h[j] for j in order], [lab[j] for j in order], fontsize=8, ncols=4, loc="upper right")
    case = next(iter(trajs.values())).case
    fig.suptitle(f"{len(trajs)} controllers, {len(joints)} joints ({', '.join(joints)}), case {case}", fontsize=10)
    path = Path(out_dir) / "fig19_compare_norms.png"
    fig.savefig(path, dpi=110)
    return [path]
