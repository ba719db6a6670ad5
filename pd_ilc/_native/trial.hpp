// One trial of pd-ilc's C++ kernel (trial.cpp): its inputs, settings and outcome, and
// run_trial, which steps it. Only Eigen and dynamics.hpp are included: neither Pinocchio
// (dynamics.cpp) nor pybind11 (bindings.cpp, which checks the arrays Python sends and calls
// run_trial).

#pragma once

#include "dynamics.hpp"

#include <Eigen/LU>

namespace pd_ilc {

using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;
using RowMat = Dynamics::RowMat;
using RowMap = Eigen::Map<const RowMat>;

enum Status { kOk = 0, kControl = 1, kIntegrator = 2 };
enum Method { kRodas3 = 0, kDopri5 = 1, kRodas4P2 = 2, kBdf = 3 };

// RODAS3 coefficients (pd_ilc.sim.integrators.Rodas3Tableau, given per run):
// (I/(h gamma) - J) K_i = f(y + sum A_ij K_j) + sum C_ij/h K_j + h gamma_i f_t,
// y3 = y0 + a31 K1, y4 = y3 + K3, y1 = y4 + K4.
struct Rodas3Tableau {
  double gamma, a31, c21, c31, c32, c41, c42, c43, gamma1, gamma2;
};

// Past these the closed loop has run away (pd_ilc.sim.integrators.SaneRange, given per run).
struct SaneRange {
  double max_velocity, max_error;  // [rad/s or m/s], [rad or m]
};

// The exogenous inputs at one time: c, dc/dt [N m, N m/s]; Ta, dTa/dt.
struct Point {
  Vec c, dc, ta, dta;
};

// The forcing at the midpoints of RODAS3's halved grid intervals, which the grid does not
// hold (bindings.cpp asks Python for it). `fraction` is the midpoint's place in grid
// interval k, `depth` its halving depth (1: the interval's midpoint).
class Midpoints {
 public:
  virtual ~Midpoints() = default;
  virtual Point at(double time, Eigen::Index k, double fraction, int depth) = 0;
};

// One trial's arrays, C order, their sizes checked by the caller (pd_ilc.sim.kernel.run_native
// names them): grid (steps); c, ta, dta, dcs, g, qd (steps, nv); dc0 (steps - 1, nv); k
// (nv, 2 nv) = [Kp | Kd]; limit (nv) or nullptr (no torque limit); y0 (2 nv).
struct TrialInputs {
  Eigen::Index steps;
  const double* grid;
  const double *c, *ta, *dta, *dc0, *dcs, *g, *qd, *k;
  const double* limit;
  const double* y0;
};

struct TrialSettings {
  double rtol, atol;
  int max_halvings, max_stride;
  Method method;
  Rodas3Tableau tableau;  // RODAS3's
  SaneRange sane_range;
};

// What a trial ended with: a Status; on kControl the grid point outside the sane range, on
// kIntegrator the step (start, size) the integrator could not make.
struct TrialOutcome {
  int status;
  long n_steps_taken;
  double max_ratio;
  long fail_index;
  double fail_t0, fail_h;
};

// Steps the whole trial with settings.method into states (steps, 2 nv), row 0 set to y0.
// Midpoints is asked only by RODAS3.
TrialOutcome run_trial(const RobotModel& model, const TrialInputs& inputs,
                       const TrialSettings& settings, Midpoints& midpoints, double* states);

}  // namespace pd_ilc
