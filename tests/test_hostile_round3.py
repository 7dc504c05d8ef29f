"""Issue 27 (hostile input, round 3): the robot folder, tuning, the API and verdicts. Every row: one
line naming the cause, exit 2 (the API: a TypeError/ValueError naming the argument), nothing written
or lost; each checked with a variant the issue does not write. Kept fast: the arm of our own
(conftest's own_arm, 3 joints), tuning with one or two trials."""
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

import ftsmc
from ftsmc import folder as folder_mod
from ftsmc.tuning import tune_folder
from ftsmc.runtime import files, scenario, scenario_rules
from ftsmc.derive.cli import main as derive_main
from ftsmc.runtime.cli import main as ftsmc_main

def _own() -> str:
    """conftest's arm of our own (tests run with --import-mode=importlib: conftest is not importable)."""
    import importlib.util
    spec = importlib.util.spec_from_file_location("_conftest_own", Path(__file__).with_name("conftest.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.OWN


OWN = _own()


def snapshot(folder: Path) -> dict:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def refused(capsys, args, needle, prog=ftsmc_main):
    """``args`` exit 2 with one line on stderr holding ``needle``."""
    capsys.readouterr()
    rc = prog([str(a) for a in args])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "Traceback" not in err, (rc, err)
    assert needle in err, err
    return err


def ok(capsys, args, prog=ftsmc_main) -> str:
    capsys.readouterr()
    rc = prog([str(a) for a in args])
    out = capsys.readouterr()
    assert rc == 0, out.err
    return out.out + out.err


@pytest.fixture
def arm(own_arm, tmp_path):
    """A copy of the arm of our own's folder (made by ftsmc new, not tuned) to change."""
    shutil.copytree(own_arm[0], tmp_path / "arm")
    (tmp_path / "own.urdf").write_text(OWN)
    return tmp_path / "arm"


def urdf(tmp_path, text=OWN, name="r.urdf") -> Path:
    (tmp_path / name).write_text(text)
    return tmp_path / name


def quiet(*_):
    pass


# --- row 1: a remake with another model or scenario drops the old tuning ----------------------------
def test_remake_with_another_model_drops_the_stale_tuning(arm, tmp_path, capsys):
    pytest.importorskip("optuna")
    tune_folder(arm, "proposed", trials=1, workers=0, say=quiet)
    tuned = (arm / "scenario.toml").read_text()
    assert "proposed: tuned over 1 trials" in tuned and (arm / "tuning" / "proposed.journal").is_file()
    ok(capsys, ["new", arm, "--urdf", tmp_path / "own.urdf", "--no-tune"])       # the same model: kept
    assert (arm / "scenario.toml").read_text() == tuned and (arm / "tuning" / "proposed.json").is_file()
    heavier = urdf(tmp_path, OWN.replace('<mass value="2.0"/>', '<mass value="2.5"/>'), "own.urdf")   # same file name
    log = ok(capsys, ["new", arm, "--urdf", heavier, "--no-tune"])
    assert "the tuning made for the old one was dropped" in log
    text = (arm / "scenario.toml").read_text()
    assert "tuned over" not in text and "chosen by ftsmc tune" not in text
    assert not (arm / "tuning").exists()                               # records, report, figure, journal
    marker = json.loads((arm / ".ftsmc-robot").read_text())
    assert set(marker["files"]) == {"scenario.toml"}
    out = ok(capsys, ["new", arm, "--urdf", heavier, "--name", "arm3", "--set", "limits.tau_max=[50.0, 40.0, 80.0]",
                      "--no-tune"])
    assert "dropped" not in out and not (arm / "own_arm").exists() and (arm / "arm3").is_dir()   # nothing to drop


# --- rows 2 and 3: limits as URDF means them -----------------------------------------------------------
@pytest.mark.parametrize("limit", ['lower="-1e16" upper="1e16"', 'lower="-1e300" upper="1e300"',
                                   'lower="-3.4e38" upper="1e4"'])
def test_unlimited_revolute_limits_are_continuous(tmp_path, limit):
    from ftsmc.derive.robots import from_urdf
    m = from_urdf(urdf(tmp_path, OWN.replace('lower="-2.5" upper="2.5"', limit)))
    assert m.info["limits"]["lower"][0] is None and m.info["limits"]["upper"][0] is None
    assert any("taken as continuous" in n for n in m.info["notes"])


def test_positions_are_written_in_full(own_arm):
    """The reference centre and the cases' q(0) are written with repr (six digits of a large centre
    lost the cases' errors); the file's values are the rules' bit for bit."""
    import tomllib
    from ftsmc.runtime import robot as robot_mod
    assert float(scenario_rules._fmt(scenario_rules.Exact(1.9e13 + 0.2))) == 1.9e13 + 0.2
    rb = robot_mod.load(own_arm[0])
    ch = scenario_rules.make(rb, None)
    raw = tomllib.loads((own_arm[0] / "scenario.toml").read_text())
    assert raw["reference"]["offset"] == list(ch.q_c)
    assert [c["q0"] for c in raw["cases"]] == [list(q0) for q0, _ in ch.cases]


@pytest.mark.parametrize("old, new, needle", [
    ('lower="0" upper="0.3"', 'lower="0" upper="0"', 'joint slide: <limit lower="0" upper="0"> is a zero range'),
    ('lower="0" upper="0.3"', 'upper="0"', 'joint slide: <limit lower="0" upper="0"> is a zero range'),
    ('lower="-1.5" upper="1.5"', '', 'joint pitch: <limit lower="0" upper="0"> is a zero range'),
    ('lower="0" upper="0.3"', 'lower="-1e300" upper="1e300"', "a prismatic joint's limits must be at most 1e+06 m"),
    ('lower="-1.5" upper="1.5"', 'lower="0.5"', "lower must be <= upper (a missing one is 0)"),
])
def test_urdf_default_limits_and_zero_ranges(tmp_path, capsys, old, new, needle):
    refused(capsys, ["new", tmp_path / "x", "--urdf", urdf(tmp_path, OWN.replace(old, new)), "--no-tune"], needle)
    assert not (tmp_path / "x").exists()


def test_only_upper_given_means_lower_zero(tmp_path):
    from ftsmc.derive.robots import from_urdf
    m = from_urdf(urdf(tmp_path, OWN.replace('lower="-2.5" upper="2.5"', 'upper="0.5"')))
    assert m.info["limits"]["lower"][0] == 0.0 and m.info["limits"]["upper"][0] == 0.5
    m = from_urdf(urdf(tmp_path, OWN.replace('lower="-1.5" upper="1.5"', 'lower="-0.7"')))       # upper 0
    assert (m.info["limits"]["lower"][1], m.info["limits"]["upper"][1]) == (-0.7, 0.0)


# --- row 4: verdicts on duplicated, empty or foreign rows -----------------------------------------------
@pytest.fixture
def results(tmp_path):
    pytest.importorskip("pandas"), pytest.importorskip("pyarrow")
    root = tmp_path / "results"
    shutil.copytree(Path(__file__).parents[1] / "results" / "campaigns" / "observers", root / "campaigns" / "observers")
    return root


def _twice(d):
    import pandas as pd
    return pd.concat([d, d])


def _one_row_twice(d):
    import pandas as pd
    return pd.concat([d, d.iloc[[5]]])


@pytest.mark.parametrize("tamper, needle", [
    (_twice, "appears 2 times"),
    (_one_row_twice, "appears 2 times"),
    (lambda d: d.iloc[:0], "no rows (run ftsmc campaign observers)"),
    (lambda d: d.assign(controller=d.controller.replace("ndo", "bogus")), "controller 'bogus' is not one of campaign"),
    (lambda d: d[d.controller != "sto"], "no rows of controller sto"),
])
def test_verdicts_refuse_rows_that_would_count_wrong(results, capsys, tamper, needle):
    import pandas as pd
    p = results / "campaigns" / "observers" / "runs.parquet"
    tamper(pd.read_parquet(p)).to_parquet(p)
    refused(capsys, ["verdicts", results], needle)
    assert not (results / "verdicts.json").exists()


# --- row 5: non-finite parameters after scaling, or in the manifest ---------------------------------------
@pytest.mark.parametrize("precision", ["double", "float"])
def test_a_scale_that_overflows_is_refused(arm, tmp_path, capsys, precision):
    refused(capsys, ["export", "--robot", arm, "--set", "nominal.scale.l2=1e308", "--set", "limits.tau_max=[9.0, 9.0, 9.0]",
                     "--precision", precision, "--out", tmp_path / "fw"], "nominal.scale.l2 = 1e+308 makes l2.")
    refused(capsys, ["simulate", "--robot", arm, "--set", "plant.scale.l3=1e309", "--out", tmp_path / "o"],
            "plant.scale.l3 must be finite")
    assert not (tmp_path / "fw").exists() and not (tmp_path / "o").exists()


# --- rows 5, 8, 17: the manifest is checked once, for every command ----------------------------------------
def tamper_manifest(folder: Path, change) -> None:
    p = folder / "manifest.json"
    man = json.loads(p.read_text())
    change(man)
    p.write_text(json.dumps(man))


@pytest.mark.parametrize("change, needle", [
    (lambda m: m["models"]["own_arm"]["defaults"].update({"l3.Izz": -5.0}), "body l3: inertia about the centre of mass"),
    (lambda m: m["models"]["own_arm"]["defaults"].update({"l2.m": -1.0}), "body l2: mass -1.0 < 0"),
    (lambda m: m["models"]["own_arm"]["defaults"].update({"l2.Ixx": 10.0}), "body l2: principal moments"),
    (lambda m: m["models"]["own_arm"]["defaults"].update({"l3.Izz": float("inf")}), "defaults.l3.Izz = inf is not a finite"),
    (lambda m: m["models"]["own_arm"]["defaults"].update({"Fc.yaw": -0.1}), "defaults.Fc.yaw = -0.1 must be >= 0"),
    (lambda m: m["models"]["own_arm"]["defaults"].pop("l2.mcx"), "defaults has no l2.mcx"),
    (lambda m: m["models"]["own_arm"].update(n="x"), "n = 'x' is not an integer >= 1"),
    (lambda m: m["models"]["own_arm"].update(joints=["yaw"]), "joints is not a list of 3 names"),
    (lambda m: m["functions"]["own_arm_proposed_step"]["files"].pop("double"), "function own_arm_proposed_step: files.double"),
    (lambda m: m["functions"]["own_arm_dynamics_mass"]["files"]["casadi"].pop("sha256"), "files.casadi is not an entry"),
])
@pytest.mark.parametrize("command", ["simulate", "export"])
def test_a_corrupt_or_unphysical_manifest_is_one_line_for_every_command(arm, tmp_path, capsys, change, needle, command):
    tamper_manifest(arm, change)
    args = {"simulate": ["simulate", "--robot", arm, "--set", "horizon=0.01", "--no-figures", "--out", tmp_path / "o"],
            "export": ["export", "--robot", arm, "--set", "limits.tau_max=[9.0, 9.0, 9.0]", "--out", tmp_path / "o"]}
    err = refused(capsys, args[command], needle)
    assert "manifest.json is corrupt" in err and "run derive-all" in err
    assert not (tmp_path / "o").exists()


# --- rows 6 and 19: the API checks what the command line checks -------------------------------------------
def test_api_trials_zero_is_refused_like_the_command_line(arm, tmp_path):
    before = snapshot(arm)
    with pytest.raises(ValueError, match=r"--trials must be an integer >= 1 \(got 0\)"):
        ftsmc.load(arm).tune("proposed", trials=0)
    with pytest.raises(ValueError, match=r"--trials must be an integer >= 1 \(got -3\)"):
        ftsmc.load(arm).tune("ndo", trials=-3)
    with pytest.raises(ValueError, match=r"--trials must be an integer >= 1 \(got 0\)"):
        ftsmc.new(tmp_path / "n", urdf=tmp_path / "own.urdf", trials=0, say=quiet)
    assert snapshot(arm) == before and not (tmp_path / "n").exists()


@pytest.mark.parametrize("call, needle", [
    (lambda a, t: a.simulate(overrides=None), "overrides must be a list of 'key=value' strings"),
    (lambda a, t: a.simulate(overrides="horizon=1.0"), "overrides must be a list of 'key=value' strings"),
    (lambda a, t: a.compare(overrides=[("horizon", 1.0)]), "overrides must be a list"),
    (lambda a, t: a.simulate(case="1"), "case must be an integer"),
    (lambda a, t: a.simulate(controller=None), "controller must be a string"),
    (lambda a, t: a.export(t / "fw", bake="no"), "bake must be True or False"),
    (lambda a, t: a.export(None), "out must be a path"),
    (lambda a, t: a.tune(workers="2"), "workers must be an integer or None"),
    (lambda a, t: a.tune(trials=2.0), "trials must be an integer or None"),
    (lambda a, t: ftsmc.new(t / "n", urdf=None), "urdf must be a path"),
    (lambda a, t: ftsmc.new(t / "n", urdf=t / "own.urdf", lock={"pitch": "0.5"}), "lock must be a dict of joint name -> number"),
    (lambda a, t: ftsmc.new(t / "n", urdf=t / "own.urdf", lock=[("pitch", 0.5)]), "lock must be a dict"),
    (lambda a, t: ftsmc.new(t / "n", urdf=t / "own.urdf", overrides=["h=1e-3"]), "overrides must be a dict"),
    (lambda a, t: ftsmc.new(t / "n", urdf=t / "own.urdf", tune="no"), "tune must be True or False"),
    (lambda a, t: ftsmc.new(t / "n", urdf=t / "own.urdf", workers="2"), "workers must be an integer or None"),
    (lambda a, t: ftsmc.load(3), "robot must be a robot folder"),
])
def test_api_arguments_of_the_wrong_type_name_the_argument(arm, tmp_path, call, needle):
    before = snapshot(arm)
    with pytest.raises(TypeError, match=needle.replace("(", r"\(")):
        call(ftsmc.load(arm), tmp_path)
    assert snapshot(arm) == before and not (tmp_path / "n").exists() and not (tmp_path / "fw").exists()


# --- row 7: locks in range, once, and the mimic rule ---------------------------------------------------
@pytest.mark.parametrize("locks, needle", [
    (["--lock", "pitch=100"], "--lock pitch=100.0: outside the joint's limits [-1.5, 1.5]"),
    (["--lock", "pitch=1e300"], "outside the joint's limits"),
    (["--lock", "slide=-0.01"], "--lock slide=-0.01: outside the joint's limits [0.0, 0.3]"),
    (["--lock", "pitch=0.1", "--lock", "pitch=0.2"], "--lock pitch is given twice (0.1 and 0.2)"),
])
def test_locks_are_range_checked_and_given_once(tmp_path, capsys, locks, needle):
    src = urdf(tmp_path)
    refused(capsys, ["new", tmp_path / "x", "--urdf", src, *locks, "--no-tune"], needle)
    refused(capsys, ["--quiet", "--urdf", src, *locks, "--out", tmp_path / "g"], needle, prog=derive_main)
    assert not (tmp_path / "x").exists() and not (tmp_path / "g").exists()


def test_a_continuous_joint_is_locked_within_a_turn(tmp_path, capsys):
    src = urdf(tmp_path, OWN.replace('type="revolute"><parent link="l1"/>', 'type="continuous"><parent link="l1"/>'))
    refused(capsys, ["new", tmp_path / "x", "--urdf", src, "--lock", "pitch=1e300", "--no-tune"],
            "a joint without position limits is locked within +-2 pi rad")


FINGERS = OWN.replace("</robot>", """
  <link name="f1"><inertial><origin xyz="0 0.01 0"/><mass value="0.3"/>
    <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>
  <link name="f2"><inertial><origin xyz="0 -0.01 0"/><mass value="0.5"/>
    <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>
  <joint name="finger1" type="prismatic"><parent link="l2"/><child link="f1"/><origin xyz="0.1 0 0.05"/>
    <axis xyz="0 1 0"/><limit effort="5" velocity="0.1" lower="0" upper="0.04"/></joint>
  <joint name="finger2" type="prismatic"><parent link="l2"/><child link="f2"/><origin xyz="0.1 0 -0.05"/>
    <axis xyz="0 -1 0"/><limit effort="5" velocity="0.1" lower="0" upper="0.04"/>{mimic}</joint>
</robot>""")


def test_a_mimic_follower_follows_its_locked_leader(tmp_path, capsys):
    """finger2 = 0.5 finger1 + 0.01; the reference: the same arm with finger2 a fixed joint where that puts it."""
    from ftsmc.derive.robots import from_urdf
    mimic = '<mimic joint="finger1" multiplier="0.5" offset="0.01"/>'
    got = from_urdf(urdf(tmp_path, FINGERS.format(mimic=mimic)), tip="l3", lock={"finger1": 0.03})
    fixed = FINGERS.format(mimic="").replace('<joint name="finger2" type="prismatic">', '<joint name="finger2" type="fixed">') \
        .replace('<origin xyz="0.1 0 -0.05"/>\n    <axis xyz="0 -1 0"/>', '<origin xyz="0.1 -0.025 -0.05"/>\n    <axis xyz="0 -1 0"/>')
    ref = from_urdf(urdf(tmp_path, fixed, "ref.urdf"), tip="l3", lock={"finger1": 0.03})
    for k in ("l2.mcy", "l2.Ixx", "l2.Izz", "l2.Ixy"):
        assert got.defaults[k] == pytest.approx(ref.defaults[k], rel=1e-12, abs=1e-15), k
    held0 = from_urdf(urdf(tmp_path, FINGERS.format(mimic=""), "zero.urdf"), tip="l3", lock={"finger1": 0.03})
    assert abs(held0.defaults["l2.mcy"] - got.defaults["l2.mcy"]) > 1e-3           # the rule changes the model
    refused(capsys, ["new", tmp_path / "x", "--urdf", tmp_path / "r.urdf", "--tip", "l3", "--lock", "finger1=0.03",
                     "--lock", "finger2=0.0", "--no-tune"], "--lock finger2=0.0: joint finger2 mimics finger1, so it is held at 0.02")
    chained = FINGERS.format(mimic='<mimic joint="pitch"/>')
    refused(capsys, ["new", tmp_path / "x", "--urdf", urdf(tmp_path, chained), "--tip", "l3", "--lock", "finger1=0",
                     "--no-tune"], "joint finger2 mimics joint pitch of the chain")
    assert not (tmp_path / "x").exists()


# --- row 9: gain conditions at new time --------------------------------------------------------------------
@pytest.mark.parametrize("setting, needle", [("gains.b=2.5", "b"), ("gains.kap1=-1", "kap1"),
                                             ("controllers.ndo.L=-5", "L")])
def test_new_refuses_gains_that_break_a_condition(tmp_path, capsys, setting, needle):
    err = refused(capsys, ["new", tmp_path / "x", "--urdf", urdf(tmp_path), "--set", setting, "--no-tune"], "--set/--scenario: controller")
    assert needle in err.split("controller", 1)[1]
    assert not (tmp_path / "x").exists()


# --- row 11: the API does not tune a shipped robot ----------------------------------------------------------
def test_api_refuses_to_tune_a_shipped_robot():
    from ftsmc.runtime.build import robots_dir
    before = snapshot(robots_dir() / "ur5")
    for spec in ("ur5", robots_dir() / "panda"):
        with pytest.raises(ValueError, match="is shipped inside the ftsmc package"):
            ftsmc.load(spec).tune("proposed", trials=1, workers=0)
    assert snapshot(robots_dir() / "ur5") == before


# --- row 12: new is staged: a failure leaves nothing, or the folder as it was --------------------------------
def test_new_on_a_full_disk_leaves_nothing_and_a_rerun_works(arm, tmp_path, monkeypatch, capsys):
    import errno
    real, count = files.Staged.write, [0]

    def full(self, rel, data):
        count[0] += 1
        if count[0] == 40:
            raise OSError(errno.ENOSPC, "No space left on device", rel)
        return real(self, rel, data)
    monkeypatch.setattr(files.Staged, "write", full)
    refused(capsys, ["new", tmp_path / "fresh", "--urdf", tmp_path / "own.urdf", "--no-tune"], "No space left on device")
    assert not (tmp_path / "fresh").exists() and not [p for p in tmp_path.iterdir() if "staging" in p.name]
    before, count[0] = snapshot(arm), 0
    refused(capsys, ["new", arm, "--urdf", urdf(tmp_path, OWN.replace("own-arm", "own2"), "two.urdf"), "--no-tune"],
            "No space left on device")
    assert snapshot(arm) == before                                       # a remake: the folder as it was
    monkeypatch.setattr(files.Staged, "write", real)
    ok(capsys, ["new", tmp_path / "fresh", "--urdf", tmp_path / "own.urdf", "--no-tune"])


# --- row 13: each record recorded as it is written; one tune at a time --------------------------------------
def test_a_second_tune_on_a_folder_in_use_is_one_line(arm, capsys):
    pytest.importorskip("optuna")
    with files.Lock(arm, "ftsmc new or tune"):
        refused(capsys, ["tune", "--robot", arm, "--controller", "ndo", "--trials", "1", "--workers", "0"],
                "is in use by another ftsmc new or tune")
        refused(capsys, ["new", arm, "--urdf", arm.parent / "own.urdf", "--no-tune"], "is in use by another")
    assert not (arm / "tuning").exists()


def test_a_killed_tune_keeps_its_finished_records(arm, capsys):
    """tune --controller all killed (os._exit, like kill -9) when the second controller starts: the first's
    record is in the marker, and the next tune goes on."""
    pytest.importorskip("optuna")
    from ftsmc.runtime import tune
    pid = os.fork()
    if pid == 0:                                           # pragma: no cover (the child)
        real, n = tune.run, [0]

        def run(*a, **kw):
            n[0] += 1
            if n[0] == 2:
                os._exit(9)
            return real(*a, **kw)
        tune.run = run
        try:
            tune_folder(arm, "all", trials=1, workers=0, say=quiet)
        finally:
            os._exit(0)
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 9
    marker = json.loads((arm / ".ftsmc-robot").read_text())
    rec = arm / "tuning" / "proposed.json"
    assert folder_mod._sha(rec.read_bytes()) == marker["files"]["tuning/proposed.json"]
    tune_folder(arm, "proposed", trials=1, workers=0, say=quiet)          # not refused
    assert "proposed: tuned over 1 trials" in (arm / "scenario.toml").read_text()


# --- row 14: a tip with no joint before it -------------------------------------------------------------------
@pytest.mark.parametrize("extra", [["--tip", "base"], ["--tip", "l1", "--lock", "yaw=0"]])
def test_a_tip_without_a_joint_is_one_line(tmp_path, capsys, extra):
    src = urdf(tmp_path)
    refused(capsys, ["new", tmp_path / "x", "--urdf", src, *extra, "--no-tune"], "no movable joint between the root and it")
    refused(capsys, ["--quiet", "--urdf", src, *extra, "--out", tmp_path / "g"], "no movable joint", prog=derive_main)
    assert not (tmp_path / "x").exists() and not (tmp_path / "g").exists()


# --- row 15: only records the marker lists, each checked ---------------------------------------------------------
@pytest.mark.parametrize("record, needle", [({"x": 1}, "gains missing"), ([1, 2], "a JSON list"),
                                            ({"gains": {"kap1": "fast"}, "comment": "", "check": {}, "trials": 1,
                                              "feasible_trials": 1}, "gains.kap1 = 'fast'")])
def test_a_listed_record_that_is_not_one_is_one_line(arm, tmp_path, capsys, record, needle):
    data = (json.dumps(record) + "\n").encode()
    (arm / "tuning").mkdir()
    (arm / "tuning" / "sto.json").write_bytes(data)
    marker = json.loads((arm / ".ftsmc-robot").read_text())
    marker["files"]["tuning/sto.json"] = folder_mod._sha(data)          # as if ftsmc had written it
    (arm / ".ftsmc-robot").write_text(json.dumps(marker))
    before = snapshot(arm)
    refused(capsys, ["new", arm, "--urdf", tmp_path / "own.urdf", "--no-tune"], f"sto.json is not a tuning record of ftsmc tune ({needle}")
    assert snapshot(arm) == before


def test_a_planted_record_is_not_trusted(arm, tmp_path, capsys):
    (arm / "tuning").mkdir()
    (arm / "tuning" / "proposed.json").write_text(json.dumps({"gains": {"kap1": -5}}))
    ok(capsys, ["new", arm, "--urdf", tmp_path / "own.urdf", "--no-tune"])
    assert scenario.load(robot=arm).gains["kap1"] > 0 and (arm / "tuning" / "proposed.json").is_file()  # kept, unused
    refused(capsys, ["tune", "--robot", arm, "--controller", "proposed", "--trials", "1", "--workers", "0"],
            "proposed.json was not written by ftsmc")


# --- row 16: a journal optuna cannot read ----------------------------------------------------------------------
@pytest.mark.parametrize("journal, needle", [
    (b"garbage\n", "JSONDecodeError"), (b'{"op_code": 0, "worker_id": "x", "study_name": "nd', "its last line is cut short"),
    (bytes(range(256)) * 4, ""), (b"\xff\xfe\x00garbage\n", ""), (b"{}\n", "KeyError"), (b"[1, 2]\n", "TypeError"),
])
def test_a_damaged_journal_is_named_and_can_be_removed(arm, capsys, journal, needle):
    pytest.importorskip("optuna")
    (arm / "tuning").mkdir()
    (arm / "tuning" / "ndo.journal").write_bytes(journal)
    refused(capsys, ["tune", "--robot", arm, "--controller", "ndo", "--trials", "1", "--workers", "0"],
            f"ndo.journal: not a readable tuning journal of ndo ({needle}")
    assert (arm / "tuning" / "ndo.journal").read_bytes() == journal and not (arm / "tuning" / "ndo.json").exists()


# --- row 18: compare results that are not ----------------------------------------------------------------------
@pytest.mark.parametrize("metrics, evidence, needle", [
    ([], None, "metrics.json: not ftsmc compare's metrics"),
    (None, {}, "evidence.json: robot missing"),
    ({"proposed": {}}, None, "metrics.json: not ftsmc compare's metrics"),
    (None, lambda e: e["runs"].pop("sto"), "evidence.json: runs.sto does not hold the cases"),
    (None, lambda e: e.update(case=9), "evidence.json: case 9 is not a case"),
])
def test_verdicts_on_compare_results_that_are_not_ftsmc_compares(tmp_path, capsys, metrics, evidence, needle):
    src = Path(__file__).parents[1] / "results" / "compare"
    (tmp_path / "r" / "compare").mkdir(parents=True)
    for name, given in (("metrics.json", metrics), ("evidence.json", evidence)):
        data = json.loads((src / name).read_text())
        if callable(given):
            given(data)
        elif given is not None:
            data = given
        (tmp_path / "r" / "compare" / name).write_text(json.dumps(data))
    refused(capsys, ["verdicts", tmp_path / "r"], needle)
    assert not (tmp_path / "r" / "verdicts.json").exists()


# --- row 20: link names TOML must quote ----------------------------------------------------------------------
def test_link_names_with_dots_spaces_and_quotes_make_a_folder(tmp_path, capsys):
    from xml.sax.saxutils import quoteattr
    names = {"l1": "a", "l2": "a.b", "l3": "l 1#'é\""}
    text = OWN
    for old, new in names.items():
        text = text.replace(f'"{old}"', quoteattr(new))
    ok(capsys, ["new", tmp_path / "x", "--urdf", urdf(tmp_path, text), "--no-tune"])
    scen = scenario.load(robot=tmp_path / "x")
    import tomllib
    scale = tomllib.loads((tmp_path / "x" / "scenario.toml").read_text())["plant"]["scale"]
    assert set(scale) == set(names.values()) and list(scen.robot.bodies()) == list(names.values())
    for b, f in scale.items():                       # every body's entries scaled by its own factor
        assert scen.plant[f"{b}.m"] == pytest.approx(scen.robot.defaults[f"{b}.m"] * f, rel=1e-15)


# --- rows 21 and 22: a chain whose mass matrix is singular, a tip that does not move ------------------------------
# l2: a thin rod along the pitch axis, its mass on the axis: no inertia about it (derive cannot tell)
ON_AXIS = """<?xml version="1.0"?>
<robot name="rod">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0 0 0.15"/><mass value="3.0"/>
    <inertia ixx="0.03" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.01"/></inertial></link>
  <link name="l2"><inertial><mass value="2.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0"/></inertial></link>
  <joint name="yaw" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/><limit effort="60" velocity="2" lower="-2.5" upper="2.5"/></joint>
  <joint name="pitch" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.1 0 0.3"/>
    <axis xyz="0 0 1"/><limit effort="40" velocity="2" lower="-1.5" upper="1.5"/></joint>
</robot>
"""


def test_a_massless_tip_is_named(tmp_path, capsys):
    massless = OWN.replace('<mass value="0.8"/>', '<mass value="0"/>').replace('<mass value="0.2"/>', '<mass value="0"/>')
    for inertia in ('ixx="0.001" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"', 'ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"'):
        massless = massless.replace(inertia, 'ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"')
    refused(capsys, ["new", tmp_path / "x", "--urdf", urdf(tmp_path, massless), "--no-tune"],
            "link l3 (moved by joint slide) and every link after it have no mass and no inertia")
    wrist = OWN.replace("</robot>", '<link name="flange"/><joint name="wrist" type="continuous"><parent link="tool"/>'
                        '<child link="flange"/><origin xyz="0.05 0 0"/><axis xyz="1 0 0"/><limit effort="5" velocity="2"/></joint></robot>')
    refused(capsys, ["--quiet", "--urdf", urdf(tmp_path, wrist), "--out", tmp_path / "g"],
            "link flange (moved by joint wrist) and every link after it have no mass", prog=derive_main)
    refused(capsys, ["new", tmp_path / "x", "--urdf", urdf(tmp_path, ON_AXIS), "--no-tune"],
            "the mass matrix is singular at the reference centre: joint pitch moves no inertia (link l2")
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("extra", [["--tip", "l1"], ["--tip", "l1", "--lock", "pitch=0.3"]])
def test_a_tip_that_does_not_move_is_said(tmp_path, capsys, extra):
    refused(capsys, ["new", tmp_path / "x", "--urdf", urdf(tmp_path), *extra, "--no-tune"],
            "the tip link l1's point does not move with the joints")
    assert not (tmp_path / "x").exists()


# --- row 23: workers within the machine -------------------------------------------------------------------------
def test_workers_beyond_the_cores_are_refused(arm, tmp_path, capsys):
    many = (os.cpu_count() or 1) + 1
    refused(capsys, ["tune", "--robot", arm, "--trials", "1", "--workers", many], f"--workers must be at most the {many - 1} cores")
    refused(capsys, ["new", tmp_path / "x", "--urdf", tmp_path / "own.urdf", "--workers", "1000"], "(got 1000: about 130 GB")
    refused(capsys, ["campaign", "observers", "--samples", "2", "--workers", "1000", "--out", tmp_path / "c"], "--workers must be at most")
    with pytest.raises(ValueError, match="--workers must be at most"):
        ftsmc.load(arm).tune("ndo", trials=1, workers=1000)
    assert not (tmp_path / "x").exists() and not (tmp_path / "c").exists() and not (arm / "tuning").exists()


# --- row 24: accurate wording --------------------------------------------------------------------------------------
def test_paths_that_exist_but_are_not_files_are_named_so(arm, tmp_path, capsys):
    refused(capsys, ["new", tmp_path / "x", "--urdf", "/dev/null", "--no-tune"], "--urdf /dev/null: not a regular file")
    refused(capsys, ["new", tmp_path / "x", "--urdf", tmp_path, "--no-tune"], "not a regular file")
    (tmp_path / "s").mkdir()
    refused(capsys, ["simulate", "--robot", arm, "--scenario", tmp_path / "s", "--out", tmp_path / "o"],
            f"scenario file {tmp_path / 's'} is a folder, not a file")
    scen = arm / "scenario.toml"
    scen.unlink()
    scen.mkdir()
    refused(capsys, ["simulate", "--robot", arm, "--out", tmp_path / "o"], "scenario.toml is not a file")
    scen.rmdir()
    scen.write_text("")
    refused(capsys, ["simulate", "--robot", arm, "--out", tmp_path / "o"], "h is not set (a number is needed)")
    scen.write_text('name = "x"\nh = 2e-4\n')
    refused(capsys, ["simulate", "--robot", arm, "--out", tmp_path / "o"], "horizon is not set")
    assert not (tmp_path / "x").exists() and not (tmp_path / "o").exists()
