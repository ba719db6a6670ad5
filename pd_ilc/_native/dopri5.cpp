// Dormand-Prince 5(4), explicit, in free steps (free_steps.hpp): for non-stiff closed loops
// (low gains), where order 5 reaches a tolerance with fewer evaluations; at high gains its
// steps shrink to stay stable. It runs here only, so its tableau is here.

#include "free_steps.hpp"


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

class Dopri5Steps final : public FreeSteps {
 public:
  // (an error estimate of order 4: the controller's exponent 1/5; explicit: no gamma)
  Dopri5Steps(const RobotModel& model, const TrialInputs& inputs, const TrialSettings& settings,
              double* states)
      : FreeSteps(model, inputs, settings, states, 0.2, 0.0) {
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

  Vec err_;
};

}  // namespace

std::unique_ptr<Trial> dopri5_trial(const RobotModel& model, const TrialInputs& inputs,
                                    const TrialSettings& settings, double* states) {
  return std::make_unique<Dopri5Steps>(model, inputs, settings, states);
}

}  // namespace pd_ilc
