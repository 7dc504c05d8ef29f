"""The rules of SPEC §12 (runtime.verdicts), each against an independent reference: censored
quantiles against sorting with the censored runs at +inf, the paired bootstrap against a plain
NumPy resampling of pairs, dominance against its definition written out, the fixed-time slope
against closed-form settling-time curves (a finite-time law must never pass)."""
import math

import numpy as np
import pytest

from ftsmc.runtime import verdicts
from ftsmc.runtime.verdicts import censored, dominance, fits, fixed_time, ideal_loop, paired, section4


def test_ties_and_smallest():
    assert verdicts.ties(1.0, 1.0 + 0.9 * verdicts.TIE_TOL) and not verdicts.ties(1.0, 1.0 + 1.1 * verdicts.TIE_TOL)
    assert verdicts.smallest({"a": 1.0, "b": 1.0007}, "b") == "tie"        # 0.07 % is not a loss
    assert verdicts.smallest({"a": 1.0, "b": 1.05}, "a") == "yes"
    assert verdicts.smallest({"a": 1.0, "b": 1.05}, "b") == "no"
    assert verdicts.smallest({"a": float("nan"), "b": 2.0}, "b") == "yes"
    assert verdicts.smallest({"a": math.inf, "b": 2.0}, "a") == "no"      # censored loses to settled
    assert verdicts.smallest({"a": None, "b": math.inf}, "a") == "inconclusive"
    assert verdicts.best({"a": None, "b": float("inf")}) == []


def test_combine():
    c = verdicts.combine
    assert c(["yes", "yes"]) == "yes"
    assert c(["yes", "tie"]) == "tie"
    assert c(["yes", "no"]) == "partly"
    assert c(["tie", "no"]) == "no"                 # a tie and a loss: nowhere strictly better
    assert c(["no", "no"]) == "no"
    assert c(["yes", "inconclusive"]) == "inconclusive"
    assert c(["inconclusive", "no"]) == "no"
    assert c([]) == "inconclusive"
    with pytest.raises(ValueError, match="verdict must be one of"):
        verdicts.claim("x", "proposed", "arm2pm", "compare", "maybe", {}, "text", "words")
    assert "within 1%" in verdicts.table([verdicts.claim("x", "p", "r", "c", "yes", {}, "c", "e")])


def _sorted_quantile(times, q, horizon):
    """Independent: the censored runs at +inf, then the smallest x with (rank / n) >= q."""
    t = np.sort(np.where(np.isnan(times), np.inf, times))
    k = max(int(math.ceil(q * t.size - 1e-9)) - 1, 0)
    return f"> {horizon:g}" if math.isinf(t[k]) else float(t[k])


@pytest.mark.parametrize("n_cens", [0, 1, 7, 60, 100])
def test_censored_quantiles_against_sorting(n_cens):
    rng = np.random.default_rng(n_cens)
    t = np.concatenate([rng.uniform(0.5, 5.9, 100 - n_cens), np.full(n_cens, np.nan)])
    rng.shuffle(t)
    s = censored.summary(t, 6.0)
    assert s["runs"] == 100 and s["censored"] == n_cens
    for key, q in censored.QUANTILES.items():
        assert s[key] == _sorted_quantile(t, q, 6.0), key
    if n_cens:
        assert s["max"] == "> 6"                     # never the largest settled run
    if n_cens > 50:
        assert s["median"] == "> 6"
    with pytest.raises(ValueError, match="not below the horizon"):
        censored.summary([1.0, 6.0], 6.0)


def test_dropping_censored_runs_would_bias_the_quantile():
    """The issue's case: 41 of 1000 runs never settle; the p90 of the settled runs alone is lower."""
    rng = np.random.default_rng(3)
    t = np.concatenate([rng.uniform(0.5, 5.99, 959), np.full(41, np.nan)])
    kept = np.quantile(t[np.isfinite(t)], 0.9)
    assert censored.quantile(t, 0.9, 6.0) > kept


def _plain_bootstrap(a, b, seed, n=4000):
    """Independent: resample pairs with NumPy, percentile interval of the median ratio."""
    r = np.log(a) - np.log(b)
    idx = np.random.default_rng(seed).integers(0, r.size, (n, r.size))
    med = np.median(r[idx], axis=1)
    return np.exp(np.quantile(med, [0.025, 0.975]))


def test_paired_interval_against_plain_resampling():
    rng = np.random.default_rng(1)
    b = rng.uniform(0.8, 2.0, 400)
    a = b * rng.normal(1.03, 0.02, b.size)           # 3 % slower, spread 2 %
    r = paired.compare(a, b, horizon=6.0, floor=2e-4)
    lo, hi = _plain_bootstrap(a, b, 5)
    assert r["outcome"] == "slower"
    assert r["ci"][0] == pytest.approx(lo, rel=2e-3) and r["ci"][1] == pytest.approx(hi, rel=2e-3)
    assert r["median_ratio"] == pytest.approx(np.median(a / b), rel=1e-6)    # even n: geometric mid-pair


def test_paired_outcomes_and_censoring():
    b = np.linspace(1.0, 2.0, 50)
    assert paired.compare(b, b, 6.0, 2e-4)["outcome"] == "tie"
    r = paired.compare(0.95 * b, b, 6.0, 2e-4)
    assert r["outcome"] == "faster" and r["median_ratio"] == pytest.approx(0.95)
    assert paired.compare(1.005 * b, b, 6.0, 2e-4)["outcome"] == "tie"
    noisy = b * np.where(np.arange(b.size) % 2, 1.04, 0.97)       # half faster, half slower
    assert paired.compare(noisy, b, 6.0, 2e-4)["outcome"] == "inconclusive"
    a = b.copy()
    a[:45] = np.nan                                  # most of A never settles: slower than any settled B
    r = paired.compare(a, np.full(50, 5.99), 6.0, 2e-4)
    assert r["outcome"] == "slower" and r["median_ratio"] == "inf" and r["ci"][0] == "inf" and r["censored_a"] == 45
    a[:30] = np.nan
    a[30:] = 1.0                                     # 60 % censored, 40 % much faster: the interval straddles
    assert paired.compare(a, np.full(50, 5.99), 6.0, 2e-4)["outcome"] == "inconclusive"
    both = paired.compare(np.full(30, np.nan), np.full(30, np.nan), 6.0, 2e-4)
    assert both["outcome"] == "tie" and both["median_ratio"] == 1.0   # two censored runs tie
    assert paired.compare(b, b, 6.0, 2e-4, seed=1) == paired.compare(b, b, 6.0, 2e-4, seed=1)


def _dominates_by_definition(a, b, tol=0.01):
    worse = [x > y + tol * max(abs(x), abs(y)) for x, y in zip(a, b)]
    better = [x < y - tol * max(abs(x), abs(y)) for x, y in zip(a, b)]
    return not any(worse) and any(better)


def test_dominance():
    # the pareto rows: equal torque, 5.6 % faster dominates; 1.7 % faster at equal torque too
    assert dominance.dominates((73.65, 1.140), (73.65, 1.208))
    assert dominance.dominates((80.0, 1.006), (80.0, 1.023))
    assert not dominance.dominates((80.0, 1.0207), (80.0, 1.023))         # 0.2 %: a tie
    assert dominance.dominates((80.5, 1.0), (80.0, 1.1))                  # 0.6 % more torque: within tolerance
    assert not dominance.dominates((82.0, 1.0), (80.0, 1.1))              # 2.5 % more torque
    assert dominance.dominates((60.0, 2.0), (61.0, math.inf))             # settled beats censored
    assert not dominance.dominates((60.0, math.inf), (61.0, 2.0))
    rng = np.random.default_rng(0)
    pts = rng.uniform(1, 2, (300, 2))
    for a, b in zip(pts[:150], pts[150:]):
        assert dominance.dominates(a, b) == _dominates_by_definition(a, b)
    f = dominance.front([(1, 3), (2, 2), (3, 1), (2, 3), (3, 3), (1, math.nan)])
    assert f == [(1, 3), (2, 2), (3, 1)]
    hits = dominance.beaten(f, {"x": [(2.0, 1.5)]})
    assert hits == [{"law": "x", "point": [2.0, 1.5], "beats": [2, 2]}]


C = np.array([0.1, 0.2, 0.5, 1, 2, 5, 10, 20, 50, 100, 200.0])


def test_fixed_time_slope_separates_fixed_from_finite_time():
    curves = {"proposed": (C, 3.0 - 2.0 / (1 + C)),         # levels off: slope ~ 0.006 over 20..200
              "slow": (C, 1.0 + 0.1 * np.log(C + 1)),       # still growing a little: inconclusive
              "ntsmc": (C, 0.5 * C ** 0.6)}                  # finite time: T ~ c^0.6
    res = fixed_time.judge(curves, horizon=1e3, floor=2e-4, limited=False)
    assert res["proposed"][0] == "yes" and res["proposed"][1]["slope"] < 0.05
    assert res["slow"][0] == "inconclusive"
    assert res["ntsmc"][0] == "no" and res["ntsmc"][1]["slope"] == pytest.approx(0.6, rel=1e-9)
    # independent slope: ordinary least squares over the top decade
    top = C >= 20
    x, y = np.log10(C[top]), np.log10(3.0 - 2.0 / (1 + C[top]))
    ref = ((x - x.mean()) * (y - y.mean())).sum() / ((x - x.mean()) ** 2).sum()
    assert res["proposed"][1]["slope"] == pytest.approx(ref, rel=1e-9)
    # with torque limits no law gets "yes"
    assert fixed_time.judge(curves, 1e3, 2e-4, limited=True)["proposed"][0] == "inconclusive"


def test_fixed_time_cannot_pass_a_finite_time_law():
    """A range of c over which the finite-time law looks level cannot separate the laws."""
    flat = {"proposed": (C, np.full(C.size, 1.2)), "ntsmc": (C, 1.0 + 0.01 * np.log10(C + 1))}
    res = fixed_time.judge(flat, 1e3, 2e-4, limited=False)
    assert {v for v, _, _ in res.values()} == {"inconclusive"}
    assert "cannot separate" in res["proposed"][2]
    narrow = {"proposed": (C[:5], np.full(5, 1.2)), "ntsmc": (C[:5], C[:5] ** 0.6)}
    assert "decades" in fixed_time.judge(narrow, 1e3, 2e-4, limited=False)["proposed"][2]
    same = {"proposed": (C, C ** 0.2), "ntsmc": (C, C ** 0.3)}
    v = fixed_time.judge(same, 1e3, 2e-4, limited=False)
    assert v["proposed"][0] == "inconclusive" and v["ntsmc"][0] == "no"
    worse = fixed_time.judge({"proposed": (C, C ** 0.2), "ntsmc": (C, C ** 0.15)}, 1e3, 2e-4, limited=False)
    assert worse["proposed"][0] == "no" and "not below" in worse["proposed"][2]      # not below ntsmc's
    assert worse["ntsmc"][0] == "inconclusive" and "cannot separate" in worse["ntsmc"][2]


def test_fixed_time_censoring_gives_a_lower_bound():
    T = 0.5 * C ** 0.6
    T[C >= 100] = np.nan                              # beyond a 10 s horizon at the top
    f = fixed_time.top_decade_slope(C, T, horizon=10.0, floor=2e-4)
    assert f["kind"] == "lower bound" and 0.25 < f["slope"] < 0.6
    T[C == 20] = np.nan                               # censored below the middle: no bound
    assert fixed_time.top_decade_slope(C, T, 10.0, 2e-4)["kind"] == "unknown"


def test_observer_time_is_the_last_exceedance():
    t = np.arange(10.0)
    err = np.array([5, 3, 0.1, 0.6, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1])
    assert section4.last_above(t, err, 0.5) == 3.0
    assert section4.last_above(t, err, 10.0) == 0.0
    assert section4.last_above(t, err, 0.05) is None           # still above at the end: censored


def test_verdicts_command(tmp_path, capsys):
    """`ftsmc verdicts DIR` collects the claims of DIR's compare runs into DIR/verdicts.json and
    verdicts.md, rewrites its own files, refuses others' and names a missing input in one line."""
    import json
    import shutil
    from pathlib import Path
    from ftsmc.runtime.cli import main
    src = Path(__file__).resolve().parents[1] / "results" / "compare"
    (tmp_path / "compare").mkdir()
    for f in ("metrics.json", "evidence.json"):
        shutil.copy(src / f, tmp_path / "compare" / f)
    assert main(["verdicts", str(tmp_path)]) == 0
    claims = json.loads((tmp_path / "verdicts.json").read_text())["claims"]
    assert {c["robot"] for c in claims} == {"arm2pm"} and {c["campaign"] for c in claims} == {"compare"}
    assert "**" in (tmp_path / "verdicts.md").read_text()
    assert main(["verdicts", str(tmp_path)]) == 0                  # its own files: rewritten
    (tmp_path / "verdicts.md").write_text("my notes\n")
    capsys.readouterr()
    assert main(["verdicts", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "not written by ftsmc verdicts" in err
    assert (tmp_path / "verdicts.md").read_text() == "my notes\n"
    (tmp_path / "compare" / "evidence.json").unlink()
    assert main(["verdicts", str(tmp_path), "--force"]) == 2
    assert "evidence.json: missing" in capsys.readouterr().err
    assert main(["verdicts", str(tmp_path / "nowhere")]) == 2
    assert "no such results folder" in capsys.readouterr().err


# ---------------------------------------------------------------------------------- issue 24 / 27 row 25

def test_sign_test_against_scipy_and_holm_by_hand():
    """The five-case comparison: exact sign tests (scipy.stats.binomtest as the reference) and
    Holm's step-down adjustment written out; five cases cannot decide against six opponents."""
    from scipy import stats
    r = np.log([0.95, 0.97, 0.995, 1.02, 0.9])
    t = paired.sign_test(r)
    assert t["counts"] == {"faster": 3, "tie": 1, "slower": 1}
    assert t["p"]["faster"] == pytest.approx(stats.binomtest(3, 5, 0.5, alternative="greater").pvalue, rel=1e-12)
    assert t["p"]["slower"] == pytest.approx(stats.binomtest(1, 5, 0.5, alternative="greater").pvalue, rel=1e-12)
    p = {"a": 0.01, "b": 0.04, "c": 0.03}
    assert paired.holm(p) == pytest.approx({"a": 0.03, "c": 0.06, "b": 0.06})
    tied = np.linspace(1.0, 2.0, 5)
    T = {"proposed": tied, **{f"o{i}": tied * 1.001 for i in range(6)}}
    v, against = paired.versus(T, 6.0, 2e-4)
    assert v == "inconclusive" and all(a["p_holm"]["tie"] == pytest.approx(6 / 32) for a in against.values())
    T8 = {"proposed": np.linspace(1.0, 2.0, 8), "o": np.linspace(1.0, 2.0, 8) * 1.001, "f": np.linspace(1.0, 2.0, 8) * 2}
    v, against = paired.versus(T8, 6.0, 2e-4)
    assert against["o"]["outcome"] == "tie" and against["f"]["outcome"] == "faster" and v == "no"


def test_faster_than_every_law_is_no_on_one_tie():
    assert paired.every(["faster", "faster"]) == "yes"
    assert paired.every(["faster", "tie", "inconclusive"]) == "no"          # a tie refutes "faster than every"
    assert paired.every(["faster", "slower"]) == "no"
    assert paired.every(["faster", "inconclusive"]) == "inconclusive"
    b = np.linspace(1.0, 2.0, 200)
    T = {"proposed": b, "same": b * 1.0005, "slow": b * 1.3}
    v, against = paired.versus(T, 6.0, 2e-4)
    assert against["same"]["outcome"] == "tie" and v == "no"
    assert against["same"]["confidence"] == pytest.approx(1 - 0.05 / 2)     # simultaneous intervals (Bonferroni)


def test_fits_are_the_same_bits_in_any_order():
    """Closed-form fsum fits: permuting the points changes no bit (np.polyfit's LAPACK least squares
    changed the last bit between CPUs, issue 27 row 25); the slope agrees with np.polyfit."""
    rng = np.random.default_rng(4)
    u, y = rng.uniform(0, 3, 40), rng.normal(size=40)
    a, b, rss = fits.line(u, y)
    for _ in range(5):
        k = rng.permutation(40)
        assert fits.line(u[k], y[k]) == (a, b, rss)
    assert b == pytest.approx(np.polyfit(u, y, 1)[0], rel=1e-12)
    c = np.array([100, 200, 500, 1e3, 2e3, 5e3, 1e4, 2e4, 5e4, 1e5])
    T = 2.0 - 1.2 * c ** -0.33 + 1e-4 * rng.normal(size=c.size)
    ref = fits.forms(c, T, 1e-6)
    k = rng.permutation(c.size)
    assert fits.forms(c[k], T[k], 1e-6) == ref
    C = np.array([0.1, 0.2, 0.5, 1, 2, 5, 10, 20, 50, 100, 200.0])
    f = fixed_time.top_decade_slope(C, 3.0 - 2.0 / (1 + C), 1e3, 2e-4)
    k = rng.permutation(C.size)
    assert fixed_time.top_decade_slope(C[k], (3.0 - 2.0 / (1 + C))[k], 1e3, 2e-4)["slope"] == f["slope"]


X = np.array([100, 200, 500, 1e3, 2e3, 5e3, 1e4, 2e4, 5e4, 1e5])


@pytest.mark.parametrize("curve, best", [(lambda x: 2.0 - 1.5 * x ** -0.4, "saturating"),
                                         (lambda x: 1.0 + 0.2 * np.log(x), "log"),
                                         (lambda x: 0.5 * x ** 0.33, "power")])
def test_forms_pick_the_form_that_made_the_curve(curve, best):
    f = fits.forms(X, curve(X), 1e-9)
    assert f["best"] == best and f["apart"] >= fits.AICC_APART
    if best == "saturating":
        assert f["saturating"]["alpha"] == pytest.approx(0.4, rel=1e-4) and f["saturating"]["T_inf"] == pytest.approx(2.0)
    if best == "power":
        assert f["power"]["p"] == pytest.approx(0.33, rel=1e-4)


def _ideal(T, bound=None):
    xs = [float(f"{m}e{k}") for k in range(0, 5) for m in (1, 2, 5)] + [1e5]
    return {"x": xs, "T": [float(T(x)) for x in xs], "bound": bound, "bound_text": "", "law": "x"}


def _arm(T):
    cs = [20.0, 50.0, 100.0, 200.0]
    return (cs, [[T(c) * (1 + 0.01 * d) for d in range(8)] for c in cs])


def test_fixed_time_verdicts_yes_no_and_cannot_tell():
    """The rule of docs/verdicts.md on curves whose form is known: bounded -> yes, power law -> no,
    a logarithm or a bounded curve still in its transient -> cannot be told apart (never no), a
    growth on the arm or a bound exceeded -> no."""
    flat = lambda x: 2.0 - 1.2 * x ** -0.35                                  # noqa: E731
    curves = {"proposed": _arm(flat), "power": _arm(lambda c: 0.5 * c ** 0.33), "log": _arm(flat),
              "slow": _arm(flat), "armgrows": _arm(lambda c: 0.1 * c ** 0.8), "over": _arm(flat)}
    ideal = {"proposed": _ideal(flat, 3.0), "power": _ideal(lambda x: 0.5 * x ** 0.33),
             "log": _ideal(lambda x: 1.0 + 0.06 * np.log(x)),                 # 0.14 s per decade
             "slow": _ideal(lambda x: 6.0 - 5.0 * x ** -0.05),                  # bounded, still rising 0.2 s per decade
             "armgrows": _ideal(flat), "over": _ideal(flat, 1.5)}
    res = fixed_time.judge_scaling(curves, ideal, 60.0, 2e-4)
    assert res["proposed"][0] == "yes" and "saturating best" in res["proposed"][2]
    assert res["power"][0] == "no" and "power law best" in res["power"][2]
    assert res["log"][0] == fixed_time.CANNOT and res["slow"][0] == fixed_time.CANNOT
    assert res["armgrows"][0] == "no" and "slope interval above" in res["armgrows"][2]
    assert res["over"][0] == "no" and "uniform bound" in res["over"][2]
    assert "x in [1e+02, 1e+05]" in res["proposed"][2] and "c in [20, 200]" in res["proposed"][2]
    few = fixed_time.judge_scaling({"p": ([20.0, 200.0], [[2.0] * 3, [2.1] * 3])}, {}, 60.0, 2e-4)
    assert few["p"][0] == fixed_time.CANNOT and "< 8" in few["p"][2]


def test_ideal_loop_against_closed_forms_and_bounds():
    """The ideal loop's pieces against independent references: the sliding time of ntsmc's surface
    in closed form, the proposed law's bound against ftsmc.derive.bounds (SymPy layer, its own
    quadrature), and a settling time against a plain fixed-step RK4 of the same loop."""
    import math
    from ftsmc.derive import bounds as B
    g = {"lam1": 1.0, "lam2": 0.25, "a": 2.0, "b": 1.5, "kap1": 8.0, "kap2": 4.0, "nu1": 0.6, "nu2": 1.4,
         "beta": 4.0, "p": 3.0, "q": 2.0, "kw": 6.0}
    laws = ideal_loop.laws({"proposed": g, "ntsmc": g})
    x, tol = 50.0, 1e-3
    closed = 3 * (x ** (1 / 3) - tol ** (1 / 3)) / 4 ** (2 / 3)             # integral of (4 y)^(-2/3)
    assert laws["ntsmc"].slide_time(x, tol) == pytest.approx(closed, rel=1e-9)
    ref = B.reaching_bound(8, 4, 0.6, 1.4, 1)[1].T_least + B.sliding_exact(1, 0.25, 2, 1.5)
    assert laws["proposed"].bound == pytest.approx(ref, rel=1e-8)
    law = laws["proposed"]
    e1, e2, h, t, last = 1.0, 0.0, 2e-5, 0.0, 0.0
    f = law.rhs
    while t < 2.0:                                   # RK4, step 2e-5 s
        k1 = f(t, (e1, e2))
        k2 = f(t, (e1 + h / 2 * k1[0], e2 + h / 2 * k1[1]))
        k3 = f(t, (e1 + h / 2 * k2[0], e2 + h / 2 * k2[1]))
        k4 = f(t, (e1 + h * k3[0], e2 + h * k3[1]))
        e1 += h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        e2 += h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        t += h
        if abs(e1) > tol:
            last = t
    assert ideal_loop.settling_time(law, 1.0, tol) == pytest.approx(last, abs=2e-4)
    sw = ideal_loop.sweep({"proposed": g, "ftdo": g}, xs=(1.0, 1e5))
    assert sw["proposed"]["T"] == sw["ftdo"]["T"] and sw["proposed"]["T"][1] < sw["proposed"]["bound"]
    assert all(math.isfinite(v) for v in sw["proposed"]["T"])
