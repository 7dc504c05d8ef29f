/* Benchmark harness (hand-written, not generated): Pinocchio's ABA and RNEA for a serial chain
 * given as plain data (the manifest's "chain" of a URDF model, SPEC §8): per joint its type,
 * placement in the parent body frame (R row-major, p) and unit axis; per body the 10 dynamic
 * parameters (Pinocchio's toDynamicParameters order), then g along the unit gravity vector.
 * Joints along +x/+y/+z become JointModelR{X,Y,Z}/P{X,Y,Z} like Pinocchio's URDF parser, others
 * Revolute/PrismaticUnaligned. The forward call takes the friction of SPEC §7 off tau first
 * (p_friction = [Fc_1..Fc_n, vs, Fv_1..Fv_n]), so it computes the generated forward dynamics; its
 * derivatives (computeABADerivatives) add the friction's dF/dq' to dq''/dq' (issue 19).
 * C ABI for ctypes: pinc_build, pinc_free, pinc_aba, pinc_rnea, pinc_aba_derivatives,
 * pinc_rnea_derivatives, pinc_time. */
#include <time.h>

#include <pinocchio/algorithm/aba-derivatives.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/rnea-derivatives.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>

namespace {
/* the argument types of the library's explicit instantiations (libpinocchio_default) */
using Ref = Eigen::Ref<const Eigen::VectorXd>;
using MRef = Eigen::Ref<Eigen::MatrixXd>;

struct Chain {
    pinocchio::Model model;
    pinocchio::Data data;
    Eigen::VectorXd tq, dF;
    Eigen::MatrixXd d1, d2, d3;     /* derivatives: dq''/dq, dq''/dq', dq''/dtau or dtau/dq, dtau/dq', dtau/da */
    explicit Chain(const pinocchio::Model &m)
        : model(m), data(m), tq(m.nv), dF(m.nv), d1(Eigen::MatrixXd::Zero(m.nv, m.nv)),
          d2(Eigen::MatrixXd::Zero(m.nv, m.nv)), d3(Eigen::MatrixXd::Zero(m.nv, m.nv)) {}
};

double now_ns() {
    timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return 1e9 * static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec);
}

int unit_index(const Eigen::Vector3d &a) {
    for (int k = 0; k < 3; ++k)
        if (a[k] == 1.0 && a.norm() == 1.0) return k;
    return -1;
}

inline const Eigen::VectorXd &forward(Chain &c, const double *q, const double *dq, const double *tau,
                                      const double *pf) {
    const int n = static_cast<int>(c.model.nv);
    const double vs = pf[n];
    for (int i = 0; i < n; ++i) c.tq[i] = tau[i] - (pf[i] * std::tanh(dq[i] / vs) + pf[n + 1 + i] * dq[i]);
    const Ref qv(Eigen::Map<const Eigen::VectorXd>(q, n)), vv(Eigen::Map<const Eigen::VectorXd>(dq, n)), tv(c.tq);
    return pinocchio::aba(c.model, c.data, qv, vv, tv);
}

/* computeABADerivatives at tau - F(q'); dq''/dq' gets -N^-1 dF/dq'; N^-1 filled (Pinocchio: upper). */
inline void dforward(Chain &c, const double *q, const double *dq, const double *tau, const double *pf) {
    const int n = static_cast<int>(c.model.nv);
    const double vs = pf[n];
    for (int i = 0; i < n; ++i) {
        const double t = std::tanh(dq[i] / vs);
        c.tq[i] = tau[i] - (pf[i] * t + pf[n + 1 + i] * dq[i]);
        c.dF[i] = pf[i] * (1.0 - t * t) / vs + pf[n + 1 + i];
    }
    const Ref qv(Eigen::Map<const Eigen::VectorXd>(q, n)), vv(Eigen::Map<const Eigen::VectorXd>(dq, n)), tv(c.tq);
    MRef d1(c.d1), d2(c.d2), d3(c.d3);
    pinocchio::computeABADerivatives(c.model, c.data, qv, vv, tv, d1, d2, d3);
    c.d3.triangularView<Eigen::StrictlyLower>() = c.d3.transpose().triangularView<Eigen::StrictlyLower>();
    for (int j = 0; j < n; ++j) c.d2.col(j) -= c.d3.col(j) * c.dF[j];
}

inline void dinverse(Chain &c, const double *q, const double *dq, const double *a) {
    const int n = static_cast<int>(c.model.nv);
    const Ref qv(Eigen::Map<const Eigen::VectorXd>(q, n)), vv(Eigen::Map<const Eigen::VectorXd>(dq, n)),
        av(Eigen::Map<const Eigen::VectorXd>(a, n));
    MRef d1(c.d1), d2(c.d2), d3(c.d3);
    pinocchio::computeRNEADerivatives(c.model, c.data, qv, vv, av, d1, d2, d3);
    c.d3.triangularView<Eigen::StrictlyLower>() = c.d3.transpose().triangularView<Eigen::StrictlyLower>();
}

void copy_out(const Chain &c, double *d1, double *d2, double *d3) {     /* row-major */
    const int n = static_cast<int>(c.model.nv);
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) {
            d1[n * i + j] = c.d1(i, j);
            d2[n * i + j] = c.d2(i, j);
            d3[n * i + j] = c.d3(i, j);
        }
}

inline const Eigen::VectorXd &inverse(Chain &c, const double *q, const double *dq, const double *a) {
    const int n = static_cast<int>(c.model.nv);
    const Ref qv(Eigen::Map<const Eigen::VectorXd>(q, n)), vv(Eigen::Map<const Eigen::VectorXd>(dq, n)),
        av(Eigen::Map<const Eigen::VectorXd>(a, n));
    return pinocchio::rnea(c.model, c.data, qv, vv, av);
}
}  // namespace

extern "C" {

/* types[k]: 0 revolute, 1 prismatic. Returns a handle (NULL on bad input). */
void *pinc_build(int n, const int *types, const double *R, const double *p, const double *axis,
                 const double *p_arm, const double *gravity) {
    pinocchio::Model model;
    pinocchio::JointIndex parent = 0;
    for (int k = 0; k < n; ++k) {
        Eigen::Matrix3d rot;
        for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j) rot(i, j) = R[9 * k + 3 * i + j];
        const pinocchio::SE3 placement(rot, Eigen::Vector3d(p[3 * k], p[3 * k + 1], p[3 * k + 2]));
        const Eigen::Vector3d ax(axis[3 * k], axis[3 * k + 1], axis[3 * k + 2]);
        const int u = unit_index(ax);
        const std::string name = "j" + std::to_string(k + 1);
        if (types[k] == 0) {
            if (u == 0) parent = model.addJoint(parent, pinocchio::JointModelRX(), placement, name);
            else if (u == 1) parent = model.addJoint(parent, pinocchio::JointModelRY(), placement, name);
            else if (u == 2) parent = model.addJoint(parent, pinocchio::JointModelRZ(), placement, name);
            else parent = model.addJoint(parent, pinocchio::JointModelRevoluteUnaligned(ax), placement, name);
        } else if (types[k] == 1) {
            if (u == 0) parent = model.addJoint(parent, pinocchio::JointModelPX(), placement, name);
            else if (u == 1) parent = model.addJoint(parent, pinocchio::JointModelPY(), placement, name);
            else if (u == 2) parent = model.addJoint(parent, pinocchio::JointModelPZ(), placement, name);
            else parent = model.addJoint(parent, pinocchio::JointModelPrismaticUnaligned(ax), placement, name);
        } else {
            return nullptr;
        }
        Eigen::Matrix<double, 10, 1> pi;
        for (int i = 0; i < 10; ++i) pi[i] = p_arm[10 * k + i];
        model.appendBodyToJoint(parent, pinocchio::Inertia::FromDynamicParameters(pi));
    }
    const double g = p_arm[10 * n];
    model.gravity.linear() << g * gravity[0], g * gravity[1], g * gravity[2];
    return new Chain(model);
}

void pinc_free(void *h) { delete static_cast<Chain *>(h); }

int pinc_aba(void *h, const double *q, const double *dq, const double *tau, const double *pf, double *ddq) {
    Chain &c = *static_cast<Chain *>(h);
    const Eigen::VectorXd &a = forward(c, q, dq, tau, pf);
    for (int i = 0; i < c.model.nv; ++i) ddq[i] = a[i];
    return 0;
}

int pinc_rnea(void *h, const double *q, const double *dq, const double *a, double *tau) {
    Chain &c = *static_cast<Chain *>(h);
    const Eigen::VectorXd &t = inverse(c, q, dq, a);
    for (int i = 0; i < c.model.nv; ++i) tau[i] = t[i];
    return 0;
}

int pinc_aba_derivatives(void *h, const double *q, const double *dq, const double *tau, const double *pf,
                         double *ddq, double *d_dq, double *d_dv, double *d_dtau) {
    Chain &c = *static_cast<Chain *>(h);
    dforward(c, q, dq, tau, pf);
    for (int i = 0; i < c.model.nv; ++i) ddq[i] = c.data.ddq[i];
    copy_out(c, d_dq, d_dv, d_dtau);
    return 0;
}

int pinc_rnea_derivatives(void *h, const double *q, const double *dq, const double *a, double *d_dq,
                          double *d_dv, double *d_da) {
    Chain &c = *static_cast<Chain *>(h);
    dinverse(c, q, dq, a);
    copy_out(c, d_dq, d_dv, d_da);
    return 0;
}

/* ns per call of each of `repeats` samples of `n_calls` calls; which: 0 aba, 1 rnea, 2 aba
 * derivatives, 3 rnea derivatives (x is tau or a; pf unused for rnea). */
int pinc_time(void *h, int which, const double *q, const double *dq, const double *x, const double *pf,
              long n_calls, int repeats, double *ns) {
    Chain &c = *static_cast<Chain *>(h);
    double sink = 0.0;
    for (int r = 0; r < repeats; ++r) {
        double t0 = now_ns();
        if (which == 0)
            for (long k = 0; k < n_calls; ++k) sink += forward(c, q, dq, x, pf)[0];
        else if (which == 1)
            for (long k = 0; k < n_calls; ++k) sink += inverse(c, q, dq, x)[0];
        else if (which == 2)
            for (long k = 0; k < n_calls; ++k) {
                dforward(c, q, dq, x, pf);
                sink += c.d2(0, 0);
            }
        else
            for (long k = 0; k < n_calls; ++k) {
                dinverse(c, q, dq, x);
                sink += c.d1(0, 0);
            }
        ns[r] = (now_ns() - t0) / static_cast<double>(n_calls);
    }
    return sink == sink ? 0 : 1;
}
}
