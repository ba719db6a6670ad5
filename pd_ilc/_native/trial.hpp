// The skeleton of one trial in pd-ilc's C++ kernel (trial.cpp): what every integration
// method does the same way, once. The methods are classes on it, one translation unit per
// family: RODAS3 on the grid and Rodas4P2 (rosenbrock.cpp), Dopri5 (dopri5.cpp), the two
// free-step methods on the driver of free_steps.hpp, and BDF (bdf.cpp).
//
// The skeleton holds the trial's inputs (the forcing on the grid, the gains, the torque
// limit) and its dynamics (dynamics.hpp), and gives the methods
// - the forcing at any time (cubic Hermite interpolation of the grid values and rates, the
//   replayed feedforward linear between samples) and f(t, y) of the closed loop;
// - the closed loop linearised at a state, and (a I - J)^-1 from its n x n Schur complement;
// - the error ratio of an error estimate, and the bound of the forcing a step does not see;
// - the step-size factor of the error estimate (step_factor);
// - the grid output: dense output between step ends, the sane-range check of every grid
//   state written (a control failure where it fails) and the integrator's failure.
//
// Only Eigen and dynamics.hpp are included: neither Pinocchio (dynamics.cpp) nor pybind11
// (bindings.cpp, which checks the arrays Python sends and calls run_trial).

#pragma once

#include "dynamics.hpp"

#include <Eigen/LU>

#include <algorithm>
#include <cmath>
#include <memory>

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

// Past these the closed loop has run away (pd_ilc.sim.divergence.SaneRange, given per run).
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

// The cubic Hermite basis at s in [0, 1] of an interval of length h: the weights of the
// values at its ends (h00, h01) and of the rates there (h10, h11, which carry the factor h).
struct Hermite {
  double h00, h10, h01, h11;

  Hermite(double s, double h) {
    const double s2 = s * s, s3 = s2 * s;
    h00 = 2 * s3 - 3 * s2 + 1;
    h10 = (s3 - 2 * s2 + s) * h;
    h01 = 3 * s2 - 2 * s3;
    h11 = (s3 - s2) * h;
  }
};

// The factor of the next step size after a step whose error estimate was `ratio` times its
// tolerance, for an estimate of order p (exponent 1 / (p + 1)): safety ratio^-exponent,
// within [0.2, grow]; grow where the estimate is zero, a quarter where it is NaN.
inline double step_factor(double ratio, double exponent, double grow, double safety = 0.9) {
  if (std::isnan(ratio)) return 0.25;
  if (!(ratio > 0.0)) return grow;
  return std::min(grow, std::max(0.2, safety * std::pow(ratio, -exponent)));
}

// The skeleton: a method's class derives from it and steps the trial in steps().
class Trial {
 public:
  Trial(const RobotModel& model, const TrialInputs& inputs, const TrialSettings& settings,
        double* states);
  virtual ~Trial() = default;
  Trial(const Trial&) = delete;
  Trial& operator=(const Trial&) = delete;

  TrialOutcome run();

 protected:
  // The method's loop over the trial: writes the grid states 1 .. steps - 1 into out_,
  // emits each (emit, emit_until) and returns a Status.
  virtual int steps() = 0;

  // -- the closed loop -----------------------------------------------------------------

  const Vec& config(const Eigen::Ref<const Vec>& theta) { return dyn_.config(theta); }

  // f(y) = (q', ABA(q, q', sat(c - K y) - Ta)) into f_.
  void rhs(const Vec& y, const Vec& c, const Vec& ta);

  // f(t, y), the forcing at t from forcing_at, into out.
  void rhs_at(double t, const Vec& y, Vec& out);

  // The closed loop linearised at y0 with the exogenous inputs (c, dc/dt, Ta, dTa/dt) there:
  // f0_ = f(y0), minv_ = M^-1, mk_ = M^-1 [Kp | Kd] (zero rows for saturated joints, which
  // do not respond to the state) and ft_ = M^-1 (dc/dt - dTa/dt), the tail of df/dt; the
  // Data then holds the ABA derivatives at y0 (read by factor).
  void linearize(const Vec& y0, const Vec& c, const Vec& dc, const Vec& ta, const Vec& dta);

  // linearize at (t, y) with the forcing there, and a copy of the ABA derivatives into jq_,
  // jv_ (later ABAs may reuse the Data, and a rejected step factors again with another
  // size): the Jacobian of the methods off the grid (Rodas4P2, BDF).
  void linearize_at(double t, const Vec& y);

  // winv_ = (a I - J)^-1 (2n x 2n) for J = [[0, I], [A_q, A_v]] from the ABA derivatives
  // (ddq_dq, ddq_dv) and mk_ of linearize, through the n x n Schur complement:
  // N = a I - A_v and S = a N - A_q, with A_v = a_v - M^-1 Kd, A_q = a_q - M^-1 Kp.
  void factor(double alpha, const RowMat& ddq_dq, const RowMat& ddq_dv);

  // |S^-1 M^-1| for S of the last factor() (its LU) and minv_, when first asked after it:
  // with alpha^2, the q' rows of (I - J / alpha)^-1 [0; M^-1] in absolute value.
  const Mat& damping();

  // -- the forcing ---------------------------------------------------------------------

  // The exogenous inputs at any time of the grid: c - g and Ta by cubic Hermite from their
  // grid values and rates (smooth: the trajectory and the disturbance), g linearly (as the
  // feedforward is replayed). With dc, dta: their rates too (g's slope on the interval
  // that starts at or before t, i.e. from the right at a grid point).
  void forcing_at(double t, Vec& c, Vec& ta, Vec* dc = nullptr, Vec* dta = nullptr);

  // The replayed feedforward g at time t, linear between its grid values.
  void feedforward_at(double t, Vec& out) const;

  // The grid interval k (0 .. steps - 2) with grid[k] <= t < grid[k + 1] (clamped).
  Eigen::Index interval_of(double t) const {
    const Eigen::Index k = std::upper_bound(grid_, grid_ + steps_, t) - grid_ - 1;
    return std::min<Eigen::Index>(std::max<Eigen::Index>(k, 0), steps_ - 2);
  }

  // The first grid point inside (t0, t0 + h), steps_ if none; inside_weight(i, ...) is its
  // share of the interval (half of its neighbours' distance, clipped to the step), the
  // weight of its deviation in the bounds of the unseen forcing.
  Eigen::Index first_inside(double t0, double h) const {
    const Eigen::Index i = std::upper_bound(grid_, grid_ + steps_, t0) - grid_;
    return i < steps_ && grid_[i] < t0 + h ? i : steps_;
  }
  double inside_weight(Eigen::Index i, double t0, double h) const {
    const double lo = std::max(grid_[i > 0 ? i - 1 : 0], t0);
    const double hi = std::min(grid_[std::min(i + 1, steps_ - 1)], t0 + h);
    return 0.5 * (hi - lo);
  }

  // -- error control -------------------------------------------------------------------

  // The error ratio of the local error estimate err of a step y0 -> y1 (max norm); NaN as
  // soon as one component is (NumPy's max propagates NaN: then the step is rejected).
  double error_ratio(const Vec& err, const Vec& y0, const Vec& y1) const;

  // The bound of the effect of an unseen torque from w (int |deviation| dt per joint
  // [N m s]) and minv_: q' changes by at most |M^-1| w, q by at most h times that; over the
  // tolerance. `damped` (the implicit methods, with a factor(a) at this step's size
  // current): q' changes by about a^2 |S^-1 M^-1| w instead (damping()), the closed loop's
  // response. Linearised, a torque d moves the state over the step by about
  // (I - J / a)^-1 [0; M^-1] int d, whose q' rows are a^2 S^-1 M^-1 int d
  // (winv_ = (a I - J)^-1). For a mode of rate -lambda that is 1 / (1 + lambda / a) of the
  // open-loop M^-1 int d: about a / lambda for a stiff mode (a light link under high
  // gains). Against the exact response (1 - e^(-h lambda)) / (h lambda) it is larger for
  // Rodas4P2 (a = 4 / h) and up to 1.3x smaller for BDF of order 1 (a = 1 / h, implicit
  // Euler).
  double unseen_ratio(double h, const Vec& y0, const Vec& y1, const Vec& w, bool damped = false);

  // -- the grid output and the failures ------------------------------------------------

  // Whether grid state i, as written to the output, is in the sane range; if not, the
  // trial's control failure is there (false).
  bool emit(Eigen::Index i);

  // The grid states of a step that ends at `end` (the trial's end where `last`), from the
  // next one to write (next_) on: y_end at the trial's last grid point when `last`, the
  // others written by dense(i), the method's dense output; each emitted. False at the first
  // outside the sane range.
  template <class Dense>
  bool emit_until(double end, bool last, const Vec& y_end, Dense&& dense) {
    for (; next_ < steps_ && (grid_[next_] <= end || (last && next_ == steps_ - 1)); ++next_) {
      if (last && next_ == steps_ - 1) {
        out_.row(next_) = y_end.transpose();
      } else {
        dense(next_);
      }
      if (!emit(next_)) return false;
    }
    return true;
  }

  // Grid state i from the cubic Hermite interpolant of a step of size h from t0, with the
  // states y0, y1 and their rates f0, f1 at its ends (order 4).
  void hermite_row(Eigen::Index i, double t0, double h, const Vec& y0, const Vec& f0,
                   const Vec& y1, const Vec& f1) {
    const Hermite b((grid_[i] - t0) / h, h);
    out_.row(i) = (b.h00 * y0 + b.h10 * f0 + b.h01 * y1 + b.h11 * f1).transpose();
  }

  // The integrator could not make the step of size h from t0: kIntegrator.
  int integrator_failure(double t0, double h) {
    failed_ = true;
    fail_t0_ = t0;
    fail_h_ = h;
    return kIntegrator;
  }

  // The trial's arrays and settings.
  Dynamics dyn_;  // this trial's pinocchio::Data, on the Kernel's shared model
  const Eigen::Index n_;
  const Eigen::Index steps_;
  const double* grid_;
  RowMap c_, ta_, dta_, dc0_, dcs_, g_, qd_, k_;
  const bool has_limit_;
  Vec limit_;
  Vec y0_;
  const double rtol_, atol_;
  const int max_halvings_;
  const int max_stride_;
  const SaneRange sane_range_;
  // The steps off the grid: the trial's end, its mean grid interval, the longest step
  // (max_stride of them) and the shortest (that over 2**max_halvings).
  const double t_end_, mean_, h_max_, h_min_;

  Eigen::Map<RowMat> out_;  // the grid states (steps, 2 nv)
  Eigen::Index next_ = 1;   // the next grid state to write (emit_until)

  // The closed loop's linearisation and (a I - J)^-1.
  Vec v_, tau_;
  const Mat eye_;
  Mat winv_, rhs_, keff_, mk_, s_, top_, minv_, damping_;
  double alpha_ = 0.0;  // of the last factor(), 0 before the first
  bool damping_valid_ = false;
  Eigen::PartialPivLU<Mat> lu_;
  Dynamics::RowMat jq_, jv_;  // linearize_at: the ABA derivatives there
  Vec f_, u0_, dc_, f0_, ft_;
  // The forcing (forcing_at) and the bounds of the unseen forcing.
  Vec fc_, fta_, fdc_, fdta_, w_, dev_, wg_;
  Vec xnode_[3], gnode_[3];  // the forcing (and g) at nodes of the step

  long n_taken_ = 0;
  double max_ratio_ = 0.0;
  long fail_index_ = -1;
  bool failed_ = false;
  double fail_t0_ = 0.0, fail_h_ = 0.0;

 private:
  // Sane range of a grid state (as the NumPy reference's check).
  bool sane(Eigen::Index k, const Vec& y) const;
};

// The methods, each defined in its family's translation unit (run_trial picks one).
std::unique_ptr<Trial> rodas3_trial(const RobotModel& model, const TrialInputs& inputs,
                                    const TrialSettings& settings, Midpoints& midpoints,
                                    double* states);  // rosenbrock.cpp
std::unique_ptr<Trial> rodas4p2_trial(const RobotModel& model, const TrialInputs& inputs,
                                      const TrialSettings& settings,
                                      double* states);  // rosenbrock.cpp
std::unique_ptr<Trial> dopri5_trial(const RobotModel& model, const TrialInputs& inputs,
                                    const TrialSettings& settings, double* states);  // dopri5.cpp
std::unique_ptr<Trial> bdf_trial(const RobotModel& model, const TrialInputs& inputs,
                                 const TrialSettings& settings, double* states);  // bdf.cpp

}  // namespace pd_ilc
