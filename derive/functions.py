"""What derive-all generates: per robot its dynamics functions, per controller its step and init."""
from __future__ import annotations

import sympy as sp

from . import spatial
from .bridge import to_casadi
from .controllers import CONTROLLER_IDS, controller, step_spec
from .derivatives import dforward_spec, dinverse_spec
from .dynamics import absolute_angle_trig
from .program import Program, needed
from .robots import RobotModel
from .robots.reduced import reduced
from .spec import FunctionSpec, Port, Solve, dynamics_ports, joint_port, joint_symbols, matrices


def _spec(name, doc, inputs, outputs, defs=(), entries=None) -> FunctionSpec:
    return FunctionSpec(name, doc, inputs, outputs, entries, defs=needed(defs, matrices(outputs)))


def forward_spec(robot: RobotModel, trig: str = "absolute", coriolis: str = "bias", solver: str = "ldl",
                 name: str | None = None, form: str = "fewest", order: str = "root") -> FunctionSpec:
    """Forward dynamics ``q'' = N^-1 (tau - B q' - G - F)``.

    Planar family: an LDL^T solve (``solver="generic"``: CasADi's) of the symmetric Lagrangian N
    against the bias h = B q' + G expanded per trig term (``coriolis="product"`` multiplies B by q'
    instead); ``trig="absolute"`` rewrites sin/cos of angle sums through absolute angles where that
    lowers their count (chosen by ``ftsmc bench``). URDF robots (``form``): ``"crba"`` the same
    solve of the composite-rigid-body N against the Newton–Euler bias (O(n^3)), ``"aba"`` the
    articulated-body algorithm (O(n)), ``"fewest"`` whichever of the two has fewer CasADi
    instructions for this robot (``ftsmc bench`` counts both on chains of 2 to 16 joints).
    ``order``: where the LDL^T factorisation starts (:class:`~ftsmc.derive.spec.Solve`)."""
    ports = dynamics_ports(robot)
    name = name or f"{robot.name}_dynamics_forward"
    if robot.source == "urdf" and form == "fewest":
        return fewest([forward_spec(robot, name=name, form="crba", order=order), _aba_spec(robot, name)])
    if robot.source == "urdf" and form == "aba":
        return _aba_spec(robot, name)
    h = robot.h if coriolis == "bias" else robot.B * sp.Matrix(robot.dq) + robot.G
    both = robot.N.row_join(sp.Matrix(ports[2].symbols) - h - robot.F)
    if trig == "absolute":
        both = absolute_angle_trig(both, robot.q)
    ddq = Solve(both[:, :robot.n], both[:, robot.n:], symmetric=solver == "ldl", order=order)
    return _spec(name, "Forward dynamics q'' = N^-1 (tau - B q' - G - F); tau is the total joint torque.",
                 ports, (("ddq", ddq),), robot.defs)


def _aba_spec(robot: RobotModel, name: str) -> FunctionSpec:
    prog = Program(defs=robot.defs)
    kin = spatial.kinematics(prog, robot.chain, robot.q)
    ports = dynamics_ports(robot)
    ddq = spatial.aba(prog, robot.chain, kin, robot.dq, [t - f for t, f in zip(ports[2].symbols, robot.F)],
                      robot.q)
    return _spec(name, "Forward dynamics q'' = N^-1 (tau - B q' - G - F) by the articulated-body algorithm; "
                 "tau is the total joint torque.", ports, (("ddq", sp.Matrix(ddq)),), prog.defs)


def fewest(specs: list[FunctionSpec]) -> FunctionSpec:
    """The spec whose CasADi Function has the fewest instructions (the first of equals)."""
    counts = [to_casadi(s).n_instructions() for s in specs]
    return specs[counts.index(min(counts))]


def made_once(make, robot: RobotModel) -> FunctionSpec:
    """``make(robot)``, derived once per robot (kept in :attr:`RobotModel.shared`)."""
    key = ("spec", make.__name__)
    if key not in robot.shared:
        robot.shared[key] = make(robot)
    return robot.shared[key]


def either_chain(make, robot: RobotModel) -> FunctionSpec:
    """``make(robot)`` or, for a URDF robot, ``make`` of its reduced chain
    (:func:`~ftsmc.derive.robots.reduced.reduced`, the baked functions' chain: derived once for
    both), whichever has fewer instructions."""
    if robot.source != "urdf":
        return made_once(make, robot)
    return fewest([made_once(make, robot), made_once(make, reduced(robot))])


def inverse_spec(robot: RobotModel) -> FunctionSpec:
    q, dq, _, p, _ = dynamics_ports(robot)
    a = joint_symbols(robot, "a")
    prog = Program(defs=robot.defs)
    tau = spatial.inverse_dynamics(prog, robot, a)
    return _spec(f"{robot.name}_dynamics_inverse", "Inverse dynamics tau = N(q) a + B(q, q') q' + G(q) "
                 "(recursive Newton-Euler, O(n)); friction not included.",
                 (q, dq, joint_port(robot, "a", a), p), (("tau", tau),), prog.defs)


def regressor_spec(robot: RobotModel) -> FunctionSpec:
    """``Y(q, q', a)`` with ``N a + B q' + G = Y pi``, pi the inertial entries of p_arm (all but g)."""
    q, dq, _, _, _ = dynamics_ports(robot)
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


def matrix_specs(robot: RobotModel) -> list[FunctionSpec]:
    """mass N(q), coriolis B(q, q') and gravity G(q) of the plant."""
    q, dq, _, p, _ = dynamics_ports(robot)
    name, d = robot.name, robot.defs
    return [_spec(f"{name}_dynamics_mass", "Mass matrix N(q) = d^2 T / dq'^2.", (q, p), (("N", robot.N),), d),
            _spec(f"{name}_dynamics_coriolis", "B(q, q') from Christoffel symbols of N.", (q, dq, p), (("B", robot.B),), d),
            _spec(f"{name}_dynamics_gravity", "G(q) = dV/dq.", (q, p), (("G", robot.G),), d)]


def dynamics_specs(robot: RobotModel) -> list[FunctionSpec]:
    """mass, coriolis, gravity, friction, energy, forward, inverse (and for URDF robots the
    regressor, where the parameters enter linearly, and the derivatives dforward, dinverse). A URDF
    robot's inverse dynamics comes from its chain or its reduced chain, whichever has fewer
    instructions (:mod:`~ftsmc.derive.robots.reduced`); the rest from its own chain (the forward
    dynamics is the plant of every committed result; the derivatives' second derivation and
    count would cost derive-all about 1.5 s for a few per cent)."""
    q, dq, _, p, pf = dynamics_ports(robot)
    name, d = robot.name, robot.defs
    out = matrix_specs(robot) + [
        _spec(f"{name}_dynamics_friction", "F(q') = Fc tanh(q'/vs) + Fv q'.", (dq, pf), (("F", robot.F),)),
        _spec(f"{name}_dynamics_energy", "Kinetic and potential energy T, V.",
              (q, dq, p), (("T", sp.Matrix([robot.T])), ("V", sp.Matrix([robot.V]))), d),
        forward_spec(robot),
        either_chain(inverse_spec, robot),
    ]
    if robot.source == "urdf":
        out += [regressor_spec(robot), made_once(dforward_spec, robot), made_once(dinverse_spec, robot)]
    return out


def controller_specs(robot: RobotModel, ids=CONTROLLER_IDS) -> list[FunctionSpec]:
    """Step and init of every controller id on ``robot`` (nominal parameters are inputs)."""
    out = []
    for cid in ids:
        out.extend(step_spec(controller(cid), robot))
    return out

