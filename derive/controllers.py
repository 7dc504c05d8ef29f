"""The seven controllers of SPEC §6, each one surface + one reaching law + one observer,
and their discrete step and initial state (SPEC §5 "one sample") as function specs."""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import sympy as sp

from . import observers, reaching, surfaces
from .conditions import Condition
from . import spatial
from .program import Program, needed
from .robots import RobotModel
from .spec import FunctionSpec, Port, Solve, joint_port, joint_symbols, matrices


@dataclass(frozen=True)
class Controller:
    id: str
    surface: surfaces.Surface
    reaching: reaching.ReachingLaw
    observer: observers.Observer

    @property
    def gains(self) -> tuple[sp.Symbol, ...]:
        """Surface, reaching and observer gains, in that order, without repeats."""
        out: list[sp.Symbol] = []
        for s in self.surface.params + self.reaching.params + self.observer.params:
            if s not in out:
                out.append(s)
        return tuple(out)

    @property
    def conditions(self) -> tuple[Condition, ...]:
        return self.surface.conditions + self.reaching.conditions + self.observer.conditions


# SPEC §6 table: id -> (surface, reaching law, observer)
_TABLE = {
    "proposed": (surfaces.arctan_nftsm, reaching.fixed_time_power, observers.aftdo),
    "ftdo": (surfaces.arctan_nftsm, reaching.fixed_time_power, observers.ftdo),
    "sto": (surfaces.arctan_nftsm, reaching.fixed_time_power, observers.super_twisting),
    "ndo": (surfaces.arctan_nftsm, reaching.fixed_time_power, observers.nonlinear_do),
    "nftsmc": (surfaces.linear_nftsm, reaching.linear_plus_switch, observers.no_observer),
    "ftntsmc": (surfaces.ntsm, reaching.power_plus_switch, observers.no_observer),
    "ntsmc": (surfaces.ntsm, reaching.switch, observers.no_observer),
    # boundary-layer variants (beyond SPEC §6): sign(s) replaced by sat(s/phi)
    "nftsmc_bl": (surfaces.linear_nftsm, reaching.boundary_layer(reaching.linear_plus_switch), observers.no_observer),
    "ftntsmc_bl": (surfaces.ntsm, reaching.boundary_layer(reaching.power_plus_switch), observers.no_observer),
    "ntsmc_bl": (surfaces.ntsm, reaching.boundary_layer(reaching.switch), observers.no_observer),
}
CONTROLLER_IDS = tuple(_TABLE)
H = sp.Symbol("h", positive=True)


@lru_cache(maxsize=None)
def controller(cid: str) -> Controller:
    """Compose controller ``cid`` (one of :data:`CONTROLLER_IDS`); composed once per process (each
    robot's step uses it, and it is the same for every robot)."""
    if cid not in _TABLE:
        raise ValueError(f"controller must be one of {', '.join(CONTROLLER_IDS)} (got {cid!r})")
    surface, law, obs = _TABLE[cid]
    return Controller(cid, surface(), law(), obs())


def state_symbols(ctrl: Controller, n: int) -> tuple[sp.Symbol, ...]:
    """Controller state entries, per state variable then per joint: z1_1, z1_2, z2_1, ..."""
    return tuple(sp.Symbol(f"{x.name}_{i + 1}", real=True) for x in ctrl.observer.state for i in range(n))


def param_symbols(ctrl: Controller, arm: RobotModel) -> tuple[sp.Symbol, ...]:
    """Step parameter vector: nominal arm, gains (surface, reaching, observer), then h (SPEC §7)."""
    return arm.params + ctrl.gains + (H,)


def step_spec(ctrl: Controller, arm: RobotModel) -> tuple[FunctionSpec, FunctionSpec]:
    """The discrete step and the initial state of ``ctrl`` on the nominal ``arm``.

    step(q, dq, qd, dqd, ddqd, x, p, tau_max) -> (tau, x_next, s, D_hat, tau_cmd):
    tau_cmd = N0 u + B0 q' + G0 (the nominal inverse dynamics at a = u, by Newton-Euler: O(n)),
    u = qd'' - D_hat + u_eq + u_r; the applied torque tau = min(max(tau_cmd, -tau_max), tau_max)
    (SPEC §9; tau_max = +inf: no limit, IEEE-exact); then one explicit Euler step of the observer
    with f0 = N0^-1 (tau - B0 q' - G0), then the observer's lower bounds.
    """
    n = arm.n
    q, dq = arm.q, arm.dq
    qd, dqd, ddqd = (joint_symbols(arm, k) for k in ("qd", "dqd", "ddqd"))
    x = state_symbols(ctrl, n)
    obs, surf, law = ctrl.observer, ctrl.surface, ctrl.reaching
    nx = len(obs.state)
    state = [{obs.state[k]: x[k * n + i] for k in range(nx)} for i in range(n)]   # per joint

    s, D_hat, u = [], [], []
    for i in range(n):
        e = {surfaces.E1: q[i] - qd[i], surfaces.E2: dq[i] - dqd[i]}
        s_i = surf.s.xreplace(e)
        d_i = obs.D_hat.xreplace({**state[i], observers.DQ: dq[i]})
        u_i = ddqd[i] - d_i + surf.u_eq.xreplace(e) + law.u_r.xreplace({reaching.S: s_i})
        s.append(s_i), D_hat.append(d_i), u.append(u_i)
    prog = Program(defs=arm.defs)
    u = sp.Matrix(prog.vec(u))
    tau_cmd = spatial.inverse_dynamics(prog, arm, u)
    tau_max = joint_symbols(arm, "tau_max")
    tau = sp.Matrix([sp.Min(sp.Max(tau_cmd[i], -tau_max[i], evaluate=False), tau_max[i], evaluate=False)
                     for i in range(n)])

    # f0(q, q', tau) = N0^-1 (tau - B0 q' - G0) of the APPLIED torque (SPEC §9), one LDL^T solve.
    # Unsaturated it equals u up to rounding (a test); it is computed from tau rather than as
    # u + N0^-1 (tau - tau_cmd) so that it stays bounded by the limits however large the command
    # (one absurd reference or sensor sample cannot corrupt the observer state).
    f0 = sp.Matrix(joint_symbols(arm, "f0_"))
    nxt = []
    for k, xs in enumerate(obs.state):
        for i in range(n):
            sub = {**state[i], observers.F0: f0[i], observers.DQ: dq[i]}
            v = x[k * n + i] + H * obs.rate[k].xreplace(sub)
            if xs in obs.lower_bounds:
                v = sp.Max(v, obs.lower_bounds[xs], evaluate=False)
            nxt.append(v)

    p = param_symbols(ctrl, arm)
    joint_inputs = tuple(joint_port(arm, k, v) for k, v in (("q", q), ("dq", dq), ("qd", qd), ("dqd", dqd), ("ddqd", ddqd)))
    outs = (("tau", tau), ("x_next", sp.Matrix(nxt) if nxt else sp.zeros(0, 1)), ("s", sp.Matrix(s)),
            ("D_hat", sp.Matrix(D_hat)), ("tau_cmd", tau_cmd))
    solves = ((tuple(f0), Solve(arm.N, tau - arm.h, symmetric=True)),) if nxt else ()
    step = FunctionSpec(
        f"{arm.name}_{ctrl.id}_step",
        f"One sample of controller {ctrl.id} on {arm.name} (SPEC §5, §9): applied tau, next state, s, D_hat, "
        "commanded tau.",
        joint_inputs + (Port("x", x), Port("p", p), joint_port(arm, "tau_max", tau_max)),
        outs, {"x_next": [v.name for v in x]}, solves=solves, defs=needed(prog.defs, matrices(outs, solves)))
    x0 = [obs.init[k].xreplace({observers.DQ: dq[i]}) for k in range(nx) for i in range(n)]
    init = FunctionSpec(
        f"{arm.name}_{ctrl.id}_init",
        f"Initial state of controller {ctrl.id} on {arm.name} from q(0), q'(0) (SPEC §5).",
        (joint_port(arm, "q", q), joint_port(arm, "dq", dq), Port("p", p)),
        (("x0", sp.Matrix(x0) if x0 else sp.zeros(0, 1)),),
        {"x0": [v.name for v in x]})
    return step, init
