"""Actuator limits (SPEC §9): the generated step saturates, its observer is driven by the applied
torque, a stuck encoder stays within the limit with a bounded state, and the scenario key
``limits.tau_max`` is validated."""
import numpy as np
import pytest

from ftsmc.runtime import scenario, simulate
from ftsmc.runtime.build import CFunction, function_entry


def _p(cid):
    vals = scenario.load().controller_values(cid)
    return np.array([vals[n] for n in function_entry(f"arm2pm_{cid}_step")["inputs"][6]["entries"]])


@pytest.mark.parametrize("precision", ["double", "float"])
def test_step_returns_the_clipped_command_and_its_observer_uses_it(precision):
    """tau = clip(tau_cmd); the FTDO's z1 update at eta = 0 reveals f0, which must be
    N0^-1 (tau_applied - B0 q' - G0), not u (they differ whenever a joint saturates)."""
    step = CFunction("arm2pm_ftdo_step", precision)
    mass, cor, grav = (CFunction(f"arm2pm_dynamics_{k}") for k in ("mass", "coriolis", "gravity"))
    p = _p("ftdo")
    h, pa = p[-1], p[:5]
    rng = np.random.default_rng(11)
    tol = 1e-7 if precision == "double" else 2e-2
    saturated = 0
    for _ in range(20):
        q, dq, qd, dqd = (rng.uniform(-1, 1, 2) for _ in range(4))
        ddqd = rng.uniform(-30, 30, 2)
        z2 = rng.uniform(-1, 1, 2)
        lim = rng.uniform(2, 30, 2).astype(step.dtype).astype(float)
        tau, x_next, _, _, cmd = (v.astype(float).ravel() for v in step(q, dq, qd, dqd, ddqd, np.concatenate([dq, z2]), p, lim))
        np.testing.assert_allclose(tau, np.clip(cmd, -lim, lim), rtol=0, atol=0)
        saturated += np.any(tau != cmd)
        f0_step = (x_next[:2] - dq.astype(np.float32 if precision == "float" else float)) / h - z2
        f0 = np.linalg.solve(mass(q, pa)[0], tau - cor(q, dq, pa)[0] @ dq - grav(q, pa)[0].ravel())
        scale = np.max(np.abs(f0)) + 1
        assert np.max(np.abs(f0_step - f0)) / scale < tol
    assert saturated >= 5


def test_infinite_limit_is_exactly_no_limit():
    step = CFunction("arm2pm_proposed_step")
    prob = simulate.problem(scenario.load(), "proposed", 2)
    x = simulate.initial_state(prob)
    qd, dqd, ddqd = simulate.sines_eval(*prob.ref, 2, 0.0)
    tau, x_next, _, _, cmd = step(prob.q0, prob.dq0, qd, dqd, ddqd * 1e3, x, prob.p_ctrl, [np.inf, np.inf])
    np.testing.assert_array_equal(tau, cmd)
    assert np.all(np.abs(cmd) > 300)


def _stuck_encoder(lim, seconds):
    """The arm held still at case 1's q0 (encoder stuck, q' = 0) while the reference moves."""
    prob = simulate.problem(scenario.load(), "proposed", 1)
    step = CFunction("arm2pm_proposed_step")
    x, q, dq = simulate.initial_state(prob), prob.q0.copy(), np.zeros(2)
    taus, xs = [], []
    for k in range(int(round(seconds / prob.h))):
        qd, dqd, ddqd = simulate.sines_eval(*prob.ref, 2, k * prob.h)
        tau, x, _, _, _ = (v.ravel() for v in step(q, dq, qd, dqd, ddqd, x, prob.p_ctrl, lim))
        if not (np.all(np.isfinite(tau)) and np.all(np.isfinite(x))):
            return np.array(taus), np.array(xs), k * prob.h
        taus.append(tau), xs.append(x)
    return np.array(taus), np.array(xs), None


def test_stuck_encoder_stays_within_the_limit_with_a_bounded_state():
    # without a limit the observer winds up: |tau| passes 1e3 N m within a second and then overflows
    taus, _, failed = _stuck_encoder([np.inf, np.inf], 3.0)
    assert failed is not None or np.abs(taus).max() > 1e12
    assert np.abs(taus).max() > 1e3
    taus, xs, failed = _stuck_encoder([50.0, 50.0], 3.0)
    assert failed is None
    assert np.abs(taus).max() <= 50.0
    # bounded (measured over 20 s: periodic with the reference, max |x| = 858, the adaptive k3
    # during each torque reversal) and the adaptive gain comes back down to k3_min afterwards
    assert np.abs(xs).max() < 2e3
    k3 = xs[-2500:, 4:6]                                               # last 0.5 s
    assert np.all(k3 < 5.0), k3.max()


@pytest.mark.parametrize("value, needle", [
    ("[-1.0, 5.0]", "limits.tau_max[0] must be > 0"),
    ("[0.0, 5.0]", "limits.tau_max[0] must be > 0"),
    ("[5.0, nan]", "limits.tau_max[1] must be > 0"),
    ("[5.0]", "limits.tau_max must be a list of 2 numbers"),
    ("5.0", "limits.tau_max must be a list of 2 numbers"),
    ("[5.0, 'x']", "limits.tau_max[1] must be a number"),
])
def test_bad_limits_are_refused(value, needle):
    with pytest.raises(scenario.ScenarioError, match=needle.replace("[", r"\[").replace("]", r"\]")):
        scenario.load(overrides=[f"limits.tau_max={value}"])


def test_limits_default_to_none_and_accept_inf_per_joint():
    assert scenario.load().tau_max == (np.inf, np.inf)
    assert scenario.load(overrides=["limits.tau_max=[inf, 3]"]).tau_max == (np.inf, 3.0)
