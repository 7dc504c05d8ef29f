"""Campaign files (SPEC §10): what is swept on a grid, what is sampled, and sample i as a scenario.

A campaign file is TOML::

    name = "montecarlo"
    scenario = "default"            # or a scenario TOML (path relative to this file)
    robot = "ur5"                   # a robot folder (made by ftsmc new; relative to this file) or a
                                    # shipped robot: the campaign starts from its scenario; default the paper's arm
    controllers = ["proposed", "ftdo"]
    seed = 1
    samples = 1000                  # random draws per grid point (--samples overrides)
    chunk = 16                      # runs per task (each task loads the compiled loop once)
    [set]                           # fixed scenario changes, e.g. horizon = 5.0, "gains.kap1" = 10.0
    [initial]                       # q(0) = qd(0) + c d, q'(0) = qd'(0) + cv dv (without c: case 1)
    direction = [1.0, 1.0]          # or "random": uniform on the unit sphere, drawn per sample
    [scale]                         # gain groups for scale.<group> dimensions
    reaching = ["kap1", "kap2", "kw", "ks"]
    [grid]                          # swept: the Cartesian product, first key slowest
    c = [0.1, 1.0, 10.0]
    [sample]                        # drawn per sample: {uniform|loguniform|normal = [a, b]} or {choice = [...]}
    "ratio.m1" = {uniform = [0.7, 1.3]}

Dimension keys: ``c``, ``cv``; ``ratio.<p>`` (plant p = ratio x nominal p; ``ratio.m`` all joints,
``ratio.m2`` joint 2; for a URDF robot ``ratio.<link>``: that body's plant scale = ratio x its
nominal scale, see runtime/params.py); ``dist.amp`` and ``dist.freq`` (factors on the disturbance's amplitudes and
frequencies), ``dist.chirp`` (frequency growth per second, see the scenario's [disturbance]);
``friction`` (a factor on the plant's Coulomb and viscous friction, every joint);
``scale.<group>``; ``gains.<g>`` (in [gains] and in every controller table that has g);
``limits.tau_max``; any other dotted scenario path (``plant.Fc``, ``controllers.ndo.L``,
``horizon``). A scalar given for a per-joint list sets every joint; ``plant.Fc2`` sets joint 2.

Run i = grid_index * samples + sample. Sample k (0 .. samples - 1) draws every random input from
``numpy.random.default_rng(SeedSequence([seed, k]))`` in file order (then the random directions),
so a row never depends on how runs are spread over processes, and every grid point sees the same
draws (a sweep compares like with like).
"""
from __future__ import annotations

import copy
import json
import math
import re
import tomllib
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path

import numpy as np

from .. import metrics, robot as robot_mod, scenario as scenario_mod
from ..problem import ALL_IDS

BUILTIN = ("scaling", "scaling_limits", "montecarlo", "pareto", "observers", "montecarlo_ur5", "sensing",
           "sensing_ur5")
_TOP = {"name", "description", "scenario", "robot", "controllers", "seed", "samples", "chunk", "figures",
        "set", "initial", "scale", "grid", "sample"}
_DISTS = {"uniform": 2, "loguniform": 2, "normal": 2, "choice": None}
FIGURES = ("scaling", "ecdf", "pareto", "observers", "sensing")     # runtime/campaign/figures.py
_INITIAL = {"direction", "velocity_direction", "c", "cv", "case"}
OPTIONAL_TABLES = ("sensing", "actuator")   # SPEC §13: tables a dimension may create
MAX_TABLE_BYTES = 2**30           # runs.parquet's table in memory (as simulate.MAX_LOG_BYTES for a log)


class CampaignError(ValueError):
    """A campaign file or option is malformed (the message names the field)."""


@dataclass(frozen=True)
class Campaign:
    """A validated campaign; plain data (picklable for Dask workers)."""

    name: str
    description: str
    robot: robot_mod.Robot
    base: dict                                  # the scenario (as TOML data) with [set] applied
    controllers: tuple[str, ...]
    seed: int
    samples: int
    chunk: int
    grid: tuple[tuple[str, tuple], ...]
    sample: tuple[tuple[str, tuple[str, tuple]], ...]
    initial: dict
    scales: dict
    figures: tuple[str, ...]
    source: dict = field(default_factory=dict)  # what defines the rows (for resume checks)

    @property
    def grid_points(self) -> int:
        return math.prod(len(v) for _, v in self.grid)

    @property
    def n_runs(self) -> int:
        """Runs per controller (samples i = 0 .. n_runs - 1)."""
        return self.grid_points * self.samples

    @property
    def n_joints(self) -> int:
        return self.robot.n

    @property
    def scenario(self) -> scenario_mod.Scenario:
        """The base scenario, parsed."""
        return scenario_mod.parse(self.base, self.robot)

    @property
    def random(self) -> bool:
        return bool(self.sample) or self.initial.get("direction") == "random" \
            or self.initial.get("velocity_direction") == "random"

    def fingerprint(self) -> str:
        return json.dumps(self.source, sort_keys=True, default=str)

    def inputs(self, i: int) -> dict:
        """Run i's swept and sampled inputs by key (grid first, then draws, file order)."""
        if not 0 <= i < self.n_runs:
            raise CampaignError(f"sample index must be in 0..{self.n_runs - 1} (got {i})")
        g, k = divmod(i, self.samples)
        out = {}
        sizes = [len(v) for _, v in self.grid]
        for (key, values), j in zip(self.grid, np.unravel_index(g, sizes) if sizes else ()):
            out[key] = values[int(j)]
        rng = _rng(self.seed, k)
        for key, (kind, args) in self.sample:
            out[key] = _draw(rng, kind, args)
        n = self.n_joints
        for name, prefix in (("direction", "d"), ("velocity_direction", "dv")):
            if self.initial.get(name) == "random":
                d = rng.standard_normal(n)
                out.update({f"{prefix}.{j + 1}": float(v) for j, v in enumerate(d / np.linalg.norm(d))})
        return out

    def scenario_for(self, i: int) -> tuple[scenario_mod.Scenario, dict]:
        """(scenario with one case, inputs) of sample i: every dimension applied, q(0) resolved."""
        inputs = self.inputs(i)
        return self.scenario_of(inputs), inputs

    def scenario_of(self, inputs: dict) -> scenario_mod.Scenario:
        """The scenario of one run with these inputs, logged at every sample (the metrics need
        the full rate), parsed."""
        scen = copy.deepcopy(self.base)
        for key, value in inputs.items():
            if key in ("c", "cv"):
                _number(value, key)
            elif not key.startswith(("d.", "dv.")):
                assign(scen, key, value, self.scales, self.robot)
        q0, dq0 = self._initial_state(scen, inputs)
        scen["cases"] = [{"q0": q0, "dq0": dq0}]
        scen["log_every"] = 1
        return scenario_mod.parse(scen, self.robot)

    def _initial_state(self, scen: dict, inputs: dict) -> tuple[list, list]:
        ini = self.initial
        c = inputs.get("c", ini.get("c"))
        if c is None:
            case = self.base["cases"][ini.get("case", 1) - 1]
            return list(case["q0"]), list(case["dq0"])
        ref = scen["reference"]
        if scenario_mod.file_reference(ref):                      # a file's reference: its start
            qd0, dqd0 = scenario_mod.parse(scen, self.robot).reference.at0()
        else:
            qd0 = np.asarray(ref["offset"], float) + np.asarray(ref["cos"], float).sum(1)
            dqd0 = (np.asarray(ref["freq"], float) * np.asarray(ref["sin"], float)).sum(1)
        d = self._direction(inputs, "direction", "d")
        dv = self._direction(inputs, "velocity_direction", "dv", default=d)
        cv = inputs.get("cv", ini.get("cv", 0.0))
        return (qd0 + float(c) * d).tolist(), (dqd0 + float(cv) * dv).tolist()

    def _direction(self, inputs, name, prefix, default=None) -> np.ndarray:
        spec = self.initial.get(name)
        n = self.n_joints
        if spec == "random":
            return np.array([inputs[f"{prefix}.{j + 1}"] for j in range(n)])
        if spec is None:
            return default if default is not None else np.ones(n) / math.sqrt(n)
        d = np.asarray(spec, float)
        return d / np.linalg.norm(d)


def _rng(seed: int, i: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, i]))


def _draw(rng: np.random.Generator, kind: str, args: tuple):
    if kind == "uniform":
        return float(rng.uniform(args[0], args[1]))
    if kind == "loguniform":
        return float(math.exp(rng.uniform(math.log(args[0]), math.log(args[1]))))
    if kind == "normal":
        return float(rng.normal(args[0], args[1]))
    return args[int(rng.integers(len(args)))]


# ------------------------------------------------------------------------------ applying a dimension


def _set_list_or_scalar(table: dict, leaf: str, value, where: str, factor: bool = False) -> None:
    """table[leaf] = value (a scalar over a list sets every entry); ``m2`` sets entry 2 of list m."""
    m = re.fullmatch(r"(.*?)(\d+)", leaf)
    if leaf not in table and m and isinstance(table.get(m.group(1)), list):
        lst, j = table[m.group(1)], int(m.group(2)) - 1
        if not 0 <= j < len(lst):
            raise CampaignError(f"{where}: joint {j + 1} out of 1..{len(lst)}")
        lst[j] = lst[j] * value if factor else value
        return
    if leaf not in table and factor:
        raise CampaignError(f"{where}: no field {leaf}")
    old = table.get(leaf)
    if isinstance(old, list) and not isinstance(value, list):
        table[leaf] = [v * value for v in old] if factor else [value] * len(old)
    else:
        table[leaf] = old * value if factor else value


def assign(scen: dict, key: str, value, scales: dict | None, robot: robot_mod.Robot) -> None:
    """Apply one dimension ``key = value`` to ``scen`` (TOML data of ``robot``'s scenario) in place
    (semantics: module docstring)."""
    head, _, rest = key.partition(".")
    if (head in ("ratio", "dist", "scale") and rest) or key == "friction":
        _number(value, key)                         # a factor (or rate): never a bool, list or text
    if head == "ratio" and rest and robot.is_urdf:
        if rest not in robot.bodies():
            raise CampaignError(f"{key}: {robot.name} has no body {rest} (bodies: {', '.join(robot.bodies())})")
        nominal = scen["nominal"].get("scale", {}).get(rest, 1.0)
        scen["plant"].setdefault("scale", {})[rest] = nominal * value
    elif head == "ratio" and rest:
        nom, plant = scen["nominal"], scen["plant"]
        m = re.fullmatch(r"(.*?)(\d+)", rest)
        base = rest if rest in nom else (m.group(1) if m else rest)
        if base not in nom:
            raise CampaignError(f"{key}: nominal has no parameter {base}")
        if isinstance(nom[base], list):
            plant.setdefault(base, list(nom[base]))
            idx = range(len(nom[base])) if rest == base else [int(m.group(2)) - 1]
            for j in idx:
                if not 0 <= j < len(nom[base]):
                    raise CampaignError(f"{key}: joint {j + 1} out of 1..{len(nom[base])}")
                plant[base][j] = nom[base][j] * value
        else:
            plant[base] = nom[base] * value
    elif head == "dist" and rest in ("amp", "freq", "chirp"):
        d = scen["disturbance"]
        if rest == "amp":
            d["offset"] = [v * value for v in d["offset"]]
            for part in ("sin", "cos"):
                d[part] = [[v * value for v in row] for row in d[part]]
        elif rest == "freq":
            d["freq"] = [[v * value for v in row] for row in d["freq"]]
        else:
            d["chirp"] = [value] * robot.n
    elif key == "friction":
        for leaf in ("Fc", "Fv"):
            if leaf not in scen["plant"]:
                raise CampaignError(f"{key}: the scenario's [plant] has no {leaf}")
            _set_list_or_scalar(scen["plant"], leaf, value, key, factor=True)
    elif head == "scale" and rest:
        names = (scales or {}).get(rest)
        if names is None:
            raise CampaignError(f"{key}: no gain group {rest!r} in [scale]")
        for table in [scen["gains"], *scen.get("controllers", {}).values()]:
            for g in names:
                if g in table:
                    table[g] = table[g] * value
    elif head == "gains" and rest:
        scen["gains"][rest] = value
        for table in scen.get("controllers", {}).values():
            if rest in table:
                table[rest] = value
    elif head == "limits" and rest == "tau_max":
        n = robot.n
        scen.setdefault("limits", {})["tau_max"] = list(value) if isinstance(value, list) else [value] * n
    else:
        *parents, leaf = key.split(".")
        node = scen
        if parents and parents[0] in OPTIONAL_TABLES:
            scen.setdefault(parents[0], {})            # off by default: a scenario need not have them
        for part in parents:
            if not isinstance(node.get(part), dict):
                raise CampaignError(f"{key}: the scenario has no table {part}")
            node = node[part]
        if not parents and leaf not in scen:
            raise CampaignError(f"{key}: unknown dimension (not a scenario field)")
        _set_list_or_scalar(node, leaf, value, key)


# ------------------------------------------------------------------------------ loading


def builtin_path(name: str) -> Path:
    return Path(str(resources.files("ftsmc.runtime") / "campaigns" / f"{name}.toml"))


def _number(v, where: str, integer: bool = False, low: float | None = None):
    ok = isinstance(v, int) if integer else isinstance(v, (int, float))
    if isinstance(v, bool) or not ok or not math.isfinite(v):
        raise CampaignError(f"{where} must be {'an integer' if integer else 'a finite number'} (got {v!r})")
    if low is not None and v < low:
        raise CampaignError(f"{where} must be >= {low:g} (got {v!r})")
    return v


def _values(v, where: str) -> tuple:
    if not isinstance(v, list) or not v:
        raise CampaignError(f"{where} must be a non-empty list of values")
    return tuple(v)


def _dist(v, where: str) -> tuple[str, tuple]:
    if not isinstance(v, dict) or len(v) != 1 or next(iter(v)) not in _DISTS:
        raise CampaignError(f"{where} must be one of {{{' | '.join(_DISTS)} = [...]}} (got {v!r})")
    kind, args = next(iter(v.items()))
    args = _values(args, f"{where}.{kind}")
    if _DISTS[kind] is not None:
        if len(args) != 2:
            raise CampaignError(f"{where}.{kind} must be [a, b] (got {list(args)!r})")
        a, b = (_number(x, f"{where}.{kind}") for x in args)
        if kind in ("uniform", "loguniform") and not a < b:
            raise CampaignError(f"{where}.{kind} = [a, b] needs a < b (got {list(args)!r})")
        if kind == "loguniform" and not a > 0:
            raise CampaignError(f"{where}.loguniform needs a > 0 (got {a!r})")
        if kind == "normal" and not b > 0:
            raise CampaignError(f"{where}.normal = [mean, sd] needs sd > 0 (got {b!r})")
    return kind, args


def load(name_or_path: str | Path, samples: int | None = None, overrides: list[str] = (),
         controllers: list[str] | None = None, robot=None) -> Campaign:
    """A built-in campaign by name or a campaign file, validated; ``samples``, ``overrides``
    (``key=value`` scenario changes, applied after [set]), ``controllers`` and ``robot`` (instead
    of the file's) as on the command line."""
    text = str(name_or_path)
    path = builtin_path(text) if text in BUILTIN else Path(text)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise CampaignError(f"campaign {text}: no such file (built-in campaigns: {', '.join(BUILTIN)})") from None
    except tomllib.TOMLDecodeError as e:
        raise CampaignError(f"campaign file {path} is not valid TOML: {e}") from None
    unknown = sorted(set(raw) - _TOP)
    if unknown:
        raise CampaignError(f"campaign: unknown key {unknown[0]!r} (known: {', '.join(sorted(_TOP))})")
    scen_ref = raw.get("scenario", "default")
    if not isinstance(scen_ref, str):
        raise CampaignError(f"scenario must be 'default' or a file path (got {scen_ref!r})")
    spec = raw.get("robot")
    if spec is not None and not isinstance(spec, str):
        raise CampaignError(f"robot must be a robot folder or a shipped robot's name (got {spec!r})")
    option = "robot"
    if robot is not None:                                   # --robot replaces the file's robot
        spec, option = str(robot), "--robot"
        raw = {**raw, "robot": spec}
    elif spec is not None and (path.parent / spec / "manifest.json").is_file():
        spec = str(path.parent / spec)                      # a robot folder relative to the campaign file
    try:
        robot = robot_mod.load(spec, option=option)
    except robot_mod.RobotError as e:
        raise CampaignError(str(e)) from None
    try:
        base = scenario_mod.base(robot)
        if scen_ref != "default":
            base = scenario_mod.merge(base, scenario_mod.read(path.parent / scen_ref))
        scenario_mod.parse(base, robot)
    except (scenario_mod.ScenarioError, ValueError) as e:
        raise CampaignError(f"robot {robot.name}: {e}" if spec else f"scenario: {e}") from None
    if controllers is not None:
        raw = {**raw, "controllers": list(controllers)}
    controllers = raw.get("controllers", ["proposed"])
    if not isinstance(controllers, list) or not controllers or len(set(controllers)) != len(controllers):
        raise CampaignError("controllers must be a non-empty list of distinct controller ids")
    for c in controllers:
        if c not in ALL_IDS:
            raise CampaignError(f"controllers: {c!r} is not one of {', '.join(ALL_IDS)}")
    seed = _number(raw.get("seed", 0), "seed", integer=True, low=0)
    n_samples = _number(raw.get("samples", 1), "samples", integer=True, low=1)
    chunk = _number(raw.get("chunk", 16), "chunk", integer=True, low=1)
    scales = _scales(raw.get("scale", {}))
    initial = raw.get("initial", {})
    if not isinstance(initial, dict) or set(initial) - _INITIAL:
        raise CampaignError(f"[initial] may only hold {', '.join(sorted(_INITIAL))}")
    n = robot.n
    for name in ("direction", "velocity_direction"):
        d = initial.get(name)
        if d is not None and d != "random":
            if not isinstance(d, list) or len(d) != n or not all(isinstance(x, (int, float)) for x in d) \
                    or not any(d):
                raise CampaignError(f"initial.{name} must be 'random' or a nonzero list of {n} numbers")
    for name in ("c", "cv"):
        if name in initial:
            _number(initial[name], f"initial.{name}")
    if "case" in initial and not (isinstance(initial["case"], int) and 1 <= initial["case"] <= len(base["cases"])):
        raise CampaignError(f"initial.case must be an integer in 1..{len(base['cases'])}")
    grid = tuple((k, _values(v, f"grid.{k}")) for k, v in raw.get("grid", {}).items())
    sample = tuple((k, _dist(v, f"sample.{k}")) for k, v in raw.get("sample", {}).items())
    dup = {k for k, _ in grid} & {k for k, _ in sample}
    if dup:
        raise CampaignError(f"dimension {sorted(dup)[0]} is both in [grid] and in [sample]")
    changes = [(key, value, f"set.{key}") for key, value in raw.get("set", {}).items()]
    for item in overrides:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise CampaignError(f"--set {item!r} must look like key=value")
        changes.append((key.strip(), scenario_mod.parse_value(value.strip()), f"--set {key.strip()}"))
    for key, value, where in _preset_last(changes):
        _apply_checked(base, key, value, scales, where, robot)
    figures = raw.get("figures", [])
    if not isinstance(figures, list) or not all(isinstance(f, str) for f in figures):
        raise CampaignError(f"figures must be a list of figure kinds ({', '.join(FIGURES)})")
    for f in figures:
        if f not in FIGURES:
            raise CampaignError(f"figures: unknown kind {f!r} (known: {', '.join(FIGURES)})")
        if f != "ecdf" and not grid:
            raise CampaignError(f"figures: {f!r} plots along a [grid] dimension and this campaign has none")
    camp = Campaign(_name(raw.get("name", path.stem)), str(raw.get("description", "")), robot, base, tuple(controllers),
                    seed, n_samples, chunk, grid, sample, initial, scales, tuple(figures))
    if samples is not None:
        if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
            raise CampaignError(f"--samples must be an integer >= 1 (got {samples!r})")
        if not camp.random:
            raise CampaignError(f"--samples: campaign {camp.name!r} samples nothing (its runs are the grid)")
        camp = replace(camp, samples=samples)
    _check_size(camp, "--samples" if samples is not None else "samples")
    source = {"raw": raw, "samples": camp.samples, "overrides": list(overrides), "base": camp.base}
    camp = replace(camp, source=source)
    _check_inputs(camp)
    return camp


def _preset_last(changes: list) -> list:
    """[set] and --set changes in their order, but ``sensing.preset`` after every other key: the
    preset fills what the scenario does not give when it is parsed, so it is checked once every
    other entry is in (``actuator.resolution`` before or after it gives the same campaign)."""
    return sorted(changes, key=lambda c: c[0] == "sensing.preset")          # stable: --set still wins


def _apply_checked(scen: dict, key: str, value, scales, where: str, robot) -> None:
    try:
        assign(scen, key, value, scales, robot)
        scenario_mod.parse(scen, robot)
    except scenario_mod.ScenarioError as e:
        raise CampaignError(f"{where}: {e}") from None
    except (TypeError, KeyError) as e:
        raise CampaignError(f"{where}: cannot apply {value!r} ({e})") from None


def _name(value) -> str:
    """The campaign's name: it names its figures, so a plain file name."""
    if not isinstance(value, str) or not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]*", value):
        raise CampaignError(f"name must be letters, digits, '_', '.' or '-', starting with a letter or digit "
                            f"(it names the figures; got {value!r})")
    return value


def _scales(scales) -> dict:
    """[scale]: group -> gain names, each a gain of some controller (a typo would scale nothing)."""
    if not isinstance(scales, dict) or not all(isinstance(v, list) and v and all(isinstance(g, str) for g in v)
                                               for v in scales.values()):
        raise CampaignError("[scale] must map group names to non-empty lists of gain names")
    known = scenario_mod.gain_names()
    for group, names in scales.items():
        for g in names:
            if g not in known:
                raise CampaignError(f"scale.{group}: {scenario_mod.unknown(g, f'gains.{g}', known)}")
    return scales


def row_columns(camp: Campaign) -> int:
    """Columns of a row of runs.parquet (execute.run_one): run, sample, controller, the inputs
    (random directions: one per joint), q0 and dq0, the metrics per joint, diverged(_at)."""
    n = camp.n_joints
    directions = sum(camp.initial.get(k) == "random" for k in ("direction", "velocity_direction"))
    return 3 + len(camp.grid) + len(camp.sample) + n * directions + 2 * n + len(metrics.KEYS) * n + 2


def _check_size(camp: Campaign, option: str) -> None:
    """The rows of every run are gathered into one table (runs.parquet): refuse a campaign whose
    table would not fit, before anything is drawn or written."""
    runs = camp.n_runs * len(camp.controllers)
    size = runs * row_columns(camp) * 8
    if size > MAX_TABLE_BYTES:
        raise CampaignError(
            f"{option}: {camp.grid_points} grid point(s) x {camp.samples} sample(s) x {len(camp.controllers)} "
            f"controller(s) = {runs:.3g} runs, a table of {size / 2**30:.3g} GiB, over the limit of "
            f"{MAX_TABLE_BYTES / 2**30:g} GiB (campaign.spec.MAX_TABLE_BYTES); fewer samples or grid points")


def _check_inputs(camp: Campaign) -> None:
    """Before the first run, for every controller: each grid value, each sampled range (both ends
    of a uniform or loguniform, every choice, the draws of a normal) applied on its own to the
    campaign's scenario, then every grid point with sample 0's draws. An error names the key and
    the value. (A condition joining two dimensions, e.g. a - b > 0 with a swept and b drawn, can
    still fail at a later run: that run's error names its inputs.)"""
    first = {k: v for k, v in camp.inputs(0).items() if k.startswith(("d.", "dv."))}     # random directions
    for key, values in camp.grid:
        for v in values:
            _check_run(camp, {**first, key: v}, f"grid.{key} = {v!r}")
    for key, (kind, args) in camp.sample:
        if kind == "normal":
            draws = [camp.inputs(k)[key] for k in range(camp.samples)]
            ends = {min(draws): draws.index(min(draws)), max(draws): draws.index(max(draws))}
            for v, k in ends.items():
                _check_run(camp, {**first, key: v}, f"sample.{key} = {{normal = {list(args)}}} draws {v:.6g} "
                                                    f"(sample {k})")
        else:
            for v in args:
                _check_run(camp, {**first, key: v}, f"sample.{key} = {{{kind} = {list(args)}}} at {v!r}")
    for g in range(camp.grid_points):
        inputs = camp.inputs(g * camp.samples)
        point = ", ".join(f"{k} = {inputs[k]!r}" for k, _ in camp.grid)
        _check_run(camp, inputs, f"grid point {point}, sample 0" if point else "sample 0")


def _check_run(camp: Campaign, inputs: dict, where: str) -> None:
    from ..problem import problem
    try:
        scen = camp.scenario_of(inputs)
        for c in camp.controllers:
            problem(scen, c, 1)
    except (scenario_mod.ScenarioError, CampaignError) as e:
        raise CampaignError(f"{where}: {e}") from None
    except (TypeError, KeyError) as e:
        raise CampaignError(f"{where}: cannot apply it ({type(e).__name__}: {e})") from None
