"""The ``ftsmc`` entry point: every command listed in the help, and a call importing only the
module of the command it names (each command's imports take up to two seconds)."""
import json
import subprocess
import sys

from ftsmc.runtime import cli


def test_help_lists_every_command():
    r = subprocess.run([sys.executable, "-m", "ftsmc.runtime.cli", "--help"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    for cmd in cli._COMMANDS:
        assert f"    {cmd} " in r.stdout, cmd
    assert "not yet available" not in r.stdout


def test_a_command_imports_its_own_module_only():
    code = ("import json, sys\nfrom ftsmc.runtime import cli\nrc = cli.main(['simulate'])\n"
            "print(json.dumps([rc, sorted(m for m in sys.modules if m.startswith('ftsmc.'))]))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    rc, mods = json.loads(r.stdout.strip().splitlines()[-1])
    assert rc == 2 and "--out" in r.stderr and r.stderr.count("\n") == 1, r.stderr
    assert "ftsmc.runtime.experiments" in mods
    for other in ("ftsmc.runtime.pil.cli", "ftsmc.runtime.bench", "ftsmc.runtime.export", "ftsmc.runtime.campaign.cli"):
        assert other not in mods, other
