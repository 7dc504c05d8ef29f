"""A robot's folder (SPEC §11), made in this one place: ``ftsmc new`` and ``ftsmc tune``.

``ftsmc new DIR --urdf FILE`` derives the model with every controller into DIR (derive-all's
layout: ``manifest.json`` and ``<name>/`` with the C, ``.casadi`` and the URDF copy), writes
``DIR/scenario.toml`` by SPEC §11's rules (runtime.scenario_rules) and tunes every controller of SPEC
§6 (:mod:`.tuning`, also ``ftsmc tune --robot DIR``). A
hand-set file reference ([reference] samples / waypoints) is copied into DIR, pinned by its sha256. The
folder's marker ``.ftsmc-robot`` records how it was made and which files ftsmc wrote: nothing else
in DIR is ever removed or overwritten. The shipped UR5 and Panda scenarios are made by the same code.
"""
from __future__ import annotations

import hashlib
import json
import sys
import time
from pathlib import Path

MARKER = ".ftsmc-robot"
SCENARIO = "scenario.toml"
TUNING = "tuning"
DEFAULT_TRIALS = 24           # per controller: `ftsmc new` of a 7-joint arm within 5 minutes on 2 cores


class FolderError(ValueError):
    """A folder that is not ours to write, or bad input to new/tune (one line, naming the option)."""


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _check_budget(trials, workers, robust=0) -> None:
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise FolderError(f"--trials must be an integer >= 1 (got {trials!r})")
    if isinstance(robust, bool) or not isinstance(robust, int) or robust < 0:
        raise FolderError(f"--robust must be an integer >= 0 (drawn plants per trial; got {robust!r})")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 0):
        raise FolderError(f"--workers must be >= 0 (got {workers!r})")
    from ftsmc.runtime.campaign import execute
    execute.check_workers(workers)


def read_marker(folder: Path) -> dict | None:
    p = Path(folder) / MARKER
    if not p.is_file():
        return None
    try:
        m = json.loads(p.read_text())
        assert m.get("generator") == "ftsmc new" and isinstance(m.get("files"), dict)
        assert all(isinstance(v, str) for v in m["files"].values())
        assert isinstance(m.get("previous", {}), dict) and isinstance(m.get("journals", []), list)
        return m
    except (ValueError, AssertionError, AttributeError):
        raise FolderError(f"{folder}: {MARKER} is corrupt (not written by ftsmc new); remove it or choose another folder") from None


def _marker_text(marker: dict) -> str:
    if not marker.get("previous"):
        marker.pop("previous", None)
    return json.dumps(marker, indent=1, sort_keys=True) + "\n"


def _write_marker(folder: Path, marker: dict) -> None:
    from ftsmc.runtime import files
    files.write_atomic(folder / MARKER, _marker_text(marker))


def _known(marker: dict, rel: str) -> set:
    """The sha256 ``rel`` may have: the one recorded, and the one before a write a kill interrupted."""
    return {marker["files"].get(rel), marker.get("previous", {}).get(rel)} - {None}


def _check_ours(folder: Path, marker: dict, rel: str) -> None:
    """``rel`` may be written: absent, or unchanged since ftsmc wrote it."""
    path = folder / rel
    if path.exists() and (not path.is_file() or _sha(path.read_bytes()) not in _known(marker, rel)):
        raise FolderError(f"{path} was not written by ftsmc (or was edited since); move your changes to a "
                          "file given with --scenario, or remove it")


def _own(folder: Path, marker: dict, rel: str, data: bytes) -> None:
    """Write ``rel`` (atomically) if it is ours (:func:`_check_ours`), recorded in the marker before
    it is written (a kill in between leaves a file the marker still accepts)."""
    from ftsmc.runtime import files
    _check_ours(folder, marker, rel)
    path = folder / rel
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.is_file():
        marker.setdefault("previous", {})[rel] = _sha(path.read_bytes())
    marker["files"][rel] = _sha(data)
    _write_marker(folder, marker)
    files.write_atomic(path, data)
    marker.get("previous", {}).pop(rel, None)


def scenario_text(robot, marker: dict, tuned: dict[str, dict]) -> str:
    """The folder's scenario: the rules' choices, the hand-set values over them, the tuned gains
    over those (a gain that tuning chose is the tuned one; hand-set gains are where it starts)."""
    from ftsmc.runtime import scenario, scenario_rules
    over = dict(marker.get("overrides") or {})
    choices = scenario_rules.make(robot, over.get("limits", {}).get("tau_max"))
    base = scenario.default_data()
    hand = {"gains": over.pop("gains", {}), "controllers": over.pop("controllers", {})}
    gains = {"gains": {**base["gains"], **hand["gains"]},
             "controllers": {c: {**t, **hand["controllers"].get(c, {})} for c, t in base["controllers"].items()}}
    marks = {"gains": set(hand["gains"]), **{f"controllers.{c}": set(t) for c, t in hand["controllers"].items()}}
    tuned = adopted(tuned)
    for cid, rec in tuned.items():
        key = "gains" if cid == "proposed" else f"controllers.{cid}"
        (gains["gains"] if cid == "proposed" else gains["controllers"].setdefault(cid, {})).update(rec["gains"])
        marks[key] = marks.get(key, set()) - set(rec["gains"])
    notes = {cid: rec["comment"] for cid, rec in tuned.items()}
    return scenario_rules.render(choices, gains, notes, over or None, marks)


def _basis(robot, marker: dict) -> tuple[str, str]:
    """(what tuning results hold for: the model's manifest entry and the scenario before tuning,
    that scenario's text)."""
    text = scenario_text(robot, marker, {})
    return _sha((json.dumps(robot.entry, sort_keys=True) + text).encode()), text


def _old_basis(folder: Path, marker: dict) -> str | None:
    """The basis of the folder as it is (recorded, or recomputed for a folder made before it was)."""
    if "basis" in marker:
        return marker["basis"]
    from ftsmc.runtime import robot as robot_mod
    try:
        return _basis(robot_mod.from_folder(folder, "DIR"), marker)[0]
    except Exception:                                # a model that no longer loads: nothing to keep
        return None


def _check_gains(robot, text: str) -> None:
    """Every controller's gain conditions (e.g. 1 < b < 2) on the folder's scenario ``text``."""
    import tomllib
    from ftsmc.runtime import problem, scenario
    scen = scenario.parse(scenario.anchor(tomllib.loads(text), Path(robot.root)), robot)   # files: the folder's
    for cid in robot.controllers:
        try:
            problem.check_conditions(robot.function(f"{cid}_step"), scen.controller_values(cid))
        except ValueError as e:
            where = "[gains]" if cid == "proposed" else f"[gains] with [controllers.{cid}]"
            raise FolderError(f"--set/--scenario: controller {cid} ({where}): {e}") from None


def _journals(folder: Path, marker: dict) -> set[str]:
    """Tuning journals of ours in the folder (listed; a folder made before they were: tune's names)."""
    from ftsmc.runtime.tune import ALL
    names = marker.get("journals", [f"{TUNING}/{c}.journal" for c in ALL])
    return {rel for rel in names if (folder / rel).is_file()}


def new(folder, urdf, name: str | None = None, tip: str | None = None, lock: dict | None = None,
        overrides: dict | None = None, tune: bool = True, trials: int = DEFAULT_TRIALS, workers: int | None = None,
        scheduler: str | None = None, say=print, robust: int = 0, heldout_horizon: float | None = None) -> Path:
    """Make the robot folder ``folder`` from ``urdf`` (see the module docstring); returns it.
    ``overrides``: hand-set scenario values (TOML data) over the rules' (``limits.tau_max`` also
    stands for a URDF without efforts). The folder is written whole (staged beside it, then
    swapped in); a remake whose model or scenario changed drops the tuning made for the old one."""
    import tempfile
    from ftsmc.derive import cli as derive_cli
    from ftsmc.derive.robots import from_urdf
    from ftsmc.runtime import files, robot as robot_mod, scenario
    _check_budget(trials, workers, robust)
    folder = files.out_dir(folder, "DIR")
    overrides = dict(overrides or {})
    scenario.check_keys(overrides)
    old = read_marker(folder)
    if old is None and folder.is_dir() and any(folder.iterdir()):
        raise FolderError(f"DIR {folder} is not empty and is not a robot folder (no {MARKER}); choose an empty or new folder")
    with files.Lock(folder, "ftsmc new or tune"):
        if old is not None:
            _check_ours(folder, old, SCENARIO)
        files.check_writable(folder, "DIR")
        t0 = time.perf_counter()
        model = from_urdf(urdf, name, tip, lock or {})
        for note in model.info.get("notes", ()):
            say(f"note: {note}")
        say(f"deriving {model.name} ({model.n} joints) with every controller ...")
        rendered = derive_cli.render_all([(model, True)], progress=False, baked=(model.name,))   # + baked dynamics
        keep = (old or {}).get("overrides", {}) if not overrides else overrides    # a remake keeps the hand-set values
        copies = _reference_copy(folder, keep, old) if overrides else _kept_copy(folder, keep)
        marker = {k: v for k, v in (old or {}).items() if k not in ("files", "previous", "journals")}
        marker.update(generator="ftsmc new", files={}, urdf=Path(urdf).name, name=model.name, tip=tip,
                      lock=dict(lock or {}), overrides=keep)
        with tempfile.TemporaryDirectory(prefix="ftsmc-new-") as tmp:       # every check before DIR is touched
            derive_cli.write(rendered, Path(tmp))
            for rel, data in copies.items():
                (Path(tmp) / rel).write_bytes(data)
            robot = robot_mod.from_folder(tmp, "DIR")
            marker["basis"], text = _basis(robot, marker)
            stale = old is not None and _old_basis(folder, old) != marker["basis"]
            tuned = {} if old is None or stale else tuned_records(folder, old)
            text = scenario_text(robot, marker, tuned) if tuned else text
            _check_gains(robot, text)
        ours = [rel for rel in (old or {}).get("files", {}) if rel.startswith(f"{TUNING}/") and (folder / rel).is_file()]
        for rel in ours:
            _check_ours(folder, old, rel)                           # kept or dropped: unedited
        kept = {} if stale else {rel: (folder / rel).read_bytes() for rel in ours}
        dropped = sorted(ours + list(_journals(folder, old))) if stale else []
        stage = files.Staged(folder, MARKER, option="DIR", body=lambda produced: json.loads(_marker_text(marker)))
        stage.owned |= derive_cli._owned(stage.real)              # the old model's files (its manifest's list)
        if stale:
            stage.owned |= set(dropped)                              # the tuning of the old model or scenario
        else:
            marker["journals"] = sorted(_journals(folder, old or {"journals": []}))
        with stage:
            for rel, data in {**rendered, **kept, **copies, SCENARIO: text.encode()}.items():
                stage.write(rel, data)
            marker["files"].update({rel: _sha(d) for rel, d in {**kept, **copies}.items()})
            marker["files"][SCENARIO] = _sha(text.encode())
    if dropped:
        say(f"note: the model or scenario changed: the tuning made for the old one was dropped ({', '.join(dropped)})")
    say(f"wrote {folder}: model {model.name} ({len(rendered)} files), {SCENARIO} by SPEC §11's rules "
        f"({time.perf_counter() - t0:.0f} s)")
    if tune:
        from .tuning import tune_folder
        tune_folder(folder, "all", trials, workers, scheduler, say=say, robust=robust, heldout_horizon=heldout_horizon)
    say(f"run it: ftsmc simulate --robot {folder} --case all --out {folder.name}-run; "
        f"ftsmc compare --robot {folder} --out {folder.name}-compare; "
        f"ftsmc export --robot {folder} --bake --out {folder.name}-fw")
    return folder


def _reference_copy(folder: Path, over: dict, old: dict | None) -> dict[str, bytes]:
    """A hand-set [reference] naming a file: the file's bytes to keep in the folder (``over`` then
    names the copy, relative to the folder, and pins its sha256); ``old``: the folder's marker."""
    from ftsmc.runtime import reference, scenario
    ref = over.get("reference")
    if not scenario.file_reference(ref):
        return {}
    key = next(k for k in reference.FILE_KEYS if k in ref)
    src = Path(str(ref[key]))
    try:
        data = src.read_bytes()
    except OSError as e:
        raise FolderError(f"reference.{key} = {str(src)!r}: cannot be read ({type(e).__name__})") from None
    rel = f"reference-{key}.csv"
    if src.absolute() != (folder / rel).absolute():
        _check_ours(folder, old or {"files": {}}, rel)
    over["reference"] = {**ref, key: rel, "sha256": _sha(data)}
    return {rel: data}


def _kept_copy(folder: Path, over: dict) -> dict[str, bytes]:
    """A remake: the folder's copy of the reference file, as it is (its sha256 is checked when read)."""
    from ftsmc.runtime import reference, scenario
    ref = over.get("reference")
    if not scenario.file_reference(ref):
        return {}
    rel = next(ref[k] for k in reference.FILE_KEYS if k in ref)
    data = (folder / rel).read_bytes() if (folder / rel).is_file() else b""
    if _sha(data) != ref.get("sha256"):
        raise FolderError(f"{folder / rel}: the copy of the reference was edited or removed since ftsmc new made it "
                          "(sha256 differs); remove it and give the file again with --set or --scenario")
    return {rel: data}


def tuned_ids(folder: Path, marker: dict | None = None) -> list[str]:
    return list(tuned_records(folder, marker or read_marker(folder) or {"files": {}}))


def _record(folder: Path, cid: str) -> dict | None:
    return tuned_records(folder, read_marker(folder) or {"files": {}}).get(cid)


RECORD_KEYS = {"gains": dict, "comment": str, "check": dict, "trials": int, "feasible_trials": int}
CHECK_KEYS = ("settling", "peak_ratio", "chatter")


def tuned_records(folder: Path, marker: dict) -> dict[str, dict]:
    """The tuning records ftsmc wrote (listed in the marker, unchanged), each checked; a record
    the marker does not list is not ours and is ignored."""
    from ftsmc.runtime import scenario, tune
    out = {}
    for cid in tune.ALL:
        rel = f"{TUNING}/{cid}.json"
        p = Path(folder) / rel
        if rel not in marker["files"] or not p.is_file():
            continue
        _check_ours(Path(folder), marker, rel)
        bad = f"{p} is not a tuning record of ftsmc tune"
        try:
            rec = json.loads(p.read_text())
        except (ValueError, UnicodeDecodeError):
            raise FolderError(f"{bad} (not JSON); remove it (tune {cid} again)") from None
        why = _record_problem(rec, scenario.gain_names())
        if why:
            raise FolderError(f"{bad} ({why}); remove it (tune {cid} again)")
        out[cid] = rec
    return out


def _record_problem(rec, gains) -> str | None:
    import math
    if not isinstance(rec, dict):
        return f"a JSON {type(rec).__name__}, not an object"
    for key, kind in RECORD_KEYS.items():
        if not isinstance(rec.get(key), kind) or isinstance(rec.get(key), bool):
            return f"{key} missing or not a {kind.__name__}"
    for k, v in rec["gains"].items():
        if k not in gains or isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            return f"gains.{k} = {v!r} is not a finite value of a known gain"
    for key in CHECK_KEYS:
        if isinstance(rec["check"].get(key), bool) or not isinstance(rec["check"].get(key), (int, float)):
            return f"check.{key} missing or not a number"
    for part in ("check", "start"):
        per = (rec.get(part) or {}).get("per_case", [])
        if part in rec and rec[part] is not None and (not isinstance(rec[part], dict) or not isinstance(per, list)
                                                      or not all(isinstance(x, (int, float)) for x in per)):
            return f"{part}.per_case is not a list of numbers"
    return None


def check_not_shipped(robot) -> None:
    """Refuse to write into a robot shipped inside the installed package (the API's Arm.tune)."""
    from ftsmc.runtime.build import robots_dir
    root = Path(robot.root).resolve()
    if root.parent == robots_dir().resolve():
        raise FolderError(f"robot {robot.name} is shipped inside the ftsmc package ({root}): tuning would rewrite "
                          f"it; make a folder of your own with ftsmc.new(DIR, urdf=...) and tune that")


def adopted(tuned: dict[str, dict]) -> dict[str, dict]:
    """The tuning records whose gains the scenario takes: those that passed the held-out check
    (a record made before the check existed has none)."""
    return {c: r for c, r in tuned.items() if r.get("heldout", {}).get("passed", True)}


# --- command line ------------------------------------------------------------------------------
def register(sub) -> None:
    p = sub.add_parser("new", help="make a robot folder from a URDF: model, scenario (SPEC §11), tuned gains")
    p.add_argument("folder", metavar="DIR", help="the robot's folder (new, empty, or one ftsmc new made)")
    p.add_argument("--urdf", required=True, metavar="FILE", help="the robot's URDF")
    p.add_argument("--name", default=None, help="model name (default: the URDF's robot name)")
    p.add_argument("--tip", default=None, metavar="LINK", help="tip link of the chain")
    p.add_argument("--lock", action="append", default=[], metavar="JOINT=VALUE", help="hold a joint fixed (repeatable)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="hand-set scenario values over the rules' (e.g. limits.tau_max=[...]; repeatable)")
    p.add_argument("--scenario", default=None, metavar="FILE", help="hand-set scenario values from a TOML file")
    p.add_argument("--no-tune", action="store_true", help="keep the paper's gains (tune later with ftsmc tune)")
    _tune_args(p)
    p.set_defaults(run=_run_new)
    t = sub.add_parser("tune", help="choose a robot folder's gains by closed loops (SPEC §11, Optuna)")
    t.add_argument("--robot", required=True, metavar="DIR", help="a robot folder made by ftsmc new")
    t.add_argument("--controller", default="all", help="a controller id of SPEC §6, or all (default)")
    t.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="the drive to tune for (SPEC §13): sensing.*, actuator.*, plant.substeps, "
                        "e.g. --set sensing.preset=drive (repeatable)")
    _tune_args(t)
    t.set_defaults(run=_run_tune)


def _tune_args(p) -> None:
    p.add_argument("--trials", type=int, default=DEFAULT_TRIALS, help=f"trials per controller (default {DEFAULT_TRIALS})")
    p.add_argument("--workers", type=int, default=None, help="Dask worker processes (default: one per core; 0: in process)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS", help="an existing Dask cluster, e.g. tcp://host:8786")
    p.add_argument("--robust", type=int, default=0, metavar="N",
                   help="score every trial over the five cases and N drawn plants (worst case; default 0: the cases only)")
    p.add_argument("--heldout-horizon", type=float, default=None, metavar="S",
                   help="length of the held-out check's runs, s (default: the scenario's horizon, at most 6 s)")


def _lock(items) -> dict:
    out = {}
    for item in items:
        joint, sep, val = item.partition("=")
        try:
            value = float(val) if sep and joint else float("x")
        except ValueError:
            raise FolderError(f"--lock must look like JOINT=VALUE with a number (got {item!r})") from None
        if joint in out:
            raise FolderError(f"--lock {joint} is given twice ({out[joint]!r} and {value!r}); give it once")
        out[joint] = value
    return out


def _hand_set(args) -> dict:
    """--scenario FILE and --set KEY=VALUE as TOML data (the hand-set values of the scenario)."""
    from ftsmc.runtime import scenario
    data = scenario.read(args.scenario) if args.scenario else {}
    return scenario.apply_overrides(data, args.set)


def _run_new(args) -> int:
    new(args.folder, args.urdf, args.name, args.tip, _lock(args.lock), _hand_set(args), not args.no_tune, args.trials,
        args.workers, args.scheduler, say=lambda m: print(m, flush=True), robust=args.robust,
        heldout_horizon=args.heldout_horizon)
    return 0


def _run_tune(args) -> int:
    from .tuning import tune_folder
    tune_folder(args.robot, args.controller, args.trials, args.workers, args.scheduler,
                say=lambda m: print(m, file=sys.stderr, flush=True), overrides=args.set, robust=args.robust,
                heldout_horizon=args.heldout_horizon)
    return 0
