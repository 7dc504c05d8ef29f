"""``ftsmc verdicts [DIR]``: every claim, recomputed from the committed results, into
DIR/verdicts.json and DIR/verdicts.md (RESULTS.md quotes the latter verbatim).

Sources under DIR (default ``results``): ``compare/`` and ``robots/<robot>/`` (``ftsmc compare``
output: metrics.json and evidence.json; runtime.verdicts.section4) and ``campaigns/<name>/``
(runs.parquet of a built-in campaign; runtime.campaign.claims). Claims are ordered by robot (the
paper's arm first), then source, as the sources are listed.
"""
from __future__ import annotations

import json
from pathlib import Path

from .. import files
from . import section4
from .rules import FOOTER

GENERATOR = "ftsmc verdicts"
ROBOTS = ("arm2pm", "ur5", "panda")          # the paper's arm, then the shipped robots
NAMES = {"arm2pm": "the paper's 2-link arm (arm2pm)", "ur5": "UR5", "panda": "Panda"}


class VerdictsError(ValueError):
    """A results folder is missing or malformed (the message names the path)."""


def _json(path: Path):
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise VerdictsError(f"{path}: missing (run ftsmc compare / ftsmc campaign first)") from None
    except json.JSONDecodeError as e:
        raise VerdictsError(f"{path}: not valid JSON ({e.msg})") from None


def compare_folders(root: Path) -> list[Path]:
    """results/compare and results/robots/<robot>, those that exist."""
    out = [root / "compare"] if (root / "compare").is_dir() else []
    robots = root / "robots"
    return out + (sorted(p for p in robots.iterdir() if p.is_dir()) if robots.is_dir() else [])


def campaign_folders(root: Path) -> list[Path]:
    folder = root / "campaigns"
    return sorted(p for p in folder.iterdir() if p.is_dir()) if folder.is_dir() else []


def compare_claims(folder: Path) -> list[dict]:
    """The claims of one ``ftsmc compare`` output folder, from its metrics.json and evidence.json
    (and the torque limits of its robot's scenario)."""
    table, ev = _json(folder / "metrics.json"), _json(folder / "evidence.json")
    checked_compare(folder, table, ev)
    return section4.claims(table, ev, torque_limits(ev.get("robot")))


def torque_limits(robot: str | None):
    """The torque limits of a robot's shipped scenario (the paper's arm: the default scenario's)."""
    from .. import scenario
    try:
        scen = scenario.load() if robot in (None, "arm2pm") else scenario.load(robot=robot)
    except (ValueError, OSError) as e:
        raise VerdictsError(f"the scenario of robot {robot!r}: {e}") from None
    return scen.tau_max


EVIDENCE_KEYS = {"robot": str, "horizon": (int, float), "h": (int, float), "settle_tol": (int, float),
                 "case": int, "thresholds": list, "runs": dict}


def checked_compare(folder: Path, table, ev) -> None:
    """metrics.json ({controller: {case: metrics}}, the proposed law among them) and evidence.json
    (runtime.verdicts.section4.evidence: its fields, a run of every controller and case) as
    ``ftsmc compare`` writes them."""
    m, e = folder / "metrics.json", folder / "evidence.json"
    if not isinstance(table, dict) or "proposed" not in table or \
            not all(isinstance(pc, dict) and pc and all(isinstance(x, dict) for x in pc.values()) for pc in table.values()):
        raise VerdictsError(f"{m}: not ftsmc compare's metrics ({{controller: {{case: metrics}}}} with proposed)")
    if not isinstance(ev, dict):
        raise VerdictsError(f"{e}: not ftsmc compare's evidence (an object)")
    for key, kind in EVIDENCE_KEYS.items():
        if not isinstance(ev.get(key), kind) or isinstance(ev.get(key), bool):
            raise VerdictsError(f"{e}: {key} missing or not a {getattr(kind, '__name__', 'number')}")
    for c, pc in table.items():
        if not isinstance(ev["runs"].get(c), dict) or set(map(str, ev["runs"][c])) != set(map(str, pc)):
            raise VerdictsError(f"{e}: runs.{c} does not hold the cases of metrics.json's {c}")
    if str(ev["case"]) not in map(str, table["proposed"]):
        raise VerdictsError(f"{e}: case {ev['case']} is not a case of metrics.json")


def campaign_claims(folder: Path) -> list[dict]:
    """The claims of a built-in campaign's committed rows (folder name = campaign name)."""
    from ..campaign import spec, summary
    from ..campaign.execute import require
    if folder.name not in spec.BUILTIN:
        raise VerdictsError(f"{folder}: not a built-in campaign ({', '.join(spec.BUILTIN)})")
    pd = require("pandas")
    require("pyarrow")
    if not (folder / "runs.parquet").is_file():
        raise VerdictsError(f"{folder}/runs.parquet: missing (run ftsmc campaign {folder.name} first)")
    camp = spec.load(folder.name)
    path = folder / "runs.parquet"
    try:
        rows = pd.read_parquet(path)
    except Exception as e:                               # pyarrow raises many kinds on a damaged file
        raise VerdictsError(f"{path}: not a readable Parquet table ({type(e).__name__})") from None
    return summary.summarize(camp, checked_rows(camp, rows, path))["claims"]


def checked_rows(camp, rows, path: Path):
    """A campaign's rows as its claims need them: not empty, one row per (run, controller), every
    controller the campaign's and each of them present (duplicated rows would narrow the intervals,
    a dropped controller would vanish from the verdicts)."""
    for col in ("run", "controller"):
        if col not in rows.columns:
            raise VerdictsError(f"{path}: no column {col!r} (not a campaign's runs; run ftsmc campaign {camp.name})")
    if len(rows) == 0:
        raise VerdictsError(f"{path}: no rows (run ftsmc campaign {camp.name})")
    known = set(camp.controllers)
    strange = sorted(set(map(str, rows.controller)) - known)
    if strange:
        raise VerdictsError(f"{path}: controller {strange[0]!r} is not one of campaign {camp.name}'s "
                            f"({', '.join(camp.controllers)})")
    absent = [c for c in camp.controllers if c not in set(rows.controller)]
    if absent:
        raise VerdictsError(f"{path}: no rows of controller {absent[0]} (campaign {camp.name} runs "
                            f"{', '.join(camp.controllers)})")
    dup = rows.duplicated(["run", "controller"], keep=False)
    if dup.any():
        r = rows[dup].iloc[0]
        raise VerdictsError(f"{path}: run {r['run']} of {r['controller']} appears {int(dup[(rows.run == r['run']) & (rows.controller == r['controller'])].sum())} "
                            "times (each (run, controller) must be one row)")
    return rows


def collect(root: Path) -> list[dict]:
    """Every claim under ``root``, ordered by robot, then source."""
    root = Path(root)
    if not root.is_dir():
        raise VerdictsError(f"{root}: no such results folder")
    claims = [c for f in compare_folders(root) for c in compare_claims(f)]
    claims += [c for f in campaign_folders(root) for c in campaign_claims(f)]
    rank = {r: i for i, r in enumerate(ROBOTS)}
    return sorted(claims, key=lambda c: rank.get(c["robot"], len(rank)))       # stable: sources keep their order


def markdown(claims: list[dict]) -> str:
    """verdicts.md: one sentence per claim, grouped by robot."""
    lines = [f"<!-- written by `{GENERATOR}` from verdicts.json; RESULTS.md quotes it verbatim -->", ""]
    for robot in dict.fromkeys(c["robot"] for c in claims):
        lines += [f"**{NAMES.get(robot, robot)}**", ""]
        for c in (c for c in claims if c["robot"] == robot):
            who = "" if c["claim"].startswith(c["controller"] + ":") else f"{c['controller']}: "
            lines.append(f"- `{c['id']}` ({c['campaign']}) {who}{c['claim']} — **{c['verdict']}**. {c['evidence']}.")
        lines.append("")
    return "\n".join(lines + [FOOTER]) + "\n"


def _owned(path: Path) -> bool:
    """A file this command wrote (or none yet)."""
    if not path.exists():
        return True
    head = path.read_text(errors="replace")[:400]
    return GENERATOR in head


def write(root: Path, force: bool = False) -> list[dict]:
    """Collect, then write ``root``/verdicts.json and verdicts.md (atomically); a file of that name
    this command did not write is refused unless ``force``."""
    root = Path(root)
    claims = collect(root)
    outputs = {root / "verdicts.json": files.json_text({"generator": GENERATOR, "claims": claims}),
               root / "verdicts.md": markdown(claims)}
    for path in outputs:
        if not force and not _owned(path):
            raise VerdictsError(f"{path} was not written by {GENERATOR}; move it away or pass --force")
    for path, text in outputs.items():
        files.write_atomic(path, text)
    return claims


def register(sub) -> None:
    p = sub.add_parser("verdicts", help="every claim from the committed results: DIR/verdicts.json, verdicts.md (SPEC §12)")
    p.add_argument("results", nargs="?", type=Path, default=Path("results"), metavar="DIR",
                   help="the results folder (default: results)")
    p.add_argument("--force", action="store_true", help="overwrite verdicts.json/.md that this command did not write")
    p.set_defaults(run=run)


def run(args) -> int:
    claims = write(args.results, args.force)
    counts = {}
    for c in claims:
        counts[c["verdict"]] = counts.get(c["verdict"], 0) + 1
    print(f"{len(claims)} claims ({', '.join(f'{v} {k}' for k, v in sorted(counts.items()))}) in "
          f"{args.results / 'verdicts.json'} and verdicts.md")
    return 0
