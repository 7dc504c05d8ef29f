"""Compile generated C into shared libraries (cached by content hash) and call it through ctypes.

The cache lives in ``$FTSMC_CACHE`` (default ``~/.cache/ftsmc``); a library is rebuilt whenever
the hash of its sources, flags or compiler changes.
"""
from __future__ import annotations

import ctypes
import hashlib
import json
import os
import shutil
import subprocess
from functools import cache
from importlib import resources
from pathlib import Path

import numpy as np

CFLAGS = ("-std=c99", "-O2", "-fPIC", "-shared")


class BuildError(RuntimeError):
    """No C compiler, or the generated C failed to compile."""


def generated_dir() -> Path:
    return Path(str(resources.files("ftsmc.generated")))


@cache
def manifest() -> dict:
    """generated/manifest.json, the contract between derive/ and runtime/."""
    path = generated_dir() / "manifest.json"
    if not path.exists():
        raise BuildError(f"{path} is missing: run derive-all")
    try:
        return json.loads(path.read_text())
    except (ValueError, UnicodeDecodeError):
        raise BuildError(f"{path} is not valid JSON (corrupt, e.g. an interrupted derive-all): run derive-all") from None


def verified(rel: str, sha256: str) -> bytes:
    """The bytes of generated/``rel``, refused in one line when they do not match the manifest."""
    path = generated_dir() / rel
    if not path.is_file():
        raise BuildError(f"{path} is missing (listed in manifest.json): run derive-all")
    data = path.read_bytes()
    if hashlib.sha256(data).hexdigest() != sha256:
        raise BuildError(f"{path} does not match its sha256 in manifest.json (stale or corrupt): run derive-all")
    return data


def verified_source(files: dict, key: str) -> str:
    """C source (``key="c"``) or header (``"h"``) of one precision's manifest ``files`` entry, verified."""
    return verified(files[key], files["sha256"][key]).decode()


def check_sources(entry: dict, precision: str = "double") -> list[Path]:
    """Verify a function's C and header against the manifest; returns [C path]."""
    files = entry["files"][precision]
    verified_source(files, "c"), verified_source(files, "h")
    return [generated_dir() / files["c"]]


def function_entry(name: str) -> dict:
    funcs = manifest()["functions"]
    if name not in funcs:
        raise ValueError(f"function {name!r} is not in generated/manifest.json (run derive-all?)")
    return funcs[name]


@cache
def load_function(name: str):
    """The serialized CasADi Function beside a generated function's C (once per process)."""
    import casadi as ca
    f = function_entry(name)["files"]["casadi"]
    verified(f["path"], f["sha256"])
    return ca.Function.load(str(generated_dir() / f["path"]))


def compiler() -> str:
    cc = os.environ.get("CC", "gcc")
    if shutil.which(cc) is None:
        raise BuildError(f"no C compiler found (looked for {cc!r}; set CC or install gcc)")
    return cc


def cache_dir() -> Path:
    return Path(os.environ.get("FTSMC_CACHE", Path.home() / ".cache" / "ftsmc"))


def build_shared(sources: list[Path], include_dirs: list[Path] = (), extra_flags: tuple = (),
                 tag: str = "lib") -> Path:
    """Compile ``sources`` into one shared library, reusing a cached build with the same hash."""
    cc = compiler()
    flags = list(CFLAGS) + list(extra_flags) + [f"-I{d}" for d in include_dirs]
    h = hashlib.sha256(json.dumps([cc, flags]).encode())
    for src in sorted(sources):
        h.update(src.name.encode() + Path(src).read_bytes())
    for d in include_dirs:
        for hdr in sorted(Path(d).glob("*.h")):
            h.update(hdr.name.encode() + hdr.read_bytes())
    out = cache_dir() / f"{tag}-{h.hexdigest()[:16]}.so"
    if out.exists():
        return out
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(f".{os.getpid()}.tmp")
    proc = subprocess.run([cc, *flags, *map(str, sources), "-o", str(tmp), "-lm"],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(f"compiling {tag} failed:\n{proc.stderr.strip()}")
    tmp.replace(out)
    return out


def open_shared(sources: list[Path], include_dirs: list[Path] = (), extra_flags: tuple = (),
                tag: str = "lib") -> ctypes.CDLL:
    """:func:`build_shared` and load it; a cached library that fails to load (truncated, from
    another machine) is removed and rebuilt once."""
    path = build_shared(sources, include_dirs, extra_flags, tag)
    try:
        return ctypes.CDLL(str(path))
    except OSError:
        path.unlink(missing_ok=True)
        return ctypes.CDLL(str(build_shared(sources, include_dirs, extra_flags, tag)))


class CFunction:
    """A generated function called through ctypes: inputs and outputs as NumPy arrays."""

    def __init__(self, name: str, precision: str = "double"):
        entry = function_entry(name)
        files = entry["files"][precision]
        self.name, self.symbol, self.entry = name, files["symbol"], entry
        self.ctype = ctypes.c_double if precision == "double" else ctypes.c_float
        self.dtype = np.float64 if precision == "double" else np.float32
        lib = open_shared(check_sources(entry, precision), tag=self.symbol)
        self._f = getattr(lib, self.symbol)
        ptr = ctypes.POINTER(self.ctype)
        self._f.argtypes = [ctypes.POINTER(ptr), ctypes.POINTER(ptr), ctypes.POINTER(ctypes.c_int), ptr,
                            ctypes.c_int]
        self._f.restype = ctypes.c_int
        w = entry["work"]
        self._iw = (ctypes.c_int * max(1, w["sz_iw"]))()
        self._w = (self.ctype * max(1, w["sz_w"]))()
        self._arg = (ptr * max(1, w["sz_arg"]))()
        self._res = (ptr * max(1, w["sz_res"]))()
        self.in_shapes = [tuple(p["shape"]) for p in entry["inputs"]]
        self.out_shapes = [tuple(p["shape"]) for p in entry["outputs"]]

    def __call__(self, *inputs) -> list[np.ndarray]:
        if len(inputs) != len(self.in_shapes):
            raise ValueError(f"{self.name} takes {len(self.in_shapes)} inputs (got {len(inputs)})")
        keep = []
        for i, (x, shape) in enumerate(zip(inputs, self.in_shapes)):
            a = np.ascontiguousarray(np.asarray(x, dtype=self.dtype).reshape(-1, order="F"))
            if a.size != shape[0] * shape[1]:
                raise ValueError(f"{self.name}: input {self.entry['inputs'][i]['name']} needs "
                                 f"{shape[0] * shape[1]} values (got {a.size})")
            keep.append(a)
            self._arg[i] = a.ctypes.data_as(ctypes.POINTER(self.ctype))
        outs = [np.zeros(s[0] * s[1], dtype=self.dtype) for s in self.out_shapes]
        for i, o in enumerate(outs):
            self._res[i] = o.ctypes.data_as(ctypes.POINTER(self.ctype))
        if self._f(self._arg, self._res, self._iw, self._w, 0) != 0:
            raise RuntimeError(f"{self.name} returned an error")
        return [o.reshape(s, order="F") for o, s in zip(outs, self.out_shapes)]
