"""--plant mujoco (issue 10): MuJoCo, an engine ftsmc did not write, as the true plant of the URDF
robots, against the generated plant; parameter conversion; plant.json; the message without MuJoCo."""
import json
import subprocess
import sys

import numpy as np
import pytest

from ftsmc.runtime import robot as robot_mod, scenario
from ftsmc.runtime.build import CFunction, manifest
from ftsmc.runtime.simulate import problem, run_c, simulate

mujoco = pytest.importorskip("mujoco", reason="MuJoCo is not installed (pip install 'ftsmc[mujoco]'; CI has it)")
from ftsmc.runtime import mujoco_plant  # noqa: E402

ROBOTS = ("ur5", "panda")


def _random_inertial(rng):
    """10 entries of a physically valid body: mass, first moment, inertia about the origin."""
    m = rng.uniform(0.5, 5.0)
    c = rng.uniform(-0.2, 0.2, 3)
    lam = rng.uniform(0.01, 0.1, 3)
    lam[2] = min(lam[2], lam[0] + lam[1] - 1e-3)                         # triangle inequality
    R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    I = R @ np.diag(lam) @ R.T + m * (c @ c * np.eye(3) - np.outer(c, c))
    return [m, *(m * c), I[0, 0], I[0, 1], I[1, 1], I[0, 2], I[1, 2], I[2, 2]]


def test_inertial_conversion_round_trip():
    rng = np.random.default_rng(3)
    for _ in range(50):
        v = _random_inertial(rng)
        m, c, lam, quat = mujoco_plant.to_mujoco(v)
        assert np.all(lam > 0) and abs(np.linalg.norm(quat) - 1) < 1e-12
        np.testing.assert_allclose(mujoco_plant.from_mujoco(m, c, lam, quat), v, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("robot", ROBOTS)
def test_mujoco_accelerations_equal_generated_forward_dynamics(robot):
    """MuJoCo's q'' (its own CRBA/RNE on the URDF with the written inertias, friction and tau_d through
    the passive callback) = the generated forward dynamics, on random states and random bodies;
    and the written parameters matter (MuJoCo with the URDF's own inertias differs)."""
    rng = np.random.default_rng(7)
    entry = manifest()["models"][robot]
    n, arm = entry["n"], entry["arm_params"]
    fwd = CFunction(f"{robot}_dynamics_forward")
    fric = robot_mod.load(robot).entries("dynamics_forward", "p_friction")
    bodies = list(dict.fromkeys(a.rsplit(".", 1)[0] for a in arm if "." in a))
    p = np.concatenate([np.concatenate([_random_inertial(rng) for _ in bodies]), [9.81]])
    pf = np.array([rng.uniform(0.0, 1.0) if not f == "vs" else 0.05 for f in fric])
    plant = mujoco_plant.Plant(robot_mod.load(robot), p, 2e-4)
    Fc, Fv = pf[:n], pf[n + 1:]
    for _ in range(10):
        q, dq, tau = rng.uniform(-2, 2, n), rng.uniform(-1, 1, n), rng.uniform(-5, 5, n)
        plant.d.qpos[plant.qadr], plant.d.qvel[plant.vadr] = q, dq
        # no passive callback here: friction enters as an applied force of the same value
        plant.d.qfrc_applied[plant.vadr] = tau - (Fc * np.tanh(dq / 0.05) + Fv * dq)
        mujoco.mj_forward(plant.m, plant.d)
        ref = np.ravel(fwd(q, dq, tau, p, pf)[0])
        np.testing.assert_allclose(plant.d.qacc[plant.vadr], ref, rtol=1e-9, atol=1e-9)
    default = [entry["defaults"][a] for a in arm]
    other = mujoco_plant.Plant(robot_mod.load(robot), np.array(default), 2e-4)
    other.d.qpos[other.qadr], other.d.qvel[other.vadr] = q, dq
    other.d.qfrc_applied[other.vadr] = plant.d.qfrc_applied[plant.vadr]
    mujoco.mj_forward(other.m, other.d)
    assert np.abs(other.d.qacc[other.vadr] - ref).max() > 1e-3


@pytest.mark.parametrize("robot", ROBOTS)
def test_both_plants_agree_over_the_first_second_of_every_case(robot):
    """The transient of every case (each joint moves > 0.05 rad in it), where the plants differ most."""
    scen = scenario.load(robot=robot, overrides=["horizon=1.0", "log_every=1"])
    for case in range(1, len(scen.cases) + 1):
        prob = problem(scen, "proposed", case)
        log_mj, entries = mujoco_plant.run(prob)
        log_gen = run_c(prob)
        n = prob.nq
        assert log_mj.shape == log_gen.shape
        assert np.abs(log_mj[:, 1:1 + n] - log_gen[:, 1:1 + n]).max() < 1e-6, (robot, case)
        assert max(abs(entries[k] - v) for k, v in prob.plant_entries().items()) < 1e-12
        # the runs are not trivially equal: the controller moved every joint by > 0.05 rad
        assert np.all(np.ptp(log_gen[:, 1:1 + n], axis=0) > 0.05)


def test_mujoco_plant_changes_with_the_scenario():
    """A negative control: the same run with a heavier wrist_3 in MuJoCo only is not within 1e-6 rad."""
    scen = scenario.load(robot="ur5", overrides=["horizon=0.5", "log_every=1"])
    prob = problem(scen, "proposed", 1)
    heavier = scenario.load(robot="ur5", overrides=["horizon=0.5", "log_every=1", "plant.scale.wrist_3_link=1.5"])
    log_mj, _ = mujoco_plant.run(problem(heavier, "proposed", 1))
    assert np.abs(log_mj[:, 1:7] - run_c(prob)[:, 1:7]).max() > 1e-5


def test_cli_writes_plant_json_for_both_plants(tmp_path):
    outs = {}
    for plant in ("generated", "mujoco"):
        r = subprocess.run([sys.executable, "-m", "ftsmc.runtime.cli", "simulate", "--robot", "panda", "--plant", plant,
                            "--set", "horizon=0.1", "--out", str(tmp_path / plant), "--no-figures"],
                           capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        outs[plant] = json.loads((tmp_path / plant / "plant.json").read_text())
        assert outs[plant]["engine"] == plant and outs[plant]["model"] == "panda"
    gen, mj = outs["generated"]["entries"], outs["mujoco"]["entries"]
    assert set(gen) == set(mj) and "panda_link7.m" in gen and "Fc.panda_joint7" in gen
    assert max(abs(gen[k] - mj[k]) for k in gen) < 1e-12
    scen = scenario.load(robot="panda")
    assert gen["panda_link7.m"] == manifest()["models"]["panda"]["defaults"]["panda_link7.m"] * scen.raw["plant"]["scale"]["panda_link7"]
    tr = simulate(scenario.load(robot="panda", overrides=["horizon=0.1"]), plant="generated")
    assert tr.plant["entries"] == gen


def test_without_mujoco_one_line_install_message(tmp_path):
    code = ("import sys\nsys.modules['mujoco'] = None\nfrom ftsmc.runtime.cli import main\n"
            f"sys.exit(main(['simulate', '--robot', 'ur5', '--plant', 'mujoco', '--out', r'{tmp_path}', '--no-figures']))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "install ftsmc[mujoco]" in r.stderr, r.stderr
