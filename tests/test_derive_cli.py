"""derive-all: deterministic output, --check on stale files, one-line errors on bad input."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from ftsmc.derive import cli as derive_cli
from ftsmc.runtime.build import generated_dir, shipped_folders

CMD = [sys.executable, "-m", "ftsmc.derive.cli"]


def run(*args, env=None, one_cpu=False):
    """derive-all in a subprocess; ``one_cpu``: allowed a single CPU (it renders one folder after another)."""
    pin = (lambda: os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})) if one_cpu else None
    return subprocess.run([*CMD, *args], capture_output=True, text=True,
                          env={**os.environ, **(env or {})}, timeout=600, preexec_fn=pin)


def _tree(root: Path) -> dict:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and "__pycache__" not in p.parts and p.name != "__init__.py"}


def test_committed_generated_is_up_to_date_and_regeneration_is_byte_identical(tmp_path):
    """derive-all renders the committed bytes twice, under different hash seeds: once into a new
    folder (compared file by file; its folders in parallel processes where there are two CPUs),
    once as ``--check`` of the package's own files on one CPU (one folder after another)."""
    a = tmp_path / "a"
    assert run("--out", str(a), "--quiet", env={"PYTHONHASHSEED": "1"}).returncode == 0
    r = run("--check", "--quiet", env={"PYTHONHASHSEED": "2"}, one_cpu=True)
    assert r.returncode == 0, r.stderr
    committed = _tree(generated_dir())                 # the planar arms, and each shipped robot's model
    for name, folder in shipped_folders().items():
        listed = derive_cli.listed(json.loads((folder / "manifest.json").read_text()))
        committed.update({f"robots/{name}/{rel}": (folder / rel).read_bytes() for rel in listed})
    assert _tree(a) == committed


def test_check_names_tampered_and_extra_files(tmp_path):
    out = tmp_path / "gen"
    assert run("--arm", "2:pm:ctrl", "--out", str(out), "--quiet").returncode == 0
    victim = out / "arm2pm" / "arm2pm_proposed_step.c"
    victim.write_text(victim.read_text() + "/* edited by hand */\n")
    (out / "arm2pm" / "leftover.c").write_text("/* stale */\n")
    r = run("--check", "--quiet", "--arm", "2:pm:ctrl", "--out", str(out))
    assert r.returncode == 1
    assert "arm2pm_proposed_step.c" in r.stderr and "leftover.c" in r.stderr
    assert "arm2pm_proposed_init.c" not in r.stderr


def test_progress_and_summary(tmp_path):
    r = run("--out", str(tmp_path / "g"), "--arm", "2:pm")
    assert r.returncode == 0
    assert "[  1/7] arm2pm_dynamics_mass" in r.stderr
    assert "7 functions for arm2pm" in r.stdout


def _scenario(tmp_path, text):
    p = tmp_path / "s.toml"
    p.write_text(text)
    return str(p)


@pytest.mark.parametrize("args, needle", [
    (["--arm", "0:pm"], "n_links must be an integer in 1..8"),
    (["--arm", "two:pm"], "n_links must be an integer"),
    (["--arm", "2:xx"], "--arm must look like"),
    (["--scenario", "{b}"], "b violates 1 < b < 2"),
    (["--scenario", "{ab}"], "a - b"),
    (["--scenario", "{mass}"], "nominal.m[0] must be > 0"),
    (["--scenario", "{nu}"], "nu1 violates 0 < nu1 < 1"),
    (["--scenario", "{missing}"], "does not exist"),
])
def test_bad_input_one_line_exit_2(tmp_path, args, needle):
    files = {"{b}": "[gains]\nb = 2.5\na = 3.0\n", "{ab}": "[gains]\na = 1.2\n",
             "{mass}": "[nominal]\nm = [-1.0, 1.0]\n", "{nu}": "[gains]\nnu1 = 1.3\n"}
    args = [_scenario(tmp_path, files[a]) if a in files else (str(tmp_path / "nope.toml") if a == "{missing}" else a)
            for a in args]
    r = run(*args, "--out", str(tmp_path / "g"))
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert needle in r.stderr
    assert not (tmp_path / "g").exists()
