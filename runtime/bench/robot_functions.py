"""Which robot a bench group measures and where its generated functions are: a shipped robot by
name, or a folder made by ``ftsmc new`` (``ftsmc bench --robot DIR``)."""
from __future__ import annotations

from functools import cache
from pathlib import Path

from .. import robot as robot_mod
from ..build import BuildError
from .harness import Skip

ROBOTS = ("ur5", "panda")


@cache
def robot_of(robot) -> robot_mod.Robot:
    """The robot a bench group measures: a shipped one by name, or a folder made by ftsmc new."""
    return robot_mod.load(robot)


def model_entry(robot) -> dict:
    """The manifest's entry of a URDF model (chain, gravity, urdf); Skip when absent."""
    try:
        rb = robot_of(robot)
    except (robot_mod.RobotError, BuildError) as e:
        raise Skip(str(e)) from None
    if not rb.is_urdf or "chain" not in rb.entry:
        raise Skip(f"{robot} is not a URDF robot with a chain (issue 9)")
    return rb.entry


def entry_of(robot, kind: str) -> dict | None:
    """The manifest entry of ``<robot>_<kind>`` (e.g. dynamics_forward, baked_forward), or None."""
    rb = robot_of(robot)
    return rb.function(kind) if rb.has(kind) else None


def source_of(robot, entry: dict) -> Path:
    """The double C source of a function of ``robot``, checked against its manifest's sha256."""
    return robot_of(robot).folder.sources(entry)[0]


def dynamics_entry(robot, kind: str) -> dict:
    """The manifest entry of ``robot``'s dynamics function of ``kind`` (forward, inverse, ...)."""
    e = entry_of(robot, f"dynamics_{kind}")
    if e is None:
        raise Skip(f"no {kind} dynamics of {robot} in its manifest")
    return e


def urdf_path(robot) -> Path:
    """The URDF copy of ``robot`` in its folder, checked against the manifest's sha256."""
    try:
        return robot_of(robot).urdf()
    except (BuildError, robot_mod.RobotError) as e:
        raise Skip(str(e)) from None


def names(robots=()) -> list:
    """The robots of the robot groups: the shipped ones and the folders given with --robot."""
    return list(ROBOTS) + [r for r in robots if r not in ROBOTS]


def key(robot) -> str:
    """A robot's key in the JSON: its model name (a folder given by its path too)."""
    try:
        return robot_of(robot).name
    except (robot_mod.RobotError, BuildError):
        return str(robot)


