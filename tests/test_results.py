"""The committed results (results/, quoted in RESULTS.md) are what the code makes of them, and the
verdicts are what an independent reading of the committed rows gives.

- campaigns: summary.json and summary.md recomputed from the committed rows, RESULTS.md quoting
  their tables, sample rows re-simulated (to 1e-9: a change to the loop, the metrics or the seeds
  makes them stale);
- compare runs (results/compare, results/robots/<robot>): verdicts.json recomputed from
  metrics.json and evidence.json, evidence re-simulated for sample runs;
- results/verdicts.json recomputed from all of it (``ftsmc verdicts``), RESULTS.md quoting
  verdicts.md verbatim and stating no verdict outside it;
- independently of runtime.verdicts: dominance on the pareto rows, censored quantiles on the
  Monte-Carlo rows, the fixed-time slopes of proposed and ntsmc on the scaling rows (a finite-time
  law must not pass);
- numbers RESULTS.md quotes in its text, recomputed.
"""
import hashlib
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from ftsmc.runtime import files, scenario
from ftsmc.runtime.campaign import execute, spec, summary
from ftsmc.runtime.simulate import simulate
from ftsmc.runtime.verdicts import VERDICTS, collect, section4

pd = pytest.importorskip("pandas", reason="campaigns need pandas (pip install 'ftsmc[campaign]')")
pytest.importorskip("pyarrow", reason="campaigns need pyarrow (pip install 'ftsmc[campaign]')")

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results"
CAMPAIGNS = RESULTS / "campaigns"
COMPARE = {"arm2pm": RESULTS / "compare", "ur5": RESULTS / "robots" / "ur5", "panda": RESULTS / "robots" / "panda"}
REQUIRED = {"fastest_settling", "fixed_time", "pareto", "tracking_accuracy", "observer_accuracy",
            "observer_speed", "chattering"}
BEGIN, END = "<!-- verdicts.md begins -->", "<!-- verdicts.md ends -->"
TEXT = (ROOT / "RESULTS.md").read_text()
PROSE = " ".join(TEXT.split())                 # line breaks of the prose as spaces


REL = 1e-9
"""Tolerance for numbers that come from libm or linear algebra (issue 27 row 25: their last bits may
differ between CPUs; the committed fits are closed-form fsum sums, the same on any machine, but a
bootstrap's log/exp or a quadrature may not be): relative 1e-9, every other value exactly."""


def _close(a, b, path="") -> str | None:
    """Where a and b (JSON values) differ beyond REL, or None."""
    if isinstance(a, dict) and isinstance(b, dict):
        if a.keys() != b.keys():
            return f"{path}: keys {sorted(set(a) ^ set(b))}"
        return next((d for k in a if (d := _close(a[k], b[k], f"{path}.{k}"))), None)
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return f"{path}: lengths {len(a)} != {len(b)}"
        return next((d for i, (x, y) in enumerate(zip(a, b)) if (d := _close(x, y, f"{path}[{i}]"))), None)
    if isinstance(a, float) and isinstance(b, (int, float)) and not isinstance(b, bool):
        return None if math.isclose(a, b, rel_tol=REL, abs_tol=1e-300) else f"{path}: {a!r} != {b!r}"
    return None if a == b else f"{path}: {a!r} != {b!r}"


def _same(a, b) -> bool:
    diff = _close(json.loads(files.json_text(a)), json.loads(files.json_text(b)))
    assert diff is None, diff
    return True


def test_every_builtin_campaign_has_committed_results():
    assert sorted(p.name for p in CAMPAIGNS.iterdir() if p.is_dir()) == sorted(spec.BUILTIN)


@pytest.fixture(scope="module", params=spec.BUILTIN)
def committed(request):
    name = request.param
    folder = CAMPAIGNS / name
    camp = spec.load(name)
    rows = pd.read_parquet(folder / "runs.parquet")
    return name, folder, camp, rows


def test_rows_cover_the_campaign(committed):
    _, folder, camp, rows = committed
    assert len(rows) == camp.n_runs * len(camp.controllers)
    for c in camp.controllers:
        assert sorted(rows[rows.controller == c].run) == list(range(camp.n_runs))
    marker = json.loads((folder / execute.MARKER).read_text())            # the campaign that wrote the rows
    assert marker["fingerprint"] == hashlib.sha256(camp.fingerprint().encode()).hexdigest()


def test_summary_and_claims_recomputed_from_the_rows(committed):
    name, folder, camp, rows = committed
    s = summary.summarize(camp, rows)
    assert _same(s, json.loads((folder / "summary.json").read_text()))
    text = summary.markdown(camp, s)
    assert text == (folder / "summary.md").read_text()
    tables = [ln for ln in text.split("| claim | holds here |")[0].splitlines() if ln.startswith("|")]
    missing = [ln for ln in tables if ln not in TEXT]
    assert not missing, f"RESULTS.md does not quote {name}'s summary.md: {missing[0]}"


def test_sample_rows_resimulated(committed):
    _, _, camp, rows = committed
    rng = np.random.default_rng(0)
    for c in (camp.controllers[0], camp.controllers[-1]):
        for i in rng.choice(camp.n_runs, 1, replace=False):
            old = rows[(rows.controller == c) & (rows.run == i)].iloc[0]
            new = pd.Series(execute.run_one(camp, c, int(i)))
            for k, v in new.items():
                if isinstance(v, float):                # libm may differ in the last bits elsewhere
                    assert np.isclose(old[k], v, rtol=1e-9, atol=1e-12, equal_nan=True), (c, i, k, old[k], v)
                else:
                    assert old[k] == v, (c, i, k)


# ---------------------------------------------------------------------------------- compare runs

@pytest.mark.parametrize("robot", COMPARE)
def test_compare_verdicts_recomputed(robot):
    folder = COMPARE[robot]
    marker = json.loads((folder / ".ftsmc-run").read_text())
    assert marker["generator"] == "ftsmc compare"
    metrics_ = json.loads((folder / "metrics.json").read_text())
    ev = json.loads((folder / "evidence.json").read_text())
    assert ev["robot"] == robot
    claims = section4.claims(metrics_, ev, collect.torque_limits(robot))
    assert _same({"claims": claims}, json.loads((folder / "verdicts.json").read_text()))
    assert {c["id"] for c in claims} >= REQUIRED


@pytest.mark.parametrize("robot, controller, case", [("arm2pm", "proposed", 1), ("arm2pm", "ntsmc", 3),
                                                     ("ur5", "sto", 2)])
def test_compare_evidence_resimulated(robot, controller, case):
    folder = COMPARE[robot]
    ev = json.loads((folder / "evidence.json").read_text())
    scen = scenario.load(robot=None if robot == "arm2pm" else robot)
    new = section4.run_evidence(simulate(scen.replace(log_every=1), controller, case))
    old = ev["runs"][controller][str(case)]
    for k, v in new.items():
        a, b = np.array(old[k], float), np.array(v, float)                # None (censored) -> nan
        assert np.allclose(a, b, rtol=1e-9, atol=1e-12, equal_nan=True), (k, a, b)


def test_results_md_quotes_table_ii():
    for ln in (COMPARE["arm2pm"] / "table.md").read_text().splitlines():
        if ln.startswith("|"):
            assert ln in TEXT, ln


# ---------------------------------------------------------------------------------- verdicts.json

@pytest.fixture(scope="module")
def claims():
    return json.loads((RESULTS / "verdicts.json").read_text())["claims"]


def test_verdicts_json_recomputed_from_the_committed_results(claims):
    assert _same({"claims": collect.collect(RESULTS)}, {"claims": claims}), "stale: run `ftsmc verdicts results`"
    assert (RESULTS / "verdicts.md").read_text() == collect.markdown(claims)


def test_every_claim_for_the_arm_and_both_robots(claims):
    for c in claims:
        assert set(c) == {"id", "controller", "robot", "campaign", "verdict", "statistic", "claim", "evidence"}
        assert c["verdict"] in VERDICTS
    for robot in ("arm2pm", "ur5", "panda"):
        ids = {c["id"] for c in claims if c["robot"] == robot and c["controller"] == "proposed"}
        assert ids >= REQUIRED, (robot, REQUIRED - ids)
    assert {c["campaign"] for c in claims if c["robot"] == "ur5"} >= {"compare", "montecarlo_ur5"}


def test_results_md_states_the_verdicts_of_verdicts_json():
    """RESULTS.md quotes verdicts.md verbatim, and states no verdict ("**no**", ...) anywhere else."""
    assert TEXT.count(BEGIN) == 1 and TEXT.count(END) == 1
    block = TEXT.split(BEGIN)[1].split(END)[0].strip("\n") + "\n"
    assert block == (RESULTS / "verdicts.md").read_text(), "RESULTS.md: paste results/verdicts.md between the markers"
    outside = TEXT.split(BEGIN)[0] + TEXT.split(END)[1]
    stray = re.findall(r"\*\*(?:yes|no|tie|partly|inconclusive|cannot be told apart)\b[^*]*\*\*", outside)
    assert not stray, f"a verdict outside the verdicts.md block: {stray[:3]}"


def _claim(claims, id_, campaign, controller="proposed"):
    hit = [c for c in claims if c["id"] == id_ and c["campaign"] == campaign and c["controller"] == controller]
    assert len(hit) == 1, (id_, campaign, controller)
    return hit[0]


# ---------------------------------------------------------------------------------- independent readings

def _worst(rows, metric):
    """Max over joints per row, NaN when any joint is NaN (written out, not execute.worst)."""
    cols = [c for c in rows.columns if re.fullmatch(re.escape(metric) + r"\.\d+", c)]
    v = rows[cols].to_numpy(float)
    return np.where(np.isnan(v).any(1), np.nan, np.nanmax(np.where(np.isnan(v), -np.inf, v), 1))


def test_pareto_dominance_from_the_rows(claims):
    rows = pd.read_parquet(CAMPAIGNS / "pareto" / "runs.parquet")
    rows = rows.assign(T=_worst(rows, "settling_time"), tau=_worst(rows, "peak_tau"))
    pts = {}
    for (c, k), g in rows.groupby(["controller", "scale.reaching"]):
        T = math.inf if g["T"].isna().any() else g["T"].max()
        pts.setdefault(c, []).append((g["tau"].max(), T))
    prop = [p for p in pts["proposed"] if math.isfinite(p[1])]
    front = [p for p in prop if not any(q != p and q[0] <= p[0] and q[1] <= p[1] for q in prop)]

    def dom(a, b, tol=0.01):
        no_worse = all(x <= y + tol * max(abs(x), abs(y)) for x, y in zip(a, b))
        return no_worse and any(x < y - tol * max(abs(x), abs(y)) for x, y in zip(a, b))
    laws = {c for c, ps in pts.items() if c != "proposed" for p in ps for b in front if math.isfinite(p[1]) and dom(p, b)}
    cl = _claim(claims, "pareto", "pareto")
    assert {d["law"] for d in cl["statistic"]["dominated_by"]} == laws
    assert cl["verdict"] == ("no" if laws else "yes")
    assert {"ndo", "nftsmc"} <= laws        # the issue's rows: ndo 1.140 s vs 1.208 s at 73.65 N m; nftsmc at 80 N m


@pytest.mark.parametrize("name", ["montecarlo", "montecarlo_ur5", "scaling_limits"])
def test_censored_quantiles_from_the_rows(name):
    rows = pd.read_parquet(CAMPAIGNS / name / "runs.parquet")
    s = json.loads((CAMPAIGNS / name / "summary.json").read_text())
    H = s["horizon"]
    for c, g in rows.groupby("controller"):
        t = np.sort(np.where(np.isnan(_worst(g, "settling_time")), np.inf, _worst(g, "settling_time")))
        got = s["controllers"][c]["settling_time"]
        assert got["censored"] == int(np.isinf(t).sum())
        for key, q in (("median", 0.5), ("p90", 0.9), ("max", 1.0)):
            v = t[max(math.ceil(q * t.size - 1e-9) - 1, 0)]
            assert got[key] == (f"> {H:g}" if math.isinf(v) else float(v)), (c, key)


def _slope(rows, c, H):
    g = rows[rows.controller == c].assign(T=lambda d: _worst(d, "settling_time"))
    per = g.groupby("c")["T"].apply(lambda v: math.nan if v.isna().any() else v.max())
    cs = np.array(per.index, float)
    top = cs >= cs.max() / 10
    x, y = np.log10(cs[top]), per.to_numpy()[top]
    cens = np.isnan(y)
    assert not (cens & (x < x.mean())).any()
    y = np.log10(np.where(cens, H, y))
    return float(((x - x.mean()) * (y - y.mean())).sum() / ((x - x.mean()) ** 2).sum()), bool(cens.any())


def test_fixed_time_slopes_from_the_rows(claims):
    """Written out: with torque limits the worst-case top-decade slope (SPEC §12's rule); without,
    each direction's log-log slope over the top decade and their mean (docs/verdicts.md). ntsmc,
    ftntsmc and sto get "no", the proposed law and nftsmc do not, and no finite-time law passes."""
    rows = pd.read_parquet(CAMPAIGNS / "scaling_limits" / "runs.parquet")
    camp = spec.load("scaling_limits")
    for c in ("proposed", "ntsmc"):
        slope, bound = _slope(rows, c, camp.base["horizon"])
        st = _claim(claims, "fixed_time_limited", "scaling_limits", c)["statistic"]
        assert st["slope"] == pytest.approx(slope, rel=1e-9) and st["kind"] == ("lower bound" if bound else "exact")
    rows = pd.read_parquet(CAMPAIGNS / "scaling" / "runs.parquet")
    camp = spec.load("scaling")
    assert max(camp.grid[0][1]) / min(camp.grid[0][1]) >= 100
    for c in ("proposed", "nftsmc", "ftntsmc", "sto"):
        g = rows[rows.controller == c].assign(T=lambda d: _worst(d, "settling_time"))
        top = g[g.c >= g.c.max() / 10]
        assert not top["T"].isna().any()
        slopes = [np.polyfit(np.log10(d.c), np.log10(d["T"]), 1)[0] for _, d in top.groupby("sample")]
        st = _claim(claims, "fixed_time", "scaling", c)["statistic"]["arm"]
        assert st["slope"] == pytest.approx(np.mean(slopes), rel=1e-9)
        assert st["slope_ci"][0] <= st["slope"] <= st["slope_ci"][1]
    verdict = {c["controller"]: c["verdict"] for c in claims if c["id"] == "fixed_time" and c["campaign"] == "scaling"}
    assert verdict["ntsmc"] == verdict["ftntsmc"] == verdict["sto"] == "no"
    assert verdict["proposed"] != "no" and verdict["nftsmc"] != "no"
    fixed = [c for c in claims if c["id"].startswith("fixed_time") and c["verdict"] == "yes"]
    assert not [c for c in fixed if c["controller"].startswith(("ntsmc", "ftntsmc"))]
    assert not [c for c in fixed if c["id"] == "fixed_time_limited"]
    for c in claims:
        if c["id"] == "fixed_time" and c["campaign"] == "scaling":
            assert re.search(r"c in \[20, 200\] rad", c["evidence"]) and "x in [1e+02, 1e+05]" in c["evidence"]


# ---------------------------------------------------------------------------------- quoted numbers

def test_numbers_quoted_in_the_text(claims):
    """Numbers RESULTS.md's prose quotes, recomputed from the committed results and runs."""
    from ftsmc.derive import settling_cli
    from ftsmc.derive import bounds as B
    sc = B.load_scenario(None, [])
    gains, n = B.scenario_gains(sc)
    d = B.design(gains, n)
    obs = settling_cli.observed_worst(sc, 10)
    x = obs["observer_worst"]["thresholds"].index(0.5)
    quoted = {
        "least total without the observer stage": f"{d.total_least:.3g} s",
        "reach bound": f"{d.reach.T_least:.3g} s",
        "slide bound": f"{d.slide.Ts_exact:.3g} s",
        "observer stage at x = 0.5 rad/s²": f"{obs['observer_worst']['times'][x]:.3g} s",
        "total with the observer stage": f"{settling_cli.with_observer(d, obs)[x]:.3g} s",
        "rescaled reach ratio": f"{obs['reach_ratio_worst']:.3g}",
    }
    for what, value in quoted.items():
        assert re.search(re.escape(what) + r"(?:,| is|:)? " + re.escape(value), PROSE), \
            f"RESULTS.md should quote '{what} {value}'"
    mc = json.loads((CAMPAIGNS / "montecarlo" / "summary.json").read_text())
    late = _claim(mc["claims"], "tracking_accuracy", "montecarlo")["statistic"]
    fc = late["proposed_inputs"]["plant.Fc"]
    assert f"Fc {fc['late_median']:.3g} N m against {fc['other_median']:.3g} N m" in PROSE
    amp = late["proposed_inputs"]["dist.amp"]
    assert f"amplitude factor {amp['late_median']:.3g} against {amp['other_median']:.3g}" in PROSE


def _series(vals) -> str:
    return ", ".join(f"{v:.3g}" for v in vals)


def test_issue_24_sentences_recomputed(claims):
    """The sentences issue 24 found untrue, rewritten with numbers, and the words they use ("tie",
    "slower", "faster than each", "bounded", "power law") read against the committed results."""
    # fixed time: the ideal loop's curves and the arm's slopes
    sc = {c["controller"]: c["statistic"] for c in claims if c["id"] == "fixed_time" and c["campaign"] == "scaling"}
    from ftsmc.runtime.verdicts import ideal_loop
    for law, key in (("proposed", "settles in"), ("nftsmc", "nftsmc's settles in")):
        assert sc[law]["ideal"]["verdict"] == "yes" and sc[law]["ideal"]["forms"]["best"] == "saturating"
        sw = ideal_loop.sweep({law: scenario.load().controller_values(law)}, xs=(1.0, 10.0, 100.0, 1e3, 1e4, 1e5))
        assert f"{key} {_series(sw[law]['T'])} s" in PROSE, law
        assert sc[law]["ideal"]["max_T"] == pytest.approx(max(sw[law]["T"]), rel=1e-6)
    prop = sc["proposed"]
    assert f"rise falls to {prop['ideal']['per_decade'][-1]:.3g} s per decade" in PROSE
    assert f"uniform bound of SPEC §4, {prop['ideal']['bound']:.3g} s" in PROSE
    assert f"power law (p = {sc['ftntsmc']['ideal']['forms']['power']['p']:.3g}" in PROSE
    assert round(sc["ntsmc"]["ideal"]["forms"]["power"]["p"], 2) == 1.0 and "grows like c (p = 1)" in PROSE
    for law in ("proposed", "nftsmc"):
        a = sc[law]["arm"]
        assert f"({a['slope']:.3g} [{a['slope_ci'][0]:.3g}, {a['slope_ci'][1]:.3g}])" in PROSE, law
    assert all(sc[c]["arm"]["slope_ci"][0] > 0.25 for c in ("sto", "ftntsmc", "ntsmc"))
    # fastest settling: five cases cannot decide; the paper's arm's ties; the UR5's wins
    for robot in ("arm2pm", "ur5", "panda"):
        c = next(c for c in claims if c["id"] == "fastest_settling" and c["campaign"] == "compare" and c["robot"] == robot)
        assert c["verdict"] == "inconclusive"
    assert "least Holm-adjusted sign-test p is 6/32 = 0.19" in PROSE
    mc = _claim(claims, "fastest_settling", "montecarlo")["statistic"]["thresholds"]
    assert {k for k, r in mc["1e-2"]["against"].items() if r["outcome"] == "tie"} == {"ftdo", "sto", "ndo"}
    assert mc["1e-3"]["against"]["ndo"]["outcome"] == "tie"
    assert all(mc[x]["against"][c]["outcome"] == "slower" for x in mc for c in ("nftsmc", "ftntsmc"))
    r = mc["1e-2"]["against"]["nftsmc"]
    assert f"nftsmc {r['median_ratio']:.4g} [{r['ci'][0]:.4g}, {r['ci'][1]:.4g}]" in PROSE
    ur = _claim(claims, "fastest_settling", "montecarlo_ur5")["statistic"]["thresholds"]
    for x in ur:
        assert {c for c, r in ur[x]["against"].items() if r["outcome"] == "faster"} == {"ftdo", "sto"}, x
        assert {c for c, r in ur[x]["against"].items() if r["outcome"] == "slower"} == {"ndo", "nftsmc", "ftntsmc", "ntsmc"}, x
    mc = json.loads((CAMPAIGNS / "montecarlo_ur5" / "summary.json").read_text())["controllers"]
    share = {c: mc[c]["peak_share"]["max"] for c in ("ftntsmc", "proposed")}
    assert f"peaks at {share['ftntsmc']:.0%} of a limit on these samples, the proposed law at {share['proposed']:.0%}".replace("%", " %") in PROSE
    # peak torque of the sign laws against the proposed law's (Table II's run)
    m = json.loads((COMPARE["arm2pm"] / "metrics.json").read_text())
    peak = lambda c, cases: max(max(m[c][k]["peak_tau"]) for k in cases)      # noqa: E731
    for law in ("nftsmc", "ftntsmc", "ntsmc"):
        assert f"{peak(law, m[law]) / peak('proposed', m['proposed']):.3g}" == "1.52"
        assert f"{peak(law, ['1']) / peak('proposed', ['1']):.3g}" == "2.03"
    assert "need 1.52 times the proposed law's peak torque over the five cases (2.03 times in case 1" in PROSE
    # the AFTDO's RMS error against the FTDO's
    rms = next(c for c in claims if c["id"] == "observer_accuracy" and c["campaign"] == "compare"
               and c["robot"] == "arm2pm")["statistic"]["rms_after_2s"]
    ratio = [a / b for a, b in zip(rms["proposed"], rms["ftdo"])]
    assert f"RMS error after 2 s is {ratio[0]:.3g} and {ratio[1]:.3g} times the fixed-k3 FTDO's" in PROSE
    # what tuning changed (worst case over the five cases, from the gains each tuning started from)
    for robot in ("ur5", "panda"):
        rep = (ROOT / "robots" / robot / "tuning" / "report.md").read_text()
        worst = {}
        for c, k, cells in re.findall(r"^\| (\w+) \| (start|tuned) \|((?: [^|]+ \|){5})", rep, re.M):
            worst.setdefault(c, {})[k] = max(float(v) for v in cells.strip(" |").split("|"))
        done = [c for c in worst if "tuned" in worst[c]]
        change = {c: round(100 * (worst[c]["tuned"] / worst[c]["start"] - 1)) for c in done}
        words = ", ".join(f"{c} {'+' if d > 0 else '−'}{abs(d)} %" for c, d in change.items())
        assert words in PROSE, (robot, words)
    for gone in ("as much or more", "about twice", "slightly noisier", "grows like log c", "levels off while"):
        assert gone not in PROSE, gone


def test_gains_quoted_are_the_scenarios():
    """Every 'name = value' of RESULTS.md's Gains section is that gain of some controller of the
    default scenario."""
    from ftsmc.runtime.simulate import ALL_IDS
    scen = scenario.load()
    values = [scen.controller_values(c) for c in ALL_IDS]
    section = TEXT.split("## Gains")[1].split("\n## ")[0]
    pairs = re.findall(r"\b([a-z][a-z0-9_]*) = ([0-9]+(?:\.[0-9]+)?(?:e[+-]?[0-9]+)?)", section)
    assert len(pairs) > 30
    for name, v in pairs:
        assert any(name in vals and vals[name] == pytest.approx(float(v)) for vals in values), (name, v)


def test_robot_settling_tables_quoted():
    for robot in ("ur5", "panda"):
        text = (COMPARE[robot] / "table.md").read_text()
        block = text[text.index("Settling time (s, max over joints) per case"):]
        for ln in block.splitlines():
            if ln.startswith("|"):
                assert ln in TEXT, (robot, ln)


def test_scaling_stops_where_the_sampled_loop_diverges():
    """RESULTS.md: at h = 2e-4 s the proposed loop diverges from c = 300 rad (draw 6 of the
    scaling campaign), so the campaign stops at 200, where no run diverged."""
    from dataclasses import replace
    camp = spec.load("scaling")
    rows = pd.read_parquet(CAMPAIGNS / "scaling" / "runs.parquet")
    assert max(camp.grid[0][1]) == 200.0 and not rows.diverged.any()
    row = execute.run_one(replace(camp, grid=(("c", (300.0,)),)), "proposed", 6)
    assert row["diverged"] and "diverges from c = 300 rad" in PROSE


# ---------------------------------------------------------------------------------- a drive's sensing

def _coarsest_settling(rows, law, velocity, delay, h):
    """Written out from the rows: the coarsest encoder (counts; 0 = exact, the finest) with which
    the law settles and every finer encoder settles too; None when not even the exact one does."""
    g = rows[(rows.controller == law) & (rows["sensing.velocity"] == velocity) & (rows["sensing.delay"] == delay)
             & (rows.h == h)]
    T = dict(zip(g["sensing.counts"].tolist(), _worst(g, "settling_time").tolist()))
    out = None
    for counts in sorted(T, key=lambda n: -math.inf if n == 0 else -n):
        if math.isnan(T[counts]):
            break
        out = counts
    return out


def _counts_text(n):
    return "none" if n is None else "exact only" if n == 0 else f"2^{int(math.log2(n))}"


@pytest.mark.parametrize("name", ["sensing", "sensing_ur5"])
def test_sensing_limits_recomputed_from_the_rows(name):
    """The coarsest encoder at which each law settles, per rate, delay and velocity, written out
    from the rows: equal to summary.json's, the same for every delay where RESULTS.md says so, and
    quoted in RESULTS.md per law (velocity by difference, 10, 5 and 1 kHz)."""
    rows = pd.read_parquet(CAMPAIGNS / name / "runs.parquet")
    s = json.loads((CAMPAIGNS / name / "summary.json").read_text())
    camp = spec.load(name)
    grid = dict(camp.grid)
    words = []
    for law in camp.controllers:
        got = {(p["h"], p["sensing.delay"], p["sensing.velocity"]): p["coarsest"]
               for p in s["controllers"][law]["sensing_limits"]}
        for (h, d, v), c in got.items():
            assert c == _coarsest_settling(rows, law, v, d, h), (law, h, d, v)
        by_delay = {d: [got[(h, d, "difference")] for h in sorted(grid["h"])] for d in grid["sensing.delay"]}
        if len({tuple(v) for v in by_delay.values()}) == 1:
            words.append(f"{law} " + ", ".join(_counts_text(c) for c in by_delay[0]))
        else:
            words.append(f"{law} (delay-dependent)")
        if all(got[(h, d, "exact")] == min(grid["sensing.counts"][1:]) for h in grid["h"] for d in grid["sensing.delay"]):
            words[-1] += " (exact velocity: every encoder)"
    sentence = f"{name}, coarsest encoder with velocity by difference at 10, 5 and 1 kHz: " + "; ".join(words) + "."
    assert sentence in PROSE, sentence
