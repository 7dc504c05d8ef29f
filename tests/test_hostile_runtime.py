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
    return os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1])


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
