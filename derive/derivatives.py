"""Derivatives of the dynamics for optimal control (issue 19): ``d q''/d(q, q', tau)`` and
``d tau/d(q, q', q'')`` as generated functions.

Analytic where it is cheap, reverse-mode differentiation of the straight-line program where it
is not (Carpentier and Mansard, "Analytical derivatives of rigid body dynamics algorithms", RSS
2018): ``d tau/d q''`` is the mass matrix N (composite-rigid-body algorithm), ``d tau/d(q, q')``
the Newton–Euler program differentiated by the 2n joint coordinates, one reverse sweep per
torque (:func:`~ftsmc.derive.program.reverse`; about a fifth fewer operations than 2n forward
tangents); forward dynamics ``q'' = N^-1 (tau - h - F)`` then
gives ``d q''/d tau = N^-1`` and ``d q''/d(q, q') = -N^-1 (d tau/d(q, q') + (0, dF/dq'))`` at
``q'' = FD(q, q', tau)``, with one L^T D L factorisation of N (from the tip, ``bridge._ldl``) for
every column. Differentiating the whole forward dynamics instead (through the LDL^T solve or the
articulated-body recursion) costs about twice the instructions (``docs/optimal-control.md``).
"""
from __future__ import annotations

import sympy as sp

from . import spatial
from .program import Program, jacobian, needed
from .robots import RobotModel
from .spec import FunctionSpec, Solve, dynamics_ports, joint_port, joint_symbols, matrices


def dinverse_spec(robot: RobotModel, name: str | None = None) -> FunctionSpec:
    """``d tau / d(q, q', a)`` of ``tau = N(q) a + B(q, q') q' + G(q)`` (friction not included)."""
    a = joint_symbols(robot, "a")
    q, dq, _, p, _ = dynamics_ports(robot)
    prog = Program(defs=robot.defs)
    tau = spatial.inverse_dynamics(prog, robot, a)
    n = robot.n
    J = jacobian(prog, tau, robot.q + robot.dq)
    outs = (("dtau_dq", J[:, :n]), ("dtau_ddq", J[:, n:]), ("dtau_da", robot.N))
    return FunctionSpec(name or f"{robot.name}_dynamics_dinverse",
                        "Derivatives of the inverse dynamics tau = N(q) a + B(q, q') q' + G(q): dtau/dq, "
                        "dtau/dq', dtau/da = N(q) (row i: tau_i); friction not included.",
                        (q, dq, joint_port(robot, "a", a), p), outs, defs=needed(prog.defs, matrices(outs)))


def dforward_spec(robot: RobotModel, name: str | None = None) -> FunctionSpec:
    """``q''`` and ``d q''/d(q, q', tau)`` of ``q'' = N^-1 (tau - B q' - G - F)``."""
    ports = dynamics_ports(robot)
    tau_s = ports[2].symbols
    ddq = joint_symbols(robot, "ddq")
    n = robot.n
    N = robot.N
    prog = Program(defs=robot.defs)
    tau_id = spatial.inverse_dynamics(prog, robot, ddq)            # = tau - F at q'' = FD(q, q', tau)
    # the sweeps start from -tau: the negation of dq''/d(q, q') is folded into their products
    # (the Panda's dforward: 74 -> 20 negations)
    J = jacobian(prog, [-t for t in tau_id], robot.q + robot.dq)
    Jq, Jv = J[:, :n], J[:, n:] - jacobian(prog, list(robot.F), robot.dq)
    tip = lambda b: Solve(N, b, symmetric=True, order="tip")                                     # noqa: E731
    solves = ((ddq, tip(sp.Matrix(tau_s) - robot.h - robot.F)),)
    outs = (("ddq", sp.Matrix(ddq)), ("ddq_dq", tip(Jq)), ("ddq_ddq", tip(Jv)), ("ddq_dtau", tip(sp.eye(n))))
    return FunctionSpec(name or f"{robot.name}_dynamics_dforward",
                        "Forward dynamics q'' = N^-1 (tau - B q' - G - F) and its derivatives dq''/dq, dq''/dq', "
                        "dq''/dtau = N^-1 (row i: q''_i); tau is the total joint torque.", ports, outs,
                        solves=solves, defs=needed(prog.defs, matrices(outs, solves)))


def derivative_specs(robot: RobotModel) -> list[FunctionSpec]:
    return [dforward_spec(robot), dinverse_spec(robot)]
