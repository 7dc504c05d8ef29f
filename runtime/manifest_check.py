"""What a derive-all manifest must hold before the runtime uses it: each model's size, joints,
parameter names and physically consistent finite defaults, each function's files. A hand-edited or
damaged manifest is one line ("manifest.json is corrupt (...): run derive-all"), never a KeyError
later, and never a silently non-physical arm: every command reads the model through this check.
"""
from __future__ import annotations

import math

import numpy as np

PRECISIONS = ("double", "float")
TOL = 1e-12                    # relative, on the eigenvalues of a body's inertia about its centre of mass


class ManifestError(ValueError):
    """A manifest that derive-all did not write as it is (the message names the entry)."""


def check(path, manifest: dict) -> None:
    """Refuse ``manifest`` (read from ``path``) unless every model and function entry is whole."""
    def bad(what: str) -> ManifestError:
        return ManifestError(f"{path} is corrupt ({what}): run derive-all")
    for name, m in manifest["models"].items():
        why = _model(m)
        if why:
            raise bad(f"model {name}: {why}")
    for name, f in manifest["functions"].items():
        why = _function(f)
        if why:
            raise bad(f"function {name}: {why}")


def _strings(v, n: int | None = None) -> bool:
    return isinstance(v, list) and all(isinstance(x, str) for x in v) and (n is None or len(v) == n)


def _number(v) -> bool:
    return not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v)


def _model(m) -> str | None:
    if not isinstance(m, dict):
        return "not an object"
    n = m.get("n")
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        return f"n = {n!r} is not an integer >= 1"
    if not _strings(m.get("joints"), n):
        return f"joints is not a list of {n} names"
    for key in ("arm_params", "friction_params", "controllers"):
        if not _strings(m.get(key)):
            return f"{key} is not a list of names"
    if m.get("source") != "urdf":
        return None
    d = m.get("defaults")
    if not isinstance(d, dict):
        return "defaults is not an object"
    for e in m["arm_params"] + m["friction_params"]:
        if e not in d:
            return f"defaults has no {e}"
        if not _number(d[e]):
            return f"defaults.{e} = {d[e]!r} is not a finite number"
    for e in m["friction_params"]:
        if d[e] < 0 or (e == "vs" and d[e] <= 0):
            return f"defaults.{e} = {d[e]!r} must be {'> 0' if e == 'vs' else '>= 0'}"
    if "g" in d and not d["g"] > 0:
        return f"defaults.g = {d['g']!r} must be > 0"
    bodies = dict.fromkeys(e.rsplit(".", 1)[0] for e in m["arm_params"] if "." in e)
    for b in bodies:
        why = body_problem({k: d.get(f"{b}.{k}") for k in ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")})
        if why:
            return f"body {b}: {why}"
    return None


def body_problem(v: dict) -> str | None:
    """Why one body's 10 inertial entries (about the joint frame, SPEC §8) are not a rigid body's:
    mass >= 0, inertia about the centre of mass positive semi-definite with the triangle inequality,
    and nothing but zeros for a massless body."""
    if any(x is None for x in v.values()):
        return "inertial entries missing"
    m, c1 = v["m"], np.array([v["mcx"], v["mcy"], v["mcz"]])
    I = np.array([[v["Ixx"], v["Ixy"], v["Ixz"]], [v["Ixy"], v["Iyy"], v["Iyz"]], [v["Ixz"], v["Iyz"], v["Izz"]]])
    scale = max(1.0, float(np.abs(I).max()), float(np.abs(c1).max()))
    if m < 0:
        return f"mass {m!r} < 0"
    if m == 0:
        return None if not (np.abs(I).max() > TOL * scale or np.abs(c1).max() > TOL * scale) else \
            "a massless body with a first moment or inertia"
    c = c1 / m
    Ic = I - m * (c @ c * np.eye(3) - np.outer(c, c))
    ev = np.linalg.eigvalsh(Ic)
    tol = TOL * scale * 1e3
    if ev[0] < -tol:
        return f"inertia about the centre of mass is not positive semi-definite (eigenvalues {', '.join(f'{e:.3g}' for e in ev)})"
    if ev[0] + ev[1] < ev[2] - tol:
        return f"principal moments {ev[0]:.3g} + {ev[1]:.3g} < {ev[2]:.3g} (triangle inequality)"
    return None


def _function(f) -> str | None:
    if not isinstance(f, dict) or not isinstance(f.get("files"), dict) or not isinstance(f.get("inputs"), list):
        return "no files or inputs"
    files = f["files"]
    for p in PRECISIONS:
        e = files.get(p)
        if not (isinstance(e, dict) and all(isinstance(e.get(k), str) for k in ("c", "h", "symbol"))
                and isinstance(e.get("sha256"), dict) and all(isinstance(e["sha256"].get(k), str) for k in ("c", "h"))):
            return f"files.{p} is not an entry with c, h, symbol and sha256"
    ca = files.get("casadi")
    if not (isinstance(ca, dict) and isinstance(ca.get("path"), str) and isinstance(ca.get("sha256"), str)):
        return "files.casadi is not an entry with path and sha256"
    for p in f["inputs"]:
        if not (isinstance(p, dict) and isinstance(p.get("name"), str) and isinstance(p.get("shape"), list)):
            return "an input without name or shape"
    return None
