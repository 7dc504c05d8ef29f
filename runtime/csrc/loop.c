/* Closed loop of SPEC §5 in C: controller step at h (explicit Euler inside the generated step),
 * plant by RK4 with the torque held, sums-of-sines disturbance, and reference (sums of sines, or
 * a table of qd, qd', qd'' per sample: a reference from a file, runtime/reference.py).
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
 * t, t + h/2, t + h/2, t + h (evaluated once per distinct time by the caller). */
static int plant_rk4(double h, double *q, double *dq, const double *tau, const double *pa,
                     const double *pf, const double *const td[4]) {
    double kq[4][NQ], kv[4][NQ], qs[NQ], vs[NQ], tt[NQ];
    static const double c[4] = {0.0, 0.5, 0.5, 1.0};
    int s, i;
    for (s = 0; s < 4; ++s) {
        for (i = 0; i < NQ; ++i) {
            qs[i] = q[i] + (s ? c[s] * h * kq[s - 1][i] : 0.0);
            vs[i] = dq[i] + (s ? c[s] * h * kv[s - 1][i] : 0.0);
        }
        for (i = 0; i < NQ; ++i) tt[i] = tau[i] + td[s][i];
        if (forward(qs, vs, tt, pa, pf, kv[s])) return 1;
        for (i = 0; i < NQ; ++i) kq[s][i] = vs[i];
    }
    for (i = 0; i < NQ; ++i) {
        q[i] += h / 6.0 * (kq[0][i] + 2.0 * kq[1][i] + 2.0 * kq[2][i] + kq[3][i]);
        dq[i] += h / 6.0 * (kv[0][i] + 2.0 * kv[1][i] + 2.0 * kv[2][i] + kv[3][i]);
    }
    return 0;
}

/* Log row: t, q, dq, qd, tau, s, D, D_hat, k3 (k3 only when K3_INDEX >= 0). */
#define NCOLS (1 + 7 * NQ + (K3_INDEX >= 0 ? NQ : 0))

int ftsmc_ncols(void) { return NCOLS; }

/* Runs n_steps samples, logging every log_every-th (rows = ceil(n_steps / log_every)).
 * tau_max: actuator limits (+inf: none); the plant gets, and the log holds, the applied torque.
 * p_nom: nominal arm parameters (for the true D = q''_true - f0); f0 uses zero friction.
 * ref_tab: NULL (the sines of ref), or n_steps rows of qd, qd', qd'' (3 NQ each).
 * Returns 0, or 1 + the index of the first sample whose torque or state is not finite
 * (or whose commanded torque is NaN). */
int ftsmc_closed_loop(int n_steps, int log_every, double h, const double *p_ctrl, const double *tau_max,
                      const double *p_nom, const double *p_plant, const double *p_fric, const double *x0,
                      const double *q0, const double *dq0, int Kr, const double *ref, int Kd, const double *dist, double *log,
                      const double *ref_tab) {
    double q[NQ], dq[NQ], qd[NQ], dqd[NQ], ddqd[NQ], x[NX > 0 ? NX : 1], xn[NX > 0 ? NX : 1];
    double tau[NQ], tau_cmd[NQ], s[NQ], dhat[NQ], td[NQ], td_half[NQ], td_next[NQ], tt[NQ], a_true[NQ], a_nom[NQ], zero_f[NF];
    const double *stages[4];
    const double *arg[STEP_ARG];
    double *res[STEP_RES];
    int iw[STEP_IW];
    double w[STEP_W];
    int i, k, row = 0;
    memset(zero_f, 0, sizeof zero_f);
    zero_f[NQ] = 1.0;                       /* vs: any positive value; Fc = Fv = 0 */
    memcpy(q, q0, sizeof q);
    memcpy(dq, dq0, sizeof dq);
    if (NX > 0) memcpy(x, x0, sizeof(double) * NX);
    stages[0] = td; stages[1] = stages[2] = td_half; stages[3] = td_next;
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
        arg[0] = q; arg[1] = dq; arg[2] = qd; arg[3] = dqd; arg[4] = ddqd; arg[5] = x; arg[6] = p_ctrl;
        arg[7] = tau_max;
        res[0] = tau; res[1] = xn; res[2] = s; res[3] = dhat; res[4] = tau_cmd;
        if (STEP(arg, res, iw, w, 0)) return 1 + k;
        for (i = 0; i < NQ; ++i)
            if (!isfinite(tau[i]) || isnan(tau_cmd[i])) return 1 + k;
        for (i = 0; i < NX; ++i)
            if (!isfinite(xn[i])) return 1 + k;
        if (k % log_every == 0) {
            double *r = log + (long)row * NCOLS;
            for (i = 0; i < NQ; ++i) tt[i] = tau[i] + td[i];
            if (forward(q, dq, tt, p_plant, p_fric, a_true) || forward(q, dq, tau, p_nom, zero_f, a_nom))
                return 1 + k;
            r[0] = t;
            for (i = 0; i < NQ; ++i) {
                r[1 + i] = q[i];
                r[1 + NQ + i] = dq[i];
                r[1 + 2 * NQ + i] = qd[i];
                r[1 + 3 * NQ + i] = tau[i];
                r[1 + 4 * NQ + i] = s[i];
                r[1 + 5 * NQ + i] = a_true[i] - a_nom[i];
                r[1 + 6 * NQ + i] = dhat[i];
#if K3_INDEX >= 0
                r[1 + 7 * NQ + i] = x[K3_INDEX + i];
#endif
            }
            ++row;
        }
        if (NX > 0) memcpy(x, xn, sizeof(double) * NX);
        sines(Kd, dist, t + 0.5 * h, td_half, 0, 0);
        sines(Kd, dist, (k + 1) * h, td_next, 0, 0);
        if (plant_rk4(h, q, dq, tau, p_plant, p_fric, stages)) return 1 + k;
        memcpy(td, td_next, sizeof td);
    }
    return 0;
}
