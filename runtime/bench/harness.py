"""Shared pieces of ``ftsmc bench``: run modes, statistics, the C timing harness
(``csrc/bench_harness.c``), Python timing, round-robin sampling, CasADi code generation as
derive-all emits it, and the agreement check every contender passes before it is timed."""
from __future__ import annotations

import ctypes
import re
import sys
import time
from importlib import resources
from pathlib import Path

import casadi as ca
import numpy as np

from ..build import build_shared
from ..ccode import generate

CHECK_TOL = 1e-10                   # max |a - b| / max(1, max |a|) against the reference


class Modes:
    """Repeats and sizes of a full or a --quick run."""

    def __init__(self, quick: bool):
        self.quick = quick
        self.repeats = 5 if quick else 15             # samples per C timing
        self.robot_repeats = 15 if quick else 150     # the robots' C timings: many short samples, so
        self.robot_sample_s = 0.002                   # each contender sees the same spells of a busy machine
        self.sample_s = 0.004 if quick else 0.02      # wall time per C sample
        self.py_repeats = 3 if quick else 7           # samples per Python timing
        self.py_sample_s = 0.02 if quick else 0.1
        self.loop_repeats = 2 if quick else 3
        self.py_loop_steps = 500 if quick else None   # None: the whole horizon
        self.compare_repeats = 1 if quick else 3
        self.derive_repeats = 1 if quick else 3
        self.firmware_samples = 5 if quick else None   # None: firmware_bench's default


def say(msg: str) -> None:
    print(f"[bench] {msg}", file=sys.stderr, flush=True)


def stats(samples) -> dict:
    """Median and min–max of a list of samples."""
    a = np.asarray(samples, float)
    return {"median": float(np.median(a)), "min": float(a.min()), "max": float(a.max()), "n": int(a.size)}


def not_measured(reason: str) -> dict:
    return {"not_measured": reason}


def measured(fig) -> bool:
    return isinstance(fig, dict) and "median" in fig



def csrc() -> Path:
    return Path(str(resources.files("ftsmc.runtime") / "csrc"))


class TimedC:
    """A CasADi-generated C function compiled with ``csrc/bench_harness.c``."""

    def __init__(self, c_file: Path, symbol: str, out_sizes: list[int], precision: str = "double"):
        c_file = Path(c_file)
        self.symbol, self.out_sizes = symbol, list(out_sizes)
        self.dtype = np.float64 if precision == "double" else np.float32
        self.ctype = ctypes.c_double if precision == "double" else ctypes.c_float
        so = build_shared([csrc() / "bench_harness.c", c_file], [c_file.parent],
                          (f"-DFN={symbol}", f'-DFN_H="{symbol}.h"'), tag=f"bench-{symbol}")
        self._lib = ctypes.CDLL(str(so))
        pp = ctypes.POINTER(ctypes.POINTER(self.ctype))
        self._lib.bench_call.argtypes = [pp, pp]
        self._lib.bench_time.argtypes = [pp, pp, ctypes.c_long, ctypes.c_int, ctypes.POINTER(ctypes.c_double)]
        self._keep = []

    def _ptrs(self, inputs):
        ptr = ctypes.POINTER(self.ctype)
        ins = [np.ascontiguousarray(np.asarray(x, self.dtype).ravel()) for x in inputs]
        ins = [a if a.size else np.zeros(1, self.dtype) for a in ins]
        outs = [np.zeros(max(1, k), self.dtype) for k in self.out_sizes]
        arg = (ptr * len(ins))(*[a.ctypes.data_as(ptr) for a in ins])
        res = (ptr * len(outs))(*[o.ctypes.data_as(ptr) for o in outs])
        self._keep = [ins, outs, arg, res]
        return arg, res, outs

    def __call__(self, *inputs) -> list[np.ndarray]:
        arg, res, outs = self._ptrs(inputs)
        if self._lib.bench_call(arg, res):
            raise RuntimeError(f"{self.symbol} returned an error")
        return [o[:k].astype(float) for o, k in zip(outs, self.out_sizes)]

    def sampler(self, inputs, sample_s: float) -> "Sampler":
        """One sample = ``n_calls`` calls in C (about ``sample_s`` of wall time), ns per call."""
        arg, res, _ = self._ptrs(inputs)
        keep = self._keep
        ns = (ctypes.c_double * 1)()
        self._lib.bench_time(arg, res, 2000, 1, ns)                  # warm-up and calibration
        n_calls = max(1000, int(sample_s * 1e9 / max(ns[0], 0.1)))

        def one() -> float:
            keep  # the input and output arrays live as long as the sampler
            self._lib.bench_time(arg, res, n_calls, 1, ns)
            return ns[0]
        return Sampler(one, n_calls)


class Sampler:
    """A timing sample source: ``one()`` returns ns per call over ``n_calls`` calls."""

    def __init__(self, one, n_calls: int):
        self.one, self.n_calls = one, n_calls


def python_sampler(fn, args, sample_s: float) -> Sampler:
    """A Python callable timed by ``time.perf_counter_ns`` around a loop of calls."""
    fn(*args)
    t0, k = time.perf_counter(), 0
    while time.perf_counter() - t0 < sample_s / 4 or k < 3:
        fn(*args)
        k += 1
    n_calls = max(3, 4 * k)

    def one() -> float:
        t0 = time.perf_counter_ns()
        for _ in range(n_calls):
            fn(*args)
        return (time.perf_counter_ns() - t0) / n_calls
    return Sampler(one, n_calls)


def interleaved(samplers: dict, repeats: int) -> dict:
    """Round-robin samples (one of each per round), so a slow spell of the shared machine hits
    every contender alike; returns name -> statistics."""
    got = {k: [] for k in samplers}
    for _ in range(repeats):
        for k, smp in samplers.items():
            got[k].append(smp.one())
    return {k: {**stats(v), "calls_per_sample": samplers[k].n_calls} for k, v in got.items()}


def codegen_c(f: ca.Function, folder: Path) -> Path:
    """Double C and header of ``f`` as derive-all emits them (:func:`~ftsmc.runtime.ccode.generate`),
    so every CasADi contender gets the same C as ours."""
    folder.mkdir(parents=True, exist_ok=True)
    c, h = generate(f, "double", "")
    (folder / (f.name() + ".h")).write_text(h)
    (folder / (f.name() + ".c")).write_text(c)
    return folder / (f.name() + ".c")


def trig_calls(c_file: Path) -> int:
    """sin and cos calls in a generated C file (gcc merges a sin and cos of one argument into sincos)."""
    return len(re.findall(r"(?<![\w.])(?:sin|cos)\(", Path(c_file).read_text()))



def timed(fn, *args):
    """(wall seconds, result) of one call."""
    t0 = time.perf_counter()
    out = fn(*args)
    return time.perf_counter() - t0, out


class Skip(Exception):
    """A contender that cannot be measured here (the message says why)."""


def max_rel_err(ref, other, cases) -> float:
    """max |a - b| / max(1, max |a|) over ``cases`` (argument lists) of two callables.

    Not finite (inf) as soon as either side gives a non-finite value or the two disagree in
    size: NaN is a failure, never a pass (``max(0.0, nan)`` is 0.0, so it is checked first)."""
    err = 0.0
    for args in cases:
        a, b = np.ravel(ref(*args)).astype(float), np.ravel(other(*args)).astype(float)
        if a.shape != b.shape or not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
            return float("inf")
        err = max(err, float(np.max(np.abs(a - b), initial=0.0) / max(1.0, float(np.max(np.abs(a), initial=0.0)))))
    return err
