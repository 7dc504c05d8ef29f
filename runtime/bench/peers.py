"""The forward-dynamics contenders of issue 19 in the robots' table (:mod:`.robots`): the generated
``<robot>_baked_forward`` (``ftsmc_baked``) and Pinocchio's ``aba`` on CasADi SX
(:mod:`.pinocchio_casadi`) with the parameters as constants (``pinocchio_casadi_baked``) and as
symbols (``pinocchio_casadi``), all generated with derive-all's codegen options and compiled like
the generated C. The baked ones take only q, q', tau: they are checked at the manifest's baked
values (``models.<robot>.baked``, the URDF's inertias and friction) instead of the scaled ones."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..build import BuildError
from .harness import Skip, TimedC, codegen_c, not_measured
from .machine import version
from .robot_functions import entry_of, model_entry, robot_of, source_of
from . import pinocchio_casadi


@dataclass
class Peers:
    """Contenders by name: ``runtime`` with the inputs of the generated forward dynamics, ``baked``
    with q, q', tau; ``values`` the baked (p_arm, p_friction); ``ops`` instruction counts;
    ``skipped`` name -> not_measured figure."""

    runtime: dict = field(default_factory=dict)
    baked: dict = field(default_factory=dict)
    values: tuple = ()
    ops: dict = field(default_factory=dict)
    skipped: dict = field(default_factory=dict)


def baked_values(robot: str, entry: dict) -> tuple[np.ndarray, np.ndarray]:
    """(p_arm, p_friction) the default set baked into ``<robot>_baked_*``, in ``entry``'s entry order."""
    vals = model_entry(robot).get("baked")
    if vals is None:
        raise Skip(f"{robot} has no baked functions in its manifest")
    ports = {p["name"]: p["entries"] for p in entry["inputs"]}
    return tuple(np.array([vals[k] for k in ports[port]]) for port in ("p_arm", "p_friction"))


def cxx_allowed(pin_choice: str, cxx_only: str = "Pinocchio on CasADi is built in C++ only") -> None:
    """Skip (with the reason; ``cxx_only`` under ``--pinocchio python``) unless ``--pinocchio``
    allows its C++ contenders and pin is installed."""
    if pin_choice == "off":
        raise Skip("disabled (--pinocchio off)")
    if pin_choice == "python":
        raise Skip(f"--pinocchio python: {cxx_only}")
    if version("pin") is None:
        raise Skip("pin not installed (pip install pin cmeel-eigen)")


def pinocchio_functions(model: dict, p_arm, pin_choice: str, work: Path) -> dict:
    """Pinocchio's SX functions for the manifest model (Skip with the reason when not available)."""
    cxx_allowed(pin_choice)
    try:
        return pinocchio_casadi.generate(model["chain"], p_arm, model.get("gravity", [0.0, 0.0, -1.0]), work)
    except (BuildError, OSError, RuntimeError) as e:
        raise Skip(str(e).splitlines()[0]) from None


def _compiled(f, work: Path, n_out: list[int]) -> TimedC:
    return TimedC(codegen_c(f, work / "bench-src" / f.name()), f.name(), n_out)


def forward_peers(robot: str, fe: dict, fidx, p_arm, pin_choice: str, work: Path) -> Peers:
    """The issue-19 forward contenders of ``robot`` (``fe``: its forward entry, ``fidx``: friction
    order, ``p_arm``: the inertias of Pinocchio's model when nothing is baked)."""
    model = model_entry(robot)
    n = len(model["chain"])
    name = rn = robot_of(robot).name              # C symbols: the model name (a --robot DIR is a path)
    out = Peers()
    try:
        out.values = baked_values(robot, fe)
        be = entry_of(robot, "baked_forward")
        if be is None:
            raise KeyError(f"{name}_baked_forward")
        out.baked["ftsmc_baked"] = TimedC(source_of(robot, be), be["files"]["double"]["symbol"], [n])
        out.ops["ftsmc_baked"] = be["n_instructions"]
    except (Skip, KeyError) as e:
        out.skipped["ftsmc_baked"] = not_measured(str(e) if isinstance(e, Skip) else f"no {e} in the manifest")
    try:
        funcs = pinocchio_functions(model, out.values[0] if out.values else p_arm, pin_choice, work)
        fs = {"pinocchio_casadi": pinocchio_casadi.forward(funcs, n, f"pinsx_{rn}_aba", fidx)}
        if out.values:
            fs["pinocchio_casadi_baked"] = pinocchio_casadi.forward(funcs, n, f"pinsx_{rn}_aba_baked", fidx,
                                                                     out.values[1])
        for name, f in fs.items():
            out.ops[name] = int(f.n_instructions())
            (out.baked if name.endswith("_baked") else out.runtime)[name] = _compiled(f, work, [n])
    except (Skip, BuildError, OSError) as e:
        out.skipped.update({k: not_measured(str(e).splitlines()[0]) for k in ("pinocchio_casadi", "pinocchio_casadi_baked")})
    return out
