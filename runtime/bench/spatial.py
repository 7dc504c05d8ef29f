"""Recursive baselines for serial robots (SPEC §8): Featherstone's articulated-body algorithm
(forward dynamics) and recursive Newton–Euler (inverse dynamics) in CasADi SX, built from the
kinematic chain a URDF model's manifest entry carries as plain data.

Spatial vectors are 6-vectors (angular; linear) at the frame origin in frame coordinates
(Featherstone, *Rigid Body Dynamics Algorithms*, ch. 2). Body k's frame is the frame of movable
joint k; the chain entry gives that joint frame in the parent body frame (``R``: its axes in the
parent's coordinates, ``p``: its origin) and the joint ``axis`` in the joint frame. The inertial
parameters are the runtime vector ``p_arm``: per body (m, m c, inertia about the body origin:
Ixx, Ixy, Iyy, Ixz, Iyz, Izz) as Pinocchio's ``toDynamicParameters``, then g; gravity acts along
the manifest's unit vector ``gravity``. Friction Fc tanh(q'/vs) + Fv q' is taken off tau, as in
the generated forward dynamics. Same inputs and outputs as ``<model>_dynamics_forward`` and
``<model>_dynamics_inverse``; no SymPy.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

PARAMS_PER_BODY = 10


def _skew(v):
    return ca.vertcat(ca.horzcat(0, -v[2], v[1]), ca.horzcat(v[2], 0, -v[0]), ca.horzcat(-v[1], v[0], 0))


def _axis_rotation(axis, q):
    """Rotation by angle q about the unit ``axis`` (Rodrigues), exact zeros kept symbolic zeros."""
    x, y, z = (float(a) for a in axis)
    c, s = ca.cos(q), ca.sin(q)
    t = 1 - c
    rows = [[t * x * x + c, t * x * y - s * z, t * x * z + s * y],
            [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
            [t * x * z - s * y, t * y * z + s * x, t * z * z + c]]
    if sum(a != 0 for a in (x, y, z)) == 1:                 # axis along a coordinate axis: exact
        k = [x, y, z].index(next(a for a in (x, y, z) if a != 0))
        sign = 1.0 if (x, y, z)[k] > 0 else -1.0
        i, j = [(1, 2), (2, 0), (0, 1)][k]
        rows = [[0.0] * 3 for _ in range(3)]
        rows[k][k] = 1.0
        rows[i][i], rows[j][j], rows[i][j], rows[j][i] = c, c, -sign * s, sign * s
    return ca.vertcat(*[ca.horzcat(*r) for r in rows])


def _snap(a) -> np.ndarray:
    a = np.asarray(a, float)
    return np.where(np.abs(a) < 1e-12, 0.0, np.where(np.abs(np.abs(a) - 1) < 1e-12, np.sign(a), a))


class _Link:
    """Pose of body k's frame in its parent's: ``E`` rotates parent coordinates into body
    coordinates, ``r`` is the body origin in parent coordinates; ``S`` the motion subspace."""

    def __init__(self, joint: dict, qk):
        R = ca.DM(_snap(joint["R"]))
        p = ca.DM(_snap(joint["p"]))
        axis = _snap(joint["axis"])
        if joint["type"] == "revolute":
            self.E = ca.mtimes(R, _axis_rotation(axis, qk)).T
            self.r = p
            self.S = ca.DM(np.r_[axis, 0, 0, 0])
        elif joint["type"] == "prismatic":
            self.E = R.T
            self.r = p + ca.mtimes(R, ca.DM(axis)) * qk
            self.S = ca.DM(np.r_[0, 0, 0, axis])
        else:
            raise ValueError(f"chain joint {joint.get('joint')!r}: type must be revolute or prismatic "
                             f"(got {joint['type']!r})")

    def motion(self, m):
        """Parent motion vector in body coordinates."""
        w = ca.mtimes(self.E, m[:3])
        return ca.vertcat(w, ca.mtimes(self.E, m[3:] - ca.cross(self.r, m[:3])))

    def force_to_parent(self, f):
        """Body force vector in parent coordinates."""
        n, fl = ca.mtimes(self.E.T, f[:3]), ca.mtimes(self.E.T, f[3:])
        return ca.vertcat(n + ca.cross(self.r, fl), fl)

    def inertia_to_parent(self, A, B, C):
        """A 6x6 (articulated) inertia [[A, B], [B^T, C]] (A, C symmetric 3x3) at the body origin
        in body coordinates, seen at the parent origin in parent coordinates: X^T I X in blocks,
        rotation first, then the shift by r; symmetric entries computed once."""
        Et = self.E.T
        A, B, C = _congruence(Et, A), ca.mtimes([Et, B, self.E]), _congruence(Et, C)
        rx = _skew(self.r)
        Bp = B + ca.mtimes(rx, C)
        Ap = _symmetric(lambda i, j: A[i, j] - ca.dot(B[i, :].T, rx[:, j]) + ca.dot(rx[i, :].T, Bp[j, :].T))
        return Ap, Bp, C


def _symmetric(entry):
    """The symmetric 3x3 matrix with upper-triangle entries ``entry(i, j)``, i <= j."""
    M = ca.SX(3, 3)
    for i in range(3):
        for j in range(i, 3):
            M[i, j] = M[j, i] = entry(i, j)
    return M


def _congruence(T, S):
    """T S T^T for a symmetric S (upper triangle computed, then mirrored)."""
    ST = ca.mtimes(S, T.T)
    return _symmetric(lambda i, j: ca.dot(T[i, :].T, ST[:, j]))


def _inertia_blocks(pk):
    """Spatial inertia [[A, B], [B^T, C]] at the body origin from (m, mc, Ixx, Ixy, Iyy, Ixz, Iyz,
    Izz): A the rotational inertia about the origin, B = [m c]x, C = m 1."""
    A = ca.vertcat(ca.horzcat(pk[4], pk[5], pk[7]), ca.horzcat(pk[5], pk[6], pk[8]), ca.horzcat(pk[7], pk[8], pk[9]))
    return A, _skew(pk[1:4]), pk[0] * ca.SX.eye(3)


def _inertia(pk):
    """6x6 spatial inertia at the body origin (see :func:`_inertia_blocks`)."""
    A, B, C = _inertia_blocks(pk)
    return ca.vertcat(ca.horzcat(A, B), ca.horzcat(B.T, C))


def _times(IA, m):
    """[[A, B], [B^T, C]] m."""
    A, B, C = IA
    return ca.vertcat(ca.mtimes(A, m[:3]) + ca.mtimes(B, m[3:]), ca.mtimes(B.T, m[:3]) + ca.mtimes(C, m[3:]))


def _cross_motion(v, m):
    w, vl = v[:3], v[3:]
    return ca.vertcat(ca.cross(w, m[:3]), ca.cross(w, m[3:]) + ca.cross(vl, m[:3]))


def _cross_force(v, f):
    w, vl = v[:3], v[3:]
    return ca.vertcat(ca.cross(w, f[:3]) + ca.cross(vl, f[3:]), ca.cross(w, f[3:]))


def _symbols(chain, friction: bool):
    n = len(chain)
    ins = [ca.SX.sym("q", n), ca.SX.sym("dq", n), ca.SX.sym("tau" if friction else "a", n),
           ca.SX.sym("p_arm", PARAMS_PER_BODY * n + 1)]
    if friction:
        ins.append(ca.SX.sym("p_friction", 2 * n + 1))
    return ins


def _base_acceleration(gravity, g):
    """a_0 = -a_gravity: the base accelerates upwards instead of gravity pulling the bodies."""
    return ca.vertcat(0, 0, 0, *[-float(u) * g for u in _snap(gravity)])


def friction_torque(dq, pf, n: int, index=None):
    """Fc tanh(q'/vs) + Fv q'; ``index`` gives the positions of (Fc_1..Fc_n, vs, Fv_1..Fv_n) in
    p_friction (default: that order, SPEC §7)."""
    ix = list(range(2 * n + 1)) if index is None else [int(i) for i in index]
    if sorted(ix) != list(range(2 * n + 1)):
        raise ValueError(f"friction index must be a permutation of 0..{2 * n} (got {ix})")
    vs = pf[ix[n]]
    return ca.vertcat(*[pf[ix[k]] * ca.tanh(dq[k] / vs) + pf[ix[n + 1 + k]] * dq[k] for k in range(n)])


def aba(chain: list[dict], gravity, name: str = "bench_aba", friction_index=None) -> ca.Function:
    """q'' = ABA(q, q', tau - friction) for the chain (Featherstone, Table 7.1); ``friction_index``
    as in :func:`friction_torque`."""
    q, dq, tau, p, pf = _symbols(chain, True)
    n = len(chain)
    links = [_Link(j, q[k]) for k, j in enumerate(chain)]
    u_tau = tau - friction_torque(dq, pf, n, friction_index)
    v, c, IA, pA = [], [], [], []
    for k, L in enumerate(links):
        vJ = L.S * dq[k]
        vk = vJ if k == 0 else L.motion(v[k - 1]) + vJ
        Ik = _inertia_blocks(p[PARAMS_PER_BODY * k:PARAMS_PER_BODY * (k + 1)])
        v.append(vk)
        c.append(_cross_motion(vk, vJ) if k else ca.SX.zeros(6))
        IA.append(Ik)
        pA.append(_cross_force(vk, _times(Ik, vk)))
    U, D, u = [None] * n, [None] * n, [None] * n
    for k in reversed(range(n)):
        S = links[k].S
        U[k] = _times(IA[k], S)
        D[k] = ca.dot(S, U[k])
        u[k] = u_tau[k] - ca.dot(S, pA[k])
        if k:
            Ud = U[k] / D[k]
            A, B, C = IA[k]
            Ua, Ul, Uda, Udl = U[k][:3], U[k][3:], Ud[:3], Ud[3:]
            Ia = (_symmetric(lambda i, j: A[i, j] - Ua[i] * Uda[j]), B - ca.mtimes(Ua, Udl.T),
                  _symmetric(lambda i, j: C[i, j] - Ul[i] * Udl[j]))
            pa = pA[k] + _times(Ia, c[k]) + Ud * u[k]
            Ap, Bp, Cp = links[k].inertia_to_parent(*Ia)
            A0, B0, C0 = IA[k - 1]
            IA[k - 1] = (A0 + Ap, B0 + Bp, C0 + Cp)
            pA[k - 1] = pA[k - 1] + links[k].force_to_parent(pa)
    a_prev, ddq = _base_acceleration(gravity, p[PARAMS_PER_BODY * n]), []
    for k, L in enumerate(links):
        ak = L.motion(a_prev) + c[k]
        ddq.append((u[k] - ca.dot(U[k], ak)) / D[k])
        a_prev = ak + L.S * ddq[-1]
    return ca.Function(name, [q, dq, tau, p, pf], [ca.vertcat(*ddq)],
                       ["q", "dq", "tau", "p_arm", "p_friction"], ["ddq"], {"cse": True})


def rnea(chain: list[dict], gravity, name: str = "bench_rnea") -> ca.Function:
    """tau = N(q) a + B(q, q') q' + G(q) by recursive Newton–Euler (Featherstone, Table 5.1)."""
    q, dq, a, p = _symbols(chain, False)
    n = len(chain)
    links = [_Link(j, q[k]) for k, j in enumerate(chain)]
    v_prev, a_prev = ca.SX.zeros(6), _base_acceleration(gravity, p[PARAMS_PER_BODY * n])
    f = []
    for k, L in enumerate(links):
        vJ = L.S * dq[k]
        vk = L.motion(v_prev) + vJ
        ak = L.motion(a_prev) + L.S * a[k] + _cross_motion(vk, vJ)
        Ik = _inertia(p[PARAMS_PER_BODY * k:PARAMS_PER_BODY * (k + 1)])
        f.append(ca.mtimes(Ik, ak) + _cross_force(vk, ca.mtimes(Ik, vk)))
        v_prev, a_prev = vk, ak
    tau = [None] * n
    for k in reversed(range(n)):
        tau[k] = ca.dot(links[k].S, f[k])
        if k:
            f[k - 1] = f[k - 1] + links[k].force_to_parent(f[k])
    return ca.Function(name, [q, dq, a, p], [ca.vertcat(*tau)], ["q", "dq", "a", "p_arm"], ["tau"], {"cse": True})
