"""The KUKA LBR iiwa as a bench robot beside the shipped UR5 and Panda (issue 26): the URDF pybullet
ships (``pybullet_data/kuka_iiwa/model.urdf``, the one the published Pinocchio/CppADCodeGen
anchors use), turned into a robot folder in the bench's temporary folder by
``ftsmc new --no-tune`` (as :mod:`.onboard` does for the xArm 7) and never shipped. The robot
groups (:mod:`.robots`, :mod:`.derivatives`, :mod:`.operations`) then measure that folder like any
``--robot DIR``."""
from __future__ import annotations

import subprocess
import sys
from importlib import util
from pathlib import Path

from .harness import Skip, say

NAME = "iiwa"
URDF = "kuka_iiwa/model.urdf"
MISSING = "pybullet is not installed (pip install 'ftsmc[bench]')"


def urdf() -> Path:
    """The iiwa URDF of the installed pybullet_data (Skip with the one-line reason when absent)."""
    spec = util.find_spec("pybullet_data")          # the data package only: pybullet itself is not imported
    if spec is None or not spec.submodule_search_locations:
        raise Skip(MISSING)
    path = Path(list(spec.submodule_search_locations)[0]) / URDF
    if not path.is_file():
        raise Skip(f"{path} not found in the installed pybullet_data")
    return path


def make_folder(work: Path) -> Path:
    """``ftsmc new WORK/iiwa --urdf <pybullet iiwa> --name iiwa --no-tune`` (every controller, the
    baked functions and the derivatives); the folder, or Skip with the reason."""
    path = urdf()
    folder = Path(work) / NAME
    if (folder / "manifest.json").is_file():
        return folder
    say(f"ftsmc new of the iiwa ({URDF} of pybullet_data) into a temporary folder ...")
    proc = subprocess.run([sys.executable, "-m", "ftsmc.runtime.cli", "new", str(folder), "--urdf", str(path),
                           "--name", NAME, "--no-tune"], capture_output=True, text=True)
    if proc.returncode != 0:
        err = proc.stderr.strip().splitlines()
        raise Skip(f"ftsmc new of {URDF} failed: {err[-1] if err else proc.returncode}")
    return folder
