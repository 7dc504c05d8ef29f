"""Issue 12: the exported step under -fsanitize=address,undefined, fed tens of thousands of random
finite, huge, denormal and non-finite samples, spikes and a stuck encoder (float and double,
runtime and baked parameters): never a crash or sanitizer report, tau always finite and within
FTSMC_TAU_MAX, the state always finite and unchanged by a refused sample, recovery afterwards;
and ftsmc_init's status codes. A host gcc harness, independent of the Python runtime."""
import shutil
import subprocess

import numpy as np
import pytest

from ftsmc.runtime import export
from ftsmc.runtime.robot import load as load_robot

LIMIT = (40.0, 25.0)
N = 20000                 # samples per build (~1 s each under the sanitizers)
SAN = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-g", "-O1"]

HARNESS = r"""
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "ftsmc.h"

static ftsmc_t c;

static int try_init(const ftsmc_real *p, const ftsmc_real *q0, const ftsmc_real *dq0)
{
    int rc = ftsmc_init(&c, p, q0, dq0);
    ftsmc_real z[FTSMC_NQ] = {0}, tau[FTSMC_NQ];
    int step_rc = ftsmc_step(&c, z, z, z, z, z, tau);
    printf("%d %d %d\n", rc, ftsmc_bad_param(&c), step_rc);
    return rc;
}

int main(int argc, char **argv)
{
    static const ftsmc_real def[FTSMC_NPARAMS] = FTSMC_DEFAULT_PARAMS;
    ftsmc_real p[FTSMC_NPARAMS], q0[FTSMC_NQ] = {0}, dq0[FTSMC_NQ] = {0};
    if (argc == 2 && strcmp(argv[1], "init") == 0) {
        /* one line per case on stdin: index value which (p: parameter, q: q0[0], d: dq0[0], n: NULL params) */
        char which;
        int idx;
        double v;
        while (scanf(" %c %d %lf", &which, &idx, &v) == 3) {
            memcpy(p, def, sizeof p);
            q0[0] = q0[1] = 0;
            dq0[0] = dq0[1] = 0;
            if (which == 'p') p[idx] = (ftsmc_real)v;
            if (which == 'q') q0[0] = (ftsmc_real)v;
            if (which == 'd') dq0[0] = (ftsmc_real)v;
            try_init(which == 'n' ? NULL : p, q0, dq0);
        }
        return 0;
    }
    if (argc == 4 && strcmp(argv[1], "step") == 0) {
        FILE *in = fopen(argv[2], "rb"), *out = fopen(argv[3], "wb");
        ftsmc_real s[5 * FTSMC_NQ], tau[FTSMC_NQ];
        ftsmc_real x0q[FTSMC_NQ] = {(ftsmc_real)0.25, (ftsmc_real)2.1}, x0dq[FTSMC_NQ] = {0, 0};
        FILE *pf = fopen("p.bin", "wb");
        if (!in || !out || !pf || ftsmc_init(&c, def, x0q, x0dq) != FTSMC_INIT_OK) return 3;
        fwrite(def, sizeof def, 1, pf);
        fclose(pf);
        while (fread(s, sizeof s, 1, in) == 1) {
            ftsmc_real rc;
            rc = (ftsmc_real)ftsmc_step(&c, s, s + FTSMC_NQ, s + 2 * FTSMC_NQ, s + 3 * FTSMC_NQ, s + 4 * FTSMC_NQ, tau);
            fwrite(&rc, sizeof rc, 1, out);
            fwrite(tau, sizeof tau, 1, out);
            fwrite(c.x, sizeof c.x, 1, out);
        }
        fclose(in);
        fclose(out);
        return 0;
    }
    return 2;
}
"""


def _need_gcc():
    if shutil.which("gcc") is None:
        pytest.skip("gcc missing (apt-get install gcc)")


def _build(tmp_path, precision, baked):
    b = export.export_bundle(tmp_path / f"b_{precision}_{int(baked)}", "proposed", precision, baked,
                             overrides=[f"limits.tau_max=[{LIMIT[0]}, {LIMIT[1]}]"])
    (b / "fuzz.c").write_text(HARNESS)
    exe = b / "fuzz"
    srcs = [str(p) for p in sorted((b / "src").glob("*.c"))] + [str(b / "fuzz.c")]
    cmd = ["gcc", "-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror", "-Wdouble-promotion", *SAN,
           f"-I{b / 'include'}", f"-I{b / 'src'}", *srcs, "-o", str(exe), "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return b, exe


def _inputs(rng, precision, n):
    """n samples of (q, dq, qd, dqd, ddqd) x 2 joints: a moving reference with the arm still at
    case 1's q0 (stuck encoder) or wandering, then hostile entries: huge, denormal, NaN, +-inf,
    spikes of +10 rad on q and bursts of 1e30 reference acceleration; a clean stuck tail."""
    dt = np.float32 if precision == "float" else np.float64
    t = np.arange(n) * 2e-4
    qd = np.column_stack([np.sin(t), np.cos(t)])
    s = np.zeros((n, 5, 2))
    s[:, 0] = [0.25, 2.1] + 0.3 * rng.standard_normal((n, 2)) * (rng.random((n, 1)) < 0.5)
    s[:, 1] = 0.5 * rng.standard_normal((n, 2)) * (rng.random((n, 1)) < 0.5)
    s[:, 2], s[:, 3], s[:, 4] = qd, qd[:, ::-1] * [1, -1], -qd
    big = 3e38 if precision == "float" else 1e300
    tiny = 1e-40 if precision == "float" else 1e-310
    hostile = rng.random(n) < 0.3
    hostile[-3000:] = False                                           # the clean tail
    for i in np.nonzero(hostile)[0]:
        for _ in range(rng.integers(1, 4)):
            k, j = rng.integers(0, 5), rng.integers(0, 2)
            kind = rng.integers(0, 6)
            s[i, k, j] = [
                rng.choice([-1, 1]) * 10 ** rng.uniform(3, np.log10(big)),      # huge, finite
                rng.choice([-1, 1]) * tiny * rng.random(),                        # denormal
                np.nan, np.inf, -np.inf,
                s[i, k, j] + (10.0 if k == 0 else 1e30 if k == 4 else 1e4),       # spike
            ][kind]
    s[-3000:, 0], s[-3000:, 1] = [0.25, 2.1], 0.0                      # stuck encoder, reference moving
    return s.reshape(n, 10).astype(dt), hostile


@pytest.mark.parametrize("precision, baked", [("float", False), ("double", False), ("float", True), ("double", True)])
def test_exported_step_survives_hostile_inputs_under_sanitizers(tmp_path, precision, baked):
    _need_gcc()
    b, exe = _build(tmp_path, precision, baked)
    rng = np.random.default_rng(12 + 2 * baked + (precision == "float"))
    samples, hostile = _inputs(rng, precision, N)
    samples.tofile(b / "in.bin")
    r = subprocess.run([str(exe), "step", str(b / "in.bin"), str(b / "out.bin")], capture_output=True, text=True,
                       timeout=300, cwd=b)
    assert r.returncode == 0 and "runtime error" not in r.stderr and "Sanitizer" not in r.stderr, r.stderr[-3000:]
    nx = 8
    out = np.fromfile(b / "out.bin", dtype=samples.dtype).astype(float).reshape(N, 1 + 2 + nx)
    rc, tau, x = out[:, 0].astype(int), out[:, 1:3], out[:, 3:]
    assert set(np.unique(rc)) <= {0, 1, 2, 3, 5}
    assert np.all(np.isfinite(tau)) and np.all(np.isfinite(x))
    assert np.all(np.abs(tau) <= np.array(LIMIT, dtype=samples.dtype).astype(float))
    refused = rc != 0
    assert np.all(tau[refused] == 0)
    prev = np.vstack([x[:1], x[:-1]])
    kept = refused & (rc != 5)
    kept[0] = False
    assert np.array_equal(x[kept], prev[kept])                              # state unchanged when refused
    reset = np.nonzero(rc == 5)[0]                                          # restarted as ftsmc_init does
    dq = samples.reshape(N, 5, 2)[:, 1].astype(float)
    k3_0 = dict(zip(load_robot().entries("proposed_step", "p"),
                    np.fromfile(b / "p.bin", dtype=samples.dtype).astype(float)))["k3"]
    for i in reset:
        np.testing.assert_array_equal(x[i], np.concatenate([dq[i], [0, 0], [k3_0, k3_0], [0, 0]]))
    # a clean sample is refused only as the aftermath of a hostile one just before it
    recent = np.convolve(hostile, np.ones(50), "full")[:N] > 0
    assert not (refused & ~hostile & ~recent).any()
    assert refused[hostile].mean() > 0.3                                    # many hostile samples were refused
    assert np.all(rc[N - 3000 + 50:] == 0)                                  # recovered: the clean tail runs OK
    # (the adaptive k3 is not asserted: after an accepted absurd sample has thrown the observer far
    # off, k3 winds up while the observer re-converges -- thousands here; see docs/firmware.md)
    print(f"{precision} {'baked' if baked else 'runtime'}: {refused.sum()} of {hostile.sum()} hostile samples refused "
          f"(codes {dict(zip(*np.unique(rc[refused], return_counts=True)))}), max |tau| {np.abs(tau).max(0)}, "
          f"max k3 {x[:, 4:6].max():.4g}, {len(reset)} resets")


def test_init_returns_distinct_status_codes(tmp_path):
    _need_gcc()
    b, exe = _build(tmp_path, "float", False)
    names = load_robot().entries("proposed_step", "p")
    ix = names.index
    cases = [("ok", "p", 0, 1.0, (0, -1, 0)),
             ("dq0 = inf", "d", 0, float("inf"), (1, -1, 4)), ("q0 = nan", "q", 0, float("nan"), (1, -1, 4)),
             ("params NULL", "n", 0, 0.0, (2, -1, 4)), ("m1 = nan", "p", ix("m1"), float("nan"), (2, ix("m1"), 4)),
             ("m1 = -1", "p", ix("m1"), -1.0, (3, ix("m1"), 4)), ("h = 0", "p", ix("h"), 0.0, (3, ix("h"), 4)),
             ("b = 1", "p", ix("b"), 1.0, (4, ix("b"), 4)), ("nu1 = 1.5", "p", ix("nu1"), 1.5, (4, ix("nu1"), 4)),
             ("kap1 = -8", "p", ix("kap1"), -8.0, (4, ix("kap1"), 4)), ("a = 1.2 (a > b)", "p", ix("a"), 1.2, (4, ix("a"), 4)),
             ("beta_a = 1", "p", ix("beta_a"), 1.0, (4, ix("beta_a"), 4))]
    # "ok" sets m1 = 1.0 (its default): a valid change
    text = "".join(f"{w} {i} {v!r}\n".replace("nan", "nan").replace("inf", "inf") for _, w, i, v, _ in cases)
    r = subprocess.run([str(exe), "init"], input=text, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    got = [tuple(map(int, line.split())) for line in r.stdout.splitlines()]
    assert got == [want for *_, want in cases], list(zip([c[0] for c in cases], got))
    # codes are those of the header
    h = (b / "include" / "ftsmc.h").read_text()
    for name, code in (("FTSMC_INIT_ERR_STATE", 1), ("FTSMC_INIT_ERR_PARAM", 2), ("FTSMC_INIT_ERR_PHYSICAL", 3),
                       ("FTSMC_INIT_ERR_GAIN", 4), ("FTSMC_ERR_INIT", 4)):
        assert f"#define {name} {code}" in h


def test_baked_init_checks_the_state(tmp_path):
    _need_gcc()
    _, exe = _build(tmp_path, "double", True)
    r = subprocess.run([str(exe), "init"], input="p 9 -8.0\nd 0 inf\n", capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert [tuple(map(int, ln.split())) for ln in r.stdout.splitlines()] == [(0, -1, 0), (1, -1, 4)]
