"""Firmware export (issue #5): the bundle builds warning-free, matches CasADi on the host and,
on an emulated Cortex-M4F (QEMU mps2-an386), matches the host double build within a float
tolerance derived below; no heap, float builds call only float math, --bake equals runtime
parameters, and non-finite input is refused without touching the state.

Needs gcc and make (host tests) and arm-none-eabi-gcc, newlib and qemu-system-arm (firmware
tests); they skip with the reason when missing, unless FTSMC_REQUIRE_FIRMWARE_TOOLS=1 (CI)."""
import os
import subprocess
import sys

import numpy as np
import pytest

from ftsmc.runtime import build, cli, export, scenario
from ftsmc.runtime.bench import firmware as fb

N_SAMPLES = 400     # 0.08 s of case 1: the transient, where the observer and surface work hardest
REL = 1e-12         # double vs double


def _need(arm: bool):
    missing = fb.missing_tools(arm)
    if missing:
        msg = f"firmware tools missing: {', '.join(missing)} (apt-get install gcc make" + (
            " gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm)" if arm else ")")
        if os.environ.get("FTSMC_REQUIRE_FIRMWARE_TOOLS") == "1":
            pytest.fail(msg + " but FTSMC_REQUIRE_FIRMWARE_TOOLS=1")
        pytest.skip(msg)


@pytest.fixture(scope="module")
def traj():
    return fb.record_trajectory(N_SAMPLES)


@pytest.fixture(scope="module")
def bundles(tmp_path_factory, traj):
    """Lazily exported bundles with the replay harness: (precision, baked) -> folder."""
    root, made = tmp_path_factory.mktemp("fw"), {}

    def get(precision, baked=False):
        key = (precision, baked)
        if key not in made:
            b = export.export_bundle(root / f"{precision}_{int(baked)}", "proposed", precision, baked)
            (b / "harness.c").write_text(fb.harness_c(traj, precision))
            made[key] = b
        return made[key]
    return get


@pytest.fixture(scope="module")
def host_out(bundles):
    """Host gcc build (-Werror) of the harness -> parsed output."""
    cache = {}

    def get(precision, baked=False):
        if (precision, baked) not in cache:
            b = bundles(precision, baked)
            fb.make(b, "host", b / "harness.c", "build/h")
            cache[precision, baked] = fb.parse_output(fb.run_host(b, "build/h"), precision)
        return cache[precision, baked]
    return get


@pytest.fixture(scope="module")
def arm_build(bundles):
    """arm-none-eabi-gcc build (-Werror, Cortex-M4F hard float) -> (elf, parsed QEMU output)."""
    cache = {}

    def get(precision, baked=False):
        if (precision, baked) not in cache:
            b = bundles(precision, baked)
            fb.make(b, "arm", b / "harness.c", "build/a")
            elf = fb.arm_elf(b, "build/a")
            cache[precision, baked] = elf, fb.parse_output(fb.run_qemu(elf), precision)
        return cache[precision, baked]
    return get


def _scale(a):
    return np.maximum(1.0, np.abs(a))


# --- export itself (no compiler needed) ---------------------------------------------------------
@pytest.mark.parametrize("argv, word", [(["--controller", "pid"], "--controller"),
                                        (["--precision", "half"], "--precision")])
def test_export_rejects_bad_options_in_one_line(argv, word, tmp_path, capsys):
    assert cli.main(["export", *argv, "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and word in err and "Traceback" not in err, err


def test_export_layout_order_and_determinism(tmp_path):
    a = export.export_bundle(tmp_path / "a", "ndo", "double")
    b = export.export_bundle(tmp_path / "b", "ndo", "double")
    assert export.bundle_digest(a) == export.bundle_digest(b)
    for rel in ("include/ftsmc.h", "src/ftsmc.c", "src/arm2pm_ndo_step.c", "src/arm2pm_ndo_init.c",
                "example/main.c", "Makefile", "README.md", "board/mps2.ld"):
        assert (a / rel).is_file(), rel
    entry = scenario.load().robot.function("ndo_step")
    names = scenario.load().robot.entries("ndo_step", "p")
    header = (a / "include" / "ftsmc.h").read_text()
    assert f"#define FTSMC_NPARAMS {len(names)}" in header
    enum = [f"FTSMC_P_{n} = {i}" for i, n in enumerate(names)]
    assert all(e in header for e in enum)
    # the copied generated C is byte-identical to generated/ (never edited)
    gen = build.generated_dir() / entry["files"]["double"]["c"]
    assert (a / "src" / gen.name).read_bytes() == gen.read_bytes()


def test_export_and_bake_need_no_sympy(tmp_path):
    code = ("import sys\nsys.modules['sympy'] = None\n"
            "from ftsmc.runtime import export\nfrom ftsmc.runtime.bench import firmware\n"
            f"export.export_bundle({str(tmp_path / 'b')!r}, 'proposed', 'float', True)\n"
            "assert 'sympy' not in [m.split('.')[0] for m, v in sys.modules.items() if v is not None]\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "b" / "src" / "arm2pm_proposed_step_baked_f32.c").is_file()


def test_benchmarks_section_is_replaced_in_place(tmp_path):
    path = tmp_path / "BENCHMARKS.md"
    path.write_text("# Benchmarks\n\n## Other\nkeep\n\n" + fb.SECTION + "\nold\n\n## Later\nkeep too\n")
    fb.write_benchmarks(fb.SECTION + "\nnew\n", path)
    text = path.read_text()
    assert "old" not in text and "new" in text and text.count("keep") == 2 and text.count(fb.SECTION) == 1


# --- host builds ----------------------------------------------------------------------------------
def test_host_double_equals_casadi(traj, host_out):
    """The bundle's C (gcc, double) against the CasADi step Function that produced the trajectory."""
    _need(arm=False)
    out = host_out("double")
    assert not out["rc"].any()
    for k in ("tau", "s", "d_hat"):
        err = np.max(np.abs(out[k] - traj[k]) / _scale(traj[k]))
        assert err <= REL, f"{k}: {err:.3g}"


def test_bake_equals_runtime_parameters(host_out):
    _need(arm=False)
    run, baked = host_out("double"), host_out("double", True)
    err = np.max(np.abs(baked["tau"] - run["tau"]) / _scale(run["tau"]))
    assert not baked["rc"].any() and err <= REL, f"baked vs runtime: {err:.3g}"


@pytest.mark.parametrize("target", ["host", "arm"])
def test_nonfinite_input_is_refused(target, host_out, arm_build):
    """NaN/inf input -> FTSMC_ERR_INPUT (1); finite input whose result overflows -> FTSMC_ERR_OUTPUT
    (2); either way tau is zero and the state, s and D_hat are unchanged."""
    _need(arm=target == "arm")
    out = host_out("double") if target == "host" else arm_build("float")[1]
    cases = out["nonfinite"]
    assert set(cases) == {lab for lab, _, _ in fb._NONFINITE}
    for label, (rc, tau_zero, state_same) in cases.items():
        assert rc == (2 if label == "overflow_dq" else 1), (label, rc)
        assert tau_zero and state_same, label


def test_all_controllers_build_warning_free(tmp_path):
    """Every controller, both precisions, runtime and baked: gcc and arm-none-eabi-gcc -Werror."""
    _need(arm=True)
    for cid in scenario.load().robot.controllers:
        for precision in export.PRECISIONS:
            for baked in (False, True):
                b = export.export_bundle(tmp_path / f"{cid}_{precision}_{int(baked)}", cid, precision, baked)
                fb.make(b, "arm", b / "example" / "main.c", "build")
                if precision == "double" and not baked:
                    fb.make(b, "host", b / "example" / "main.c", "build")
                    assert "tau =" in fb.run_host(b, "build")


# --- firmware on the emulated Cortex-M4F ----------------------------------------------------------
def test_firmware_double_matches_host_double(host_out, arm_build):
    """Same precision, different libm (newlib soft-double vs glibc): agreement to rounding."""
    _need(arm=True)
    ref, fw = host_out("double")["tau"], arm_build("double")[1]["tau"]
    err = np.max(np.abs(fw - ref) / _scale(ref))
    assert err <= 1e-12, f"{err:.3g}"


@pytest.mark.parametrize("baked", [False, True])
def test_firmware_float_matches_host_double(baked, traj, host_out, arm_build):
    """Float firmware torques against the host double build, with a tolerance from first principles.

    The float firmware cannot be better than its inputs: q, q', the reference and the parameters
    rounded to float (relative 6e-8). We measure that floor exactly by running the double CasADi
    step on the float-rounded inputs (error e_in); it is large compared with one float ulp because
    the observer's sig^(1/2)(eta) term has an unbounded slope at eta = 0, so a rounding of the
    velocity moves z1, z2 and thus D_hat and tau by far more than the rounding itself. On top, the
    float arithmetic of one step (~300 operations, each with relative error <= 2^-24) and its
    propagation through the contracting observer state: allowed as 64 float ulps of the largest
    torque. Tolerance = 2 e_in + 64 ulp(max |tau|) (about 2e-4 N m here; observed ~4e-5 N m, about
    equal to e_in: the float arithmetic itself adds almost nothing).
    """
    _need(arm=True)
    step = build.load_function("arm2pm_proposed_step")
    init = build.load_function("arm2pm_proposed_init")
    f32 = lambda v: np.asarray(v, np.float32).astype(float)   # noqa: E731
    p = f32(traj["p"])
    x = np.asarray(init(f32(traj["q0"]), f32(traj["dq0"]), p).full()).ravel()
    tau_in = []
    for i in range(N_SAMPLES):
        args = [f32(traj[k][i]) for k in ("q", "dq", "qd", "dqd", "ddqd")]
        tau, x, _, _, _ = (np.asarray(v.full()).ravel() for v in step(*args, x, p, [np.inf] * 2))
        tau_in.append(tau)
    ref = host_out("double")["tau"]
    e_in = np.max(np.abs(np.array(tau_in) - ref))
    tol = 2 * e_in + 64 * float(np.spacing(np.float32(np.max(np.abs(ref)))))
    elf, out = arm_build("float", baked)
    assert not out["rc"].any()
    err = np.max(np.abs(out["tau"] - ref))
    print(f"float firmware ({'baked' if baked else 'runtime'}) vs host double: max |dtau| = {err:.3g} N m, input-rounding floor "
          f"{e_in:.3g}, tolerance {tol:.3g}")
    assert err <= tol, f"max |dtau| = {err:.3g} N m > tolerance {tol:.3g} (e_in = {e_in:.3g})"
    assert tol < 1e-3, "tolerance itself became loose: check the observer's conditioning"


@pytest.mark.parametrize("precision", ["float", "double"])
def test_firmware_has_no_heap(precision, arm_build):
    _need(arm=True)
    elf = arm_build(precision)[0]
    assert fb.heap_symbols(elf) == [], "dynamic memory linked into the firmware"


@pytest.mark.parametrize("baked", [False, True])
def test_float_firmware_calls_only_float_math(baked, bundles, arm_build):
    """No double math (sin, pow, ...) and no soft-double helpers (__aeabi_d*, __aeabi_f2d) in the
    linked ELF nor in any object of the bundle."""
    _need(arm=True)
    elf = arm_build("float", baked)[0]
    assert fb.double_math_symbols(elf) == []
    objs = sorted(elf.parent.glob("*.o"))
    assert any("_step" in o.name for o in objs)
    for o in objs:
        assert fb.double_math_symbols(o) == [], o.name
    assert {"powf", "sinf", "cosf"} <= set(fb.symbols(elf))


# --- ftsmc_step on storage ftsmc_init never initialised (issue 18) ------------------------------------
UNINIT_C = r"""/* ftsmc_step on a ftsmc_t whatever its bytes: only a successful ftsmc_init makes it step. */
#include <string.h>

#include "board.h"
#include "ftsmc.h"

static ftsmc_t c, other;
static const ftsmc_real params[FTSMC_NPARAMS] = FTSMC_DEFAULT_PARAMS;
static ftsmc_real z[FTSMC_NQ];

/* "U <label> <rc> <tau all zero>" for one step of `ctrl` at q = dq = reference = 0 */
static void step(const char *label, ftsmc_t *ctrl)
{
    ftsmc_real tau[FTSMC_NQ];
    char out[6] = {' ', '0', ' ', '0', '\n', '\0'};
    int i, zero = 1, rc;
    for (i = 0; i < FTSMC_NQ; ++i) {
        tau[i] = 123;
    }
    rc = ftsmc_step(ctrl, z, z, z, z, z, tau);
    for (i = 0; i < FTSMC_NQ; ++i) {
        zero = zero && tau[i] == 0;
    }
    out[1] = (char)('0' + (rc >= 0 && rc <= 9 ? rc : 0));
    out[3] = (char)('0' + zero);
    board_puts("U ");
    board_puts(label);
    board_puts(out);
}

int main(void)
{
    static const unsigned char fills[] = {0x00, 0x01, 0x11, 0x5a, 0xa5, 0x7f, 0x80, 0xfe, 0xff};
    unsigned long x = 12345;
    unsigned i, k;
    ftsmc_real nan_q[FTSMC_NQ];
    step("static", &c);                            /* never initialised, zeroed by C */
    for (i = 0; i < sizeof fills; ++i) {          /* stale memory of one repeated byte */
        memset(&c, fills[i], sizeof c);
        step("fill", &c);
    }
    for (k = 0; k < 200; ++k) {                   /* random bytes (LCG) */
        unsigned char *b = (unsigned char *)&c;
        for (i = 0; i < sizeof c; ++i) {
            x = (x * 1103515245UL + 12345UL) & 0x7fffffffUL;
            b[i] = (unsigned char)(x >> 16);
        }
        step("random", &c);
    }
    if (ftsmc_init(&c, params, z, z) != FTSMC_INIT_OK) {
        board_puts("init failed\n");
        return 1;
    }
    step("initialised", &c);
    memcpy(&other, &c, sizeof c);                  /* a copy of an initialised controller is one */
    step("copy", &other);
    for (i = 0; i < FTSMC_NQ; ++i) {
        nan_q[i] = (ftsmc_real)NAN;
    }
    (void)ftsmc_init(&c, params, nan_q, z);        /* a failing init on initialised storage */
    step("reinit_failed", &c);
    board_puts("END\n");
    return 0;
}
"""


def _uninit_lines(text: str) -> list[tuple[str, int, int]]:
    assert "END" in text.split(), text[-2000:]
    return [(p[1], int(p[2]), int(p[3])) for p in (ln.split() for ln in text.splitlines()) if p and p[0] == "U"]


@pytest.mark.parametrize("target, precision, baked", [("host", "double", False), ("host", "float", True),
                                                      ("arm", "float", True), ("arm", "float", False)])
def test_step_refuses_storage_init_never_initialised(target, precision, baked, bundles):
    """Static (zero), byte-filled and random storage: FTSMC_ERR_INIT with tau zero, always -- a
    non-zero 'ready' byte used to pass -- also after a failed re-init; an initialised controller
    and a copy of it step."""
    _need(arm=target == "arm")
    b = bundles(precision, baked)
    main = b / "uninit.c"
    main.write_text(UNINIT_C)
    fb.make(b, target, main, f"build/u-{target}")
    out = fb.run_host(b, f"build/u-{target}") if target == "host" else fb.run_qemu(fb.arm_elf(b, f"build/u-{target}"))
    lines = _uninit_lines(out)
    refused = [(lab, rc, zero) for lab, rc, zero in lines if lab in ("static", "fill", "random", "reinit_failed")]
    assert len(refused) == 1 + 9 + 200 + 1
    assert all(rc == 4 and zero for _, rc, zero in refused), [r for r in refused if r[1:] != (4, 1)][:5]
    assert [(lab, rc) for lab, rc, _ in lines if lab in ("initialised", "copy")] == [("initialised", 0), ("copy", 0)]
