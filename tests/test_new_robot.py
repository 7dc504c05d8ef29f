"""A robot of one's own (issue 16, SPEC §11): `ftsmc new` from URDFs this project does not ship,
the scenario's rules checked against Pinocchio (Jacobian, mass matrix) and the URDF, every command
on the folder, and the folder's files (nothing a user wrote is removed).

URDFs as robots ship them come from example-robot-data (the test extra); the others are written here.
"""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ftsmc.runtime import robot as robot_mod, scenario


pin = pytest.importorskip("pinocchio", reason="Pinocchio is the reference: pip install -e '.[test]'")

CMD = [sys.executable, "-m", "ftsmc.runtime.cli"]


def shipped_urdf(rel: str) -> Path:
    """A URDF of example-robot-data (data only, no Python module), as that package ships it."""
    from importlib import metadata
    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        pytest.skip("URDFs as robots ship them: pip install -e '.[test]' (example-robot-data)")
    path = Path(dist.locate_file(f"cmeel.prefix/share/example-robot-data/robots/{rel}"))
    if not path.is_file():
        pytest.skip(f"example-robot-data has no {rel}")
    return path


def ftsmc(*args, cwd=None):
    return subprocess.run([*CMD, *map(str, args)], capture_output=True, text=True, timeout=1800, cwd=cwd,
                          env={**os.environ})


def one_line(r, needle):
    assert r.returncode == 2, (r.returncode, r.stdout[-2000:], r.stderr[-2000:])
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr, r.stderr
    assert needle in r.stderr, r.stderr


@pytest.fixture(scope="module")
def own(own_arm):
    """The arm of our own (conftest) and its Pinocchio model."""
    folder, log = own_arm
    assert "link base of the fixed base: inertia ignored" in log
    model = pin.buildModelFromUrdf(str(folder.parent / "own.urdf"))
    model.gravity.linear[:] = [0, 0, -9.81]
    return folder, model


def test_folder_layout_and_robot_value(own):
    folder, _ = own
    for rel in ("manifest.json", "own_arm/own_arm.urdf", "own_arm/own_arm_proposed_step.c", "scenario.toml", ".ftsmc-robot"):
        assert (folder / rel).is_file(), rel
    rb = robot_mod.load(folder)
    assert rb.name == "own_arm" and rb.joints == ["yaw", "pitch", "slide"] and set(rb.controllers) >= {"proposed", "ntsmc"}
    marker = json.loads((folder / ".ftsmc-robot").read_text())
    assert marker["generator"] == "ftsmc new" and "scenario.toml" in marker["files"]


def test_jacobian_equals_pinocchios(own, as_meant, tmp_path):
    """runtime.kinematics (from the manifest's chain) against Pinocchio's frame Jacobian of the tool."""
    folder, model = own
    rb = robot_mod.load(folder)
    from ftsmc.runtime import kinematics
    data = model.createData()
    fid = model.getFrameId("tool")
    rng = np.random.default_rng(1)
    qs = [rng.uniform(-1, 1, 3) * [2, 1.2, 0] + [0, 0, rng.uniform(0, 0.3)] for _ in range(5)]
    stacked = kinematics.jacobian(rb, np.array(qs))           # the scenario rules' batched form
    for q, Js in zip(qs, stacked):
        J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(kinematics.jacobian(rb, q), J, atol=1e-12)
        np.testing.assert_allclose(Js, J, atol=1e-12)
    for name in ("ur5", "panda"):
        rb = robot_mod.load(name)
        urdf = pin.buildModelFromUrdf(str(as_meant(rb.urdf(), tmp_path / name)))
        keep = [urdf.getJointId(j) for j in rb.joints]
        lock = [i for i in range(1, urdf.njoints) if i not in keep]
        red = pin.buildReducedModel(urdf, lock, pin.neutral(urdf))
        d = red.createData()
        qs = rng.uniform(-1, 1, (3, rb.n))
        for q, Js in zip(qs, kinematics.jacobian(rb, qs)):
            J = pin.computeFrameJacobian(red, d, q, red.getFrameId(rb.entry["tip"]), pin.LOCAL_WORLD_ALIGNED)
            np.testing.assert_allclose(kinematics.jacobian(rb, q), J, atol=1e-12)
            np.testing.assert_allclose(Js, J, atol=1e-12)
        rows = kinematics.rows_for(rb)                             # batched conditioning = one at a time
        assert kinematics.conditioning(rb, qs, rows, 6).tolist() == [kinematics.conditioning(rb, q, rows, 6) for q in qs]


def test_scenario_follows_spec_11(own):
    """Every rule of SPEC §11, recomputed independently (Pinocchio's Jacobian and CRBA, the URDF's limits)."""
    folder, model = own
    scen = scenario.load(robot=folder)
    data = model.createData()
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    vel, eff = model.velocityLimit, model.effortLimit
    span = hi - lo
    q_c = np.array(scen.reference.offset)
    A = np.array(scen.reference.sin)[:, 0]
    w = np.array(scen.reference.freq)[:, 0]
    assert len(set(w)) == len(w)                                             # distinct frequencies
    assert np.all(w * A <= vel / 2 + 1e-12)                                  # half the velocity limit
    t = np.linspace(0, scen.horizon, 1001)
    qd = q_c + A * np.sin(w * t[:, None])
    assert np.all(qd >= lo + 0.1 * span - 1e-12) and np.all(qd <= hi - 0.1 * span + 1e-12)   # 10 % margin
    fid = model.getFrameId("tool")
    for q in qd[::10]:
        s = np.linalg.svd(pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3], compute_uv=False)
        assert s[-1] / s[0] >= 0.05                                          # n < 6: translational rows
    assert len(scen.cases) == 5
    signs = set()
    for c in scen.cases:
        e = np.array(c.q0) - q_c
        rev = np.abs(e[:2])
        assert np.all((rev >= 0.05 - 1e-9) & (rev <= 0.2 + 1e-9)), e
        assert np.all(np.array(c.q0) >= lo) and np.all(np.array(c.q0) <= hi)
        signs.add(tuple(np.sign(e)))
    assert len(signs) >= 3                                                   # signs varied across the cases
    raw = scen.raw
    assert all(0.85 <= f <= 1.3 for f in raw["plant"]["scale"].values())
    assert list(scen.tau_max) == list(eff)
    N0 = pin.crba(model, data, q_c)
    N0 = np.triu(N0) + np.triu(N0, 1).T                                      # crba fills the upper triangle
    effect = np.abs(np.linalg.solve(N0, np.diag(raw["plant"]["Fc"])))        # |q'' change| of each joint's Fc
    np.testing.assert_allclose(effect.max(axis=0), 1.5, rtol=1e-5)          # no joint's q'' moves more than
    assert np.all(np.array(raw["plant"]["Fc"]) <= 1.5 * np.diag(N0) * (1 + 1e-9))    # 1.5 rad/s^2, one exactly
    np.testing.assert_allclose(np.array(raw["disturbance"]["sin"])[:, 0], raw["plant"]["Fc"], rtol=1e-12)
    text = (folder / "scenario.toml").read_text()
    assert "sigma" in text and "effective inertia" in text and "URDF <limit effort>" in text    # choices with reasons


def test_every_command_takes_the_folder(own, tmp_path):
    folder, _ = own
    r = ftsmc("simulate", "--robot", folder, "--set", "horizon=0.3", "--no-figures", "--out", tmp_path / "s")
    assert r.returncode == 0, r.stderr
    assert json.loads((tmp_path / "s" / "metrics.json").read_text())["joints"] == ["yaw", "pitch", "slide"]
    r = ftsmc("compare", "--robot", folder, "--set", "horizon=0.2", "--no-figures", "--out", tmp_path / "c")
    assert r.returncode == 0, r.stderr
    r = ftsmc("export", "--robot", folder, "--bake", "--out", tmp_path / "fw")
    assert r.returncode == 0, r.stderr
    assert "own_arm_proposed_step_baked" in (tmp_path / "fw" / "README.md").read_text()
    camp = tmp_path / "c.toml"
    camp.write_text(f'name = "own"\nrobot = "{folder}"\nseed = 1\nsamples = 2\nchunk = 2\n[set]\nhorizon = 0.2\n'
                    '[sample]\n"ratio.l2" = {uniform = [0.9, 1.1]}\n')
    r = ftsmc("campaign", camp, "--workers", "0", "--no-figures", "--quiet", "--out", tmp_path / "camp")
    assert r.returncode == 0, r.stderr
    r = subprocess.run([sys.executable, "-m", "ftsmc.derive.settling_cli", "design", "--robot", str(folder), "--json"],
                       capture_output=True, text=True)
    assert r.returncode == 0 and json.loads(r.stdout)["total"]["classical"] > 0, r.stderr


def test_user_files_are_kept_and_edits_are_not_overwritten(own, tmp_path):
    folder, _ = own
    import shutil
    mine = tmp_path / "arm"
    shutil.copytree(folder, mine)
    (mine / "notes.txt").write_text("mine\n")
    (mine / "own_arm" / "calibration.txt").write_text("mine too\n")
    r = ftsmc("new", mine, "--urdf", folder / "own_arm" / "own_arm.urdf", "--no-tune")
    assert r.returncode == 0, r.stderr
    assert (mine / "notes.txt").read_text() == "mine\n" and (mine / "own_arm" / "calibration.txt").read_text() == "mine too\n"
    (mine / "scenario.toml").write_text((mine / "scenario.toml").read_text() + "# my edit\n")
    one_line(ftsmc("tune", "--robot", mine, "--controller", "proposed", "--trials", "1", "--workers", "0"),
             "scenario.toml was not written by ftsmc (or was edited since)")
    assert (mine / "scenario.toml").read_text().endswith("# my edit\n")


@pytest.mark.parametrize("args, needle", [
    (["new", "{tmp}/x", "--urdf", "{tmp}/none.urdf"], "no such file"),
    (["new", "{tmp}/x", "--urdf", "{own}", "--lock", "yaw"], "--lock must look like JOINT=VALUE"),
    (["new", "{tmp}/x", "--urdf", "{own}", "--trials", "0"], "--trials must be an integer >= 1"),
    (["new", "{tmp}/x", "--urdf", "{own}", "--set", "gains.kapp1=3"], "unknown scenario key 'gains.kapp1'"),
    (["new", "{tmp}/foreign", "--urdf", "{own}", "--no-tune"], "is not empty and is not a robot folder"),
    (["new", "{tmp}/x", "--urdf", "{noeffort}", "--no-tune"], "joint pitch has no <limit effort>"),
    (["tune", "--robot", "{tmp}"], "not a robot folder"),
    (["tune", "--robot", "{folder}", "--controller", "bogus"], "--controller must be one of proposed"),
    (["tune", "--robot", "{folder}", "--workers", "-1"], "--workers must be >= 0"),
    (["tune", "--robot", "{folder}", "--heldout-horizon", "0"], "--heldout-horizon must be a number of seconds in (0, 10]"),
    (["simulate", "--robot", "{tmp}/nowhere/", "--out", "{tmp}/o"], "not a robot folder"),
])
def test_bad_input_to_new_and_tune_is_one_line(own, tmp_path, args, needle):
    OWN = (own[0] / "own_arm" / "own_arm.urdf").read_text()
    (tmp_path / "own.urdf").write_text(OWN)
    (tmp_path / "noeffort.urdf").write_text(OWN.replace('effort="40" ', ""))
    (tmp_path / "foreign").mkdir()
    (tmp_path / "foreign" / "keep.txt").write_text("x")
    sub = {"{tmp}": str(tmp_path), "{own}": str(tmp_path / "own.urdf"), "{noeffort}": str(tmp_path / "noeffort.urdf"),
           "{folder}": str(own[0])}
    for k, v in sub.items():
        args = [a.replace(k, v) for a in args]
    one_line(ftsmc(*args), needle)
    assert not (tmp_path / "x").exists() and (tmp_path / "foreign" / "keep.txt").read_text() == "x"


def test_tuning_is_seeded_and_independent_of_the_workers(own, tmp_path):
    """The same study twice, in process and on a 2-worker Dask cluster: the same trials, the same choice."""
    pytest.importorskip("optuna")
    pytest.importorskip("distributed")
    from ftsmc.runtime import tune
    from ftsmc.runtime.campaign import execute
    import distributed
    folder, _ = own
    scen = scenario.load(robot=folder, overrides=["horizon=1.0"])
    one = tune.run(scen, "ndo", tmp_path / "a", trials=4, seed=3)
    with execute.local_cluster(2) as cluster, distributed.Client(cluster) as client:
        two = tune.run(scen, "ndo", tmp_path / "b", trials=4, seed=3, evaluator=tune.dask_evaluator(scen, client))
    assert [p["params"] for p in one.front] == [p["params"] for p in two.front]
    assert one.gains == two.gains and one.check == two.check
    again = tune.run(scen, "ndo", tmp_path / "a", trials=4, seed=3)            # resumed: nothing more to run
    assert [p["params"] for p in again.front] == [p["params"] for p in one.front]


@pytest.mark.parametrize("rel, lock", [("so_arm_description/urdf/so100.urdf", ["--lock", "gripper=0"]),
                                       ("xarm_description/urdf/xarm7.urdf", [])])
def test_a_real_arm_end_to_end(tmp_path, rel, lock):
    """Arms as example-robot-data ships them: so100 (its gripper jaw locked: 5 joints) and the xArm 7
    (7 joints, joints 1 and 3 coaxial near its centre, a wrist thousands of times lighter than its shoulder: a
    friction sized by diag N0 alone kept every trial unsettled): new (proposed tuned), every case
    settles within the torque limits, MuJoCo agrees with the generated plant."""
    urdf = shipped_urdf(rel)
    folder = tmp_path / "arm"
    r = ftsmc("new", folder, "--urdf", urdf, *lock, "--no-tune")
    assert r.returncode == 0, r.stderr
    r = ftsmc("tune", "--robot", folder, "--controller", "proposed", "--trials", "8", "--workers", "0",
              "--heldout-horizon", "1.0")   # a short held-out check: these tests assert on the tuned runs only
    assert r.returncode == 0, r.stderr
    rec = json.loads((folder / "tuning" / "proposed.json").read_text())
    assert rec["check"]["unsettled"] == 0 and rec["check"]["peak_ratio"] <= 1.0
    text = (folder / "scenario.toml").read_text()
    assert "chosen by ftsmc tune" in text and (folder / "tuning" / "report.md").is_file()
    assert (folder / "tuning" / "front.png").stat().st_size > 10_000
    r = ftsmc("simulate", "--robot", folder, "--case", "all", "--no-figures", "--out", tmp_path / "run")
    assert r.returncode == 0, r.stderr
    scen = scenario.load(robot=folder)
    for k in range(1, 6):
        m = json.loads((tmp_path / "run" / f"case{k}" / "metrics.json").read_text())
        assert None not in m["settling_time"] and max(m["settling_time"]) < scen.horizon
        assert max(p / t for p, t in zip(m["peak_tau"], scen.tau_max)) <= 1.0
    pytest.importorskip("mujoco")
    from ftsmc.runtime import mujoco_plant
    from ftsmc.runtime.simulate import problem, run_c
    prob = problem(scen.replace(horizon=1.0, log_every=1), "proposed", 1)
    log_mj, _ = mujoco_plant.run(prob)
    assert np.abs(log_mj[:, 1:1 + prob.nq] - run_c(prob)[:, 1:1 + prob.nq]).max() < 1e-6


def test_readme_python_example_runs(own, tmp_path):
    """The README's Python journey, as written, on a 3-joint arm of our own."""
    OWN = (own[0] / "own_arm" / "own_arm.urdf").read_text()
    pytest.importorskip("optuna")
    readme = (Path(__file__).parents[1] / "README.md").read_text()
    block = readme.split("## Python", 1)[1].split("```python", 1)[1].split("```", 1)[0]
    (tmp_path / "my_arm.urdf").write_text(OWN)
    r = subprocess.run([sys.executable, "-c", block], capture_output=True, text=True, cwd=tmp_path, timeout=1800)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "Arm('own_arm', 3 joints" in r.stdout and "settles in" in r.stdout
    assert (tmp_path / "my_arm" / "tuning" / "proposed.json").is_file()
    assert (tmp_path / "my_arm_fw" / "include" / "ftsmc.h").is_file()


@pytest.mark.parametrize("rel", ["kinova_description/robots/kinova.urdf", "xarm_description/urdf/xarm7.urdf",
                                 "z1_description/urdf/z1.urdf"])
def test_urdfs_as_robots_ship_them_give_pinocchios_dynamics(tmp_path, rel):
    """derive-all on URDFs as shipped (continuous joints, fixed bases and tools, massless links):
    the generated N, G, q'' and tau equal Pinocchio's on its own parse of the same file."""
    urdf = shipped_urdf(rel)
    r = subprocess.run([sys.executable, "-m", "ftsmc.derive.cli", "--quiet", "--urdf", str(urdf), "--name", "m",
                        "--out", str(tmp_path / "g")], capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr
    rb = robot_mod.from_folder(tmp_path / "g")
    model = pin.buildModelFromUrdf(str(urdf))
    model.gravity.linear[:] = [0, 0, -9.81]
    assert [model.names[k] for k in range(1, model.njoints)] == rb.joints
    data = model.createData()
    p = np.array([rb.defaults[e] for e in rb.entries("dynamics_mass", "p_arm")])
    pf = np.array([1.0 if e == "vs" else 0.0 for e in rb.entries("dynamics_forward", "p_friction")])
    f = {k: rb.casadi(f"dynamics_{k}") for k in ("mass", "gravity", "forward", "inverse")}
    rng = np.random.default_rng(4)
    for _ in range(4):
        v, dq, a, tau = (rng.uniform(-1, 1, rb.n) for _ in range(4))
        q = pin.neutral(model)
        for k, jid in enumerate(range(1, model.njoints)):          # continuous joints: Pinocchio's (cos, sin)
            j = model.joints[jid]
            if j.nq == 2:
                q[j.idx_q:j.idx_q + 2] = [np.cos(v[k]), np.sin(v[k])]
            else:
                q[j.idx_q] = v[k]
        N = pin.crba(model, data, q)
        N = np.triu(N) + np.triu(N, 1).T
        np.testing.assert_allclose(f["mass"](v, p).full(), N, atol=1e-10)
        np.testing.assert_allclose(np.ravel(f["gravity"](v, p).full()), pin.computeGeneralizedGravity(model, data, q), atol=1e-10)
        np.testing.assert_allclose(np.ravel(f["inverse"](v, dq, a, p).full()), pin.rnea(model, data, q, dq, a), atol=1e-9)
        np.testing.assert_allclose(np.ravel(f["forward"](v, dq, tau, p, pf).full()), pin.aba(model, data, q, dq, tau),
                                   rtol=1e-7, atol=1e-7)


def test_a_centre_is_found_when_the_middle_of_the_ranges_is_singular(tmp_path):
    """The UR3 as example-robot-data ships it: every joint ranges over +-2 pi, so the middle of the
    ranges is the stretched arm (singular), and a small arm's 6 x n Jacobian (metres beside
    radians) never reaches twice the needed conditioning: the rules keep the best centre of those
    tried, whose conditioning along the reference Pinocchio's Jacobian confirms."""
    urdf = shipped_urdf("ur_description/urdf/ur3_robot.urdf")
    r = ftsmc("new", tmp_path / "ur3", "--urdf", urdf, "--no-tune")
    assert r.returncode == 0, r.stderr
    scen = scenario.load(robot=tmp_path / "ur3")
    ref = scen.raw["reference"]
    q_c, A, w = (np.array(ref["offset"]), np.array([s[0] for s in ref["sin"]]),
                 np.array([f[0] for f in ref["freq"]]))
    model = pin.buildModelFromUrdf(str(urdf))
    data, fid = model.createData(), model.getFrameId("ee_link")
    worst = np.inf
    for t in np.linspace(0, 2 * np.pi / w.min(), 400):
        s = np.linalg.svd(pin.computeFrameJacobian(model, data, q_c + A * np.sin(w * t), fid, pin.LOCAL_WORLD_ALIGNED),
                          compute_uv=False)
        worst = min(worst, s[-1] / s[0])
    assert worst >= 0.05 * (1 - 1e-3), worst


def _generated_chain(seed: int, n: int) -> str:
    """A serial chain of ``n`` revolute joints with random origins, rotations and axes, masses
    decreasing towards the tip, efforts 30 N m per kg carried."""
    rng = np.random.default_rng(seed)
    ms = np.sort(rng.uniform(0.3, 4.0, n))[::-1]
    out = [f'<robot name="chain{seed}">', '<link name="base"/>']
    for k in range(1, n + 1):
        ax = rng.normal(size=3)
        ax /= np.linalg.norm(ax)
        xyz = " ".join(f"{x:.4f}" for x in rng.uniform(-0.3, 0.3, 3))
        rpy = " ".join(f"{x:.4f}" for x in rng.uniform(-np.pi, np.pi, 3))
        out.append(f'<joint name="j{k}" type="revolute"><parent link="{"base" if k == 1 else f"l{k - 1}"}"/>'
                   f'<child link="l{k}"/><origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{ax[0]:.5f} {ax[1]:.5f} {ax[2]:.5f}"/>'
                   f'<limit effort="{30 * ms[k - 1:].sum():.1f}" velocity="2" lower="-2.5" upper="2.5"/></joint>')
        m = ms[k - 1]
        a, b = rng.uniform(0.002, 0.02, 2) * m
        c = rng.uniform(abs(a - b) + 1e-4, a + b)
        com = " ".join(f"{x:.4f}" for x in rng.uniform(-0.05, 0.15, 3))
        out.append(f'<link name="l{k}"><inertial><origin xyz="{com}" rpy="0 0 0"/><mass value="{m:.4f}"/>'
                   f'<inertia ixx="{a:.6f}" ixy="0" ixz="0" iyy="{b:.6f}" iyz="0" izz="{c:.6f}"/></inertial></link>')
    return "\n".join(out + ["</robot>"])


@pytest.mark.parametrize("seed, needle, amplitude, tune", [
    (3, "A_i = min(0.2 rad: with 0.4 rad no centre kept the conditioning", 0.2, False),
    (10, "none did: the best moved by Nelder-Mead to raise the worst", 0.1, True)])
def test_a_smaller_reference_where_the_full_one_finds_no_centre(tmp_path, seed, needle, amplitude, tune):
    """Generated 6-joint chains none of whose seeded centres keeps sigma_6/sigma_max >= 0.05 along
    the full 0.4 rad reference: the rules halve the amplitudes (seed 3), or, when even 0.1 rad is
    not enough, move the best centre by Nelder-Mead (seed 10), and say so; Pinocchio's Jacobian
    confirms the conditioning along the reference, and (on the harder chain, the one closest to a
    singularity) the proposed law, tuned, settles every case."""
    (tmp_path / "chain.urdf").write_text(_generated_chain(seed, 6))
    folder = tmp_path / "chain"
    r = ftsmc("new", folder, "--urdf", tmp_path / "chain.urdf", "--no-tune")
    assert r.returncode == 0, r.stderr
    text = (folder / "scenario.toml").read_text()
    assert needle in text
    scen = scenario.load(robot=folder)
    ref = scen.raw["reference"]
    q_c, A, w = (np.array(ref["offset"]), np.array([s[0] for s in ref["sin"]]),
                 np.array([f[0] for f in ref["freq"]]))
    assert A.max() <= amplitude + 1e-12
    model = pin.buildModelFromUrdf(str(tmp_path / "chain.urdf"))
    data, fid = model.createData(), model.getFrameId("l6")
    worst = min(np.divide(*np.linalg.svd(pin.computeFrameJacobian(model, data, q_c + A * np.sin(w * t), fid,
                                                                   pin.LOCAL_WORLD_ALIGNED), compute_uv=False)[[-1, 0]])
                for t in np.linspace(0, 2 * np.pi / w.min(), 400))
    assert worst >= 0.05 * (1 - 1e-3), worst
    if not tune:
        return
    r = ftsmc("tune", "--robot", folder, "--controller", "proposed", "--trials", "8", "--workers", "0",
              "--heldout-horizon", "1.0")   # a short held-out check: these tests assert on the tuned runs only
    assert r.returncode == 0, r.stderr
    rec = json.loads((folder / "tuning" / "proposed.json").read_text())
    assert rec["check"]["unsettled"] == 0 and rec["check"]["peak_ratio"] <= 1.0
