"""Group 6 of ``ftsmc bench``: dynamics of the URDF robots (issue 9, SPEC §8), ns per call.

Forward dynamics (``fd_ns.<robot>``): the generated ``<robot>_dynamics_forward`` (``ftsmc``),
a recursive ABA in CasADi SX from the manifest's chain with derive-all's codegen options
(``casadi_recursive``, :mod:`.spatial`) and Pinocchio's C++ ``aba`` (``pinocchio_cxx``,
:mod:`.pinocchio_chain`), and those of issue 19 (:mod:`.peers`): the baked ``<robot>_baked_forward``
(``ftsmc_baked``) and Pinocchio's ``aba`` on CasADi SX with the parameters as constants
(``pinocchio_casadi_baked``) and as symbols (``pinocchio_casadi``). Inverse dynamics (``id_ns.<robot>``): the generated
``<robot>_dynamics_inverse``, a CasADi SX RNEA and Pinocchio's ``rnea``. Every contender is checked
against the others on random states (URDF inertias scaled per body) before it is timed: only the
largest group that agrees pairwise is timed (NaN is a disagreement); the baked contenders are
checked against ``ftsmc`` at the baked values. ``derive_s.<robot>``
is the wall time of ``derive-all --urdf FILE --name ROBOT`` with every controller.
"""
from __future__ import annotations

import itertools
import subprocess
import time
from pathlib import Path

import numpy as np

from ..build import BuildError
from .derive_all import derive_cmd
from .harness import CHECK_TOL, Modes, Skip, TimedC, codegen_c, interleaved, max_rel_err, not_measured, say, stats
from .peers import cxx_allowed, forward_peers
from .robot_functions import ROBOTS, dynamics_entry, key, model_entry, names, robot_of, source_of, urdf_path  # noqa: F401
from . import spatial
CONTROLLERS_FLAG = ["--controllers"]        # derive-all: every controller for the --urdf model


def _port(entry: dict, name: str) -> dict:
    return next(p for p in entry["inputs"] if p["name"] == name)


def friction_index(entry: dict, chain: list[dict]) -> list[int]:
    """Positions of (Fc.<joint>..., vs, Fv.<joint>...) in the forward function's p_friction."""
    names = _port(entry, "p_friction")["entries"]
    joints = [j["joint"] for j in chain]
    want = [f"Fc.{j}" for j in joints] + ["vs"] + [f"Fv.{j}" for j in joints]
    missing = [w for w in want if w not in names]
    if missing:
        raise Skip(f"p_friction entries {missing} not found")
    return [names.index(w) for w in want]


def defaults(entry: dict, port: str) -> np.ndarray:
    d = _port(entry, port).get("defaults")
    if d is None:
        raise Skip(f"{entry['files']['double']['symbol']}: input {port} has no defaults")
    return np.asarray(d, float)


def cases(n: int, p_arm, p_fric, fidx, rng, k: int):
    """k random (q, dq, x, p_arm, p_friction): inertial parameters scaled per body by 0.5..2
    (stays physically consistent), friction positive with vs > 0."""
    out = []
    for _ in range(k):
        scale = np.r_[np.repeat(rng.uniform(0.5, 2.0, n), spatial.PARAMS_PER_BODY), 1.0]
        pf = np.array(p_fric, float)
        pf[fidx[:n]] = rng.uniform(0.0, 0.5, n)
        pf[fidx[n]] = rng.uniform(0.03, 0.1)
        pf[fidx[n + 1:]] = rng.uniform(0.0, 0.3, n)
        out.append([rng.uniform(-np.pi, np.pi, n), rng.uniform(-2, 2, n), rng.uniform(-5, 5, n),
                    np.asarray(p_arm) * scale, pf])
    return out


def agreement(calls: dict, cases_: list) -> tuple[dict, list[str]]:
    """Pairwise max relative errors ("a~b") and the contenders to time: the unique largest group
    (at least two) that agree pairwise to CHECK_TOL; none when there is no such group."""
    names, errs = list(calls), {}
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            errs[f"{a}~{b}"] = max_rel_err(calls[a], calls[b], cases_)
    agree = lambda a, b: errs.get(f"{a}~{b}", errs.get(f"{b}~{a}")) <= CHECK_TOL
    for size in range(len(names), 1, -1):
        groups = [g for g in itertools.combinations(names, size)
                  if all(agree(a, b) for a, b in itertools.combinations(g, 2))]
        if groups:
            return errs, list(groups[0]) if len(groups) == 1 else []
    return errs, []


def _pinocchio(chain, gravity, p_arm, fidx, choice: str):
    cxx_allowed(choice, "the robots' Pinocchio contender is C++ only")
    from .pinocchio_chain import PinocchioChain
    return PinocchioChain(chain, gravity, p_arm, fidx)


def bench_robot(modes: Modes, robot: str, pin_choice: str, work: Path):
    """(fd figures, id figures, checks, ops) of one robot."""
    model = model_entry(robot)
    chain, gravity = model["chain"], model.get("gravity", [0.0, 0.0, -1.0])
    n = len(chain)
    fe, ie = dynamics_entry(robot, "forward"), dynamics_entry(robot, "inverse")
    fidx = friction_index(fe, chain)
    p_arm, p_fric = defaults(fe, "p_arm"), defaults(fe, "p_friction")
    check_cases = cases(n, p_arm, p_fric, fidx, np.random.default_rng(9), 50)
    t_in = cases(n, p_arm, p_fric, fidx, np.random.default_rng(2024), 1)[0]
    t_in[3] = p_arm                                               # timing: the URDF's own inertias
    ops = {"fd": {"ftsmc": fe.get("n_instructions")}, "id": {"ftsmc": ie.get("n_instructions")}}

    ours_f = TimedC(source_of(robot, fe), fe["files"]["double"]["symbol"], [n])
    ours_i = TimedC(source_of(robot, ie), ie["files"]["double"]["symbol"], [n])
    rn = robot_of(robot).name                      # C symbols: the model name (a --robot DIR is a path)
    f_aba = spatial.aba(chain, gravity, f"bench_{rn}_aba", fidx)
    f_rnea = spatial.rnea(chain, gravity, f"bench_{rn}_rnea")
    ops["fd"]["casadi_recursive"], ops["id"]["casadi_recursive"] = int(f_aba.n_instructions()), int(f_rnea.n_instructions())
    rec_f = TimedC(codegen_c(f_aba, work / "bench-src" / f_aba.name()), f_aba.name(), [n])
    rec_i = TimedC(codegen_c(f_rnea, work / "bench-src" / f_rnea.name()), f_rnea.name(), [n])
    fwd = {"ftsmc": lambda *a: ours_f(*a)[0], "casadi_recursive": lambda *a: rec_f(*a)[0]}
    inv = {"ftsmc": lambda q, dq, x, p, pf: ours_i(q, dq, x, p)[0],
           "casadi_recursive": lambda q, dq, x, p, pf: rec_i(q, dq, x, p)[0]}
    samplers_f = {"ftsmc": lambda: ours_f.sampler(t_in, modes.robot_sample_s),
                  "casadi_recursive": lambda: rec_f.sampler(t_in, modes.robot_sample_s)}
    samplers_i = {"ftsmc": lambda: ours_i.sampler(t_in[:4], modes.robot_sample_s),
                  "casadi_recursive": lambda: rec_i.sampler(t_in[:4], modes.robot_sample_s)}
    fd, idn = {}, {}
    peers = forward_peers(robot, fe, fidx, p_arm, pin_choice, work)
    fd.update(peers.skipped)
    ops["fd"].update(peers.ops)
    for name, t in peers.runtime.items():
        fwd[name] = lambda *a, t=t: t(*a)[0]
        samplers_f[name] = lambda t=t: t.sampler(t_in, modes.robot_sample_s)
    try:
        pins = {}

        def pin_for(p):
            key = tuple(np.round(p, 15))
            if key not in pins:
                pins[key] = _pinocchio(chain, gravity, p, fidx, pin_choice)
            return pins[key]
        pin_for(p_arm)
        fwd["pinocchio_cxx"] = lambda q, dq, x, p, pf: pin_for(p).forward(q, dq, x, pf)
        inv["pinocchio_cxx"] = lambda q, dq, x, p, pf: pin_for(p).inverse(q, dq, x)
        samplers_f["pinocchio_cxx"] = lambda: pin_for(p_arm).sampler("forward", [t_in[0], t_in[1], t_in[2], t_in[4]],
                                                                     modes.robot_sample_s)
        samplers_i["pinocchio_cxx"] = lambda: pin_for(p_arm).sampler("inverse", t_in[:3], modes.robot_sample_s)
    except (Skip, BuildError, OSError, ValueError) as e:
        fd["pinocchio_cxx"] = idn["pinocchio_cxx"] = not_measured(str(e).splitlines()[0])
    checks = {}
    for kind, calls, samplers, fig in (("fd", fwd, samplers_f, fd), ("id", inv, samplers_i, idn)):
        say(f"{robot} {kind}: checking {', '.join(calls)} against each other ...")
        errs, ok = agreement(calls, check_cases)
        checks[kind] = errs
        for name in calls:
            if name not in ok:
                worst = max(v for k, v in errs.items() if name in k.split("~"))
                fig[name] = not_measured(f"disagrees with the other contenders (max rel. error {worst:.2e})")
                say(f"WARNING: {robot} {kind} {name} disagrees with the others: {errs}")
        timed_now = {k: samplers[k]() for k in calls if k in ok}
        if kind == "fd":
            timed_now.update(_baked_checked(peers, fwd["ftsmc"], n, errs, fig, modes, t_in))
        fig.update(interleaved(timed_now, modes.robot_repeats))
    return fd, idn, checks, ops


def _baked_checked(peers, ours, n: int, errs: dict, fig: dict, modes: Modes, t_in) -> dict:
    """Samplers of the baked contenders that agree with ``ours`` at the baked values (50 random
    states); the others get a not_measured figure. Errors go into ``errs`` as ``ftsmc~<name>``."""
    rng = np.random.default_rng(19)
    at_values = [[rng.uniform(-np.pi, np.pi, n), rng.uniform(-2, 2, n), rng.uniform(-5, 5, n), *peers.values]
                 for _ in range(50)]
    out = {}
    for name, t in peers.baked.items():
        errs[f"ftsmc~{name}"] = e = max_rel_err(ours, lambda q, dq, x, p, pf, t=t: t(q, dq, x)[0], at_values)
        if e <= CHECK_TOL:
            out[name] = t.sampler(t_in[:3], modes.robot_sample_s)
        else:
            fig[name] = not_measured(f"disagrees with ftsmc at the baked values (max rel. error {e:.2e})")
            say(f"WARNING: {name} disagrees with ftsmc at the baked values: {e:.2e}")
    return out


def bench_derive_robot(modes: Modes, robot: str, work: Path) -> dict:
    """Wall time of ``derive-all --urdf FILE --name ROBOT [--tip LINK] [--lock JOINT=VALUE ...]
    --controllers --out TMP``, tip and locked joints as the manifest records them."""
    model = model_entry(robot)
    path = urdf_path(robot)
    chain_flags = (["--tip", model["tip"]] if model.get("tip") else []) + \
        [a for joint, value in model.get("locked", {}).items() for a in ("--lock", f"{joint}={value!r}")]
    samples, rn = [], robot_of(robot).name
    for rep in range(modes.derive_repeats):
        out = work / f"derive-{rn}-{rep}"
        cmd = derive_cmd() + ["--urdf", str(path), "--name", rn, *chain_flags, *CONTROLLERS_FLAG,
                              "--out", str(out), "--quiet"]
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True)
        samples.append(time.perf_counter() - t0)
        if proc.returncode != 0:
            raise RuntimeError(f"derive-all --urdf {path.name} failed: {proc.stderr.strip()[-300:]}")
    say(f"derive-all --urdf {path.name}: {np.median(samples):.1f} s")
    return stats(samples)


def bench_robots(modes: Modes, pin_choice: str, work: Path, robots=()) -> dict:
    """fd_ns, id_ns, robot_check, robot_ops and derive_s entries per robot (the shipped ones and
    ``robots``, folders made by ftsmc new; not_measured with a reason when a robot or a contender
    is not available)."""
    res = {"fd_ns": {}, "id_ns": {}, "robot_check": {}, "robot_ops": {}, "derive_s": {}}
    for spec in names(robots):
        robot = spec
        try:
            fd, idn, chk, ops = bench_robot(modes, robot, pin_choice, work)
        except (Skip, BuildError, OSError, ValueError, RuntimeError) as e:
            why = not_measured(str(e).splitlines()[0])
            fd = {k: why for k in ("ftsmc", "casadi_recursive", "pinocchio_cxx")}
            idn = {k: why for k in ("ftsmc", "casadi_recursive", "pinocchio_cxx")}
            chk, ops = {}, {}
        k = key(robot)
        res["fd_ns"][k], res["id_ns"][k] = fd, idn
        res["robot_check"][k], res["robot_ops"][k] = chk, ops
        try:
            res["derive_s"][k] = bench_derive_robot(modes, robot, work)
        except (Skip, OSError, RuntimeError) as e:
            res["derive_s"][k] = not_measured(str(e).splitlines()[0])
    return res
