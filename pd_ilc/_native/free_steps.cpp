// The free-step driver (free_steps.hpp) of Rodas4P2 and Dopri5: steps of at most max_stride
// mean grid intervals and at least that over 2**max_halvings, their size from the error
// estimate; the forcing at the stages from cubic Hermite interpolation of the grid values
// and rates (Trial::forcing_at); the grid states interpolated between step ends.

#include "free_steps.hpp"

namespace pd_ilc {

FreeSteps::FreeSteps(const RobotModel& model, const TrialInputs& inputs,
                     const TrialSettings& settings, double* states, double exponent,
                     double gamma)
    : Trial(model, inputs, settings, states), exponent_(exponent), gamma_(gamma) {
  for (auto& v : stage_) v.resize(2 * n_);
  ys_.resize(2 * n_);
}

int FreeSteps::steps() {
  const Eigen::Index m = 2 * n_;
  Vec y = y0_, y1(m), f0(m), f1(m);
  double t = grid_[0];
  double h = std::min(mean_, h_max_);
  start(t, y, f0, false);
  while (next_ < steps_) {
    const double end = step_end(t, h, y);
    h = end - t;
    const bool last = end == t_end_;
    double ratio = attempt(t, h, end, y, f0, y1, f1);
    ++n_taken_;
    if (!std::isnan(ratio) && h > mean_) ratio += unseen_ratio_free(t, h, y, y1);
    if (!(ratio <= 1.0)) {
      if (h <= h_min_) return integrator_failure(t, h);
      h *= step_factor(ratio, exponent_, 5.0);
      h = std::max(h, 0.5 * h_min_);
      continue;
    }
    max_ratio_ = std::max(max_ratio_, ratio);
    // The next step starts here (Rodas4P2: its linearisation gives f(end, y1) for the output).
    start(end, y1, f1, true);
    auto dense = [&](Eigen::Index i) { hermite_row(i, t, h, y, f0, y1, f1); };
    if (!emit_until(end, last, y1, dense)) return kControl;
    t = end;
    y = y1;
    f0 = f1;
    h = std::min(h_max_, h * step_factor(ratio, exponent_, 5.0));
  }
  return kOk;
}

// The replayed feedforward g (with the measurement noise in it) has a kink at every grid
// point. A step shorter than two mean grid intervals must not cross the next grid point when
// the kink there matters (kink_matters): it ends on it, or splits the interval into equal
// steps up to it. Any other step ends where the error estimate puts it (a long step's kinks
// are bounded: unseen_ratio_free), the last one on the grid's end.
double FreeSteps::step_end(double t, double h, const Vec& y) {
  if (t + h >= t_end_ - 1e-12 * mean_) return t_end_;
  if (h >= 2.0 * mean_) return t + h;
  const Eigen::Index i = std::upper_bound(grid_, grid_ + steps_, t) - grid_;  // < steps
  if (!kink_matters(i, h, y)) return t + h;
  const double next = grid_[i];
  if (t + h >= next) return next;
  // (a step a rounding error short of the grid point ends on it)
  const double pieces = std::ceil((next - t) / h * (1.0 - 1e-9));
  return pieces <= 1.0 ? next : t + (next - t) / pieces;
}

// Whether the kink of g at grid point i (its jump in slope, kappa per joint) could move q' by
// more than a tenth of the tolerance in a step of size h across it: at most kappa h^2 / 4
// through the closed loop (as in unseen_ratio, damped), with M^-1 from the step's start
// (minv_, which an implicit method has; for an explicit one, which has none, any kink
// matters). No kink (g linear there, or no feedforward at all) never matters.
bool FreeSteps::kink_matters(Eigen::Index i, double h, const Vec& y) {
  if (i < 1) return true;
  if (i >= steps_ - 1) return false;  // the grid's end: no kink
  const double left = grid_[i] - grid_[i - 1], right = grid_[i + 1] - grid_[i];
  dev_ = ((g_.row(i + 1) - g_.row(i)) / right - (g_.row(i) - g_.row(i - 1)) / left)
             .transpose()
             .cwiseAbs();
  if (gamma_ == 0.0 || dev_.isZero(0.0)) return dev_.maxCoeff() > 0.0;
  if (alpha_ > 0.0) {
    // Damped as in unseen_ratio, by the previous attempt's factor (of step size h_prev): a
    // mode damps at h at most h_prev / h times less than at h_prev.
    const double h_prev = 1.0 / (alpha_ * gamma_);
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

// The deviation of x = c - Ta at the inner grid points from the quadratic through x at t0,
// t0 + h/2 and t0 + h, through |M^-1| (at y0) as in the long steps of RODAS3. An implicit
// method has M^-1 from its linearisation (minv_); for an explicit one it is computed at y0.
// The implicit method bounds the replayed feedforward g (its kinks) apart, through the closed
// loop (unseen_ratio, damped), and only the smooth rest through |M^-1|: that rest the stages
// mostly do see, and the default's accuracy at rtol 1e-6 on the paper arm rests on the
// margin of its open-loop bound (damped too, the paper arm at gain 2100 was 4.4e-7 off
// instead of 2.2e-7).
double FreeSteps::unseen_ratio_free(double t0, double h, const Vec& y0, const Vec& y1) {
  Eigen::Index i = first_inside(t0, h);
  if (i == steps_) return 0.0;  // no grid point inside
  const bool apart = gamma_ != 0.0;  // g bounded apart (the implicit method)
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
    const double weight = inside_weight(i, t0, h);
    if (apart) {
      dev_ = c_.row(i).transpose() - g_.row(i).transpose() - ta_.row(i).transpose() -
             l0 * xnode_[0] + l1 * xnode_[1] - l2 * xnode_[2];
      w_ += weight * dev_.cwiseAbs();
      dev_ = g_.row(i).transpose() - l0 * gnode_[0] + l1 * gnode_[1] - l2 * gnode_[2];
      wg_ += weight * dev_.cwiseAbs();
    } else {
      dev_ = c_.row(i).transpose() - ta_.row(i).transpose() - l0 * xnode_[0] + l1 * xnode_[1] -
             l2 * xnode_[2];
      w_ += weight * dev_.cwiseAbs();
    }
  }
  if (!apart) {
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

}  // namespace pd_ilc
