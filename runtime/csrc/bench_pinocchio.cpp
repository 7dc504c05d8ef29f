/* Benchmark harness (hand-written, not generated): Pinocchio's ABA for the planar n-link arm of
 * SPEC §1, built programmatically (revolute-Z joints, placements along x, gravity along -y),
 * with the friction of SPEC §1 subtracted from tau so it computes the same q'' as the generated
 * forward dynamics. Exposes a C ABI for ctypes: pin_build, pin_call, pin_time. */
#include <time.h>

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/multibody.hpp>

namespace {
pinocchio::Model *model = nullptr;
pinocchio::Data *data = nullptr;
int nq = 0;

double now_ns() {
    timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return 1e9 * static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec);
}
}  // namespace

extern "C" {

/* p_arm = [m1..mn, l1..ln, r1..rn, I1..In, g] (SPEC §7 order). */
int pin_build(int n, const double *p_arm) {
    delete data;
    delete model;
    model = new pinocchio::Model();
    nq = n;
    const double *m = p_arm, *l = p_arm + n, *r = p_arm + 2 * n, *I = p_arm + 3 * n, g = p_arm[4 * n];
    pinocchio::JointIndex parent = 0;
    for (int i = 0; i < n; ++i) {
        pinocchio::SE3 placement = pinocchio::SE3::Identity();
        if (i > 0) placement.translation() << l[i - 1], 0.0, 0.0;
        parent = model->addJoint(parent, pinocchio::JointModelRZ(), placement, "j" + std::to_string(i + 1));
        Eigen::Matrix3d rot = Eigen::Matrix3d::Zero();
        rot(0, 0) = rot(1, 1) = rot(2, 2) = I[i];    /* only the z entry acts on a planar chain */
        model->appendBodyToJoint(parent, pinocchio::Inertia(m[i], Eigen::Vector3d(r[i], 0.0, 0.0), rot));
    }
    model->gravity.linear() << 0.0, -g, 0.0;
    data = new pinocchio::Data(*model);
    return model->nq;
}

static inline void pin_eval(const double *q, const double *dq, const double *tau, const double *pf,
                            Eigen::VectorXd &tq, double *ddq) {
    const double vs = pf[nq];
    for (int i = 0; i < nq; ++i) tq[i] = tau[i] - (pf[i] * std::tanh(dq[i] / vs) + pf[nq + 1 + i] * dq[i]);
    /* the argument types of the library's explicit instantiation (libpinocchio_default) */
    const Eigen::Ref<const Eigen::VectorXd> qv(Eigen::Map<const Eigen::VectorXd>(q, nq)),
        vv(Eigen::Map<const Eigen::VectorXd>(dq, nq)), tv(tq);
    const Eigen::VectorXd &a = pinocchio::aba(*model, *data, qv, vv, tv);
    for (int i = 0; i < nq; ++i) ddq[i] = a[i];
}

/* q'' for p_friction = [Fc1..Fcn, vs, Fv1..Fvn]. */
int pin_call(const double *q, const double *dq, const double *tau, const double *pf, double *ddq) {
    if (!model) return 1;
    Eigen::VectorXd tq(nq);
    pin_eval(q, dq, tau, pf, tq, ddq);
    return 0;
}

/* ns per call of each of `repeats` samples of `n_calls` calls. */
int pin_time(const double *q, const double *dq, const double *tau, const double *pf, long n_calls, int repeats,
             double *ns) {
    if (!model) return 1;
    Eigen::VectorXd tq(nq);
    double ddq[64];
    for (int r = 0; r < repeats; ++r) {
        double t0 = now_ns();
        for (long k = 0; k < n_calls; ++k) pin_eval(q, dq, tau, pf, tq, ddq);
        ns[r] = (now_ns() - t0) / static_cast<double>(n_calls);
    }
    return 0;
}
}
