// The Pinocchio part of pd-ilc's C++ kernel (pd_ilc.sim._kernel; the step loops are on
// trial.hpp, the pybind11 bindings in bindings.cpp): the model rebuilt from its arrays and
// the dynamics algorithms a trial calls, behind the opaque handles of dynamics.hpp. It is the
// only file that includes Pinocchio, bindings.cpp the only one that includes pybind11, so
// no compile holds both (measured, g++ -O2: Pinocchio's headers and these calls ~0.63 GB,
// pybind11/numpy.h ~0.37 GB).
//
// The model arrives as arrays (pd_ilc.sim.kernel.model_arrays: each joint's type, axis,
// parent and placement, each body's inertia, gravity, armature; the joint friction) and is rebuilt here with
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
#include <utility>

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


// The joint friction of ModelArrays (empty vectors: none).
struct Friction {
  Vec viscous, coulomb;
  double velocity_scale = 1.0;

  bool any() const { return viscous.size() > 0; }

  // tau_f(v) = -(b v + c tanh(v / v_s)) [N m] into out.
  void torque(const Vec& v, Vec& out) const {
    out = -(viscous.array() * v.array() + coulomb.array() * (v.array() / velocity_scale).tanh())
               .matrix();
  }

  // -dtau_f/dv = b + c / v_s (1 - tanh^2(v / v_s)) [N m s/rad] into out (1 - tanh^2 rather
  // than 1 / cosh^2, which overflows for fast joints).
  void damping(const Vec& v, Vec& out) const {
    const Eigen::ArrayXd t = (v.array() / velocity_scale).tanh();
    out = (viscous.array() + coulomb.array() / velocity_scale * (1.0 - t * t)).matrix();
  }
};

Friction build_friction(const ModelArrays& arrays, long nv) {
  Friction friction;
  if (arrays.friction_size == 0) return friction;
  if (arrays.friction_size != nv) throw std::invalid_argument("friction has the wrong size");
  if (!(arrays.velocity_scale > 0.0)) {
    throw std::invalid_argument("friction's velocity scale must be > 0");
  }
  friction.viscous = Eigen::Map<const Vec>(arrays.viscous, nv);
  friction.coulomb = Eigen::Map<const Vec>(arrays.coulomb, nv);
  friction.velocity_scale = arrays.velocity_scale;
  return friction;
}

}  // namespace

const char* pinocchio_version() { return PINOCCHIO_VERSION; }

struct RobotModel::Impl {
  pinocchio::Model model;
  Friction friction;
};

RobotModel::RobotModel(const ModelArrays& arrays) {
  pinocchio::Model model = build_model(arrays);
  Friction friction = build_friction(arrays, model.nv);
  impl_ = std::make_unique<const Impl>(Impl{std::move(model), std::move(friction)});
}

RobotModel::~RobotModel() = default;

int RobotModel::nq() const { return impl_->model.nq; }
int RobotModel::nv() const { return impl_->model.nv; }
bool RobotModel::has_friction() const { return impl_->friction.any(); }

struct Dynamics::Impl {
  Impl(const pinocchio::Model& m, const Friction& f)
      : model(m),
        friction(f),
        data(m),
        identity(m.nq == m.nv),
        neutral(pinocchio::neutral(m)),
        q(m.nq),
        zero(Vec::Zero(m.nv)),
        tau(m.nv),
        tau_f(m.nv),
        damping(m.nv) {}

  // tau + tau_f(v) in `tau` (the friction's torque in tau_f).
  const Vec& with_friction(const Vec& v, const Vec& tau_in) {
    friction.torque(v, tau_f);
    tau = tau_in + tau_f;
    return tau;
  }

  const pinocchio::Model& model;  // shared, read-only
  const Friction& friction;       // shared, read-only
  pinocchio::Data data;           // this trial's
  const bool identity;
  Vec neutral;
  Vec q, theta, zero;
  Vec tau, tau_f, damping;  // the friction's work vectors
};

Dynamics::Dynamics(const RobotModel& model)
    : impl_(std::make_unique<Impl>(model.impl_->model, model.impl_->friction)),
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
  Impl& d = *impl_;
  const Vec& net = d.friction.any() ? d.with_friction(v, tau) : tau;
  pinocchio::aba(d.model, d.data, CRef(q), CRef(v), CRef(net));
}

void Dynamics::aba_derivatives(const Vec& q, const Vec& v, const Vec& tau) {
  Impl& d = *impl_;
  pinocchio::Data& data = d.data;
  const bool friction = d.friction.any();
  const Vec& net = friction ? d.with_friction(v, tau) : tau;
  pinocchio::computeABADerivatives(d.model, data, CRef(q), CRef(v), CRef(net));
  data.Minv.triangularView<Eigen::StrictlyLower>() =
      data.Minv.transpose().triangularView<Eigen::StrictlyLower>();
  if (friction) {
    // d ddq / dv = dABA/dv + M^-1 dtau_f/dv = dABA/dv - M^-1 diag(damping).
    d.friction.damping(v, d.damping);
    data.ddq_dv.noalias() -= data.Minv * d.damping.asDiagonal();
  }
}

void Dynamics::rnea_derivatives(const Vec& q, const Vec& v, const Vec& a) {
  Impl& d = *impl_;
  pinocchio::Data& data = d.data;
  pinocchio::computeRNEADerivatives(d.model, data, CRef(q), CRef(v), CRef(a));
  data.M.triangularView<Eigen::StrictlyLower>() =
      data.M.transpose().triangularView<Eigen::StrictlyLower>();
  if (d.friction.any()) {
    d.friction.damping(v, d.damping);
    data.dtau_dv.diagonal() += d.damping;
  }
}

void Dynamics::minverse(const Vec& q) {
  Impl& d = *impl_;
  pinocchio::aba(d.model, d.data, CRef(q), CRef(d.zero), CRef(d.zero),
                 pinocchio::Convention::WORLD);
  pinocchio::computeMinverse(d.model, d.data);
}

}  // namespace pd_ilc
