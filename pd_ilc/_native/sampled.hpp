// The arm's sampled joint loop in pd-ilc's C++ kernel (sampled.cpp), on the trial's
// skeleton (trial.hpp): the PD reads the state at each tick, its torque acts `delay` ticks
// later and is held over the tick (a zero-order hold), and the open loop is integrated
// over each grid interval by Dormand-Prince 5(4) with error control. The semantics are
// those of the NumPy reference, pd_ilc/sim/sampled.py.

#pragma once

#include "trial.hpp"

namespace pd_ilc {

// The controller of a sampled trial (pd_ilc.model.controller.JointController, checked by
// Python): its period in grid steps (>= 1) and its delay in ticks (>= 0).
struct SampledLoop {
  long period, delay;
};

// Steps a trial under its sampled controller into states (steps, 2 nv), row 0 set to y0,
// and the torque that acts over each grid interval into torque (steps, nv) (the last row:
// the one that would act from the last grid point on). Of the settings only rtol, atol,
// max_halvings (the shortest step: the mean grid interval over 2**max_halvings) and the
// sane range are read.
TrialOutcome run_sampled_trial(const RobotModel& model, const TrialInputs& inputs,
                               const TrialSettings& settings, const SampledLoop& loop,
                               double* states, double* torque);

}  // namespace pd_ilc
