"""Scenarios: the TOML of SPEC §5, merged with user files and command-line overrides.

Plain data only (tomllib); values are looked up by the parameter names of SPEC §7.
"""
from __future__ import annotations

import copy
import math
import tomllib
from importlib import resources
from pathlib import Path


class ScenarioError(ValueError):
    """A scenario field is missing, malformed or out of range (the message names it)."""


def default_path():
    return resources.files("ftsmc.runtime") / "scenarios" / "default.toml"


def _merge(base: dict, over: dict, where: str = "") -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v, f"{where}{k}.")
        else:
            out[k] = copy.deepcopy(v)
    return out


def _parse_value(text: str):
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def load(path: str | Path | None = None, overrides: list[str] = ()) -> dict:
    """The default scenario, merged with the file at ``path`` and ``key.sub=value`` overrides."""
    scen = tomllib.loads(default_path().read_text())
    if path is not None:
        try:
            user = tomllib.loads(Path(path).read_text())
        except FileNotFoundError:
            raise ScenarioError(f"scenario file {path} does not exist") from None
        except tomllib.TOMLDecodeError as e:
            raise ScenarioError(f"scenario file {path} is not valid TOML: {e}") from None
        scen = _merge(scen, user)
    for item in overrides:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ScenarioError(f"override {item!r} must look like section.name=value")
        *parents, leaf = key.strip().split(".")
        node = scen
        for part in parents:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ScenarioError(f"override {key}: {part} is not a table")
        node[leaf] = _parse_value(value.strip())
    _check_numbers(scen)
    return scen


def _check_numbers(node, where: str = "") -> None:
    """Every number must be finite (a NaN gain would silently poison the run)."""
    if isinstance(node, dict):
        for k, v in node.items():
            _check_numbers(v, f"{where}{k}." if isinstance(v, (dict, list)) else f"{where}{k}")
    elif isinstance(node, list):
        for i, v in enumerate(node):
            _check_numbers(v, f"{where.rstrip('.')}[{i}]")
    elif isinstance(node, float) and not math.isfinite(node):
        raise ScenarioError(f"{where.rstrip('.')} must be finite (got {node})")


def _arm_values(section: dict, where: str) -> dict[str, float]:
    """``m = [..]`` lists to ``m1, m2, ...`` names (SPEC §7)."""
    out: dict[str, float] = {}
    for key, value in section.items():
        if isinstance(value, list):
            for i, v in enumerate(value):
                if not isinstance(v, (int, float)):
                    raise ScenarioError(f"{where}.{key}[{i}] must be a number (got {v!r})")
                out[f"{key}{i + 1}"] = float(v)
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            out[key] = float(value)
    return out


def n_joints(scen: dict) -> int:
    return len(scen["nominal"]["m"])


def controller_values(scen: dict, cid: str) -> dict[str, float]:
    """Name -> value for controller ``cid``: nominal arm, [gains] merged with [controllers.cid], h."""
    if cid not in scen.get("controllers", {}) and cid != "proposed":
        raise ScenarioError(f"controller {cid!r} has no [controllers.{cid}] table in the scenario")
    gains = {**scen["gains"], **scen.get("controllers", {}).get(cid, {})}
    values = _arm_values(scen["nominal"], "nominal")
    values.update({k: float(v) for k, v in gains.items()})
    values["h"] = float(scen["h"])
    return values


def plant_values(scen: dict) -> dict[str, float]:
    """Name -> value of the true plant: arm and friction parameters."""
    return _arm_values(scen["plant"], "plant")
