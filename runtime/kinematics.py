"""Forward kinematics and the tip Jacobian of a URDF robot, in NumPy, from the chain its manifest
records (SPEC §8: joint k's frame at (R, p) in body k-1's frame, q along ``axis``; the tip link at
``tip_pose`` in the last body's frame). Used to keep a scenario's reference away from
singularities (SPEC §11); checked against Pinocchio in the tests.
"""
from __future__ import annotations

import numpy as np

from .robot import Robot


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues: rotation by ``angle`` about the unit ``axis``."""
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def jacobian(robot: Robot, q) -> np.ndarray:
    """The 6 x n geometric Jacobian of the tip (rows: linear velocity of the tip point, then
    angular velocity, both in the root frame)."""
    chain = robot.entry["chain"]
    tip = robot.entry.get("tip_pose", {"R": np.eye(3).tolist(), "p": [0.0, 0.0, 0.0]})
    R, o = np.eye(3), np.zeros(3)
    axes, origins, kinds = [], [], []
    for joint, qk in zip(chain, np.asarray(q, float)):
        o = o + R @ np.asarray(joint["p"], float)
        R = R @ np.asarray(joint["R"], float)
        a = np.asarray(joint["axis"], float)
        axes.append(R @ a)
        origins.append(o.copy())
        kinds.append(joint["type"])
        if joint["type"] == "prismatic":
            o = o + R @ (a * qk)
        else:
            R = R @ _rotation(a, qk)
    p_tip = o + R @ np.asarray(tip["p"], float)
    J = np.zeros((6, len(chain)))
    for k, (z, ok, kind) in enumerate(zip(axes, origins, kinds)):
        J[:, k] = np.r_[z, 0, 0, 0] if kind == "prismatic" else np.r_[np.cross(z, p_tip - ok), z]
    return J


def generic_rank(robot: Robot, rows: slice, samples: int = 20, seed: int = 0) -> int:
    """The rank of the Jacobian ``rows`` at random configurations (a planar arm's translational
    Jacobian has rank 2 everywhere: that is its full rank, not a singularity)."""
    rng = np.random.default_rng(seed)
    return max(np.linalg.matrix_rank(jacobian(robot, rng.uniform(-np.pi, np.pi, robot.n))[rows], tol=1e-9)
               for _ in range(samples))


def rows_for(robot: Robot) -> slice:
    """SPEC §11: the full 6 x n Jacobian, or its translational rows for n < 6."""
    return slice(0, 6) if robot.n >= 6 else slice(0, 3)


def conditioning(robot: Robot, q, rows: slice, rank: int) -> float:
    """sigma_rank / sigma_max of the Jacobian ``rows`` at q (0: a singular configuration)."""
    s = np.linalg.svd(jacobian(robot, q)[rows], compute_uv=False)
    return float(s[rank - 1] / s[0]) if s[0] > 0 else 0.0
