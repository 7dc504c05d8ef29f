"""Group 8 of ``ftsmc bench`` (issue 19): how the forward dynamics grows with the number of joints.

Random serial chains of n joints (URDF text written here: rotated origins, joint axes along x, y
or z, every fourth joint prismatic, physically consistent random inertias), read by derive-all's
URDF reader. Per n, the CasADi SX instruction counts of the forward dynamics with the parameters as
inputs and baked: the composite-rigid-body solve (``crba``: N in O(n^2), an O(n^3) LDL^T), the
articulated-body recursion (``aba``, O(n)), the form derive-all generates (``ftsmc``: the one with
fewer instructions) and Pinocchio's ``aba`` on SX (``pinocchio_casadi``, :mod:`.pinocchio_casadi`);
and (issue 26) of the derivatives q'', dq''/d(q, q', tau) as derive-all generates them
(``dforward``: the analytic route of :mod:`ftsmc.derive.derivatives`). ``exponent``: the slope of
log(count) against log(n) between the two largest chains; ``fit``: the least-squares slope over
every chain of n >= 4 (:func:`fitted_exponent`). The baked functions of each chain are kept
(``functions``) for the instruction-cache measurement of :mod:`.knee`.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..build import BuildError
from .harness import Modes, Skip, not_measured, say
from .peers import cxx_allowed

SIZES = (2, 4, 8, 12, 16)
QUICK_SIZES = (4, 8)             # --quick: the pipeline and an exponent from two sizes
FORMS = ("crba", "aba", "ftsmc")


def _inertial(rng) -> str:
    a, b = rng.uniform(0.01, 0.1, 2)
    c = rng.uniform(abs(a - b) + 1e-3, a + b)                    # triangle inequality
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    inertia = Q @ np.diag([a, b, c]) @ Q.T
    com = " ".join(f"{x:.4f}" for x in rng.uniform(-0.1, 0.1, 3))
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    vals = (inertia[0, 0], inertia[0, 1], inertia[0, 2], inertia[1, 1], inertia[1, 2], inertia[2, 2])
    return (f'<inertial><origin xyz="{com}"/><mass value="{rng.uniform(0.5, 3):.4f}"/><inertia '
            + " ".join(f'{k}="{v:.8f}"' for k, v in zip(keys, vals)) + "/></inertial>")


def chain_urdf(n: int, rng) -> str:
    """A random serial chain of ``n`` movable joints (URDF text)."""
    links = ['<link name="l0"/>'] + [f'<link name="l{k}">{_inertial(rng)}</link>' for k in range(1, n + 1)]
    joints = []
    for k in range(1, n + 1):
        kind = "prismatic" if k % 4 == 2 else "revolute"
        axis = " ".join(str(int(x)) for x in np.eye(3)[rng.integers(3)])
        xyz = " ".join(f"{x:.4f}" for x in rng.uniform(-0.3, 0.3, 3))
        rpy = " ".join(f"{x:.4f}" for x in rng.uniform(-np.pi, np.pi, 3))
        joints.append(f'<joint name="j{k}" type="{kind}"><parent link="l{k - 1}"/><child link="l{k}"/>'
                      f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>'
                      '<limit effort="10" velocity="1" lower="-1" upper="1"/></joint>')
    return f'<?xml version="1.0"?><robot name="chain{n}">{"".join(links + joints)}</robot>'


FIT_FROM = 4                     # the least-squares exponent uses the chains of n >= FIT_FROM


def counts(robot, functions: dict | None = None, derivatives: bool = True) -> dict:
    """Instruction counts of the forward dynamics of one RobotModel in each of derive-all's forms
    and (``derivatives``) of its dforward, parameters as inputs and baked (baked as derive-all
    bakes: a URDF robot's from its reduced chain). ``functions``, if given, receives the baked
    CasADi Functions (``forward``: the generated form, ``dforward``)."""
    from ftsmc.derive.baked import bake, parameter_values
    from ftsmc.derive.bridge import to_casadi
    from ftsmc.derive.derivatives import dforward_spec
    from ftsmc.derive.functions import forward_spec
    from ftsmc.derive.robots.reduced import reduced
    vals = parameter_values(robot)
    red = reduced(robot) if robot.source == "urdf" else robot
    out, baked = {}, {}
    for form in ("crba", "aba"):
        spec = forward_spec(robot, form=form)
        out[form] = int(to_casadi(spec).n_instructions())
        baked[form] = to_casadi(bake(forward_spec(red, form=form), vals, spec.name + "_baked"))
        out[f"{form}_baked"] = int(baked[form].n_instructions())
    out["ftsmc"], out["ftsmc_baked"] = min(out["crba"], out["aba"]), min(out["crba_baked"], out["aba_baked"])
    if functions is not None:
        functions["forward"] = baked["crba" if out["crba_baked"] <= out["aba_baked"] else "aba"]
    if derivatives:
        spec = dforward_spec(robot)
        out["dforward"] = int(to_casadi(spec).n_instructions())
        f = to_casadi(bake(dforward_spec(red), vals, spec.name + "_baked"))
        out["dforward_baked"] = int(f.n_instructions())
        if functions is not None:
            functions["dforward"] = f
    return out


def fitted_exponent(ns, values, from_n: int = FIT_FROM) -> float | None:
    """Least-squares slope of log(value) over log(n) for the sizes n >= ``from_n`` (None with
    fewer than two such sizes or a missing value)."""
    pts = [(math.log(n), math.log(v)) for n, v in zip(ns, values) if n >= from_n and v]
    if len(pts) < 2 or any(v is None for n, v in zip(ns, values) if n >= from_n):
        return None
    x, y = np.array(pts).T
    return float(np.polyfit(x, y, 1)[0])


def pinocchio_counts(robot, work: Path) -> dict:
    """Instruction counts of Pinocchio's aba on SX (with the friction) for the RobotModel's chain."""
    from . import pinocchio_casadi
    vals = {s: robot.defaults[s.name] for s in robot.params + robot.friction_params}
    p_arm, pf = [vals[s] for s in robot.params], [vals[s] for s in robot.friction_params]
    funcs = pinocchio_casadi.generate(robot.info["chain"], p_arm, robot.info["gravity"], work)
    n = robot.n
    return {"pinocchio_casadi": int(pinocchio_casadi.forward(funcs, n, f"g{n}", None).n_instructions()),
            "pinocchio_casadi_baked": int(pinocchio_casadi.forward(funcs, n, f"g{n}b", None, pf).n_instructions())}


def bench_growth(modes: Modes, pin_choice: str, work: Path) -> dict:
    """``growth``: {"n": sizes, "counts": {form: [count per n]}, "exponent": {form: slope},
    "fit": {form: least-squares slope}} (and ``pinocchio_casadi``: not_measured with the reason when
    Pinocchio on SX is not available); ``functions`` (not JSON): {n: baked CasADi Functions}."""
    from ftsmc.derive.robots import from_urdf
    sizes = QUICK_SIZES if modes.quick else SIZES
    rng = np.random.default_rng(19)
    rows, skipped, functions = [], None, {}
    try:
        cxx_allowed(pin_choice)
    except Skip as e:
        skipped = str(e)
    for n in sizes:
        path = Path(work) / f"growth-chain{n}.urdf"
        path.write_text(chain_urdf(n, rng))
        robot = from_urdf(path)
        functions[n] = {}
        rows.append(counts(robot, functions[n]))
        if skipped is None:
            try:
                rows[-1].update(pinocchio_counts(robot, work))
            except (BuildError, OSError) as e:
                skipped = str(e).splitlines()[0]
        say(f"growth n = {n}: " + ", ".join(f"{k} {v}" for k, v in rows[-1].items()))
    keys = sorted({k for r in rows for k in r})
    table = {k: [r.get(k) for r in rows] for k in keys}
    a, b = sizes[-2], sizes[-1]
    exponent = {k: math.log(v[-1] / v[-2]) / math.log(b / a) for k, v in table.items() if None not in v[-2:]}
    fit = {k: e for k, v in table.items() if (e := fitted_exponent(sizes, v)) is not None}
    out = {"n": list(sizes), "counts": table, "exponent": exponent, "fit": fit, "functions": functions}
    if skipped is not None:
        out["pinocchio_casadi"] = not_measured(skipped)
    return out
