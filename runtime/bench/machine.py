"""The machine a bench run was measured on: CPU, cores, OS and the versions of everything timed."""
from __future__ import annotations

import importlib.metadata
import os
import platform
import subprocess
from pathlib import Path

import casadi as ca
import numpy as np


def version(dist: str) -> str | None:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return None


def _first_line(cmd: list[str]) -> str | None:
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=30).stdout
    except (OSError, subprocess.TimeoutExpired):
        return None
    return out.splitlines()[0].strip() if out else None


def machine() -> dict:
    """CPU, cores, OS and the versions of everything timed."""
    cpu, mhz = platform.processor() or platform.machine(), None
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name") and cpu == (platform.processor() or platform.machine()):
                cpu = line.split(":", 1)[1].strip()
            elif line.startswith("cpu MHz") and mhz is None:      # the first core's clock as the kernel reports it
                mhz = float(line.split(":", 1)[1])
    except (OSError, ValueError):
        pass
    os_name = platform.platform()
    try:
        rel = dict(line.split("=", 1) for line in Path("/etc/os-release").read_text().splitlines() if "=" in line)
        os_name = f"{rel.get('PRETTY_NAME', '').strip(chr(34))} (kernel {platform.release()})"
    except OSError:
        pass
    cc = os.environ.get("CC", "gcc")
    return {"cpu": cpu, "cores": os.cpu_count(), "os": os_name, "python": platform.python_version(),
            "numpy": np.__version__, "casadi": ca.__version__, "sympy": version("sympy"),
            "pinocchio": version("pin"), "cc": _first_line([cc, "--version"]),
            "cxx": _first_line([os.environ.get("CXX", "g++"), "--version"]),
            "openblas_coretype": os.environ.get("OPENBLAS_CORETYPE"), "cpu_mhz": mhz,
            "load_avg": _load()}


def _load() -> list[float] | None:
    """The 1, 5 and 15 minute load averages when the run started (the machine is shared)."""
    try:
        return [float(x) for x in Path("/proc/loadavg").read_text().split()[:3]]
    except (OSError, ValueError):
        return None

