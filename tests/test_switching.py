"""Issue 25 item 4: the sign laws' switching budget (runtime/switching.py), the number that says why
they cannot be tuned on the Panda: recomputed for RESULTS.md, and its claim checked by closed loops
(a kw at the needed value settles every case but breaks the torque margin, one at the allowed value
does not settle)."""
import functools
import re
from pathlib import Path

import numpy as np
import pytest

from ftsmc.runtime import metrics, scenario, switching
from ftsmc.runtime.problem import controller_gains
from ftsmc.runtime.simulate import simulate
from ftsmc.runtime.tune import TORQUE_MARGIN, with_gains

RESULTS = Path(__file__).resolve().parents[1] / "RESULTS.md"


@functools.lru_cache(maxsize=None)
def _budget(robot: str) -> dict:
    return switching.budget(scenario.load(robot=robot))


@pytest.fixture(params=["ur5", "panda"])
def budget(request):
    return _budget(request.param)


def test_results_state_the_recomputed_budget(budget):
    """RESULTS.md's row of each shipped robot: kw needed, allowed (any signs, favourable signs), ratio."""
    text = RESULTS.read_text()
    num = r"([0-9][0-9.e+-]*)"
    row = re.search(rf"^\| {budget['robot']} \| {num} \| {num} \| {num} \| {num} \|", text, re.M)
    assert row, f"RESULTS.md has no switching-budget row for {budget['robot']}"
    cells = [float(c) for c in row.groups()]
    want = [budget["kw_needed"], budget["kw_allowed"], budget["kw_allowed_diagonal"], budget["ratio"]]
    assert cells == [float(f"{w:.3g}") for w in want]


def test_budget_is_the_largest_disturbance_and_the_tightest_joint(budget):
    assert budget["kw_needed"] == max(budget["needed"]) > 0
    assert budget["kw_allowed"] == min(budget["allowed"]) <= budget["kw_allowed_diagonal"] == min(budget["allowed_diagonal"])
    assert all(a <= d for a, d in zip(budget["allowed"], budget["allowed_diagonal"]))   # sum_j |N_ij| >= N_ii


@pytest.mark.parametrize("cid", ["ntsmc", "nftsmc"])
def test_on_the_panda_no_switching_gain_both_settles_and_keeps_the_margin(cid):
    """The Panda's budget is over 1: at kw = needed every case settles but a torque goes over the margin;
    at kw = allowed some case does not settle (its sliding is lost)."""
    scen = scenario.load(robot="panda")
    b = _budget("panda")
    assert b["ratio"] > 1
    lim = np.asarray(scen.tau_max, float)
    outcome = {}
    for label, kw in (("needed", b["kw_needed"]), ("allowed", b["kw_allowed"])):
        s = with_gains(scen, cid, {"kw": kw}).replace(log_every=1)
        settled, peak = True, 0.0
        for case in range(1, len(s.cases) + 1):
            m = metrics.compute(simulate(s, cid, case), s.settle_tol, controller_gains(s, cid), lim)
            settled &= None not in m["settling_time"]
            peak = max(peak, float(np.max(np.asarray(m["peak_tau"]) / lim)))
        outcome[label] = settled, peak
    assert outcome["needed"][0] and outcome["needed"][1] > TORQUE_MARGIN
    assert not outcome["allowed"][0]
