// The arm's sampled joint loop (sampled.hpp), the semantics of pd_ilc/sim/sampled.py.
//
// At each tick i (grid index k_i = i period) the PD reads grid state k_i with that grid
// point's measurement noise, which the forcing c already holds (c = Kp qd + Kd qd' + Tff -
// Kp n_q - Kd n_q'): tau_i = sat(c_k - [Kp | Kd] y_k). tau_i acts `delay` ticks later,
// held over the whole tick; before the first reading has come through the delay line
// (i < delay) tick 0's torque acts. Between ticks the loop is open and smooth, so each grid
// interval is integrated as q'' = ABA(q, q', tau - Ta(t)) by Dormand-Prince 5(4)
// (dopri5.hpp) with error control, Ta evaluated in time: exactly at the stages of a step
// over the whole interval (given at its nodes), by the polynomial through those values
// at the stages of shorter steps;
// the step sizes carry over from one interval to the next, and f at a step's end is the
// next step's start (FSAL) within a tick, where the torque does not change.

#include "sampled.hpp"

#include <vector>

namespace pd_ilc {

namespace {

using dopri5::kA;
using dopri5::kC;
using dopri5::kE;

// How much a step may grow after an accepted one (the controller's upper bound).
constexpr double kGrow = 5.0;

// The fractions of a grid interval where Ta is known: its ends and the stage nodes.
constexpr double kNode[kTaNodes + 2] = {0.0, kC[1], kC[2], kC[3], kC[4], 1.0};

class SampledTrial final : public Trial {
 public:
  SampledTrial(const RobotModel& model, const TrialInputs& inputs, const TrialSettings& settings,
               const SampledLoop& loop, const double* ta_nodes, double* states,
               double* torque)
      : Trial(model, inputs, settings, states),
        period_(loop.period),
        delay_(loop.delay),
        torque_(torque, steps_, n_),
        has_ta_(ta_nodes != nullptr),
        ta_nodes_(ta_nodes, has_ta_ ? (steps_ - 1) * kTaNodes : 0, n_),
        line_(static_cast<std::size_t>(loop.delay) + 1, Vec::Zero(n_)) {
    const Eigen::Index m = 2 * n_;
    for (Vec* x : {&y_, &y1_, &f0_open_, &f1_, &ys_, &err_}) x->resize(m);
    for (Vec& x : stage_) x.resize(m);
    for (Vec* x : {&held_, &first_, &ta_t_, &torque_t_}) x->resize(n_);
  }

 private:
  int steps() override {
    y_ = y0_;
    double h = mean_;  // the proposed step size, carried over from interval to interval
    for (Eigen::Index k = 0; k < steps_; ++k) {
      const bool tick = k % period_ == 0;
      if (tick) read(k / period_);
      torque_.row(k) = held_.transpose();
      if (k == steps_ - 1) break;
      if (tick) rhs_open(grid_[k], k, y_, f0_open_);  // the torque changed: no FSAL
      if (!interval(k, h)) return integrator_failure(grid_[k], grid_[k + 1] - grid_[k]);
      out_.row(k + 1) = y_.transpose();
      if (!emit(k + 1)) return kControl;
    }
    return kOk;
  }

  // Tick i reads the state y_ (at grid point k = i period); held_ is the torque that acts.
  void read(Eigen::Index i) {
    const Eigen::Index k = i * period_;
    Vec& slot = line_[static_cast<std::size_t>(i % (delay_ + 1))];
    slot = c_.row(k).transpose() - k_ * y_;
    if (has_limit_) slot = slot.cwiseMax(-limit_).cwiseMin(limit_);
    if (i == 0) first_ = slot;
    // Reading i - delay is in the slot that reading i + 1 will overwrite.
    held_ = i < delay_ ? first_ : line_[static_cast<std::size_t>((i + 1) % (delay_ + 1))];
  }

  // The disturbance at time t of grid interval k into ta_t_: the Lagrange polynomial
  // through its values at the interval's nodes kNode (exact at them, up to rounding).
  void ta_at(double t, Eigen::Index k) {
    const double s = (t - grid_[k]) / (grid_[k + 1] - grid_[k]);
    ta_t_.setZero();
    for (int j = 0; j < kTaNodes + 2; ++j) {
      double w = 1.0;
      for (int i = 0; i < kTaNodes + 2; ++i) {
        if (i != j) w *= (s - kNode[i]) / (kNode[j] - kNode[i]);
      }
      if (j == 0) {
        ta_t_ += w * ta_.row(k).transpose();
      } else if (j == kTaNodes + 1) {
        ta_t_ += w * ta_.row(k + 1).transpose();
      } else {
        ta_t_ += w * ta_nodes_.row(k * kTaNodes + j - 1).transpose();
      }
    }
  }

  // f(t, y) of the open loop under the held torque, within grid interval k.
  void rhs_open(double t, Eigen::Index k, const Vec& y, Vec& out) {
    if (has_ta_) {
      ta_at(t, k);
      torque_t_ = held_ - ta_t_;
    } else {
      torque_t_ = held_;
    }
    v_ = y.tail(n_);
    dyn_.aba(config(y.head(n_)), v_, torque_t_);
    out.head(n_) = y.tail(n_);
    out.tail(n_) = dyn_.ddq();
  }

  // Steps y_ over grid interval k with proposed step size h (updated); f0_open_ is f at the
  // interval's start on entry and at its end on return. False where a step would have to
  // be shorter than h_min_ (or the error estimate stays NaN).
  bool interval(Eigen::Index k, double& h) {
    const double t1 = grid_[k + 1];
    double t = grid_[k];
    while (true) {
      const double left = t1 - t;
      // The last step ends exactly at the grid point (and is not left a sliver short of it).
      const bool last = h >= left * (1.0 - 1e-12);
      const double step = last ? left : std::min(h, left);
      const double end = last ? t1 : t + step;
      const double ratio = attempt(t, step, end, k);
      if (ratio <= 1.0) {
        ++n_taken_;
        max_ratio_ = std::max(max_ratio_, ratio);
        y_ = y1_;
        f0_open_ = f1_;
        // A last step cut to the grid point says nothing about the size that fits: keep h.
        const double grown = step * step_factor(ratio, dopri5::kExponent, kGrow);
        h = last && step < h ? std::max(h, grown) : grown;
        if (last) return true;
        t = end;
      } else {
        h = step * step_factor(ratio, dopri5::kExponent, 1.0);
        if (h < h_min_) return false;
      }
    }
  }

  // One Dormand-Prince step of size h from (t, y_) with f0_open_ = f(t, y_), inside grid
  // interval k: y1_, f1_ = f(end, y1_) (the FSAL stage) and the error ratio.
  double attempt(double t, double h, double end, Eigen::Index k) {
    stage_[0] = f0_open_;
    for (int i = 1; i < 7; ++i) {
      ys_ = y_;
      for (int j = 0; j < i; ++j) {
        if (kA[i][j] != 0.0) ys_ += (h * kA[i][j]) * stage_[j];
      }
      if (i == 6) y1_ = ys_;  // the order-5 solution (FSAL row)
      rhs_open(i >= 5 ? end : t + kC[i] * h, k, ys_, stage_[i]);
    }
    f1_ = stage_[6];
    err_.setZero();
    for (int i = 0; i < 7; ++i) {
      if (kE[i] != 0.0) err_ += (h * kE[i]) * stage_[i];
    }
    return error_ratio(err_, y_, y1_);
  }

  const Eigen::Index period_, delay_;
  Eigen::Map<RowMat> torque_;  // (steps, nv): the torque acting over each grid interval
  const bool has_ta_;          // whether there is a disturbance
  RowMap ta_nodes_;            // ((steps - 1) kTaNodes, nv): Ta at the stage nodes
  std::vector<Vec> line_;      // the delay line: the readings of the last delay + 1 ticks
  Vec held_, first_, ta_t_, torque_t_;
  Vec y_, y1_, f0_open_, f1_, ys_, err_;
  Vec stage_[7];
};

}  // namespace

TrialOutcome run_sampled_trial(const RobotModel& model, const TrialInputs& inputs,
                               const TrialSettings& settings, const SampledLoop& loop,
                               const double* ta_nodes, double* states, double* torque) {
  SampledTrial trial(model, inputs, settings, loop, ta_nodes, states, torque);
  return trial.run();
}

}  // namespace pd_ilc
