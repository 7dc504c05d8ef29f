"""``ftsmc``: simulate, compare, export firmware and benchmark the generated C."""
from __future__ import annotations

import importlib
import sys

# subcommand -> module providing register(subparsers) and run(args) (relative to ftsmc.runtime,
# or absolute: a robot's folder is made at the package top, which may use derive/)
_COMMANDS = {
    "new": "ftsmc.folder",
    "tune": "ftsmc.folder",
    "simulate": "experiments",
    "compare": "experiments",
    "export": "export",
    "pil": "pil.cli",
    "bench": "bench",
    "campaign": "campaign.cli",
    "verdicts": "verdicts.collect",
}


def _needed(argv) -> list[str]:
    """The command modules to import: the named command's alone (each imports NumPy, SciPy or
    CasADi parts that take up to two seconds, paid on every call), every one for help or a name
    that is not a command."""
    if argv and argv[0] in _COMMANDS:
        return [_COMMANDS[argv[0]]]
    return list(dict.fromkeys(_COMMANDS.values()))


def main(argv=None) -> int:
    from .errors import OneLineParser, guarded
    ap = OneLineParser(prog="ftsmc", description=__doc__)
    sub = ap.add_subparsers(dest="command", required=True)
    modules, needed = {}, _needed(sys.argv[1:] if argv is None else argv)
    for name in needed:
        full = name if name.startswith("ftsmc.") else f"ftsmc.runtime.{name}"
        try:
            modules[name] = importlib.import_module(full)
        except ModuleNotFoundError as e:
            if e.name != full:
                raise
            continue
        modules[name].register(sub)
    for cmd, mod in _COMMANDS.items():
        if mod in needed and mod not in modules:
            p = sub.add_parser(cmd, help="(not yet available)")
            p.set_defaults(_not_yet=cmd)
    parsed = []                                           # guarded() returns an exit code, not the args
    rc = guarded("ftsmc", lambda: parsed.append(ap.parse_args(argv)))
    if rc:
        return rc
    args = parsed[0]
    if getattr(args, "_not_yet", None):
        print(f"ftsmc: error: '{args._not_yet}' is not built yet", file=sys.stderr)
        return 2
    return guarded(f"ftsmc {args.command}", args.run, args)


if __name__ == "__main__":
    sys.exit(main())
