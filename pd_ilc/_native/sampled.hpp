// The arm's sampled joint loop in pd-ilc's C++ kernel (sampled.cpp), on the trial's
// skeleton (trial.hpp): the PD reads the state at each tick, its torque acts `delay` ticks
// later and is held over the tick (a zero-order hold), and the open loop is integrated
// over each grid interval by Dormand-Prince 5(4) with error control. The semantics are
// those of the NumPy reference, pd_ilc/sim/sampled.py.

#pragma once

#include "dopri5.hpp"
#include "trial.hpp"

namespace pd_ilc {

// The controller of a sampled trial (pd_ilc.model.controller.JointController, checked by
// Python): its period in grid steps (>= 1) and its delay in ticks (>= 0).
struct SampledLoop {
  long period, delay;
};

// The stage nodes inside a grid interval, as fractions of it, at which the disturbance is
// given besides the grid points (dopri5::kC[1..4]): with them a step over a whole interval
// sees Ta exactly at its stages.
constexpr int kTaNodes = 4;

// Steps a trial under its sampled controller into states (steps, 2 nv), row 0 set to y0,
// and the torque that acts over each grid interval into torque (steps, nv) (the last row:
// the one that would act from the last grid point on). ta_nodes (steps - 1, kTaNodes, nv):
// Ta at t_k + dopri5::kC[j] (t_k+1 - t_k), j = 1 .. kTaNodes; with Ta on the grid
// (inputs.ta) the polynomial of degree 5 through these six values gives Ta at any time of
// the interval. nullptr: no disturbance (inputs.ta zero). Of the inputs dc0, dcs, g and dta
// are not read; of the settings only rtol, atol, max_halvings (the shortest step: the mean
// grid interval over 2**max_halvings) and the sane range.
TrialOutcome run_sampled_trial(const RobotModel& model, const TrialInputs& inputs,
                               const TrialSettings& settings, const SampledLoop& loop,
                               const double* ta_nodes, double* states, double* torque);

}  // namespace pd_ilc
