"""Rigid-body algorithms on a serial :class:`~ftsmc.derive.robots.model.Chain`, in SymPy.

Spatial vectors are pairs of 3-vectors in the moving body's frame: motion ``(w, v)`` (angular
velocity, velocity of the frame origin) and force ``(n, f)`` (moment about the origin, force).
Every algorithm writes its intermediates into a :class:`~ftsmc.derive.program.Program`, so the
results stay small and shared. References: R. Featherstone, *Rigid Body Dynamics Algorithms*
(2008), ch. 5–6 (RNEA, CRBA); S. Echeandia and P. M. Wensing, "Numerical methods to compute the
Coriolis matrix and Christoffel symbols for rigid-body systems" (2021) for the Christoffel-
consistent B from body Jacobians.
"""
from __future__ import annotations

import sympy as sp

from .program import Program, derivative
from .robots.model import Body, Chain, RobotModel

Z3 = (sp.S.Zero,) * 3


def _add(a, b):
    return [x + y for x, y in zip(a, b)]


def _scale(a, k):
    return [x * k for x in a]


def _dot(a, b):
    return sum((x * y for x, y in zip(a, b)), sp.S.Zero)


def _cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _mul(R, v):
    return [sum((R[i][j] * v[j] for j in range(3)), sp.S.Zero) for i in range(3)]


def _tmul(R, v):
    return [sum((R[j][i] * v[j] for j in range(3)), sp.S.Zero) for i in range(3)]


def _rotation(axis, c, s):
    """Rodrigues: ``cos q 1 + sin q [axis]x + (1 - cos q) axis axis^T``."""
    x, y, z = axis
    K = [[0, -z, y], [z, 0, -x], [-y, x, 0]]
    return [[c * int(i == j) + s * K[i][j] + (1 - c) * axis[i] * axis[j] for j in range(3)] for i in range(3)]


def kinematics(prog: Program, chain: Chain, q) -> list[tuple[list, list]]:
    """Per joint k, the pose (R_k, p_k) of body k's frame in body k-1's frame at q_k."""
    out = []
    for jt, qk in zip(chain.joints, q):
        R0 = [list(r) for r in jt.R]
        if jt.type == "revolute":
            c, s = prog.let(sp.cos(qk)), prog.let(sp.sin(qk))
            R = [prog.vec(row) for row in (sp.Matrix(R0) * sp.Matrix(_rotation(jt.axis, c, s))).tolist()]
            p = list(jt.p)
        else:
            R = R0
            p = prog.vec(_add(jt.p, _scale(_mul(R0, jt.axis), qk)))
        out.append((R, p))
    return out


def _motion_in(R, p, m):
    """A motion vector of the parent's frame, in the child's frame."""
    w, v = m
    return _tmul(R, w), _tmul(R, _add(v, _cross(w, p)))


def _force_out(R, p, F):
    """A force of the child's frame, in the parent's frame."""
    n, f = F
    fp = _mul(R, f)
    return _add(_mul(R, n), _cross(p, fp)), fp


def _subspace(jt) -> tuple[list, list]:
    return (list(jt.axis), list(Z3)) if jt.type == "revolute" else (list(Z3), list(jt.axis))


def _cross_motion(a, b):
    (w, v), (w2, v2) = a, b
    return _cross(w, w2), _add(_cross(w, v2), _cross(v, w2))


def _cross_force(a, F):
    (w, v), (n, f) = a, F
    return _add(_cross(w, n), _cross(v, f)), _cross(w, f)


def _inertia_times(body: Body, m):
    w, v = m
    return _add(_mul(body.I, w), _cross(body.mc, v)), _add(_scale(v, body.m), _cross(w, body.mc))


def _let2(prog, pair):
    return prog.vec(pair[0]), prog.vec(pair[1])


def velocities(prog: Program, chain: Chain, kin, dq, ddq=None, gravity: bool = True):
    """Body velocities and spatial accelerations (gravity as an upward base acceleration)."""
    v = (list(Z3), list(Z3))
    a = (list(Z3), [-chain.g * d for d in chain.down] if gravity else list(Z3))
    vs, acc = [], []
    for k, (jt, (R, p)) in enumerate(zip(chain.joints, kin)):
        S = _subspace(jt)
        vJ = (_scale(S[0], dq[k]), _scale(S[1], dq[k]))
        w_in, v_in = _motion_in(R, p, v)
        v = _let2(prog, (_add(w_in, vJ[0]), _add(v_in, vJ[1])))
        aw, av = _motion_in(R, p, a)
        cw, cv = _cross_motion(v, vJ)
        qdd = ddq[k] if ddq is not None else sp.S.Zero
        a = _let2(prog, (_add(_add(aw, cw), _scale(S[0], qdd)), _add(_add(av, cv), _scale(S[1], qdd))))
        vs.append(v)
        acc.append(a)
    return vs, acc


def rnea(prog: Program, chain: Chain, kin, dq, ddq, gravity: bool = True) -> list[sp.Expr]:
    """Recursive Newton–Euler: ``tau = N(q) ddq + B(q, q') q' + G(q)`` in O(n), in its classical
    form (Luh, Walker and Paul 1980): per body the angular velocity w, angular acceleration al and
    the acceleration of the frame origin, then ``f = m a + al x mc + w x (w x mc)`` and
    ``n = I al + w x (I w) + mc x a`` about the origin. The origin's velocity is never needed, so
    this costs about 14 % fewer operations than the spatial form (:func:`velocities`; counted on
    the UR5, Panda and iiwa) for the same forces."""
    w, al = list(Z3), list(Z3)
    acc = [-chain.g * d for d in chain.down] if gravity else list(Z3)
    forces = []
    for k, (jt, body, (R, p)) in enumerate(zip(chain.joints, chain.bodies, kin)):
        axis = list(jt.axis)
        acc_in = _tmul(R, _add(acc, _add(_cross(al, p), _cross(w, _cross(w, p)))))
        w_in, al_in = prog.vec(_tmul(R, w)), _tmul(R, al)
        if jt.type == "revolute":
            w = prog.vec(_add(w_in, _scale(axis, dq[k])))
            al = prog.vec(_add(_add(al_in, _cross(w_in, _scale(axis, dq[k]))), _scale(axis, ddq[k])))
            acc = prog.vec(acc_in)
        else:                                       # the origin slides along axis: Coriolis 2 w x (axis q')
            w, al = w_in, prog.vec(al_in)
            acc = prog.vec(_add(_add(acc_in, _scale(_cross(w, axis), 2 * dq[k])), _scale(axis, ddq[k])))
        mc = list(body.mc)
        wmc, Iw = prog.vec(_cross(w, mc)), prog.vec(_mul(body.I, w))
        forces.append([_add(_add(_mul(body.I, al), _cross(w, Iw)), _cross(mc, acc)),
                       _add(_add(_scale(acc, body.m), _cross(al, mc)), _cross(w, wmc))])
    return _backward(prog, chain, kin, forces)


def _backward(prog, chain, kin, forces) -> list[sp.Expr]:
    n = len(chain.joints)
    tau = [sp.S.Zero] * n
    F = None
    for k in reversed(range(n)):
        Fk = forces[k] if F is None else [_add(forces[k][0], F[0]), _add(forces[k][1], F[1])]
        Fk = _let2(prog, Fk)
        S = _subspace(chain.joints[k])
        tau[k] = prog.let(_dot(S[0], Fk[0]) + _dot(S[1], Fk[1]))
        if k:
            F = _force_out(*kin[k], Fk)
    return tau


def transform_inertia(R, p, m, mc, I, prog=None, turn=None, R0=None):
    """Mass, first moment and rotational inertia about the parent's origin, in the parent's frame,
    of a body whose frame sits at (R, p) (parallel-axis theorem with first moments). With ``turn``
    (:func:`axis_turn`) and the constant ``R0`` (R = R0 Q): Q's double-angle congruence, then R0."""
    if turn is not None:
        k, i, j, c, s = turn[:5]
        t = [None] * 3
        t[k], t[i], t[j] = mc[k], prog.let(c * mc[i] - s * mc[j]), prog.let(s * mc[i] + c * mc[j])
        R, mc, I = R0, t, _turned(prog, turn, (I, _skew(Z3), I))[0]
    h = _mul(R, mc)
    RI = [[_dot(R[i], [I[k][j] for k in range(3)]) for j in range(3)] for i in range(3)]
    IR = [[_dot(RI[i], R[j]) for j in range(3)] for i in range(3)]          # R I R^T
    pp, ph = _dot(p, p), _dot(p, h)
    Ip = [[IR[i][j] + m * ((pp if i == j else 0) - p[i] * p[j]) + 2 * ph * int(i == j) - p[i] * h[j] - h[i] * p[j]
           for j in range(3)] for i in range(3)]
    return m, _add(h, _scale(p, m)), Ip


def crba(prog: Program, chain: Chain, kin, q=None) -> sp.Matrix:
    """Composite-rigid-body algorithm: the joint-space mass matrix N(q); with the joint angles
    ``q``, each composite inertia is turned by its joint as in :func:`transform_inertia`."""
    n = len(chain.joints)
    comp = [None] * n
    acc = None
    for k in reversed(range(n)):
        b = chain.bodies[k]
        m, mc, I = b.m, list(b.mc), [list(r) for r in b.I]
        if acc is not None:
            m = m + acc[0]
            mc = _add(mc, acc[1])
            I = [[I[i][j] + acc[2][i][j] for j in range(3)] for i in range(3)]
        m = prog.let(m)
        mc = prog.vec(mc)
        Il = [[None] * 3 for _ in range(3)]
        for i in range(3):
            for j in range(i, 3):
                Il[i][j] = Il[j][i] = prog.let(I[i][j])
        comp[k] = Body(b.name, m, tuple(mc), tuple(tuple(r) for r in Il))
        if k:
            turn = axis_turn(prog, chain.joints[k], q[k]) if q is not None else None
            acc = transform_inertia(*kin[k], m, mc, Il, prog, turn, [list(r) for r in chain.joints[k].R])
    N = sp.zeros(n, n)
    for i in range(n):
        F = _let2(prog, _inertia_times(comp[i], _subspace(chain.joints[i])))
        for j in range(i, -1, -1):
            S = _subspace(chain.joints[j])
            N[i, j] = N[j, i] = prog.let(_dot(S[0], F[0]) + _dot(S[1], F[1]))
            if j:
                F = _let2(prog, _force_out(*kin[j], F))
    return N


def _skew(a):
    return [[sp.S.Zero, -a[2], a[1]], [a[2], sp.S.Zero, -a[0]], [-a[1], a[0], sp.S.Zero]]


def _matmul(A, B):
    return [[sum((A[i][k] * B[k][j] for k in range(3)), sp.S.Zero) for j in range(3)] for i in range(3)]


def _transpose(A):
    return [[A[j][i] for j in range(3)] for i in range(3)]


def _sym(prog, entry):
    """The symmetric 3x3 matrix whose upper-triangle entries are ``entry(i, j)``, each one intermediate."""
    M = [[None] * 3 for _ in range(3)]
    for i in range(3):
        for j in range(i, 3):
            M[i][j] = M[j][i] = prog.let(entry(i, j))
    return M


def _full(prog, M):
    return [prog.vec(row) for row in M]


def _blocks_times(IA, m):
    """A spatial (articulated) inertia ``[[A, B], [B^T, C]]`` times the motion ``m = (w, v)``."""
    A, B, C = IA
    w, v = m
    return _add(_mul(A, w), _mul(B, v)), _add(_tmul(B, w), _mul(C, v))


def _rotated(prog, R, IA):
    """``R A R^T, R B R^T, R C R^T`` of an inertia's blocks (symmetric halves of A, C once)."""
    A, B, C = IA
    RA, RC = _matmul(R, A), _matmul(R, C)
    A1 = _sym(prog, lambda i, j: _dot(RA[i], R[j]))
    C1 = _sym(prog, lambda i, j: _dot(RC[i], R[j]))
    return A1, _full(prog, _matmul(_matmul(R, B), _transpose(R))), C1


def axis_turn(prog, jt, qk):
    """The joint rotation of a revolute joint whose axis is a coordinate axis ``sigma e_k``, as
    ``(k, i, j, c, s, ss, sc, c2)``: the plane (i, j) it turns, cos and sin of ``sigma q``, and
    s^2, c s and c^2 - s^2 for the double-angle congruence (each once); None for any other joint
    and where the constant rotation R0 is not a signed permutation (there the fused R = R0 Q of
    :func:`kinematics` costs fewer operations, as counted on the UR5)."""
    nz = [i for i, a in enumerate(jt.axis) if a != 0]
    if jt.type != "revolute" or len(nz) != 1 or any(x not in (0, 1, -1) for row in jt.R for x in row):
        return None
    k = nz[0]
    c, s = prog.let(sp.cos(qk)), prog.let(sp.sin(qk))
    s = s if jt.axis[k] > 0 else -s
    ss, sc = prog.let(s * s), prog.let(c * s)
    return k, (k + 1) % 3, (k + 2) % 3, c, s, ss, sc, prog.let(c * c - ss)


def _turned(prog, turn, IA):
    """``Q A Q^T, Q B Q^T, Q C Q^T`` for the rotation Q of :func:`axis_turn` in O(1) per block:
    the axis entry is unchanged, the cross column and row rotate as 2-vectors, and the plane's
    symmetric 2x2 part turns by the double angle (its skew part is invariant)."""
    k, i, j, c, s, ss, sc, c2 = turn

    def block(X, symmetric):
        Y = [[None] * 3 for _ in range(3)]
        Y[k][k] = X[k][k]
        Y[i][k], Y[j][k] = prog.let(c * X[i][k] - s * X[j][k]), prog.let(s * X[i][k] + c * X[j][k])
        if symmetric:
            Y[k][i], Y[k][j] = Y[i][k], Y[j][k]
            e, half = X[i][j], sp.S.Zero
        else:
            Y[k][i], Y[k][j] = prog.let(c * X[k][i] - s * X[k][j]), prog.let(s * X[k][i] + c * X[k][j])
            e, half = prog.let((X[i][j] + X[j][i]) / 2), prog.let((X[i][j] - X[j][i]) / 2)
        D = prog.let(X[i][i] - X[j][j])
        u = prog.let(D * ss + 2 * e * sc)
        Y[i][i], Y[j][j] = prog.let(X[i][i] - u), prog.let(X[j][j] + u)
        eij = prog.let(e * c2 + D * sc)
        Y[i][j], Y[j][i] = prog.let(eij + half), prog.let(eij - half)
        return Y
    A, B, C = IA
    return block(A, True), block(B, False), block(C, True)


def _inertia_to_parent(prog, R, p, IA, turn=None, R0=None):
    """``X^T I X`` of a body whose frame sits at (R, p) in its parent: the inertia seen at the
    parent's origin in the parent's frame (rotation, then the shift by p; symmetric halves once).
    With ``turn`` (:func:`axis_turn`) and the constant ``R0`` (R = R0 Q), the joint's turn Q by the
    double-angle congruence, then R0 (its exact zeros and ones fold away)."""
    A1, B1, C1 = _rotated(prog, R, IA) if turn is None else _rotated(prog, R0, _turned(prog, turn, IA))
    P = _skew(p)
    Bp = _full(prog, [[B1[i][j] + _dot(P[i], [C1[k][j] for k in range(3)]) for j in range(3)] for i in range(3)])
    Ap = _sym(prog, lambda i, j: A1[i][j] - _dot(B1[i], [P[k][j] for k in range(3)]) + _dot(P[i], Bp[j]))
    return Ap, Bp, C1


def _null(axis) -> set:
    """{i} when ``axis`` is the i-th coordinate axis (up to sign), else the empty set."""
    nz = [i for i, a in enumerate(axis) if a != 0]
    return set(nz) if len(nz) == 1 else set()


def aba(prog: Program, chain: Chain, kin, dq, tau, q=None) -> list[sp.Expr]:
    """Articulated-body algorithm (Featherstone 2008, Table 7.1): ``q''`` from tau in O(n), the
    articulated inertias as 3x3 blocks ``[[A, B], [B^T, C]]`` (A, C symmetric) in body frames;
    with the joint angles ``q``, each inertia is turned by its joint by :func:`_turned`."""
    n = len(chain.joints)
    vs, cs, IA, pA, S = [], [], [], [], [_subspace(jt) for jt in chain.joints]
    for k, (body, (R, p)) in enumerate(zip(chain.bodies, kin)):
        vJ = (_scale(S[k][0], dq[k]), _scale(S[k][1], dq[k]))
        if k:
            w_in, v_in = _motion_in(R, p, vs[-1])
            v = _let2(prog, (_add(w_in, vJ[0]), _add(v_in, vJ[1])))
            cs.append(_let2(prog, _cross_motion(v, vJ)))
        else:
            v = vJ
            cs.append((list(Z3), list(Z3)))
        vs.append(v)
        IA.append(([list(r) for r in body.I], _skew(body.mc), [[body.m if i == j else sp.S.Zero for j in range(3)]
                                                            for i in range(3)]))
        pA.append(_let2(prog, _cross_force(v, _inertia_times(body, v))))
    U, Dinv, u = [None] * n, [None] * n, [None] * n
    for k in reversed(range(n)):
        U[k] = _let2(prog, _blocks_times(IA[k], S[k]))
        Dinv[k] = prog.let(1 / (_dot(S[k][0], U[k][0]) + _dot(S[k][1], U[k][1])))
        u[k] = prog.let(tau[k] - _dot(S[k][0], pA[k][0]) - _dot(S[k][1], pA[k][1]))
        if not k:
            break
        (A, B, C), (Un, Uf) = IA[k], U[k]
        Udn, Udf = prog.vec(_scale(Un, Dinv[k])), prog.vec(_scale(Uf, Dinv[k]))
        za, zl = _null(S[k][0]), _null(S[k][1])      # Ia S = 0: an axis along a coordinate zeroes a row and column
        Ia = (_sym(prog, lambda i, j: 0 if za & {i, j} else A[i][j] - Un[i] * Udn[j]),
              _full(prog, [[0 if i in za or j in zl else B[i][j] - Un[i] * Udf[j] for j in range(3)] for i in range(3)]),
              _sym(prog, lambda i, j: 0 if zl & {i, j} else C[i][j] - Uf[i] * Udf[j]))
        Ic = _blocks_times(Ia, cs[k])
        pa = _let2(prog, ([pA[k][0][i] + Ic[0][i] + Udn[i] * u[k] for i in range(3)],
                          [pA[k][1][i] + Ic[1][i] + Udf[i] * u[k] for i in range(3)]))
        turn = axis_turn(prog, chain.joints[k], q[k]) if q is not None else None
        Ap, Bp, Cp = _inertia_to_parent(prog, *kin[k], Ia, turn, [list(r) for r in chain.joints[k].R])
        A0, B0, C0 = IA[k - 1]
        IA[k - 1] = tuple([[X[i][j] + Y[i][j] for j in range(3)] for i in range(3)]
                          for X, Y in ((A0, Ap), (B0, Bp), (C0, Cp)))
        fp = _force_out(*kin[k], pa)
        pA[k - 1] = _let2(prog, (_add(pA[k - 1][0], fp[0]), _add(pA[k - 1][1], fp[1])))
    a = (list(Z3), [-chain.g * d for d in chain.down])
    ddq = []
    for k, (R, p) in enumerate(kin):
        aw, av = _motion_in(R, p, a)
        a = _let2(prog, (_add(aw, cs[k][0]), _add(av, cs[k][1])))
        ddq.append(prog.let((u[k] - _dot(U[k][0], a[0]) - _dot(U[k][1], a[1])) * Dinv[k]))
        a = _let2(prog, (_add(a[0], _scale(S[k][0], ddq[k])), _add(a[1], _scale(S[k][1], ddq[k]))))
    return ddq


def jacobians(prog: Program, chain: Chain, kin):
    """Body Jacobians: per body k, the columns ``X_(k<-j) S_j`` (j <= k) in body k's frame."""
    cols, out = [], []
    for k, (jt, (R, p)) in enumerate(zip(chain.joints, kin)):
        cols = [_let2(prog, _motion_in(R, p, c)) for c in cols] + [_subspace(jt)]
        out.append(cols)
    return out


def coriolis(prog: Program, chain: Chain, kin, dq) -> sp.Matrix:
    """The Christoffel-consistent B(q, q'): ``sum_k J_k^T (I_k dJ_k + B_k(v_k) J_k)`` with
    ``B_k(v) u = 1/2 (v x* (I u) + I (v x u) + u x* (I v))`` (body frame; Echeandia–Wensing)."""
    n = len(chain.joints)
    B = [[sp.S.Zero] * n for _ in range(n)]
    for k, cols in enumerate(jacobians(prog, chain, kin)):
        body = chain.bodies[k]
        w_sum, v_sum = [sp.S.Zero] * 3, [sp.S.Zero] * 3
        for j, c in enumerate(cols):
            w_sum, v_sum = _add(w_sum, _scale(c[0], dq[j])), _add(v_sum, _scale(c[1], dq[j]))
        v = _let2(prog, (w_sum, v_sum))
        Iv = _let2(prog, _inertia_times(body, v))
        rel = (list(Z3), list(Z3))                      # sum over i > j of J_i dq_i
        dJ = [None] * len(cols)
        for j in reversed(range(len(cols))):
            cw, cv = _cross_motion(rel, cols[j])
            dJ[j] = ([-x for x in cw], [-x for x in cv])
            rel = (_add(rel[0], _scale(cols[j][0], dq[j])), _add(rel[1], _scale(cols[j][1], dq[j])))
            rel = _let2(prog, rel)
        for j, c in enumerate(cols):
            a1 = _inertia_times(body, dJ[j])
            t1 = _cross_force(v, _inertia_times(body, c))
            t2 = _inertia_times(body, _cross_motion(v, c))
            t3 = _cross_force(c, Iv)
            w = _let2(prog, ([a1[0][i] + (t1[0][i] + t2[0][i] + t3[0][i]) / 2 for i in range(3)],
                             [a1[1][i] + (t1[1][i] + t2[1][i] + t3[1][i]) / 2 for i in range(3)]))
            for i, ci in enumerate(cols):
                B[i][j] = B[i][j] + _dot(ci[0], w[0]) + _dot(ci[1], w[1])
    return sp.Matrix(n, n, lambda i, j: prog.let(B[i][j]))


def energy(prog: Program, chain: Chain, kin, dq) -> tuple[sp.Expr, sp.Expr]:
    """Kinetic energy ``1/2 sum v_k . I_k v_k`` and potential energy ``-g sum down . (m p + R m c)``
    (positions in the root frame)."""
    vs, _ = velocities(prog, chain, kin, dq, None, gravity=False)
    T = sp.S.Zero
    for body, v in zip(chain.bodies, vs):
        n, f = _inertia_times(body, v)
        T += (_dot(v[0], n) + _dot(v[1], f)) / 2
    Rw, pw = [[sp.S.One if i == j else sp.S.Zero for j in range(3)] for i in range(3)], list(Z3)
    V = sp.S.Zero
    for body, (R, p) in zip(chain.bodies, kin):
        pw = prog.vec(_add(pw, _mul(Rw, p)))
        Rw = [prog.vec(row) for row in (sp.Matrix(Rw) * sp.Matrix(R)).tolist()]
        com = _add(_scale(pw, body.m), _mul(Rw, body.mc))
        V += -chain.g * _dot(chain.down, com)
    return prog.let(T), prog.let(V)


def regressor(prog: Program, chain: Chain, kin, dq, ddq, pi: list[tuple]) -> sp.Matrix:
    """``Y(q, q', q'')`` with ``rnea(...) = Y pi``; ``pi[k]`` are body k's 10 inertial symbols
    (m, mcx, mcy, mcz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz), which its inertia must be linear in."""
    vs, acc = velocities(prog, chain, kin, dq, ddq, True)
    n = len(chain.joints)
    Y = sp.zeros(n, 10 * n)
    for k, (body, v, a) in enumerate(zip(chain.bodies, vs, acc)):
        Ia = _inertia_times(body, a)
        cn, cf = _cross_force(v, _inertia_times(body, v))
        F = _add(Ia[0], cn) + _add(Ia[1], cf)
        for c, sym in enumerate(pi[k]):
            col = prog.vec([derivative(e, sym) for e in F])
            Fc = (col[:3], col[3:])
            for j in range(k, -1, -1):
                S = _subspace(chain.joints[j])
                Y[j, 10 * k + c] = prog.let(_dot(S[0], Fc[0]) + _dot(S[1], Fc[1]))
                if j:
                    Fc = _let2(prog, _force_out(*kin[j], Fc))
    return Y


def inverse_dynamics(prog: Program, robot: RobotModel, a) -> sp.Matrix:
    """``tau = N(q) a + B(q, q') q' + G(q)`` of ``robot`` by Newton–Euler, in ``prog`` (which may
    extend the robot's own program: its kinematics are then reused).

    Where ``prog`` is the robot's program extended by nothing but the definitions of the
    accelerations (a controller's u), the recursion is built once per robot and acceleration
    symbols (:attr:`RobotModel.shared`) and its definitions are appended: the same program, under
    the same names, as building it again (a robot's ten controllers share one)."""
    a = [prog.let(x) for x in a]
    k = len(robot.defs)
    bound = tuple(s for s, _ in prog.defs[k:])
    if len(prog.defs) < k or any(x is not y for x, y in zip(prog.defs, robot.defs)) or not set(bound) <= set(a):
        return sp.Matrix(rnea(prog, robot.chain, kinematics(prog, robot.chain, robot.q), robot.dq, a))
    key = ("inverse_dynamics", prog.prefix, tuple(a), bound)          # the names depend on the prefix
    if key not in robot.shared:
        p = Program(prog.prefix, robot.defs + tuple((s, sp.Dummy()) for s in bound))   # the names prog would give
        tau = rnea(p, robot.chain, kinematics(p, robot.chain, robot.q), robot.dq, a)
        robot.shared[key] = (sp.Matrix(tau), tuple(p.defs[k + len(bound):]))
    tau, defs = robot.shared[key]
    prog.extend(defs)
    return tau.copy()
