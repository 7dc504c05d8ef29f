"""A scenario's [nominal] and [plant] tables as the model's parameter entries (SPEC §7, §8).

Planar arms list per-link values (``m = [1.0, 1.0]`` gives m1, m2) and scalars (``g``, ``vs``).
URDF robots have 10 inertial entries per body (``<link>.m, .mcx, ..., .Izz``) plus ``g``, and
friction ``Fc.<joint>, vs, Fv.<joint>``; a scenario does not list them but gives

    [nominal] / [plant]     g = 9.81                       (gravity, m/s^2)
    [nominal.scale] / [plant.scale]   <link> = factor      (all 10 entries of that body times one
                                                            factor: same centre of mass, density
                                                            scaled, so physically consistent)
    [plant]  Fc = [n], Fv = [n] (chain order, >= 0), vs > 0  (friction of the true plant)

Links not named keep their URDF values (factor 1).
"""
from __future__ import annotations

import math

from .robot import Robot
from .values import ScenarioError, keys, number, table, unknown, vector

NOMINAL_KEYS = ("g", "scale")
PLANT_KEYS = ("g", "scale", "Fc", "Fv", "vs")
FRICTION = ("Fc", "Fv", "vs")


def resolve(robot: Robot, scen: dict, section: str) -> dict[str, float]:
    """SPEC name -> value of ``[section]`` ("nominal": the arm; "plant": arm and friction), every
    entry the model's functions take, each checked (sign, shape, known key)."""
    data = table(scen, section)
    arm = robot.entries("dynamics_forward", "p_arm")
    names = arm + (robot.entries("dynamics_forward", "p_friction") if section == "plant" else [])
    out = _urdf(robot, data, section) if robot.is_urdf else _planar(robot, data, section, names)
    missing = [n for n in names if n not in out]
    if missing:
        raise ScenarioError(f"{section}: parameter {missing[0]} of model {robot.name} is not set in the scenario")
    return {n: out[n] for n in names}


def _planar(robot: Robot, data: dict, section: str, names: list[str]) -> dict[str, float]:
    n = robot.n
    bases = sorted({x.rstrip("0123456789") or x for x in names})
    out = {}
    for key, value in data.items():
        where = f"{section}.{key}"
        if isinstance(value, list):
            vals = vector(value, where, n, 0.0, strict=key not in ("Fc", "Fv"))      # friction may be 0
            entries = {f"{key}{i + 1}": v for i, v in enumerate(vals)}
        else:
            entries = {key: number(value, where, 0.0)}
        if not all(e in names for e in entries):
            raise ScenarioError(f"{unknown(key, where, bases)} (model {robot.name})")
        out.update(entries)
    return out


def _urdf(robot: Robot, data: dict, section: str) -> dict[str, float]:
    allowed = PLANT_KEYS if section == "plant" else NOMINAL_KEYS
    keys(data, allowed, section)
    scale = data.get("scale", {})
    if not isinstance(scale, dict):
        raise ScenarioError(f"[{section}.scale] must be a table of <link> = factor")
    known = robot.bodies()
    for link, f in scale.items():
        if link not in known:
            raise unknown(link, f"{section}.scale.{link}", known)
        number(f, f"{section}.scale.{link}", 0.0)
    defaults = robot.defaults
    out = {}
    for name in robot.entries("dynamics_forward", "p_arm"):
        if name == "g":
            out[name] = number(data.get("g", defaults["g"]), f"{section}.g", 0.0)
        else:
            link = name.rsplit(".", 1)[0]
            out[name] = float(defaults[name]) * float(scale.get(link, 1.0))
            if not math.isfinite(out[name]):
                raise ScenarioError(f"{section}.scale.{link} = {scale[link]!r} makes {name} = {defaults[name]!r} x "
                                    f"{scale[link]!r} overflow (not finite); choose a smaller factor")
    if section == "plant":
        for key in FRICTION:
            if key not in data:
                raise ScenarioError(f"plant.{key} is not set (model {robot.name}: friction of the true plant)")
        Fc, Fv = (vector(data[k], f"plant.{k}", robot.n, 0.0, strict=False) for k in ("Fc", "Fv"))
        for i, j in enumerate(robot.joints):
            out[f"Fc.{j}"], out[f"Fv.{j}"] = Fc[i], Fv[i]
        out["vs"] = number(data["vs"], "plant.vs", 0.0)
    return out
