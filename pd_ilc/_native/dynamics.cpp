// The Pinocchio part of pd-ilc's C++ kernel (pd_ilc.sim._kernel; the step loops are on
// trial.hpp, the pybind11 bindings in bindings.cpp): the model rebuilt from its arrays and
// the dynamics algorithms a trial calls, behind the opaque handles of dynamics.hpp. It is the
// only file that includes Pinocchio, bindings.cpp the only one that includes pybind11, so
// no compile holds both (measured, g++ -O2: Pinocchio's headers and these calls ~0.63 GB,
// pybind11/numpy.h ~0.37 GB).
//
// The model arrives as arrays (pd_ilc.sim.kernel.model_arrays: each joint's type, axis,
// parent and placement, each body's inertia, gravity, armature) and is rebuilt here with
// Model::addJoint, so the module depends neither on Pinocchio's Python bindings nor on its
// serialization (whose headers and boost_serialization would double the build's memory).
// Load the module after `import pinocchio`: the Python package has already loaded
// libpinocchio_default.so, which this file's calls need by soname.

#include "dynamics.hpp"

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/aba-derivatives.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/rnea-derivatives.hpp>

#include <stdexcept>
#include <string>

namespace pd_ilc {

namespace {

using Vec = Eigen::VectorXd;
// Pinocchio's algorithms are called with exactly the argument types that
// libpinocchio_default instantiates (PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION): Ref<const
// VectorXd> for aba, computeABADerivatives and computeRNEADerivatives, VectorXd for neutral and integrate. Any
// other type instantiates the algorithm again in this file, which is most of a build's
// time and memory (measured: about 1 minute and 2.5 GB per algorithm).
using CRef = Eigen::Ref<const Vec>;

// The joint types model_arrays sends, by code (pd_ilc.sim.kernel.JOINT_CODES).
enum JointCode : long {
  kRX = 0, kRY, kRZ, kRevoluteUnaligned, kRUBX, kRUBY, kRUBZ, kRevoluteUnboundedUnaligned,
  kPX, kPY, kPZ, kPrismaticUnaligned
};

pinocchio::JointModel joint_model(long code, const Eigen::Vector3d& axis) {
  switch (code) {
    case kRX: return pinocchio::JointModelRX();
    case kRY: return pinocchio::JointModelRY();
    case kRZ: return pinocchio::JointModelRZ();
    case kRevoluteUnaligned: return pinocchio::JointModelRevoluteUnaligned(axis);
    case kRUBX: return pinocchio::JointModelRUBX();
    case kRUBY: return pinocchio::JointModelRUBY();
    case kRUBZ: return pinocchio::JointModelRUBZ();
    case kRevoluteUnboundedUnaligned: return pinocchio::JointModelRevoluteUnboundedUnaligned(axis);
    case kPX: return pinocchio::JointModelPX();
    case kPY: return pinocchio::JointModelPY();
    case kPZ: return pinocchio::JointModelPZ();
    case kPrismaticUnaligned: return pinocchio::JointModelPrismaticUnaligned(axis);
    default: throw std::invalid_argument("unknown joint code " + std::to_string(code));
  }
}

// The model from its arrays (ModelArrays). Placements and inertias are stored as given
// (exactly).
pinocchio::Model build_model(const ModelArrays& arrays) {
  pinocchio::Model model;
  for (long i = 0; i < arrays.n_joints; ++i) {
    const double* a = arrays.axes + 3 * i;
    const double* m = arrays.placements + 12 * i;
    const double* y = arrays.inertias + 13 * i;
    Eigen::Matrix3d rotation;
    rotation << m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8];
    const pinocchio::SE3 placement(rotation, Eigen::Vector3d(m[9], m[10], m[11]));
    const auto id = model.addJoint(static_cast<pinocchio::JointIndex>(arrays.parents[i]),
                                   joint_model(arrays.types[i], Eigen::Vector3d(a[0], a[1], a[2])),
                                   placement, "joint" + std::to_string(i + 1));
    Eigen::Matrix3d inertia;
    inertia << y[4], y[5], y[6], y[7], y[8], y[9], y[10], y[11], y[12];
    model.inertias[id] = pinocchio::Inertia(y[0], Eigen::Vector3d(y[1], y[2], y[3]),
                                            pinocchio::Symmetric3(inertia));
  }
  const double* g = arrays.gravity;
  model.gravity = pinocchio::Motion(Eigen::Vector3d(g[0], g[1], g[2]),
                                    Eigen::Vector3d(g[3], g[4], g[5]));
  if (arrays.armature_size != model.nv) throw std::invalid_argument("armature has the wrong size");
  model.armature = Eigen::Map<const Vec>(arrays.armature, model.nv);
  return model;
}

}  // namespace

const char* pinocchio_version() { return PINOCCHIO_VERSION; }

struct RobotModel::Impl {
  pinocchio::Model model;
};

RobotModel::RobotModel(const ModelArrays& arrays)
    : impl_(std::make_unique<const Impl>(Impl{build_model(arrays)})) {}

RobotModel::~RobotModel() = default;

int RobotModel::nq() const { return impl_->model.nq; }
int RobotModel::nv() const { return impl_->model.nv; }

struct Dynamics::Impl {
  explicit Impl(const pinocchio::Model& m)
      : model(m),
        data(m),
        identity(m.nq == m.nv),
        neutral(pinocchio::neutral(m)),
        q(m.nq),
        zero(Vec::Zero(m.nv)) {}

  const pinocchio::Model& model;  // shared, read-only
  pinocchio::Data data;           // this trial's
  const bool identity;
  Vec neutral;
  Vec q, theta, zero;
};

Dynamics::Dynamics(const RobotModel& model)
    : impl_(std::make_unique<Impl>(model.impl_->model)),
      ddq_(&impl_->data.ddq),
      ddq_dq_(&impl_->data.ddq_dq),
      ddq_dv_(&impl_->data.ddq_dv),
      minv_(&impl_->data.Minv),
      dtau_dq_(&impl_->data.dtau_dq),
      dtau_dv_(&impl_->data.dtau_dv),
      mass_(&impl_->data.M) {}

Dynamics::~Dynamics() = default;

const Vec& Dynamics::config(const Eigen::Ref<const Vec>& theta) {
  Impl& d = *impl_;
  if (d.identity) {
    d.q = theta;
  } else {
    d.theta = theta;  // a VectorXd, the type integrate is instantiated for
    pinocchio::integrate(d.model, d.neutral, d.theta, d.q);
  }
  return d.q;
}

void Dynamics::aba(const Vec& q, const Vec& v, const Vec& tau) {
  pinocchio::aba(impl_->model, impl_->data, CRef(q), CRef(v), CRef(tau));
}

void Dynamics::aba_derivatives(const Vec& q, const Vec& v, const Vec& tau) {
  pinocchio::Data& data = impl_->data;
  pinocchio::computeABADerivatives(impl_->model, data, CRef(q), CRef(v), CRef(tau));
  data.Minv.triangularView<Eigen::StrictlyLower>() =
      data.Minv.transpose().triangularView<Eigen::StrictlyLower>();
}

void Dynamics::rnea_derivatives(const Vec& q, const Vec& v, const Vec& a) {
  pinocchio::Data& data = impl_->data;
  pinocchio::computeRNEADerivatives(impl_->model, data, CRef(q), CRef(v), CRef(a));
  data.M.triangularView<Eigen::StrictlyLower>() =
      data.M.transpose().triangularView<Eigen::StrictlyLower>();
}

void Dynamics::minverse(const Vec& q) {
  Impl& d = *impl_;
  pinocchio::aba(d.model, d.data, CRef(q), CRef(d.zero), CRef(d.zero),
                 pinocchio::Convention::WORLD);
  pinocchio::computeMinverse(d.model, d.data);
}

}  // namespace pd_ilc
