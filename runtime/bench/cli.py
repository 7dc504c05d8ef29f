"""``ftsmc bench`` on the command line: run every group, write BENCHMARKS.md, print the goals
(or every figure as JSON)."""
from __future__ import annotations

import importlib
import tempfile
import time
from pathlib import Path

from .. import files, robot as robot_mod
from .. import scenario as scenario_mod
from ..build import compiler, generated_dir, manifest, verified
from . import iiwa
from .campaign import bench_campaign
from .onboard import bench_onboard
from .derive_all import bench_derive
from .derivatives import bench_derivatives
from .growth import bench_growth
from .knee import bench_knee
from .forward import bench_forward
from .harness import Modes, Skip, not_measured, say
from .loop import bench_compare, bench_loop
from .machine import machine
from .report import goals, markdown, old_firmware_section
from .robots import bench_robots
from .steps import CTRL_MODEL, bench_steps

DESCRIPTION = "``ftsmc bench``: the generated C against its peers, recorded in BENCHMARKS.md (issue #6)."


def bench_firmware(modes: Modes, enabled: bool) -> tuple[dict, str | None]:
    """(figures or {"not_measured": reason}, Markdown section or None)."""
    if not enabled:
        return not_measured("disabled (--no-firmware)"), None
    try:
        fw = importlib.import_module("ftsmc.runtime.bench.firmware")
    except ModuleNotFoundError as e:
        return not_measured(f"ftsmc.runtime.bench.firmware is not available ({e.name})"), None
    try:
        kwargs = {} if modes.firmware_samples is None else {"samples": modes.firmware_samples}
        fig = fw.firmware_figures(progress=say, **kwargs)
        section = fw.markdown(fig) if hasattr(fw, "markdown") else None
    except Exception as e:          # a missing toolchain or a failing build: recorded, never fatal
        return not_measured(str(e).splitlines()[0] if str(e) else type(e).__name__), None
    return fig, section


def bench_iiwa(res: dict, work: Path) -> list:
    """[the iiwa's folder made in ``work``] for the robot groups, or [] with the reason in
    ``res["iiwa"]`` (pybullet not installed, ftsmc new failed)."""
    try:
        folder = iiwa.make_folder(work)
    except Skip as e:
        res["iiwa"] = not_measured(str(e))
        say(f"iiwa: {e}")
        return []
    res["iiwa"] = {"urdf": iiwa.URDF, "folder": "made by ftsmc new --no-tune in the bench's temporary folder"}
    return [str(folder)]


def check_generated() -> int:
    """Every file of generated/ that the manifest hashes, checked against its sha256 before the
    first compile (a stale or edited file is named in one line, not timed); returns how many."""
    def walk(node):                 # {"path", "sha256"}, {"c", "h", "sha256": {"c", "h"}}, {"urdf", "urdf_sha256"}
        if isinstance(node, dict):
            sha = node.get("sha256")
            if isinstance(sha, str) and isinstance(node.get("path"), str):
                yield node["path"], sha
            elif isinstance(sha, dict):
                yield from ((node[k], v) for k, v in sha.items() if isinstance(node.get(k), str))
            yield from ((node[k[:-7]], v) for k, v in node.items()
                        if k.endswith("_sha256") and isinstance(v, str) and isinstance(node.get(k[:-7]), str))
            for v in node.values():
                yield from walk(v)
        elif isinstance(node, list):
            for v in node:
                yield from walk(v)
    checked = 0
    for rel, sha in walk(manifest()):
        verified(rel, sha)
        checked += 1
    return checked


def run_all(quick: bool = False, pinocchio: str = "auto", firmware: bool = True, scenario=None,
            overrides=(), robots=()) -> tuple[dict, str | None]:
    """Every figure (the ``--json`` document) and the firmware Markdown section, if measured.
    ``scenario``/``overrides`` change the scenario of the controller-step and closed-loop groups;
    ``robots`` (folders made by ftsmc new) join the shipped ones in the robot groups."""
    t0 = time.perf_counter()
    modes = Modes(quick)
    compiler()
    check_generated()
    scen = scenario_mod.load(scenario, overrides)
    res = {"quick": quick, "machine": machine()}
    with tempfile.TemporaryDirectory(prefix="ftsmc-bench-") as tmp:
        work = Path(tmp)
        res["derive_s"], res["code_size"], folders = bench_derive(modes, work)
        folders[CTRL_MODEL] = generated_dir()                 # n = 2: the committed generated code
        res["fd_ns"], res["fd_check"], res["fd_ops"], res["notes"] = bench_forward(modes, folders, pinocchio, work)
        measured_robots = list(robots) + bench_iiwa(res, work)
        rob = bench_robots(modes, pinocchio, work, measured_robots)
        res.update(bench_derivatives(modes, pinocchio, work, measured_robots), growth=bench_growth(modes, pinocchio, work))
        from .operations import bench_operations      # lazily: `python -m` of that module imports this one
        res["ops"] = bench_operations(measured_robots)
        res["fd_ns"].update(rob["fd_ns"])
        res["derive_s"].update(rob["derive_s"])
        res["id_ns"], res["robot_check"], res["robot_ops"] = rob["id_ns"], rob["robot_check"], rob["robot_ops"]
        res["knee"] = bench_knee(modes, res, res["growth"].pop("functions", {}), work)
    res["step_ns"] = bench_steps(modes, scen)
    res["loop_s"], res["loop_check"] = bench_loop(modes, scen)
    res["compare_s"] = bench_compare(modes, scen)
    res["campaign"] = bench_campaign(modes)
    with tempfile.TemporaryDirectory(prefix="ftsmc-bench-new-") as tmp:
        res["onboard"] = bench_onboard(modes, Path(tmp))
    res["firmware"], fw_section = bench_firmware(modes, firmware)
    res["load_end"], res["wall_s"] = machine()["load_avg"], time.perf_counter() - t0
    res["goals"] = goals(res)
    return res, fw_section


def register(subparsers) -> None:
    p = subparsers.add_parser("bench", help="benchmarks against peers, written into BENCHMARKS.md",
                              description=DESCRIPTION)
    p.add_argument("--quick", action="store_true",
                   help="fewer repeats; Python loops shortened to 500 samples and extrapolated")
    p.add_argument("--json", action="store_true", help="print every figure as JSON on stdout")
    p.add_argument("--md", type=Path, default=Path("BENCHMARKS.md"), help="Markdown file to (re)write")
    p.add_argument("--no-md", action="store_true", help="do not write the Markdown file")
    p.add_argument("--force", action="store_true",
                   help="overwrite a --md file that ftsmc bench did not write (one without its header)")
    p.add_argument("--pinocchio", choices=("auto", "cxx", "python", "off"), default="auto",
                   help="Pinocchio contender: C++ harness (auto falls back to the Python binding), Python, off")
    p.add_argument("--no-firmware", action="store_true", help="skip the firmware figures")
    p.add_argument("--robot", action="append", default=[], metavar="DIR",
                   help="also measure this robot folder (made by ftsmc new) in the robot groups (repeatable)")
    p.add_argument("--scenario", type=Path, default=None,
                   help="TOML file merged over the default (SPEC §5) for the step and closed-loop groups")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override one scenario field, e.g. --set gains.kap1=10 (repeatable)")
    p.set_defaults(run=run)


OWN_HEADER = "# Benchmarks\n\nWritten by `ftsmc bench`"      # how report.markdown begins


def check_md(path: Path, force: bool) -> None:
    """--md before anything is measured: a file path in an existing folder, and a file that exists
    only if ftsmc bench wrote it (it starts with OWN_HEADER) unless ``force`` (the README's file rules)."""
    if str(path).strip() in ("", "."):
        raise files.OutputError("--md must name a file (got an empty path)")
    if path.is_dir():
        raise files.OutputError(f"--md {path} is a folder; name a file in it, e.g. {path / 'BENCHMARKS.md'}")
    if not path.absolute().parent.is_dir():
        raise files.OutputError(f"--md {path}: the folder {path.absolute().parent} does not exist")
    files.check_writable(path.absolute().parent, "--md")
    if path.exists() and not force:
        try:
            ours = path.read_text().startswith(OWN_HEADER)
        except (OSError, UnicodeDecodeError):
            ours = False
        if not ours:
            raise files.OutputError(f"--md {path} exists and was not written by ftsmc bench (it does not start with "
                                    "its '# Benchmarks ... Written by `ftsmc bench`' header); choose another "
                                    "file, --no-md, or --force to overwrite it")


def run(args) -> int:
    if not args.no_md:
        check_md(args.md, args.force)
    for spec in args.robot:                                 # before anything is measured
        robot_mod.load(spec)
    res, fw_section = run_all(args.quick, args.pinocchio, not args.no_firmware, args.scenario, args.set, args.robot)
    if not args.no_md:
        text = markdown(res, fw_section, old_firmware_section(args.md))
        files.write_atomic(args.md, text)
        say(f"wrote {args.md}")
    if args.json:
        print(files.json_text(res), end="")
    else:
        for key, v in res["goals"].items():
            met = "not measured" if v["met"] is None else ("met" if v["met"] else "NOT met")
            val = "-" if v["value"] is None else f"{v['value']:.2f}"
            print(f"{v['what']}: {val} -> {met}")
    return 0
