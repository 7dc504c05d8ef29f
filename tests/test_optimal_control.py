"""docs/optimal-control.md's IPOPT client, run as it stands: the UR5's minimum-effort motion from the
generated baked forward dynamics, replayed through Pinocchio's aba with SciPy's solve_ivp."""
import re
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pinocchio", reason="the replay uses Pinocchio: pip install 'ftsmc[bench]'")
pytest.importorskip("scipy")

DOC = Path(__file__).resolve().parents[1] / "docs" / "optimal-control.md"


@pytest.fixture(scope="module")
def example():
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)
    assert len(blocks) == 1, "the example is one python block"
    ns = {}
    exec(compile(blocks[0], str(DOC), "exec"), ns)
    return ns


def test_the_motion_is_optimal_and_within_the_urdf_limits(example):
    ns = example
    assert ns["sol"].stats()["success"], ns["sol"].stats()["return_status"]
    n, X, U = ns["n"], ns["Xs"], ns["Us"]
    np.testing.assert_allclose(X[:, 0], np.r_[ns["q_start"], np.zeros(n)], atol=1e-8)
    np.testing.assert_allclose(X[:, -1], np.r_[ns["q_goal"], np.zeros(n)], atol=1e-8)
    assert np.all(np.abs(U) <= ns["tau_max"][:, None] * (1 + 1e-7))
    assert np.all(np.abs(X[n:]) <= ns["v_max"][:, None] * (1 + 1e-7))
    assert np.max(np.abs(X[n:]) / ns["v_max"][:, None]) > 0.99          # the velocity limit shapes the motion
    step = ns["step"]
    for k in range(U.shape[1]):                                           # the dynamics hold on every interval
        np.testing.assert_allclose(np.array(step(X[:, k], U[:, k])).ravel(), X[:, k + 1], atol=1e-6)


def test_the_replay_through_pinocchio_agrees(example):
    """An independent model (Pinocchio's URDF parser and aba) and integrator (adaptive RK45)."""
    assert example["replay_error"] < 2e-3
    assert example["derivative_error"] < 1e-8


def test_replay_fails_for_another_torque(example):
    """The replay check can fail: the same replay with the torques 1 % larger ends far away."""
    from scipy.integrate import solve_ivp
    ns = example
    x = ns["Xs"][:, 0]
    for k in range(ns["N"]):
        x = solve_ivp(ns["rhs"], (0, ns["h"]), x, args=(1.01 * ns["Us"][:, k],), rtol=1e-10, atol=1e-10).y[:, -1]
    assert np.max(np.abs(x - ns["Xs"][:, -1])) > 10 * ns["replay_error"]
