"""Campaigns (SPEC §10): seeds, rows against an independent NumPy loop, identical rows for serial /
1 / 2 Dask workers, resume after an interruption, CLI errors. Short horizons, few samples."""
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from ftsmc.runtime import metrics
from ftsmc.runtime.campaign import execute, spec

pd = pytest.importorskip("pandas", reason="campaigns need pandas (pip install 'ftsmc[campaign]')")
pytest.importorskip("pyarrow", reason="campaigns need pyarrow (pip install 'ftsmc[campaign]')")

SMALL = """
name = "small"
controllers = ["proposed", "ntsmc"]
seed = 7
samples = 3
chunk = 2
[set]
horizon = 0.3
[initial]
direction = "random"
[grid]
"gains.kap1" = [6.0, 10.0]
[sample]
"ratio.m1" = {uniform = [0.7, 1.3]}
"plant.Fc" = {uniform = [0.2, 0.4]}
"dist.amp" = {uniform = [0.5, 1.5]}
c = {uniform = [0.1, 1.0]}
"""


@pytest.fixture
def small(tmp_path):
    f = tmp_path / "small.toml"
    f.write_text(SMALL)
    return f


def test_sample_inputs_come_from_seed_and_index_alone(small):
    camp = spec.load(small)
    assert camp.n_runs == 6
    for i in (0, 4):                                                # run 4 = grid point 1, sample 1
        rng = np.random.default_rng(np.random.SeedSequence([7, i % 3]))
        expect = [rng.uniform(0.7, 1.3), rng.uniform(0.2, 0.4), rng.uniform(0.5, 1.5), rng.uniform(0.1, 1.0)]
        d = rng.standard_normal(2)
        got = camp.inputs(i)
        assert [got[k] for k in ("ratio.m1", "plant.Fc", "dist.amp", "c")] == expect
        np.testing.assert_array_equal([got["d.1"], got["d.2"]], d / np.linalg.norm(d))
        assert got["gains.kap1"] == (6.0 if i < 3 else 10.0)
    assert camp.inputs(4) == spec.load(small, samples=3).inputs(4)
    same = {k: v for k, v in camp.inputs(1).items() if k != "gains.kap1"}
    assert same == {k: v for k, v in camp.inputs(4).items() if k != "gains.kap1"}   # paired across the grid


def test_rows_resimulated_by_independent_numpy(small, tmp_path, numpy_loop):
    camp = spec.load(small)
    rows = execute.run(camp, tmp_path / "out", workers=0, progress=False)
    assert len(rows) == 12 and not rows.diverged.any()
    default = spec.load(small).base
    for i in (1, 5):
        row = rows[(rows.controller == "proposed") & (rows.run == i)].iloc[0]
        # the scenario rebuilt from the row alone, by the meaning of each key
        scen = {**default, "gains": {**default["gains"], "kap1": row["gains.kap1"]},
                "plant": {**default["plant"], "m": [row["ratio.m1"] * default["nominal"]["m"][0],
                                                    default["plant"]["m"][1]], "Fc": [row["plant.Fc"]] * 2},
                "cases": [{"q0": [row["q0.1"], row["q0.2"]], "dq0": [row["dq0.1"], row["dq0.2"]]}]}
        qd0 = np.array([0.0, 1.0])                               # qd = [sin t, cos t]
        np.testing.assert_allclose([row["q0.1"], row["q0.2"]], qd0 + row["c"] * np.array([row["d.1"], row["d.2"]]))
        ref = numpy_loop(scen, 1, amp=row["dist.amp"])
        t, q, tau, D, D_hat = ref[:, 0], ref[:, 1:3], ref[:, 3:5], ref[:, 7:9], ref[:, 9:11]
        e1 = q - np.column_stack([np.sin(t), np.cos(t)])
        for j in range(2):
            assert row[f"IAE.{j + 1}"] == pytest.approx(np.trapezoid(np.abs(e1[:, j]), t), rel=1e-8)
            assert row[f"ISV.{j + 1}"] == pytest.approx(np.trapezoid(tau[:, j] ** 2, t), rel=1e-8)
            assert row[f"peak_tau.{j + 1}"] == pytest.approx(np.abs(tau[:, j]).max(), rel=1e-8)
            half = t >= t[-1] / 2
            rms = np.sqrt(np.mean((D - D_hat)[half, j] ** 2))
            assert row[f"observer_rms.{j + 1}"] == pytest.approx(rms, rel=1e-6, abs=1e-9)


def test_chirp_disturbance_c_loop_equals_numpy(numpy_loop):
    """disturbance.chirp = r: every term's frequency grows as w + r t (the observers campaign)."""
    from ftsmc.runtime import scenario
    from ftsmc.runtime.simulate import simulate
    scen = scenario.load(overrides=["horizon=0.3", "log_every=1", "disturbance.chirp=[40.0, 40.0]"])
    tr = simulate(scen, "proposed", 1, backend="c")
    ref = numpy_loop(scen, 1, chirp=40.0)
    got = np.column_stack([tr.t, tr.q, tr.tau, tr.s, tr.D, tr.D_hat, tr.k3])
    assert np.max(np.abs(got - ref) / np.maximum(1.0, np.abs(ref).max(0))) < 1e-9
    plain = numpy_loop(scenario.load(overrides=["horizon=0.3", "log_every=1"]), 1)
    assert np.abs(plain[:, 7:9] - ref[:, 7:9]).max() > 1e-3            # the chirp changes D


def _run(camp, out, workers):
    return execute.run(camp, out, workers=workers, progress=False)


def test_rows_identical_serial_one_and_two_workers(small, tmp_path):
    pytest.importorskip("distributed", reason="needs dask.distributed (pip install 'ftsmc[campaign]')")
    camp = spec.load(small)
    serial = _run(camp, tmp_path / "s", 0)
    one = _run(camp, tmp_path / "w1", 1)
    two = _run(camp, tmp_path / "w2", 2)
    pd.testing.assert_frame_equal(serial, one, check_exact=True)
    pd.testing.assert_frame_equal(serial, two, check_exact=True)
    pd.testing.assert_frame_equal(serial, pd.read_parquet(tmp_path / "w2" / "runs.parquet"), check_exact=True)
    with execute.local_cluster(2) as cluster:                     # --scheduler: a cluster we did not start
        ext = execute.run(camp, tmp_path / "ext", scheduler=cluster.scheduler_address, progress=False)
        assert len(cluster.workers) == 2                          # used unchanged, still running
    pd.testing.assert_frame_equal(serial, ext, check_exact=True)


def test_resume_after_interruption_runs_only_the_rest(small, tmp_path, monkeypatch):
    camp = spec.load(small)
    full = _run(camp, tmp_path / "ref", 0)
    calls = []
    real = execute.run_one

    def flaky(c, controller, i):
        if len(calls) == 5:
            raise KeyboardInterrupt
        calls.append((controller, i))
        return real(c, controller, i)

    monkeypatch.setattr(execute, "run_one", flaky)
    with pytest.raises(spec.CampaignError, match="interrupted: 2 of 6 chunks kept"):
        _run(camp, tmp_path / "out", 0)
    assert len(list((tmp_path / "out" / "chunks").glob("*.parquet"))) == 2
    assert not list((tmp_path / "out" / "chunks").glob(".*tmp"))
    calls.clear()
    monkeypatch.setattr(execute, "run_one", lambda c, controller, i: (calls.append(i), real(c, controller, i))[1])
    again = _run(camp, tmp_path / "out", 0)
    assert len(calls) == 12 - 4                                  # the two kept chunks are not rerun
    pd.testing.assert_frame_equal(full, again, check_exact=True)


def test_builtin_campaigns_load_and_resolve():
    sizes = {}
    for name in spec.BUILTIN:
        camp = spec.load(name)
        sizes[name] = camp.n_runs
        scen, inputs = camp.scenario_for(camp.n_runs - 1)
        assert scen.cases[0].q0 and inputs
    assert sizes["montecarlo"] >= 1000
    c = spec.load("scaling")
    assert min(c.grid[0][1]) == 0.1 and max(c.grid[0][1]) >= 100 * min(c.grid[0][1]) and len(c.controllers) == 7


def test_dimension_semantics(small):
    camp = spec.load(small)
    scen, inp = camp.scenario_for(0)
    assert scen.plant["m1"] == pytest.approx(inp["ratio.m1"] * camp.base["nominal"]["m"][0])
    assert scen.raw["plant"]["Fc"] == [inp["plant.Fc"]] * 2
    assert scen.disturbance.sin[0][0] == pytest.approx(0.5 * inp["dist.amp"])
    base = spec.load("pareto")
    s, _ = base.scenario_for(0)                                   # scale.reaching = 0.25
    assert s.gains["kap1"] == 2.0 and s.controllers["nftsmc"]["kw"] == 1.5 and s.controllers["nftsmc"]["ks"] == 2.0


def test_reach_least_time_matches_the_bound_calculator():
    from ftsmc.derive import bounds
    for args in [(8, 4, 0.6, 1.4, 2), (3, 20, 0.2, 1.9, 1), (50, 0.5, 0.9, 1.1, 6)]:
        assert metrics.reach_least_time(*args) == pytest.approx(bounds.reaching_bound(*args)[1].T_least, rel=1e-12)


def test_reach_and_rho_metrics_on_a_synthetic_trajectory():
    from ftsmc.runtime.simulate import Trajectory
    t = np.linspace(0, 2, 2001)
    e2 = np.column_stack([np.full_like(t, -0.5), np.zeros_like(t)])
    s = np.column_stack([np.maximum(1 - t, 0.0), np.zeros_like(t)])
    z = np.zeros((t.size, 2))
    tr = Trajectory("proposed", 1, t, z, e2, z, z, s, z, z, None, t[1] - t[0], dqd=z)
    g = {"lam2": 0.25, "b": 1.5, "kap1": 8, "kap2": 4, "nu1": 0.6, "nu2": 1.4}
    m = metrics.compute(tr, gains=g)
    rho = 0.25 * 1.5 * 0.5 ** 0.5
    assert m["reach_time"][0] == pytest.approx(1.0, abs=2e-3) and m["reach_time"][1] == 0.0
    assert m["min_rho"][0] == pytest.approx(rho) and m["min_rho"][1] is None
    assert m["reach_rescaled"][0] == pytest.approx(rho * m["reach_time"][0], rel=1e-9)
    assert m["reach_ratio"][0] == pytest.approx(m["reach_rescaled"][0] / metrics.reach_least_time(8, 4, 0.6, 1.4, 2))


def test_high_pass_chattering_ignores_smooth_torque():
    from ftsmc.runtime.simulate import Trajectory
    t = np.arange(0, 4, 1e-4)
    smooth = 20 * np.sin(t)
    sw = np.where(np.arange(t.size) % 2, 0.5, -0.5)
    tau = np.column_stack([smooth, smooth + sw])
    z = np.zeros_like(tau)
    tr = Trajectory("x", 1, t, z, z, z, tau, z, z, z, None, 1e-4)
    m = metrics.compute(tr, tau_max=[30.0, 20.2])
    w = 0.02                                                      # sin minus its moving average: ~ 20 w^2/24 sin t
    assert m["chattering_hp"][0] < 20 * w**2 / 24                 # a sine is not chattering
    assert m["chattering_hp"][1] == pytest.approx(0.5, rel=1e-2)  # +-0.5 switching is
    assert m["chattering"][0] == pytest.approx(20 * (np.sin(2) - np.sin(4)) / 2, rel=1e-3)   # TV/s, 2..4 s (monotone)
    assert m["time_saturated"][0] == 0.0
    sat = np.abs(tau[:, 1]) >= 20.2
    assert m["time_saturated"][1] == pytest.approx(sat.sum() * 1e-4, rel=1e-9) and sat.any()


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "ftsmc.runtime.cli", "campaign", *args],
                          capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("body, args, needle", [
    ('nmae = "x"', [], "unknown key 'nmae'"),
    ('controllers = ["pid"]', [], "controllers: 'pid' is not one of"),
    ('[sample]\nc = {gauss = [0, 1]}', [], "sample.c must be one of"),
    ('[sample]\nc = {uniform = [1, 0]}', [], "needs a < b"),
    ('[grid]\n"gains.kap1" = []', [], "grid.gains.kap1 must be a non-empty list"),
    ('[grid]\nfoo = [1.0]', [], "foo: unknown dimension"),
    ('[grid]\n"gains.b" = [2.5]', [], "b = 2.5 violates 1 < b < 2"),
    ('[grid]\nc = [1.0]', ["--samples", "3"], "samples nothing"),
    ('[sample]\nc = {uniform = [0, 1]}', ["--samples", "0"], "--samples must be an integer >= 1"),
    ('[sample]\nc = {uniform = [0, 1]}', ["--workers", "-1"], "--workers must be >= 0"),
    ('[sample]\nc = {uniform = [0, 1]}', ["--samples", "x"], "invalid int value"),
    ('[set]\nhorizon = -1.0', [], "horizon must be > 0"),
    ('figures = ["ecfd"]', [], "figures: unknown kind 'ecfd'"),
    ('robot = "ur6"', [], "robot must be a robot folder (made by ftsmc new) or one of panda, ur5 (got 'ur6')"),
    ('figures = ["pareto"]', [], "has none"),
])
def test_cli_errors_one_line_exit_2(tmp_path, body, args, needle):
    f = tmp_path / "c.toml"
    f.write_text(body + "\n")
    r = _cli(str(f), "--out", str(tmp_path / "o"), "--workers", "0", *args)
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr and needle in r.stderr, r.stderr


def test_cli_missing_campaign_and_foreign_folder(tmp_path, small):
    r = _cli("nosuch", "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "built-in campaigns: scaling" in r.stderr and r.stderr.count("\n") == 1
    (tmp_path / "theirs").mkdir()
    (tmp_path / "theirs" / "runs.parquet").write_text("not ours")
    r = _cli(str(small), "--out", str(tmp_path / "theirs"), "--workers", "0", "--quiet")
    assert r.returncode == 2 and "has no .ftsmc-campaign (not written by this command)" in r.stderr
    assert (tmp_path / "theirs" / "runs.parquet").read_text() == "not ours"


def test_cli_writes_rows_summary_and_figure(tmp_path, small):
    out = tmp_path / "o"
    r = _cli(str(small), "--out", str(out), "--workers", "0", "--quiet")
    assert r.returncode == 0, r.stderr
    rows = pd.read_parquet(out / "runs.parquet")
    assert {"run", "controller", "gains.kap1", "ratio.m1", "q0.1", "dq0.2", "diverged", "settling_time.1",
            "settling_time_1e-2.2", "chattering_hp.1", "reach_ratio.2", "time_saturated.1"} <= set(rows.columns)
    assert (out / "summary.md").read_text().startswith("# Campaign small")
    other = tmp_path / "other.toml"
    other.write_text(SMALL.replace("seed = 7", "seed = 8"))
    r = _cli(str(other), "--out", str(out), "--workers", "0", "--quiet")
    assert r.returncode == 2 and "different campaign" in r.stderr
    assert not math.isnan(rows["IAE.1"].iloc[0])


def test_reach_bound_only_for_laws_with_power_terms():
    """ntsmc (-kw sign(s)) has no kap1/kap2 terms, so no reach bound, even though [gains] holds them."""
    from ftsmc.runtime import scenario
    from ftsmc.runtime.simulate import controller_gains, simulate
    sc = scenario.load(overrides=["horizon=1.5", "log_every=1"])
    m = {c: metrics.compute(simulate(sc, c, 1), gains=controller_gains(sc, c)) for c in ("proposed", "ntsmc")}
    assert m["ntsmc"]["reach_ratio"] == [None, None] and m["ntsmc"]["reach_time"][0] is not None
    assert m["proposed"]["reach_ratio"][0] is not None and "kap1" not in controller_gains(sc, "ntsmc")
    tr = simulate(sc, "proposed", 1)                               # qd' exact: qd = [sin t, cos t]
    np.testing.assert_allclose(tr.dqd, np.column_stack([np.cos(tr.t), -np.sin(tr.t)]), atol=1e-15)
    assert m["proposed"]["min_rho"][1] == 0.0                       # e2(0) = 0 on joint 2 (case 1)


ROBOT = """
name = "ur5-small"
robot = "ur5"
controllers = ["proposed"]
seed = 5
samples = 2
chunk = 1
[set]
horizon = 0.2
[initial]
direction = "random"
[sample]
"ratio.forearm_link" = {uniform = [0.7, 1.3]}
c = {uniform = [0.05, 0.2]}
"""


def test_robot_campaign_rows_equal_simulate_of_the_robot_scenario(tmp_path):
    """robot = "ur5" starts from robots/ur5/scenario.toml; ratio.<link> is that body's plant scale
    (x its nominal scale, 1 here); rows = simulate + metrics of the scenario built by overrides."""
    from ftsmc.runtime import scenario
    from ftsmc.runtime.simulate import controller_gains, simulate
    f = tmp_path / "r.toml"
    f.write_text(ROBOT)
    camp = spec.load(f)
    assert camp.robot.name == camp.base["model"] == "ur5" and camp.n_joints == 6
    rows = execute.run(camp, tmp_path / "out", workers=0, progress=False)
    assert len(rows) == 2 and not rows.diverged.any()
    for _, row in rows.iterrows():
        q0 = [row[f"q0.{j}"] for j in range(1, 7)]
        sc = scenario.load(robot="ur5", overrides=[
            "horizon=0.2", "log_every=1", f"plant.scale.forearm_link={row['ratio.forearm_link']!r}"])
        sc = sc.replace(cases=(scenario.Case(tuple(q0), tuple(row[f"dq0.{j}"] for j in range(1, 7))),))
        qd0 = np.asarray(sc.reference.offset) + np.asarray(sc.reference.cos).sum(1)
        d = np.array([row[f"d.{j}"] for j in range(1, 7)])
        np.testing.assert_allclose(q0, qd0 + row["c"] * d, rtol=0, atol=1e-15)
        m = metrics.compute(simulate(sc, "proposed", 1), sc.settle_tol, controller_gains(sc, "proposed"),
                            list(sc.tau_max))
        for j in range(6):
            for k in ("IAE", "peak_tau", "observer_rms"):
                assert row[f"{k}.{j + 1}"] == m[k][j]
    assert rows["ratio.forearm_link"].nunique() == 2


def test_robot_campaign_refuses_an_unknown_body(tmp_path):
    f = tmp_path / "r.toml"
    f.write_text(ROBOT.replace("ratio.forearm_link", "ratio.fore_arm"))
    with pytest.raises(spec.CampaignError, match="ur5 has no body fore_arm"):
        spec.load(f)


def test_a_gain_the_controller_lacks_leaves_its_rows_unchanged(tmp_path):
    """gains.beta_a acts on the AFTDO (proposed) only: the FTDO's rows at both values are the same
    runs (bit for bit), its sweep keeps one point per scale, the AFTDO's two."""
    from ftsmc.runtime.campaign import summary
    f = tmp_path / "o.toml"
    f.write_text('name = "o"\ncontrollers = ["proposed", "ftdo"]\nsamples = 1\n[set]\nhorizon = 0.3\n'
                 '[scale]\nobserver = ["k3", "upsilon_a"]\n'
                 '[grid]\n"scale.observer" = [0.5, 1.0]\n"gains.beta_a" = [0.5, 0.7]\n')
    camp = spec.load(f)
    rows = execute.run(camp, tmp_path / "out", workers=0, progress=False)
    metric_cols = [c for c in rows.columns if c.rsplit(".", 1)[-1].isdigit()]
    for ctrl, same in (("ftdo", True), ("proposed", False)):
        r = rows[rows.controller == ctrl]
        a = r[r["gains.beta_a"] == 0.5][metric_cols].reset_index(drop=True)
        b = r[r["gains.beta_a"] == 0.7][metric_cols].reset_index(drop=True)
        assert a.equals(b) == same, ctrl
    assert summary.acting(camp, "ftdo") == {"scale.observer"}
    assert summary.acting(camp, "proposed") == {"scale.observer", "gains.beta_a"}
    s = summary.summarize(camp, rows)
    assert [p["gains.beta_a"] for p in s["controllers"]["ftdo"]["sweep"]] == [None, None]
    assert len(s["controllers"]["proposed"]["sweep"]) == 4
    d = summary.at_default(camp, s["controllers"]["proposed"]["sweep"])
    assert d["scale.observer"] == 1.0 and d["gains.beta_a"] == camp.base["gains"]["beta_a"] == 0.7
    text = summary.markdown(camp, s)
    assert "| proposed | gains.beta_a = 0.5 |" in text and "| ftdo | no effect of gains.beta_a |" in text


def test_figures_when_no_run_settles(tmp_path):
    """Every settling time NaN (horizon far too short): the sweep figures are still drawn, on
    linear axes where there is nothing positive to put on a log axis."""
    from ftsmc.runtime.campaign import figures
    f = tmp_path / "p.toml"
    f.write_text('name = "p"\ncontrollers = ["proposed"]\nfigures = ["pareto", "scaling", "ecdf"]\n'
                 '[set]\nhorizon = 0.05\n[grid]\nc = [0.5, 1.0]\n')
    camp = spec.load(f)
    rows = execute.run(camp, tmp_path / "out", workers=0, progress=False)
    assert rows["settling_time.1"].isna().all()
    paths = figures.draw(camp, rows, tmp_path / "out")
    assert [p.name for p in paths] == ["p_pareto.png", "p_scaling.png", "p_ecdf.png"]
    assert all(p.stat().st_size > 1000 for p in paths)


SENSING = """
name = "sens"
controllers = ["proposed", "ntsmc"]
samples = 1
chunk = 4
figures = ["ecdf", "pareto"]
[set]
horizon = 0.05
"sensing.preset" = "drive"
"actuator.resolution" = 0.0
[grid]
"sensing.delay" = [0, 1]
"sensing.velocity" = ["exact", "difference"]
"""


def test_text_grid_values_rows_summary_and_figures(tmp_path):
    """A text grid value (sensing.velocity) labels the summary and the figures as it is, and each
    row is simulate + metrics of the scenario built by the same overrides on the command line."""
    from ftsmc.runtime import scenario
    from ftsmc.runtime.campaign import figures, summary
    from ftsmc.runtime.simulate import controller_gains, simulate
    f = tmp_path / "s.toml"
    f.write_text(SENSING)
    camp = spec.load(f)
    rows = execute.run(camp, tmp_path / "out", workers=0, progress=False)
    assert sorted(set(rows["sensing.velocity"])) == ["difference", "exact"]
    for _, row in rows[rows.controller == "ntsmc"].iterrows():
        sc = scenario.load(overrides=["horizon=0.05", "log_every=1", "sensing.preset=drive", "actuator.resolution=0.0",
                                      f"sensing.delay={row['sensing.delay']}",
                                      f"sensing.velocity={row['sensing.velocity']}"])
        sc = sc.replace(cases=sc.cases[:1])
        m = metrics.compute(simulate(sc, "ntsmc", 1), sc.settle_tol, controller_gains(sc, "ntsmc"), list(sc.tau_max))
        for k in ("IAE", "peak_tau", "chattering_hp"):
            assert [row[f"{k}.{j}"] for j in (1, 2)] == m[k], (k, row["sensing.velocity"])
    a, b = (rows[(rows.controller == "ntsmc") & (rows["sensing.velocity"] == v)]["IAE.1"].tolist()
            for v in ("exact", "difference"))
    assert a != b                                             # the estimator changes the runs
    text = summary.markdown(camp, summary.summarize(camp, rows))
    assert "| proposed | sensing.velocity = exact |" in text and "| ntsmc | sensing.velocity = difference |" in text
    paths = figures.draw(camp, rows, tmp_path / "out")
    assert [p.name for p in paths] == ["sens_ecdf.png", "sens_pareto.png"]


def test_one_controller_campaign_has_no_opponent(tmp_path):
    """With the proposed law alone the paired comparison has no opponent: inconclusive, saying so
    (it divided by the number of opponents)."""
    from ftsmc.runtime.campaign import summary
    f = tmp_path / "one.toml"
    cs = ", ".join(f"{0.01 * (k + 1):g}" for k in range(20))       # 20 runs: the bootstrap's branch
    f.write_text(f'name = "one"\ncontrollers = ["proposed"]\nfigures = ["ecdf"]\n[set]\nhorizon = 0.05\n[grid]\nc = [{cs}]\n')
    camp = spec.load(f)
    assert camp.n_runs == 20
    rows = execute.run(camp, tmp_path / "out", workers=0, progress=False)
    fast = next(c for c in summary.summarize(camp, rows)["claims"] if c["id"] == "fastest_settling")
    assert fast["verdict"] == "inconclusive" and "no other law in the comparison" in fast["claim"]


def test_set_order_does_not_change_the_campaign(tmp_path):
    """sensing.preset = drive needs a torque resolution on the paper's arm (no tau_max): given in
    [set] after the preset, before it, or by --set, the campaign is the same."""
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    a.write_text(SENSING)
    b.write_text(SENSING.replace('"sensing.preset" = "drive"\n"actuator.resolution" = 0.0',
                                 '"actuator.resolution" = 0.0\n"sensing.preset" = "drive"'))
    assert a.read_text() != b.read_text()
    c = tmp_path / "c.toml"
    c.write_text(SENSING.replace('"actuator.resolution" = 0.0\n', ""))
    ca, cb = spec.load(a), spec.load(b)
    cc = spec.load(c, overrides=["actuator.resolution=0.0"])
    assert ca.base == cb.base == cc.base and ca.base["sensing"]["preset"] == "drive"
    assert ca.scenario.drive.describe() == cc.scenario.drive.describe()
    with pytest.raises(spec.CampaignError, match="set.sensing.preset: sensing.preset = drive sets the torque"):
        spec.load(c)                                         # no resolution anywhere: still refused, naming the key


def test_chunks_of_other_generated_code_are_not_resumed(tmp_path, small):
    """A folder whose chunks ran other generated code for the robot (its marker's "code" is not the
    model's code_sha256) is refused in one line, exit 2; without its chunks (as committed) it reruns."""
    out = tmp_path / "o"
    assert _cli(str(small), "--out", str(out), "--workers", "0", "--quiet").returncode == 0
    marker = json.loads((out / ".ftsmc-campaign").read_text())
    assert marker["code"] == spec.load(small).robot.code_sha256
    marker["code"] = "0" * 64                                      # as if derive-all changed the model since
    (out / ".ftsmc-campaign").write_text(json.dumps(marker))
    r = _cli(str(small), "--out", str(out), "--workers", "0", "--quiet")
    assert r.returncode == 2 and "made with other generated code" in r.stderr and r.stderr.count("\n") == 1, r.stderr
    for chunk in (out / "chunks").glob("*.parquet"):
        chunk.unlink()
    assert _cli(str(small), "--out", str(out), "--workers", "0", "--quiet").returncode == 0
    assert json.loads((out / ".ftsmc-campaign").read_text())["code"] == spec.load(small).robot.code_sha256
