"""``ftsmc``: simulate, compare, export firmware and benchmark the generated C."""
from __future__ import annotations

import argparse
import importlib
import sys

# subcommand -> module in ftsmc.runtime providing register(subparsers) and run(args)
_COMMANDS = {
    "simulate": "experiments",
    "compare": "experiments",
    "export": "export",
    "bench": "bench",
}


class CLIError(Exception):
    """A user error: printed as one line, exit code 2."""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="ftsmc", description=__doc__)
    sub = ap.add_subparsers(dest="command", required=True)
    modules = {}
    for name in dict.fromkeys(_COMMANDS.values()):
        try:
            modules[name] = importlib.import_module(f"ftsmc.runtime.{name}")
        except ModuleNotFoundError as e:
            if e.name != f"ftsmc.runtime.{name}":
                raise
            continue
        modules[name].register(sub)
    for cmd, mod in _COMMANDS.items():
        if mod not in modules:
            p = sub.add_parser(cmd, help="(not yet available)")
            p.set_defaults(_not_yet=cmd)
    args = ap.parse_args(argv)
    if getattr(args, "_not_yet", None):
        print(f"ftsmc: error: '{args._not_yet}' is not built yet", file=sys.stderr)
        return 2
    from .build import BuildError
    from .simulate import SimulationError
    try:
        return int(args.run(args) or 0)
    except (CLIError, ValueError, OSError, BuildError, SimulationError) as e:
        print(f"ftsmc {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
