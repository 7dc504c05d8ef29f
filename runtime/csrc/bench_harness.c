/* Benchmark harness (hand-written, not generated): times one CasADi-generated C function.
 * Compiled by ftsmc.runtime.bench together with the function's C file, with
 *   -DFN=<symbol> -DFN_H="<symbol>.h"
 * bench_call evaluates once (to check values); bench_time calls FN n_calls times per sample
 * and writes the nanoseconds per call of each of `repeats` samples (clock_gettime, monotonic). */
#define _POSIX_C_SOURCE 199309L
#include <time.h>
#include FN_H

#define CAT(a, b) a##b
#define XCAT(a, b) CAT(a, b)
#define MAXI(a, b) ((a) > (b) ? (a) : (b))
#define SZ_ARG MAXI(XCAT(FN, _SZ_ARG), 1)
#define SZ_RES MAXI(XCAT(FN, _SZ_RES), 1)
#define SZ_IW MAXI(XCAT(FN, _SZ_IW), 1)
#define SZ_W MAXI(XCAT(FN, _SZ_W), 1)

static double now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return 1e9 * (double)ts.tv_sec + (double)ts.tv_nsec;
}

int bench_call(const casadi_real **in, casadi_real **out) {
    const casadi_real *arg[SZ_ARG];
    casadi_real *res[SZ_RES];
    casadi_int iw[SZ_IW];
    casadi_real w[SZ_W];
    casadi_int i;
    for (i = 0; i < XCAT(FN, _n_in)(); ++i) arg[i] = in[i];
    for (i = 0; i < XCAT(FN, _n_out)(); ++i) res[i] = out[i];
    return FN(arg, res, iw, w, 0);
}

int bench_time(const casadi_real **in, casadi_real **out, long n_calls, int repeats, double *ns) {
    const casadi_real *arg[SZ_ARG];
    casadi_real *res[SZ_RES];
    casadi_int iw[SZ_IW];
    casadi_real w[SZ_W];
    casadi_int i;
    long k;
    int r, rc = 0;
    for (i = 0; i < XCAT(FN, _n_in)(); ++i) arg[i] = in[i];
    for (i = 0; i < XCAT(FN, _n_out)(); ++i) res[i] = out[i];
    for (r = 0; r < repeats; ++r) {
        double t0 = now_ns();
        for (k = 0; k < n_calls; ++k) rc |= FN(arg, res, iw, w, 0);
        ns[r] = (now_ns() - t0) / (double)n_calls;
    }
    return rc;
}
