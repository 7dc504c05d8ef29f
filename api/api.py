"""The Python API at the package top: a robot (shipped or a user's folder) with the commands'
journey as methods. Each method is the command of the same name, taking typed values."""
from __future__ import annotations

from pathlib import Path


class Arm:
    """A robot ready to run: ``ftsmc.load("ur5")``, ``ftsmc.load("my_arm_dir")``, ``ftsmc.new(...)``."""

    def __init__(self, robot=None):
        from ftsmc.runtime import robot as robot_mod
        self.robot = robot_mod.load(robot)

    def __repr__(self) -> str:
        return f"Arm({self.robot.name!r}, {self.robot.n} joints, folder {self.robot.root})"

    def scenario(self, path=None, overrides=()):
        """The robot's scenario (read now: tuning changes it), merged with a file and overrides."""
        from ftsmc.runtime import scenario
        return scenario.load(path, list(overrides), robot=self.robot)

    def simulate(self, controller: str = "proposed", case: int = 1, plant: str = "generated", overrides=()):
        """One closed loop (``ftsmc simulate``): (Trajectory, metrics by name, per joint)."""
        from ftsmc.runtime import experiments
        return experiments.run(self.scenario(overrides=overrides), controller, case, plant)

    def compare(self, plant: str = "generated", overrides=(), progress: bool = False):
        """Every controller on every case (``ftsmc compare``): ({cid: {case: metrics}}, {cid: {case:
        Trajectory}}, {cid: {case: the evidence of the verdicts}})."""
        from ftsmc.runtime import experiments
        return experiments.comparison(self.scenario(overrides=overrides), progress, plant)

    def tune(self, controller: str = "all", trials: int | None = None, workers: int | None = 0, say=print,
             robust: int = 0):
        """Choose gains by closed loops (``ftsmc tune``; a folder made by :func:`new`); ``robust`` N:
        over N drawn plants too. A failed held-out check raises (the gains are not adopted)."""
        from . import folder
        return folder.tune_folder(self.robot.root, controller, trials or folder.DEFAULT_TRIALS, workers, say=say,
                                  robust=robust)

    def export(self, out, controller: str = "proposed", precision: str = "float", bake: bool = False,
               overrides=(), force: bool = False) -> Path:
        """A firmware bundle (``ftsmc export``) with the scenario's limits."""
        from ftsmc.runtime import export
        return export.export_bundle(out, controller, precision, bake, overrides=list(overrides), force=force,
                                    require_limits=True, robot=self.robot)


def load(robot=None) -> Arm:
    """A robot folder made by :func:`new`, a shipped robot by name, or (None) the paper's arm."""
    return Arm(robot)


def new(folder, urdf, name: str | None = None, tip: str | None = None, lock: dict | None = None,
        overrides: dict | None = None, tune: bool = True, trials: int | None = None, workers: int | None = None,
        say=print, robust: int = 0) -> Arm:
    """Make a robot folder from a URDF (``ftsmc new``): model, scenario, tuned gains; the robot."""
    from . import folder as folder_mod
    path = folder_mod.new(folder, urdf, name, tip, lock, overrides, tune, trials or folder_mod.DEFAULT_TRIALS,
                          workers, say=say, robust=robust)
    return Arm(path)
