/* Benchmark generator (hand-written, not generated): Pinocchio's algorithms instantiated on
 * casadi::SX, saved as serialized CasADi Functions for ``ftsmc bench`` to generate C from with
 * derive-all's options (issue 19). The chain is the manifest's plain data (SPEC §8), read from a
 * text file: n; per joint its type (0 revolute, 1 prismatic), R (row-major), p and unit axis; the
 * 10 n + 1 entries of p_arm (Pinocchio's toDynamicParameters order per body, then g); the unit
 * gravity vector. Joints along +x/+y/+z become JointModelR{X,Y,Z}/P{X,Y,Z} as Pinocchio's URDF
 * parser makes them, others Revolute/PrismaticUnaligned.
 *
 * Usage: bench_pinocchio_casadi CHAIN_FILE OUT_DIR. Writes OUT_DIR/<name>.casadi for
 *   aba_baked (q, v, tau) -> ddq           aba (q, v, tau, p_arm) -> ddq
 *   rnea_baked (q, v, a) -> tau            rnea (q, v, a, p_arm) -> tau
 *   aba_derivatives[_baked] (q, v, tau[, p_arm]) -> (ddq, ddq_dq, ddq_dv, ddq_dtau)
 *   rnea_derivatives[_baked] (q, v, a[, p_arm]) -> (dtau_dq, dtau_dv, dtau_da)
 * "baked": the inertias and g are constants of the model; otherwise they are the input p_arm.
 * Exit 0 on success; a message on stderr otherwise. */
#include <pinocchio/autodiff/casadi.hpp>

#include <pinocchio/algorithm/aba-derivatives.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/rnea-derivatives.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>

#include <fstream>
#include <iostream>
#include <string>
#include <vector>

namespace {
/* The joints a serial chain of SPEC §8 is made of: Pinocchio's algorithms are instantiated for
 * these eight (and the mimic joint its Data refers to), not for the 25 of its default collection,
 * which takes a fraction of the compile time and builds the same expressions. */
template <typename _Scalar, int _Options>
struct SerialJointsTpl {
    typedef _Scalar Scalar;
    static constexpr int Options = _Options;
    typedef pinocchio::JointModelRevoluteTpl<Scalar, Options, 0> JointModelRX;
    typedef pinocchio::JointModelRevoluteTpl<Scalar, Options, 1> JointModelRY;
    typedef pinocchio::JointModelRevoluteTpl<Scalar, Options, 2> JointModelRZ;
    typedef pinocchio::JointModelRevoluteUnalignedTpl<Scalar, Options> JointModelRevoluteUnaligned;
    typedef pinocchio::JointModelPrismaticTpl<Scalar, Options, 0> JointModelPX;
    typedef pinocchio::JointModelPrismaticTpl<Scalar, Options, 1> JointModelPY;
    typedef pinocchio::JointModelPrismaticTpl<Scalar, Options, 2> JointModelPZ;
    typedef pinocchio::JointModelPrismaticUnalignedTpl<Scalar, Options> JointModelPrismaticUnaligned;
    typedef pinocchio::JointModelMimicTpl<Scalar, Options, SerialJointsTpl> JointModelMimic;    /* Data needs it */
    typedef boost::variant<JointModelRX, JointModelRY, JointModelRZ, JointModelRevoluteUnaligned, JointModelPX,
                           JointModelPY, JointModelPZ, JointModelPrismaticUnaligned,
                           boost::recursive_wrapper<JointModelMimic>>
        JointModelVariant;
    typedef pinocchio::JointDataRevoluteTpl<Scalar, Options, 0> JointDataRX;
    typedef pinocchio::JointDataRevoluteTpl<Scalar, Options, 1> JointDataRY;
    typedef pinocchio::JointDataRevoluteTpl<Scalar, Options, 2> JointDataRZ;
    typedef pinocchio::JointDataRevoluteUnalignedTpl<Scalar, Options> JointDataRevoluteUnaligned;
    typedef pinocchio::JointDataPrismaticTpl<Scalar, Options, 0> JointDataPX;
    typedef pinocchio::JointDataPrismaticTpl<Scalar, Options, 1> JointDataPY;
    typedef pinocchio::JointDataPrismaticTpl<Scalar, Options, 2> JointDataPZ;
    typedef pinocchio::JointDataPrismaticUnalignedTpl<Scalar, Options> JointDataPrismaticUnaligned;
    typedef pinocchio::JointDataMimicTpl<Scalar, Options, SerialJointsTpl> JointDataMimic;
    typedef boost::variant<JointDataRX, JointDataRY, JointDataRZ, JointDataRevoluteUnaligned, JointDataPX,
                           JointDataPY, JointDataPZ, JointDataPrismaticUnaligned,
                           boost::recursive_wrapper<JointDataMimic>>
        JointDataVariant;
};

using SX = casadi::SX;
using ModelD = pinocchio::ModelTpl<double, 0, SerialJointsTpl>;
using ModelSX = pinocchio::ModelTpl<SX, 0, SerialJointsTpl>;
using DataSX = pinocchio::DataTpl<SX, 0, SerialJointsTpl>;
using VectorSX = Eigen::Matrix<SX, Eigen::Dynamic, 1>;
using MatrixSX = Eigen::Matrix<SX, Eigen::Dynamic, Eigen::Dynamic>;

struct ChainData {
    int n = 0;
    std::vector<int> types;
    std::vector<double> R, p, axis, p_arm, gravity;
};

bool read_chain(const char *path, ChainData &c) {
    std::ifstream in(path);
    if (!(in >> c.n) || c.n < 1) return false;
    c.types.resize(c.n);
    c.R.resize(9 * c.n);
    c.p.resize(3 * c.n);
    c.axis.resize(3 * c.n);
    c.p_arm.resize(10 * c.n + 1);
    c.gravity.resize(3);
    for (int k = 0; k < c.n; ++k) {
        in >> c.types[k];
        for (int i = 0; i < 9; ++i) in >> c.R[9 * k + i];
        for (int i = 0; i < 3; ++i) in >> c.p[3 * k + i];
        for (int i = 0; i < 3; ++i) in >> c.axis[3 * k + i];
    }
    for (double &x : c.p_arm) in >> x;
    for (double &x : c.gravity) in >> x;
    return static_cast<bool>(in);
}

int unit_index(const Eigen::Vector3d &a) {
    for (int k = 0; k < 3; ++k)
        if (a[k] == 1.0 && a.norm() == 1.0) return k;
    return -1;
}

ModelD build(const ChainData &c) {
    ModelD model;
    pinocchio::JointIndex parent = 0;
    for (int k = 0; k < c.n; ++k) {
        Eigen::Matrix3d rot;
        for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j) rot(i, j) = c.R[9 * k + 3 * i + j];
        const pinocchio::SE3 placement(rot, Eigen::Vector3d(c.p[3 * k], c.p[3 * k + 1], c.p[3 * k + 2]));
        const Eigen::Vector3d ax(c.axis[3 * k], c.axis[3 * k + 1], c.axis[3 * k + 2]);
        const int u = unit_index(ax);
        const std::string name = "j" + std::to_string(k + 1);
        if (c.types[k] == 0) {
            if (u == 0) parent = model.addJoint(parent, pinocchio::JointModelRX(), placement, name);
            else if (u == 1) parent = model.addJoint(parent, pinocchio::JointModelRY(), placement, name);
            else if (u == 2) parent = model.addJoint(parent, pinocchio::JointModelRZ(), placement, name);
            else parent = model.addJoint(parent, pinocchio::JointModelRevoluteUnaligned(ax), placement, name);
        } else {
            if (u == 0) parent = model.addJoint(parent, pinocchio::JointModelPX(), placement, name);
            else if (u == 1) parent = model.addJoint(parent, pinocchio::JointModelPY(), placement, name);
            else if (u == 2) parent = model.addJoint(parent, pinocchio::JointModelPZ(), placement, name);
            else parent = model.addJoint(parent, pinocchio::JointModelPrismaticUnaligned(ax), placement, name);
        }
        Eigen::Matrix<double, 10, 1> pi;
        for (int i = 0; i < 10; ++i) pi[i] = c.p_arm[10 * k + i];
        model.appendBodyToJoint(parent, pinocchio::Inertia::FromDynamicParameters(pi));
    }
    const double g = c.p_arm[10 * c.n];
    model.gravity.linear() << g * c.gravity[0], g * c.gravity[1], g * c.gravity[2];
    return model;
}

/* The model on SX; with p_arm given, its inertias and g become those symbols. */
ModelSX on_sx(const ModelD &model, const ChainData &c, const SX *p_arm) {
    ModelSX m = model.cast<SX>();
    if (p_arm == nullptr) return m;
    for (int k = 0; k < c.n; ++k) {
        Eigen::Matrix<SX, 10, 1> pi;
        for (int i = 0; i < 10; ++i) pi[i] = (*p_arm)(10 * k + i);
        m.inertias[k + 1] = pinocchio::InertiaTpl<SX>::FromDynamicParameters(pi);
    }
    const SX g = (*p_arm)(10 * c.n);
    for (int i = 0; i < 3; ++i) m.gravity.linear()[i] = g * c.gravity[i];
    return m;
}

VectorSX column(const SX &s) {
    VectorSX v(s.size1());
    for (casadi_int i = 0; i < s.size1(); ++i) v[i] = s(i);
    return v;
}

template <typename Derived>
SX to_sx(const Eigen::MatrixBase<Derived> &m) {
    SX out = SX::zeros(m.rows(), m.cols());
    for (Eigen::Index i = 0; i < m.rows(); ++i)
        for (Eigen::Index j = 0; j < m.cols(); ++j) out(i, j) = m(i, j);
    return out;
}

MatrixSX symmetric(MatrixSX m) {     /* Pinocchio fills the upper triangle of M and Minv */
    m.template triangularView<Eigen::StrictlyLower>() = m.transpose().template triangularView<Eigen::StrictlyLower>();
    return m;
}

void save(const std::string &dir, const std::string &name, const std::vector<SX> &in,
          const std::vector<std::string> &in_names, const std::vector<SX> &out,
          const std::vector<std::string> &out_names) {
    casadi::Function(name, in, out, in_names, out_names).save(dir + "/" + name + ".casadi");
}
}  // namespace

int main(int argc, char **argv) {
    if (argc != 3) {
        std::cerr << "usage: bench_pinocchio_casadi CHAIN_FILE OUT_DIR\n";
        return 2;
    }
    ChainData c;
    if (!read_chain(argv[1], c)) {
        std::cerr << "bench_pinocchio_casadi: cannot read the chain in " << argv[1] << "\n";
        return 2;
    }
    const std::string dir = argv[2];
    try {
        const ModelD model = build(c);
        const SX q = SX::sym("q", c.n), v = SX::sym("dq", c.n), x = SX::sym("tau", c.n), a = SX::sym("a", c.n);
        const SX p_arm = SX::sym("p_arm", 10 * c.n + 1);
        for (const bool baked : {true, false}) {
            ModelSX m = on_sx(model, c, baked ? nullptr : &p_arm);
            DataSX d(m);
            const std::string suffix = baked ? "_baked" : "";
            std::vector<SX> fin = {q, v, x}, iin = {q, v, a};
            std::vector<std::string> fnames = {"q", "dq", "tau"}, inames = {"q", "dq", "a"};
            if (!baked) {
                fin.push_back(p_arm);
                iin.push_back(p_arm);
                fnames.push_back("p_arm");
                inames.push_back("p_arm");
            }
            save(dir, "aba" + suffix, fin, fnames, {to_sx(pinocchio::aba(m, d, column(q), column(v), column(x)))}, {"ddq"});
            save(dir, "rnea" + suffix, iin, inames, {to_sx(pinocchio::rnea(m, d, column(q), column(v), column(a)))}, {"tau"});
            MatrixSX dq_ = MatrixSX::Zero(c.n, c.n), dv_ = MatrixSX::Zero(c.n, c.n), dx_ = MatrixSX::Zero(c.n, c.n);
            pinocchio::computeABADerivatives(m, d, column(q), column(v), column(x), dq_, dv_, dx_);
            save(dir, "aba_derivatives" + suffix, fin, fnames,
                 {to_sx(d.ddq), to_sx(dq_), to_sx(dv_), to_sx(symmetric(dx_))}, {"ddq", "ddq_dq", "ddq_dv", "ddq_dtau"});
            DataSX d2(m);
            MatrixSX tq = MatrixSX::Zero(c.n, c.n), tv = MatrixSX::Zero(c.n, c.n), ta = MatrixSX::Zero(c.n, c.n);
            pinocchio::computeRNEADerivatives(m, d2, column(q), column(v), column(a), tq, tv, ta);
            save(dir, "rnea_derivatives" + suffix, iin, inames, {to_sx(tq), to_sx(tv), to_sx(symmetric(ta))},
                 {"dtau_dq", "dtau_dv", "dtau_da"});
        }
    } catch (const std::exception &e) {
        std::cerr << "bench_pinocchio_casadi: " << e.what() << "\n";
        return 1;
    }
    return 0;
}
