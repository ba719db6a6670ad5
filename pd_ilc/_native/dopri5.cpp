// Dormand-Prince 5(4), explicit, in free steps (free_steps.hpp): for non-stiff closed loops
// (low gains), where order 5 reaches a tolerance with fewer evaluations; at high gains its
// steps shrink to stay stable. Its tableau (dopri5.hpp) is shared with the sampled loop.

#include "dopri5.hpp"
#include "free_steps.hpp"

namespace pd_ilc {

namespace {

using dopri5::kA;
using dopri5::kC;
using dopri5::kE;

class Dopri5Steps final : public FreeSteps {
 public:
  // (an error estimate of order 4: the controller's exponent 1/5; explicit: no gamma)
  Dopri5Steps(const RobotModel& model, const TrialInputs& inputs, const TrialSettings& settings,
              double* states)
      : FreeSteps(model, inputs, settings, states, dopri5::kExponent, 0.0) {
    err_.resize(2 * n_);
  }

 private:
  // f at a step's start: from the previous step's last stage (FSAL), else computed.
  void start(double t, const Vec& y, Vec& f, bool known) override {
    if (!known) rhs_at(t, y, f);
  }

  // One Dormand-Prince step (Hairer, Norsett & Wanner I, II.5): y1, f1 = f(t + h, y1) (the
  // FSAL stage) and the error ratio.
  double attempt(double t, double h, double end, const Vec& y, const Vec& f0, Vec& y1,
                 Vec& f1) override {
    stage_[0] = f0;
    for (int i = 1; i < 7; ++i) {
      ys_ = y;
      for (int j = 0; j < i; ++j) {
        if (kA[i][j] != 0.0) ys_ += (h * kA[i][j]) * stage_[j];
      }
      if (i == 6) y1 = ys_;  // the order-5 solution (FSAL row)
      rhs_at(i >= 5 ? end : t + kC[i] * h, ys_, stage_[i]);
    }
    f1 = stage_[6];
    err_.setZero();
    for (int i = 0; i < 7; ++i) {
      if (kE[i] != 0.0) err_ += (h * kE[i]) * stage_[i];
    }
    return error_ratio(err_, y, y1);
  }

  Vec err_;
};

}  // namespace

std::unique_ptr<Trial> dopri5_trial(const RobotModel& model, const TrialInputs& inputs,
                                    const TrialSettings& settings, double* states) {
  return std::make_unique<Dopri5Steps>(model, inputs, settings, states);
}

}  // namespace pd_ilc
