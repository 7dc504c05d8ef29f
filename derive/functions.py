"""What derive-all generates: per arm its dynamics functions, per controller its step and init."""
from __future__ import annotations

import sympy as sp

from .controllers import CONTROLLER_IDS, controller, step_spec
from .dynamics import ArmModel, planar_arm
from .spec import FunctionSpec, Port, Solve


def dynamics_specs(arm: ArmModel) -> list[FunctionSpec]:
    """N, B, G, friction, energy and forward dynamics ``q'' = N^-1 (tau - B q' - G - F)``."""
    q, dq = Port("q", arm.q), Port("dq", arm.dq)
    p, pf = Port("p_arm", arm.params), Port("p_friction", arm.friction_params)
    tau = Port("tau", tuple(sp.Symbol(f"tau{i + 1}", real=True) for i in range(arm.n)))
    rhs = sp.Matrix(tau.symbols) - arm.B * sp.Matrix(arm.dq) - arm.G - arm.F
    name = arm.name
    return [
        FunctionSpec(f"{name}_dynamics_mass", "Mass matrix N(q) = d^2 T / dq'^2.", (q, p), (("N", arm.N),)),
        FunctionSpec(f"{name}_dynamics_coriolis", "B(q, q') from Christoffel symbols of N.",
                     (q, dq, p), (("B", arm.B),)),
        FunctionSpec(f"{name}_dynamics_gravity", "G(q) = dV/dq.", (q, p), (("G", arm.G),)),
        FunctionSpec(f"{name}_dynamics_friction", "F(q') = Fc tanh(q'/vs) + Fv q'.", (dq, pf), (("F", arm.F),)),
        FunctionSpec(f"{name}_dynamics_energy", "Kinetic and potential energy T, V.",
                     (q, dq, p), (("T", sp.Matrix([arm.T])), ("V", sp.Matrix([arm.V])))),
        FunctionSpec(f"{name}_dynamics_forward",
                     "Forward dynamics q'' = N^-1 (tau - B q' - G - F); tau is the total joint torque.",
                     (q, dq, tau, p, pf), (("ddq", Solve(arm.N, rhs)),)),
    ]


def controller_specs(arm: ArmModel, ids=CONTROLLER_IDS) -> list[FunctionSpec]:
    """Step and init of every controller id on ``arm`` (nominal parameters are inputs)."""
    out = []
    for cid in ids:
        out.extend(step_spec(controller(cid), arm))
    return out


def default_models() -> list[tuple[ArmModel, bool]]:
    """(arm, with controllers): the paper's 2-link point-mass arm and a 3-link distributed-mass arm."""
    return [(planar_arm(2, point_mass=True), True), (planar_arm(3, point_mass=False), False)]
