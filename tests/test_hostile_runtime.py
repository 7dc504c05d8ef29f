"""Issue 18 (hostile input, round 2), the runtime's rows: messages that name the parameter,
campaign folders owned and claimed like every command's outputs, campaign inputs checked before
the first run, whole outputs after a kill at any point of a commit, and bench's checks."""
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from ftsmc.runtime import export, files, scenario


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
    ("plant.m=[1.0, 1.0, 1.0]", "plant.m must be a list of 2 numbers"),
])
def test_scenario_names_horizon_h_and_nominal_m(setting, needle):
    with pytest.raises(scenario.ScenarioError, match=re.escape(needle)):
        scenario.load(overrides=[setting])


def test_too_short_run_is_one_line_naming_horizon(tmp_path):
    one_line(ftsmc("simulate", "--set", "horizon=1e-4", "--out", str(tmp_path / "o"), "--no-figures"),
             "is shorter than 3 samples of h = 0.0002 s")
    assert not (tmp_path / "o").exists()


# --- rows 13 and 17: a commit replaces the folder whole, on the folder's own filesystem -----------
def snapshot(folder: Path) -> dict:
    """Every file under ``folder`` (relative path -> bytes) and every folder (-> None)."""
    out = {}
    for top, dirs, names in os.walk(folder):
        for d in dirs:
            out[os.path.relpath(os.path.join(top, d), folder)] = None
        for n in names:
            p = os.path.join(top, n)
            out[os.path.relpath(p, folder)] = Path(p).read_bytes()
    return out


FS_CHANGES = ("replace", "rename", "link", "symlink", "mkdir", "unlink", "rmdir", "chmod", "truncate")


def killed_at(k: int, work) -> int:
    """Run ``work()`` in a forked child that dies like kill -9 (os._exit: no cleanup, no finally)
    just before its k-th change to the filesystem; returns its exit code (0: it finished first)."""
    pid = os.fork()
    if pid == 0:                                          # pragma: no cover (the child)
        try:
            count = [0]

            def counted(fn):
                def call(*a, **kw):
                    count[0] += 1
                    if count[0] == k:
                        os._exit(9)
                    return fn(*a, **kw)
                return call
            for name in FS_CHANGES:
                setattr(os, name, counted(getattr(os, name)))
            if hasattr(files, "_exchange"):
                files._exchange = counted(files._exchange)
            work()
            os._exit(0)
        except BaseException:
            os._exit(1)
    for _ in range(60_000):                               # a hang (never expected) fails, after 10 min
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return os.waitstatus_to_exitcode(status)
        time.sleep(0.01)
    os.kill(pid, 9)
    os.waitpid(pid, 0)
    raise AssertionError(f"the child killed at change {k} hung")


def every_kill_leaves_old_or_new(tmp_path, prepare, work, user: dict):
    """Kill ``work`` at each of its filesystem changes in turn (after ``prepare`` made the old
    outputs): the folder holds the old outputs whole or the new ones whole, ``user``'s files
    intact, and a rerun afterwards gives the new outputs and leaves no staging behind."""
    base, out = tmp_path / "k", tmp_path / "k" / "out"

    def fresh():
        shutil.rmtree(base, ignore_errors=True)
        base.mkdir()
        prepare(out)
        for rel, data in user.items():
            (out / rel).parent.mkdir(parents=True, exist_ok=True)
            (out / rel).write_bytes(data)
        return snapshot(out)
    old = fresh()
    work(out)
    new = snapshot(out)
    assert new != old and all(new[rel] == data for rel, data in user.items())
    for k in range(1, 10_000):
        assert fresh() == old
        rc = killed_at(k, lambda: work(out))
        state = snapshot(out)
        assert state in (old, new), f"killed at change {k}: a mix of old and new outputs"
        work(out)                                          # a rerun cleans up after the killed one
        assert snapshot(out) == new and sorted(p.name for p in base.iterdir()) == ["out"], k
        if rc == 0:
            break
        assert rc == 9, f"the child failed at change {k} (exit {rc})"
    assert k > 5, k                                        # it was killed at several points
    print(f"killed at each of its {k - 1} filesystem changes: old or new whole every time")


def test_every_kill_of_a_staged_commit_leaves_old_or_new_whole(tmp_path):
    def outputs(contents):
        def write(out):
            with files.Staged(out, ".m") as st:
                for rel, data in contents.items():
                    st.write(rel, data)
        return write
    every_kill_leaves_old_or_new(
        tmp_path, outputs({"README.md": "old", "src/a.c": "old a", "src/old.c": "old only", "example/main.c": "old"}),
        outputs({"README.md": "new", "src/a.c": "new a", "src/b.c": "new b", "include/x.h": "new"}),
        {"notes.txt": b"mine", "build/host/app": b"\x7fELF", "src/my_app.c": b"int main;"})


def test_every_kill_of_an_export_leaves_a_whole_bundle(tmp_path):
    """Row 13: a re-export (another controller and precision) killed at any point of its work."""
    every_kill_leaves_old_or_new(
        tmp_path, lambda out: export.export_bundle(out, "proposed", "float"),
        lambda out: export.export_bundle(out, "ndo", "double"),
        {"notes.txt": b"my notes", "build/host/ftsmc_example": b"\x7fELF"})


def test_symlinked_out_on_another_filesystem_is_written_there(tmp_path):
    """Row 17: --out a symbolic link to a folder on another filesystem (tmpfs): staging happens
    beside the target, so the run commits; the marker lists exactly the files present."""
    shm = Path("/dev/shm")
    if not shm.is_dir() or shm.stat().st_dev == tmp_path.stat().st_dev or not os.access(shm, os.W_OK):
        pytest.skip("needs a writable /dev/shm on another filesystem")
    target = Path(tempfile.mkdtemp(prefix="ftsmc-test-", dir=shm))
    try:
        for name, existing in (("L", True), ("D", False)):          # an existing folder, a dangling link
            dest = target / name
            if existing:
                dest.mkdir()
            (tmp_path / name).symlink_to(dest)
            r = ftsmc("simulate", "--out", str(tmp_path / name), "--no-figures", "--set", "horizon=0.05")
            assert r.returncode == 0, r.stderr
            listed = json.loads((dest / ".ftsmc-run").read_text())["files"]
            assert sorted(listed) == sorted(p.name for p in dest.iterdir() if p.name != ".ftsmc-run")
            assert (tmp_path / name).is_symlink() and not [p for p in target.iterdir() if p.name.startswith(".")]
    finally:
        shutil.rmtree(target)


def test_staged_refuses_before_the_work_what_it_cannot_replace_whole(tmp_path, monkeypatch):
    out = tmp_path / "o"
    with files.Staged(out, ".m") as st:
        st.write("a.txt", "1")
    monkeypatch.chdir(out)
    with pytest.raises(files.OutputError, match="is the current folder or holds it"):
        files.Staged(".", ".m").__enter__()
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(os.path, "ismount", lambda p: Path(p) == out)
    with pytest.raises(files.OutputError, match="is a mount point"):
        files.Staged(out, ".m").__enter__()
    assert snapshot(tmp_path) == {"o": None, "o/a.txt": b"1", "o/.m": (out / ".m").read_bytes()}


def test_staged_without_an_exchange_restores_a_folder_set_aside(tmp_path, monkeypatch):
    """Where renameat2 cannot exchange (other systems, some filesystems) the folder is set aside
    first; a run killed in between leaves it beside, whole, and the next run puts it back."""
    out = tmp_path / "o"
    with files.Staged(out, ".m") as st:
        st.write("a.txt", "old")
    old = snapshot(out)
    aside = tmp_path / ".o.999999999.previous"            # what a killed run (pid gone) left
    out.rename(aside)
    monkeypatch.setattr(files, "_RENAME_EXCHANGE", 1 << 30)     # an unknown flag: EINVAL, the fallback
    with files.Staged(out, ".m") as st:
        assert snapshot(out) == old and not aside.exists()
        st.write("a.txt", "new")
    assert (out / "a.txt").read_text() == "new" and sorted(p.name for p in tmp_path.iterdir()) == ["o"]


# --- campaigns: rows 8-12 and 18 ------------------------------------------------------------------
CAMP = """
name = "{name}"
controllers = ["proposed"]
seed = {seed}
samples = 2
chunk = 1
[set]
horizon = 0.05
[sample]
c = {{uniform = [0.1, 1.0]}}
"""


def campaign_file(tmp_path, name="a", seed=1, extra="") -> Path:
    f = tmp_path / f"{name}.toml"
    f.write_text(CAMP.format(name=name, seed=seed) + extra)
    return f


def needs_campaign_extra():
    pytest.importorskip("pandas", reason="campaigns need pandas (pip install 'ftsmc[campaign]')")
    pytest.importorskip("pyarrow", reason="campaigns need pyarrow (pip install 'ftsmc[campaign]')")


def test_campaign_empty_or_foreign_out_is_refused(tmp_path):
    """Row 8: --out "" is refused (never the current folder); a non-empty folder no campaign wrote
    is refused untouched, and with --force only the campaign's files are written."""
    needs_campaign_extra()
    f = campaign_file(tmp_path)
    (tmp_path / "summary.md").write_text("my summary\n")
    before = snapshot(tmp_path)
    one_line(ftsmc("campaign", str(f), "--out", "", "--workers", "0", "--quiet", cwd=tmp_path),
             "--out must name a folder")
    theirs = tmp_path / "theirs"
    theirs.mkdir()
    (theirs / "summary.md").write_text("their summary\n")
    (theirs / "notes.txt").write_text("notes\n")
    before = snapshot(tmp_path)
    one_line(ftsmc("campaign", str(f), "--out", str(theirs), "--workers", "0", "--quiet"),
             "is not empty and has no .ftsmc-campaign (not written by this command)")
    assert snapshot(tmp_path) == before
    r = ftsmc("campaign", str(f), "--out", str(theirs), "--workers", "0", "--quiet", "--force")
    assert r.returncode == 0, r.stderr
    assert (theirs / "notes.txt").read_text() == "notes\n" and (theirs / "summary.md").read_text().startswith("# Campaign a")
    listed = json.loads((theirs / ".ftsmc-campaign").read_text())["files"]
    assert "notes.txt" not in listed and "summary.md" in listed


def test_campaign_folder_is_claimed_by_one_campaign_at_a_time(tmp_path):
    """Row 9: while a campaign holds --out (its lock), another one into it is refused without
    touching it, whichever campaign it is."""
    needs_campaign_extra()
    from ftsmc.runtime.campaign import execute, spec
    out = tmp_path / "o"
    with execute.claim(spec.load(campaign_file(tmp_path, "a")), out):
        before = snapshot(out)
        for other in ("a", "b"):
            one_line(ftsmc("campaign", str(campaign_file(tmp_path, other, seed=2)), "--out", str(out),
                           "--workers", "0", "--quiet"), "is in use by another command writing into it")
            assert snapshot(out) == before
    assert sorted(p.name for p in out.iterdir()) == [".ftsmc-campaign"]


def test_two_campaigns_started_at_once_one_is_refused(tmp_path):
    """Row 9 as reported: two different campaigns into one new --out at the same moment; however
    they interleave, exactly one runs and the folder holds its outputs only."""
    needs_campaign_extra()
    import pandas as pd
    out = tmp_path / "o"
    for attempt in range(2):
        shutil.rmtree(out, ignore_errors=True)
        procs = {name: subprocess.Popen([sys.executable, "-m", "ftsmc.runtime.cli", "campaign",
                                         str(campaign_file(tmp_path, name, seed=seed)), "--out", str(out),
                                         "--workers", "0", "--quiet"], stdout=subprocess.DEVNULL,
                                        stderr=subprocess.PIPE, text=True)
                 for name, seed in (("a", 1), ("b", 2))}
        rc = {name: p.wait(timeout=600) for name, p in procs.items()}
        errors = {name: p.stderr.read() for name, p in procs.items()}
        assert sorted(rc.values()) == [0, 2], (rc, errors)
        won = next(n for n, c in rc.items() if c == 0)
        lost = "b" if won == "a" else "a"
        assert "in use by another command" in errors[lost] or "holds a different campaign" in errors[lost]
        assert json.loads((out / ".ftsmc-campaign").read_text())["name"] == won
        assert (out / "summary.md").read_text().startswith(f"# Campaign {won}")
        rows = pd.read_parquet(out / "runs.parquet")
        seed = 1 if won == "a" else 2
        rng = __import__("numpy").random.default_rng(__import__("numpy").random.SeedSequence([seed, 0]))
        assert rows["c"].iloc[0] == rng.uniform(0.1, 1.0)       # the winner's draws


@pytest.mark.parametrize("extra, needle", [
    ('[grid]\n"ratio.m1" = [1.0, -1.0]', "grid.ratio.m1 = -1.0: plant.m[0] must be > 0 (got -1)"),
    ('[grid]\n"gains.b" = [1.5, 2.5]', "grid.gains.b = 2.5: b = 2.5 violates 1 < b < 2"),
    ('"ratio.m1" = {uniform = [-1, 1.5]}', "sample.ratio.m1 = {uniform = [-1, 1.5]} at -1: plant.m[0] must be > 0"),
    ('"gains.b" = {loguniform = [1.5, 3.0]}', "sample.gains.b = {loguniform = [1.5, 3.0]} at 3.0: b = 3 violates"),
    ('"plant.Fc" = {choice = [0.3, -0.2]}', "sample.plant.Fc = {choice = [0.3, -0.2]} at -0.2: plant.Fc[0] must be >= 0"),
    ('"ratio.m2" = {normal = [1.0, 1.0]}', "sample.ratio.m2 = {normal = [1.0, 1.0]} draws -"),
    ('[grid]\n"dist.amp" = [true]', "grid.dist.amp = True: dist.amp must be a finite number (got True)"),
    ('[grid]\nhorizon = [5000.0]', "grid.horizon = 5000.0: the log would take 4.28 GiB"),
    ('[grid]\n"gains.a" = [1.8, 2.0]\n"gains.b" = [1.5, 1.9]',
     "grid point gains.a = 1.8, gains.b = 1.9, sample 0: a - b = -0.1 violates a - b > 0"),
])
def test_campaign_values_are_checked_before_the_first_run(tmp_path, extra, needle):
    """Row 10: every grid value, the ends of every sampled range (the draws of a normal) and every
    grid point are checked before anything is written; the error names the campaign key."""
    needs_campaign_extra()
    f = campaign_file(tmp_path, extra=extra + "\n")    # a bare line joins the file's [sample] table
    f.write_text(f.read_text().replace("samples = 2", "samples = 40"))
    one_line(ftsmc("campaign", str(f), "--out", str(tmp_path / "o"), "--workers", "0", "--quiet"), needle)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("names, needle", [
    ('["nonexistent"]', "scale.reaching: unknown scenario key 'gains.nonexistent' (known: L, a, b"),
    ('["kap1", "kapp2"]', "scale.reaching: unknown scenario key 'gains.kapp2'; did you mean 'kap2'?"),
    ('[]', "[scale] must map group names to non-empty lists of gain names"),
])
def test_campaign_scale_groups_name_real_gains(tmp_path, names, needle):
    """Row 11: a [scale] group naming no real gain would scale nothing (identical rows)."""
    needs_campaign_extra()
    f = campaign_file(tmp_path, extra=f'[scale]\nreaching = {names}\n[grid]\n"scale.reaching" = [0.5, 2.0]\n')
    one_line(ftsmc("campaign", str(f), "--out", str(tmp_path / "o"), "--workers", "0", "--quiet"), needle)
    assert not (tmp_path / "o").exists()


def test_campaign_size_is_checked_before_anything(tmp_path):
    """Row 12: a campaign whose table of rows would not fit in memory is refused at once, naming
    --samples (or the file's samples), and nothing is created; the estimate counts the columns
    a run really has."""
    needs_campaign_extra()
    from ftsmc.runtime.campaign import execute, spec
    f = campaign_file(tmp_path)
    one_line(ftsmc("campaign", str(f), "--samples", "1000000000000", "--out", str(tmp_path / "o"), "--quiet"),
             "--samples: 1 grid point(s) x 1000000000000 sample(s) x 1 controller(s) = 1e+12 runs")
    f.write_text(f.read_text().replace("samples = 2", "samples = 100000000"))
    one_line(ftsmc("campaign", str(f), "--out", str(tmp_path / "o"), "--quiet"), "samples: 1 grid point(s)")
    assert not (tmp_path / "o").exists()
    camp = spec.load(campaign_file(tmp_path, "r", extra='[initial]\ndirection = "random"\n'
                                   'velocity_direction = "random"\n[grid]\n"gains.kap1" = [8.0]\n'))
    rows = execute.run(camp, tmp_path / "r", workers=0, progress=False)
    assert len(rows.columns) == spec.row_columns(camp)
    fits = spec.MAX_TABLE_BYTES // (8 * spec.row_columns(camp))          # runs that just fit
    spec.load(camp_r := tmp_path / "r.toml", samples=fits)
    with pytest.raises(spec.CampaignError, match="over the limit of 1 GiB"):
        spec.load(camp_r, samples=fits + 1)


def test_campaign_unreachable_scheduler_leaves_nothing(tmp_path):
    """Row 18: the scheduler is reached before --out is touched; a one-line error names it."""
    needs_campaign_extra()
    pytest.importorskip("distributed", reason="needs dask.distributed")
    env = dict(os.environ, DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT="2s")
    r = ftsmc("campaign", str(campaign_file(tmp_path)), "--scheduler", "tcp://127.0.0.1:1",
              "--out", str(tmp_path / "o"), "--quiet", env=env)
    one_line(r, "--scheduler tcp://127.0.0.1:1: cannot connect")
    assert not (tmp_path / "o").exists()


def test_campaign_failing_before_its_first_chunk_leaves_nothing(tmp_path, monkeypatch):
    """A campaign that fails after claiming its folder but before finishing a chunk takes back what
    it made; one that fails later keeps its chunks and its marker (resumable, as documented)."""
    needs_campaign_extra()
    from ftsmc.runtime import build
    from ftsmc.runtime.campaign import execute, spec
    camp = spec.load(campaign_file(tmp_path))

    def broken(c):
        raise build.BuildError("compiling failed")
    monkeypatch.setattr(execute, "_prebuild", broken)
    with pytest.raises(build.BuildError):
        execute.run(camp, tmp_path / "new" / "o", workers=0, progress=False)
    assert not (tmp_path / "new").exists()
    monkeypatch.undo()
    real, calls = execute.run_chunk, []

    def second_fails(*a):
        calls.append(a)
        if len(calls) == 2:
            raise RuntimeError("worker lost")
        return real(*a)
    monkeypatch.setattr(execute, "run_chunk", second_fails)
    with pytest.raises(RuntimeError):
        execute.run(camp, tmp_path / "o", workers=0, progress=False)
    assert sorted(p.name for p in (tmp_path / "o").rglob("*")) == [
        ".ftsmc-campaign", "chunks", "proposed-0000000-0000001.parquet"]


@pytest.mark.parametrize("name", ["../outside", "a/b", ".hidden", ""])
def test_campaign_name_is_a_plain_file_name(tmp_path, name):
    """The name names the figures (<name>_<kind>.png in --out): never a path out of the folder."""
    needs_campaign_extra()
    f = campaign_file(tmp_path)
    f.write_text(f.read_text().replace('name = "a"', f"name = {name!r}"))
    one_line(ftsmc("campaign", str(f), "--out", str(tmp_path / "o"), "--workers", "0", "--quiet"), "name must be letters")


# --- bench: rows 15 and 19 --------------------------------------------------------------------------
@pytest.fixture
def bench_cli(monkeypatch):
    """ftsmc bench in-process with nothing measured: any measurement fails the test."""
    from ftsmc.runtime.bench import cli as bench_cli

    def measured(*a, **k):
        raise AssertionError("measured (and compiled) before the check")
    monkeypatch.setattr(bench_cli, "bench_derive", measured)
    monkeypatch.setattr(bench_cli, "bench_forward", measured)
    return bench_cli


def test_bench_checks_every_generated_file_before_compiling(package_copy, monkeypatch, capsys, bench_cli):
    """Row 15: an edited generated source is named in one line before the first compile."""
    from ftsmc.runtime import build, cli
    copy = package_copy
    monkeypatch.setattr(build, "build_shared", lambda *a, **k: pytest.fail("compiled before the check"))
    if True:
        man = build.manifest()
        urdfs = [m["urdf"] for m in man["models"].values() if "urdf_sha256" in m]
        assert bench_cli.check_generated() == 5 * len(man["functions"]) + len(urdfs)
        assert any(u.endswith("ur5/ur5.urdf") for u in urdfs)
        for rel in ("generated/arm2pm/arm2pm_proposed_step.c", "robots/ur5/ur5/ur5_dynamics_forward_f32.h",
                    "generated/arm2pm/arm2pm_ndo_init.casadi", "robots/ur5/ur5/ur5.urdf"):
            victim = copy / rel
            good = victim.read_bytes()
            victim.write_bytes(good + (b"<!-- edited -->\n" if rel.endswith(".urdf") else b"/* an appended comment */\n"))
            assert cli.main(["bench", "--quick", "--no-md", "--no-firmware"]) == 2
            err = capsys.readouterr().err
            assert err.count("\n") == 1 and f"{rel.split('/', 1)[1]} does not match its sha256 in manifest.json" in err, err
            victim.write_bytes(good)


def test_bench_md_follows_the_file_rules(tmp_path, monkeypatch, capsys, bench_cli):
    """Row 19: a BENCHMARKS.md that bench did not write is refused before anything is measured
    (--force overwrites it); a bad --md path is refused up front too."""
    from ftsmc.runtime import cli
    mine = tmp_path / "BENCHMARKS.md"
    mine.write_text("# My benchmarks\n\nhand-written\n")
    monkeypatch.chdir(tmp_path)
    for argv, needle in ((["--md", "BENCHMARKS.md"], "exists and was not written by ftsmc bench"),
                         ([], "exists and was not written by ftsmc bench"),
                         (["--md", ""], "--md must name a file"),
                         (["--md", str(tmp_path)], "is a folder"),
                         (["--md", str(tmp_path / "no" / "B.md")], "does not exist")):
        assert cli.main(["bench", "--quick", "--no-firmware", *argv]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and needle in err, err
    assert mine.read_text() == "# My benchmarks\n\nhand-written\n"
    text = {}
    monkeypatch.setattr(bench_cli, "run_all", lambda *a: ({"goals": {}}, None))
    monkeypatch.setattr(bench_cli, "markdown", lambda res, fw, old: text.setdefault("md", bench_cli.OWN_HEADER + " ...\n"))
    assert cli.main(["bench", "--quick", "--no-firmware", "--force"]) == 0
    assert mine.read_text() == text["md"]
    assert cli.main(["bench", "--quick", "--no-firmware"]) == 0        # now ours: rewritten without --force


def test_bench_markdown_starts_with_the_header_its_check_looks_for():
    """The committed BENCHMARKS.md, written by ftsmc bench, is one bench recognises as its own."""
    from ftsmc.runtime.bench import cli as bench_cli
    assert (Path(__file__).parents[1] / "BENCHMARKS.md").read_text().startswith(bench_cli.OWN_HEADER)


def test_staged_carries_the_users_folders_as_they_were(tmp_path, monkeypatch):
    """The files of --out a run does not write stay the same files (same inode) and their folders
    keep their modes; a mount point inside --out is refused, nothing changed."""
    out = tmp_path / "o"
    with files.Staged(out, ".m") as st:
        st.write("a.txt", "1")
        st.write("case1/b.txt", "1")
    secret = out / "keys"
    secret.mkdir(mode=0o700)
    os.chmod(secret, 0o700)
    (secret / "id").write_text("key")
    (out / "empty").mkdir()
    ino = (secret / "id").stat().st_ino
    with files.Staged(out, ".m") as st:
        st.write("a.txt", "2")                            # case1/ no longer produced: dropped
    assert snapshot(out) == {"a.txt": b"2", ".m": (out / ".m").read_bytes(), "keys": None, "keys/id": b"key",
                             "empty": None}
    assert (secret / "id").stat().st_ino == ino and (secret.stat().st_mode & 0o777) == 0o700
    before = snapshot(out)
    real_stat = os.stat

    def mounted(p, *a, **k):
        st = real_stat(p, *a, **k)
        if str(p) == str(secret):
            return os.stat_result((st.st_mode, st.st_ino, st.st_dev + 1, *tuple(st)[3:]))
        return st
    monkeypatch.setattr(os, "stat", mounted)
    with pytest.raises(files.OutputError, match="keys is a mount point inside it"):
        with files.Staged(out, ".m") as st:
            st.write("a.txt", "3")
    monkeypatch.undo()
    assert snapshot(out) == before and sorted(p.name for p in tmp_path.iterdir()) == ["o"]


def test_campaign_whose_first_run_diverges_records_it(tmp_path):
    """The loop is compiled on sample 0 before the runs; if that run diverges the campaign goes on
    and records it (diverged = True), as for any other run."""
    needs_campaign_extra()
    from ftsmc.runtime.campaign import execute, spec
    f = campaign_file(tmp_path)
    f.write_text(f.read_text().replace("c = {uniform = [0.1, 1.0]}", "c = {choice = [1e300]}"))
    rows = execute.run(spec.load(f), tmp_path / "o", workers=0, progress=False)
    assert rows["diverged"].all() and len(rows) == 2
