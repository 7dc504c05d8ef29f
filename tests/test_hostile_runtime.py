"""Issue 18 (hostile input, round 2), the runtime's rows: messages that name the parameter,
campaign folders owned and claimed like every command's outputs, campaign inputs checked before
the first run, whole outputs after a kill at any point of a commit, and bench's checks."""
import re
import subprocess
import sys

import pytest

from ftsmc.runtime import scenario


def ftsmc(*args, cwd=None, env=None, timeout=600):
    return subprocess.run([sys.executable, "-m", "ftsmc.runtime.cli", *args], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=timeout)


def one_line(r, needle):
    assert r.returncode == 2, (r.returncode, r.stdout[-2000:], r.stderr[-2000:])
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr, r.stderr
    assert needle in r.stderr, r.stderr


# --- row 16: a run too short for its metrics, a per-joint list of the wrong length ----------------
@pytest.mark.parametrize("setting, needle", [
    ("horizon=1e-4", "horizon = 0.0001 s is shorter than 3 samples of h = 0.0002 s"),
    ("h=20", "horizon = 10 s is shorter than 3 samples of h = 20 s"),
    ("horizon=4e-4", "horizon = 0.0004 s is shorter than 3 samples"),    # 2 samples: the last half has one
    ("nominal.m=[1.0]", "nominal.m must be a list of 2 numbers (got [1.0])"),
    ("nominal.m=[1.0, 1.0, 1.0]", "nominal.m must be a list of 2 numbers"),
    ("nominal.l=[1.0]", "nominal.l must be a list of 2 numbers"),
])
def test_scenario_names_horizon_h_and_nominal_m(setting, needle):
    with pytest.raises(scenario.ScenarioError, match=re.escape(needle)):
        scenario.load(overrides=[setting])


def test_too_short_run_is_one_line_naming_horizon(tmp_path):
    one_line(ftsmc("simulate", "--set", "horizon=1e-4", "--out", str(tmp_path / "o"), "--no-figures"),
             "is shorter than 3 samples of h = 0.0002 s")
    assert not (tmp_path / "o").exists()
