"""Issue 26: the joint turn's double-angle congruence equals Q X Q^T multiplied out."""
import numpy as np
import pytest
import sympy as sp

from ftsmc.derive import spatial
from ftsmc.derive.program import Program, inline
from ftsmc.derive.robots.model import Joint


def _rot(axis, q):
    x, y, z = axis
    K = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]], float)
    return np.eye(3) + np.sin(q) * K + (1 - np.cos(q)) * K @ K


@pytest.mark.parametrize("axis", [(1, 0, 0), (0, 1, 0), (0, 0, 1), (0, 0, -1), (0, -1, 0)])
def test_turned_blocks_equal_the_rotated_products(axis):
    rng = np.random.default_rng(sum(i * a for i, a in enumerate(axis, 1)) + 9)
    q = sp.Symbol("q", real=True)
    jt = Joint("j", "revolute", tuple(tuple(int(i == j) for j in range(3)) for i in range(3)), (0, 0, 0), axis)
    prog = Program()
    turn = spatial.axis_turn(prog, jt, q)
    S = rng.normal(size=(3, 3))
    A, B = S + S.T, rng.normal(size=(3, 3))
    out = spatial._turned(prog, turn, (A.tolist(), B.tolist(), A.tolist()))
    qv = rng.uniform(-3, 3)
    Q = _rot(axis, qv)
    for got, want in ((out[0], Q @ A @ Q.T), (out[1], Q @ B @ Q.T)):
        num = np.array([[float(inline(sp.sympify(e), prog.defs).subs(q, qv)) for e in row] for row in got])
        np.testing.assert_allclose(num, want, atol=1e-13)


def test_no_turn_for_general_axes_or_rotated_origins():
    eye = tuple(tuple(int(i == j) for j in range(3)) for i in range(3))
    q = sp.Symbol("q")
    assert spatial.axis_turn(Program(), Joint("j", "revolute", eye, (0, 0, 0), (0.6, 0.8, 0)), q) is None
    assert spatial.axis_turn(Program(), Joint("j", "prismatic", eye, (0, 0, 0), (0, 0, 1)), q) is None
    tilted = ((0.5, 0, 0.8660254037844386), (0, 1, 0), (-0.8660254037844386, 0, 0.5))
    assert spatial.axis_turn(Program(), Joint("j", "revolute", tilted, (0, 0, 0), (0, 0, 1)), q) is None
