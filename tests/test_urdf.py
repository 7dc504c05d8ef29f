"""URDF robots (SPEC §8) against Pinocchio, against the Lagrangian, and against the paper's arm.

Pinocchio is the reference (a test-only dependency; ftsmc parses with yourdfpy). Every comparison
goes through what derive-all wrote: the manifest and the serialized CasADi Functions.
"""
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import sympy as sp

from ftsmc.runtime.build import generated_dir, shipped_folders

pin = pytest.importorskip("pinocchio", reason="Pinocchio is the reference: pip install 'ftsmc[bench]'")

CMD = [sys.executable, "-m", "ftsmc.derive.cli"]
KINDS = ("mass", "coriolis", "gravity", "friction", "energy", "forward", "inverse", "regressor")


def derive(*args):
    return subprocess.run([*CMD, "--quiet", *args], capture_output=True, text=True, timeout=600,
                          env={**os.environ})


class Generated:
    """A model's generated functions, loaded from a derive-all output folder."""

    def __init__(self, folder: Path, model: str):
        self.folder, self.manifest = folder, json.loads((folder / "manifest.json").read_text())
        self.info = self.manifest["models"][model]
        self.model = model
        self.f = {k: ca.Function.load(str(folder / self.manifest["functions"][f"{model}_dynamics_{k}"]["files"]["casadi"]["path"]))
                  for k in KINDS if f"{model}_dynamics_{k}" in self.manifest["functions"]}

    def port(self, kind, name):
        return next(p for p in self.manifest["functions"][f"{self.model}_dynamics_{kind}"]["inputs"] if p["name"] == name)

    def __call__(self, kind, *args):
        out = self.f[kind](*args)
        return [np.array(o.full()) for o in out] if isinstance(out, tuple) else np.array(out.full())


def pin_model(urdf: Path, lock: tuple = (), as_meant=None):
    """Pinocchio's model of ``urdf``; with conftest's ``as_meant``, of the file as ftsmc reads it
    (rpy round-offs of k pi/2 exact)."""
    with tempfile.TemporaryDirectory() as tmp:
        model = pin.buildModelFromUrdf(str(as_meant(urdf, Path(tmp)) if as_meant else urdf))
    if lock:
        model = pin.buildReducedModel(model, [model.getJointId(j) for j in lock], pin.neutral(model))
    model.gravity.linear[:] = [0, 0, -9.81]
    return model


def pin_params(model) -> np.ndarray:
    return np.concatenate([model.inertias[k].toDynamicParameters() for k in range(1, model.njoints)] + [[9.81]])


def compare(gen: Generated, model, p_arm: np.ndarray, rng, trials: int = 5):
    """forward = aba, inverse = rnea, mass = crba, coriolis = computeCoriolisMatrix,
    gravity, regressor = computeJointTorqueRegressor, energy (T, V) at random states."""
    data = model.createData()
    n = model.nv
    zero_f = np.r_[np.zeros(n), 1.0, np.zeros(n)]                # no friction (vs = 1)
    for _ in range(trials):
        q, dq, a, tau = (rng.uniform(-2, 2, n) for _ in range(4))
        N = pin.crba(model, data, q)
        N = np.triu(N) + np.triu(N, 1).T
        np.testing.assert_allclose(gen("mass", q, p_arm), N, atol=1e-10, rtol=1e-10)
        np.testing.assert_allclose(gen("coriolis", q, dq, p_arm), pin.computeCoriolisMatrix(model, data, q, dq),
                                   atol=1e-10, rtol=1e-10)
        np.testing.assert_allclose(gen("gravity", q, p_arm).ravel(), pin.computeGeneralizedGravity(model, data, q),
                                   atol=1e-10, rtol=1e-10)
        np.testing.assert_allclose(gen("inverse", q, dq, a, p_arm).ravel(), pin.rnea(model, data, q, dq, a),
                                   atol=1e-10, rtol=1e-10)
        np.testing.assert_allclose(gen("forward", q, dq, tau, p_arm, zero_f).ravel(), pin.aba(model, data, q, dq, tau),
                                   atol=1e-8, rtol=1e-8)
        Y = pin.computeJointTorqueRegressor(model, data, q, dq, a)
        np.testing.assert_allclose(gen("regressor", q, dq, a, 9.81), Y, atol=1e-10, rtol=1e-10)
        np.testing.assert_allclose(Y @ p_arm[:-1], pin.rnea(model, data, q, dq, a), atol=1e-9)
        T, V = gen("energy", q, dq, p_arm)
        np.testing.assert_allclose([T.item(), V.item()],
                                   [pin.computeKineticEnergy(model, data, q, dq), pin.computePotentialEnergy(model, data, q)],
                                   atol=1e-10, rtol=1e-10)


SHIPPED = {"ur5": (), "panda": ("panda_finger_joint1", "panda_finger_joint2")}


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_robots_match_pinocchio(name, as_meant):
    gen = Generated(shipped_folders()[name], name)
    model = pin_model(shipped_folders()[name] / gen.info["urdf"], SHIPPED[name], as_meant)
    assert gen.info["joints"] == [model.names[k] for k in range(1, model.njoints)]
    p_default = np.array(gen.port("mass", "p_arm")["defaults"], float)
    np.testing.assert_allclose(p_default, pin_params(model), atol=1e-15)        # defaults = Pinocchio's inertias
    rng = np.random.default_rng(7)
    compare(gen, model, p_default, rng)
    for k in range(1, model.njoints):                                             # random consistent inertias
        model.inertias[k] = pin.Inertia.Random()
    compare(gen, model, pin_params(model), rng)


def _rpy(rng):
    return " ".join(f"{x:.6f}" for x in rng.uniform(-np.pi, np.pi, 3))


def _inertial(rng, mass=None):
    """A random physically consistent inertial block (principal moments obey the triangle inequality)."""
    m = rng.uniform(0.5, 3.0) if mass is None else mass
    a, b = rng.uniform(0.01, 0.1, 2)
    c = rng.uniform(abs(a - b) + 1e-3, a + b)
    R = pin.rpy.rpyToMatrix(*rng.uniform(-np.pi, np.pi, 3))
    I = R @ np.diag([a, b, c]) @ R.T
    xyz = " ".join(f"{x:.5f}" for x in rng.uniform(-0.2, 0.2, 3))
    return (f'<inertial><origin xyz="{xyz}" rpy="0 0 0"/><mass value="{m:.5f}"/>'
            f'<inertia ixx="{I[0,0]:.8f}" ixy="{I[0,1]:.8f}" ixz="{I[0,2]:.8f}" iyy="{I[1,1]:.8f}" iyz="{I[1,2]:.8f}" izz="{I[2,2]:.8f}"/></inertial>')


def random_chain_urdf(rng, n: int = 4) -> str:
    """A chain with rotated origins, non-principal axes, a prismatic joint, a fixed side branch with
    mass, an off-chain movable joint (to be locked) and a fixed tip link."""
    links = ['<link name="base"/>']
    joints = []
    for k in range(1, n + 1):
        kind = "prismatic" if k == 2 else ("continuous" if k == 3 else "revolute")
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        xyz = " ".join(f"{x:.4f}" for x in rng.uniform(-0.3, 0.3, 3))
        lim = '<limit effort="50" velocity="2" lower="-1" upper="1"/>' if kind != "continuous" else ""
        joints.append(f'<joint name="j{k}" type="{kind}"><parent link="{"base" if k == 1 else f"l{k - 1}"}"/>'
                      f'<child link="l{k}"/><origin xyz="{xyz}" rpy="{_rpy(rng)}"/>'
                      f'<axis xyz="{axis[0]:.6f} {axis[1]:.6f} {axis[2]:.6f}"/>{lim}</joint>')
        links.append(f'<link name="l{k}">{_inertial(rng)}</link>')
    links += [f'<link name="side">{_inertial(rng)}</link>', f'<link name="side2">{_inertial(rng)}</link>',
              f'<link name="tip">{_inertial(rng, 0.2)}</link>']
    joints += [f'<joint name="fix_side" type="fixed"><parent link="l2"/><child link="side"/><origin xyz="0.1 0 0.05" rpy="{_rpy(rng)}"/></joint>',
               f'<joint name="off" type="revolute"><parent link="side"/><child link="side2"/><origin xyz="0 0.1 0" rpy="{_rpy(rng)}"/>'
               '<axis xyz="0 1 0"/><limit effort="1" velocity="1" lower="-1" upper="1"/></joint>',
               f'<joint name="fix_tip" type="fixed"><parent link="l{n}"/><child link="tip"/><origin xyz="0 0 0.1" rpy="{_rpy(rng)}"/></joint>']
    return f'<?xml version="1.0"?><robot name="rand">{"".join(links)}{"".join(joints)}</robot>'


@pytest.fixture(scope="module")
def chain_case(tmp_path_factory):
    """One random chain, its generated functions and the Pinocchio model (continuous joint as revolute
    for Pinocchio, which represents it by cos/sin)."""
    tmp = tmp_path_factory.mktemp("chain")
    model = derived_chain(tmp)
    return Generated(tmp / "g", "rand"), model


def derived_chain(tmp: Path, *flags):
    """random_chain_urdf(seed 3) derived into tmp/g (model rand, joint off locked at 0.3, ``flags``
    added to derive-all) and its Pinocchio twin (the continuous joint as a revolute one)."""
    rng = np.random.default_rng(3)
    text = random_chain_urdf(rng)
    (tmp / "rand.urdf").write_text(text)
    r = derive("--urdf", str(tmp / "rand.urdf"), "--name", "rand", "--tip", "tip", "--lock", "off=0.3", *flags,
               "--out", str(tmp / "g"))
    assert r.returncode == 0, r.stderr
    twin = text.replace('type="continuous"', 'type="revolute"').replace(
        '</joint><joint name="j4"', '<limit effort="50" velocity="2" lower="-3" upper="3"/></joint><joint name="j4"')
    (tmp / "twin.urdf").write_text(twin)
    full = pin.buildModelFromUrdf(str(tmp / "twin.urdf"))
    qlock = pin.neutral(full)
    qlock[full.joints[full.getJointId("off")].idx_q] = 0.3
    model = pin.buildReducedModel(full, [full.getJointId("off")], qlock)
    model.gravity.linear[:] = [0, 0, -9.81]
    return model


def test_written_chain_matches_pinocchio(chain_case):
    """Rotated origins, non-principal axes, prismatic and continuous joints, a fixed side branch with a
    locked movable joint, a fixed tip: URDF defaults and random consistent inertias."""
    gen, model = chain_case
    assert model.nq == model.nv == 4
    assert gen.info["joints"] == ["j1", "j2", "j3", "j4"] and gen.info["locked"] == {"off": 0.3}
    p_default = np.array(gen.port("mass", "p_arm")["defaults"], float)
    np.testing.assert_allclose(p_default, pin_params(model), atol=1e-12)
    rng = np.random.default_rng(11)
    compare(gen, model, p_default, rng)
    for k in range(1, model.njoints):
        model.inertias[k] = pin.Inertia.Random()
    compare(gen, model, pin_params(model), rng)


def _christoffel_fd(mass, q, p, eps=1e-6):
    """dN/dq_i by central differences of the generated mass matrix."""
    n = q.size
    dN = []
    for i in range(n):
        e = np.zeros(n)
        e[i] = eps
        dN.append((mass(q + e, p) - mass(q - e, p)) / (2 * eps))
    return dN


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_coriolis_is_christoffel_and_skew(name):
    """B from body Jacobians equals the Christoffel B of finite-differenced N, and N' - 2B is skew."""
    gen = Generated(shipped_folders()[name], name)
    mass = lambda q, p: gen("mass", q, p)
    p = np.array(gen.port("mass", "p_arm")["defaults"], float)
    rng = np.random.default_rng(5)
    n = gen.info["n"]
    for _ in range(3):
        q, dq = rng.uniform(-2, 2, n), rng.uniform(-2, 2, n)
        dN = _christoffel_fd(mass, q, p)
        Bc = np.array([[sum(0.5 * (dN[i][k, j] + dN[j][k, i] - dN[k][i, j]) * dq[i] for i in range(n))
                        for j in range(n)] for k in range(n)])
        B = gen("coriolis", q, dq, p)
        np.testing.assert_allclose(B, Bc, atol=1e-7)
        Ndot = sum(dN[i] * dq[i] for i in range(n))
        S = Ndot - 2 * B
        np.testing.assert_allclose(S + S.T, 0, atol=1e-7)
        assert np.abs(S).max() > 1e-3                              # not trivially zero


def test_lagrangian_and_newton_euler_agree():
    """Two derivations of one chain: N = d^2 T/dq'^2, G = dV/dq (SymPy, from the energy function)
    against the composite-inertia N and Newton-Euler G, and the Christoffel B of that N against B."""
    from ftsmc.derive.dynamics import christoffel_B
    from ftsmc.derive.program import inline
    from ftsmc.derive.robots import from_urdf
    import tempfile
    rng = np.random.default_rng(9)
    with tempfile.TemporaryDirectory() as tmp:
        urdf = Path(tmp) / "r.urdf"
        urdf.write_text(random_chain_urdf(rng, n=3).replace('type="continuous"', 'type="revolute"'))
        robot = from_urdf(urdf, tip="tip", lock={"off": -0.2})
    values = {s: robot.defaults[s.name] for s in robot.params}
    d = tuple((s, e.xreplace(values)) for s, e in robot.defs)
    T, V = (inline(x, d) for x in (robot.T, robot.V))
    N_lag = sp.hessian(T, robot.dq)
    G_lag = sp.Matrix([sp.diff(V, qi) for qi in robot.q])
    B_lag = christoffel_B(N_lag, robot.q, robot.dq)
    f = sp.lambdify([robot.q, robot.dq], [N_lag, G_lag, B_lag])
    g = sp.lambdify([robot.q, robot.dq], [inline(robot.N, d), inline(robot.G, d), inline(robot.B, d)])
    for _ in range(4):
        q, dq = rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3)
        for a, b in zip(f(q, dq), g(q, dq)):
            np.testing.assert_allclose(np.array(a, float), np.array(b, float), atol=1e-10)


PAPER_ARM = """<?xml version="1.0"?>
<robot name="paper2">
  <link name="world"/>
  <joint name="tilt" type="fixed"><parent link="world"/><child link="base"/><origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/></joint>
  <link name="base"/>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/><origin xyz="0 0 0"/>
    <axis xyz="0 0 1"/><limit effort="100" velocity="5" lower="-6" upper="6"/></joint>
  <link name="upper"><inertial><origin xyz="{l1} 0 0"/><mass value="{m1}"/>
    <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="fore"/><origin xyz="{l1} 0 0"/>
    <axis xyz="0 0 1"/><limit effort="100" velocity="5" lower="-6" upper="6"/></joint>
  <link name="fore"><inertial><origin xyz="{l2} 0 0"/><mass value="{m2}"/>
    <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
</robot>
"""


def test_paper_arm_as_urdf_gives_arm2pm(tmp_path):
    """The 2-link point-mass arm written as a URDF (axes z, gravity along -y by a base rotation)."""
    m1, m2, l1, l2 = 1.2, 0.8, 0.9, 0.6
    (tmp_path / "arm.urdf").write_text(PAPER_ARM.format(m1=m1, m2=m2, l1=l1, l2=l2))
    r = derive("--urdf", str(tmp_path / "arm.urdf"), "--out", str(tmp_path / "g"))
    assert r.returncode == 0, r.stderr
    urdf = Generated(tmp_path / "g", "paper2")
    ref = Generated(generated_dir(), "arm2pm")
    p_urdf = np.array(urdf.port("mass", "p_arm")["defaults"], float)
    p_urdf[-1] = 9.8
    p_ref = np.array([m1, m2, l1, l2, 9.8])
    rng = np.random.default_rng(2)
    for _ in range(5):
        q, dq = rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2)
        np.testing.assert_allclose(urdf("mass", q, p_urdf), ref("mass", q, p_ref), atol=1e-12)
        np.testing.assert_allclose(urdf("coriolis", q, dq, p_urdf), ref("coriolis", q, dq, p_ref), atol=1e-12)
        np.testing.assert_allclose(urdf("gravity", q, p_urdf), ref("gravity", q, p_ref), atol=1e-12)


def test_inverse_dynamics_of_the_planar_family_matches_its_lagrangian():
    """arm2pm/arm3dm: the recursive inverse (used by every controller step) = N a + B q' + G."""
    for model in ("arm2pm", "arm3dm"):
        gen = Generated(generated_dir(), model)
        n = gen.info["n"]
        rng = np.random.default_rng(4)
        p = np.r_[rng.uniform(0.5, 2, len(gen.info["arm_params"]) - 1), 9.81]
        for _ in range(5):
            q, dq, a = (rng.uniform(-2, 2, n) for _ in range(3))
            expect = gen("mass", q, p) @ a + gen("coriolis", q, dq, p) @ dq + gen("gravity", q, p).ravel()
            np.testing.assert_allclose(gen("inverse", q, dq, a, p).ravel(), expect, atol=1e-11, rtol=1e-11)


GOOD_LINK = '<link name="{n}"><inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>'


def _robot(links, joints):
    return f'<?xml version="1.0"?><robot name="bad">{"".join(links)}{"".join(joints)}</robot>'


def _joint(name, parent, child, kind="revolute", extra=""):
    lim = '<limit effort="1" velocity="1" lower="-1" upper="1"/>' if kind in ("revolute", "prismatic") else ""
    return f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/><axis xyz="0 0 1"/>{lim}{extra}</joint>'


MALFORMED = {
    "missing child": (_robot([GOOD_LINK.format(n="a")], [_joint("j1", "a", "ghost")]), "joint j1: child link 'ghost'"),
    "missing parent": (_robot([GOOD_LINK.format(n="b")], [_joint("j1", "ghost", "b")]), "joint j1: parent link 'ghost'"),
    "cycle": (_robot([GOOD_LINK.format(n=x) for x in "abc"], [_joint("j1", "a", "b"), _joint("j2", "b", "c"), _joint("j3", "c", "b")]),
              "link b has two parent joints"),
    "loop without root": (_robot([GOOD_LINK.format(n=x) for x in "ab"], [_joint("j1", "a", "b"), _joint("j2", "b", "a")]),
                          "kinematic loop"),
    "several tips": (_robot([GOOD_LINK.format(n=x) for x in "abc"], [_joint("j1", "a", "b"), _joint("j2", "a", "c")]),
                     "several tips (b, c)"),
    "floating": (_robot([GOOD_LINK.format(n=x) for x in "ab"], [_joint("free", "a", "b", "floating")]), "joint free: type floating"),
    "planar": (_robot([GOOD_LINK.format(n=x) for x in "ab"], [_joint("pl", "a", "b", "planar")]), "joint pl: type planar"),
    "mimic": (_robot([GOOD_LINK.format(n=x) for x in "abc"], [_joint("j1", "a", "b"),
                                                             _joint("j2", "b", "c", extra='<mimic joint="j1"/>')]),
              "joint j2: mimic joints are not supported"),
    "negative mass": (_robot(['<link name="a"/>', '<link name="b"><inertial><mass value="-2"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>'],
                             [_joint("j1", "a", "b")]), "link b: mass must be >= 0"),
    "not psd": (_robot(['<link name="a"/>', '<link name="b"><inertial><mass value="2"/><inertia ixx="1" ixy="0" ixz="0" iyy="-1" iyz="0" izz="1"/></inertial></link>'],
                       [_joint("j1", "a", "b")]), "link b: inertia is not positive semi-definite"),
    "triangle": (_robot(['<link name="a"/>', '<link name="b"><inertial><mass value="2"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="1"/></inertial></link>'],
                        [_joint("j1", "a", "b")]), "link b: inertia violates the triangle inequality"),
    "not xml": ("<robot name=", "not a readable URDF"),
}


@pytest.mark.parametrize("case", MALFORMED)
def test_malformed_urdf_one_line_exit_2(tmp_path, case):
    text, needle = MALFORMED[case]
    (tmp_path / "bad.urdf").write_text(text)
    r = derive("--urdf", str(tmp_path / "bad.urdf"), "--out", str(tmp_path / "g"))
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr, r.stderr
    assert needle in r.stderr, r.stderr
    assert not (tmp_path / "g").exists()


def test_tip_and_lock_errors(tmp_path):
    text = MALFORMED["several tips"][0]
    (tmp_path / "t.urdf").write_text(text)
    for args, needle in ((("--tip", "nowhere"), "--tip nowhere: no link"), (("--lock", "zz=1"), "--lock zz: no movable joint"),
                         (("--lock", "j1"), "--lock must look like JOINT=VALUE"), (("--name", "9bad"), "must be a C identifier")):
        r = derive("--urdf", str(tmp_path / "t.urdf"), "--tip", "b", *args, "--out", str(tmp_path / "g"))
        assert r.returncode == 2 and needle in r.stderr and r.stderr.count("\n") == 1, r.stderr
    r = derive("--tip", "b", "--out", str(tmp_path / "g"))
    assert r.returncode == 2 and "must follow an --urdf" in r.stderr
    r = derive("--urdf", str(tmp_path / "t.urdf"), "--tip", "b", "--lock", "j2=0.5", "--out", str(tmp_path / "g"))
    assert r.returncode == 0, r.stderr
    info = json.loads((tmp_path / "g" / "manifest.json").read_text())["models"]["bad"]
    assert info["joints"] == ["j1"] and info["locked"] == {"j2": 0.5}


def test_rpy_round_off_is_snapped(tmp_path):
    """A quarter turn in rpy leaves ~6e-17 entries: snapped to exact zeros (fewer operations)."""
    (tmp_path / "arm.urdf").write_text(PAPER_ARM.format(m1=1, m2=1, l1=1, l2=1))
    from ftsmc.derive.robots import from_urdf
    robot = from_urdf(tmp_path / "arm.urdf")
    R = robot.chain.joints[0].R
    assert all(x in (0, 1, -1) for row in R for x in row), R


def test_ros_rounded_right_angles_are_read_exactly():
    """rpy angles written as ROS rounds k pi/2 (1.57079632679, 3.14159265359: the cosine 4.9e-12 is
    beyond SPEC §8's 1e-12 snap) are read as k pi/2, so the UR5's joint rotations are signed
    permutations; an angle with fewer decimals (1.5708, 1.57079632) is kept as written."""
    from mpmath import mp, mpf

    from ftsmc.derive.robots import exact, shipped
    for joint in shipped("ur5").chain.joints:
        assert {float(x) for row in joint.R for x in row} <= {0.0, 1.0, -1.0}, (joint.name, joint.R)
    with mp.workprec(exact.PREC):
        got = exact.right_angles("1.57079632679 -3.14159265359 1.5708")
        assert got[0] == mp.pi / 2 and got[1] == -mp.pi and got[2] == mpf("1.5708")
        assert exact.right_angles("1.57079632 0 0")[0] == mpf("1.57079632")
        assert exact.right_angles("1.5707963268 0 0")[0] == mp.pi / 2          # pi/2 rounded to 10 decimals
        assert exact.right_angles("1.5707963269 0 0")[0] == mpf("1.5707963269")   # 1.1e-10 off: not pi/2 to 10 decimals
