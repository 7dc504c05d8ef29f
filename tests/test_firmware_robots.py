"""Firmware of the URDF robots (issue 10): `ftsmc export --robot NAME` bundles, the host double
build against CasADi, the Cortex-M7 double build (QEMU mps2-an500, fpv5-d16) and the Cortex-M4F
float build (QEMU mps2-an386) against the host double build over a recorded closed loop of the
robot whose torque limits bind. Skips like tests/test_firmware.py when the tools are missing."""
import os

import numpy as np
import pytest

from ftsmc.runtime import export, robot as robot_mod
from ftsmc.runtime.bench import firmware as fb

N_SAMPLES = 300           # 0.06 s of case 5 (the largest initial error): the transient
ROBOTS = ("ur5", "panda", "own")       # own: a folder made by ftsmc new (tests/conftest.py's arm)
# limits low enough to bind on every joint during the transient (SPEC §9), exported into the bundle:
# half the peak torque of that transient without limits (with whatever gains the robot has now)
LIMITS = {}


def _need(arm: bool):
    missing = fb.missing_tools(arm)
    if missing:
        msg = f"firmware tools missing: {', '.join(missing)}"
        if os.environ.get("FTSMC_REQUIRE_FIRMWARE_TOOLS") == "1":
            pytest.fail(msg + " but FTSMC_REQUIRE_FIRMWARE_TOOLS=1")
        pytest.skip(msg)


def _overrides(robot):
    return [f"limits.tau_max={LIMITS[str(robot)]}"]


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    """A shipped robot's name, or the own arm's folder; its limits from an unlimited transient."""
    robot = request.param if request.param != "own" else request.getfixturevalue("own_arm")[0]
    n = robot_mod.load(robot).n
    free = fb.record_trajectory(N_SAMPLES, case=5, robot=robot, overrides=[f"limits.tau_max=[{', '.join(['inf'] * n)}]"])
    LIMITS[str(robot)] = [round(0.5 * float(v), 3) for v in np.abs(np.array(free["tau"])).max(0)]
    return robot


@pytest.fixture(scope="module")
def traj(robot):
    return fb.record_trajectory(N_SAMPLES, case=5, robot=robot, overrides=_overrides(robot))


@pytest.fixture(scope="module")
def outputs(robot, traj, tmp_path_factory):
    """(precision, target, core) -> parsed harness output, built lazily."""
    root, made = tmp_path_factory.mktemp(f"fw_{robot_mod.load(robot).name}"), {}

    def get(precision, target="host", core="m4f"):
        key = (precision, target, core)
        if key not in made:
            folder = root / f"{precision}_{target}_{core}"
            b = export.export_bundle(folder, "proposed", precision, robot=robot, overrides=_overrides(robot))
            (b / "harness.c").write_text(fb.harness_c(traj, precision))
            fb.make(b, target, b / "harness.c", "build", core=core)
            if target == "host":
                made[key] = fb.parse_output(fb.run_host(b, "build"), precision), None
            else:
                elf = fb.arm_elf(b, "build")
                made[key] = fb.parse_output(fb.run_qemu(elf, core=core), precision), elf
        return made[key]
    return get


def _float_tolerance(robot, traj, ref) -> float:
    """Twice the input-rounding floor (the double step on float-rounded inputs and parameters,
    against the host double build's ``ref``) plus 64 float ulps of the largest torque."""
    rb = robot_mod.load(robot)
    step, init = rb.casadi("proposed_step"), rb.casadi("proposed_init")
    f32 = lambda v: np.asarray(v, np.float32).astype(float)   # noqa: E731
    p, lim = f32(traj["p"]), f32(traj["tau_max"])
    x = np.asarray(init(f32(traj["q0"]), f32(traj["dq0"]), p).full()).ravel()
    tau_in = []
    for i in range(N_SAMPLES):
        args = [f32(traj[k][i]) for k in ("q", "dq", "qd", "dqd", "ddqd")]
        tau, x, _, _, _ = (np.asarray(v.full()).ravel() for v in step(*args, x, p, lim))
        tau_in.append(tau)
    e_in = np.max(np.abs(np.array(tau_in) - ref))
    return 2 * e_in + 64 * float(np.spacing(np.float32(np.max(np.abs(ref)))))


def test_recorded_loop_saturates_every_joint(robot, traj):
    tau, lim = np.array(traj["tau"]), np.array(LIMITS[str(robot)])
    assert np.all(np.abs(tau) <= lim)
    assert np.all((np.abs(tau) == lim).any(axis=0)), "a limit never binds: the test would not exercise SPEC §9"
    assert list(traj["tau_max"]) == LIMITS[str(robot)]


def test_bundle_has_the_robots_sizes_and_limits(robot, tmp_path):
    b = export.export_bundle(tmp_path / "b", "proposed", "float", robot=robot)
    h = (b / "include" / "ftsmc.h").read_text()
    rb = robot_mod.load(robot)
    n, effort = rb.n, rb.limits["effort"]
    assert f"#define FTSMC_NQ {n}" in h and f'#define FTSMC_MODEL "{rb.name}"' in h
    assert all(f"{e!r}f" in (b / "src" / "ftsmc.c").read_text() + h for e in effort)


def test_host_double_equals_casadi(traj, outputs):
    _need(arm=False)
    out, _ = outputs("double")
    assert not out["rc"].any()
    for k in ("tau", "s", "d_hat"):
        ref = np.array(traj[k])
        assert np.max(np.abs(out[k] - ref) / np.maximum(1.0, np.abs(ref))) <= 1e-12, k


def test_cortex_m7_double_matches_host_double_in_hardware(outputs):
    """Double on the M7's FPU (newlib libm) against glibc double: agreement to rounding, and no
    software double in the ELF."""
    _need(arm=True)
    ref = outputs("double")[0]["tau"]
    out, elf = outputs("double", "arm", "m7")
    assert not out["rc"].any()
    assert np.max(np.abs(out["tau"] - ref) / np.maximum(1.0, np.abs(ref))) <= 1e-12
    assert not [s for s in fb.symbols(elf) if s.startswith("__aeabi_d")]
    assert fb.heap_symbols(elf) == []


def test_cortex_m4f_float_matches_host_double(robot, traj, outputs):
    """Float firmware against the host double build with the tolerance of tests/test_firmware.py:
    twice the input-rounding floor (the double step on float-rounded inputs) plus 64 float ulps
    of the largest torque."""
    _need(arm=True)
    ref = outputs("double")[0]["tau"]
    tol = _float_tolerance(robot, traj, ref)
    out, elf = outputs("float", "arm", "m4f")
    assert not out["rc"].any()
    err = np.max(np.abs(out["tau"] - ref))
    print(f"{robot}: float M4F vs host double max |dtau| = {err:.3g} N m, tolerance {tol:.3g}")
    assert err <= tol
    assert fb.double_math_symbols(elf) == []


def test_baked_float_firmware_of_a_robot_folder_matches_the_host_double_build(own_arm, tmp_path):
    """`ftsmc export --robot DIR --bake` (a robot made by ftsmc new): the float baked bundle under
    QEMU (Cortex-M4F) against the host double build with runtime parameters, over the recorded loop."""
    _need(arm=True)
    folder = own_arm[0]
    tr = fb.record_trajectory(N_SAMPLES, case=5, robot=folder)
    out = {}
    for precision, bake, target in (("double", False, "host"), ("float", True, "arm")):
        b = export.export_bundle(tmp_path / f"{precision}{int(bake)}", "proposed", precision, bake, robot=folder)
        (b / "harness.c").write_text(fb.harness_c(tr, precision))
        fb.make(b, target, b / "harness.c", "build")
        out[precision] = fb.parse_output(fb.run_host(b, "build") if target == "host"
                                         else fb.run_qemu(fb.arm_elf(b, "build")), precision)
    ref, got = out["double"]["tau"], out["float"]["tau"]
    assert not out["float"]["rc"].any() and not out["double"]["rc"].any()
    assert np.max(np.abs(ref - np.array(tr["tau"])) / np.maximum(1.0, np.abs(ref))) <= 1e-12
    tol = _float_tolerance(folder, tr, ref)
    assert np.max(np.abs(got - ref)) <= tol, (np.max(np.abs(got - ref)), tol)
