"""An equivalent chain with fewer operations (issue 26): what the baked functions are derived from.

Two exact rewrites of a chain, classical in symbolic robot dynamics (W. Khalil and J.-F.
Kleinfinger, "Minimum operations and minimum parameters of the dynamic models of tree structure
robots", IEEE J. Robotics and Automation 1987; M. Gautier and W. Khalil, "Direct calculation of
minimum set of inertial parameters of serial robots", IEEE T-RA 1990):

- **Frames slid along their joint axes.** Moving a joint's frame along its own axis by a constant
  changes nothing of the motion, only where the offsets sit: the frame's offset ``p_k`` gains
  ``d_k R0_k axis_k`` and its child's ``p_(k+1)`` loses ``d_k axis_k``. The slides are chosen (a
  small dynamic programme over the values that zero an entry) to leave the fewest nonzero offset
  entries; each body is re-expressed about its frame's new origin. The pybullet iiwa: 7 → 3.
- **Inertial parameters regrouped.** The part of a body that lies on its revolute joint's axis
  (its mass, its first moment along the axis and an inertia ``alpha (E - a a^T)``) does not move
  when the joint turns; it moves with the parent, so it is added to the parent (the first body's
  is fixed to the base and drops out). What remains of the body has no mass, no first moment
  along the axis and one zero diagonal entry, so Newton–Euler and the composite inertias multiply
  by fewer parameters. Bodies are processed from the tip, so each parent passes on what it got.

The reduced chain gives the same N(q), B(q, q'), G(q) and inverse and forward dynamics as the
URDF's, to rounding; its bodies are expressions of the same parameter symbols, folded to numbers
when baked. The baked functions (``derive.baked``) are derived from it; of the functions with the
parameters as inputs, the inverse dynamics is derived from whichever chain gives fewer
instructions (the regrouped parameters are then computed in the function). The plant
(``dynamics_forward``) and the controllers keep the URDF's own frames and parameters, whose
rounding the committed results carry.
"""
from __future__ import annotations

from dataclasses import replace

import sympy as sp

from .. import spatial
from .model import Body, Chain, RobotModel

EYE = tuple(tuple(sp.S.One if i == j else sp.S.Zero for j in range(3)) for i in range(3))


def reduced(robot: RobotModel) -> RobotModel:
    """``robot`` with its chain :func:`slid` and :func:`regrouped` and its dynamics derived again
    from that chain (same name, ports, parameters and defaults; URDF robots only). Made once per
    robot (kept in :attr:`RobotModel.shared`): the unbaked and the baked functions both use it."""
    if "reduced" not in robot.shared:
        from .urdf import spatial_model
        chain = regrouped(slid(robot.chain))
        model = spatial_model(robot.name, robot.joints, robot.q, robot.dq, robot.params, robot.friction_params,
                              robot.F, chain)
        robot.shared["reduced"] = replace(model, defaults=robot.defaults, info=robot.info, files=robot.files)
    return robot.shared["reduced"]


def _axis_in_parent(jt) -> list:
    return [sum((r[c] * jt.axis[c] for c in range(3)), sp.S.Zero) for r in jt.R]


def _nonzero(v) -> int:
    return sum(1 for x in v if x != 0)


def _offset(J, k, d_prev, d) -> list:
    """Joint ``k``'s offset once its frame slides by ``d`` and its parent's by ``d_prev``."""
    e, a = J[k - 1].axis if k else (0, 0, 0), _axis_in_parent(J[k])      # a: joint k's axis in frame k-1
    return [J[k].p[i] - d_prev * e[i] + d * a[i] for i in range(3)]


def slides(chain: Chain) -> list:
    """Per joint, the slide ``d_k`` of its frame along its axis that leaves the fewest nonzero
    offset entries over the chain (ties: the first candidate, no slide first)."""
    J = chain.joints
    n = len(J)
    offset = lambda k, d_prev, d: _offset(J, k, d_prev, d)                                  # noqa: E731

    best = [(sp.S.Zero, 0, [])]                             # (d_(k-1), cost so far, slides so far)
    for k in range(n):
        cands = [sp.S.Zero]
        for d_prev, _, _ in best:                            # zero the entry along this joint's axis
            cands.append(-sum(x * y for x, y in zip(offset(k, d_prev, 0), _axis_in_parent(J[k]))))
        if k + 1 < n:                                        # zero the child's entry along this axis
            cands.append(sum(x * y for x, y in zip(J[k + 1].p, J[k].axis)))
        step = []
        for d in dict.fromkeys(cands):
            cost, path = min(((c + _nonzero(offset(k, d_prev, d)), path) for d_prev, c, path in best),
                             key=lambda t: t[0])
            step.append((d, cost, path + [d]))
        best = step
    return min(best, key=lambda t: t[1])[2]


def slid(chain: Chain) -> Chain:
    """``chain`` with every frame moved along its joint axis by :func:`slides`."""
    ds = slides(chain)
    joints, bodies = [], []
    for k, (jt, b, d) in enumerate(zip(chain.joints, chain.bodies, ds)):
        p = _offset(chain.joints, k, ds[k - 1] if k else 0, d)
        joints.append(replace(jt, p=tuple(sp.S.Zero if x == 0 else x for x in p)))
        if d != 0:
            m, mc, I = spatial.transform_inertia(EYE, [-d * x for x in jt.axis], b.m, list(b.mc), b.I)
            b = Body(b.name, m, tuple(mc), tuple(tuple(r) for r in I))
        bodies.append(b)
    return replace(chain, joints=tuple(joints), bodies=tuple(bodies))


def regrouped(chain: Chain) -> Chain:
    """``chain`` with each revolute body's part on its coordinate axis moved to its parent."""
    bodies = list(chain.bodies)
    for k in reversed(range(len(bodies))):
        jt, b = chain.joints[k], bodies[k]
        nz = [i for i, x in enumerate(jt.axis) if x != 0]
        if jt.type != "revolute" or len(nz) != 1:
            continue
        ax = nz[0]
        i, j = (ax + 2) % 3, (ax + 1) % 3
        alpha, beta, m = b.I[i][i], b.mc[ax], b.m
        I = [list(r) for r in b.I]
        I[i][i], I[j][j] = sp.S.Zero, I[j][j] - alpha
        mc = list(b.mc)
        mc[ax] = sp.S.Zero
        bodies[k] = Body(b.name, sp.S.Zero, tuple(mc), tuple(tuple(r) for r in I))
        if k == 0:                                          # on the first axis: fixed to the base
            continue
        on_axis = [[alpha if r == c != ax else sp.S.Zero for c in range(3)] for r in range(3)]
        m2, mc2, I2 = spatial.transform_inertia(jt.R, list(jt.p), m, [beta if r == ax else 0 for r in range(3)],
                                                on_axis)
        P = bodies[k - 1]
        bodies[k - 1] = Body(P.name, P.m + m2, tuple(x + y for x, y in zip(P.mc, mc2)),
                             tuple(tuple(P.I[r][c] + I2[r][c] for c in range(3)) for r in range(3)))
    return replace(chain, bodies=tuple(bodies))
