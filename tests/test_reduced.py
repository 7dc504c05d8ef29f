"""The reduced chain the baked functions are derived from (issue 26, derive/robots/reduced.py):
frames slid along their joint axes and inertial parameters regrouped onto the parents give the
same dynamics as the URDF's chain for any parameter values, with fewer offsets and parameters, and
the same as Pinocchio's."""
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from ftsmc.derive.baked import bake, parameter_values
from ftsmc.derive.bridge import to_casadi
from ftsmc.derive.functions import forward_spec, inverse_spec, matrix_specs
from ftsmc.derive.robots import from_urdf, shipped
from ftsmc.derive.robots.reduced import reduced, regrouped, slid, slides
from ftsmc.runtime.bench.growth import chain_urdf

pin = pytest.importorskip("pinocchio", reason="Pinocchio is the reference: pip install 'ftsmc[bench]'")


def _chain(tmp_path, n, seed):
    path = tmp_path / f"chain{n}_{seed}.urdf"
    path.write_text(chain_urdf(n, np.random.default_rng(seed)))
    return path, from_urdf(path, name=f"c{n}")


def _iiwa():
    data = pytest.importorskip("pybullet_data", reason="the iiwa URDF: pip install 'ftsmc[bench]'")
    return Path(data.getDataPath()) / "kuka_iiwa" / "model.urdf"


def _same_dynamics(robot, other, rng, trials=3):
    """inverse dynamics, N, B and G of two models at random states and random parameter values
    (the rewrites are identities in the parameters, not only at the URDF's values)."""
    fa = [to_casadi(s) for s in [inverse_spec(robot), *matrix_specs(robot)]]
    fb = [to_casadi(s) for s in [inverse_spec(other), *matrix_specs(other)]]
    n = len(robot.q)
    for _ in range(trials):
        q, dq, a = (rng.uniform(-2, 2, n) for _ in range(3))
        p = rng.uniform(0.2, 2.0, len(robot.params))
        for f, g, args in zip(fa, fb, ((q, dq, a, p), (q, p), (q, dq, p), (q, p))):
            want = np.array(f(*args).full())
            np.testing.assert_allclose(np.array(g(*args).full()), want, atol=1e-12 * max(1, np.abs(want).max()),
                                       rtol=1e-12, err_msg=f.name())


@pytest.mark.parametrize("n,seed", [(4, 1), (6, 2), (7, 5)])
def test_slid_and_regrouped_chains_have_the_same_dynamics(tmp_path, n, seed):
    _, robot = _chain(tmp_path, n, seed)
    rng = np.random.default_rng(seed)
    _same_dynamics(robot, reduced(robot), rng)
    for rewrite in (slid, regrouped):                  # each rewrite alone is an identity too
        from ftsmc.derive.robots.urdf import spatial_model
        m = spatial_model(robot.name, robot.joints, robot.q, robot.dq, robot.params, robot.friction_params,
                          robot.F, rewrite(robot.chain))
        _same_dynamics(robot, m, rng, trials=1)


def test_regrouped_bodies_keep_no_axial_part(tmp_path):
    _, robot = _chain(tmp_path, 8, 3)
    chain = regrouped(robot.chain)
    revolute = [k for k, jt in enumerate(chain.joints) if jt.type == "revolute"]
    assert len(revolute) >= 5
    for k in revolute:
        ax = [i for i, x in enumerate(chain.joints[k].axis) if x != 0][0]
        b = chain.bodies[k]
        assert b.m == 0 and b.mc[ax] == 0 and b.I[(ax + 2) % 3][(ax + 2) % 3] == 0, k
    total = lambda c: sp.expand(sum((b.m for b in c.bodies), sp.S.Zero))                 # noqa: E731
    assert total(chain) == sp.expand(total(robot.chain) - robot.chain.bodies[0].m)       # mass moves, the first axis's drops


def test_iiwa_offsets_slide_to_three_and_the_baked_functions_shrink_and_equal_pinocchio():
    """The pybullet iiwa (the published anchors' URDF): its seven joint offsets leave three nonzero
    entries once slid; the reduced baked forward and inverse have fewer instructions than those of
    the URDF's own chain and equal Pinocchio's aba and rnea."""
    path = _iiwa()
    robot = from_urdf(path, name="iiwa")
    nz = lambda chain: sum(1 for j in chain.joints for x in j.p if x != 0)           # noqa: E731
    assert nz(robot.chain) == 7 and nz(slid(robot.chain)) == 3
    assert len(slides(robot.chain)) == 7
    vals = parameter_values(robot)
    red = reduced(robot)
    counts = {}
    for tag, r in (("urdf", robot), ("reduced", red)):
        fwd = to_casadi(bake(forward_spec(r, form="crba", order="tip"), vals, f"{tag}_fwd"))
        inv = to_casadi(bake(inverse_spec(r), vals, f"{tag}_inv"))
        counts[tag] = (fwd.n_instructions(), inv.n_instructions())
    assert counts["reduced"][0] < 0.85 * counts["urdf"][0] and counts["reduced"][1] < 0.8 * counts["urdf"][1], counts
    model = pin.buildModelFromUrdf(str(path))
    data = model.createData()
    rng = np.random.default_rng(7)
    n = model.nv
    assert n == 7
    pf = np.array([vals[s.name] for s in robot.friction_params])
    Fc, vs, Fv = pf[:n], pf[n], pf[n + 1:]                   # friction Fc tanh(q'/vs) + Fv q' (the URDF's damping)
    for _ in range(3):
        q, dq, tau = (rng.uniform(-2, 2, n) for _ in range(3))
        want = pin.aba(model, data, q, dq, tau - Fc * np.tanh(dq / vs) - Fv * dq)
        # 1e-10: the URDF's rpy 1.57079632679 is snapped to pi/2 (SPEC §8), Pinocchio keeps it (~5e-12 apart)
        np.testing.assert_allclose(np.array(fwd(q, dq, tau)).ravel(), want, atol=1e-10 * max(1, np.abs(want).max()))
        want = pin.rnea(model, data, q, dq, tau)
        np.testing.assert_allclose(np.array(inv(q, dq, tau)).ravel(), want, atol=1e-10 * max(1, np.abs(want).max()))


def test_the_inverse_with_parameters_as_inputs_comes_from_the_chain_with_fewer_instructions(tmp_path):
    """dynamics_specs' inverse dynamics: the URDF chain's or the reduced chain's, the fewer
    instructions (the shipped UR5's is the reduced one's, the Panda's its own), equal either way."""
    from ftsmc.derive.functions import dynamics_specs
    for robot in (shipped("ur5"), shipped("panda"), _chain(tmp_path, 5, 4)[1]):
        counts = [to_casadi(inverse_spec(r)).n_instructions() for r in (robot, reduced(robot))]
        got = next(s for s in dynamics_specs(robot) if s.name.endswith("_dynamics_inverse"))
        assert to_casadi(got).n_instructions() == min(counts), robot.name
        if robot.name == "ur5":
            assert counts[1] < counts[0]
    _same_dynamics(shipped("ur5"), reduced(shipped("ur5")), np.random.default_rng(9), trials=1)
