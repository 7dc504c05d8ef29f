"""What derive-all generates: per robot its dynamics functions, per controller its step and init."""
from __future__ import annotations

import sympy as sp

from . import spatial
from .controllers import CONTROLLER_IDS, controller, step_spec
from .dynamics import absolute_angle_trig
from .program import Program, needed
from .robots import RobotModel
from .spec import FunctionSpec, Port, Solve, joint_port, joint_symbols, matrices


def _ports(robot: RobotModel):
    return (joint_port(robot, "q", robot.q), joint_port(robot, "dq", robot.dq),
            joint_port(robot, "tau", joint_symbols(robot, "tau")), Port("p_arm", robot.params),
            Port("p_friction", robot.friction_params))


def _spec(name, doc, inputs, outputs, defs=(), entries=None) -> FunctionSpec:
    return FunctionSpec(name, doc, inputs, outputs, entries, defs=needed(defs, matrices(outputs)))


def forward_spec(robot: RobotModel, trig: str = "absolute", coriolis: str = "bias", solver: str = "ldl",
                 name: str | None = None) -> FunctionSpec:
    """Forward dynamics ``q'' = N^-1 (tau - B q' - G - F)``: an LDL^T solve (``solver="generic"``:
    CasADi's) of the symmetric N against the bias h = B q' + G of the model (planar family: B q'
    expanded per trig term; URDF: Newton–Euler; ``coriolis="product"`` multiplies B by q' instead).
    ``trig="absolute"`` rewrites sin/cos of angle sums
    through absolute angles where that lowers their count (planar family, chosen by ``ftsmc bench``)."""
    ports = _ports(robot)
    h = robot.h if coriolis == "bias" else robot.B * sp.Matrix(robot.dq) + robot.G
    both = robot.N.row_join(sp.Matrix(ports[2].symbols) - h - robot.F)
    if trig == "absolute":
        both = absolute_angle_trig(both, robot.q)
    return _spec(name or f"{robot.name}_dynamics_forward",
                 "Forward dynamics q'' = N^-1 (tau - B q' - G - F); tau is the total joint torque.",
                 ports, (("ddq", Solve(both[:, :robot.n], both[:, robot.n:], symmetric=solver == "ldl")),), robot.defs)


def inverse_spec(robot: RobotModel) -> FunctionSpec:
    q, dq, _, p, _ = _ports(robot)
    a = joint_symbols(robot, "a")
    prog = Program(defs=robot.defs)
    tau = spatial.inverse_dynamics(prog, robot, a)
    return _spec(f"{robot.name}_dynamics_inverse", "Inverse dynamics tau = N(q) a + B(q, q') q' + G(q) "
                 "(recursive Newton-Euler, O(n)); friction not included.",
                 (q, dq, joint_port(robot, "a", a), p), (("tau", tau),), prog.defs)


def regressor_spec(robot: RobotModel) -> FunctionSpec:
    """``Y(q, q', a)`` with ``N a + B q' + G = Y pi``, pi the inertial entries of p_arm (all but g)."""
    q, dq, _, _, _ = _ports(robot)
    a = joint_symbols(robot, "a")
    prog = Program(defs=robot.defs)
    kin = spatial.kinematics(prog, robot.chain, robot.q)
    pi = [robot.params[10 * k:10 * k + 10] for k in range(robot.n)]
    Y = spatial.regressor(prog, robot.chain, kin, robot.dq, list(a), pi)
    g = robot.chain.g
    return _spec(f"{robot.name}_dynamics_regressor", "Joint-torque regressor Y(q, q', a, g): N a + B q' + G = "
                 "Y pi with pi the per-body inertial entries of p_arm in order (parameter identification).",
                 (q, dq, joint_port(robot, "a", a), Port("g", (g,))), (("Y", Y),), prog.defs,
                 {"Y": [s.name for s in robot.params[:-1]]})


def dynamics_specs(robot: RobotModel) -> list[FunctionSpec]:
    """mass, coriolis, gravity, friction, energy, forward, inverse (and regressor where the
    parameters enter linearly: URDF robots)."""
    q, dq, _, p, pf = _ports(robot)
    name, d = robot.name, robot.defs
    out = [
        _spec(f"{name}_dynamics_mass", "Mass matrix N(q) = d^2 T / dq'^2.", (q, p), (("N", robot.N),), d),
        _spec(f"{name}_dynamics_coriolis", "B(q, q') from Christoffel symbols of N.", (q, dq, p), (("B", robot.B),), d),
        _spec(f"{name}_dynamics_gravity", "G(q) = dV/dq.", (q, p), (("G", robot.G),), d),
        _spec(f"{name}_dynamics_friction", "F(q') = Fc tanh(q'/vs) + Fv q'.", (dq, pf), (("F", robot.F),)),
        _spec(f"{name}_dynamics_energy", "Kinetic and potential energy T, V.",
              (q, dq, p), (("T", sp.Matrix([robot.T])), ("V", sp.Matrix([robot.V]))), d),
        forward_spec(robot),
        inverse_spec(robot),
    ]
    if robot.source == "urdf":
        out.append(regressor_spec(robot))
    return out


def controller_specs(robot: RobotModel, ids=CONTROLLER_IDS) -> list[FunctionSpec]:
    """Step and init of every controller id on ``robot`` (nominal parameters are inputs)."""
    out = []
    for cid in ids:
        out.extend(step_spec(controller(cid), robot))
    return out

