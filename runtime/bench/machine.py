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
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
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
            "openblas_coretype": os.environ.get("OPENBLAS_CORETYPE")}

