"""Scenarios: the TOML of SPEC §5, merged with user files and command-line overrides.

Plain data only (tomllib); values are looked up by the parameter names of SPEC §7.
"""
from __future__ import annotations

import copy
import functools
import math
import tomllib
from importlib import resources
from pathlib import Path

from . import robots


class ScenarioError(ValueError):
    """A scenario field is missing, malformed or out of range (the message names it)."""


# Every key a scenario may hold; anything else is an error with a "did you mean" (a mistyped gain
# must never be silently ignored). Gain names and controller ids come from default.toml, which
# lists every one; nominal/plant entries are checked against the model's manifest (simulate).
TOP_KEYS = ("name", "model", "horizon", "h", "log_every", "settle_tol", "nominal", "plant", "limits",
            "disturbance", "reference", "gains", "controllers", "cases")
SECTION_KEYS = {"limits": ("tau_max",), "disturbance": ("offset", "freq", "sin", "cos", "chirp"),
                "reference": ("offset", "freq", "sin", "cos")}
CASE_KEYS = ("q0", "dq0")
MAX_STEPS = 10**8          # samples per run (horizon / h): about 20000 s at the default h


def unknown(key: str, where: str, known) -> ScenarioError:
    """The error for an unknown ``key`` (full name ``where``), suggesting the closest known one."""
    import difflib
    close = difflib.get_close_matches(key, list(known), n=1, cutoff=0.6)
    hint = f"; did you mean {close[0]!r}?" if close else f" (known: {', '.join(sorted(known))})"
    return ScenarioError(f"unknown scenario key {where!r}{hint}")


@functools.cache
def _parsed_default() -> dict:
    return tomllib.loads(default_path().read_text())


def _default() -> dict:
    """default.toml as a fresh dict (parsed once per process: campaigns validate every run)."""
    return copy.deepcopy(_parsed_default())


@functools.cache
def gain_names() -> frozenset[str]:
    """Every gain name of every controller: [gains] and each [controllers.<id>] of default.toml."""
    d = _parsed_default()
    return frozenset(d["gains"]) | {k for t in d["controllers"].values() for k in t}


@functools.cache
def controller_ids() -> frozenset[str]:
    return frozenset(_parsed_default()["controllers"]) | {"proposed"}


def _check_keys(scen: dict) -> None:
    for key in scen:
        if key not in TOP_KEYS:
            raise unknown(key, key, TOP_KEYS)
    for sec, known in SECTION_KEYS.items():
        for key in scen.get(sec, {}) if isinstance(scen.get(sec), dict) else ():
            if key not in known:
                raise unknown(key, f"{sec}.{key}", known)
    gains = gain_names()
    for key in scen.get("gains", {}) if isinstance(scen.get("gains"), dict) else ():
        if key not in gains:
            raise unknown(key, f"gains.{key}", gains)
    ids = controller_ids()
    for cid, table in scen.get("controllers", {}).items() if isinstance(scen.get("controllers"), dict) else ():
        if cid not in ids:
            raise unknown(cid, f"controllers.{cid}", ids)
        for key in table if isinstance(table, dict) else ():
            if key not in gains:
                raise unknown(key, f"controllers.{cid}.{key}", gains)
    for k, case in enumerate(scen.get("cases", []) if isinstance(scen.get("cases"), list) else (), 1):
        for key in case if isinstance(case, dict) else ():
            if key not in CASE_KEYS:
                raise unknown(key, f"cases[{k}].{key}", CASE_KEYS)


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


def parse_value(text: str):
    """A command-line value as TOML (``3``, ``[1.0, 2.0]``, ``true``), else the text itself."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def load(path: str | Path | None = None, overrides: list[str] = (), robot: str | None = None) -> dict:
    """The default scenario (``robot``'s, runtime/scenarios/<robot>.toml, if given), merged with
    the file at ``path`` and ``key.sub=value`` overrides."""
    scen = _default() if robot is None else tomllib.loads(robots.scenario_path(robot).read_text())
    if path is not None:
        try:
            user = tomllib.loads(Path(path).read_text())
        except FileNotFoundError:
            raise ScenarioError(f"scenario file {path} does not exist") from None
        except (IsADirectoryError, NotADirectoryError, PermissionError, UnicodeDecodeError) as e:
            raise ScenarioError(f"scenario file {path} cannot be read ({type(e).__name__})") from None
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
        node[leaf] = parse_value(value.strip())
    validate(scen)
    return scen


def _number(value, where: str, low: float | None = None, strict: bool = True) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{where} must be a number (got {value!r})")
    if not math.isfinite(value):
        raise ScenarioError(f"{where} must be finite (got {value})")
    if low is not None and (value <= low if strict else value < low):
        raise ScenarioError(f"{where} must be {'>' if strict else '>='} {low:g} (got {value:g})")
    return float(value)


def _table(scen: dict, key: str) -> dict:
    if not isinstance(scen.get(key), dict):
        raise ScenarioError(f"[{key}] must be a table")
    return scen[key]


def _vector(value, where: str, n: int, low: float | None = None, strict: bool = True) -> list[float]:
    if not isinstance(value, list) or len(value) != n:
        raise ScenarioError(f"{where} must be a list of {n} numbers (got {value!r})")
    return [_number(v, f"{where}[{i}]", low, strict) for i, v in enumerate(value)]


def _planar_arm(nominal: dict, plant: dict) -> None:
    """[nominal] and [plant] of a planar arm: lists of n per-link values, scalars g and vs."""
    if not isinstance(nominal.get("m"), list) or not nominal["m"]:
        raise ScenarioError("nominal.m must be a non-empty list of masses")
    n = len(nominal["m"])
    for name, section in (("nominal", nominal), ("plant", plant)):
        for key, value in section.items():
            if isinstance(value, list):
                strict = key not in ("Fc", "Fv")                 # friction may be zero
                _vector(value, f"{name}.{key}", n, 0.0, strict)
            else:
                _number(value, f"{name}.{key}", 0.0)


def validate(scen: dict) -> None:
    """Known keys, types, shapes and signs of every field, each error naming the field and the
    condition. (Gain conditions such as 1 < b < 2 are checked per controller from the manifest.)"""
    _check_keys(scen)
    for key in ("h", "horizon", "settle_tol"):
        _number(scen.get(key), key, 0.0)
    if scen["horizon"] / scen["h"] > MAX_STEPS:
        raise ScenarioError(f"horizon / h = {scen['horizon'] / scen['h']:.3g} samples exceeds the limit of "
                            f"{MAX_STEPS:.0e} (scenario.MAX_STEPS); shorten horizon or raise h")
    if isinstance(scen.get("log_every"), bool) or not isinstance(scen.get("log_every"), int) or scen["log_every"] < 1:
        raise ScenarioError(f"log_every must be an integer >= 1 (got {scen.get('log_every')!r})")
    nominal, plant = _table(scen, "nominal"), _table(scen, "plant")
    if robots.is_urdf(scen.get("model")):                    # per-body factors (runtime.robots)
        robots.validate(scen, scen["model"], ScenarioError)
    else:
        _planar_arm(nominal, plant)
    n = n_joints(scen)
    for key, value in _table(scen, "gains").items():
        _number(value, f"gains.{key}")
    for cid, table in scen.get("controllers", {}).items():
        if not isinstance(table, dict):
            raise ScenarioError(f"[controllers.{cid}] must be a table")
        for key, value in table.items():
            _number(value, f"controllers.{cid}.{key}")
    for key in ("reference", "disturbance"):
        section = _table(scen, key)
        _vector(section.get("offset"), f"{key}.offset", n)
        for part in ("freq", "sin", "cos"):
            rows = section.get(part)
            if not isinstance(rows, list) or len(rows) != n or not all(isinstance(r, list) for r in rows):
                raise ScenarioError(f"{key}.{part} must be a list of {n} lists (one per joint)")
            width = len(rows[0])
            for i, r in enumerate(rows):
                _vector(r, f"{key}.{part}[{i}]", width)
    if "chirp" in scen["disturbance"]:                # frequency growth (rad/s^2) per joint
        _vector(scen["disturbance"]["chirp"], "disturbance.chirp", n)
    limits = scen.get("limits", {})
    if not isinstance(limits, dict):
        raise ScenarioError("[limits] must be a table")
    if "tau_max" in limits:
        tau_max(scen, n)
    cases = scen.get("cases")
    if not isinstance(cases, list) or not cases:
        raise ScenarioError("cases must be a non-empty list of [[cases]] tables")
    for k, case in enumerate(cases, 1):
        if not isinstance(case, dict):
            raise ScenarioError(f"cases[{k}] must be a table with q0 and dq0")
        _vector(case.get("q0"), f"cases[{k}].q0", n)
        _vector(case.get("dq0"), f"cases[{k}].dq0", n)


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
    """Joints of the scenario's model: the manifest's n for a URDF robot, else len(nominal.m)."""
    if robots.is_urdf(scen.get("model")):
        return robots.manifest()["models"][scen["model"]]["n"]
    return len(scen["nominal"]["m"])


def controller_values(scen: dict, cid: str) -> dict[str, float]:
    """Name -> value for controller ``cid``: nominal arm, [gains] merged with [controllers.cid], h."""
    if cid not in scen.get("controllers", {}) and cid != "proposed":
        raise ScenarioError(f"controller {cid!r} has no [controllers.{cid}] table in the scenario")
    gains = {**scen["gains"], **scen.get("controllers", {}).get(cid, {})}
    if robots.is_urdf(scen.get("model")):
        values = robots.values(scen, "nominal", scen["model"])
    else:
        values = _arm_values(scen["nominal"], "nominal")
    values.update({k: float(v) for k, v in gains.items()})
    values["h"] = float(scen["h"])
    return values


def plant_values(scen: dict) -> dict[str, float]:
    """Name -> value of the true plant: arm and friction parameters."""
    if robots.is_urdf(scen.get("model")):
        return robots.values(scen, "plant", scen["model"])
    return _arm_values(scen["plant"], "plant")


def tau_max(scen: dict, n: int) -> list[float]:
    """Actuator limits ``limits.tau_max`` (SPEC §9), one per joint, each > 0; ``inf`` (TOML) or an
    absent key means no limit on that joint (IEEE: min(max(tau, -inf), inf) = tau exactly)."""
    value = scen.get("limits", {}).get("tau_max")
    if value is None:
        return [math.inf] * n
    if not isinstance(value, list) or len(value) != n:
        raise ScenarioError(f"limits.tau_max must be a list of {n} numbers (got {value!r})")
    out = []
    for i, v in enumerate(value):
        where = f"limits.tau_max[{i}]"
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ScenarioError(f"{where} must be a number (got {v!r})")
        if math.isnan(v) or not v > 0:
            raise ScenarioError(f"{where} must be > 0 (inf: no limit; got {v})")
        out.append(float(v))
    return out
