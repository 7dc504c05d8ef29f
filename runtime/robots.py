"""Scenario parameters of URDF robots (SPEC §8): the manifest's defaults, scaled per body.

A URDF model has 10 inertial entries per body (``<link>.m, .mcx, ..., .Izz``) plus ``g``, and
friction ``Fc.<joint>, vs, Fv.<joint>``. A scenario does not list them; it gives

    [nominal] / [plant]     g = 9.81                       (gravity, m/s^2)
    [nominal.scale] / [plant.scale]   <link> = factor      (all 10 entries of that body times one
                                                            factor: same centre of mass, density
                                                            scaled, so physically consistent)
    [plant]  Fc = [n], Fv = [n] (chain order, >= 0), vs > 0  (friction of the true plant)

Links not named keep their URDF values (factor 1). ``--robot NAME`` picks
``runtime/scenarios/<NAME>.toml``.
"""
from __future__ import annotations

from importlib import resources

from .build import manifest

INERTIAL = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
NOMINAL_KEYS = ("g", "scale")
PLANT_KEYS = ("g", "scale", "Fc", "Fv", "vs")


def is_urdf(model) -> bool:
    """True for a generated model that came from a URDF (its parameters are per body)."""
    m = manifest().get("models", {}).get(model) if isinstance(model, str) else None
    return bool(m) and m.get("source") == "urdf"


def names() -> list[str]:
    """Robots that have a default scenario: URDF models of the manifest with runtime/scenarios/<name>.toml."""
    folder = resources.files("ftsmc.runtime") / "scenarios"
    return sorted(m for m, e in manifest().get("models", {}).items()
                  if e.get("source") == "urdf" and (folder / f"{m}.toml").is_file())


def scenario_path(robot: str):
    """The default scenario of ``robot`` (ValueError naming --robot when there is none)."""
    known = names()
    if robot not in known:
        raise ValueError(f"--robot must be one of {', '.join(known) or '(none generated)'} (got {robot!r})")
    return resources.files("ftsmc.runtime") / "scenarios" / f"{robot}.toml"


def bodies(model: str) -> list[str]:
    """Body (link) names in chain order: the prefixes of the model's inertial entries."""
    arm = manifest()["models"][model]["arm_params"]
    return list(dict.fromkeys(n.rsplit(".", 1)[0] for n in arm if "." in n))


def validate(scen: dict, model: str, error) -> None:
    """Keys, types and signs of [nominal] and [plant] of a URDF robot; ``error(msg)`` builds the exception."""
    from .scenario import _number, _vector, unknown
    n, known = manifest()["models"][model]["n"], bodies(model)
    for sec, allowed in (("nominal", NOMINAL_KEYS), ("plant", PLANT_KEYS)):
        table = scen.get(sec)
        if not isinstance(table, dict):
            raise error(f"[{sec}] must be a table")
        for key, value in table.items():
            where = f"{sec}.{key}"
            if key not in allowed:
                raise unknown(key, where, allowed)
            if key == "scale":
                if not isinstance(value, dict):
                    raise error(f"[{sec}.scale] must be a table of <link> = factor")
                for link, f in value.items():
                    if link not in known:
                        raise unknown(link, f"{sec}.scale.{link}", known)
                    _number(f, f"{sec}.scale.{link}", 0.0)
            elif key in ("Fc", "Fv"):
                _vector(value, where, n, 0.0, strict=False)
            else:
                _number(value, where, 0.0)
    for key in ("Fc", "Fv", "vs"):
        if key not in scen["plant"]:
            raise error(f"plant.{key} is not set (model {model}: friction of the true plant)")


def values(scen: dict, section: str, model: str) -> dict[str, float]:
    """SPEC §8 name -> value of [nominal] or [plant]: inertial entries (defaults x scale), g and,
    for the plant, friction per joint."""
    entry = manifest()["models"][model]
    table = scen[section]
    scale = table.get("scale", {})
    defaults = entry["defaults"]
    out = {}
    for name in entry["arm_params"]:
        if name == "g":
            out[name] = float(table.get("g", defaults["g"]))
        else:
            out[name] = float(defaults[name]) * float(scale.get(name.rsplit(".", 1)[0], 1.0))
    if section == "plant":
        for i, j in enumerate(entry["joints"]):
            out[f"Fc.{j}"] = float(table["Fc"][i])
            out[f"Fv.{j}"] = float(table["Fv"][i])
        out["vs"] = float(table["vs"])
    return out
