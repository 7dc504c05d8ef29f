"""Scenarios (SPEC §5, §11): a TOML file merged with user files and overrides, parsed ONCE into a
typed :class:`Scenario` that simulate, compare, export, campaigns and tuning take.

A scenario belongs to a robot (runtime.robot): its base file is the robot's scenario (the paper's
arm: runtime/scenarios/default.toml; a folder made by ``ftsmc new``: DIR/scenario.toml), and its
[nominal]/[plant] tables resolve to that model's parameter entries (runtime.params). Every key is
known or refused with a "did you mean" (a mistyped gain must never be silently ignored).
"""
from __future__ import annotations

import copy
import dataclasses
import functools
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from . import params, reference as reference_mod, sensing
from .reference import Sampled
from .robot import Robot, load as load_robot
from .values import ScenarioError, number, table, unknown, vector

__all__ = ["Scenario", "Case", "Sines", "Sampled", "ScenarioError", "load", "parse", "read", "parse_value", "unknown",
           "gain_names", "controller_ids", "MAX_STEPS", "MIN_STEPS"]

TOP_KEYS = ("name", "model", "horizon", "h", "log_every", "settle_tol", "nominal", "plant", "limits",
            "disturbance", "reference", "gains", "controllers", "cases", "sensing", "actuator")
SINES_KEYS = ("offset", "freq", "sin", "cos")
SECTION_KEYS = {"limits": ("tau_max",), "disturbance": ("offset", "freq", "sin", "cos", "chirp"),
                "reference": SINES_KEYS + reference_mod.KEYS}
CASE_KEYS = ("q0", "dq0")
MAX_STEPS = 10**8          # samples per run (horizon / h): about 20000 s at the default h
SCENARIO_FILE = "scenario.toml"    # a robot folder's
MIN_STEPS = 3              # samples per run: metrics over the last half need two there


@dataclass(frozen=True)
class Sines:
    """Per joint i: offset_i + sum_j (sin_ij sin(phi_ij) + cos_ij cos(phi_ij)), phi_ij = freq_ij t
    + chirp_i t^2 / 2 (chirp: disturbance only)."""

    offset: tuple[float, ...]
    freq: tuple[tuple[float, ...], ...]
    sin: tuple[tuple[float, ...], ...]
    cos: tuple[tuple[float, ...], ...]
    chirp: tuple[float, ...]

    def packed(self) -> tuple[int, np.ndarray]:
        """(K, [offset (n), freq, sin, cos (n x K each, row-major), chirp (n)]) for the C loop."""
        K = len(self.freq[0]) if self.freq else 0
        return K, np.concatenate([np.asarray(self.offset, float)] + [np.asarray(p, float).reshape(-1)
                                 for p in (self.freq, self.sin, self.cos)] + [np.asarray(self.chirp, float)])

    def at0(self) -> tuple[np.ndarray, np.ndarray]:
        """Value and velocity at t = 0."""
        return (np.asarray(self.offset, float) + np.asarray(self.cos, float).sum(1),
                (np.asarray(self.freq, float) * np.asarray(self.sin, float)).sum(1))


@dataclass(frozen=True)
class Case:
    """One initial state: q(0), q'(0)."""

    q0: tuple[float, ...]
    dq0: tuple[float, ...]


@dataclass(frozen=True)
class Scenario:
    """A validated scenario of one robot (build with :func:`parse` or :func:`load`)."""

    robot: Robot
    name: str
    h: float
    horizon: float
    log_every: int
    settle_tol: float
    cases: tuple[Case, ...]
    reference: Sines | Sampled          # sums of sines, or a file's (runtime.reference)
    disturbance: Sines
    tau_max: tuple[float, ...]          # +inf where a joint has no limit (SPEC §9)
    limits_set: bool                    # [limits] tau_max given explicitly (firmware needs a decision)
    gains: dict = field(compare=False)
    controllers: dict = field(compare=False)
    nominal: dict = field(compare=False)  # SPEC name -> value: what the controller knows
    plant: dict = field(compare=False)    # SPEC name -> value: the true plant (arm and friction)
    raw: dict = field(compare=False, repr=False)   # the TOML tree it was parsed from (campaigns change it)
    drive: sensing.Drive | None = None    # [sensing], [actuator], plant.substeps (SPEC §13); None: ideal

    @property
    def n(self) -> int:
        return self.robot.n

    @property
    def model(self) -> str:
        return self.robot.name

    @property
    def n_steps(self) -> int:
        return int(round(self.horizon / self.h))

    def controller_values(self, cid: str) -> dict[str, float]:
        """Name -> value for controller ``cid``: nominal arm, [gains] merged with [controllers.cid], h."""
        if cid not in self.controllers and cid != "proposed":
            raise ScenarioError(f"controller {cid!r} has no [controllers.{cid}] table in the scenario")
        values = dict(self.nominal)
        values.update({k: float(v) for k, v in {**self.gains, **self.controllers.get(cid, {})}.items()})
        values["h"] = float(self.h)
        return values

    @property
    def world(self) -> sensing.Drive:
        """The drive's sensing and actuation (SPEC §13; every entry off unless the scenario sets it)."""
        return self.drive or sensing.ideal(self.n, self.h, sensing.prismatic(self.robot))

    def replace(self, **changes) -> "Scenario":
        """A copy with typed fields changed (e.g. ``log_every=1``, ``horizon=...``, ``cases=...``)."""
        out = dataclasses.replace(self, **changes)
        _check_steps(out.h, out.horizon)
        if isinstance(out.reference, Sampled) and (out.h, out.horizon) != (self.h, self.horizon):
            reference_mod.build(out.raw["reference"], out.robot, out.h, out.n_steps)   # still within it
        if "h" in changes and out.drive is not None and changes["h"] != self.h:
            raise ScenarioError("h cannot be replaced on a scenario with [sensing]/[actuator] (parse it again)")
        return out


# ----------------------------------------------------------------------------------- known keys
def default_path():
    return resources.files("ftsmc.runtime") / "scenarios" / "default.toml"


@functools.cache
def _parsed_default() -> dict:
    return tomllib.loads(default_path().read_text())      # the known gain names and controller ids


@functools.cache
def gain_names() -> frozenset[str]:
    """Every gain name of every controller: [gains] and each [controllers.<id>] of default.toml."""
    d = _parsed_default()
    return frozenset(d["gains"]) | {k for t in d["controllers"].values() for k in t}


@functools.cache
def controller_ids() -> frozenset[str]:
    return frozenset(_parsed_default()["controllers"]) | {"proposed"}


def default_data() -> dict:
    """default.toml as fresh TOML data (parsed once per process)."""
    return copy.deepcopy(_parsed_default())


def check_keys(scen: dict) -> None:
    """Every key of the TOML data ``scen`` is known (else a ScenarioError with a "did you mean")."""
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
    for cid, tbl in scen.get("controllers", {}).items() if isinstance(scen.get("controllers"), dict) else ():
        if cid not in ids:
            raise unknown(cid, f"controllers.{cid}", ids)
        for key in tbl if isinstance(tbl, dict) else ():
            if key not in gains:
                raise unknown(key, f"controllers.{cid}.{key}", gains)
    for k, case in enumerate(scen.get("cases", []) if isinstance(scen.get("cases"), list) else (), 1):
        for key in case if isinstance(case, dict) else ():
            if key not in CASE_KEYS:
                raise unknown(key, f"cases[{k}].{key}", CASE_KEYS)


# ----------------------------------------------------------------------------------- reading
def read(path) -> dict:
    """A TOML file as a dict; a missing, unreadable or invalid file is one line naming it. A file
    named in it (reference.samples, reference.waypoints) is relative to the file."""
    try:
        return anchor(tomllib.loads(Path(path).read_text()), Path(path).parent)
    except FileNotFoundError:
        raise ScenarioError(f"scenario file {path} does not exist") from None
    except IsADirectoryError:
        raise ScenarioError(f"scenario file {path} is a folder, not a file") from None
    except (NotADirectoryError, PermissionError, UnicodeDecodeError) as e:
        raise ScenarioError(f"scenario file {path} cannot be read ({type(e).__name__})") from None
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"scenario file {path} is not valid TOML: {e}") from None


def anchor(raw: dict, folder: Path) -> dict:
    """``raw`` with its reference file made absolute (relative to ``folder``)."""
    ref = raw.get("reference")
    for key in reference_mod.FILE_KEYS if isinstance(ref, dict) else ():
        if isinstance(ref.get(key), str) and ref[key]:
            ref[key] = str((folder / ref[key]).absolute())
    return raw


def file_reference(ref) -> bool:
    """A [reference] table naming a file (samples or waypoints)."""
    return isinstance(ref, dict) and any(k in ref for k in reference_mod.FILE_KEYS)


def merge(base: dict, over: dict) -> dict:
    """``over`` merged into a copy of ``base`` (tables recursively, everything else replaced; a
    [reference] naming a file replaces the base's [reference] whole)."""
    out = copy.deepcopy(base)
    for k, v in over.items():
        if k == "reference" and file_reference(v):
            out[k] = copy.deepcopy(v)
            continue
        out[k] = merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else copy.deepcopy(v)
    return out


def parse_value(text: str):
    """A command-line value as TOML (``3``, ``[1.0, 2.0]``, ``true``), else the text itself."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_overrides(scen: dict, overrides) -> dict:
    """``key.sub=value`` overrides applied to ``scen`` in place (values read as TOML)."""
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
        if parents == ["reference"] and leaf in reference_mod.FILE_KEYS:
            for k in SINES_KEYS:                 # a file reference replaces the sines
                node.pop(k, None)
        node[leaf] = parse_value(value.strip())
    return scen


def base(robot: Robot) -> dict:
    """The robot's own scenario file as a fresh dict (each file parsed once per version of it:
    campaigns and tuning parse scenarios often)."""
    if robot.scenario_file is None:
        where = robot.root / SCENARIO_FILE
        if where.exists() and not where.is_file():
            raise ScenarioError(f"robot {robot.name}: {where} is not a file (remake the folder with ftsmc new)")
        raise ScenarioError(f"robot {robot.name} has no scenario (make its folder with ftsmc new)")
    path = Path(str(robot.scenario_file))
    try:
        st = path.stat()
    except OSError:
        return read(path)                         # the one-line error
    return copy.deepcopy(_read_cached(str(path), st.st_mtime_ns, st.st_size))


@functools.lru_cache(maxsize=16)
def _read_cached(path: str, mtime_ns: int, size: int) -> dict:
    return read(path)


def load(path=None, overrides=(), robot=None) -> Scenario:
    """``robot``'s scenario (a Robot, a folder or a name; default the paper's arm), merged with
    the file at ``path`` and ``key.sub=value`` overrides, parsed."""
    robot = load_robot(robot)
    raw0 = base(robot)
    raw = merge(raw0, read(path)) if path is not None else copy.deepcopy(raw0)
    raw = apply_overrides(raw, overrides)
    scen = parse(raw, robot)
    if isinstance(scen.reference, Sampled) and raw.get("reference") != raw0.get("reference") \
            and raw.get("cases") == raw0.get("cases"):
        scen = parse(rebase_cases(raw, parse(raw0, robot).reference, scen.reference), robot)
    return scen


def rebase_cases(raw: dict, old, new) -> dict:
    """``raw`` whose cases keep their errors from the reference's start when the reference is
    replaced: q(0) = qd_new(0) + (q(0) - qd_old(0)), the same for q'(0)."""
    (q_old, dq_old), (q_new, dq_new) = old.at0(), new.at0()
    out = copy.deepcopy(raw)
    out["cases"] = [{"q0": (q_new + np.asarray(c["q0"], float) - q_old).tolist(),
                     "dq0": (dq_new + np.asarray(c["dq0"], float) - dq_old).tolist()} for c in raw["cases"]]
    return out


# ----------------------------------------------------------------------------------- parsing
def _check_steps(h: float, horizon: float) -> None:
    if horizon / h > MAX_STEPS:
        raise ScenarioError(f"horizon / h = {horizon / h:.3g} samples exceeds the limit of "
                            f"{MAX_STEPS:.0e} (scenario.MAX_STEPS); shorten horizon or raise h")
    if round(horizon / h) < MIN_STEPS:
        raise ScenarioError(f"horizon = {horizon:g} s is shorter than {MIN_STEPS} samples of h = {h:g} s "
                            "(metrics over the run's last half need two); raise horizon or lower h")


def _sines(section: dict, key: str, n: int) -> Sines:
    off = vector(section.get("offset"), f"{key}.offset", n)
    rows = {}
    for part in ("freq", "sin", "cos"):
        r = section.get(part)
        if not isinstance(r, list) or len(r) != n or not all(isinstance(x, list) for x in r):
            raise ScenarioError(f"{key}.{part} must be a list of {n} lists (one per joint)")
        rows[part] = r
    width = len(rows["freq"][0])
    for part, r in rows.items():
        for i, x in enumerate(r):
            rows[part][i] = vector(x, f"{key}.{part}[{i}]", width)
    chirp = vector(section["chirp"], f"{key}.chirp", n) if "chirp" in section else [0.0] * n
    return Sines(tuple(off), *(tuple(map(tuple, rows[p])) for p in ("freq", "sin", "cos")), tuple(chirp))


def _tau_max(raw: dict, n: int) -> tuple[float, ...]:
    value = raw.get("limits", {}).get("tau_max")
    if value is None:
        return (math.inf,) * n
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
    return tuple(out)


def parse(raw: dict, robot=None) -> Scenario:
    """Validate ``raw`` (known keys, types, shapes, signs; each error naming the field) and build
    the Scenario of ``robot``. Gain conditions such as 1 < b < 2 are the manifest's, checked per
    controller when a run is set up."""
    robot = load_robot(robot)
    raw = copy.deepcopy(raw)
    check_keys(raw)
    model = raw.get("model", robot.name)
    if model != robot.name:
        raise ScenarioError(f"model = {model!r} but the robot is {robot.name} (a scenario belongs to one robot)")
    h, horizon, tol = (number(raw.get(k), k, 0.0) for k in ("h", "horizon", "settle_tol"))
    _check_steps(h, horizon)
    log_every = raw.get("log_every")
    if isinstance(log_every, bool) or not isinstance(log_every, int) or log_every < 1:
        raise ScenarioError(f"log_every must be an integer >= 1 (got {log_every!r})")
    n = robot.n
    plant_table = raw.get("plant")
    physical = {**raw, "plant": {k: v for k, v in plant_table.items() if k != "substeps"}} \
        if isinstance(plant_table, dict) else raw                   # substeps: the plant's step, not a parameter
    nominal, plant = params.resolve(robot, physical, "nominal"), params.resolve(robot, physical, "plant")
    gains = table(raw, "gains")
    for key, value in gains.items():
        number(value, f"gains.{key}")
    controllers = raw.get("controllers", {})
    if not isinstance(controllers, dict):
        raise ScenarioError("[controllers] must be a table")
    for cid, tbl in controllers.items():
        if not isinstance(tbl, dict):
            raise ScenarioError(f"[controllers.{cid}] must be a table")
        for key, value in tbl.items():
            number(value, f"controllers.{cid}.{key}")
    ref = table(raw, "reference")
    reference = reference_mod.build(ref, robot, h, int(round(horizon / h))) if file_reference(ref) \
        else _sines(ref, "reference", n)
    disturbance = _sines(table(raw, "disturbance"), "disturbance", n)
    limits = raw.get("limits", {})
    if not isinstance(limits, dict):
        raise ScenarioError("[limits] must be a table")
    cases = raw.get("cases")
    if not isinstance(cases, list) or not cases:
        raise ScenarioError("cases must be a non-empty list of [[cases]] tables")
    typed = []
    for k, case in enumerate(cases, 1):
        if not isinstance(case, dict):
            raise ScenarioError(f"cases[{k}] must be a table with q0 and dq0")
        typed.append(Case(tuple(vector(case.get("q0"), f"cases[{k}].q0", n)),
                          tuple(vector(case.get("dq0"), f"cases[{k}].dq0", n))))
    tau_max = _tau_max(raw, n)
    drive = sensing.parse(raw, n, h, tau_max, sensing.prismatic(robot))
    return Scenario(robot, str(raw.get("name", robot.name)), h, horizon, log_every, tol, tuple(typed),
                    reference, disturbance, tau_max, "tau_max" in limits, dict(gains),
                    {c: dict(t) for c, t in controllers.items()}, nominal, plant, raw,
                    None if drive.ideal else drive)
