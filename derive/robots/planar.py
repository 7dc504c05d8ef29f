"""The planar n-link revolute arm of SPEC §1 (joint axes along z, gravity along -y)."""
from __future__ import annotations

import sympy as sp

from ..dynamics import coriolis_vector, lagrangian
from .model import Body, Chain, Joint, ModelError, RobotModel, friction

MAX_LINKS = 8       # derive-all --arm bound: time grows ~2-4x per link (6:dm 8 s, 8:dm 198 s on the 2-core CI machine)


def _vec(prefix: str, n: int, **assumptions) -> tuple[sp.Symbol, ...]:
    return tuple(sp.Symbol(f"{prefix}{i + 1}", **assumptions) for i in range(n))


def model_name(n_links: int, point_mass: bool) -> str:
    """Generated-code name of an arm: ``arm2pm`` (point mass) or ``arm3dm`` (distributed mass)."""
    return f"arm{n_links}{'pm' if point_mass else 'dm'}"


def planar_params(n_links: int, point_mass: bool) -> tuple[sp.Symbol, ...]:
    """The arm's parameters in SPEC §7's order: m, l (then r, I with distributed mass), g; known
    without deriving the arm (derive-all checks a scenario's gains against them first)."""
    m, l = _vec("m", n_links, positive=True), _vec("l", n_links, positive=True)
    extra = () if point_mass else _vec("r", n_links, positive=True) + _vec("I", n_links, positive=True)
    return m + l + extra + (sp.Symbol("g", positive=True),)


def planar_arm(n_links: int = 2, point_mass: bool = True) -> RobotModel:
    """Link i has mass m_i, length l_i, centre of mass at r_i from its joint and inertia I_i
    about it; ``point_mass=True`` sets r_i = l_i, I_i = 0 (the paper's arm for n = 2).

    N, B, G come from the Lagrangian (closed forms with collected trig terms); the chain of the
    same arm (link lengths symbolic) serves the recursive inverse dynamics."""
    if not isinstance(n_links, int) or isinstance(n_links, bool) or not 1 <= n_links <= MAX_LINKS:
        raise ModelError(f"n_links must be an integer in 1..{MAX_LINKS} (got {n_links!r})")
    n = n_links
    q, dq = _vec("q", n, real=True), _vec("dq", n, real=True)
    params = planar_params(n, point_mass)
    m, l, g = params[:n], params[n:2 * n], params[-1]
    r, inertia = (l, (sp.S.Zero,) * n) if point_mass else (params[2 * n:3 * n], params[3 * n:4 * n])

    theta = [sum(q[: i + 1]) for i in range(n)]          # absolute link angles
    omega = [sum(dq[: i + 1]) for i in range(n)]
    T, V = sp.S.Zero, sp.S.Zero
    for i in range(n):
        x = sum(l[j] * sp.cos(theta[j]) for j in range(i)) + r[i] * sp.cos(theta[i])
        y = sum(l[j] * sp.sin(theta[j]) for j in range(i)) + r[i] * sp.sin(theta[i])
        vx = sum(sp.diff(x, qk) * dqk for qk, dqk in zip(q, dq))
        vy = sum(sp.diff(y, qk) * dqk for qk, dqk in zip(q, dq))
        T += sp.Rational(1, 2) * m[i] * (vx**2 + vy**2) + sp.Rational(1, 2) * inertia[i] * omega[i] ** 2
        V += m[i] * g * y
    N, B, G = lagrangian(T, V, q, dq)

    one, zero = sp.S.One, sp.S.Zero
    eye = ((one, zero, zero), (zero, one, zero), (zero, zero, one))
    joints = tuple(Joint(f"joint{i + 1}", "revolute", eye, (l[i - 1] if i else zero, zero, zero), (zero, zero, one))
                   for i in range(n))
    # about the joint: only Izz enters a planar motion (all axes parallel)
    bodies = tuple(Body(f"link{i + 1}", m[i], (m[i] * r[i], zero, zero),
                        ((zero,) * 3, (zero,) * 3, (zero, zero, inertia[i] + m[i] * r[i] ** 2))) for i in range(n))
    chain = Chain(joints, bodies, (zero, -one, zero), g)
    fp, F = friction([j.name for j in joints], dq, planar=True)
    return RobotModel(model_name(n, point_mass), "planar", tuple(j.name for j in joints), q, dq, params, fp, F,
                      chain, (), T, V, N, B, G, coriolis_vector(B, dq) + G,
                      info={"point_mass": point_mass, "source": "planar"})
