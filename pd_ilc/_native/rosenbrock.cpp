// The Rosenbrock methods of the kernel, on the skeleton's linearisation of the closed loop
// (the exact Jacobian from computeABADerivatives plus the PD gains, zero rows for saturated
// joints) and its (I/(h gamma) - J)^-1 from the n x n Schur complement (Trial::linearize,
// Trial::factor): per stage (I/(h gamma) - J) K_i = f(t0 + c_i h, y0 + sum_j A_ij K_j)
// + sum_j C_ij / h K_j + h d_i f_t.
//
// RODAS3 (Rodas3Trial): the formulas of the NumPy reference pd_ilc.sim.stepper.Stepper
// (step, _interval), on the grid: four stages, the embedded error estimate K4, and recursive
// halving of a grid interval whose error exceeds the tolerance. The forcing on the grid is
// precomputed in Python; at the midpoints of halved intervals it comes from Midpoints
// (bindings.cpp: from Python). Its coefficients are defined once, in Python
// (pd_ilc/sim/integrators.py: RODAS3), and arrive with every run. With max_stride > 1 a
// step may also span up to max_stride grid intervals (long_step): the step size follows the
// error estimate, the grid points inside a step come from cubic Hermite interpolation
// (order 4, with the exact f at both ends), and the part of the exogenous torque a long step
// cannot see (the feedforward's deviation from what the step assumes, at the grid points
// inside it) is bounded and added to the error estimate, so a rough feedforward (noise)
// keeps the steps on the grid.
//
// Rodas4P2 (Rodas4P2Steps, the default): six stages in free steps (free_steps.hpp), L-stable
// and stiffly accurate; for it the feedforward's part of the unseen forcing is bounded
// through the closed loop's response over the step, from the step's own LU. It runs here
// only, so its tableau is here.

#include "free_steps.hpp"


namespace pd_ilc {

namespace {

// -- RODAS3 on the grid ------------------------------------------------------------------

class Rodas3Trial final : public Trial {
 public:
  Rodas3Trial(const RobotModel& model, const TrialInputs& inputs, const TrialSettings& settings,
              Midpoints& midpoints, double* states)
      : Trial(model, inputs, settings, states), tab_(settings.tableau), midpoints_(midpoints) {
    for (Vec* x : {&r_, &k1_, &k2_, &k3_, &k4_, &y3_, &y4_}) x->resize(2 * n_);
  }

 private:
  int steps() override {
    Vec y = y0_, y1(2 * n_);
    Point p0;
    Eigen::Index stride = 1;  // grid intervals the next step spans
    Eigen::Index k = 0;
    while (k + 1 < steps_) {
      stride = std::min<Eigen::Index>(stride, steps_ - 1 - k);
      if (stride > 1) {
        double ratio = 0.0;
        if (long_step(k, stride, y, ratio)) {
          const Eigen::Index k1 = k + stride;
          for (Eigen::Index i = k + 1; i <= k1; ++i) {
            if (!emit(i)) return kControl;
          }
          y = out_.row(k1).transpose();
          stride = next_stride(k1, grid_[k1] - grid_[k], ratio, max_stride_);
          k = k1;
        } else {
          stride = next_stride(k, grid_[k + stride] - grid_[k], ratio, stride - 1);
        }
        continue;
      }
      p0.c = c_.row(k).transpose();
      p0.dc = dc0_.row(k).transpose();
      p0.ta = ta_.row(k).transpose();
      p0.dta = dta_.row(k).transpose();
      const double h = grid_[k + 1] - grid_[k];
      Vec c1 = c_.row(k + 1).transpose(), ta1 = ta_.row(k + 1).transpose();
      const double ratio = step(h, y, p0, c1, ta1, y1);
      if (ratio <= 1.0) {
        max_ratio_ = std::max(max_ratio_, ratio);
        if (max_stride_ > 1) stride = next_stride(k + 1, h, ratio, max_stride_);
      } else {
        Point p1{c1, p0.dc, ta1, p0.dta};
        y1 = interval(k, grid_[k], grid_[k + 1] - grid_[k], y, p0, p1, 0.0, 1.0, 1);
        if (failed_) return kIntegrator;
        stride = 1;
      }
      out_.row(k + 1) = y1.transpose();
      if (!emit(k + 1)) return kControl;
      y = y1;
      ++k;
    }
    return kOk;
  }

  // One RODAS3 step of size h from y0; writes y1 and returns the error ratio.
  // (y1 must not alias y0.) Work arrays are members: no allocation per step.
  double step(double h, const Vec& y0, const Point& p0, const Vec& c1, const Vec& ta1,
              Vec& y1) {
    const Eigen::Index n = n_;
    const double alpha = 1.0 / (h * tab_.gamma);
    linearize(y0, p0.c, p0.dc, p0.ta, p0.dta);
    factor(alpha, dyn_.ddq_dq(), dyn_.ddq_dv());
    r_ = f0_;
    r_.tail(n) += (h * tab_.gamma1) * ft_;
    k1_.noalias() = winv_ * r_;
    r_ = f0_ + (tab_.c21 / h) * k1_;
    r_.tail(n) += (h * tab_.gamma2) * ft_;
    k2_.noalias() = winv_ * r_;
    y3_ = y0 + tab_.a31 * k1_;
    rhs(y3_, c1, ta1);
    r_ = f_ + (tab_.c31 * k1_ + tab_.c32 * k2_) / h;
    k3_.noalias() = winv_ * r_;
    y4_ = y3_ + k3_;
    rhs(y4_, c1, ta1);
    r_ = f_ + (tab_.c41 * k1_ + tab_.c42 * k2_ + tab_.c43 * k3_) / h;
    k4_.noalias() = winv_ * r_;
    y1 = y4_ + k4_;
    ++n_taken_;
    return error_ratio(k4_, y0, y1);
  }

  // One step over grid intervals k .. k + stride (stride > 1). On success writes the
  // states at grid points k + 1 .. k + stride (the inner ones by cubic Hermite
  // interpolation) and returns true; `ratio` is the error estimate over its tolerance,
  // including the bound of the unseen forcing (forcing_ratio).
  bool long_step(Eigen::Index k, Eigen::Index stride, const Vec& y0, double& ratio) {
    const Eigen::Index k1 = k + stride;
    const double t0 = grid_[k], h = grid_[k1] - t0;
    // The feedforward enters linearly over the whole step (its secant): the step integrates
    // c_smooth(t) + secant(g)(t) to order 3, and forcing_ratio bounds the rest.
    Point p0{c_.row(k).transpose(),
             dcs_.row(k).transpose() + (g_.row(k1) - g_.row(k)).transpose() / h,
             ta_.row(k).transpose(), dta_.row(k).transpose()};
    const Vec c1 = c_.row(k1).transpose(), ta1 = ta_.row(k1).transpose();
    Vec y1(2 * n_);
    const double method = step(h, y0, p0, c1, ta1, y1);
    ratio = method + forcing_ratio(k, stride, p0, c1, ta1, y0, y1);
    if (!(ratio <= 1.0)) return false;
    max_ratio_ = std::max(max_ratio_, ratio);
    const Vec f0 = f0_;
    rhs(y1, c1, ta1);  // f at the end of the step, for the interpolation
    for (Eigen::Index i = k + 1; i < k1; ++i) hermite_row(i, t0, h, y0, f0, y1, f_);
    out_.row(k1) = y1.transpose();
    return true;
  }

  // Bound of the effect of the exogenous torque x = c - Ta that a step over k .. k + stride
  // does not see, over the tolerance: the deviation d of x at the inner grid points from the
  // quadratic the step assumes (x and its slope at the start, x at the end) changes q' by at
  // most |M^-1| int |d| dt, and q by at most h times that (unseen_ratio).
  double forcing_ratio(Eigen::Index k, Eigen::Index stride, const Point& p0, const Vec& c1,
                       const Vec& ta1, const Vec& y0, const Vec& y1) {
    const double t0 = grid_[k], h = grid_[k + stride] - t0;
    const Vec x0 = p0.c - p0.ta, d0 = p0.dc - p0.dta;
    const Vec a = (c1 - ta1 - x0 - h * d0) / (h * h);
    w_.setZero();
    for (Eigen::Index i = k + 1; i < k + stride; ++i) {
      const double s = grid_[i] - t0;
      dev_ = c_.row(i).transpose() - ta_.row(i).transpose() - x0 - s * d0 - (s * s) * a;
      w_ += (0.5 * (grid_[i + 1] - grid_[i - 1])) * dev_.cwiseAbs();
    }
    return unseen_ratio(h, y0, y1, w_);
  }

  // Grid intervals the next step from grid point k spans (1 .. cap), after a step of size h
  // with error ratio `ratio` (the usual controller for an order-2 error estimate).
  Eigen::Index next_stride(Eigen::Index k, double h, double ratio, Eigen::Index cap) const {
    const double target = step_factor(ratio, 1.0 / 3.0, 4.0) * h;
    Eigen::Index stride = 1;
    while (stride < cap && k + stride + 1 < steps_ && grid_[k + stride + 1] - grid_[k] <= target) {
      ++stride;
    }
    return stride;
  }

  // Advance over [t0, t0 + h] as two halves of size h / 2 (as Stepper._interval).
  Vec interval(Eigen::Index k, double t0, double h, const Vec& y0, const Point& p0,
               const Point& p1, double frac0, double frac1, int depth) {
    if (depth > max_halvings_) {
      integrator_failure(t0, h);
      return y0;
    }
    const double frac_mid = 0.5 * (frac0 + frac1);
    const double tm = t0 + 0.5 * h;
    const Point pm = midpoints_.at(tm, k, frac_mid, depth);
    const Vec y_mid = sub(k, t0, 0.5 * h, y0, p0, pm, frac0, frac_mid, depth);
    return sub(k, tm, 0.5 * h, y_mid, pm, p1, frac_mid, frac1, depth);
  }

  // One sub-step of size h; halved again if its error is too large (as each half in
  // Stepper._interval).
  Vec sub(Eigen::Index k, double t0, double h, const Vec& y0, const Point& p0, const Point& p1,
          double frac0, double frac1, int depth) {
    Vec y1(2 * n_);
    const double ratio = step(h, y0, p0, p1.c, p1.ta, y1);
    if (ratio <= 1.0) {
      max_ratio_ = std::max(max_ratio_, ratio);
      return y1;
    }
    return interval(k, t0, h, y0, p0, p1, frac0, frac1, depth + 1);
  }

  const Rodas3Tableau tab_;
  Midpoints& midpoints_;
  Vec r_, k1_, k2_, k3_, k4_, y3_, y4_;
};

// -- Rodas4P2 in free steps --------------------------------------------------------------

// Rodas4P2 (Steinebach 2020, "Improvement of Rosenbrock-Wanner method RODASP"; the
// coefficients as tabulated in OrdinaryDiffEq.jl): the six-stage structure of Hairer and
// Wanner's RODAS4 (Solving ODEs II, VI.4) with coefficients that keep order 4 on stiff
// problems that track a slow solution (Prothero-Robinson), as a closed loop tracks qd.
// L-stable and stiffly accurate: stages 5 and 6 are at t0 + h, y1 = (stage 6's state) + K_6,
// and K_6 is the embedded (order 3) error.
constexpr int kRo4Stages = 6;
constexpr double kRo4Gamma = 0.25;
constexpr double kRo4C[6] = {0.0, 0.75, 0.321448134013046, 0.519745732277726, 1.0, 1.0};
constexpr double kRo4D[6] = {0.25, -0.5, -0.189532918363016, 0.085612108792769, 0.0, 0.0};
constexpr double kRo4A[6][5] = {
    {},
    {3.0},
    {0.906377755268814, -0.189707390391685},
    {3.758617027739064, 1.161741776019525, -0.849258085312803},
    {7.089566927282776, 4.573591406461604, -8.423496976860259, -0.959280113459775},
    {7.089566927282776, 4.573591406461604, -8.423496976860259, -0.959280113459775, 1.0}};
constexpr double kRo4Cij[6][5] = {
    {},
    {-12.0},
    {-6.354581592719008, 0.338972550544623},
    {-8.575016317114033, -7.606483992117508, 12.224997650124820},
    {-5.888975457523102, -8.157396617841821, 24.805546872612922, 12.790401512796979},
    {-4.408651676063871, -6.692003137674639, 24.625568527593117, 16.627521966636085,
     -5.714285714285718}};

class Rodas4P2Steps final : public FreeSteps {
 public:
  // (an error estimate of order 3: the controller's exponent 1/4)
  Rodas4P2Steps(const RobotModel& model, const TrialInputs& inputs,
                const TrialSettings& settings, double* states)
      : FreeSteps(model, inputs, settings, states, 0.25, kRo4Gamma) {
    r_.resize(2 * n_);
  }

 private:
  // The linearisation at the step's start (Trial::linearize_at) gives f there.
  void start(double t, const Vec& y, Vec& f, bool /*known*/) override {
    linearize_at(t, y);
    f = f0_;
  }

  double attempt(double t, double h, double end, const Vec& y, const Vec& /*f0*/, Vec& y1,
                 Vec& /*f1*/) override {
    const Eigen::Index n = n_;
    factor(1.0 / (h * kRo4Gamma), jq_, jv_);
    for (int i = 0; i < kRo4Stages; ++i) {
      if (i == 0) {
        r_ = f0_;
      } else {
        ys_ = y;
        for (int j = 0; j < i; ++j) ys_ += kRo4A[i][j] * stage_[j];
        rhs_at(i >= 4 ? end : t + kRo4C[i] * h, ys_, r_);
        for (int j = 0; j < i; ++j) r_ += (kRo4Cij[i][j] / h) * stage_[j];
      }
      if (kRo4D[i] != 0.0) r_.tail(n) += (h * kRo4D[i]) * ft_;
      stage_[i].noalias() = winv_ * r_;
    }
    y1 = ys_ + stage_[kRo4Stages - 1];
    return error_ratio(stage_[kRo4Stages - 1], y, y1);
  }

  Vec r_;
};

}  // namespace

std::unique_ptr<Trial> rodas3_trial(const RobotModel& model, const TrialInputs& inputs,
                                    const TrialSettings& settings, Midpoints& midpoints,
                                    double* states) {
  return std::make_unique<Rodas3Trial>(model, inputs, settings, midpoints, states);
}

std::unique_ptr<Trial> rodas4p2_trial(const RobotModel& model, const TrialInputs& inputs,
                                      const TrialSettings& settings, double* states) {
  return std::make_unique<Rodas4P2Steps>(model, inputs, settings, states);
}

}  // namespace pd_ilc
