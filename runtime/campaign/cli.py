"""``ftsmc campaign FILE.toml|NAME --out DIR``: run a campaign, write runs.parquet, a summary and figures."""
from __future__ import annotations

from .. import files
from . import spec


def register(sub) -> None:
    p = sub.add_parser("campaign", help="many closed loops on Dask: runs.parquet, summary, figures (SPEC §10)")
    p.add_argument("campaign", metavar="FILE.toml|NAME",
                   help=f"a campaign file, or a built-in campaign: {', '.join(spec.BUILTIN)}")
    p.add_argument("--out", required=True, help="output folder (rerun into it to resume)")
    p.add_argument("--samples", type=int, default=None, help="random draws per grid point (overrides the file)")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes of the local Dask cluster (default: one per core; 0: serial, no Dask)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="use an existing Dask cluster, e.g. tcp://host:8786 (--workers is then ignored)")
    p.add_argument("--robot", default=None, metavar="DIR|NAME",
                   help="run the campaign on this robot (a folder made by ftsmc new, or ur5, panda) instead of the file's")
    p.add_argument("--controllers", default=None, metavar="ID,ID",
                   help="run these controllers instead of the campaign's (comma-separated)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="change the campaign's scenario, e.g. --set horizon=5 (repeatable)")
    p.add_argument("--force", action="store_true",
                   help="write into a non-empty folder that no campaign wrote (only the campaign's files are replaced)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run)


def run(args) -> int:
    from . import execute, figures, summary as summary_mod
    if args.workers is not None and args.workers < 0:
        raise spec.CampaignError(f"--workers must be >= 0 (got {args.workers})")
    execute.check_workers(args.workers)
    ids = None if args.controllers is None else [c.strip() for c in args.controllers.split(",")]
    camp = spec.load(args.campaign, args.samples, args.set, ids, robot=args.robot)
    if args.workers != 0 or args.scheduler:
        execute.require("distributed")
    execute.require("pandas"), execute.require("pyarrow")
    client = execute.connect(args.scheduler) if args.scheduler else None      # before --out is touched
    try:
        with execute.claim(camp, args.out, args.force) as folder:
            rows = execute.run_in(camp, folder, args.workers, client, progress=not args.quiet)
            summary = summary_mod.summarize(camp, rows)
            folder.write("summary.json", files.json_text(summary))
            text = summary_mod.markdown(camp, summary)
            folder.write("summary.md", text)
            print(text, end="")
            if not args.no_figures:
                paths = figures.draw(camp, rows, folder.folder)
                print(f"{len(paths)} figures in {folder.folder}")
    finally:
        if client is not None:
            client.close()
    return 0
