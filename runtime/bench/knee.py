"""Group 10 of ``ftsmc bench`` (issue 26): where the time per operation jumps with code size.

Straight-line generated code runs from the instruction cache while it fits; beyond, every call
refetches it. Points: the baked forward dynamics and derivatives (``dforward``) of the growth
section's random chains (:mod:`.growth`, generated here with derive-all's codegen options and
timed round-robin) and every timed generated function of the URDF robots (sections 5 and 7), each
with its ``.text`` bytes (:func:`.operations.code_size`). The time of the sin/cos calls (timed
alone: ``sincos_ns``) is taken off, so the figure compared is ns per remaining arithmetic
operation. :func:`find_knee` splits the points sorted by ``.text`` where two constant levels
(medians, least squares in log time) fit best; a jump of at least ``KNEE_JUMP`` is reported as the
knee, between the two sizes either side.
"""
from __future__ import annotations

import math
from pathlib import Path

import casadi as ca
import numpy as np

from ..build import BuildError
from .harness import Modes, TimedC, codegen_c, interleaved, measured, not_measured, say
from .operations import code_size, operation_counts

EXTRA_SIZES, QUICK_EXTRA_SIZES = (3, 5, 6), (3,)   # chains added here: sizes between the growth section's
KNEE_JUMP = 1.3                  # the level above / below that counts as a knee
MAX_INSTRUCTIONS = 30000         # chain functions beyond this are not compiled (gcc minutes, no new size range)
QUICK_MAX_INSTRUCTIONS = 5000    # --quick: the pipeline only (gcc takes tens of seconds over the n = 6 and 8 dforward)
SINCOS_N = 16
# (figures key, contender, function kind of section 9)
ROBOT_POINTS = (("fd_ns", "ftsmc", "dynamics_forward"), ("fd_ns", "ftsmc_baked", "baked_forward"),
                ("id_ns", "ftsmc", "dynamics_inverse"), ("dfd_ns", "ftsmc", "dynamics_dforward"),
                ("dfd_ns", "ftsmc_baked", "baked_dforward"), ("did_ns", "ftsmc", "dynamics_dinverse"),
                ("did_ns", "ftsmc_baked", "baked_dinverse"))


def find_knee(sizes, values, jump: float = KNEE_JUMP) -> dict | None:
    """The split of ``values`` (time per operation) sorted by ``sizes`` into two constant levels
    that fits best (least squares of log values, at least two points a side): {"knee": size
    between the two points either side (geometric mean), "below", "above": those sizes, "low",
    "high": the levels (medians), "jump": high / low, "found": jump >= ``jump``}; None with fewer
    than four points."""
    order = np.argsort(sizes)
    s, v = np.asarray(sizes, float)[order], np.log(np.asarray(values, float)[order])
    if s.size < 4:
        return None
    best = None
    for k in range(2, s.size - 1):
        lo, hi = np.median(v[:k]), np.median(v[k:])
        cost = float(np.sum((v[:k] - lo) ** 2) + np.sum((v[k:] - hi) ** 2))
        if best is None or cost < best[0]:
            best = (cost, k, lo, hi)
    _, k, lo, hi = best
    r = math.exp(hi - lo)
    return {"knee": math.sqrt(s[k - 1] * s[k]), "below": float(s[k - 1]), "above": float(s[k]),
            "low": math.exp(lo), "high": math.exp(hi), "jump": r, "found": r >= jump}


def _sincos(work: Path, modes: Modes) -> float:
    """ns per sin/cos pair of one angle (``SINCOS_N`` angles in one generated function)."""
    q = ca.SX.sym("q", SINCOS_N)
    f = ca.Function("knee_sincos", [q], [ca.vertcat(ca.sin(q), ca.cos(q))], ["q"], ["sc"], {"cse": True})
    t = TimedC(codegen_c(f, work / "bench-src" / f.name()), f.name(), [2 * SINCOS_N])
    fig = interleaved({"s": t.sampler([np.linspace(0.1, 1.6, SINCOS_N)], modes.robot_sample_s)}, modes.robot_repeats)
    return fig["s"]["min"] / SINCOS_N


def _point(name: str, counts: dict, text: int, ns: float, t_pair: float, source: str) -> dict:
    ops = counts["arithmetic"] - counts["trig"]
    rest = max(ns - counts["trig"] / 2 * t_pair, 0.0)
    return {"name": name, "source": source, "n_instructions": counts["n_instructions"], "arithmetic": counts["arithmetic"],
            "trig": counts["trig"], "text": text, "ns": ns, "ns_per_op": rest / ops if ops else None}


def chain_points(functions: dict, modes: Modes, work: Path, t_pair: float) -> list[dict]:
    """Points of the chains' baked forward and dforward (``functions``: {n: {kind: Function}})."""
    timed, meta = {}, {}
    rng = np.random.default_rng(26)
    cap = max_instructions(modes)
    for n, fs in sorted(functions.items()):
        for kind, f in fs.items():
            if f.n_instructions() > cap:
                continue
            name = f"knee_chain{n}_{kind}"
            c = codegen_c(_renamed(f, name), work / "bench-src" / name)
            try:
                text = code_size(c)["text"]
            except BuildError as e:
                say(f"knee: {name}: {str(e).splitlines()[0]}")
                continue
            outs = [f.nnz_out(k) for k in range(f.n_out())]
            t = TimedC(c, name, outs)
            x = [rng.uniform(-1, 1, f.nnz_in(k)) for k in range(f.n_in())]
            timed[name] = t.sampler(x, modes.robot_sample_s)
            meta[name] = (operation_counts(f), text, f"random chain n = {n}, baked {kind}")
    say(f"knee: timing {len(timed)} chain functions ...")
    figs = interleaved(timed, modes.robot_repeats) if timed else {}
    return [_point(k, meta[k][0], meta[k][1], figs[k]["min"], t_pair, meta[k][2]) for k in timed]


def max_instructions(modes: Modes) -> int:
    """The largest chain function compiled for the knee in this run."""
    return QUICK_MAX_INSTRUCTIONS if modes.quick else MAX_INSTRUCTIONS


def extra_sizes(modes: Modes) -> tuple:
    """The joint counts of the chains :func:`extra_chains` adds in this run."""
    return QUICK_EXTRA_SIZES if modes.quick else EXTRA_SIZES


def _renamed(f: ca.Function, name: str) -> ca.Function:
    """``f`` under another name (its C symbol), same algorithm."""
    ins = [ca.SX.sym(f.name_in(k), f.sparsity_in(k)) for k in range(f.n_in())]
    return ca.Function(name, ins, f.call(ins), f.name_in(), f.name_out(), {"cse": True})


def robot_points(res: dict, t_pair: float) -> list[dict]:
    """Points of the URDF robots' generated functions timed in sections 5 and 7."""
    out = []
    for robot, funcs in res.get("ops", {}).items():
        if "not_measured" in funcs:
            continue
        for key, contender, kind in ROBOT_POINTS:
            fig, c = res.get(key, {}).get(robot, {}).get(contender), funcs.get(kind, {})
            if measured(fig) and "text" in c.get("code", {}):
                out.append(_point(f"{robot}_{kind}", c, c["code"]["text"], fig["min"], t_pair, f"{robot} {kind}"))
    return out


def extra_chains(modes: Modes, work: Path) -> dict:
    """{n: baked Functions} of random chains of the sizes the growth section skips (3, 5, 6 joints:
    code of 15 to 60 KB, where the L1 instruction cache of 32 KB sits)."""
    from ftsmc.derive.robots import from_urdf
    from .growth import chain_urdf, counts
    rng, out = np.random.default_rng(26), {}
    for n in extra_sizes(modes):
        path = Path(work) / f"knee-chain{n}.urdf"
        path.write_text(chain_urdf(n, rng))
        out[n] = {}
        counts(from_urdf(path), out[n])
    return out


def bench_knee(modes: Modes, res: dict, functions: dict, work: Path) -> dict:
    """``knee``: {"sincos_ns", "points": [...], "knee": find_knee of the points or None,
    "l1i_kb": the L1 instruction cache of this machine (sysfs) or None, "max_instructions": the
    largest chain function compiled, "extra_sizes": :func:`extra_sizes`} or not_measured.
    ``functions``: the growth section's chains, joined by :func:`extra_chains`."""
    try:
        functions = {**functions, **{n: f for n, f in extra_chains(modes, work).items() if n not in functions}}
        t_pair = _sincos(work, modes)
        points = chain_points(functions, modes, work, t_pair) + robot_points(res, t_pair)
    except (BuildError, OSError, RuntimeError) as e:
        return not_measured(str(e).splitlines()[0])
    pts = [p for p in points if p["ns_per_op"]]
    knee = find_knee([p["text"] / 1024 for p in pts], [p["ns_per_op"] for p in pts])
    return {"sincos_ns": t_pair, "points": sorted(points, key=lambda p: p["text"]), "knee": knee, "l1i_kb": l1i_kb(),
            "max_instructions": max_instructions(modes), "extra_sizes": list(extra_sizes(modes))}


def l1i_kb() -> float | None:
    """The L1 instruction cache per core in KB (Linux sysfs), None when not readable."""
    for idx in Path("/sys/devices/system/cpu/cpu0/cache").glob("index*"):
        try:
            if (idx / "type").read_text().strip() == "Instruction" and (idx / "level").read_text().strip() == "1":
                size = (idx / "size").read_text().strip()
                return float(size[:-1]) * (1024 if size.endswith("M") else 1) if size[-1] in "KM" else float(size) / 1024
        except OSError:
            return None
    return None
