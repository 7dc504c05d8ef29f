"""Group 7 of ``ftsmc bench`` (issue 19): derivatives of the URDF robots' dynamics, ns per call.

``dfd_ns.<robot>``: q'' and dq''/d(q, q', tau) — the generated ``<robot>_dynamics_dforward``
(``ftsmc``, parameters as inputs) and ``<robot>_baked_dforward`` (``ftsmc_baked``), Pinocchio's
C++ ``computeABADerivatives`` (``pinocchio_cxx``, :mod:`.pinocchio_chain`) and the same on CasADi SX
with the parameters as symbols (``pinocchio_casadi``) and as constants
(``pinocchio_casadi_baked``, :mod:`.pinocchio_casadi`), and the naive route (issue 26): CasADi's
``jacobian`` of the generated forward function itself (``casadi_jacobian``: of
``<robot>_dynamics_forward``, ``casadi_jacobian_baked``: of ``<robot>_baked_forward``),
emitted as derive-all emits C. ``did_ns.<robot>``: dtau/d(q, q', a) —
``<robot>_dynamics_dinverse``, ``<robot>_baked_dinverse`` and ``computeRNEADerivatives`` in the same
four forms. Friction Fc tanh(q'/vs) + Fv q' is part of every forward contender. All are evaluated
at the values the default set bakes in (the URDF's), checked pairwise on random states (the
largest agreeing group is timed, :func:`.robots.agreement`), then timed round-robin; SX
instruction counts in ``dfd_ops``.
"""
from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np

from ..build import BuildError
from .harness import CHECK_TOL, Modes, Skip, TimedC, codegen_c, interleaved, not_measured, say
from .peers import baked_values, pinocchio_functions
from .robot_functions import entry_of, key, model_entry, names, robot_of, source_of
from .robots import _pinocchio, agreement, friction_index
from . import pinocchio_casadi

KINDS = {"dfd": "dforward", "did": "dinverse"}
CHECK_CASES = 20


def _flat(outs, order: str = "C") -> np.ndarray:
    return np.concatenate([np.ravel(o, order=order) for o in outs])


class _C:
    """A compiled contender taking (q, dq, x) plus fixed trailing inputs (the parameters)."""

    def __init__(self, timed: TimedC, extra: list):
        self.timed, self.extra = timed, extra

    def __call__(self, *x):
        return _flat(self.timed(*x, *self.extra))

    def sampler(self, inputs, sample_s):
        return self.timed.sampler(list(inputs) + self.extra, sample_s)


class _Pin:
    """Pinocchio's C++ derivatives (friction values fixed for the forward ones)."""

    def __init__(self, pin, which: str, pf):
        self.pin, self.which, self.pf = pin, which, pf

    def __call__(self, *x):                  # column-major, as CasADi's C writes matrices
        return _flat(self.pin.dforward(*x, self.pf) if self.which == "dforward" else self.pin.dinverse(*x), "F")

    def sampler(self, inputs, sample_s):
        return self.pin.sampler(self.which, list(inputs) + ([self.pf] if self.which == "dforward" else []), sample_s)


def naive_jacobian(f: ca.Function, name: str) -> ca.Function:
    """q'' and d q''/d(q, q', tau) by CasADi's ``jacobian`` of the SX forward function ``f``
    (inputs q, q', tau and any parameters; the outputs of a dforward function, cse as derive-all)."""
    ins = [ca.SX.sym(f.name_in(k), f.size1_in(k)) for k in range(f.n_in())]
    ddq = f(*ins)
    if isinstance(ddq, (list, tuple)):
        ddq = ddq[0]
    outs = [ddq] + [ca.densify(ca.jacobian(ddq, x)) for x in ins[:3]]          # dense, as the C of dforward
    return ca.Function(name, ins, outs, [f.name_in(k) for k in range(f.n_in())],
                       ["ddq", "ddq_dq", "ddq_ddq", "ddq_dtau"], {"cse": True})


def contenders(robot: str, pin_choice: str, work: Path) -> tuple[dict, dict, dict]:
    """Per kind (dfd, did): {name: contender}, {name: not_measured figure}, {name: SX instructions}."""
    model = model_entry(robot)
    chain, gravity, n = model["chain"], model.get("gravity", [0.0, 0.0, -1.0]), len(model["chain"])
    fe = entry_of(robot, "dynamics_forward")
    name = robot_of(robot).name
    fidx = friction_index(fe, chain)
    p, pf = baked_values(robot, fe)
    sizes = {"dfd": [n] + [n * n] * 3, "did": [n * n] * 3}
    params = {"dfd": [p, pf], "did": [p]}
    got, skipped, ops = ({k: {} for k in KINDS} for _ in range(3))
    for kind, which in KINDS.items():
        for label, suffix, extra in (("ftsmc", f"dynamics_{which}", params[kind]), ("ftsmc_baked", f"baked_{which}", [])):
            e = entry_of(robot, suffix)
            if e is None:
                skipped[kind][label] = not_measured(f"no {name}_{suffix} in its manifest")
                continue
            got[kind][label] = _C(TimedC(source_of(robot, e), f"{name}_{suffix}", sizes[kind]), extra)
            ops[kind][label] = e["n_instructions"]
        try:
            got[kind]["pinocchio_cxx"] = _Pin(_pinocchio(chain, gravity, p, fidx, pin_choice), which, pf)
        except (Skip, BuildError, OSError, ValueError) as e:
            skipped[kind]["pinocchio_cxx"] = not_measured(str(e).splitlines()[0])
    for label, suffix, extra in (("casadi_jacobian", "dynamics_forward", params["dfd"]),
                                 ("casadi_jacobian_baked", "baked_forward", [])):
        if entry_of(robot, suffix) is None:
            skipped["dfd"][label] = not_measured(f"no {name}_{suffix} in its manifest")
            continue
        f = naive_jacobian(robot_of(robot).folder.casadi(f"{name}_{suffix}"), f"jac_{name}_{suffix}")
        timed = TimedC(codegen_c(f, work / "bench-src" / f.name()), f.name(), sizes["dfd"])
        got["dfd"][label], ops["dfd"][label] = _C(timed, extra), int(f.n_instructions())
    try:
        funcs = pinocchio_functions(model, p, pin_choice, work)
        for suffix, baked in (("", False), ("_baked", True)):
            made = {"dfd": pinocchio_casadi.dforward(funcs, n, f"pinsx_{name}_dfd{suffix}", fidx, pf if baked else None),
                    "did": pinocchio_casadi.dinverse(funcs, n, f"pinsx_{name}_did{suffix}", baked)}
            for kind, f in made.items():
                timed = TimedC(codegen_c(f, work / "bench-src" / f.name()), f.name(), sizes[kind])
                got[kind][f"pinocchio_casadi{suffix}"] = _C(timed, [] if baked else params[kind])
                ops[kind][f"pinocchio_casadi{suffix}"] = int(f.n_instructions())
    except (Skip, BuildError, OSError) as e:
        why = not_measured(str(e).splitlines()[0])
        for kind in KINDS:
            skipped[kind].update({"pinocchio_casadi": why, "pinocchio_casadi_baked": why})
    return got, skipped, ops


def bench_robot_derivatives(modes: Modes, robot: str, pin_choice: str, work: Path) -> tuple[dict, dict, dict]:
    """({kind: figures}, {kind: pairwise errors}, {kind: instructions}) of one robot."""
    got, skipped, ops = contenders(robot, pin_choice, work)
    n = len(model_entry(robot)["chain"])
    rng = np.random.default_rng(19)
    check = [[rng.uniform(-np.pi, np.pi, n), rng.uniform(-2, 2, n), rng.uniform(-5, 5, n)] for _ in range(CHECK_CASES)]
    t_in = [rng.uniform(-np.pi, np.pi, n), rng.uniform(-2, 2, n), rng.uniform(-5, 5, n)]
    figs, errs = {}, {}
    for kind in KINDS:
        fig = dict(skipped[kind])
        say(f"{robot} {kind}: checking {', '.join(got[kind])} against each other ...")
        errs[kind], ok = agreement(got[kind], check)
        for name in got[kind]:
            if name not in ok:
                worst = max((v for k, v in errs[kind].items() if name in k.split("~")), default=float("inf"))
                fig[name] = not_measured(f"disagrees with the other contenders (max rel. error {worst:.2e}, "
                                         f"tolerance {CHECK_TOL:g})")
        fig.update(interleaved({k: got[kind][k].sampler(t_in, modes.robot_sample_s) for k in ok}, modes.robot_repeats))
        figs[kind] = fig
    return figs, errs, ops


def bench_derivatives(modes: Modes, pin_choice: str, work: Path, robots=()) -> dict:
    """``dfd_ns``, ``did_ns``, ``dfd_check`` and ``dfd_ops`` per robot (the shipped ones and
    ``robots``; not_measured with a reason when a robot or a contender is not available)."""
    res = {"dfd_ns": {}, "did_ns": {}, "dfd_check": {}, "dfd_ops": {}}
    for robot in names(robots):
        try:
            figs, errs, ops = bench_robot_derivatives(modes, robot, pin_choice, work)
        except (Skip, BuildError, OSError, ValueError, RuntimeError, KeyError) as e:
            why = not_measured(str(e).splitlines()[0])
            figs, errs, ops = {k: {"ftsmc": why} for k in KINDS}, {}, {}
        k = key(robot)
        res["dfd_ns"][k], res["did_ns"][k] = figs["dfd"], figs["did"]
        res["dfd_check"][k], res["dfd_ops"][k] = errs, ops
    return res
