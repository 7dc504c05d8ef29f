"""What derive-all generates: per arm its dynamics functions, per controller its step and init."""
from __future__ import annotations

import sympy as sp

from .controllers import CONTROLLER_IDS, controller, step_spec
from .dynamics import ArmModel, absolute_angle_trig, coriolis_vector, planar_arm
from .spec import FunctionSpec, Port, Solve


def _ports(arm: ArmModel):
    tau = Port("tau", tuple(sp.Symbol(f"tau{i + 1}", real=True) for i in range(arm.n)))
    return (Port("q", arm.q), Port("dq", arm.dq), tau, Port("p_arm", arm.params),
            Port("p_friction", arm.friction_params))


def forward_spec(arm: ArmModel, trig: str = "absolute", coriolis: str = "collected", solver: str = "ldl",
                 name: str | None = None) -> FunctionSpec:
    """Forward dynamics ``q'' = N^-1 (tau - B q' - G - F)`` in the form the C is generated from.

    The defaults were chosen by ``ftsmc bench`` (BENCHMARKS.md, n = 6: about 1.9x faster than the
    plain form): sin/cos of angle sums through the absolute angles (``trig="relative"`` keeps them),
    B q' expanded and collected per trig term (``coriolis="product"`` multiplies B by q'), and an
    LDL^T solve of the symmetric N (``solver="generic"``: CasADi's solve)."""
    ports = _ports(arm)
    h = coriolis_vector(arm) if coriolis == "collected" else arm.B * sp.Matrix(arm.dq)
    rhs = sp.Matrix(ports[2].symbols) - h - arm.G - arm.F
    both = arm.N.row_join(rhs)
    if trig == "absolute":
        both = absolute_angle_trig(both, arm.q)         # one trig form for N and rhs
    return FunctionSpec(name or f"{arm.name}_dynamics_forward",
                        "Forward dynamics q'' = N^-1 (tau - B q' - G - F); tau is the total joint torque.",
                        ports, (("ddq", Solve(both[:, :arm.n], both[:, arm.n:], symmetric=solver == "ldl")),))


def dynamics_specs(arm: ArmModel) -> list[FunctionSpec]:
    """N, B, G, friction, energy and forward dynamics (:func:`forward_spec`)."""
    q, dq, _, p, pf = _ports(arm)
    name = arm.name
    return [
        FunctionSpec(f"{name}_dynamics_mass", "Mass matrix N(q) = d^2 T / dq'^2.", (q, p), (("N", arm.N),)),
        FunctionSpec(f"{name}_dynamics_coriolis", "B(q, q') from Christoffel symbols of N.",
                     (q, dq, p), (("B", arm.B),)),
        FunctionSpec(f"{name}_dynamics_gravity", "G(q) = dV/dq.", (q, p), (("G", arm.G),)),
        FunctionSpec(f"{name}_dynamics_friction", "F(q') = Fc tanh(q'/vs) + Fv q'.", (dq, pf), (("F", arm.F),)),
        FunctionSpec(f"{name}_dynamics_energy", "Kinetic and potential energy T, V.",
                     (q, dq, p), (("T", sp.Matrix([arm.T])), ("V", sp.Matrix([arm.V])))),
        forward_spec(arm),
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
