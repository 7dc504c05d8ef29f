"""`ftsmc pil` (issue 23): the exported bundle in QEMU (Cortex-M4F mps2-an386, Cortex-M7
mps2-an500) in lockstep with the plant on the host.

Checked against references the PIL code does not share: the simulate C loop (one C program
calling the generated step directly) for the double trajectory; the CasADi step Function fed
the logged readings for the logged commands; the CasADi forward dynamics (RK4 in NumPy) fed the
logged applied torques for the logged joint trajectory; QEMU's execution trace
(runtime.bench.firmware.count_step_instructions) for the plugin's instruction counts;
arm-none-eabi-size for flash and RAM. Horizons as short as settling allows (SETTINGS).

Skips when the firmware tools are missing, unless FTSMC_REQUIRE_FIRMWARE_TOOLS=1."""
import json
import os
import stat
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from ftsmc.runtime import cli, scenario, simulate
from ftsmc.runtime.bench import firmware as fb
from ftsmc.runtime.pil import firmware as pf
from ftsmc.runtime.pil.report import EQUAL_Q
from ftsmc.runtime.problem import initial_state, sines_eval

# horizons where every joint settles (so settling times are compared): the paper's arm to 1e-3 rad
# by 1.5 s (7500 periods at h = 0.2 ms), the UR5 to 2e-2 rad by 0.4 s
SETTINGS = {None: ["horizon=1.5"], "ur5": ["horizon=0.4", "settle_tol=0.02"]}


@pytest.fixture(autouse=True)
def _tools():
    missing = fb.missing_tools()
    if missing:
        msg = f"firmware tools missing: {', '.join(missing)}"
        if os.environ.get("FTSMC_REQUIRE_FIRMWARE_TOOLS") == "1":
            pytest.fail(msg + " but FTSMC_REQUIRE_FIRMWARE_TOOLS=1")
        pytest.skip(msg)


def _pil(out, *args, sets=()):
    argv = ["pil", *args, "--no-figures", "--out", str(out)] + [a for s in sets for a in ("--set", s)]
    assert cli.main(argv) == 0
    log = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True)
    return json.loads((out / "pil.json").read_text()), log


def _cols(log, name, n):
    return np.column_stack([log[f"{name}{j + 1}"] for j in range(n)])


RUNS = [(None, "double", "m7", False), (None, "float", "m4f", True),
        ("ur5", "double", "m7", True), ("ur5", "float", "m4f", False)]


@pytest.mark.parametrize("robot,precision,core,bake", RUNS, ids=lambda v: str(v))
def test_pil_run(tmp_path, robot, precision, core, bake):
    args = ["--precision", precision, "--core", core] + (["--bake"] if bake else []) + (["--robot", robot] if robot else [])
    info, log = _pil(tmp_path / "out", *args, sets=SETTINGS[robot])
    scen = scenario.load(None, SETTINGS[robot], robot=robot)
    prob = simulate.problem(scen, "proposed", 1)
    n, h = prob.nq, prob.h
    q, dq, qd, tau = (_cols(log, k, n) for k in ("q", "dq", "qd", "tau"))
    qm, dqm, cmd = (_cols(log, k, n) for k in ("qm", "dqm", "tau_cmd"))
    assert len(log) == info["steps"] == prob.n_steps

    # SPEC §13 equivalence with the host C loop of the same sources (the settling times exist)
    eq = info["equivalence"]
    assert eq["holds"], eq
    assert None not in eq["settling_time"]["pil"]
    if precision == "double":
        assert eq["max_abs_dq_rad"] <= EQUAL_Q and eq["first_divergence"] is None

    # the drive read exact q, q' rounded to the bundle's precision; the plant got the command
    rnd = (lambda v: v.astype(np.float32).astype(float)) if precision == "float" else (lambda v: v)
    np.testing.assert_array_equal(qm, rnd(q))
    np.testing.assert_array_equal(dqm, rnd(dq))
    np.testing.assert_array_equal(tau, cmd)
    # the AFTDO's adaptive gain is logged as simulate logs it, and is the state the step returned
    k3 = _cols(log, "k3", n)
    assert k3.shape == (len(log), n) and np.all(k3 > 0)

    # the commands recomputed by the CasADi step from the logged readings (double: to 1e-9)
    step = prob.robot.casadi("proposed_step")
    x = initial_state(prob)
    worst = 0.0
    # float: the double Function's state drifts from the float firmware's (the observer's sign
    # terms amplify rounding), so the commands are compared over the transient's first 200 samples
    for k in range(len(log) if precision == "double" else 200):
        r = sines_eval(*prob.ref, n, k * h)
        out = step(qm[k], dqm[k], rnd(r[0]), rnd(r[1]), rnd(r[2]), x, prob.p_ctrl, prob.tau_max)
        worst = max(worst, float(np.abs(np.ravel(out[0].full()) - cmd[k]).max()))
        x = out[1]
    top = float(np.abs(cmd).max())
    if precision == "double":
        assert worst <= 1e-9 * top
        ref = simulate.run_c(replace(prob, log_every=1))        # the simulate C loop
        assert np.abs(ref[:, 1:1 + n] - q).max() <= EQUAL_Q
    else:
        assert worst <= 1e-3 * top          # float firmware against the double Function, same readings
        assert worst > 0                    # (float arithmetic was used)

    # the joint trajectory replayed from the applied torques through the CasADi forward dynamics
    fwd = prob.robot.casadi("dynamics_forward")
    for k in range(0, len(log) - 1, 97):
        def acc(t, qq, vv):
            return np.ravel(fwd(qq, vv, tau[k] + sines_eval(*prob.dist, n, t)[0], prob.p_plant, prob.p_fric).full())
        t = k * h
        k1v = acc(t, q[k], dq[k])
        k2v = acc(t + h / 2, q[k] + h / 2 * dq[k], dq[k] + h / 2 * k1v)
        k3v = acc(t + h / 2, q[k] + h / 2 * (dq[k] + h / 2 * k1v), dq[k] + h / 2 * k2v)
        k4v = acc(t + h, q[k] + h * (dq[k] + h / 2 * k2v), dq[k] + h * k3v)
        qn = q[k] + h / 6 * (dq[k] + 2 * (dq[k] + h / 2 * k1v) + 2 * (dq[k] + h / 2 * k2v) + dq[k] + h * k3v)
        dqn = dq[k] + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        assert np.abs(qn - q[k + 1]).max() <= 1e-12 and np.abs(dqn - dq[k + 1]).max() <= 1e-9

    # pil.json against independent measurements of the same image
    elf = tmp_path / "out" / "firmware" / "firmware.elf"
    text, data, bss = fb.size_berkeley(elf)
    assert (info["flash_bytes"], info["ram_bytes"]) == (text + data, data + bss)
    ins = info["instructions"]
    assert 100 < ins["min"] <= ins["mean"] <= ins["max"]
    share = ins["mean"] / (info["clock_mhz"] * 1e6 * h)
    assert info["period_share"]["mean"] == pytest.approx(share, rel=1e-12)
    assert info["clock_mhz"] == (168.0 if core == "m4f" else 480.0)
    assert 64 < info["stack_bytes"] < 65536
    assert info["core"] == core and info["precision"] == precision and info["baked"] == bake


def test_instruction_counts_match_the_trace(tmp_path):
    """The plugin's count per ftsmc_step equals the count from QEMU's single-step execution trace."""
    traj = fb.record_trajectory(30)
    from ftsmc.runtime import export
    b = export.export_bundle(tmp_path / "b", "proposed", "float", False)
    (b / "harness.c").write_text(fb.harness_c(traj, "float", nonfinite=False))
    fb.make(b, "arm", b / "harness.c", "build")
    elf = fb.arm_elf(b, "build")
    counts = tmp_path / "counts.txt"
    cmd = pf.qemu_command("m4f", elf, counts)
    subprocess.run(cmd, check=True, capture_output=True, stdin=subprocess.DEVNULL, timeout=120)
    plugin = np.loadtxt(counts, dtype=int).tolist()
    assert len(plugin) == 30
    assert plugin == fb.count_step_instructions(elf)


def _fake_bin(tmp_path, name, body):
    d = tmp_path / "bin"
    d.mkdir(exist_ok=True)
    p = d / name
    p.write_text(body)
    p.chmod(p.stat().st_mode | stat.S_IEXEC)
    return d


def _fails(tmp_path, capsys, argv, monkeypatch=None, path=None):
    if path is not None:
        monkeypatch.setenv("PATH", path)
    out = tmp_path / "out"
    rc = cli.main(["pil", "--no-figures", "--set", "horizon=0.01", "--out", str(out), *argv])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1, err
    assert not out.exists()
    return err


def test_bad_core_and_clock(tmp_path, capsys):
    assert "--core must be m4f or m7" in _fails(tmp_path, capsys, ["--core", "m3"])
    assert "--clock-mhz must be in (0, 1000]" in _fails(tmp_path, capsys, ["--core", "m7", "--clock-mhz", "1500"])
    assert "--clock-mhz" in _fails(tmp_path, capsys, ["--clock-mhz", "0"])


def test_qemu_missing(tmp_path, capsys, monkeypatch):
    keep = _fake_bin(tmp_path, "placeholder", "#!/bin/sh\n")
    for tool in ("make", "gcc", "arm-none-eabi-gcc", "arm-none-eabi-objdump", "arm-none-eabi-size", "arm-none-eabi-nm"):
        (keep / tool).symlink_to(subprocess.run(["which", tool], capture_output=True, text=True).stdout.strip())
    err = _fails(tmp_path, capsys, [], monkeypatch, str(keep))
    assert "qemu-system-arm" in err


def test_bundle_that_fails_to_build(tmp_path, capsys, monkeypatch):
    d = _fake_bin(tmp_path, "arm-none-eabi-gcc", "#!/bin/sh\necho 'src/x.c:1:1: error: this compiler refuses' >&2\nexit 1\n")
    err = _fails(tmp_path, capsys, [], monkeypatch, f"{d}:{os.environ['PATH']}")
    assert "failed to build" in err and "refuses" in err


FAKE_FIRMWARE = """#!{python}
# answers ftsmc_init, then stops answering (a hung firmware)
import struct, time, zlib
fin, fout = open("pil.in", "rb", buffering=0), open("pil.out", "wb", buffering=0)
head = fin.read(16)
fin.read(struct.unpack("<4I", head)[3] + 4)
r = struct.pack("<6I", 0x31525046, 1, 0, 0, 0, 0)
fout.write(r + struct.pack("<I", zlib.adler32(r)))
time.sleep(600)
"""


def test_firmware_that_stops_answering(tmp_path, capsys, monkeypatch):
    d = _fake_bin(tmp_path, "qemu-system-arm", FAKE_FIRMWARE.format(python=sys.executable))
    err = _fails(tmp_path, capsys, ["--timeout", "1"], monkeypatch, f"{d}:{os.environ['PATH']}")
    assert "did not answer step 0 within 1 s" in err


# --------------------------------------------------------------------------- a drive's sensing
DRIVE = ["sensing.preset=drive", "horizon=0.06"]          # 300 periods at h = 0.2 ms


@pytest.fixture(scope="module")
def ur3(tmp_path_factory):
    """A robot folder made by ``ftsmc new`` from the UR3 as example-robot-data ships it (6 joints;
    the project ships no UR3), gains untuned."""
    from importlib import metadata
    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        pytest.skip("the UR3 as example-robot-data ships it: pip install -e '.[test]'")
    urdf = dist.locate_file("cmeel.prefix/share/example-robot-data/robots/ur_description/urdf/ur3_robot.urdf")
    folder = tmp_path_factory.mktemp("ur3") / "ur3"
    r = subprocess.run([sys.executable, "-m", "ftsmc.runtime.cli", "new", str(folder), "--urdf", str(urdf), "--no-tune"],
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr
    return folder


def _mujoco_accel(prob):
    """q''(t, q, q', tau) of the true plant by MuJoCo (an engine ftsmc did not write): the
    scenario's inertials, friction Fc tanh(q'/vs) + Fv q' and disturbance added as joint forces."""
    mujoco = pytest.importorskip("mujoco")
    from ftsmc.runtime.mujoco_plant import Plant
    plant = Plant(prob.robot, prob.p_plant, prob.h)
    m, d, n = plant.m, plant.d, prob.nq
    pf = dict(zip(prob.robot.entries("dynamics_forward", "p_friction"), prob.p_fric))
    Fc, Fv = (np.array([pf[f"{k}.{j}"] for j in prob.robot.joints]) for k in ("Fc", "Fv"))

    def accel(t, q, dq, tau):
        d.qpos[plant.qadr], d.qvel[plant.vadr] = q, dq
        d.qfrc_applied[:] = 0.0
        d.qfrc_applied[plant.vadr] = tau + sines_eval(*prob.dist, n, t)[0] - Fc * np.tanh(dq / pf["vs"]) - Fv * dq
        mujoco.mj_forward(m, d)
        return d.qacc[plant.vadr].copy()
    return accel


@pytest.mark.parametrize("robot,precision,core,bake", [("ur5", "double", "m7", False), ("ur5", "float", "m4f", True),
                                                       ("ur3", "double", "m4f", True), ("ur3", "float", "m7", False)],
                         ids=lambda v: str(v))
def test_pil_under_a_drive(tmp_path, request, robot, precision, core, bake):
    """``ftsmc pil`` with ``sensing.preset=drive`` (SPEC §13): the bundle reads q alone and
    estimates q' in the firmware. From the log alone, in NumPy: the encoder reading (2^17
    counts), the firmware's velocity estimate (the filter of SPEC §13), the delayed, quantised,
    lagged torque; MuJoCo replays the applied torque to the logged joint trajectory; PIL equals
    the host build of the same bundle under the same sensing."""
    folder = request.getfixturevalue("ur3") if robot == "ur3" else robot
    args = ["--precision", precision, "--core", core, "--robot", str(folder)] + (["--bake"] if bake else [])
    info, log = _pil(tmp_path / "out", *args, sets=DRIVE)
    header = (tmp_path / "out" / "firmware" / "include" / "ftsmc.h").read_text()
    assert "#define FTSMC_READS_VELOCITY 0" in header
    scen = scenario.load(None, DRIVE, robot=str(folder))
    prob = simulate.problem(scen, "proposed", 1)
    n, h = prob.nq, prob.h
    q, dq, tau, qm, dqm, cmd = (_cols(log, k, n) for k in ("q", "dq", "tau", "qm", "dqm", "tau_cmd"))
    assert len(log) == info["steps"] == prob.n_steps
    s = info["sensing"]
    assert (s["preset"], s["velocity"], s["delay"], s["counts"]) == ("drive", "difference", 1, [2**17] * n)
    assert info["equivalence"]["holds"], info["equivalence"]
    if precision == "double":
        assert info["equivalence"]["max_abs_dq_rad"] <= EQUAL_Q
        # and the simulate C loop (loop.c: its own encoder, filter, delay, lag) under the same drive
        ref = simulate.to_trajectory(prob, simulate.run_c(replace(prob, log_every=1)), 1)
        assert np.abs(ref.q - q).max() <= EQUAL_Q and np.abs(ref.dqm - dqm).max() <= 1e-6 * np.abs(dqm).max()

    # the encoder: 2^17 counts per revolution, then the bundle's precision
    rnd = (lambda v: v.astype(np.float32).astype(float)) if precision == "float" else (lambda v: v)
    step = 2 * np.pi / 2**17
    np.testing.assert_array_equal(qm, rnd(step * np.round(q / step)))
    assert np.abs(qm - q).max() > 0.1 * step                 # (the reading is not q)

    # the firmware's velocity estimate: v_k = v_(k-1) + alpha ((qm_k - qm_(k-1)) / h - v_(k-1)), v_0 = q'(0)
    alpha = 1 - np.exp(-2 * np.pi * (0.1 / h) * h)
    v = np.zeros_like(qm)
    v[0] = prob.dq0
    for k in range(1, len(v)):
        v[k] = v[k - 1] + alpha * ((qm[k] - qm[k - 1]) / h - v[k - 1])
    scale = np.abs(np.diff(qm, axis=0)).max() / h + np.abs(v).max()
    eps = np.finfo(np.float32 if precision == "float" else np.float64).eps
    assert np.abs(dqm - v).max() <= 16 * eps * scale
    assert np.abs(dqm - dq).max() > 1e-3 * np.abs(dq).max()   # (an estimate, not the plant's q')

    # the torque: one sample late, quantised to 1e-3 tau_max, through the 0.2 / h current loop
    res = 1e-3 * np.asarray(scen.tau_max)
    u = np.vstack([np.zeros(n), res * np.round(cmd[:-1] / res)])
    e = np.exp(-2 * np.pi * (0.2 / h) * h)
    ta = np.zeros_like(u)
    for k in range(len(u) - 1):
        ta[k + 1] = u[k] + (ta[k] - u[k]) * e
    np.testing.assert_allclose(tau, ta, rtol=0, atol=1e-12 * np.abs(ta).max())

    # the joint trajectory replayed from the log through MuJoCo: RK4 over each period, the
    # torque at each stage the lag's closed form from the logged applied torque
    accel = _mujoco_accel(prob)
    for k in range(0, len(log) - 1, 7):
        t = k * h
        lag = lambda c: u[k] + (ta[k] - u[k]) * np.exp(-2 * np.pi * (0.2 / h) * c * h)
        k1q, k1v = dq[k], accel(t, q[k], dq[k], ta[k])
        k2q, k2v = dq[k] + h / 2 * k1v, accel(t + h / 2, q[k] + h / 2 * k1q, dq[k] + h / 2 * k1v, lag(0.5))
        k3q, k3v = dq[k] + h / 2 * k2v, accel(t + h / 2, q[k] + h / 2 * k2q, dq[k] + h / 2 * k2v, lag(0.5))
        k4q, k4v = dq[k] + h * k3v, accel(t + h, q[k] + h * k3q, dq[k] + h * k3v, lag(1.0))
        qn = q[k] + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        dqn = dq[k] + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        assert np.abs(qn - q[k + 1]).max() <= 1e-11 and np.abs(dqn - dq[k + 1]).max() <= 1e-7
