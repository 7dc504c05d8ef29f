"""Verdicts with a tie tolerance (runtime.verdicts), shared by RESULTS.md, campaigns and the notebook."""
from ftsmc.runtime import verdicts


def test_ties_and_smallest():
    assert verdicts.ties(1.0, 1.0 + 0.9 * verdicts.TIE_TOL) and not verdicts.ties(1.0, 1.0 + 1.1 * verdicts.TIE_TOL)
    assert verdicts.smallest({"a": 1.0, "b": 1.0007}, "b") == "tie"        # 0.07 % is not a loss
    assert verdicts.smallest({"a": 1.0, "b": 1.05}, "a") == "yes"
    assert verdicts.smallest({"a": 1.0, "b": 1.05}, "b") == "no"
    assert verdicts.smallest({"a": float("nan"), "b": 2.0}, "b") == "yes"
    assert verdicts.best({"a": None, "b": float("inf")}) == []


def test_combine():
    assert verdicts.combine(["yes", "yes"]) == "yes"
    assert verdicts.combine(["yes", "tie"]) == "tie"
    assert verdicts.combine(["yes", "no"]) == "partly"
    assert verdicts.combine(["no", "no"]) == "no"
    assert "within 1%" in verdicts.table([("c", "yes", "e")])
