// The step loops of ONE trial in pd-ilc's C++ kernel (trial.hpp): RODAS3, Rodas4P2,
// Dormand-Prince 5(4) and BDF.
//
// RODAS3: the formulas of the NumPy reference pd_ilc.sim.stepper.Stepper (step, _interval),
// on Pinocchio's C++ API: the exact Jacobian from computeABADerivatives plus the PD gains
// (zero rows for saturated joints), the 2n x 2n inverse W^-1 of (I/(h g) - J) built once
// per step from the n x n Schur complement, four stages, the embedded error estimate K4,
// and recursive halving of a grid interval whose error exceeds the tolerance. The forcing
// on the grid is precomputed in Python; the forcing at the midpoints of halved intervals
// comes from Midpoints (bindings.cpp: from Python).
//
// With max_stride > 1 a step may also span up to max_stride grid intervals (Trial::stride):
// the step size follows the error estimate, the grid points inside a step come from cubic
// Hermite interpolation (order 4, with the exact f at both ends), and the part of the
// exogenous torque a long step cannot see (the feedforward's deviation from what the step
// assumes, at the grid points inside it) is bounded and added to the error estimate, so a
// rough feedforward (noise) keeps the steps on the grid.
//
// Rodas4P2 (the default) and Dopri5 take free steps (Trial::run_free, one loop for both):
// not tied to the grid, the forcing at their stages from cubic Hermite interpolation of the
// grid values and rates, the grid states interpolated between step ends, and the same bound
// of the forcing a step does not see (for Rodas4P2 the feedforward's part through the
// closed loop's response over the step, from the step's own LU). Rodas4P2 shares RODAS3's
// linearisation and W^-1. Bdf (Trial::run_bdf) is SciPy's variable-order NDF on the same
// linearisation, with the feedforward it does not see bounded the same way.
//
// Eigen only: Pinocchio is behind dynamics.hpp, pybind11 in bindings.cpp. Rodas4P2 and
// Dopri5 run here only, so their tableaus are here.

#include "trial.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace pd_ilc {

namespace {

// Dormand-Prince 5(4) (Hairer, Norsett & Wanner, Solving ODEs I, II.5): nodes, the
// weights of the order-5 solution (= the last row, FSAL) and of its error (order 5 - 4).
constexpr double kDpC[7] = {0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0};
constexpr double kDpA[7][6] = {
    {},
    {0.2},
    {3.0 / 40.0, 9.0 / 40.0},
    {44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0},
    {19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0},
    {9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0},
    {35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0}};
constexpr double kDpE[7] = {71.0 / 57600.0,      0.0, -71.0 / 16695.0, 71.0 / 1920.0,
                            -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0};

// Rodas4P2 (Steinebach 2020, "Improvement of Rosenbrock-Wanner method RODASP"; the
// coefficients as tabulated in OrdinaryDiffEq.jl): the six-stage structure of Hairer and
// Wanner's RODAS4 (Solving ODEs II, VI.4) with coefficients that keep order 4 on stiff
// problems that track a slow solution (Prothero-Robinson), as a closed loop tracks qd. In
// the form of the RODAS3 step: (I/(h gamma) - J) K_i = f(t0 + c_i h, y0 + sum_j A_ij K_j)
// + sum_j C_ij / h K_j + h d_i f_t. L-stable and stiffly accurate: stages 5 and 6 are at
// t0 + h, y1 = (stage 6's state) + K_6, and K_6 is the embedded (order 3) error.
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

// BDF of variable order 1-5 in the quasi-constant step size (NDF) form of Shampine and
// Reichelt, "The MATLAB ODE suite" (1997), as SciPy's solve_ivp(method="BDF") has it:
// kappa per order, gamma_k = sum_{j<=k} 1/j, alpha = (1 - kappa) gamma and the error
// constants kappa gamma + 1 / (k + 1).
constexpr int kBdfMaxOrder = 5;
constexpr int kNewtonMaxIter = 4;
constexpr double kBdfKappa[6] = {0.0, -0.1850, -1.0 / 9.0, -0.0823, -0.0415, 0.0};

class Trial {
 public:
  Trial(const RobotModel& model, const TrialInputs& in, const TrialSettings& settings,
        Midpoints& midpoints)
      : dyn_(model),
        n_(model.nv()),
        steps_(in.steps),
        grid_(in.grid),
        c_(in.c, steps_, n_),
        ta_(in.ta, steps_, n_),
        dta_(in.dta, steps_, n_),
        dc0_(in.dc0, steps_ - 1, n_),
        dcs_(in.dcs, steps_, n_),
        g_(in.g, steps_, n_),
        qd_(in.qd, steps_, n_),
        k_(in.k, n_, 2 * n_),
        has_limit_(in.limit != nullptr),
        rtol_(settings.rtol),
        atol_(settings.atol),
        max_halvings_(settings.max_halvings),
        max_stride_(std::max(1, settings.max_stride)),
        method_(settings.method),
        tab_(settings.tableau),
        sane_range_(settings.sane_range),
        midpoints_(midpoints),
        eye_(Mat::Identity(n_, n_)) {
    y0_ = Eigen::Map<const Vec>(in.y0, 2 * n_);
    if (has_limit_) limit_ = Eigen::Map<const Vec>(in.limit, n_);
    const Eigen::Index m = 2 * n_;
    winv_.resize(m, m);
    rhs_.resize(n_, m);
    f_.resize(m);
    v_.resize(n_);
    tau_.resize(n_);
    keff_.resize(n_, m);
    mk_.resize(n_, m);
    s_.resize(n_, n_);
    top_.resize(n_, m);
    lu_ = Eigen::PartialPivLU<Mat>(n_);
    minv_.resize(n_, n_);
    for (Vec* x : {&u0_, &dc_, &w_, &dev_}) x->resize(n_);
    for (Vec* x : {&f0_, &ft_, &r_, &k1_, &k2_, &k3_, &k4_, &y3_, &y4_}) x->resize(m);
    ft_.resize(n_);
  }

  // Steps the whole trial; states is (n_steps, 2 nv), row 0 already y0.
  int run(double* states) {
    if (method_ == kDopri5 || method_ == kRodas4P2) return run_free(states);
    if (method_ == kBdf) return run_bdf(states);
    const Eigen::Index m = 2 * n_;
    Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> out(
        states, steps_, m);
    out.row(0) = y0_.transpose();
    Vec y = y0_, y1(m);
    Point p0;
    Eigen::Index stride = 1;  // grid intervals the next step spans
    Eigen::Index k = 0;
    while (k + 1 < steps_) {
      stride = std::min<Eigen::Index>(stride, steps_ - 1 - k);
      if (stride > 1) {
        double ratio = 0.0;
        if (long_step(k, stride, y, out, ratio)) {
          const Eigen::Index k1 = k + stride;
          for (Eigen::Index i = k + 1; i <= k1; ++i) {
            if (!sane(i, out.row(i).transpose())) {
              fail_index_ = i;
              return kControl;
            }
          }
          y = out.row(k1).transpose();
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
      out.row(k + 1) = y1.transpose();
      if (!sane(k + 1, y1)) {
        fail_index_ = k + 1;
        return kControl;
      }
      y = y1;
      ++k;
    }
    return kOk;
  }

  long n_steps_taken() const { return n_taken_; }
  double max_ratio() const { return max_ratio_; }
  long fail_index() const { return fail_index_; }
  double fail_t0() const { return fail_t0_; }
  double fail_h() const { return fail_h_; }

 private:
  const Vec& config(const Eigen::Ref<const Vec>& theta) { return dyn_.config(theta); }

  // Sane range after an accepted grid step (as the NumPy reference's check).
  bool sane(Eigen::Index k, const Vec& y) const {
    if (!y.allFinite()) return false;
    const double vel = y.tail(n_).cwiseAbs().maxCoeff();
    const double err = (qd_.row(k).transpose() - y.head(n_)).cwiseAbs().maxCoeff();
    return vel < sane_range_.max_velocity && err < sane_range_.max_error;
  }

  // f(y) = (q', ABA(q, q', sat(c - K y) - Ta)) into f_.
  void rhs(const Vec& y, const Vec& c, const Vec& ta) {
    tau_ = c - k_ * y;
    if (has_limit_) tau_ = tau_.cwiseMax(-limit_).cwiseMin(limit_);
    tau_ -= ta;
    v_ = y.tail(n_);
    const Vec& q = config(y.head(n_));
    dyn_.aba(q, v_, tau_);
    f_.head(n_) = y.tail(n_);
    f_.tail(n_) = dyn_.ddq();
  }

  // The closed loop linearised at y0 with the exogenous inputs (c, dc/dt, Ta, dTa/dt) there:
  // f0_ = f(y0), minv_ = M^-1, mk_ = M^-1 [Kp | Kd] (zero rows for saturated joints, which
  // do not respond to the state) and ft_ = M^-1 (dc/dt - dTa/dt), the tail of df/dt; the
  // Data then holds the ABA derivatives at y0 (read by factor).
  void linearize(const Vec& y0, const Vec& c, const Vec& dc, const Vec& ta, const Vec& dta) {
    const Eigen::Index n = n_;
    u0_.noalias() = c - k_ * y0;
    keff_ = k_;
    dc_ = dc;
    if (has_limit_) {
      // Saturated joints do not respond to the state: zero rows of dT/dy.
      for (Eigen::Index i = 0; i < n; ++i) {
        if (!(std::abs(u0_[i]) < limit_[i])) {
          keff_.row(i).setZero();
          dc_[i] = 0.0;
        }
      }
      u0_ = u0_.cwiseMax(-limit_).cwiseMin(limit_);
    }
    tau_ = u0_ - ta;
    v_ = y0.tail(n);
    const Vec& q = config(y0.head(n));
    dyn_.aba_derivatives(q, v_, tau_);  // M^-1 made symmetric
    minv_ = dyn_.minv();  // kept: the stage ABAs may reuse the Data
    f0_.head(n) = y0.tail(n);
    f0_.tail(n) = dyn_.ddq();
    mk_.noalias() = minv_ * keff_;  // M^-1 [Kp | Kd]
    tau_ = dc_ - dta;
    ft_.noalias() = minv_ * tau_;
  }

  // winv_ = (a I - J)^-1 (2n x 2n) for J = [[0, I], [A_q, A_v]] from the ABA derivatives
  // (ddq_dq, ddq_dv) and mk_ of linearize, through the n x n Schur complement:
  // N = a I - A_v and S = a N - A_q, with A_v = a_v - M^-1 Kd, A_q = a_q - M^-1 Kp.
  template <class M>
  void factor(double alpha, const M& ddq_dq, const M& ddq_dv) {
    const Eigen::Index n = n_;
    rhs_.leftCols(n) = alpha * eye_ - ddq_dv + mk_.rightCols(n);
    rhs_.rightCols(n) = eye_;
    s_ = alpha * rhs_.leftCols(n) - ddq_dq + mk_.leftCols(n);
    lu_.compute(s_);
    alpha_ = alpha;
    damping_valid_ = false;
    top_ = lu_.solve(rhs_);  // [S^-1 N | S^-1]
    winv_.topRows(n) = top_;
    winv_.bottomRows(n) = alpha * top_;
    winv_.bottomLeftCorner(n, n) -= eye_;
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
    double ratio = 0.0;
    for (Eigen::Index i = 0; i < 2 * n; ++i) {
      const double scale = atol_ + rtol_ * std::max(std::abs(y0[i]), std::abs(y1[i]));
      const double e = std::abs(k4_[i]) / scale;
      if (std::isnan(e)) return e;  // NumPy's max propagates NaN (then the step is halved)
      ratio = std::max(ratio, e);
    }
    return ratio;
  }

  // One step over grid intervals k .. k + stride (stride > 1). On success writes the
  // states at grid points k + 1 .. k + stride into out (the inner ones by cubic Hermite
  // interpolation) and returns true; `ratio` is the error estimate over its tolerance,
  // including the bound of the unseen forcing (forcing_ratio).
  template <class Out>
  bool long_step(Eigen::Index k, Eigen::Index stride, const Vec& y0, Out& out, double& ratio) {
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
    for (Eigen::Index i = k + 1; i < k1; ++i) {
      const double s = (grid_[i] - t0) / h;
      const double s2 = s * s, s3 = s2 * s;
      out.row(i) = ((2 * s3 - 3 * s2 + 1) * y0 + (s3 - 2 * s2 + s) * h * f0 +
                    (3 * s2 - 2 * s3) * y1 + (s3 - s2) * h * f_)
                       .transpose();
    }
    out.row(k1) = y1.transpose();
    return true;
  }

  // Bound of the effect of the exogenous torque x = c - Ta that a step over k .. k + stride
  // does not see, over the tolerance: the deviation d of x at the inner grid points from the
  // quadratic the step assumes (x and its slope at the start, x at the end) changes q' by at
  // most |M^-1| int |d| dt, and q by at most h times that.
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

  // The bound of forcing_ratio from w (int |deviation| dt per joint [N m s]) and minv_:
  // q' changes by at most |M^-1| w, q by at most h times that; over the tolerance.
  // `damped` (the implicit methods, with a factor(a) at this step's size current): q'
  // changes by about a^2 |S^-1 M^-1| w instead (damping()), the closed loop's response.
  // Linearised, a torque d moves the state over the step by about (I - J / a)^-1 [0; M^-1]
  // int d, whose q' rows are a^2 S^-1 M^-1 int d (winv_ = (a I - J)^-1). For a mode of rate
  // -lambda that is 1 / (1 + lambda / a) of the open-loop M^-1 int d: about a / lambda for a
  // stiff mode (a light link under high gains). Against the exact response
  // (1 - e^(-h lambda)) / (h lambda) it is larger for Rodas4P2 (a = 4 / h) and up to 1.3x
  // smaller for BDF of order 1 (a = 1 / h, implicit Euler).
  double unseen_ratio(double h, const Vec& y0, const Vec& y1, const Vec& w, bool damped = false) {
    if (damped && alpha_ > 0.0) {
      dev_.noalias() = (alpha_ * alpha_) * (damping() * w);
    } else {
      dev_.noalias() = minv_.cwiseAbs() * w;
    }
    double ratio = 0.0;
    for (Eigen::Index i = 0; i < n_; ++i) {
      auto scale = [&](Eigen::Index j) {
        return atol_ + rtol_ * std::max(std::abs(y0[j]), std::abs(y1[j]));
      };
      ratio = std::max({ratio, h * dev_[i] / scale(i), dev_[i] / scale(n_ + i)});
    }
    return ratio;
  }

  // |S^-1 M^-1| for S of the last factor() (its LU) and minv_ when first asked after it: with
  // alpha^2, the q' rows of (I - J / alpha)^-1 [0; M^-1] in absolute value.
  const Mat& damping() {
    if (!damping_valid_) {
      damping_ = lu_.solve(minv_).cwiseAbs();
      damping_valid_ = true;
    }
    return damping_;
  }

  // Grid intervals the next step from grid point k spans (1 .. cap), after a step of size h
  // with error ratio `ratio` (the usual controller for an order-2 error estimate).
  Eigen::Index next_stride(Eigen::Index k, double h, double ratio, Eigen::Index cap) const {
    double factor = 4.0;
    if (std::isnan(ratio)) {
      factor = 0.25;
    } else if (ratio > 0.0) {
      factor = std::min(4.0, std::max(0.2, 0.9 * std::pow(ratio, -1.0 / 3.0)));
    }
    const double target = factor * h;
    Eigen::Index stride = 1;
    while (stride < cap && k + stride + 1 < steps_ && grid_[k + stride + 1] - grid_[k] <= target) {
      ++stride;
    }
    return stride;
  }

  // -- BDF: variable order and step, not tied to the grid ------------------------------

  // The largest |x_i| / scale_i.
  static double scaled_max(const Vec& x, const Vec& scale) {
    return (x.array().abs() / scale.array()).maxCoeff();
  }

  // D[0 .. order] rescaled from step size h to factor * h (SciPy's change_D): the R of
  // factor times the R of 1 (U), fixed-size on the stack, and the old differences copied
  // into member scratch (no allocation per call).
  void change_differences(std::vector<Vec>& d, int order, double factor) {
    using Small = Eigen::Matrix<double, kBdfMaxOrder + 1, kBdfMaxOrder + 1>;
    auto r_of = [order](double f) {
      Small r = Small::Ones();
      for (int i = 1; i <= order; ++i) {
        for (int j = 0; j <= order; ++j) {
          const double mij = j == 0 ? 0.0 : (i - 1 - f * j) / double(i);
          r(i, j) = r(i - 1, j) * mij;
        }
      }
      return r;
    };
    const Small r = r_of(factor), u = r_of(1.0);
    Small ru = Small::Zero();
    for (int i = 0; i <= order; ++i) {
      for (int j = 0; j <= order; ++j) {
        for (int k = 0; k <= order; ++k) ru(i, j) += r(i, k) * u(k, j);
      }
    }
    for (int i = 0; i <= order; ++i) bdf_old_[i] = d[i];
    for (int i = 0; i <= order; ++i) {
      d[i] = ru(0, i) * bdf_old_[0];
      for (int j = 1; j <= order; ++j) d[i] += ru(j, i) * bdf_old_[j];
    }
  }

  // Newton iterations for the BDF step to t_new (SciPy's solve_bdf_system) with the LU of
  // (I - c_lu J) in winv_ (as (I / c_lu - J)^-1): y and the correction d; false if they
  // do not converge within kNewtonMaxIter iterations.
  bool bdf_newton(double t_new, const Vec& y_predict, double c, double c_lu, const Vec& psi,
                  const Vec& scale, double tol, Vec& y, Vec& d, int& iterations) {
    d.setZero();
    y = y_predict;
    double dy_norm_old = -1.0;
    for (int k = 0; k < kNewtonMaxIter; ++k) {
      iterations = k + 1;
      rhs_at(t_new, y, r_);
      if (!r_.allFinite()) return false;
      r_ = c * r_ - psi - d;
      k1_.noalias() = winv_ * r_;
      k1_ /= c_lu;
      const double dy_norm = scaled_max(k1_, scale);
      const double rate = dy_norm_old < 0.0 ? -1.0 : dy_norm / dy_norm_old;
      if (rate >= 0.0 &&
          (rate >= 1.0 || std::pow(rate, kNewtonMaxIter - k) / (1.0 - rate) * dy_norm > tol)) {
        return false;
      }
      y += k1_;
      d += k1_;
      if (dy_norm == 0.0 || (rate >= 0.0 && rate / (1.0 - rate) * dy_norm < tol)) return true;
      dy_norm_old = dy_norm;
    }
    return false;
  }

  // Bound of the replayed feedforward (and noise) g a BDF step over (t0, t0 + h) does not
  // see, over the tolerance: the deviation of g at the inner grid points from its secant
  // over the step, through the closed loop (unseen_ratio, damped; minv_ of the last
  // Jacobian). The rest of the forcing is smooth between grid points (Hermite in its known
  // rates) and enters the step's Newton iterations where it needs it.
  double feedforward_unseen_ratio(double t0, double h, const Vec& y0, const Vec& y1) {
    Eigen::Index i = std::upper_bound(grid_, grid_ + steps_, t0) - grid_;
    if (i >= steps_ || !(grid_[i] < t0 + h)) return 0.0;  // no grid point inside
    feedforward_at(t0, xnode_[0]);
    feedforward_at(t0 + h, xnode_[1]);
    w_.setZero();
    for (; i < steps_ && grid_[i] < t0 + h; ++i) {
      const double s = (grid_[i] - t0) / h;
      dev_ = g_.row(i).transpose() - (1 - s) * xnode_[0] - s * xnode_[1];
      const double lo = std::max(grid_[i > 0 ? i - 1 : 0], t0);
      const double hi = std::min(grid_[std::min(i + 1, steps_ - 1)], t0 + h);
      w_ += (0.5 * (hi - lo)) * dev_.cwiseAbs();
    }
    // (no feedforward, or linear here: nothing unseen, and no damping to compute)
    return w_.isZero(0.0) ? 0.0 : unseen_ratio(h, y0, y1, w_, true);
  }

  // The replayed feedforward g at time t, linear between its grid values.
  void feedforward_at(double t, Vec& out) const {
    const Eigen::Index k = interval_of(t);
    const double s = (t - grid_[k]) / (grid_[k + 1] - grid_[k]);
    out = (1 - s) * g_.row(k).transpose() + s * g_.row(k + 1).transpose();
  }

  // The whole trial in BDF steps of order 1-5 (at most max_stride mean grid intervals, at
  // least that over 2**max_halvings), with the Jacobian of the closed loop refreshed only
  // when Newton's iterations fail and the LU when the step size or order changes; grid
  // states from the interpolating polynomial of the backward differences.
  int run_bdf(double* states) {
    const Eigen::Index m = 2 * n_;
    Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> out(
        states, steps_, m);
    out.row(0) = y0_.transpose();
    double gamma[kBdfMaxOrder + 1], alpha[kBdfMaxOrder + 1], error_const[kBdfMaxOrder + 1];
    gamma[0] = 0.0;
    for (int k = 1; k <= kBdfMaxOrder; ++k) gamma[k] = gamma[k - 1] + 1.0 / k;
    for (int k = 0; k <= kBdfMaxOrder; ++k) {
      alpha[k] = (1.0 - kBdfKappa[k]) * gamma[k];
      error_const[k] = kBdfKappa[k] * gamma[k] + 1.0 / (k + 1);
    }
    const double t_end = grid_[steps_ - 1];
    const double mean = (t_end - grid_[0]) / double(steps_ - 1);
    const double h_max = max_stride_ * mean;
    const double h_min = std::ldexp(mean, -max_halvings_);
    const double newton_tol =
        std::max(10.0 * std::numeric_limits<double>::epsilon() / rtol_,
                 std::min(0.03, std::sqrt(rtol_)));
    for (Vec* x : {&fc_, &fta_, &fdc_, &fdta_, &dev_}) x->resize(n_);
    for (auto& x : xnode_) x.resize(n_);
    for (auto& x : gnode_) x.resize(n_);
    wg_.resize(n_);
    std::vector<Vec> dd(kBdfMaxOrder + 3, Vec::Zero(m));
    bdf_old_.assign(kBdfMaxOrder + 1, Vec::Zero(m));
    Vec y = y0_, f0(m), yp(m), psi(m), yn(m), d(m), scale(m), err(m);
    double t = grid_[0];
    // The Jacobian at the start, and f there for the first difference.
    rodas4p2_linearize(t, y);
    f0 = f0_;
    // The initial step (Hairer, Norsett & Wanner I, II.4, for order 1).
    scale = (atol_ + rtol_ * y.array().abs()).matrix();
    const double d0 = scaled_max(y, scale), d1 = scaled_max(f0, scale);
    double h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
    h0 = std::min({h0, h_max, t_end - t});
    yn = y + h0 * f0;
    rhs_at(t + h0, yn, err);
    const double d2 = scaled_max(err - f0, scale) / h0;
    const double h1 = (d1 <= 1e-15 && d2 <= 1e-15) ? std::max(1e-6, 1e-3 * h0)
                                                    : std::sqrt(0.01 / std::max(d1, d2));
    // (no shorter than the shortest step allowed: the error control shortens no further)
    double h = std::max(h_min, std::min({100.0 * h0, h1, h_max}));
    dd[0] = y;
    dd[1] = h * f0;
    int order = 1, n_equal = 0;
    bool have_lu = false;
    double c_lu = 0.0;
    Eigen::Index next = 1;  // the next grid point to write
    while (next < steps_) {
      if (h > h_max) {
        change_differences(dd, order, h_max / h);
        h = h_max;
        n_equal = 0;
        have_lu = false;
      }
      bool current_jac = false, last = false;
      double error_norm = 0.0, safety = 0.0, t_new = t;
      for (;;) {
        if (h < h_min) {
          failed_ = true;
          fail_t0_ = t;
          fail_h_ = h;
          return kIntegrator;
        }
        t_new = t + h;
        last = t_new >= t_end - 1e-12 * mean;
        if (last) {
          t_new = t_end;
          change_differences(dd, order, (t_new - t) / h);
          n_equal = 0;
          have_lu = false;
          h = t_new - t;
        }
        yp = dd[0];
        for (int j = 1; j <= order; ++j) yp += dd[j];
        scale = (atol_ + rtol_ * yp.array().abs()).matrix();
        psi.setZero();
        for (int j = 1; j <= order; ++j) psi += gamma[j] * dd[j];
        psi /= alpha[order];
        const double c = h / alpha[order];
        bool converged = false;
        int iterations = 0;
        for (;;) {
          if (!have_lu) {
            factor(1.0 / c, jq_, jv_);
            c_lu = c;
            have_lu = true;
          }
          converged = bdf_newton(t_new, yp, c, c_lu, psi, scale, newton_tol, yn, d, iterations);
          if (converged || current_jac) break;
          rodas4p2_linearize(t_new, yp);  // a fresh Jacobian, then a new LU
          have_lu = false;
          current_jac = true;
        }
        ++n_taken_;
        if (!converged) {
          h *= 0.5;
          change_differences(dd, order, 0.5);
          n_equal = 0;
          have_lu = false;
          continue;
        }
        safety = 0.9 * (2 * kNewtonMaxIter + 1) / (2 * kNewtonMaxIter + iterations);
        scale = (atol_ + rtol_ * yn.array().abs()).matrix();
        err = error_const[order] * d;
        error_norm = scaled_max(err, scale);
        if (!std::isnan(error_norm)) error_norm += feedforward_unseen_ratio(t, h, y, yn);
        if (!(error_norm <= 1.0)) {
          const double factor =
              std::isnan(error_norm)
                  ? 0.25
                  : std::max(0.2, safety * std::pow(error_norm, -1.0 / (order + 1)));
          h *= factor;
          change_differences(dd, order, factor);
          n_equal = 0;
          // (the LU of the old step size stays: a modified Newton iteration, as in SciPy)
          continue;
        }
        break;
      }
      max_ratio_ = std::max(max_ratio_, error_norm);
      t = t_new;
      y = yn;
      ++n_equal;
      dd[order + 2] = d - dd[order + 1];
      dd[order + 1] = d;
      for (int i = order; i >= 0; --i) dd[i] += dd[i + 1];
      if (n_equal >= order + 1) {
        // the order (one down, the same, one up) whose step size would be largest
        double norms[3] = {std::numeric_limits<double>::infinity(), error_norm,
                           std::numeric_limits<double>::infinity()};
        if (order > 1) norms[0] = scaled_max(error_const[order - 1] * dd[order], scale);
        if (order < kBdfMaxOrder) {
          norms[2] = scaled_max(error_const[order + 1] * dd[order + 2], scale);
        }
        int best = 0;
        double factors[3];
        for (int i = 0; i < 3; ++i) {
          factors[i] = norms[i] > 0.0 ? std::pow(norms[i], -1.0 / (order + i)) : 10.0;
          if (factors[i] > factors[best]) best = i;
        }
        order += best - 1;
        const double factor = std::min(10.0, safety * factors[best]);
        h *= factor;
        change_differences(dd, order, factor);
        n_equal = 0;
        have_lu = false;
      }
      // Grid states inside the step: the interpolating polynomial of the differences
      // (at step size h and this order, as they stand after the update).
      for (; next < steps_ && (grid_[next] <= t || (last && next == steps_ - 1)); ++next) {
        if (last && next == steps_ - 1) {
          out.row(next) = y.transpose();
        } else {
          yp = dd[0];
          double p = 1.0;
          for (int j = 0; j < order; ++j) {
            p *= (grid_[next] - (t - h * j)) / (h * (1 + j));
            yp += p * dd[j + 1];
          }
          out.row(next) = yp.transpose();
        }
        if (!sane(next, out.row(next).transpose())) {
          fail_index_ = next;
          return kControl;
        }
      }
    }
    return kOk;
  }

  // -- Free steps (Dopri5, Rodas4P2): not tied to the grid --------------------------------

  // The exogenous inputs at any time of the grid: c - g and Ta by cubic Hermite from their
  // grid values and rates (smooth: the trajectory and the disturbance), g linearly (as the
  // feedforward is replayed). With dc, dta: their rates too (g's slope on the interval
  // that starts at or before t, i.e. from the right at a grid point).
  void forcing_at(double t, Vec& c, Vec& ta, Vec* dc = nullptr, Vec* dta = nullptr) {
    const Eigen::Index k = interval_of(t);
    const double hk = grid_[k + 1] - grid_[k];
    const double s = (t - grid_[k]) / hk;
    const double s2 = s * s, s3 = s2 * s;
    const double h00 = 2 * s3 - 3 * s2 + 1, h10 = (s3 - 2 * s2 + s) * hk;
    const double h01 = 3 * s2 - 2 * s3, h11 = (s3 - s2) * hk;
    c = h00 * (c_.row(k) - g_.row(k)).transpose() + h10 * dcs_.row(k).transpose() +
        h01 * (c_.row(k + 1) - g_.row(k + 1)).transpose() + h11 * dcs_.row(k + 1).transpose() +
        (1 - s) * g_.row(k).transpose() + s * g_.row(k + 1).transpose();
    ta = h00 * ta_.row(k).transpose() + h10 * dta_.row(k).transpose() +
         h01 * ta_.row(k + 1).transpose() + h11 * dta_.row(k + 1).transpose();
    if (dc == nullptr) return;
    // d/dt of the Hermite basis (the h10, h11 ones already carry their factor hk).
    const double d00 = (6 * s2 - 6 * s) / hk, d10 = 3 * s2 - 4 * s + 1;
    const double d01 = -d00, d11 = 3 * s2 - 2 * s;
    *dc = d00 * (c_.row(k) - g_.row(k)).transpose() + d10 * dcs_.row(k).transpose() +
          d01 * (c_.row(k + 1) - g_.row(k + 1)).transpose() + d11 * dcs_.row(k + 1).transpose() +
          (g_.row(k + 1) - g_.row(k)).transpose() / hk;
    *dta = d00 * ta_.row(k).transpose() + d10 * dta_.row(k).transpose() +
           d01 * ta_.row(k + 1).transpose() + d11 * dta_.row(k + 1).transpose();
  }

  // The grid interval k (0 .. steps - 2) with grid[k] <= t < grid[k + 1] (clamped).
  Eigen::Index interval_of(double t) const {
    const Eigen::Index k = std::upper_bound(grid_, grid_ + steps_, t) - grid_ - 1;
    return std::min<Eigen::Index>(std::max<Eigen::Index>(k, 0), steps_ - 2);
  }

  // f(t, y) into out.
  void rhs_at(double t, const Vec& y, Vec& out) {
    forcing_at(t, fc_, fta_);
    rhs(y, fc_, fta_);
    out = f_;
  }

  // Bound of the forcing inside (t0, t0 + h) the stages may not see, over the tolerance:
  // the deviation of x = c - Ta at the inner grid points from the quadratic through x at
  // t0, t0 + h/2 and t0 + h, through |M^-1| (at y0) as in forcing_ratio. M^-1 is minv_
  // when have_minv (Rodas4P2 has it from its linearisation), else computed at y0.
  // Rodas4P2 bounds the replayed feedforward g (its kinks) apart, through the closed loop
  // (unseen_ratio, damped), and only the smooth rest through |M^-1|: that rest the stages
  // mostly do see, and the default's accuracy at rtol 1e-6 on the paper arm rests on the
  // margin of its open-loop bound (damped too, the paper arm at gain 2100 was 4.4e-7 off
  // instead of 2.2e-7).
  double unseen_ratio_free(double t0, double h, const Vec& y0, const Vec& y1, bool have_minv) {
    Eigen::Index i = std::upper_bound(grid_, grid_ + steps_, t0) - grid_;
    if (i >= steps_ || !(grid_[i] < t0 + h)) return 0.0;  // no grid point inside
    const bool apart = have_minv;  // g bounded apart (Rodas4P2)
    for (int j = 0; j < 3; ++j) {
      forcing_at(t0 + 0.5 * j * h, fc_, fta_);
      xnode_[j] = fc_ - fta_;
      if (apart) {
        feedforward_at(t0 + 0.5 * j * h, gnode_[j]);
        xnode_[j] -= gnode_[j];
      }
    }
    w_.setZero();
    wg_.setZero();
    for (; i < steps_ && grid_[i] < t0 + h; ++i) {
      const double s = (grid_[i] - t0) / h;
      // deviation from the Lagrange quadratic through s = 0, 1/2, 1
      const double l0 = 2 * (s - 0.5) * (s - 1), l1 = 4 * s * (s - 1), l2 = 2 * s * (s - 0.5);
      const double lo = std::max(grid_[i > 0 ? i - 1 : 0], t0);
      const double hi = std::min(grid_[std::min(i + 1, steps_ - 1)], t0 + h);
      if (apart) {
        dev_ = c_.row(i).transpose() - g_.row(i).transpose() - ta_.row(i).transpose() -
               l0 * xnode_[0] + l1 * xnode_[1] - l2 * xnode_[2];
        w_ += (0.5 * (hi - lo)) * dev_.cwiseAbs();
        dev_ = g_.row(i).transpose() - l0 * gnode_[0] + l1 * gnode_[1] - l2 * gnode_[2];
        wg_ += (0.5 * (hi - lo)) * dev_.cwiseAbs();
      } else {
        dev_ = c_.row(i).transpose() - ta_.row(i).transpose() - l0 * xnode_[0] +
               l1 * xnode_[1] - l2 * xnode_[2];
        w_ += (0.5 * (hi - lo)) * dev_.cwiseAbs();
      }
    }
    if (!have_minv) {
      // M^-1 at y0 (Dynamics::minverse: an ABA pass there in the WORLD convention, then
      // computeMinverse; its upper triangle).
      dyn_.minverse(config(y0.head(n_)));
      minv_ = dyn_.minv();
      minv_.triangularView<Eigen::StrictlyLower>() =
          minv_.transpose().triangularView<Eigen::StrictlyLower>();
    }
    const double smooth = unseen_ratio(h, y0, y1, w_);
    return wg_.isZero(0.0) ? smooth : smooth + unseen_ratio(h, y0, y1, wg_, true);
  }

  // The error ratio of the local error estimate err of a step y0 -> y1 (max norm).
  double error_ratio(const Vec& err, const Vec& y0, const Vec& y1) const {
    double ratio = 0.0;
    for (Eigen::Index i = 0; i < 2 * n_; ++i) {
      const double scale = atol_ + rtol_ * std::max(std::abs(y0[i]), std::abs(y1[i]));
      const double e = std::abs(err[i]) / scale;
      if (std::isnan(e)) return e;
      ratio = std::max(ratio, e);
    }
    return ratio;
  }

  // One Dormand-Prince 5(4) step (Hairer, Norsett & Wanner I, II.5) of size h from (t, y)
  // with f0 = f(t, y): y1, f1 = f(t + h, y1) (the FSAL stage) and the error ratio. `end` is
  // t + h, given exactly for the last step.
  double dopri5_attempt(double t, double h, double end, const Vec& y, const Vec& f0, Vec& y1,
                        Vec& f1) {
    stage_[0] = f0;
    for (int i = 1; i < 7; ++i) {
      ys_ = y;
      for (int j = 0; j < i; ++j) {
        if (kDpA[i][j] != 0.0) ys_ += (h * kDpA[i][j]) * stage_[j];
      }
      if (i == 6) y1 = ys_;  // the order-5 solution (FSAL row)
      rhs_at(i >= 5 ? end : t + kDpC[i] * h, ys_, stage_[i]);
    }
    f1 = stage_[6];
    err_.setZero();
    for (int i = 0; i < 7; ++i) {
      if (kDpE[i] != 0.0) err_ += (h * kDpE[i]) * stage_[i];
    }
    return error_ratio(err_, y, y1);
  }

  // The linearisation of Rodas4P2 at (t, y), the start of its next step: linearize with the
  // forcing there, and a copy of the ABA derivatives (the stages' ABAs may reuse the Data,
  // and a rejected step factors again with a smaller h).
  void rodas4p2_linearize(double t, const Vec& y) {
    forcing_at(t, fc_, fta_, &fdc_, &fdta_);
    linearize(y, fc_, fdc_, fta_, fdta_);
    jq_ = dyn_.ddq_dq();
    jv_ = dyn_.ddq_dv();
  }

  // One Rodas4P2 step of size h from (t, y) linearised there (rodas4p2_linearize): y1 and the
  // error ratio; `end` is t + h, given exactly for the last step.
  double rodas4p2_attempt(double t, double h, double end, const Vec& y, Vec& y1) {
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

  // Where a free step of proposed size h from t ends. The replayed feedforward g (with the
  // measurement noise in it) has a kink at every grid point. A step shorter than two mean
  // grid intervals must not cross the next grid point when the kink there matters
  // (kink_matters): it ends on it, or splits the interval into equal steps up to it. Any
  // other step ends where the error estimate puts it (a long step's kinks are bounded:
  // unseen_ratio_free), the last one on the grid's end.
  double step_end(double t, double h, double mean, const Vec& y) {
    const double t_end = grid_[steps_ - 1];
    if (t + h >= t_end - 1e-12 * mean) return t_end;
    if (h >= 2.0 * mean) return t + h;
    const Eigen::Index i = std::upper_bound(grid_, grid_ + steps_, t) - grid_;  // < steps
    if (!kink_matters(i, h, y)) return t + h;
    const double next = grid_[i];
    if (t + h >= next) return next;
    // (a step a rounding error short of the grid point ends on it)
    const double pieces = std::ceil((next - t) / h * (1.0 - 1e-9));
    return pieces <= 1.0 ? next : t + (next - t) / pieces;
  }

  // Whether the kink of g at grid point i (its jump in slope, kappa per joint) could move
  // q' by more than a tenth of the tolerance in a step of size h across it: at most
  // kappa h^2 / 4 through the closed loop (as in unseen_ratio, damped), with M^-1 from the
  // step's start (minv_, which Rodas4P2 has; for Dopri5, which has none, any kink
  // matters). No kink (g linear there, or no feedforward at all) never matters.
  bool kink_matters(Eigen::Index i, double h, const Vec& y) {
    if (i < 1) return true;
    if (i >= steps_ - 1) return false;  // the grid's end: no kink
    const double left = grid_[i] - grid_[i - 1], right = grid_[i + 1] - grid_[i];
    dev_ = ((g_.row(i + 1) - g_.row(i)) / right - (g_.row(i) - g_.row(i - 1)) / left)
               .transpose()
               .cwiseAbs();
    if (method_ != kRodas4P2 || dev_.isZero(0.0)) return dev_.maxCoeff() > 0.0;
    if (alpha_ > 0.0) {
      // Damped as in unseen_ratio, by the previous attempt's factor (of step size h_prev): a
      // mode damps at h at most h_prev / h times less than at h_prev.
      const double h_prev = 1.0 / (alpha_ * kRo4Gamma);
      w_.noalias() = (alpha_ * alpha_ * std::max(1.0, h_prev / h)) * (damping() * dev_);
    } else {
      w_.noalias() = minv_.cwiseAbs() * dev_;  // no factor yet: the open-loop bound
    }
    for (Eigen::Index j = 0; j < n_; ++j) {
      const double scale = atol_ + rtol_ * std::abs(y[n_ + j]);
      if (!(0.25 * h * h * w_[j] <= 0.1 * scale)) return true;
    }
    return false;
  }

  // The whole trial in free steps of Dopri5 or Rodas4P2 (at most max_stride mean grid
  // intervals, at least that over 2**max_halvings; the step size from the error estimate);
  // grid states by cubic Hermite interpolation between step ends, with the exact f at both.
  int run_free(double* states) {
    const Eigen::Index m = 2 * n_;
    Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> out(
        states, steps_, m);
    out.row(0) = y0_.transpose();
    const bool rodas = method_ == kRodas4P2;
    // The exponent of the step-size controller: 1 / (order of the error estimate + 1).
    const double exponent = rodas ? 0.25 : 0.2;
    const double t_end = grid_[steps_ - 1];
    const double mean = (t_end - grid_[0]) / double(steps_ - 1);
    const double h_max = max_stride_ * mean;
    const double h_min = std::ldexp(mean, -max_halvings_);
    for (Vec* x : {&fc_, &fta_, &fdc_, &fdta_, &dev_}) x->resize(n_);
    for (auto& x : xnode_) x.resize(n_);
    for (auto& x : gnode_) x.resize(n_);
    wg_.resize(n_);
    for (auto& v : stage_) v.resize(m);
    ys_.resize(m);
    err_.resize(m);
    Vec y = y0_, y1(m), f0(m), f1(m);
    double t = grid_[0];
    double h = std::min(mean, h_max);
    if (rodas) {
      rodas4p2_linearize(t, y);
      f0 = f0_;
    } else {
      rhs_at(t, y, f0);
    }
    Eigen::Index next = 1;  // the next grid point to write
    while (next < steps_) {
      const double end = step_end(t, h, mean, y);
      h = end - t;
      const bool last = end == t_end;
      double ratio = rodas ? rodas4p2_attempt(t, h, end, y, y1)
                           : dopri5_attempt(t, h, end, y, f0, y1, f1);
      ++n_taken_;
      if (!std::isnan(ratio) && h > mean) ratio += unseen_ratio_free(t, h, y, y1, rodas);
      if (!(ratio <= 1.0)) {
        if (h <= h_min) {
          failed_ = true;
          fail_t0_ = t;
          fail_h_ = h;
          return kIntegrator;
        }
        h *= std::isnan(ratio) ? 0.25 : std::max(0.2, 0.9 * std::pow(ratio, -exponent));
        h = std::max(h, 0.5 * h_min);
        continue;
      }
      max_ratio_ = std::max(max_ratio_, ratio);
      if (rodas) {
        // The next step starts here: its linearisation gives f(end, y1) for the output.
        rodas4p2_linearize(end, y1);
        f1 = f0_;
      }
      for (; next < steps_ && (grid_[next] <= end || (last && next == steps_ - 1)); ++next) {
        if (next == steps_ - 1 && last) {
          out.row(next) = y1.transpose();
        } else {
          const double s = (grid_[next] - t) / h;
          const double s2 = s * s, s3 = s2 * s;
          out.row(next) = ((2 * s3 - 3 * s2 + 1) * y + (s3 - 2 * s2 + s) * h * f0 +
                           (3 * s2 - 2 * s3) * y1 + (s3 - s2) * h * f1)
                              .transpose();
        }
        if (!sane(next, out.row(next).transpose())) {
          fail_index_ = next;
          return kControl;
        }
      }
      t = end;
      y = y1;
      f0 = f1;
      const double factor = ratio > 0.0 ? 0.9 * std::pow(ratio, -exponent) : 5.0;
      h = std::min(h_max, h * std::min(5.0, std::max(0.2, factor)));
    }
    return kOk;
  }

  // Advance over [t0, t0 + h] as two halves of size h / 2 (as Stepper._interval).
  Vec interval(Eigen::Index k, double t0, double h, const Vec& y0, const Point& p0,
               const Point& p1, double frac0, double frac1, int depth) {
    if (depth > max_halvings_) {
      failed_ = true;
      fail_t0_ = t0;
      fail_h_ = h;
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
  const int method_;  // kRodas3, kDopri5, kRodas4P2 or kBdf
  const Rodas3Tableau tab_;
  const SaneRange sane_range_;
  Midpoints& midpoints_;
  Vec v_, tau_;
  const Mat eye_;
  Mat winv_, rhs_, keff_, mk_, s_, top_, minv_, damping_;
  double alpha_ = 0.0;
  bool damping_valid_ = false;
  Eigen::PartialPivLU<Mat> lu_;
  Vec f_, u0_, dc_, w_, f0_, ft_, r_, k1_, k2_, k3_, k4_, y3_, y4_;
  Vec fc_, fta_, fdc_, fdta_, dev_;  // free steps: the forcing and its bound
  std::vector<Vec> bdf_old_;  // change_differences: the differences before rescaling
  Vec xnode_[3], gnode_[3], wg_;  // unseen_ratio_free: the nodes, g's part apart
  Vec stage_[7], ys_, err_;
  Dynamics::RowMat jq_, jv_;  // Rodas4P2: the ABA derivatives at the step's start
  long n_taken_ = 0;
  double max_ratio_ = 0.0;
  long fail_index_ = -1;
  bool failed_ = false;
  double fail_t0_ = 0.0, fail_h_ = 0.0;
};

}  // namespace

TrialOutcome run_trial(const RobotModel& model, const TrialInputs& inputs,
                       const TrialSettings& settings, Midpoints& midpoints, double* states) {
  Trial trial(model, inputs, settings, midpoints);
  const int status = trial.run(states);
  return {status,          trial.n_steps_taken(), trial.max_ratio(),
          trial.fail_index(), trial.fail_t0(),    trial.fail_h()};
}

}  // namespace pd_ilc
