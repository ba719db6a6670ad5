// The lifted model of the sampled joint loop in C++ (pd_ilc/_native/lifted_sampled.cpp):
// the arithmetic of the NumPy reference pd_ilc.ilc._lifted_sampled.lift_sampled_numpy, on
// Eigen and the Dynamics of dynamics.hpp. The sweeps and the Riccati recursion on it are
// those of lifted.hpp, with the state size s = (3 + delay) nv.
//
// Arrays are C order (row-major), sizes checked by the caller.

#pragma once

#include "dynamics.hpp"

namespace pd_ilc {

// Phi (n-1, s, s), Gam0 and Gam1 (n-1, s, nv) (Gam1 zero), s = (3 + delay) nv, of every
// grid interval of the sampled loop held over the interval, linearised along (q, dq) (n,
// nv) with the accelerations acc0, acc1 (n-1, nv) at each interval's ends, the gains kp,
// kd (nv, nv) and free_ticks (n_ticks, nv) = 1 where tick i's reading is not saturated;
// period grid steps per tick; the intervals split over `threads` threads (each with its own
// Dynamics). std::runtime_error when a mass matrix is not positive definite.
void lift_sampled(const RobotModel& model, long n, const double* t, const double* q,
                  const double* dq, const double* acc0, const double* acc1, const double* kp,
                  const double* kd, const double* free_ticks, long period, long delay,
                  double* phi, double* gam0, double* gam1, int threads);

}  // namespace pd_ilc
