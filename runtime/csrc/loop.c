/* Closed loop of SPEC §5 in C: controller step at h (explicit Euler inside the generated step),
 * plant by RK4 with the torque held, sums-of-sines disturbance, and reference (sums of sines, or
 * a table of qd, qd', qd'' per sample: a reference from a file, runtime/reference.py); with the
 * drive's sensing and actuation of SPEC §13 when a scenario sets them (ftsmc.runtime.sensing holds
 * the same models in Python, operation for operation; with every entry off the loop does exactly
 * the floating-point operations of SPEC §5's loop).
 * Compiled once per (model, controller) by ftsmc.runtime.simulate with
 *   -DNQ -DNX -DNP -DNA -DNF -DK3_INDEX -DSTEP=<sym> -DFD=<sym>
 *   -DSTEP_H="<sym>.h" -DFD_H="<sym>.h"                      (hand-written, not generated) */
#include <math.h>
#include <string.h>
#include STEP_H
#include FD_H

#define CAT(a, b) a##b
#define XCAT(a, b) CAT(a, b)
#define MAXI(a, b) ((a) > (b) ? (a) : (b))
#define STEP_ARG MAXI(XCAT(STEP, _SZ_ARG), 1)
#define STEP_RES MAXI(XCAT(STEP, _SZ_RES), 1)
#define STEP_IW MAXI(XCAT(STEP, _SZ_IW), 1)
#define STEP_W MAXI(XCAT(STEP, _SZ_W), 1)
#define FD_ARG MAXI(XCAT(FD, _SZ_ARG), 1)
#define FD_RES MAXI(XCAT(FD, _SZ_RES), 1)
#define FD_IW MAXI(XCAT(FD, _SZ_IW), 1)
#define FD_W MAXI(XCAT(FD, _SZ_W), 1)

/* x_i(t) = off_i + sum_j (a_ij sin(phi_ij) + b_ij cos(phi_ij)), phi_ij = w_ij t + r_i t^2 / 2 (a chirp:
 * frequency w_ij + r_i t), and for r = 0 its first two derivatives;
 * spec = [off (NQ), w (NQ*K), a (NQ*K), b (NQ*K), r (NQ)], row-major per joint. */
static void sines(int K, const double *spec, double t, double *x, double *dx, double *ddx) {
    const double *off = spec, *frq = spec + NQ, *a = frq + NQ * K, *b = a + NQ * K, *r = b + NQ * K;
    int i, j;
    for (i = 0; i < NQ; ++i) {
        x[i] = off[i];
        if (dx) dx[i] = 0.0;
        if (ddx) ddx[i] = 0.0;
        for (j = 0; j < K; ++j) {
            double w = frq[i * K + j], ai = a[i * K + j], bi = b[i * K + j], sn, cs, phi;
            if (ai == 0.0 && bi == 0.0) continue;          /* padding of shorter sums */
            phi = r[i] != 0.0 ? w * t + 0.5 * r[i] * t * t : w * t;
            sn = sin(phi);
            cs = cos(phi);
            x[i] += ai * sn + bi * cs;
            if (dx) dx[i] += w * (ai * cs - bi * sn);
            if (ddx) ddx[i] -= w * w * (ai * sn + bi * cs);
        }
    }
}

/* q'' = N^-1 (tau - B q' - G - F) of the generated forward dynamics */
static int forward(const double *q, const double *dq, const double *tau, const double *pa,
                   const double *pf, double *ddq) {
    const double *arg[FD_ARG];
    double *res[FD_RES];
    int iw[FD_IW];
    double w[FD_W];
    arg[0] = q; arg[1] = dq; arg[2] = tau; arg[3] = pa; arg[4] = pf;
    res[0] = ddq;
    return FD(arg, res, iw, w, 0);
}

/* One RK4 step of the true plant over h with tau held; td[s] = tau_d at the stage times
 * t, t + h/2, t + h/2, t + h (evaluated once per distinct time by the caller). With ta (the
 * actuator's lag state, SPEC §13) the torque at stage s is tau + (ta - tau) e[s] (the lag solved
 * exactly with tau held), and ta advances to the step's end. */
static int plant_rk4(double h, double *q, double *dq, const double *tau, const double *pa,
                     const double *pf, const double *const td[4], double *ta, const double e[4]) {
    double kq[4][NQ], kv[4][NQ], qs[NQ], vs[NQ], tt[NQ];
    static const double c[4] = {0.0, 0.5, 0.5, 1.0};
    int s, i;
    for (s = 0; s < 4; ++s) {
        for (i = 0; i < NQ; ++i) {
            qs[i] = q[i] + (s ? c[s] * h * kq[s - 1][i] : 0.0);
            vs[i] = dq[i] + (s ? c[s] * h * kv[s - 1][i] : 0.0);
        }
        if (ta)
            for (i = 0; i < NQ; ++i) tt[i] = (s ? tau[i] + (ta[i] - tau[i]) * e[s] : ta[i]) + td[s][i];
        else
            for (i = 0; i < NQ; ++i) tt[i] = tau[i] + td[s][i];
        if (forward(qs, vs, tt, pa, pf, kv[s])) return 1;
        for (i = 0; i < NQ; ++i) kq[s][i] = vs[i];
    }
    for (i = 0; i < NQ; ++i) {
        q[i] += h / 6.0 * (kq[0][i] + 2.0 * kq[1][i] + 2.0 * kq[2][i] + kq[3][i]);
        dq[i] += h / 6.0 * (kv[0][i] + 2.0 * kv[1][i] + 2.0 * kv[2][i] + kv[3][i]);
    }
    if (ta)
        for (i = 0; i < NQ; ++i) ta[i] = tau[i] + (ta[i] - tau[i]) * e[3];
    return 0;
}

/* The plant over one control period [k h, (k + 1) h): sub RK4 steps of h / sub with u held
 * (through the lag state ta when not NULL). td holds tau_d at t = k h on entry and at (k + 1) h
 * on return (so a caller looping over periods evaluates each time once). */
static int plant_period(int k, double h, int sub, double *q, double *dq, const double *u, const double *pa,
                        const double *pf, int Kd, const double *dist, double *td, double *ta, const double e[4]) {
    double td_half[NQ], td_next[NQ], t = k * h, hs = h / sub;
    const double *stages[4];
    int j;
    stages[0] = td; stages[1] = stages[2] = td_half; stages[3] = td_next;
    for (j = 0; j < sub; ++j) {
        double ts = j == 0 ? t : t + j * hs;
        sines(Kd, dist, ts + 0.5 * hs, td_half, 0, 0);
        sines(Kd, dist, j + 1 == sub ? (k + 1) * h : t + (j + 1) * hs, td_next, 0, 0);
        if (plant_rk4(hs, q, dq, u, pa, pf, stages, ta, e)) return 1;
        memcpy(td, td_next, sizeof td_next);
    }
    return 0;
}

/* The lumped disturbance the log holds: q''_true at (q, dq, applied + td) minus q''_nominal at
 * (q, dq, cmd), the command the controller's observer saw (f0 without friction). */
static int lumped(const double *q, const double *dq, const double *applied, const double *cmd, const double *td,
                  const double *p_nom, const double *p_plant, const double *p_fric, double *D) {
    double tt[NQ], a_true[NQ], a_nom[NQ], zero_f[NF];
    int i;
    memset(zero_f, 0, sizeof zero_f);
    zero_f[NQ] = 1.0;                       /* vs: any positive value; Fc = Fv = 0 */
    for (i = 0; i < NQ; ++i) tt[i] = applied[i] + td[i];
    if (forward(q, dq, tt, p_plant, p_fric, a_true) || forward(q, dq, cmd, p_nom, zero_f, a_nom)) return 1;
    for (i = 0; i < NQ; ++i) D[i] = a_true[i] - a_nom[i];
    return 0;
}

/* The world vector of ftsmc.runtime.sensing.Drive.packed (SPEC §13). */
enum { W_DIFF, W_ALPHA, W_DELAY, W_SUB, W_NOISE, W_EHALF, W_EFULL, W_LAG, W_HEAD };

/* Rounded to steps of d (0: exact); nearbyint rounds half to even, as NumPy's rint. */
static double quantum(double x, double d) { return d > 0.0 ? d * nearbyint(x / d) : x; }

/* Log row: t, q, dq, qd, tau, s, D, D_hat, k3 (k3 only when K3_INDEX >= 0), qm, dqm, tau_cmd. */
#define K3COLS (K3_INDEX >= 0 ? NQ : 0)
#define NCOLS (1 + 10 * NQ + K3COLS)

int ftsmc_ncols(void) { return NCOLS; }

/* Runs n_steps samples, logging every log_every-th (rows = ceil(n_steps / log_every)).
 * tau_max: actuator limits (+inf: none); the step returns the saturated command tau_cmd, which
 * drives its observer; the plant gets, and the log's tau holds, the applied torque (tau_cmd
 * delayed, quantised and lagged as the world vector says; tau_cmd itself when it is ideal).
 * p_nom: nominal arm parameters (for D = q''_true - f0(tau_cmd)); f0 uses zero friction.
 * world: sensing.Drive.packed; noise: n_steps x NQ encoder noise (read when world[W_NOISE]);
 * dline: delay-line storage, max(1, delay) x NQ zeros.
 * ref_tab: NULL (the sines of ref), or n_steps rows of qd, qd', qd'' (3 NQ each).
 * Returns 0, or 1 + the index of the first sample whose torque or state is not finite
 * (or whose commanded torque is NaN). */
int ftsmc_closed_loop(int n_steps, int log_every, double h, const double *p_ctrl, const double *tau_max,
                      const double *p_nom, const double *p_plant, const double *p_fric, const double *x0,
                      const double *q0, const double *dq0, int Kr, const double *ref, int Kd, const double *dist, double *log,
                      const double *world, const double *noise, double *dline, const double *ref_tab) {
    double q[NQ], dq[NQ], qd[NQ], dqd[NQ], ddqd[NQ], x[NX > 0 ? NX : 1], xn[NX > 0 ? NX : 1];
    double tau[NQ], tau_raw[NQ], s[NQ], dhat[NQ], td[NQ], D[NQ];
    double qm[NQ], dqm[NQ], qprev[NQ], u[NQ], ta[NQ], e[4];
    const double *enc = world + W_HEAD, *res_tau = world + W_HEAD + NQ;
    const double *arg[STEP_ARG];
    double *res[STEP_RES];
    int iw[STEP_IW];
    double w[STEP_W];
    int i, k, row = 0, diff = world[W_DIFF] != 0.0, delay = (int)world[W_DELAY], sub = (int)world[W_SUB];
    int lag = world[W_LAG] != 0.0;
    double alpha = world[W_ALPHA];
    memcpy(q, q0, sizeof q);
    memcpy(dq, dq0, sizeof dq);
    memcpy(dqm, dq0, sizeof dqm);           /* the velocity filter starts at q'(0) */
    memset(ta, 0, sizeof ta);               /* the lag's torque, and the delay line's, start at 0 */
    e[0] = 1.0; e[1] = e[2] = world[W_EHALF]; e[3] = world[W_EFULL];
    if (NX > 0) memcpy(x, x0, sizeof(double) * NX);
    sines(Kd, dist, 0.0, td, 0, 0);
    for (k = 0; k < n_steps; ++k) {
        double t = k * h;
        if (ref_tab) {
            const double *rk = ref_tab + (long)k * 3 * NQ;
            memcpy(qd, rk, sizeof qd);
            memcpy(dqd, rk + NQ, sizeof dqd);
            memcpy(ddqd, rk + 2 * NQ, sizeof ddqd);
        } else
            sines(Kr, ref, t, qd, dqd, ddqd);
        for (i = 0; i < NQ; ++i) {          /* what the controller reads: encoder, velocity */
            qm[i] = quantum(world[W_NOISE] != 0.0 ? q[i] + noise[(long)k * NQ + i] : q[i], enc[i]);
            if (!diff) dqm[i] = dq[i];
            else if (k > 0) dqm[i] = dqm[i] + alpha * ((qm[i] - qprev[i]) / h - dqm[i]);
            qprev[i] = qm[i];
        }
        arg[0] = qm; arg[1] = dqm; arg[2] = qd; arg[3] = dqd; arg[4] = ddqd; arg[5] = x; arg[6] = p_ctrl;
        arg[7] = tau_max;
        res[0] = tau; res[1] = xn; res[2] = s; res[3] = dhat; res[4] = tau_raw;
        if (STEP(arg, res, iw, w, 0)) return 1 + k;
        for (i = 0; i < NQ; ++i)
            if (!isfinite(tau[i]) || isnan(tau_raw[i])) return 1 + k;
        for (i = 0; i < NX; ++i)
            if (!isfinite(xn[i])) return 1 + k;
        for (i = 0; i < NQ; ++i) {          /* what the plant gets: delayed, quantised */
            double c = tau[i];
            if (delay > 0) {
                double *slot = dline + (long)(k % delay) * NQ + i;
                c = *slot;
                *slot = tau[i];
            }
            u[i] = quantum(c, res_tau[i]);
        }
        if (k % log_every == 0) {
            double *r = log + (long)row * NCOLS;
            const double *applied = lag ? ta : u;
            if (lumped(q, dq, applied, tau, td, p_nom, p_plant, p_fric, D)) return 1 + k;
            r[0] = t;
            for (i = 0; i < NQ; ++i) {
                r[1 + i] = q[i];
                r[1 + NQ + i] = dq[i];
                r[1 + 2 * NQ + i] = qd[i];
                r[1 + 3 * NQ + i] = applied[i];
                r[1 + 4 * NQ + i] = s[i];
                r[1 + 5 * NQ + i] = D[i];
                r[1 + 6 * NQ + i] = dhat[i];
#if K3_INDEX >= 0
                r[1 + 7 * NQ + i] = x[K3_INDEX + i];
#endif
                r[1 + 7 * NQ + K3COLS + i] = qm[i];
                r[1 + 8 * NQ + K3COLS + i] = dqm[i];
                r[1 + 9 * NQ + K3COLS + i] = tau[i];
            }
            ++row;
        }
        if (NX > 0) memcpy(x, xn, sizeof(double) * NX);
        if (plant_period(k, h, sub, q, dq, u, p_plant, p_fric, Kd, dist, td, lag ? ta : 0, e)) return 1 + k;
    }
    return 0;
}

/* The same plant and reference one period at a time, for `ftsmc pil` (runtime/pil/world.py),
 * so that a firmware in the loop meets exactly the plant of the loop above. */

/* qd, dqd, ddqd at t = k h, as ftsmc_closed_loop computes them. */
void ftsmc_reference(int k, double h, int Kr, const double *ref, double *qd, double *dqd, double *ddqd) {
    sines(Kr, ref, k * h, qd, dqd, ddqd);
}

/* The lumped disturbance the log holds at sample k: q''_true at (q, dq, applied + tau_d) minus
 * q''_nominal at (q, dq, cmd), the command the controller's observer saw. */
int ftsmc_lumped(int k, double h, const double *q, const double *dq, const double *applied, const double *cmd,
                 const double *p_nom, const double *p_plant, const double *p_fric, int Kd, const double *dist, double *D) {
    double td[NQ];
    sines(Kd, dist, k * h, td, 0, 0);
    return lumped(q, dq, applied, cmd, td, p_nom, p_plant, p_fric, D);
}

/* One period [k h, (k + 1) h) of the true plant with u held: the closed loop's own plant_period
 * (sub RK4 steps; ta: the actuator lag's state, updated, or NULL; e_half, e_full its factors). */
int ftsmc_plant_period(int k, double h, int sub, double *q, double *dq, const double *u, const double *p_plant,
                       const double *p_fric, int Kd, const double *dist, double *ta, double e_half, double e_full) {
    double td[NQ], e[4];
    e[0] = 1.0; e[1] = e[2] = e_half; e[3] = e_full;
    sines(Kd, dist, k * h, td, 0, 0);
    return plant_period(k, h, sub, q, dq, u, p_plant, p_fric, Kd, dist, td, ta, e);
}
