"""Forward kinematics and the tip Jacobian of a URDF robot, in NumPy, from the chain its manifest
records (SPEC §8: joint k's frame at (R, p) in body k-1's frame, q along ``axis``; the tip link at
``tip_pose`` in the last body's frame). Used to keep a scenario's reference away from
singularities (SPEC §11); checked against Pinocchio in the tests.
"""
from __future__ import annotations

import numpy as np

from .robot import Robot


def _rotation(axis: np.ndarray, angle) -> np.ndarray:
    """Rodrigues: rotations by each of ``angle`` (shape (m,)) about the unit ``axis``, shape (m, 3, 3)."""
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    angle = np.asarray(angle, float)[:, None, None]
    return np.eye(3) + np.sin(angle) * K + ((1 - np.cos(angle)) * K) @ K


def jacobian(robot: Robot, q) -> np.ndarray:
    """The 6 x n geometric Jacobian of the tip (rows: linear velocity of the tip point, then
    angular velocity, both in the root frame); for a stack of configurations ``q`` (m x n), the
    m Jacobians (m x 6 x n) in one pass (the scenario rules check hundreds at a time)."""
    chain = robot.entry["chain"]
    tip = robot.entry.get("tip_pose", {"R": np.eye(3).tolist(), "p": [0.0, 0.0, 0.0]})
    Q = np.asarray(q, float)
    single = Q.ndim == 1
    Q = np.atleast_2d(Q)
    m = Q.shape[0]
    R, o = np.broadcast_to(np.eye(3), (m, 3, 3)), np.zeros((m, 3))
    J = np.zeros((m, 6, len(chain)))
    origins = []
    for k, (joint, qk) in enumerate(zip(chain, Q.T)):
        o = o + R @ np.asarray(joint["p"], float)
        R = R @ np.asarray(joint["R"], float)
        a = np.asarray(joint["axis"], float)
        J[:, 3:, k] = R @ a
        origins.append(o)
        if joint["type"] == "prismatic":
            o = o + (R @ (a * qk[:, None])[:, :, None])[:, :, 0]
        else:
            R = R @ _rotation(a, qk)
    p_tip = o + R @ np.asarray(tip["p"], float)
    for k, (joint, ok) in enumerate(zip(chain, origins)):
        z = J[:, 3:, k].copy()
        if joint["type"] == "prismatic":
            J[:, :3, k], J[:, 3:, k] = z, 0.0
        else:
            J[:, :3, k] = np.cross(z, p_tip - ok)
    return J[0] if single else J


def generic_rank(robot: Robot, rows: slice, samples: int = 20, seed: int = 0) -> int:
    """The rank of the Jacobian ``rows`` at random configurations (a planar arm's translational
    Jacobian has rank 2 everywhere: that is its full rank, not a singularity)."""
    rng = np.random.default_rng(seed)
    return max(np.linalg.matrix_rank(jacobian(robot, rng.uniform(-np.pi, np.pi, robot.n))[rows], tol=1e-9)
               for _ in range(samples))


def rows_for(robot: Robot) -> slice:
    """SPEC §11: the full 6 x n Jacobian, or its translational rows for n < 6."""
    return slice(0, 6) if robot.n >= 6 else slice(0, 3)


def conditioning(robot: Robot, q, rows: slice, rank: int):
    """sigma_rank / sigma_max of the Jacobian ``rows`` at q (0: a singular configuration); for a
    stack of configurations (m x n), the m values."""
    s = np.linalg.svd(jacobian(robot, q)[..., rows, :], compute_uv=False)
    top = s[..., 0]
    c = np.where(top > 0, s[..., rank - 1] / np.where(top > 0, top, 1.0), 0.0)
    return float(c) if np.ndim(q) == 1 else c
