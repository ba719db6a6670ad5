// BDF of variable order 1-5 in the quasi-constant step size (NDF) form of Shampine and
// Reichelt, "The MATLAB ODE suite" (1997), as SciPy's solve_ivp(method="BDF") has it, on the
// skeleton's linearisation of the closed loop (Trial::linearize_at, Trial::factor), with the
// feedforward it does not see bounded as for the free steps. Not tied to the grid: steps of
// at most max_stride mean grid intervals and at least that over 2**max_halvings; the grid
// states from the interpolating polynomial of the backward differences.

#include "trial.hpp"

#include <limits>
#include <vector>

namespace pd_ilc {

namespace {

// kappa per order, gamma_k = sum_{j<=k} 1/j, alpha = (1 - kappa) gamma and the error
// constants kappa gamma + 1 / (k + 1).
constexpr int kBdfMaxOrder = 5;
constexpr int kNewtonMaxIter = 4;
constexpr double kBdfKappa[6] = {0.0, -0.1850, -1.0 / 9.0, -0.0823, -0.0415, 0.0};

// The largest |x_i| / scale_i.
double scaled_max(const Vec& x, const Vec& scale) {
  return (x.array().abs() / scale.array()).maxCoeff();
}

class BdfTrial final : public Trial {
 public:
  BdfTrial(const RobotModel& model, const TrialInputs& inputs, const TrialSettings& settings,
           double* states)
      : Trial(model, inputs, settings, states) {
    r_.resize(2 * n_);
    dy_.resize(2 * n_);
  }

 private:
  // The whole trial in BDF steps, with the Jacobian of the closed loop refreshed only when
  // Newton's iterations fail and the LU when the step size or order changes.
  int steps() override {
    const Eigen::Index m = 2 * n_;
    double gamma[kBdfMaxOrder + 1], alpha[kBdfMaxOrder + 1], error_const[kBdfMaxOrder + 1];
    gamma[0] = 0.0;
    for (int k = 1; k <= kBdfMaxOrder; ++k) gamma[k] = gamma[k - 1] + 1.0 / k;
    for (int k = 0; k <= kBdfMaxOrder; ++k) {
      alpha[k] = (1.0 - kBdfKappa[k]) * gamma[k];
      error_const[k] = kBdfKappa[k] * gamma[k] + 1.0 / (k + 1);
    }
    const double newton_tol =
        std::max(10.0 * std::numeric_limits<double>::epsilon() / rtol_,
                 std::min(0.03, std::sqrt(rtol_)));
    std::vector<Vec> dd(kBdfMaxOrder + 3, Vec::Zero(m));
    old_.assign(kBdfMaxOrder + 1, Vec::Zero(m));
    Vec y = y0_, f0(m), yp(m), psi(m), yn(m), d(m), scale(m), err(m);
    double t = grid_[0];
    // The Jacobian at the start, and f there for the first difference.
    linearize_at(t, y);
    f0 = f0_;
    // The initial step (Hairer, Norsett & Wanner I, II.4, for order 1).
    scale = (atol_ + rtol_ * y.array().abs()).matrix();
    const double d0 = scaled_max(y, scale), d1 = scaled_max(f0, scale);
    double h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
    h0 = std::min({h0, h_max_, t_end_ - t});
    yn = y + h0 * f0;
    rhs_at(t + h0, yn, err);
    const double d2 = scaled_max(err - f0, scale) / h0;
    const double h1 = (d1 <= 1e-15 && d2 <= 1e-15) ? std::max(1e-6, 1e-3 * h0)
                                                    : std::sqrt(0.01 / std::max(d1, d2));
    // (no shorter than the shortest step allowed: the error control shortens no further)
    double h = std::max(h_min_, std::min({100.0 * h0, h1, h_max_}));
    dd[0] = y;
    dd[1] = h * f0;
    int order = 1, n_equal = 0;
    bool have_lu = false;
    double c_lu = 0.0;
    while (next_ < steps_) {
      if (h > h_max_) {
        change_differences(dd, order, h_max_ / h);
        h = h_max_;
        n_equal = 0;
        have_lu = false;
      }
      bool current_jac = false, last = false;
      double error_norm = 0.0, safety = 0.0, t_new = t;
      for (;;) {
        if (h < h_min_) return integrator_failure(t, h);
        t_new = t + h;
        last = t_new >= t_end_ - 1e-12 * mean_;
        if (last) {
          t_new = t_end_;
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
          converged = newton(t_new, yp, c, c_lu, psi, scale, newton_tol, yn, d, iterations);
          if (converged || current_jac) break;
          linearize_at(t_new, yp);  // a fresh Jacobian, then a new LU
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
          const double factor = step_factor(error_norm, 1.0 / (order + 1), 10.0, safety);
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
      auto dense = [&](Eigen::Index i) {
        yp = dd[0];
        double p = 1.0;
        for (int j = 0; j < order; ++j) {
          p *= (grid_[i] - (t - h * j)) / (h * (1 + j));
          yp += p * dd[j + 1];
        }
        out_.row(i) = yp.transpose();
      };
      if (!emit_until(t, last, y, dense)) return kControl;
    }
    return kOk;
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
    for (int i = 0; i <= order; ++i) old_[i] = d[i];
    for (int i = 0; i <= order; ++i) {
      d[i] = ru(0, i) * old_[0];
      for (int j = 1; j <= order; ++j) d[i] += ru(j, i) * old_[j];
    }
  }

  // Newton iterations for the BDF step to t_new (SciPy's solve_bdf_system) with the LU of
  // (I - c_lu J) in winv_ (as (I / c_lu - J)^-1): y and the correction d; false if they
  // do not converge within kNewtonMaxIter iterations.
  bool newton(double t_new, const Vec& y_predict, double c, double c_lu, const Vec& psi,
              const Vec& scale, double tol, Vec& y, Vec& d, int& iterations) {
    d.setZero();
    y = y_predict;
    double dy_norm_old = -1.0;
    for (int k = 0; k < kNewtonMaxIter; ++k) {
      iterations = k + 1;
      rhs_at(t_new, y, r_);
      if (!r_.allFinite()) return false;
      r_ = c * r_ - psi - d;
      dy_.noalias() = winv_ * r_;
      dy_ /= c_lu;
      const double dy_norm = scaled_max(dy_, scale);
      const double rate = dy_norm_old < 0.0 ? -1.0 : dy_norm / dy_norm_old;
      if (rate >= 0.0 &&
          (rate >= 1.0 || std::pow(rate, kNewtonMaxIter - k) / (1.0 - rate) * dy_norm > tol)) {
        return false;
      }
      y += dy_;
      d += dy_;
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
    Eigen::Index i = first_inside(t0, h);
    if (i == steps_) return 0.0;  // no grid point inside
    feedforward_at(t0, xnode_[0]);
    feedforward_at(t0 + h, xnode_[1]);
    w_.setZero();
    for (; i < steps_ && grid_[i] < t0 + h; ++i) {
      const double s = (grid_[i] - t0) / h;
      dev_ = g_.row(i).transpose() - (1 - s) * xnode_[0] - s * xnode_[1];
      w_ += inside_weight(i, t0, h) * dev_.cwiseAbs();
    }
    // (no feedforward, or linear here: nothing unseen, and no damping to compute)
    return w_.isZero(0.0) ? 0.0 : unseen_ratio(h, y0, y1, w_, true);
  }

  Vec r_, dy_;           // newton: f, then the residual; the correction
  std::vector<Vec> old_;  // change_differences: the differences before rescaling
};

}  // namespace

std::unique_ptr<Trial> bdf_trial(const RobotModel& model, const TrialInputs& inputs,
                                 const TrialSettings& settings, double* states) {
  return std::make_unique<BdfTrial>(model, inputs, settings, states);
}

}  // namespace pd_ilc
