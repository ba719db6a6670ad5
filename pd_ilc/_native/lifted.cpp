// The lifted model of one trial and the norm-optimal Riccati recursion (lifted.hpp): the
// arithmetic of pd_ilc.ilc.lifted and pd_ilc.ilc.laws.norm_optimal in C++ (because the
// NumPy reference costs about 10 simulated trials per update on a UR5, this about 1.5).
//
// Discretisation (pd_ilc.ilc.lifted): over grid interval k the augmented state
// z = (dx, du_k, du_{k+1} - du_k) follows the fourth-order Magnus exponential of
//     Omega = [[X, Y, Z], [0, 0, I], [0, 0, 0]],
//     X = h/2 (A0 + A1) + h^2/12 (A1 A0 - A0 A1),  Y = h/2 (B0 + B1) + h^2/12 (A1 B0 - A0 B1),
//     Z = h/12 (B1 - B0),
// at A = [[0, I], [P, V]], B = [[0], [Bb]] of both ends. Omega is block upper triangular
// with the nilpotent N = [[0, I], [0, 0]] in its lower right corner, and every polynomial
// in it, and the Pade quotient, keeps that form [[X, W], [0, a I + b N]]; the exponential
// is computed on it (Block below), with products of s x s blocks instead of 4nv x 4nv
// matrices (a quarter of the work), by Higham (2005)'s scaling and squaring with the Pade
// degree (3, 5, 7, 9, 13) chosen per interval from the 1-norm of Omega after a diagonal
// balancing by powers of 2 (exact). The NumPy reference takes degree 13 with one scaling
// for all intervals, without balancing; both are exact to rounding, and agree to ~1e-15.
// The intervals are independent and split over threads; the sweeps and the Riccati
// recursion are sequential.

#include "lifted.hpp"

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <exception>
#include <mutex>
#include <stdexcept>
#include <string>
#include <system_error>
#include <thread>
#include <utility>
#include <vector>

namespace pd_ilc {

namespace {

using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;
using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using CMap = Eigen::Map<const RowMat>;
using MMap = Eigen::Map<RowMat>;
using VMap = Eigen::Map<const Vec>;

// [[X, W], [0, a I + b N]]: X (s, s), W (s, 2 nv), N the shift [[0, I], [0, 0]] (nv blocks);
// X and W side by side in one s x 2s matrix, so that a product is one call to Eigen's
// GEMM (at these sizes its cost is mostly per call).
struct Block {
  Mat xw;
  double a = 0.0, b = 0.0;

  void resize(Eigen::Index s) { xw.resize(s, 2 * s); }
  auto x() { return xw.leftCols(xw.rows()); }
  auto x() const { return xw.leftCols(xw.rows()); }
  auto w() { return xw.rightCols(xw.rows()); }
  auto w() const { return xw.rightCols(xw.rows()); }
};

// r = p q (r distinct from p and q; W N moves W's first nv columns to its last nv).
void mul(const Block& p, const Block& q, Block& r, Eigen::Index nv) {
  r.xw.noalias() = p.x() * q.xw;  // [X_p X_q | X_p W_q]
  r.w() += q.a * p.w();
  if (q.b != 0.0) r.w().rightCols(nv) += q.b * p.w().leftCols(nv);
  r.a = p.a * q.a;
  r.b = p.a * q.b + p.b * q.a;
}

// r = c0 I + sum_i c_i P_i
void combine(Block& r, std::initializer_list<std::pair<double, const Block*>> terms, double c0) {
  r.xw.setZero();
  r.x().diagonal().setConstant(c0);
  r.a = c0;
  r.b = 0.0;
  for (const auto& [coef, p] : terms) {
    r.xw += coef * p->xw;
    r.a += coef * p->a;
    r.b += coef * p->b;
  }
}

// Higham (2005), Table 10.2 / Algorithm 10.20: Pade coefficients b_0 .. b_m, and theta_m.
constexpr double kB3[] = {120.0, 60.0, 12.0, 1.0};
constexpr double kB5[] = {30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0};
constexpr double kB7[] = {17297280.0, 8648640.0, 1995840.0, 277200.0, 25200.0, 1512.0, 56.0, 1.0};
constexpr double kB9[] = {17643225600.0, 8821612800.0, 2075673600.0, 302702400.0, 30270240.0,
                          2162160.0,     110880.0,     3960.0,       90.0,        1.0};
constexpr double kB13[] = {64764752532480000.0, 32382376266240000.0, 7771770303897600.0,
                           1187353796428800.0,  129060195264000.0,   10559470521600.0,
                           670442572800.0,      33522128640.0,       1323241920.0,
                           40840800.0,          960960.0,            16380.0,
                           182.0,               1.0};
constexpr double kTheta3 = 1.495585217958292e-2;
constexpr double kTheta5 = 2.539398330063230e-1;
constexpr double kTheta7 = 9.504178996162932e-1;
constexpr double kTheta9 = 2.097847961257068e0;
constexpr double kTheta13 = 5.371920351148152e0;

// exp of the block form of Omega = (x, w, 0, 1), its upper row [exp(X), W'] in r.x, r.w;
// all work in preallocated blocks (one Exponential per thread).
class Exponential {
 public:
  Exponential(Eigen::Index nv) : nv_(nv), lu_(2 * nv) {
    for (Block* b : {&om_, &o2_, &o4_, &o6_, &o8_, &t1_, &t2_, &u_, &v_, &d_, &n_, &r_, &tmp_}) {
      b->resize(2 * nv);
    }
  }

  const Block& operator()(const Mat& x, const Mat& w) {
    const Eigen::Index nv = nv_;
    balance(x, w);
    // 1-norm of the balanced Omega: the columns of X, of W, and of W over N
    double norm = om_.x().cwiseAbs().colwise().sum().maxCoeff();
    norm = std::max(norm, om_.w().leftCols(nv).cwiseAbs().colwise().sum().maxCoeff());
    norm = std::max(norm, om_.w().rightCols(nv).cwiseAbs().colwise().sum().maxCoeff() + om_.b);
    int squarings = 0;
    if (norm > kTheta13) {
      squarings = static_cast<int>(std::ceil(std::log2(norm / kTheta13)));
      const double scale = std::ldexp(1.0, -squarings);
      om_.xw *= scale;
      om_.b *= scale;
    }
    mul(om_, om_, o2_, nv);
    if (norm <= kTheta3) {
      combine(t1_, {{kB3[3], &o2_}}, kB3[1]);
      mul(om_, t1_, u_, nv);
      combine(v_, {{kB3[2], &o2_}}, kB3[0]);
    } else if (norm <= kTheta5) {
      mul(o2_, o2_, o4_, nv);
      combine(t1_, {{kB5[5], &o4_}, {kB5[3], &o2_}}, kB5[1]);
      mul(om_, t1_, u_, nv);
      combine(v_, {{kB5[4], &o4_}, {kB5[2], &o2_}}, kB5[0]);
    } else if (norm <= kTheta7) {
      mul(o2_, o2_, o4_, nv);
      mul(o4_, o2_, o6_, nv);
      combine(t1_, {{kB7[7], &o6_}, {kB7[5], &o4_}, {kB7[3], &o2_}}, kB7[1]);
      mul(om_, t1_, u_, nv);
      combine(v_, {{kB7[6], &o6_}, {kB7[4], &o4_}, {kB7[2], &o2_}}, kB7[0]);
    } else if (norm <= kTheta9) {
      mul(o2_, o2_, o4_, nv);
      mul(o4_, o2_, o6_, nv);
      mul(o4_, o4_, o8_, nv);
      combine(t1_, {{kB9[9], &o8_}, {kB9[7], &o6_}, {kB9[5], &o4_}, {kB9[3], &o2_}}, kB9[1]);
      mul(om_, t1_, u_, nv);
      combine(v_, {{kB9[8], &o8_}, {kB9[6], &o6_}, {kB9[4], &o4_}, {kB9[2], &o2_}}, kB9[0]);
    } else {
      const double* b = kB13;
      mul(o2_, o2_, o4_, nv);
      mul(o4_, o2_, o6_, nv);
      combine(t1_, {{b[13], &o6_}, {b[11], &o4_}, {b[9], &o2_}}, 0.0);
      mul(o6_, t1_, t2_, nv);
      combine(t1_, {{1.0, &t2_}, {b[7], &o6_}, {b[5], &o4_}, {b[3], &o2_}}, b[1]);
      mul(om_, t1_, u_, nv);
      combine(t1_, {{b[12], &o6_}, {b[10], &o4_}, {b[8], &o2_}}, 0.0);
      mul(o6_, t1_, t2_, nv);
      combine(v_, {{1.0, &t2_}, {b[6], &o6_}, {b[4], &o4_}, {b[2], &o2_}}, b[0]);
    }
    // R = (V - U)^-1 (V + U), by back-substitution on the block form
    combine(d_, {{1.0, &v_}, {-1.0, &u_}}, 0.0);
    combine(n_, {{1.0, &v_}, {1.0, &u_}}, 0.0);
    r_.a = n_.a / d_.a;
    r_.b = (n_.b - d_.b * r_.a) / d_.a;
    lu_.compute(d_.x());
    n_.w() -= r_.a * d_.w();  // one solve for [X | W]
    n_.w().rightCols(nv) -= r_.b * d_.w().leftCols(nv);
    r_.xw.noalias() = lu_.solve(n_.xw);
    for (int i = 0; i < squarings; ++i) {
      mul(r_, r_, tmp_, nv);
      std::swap(r_, tmp_);
    }
    // undo the balancing: exp(Omega) = D exp(D^-1 Omega D) D^-1
    r_.xw = d_scale_.asDiagonal() * r_.xw;
    r_.x() = r_.x() * d_scale_.cwiseInverse().asDiagonal();
    r_.w().leftCols(nv) /= e1_;
    r_.w().rightCols(nv) /= e2_;
    return r_;
  }

 private:
  // om_ = D^-1 Omega D with D = diag(d (s), e1 I, e2 I), powers of 2 (exact): Parlett and
  // Reinsch's balancing of X (LAPACK gebal's), then e1 to bring W's first columns to X's
  // norm and e2 / e1 (the weight of N) to half of it. A stiff joint's position and velocity
  // differ in scale by its frequency; balanced, the Pade degree drops (UR5: 13 to 7).
  void balance(const Mat& x, const Mat& w) {
    const Eigen::Index s = x.rows(), nv = nv_;
    auto ox = om_.x();
    ox = x;
    d_scale_.setOnes(s);
    for (int sweep = 0; sweep < 3; ++sweep) {
      bool changed = false;
      for (Eigen::Index i = 0; i < s; ++i) {
        const double c = ox.col(i).cwiseAbs().sum() - std::abs(ox(i, i));
        const double r = ox.row(i).cwiseAbs().sum() - std::abs(ox(i, i));
        if (c == 0.0 || r == 0.0) continue;
        const double f = std::exp2(std::round(0.5 * std::log2(r / c)));
        if (f != 1.0 && c * f + r / f < 0.95 * (c + r)) {
          ox.col(i) *= f;
          ox.row(i) /= f;
          d_scale_(i) *= f;
          changed = true;
        }
      }
      if (!changed) break;
    }
    const double nx = std::max(ox.cwiseAbs().colwise().sum().maxCoeff(), kTheta3);
    auto ow = om_.w();
    ow = d_scale_.cwiseInverse().asDiagonal() * w;
    const double wy = ow.leftCols(nv).cwiseAbs().colwise().sum().maxCoeff();
    e1_ = wy > nx ? std::exp2(-std::ceil(std::log2(wy / nx))) : 1.0;
    e2_ = e1_ * std::exp2(std::floor(std::log2(0.5 * nx)));
    ow.leftCols(nv) *= e1_;
    ow.rightCols(nv) *= e2_;
    om_.a = 0.0;
    om_.b = e2_ / e1_;
  }

  const Eigen::Index nv_;
  Vec d_scale_;
  double e1_ = 1.0, e2_ = 1.0;
  Block om_, o2_, o4_, o6_, o8_, t1_, t2_, u_, v_, d_, n_, r_, tmp_;
  Eigen::PartialPivLU<Mat> lu_;
};

// A (s, s) and B (s, nv) at one linearisation point (pd_ilc.ilc.lifted._continuous).
// [A | B] (s, s + nv): A = [[0, I], [P, V]] and B = [[0], [Bb]], so that the bottom rows
// [P | V | Bb] enter the commutators as one GEMM operand.
struct Point {
  Mat ab;
};

class Linearizer {
 public:
  Linearizer(const RobotModel& model, const double* q, const double* dq, const double* ddq,
             const double* kp, const double* kd, const double* free)
      : dyn_(model),
        nv_(model.nv()),
        q_(q),
        dq_(dq),
        ddq_(ddq),
        free_(free),
        gains_(nv_, 2 * nv_),
        v_(nv_),
        acc_(nv_),
        rhs_(nv_, 3 * nv_) {
    gains_ << CMap(kp, nv_, nv_), CMap(kd, nv_, nv_);  // [Kp | Kd]
  }

  void at(long k, Point& p) {
    const Eigen::Index nv = nv_, s = 2 * nv;
    const Vec& config = dyn_.config(VMap(q_ + k * nv, nv));
    v_ = VMap(dq_ + k * nv, nv);
    acc_ = VMap(ddq_ + k * nv, nv);
    dyn_.rnea_derivatives(config, v_, acc_);
    rhs_.leftCols(nv) = dyn_.dtau_dq();
    rhs_.middleCols(nv, nv) = dyn_.dtau_dv();
    rhs_.rightCols(nv) = VMap(free_ + k * nv, nv).asDiagonal();
    if (!dyn_.mass().allFinite() || !rhs_.allFinite()) {
      throw std::runtime_error("the dynamics at grid sample " + std::to_string(k) +
                               " are not finite");
    }
    llt_.compute(dyn_.mass());
    if (llt_.info() != Eigen::Success) {
      throw std::runtime_error("the mass matrix at grid sample " + std::to_string(k) +
                               " is not positive definite");
    }
    sol_ = llt_.solve(rhs_);  // M^-1 [dRNEA/dq | dRNEA/dq' | F]
    const auto minv_f = sol_.rightCols(nv);
    p.ab.setZero(s, s + nv);
    p.ab.block(0, nv, nv, nv).setIdentity();
    auto pv = p.ab.block(nv, 0, nv, s);  // [P | V] = -M^-1 [dRNEA/dq | dRNEA/dq'] - M^-1 F K
    pv.noalias() = -minv_f * gains_;
    pv -= sol_.leftCols(s);
    p.ab.bottomRightCorner(nv, nv) = minv_f;
  }

 private:
  Dynamics dyn_;
  const Eigen::Index nv_;
  const double *q_, *dq_, *ddq_, *free_;
  Mat gains_;
  Vec v_, acc_;
  Mat rhs_, sol_;
  Eigen::LLT<Mat> llt_;
};

// The lift of intervals [lo, hi), last first (each interval reads A and B at both ends;
// the order does not change a bit of the result).
class IntervalLifter {
 public:
  IntervalLifter(const RobotModel& model, const double* t, const double* q, const double* dq,
                 const double* ddq, const double* kp, const double* kd, const double* free,
                 double* phi, double* gam0, double* gam1)
      : nv_(model.nv()),
        lin_(model, q, dq, ddq, kp, kd, free),
        expm_(nv_),
        x_(2 * nv_, 2 * nv_),
        w_(2 * nv_, 2 * nv_),
        t0_(nv_, 3 * nv_),
        t1_(nv_, 3 * nv_),
        t_(t),
        phi_(phi),
        gam0_(gam0),
        gam1_(gam1) {}

  void run(long lo, long hi) {
    lin_.at(hi, p1_);
    for (long k = hi - 1; k >= lo; --k) {
      lin_.at(k, p0_);
      interval(k, p0_, p1_);
      std::swap(p0_, p1_);  // A_k is the next interval's end
    }
  }

 private:
  // Phi, Gam0, Gam1 of interval k from A, B at its start (p0) and end (p1).
  void interval(long k, const Point& p0, const Point& p1) {
    const Eigen::Index nv = nv_, s = 2 * nv;
    const double h = t_[k + 1] - t_[k];
    // The commutators by nv x nv blocks:
    // [A1, A0] = [[P0 - P1, V0 - V1], [V1 P0 - V0 P1, P1 - P0 + V1 V0 - V0 V1]],
    // A1 B0 - A0 B1 = [[Bb0 - Bb1], [V1 Bb0 - V0 Bb1]]; t0_ = V1 [P0 | V0 | Bb0] and
    // t1_ = V0 [P1 | V1 | Bb1] hold the products.
    const auto a0 = p0.ab.leftCols(s), a1 = p1.ab.leftCols(s);
    const auto b0 = p0.ab.rightCols(nv), b1 = p1.ab.rightCols(nv);
    t0_.noalias() = p1.ab.block(nv, nv, nv, nv) * p0.ab.bottomRows(nv);
    t1_.noalias() = p0.ab.block(nv, nv, nv, nv) * p1.ab.bottomRows(nv);
    const double c = h * h / 12.0;
    x_ = (0.5 * h) * (a0 + a1);
    x_.topRows(nv) += c * (a0.bottomRows(nv) - a1.bottomRows(nv));
    x_.bottomRows(nv) += c * (t0_.leftCols(s) - t1_.leftCols(s));
    x_.bottomRightCorner(nv, nv) +=
        c * (a1.bottomLeftCorner(nv, nv) - a0.bottomLeftCorner(nv, nv));
    auto y = w_.leftCols(nv);
    y = (0.5 * h) * (b0 + b1);
    y.topRows(nv) += c * (b0.bottomRows(nv) - b1.bottomRows(nv));
    y.bottomRows(nv) += c * (t0_.rightCols(nv) - t1_.rightCols(nv));
    w_.rightCols(nv) = (h / 12.0) * (b1 - b0);
    const Block& r = expm_(x_, w_);
    MMap(phi_ + k * s * s, s, s) = r.x();
    MMap(gam0_ + k * s * nv, s, nv) = r.w().leftCols(nv) - r.w().rightCols(nv);
    MMap(gam1_ + k * s * nv, s, nv) = r.w().rightCols(nv);
  }

  const Eigen::Index nv_;
  Linearizer lin_;
  Exponential expm_;
  Point p0_, p1_;
  Mat x_, w_, t0_, t1_;
  const double* t_;
  double *phi_, *gam0_, *gam1_;
};

// Intervals per job of the lift's threads.
constexpr long kBlock = 64;

// The lift on worker threads, in jobs of kBlock intervals taken from the end of the grid
// (job j: intervals n - 1 - (j + 1) kBlock .. n - 2 - j kBlock), so that the Riccati
// recursion, which runs backwards in time, can follow them (wait). join() rethrows a
// worker's exception (a mass matrix that is not positive definite).
class Pipeline {
 public:
  Pipeline(const RobotModel& model, long n, const double* t, const double* q, const double* dq,
           const double* ddq, const double* kp, const double* kd, const double* free,
           double* phi, double* gam0, double* gam1, int threads)
      : intervals_(n - 1), jobs_((intervals_ + kBlock - 1) / kBlock), done_(jobs_, 0) {
    const long workers = std::max(1L, std::min<long>(threads, jobs_));
    for (long i = 0; i < workers; ++i) {
      try {
        start(model, t, q, dq, ddq, kp, kd, free, phi, gam0, gam1);
      } catch (const std::system_error&) {  // no thread to be had: go on with fewer
        if (pool_.empty()) throw;
        break;
      }
    }
  }

  ~Pipeline() {
    for (auto& th : pool_) {
      if (th.joinable()) th.join();
    }
  }

  // Block until interval k is written.
  void wait(long k) {
    const long j = (intervals_ - 1 - k) / kBlock;
    std::unique_lock<std::mutex> lock(mutex_);
    ready_.wait(lock, [&] { return done_[j] != 0 || failed_; });
    if (done_[j] == 0) {
      lock.unlock();
      join();  // rethrows the worker's exception
      throw std::runtime_error("the lift stopped before grid interval " + std::to_string(k));
    }
  }

  void join() {
    for (auto& th : pool_) {
      if (th.joinable()) th.join();
    }
    if (error_) {
      std::exception_ptr err = error_;
      error_ = nullptr;
      std::rethrow_exception(err);
    }
  }

 private:
  // One worker: it takes jobs until none is left or one of them failed.
  void start(const RobotModel& model, const double* t, const double* q, const double* dq,
             const double* ddq, const double* kp, const double* kd, const double* free,
             double* phi, double* gam0, double* gam1) {
    pool_.emplace_back([this, &model, t, q, dq, ddq, kp, kd, free, phi, gam0, gam1] {
      try {
        IntervalLifter lifter(model, t, q, dq, ddq, kp, kd, free, phi, gam0, gam1);
        for (long j = next_++; j < jobs_ && !failed_; j = next_++) {
          const long hi = intervals_ - j * kBlock;
          lifter.run(std::max(0L, hi - kBlock), hi);
          std::lock_guard<std::mutex> lock(mutex_);
          done_[j] = 1;
          ready_.notify_all();
        }
      } catch (...) {
        std::lock_guard<std::mutex> lock(mutex_);
        if (!error_) error_ = std::current_exception();
        failed_ = true;
        ready_.notify_all();
      }
    });
  }

  const long intervals_, jobs_;
  std::vector<char> done_;  // guarded by mutex_
  std::atomic<long> next_{0};
  std::atomic<bool> failed_{false};
  std::exception_ptr error_;
  std::mutex mutex_;
  std::condition_variable ready_;
  std::vector<std::thread> pool_;
};

}  // namespace

void lift(const RobotModel& model, long n, const double* t, const double* q, const double* dq,
          const double* ddq, const double* kp, const double* kd, const double* free,
          double* phi, double* gam0, double* gam1, int threads) {
  Pipeline(model, n, t, q, dq, ddq, kp, kd, free, phi, gam0, gam1, threads).join();
}

void lifted_apply(long n, long nv, long s, long m, const double* phi, const double* gam0,
                  const double* gam1, const double* u, double* out) {
  MMap(out, s, m).setZero();
  RowMat x = RowMat::Zero(s, m);
  for (long k = 0; k + 1 < n; ++k) {
    RowMat next = CMap(phi + k * s * s, s, s) * x;
    next.noalias() += CMap(gam0 + k * s * nv, s, nv) * CMap(u + k * nv * m, nv, m);
    next.noalias() += CMap(gam1 + k * s * nv, s, nv) * CMap(u + (k + 1) * nv * m, nv, m);
    x.swap(next);
    MMap(out + (k + 1) * s * m, s, m) = x;
  }
}

void lifted_adjoint(long n, long nv, long s, long m, const double* phi, const double* gam0,
                    const double* gam1, const double* w, double* out) {
  // Plain loops over the row-major blocks: Eigen's products with their transposes cost
  // several times the forward sweep's at these sizes (a few to a few tens of rows).
  std::fill(out, out + n * nv * m, 0.0);
  // lam = dJ/dx_k for k = n-1 .. 1
  std::vector<double> lam(w + (n - 1) * s * m, w + n * s * m), prev(s * m);
  // The sweep walks the blocks backwards, which the hardware prefetch does not follow
  // (measured: a fifth of the forward sweep's bandwidth): fetch a few steps ahead.
  constexpr long kAhead = 24, kLine = 8;  // steps ahead; doubles per cache line
  for (long k = n - 1; k >= 1; --k) {
    if (k - 1 - kAhead >= 0) {
      const long ahead = k - 1 - kAhead;
      for (long i = 0; i < s * s; i += kLine) __builtin_prefetch(phi + ahead * s * s + i);
      for (long i = 0; i < s * nv; i += kLine) {
        __builtin_prefetch(gam0 + ahead * s * nv + i);
        __builtin_prefetch(gam1 + ahead * s * nv + i);
      }
      for (long i = 0; i < s * m; i += kLine) __builtin_prefetch(w + ahead * s * m + i);
    }
    const double* g1 = gam1 + (k - 1) * s * nv;
    const double* g0 = gam0 + (k - 1) * s * nv;
    double* at = out + k * nv * m;
    double* before = out + (k - 1) * nv * m;
    for (long r = 0; r < s; ++r) {
      const double* lr = lam.data() + r * m;
      for (long j = 0; j < nv; ++j) {
        const double a1 = g1[r * nv + j], a0 = g0[r * nv + j];
        for (long c = 0; c < m; ++c) {
          at[j * m + c] += a1 * lr[c];
          before[j * m + c] += a0 * lr[c];
        }
      }
    }
    if (k > 1) {
      const double* wk = w + (k - 1) * s * m;
      const double* ph = phi + (k - 1) * s * s;
      std::copy(wk, wk + s * m, prev.begin());
      for (long r = 0; r < s; ++r) {
        const double* lr = lam.data() + r * m;
        for (long i = 0; i < s; ++i) {
          const double a = ph[r * s + i];  // phi[r, i] = (phi^T)[i, r]
          for (long c = 0; c < m; ++c) prev[i * m + c] += a * lr[c];
        }
      }
      lam.swap(prev);
    }
  }
}

namespace {

// The Riccati recursion of norm_optimal; wait(k) returns once interval k may be read.
template <typename Wait>
void riccati(long n, long nv, long s, const double* phi, const double* gam0, const double* gam1,
             const double* lin, const double* w, double* du, Wait&& wait) {
  const long m = s + nv;
  const Vec weight = VMap(w, m);
  // the feedback gains K_k (nv, m) and offsets k_k (nv) of every step, in one buffer each
  std::vector<double> gain_buf(static_cast<std::size_t>((n - 1) * nv * m));
  std::vector<double> offset_buf(static_cast<std::size_t>((n - 1) * nv));
  using MatMap = Eigen::Map<Mat>;
  using VecMap = Eigen::Map<Vec>;
  Mat p = weight.asDiagonal();
  Vec sv = VMap(lin + (n - 1) * m, m), svn(m);
  Mat g(s, m), pg(s, m), ph(m, nv), hph(nv, nv), ftph(m, nv), pnew(m, m);
  Vec htsv(nv);
  Eigen::PartialPivLU<Mat> lu(nv);
  for (long k = n - 2; k >= 0; --k) {
    wait(k);
    // F = [[Phi, Gam0], [0, 0]] = [G; 0], H = [Gam1; I]
    g.leftCols(s) = CMap(phi + k * s * s, s, s);
    g.rightCols(nv) = CMap(gam0 + k * s * nv, s, nv);
    const CMap g1(gam1 + k * s * nv, s, nv);
    MatMap gain(gain_buf.data() + k * nv * m, nv, m);
    VecMap offset(offset_buf.data() + k * nv, nv);
    ph.noalias() = p.leftCols(s) * g1;
    ph += p.rightCols(nv);
    hph.noalias() = g1.transpose() * ph.topRows(s);
    hph += ph.bottomRows(nv);
    ftph.noalias() = g.transpose() * ph.topRows(s);
    htsv.noalias() = g1.transpose() * sv.head(s);
    htsv += sv.tail(nv);
    lu.compute(hph);
    gain.noalias() = lu.solve(ftph.transpose());
    offset.noalias() = lu.solve(htsv);
    pg.noalias() = p.topLeftCorner(s, s) * g;
    pnew.noalias() = g.transpose() * pg;
    pnew.noalias() -= ftph * gain;
    pnew.diagonal() += weight;
    p = 0.5 * (pnew + pnew.transpose());
    svn = VMap(lin + k * m, m);
    svn.noalias() += g.transpose() * sv.head(s);
    svn.noalias() -= ftph * offset;
    sv.swap(svn);
  }
  MMap out(du, n, nv);
  out.row(0) = -(p.bottomRightCorner(nv, nv).partialPivLu().solve(sv.tail(nv))).transpose();
  Vec z = Vec::Zero(m), next(nv), x(s);
  z.tail(nv) = out.row(0).transpose();
  for (long k = 0; k + 1 < n; ++k) {
    next.noalias() = -(Eigen::Map<const Mat>(gain_buf.data() + k * nv * m, nv, m) * z);
    next -= Eigen::Map<const Vec>(offset_buf.data() + k * nv, nv);
    out.row(k + 1) = next.transpose();
    x.noalias() = CMap(phi + k * s * s, s, s) * z.head(s);
    x.noalias() += CMap(gam0 + k * s * nv, s, nv) * z.tail(nv);
    x.noalias() += CMap(gam1 + k * s * nv, s, nv) * next;
    z.head(s) = x;
    z.tail(nv) = next;
  }
}

}  // namespace

void norm_optimal(long n, long nv, long s, const double* phi, const double* gam0,
                  const double* gam1, const double* lin, const double* w, double* du) {
  riccati(n, nv, s, phi, gam0, gam1, lin, w, du, [](long) {});
}

void lift_norm_optimal(const RobotModel& model, long n, const double* t, const double* q,
                       const double* dq, const double* ddq, const double* kp, const double* kd,
                       const double* free, const double* lin, const double* w, double* phi,
                       double* gam0, double* gam1, double* du, int threads) {
  Pipeline pipeline(model, n, t, q, dq, ddq, kp, kd, free, phi, gam0, gam1, threads);
  riccati(n, model.nv(), 2 * model.nv(), phi, gam0, gam1, lin, w, du,
          [&](long k) { pipeline.wait(k); });
  pipeline.join();
}

}  // namespace pd_ilc
