// The lifted model of one trial in C++ (pd_ilc/_native/lifted.cpp): the arithmetic of the
// NumPy reference pd_ilc.ilc.lifted (lift, LiftedModel.apply / adjoint) and
// pd_ilc.ilc.laws.norm_optimal.norm_optimal_step, on Eigen and the Dynamics of
// dynamics.hpp. Neither Pinocchio nor pybind11 is included: bindings.cpp binds these.
//
// Arrays are C order (row-major), sizes checked by the caller; s = 2 nv for the lift, the
// state size s >= 2 nv of the model (the motion first) for the sweeps and the recursion.

#pragma once

#include "dynamics.hpp"

namespace pd_ilc {

// Phi (n-1, s, s), Gam0 and Gam1 (n-1, s, nv) of every grid interval of the closed loop
// linearised along (q, dq, ddq) (n, nv) under the gains kp, kd (nv, nv) with free (n, nv)
// = 1 where the torque responds, 0 where it is saturated; t (n) the grid. The intervals are
// split over `threads` threads (each with its own Dynamics). std::runtime_error when a
// mass matrix is not positive definite.
void lift(const RobotModel& model, long n, const double* t, const double* q, const double* dq,
          const double* ddq, const double* kp, const double* kd, const double* free,
          double* phi, double* gam0, double* gam1, int threads);

// G v: out (n, s, m) from u (n, nv, m), the forward sweep (out row 0 is zero).
void lifted_apply(long n, long nv, long s, long m, const double* phi, const double* gam0,
                  const double* gam1, const double* u, double* out);

// G^T w: out (n, nv, m) from w (n, s, m), the adjoint sweep.
void lifted_adjoint(long n, long nv, long s, long m, const double* phi, const double* gam0,
                    const double* gam1, const double* w, double* out);

// The Riccati solution du (n, nv) of min sum_k |z_k|^2_W + 2 lin_k^T z_k, z = (x, du_k),
// x_{k+1} = Phi_k x_k + Gam0_k du_k + Gam1_k du_{k+1}, x_0 = 0, with W = diag(w) (s + nv)
// and lin (n, s + nv): the norm-optimal step (see norm_optimal_step).
void norm_optimal(long n, long nv, long s, const double* phi, const double* gam0,
                  const double* gam1, const double* lin, const double* w, double* du);

// lift and norm_optimal at once: the Riccati recursion (on the calling thread) runs
// backwards in time behind the lift's threads, which take the intervals from the end; the
// results are those of the two calls.
void lift_norm_optimal(const RobotModel& model, long n, const double* t, const double* q,
                       const double* dq, const double* ddq, const double* kp, const double* kd,
                       const double* free, const double* lin, const double* w, double* phi,
                       double* gam0, double* gam1, double* du, int threads);

}  // namespace pd_ilc
