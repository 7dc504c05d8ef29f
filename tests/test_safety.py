"""Issue 12, commands that never destroy files and always fail in one line: output folders,
atomic writes, the manifest's sha256, unknown scenario keys, run-size limits, JSON without NaN."""
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ftsmc.runtime import build, files, scenario


def _cmd(module, *args, cwd=None):
    return subprocess.run([sys.executable, "-m", module, *args], capture_output=True, text=True, cwd=cwd, timeout=600)


def ftsmc(*args, cwd=None):
    return _cmd("ftsmc.runtime.cli", *args, cwd=cwd)


LIM = ["--set", "limits.tau_max=[50.0, 50.0]"]


def _one_line(r, needle):
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr, r.stderr
    assert needle in r.stderr, r.stderr


def _no_staging_left(folder: Path):
    assert not [p for p in folder.iterdir() if p.name.endswith(".staging") or p.name.endswith(".tmp")]


# --- export: a folder it did not write is never touched --------------------------------------
def test_export_refuses_a_foreign_folder_and_force_keeps_foreign_files(tmp_path):
    d = tmp_path / "d"
    (d / "src").mkdir(parents=True)
    (d / "src" / "my_app.c").write_text("x\n")
    (d / "README.md").write_text("mine\n")
    r = ftsmc("export", "--out", str(d))
    _one_line(r, "is not empty and has no .ftsmc-bundle")
    assert (d / "README.md").read_text() == "mine\n" and sorted(p.name for p in d.rglob("*")) == ["README.md", "my_app.c", "src"]
    r = ftsmc("export", "--out", str(d), "--force", *LIM)
    assert r.returncode == 0, r.stderr
    assert (d / "src" / "my_app.c").read_text() == "x\n"          # never listed, never touched
    owned = json.loads((d / ".ftsmc-bundle").read_text())["files"]
    assert "src/my_app.c" not in owned and "src/ftsmc.c" in owned
    # a re-export of another configuration replaces the bundle's own files only
    r = ftsmc("export", "--out", str(d), "--controller", "ndo", "--precision", "double", *LIM)
    assert r.returncode == 0, r.stderr
    names = {p.name for p in (d / "src").iterdir()}
    assert "arm2pm_ndo_step.c" in names and not any("proposed" in n for n in names) and "my_app.c" in names
    _no_staging_left(tmp_path)


@pytest.mark.parametrize("cmd", [["export"], ["simulate", "--no-figures", "--set", "horizon=0.01"],
                                 ["compare", "--no-figures", "--set", "horizon=0.01"]])
def test_empty_out_is_refused_and_cwd_untouched(tmp_path, cmd):
    (tmp_path / "README.md").write_text("project\n")
    r = ftsmc(*cmd, "--out", "", cwd=tmp_path)
    _one_line(r, "--out must name a folder")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["README.md"]


def test_run_out_is_refused_when_foreign_and_failed_runs_leave_nothing(tmp_path):
    d = tmp_path / "mine"
    d.mkdir()
    (d / "metrics.json").write_text("my numbers\n")
    _one_line(ftsmc("simulate", "--out", str(d), "--no-figures", "--set", "horizon=0.05"), "has no .ftsmc-run")
    assert (d / "metrics.json").read_text() == "my numbers\n"
    # a run that diverges writes nothing and leaves no folder
    r = ftsmc("simulate", "--out", str(tmp_path / "a" / "b"), "--no-figures", "--set", "gains.kap1=1e6")
    _one_line(r, "torque or state not finite")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine"]
    # a successful run, then a failing one into the same folder: the first run's files are intact
    out = tmp_path / "run"
    assert ftsmc("simulate", "--out", str(out), "--no-figures", "--set", "horizon=0.2").returncode == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    _one_line(ftsmc("simulate", "--out", str(out), "--no-figures", "--set", "gains.kap1=1e6"), "not finite")
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    _no_staging_left(tmp_path)


def test_export_out_that_cannot_be_written_is_one_line(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    _one_line(ftsmc("export", "--out", str(f)), "exists and is not a folder")
    _one_line(ftsmc("export", "--out", str(f / "sub")), "is not a folder")
    _one_line(ftsmc("export", "--out", "/proc/ftsmc-no/such", *LIM), "cannot write there")


def test_staged_failure_changes_nothing_and_removes_created_folders(tmp_path):
    out = tmp_path / "new" / "deeper"
    with pytest.raises(RuntimeError):
        with files.Staged(out, ".m") as st:
            st.write("a.txt", "half")
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_staged_never_overwrites_a_file_its_marker_does_not_list(tmp_path):
    """A second run that now produces b.txt, where someone put a b.txt of their own: refused, and
    nothing changes; with force it is written."""
    out = tmp_path / "o"
    with files.Staged(out, ".m") as st:
        st.write("a.txt", "ours 1")
    (out / "b.txt").write_text("theirs")
    with pytest.raises(files.OutputError, match="b.txt exists and was not written by this command"):
        with files.Staged(out, ".m") as st:
            st.write("a.txt", "ours 2")
            st.write("b.txt", "ours 2")
    assert (out / "a.txt").read_text() == "ours 1" and (out / "b.txt").read_text() == "theirs"
    with files.Staged(out, ".m", force=True) as st:
        st.write("a.txt", "ours 3")
        st.write("b.txt", "ours 3")
    assert (out / "b.txt").read_text() == "ours 3"


def test_killed_run_leaves_the_previous_results_and_its_staging_is_cleaned(tmp_path):
    out = tmp_path / "run"
    assert ftsmc("simulate", "--out", str(out), "--no-figures", "--set", "horizon=0.2").returncode == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    proc = subprocess.Popen([sys.executable, "-m", "ftsmc.runtime.cli", "simulate", "--out", str(out), "--case", "all",
                             "--no-figures", "--set", "horizon=100"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    import time
    for _ in range(600):                                          # until it is staging outputs
        if list(tmp_path.glob(".run.*.staging")):
            break
        time.sleep(0.05)
    time.sleep(1.0)
    proc.kill()
    proc.wait()
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before   # killed: nothing of it in --out
    assert ftsmc("simulate", "--out", str(out), "--no-figures", "--set", "horizon=0.2").returncode == 0
    assert not list(tmp_path.glob(".run.*.staging"))              # the orphan was removed


def test_write_atomic_never_leaves_a_cut_file(tmp_path, monkeypatch):
    p = tmp_path / "f.txt"
    p.write_text("old")

    def fail(*a):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(OSError):
        files.write_atomic(p, "new" * 1000)
    assert p.read_text() == "old" and sorted(x.name for x in tmp_path.iterdir()) == ["f.txt"]


# --- derive-all ----------------------------------------------------------------------------------
def derive(*args):
    return _cmd("ftsmc.derive.cli", *args)


def test_derive_all_partial_model_set_refuses_the_package_folder():
    before = {p: p.stat().st_mtime_ns for p in build.generated_dir().rglob("*") if p.is_file()}
    _one_line(derive("--arm", "2:pm"), "pass --out DIR")
    assert {p: p.stat().st_mtime_ns for p in build.generated_dir().rglob("*") if p.is_file()} == before


@pytest.mark.parametrize("args, needle", [
    (["--out", "{file}"], "exists and is not a folder"),
    (["--out", ""], "--out must name a folder"),
    (["--check", "--scenario", "{dir}"], "is a folder, not a file"),
    (["--out", "{dir}/g", "--arm", "50:dm"], "n_links must be <= 8"),
    (["--out", "/proc/ftsmc-no"], "--out /proc/ftsmc-no: cannot write there"),
    (["--bogus"], "unrecognized arguments: --bogus"),
])
def test_derive_all_bad_paths_one_line(tmp_path, args, needle):
    (tmp_path / "f").write_text("x")
    args = [a.replace("{file}", str(tmp_path / "f")).replace("{dir}", str(tmp_path)) for a in args]
    _one_line(derive(*args, "--quiet"), needle)


def test_derive_all_refuses_a_foreign_out_folder(tmp_path):
    d = tmp_path / "mine"
    (d / "arm2pm").mkdir(parents=True)
    (d / "arm2pm" / "notes.c").write_text("mine\n")
    _one_line(derive("--out", str(d), "--quiet"), "holds no derive-all manifest.json")
    assert (d / "arm2pm" / "notes.c").read_text() == "mine\n"
    # the package folder (and any earlier derive-all output) carries the manifest: accepted
    assert files.out_dir(build.generated_dir()) and json.loads(
        (build.generated_dir() / "manifest.json").read_text())["generator"] == "ftsmc derive-all"


def test_derive_all_write_is_atomic_and_leaves_no_folder_on_failure(tmp_path, monkeypatch):
    from ftsmc.derive import cli
    calls = []

    def flaky(path, data):
        if len(calls) == 3:
            raise OSError(28, "No space left on device", str(path))
        calls.append(path)
        real(path, data)
    real = files.write_atomic
    monkeypatch.setattr(files, "write_atomic", flaky)
    out = tmp_path / "gen"
    with pytest.raises(OSError):
        cli.write({"m/a.c": b"1", "m/b.c": b"2", "n/c.c": b"3", "z/d.c": b"4", "manifest.json": b"{}"}, out)
    written = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())
    assert written == ["m/a.c", "m/b.c", "n/c.c"]                 # whole files only, manifest not yet
    assert not (out / "z").exists()                               # no empty folder left behind


# --- the runtime trusts only what the manifest hashed --------------------------------------------
@pytest.fixture
def gen_copy(tmp_path, monkeypatch):
    from ftsmc.runtime import simulate
    copy = tmp_path / "generated"
    shutil.copytree(build.generated_dir(), copy)
    monkeypatch.setattr(build, "generated_dir", lambda: copy)
    monkeypatch.setenv("FTSMC_CACHE", str(tmp_path / "cache"))
    for f in (build.package, simulate._loop_lib):
        f.cache_clear()
    yield copy
    for f in (build.package, simulate._loop_lib):
        f.cache_clear()


def test_stale_or_corrupt_generated_file_is_named(gen_copy):
    from ftsmc.runtime import simulate
    victim = gen_copy / "arm2pm" / "arm2pm_proposed_step.c"
    victim.write_bytes(victim.read_bytes()[:1000])                 # cut, as by a killed derive-all
    with pytest.raises(build.BuildError, match=r"arm2pm_proposed_step\.c does not match its sha256"):
        build.CFunction("arm2pm_proposed_step")
    with pytest.raises(build.BuildError, match=r"arm2pm_proposed_step\.c does not match"):
        simulate.run_c(simulate.problem(scenario.load(overrides=["horizon=0.01"])))
    ser = gen_copy / "arm2pm" / "arm2pm_proposed_init.casadi"
    ser.write_bytes(b"")
    with pytest.raises(build.BuildError, match=r"arm2pm_proposed_init\.casadi does not match"):
        build.load_function("arm2pm_proposed_init")
    (gen_copy / "manifest.json").write_bytes(b"")
    build.package.cache_clear()
    with pytest.raises(build.BuildError, match="manifest.json is not valid JSON"):
        build.manifest()


def test_cli_names_the_stale_file_in_one_line(tmp_path):
    code = ("import sys, shutil, pathlib\nfrom ftsmc.runtime import build, simulate, cli\n"
            f"copy = pathlib.Path({str(tmp_path / 'g')!r})\nshutil.copytree(build.generated_dir(), copy)\n"
            "build.generated_dir = lambda: copy\n"
            "v = copy / 'arm2pm' / 'arm2pm_dynamics_forward.h'\nv.write_text(v.read_text() + '// edited')\n"
            f"sys.exit(cli.main(['simulate', '--out', {str(tmp_path / 'o')!r}, '--no-figures', '--set', 'horizon=0.01']))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env={**os.environ, "FTSMC_CACHE": str(tmp_path / "cache")})
    _one_line(r, "arm2pm_dynamics_forward.h does not match its sha256 in manifest.json")


def test_cached_library_that_fails_to_load_is_rebuilt(tmp_path, monkeypatch):
    monkeypatch.setenv("FTSMC_CACHE", str(tmp_path / "cache"))
    src = tmp_path / "f.c"
    src.write_text("int answer(void) { return 42; }\n")
    so = build.build_shared([src], tag="t")
    so.write_bytes(so.read_bytes()[:100])                          # truncated cache entry
    assert build.open_shared([src], tag="t").answer() == 42


# --- scenarios: unknown keys, limits on the run size, JSON ----------------------------------------
@pytest.mark.parametrize("overrides, needle", [
    (["gains.bogus=1"], "unknown scenario key 'gains.bogus'"),
    (["bogus=1"], "unknown scenario key 'bogus'"),
    (["gains.kapp1=3"], "did you mean 'kap1'?"),
    (["controllers.nftsmc.kww=1"], "did you mean 'kw'?"),
    (["controllers.pdi.kw=1"], "unknown scenario key 'controllers.pdi'"),
    (["reference.ofset=[0, 0]"], "did you mean 'offset'?"),
    (["limits.tau=[1, 1]"], "did you mean 'tau_max'?"),
    (["horizon=1e308"], "exceeds the limit of 1e+08 (scenario.MAX_STEPS)"),
    (["horizon=1e6"], "exceeds the limit of 1e+08"),
])
def test_scenario_errors_name_the_key(overrides, needle):
    with pytest.raises(scenario.ScenarioError, match=re.escape(needle)):
        scenario.load(overrides=overrides)


def test_scenario_file_with_unknown_section_or_key(tmp_path):
    for text, needle in (("[zzz]\na = 1\n", "unknown scenario key 'zzz'"), ("[gains]\nkapp1 = 3\n", "did you mean 'kap1'?"),
                         ("[[cases]]\nq0 = [0.0, 0.0]\ndq0 = [0.0, 0.0]\nq = 1\n", "cases[1].q'; did you mean 'q0'?")):
        (tmp_path / "s.toml").write_text(text)
        _one_line(ftsmc("simulate", "--scenario", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o")), needle)
    assert not (tmp_path / "o").exists()


def test_nominal_and_plant_keys_must_be_model_parameters():
    from ftsmc.runtime import simulate
    for o, needle in ((["nominal.mm=[1.0, 1.0]"], "nominal.mm'; did you mean 'm'?"),
                      (["plant.Fcc=[0.1, 0.1]"], "plant.Fcc'; did you mean 'Fc'?"),
                      (["nominal.r=[0.5, 0.5]"], "unknown scenario key 'nominal.r'")):
        with pytest.raises(scenario.ScenarioError, match=needle.replace("?", r"\?")):
            simulate.problem(scenario.load(overrides=o))


def test_log_size_is_checked_before_allocating():
    from ftsmc.runtime import simulate
    with pytest.raises(scenario.ScenarioError, match=r"over the limit of 1 GiB \(simulate.MAX_LOG_BYTES\); raise log_every"):
        simulate.problem(scenario.load(overrides=["horizon=19000", "log_every=1"]))


def test_long_runs_decimate_the_log_as_log_every_says(tmp_path, monkeypatch):
    from ftsmc.runtime import cli, experiments, simulate
    seen = []
    real = simulate.run_c
    monkeypatch.setattr(simulate, "run_c", lambda prob: (seen.append(prob.log_every), real(prob))[1])
    monkeypatch.setattr(experiments, "FULL_RATE_LOG_BYTES", 1000)     # this 0.2 s run counts as long
    assert cli.main(["simulate", "--out", str(tmp_path / "o"), "--no-figures", "--set", "horizon=0.2"]) == 0
    assert seen == [10]
    rows = (tmp_path / "o" / "trajectory.csv").read_text().splitlines()
    assert len(rows) == 1 + 100 and rows[2].startswith("0.002,")
    monkeypatch.setattr(experiments, "FULL_RATE_LOG_BYTES", 2**28)
    assert cli.main(["simulate", "--out", str(tmp_path / "p"), "--no-figures", "--set", "horizon=0.2"]) == 0
    assert seen == [10, 1] and len((tmp_path / "p" / "trajectory.csv").read_text().splitlines()) == 101


def test_metrics_json_writes_null_not_nan(tmp_path):
    text = files.json_text({"IAE": [float("nan"), 1.0], "x": {"y": [float("inf"), None]}})
    assert json.loads(text, parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}")) == {
        "IAE": [None, 1.0], "x": {"y": [None, None]}}
    r = ftsmc("simulate", "--out", str(tmp_path / "o"), "--no-figures", "--set", "horizon=0.3")
    assert r.returncode == 0, r.stderr
    m = json.loads((tmp_path / "o" / "metrics.json").read_text(), parse_constant=lambda c: pytest.fail(c))
    assert m["settling_time"] == [None, None]                     # not settled within 0.3 s: null


# --- every command: one line, exit 2 -------------------------------------------------------------
@pytest.mark.parametrize("argv, needle", [
    (["ftsmc.runtime.cli", "simulate", "--bogus", "--out", "x"], "unrecognized arguments: --bogus"),
    (["ftsmc.runtime.cli"], "required"),
    (["ftsmc.runtime.cli", "export", "--out", "{tmp}/b", "--set", "gains.kap1=1e308", *LIM], "kap1 = 1e+308 overflows float"),
    (["ftsmc.runtime.cli", "export", "--out", "{tmp}/b", "--set", "gains.k3_min=1e-50", *LIM], "k3_min = 1e-50 rounds to 0 in float"),
    (["ftsmc.runtime.cli", "export", "--out", "{tmp}/b", "--set", "gains.b=1.9999999999", *LIM], "violates 1 < b < 2"),
    (["ftsmc.runtime.cli", "export", "--out", "{tmp}/b", "--set", "limits.tau_max=[1e39, 5.0]"], "overflows float"),
    (["ftsmc.runtime.cli", "export", "--out", "{tmp}/b", "--set", "gains.bogus=1", *LIM], "unknown scenario key 'gains.bogus'"),
    (["ftsmc.runtime.cli", "simulate", "--out", "{tmp}/o", "--set", "horizon=1e308"], "scenario.MAX_STEPS"),
    (["ftsmc.derive.settling_cli", "design", "--observed", "1", "--set", "h=0.5"], "not finite"),
    (["ftsmc.derive.settling_cli", "lemma1", "--bogus"], "the following arguments are required"),
])
def test_every_cli_error_is_one_line(tmp_path, argv, needle):
    r = _cmd(*[a.replace("{tmp}", str(tmp_path)) for a in argv])
    _one_line(r, needle)
    assert not (tmp_path / "b").exists() and not (tmp_path / "o").exists()


def test_export_cli_requires_an_explicit_limit(tmp_path):
    _one_line(ftsmc("export", "--out", str(tmp_path / "b")), "limits.tau_max is not set")
    assert not (tmp_path / "b").exists()
    r = ftsmc("export", "--out", str(tmp_path / "b"), "--set", "limits.tau_max=[inf, inf]")
    assert r.returncode == 0 and "no actuator limit" in r.stdout, r.stderr
    assert "#define FTSMC_TAU_MAX { INFINITY, INFINITY }" in (tmp_path / "b" / "include" / "ftsmc.h").read_text()


def test_export_set_sets_gains_nominal_parameters_and_limits(tmp_path):
    r = ftsmc("export", "--out", str(tmp_path / "b"), "--precision", "double", "--set", "gains.kap1=9.5",
              "--set", "nominal.m=[1.5, 0.5]", "--set", "limits.tau_max=[50.0, inf]")
    assert r.returncode == 0, r.stderr
    h = (tmp_path / "b" / "include" / "ftsmc.h").read_text()
    assert "#define FTSMC_TAU_MAX { 50.0, INFINITY }" in h
    defaults = h[h.index("#define FTSMC_DEFAULT_PARAMS"):].split("}")[0]
    vals = [float(v.strip(" \\\n")) for v in defaults.split("{")[1].split(",")]
    assert vals[:2] == [1.5, 0.5] and vals[9] == 9.5                # m1, m2 ... kap1 (manifest order)
    assert np.isclose(vals[-1], 2e-4)
