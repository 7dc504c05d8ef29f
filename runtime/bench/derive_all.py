"""Group 4 of ``ftsmc bench``: ``derive-all`` wall time (a subprocess into a temporary folder)
and the size of the generated C."""
from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

from .harness import Modes, say, stats

DERIVE_ARMS = (2, 3, 4, 6)          # derive-all --arm N:dm timings


def derive_cmd() -> list[str]:
    exe = Path(sys.executable).with_name("derive-all")
    if exe.exists():
        return [str(exe)]
    return [sys.executable, "-c", "import sys; from ftsmc.derive.cli import main; sys.exit(main())"]


def code_size(folder: Path) -> dict:
    cs = sorted(Path(folder).rglob("*.c"))
    fwd = [c for c in cs if c.name.endswith("_dynamics_forward.c")]
    return {"files": len(cs), "lines": sum(c.read_bytes().count(b"\n") for c in cs),
            "bytes": sum(c.stat().st_size for c in cs),
            "forward_lines": sum(c.read_bytes().count(b"\n") for c in fwd),
            "forward_bytes": sum(c.stat().st_size for c in fwd)}


def bench_derive(modes: Modes, work: Path) -> tuple[dict, dict, dict]:
    """derive_s, code_size and the output folders (the last run of each) for the later groups."""
    times, sizes, folders = {}, {}, {}
    configs = [("default", [])] + [(f"n{n}", ["--arm", f"{n}:dm"]) for n in DERIVE_ARMS]
    for key, extra in configs:
        samples = []
        for rep in range(modes.derive_repeats):
            out = work / f"derive-{key}-{rep}"
            t0 = time.perf_counter()
            proc = subprocess.run(derive_cmd() + extra + ["--out", str(out), "--quiet"], capture_output=True, text=True)
            samples.append(time.perf_counter() - t0)
            if proc.returncode != 0:
                raise RuntimeError(f"derive-all {' '.join(extra)} failed: {proc.stderr.strip()[-500:]}")
        times[key] = stats(samples)
        sizes[key] = code_size(out)
        for model_dir in out.iterdir():
            if model_dir.is_dir():
                folders.setdefault(model_dir.name, out)
        say(f"derive-all {key}: {times[key]['median']:.2f} s, {sizes[key]['lines']} lines of C")
    return times, sizes, folders

