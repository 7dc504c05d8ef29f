"""Settling-time bounds (SPEC §4) against independent references: quadrature, integration of the
scalar comparison systems, and a simulation of the per-joint sliding dynamics."""
from __future__ import annotations

import json
import math
import random
import subprocess
import sys

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import quad, solve_ivp
from scipy.optimize import brentq

from ftsmc.derive import bounds
from ftsmc.derive import settling_cli

QUAD = dict(epsabs=0.0, epsrel=1e-13, limit=400)


def random_lemma_params(rng: random.Random):
    """Valid Lemma 1 parameters: alpha, beta in [0.1, 10], gamma in [0.5, 2], p gamma < 1 < k gamma."""
    gamma = rng.uniform(0.5, 2.0)
    return (10 ** rng.uniform(-1, 1), 10 ** rng.uniform(-1, 1),
            rng.uniform(0.05, 0.95) / gamma, rng.uniform(1.05, 3.0) / gamma, gamma)


def random_surface(rng: random.Random):
    b = rng.uniform(1.05, 1.95)
    return 10 ** rng.uniform(-1, 1), 10 ** rng.uniform(-1.5, 0.5), b * rng.uniform(1.1, 2.5), b


def _log_rate(u, alpha, beta, p, k, gamma):
    """log of (alpha V^p + beta V^k)^gamma at V = e^u, without overflow."""
    return gamma * np.logaddexp(math.log(alpha) + p * u, math.log(beta) + k * u)


def quad_least(alpha, beta, p, k, gamma, theta=0.0, v_low=0.0):
    """Reference: int_{v_low}^inf dV / ((alpha V^p + beta V^k)^gamma - theta), in u = ln V."""
    def f(u):
        lr = _log_rate(u, alpha, beta, p, k, gamma)
        return math.exp(u - lr) if theta == 0.0 else math.exp(u - lr) / (1.0 - theta * math.exp(-lr))

    lo = -math.inf if v_low == 0.0 else math.log(v_low)
    uc = max(math.log(alpha / beta) / (k - p), lo + 1.0)
    return quad(f, lo, uc, **QUAD)[0] + quad(f, uc, math.inf, **QUAD)[0]


def quad_slide(lam1, lam2, a, b, x_low=0.0, x_high=math.inf):
    """Reference: int lam2^(1/b) dx / (arctan x + lam1 x^a)^(1/b), in u = ln x."""
    r = 1.0 / b

    def f(u):
        log_atan = u if u < -20 else (math.log(math.pi / 2) if u > 700 else math.log(math.atan(math.exp(u))))
        return math.exp(u - r * np.logaddexp(log_atan, math.log(lam1) + a * u))

    lo = -math.inf if x_low == 0.0 else math.log(x_low)
    hi = math.inf if x_high == math.inf else math.log(x_high)
    mid = min(max(0.0, lo + 1.0), hi - 1.0) if math.isfinite(hi) else max(0.0, lo + 1.0)
    return lam2**r * (quad(f, lo, mid, **QUAD)[0] + quad(f, mid, hi, **QUAD)[0])


# --------------------------------------------------------------------------- spec values


def test_spec_sanity_values():
    b = bounds.lemma1(1, 1, 0.5, 1.5, 1)
    assert b.T_classical == pytest.approx(4.0, rel=1e-15)
    assert b.T_least == pytest.approx(math.pi, rel=1e-14)
    gains, n = bounds.scenario_gains(bounds.load_scenario())
    assert n == 2
    s = bounds.sliding_bound(gains["lam1"], gains["lam2"], gains["a"], gains["b"])
    assert s.Ts_exact == pytest.approx(2.17, abs=0.005)
    assert s.Ts_closed == pytest.approx(3.26, abs=0.005)


def test_symbolic_least_bound_is_pi_and_equals_the_integral():
    e = bounds.lemma1_expressions()
    alpha, beta, p, k, gamma = e.symbols
    vals = {alpha: 1, beta: 1, p: sp.Rational(1, 2), k: sp.Rational(3, 2), gamma: 1}
    assert sp.simplify(e["T_least"].subs(vals) - sp.pi) == 0
    assert sp.simplify(e["T1"].subs(vals) - 4) == 0
    assert sp.simplify(e["integral"].subs(vals).doit() - sp.pi) == 0


def test_symbolic_and_numeric_layers_agree():
    rng = random.Random(7)
    l1, sl, re = bounds.lemma1_expressions(), bounds.sliding_expressions(), bounds.reaching_expressions()
    T1, Ts = bounds.lambdify(l1, "T1"), bounds.lambdify(l1, "T_least")
    closed = bounds.lambdify(sl, "Ts_closed")
    r_alpha, r_beta = bounds.lambdify(re, "alpha"), bounds.lambdify(re, "beta")
    r_least = bounds.lambdify(re, "T_reach_least")
    for _ in range(20):
        prm = random_lemma_params(rng)
        assert T1(*prm) == pytest.approx(bounds.classical_time(*prm), rel=1e-12)
        assert Ts(*prm) == pytest.approx(bounds.least_time(*prm), rel=1e-10)
        srf = random_surface(rng)
        assert closed(*srf) == pytest.approx(bounds.sliding_closed_form(*srf), rel=1e-12)
        g = (rng.uniform(1, 20), rng.uniform(1, 20), rng.uniform(0.1, 0.9), rng.uniform(1.1, 2.0),
             rng.randint(1, 7), rng.uniform(0.1, 3))
        rp = bounds.reaching_params(*g)
        assert (r_alpha(*g), r_beta(*g)) == pytest.approx((rp.alpha, rp.beta), rel=1e-12)
        assert r_least(*g) == pytest.approx(bounds.reaching_bound(*g)[1].T_least, rel=1e-10)
    assert "\\Gamma" in bounds.latex(l1) and "\\lambda_2" in bounds.latex(sl)


# --------------------------------------------------------------------------- Lemma 1


def test_least_bound_equals_quadrature_on_random_parameters():
    rng = random.Random(1)
    for _ in range(40):
        prm = random_lemma_params(rng)
        assert bounds.least_time(*prm) == pytest.approx(quad_least(*prm), rel=1e-8), prm


def test_least_bound_never_exceeds_classical():
    rng = random.Random(2)
    for _ in range(500):
        prm = random_lemma_params(rng)
        assert bounds.least_time(*prm) <= bounds.classical_time(*prm)


def _settle_lemma1(prm, v0, eps):
    """Integrate V' = -(alpha V^p + beta V^k)^gamma in u = ln V from V0 until V = eps."""
    def rhs(t, u):
        return [-math.exp(min(_log_rate(u[0], *prm) - u[0], 700.0))]   # clamp: trial steps only

    hit = lambda t, u: u[0] - math.log(eps)   # noqa: E731
    hit.terminal = True
    sol = solve_ivp(rhs, (0.0, 1e3), [math.log(v0)], method="RK45", events=hit,
                    rtol=1e-11, atol=1e-12)
    assert sol.status == 1, sol.message
    return sol.t_events[0][0]


@pytest.mark.parametrize("prm", [(1.0, 1.0, 0.5, 1.5, 1.0), (0.7, 3.0, 0.4, 1.3, 1.5),
                                 (13.9288, 8.0, 0.8, 1.2, 1.0)])
def test_comparison_system_approaches_least_bound_from_below(prm):
    alpha, beta, p, k, gamma = prm
    T = bounds.least_time(*prm)
    eps = 1e-25
    head = eps ** (1 - p * gamma) / (alpha**gamma * (1 - p * gamma))    # time from eps to 0, at most
    times = []
    for v0 in (1.0, 1e2, 1e4, 1e8, 1e16):
        t = _settle_lemma1(prm, v0, eps)
        tail = v0 ** (1 - k * gamma) / (beta**gamma * (k * gamma - 1))  # time from inf to V0, at most
        assert t < T
        assert T - t <= head + tail + 1e-8 * T
        assert t == pytest.approx(quad_least(*prm, v_low=eps) - quad_least(*prm, v_low=v0), rel=1e-7)
        times.append(t)
    assert times == sorted(times) and T - times[-1] < 0.01 * T


# --------------------------------------------------------------------------- Lemma 2


def test_lemma2_classical_residual_and_least_on_random_parameters():
    rng = random.Random(3)
    for _ in range(25):
        prm = random_lemma_params(rng)
        theta, mu = 10 ** rng.uniform(-3, 1), rng.uniform(0.05, 0.95)
        b = bounds.lemma2(*prm, theta, mu)
        alpha, beta, p, k, gamma = prm
        assert b.T_classical == pytest.approx(bounds.classical_time(*prm) / mu, rel=1e-14)
        # outside the residual set the decrease keeps the fraction mu, and the set is the lemma's min
        rate = (alpha * b.residual_V**p + beta * b.residual_V**k) ** gamma
        assert rate >= theta / (1 - mu) * (1 - 1e-12)
        lvl = theta / (1 - mu)
        assert b.residual_V == pytest.approx(min((lvl ** (1 / gamma) / alpha) ** (1 / p),
                                                 (lvl ** (1 / gamma) / beta) ** (1 / k)), rel=1e-12)
        assert b.T_least == pytest.approx(quad_least(*prm, theta=theta, v_low=b.residual_V), rel=1e-8)
        assert b.T_least <= bounds.least_time(*prm) / mu <= b.T_classical


def test_lemma2_comparison_system_with_constant_theta():
    prm, theta, mu = (1.0, 2.0, 0.5, 1.5, 1.2), 0.3, 0.4
    alpha, beta, p, k, gamma = prm
    b = bounds.lemma2(*prm, theta, mu)

    def rhs(t, v):
        return [-(alpha * v[0] ** p + beta * v[0] ** k) ** gamma + theta]

    enter = lambda t, v: v[0] - b.residual_V   # noqa: E731
    times = []
    for v0 in (1.0, 1e2, 1e4, 1e6):
        sol = solve_ivp(rhs, (0.0, b.T_classical + 5.0), [v0], method="LSODA", events=enter,
                        rtol=1e-11, atol=1e-14, dense_output=True)
        t_in = sol.t_events[0][0]
        tail = v0 ** (1 - k * gamma) / (mu * beta**gamma * (k * gamma - 1))
        assert t_in < b.T_least <= b.T_classical
        assert b.T_least - t_in <= tail + 1e-8
        assert t_in == pytest.approx(quad_least(*prm, theta=theta, v_low=b.residual_V)
                                     - quad_least(*prm, theta=theta, v_low=v0), rel=1e-7)
        # the residual set, once entered, is never left; V settles at the equilibrium inside it
        after = np.linspace(t_in + 1e-9, sol.t[-1], 400)
        assert np.all(sol.sol(after)[0] <= b.residual_V * (1 + 1e-9))
        v_eq = brentq(lambda v: (alpha * v**p + beta * v**k) ** gamma - theta, 0.0, b.residual_V)
        assert sol.y[0, -1] == pytest.approx(v_eq, rel=1e-6)
        times.append(t_in)
    assert times == sorted(times)


# --------------------------------------------------------------------------- reaching (Lemma 3)


def test_reaching_mapping_bounds_the_true_lyapunov_derivative():
    """For random s, -rho_min sum(kap1 |s_i|^(1+nu1) + kap2 |s_i|^(1+nu2)) <= -(alpha V^p + beta V^k)."""
    rng = np.random.default_rng(4)
    for _ in range(200):
        n = int(rng.integers(1, 8))
        kap1, kap2, nu1, nu2, rho = rng.uniform(0.5, 20), rng.uniform(0.5, 20), rng.uniform(0.05, 0.95), \
            rng.uniform(1.05, 2.5), rng.uniform(0.1, 3)
        rp = bounds.reaching_params(kap1, kap2, nu1, nu2, n, rho)
        s = rng.normal(size=n) * 10 ** rng.uniform(-3, 3)
        V = 0.5 * s @ s
        vdot = -rho * np.sum(kap1 * np.abs(s) ** (1 + nu1) + kap2 * np.abs(s) ** (1 + nu2))
        assert vdot <= -(rp.alpha * V**rp.p + rp.beta * V**rp.k) * (1 - 1e-12)
    rp = bounds.reaching_params(8, 4, 0.6, 1.4, 2, 1.0)
    assert (rp.alpha, rp.beta, rp.p, rp.k) == pytest.approx((8 * 2**0.8, 8.0, 0.8, 1.2), rel=1e-14)
    # gamma = 1: the reaching bounds are exactly proportional to 1/rho_min
    r1, r3 = bounds.reaching_bound(8, 4, 0.6, 1.4, 2, 1.0)[1], bounds.reaching_bound(8, 4, 0.6, 1.4, 2, 3.0)[1]
    assert r3.T_least == pytest.approx(r1.T_least / 3, rel=1e-12)


# --------------------------------------------------------------------------- sliding


def test_sliding_exact_matches_quadrature_and_closed_form_is_above():
    rng = random.Random(5)
    for _ in range(30):
        srf = random_surface(rng)
        s = bounds.sliding_bound(*srf)
        assert s.Ts_exact == pytest.approx(quad_slide(*srf), rel=1e-8), srf
        assert s.Ts_closed >= s.Ts_exact
    for lam1 in (1e-6, 1e-3, 1e3, 1e9):          # extreme crossovers of arctan x and lam1 x^a
        assert bounds.sliding_exact(lam1, 0.25, 2.0, 1.5) == pytest.approx(
            quad_slide(lam1, 0.25, 2.0, 1.5), rel=1e-8)


@pytest.mark.parametrize("srf", [(1.0, 0.25, 2.0, 1.5), (2.0, 0.5, 3.0, 1.2)])
def test_sliding_simulation_from_large_initial_error(srf):
    """Integrate e1' = -sig(e1) lam2^(-1/b) (|arctan e1| + lam1 |e1|^a)^(1/b) (the joint on s = 0)."""
    lam1, lam2, a, b = srf
    r = 1 / b
    s = bounds.sliding_bound(*srf)

    def rhs(t, e):
        x = e[0]
        return [-np.sign(x) * lam2 ** (-r) * (abs(math.atan(x)) + lam1 * abs(x) ** a) ** r]

    eps = 1e-12
    hit = lambda t, e: abs(e[0]) - eps   # noqa: E731
    hit.terminal = True
    head = lam2**r * (4 / math.pi) ** r * eps ** (1 - r) / (1 - r)
    times = []
    for x0 in (1e2, 1e5, -1e5, 1e9):
        sol = solve_ivp(rhs, (0.0, 10 * s.Ts_closed), [x0], method="LSODA", events=hit,
                        rtol=1e-12, atol=1e-18)
        assert sol.status == 1, sol.message
        t = sol.t_events[0][0]
        tail = lam2**r * lam1 ** (-r) * abs(x0) ** (1 - a * r) / (a * r - 1)
        assert t < s.Ts_exact < s.Ts_closed
        assert s.Ts_exact - t <= head + tail + 1e-8
        assert t == pytest.approx(quad_slide(*srf, x_low=eps, x_high=abs(x0)), rel=1e-7)
        times.append(t)
    assert times[1] == pytest.approx(times[2], rel=1e-9)          # sign symmetry
    assert times[0] < times[1] < times[3]


# --------------------------------------------------------------------------- design and inverse


def test_design_total_is_the_sum_and_observer_is_optional():
    gains, n = bounds.scenario_gains(bounds.load_scenario())
    d = bounds.design(gains, n)
    assert d.observer is None and not d.observer_included
    assert d.total_least == pytest.approx(d.reach.T_least + d.slide.Ts_exact, rel=1e-15)
    assert d.total_classical == pytest.approx(d.reach.T_classical + d.slide.Ts_closed, rel=1e-15)
    d2 = bounds.design(gains, n, observer=0.5)
    assert d2.total_least == pytest.approx(d.total_least + 0.5, rel=1e-15)
    d3 = bounds.design(gains, n, theta=0.1, mu=0.5)
    assert isinstance(d3.reach, bounds.Lemma2Bound) and d3.reach.T_least < d3.reach.T_classical


def test_scenario_file_is_merged_over_the_robots(tmp_path):
    """A file's gains over the robot's scenario; n is the robot's (a scenario belongs to one robot)."""
    f = tmp_path / "s.toml"
    f.write_text("[gains]\nkap1 = 16.0\n")
    gains, n = bounds.scenario_gains(bounds.load_scenario(f))
    assert n == 2 and gains["kap1"] == 16.0 and gains["kap2"] == 4.0 and gains["lam2"] == 0.25
    gains, n = bounds.scenario_gains(bounds.load_scenario(f, robot="ur5"))
    assert n == 6 and gains["kap1"] == 16.0 and gains["nu1"] == 0.5          # ur5's scenario: nu1 = 0.5


def test_target_inverse():
    gains, n = bounds.scenario_gains(bounds.load_scenario())
    d = bounds.design(gains, n, observer=0.1)
    reach, surf = bounds.propose_scaling(gains, n, 2.5, observer=0.1)
    # reaching bounds scale exactly as 1/c
    assert reach.factor == pytest.approx(d.reach.T_least / (2.5 - 0.1 - d.slide.Ts_exact), rel=1e-9)
    assert reach.after["kap1"] == pytest.approx(8 * reach.factor) and reach.after["lam1"] == 1.0
    for p in (reach, surf):
        assert p.factor > 1 and not p.already_met
        assert p.total_least_after == pytest.approx(2.5, rel=1e-9)
        t = lambda c, p=p: bounds.design({**gains, **{g: gains[g] * c for g in p.scaled}}, n,  # noqa: E731
                                         observer=0.1).total_least
        assert t(p.factor * 1.001) < 2.5 < t(p.factor / 1.001)
    # slide alone exceeds 2 s: kap scaling cannot help, lam1 scaling can
    reach, surf = bounds.propose_scaling(gains, n, 2.0)
    assert reach.factor is None and "cannot reach" in reach.message
    assert surf.factor is not None and surf.total_least_after == pytest.approx(2.0, rel=1e-9)
    # already under target: report it, factor < 1
    reach, surf = bounds.propose_scaling(gains, n, 10.0)
    assert reach.already_met and reach.factor < 1 and surf.factor < 1


# --------------------------------------------------------------------------- validation


@pytest.mark.parametrize("call, text", [
    (lambda: bounds.lemma1(1, 1, 1.2, 1.5, 1), "p*gamma must be < 1 (got 1.2)"),
    (lambda: bounds.lemma1(1, 1, 0.5, 0.9, 1), "k*gamma must be > 1"),
    (lambda: bounds.lemma1(0, 1, 0.5, 1.5, 1), "alpha must be > 0"),
    (lambda: bounds.lemma1(1, -2, 0.5, 1.5, 1), "beta must be > 0"),
    (lambda: bounds.lemma1(1, 1, 0.5, 1.5, float("nan")), "gamma must be finite"),
    (lambda: bounds.lemma1(1, 1, 0.5, 1.5, 0), "gamma must be > 0"),
    (lambda: bounds.lemma2(1, 1, 0.5, 1.5, 1, 0.1, 1.0), "0 < mu < 1"),
    (lambda: bounds.lemma2(1, 1, 0.5, 1.5, 1, 0.0, 0.5), "theta must be > 0"),
    (lambda: bounds.sliding_bound(1, 0.25, 2, 2.0), "1 < b < 2"),
    (lambda: bounds.sliding_bound(1, 0.25, 1.4, 1.5), "a must be > b"),
    (lambda: bounds.sliding_bound(1, 0, 2, 1.5), "lam2 must be > 0"),
    (lambda: bounds.reaching_params(8, 4, 1.0, 1.4, 2), "0 < nu1 < 1"),
    (lambda: bounds.reaching_params(8, 4, 0.6, 1.0, 2), "nu2 must be > 1"),
    (lambda: bounds.reaching_params(8, 4, 0.6, 1.4, 1.5), "n (number of joints)"),
    (lambda: bounds.reaching_params(8, 4, 0.6, 1.4, 2, 0), "rho_min must be > 0"),
    (lambda: bounds.design(dict(lam1=1, lam2=.25, a=2, b=1.5, kap1=8, kap2=4, nu1=.6, nu2=1.4), 2,
                           observer=-1), "observer bound must be >= 0"),
])
def test_preconditions_are_named(call, text):
    with pytest.raises(bounds.BoundError, match=None) as err:
        call()
    assert text in str(err.value)
    assert isinstance(err.value, ValueError)


# --------------------------------------------------------------------------- command line


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "ftsmc.derive.settling_cli", *args],
                          capture_output=True, text=True, timeout=60)


def test_cli_subprocess_json_and_error():
    out = _cli("lemma1", "--alpha", "1", "--beta", "1", "--p", "0.5", "--k", "1.5", "--gamma", "1", "--json")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert set(data) == {"T_classical", "T_least"}
    assert data["T_least"] == pytest.approx(math.pi, rel=1e-14) and data["T_classical"] == 4.0

    out = _cli("design", "--json")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert set(data) == {"reach", "slide", "observer", "total", "assumption"} and data["observer"] is None
    assert data["assumption"]["rho_min"] == 1.0 and data["assumption"]["met"] is None   # not run: unknown
    assert data["slide"]["least"] == pytest.approx(2.17, abs=0.005)

    out = _cli("lemma1", "--alpha", "1", "--beta", "1", "--p", "1.2", "--k", "1.5", "--gamma", "1", "--json")
    assert out.returncode == 2 and out.stdout == ""
    assert out.stderr.strip().splitlines() == ["settling-time: error: p*gamma must be < 1 (got 1.2)"]


def _main(capsys, *args):
    settling_cli.main(list(args))
    return capsys.readouterr().out


def test_cli_lemma2_and_design_json(capsys, tmp_path):
    data = json.loads(_main(capsys, "lemma2", "--alpha", "2", "--beta", "0.5", "--p", "0.3", "--k", "2",
                            "--gamma", "1.1", "--theta", "0.2", "--mu", "0.3", "--json"))
    assert set(data) == {"T_classical", "T_least", "residual_V"}
    ref = bounds.lemma2(2, 0.5, 0.3, 2, 1.1, 0.2, 0.3)
    assert data == {"T_classical": ref.T_classical, "T_least": ref.T_least, "residual_V": ref.residual_V}

    f = tmp_path / "s.toml"
    f.write_text("[gains]\nkap1 = 16.0\n")
    data = json.loads(_main(capsys, "design", "--scenario", str(f), "--observer-bound", "0.3", "--json"))
    d = bounds.design({**bounds.scenario_gains(bounds.load_scenario())[0], "kap1": 16.0}, 2, observer=0.3)
    assert data["observer"] == {"classical": 0.3, "least": 0.3}
    assert data["total"] == {"classical": d.total_classical, "least": d.total_least}
    assert data["reach"] == {"classical": d.reach.T_classical, "least": d.reach.T_least}

    data = json.loads(_main(capsys, "design", "--target-T", "2.0", "--json"))
    assert data["target"]["reaching"]["factor"] is None
    assert data["target"]["surface"]["least_total"] == pytest.approx(2.0, rel=1e-9)


def test_cli_tables_and_latex(capsys):
    text = _main(capsys, "lemma1", "--alpha", "1", "--beta", "1", "--p", "0.5", "--k", "1.5")
    assert "classical" in text and "3.14159" in text and "0.785398" in text
    text = _main(capsys, "design")
    assert "not defined" in text and "exclude" in text and "2.17359" in text
    text = _main(capsys, "design", "--latex")
    assert "\\int" in text and "\\kappa_1" in text and "T_{\\mathrm{obs}}" in text


@pytest.mark.parametrize("args, text", [
    (["lemma1", "--alpha", "nan", "--beta", "1", "--p", "0.5", "--k", "1.5"], "--alpha: must be finite"),
    (["lemma1", "--alpha", "1", "--beta", "inf", "--p", "0.5", "--k", "1.5"], "--beta: must be finite"),
    (["lemma1", "--alpha", "1"], "required"),
    (["lemma2", "--alpha", "1", "--beta", "1", "--p", "0.5", "--k", "1.5", "--theta", "1", "--mu", "2"],
     "0 < mu < 1"),
    (["design", "--set", "gains.b=2.5"], "1 < b < 2"),
    (["design", "--set", "gains.nu2=0.5"], "nu2 must be > 1"),
    (["design", "--rho-min", "0"], "rho_min must be > 0"),
    (["design", "--scenario", "/nonexistent/scenario.toml"], "does not exist"),
    ([], "required"),
])
def test_cli_bad_input_is_one_line_exit_2(capsys, args, text):
    with pytest.raises(SystemExit) as ex:
        settling_cli.main(args)
    assert ex.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and err.startswith("settling-time: error: ")
    assert text in err


def test_cli_bad_toml_is_one_line_exit_2(capsys, tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("[gains\nkap1 = \n")
    with pytest.raises(SystemExit) as ex:
        settling_cli.main(["design", "--scenario", str(f)])
    err = capsys.readouterr().err
    assert ex.value.code == 2 and len(err.strip().splitlines()) == 1 and "error" in err


def test_observed_runs_checked_against_what_the_bound_assumes():
    """Closed loop (C) from the five cases and random initial errors. The time bound assumes
    rho = lam2 b |e2|^(b-1) >= rho_min = 1 while reaching; these runs break it (rho = 0 where e2 = 0),
    so no time bound is asserted. What SPEC §10 says holds instead is checked: reaching completes
    before int rho dt reaches T* (rho_min = 1), recomputed here from the runs."""
    import json
    import numpy as np
    from ftsmc.runtime import metrics, scenario
    from ftsmc.runtime.simulate import simulate
    r = subprocess.run([sys.executable, "-m", "ftsmc.derive.settling_cli", "design", "--json", "--observed", "10"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    a = out["assumption"]
    assert out["observed"]["runs"] == 15 and out["observed"]["worst"] is not None
    assert a["needs_abs_e2_at_least"] == pytest.approx((1 / (0.25 * 1.5)) ** 2)
    assert a["met"] is False and a["observed_min_rho"] < 1            # the assumption does not hold here
    assert a["T_star_rescaled"] == pytest.approx(out["reach"]["least"])
    assert a["rescaled_check"] is True and 0 < a["rescaled_reach_ratio_worst"] <= 1
    # independent recomputation for case 3 (the case whose reach time exceeds both reach bounds)
    sc = scenario.load(overrides=["log_every=1"])
    tr = simulate(sc, "proposed", 3)
    e2 = tr.dq - np.column_stack([np.cos(tr.t), -np.sin(tr.t)])
    rho = 0.25 * 1.5 * np.sqrt(np.abs(e2))
    reach = [int(np.argmax(np.abs(tr.s[:, j]) < 1e-3)) for j in range(2)]
    assert tr.t[reach[0]] > out["reach"]["least"]                     # longer than the time bound...
    resc = [np.trapezoid(rho[:i + 1, j], tr.t[:i + 1]) for j, i in enumerate(reach)]
    assert max(resc) <= a["T_star_rescaled"]                          # ...but within it in rescaled time
    m = metrics.compute(tr, gains=sc.controller_values("proposed"))
    np.testing.assert_allclose(m["reach_rescaled"], resc, rtol=1e-6)


def test_observed_observer_stage():
    """--observed reports the observer's worst settling time (SPEC §4) per threshold, and the least
    total with it; recomputed here from the five cases (no random states) with NumPy."""
    import numpy as np
    from ftsmc.runtime import scenario
    from ftsmc.runtime.simulate import simulate
    B = bounds
    sc = B.load_scenario(None, [])
    obs = settling_cli.observed_worst(sc, 0)
    ow = obs["observer_worst"]
    assert ow["thresholds"] == [0.05, 0.1, 0.2, 0.5, 1.0]
    run = scenario.load(overrides=["log_every=1"])
    worst = np.zeros(len(ow["thresholds"]))
    for k in range(1, 6):
        tr = simulate(run, "proposed", k)
        err = np.abs(tr.D - tr.D_hat).max(1)
        for i, x in enumerate(ow["thresholds"]):
            above = np.flatnonzero(err > x)
            t_last = np.inf if above.size and above[-1] == err.size - 1 else (tr.t[above[-1]] if above.size else 0.0)
            worst[i] = max(worst[i], t_last)
    assert [np.inf if v is None else v for v in ow["times"]] == pytest.approx(worst.tolist())
    assert 0 < ow["times"][3] < 1.0                            # at 0.5 rad/s² the observer settles early
    d = B.design(*B.scenario_gains(sc))
    tot = settling_cli.with_observer(d, obs)
    assert tot[3] == pytest.approx(ow["times"][3] + d.total_least)     # the total includes the observer stage
    text = settling_cli._run_design(settling_cli._parser().parse_args(["design", "--observed", "1"]))
    assert "observer stage" in text and "x = 0.5 rad/s^2: T_obs" in text
