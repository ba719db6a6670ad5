// The lifted model of the sampled joint loop (lifted_sampled.hpp), as
// pd_ilc.ilc._lifted_sampled: over grid interval k the open loop with the torque held,
// z' = [[A, B], [0, 0]] z on z = (dx, h), A = [[0, I], [a_q, a_v]], B = [[0], [M^-1]], is
// stepped by the fourth-order Magnus exponential of that matrix (linear in t between the
// interval's two ends, where the acceleration under the held torque is given); at a tick
// the reading F (du - Kp dq - Kd dq') enters the delay line. The exponential is Eigen's
// (unsupported MatrixFunctions: Pade with scaling and squaring), the NumPy reference's
// Pade 13; both are exact to rounding.

#include "lifted_sampled.hpp"

#include <Eigen/Cholesky>
#include <unsupported/Eigen/MatrixFunctions>

#include <algorithm>
#include <exception>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace pd_ilc {

namespace {

using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;
using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using CMap = Eigen::Map<const RowMat>;
using MMap = Eigen::Map<RowMat>;
using VMap = Eigen::Map<const Vec>;

// [A | B] (2 nv, 3 nv) of the open loop at (q, v, a).
class OpenLoop {
 public:
  explicit OpenLoop(const RobotModel& model)
      : dyn_(model), nv_(model.nv()), v_(nv_), a_(nv_), rhs_(nv_, 3 * nv_) {}

  void at(const double* q, const double* v, const double* a, long k, Mat& ab) {
    const Eigen::Index nv = nv_;
    const Vec& config = dyn_.config(VMap(q, nv));
    v_ = VMap(v, nv);
    a_ = VMap(a, nv);
    dyn_.rnea_derivatives(config, v_, a_);
    rhs_.leftCols(nv) = dyn_.dtau_dq();
    rhs_.middleCols(nv, nv) = dyn_.dtau_dv();
    rhs_.rightCols(nv).setIdentity();
    if (!dyn_.mass().allFinite() || !rhs_.leftCols(2 * nv).allFinite()) {
      throw std::runtime_error("the dynamics at grid interval " + std::to_string(k) +
                               " are not finite");
    }
    llt_.compute(dyn_.mass());
    if (llt_.info() != Eigen::Success) {
      throw std::runtime_error("the mass matrix at grid interval " + std::to_string(k) +
                               " is not positive definite");
    }
    sol_ = llt_.solve(rhs_);  // M^-1 [dRNEA/dq | dRNEA/dq' | I]
    ab.setZero(2 * nv, 3 * nv);
    ab.block(0, nv, nv, nv).setIdentity();
    ab.block(nv, 0, nv, 2 * nv) = -sol_.leftCols(2 * nv);
    ab.block(nv, 2 * nv, nv, nv) = sol_.rightCols(nv);
  }

 private:
  Dynamics dyn_;
  const Eigen::Index nv_;
  Vec v_, a_;
  Mat rhs_, sol_;
  Eigen::LLT<Mat> llt_;
};

}  // namespace

namespace {

// The intervals [lo, hi) of lift_sampled, on one thread (its own Dynamics and buffers).
void lift_range(const RobotModel& model, long lo, long hi, const double* t, const double* q,
                const double* dq, const double* acc0, const double* acc1, const double* kp,
                const double* kd, const double* free_ticks, long period, long delay,
                double* phi, double* gam0) {
  const long nv = model.nv(), s = 2 * nv, sh = s + nv, nz = (3 + delay) * nv;
  OpenLoop loop(model);
  Mat ab0, ab1, a0 = Mat::Zero(sh, sh), a1 = Mat::Zero(sh, sh), omega(sh, sh), e(sh, sh);
  Mat flow = Mat::Identity(nz, nz);
  Mat gain(nv, s);
  gain << CMap(kp, nv, nv), CMap(kd, nv, nv);  // [Kp | Kd]
  // The jump of a tick without its reading: h <- l_1, l_j <- l_j+1 (the motion kept).
  Mat shift = Mat::Zero(nz, nz);
  shift.topLeftCorner(s, s).setIdentity();
  if (delay > 0) shift.block(s, sh, nz - sh, nz - sh).setIdentity();
  Mat jump(nz, nz), take(nz, nv);
  for (long k = lo; k < hi; ++k) {
    loop.at(q + k * nv, dq + k * nv, acc0 + k * nv, k, ab0);
    loop.at(q + (k + 1) * nv, dq + (k + 1) * nv, acc1 + k * nv, k, ab1);
    a0.topRows(s) = ab0;
    a1.topRows(s) = ab1;
    const double h = t[k + 1] - t[k];
    omega.noalias() = (0.5 * h) * (a0 + a1);
    omega.noalias() += (h * h / 12.0) * (a1 * a0);
    omega.noalias() -= (h * h / 12.0) * (a0 * a1);
    e = omega.exp();
    flow.topLeftCorner(sh, sh) = e;
    MMap phi_k(phi + k * nz * nz, nz, nz);
    MMap gam0_k(gam0 + k * nz * nv, nz, nv);
    if (k % period != 0) {
      phi_k = flow;
      gam0_k.setZero();
      continue;
    }
    const Vec f = VMap(free_ticks + (k / period) * nv, nv);
    jump = shift;
    take.setZero();
    const long first = k == 0 ? s : nz - nv;  // tick 0's reading fills h and the whole line
    if (k == 0) jump.bottomRows(nz - s).setZero();
    for (long row = first; row < nz; row += nv) {
      jump.block(row, 0, nv, s).noalias() = -(f.asDiagonal() * gain);
      take.block(row, 0, nv, nv) = f.asDiagonal();
    }
    phi_k.noalias() = flow * jump;
    gam0_k.noalias() = flow * take;
  }
}

}  // namespace

void lift_sampled(const RobotModel& model, long n, const double* t, const double* q,
                  const double* dq, const double* acc0, const double* acc1, const double* kp,
                  const double* kd, const double* free_ticks, long period, long delay,
                  double* phi, double* gam0, double* gam1, int threads) {
  const long nv = model.nv(), nz = (3 + delay) * nv, intervals = n - 1;
  MMap(gam1, intervals * nz, nv).setZero();
  const long count = std::max(1L, std::min<long>(threads, intervals));
  std::vector<std::thread> pool;
  std::vector<std::exception_ptr> errors(static_cast<std::size_t>(count));
  for (long i = 0; i < count; ++i) {
    const long lo = intervals * i / count, hi = intervals * (i + 1) / count;
    auto work = [&, i, lo, hi] {
      try {
        lift_range(model, lo, hi, t, q, dq, acc0, acc1, kp, kd, free_ticks, period, delay, phi,
                   gam0);
      } catch (...) {
        errors[static_cast<std::size_t>(i)] = std::current_exception();
      }
    };
    if (i + 1 == count) {
      work();  // the last range on the calling thread
    } else {
      pool.emplace_back(work);
    }
  }
  for (auto& thread : pool) thread.join();
  for (auto& error : errors) {
    if (error) std::rethrow_exception(error);
  }
}

}  // namespace pd_ilc
