// The robot dynamics of pd-ilc's C++ kernel (pd_ilc/_native/dynamics.cpp), behind opaque
// handles: this header includes neither Pinocchio nor pybind11, so the step loops (trial.hpp
// and the methods), the lifted model (lifted.cpp), the bindings (bindings.cpp, pybind11) and
// dynamics.cpp (Pinocchio) compile as separate translation units, each with a fraction of
// the memory Pinocchio and pybind11 together would take.
//
// RobotModel is built once (per pd_ilc.sim._kernel.Kernel) and only read afterwards, so
// the threads running trials on one Kernel share it; each Dynamics (one per trial) owns its
// own pinocchio::Data and work vectors, so trials run concurrently without locks.

#pragma once

#include <Eigen/Core>
#include <memory>

namespace pd_ilc {

// The Pinocchio version dynamics.cpp was compiled against (PINOCCHIO_VERSION).
const char* pinocchio_version();

// A model as arrays (pd_ilc.sim.kernel.model_arrays), C order, sizes already checked by the
// caller: per joint i (1-based in the model, row i - 1 here) its type code (JointCode in
// dynamics.cpp), parent, axis (3), placement (rotation row-major 9, translation 3) and its
// body's inertia (mass, lever 3, rotational inertia at the centre of mass row-major 9);
// gravity (linear 3, angular 3) and armature (armature_size, which must be nv); the joint
// friction (pd_ilc.model.friction.JointFriction): viscous and coulomb (friction_size each,
// nv, or 0 for none) and the velocity scale of the smoothed Coulomb part.
struct ModelArrays {
  long n_joints;
  const long* types;
  const long* parents;
  const double* axes;
  const double* placements;
  const double* inertias;
  const double* gravity;
  const double* armature;
  long armature_size;
  const double* viscous;
  const double* coulomb;
  long friction_size;
  double velocity_scale;
};

// A pinocchio::Model rebuilt from its arrays (std::invalid_argument, a ValueError in
// Python, for an unknown joint code or a wrong armature or friction size), with the joint
// friction if it has one. Read-only once built.
class RobotModel {
 public:
  explicit RobotModel(const ModelArrays& arrays);
  ~RobotModel();
  RobotModel(const RobotModel&) = delete;
  RobotModel& operator=(const RobotModel&) = delete;

  int nq() const;
  int nv() const;
  bool has_friction() const;

 private:
  friend class Dynamics;
  struct Impl;
  std::unique_ptr<const Impl> impl_;
};

// One trial's dynamics on a shared RobotModel (which must outlive it): its own
// pinocchio::Data. The results are read through the accessors, which refer to the Data's
// members (valid until the next call).
//
// With joint friction, tau_f(v) = -(b v + c tanh(v / v_s)) acts beside the torque: aba and
// aba_derivatives step with tau + tau_f(v) (and ddq_dv gains -M^-1 diag(d(v)), d = -dtau_f/dv,
// the damping), rnea_derivatives' dtau_dv gains diag(d(v)) (the inverse dynamics
// RNEA - tau_f). Without friction every call is Pinocchio's alone.
class Dynamics {
 public:
  using Vec = Eigen::VectorXd;
  using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

  explicit Dynamics(const RobotModel& model);
  ~Dynamics();
  Dynamics(const Dynamics&) = delete;
  Dynamics& operator=(const Dynamics&) = delete;

  // The configuration q (nq) of the coordinates theta (nv): theta itself when nq == nv,
  // else integrate(neutral, theta). The reference is valid until the next call.
  const Vec& config(const Eigen::Ref<const Vec>& theta);

  // pinocchio::aba (LOCAL convention) at tau + tau_f(v): ddq().
  void aba(const Vec& q, const Vec& v, const Vec& tau);

  // pinocchio::computeABADerivatives at tau + tau_f(v): ddq(), ddq_dq(), ddq_dv() (with the
  // friction's term) and minv(), which is made symmetric (Pinocchio fills its upper
  // triangle).
  void aba_derivatives(const Vec& q, const Vec& v, const Vec& tau);

  // pinocchio::computeRNEADerivatives at (q, v, a): dtau_dq(), dtau_dv() (with the
  // friction's damping) and mass(), which is made symmetric (Pinocchio fills its upper
  // triangle).
  void rnea_derivatives(const Vec& q, const Vec& v, const Vec& a);

  // M^-1 at q: pinocchio::aba (WORLD convention, v = tau = 0) then computeMinverse(model,
  // data), which reads that pass (bit-identical to computeMinverse(model, data, q)); minv()
  // with only its upper triangle filled.
  void minverse(const Vec& q);

  const Vec& ddq() const { return *ddq_; }
  const RowMat& ddq_dq() const { return *ddq_dq_; }
  const RowMat& ddq_dv() const { return *ddq_dv_; }
  const RowMat& minv() const { return *minv_; }
  const RowMat& dtau_dq() const { return *dtau_dq_; }
  const RowMat& dtau_dv() const { return *dtau_dv_; }
  const Eigen::MatrixXd& mass() const { return *mass_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  // The Data's members (fixed addresses inside impl_), for inline reads.
  const Vec* ddq_;
  const RowMat* ddq_dq_;
  const RowMat* ddq_dv_;
  const RowMat* minv_;
  const RowMat* dtau_dq_;
  const RowMat* dtau_dv_;
  const Eigen::MatrixXd* mass_;
};

}  // namespace pd_ilc
