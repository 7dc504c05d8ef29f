"""Straight-line programs: reverse- and forward-mode derivatives against SymPy's diff of the
program with every intermediate substituted (issue 26: the dynamics' derivatives use reverse mode)."""
import numpy as np
import pytest
import sympy as sp

from ftsmc.derive.program import Program, forward, inline, jacobian, reverse


def _program(rng, x, c):
    """A random program in x (to differentiate by) and c (held constant): sums, products, powers,
    sin/cos of the inputs defined once and reused, intermediates used by several later ones."""
    prog = Program()
    pool = list(x) + list(c) + [prog.let(sp.cos(x[0])), prog.let(sp.sin(x[0])), prog.let(sp.sin(x[1] * c[0]))]
    for _ in range(40):
        a, b, d = (pool[i] for i in rng.integers(0, len(pool), 3))
        k = int(rng.integers(0, 4))
        e = [a * b + d, a - b * d, a * a * b, (a + 2 * b) * (d - sp.Rational(1, 3))][k]
        pool.append(prog.let(e))
    return prog, pool[-6:]


@pytest.mark.parametrize("seed", range(4))
def test_reverse_and_forward_equal_the_derivative_of_the_inlined_program(seed):
    rng = np.random.default_rng(seed)
    x, c = sp.symbols("x0:4", real=True), sp.symbols("c0:2", real=True)
    prog, outs = _program(rng, x, c)
    want = sp.Matrix([[sp.diff(inline(o, prog.defs), xi) for xi in x] for o in outs])
    got_r, got_f = reverse(prog, outs, x), forward(prog, outs, x)
    point = {s: v for s, v in zip(x + c, rng.uniform(-1.2, 1.2, 6))}

    def num(M):
        return np.array(inline(M, prog.defs).xreplace(point).evalf(), dtype=float)
    expect = num(want)
    assert np.abs(expect).max() > 0
    np.testing.assert_allclose(num(got_r), expect, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(num(got_f), expect, rtol=1e-12, atol=1e-12)


def test_jacobian_takes_reverse_mode_for_fewer_outputs_than_inputs():
    """Fewer expressions than symbols: one sweep per expression (fewer new intermediates than the
    tangents of forward mode on this chain of products)."""
    x = sp.symbols("x0:6", real=True)
    prog = Program()
    y = x[0]
    for xi in x[1:]:
        y = prog.let(y * xi + sp.sin(xi))
    before = len(prog.defs)
    J = jacobian(prog, [y], x)
    made_reverse = len(prog.defs) - before
    prog2 = Program()
    y2 = x[0]
    for xi in x[1:]:
        y2 = prog2.let(y2 * xi + sp.sin(xi))
    before = len(prog2.defs)
    forward(prog2, [y2], x)
    assert made_reverse < len(prog2.defs) - before
    assert sp.simplify(inline(J[0, 0], prog.defs) - sp.diff(inline(y, prog.defs), x[0])) == 0


def test_a_robots_shared_newton_euler_is_the_program_built_again():
    """inverse_dynamics builds a robot's recursion once per acceleration symbols and appends it
    to each controller's program (RobotModel.shared): the program, names included, must be the
    one building it again gives, whatever the accelerations are defined as."""
    from ftsmc.derive import spatial
    from ftsmc.derive.robots import planar_arm
    arm = planar_arm(3)
    x = sp.symbols("x0:3", real=True)

    def built(u, shared):
        prog = Program(defs=arm.defs)
        a = prog.vec(u)
        if shared:
            return prog, spatial.inverse_dynamics(prog, arm, a)
        kin = spatial.kinematics(prog, arm.chain, arm.q)
        return prog, sp.Matrix(spatial.rnea(prog, arm.chain, kin, arm.dq, a))

    first = [x[0] * arm.q[1] + 1, sp.sin(x[1]), x[2] ** 2 - arm.dq[0]]
    other = [x[2] - arm.q[0], x[0] * x[1], sp.cos(x[0]) + 3]
    built(first, shared=True)                                   # fills arm.shared
    (p1, t1), (p2, t2) = built(other, shared=True), built(other, shared=False)
    assert p1.defs == p2.defs and t1 == t2
    assert len([k for k in arm.shared if k[0] == "inverse_dynamics"]) == 1
