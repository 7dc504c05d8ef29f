"""``derive-all``: regenerate generated/ (or check that it is up to date)."""
from __future__ import annotations

import argparse
import multiprocessing
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from functools import partial
from pathlib import Path
from typing import Callable

from . import codegen
from .baked import baked_specs, parameter_values
from .conditions import GainError, check_all, positive
from .controllers import CONTROLLER_IDS, controller
from .functions import controller_specs, dynamics_specs
from .robots import MAX_LINKS, SHIPPED, ModelError, RobotModel, from_urdf, planar_arm, planar_params, shipped

DEFAULT_ARMS = ("2:pm:ctrl", "3:dm")
DEFAULT_ROBOTS = tuple(SHIPPED)         # with every controller
DEFAULT_BAKED = DEFAULT_ROBOTS          # with baked dynamics (URDF parameters folded in)


class UsageError(ValueError):
    pass


def default_models() -> list[tuple[RobotModel, bool]]:
    """(robot, with controllers) of the default set: DEFAULT_ARMS (the paper's 2-link point-mass
    arm with every controller, a 3-link distributed-mass arm) and the shipped URDF robots."""
    return _planar_default() + [m for name in DEFAULT_ROBOTS for m in _shipped_default(name)]


def shipped_folder(name: str) -> Path:
    """The shipped robot's folder in the package (robots/<name>: made by ftsmc new; derive-all
    regenerates its model)."""
    from importlib import resources
    return Path(str(resources.files("ftsmc.robots"))) / name


def _planar_default() -> list[tuple[RobotModel, bool]]:
    return [(planar_arm(n, point_mass=pm), ctrl) for n, pm, ctrl in map(_parse_arm, DEFAULT_ARMS)]


def _shipped_default(name: str) -> list[tuple[RobotModel, bool]]:
    return [(shipped(name), True)]


def default_targets(out: Path | None = None) -> list[tuple[Path, Callable[[], list[tuple[RobotModel, bool]]], set]]:
    """(folder, models, baked) of the default set: the planar arms into generated/ (or ``out``),
    each shipped robot, baked too, into its folder (robots/<name>, or ``out``/robots/<name>).
    ``models`` builds the target's models: each is built where it is rendered (:func:`render_targets`)."""
    targets = [(out or _generated_dir(), _planar_default, set())]
    for name in DEFAULT_ROBOTS:
        targets.append((out / "robots" / name if out else shipped_folder(name), partial(_shipped_default, name),
                        {name} if name in DEFAULT_BAKED else set()))
    return targets


_TARGETS: list = []         # what render_targets' worker processes render (inherited by fork)


def _render_target(i: int, progress: bool) -> tuple[list[str], dict[str, bytes]]:
    _, models, baked = _TARGETS[i]
    built = models()
    return [a.name for a, _ in built], render_all(built, progress=progress, baked=baked)


def render_targets(targets, progress=True) -> list[tuple[Path, list[str], dict[str, bytes]]]:
    """(folder, model names, files) of each target: in parallel processes, one per target up to
    the CPUs this process may use, where fork is available (the default set: about half the time
    on two cores); the files do not depend on where they were rendered."""
    global _TARGETS
    workers = min(len(targets), len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1)
    _TARGETS = targets
    try:
        if workers < 2 or "fork" not in multiprocessing.get_all_start_methods():
            out = [_render_target(i, progress) for i in range(len(targets))]
        else:
            order = sorted(range(len(targets)), key=lambda i: -len(targets[i][2]))   # baked (the largest) first
            with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork")) as pool:
                done = dict(zip(order, pool.map(_render_target, order, [progress] * len(order))))
            out = [done[i] for i in range(len(targets))]
    finally:
        _TARGETS = []
    return [(folder, names, files) for (folder, _, _), (names, files) in zip(targets, out)]


def _generated_dir() -> Path:
    import ftsmc.generated
    return Path(ftsmc.generated.__file__).parent


def _parse_arm(text: str) -> tuple[int, bool, bool]:
    """``N:pm|dm[:ctrl]`` -> (n_links, point_mass, with controllers)."""
    parts = text.split(":")
    if len(parts) not in (2, 3) or parts[1] not in ("pm", "dm") or (len(parts) == 3 and parts[2] != "ctrl"):
        raise UsageError(f"--arm must look like N:pm or N:dm, optionally :ctrl (got {text!r})")
    try:
        n = int(parts[0])
    except ValueError:
        raise UsageError(f"--arm: n_links must be an integer (got {parts[0]!r})") from None
    if n > MAX_LINKS:
        raise UsageError(f"--arm: n_links must be <= {MAX_LINKS} (derive-all.MAX_LINKS; got {n})")
    return n, parts[1] == "pm", len(parts) == 3


def _expand(section: dict) -> dict[str, float]:
    """``m = [..]`` lists of a planar scenario table to ``m1, m2, ...`` names (SPEC §7)."""
    out = {}
    for key, value in section.items():
        if isinstance(value, list):
            out.update({f"{key}{i + 1}": v for i, v in enumerate(value)})
        else:
            out[key] = value
    return out


def validate_scenario(path, arms: list[tuple[int, bool, bool]]) -> None:
    """Refuse to generate for a design whose gains or nominal model violate a condition: the
    scenario file at ``path`` (merged over default.toml) on every planar arm of its size (``arms``:
    (links, point mass, with controllers) as ``--arm`` gives them; not derived, so the arms are
    built once, where they are rendered). Read as TOML data, so that derive-all runs where nothing
    is generated yet."""
    from ftsmc.runtime import scenario
    from ftsmc.runtime import values
    raw = scenario.merge(scenario.default_data(), scenario.read(path)) if path else scenario.default_data()
    scenario.check_keys(raw)
    for sec in ("nominal", "plant"):
        for key, v in raw.get(sec, {}).items():
            if isinstance(v, list):
                values.vector(v, f"{sec}.{key}", len(v), 0.0, strict=key not in ("Fc", "Fv"))
            else:
                values.number(v, f"{sec}.{key}", 0.0)
    nominal, plant = (_expand(raw.get(k, {})) for k in ("nominal", "plant"))
    for n, point_mass, with_ctrl in arms:
        if not with_ctrl or len(raw.get("nominal", {}).get("m", [])) != n:
            continue
        params = planar_params(n, point_mass)
        for cid in CONTROLLER_IDS:
            values = {**nominal, **raw["gains"], **raw.get("controllers", {}).get(cid, {}), "h": raw["h"]}
            check_all(positive(*params), values)
            try:
                check_all(controller(cid).conditions, values)
            except GainError as e:
                raise GainError(f"controller {cid}: {e}") from None
        check_all(positive(*params), plant)


def render_all(arms: list[tuple[RobotModel, bool]], progress=True, baked=()) -> dict[str, bytes]:
    """Every generated file (relative path -> bytes), manifest included; the models named in
    ``baked`` also get their dynamics with the default parameters baked in."""
    jobs = []
    for arm, with_ctrl in arms:
        specs = dynamics_specs(arm)
        for spec in specs + (baked_specs(arm) if arm.name in baked else []):
            block = "baked" if spec.name.startswith(f"{arm.name}_baked_") else "dynamics"
            jobs.append((arm, spec, {"model": arm.name, "block": block, "kind": spec.name.rsplit("_", 1)[1]}))
        if with_ctrl:
            for spec in controller_specs(arm):
                cid = spec.name[len(arm.name) + 1:].rsplit("_", 1)[0]
                jobs.append((arm, spec, {"model": arm.name, "block": cid, "kind": spec.name.rsplit("_", 1)[1],
                                         "controller": cid,
                                         "conditions": [codegen._condition_json(c)
                                                        for c in controller(cid).conditions]}))
    files: dict[str, bytes] = {}
    manifest = {"generator": "ftsmc derive-all", "note": "Generated. Do NOT modify by hand.",
                "versions": codegen.versions(), "models": {}, "functions": {}}
    for arm, with_ctrl in arms:
        manifest["models"][arm.name] = model_json(arm, with_ctrl)
        if arm.name in baked:
            manifest["models"][arm.name]["baked"] = parameter_values(arm)
        files.update(arm.files)
    t0 = time.perf_counter()
    for i, (arm, spec, meta) in enumerate(jobs, 1):
        if progress:
            print(f"[{i:3d}/{len(jobs)}] {spec.name}", file=sys.stderr, flush=True)
        entry, fs = codegen.render_function(spec, arm.name, meta, arm.defaults)
        manifest["functions"][spec.name] = entry
        files.update(fs)
    files["manifest.json"] = codegen.manifest_bytes(manifest)
    if progress:
        print(f"rendered {len(jobs)} functions in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return files


def model_json(arm: RobotModel, with_ctrl: bool) -> dict:
    """The manifest's description of one robot: joints, parameter entries with defaults, chain."""
    return {"n": arm.n, "source": arm.source, "point_mass": arm.point_mass, "joints": list(arm.joints),
            "controllers": list(CONTROLLER_IDS) if with_ctrl else [],
            "arm_params": [s.name for s in arm.params], "friction_params": [s.name for s in arm.friction_params],
            "defaults": {k: arm.defaults[k] for k in sorted(arm.defaults)},
            **{k: v for k, v in arm.info.items() if k not in ("point_mass", "source")},
            **({"urdf_sha256": codegen.sha256(arm.files[arm.info["urdf"]])} if "urdf" in arm.info else {})}


class _UrdfAction(argparse.Action):
    """``--urdf FILE`` starts a robot; ``--name``, ``--tip``, ``--lock``, ``--controllers`` after it apply to it."""

    def __call__(self, parser, ns, value, option=None):
        robots = getattr(ns, "urdf", None) or []
        if self.dest == "urdf":
            robots.append({"path": Path(value), "name": None, "tip": None, "lock": {}, "ctrl": False, "bake": False})
        elif not robots:
            raise UsageError(f"{option} must follow an --urdf FILE it applies to")
        elif self.dest == "lock":
            joint, sep, val = value.partition("=")
            try:
                v = float(val) if sep and joint else float("x")
            except ValueError:
                raise UsageError(f"--lock must look like JOINT=VALUE with a number (got {value!r})") from None
            if joint in robots[-1]["lock"]:
                raise UsageError(f"--lock {joint} is given twice ({robots[-1]['lock'][joint]!r} and {v!r}); give it once")
            robots[-1]["lock"][joint] = v
        elif self.dest == "controllers":
            robots[-1]["ctrl"] = True
        elif self.dest == "bake":
            robots[-1]["bake"] = True
        else:
            robots[-1][self.dest] = value
        ns.urdf = robots


def listed(manifest: dict) -> set[str]:
    """Every file a derive-all manifest says it wrote (relative paths): each function's C, header
    and .casadi, each model's URDF copy, and the manifest itself."""
    out = {"manifest.json"}
    for entry in manifest.get("functions", {}).values():
        for key, f in entry.get("files", {}).items():
            out |= {f["path"]} if key == "casadi" else {f["c"], f["h"]}
    out |= {m["urdf"] for m in manifest.get("models", {}).values() if m.get("urdf")}
    return {p for p in out if isinstance(p, str) and not Path(p).is_absolute() and ".." not in Path(p).parts}


def _owned(out: Path) -> set[str]:
    """Files derive-all wrote into ``out`` before (its manifest's list; nothing without one)."""
    import json
    try:
        return listed(json.loads((out / "manifest.json").read_text()))
    except (OSError, ValueError, AttributeError, TypeError, KeyError):
        return set()


def write(files: dict[str, bytes], out: Path) -> list[str]:
    """Write ``files`` under ``out`` (each atomically, the manifest last) and remove the files the
    previous manifest listed that are no longer generated; returns changed paths. A file derive-all
    did not write is never removed, and never overwritten (one line naming it)."""
    from ftsmc.runtime.files import Outputs
    owned = _owned(out)
    foreign = [rel for rel in sorted(files) if rel not in owned and (out / rel).exists()
               and (out / rel).read_bytes() != files[rel]]
    if foreign:
        raise UsageError(f"--out {out}: {foreign[0]} exists and was not written by derive-all (not in its "
                         "manifest.json); remove it or choose another folder")
    changed = []
    with Outputs() as made:
        for rel, data in sorted(files.items(), key=lambda kv: (kv[0] == "manifest.json", kv[0])):
            path = out / rel
            if not path.exists() or path.read_bytes() != data:
                made.write(path, data)
                changed.append(rel)
        for rel in sorted(owned - set(files)):         # after the new manifest: stale files of ours
            p = out / rel
            if p.is_file():
                p.unlink()
                changed.append(rel)
                if p.parent != out and p.parent.is_dir() and not any(p.parent.iterdir()):
                    p.parent.rmdir()
    return changed


def _is_generated(out: Path) -> bool:
    """``out`` was written by derive-all: its manifest.json says so (the folder's marker)."""
    import json
    try:
        return json.loads((out / "manifest.json").read_text()).get("generator") == "ftsmc derive-all"
    except (OSError, ValueError, AttributeError):
        return False


def stale(files: dict[str, bytes], out: Path) -> list[str]:
    """Paths under ``out`` that differ from or lack in ``files``, then files of ours that are not in
    ``files``: listed by the old manifest, or unlisted files in a model folder (leftovers)."""
    models = sorted({p.split("/")[0] for p in files if "/" in p})
    bad = [rel for rel in sorted(files) if not (out / rel).exists() or (out / rel).read_bytes() != files[rel]]
    extra = _owned(out) | {str(p.relative_to(out)) for m in models if (out / m).is_dir()
                           for p in (out / m).rglob("*") if p.is_file()}
    return bad + sorted(p for p in extra - set(files) if (out / p).exists())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="derive-all", description=__doc__)
    ap.add_argument("--out", default=None,
                    help="output folder (default: the package's generated/, only for the default model set)")
    ap.add_argument("--check", action="store_true", help="regenerate in memory; exit 1 naming each stale file")
    ap.add_argument("--arm", action="append", metavar="N:pm|N:dm[:ctrl]",
                    help=f"arms to generate (repeatable; default {' '.join(DEFAULT_ARMS)}); :ctrl adds every controller")
    ap.add_argument("--urdf", action=_UrdfAction, metavar="FILE", help="a serial arm from a URDF (repeatable)")
    ap.add_argument("--name", action=_UrdfAction, help="model name of the preceding --urdf (default: its robot name)")
    ap.add_argument("--tip", action=_UrdfAction, metavar="LINK", help="tip link of the preceding --urdf's chain")
    ap.add_argument("--lock", action=_UrdfAction, metavar="JOINT=VALUE",
                    help="hold a joint of the preceding --urdf fixed at VALUE (repeatable)")
    ap.add_argument("--controllers", action=_UrdfAction, nargs=0, help="add every controller to the preceding --urdf")
    ap.add_argument("--bake", action=_UrdfAction, nargs=0,
                    help="add the preceding --urdf's dynamics with its URDF parameters baked in (<model>_baked_*)")
    ap.add_argument("--scenario", type=Path, default=None, help="validate this scenario's gains (default: SPEC §5)")
    ap.add_argument("--quiet", action="store_true", help="no progress output")
    from ftsmc.runtime.errors import OneLineParser, guarded
    ap.__class__ = OneLineParser
    return guarded("derive-all", _main, ap, argv)


def _main(ap, argv) -> int:
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    from ftsmc.runtime.files import check_writable, out_dir
    package_dirs = {_generated_dir().resolve()} | {shipped_folder(n).resolve() for n in DEFAULT_ROBOTS}
    package = args.out is None or Path(args.out).resolve() in package_dirs
    if package and not args.check and (args.urdf or args.arm):
        asked = " ".join([f"--arm {a}" for a in args.arm or ()] + [f"--urdf {r['path']}" for r in args.urdf or ()])
        raise UsageError(f"{asked} is not the default model set ({' '.join(DEFAULT_ARMS)} and {', '.join(DEFAULT_ROBOTS)}): "
                         "writing it into the package's generated/ would remove the other models' files; "
                         "pass --out DIR (another folder)")
    out = out_dir(args.out) if args.out is not None else None
    try:
        arms, baked = [], set()
        planar = [_parse_arm(spec) for spec in args.arm or ()]
        for n, pm, ctrl in planar:
            arms.append((planar_arm(n, point_mass=pm), ctrl))
        for r in args.urdf or ():
            arms.append((from_urdf(r["path"], r["name"], r["tip"], r["lock"]), r["ctrl"]))
            baked |= {arms[-1][0].name} if r["bake"] else set()
        if arms:
            targets, names = [(out or _generated_dir(), lambda: arms, baked)], [a.name for a, _ in arms]
        else:
            targets, names = default_targets(out), []
            planar = [_parse_arm(spec) for spec in DEFAULT_ARMS]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise UsageError(f"model name {dup[0]} is given twice (use --name)")
        validate_scenario(args.scenario, planar)
        for arm, _ in arms[len(arms) - len(args.urdf or ()):] if not args.quiet else ():   # what --urdf files needed
            for note in arm.info.get("notes", ()):
                print(f"derive-all: note: {arm.name}: {note}", file=sys.stderr)
    except (UsageError, ModelError, GainError, ValueError, KeyError) as e:
        msg = f"missing scenario field {e}" if isinstance(e, KeyError) else str(e)
        print(f"derive-all: error: {msg}", file=sys.stderr)
        return 2
    if not args.check:
        for folder, _, _ in targets:
            if folder.is_dir() and any(folder.iterdir()) and not _is_generated(folder) and \
                    not (folder / ".ftsmc-robot").is_file():
                raise UsageError(f"--out {folder} is not empty and holds no derive-all manifest.json (not written by "
                                 "derive-all); choose an empty or new folder")
            check_writable(folder)
    rendered = render_targets(targets, progress=not args.quiet)
    if args.check:
        bad = [folder / rel for folder, _, files in rendered for rel in stale(files, folder)]
        for path in bad:
            print(f"stale: {path}", file=sys.stderr)
        if bad:
            print(f"derive-all --check: {len(bad)} stale file(s); run derive-all", file=sys.stderr)
            return 1
        print(f"derive-all --check: {sum(len(f) for _, _, f in rendered)} files up to date in "
              f"{', '.join(str(folder) for folder, _, _ in rendered)}")
        return 0
    for folder, models, files in rendered:
        changed = write(files, folder)
        n_fun = sum(1 for p in files if p.endswith(".casadi"))
        n_lines = sum(d.count(b"\n") for p, d in files.items() if p.endswith(".c"))
        print(f"derive-all: {n_fun} functions for {', '.join(models)} "
              f"(double and float C, .casadi, manifest) in {folder}: {len(files)} files, {n_lines} lines of C, "
              f"{len(changed)} changed")
    print(f"derive-all: done in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
