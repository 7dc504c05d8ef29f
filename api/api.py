"""The Python API at the package top: a robot (shipped or a user's folder) with the commands'
journey as methods. Each method is the command of the same name, taking typed values; an
argument of the wrong type is a TypeError naming it, a bad value the command line's ValueError."""
from __future__ import annotations

import os
from pathlib import Path


def _type(name: str, value, ok: bool, what: str) -> None:
    if not ok:
        raise TypeError(f"{name} must be {what} (got {type(value).__name__} {value!r})")


def _path(name: str, value) -> None:
    _type(name, value, isinstance(value, (str, os.PathLike)), "a path (str or pathlib.Path)")


def _flag(name: str, value) -> None:
    _type(name, value, isinstance(value, bool), "True or False")


def _text(name: str, value, optional: bool = False) -> None:
    _type(name, value, isinstance(value, str) or (optional and value is None), "a string" + " or None" * optional)


def _int(name: str, value, optional: bool = False) -> None:
    _type(name, value, (isinstance(value, int) and not isinstance(value, bool)) or (optional and value is None),
          "an integer" + " or None" * optional)


def _overrides(value) -> list[str]:
    _type("overrides", value, isinstance(value, (list, tuple)) and all(isinstance(x, str) for x in value),
          "a list of 'key=value' strings (e.g. ['horizon=1.0'])")
    return list(value)


class Arm:
    """A robot ready to run: ``ftsmc.load("ur5")``, ``ftsmc.load("my_arm_dir")``, ``ftsmc.new(...)``."""

    def __init__(self, robot=None):
        from ftsmc.runtime import robot as robot_mod
        if not isinstance(robot, robot_mod.Robot):
            _type("robot", robot, robot is None or isinstance(robot, (str, os.PathLike)),
                  "a robot folder, a shipped robot's name or None")
        self.robot = robot_mod.load(robot)

    def __repr__(self) -> str:
        return f"Arm({self.robot.name!r}, {self.robot.n} joints, folder {self.robot.root})"

    def scenario(self, path=None, overrides=()):
        """The robot's scenario (read now: tuning changes it), merged with a file and overrides."""
        from ftsmc.runtime import scenario
        if path is not None:
            _path("path", path)
        return scenario.load(path, _overrides(overrides), robot=self.robot)

    def _run_args(self, controller, plant) -> None:
        _text("controller", controller)
        _text("plant", plant)

    def simulate(self, controller: str = "proposed", case: int = 1, plant: str = "generated", overrides=()):
        """One closed loop (``ftsmc simulate``): (Trajectory, metrics by name, per joint)."""
        from ftsmc.runtime import experiments
        self._run_args(controller, plant)
        _int("case", case)
        return experiments.run(self.scenario(overrides=overrides), controller, case, plant)

    def compare(self, plant: str = "generated", overrides=(), progress: bool = False):
        """Every controller on every case (``ftsmc compare``): ({cid: {case: metrics}}, {cid: {case:
        Trajectory}}, {cid: {case: the evidence of the verdicts}})."""
        from ftsmc.runtime import experiments
        self._run_args("proposed", plant)
        _flag("progress", progress)
        return experiments.comparison(self.scenario(overrides=overrides), progress, plant)

    def tune(self, controller: str = "all", trials: int | None = None, workers: int | None = 0, say=print,
             robust: int = 0, heldout_horizon: float | None = None):
        """Choose gains by closed loops (``ftsmc tune``; a folder made by :func:`new`); ``robust`` N:
        over N drawn plants too; ``heldout_horizon``: the held-out check's run length, s (default the
        scenario's, at most 6 s). A failed held-out check raises (the gains are not adopted)."""
        from . import folder
        _text("controller", controller)
        _int("trials", trials, optional=True)
        _int("workers", workers, optional=True)
        _type("say", say, callable(say), "a function of one message")
        _int("robust", robust)
        folder.check_not_shipped(self.robot)
        from .tuning import tune_folder
        return tune_folder(self.robot.root, controller, folder.DEFAULT_TRIALS if trials is None else trials,
                           workers, say=say, robust=robust, heldout_horizon=heldout_horizon)

    def export(self, out, controller: str = "proposed", precision: str = "float", bake: bool = False,
               overrides=(), force: bool = False) -> Path:
        """A firmware bundle (``ftsmc export``) with the scenario's limits."""
        from ftsmc.runtime import export
        _path("out", out)
        _text("controller", controller)
        _text("precision", precision)
        _flag("bake", bake)
        _flag("force", force)
        return export.export_bundle(out, controller, precision, bake, overrides=_overrides(overrides), force=force,
                                    require_limits=True, robot=self.robot)


def load(robot=None) -> Arm:
    """A robot folder made by :func:`new`, a shipped robot by name, or (None) the paper's arm."""
    return Arm(robot)


def new(folder, urdf, name: str | None = None, tip: str | None = None, lock: dict | None = None,
        overrides: dict | None = None, tune: bool = True, trials: int | None = None, workers: int | None = None,
        say=print, robust: int = 0, heldout_horizon: float | None = None) -> Arm:
    """Make a robot folder from a URDF (``ftsmc new``): model, scenario, tuned gains; the robot.
    ``lock``: {joint: value}; ``overrides``: hand-set scenario values as TOML data (a dict);
    ``robust`` N: tune over N drawn plants too; ``heldout_horizon``: as :meth:`Arm.tune`."""
    from . import folder as folder_mod
    _path("folder", folder)
    _path("urdf", urdf)
    _text("name", name, optional=True)
    _text("tip", tip, optional=True)
    _type("lock", lock, lock is None or (isinstance(lock, dict) and all(
        isinstance(k, str) and isinstance(v, (int, float)) and not isinstance(v, bool) for k, v in lock.items())),
        "a dict of joint name -> number (e.g. {'gripper': 0.0})")
    _type("overrides", overrides, overrides is None or isinstance(overrides, dict),
          "a dict of scenario values (TOML data, e.g. {'limits': {'tau_max': [...]}})")
    _flag("tune", tune)
    _int("trials", trials, optional=True)
    _int("workers", workers, optional=True)
    _type("say", say, callable(say), "a function of one message")
    _int("robust", robust)
    path = folder_mod.new(folder, urdf, name, tip, lock, overrides, tune,
                          folder_mod.DEFAULT_TRIALS if trials is None else trials, workers, say=say, robust=robust,
                          heldout_horizon=heldout_horizon)
    return Arm(path)
