"""The one error boundary of every command (ftsmc, derive-all, settling-time).

Expected failures -- bad values, unknown keys, paths that cannot be written, overflow, memory,
a compiler error, a diverging run -- become ONE line on stderr, ``<prog>: error: <message>``, and
exit code 2; argparse's usage errors too. Anything else is a bug and keeps its traceback.
"""
from __future__ import annotations

import argparse
import sys


class UsageError(Exception):
    """A command-line usage error (raised by :class:`OneLineParser` instead of usage + exit)."""


class OneLineParser(argparse.ArgumentParser):
    """argparse without the multi-line usage dump: errors raise :class:`UsageError`."""

    def error(self, message):  # noqa: D102 - argparse hook
        raise UsageError(message)


def expected() -> tuple[type[BaseException], ...]:
    from .build import BuildError
    from .simulate import SimulationError
    return (UsageError, ValueError, ArithmeticError, OSError, MemoryError, BuildError, SimulationError)


def one_line(exc: BaseException) -> str:
    """The message of ``exc`` on one line: a multi-line message (compiler output) keeps its first
    line and its first line that says "error"."""
    if isinstance(exc, MemoryError):
        return "out of memory (MemoryError); reduce horizon or raise log_every"
    if isinstance(exc, OSError) and exc.filename is not None:
        return f"{exc.filename}: {exc.strerror or type(exc).__name__}"
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    if not lines:
        return type(exc).__name__
    more = next((ln for ln in lines[1:] if "error" in ln.lower()), None)
    return lines[0] + (f" {more}" if more else "")


def guarded(prog: str, fn, *args) -> int:
    """``fn(*args)`` with expected failures turned into one line on stderr and exit code 2."""
    try:
        return int(fn(*args) or 0)
    except expected() as e:
        print(f"{prog}: error: {one_line(e)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted (outputs left as they were)", file=sys.stderr)
        return 130
