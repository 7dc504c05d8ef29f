"""Forward-dynamics contenders for the planar arm of SPEC §1: a recursive ABA in CasADi SX, the
generator's ablations, the closed-form 2-link arm and hand-written NumPy, SymPy ``lambdify``.

SymPy is imported only inside the functions that need it (ablations, lambdify), so importing
this module keeps the runtime free of SymPy."""
from __future__ import annotations

import functools

import casadi as ca
import numpy as np


def n_arm_params(n: int, point_mass: bool) -> int:
    return 2 * n + 1 if point_mass else 4 * n + 1


def split_params(p, n: int, point_mass: bool):
    """[m1..mn, l1..ln, (r1..rn, I1..In,) g] -> m, l, r, I, g (point mass: r = l, I = 0)."""
    m, l = [p[i] for i in range(n)], [p[n + i] for i in range(n)]
    if point_mass:
        return m, l, l, [0.0] * n, p[2 * n]
    return m, l, [p[2 * n + i] for i in range(n)], [p[3 * n + i] for i in range(n)], p[4 * n]


def casadi_recursive(n: int, point_mass: bool) -> ca.Function:
    """Articulated-body algorithm for the planar arm of SPEC §1, in CasADi SX (planar spatial algebra).

    Motion vectors are (omega_z, v_x, v_y) at the frame origin, forces (n_z, f_x, f_y). Frame i sits
    at joint i with x along link i; X_i maps motion from frame i-1 to frame i (rotation q_i, offset
    l_(i-1) along x); the link inertia is [[I + m r^2, 0, m r], [0, m, 0], [m r, 0, m]]; gravity
    enters as the base acceleration (0, 0, g). Friction is taken off tau, like the generated code.
    Same inputs and output as ``<model>_dynamics_forward``.
    """
    q, dq, tau = ca.SX.sym("q", n), ca.SX.sym("dq", n), ca.SX.sym("tau", n)
    p, pf = ca.SX.sym("p_arm", n_arm_params(n, point_mass)), ca.SX.sym("p_friction", 2 * n + 1)
    m, l, r, inertia, g = split_params(p, n, point_mass)
    X, c, IA, pA = [], [], [], []
    v_parent = ca.SX.zeros(3)
    for i in range(n):
        cq, sq = ca.cos(q[i]), ca.sin(q[i])
        px = l[i - 1] if i else 0
        Xi = ca.SX.zeros(3, 3)
        Xi[0, 0] = 1
        Xi[1, 0], Xi[1, 1], Xi[1, 2] = sq * px, cq, sq
        Xi[2, 0], Xi[2, 1], Xi[2, 2] = cq * px, -sq, cq
        v = ca.mtimes(Xi, v_parent)
        v[0] += dq[i]
        mr = m[i] * r[i]
        Ii = ca.SX.zeros(3, 3)
        Ii[0, 0], Ii[0, 2], Ii[2, 0], Ii[1, 1], Ii[2, 2] = inertia[i] + mr * r[i], mr, mr, m[i], m[i]
        hm = ca.mtimes(Ii, v)
        X.append(Xi)
        c.append(ca.vertcat(0, v[2] * dq[i], -v[1] * dq[i]))                       # v x (S dq_i)
        IA.append(Ii)
        pA.append(ca.vertcat(v[1] * hm[2] - v[2] * hm[1], -v[0] * hm[2], v[0] * hm[1]))  # v x* (I v)
        v_parent = v
    U, D, u = [None] * n, [None] * n, [None] * n
    for i in reversed(range(n)):
        U[i], D[i] = IA[i][:, 0], IA[i][0, 0]
        u[i] = tau[i] - (pf[i] * ca.tanh(dq[i] / pf[n]) + pf[n + 1 + i] * dq[i]) - pA[i][0]
        if i > 0:
            Ia = IA[i] - ca.mtimes(U[i], U[i].T) / D[i]
            pa = pA[i] + ca.mtimes(Ia, c[i]) + U[i] * u[i] / D[i]
            IA[i - 1] = IA[i - 1] + ca.mtimes([X[i].T, Ia, X[i]])
            pA[i - 1] = pA[i - 1] + ca.mtimes(X[i].T, pa)
    a_parent, ddq = ca.vertcat(0, 0, g), []
    for i in range(n):
        a = ca.mtimes(X[i], a_parent) + c[i]
        ddq.append((u[i] - ca.dot(U[i], a)) / D[i])
        a[0] += ddq[-1]
        a_parent = a
    name = f"bench_aba_{'pm' if point_mass else 'dm'}{n}"
    return ca.Function(name, [q, dq, tau, p, pf], [ca.vertcat(*ddq)],
                       ["q", "dq", "tau", "p_arm", "p_friction"], ["ddq"], {"cse": True})


@functools.cache
def _arm(n: int, point_mass: bool):
    """The derived planar arm (SymPy), once per process."""
    from ftsmc.derive.robots import planar_arm
    return planar_arm(n, point_mass=point_mass)


# Ablations of the generator's forward-dynamics form (ftsmc.derive.functions.forward_spec): each
# undoes one of the choices the generated code makes; "ablation_plain" undoes all three.
ABLATIONS = {"ablation_generic_solve": {"solver": "generic"},
             "ablation_relative_trig": {"trig": "relative"},
             "ablation_coriolis_product": {"coriolis": "product"},
             "ablation_plain": {"solver": "generic", "trig": "relative", "coriolis": "product"}}


def ablation(n: int, point_mass: bool, key: str) -> ca.Function:
    """The forward dynamics with the choices of ``ABLATIONS[key]`` (SymPy, imported here)."""
    from ftsmc.derive.bridge import to_casadi
    from ftsmc.derive.functions import forward_spec
    return to_casadi(forward_spec(_arm(n, point_mass), name=f"bench_{key}_{n}", **ABLATIONS[key]))


def two_link_nbg(q, dq, p):
    """The paper's 2-link point-mass arm, closed form of SPEC §1: (N11, N12, N22), B q', G."""
    m1, m2, l1, l2, g = p
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    n12 = m2 * l2 * l2 + m2 * l1 * l2 * c2
    n11, n22 = (m1 + m2) * l1 * l1 + m2 * l2 * l2 + 2 * m2 * l1 * l2 * c2, m2 * l2 * l2
    k = m2 * l1 * l2 * s2
    c12 = np.cos(q[0] + q[1])
    Bdq = np.array([k * (-dq[1] * dq[0] - (dq[0] + dq[1]) * dq[1]), k * dq[0] * dq[0]])
    G = np.array([(m1 + m2) * l1 * g * np.cos(q[0]) + m2 * l2 * g * c12, m2 * l2 * g * c12])
    return (n11, n12, n22), Bdq, G


def two_link_forward(q, dq, tau, p, pf):
    """Hand-written NumPy q'' of the paper's 2-link arm (:func:`two_link_nbg`), friction, and the
    2x2 solve by its explicit inverse."""
    (n11, n12, n22), Bdq, G = two_link_nbg(q, dq, p)
    rhs = np.asarray(tau) - Bdq - G - (pf[:2] * np.tanh(dq / pf[2]) + pf[3:] * dq)
    return np.array([n22 * rhs[0] - n12 * rhs[1], n11 * rhs[1] - n12 * rhs[0]]) / (n11 * n22 - n12 * n12)


def numpy_forward(n: int, point_mass: bool, closed_form: bool = True):
    """Hand-written NumPy forward dynamics of the planar arm: :func:`two_link_forward` for the
    paper's arm (n = 2, point mass), otherwise the Jacobians of the centres of mass.

    With theta = cumsum(q) and A[i, k] the lever of link k towards the centre of mass of link i
    (l_k for k < i, r_i for k = i): J_i[:, j] = sum_(k >= j) A[i, k] (-sin theta_k, cos theta_k),
    N = sum m_i J_i^T J_i + L^T diag(I) L, bias = sum m_i J_i^T (Jdot_i q' + (0, g)), and
    q'' = solve(N, tau - bias - F).
    """
    if n == 2 and point_mass and closed_form:
        return two_link_forward
    tri = np.tril(np.ones((n, n)))
    strict = np.tril(np.ones((n, n)), -1)

    def forward(q, dq, tau, p, pf):
        p = np.asarray(p, float)
        m, l = p[:n], p[n:2 * n]
        if point_mass:
            r, g = l, p[2 * n]
        else:
            r, inertia, g = p[2 * n:3 * n], p[3 * n:4 * n], p[4 * n]
        th, om = np.cumsum(q), np.cumsum(dq)
        A = strict * l + np.diag(r)
        s, c = np.sin(th), np.cos(th)
        Jx = np.cumsum((A * -s)[:, ::-1], axis=1)[:, ::-1]
        Jy = np.cumsum((A * c)[:, ::-1], axis=1)[:, ::-1]
        mJx, mJy = m[:, None] * Jx, m[:, None] * Jy
        N = Jx.T @ mJx + Jy.T @ mJy
        if not point_mass:
            N += tri.T @ (inertia[:, None] * tri)
        w2 = om * om
        bias = mJx.T @ -(A @ (c * w2)) + mJy.T @ (g - A @ (s * w2))
        fric = pf[:n] * np.tanh(dq / pf[n]) + pf[n + 1:] * dq
        return np.linalg.solve(N, tau - bias - fric)

    return forward


def lambdify_forward(n: int, point_mass: bool):
    """SymPy ``lambdify(cse=True)`` of the derived N and right-hand side, then ``numpy.linalg.solve``."""
    import sympy as sp

    from ftsmc.derive.functions import dynamics_specs

    arm = _arm(n, point_mass)
    spec = next(s for s in dynamics_specs(arm) if s.name.endswith("_forward"))
    solve = spec.outputs[0][1]
    args = [s for port in spec.inputs for s in port.symbols]
    f = sp.lambdify(args, [solve.A, solve.b], modules="numpy", cse=True)

    def forward(q, dq, tau, p, pf):
        A, b = f(*q, *dq, *tau, *p, *pf)
        return np.linalg.solve(A, b).ravel()

    return forward

