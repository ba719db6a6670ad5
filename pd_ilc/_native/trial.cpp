// The skeleton of one trial (trial.hpp): the closed loop, the forcing, error control and the
// grid output that all methods share, and run_trial, which picks the method.

#include "trial.hpp"

namespace pd_ilc {

TrialOutcome run_trial(const RobotModel& model, const TrialInputs& inputs,
                       const TrialSettings& settings, Midpoints& midpoints, double* states) {
  std::unique_ptr<Trial> trial;
  switch (settings.method) {
    case kRodas3: trial = rodas3_trial(model, inputs, settings, midpoints, states); break;
    case kDopri5: trial = dopri5_trial(model, inputs, settings, states); break;
    case kRodas4P2: trial = rodas4p2_trial(model, inputs, settings, states); break;
    case kBdf: trial = bdf_trial(model, inputs, settings, states); break;
  }
  return trial->run();
}

Trial::Trial(const RobotModel& model, const TrialInputs& in, const TrialSettings& settings,
             double* states)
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
      sane_range_(settings.sane_range),
      t_end_(grid_[steps_ - 1]),
      mean_((t_end_ - grid_[0]) / double(steps_ - 1)),
      h_max_(max_stride_ * mean_),
      h_min_(std::ldexp(mean_, -max_halvings_)),
      out_(states, steps_, 2 * n_),
      eye_(Mat::Identity(n_, n_)) {
  const Eigen::Index m = 2 * n_;
  y0_ = Eigen::Map<const Vec>(in.y0, m);
  if (has_limit_) limit_ = Eigen::Map<const Vec>(in.limit, n_);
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
  for (Vec* x : {&u0_, &dc_, &ft_, &fc_, &fta_, &fdc_, &fdta_, &w_, &dev_, &wg_}) x->resize(n_);
  for (Vec* x : {&f0_}) x->resize(m);
  for (auto& x : xnode_) x.resize(n_);
  for (auto& x : gnode_) x.resize(n_);
}

TrialOutcome Trial::run() {
  out_.row(0) = y0_.transpose();
  const int status = steps();
  return {status, n_taken_, max_ratio_, fail_index_, fail_t0_, fail_h_};
}

void Trial::rhs(const Vec& y, const Vec& c, const Vec& ta) {
  tau_ = c - k_ * y;
  if (has_limit_) tau_ = tau_.cwiseMax(-limit_).cwiseMin(limit_);
  tau_ -= ta;
  v_ = y.tail(n_);
  const Vec& q = config(y.head(n_));
  dyn_.aba(q, v_, tau_);
  f_.head(n_) = y.tail(n_);
  f_.tail(n_) = dyn_.ddq();
}

void Trial::rhs_at(double t, const Vec& y, Vec& out) {
  forcing_at(t, fc_, fta_);
  rhs(y, fc_, fta_);
  out = f_;
}

void Trial::linearize(const Vec& y0, const Vec& c, const Vec& dc, const Vec& ta,
                      const Vec& dta) {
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

void Trial::linearize_at(double t, const Vec& y) {
  forcing_at(t, fc_, fta_, &fdc_, &fdta_);
  linearize(y, fc_, fdc_, fta_, fdta_);
  jq_ = dyn_.ddq_dq();
  jv_ = dyn_.ddq_dv();
}

void Trial::factor(double alpha, const RowMat& ddq_dq, const RowMat& ddq_dv) {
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

const Mat& Trial::damping() {
  if (!damping_valid_) {
    damping_ = lu_.solve(minv_).cwiseAbs();
    damping_valid_ = true;
  }
  return damping_;
}

void Trial::forcing_at(double t, Vec& c, Vec& ta, Vec* dc, Vec* dta) {
  const Eigen::Index k = interval_of(t);
  const double hk = grid_[k + 1] - grid_[k];
  const double s = (t - grid_[k]) / hk;
  const Hermite b(s, hk);
  c = b.h00 * (c_.row(k) - g_.row(k)).transpose() + b.h10 * dcs_.row(k).transpose() +
      b.h01 * (c_.row(k + 1) - g_.row(k + 1)).transpose() + b.h11 * dcs_.row(k + 1).transpose() +
      (1 - s) * g_.row(k).transpose() + s * g_.row(k + 1).transpose();
  ta = b.h00 * ta_.row(k).transpose() + b.h10 * dta_.row(k).transpose() +
       b.h01 * ta_.row(k + 1).transpose() + b.h11 * dta_.row(k + 1).transpose();
  if (dc == nullptr) return;
  // d/dt of the Hermite basis (the h10, h11 ones already carry their factor hk).
  const double s2 = s * s;
  const double d00 = (6 * s2 - 6 * s) / hk, d10 = 3 * s2 - 4 * s + 1;
  const double d01 = -d00, d11 = 3 * s2 - 2 * s;
  *dc = d00 * (c_.row(k) - g_.row(k)).transpose() + d10 * dcs_.row(k).transpose() +
        d01 * (c_.row(k + 1) - g_.row(k + 1)).transpose() + d11 * dcs_.row(k + 1).transpose() +
        (g_.row(k + 1) - g_.row(k)).transpose() / hk;
  *dta = d00 * ta_.row(k).transpose() + d10 * dta_.row(k).transpose() +
         d01 * ta_.row(k + 1).transpose() + d11 * dta_.row(k + 1).transpose();
}

void Trial::feedforward_at(double t, Vec& out) const {
  const Eigen::Index k = interval_of(t);
  const double s = (t - grid_[k]) / (grid_[k + 1] - grid_[k]);
  out = (1 - s) * g_.row(k).transpose() + s * g_.row(k + 1).transpose();
}

double Trial::error_ratio(const Vec& err, const Vec& y0, const Vec& y1) const {
  double ratio = 0.0;
  for (Eigen::Index i = 0; i < 2 * n_; ++i) {
    const double scale = atol_ + rtol_ * std::max(std::abs(y0[i]), std::abs(y1[i]));
    const double e = std::abs(err[i]) / scale;
    if (std::isnan(e)) return e;
    ratio = std::max(ratio, e);
  }
  return ratio;
}

double Trial::unseen_ratio(double h, const Vec& y0, const Vec& y1, const Vec& w, bool damped) {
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

bool Trial::sane(Eigen::Index k, const Vec& y) const {
  if (!y.allFinite()) return false;
  const double vel = y.tail(n_).cwiseAbs().maxCoeff();
  const double err = (qd_.row(k).transpose() - y.head(n_)).cwiseAbs().maxCoeff();
  return vel < sane_range_.max_velocity && err < sane_range_.max_error;
}

bool Trial::emit(Eigen::Index i) {
  if (sane(i, out_.row(i).transpose())) return true;
  fail_index_ = i;
  return false;
}

}  // namespace pd_ilc
