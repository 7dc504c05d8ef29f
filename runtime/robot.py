"""A robot at run time: its generated model and its default scenario, found in one place.

:func:`load` is where every command's ``--robot`` goes (and a scenario's robot):

- a folder made by ``ftsmc new`` (``DIR/manifest.json`` with one model, ``DIR/scenario.toml``);
- a shipped robot by name (``ur5``, ``panda``: folders in the package, made by ``ftsmc new`` too);
- a planar model of the package by name (``arm2pm``, the paper's arm, is the default: scenario
  ``runtime/scenarios/default.toml``).

A :class:`Robot` is read-only once loaded (like Pinocchio's Model): the manifest entry of the model,
its functions by kind, its files verified against the manifest. Everything below the command
line takes one.
"""
from __future__ import annotations

import hashlib
import json

from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from .build import CFunction, Folder, package, shipped_folders
from .manifest_check import ManifestError

DEFAULT = "arm2pm"              # the paper's 2-link point-mass arm
SCENARIO = "scenario.toml"      # a robot folder's scenario (SPEC §11)
INERTIAL = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")   # SPEC §8, per body


class RobotError(ValueError):
    """No such robot, or a folder that is not a robot's (one line, naming --robot)."""


@dataclass(frozen=True)
class Robot:
    """One generated model (``name`` in ``folder``) and the scenario file it starts from."""

    folder: Folder = field(compare=False, repr=False)
    name: str
    scenario_file: Path | None = field(compare=False)
    root: Path = field(init=False)             # the folder's path: identity with the name

    def __post_init__(self):
        object.__setattr__(self, "root", Path(self.folder.root).absolute())

    # -- what the manifest says about the model
    @property
    def entry(self) -> dict:
        return self.folder.manifest["models"][self.name]

    @property
    def n(self) -> int:
        return int(self.entry["n"])

    @property
    def joints(self) -> list[str]:
        return list(self.entry["joints"])

    @property
    def is_urdf(self) -> bool:
        return self.entry.get("source") == "urdf"

    @property
    def controllers(self) -> list[str]:
        return list(self.entry.get("controllers", []))

    @property
    def limits(self) -> dict:
        """URDF limits per joint (``effort``, ``velocity``, ``lower``, ``upper``; None where absent)."""
        return dict(self.entry.get("limits", {}))

    @property
    def defaults(self) -> dict[str, float]:
        return dict(self.entry.get("defaults", {}))

    def bodies(self) -> list[str]:
        """Body (link) names in chain order: the prefixes of the model's inertial entries."""
        return list(dict.fromkeys(n.rsplit(".", 1)[0] for n in self.entry["arm_params"] if "." in n))

    # -- its functions
    @property
    def code_sha256(self) -> str:
        """One hash of the model's generated code (the manifest's sha256 of each function's C):
        what a run's result depends on beside its scenario; changed by a derive-all that changed
        any of the model's functions."""
        fns = self.folder.manifest["functions"]
        mine = sorted((k, json.dumps(v.get("files", {}), sort_keys=True)) for k, v in fns.items()
                      if v.get("model") == self.name)
        return hashlib.sha256(json.dumps(mine).encode()).hexdigest()

    def function(self, kind: str) -> dict:
        """The manifest entry of ``<name>_<kind>`` (e.g. ``dynamics_forward``, ``proposed_step``)."""
        return self.folder.entry(f"{self.name}_{kind}")

    def has(self, kind: str) -> bool:
        return f"{self.name}_{kind}" in self.folder.manifest["functions"]

    def port(self, kind: str, port: str) -> dict:
        """Input ``port`` of function ``kind`` by name (never by position)."""
        for p in self.function(kind)["inputs"]:
            if p["name"] == port:
                return p
        raise KeyError(f"{self.name}_{kind} has no input {port!r}")

    def entries(self, kind: str, port: str) -> list[str]:
        return list(self.port(kind, port).get("entries", []))

    def casadi(self, kind: str):
        """The serialized CasADi Function of ``kind``."""
        return self.folder.casadi(f"{self.name}_{kind}")

    def cfunction(self, kind: str, precision: str = "double") -> CFunction:
        return CFunction(f"{self.name}_{kind}", precision, self.folder)

    def sources(self, kind: str, precision: str = "double") -> list[Path]:
        return self.folder.sources(self.function(kind), precision)

    def urdf(self) -> Path:
        """The URDF copy beside the C, checked against the manifest."""
        if not self.is_urdf:
            raise RobotError(f"robot {self.name} is planar: it has no URDF")
        return self.folder.urdf(self.name)

    @property
    def is_package(self) -> bool:
        """The model is in the package's generated/ (the planar arms)."""
        return self.root == package().root.absolute()

    def __str__(self) -> str:
        return self.name


def _scenarios():
    return resources.files("ftsmc.runtime") / "scenarios"


def shipped_names() -> list[str]:
    """The shipped robots (folders in the package)."""
    return list(shipped_folders())


def from_folder(path, option: str = "--robot") -> Robot:
    """The robot of a folder made by ``ftsmc new``: one model in its manifest, a scenario.toml."""
    path = Path(path)
    try:
        folder = Folder.read(path)
    except ManifestError:
        raise
    except Exception as e:                                           # BuildError: one line already
        raise RobotError(f"{option} {path}: not a robot folder ({e})") from None
    models = sorted(folder.manifest["models"])
    if len(models) != 1:
        raise RobotError(f"{option} {path}: a robot folder holds one model (its manifest has "
                         f"{', '.join(models) or 'none'})")
    scen = path / SCENARIO
    return Robot(folder, models[0], scen if scen.is_file() else None)


def load(spec=None, option: str = "--robot") -> Robot:
    """The robot ``spec`` names: a Robot as it is, a folder with a manifest.json (made by ``ftsmc
    new``), else a model of the package (``ur5``, ``panda``, ``arm2pm``; default the paper's arm)."""
    if isinstance(spec, Robot):
        return spec
    spec = DEFAULT if spec is None else spec
    path = Path(str(spec))
    if (path / "manifest.json").is_file():
        return from_folder(path, option)
    if str(spec) in shipped_folders():
        return from_folder(shipped_folders()[str(spec)], option)
    pkg = package()
    if str(spec) in pkg.manifest["models"]:
        name = str(spec)
        f = _scenarios() / ("default.toml" if name == DEFAULT else f"{name}.toml")
        return Robot(pkg, name, Path(str(f)) if f.is_file() else None)
    if path.exists() or "/" in str(spec):
        raise RobotError(f"{option} {spec}: not a robot folder (no manifest.json; make one with ftsmc new)")
    raise RobotError(f"{option} must be a robot folder (made by ftsmc new) or one of "
                     f"{', '.join(shipped_names())} (got {spec!r})")
