// Free steps (free_steps.cpp): the driver of the one-step methods that are not tied to the
// grid, Rodas4P2 (rosenbrock.cpp) and Dopri5 (dopri5.cpp). A method gives its step
// (attempt) and what it needs at a step's start (start); the driver chooses where steps
// end (the replayed feedforward's kinks at grid points), adds the bound of the forcing a
// long step does not see to the error estimate, controls the step size, and writes the grid
// states by cubic Hermite interpolation between step ends, with the exact f at both.

#pragma once

#include "trial.hpp"

namespace pd_ilc {

class FreeSteps : public Trial {
 public:
  // exponent: of the step-size controller, 1 / (the order of the error estimate + 1);
  // gamma: an implicit method's diagonal coefficient (its factor() at step size h has
  // a = 1 / (h gamma), and it has minv_ from linearize at the step's start), 0 for an
  // explicit one.
  FreeSteps(const RobotModel& model, const TrialInputs& inputs, const TrialSettings& settings,
            double* states, double exponent, double gamma);

 protected:
  // At the start (t, y) of a step: f = f(t, y), unless `known` (then f is it already), and
  // whatever else the method's next attempt needs there.
  virtual void start(double t, const Vec& y, Vec& f, bool known) = 0;

  // One step of size h from (t, y) with f0 = f(t, y): y1, and f1 = f(t + h, y1) where the
  // method has it (else start gives it); the error ratio. `end` is t + h, given exactly for
  // the last step.
  virtual double attempt(double t, double h, double end, const Vec& y, const Vec& f0, Vec& y1,
                         Vec& f1) = 0;

  Vec stage_[7], ys_;  // the stages and a stage's state

 private:
  int steps() final;

  // Where a free step of proposed size h from t ends (see free_steps.cpp).
  double step_end(double t, double h, const Vec& y);

  // Whether the kink of g at grid point i could matter to a step of size h across it.
  bool kink_matters(Eigen::Index i, double h, const Vec& y);

  // Bound of the forcing inside (t0, t0 + h) the stages may not see, over the tolerance.
  double unseen_ratio_free(double t0, double h, const Vec& y0, const Vec& y1);

  const double exponent_, gamma_;
};

}  // namespace pd_ilc
