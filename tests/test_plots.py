"""runtime/plots.py: each figure function writes the expected, non-empty PNGs (short runs)."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from ftsmc.runtime import plots, scenario
from ftsmc.runtime.simulate import CONTROLLER_IDS, Trajectory, simulate

PNG = b"\x89PNG\r\n\x1a\n"

SINGLE = ["fig03_position_tracking.png", "fig04_velocity_tracking.png", "fig05_tracking_errors.png",
          "fig06_control_torques.png", "fig07_sliding_variables.png", "fig08_disturbance_estimation.png"]
CASES = ["fig09_cases_position_tracking.png", "fig10_cases_position_errors.png",
         "fig11_cases_velocity_tracking.png", "fig12_cases_velocity_errors.png",
         "fig13_cases_control_torques.png", "fig13b_cases_settling_times.png"]
COMPARE = ["fig14_compare_position_tracking.png", "fig15_compare_velocity_tracking.png",
           "fig16_compare_position_errors.png", "fig16b_compare_sliding_variables.png",
           "fig17_compare_control_torques.png", "fig18_compare_observer_errors.png",
           "table2_compare_indices.png"]


@pytest.fixture(scope="module")
def short():
    """The default scenario over 1 s (joint 2 has not settled yet: exercises 'not settled')."""
    return scenario.load(overrides=["horizon=1.0"])


def _check(paths, names, out):
    assert [p.name for p in paths] == names
    for p in paths:
        assert p.parent == out
        data = p.read_bytes()
        assert data.startswith(PNG) and len(data) > 10_000, p.name


def _synthetic(controller="nftsmc", case=1, n=2, rows=400, with_k3=False) -> Trajectory:
    t = np.arange(rows) * 0.005
    qd = np.column_stack([np.sin(t + j) for j in range(n)])
    q = qd + np.exp(-3 * t)[:, None] * (0.3 + 0.1 * np.arange(n))
    tau = 10 * np.sin(3 * t)[:, None] + np.sign(np.sin(200 * t))[:, None] * np.ones(n)
    D = np.cos(2 * t)[:, None] * np.ones(n)
    Dh = D * (1 - np.exp(-10 * t))[:, None] if controller in plots.OBSERVER_IDS else np.zeros_like(D)
    return Trajectory(controller, case, t, q, np.gradient(q, t, axis=0), qd, tau, q - qd, D, Dh,
                      np.full((rows, n), 5.0) if with_k3 else None, 0.005)


def test_single_run_figures(short, tmp_path):
    traj = simulate(short, "proposed", 1)
    assert traj.k3 is not None
    _check(plots.single_run_figures(traj, tmp_path), SINGLE + ["fig08b_adaptive_gain.png"], tmp_path)


def test_single_run_without_adaptive_gain(tmp_path):
    out = tmp_path / "new" / "folder"       # created if missing
    _check(plots.single_run_figures(_synthetic("ftdo"), out), SINGLE, out)


def test_cases_figures(short, tmp_path):
    trajs = [simulate(short, "proposed", k) for k in (1, 2, 5)]
    _check(plots.cases_figures(trajs, tmp_path), CASES, tmp_path)
    assert plots.case_label(trajs[0]) == "case 1: q0=[0.25, 2.1], dq0=[0, 0]"


def test_cases_figures_with_labels_and_metrics(tmp_path):
    from ftsmc.runtime import metrics
    trajs = [_synthetic("proposed", k, with_k3=True) for k in (1, 2)]
    ms = [metrics.compute(t) for t in trajs]
    _check(plots.cases_figures(trajs, tmp_path, labels=["first", "second"], metrics=ms), CASES, tmp_path)
    with pytest.raises(ValueError, match="labels"):
        plots.cases_figures(trajs, tmp_path, labels=["only one"])
    with pytest.raises(ValueError, match="metrics"):
        plots.cases_figures(trajs, tmp_path, metrics=ms[:1])


def test_compare_figures(short, tmp_path):
    trajs = {c: simulate(short, c, 1) for c in CONTROLLER_IDS}
    _check(plots.compare_figures(trajs, tmp_path), COMPARE, tmp_path)


def test_compare_figures_without_observers(tmp_path):
    """No observer-based controller: no Fig. 18; indices given by the caller are used."""
    from ftsmc.runtime import metrics
    trajs = {c: _synthetic(c) for c in ("nftsmc", "ntsmc")}
    ms = {c: metrics.compute(t) for c, t in trajs.items()}
    names = [n for n in COMPARE if not n.startswith("fig18")]
    _check(plots.compare_figures(trajs, tmp_path, metrics=ms), names, tmp_path)
    with pytest.raises(ValueError, match="metrics"):
        plots.compare_figures(trajs, tmp_path, metrics={"nftsmc": ms["nftsmc"]})


def test_colours_are_fixed_per_controller():
    assert set(plots.CONTROLLER_COLORS) == set(CONTROLLER_IDS)
    assert len(set(plots.CONTROLLER_COLORS.values())) == len(CONTROLLER_IDS)
    assert plots.controller_color("proposed") == plots.CONTROLLER_COLORS["proposed"]
    assert plots.controller_color("unknown", 3) not in plots.CONTROLLER_COLORS.values()


CODE = """
import sys, tempfile, numpy as np
from ftsmc.runtime import plots
from ftsmc.runtime.simulate import Trajectory
t = np.linspace(0, 1, 50); z = np.zeros((50, 2)); q = np.column_stack([np.sin(t), np.cos(t)])
plots.single_run_figures(Trajectory("sto", 1, t, q, z, q * 0.9, z, z, z, z, None, t[1]), tempfile.mkdtemp())
assert "matplotlib.pyplot" not in sys.modules, "pyplot imported"
"""


def test_no_pyplot_no_backend_change():
    """Using plots leaves pyplot unloaded, so a notebook keeps its inline backend."""
    subprocess.run([sys.executable, "-c", CODE], check=True, timeout=120)


@pytest.mark.parametrize("y", [lambda t: np.sin(3 * t), lambda t: 1 - np.exp(-t), lambda t: np.exp(-t)])
def test_insets_do_not_cover_data(y):
    """After placing an inset, no data point of the main axes lies inside the inset's box."""
    from matplotlib.figure import Figure
    t = np.linspace(0, 10, 2001)
    fig = Figure()
    ax = fig.subplots()
    series = [(t, y(t), {})]
    plots.draw(ax, series)
    ax.set_xlim(0, 10)
    ins = plots._inset(ax, series, (0.0, 2.0))
    bx, by, bw, bh = ins.get_axes_locator()._bounds           # axes fractions
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    fx, fy = (t - x0) / (x1 - x0), (y(t) - y0) / (y1 - y0)
    inside = (fx >= bx) & (fx <= bx + bw) & (fy >= by) & (fy <= by + bh)
    assert not inside.any()


@pytest.mark.parametrize("where", ["upper", "lower"])
def test_inset_tick_labels_clear_of_the_axes_labels(where):
    """The inset with its tick labels lies inside the main axes, clear of the main axes' tick
    labels, in a figure laid out like Fig. 6 (two panels, title, legend below; the issue's Fig. 6
    had the inset's labels printed over the main axis' labels)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    t = np.linspace(0, 10, 2001)
    fig, axes = plots._figure(1, 2)
    for ax in axes[0]:
        series = [(t, 20 + 10 * np.sin(t), {"label": "tau"})]
        plots.draw(ax, series)
        ax.set_xlabel("t (s)")
        ax.set_xlim(0, 10)
        ins = plots._inset(ax, series, (5.0, 5.5), where=where)
    fig.suptitle("Fig. 6: control torques\nsecond line")
    plots._legend(fig)
    FigureCanvasAgg(fig).draw()
    r = fig.canvas.get_renderer()
    main = axes[0, 1].get_window_extent(r)
    box = ins.get_tightbbox(r)
    assert box.y0 > main.y0 and box.y1 < main.y1, (box, main)
    for lab in axes[0, 1].get_xticklabels():
        if lab.get_text():
            assert not lab.get_window_extent(r).overlaps(box), lab.get_text()


def test_envelope_keeps_every_sample():
    """A torque that switches at every sample is drawn as the band it fills: each pixel column's
    min and max over every sample (an independent loop over the columns), where every 10th sample
    (the old decimated log) would draw a flat line."""
    t = np.arange(50001) * 2e-4
    y = np.where(np.arange(t.size) % 2, 5.0, -5.0) + 20 * np.sin(t)
    cols = 417
    tc, lo, hi = plots.envelope(t, y, 0.0, t[-1], cols)
    assert tc.size == lo.size == hi.size == cols
    edges = np.linspace(0.0, t[-1], cols + 1)
    for k in range(0, cols, 37):
        m = (t >= edges[k]) & ((t < edges[k + 1]) if k < cols - 1 else (t <= edges[-1]))
        assert lo[k] == y[m].min() and hi[k] == y[m].max()
    assert (hi - lo > 9.0).all()                                  # the switching band, everywhere
    dec = y[::10]
    assert np.ptp(dec - 20 * np.sin(t[::10])) < 1e-12             # decimation aliases it to one sign
    win = plots.envelope(t, y, 5.0, 5.5, 100)                    # an inset's window: binned on it alone
    assert win[0].min() >= 5.0 and win[0].max() <= 5.5 and win[0].size == 100


def test_switching_torques_drawn_as_envelope(tmp_path):
    """Figs. 6 and 17 draw a switching torque as a filled min/max band and say so in the title."""
    from matplotlib.collections import PolyCollection
    from matplotlib.figure import Figure
    tr = _synthetic("nftsmc", rows=4000)                        # sign(sin(200 t)) switching: 4000 rows
    fig = Figure(figsize=(5.2, 2.9))
    ax = fig.subplots()
    plots.draw(ax, [(tr.t, tr.tau[:, 0], {"color": "r", "envelope": True})])
    assert any(isinstance(c, PolyCollection) for c in ax.collections)
    ax2 = Figure(figsize=(5.2, 2.9)).subplots()
    plots.draw(ax2, [(tr.t[:50], tr.tau[:50, 0], {"color": "r", "envelope": True})])   # fewer samples than pixels
    assert not ax2.collections and len(ax2.lines) == 1
    assert "min/max per pixel column" in plots._sampling(tr)


def test_compare_curves_have_distinct_styles_and_markers():
    """Overlaid controllers differ in line style and marker, the first (proposed) drawn on top."""
    st = plots.styled(list(CONTROLLER_IDS), len(CONTROLLER_IDS))
    assert len({str(s["ls"]) for s in st}) == len(CONTROLLER_IDS)
    assert len({s["marker"] for s in st}) == len(CONTROLLER_IDS)
    assert st[0]["zorder"] == max(s["zorder"] for s in st)
