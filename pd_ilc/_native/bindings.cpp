// The pybind11 bindings of pd-ilc's C++ kernel, the module pd_ilc.sim._kernel: the Kernel
// (a robot model rebuilt once from the arrays Python sends, pd_ilc.sim.kernel.model_arrays)
// with Kernel.run (one trial: trial.hpp), Kernel.run_sampled (one trial under the arm's
// sampled controller: sampled.hpp) and the lifted model (lifted.hpp: Kernel.lift,
// Kernel.lift_norm_optimal, lifted_apply, lifted_adjoint, norm_optimal). Here the arrays
// and dicts from Python are checked and handed over as pointers, the GIL is released while
// C++ runs, and the forcing at RODAS3's sub-grid midpoints is asked from Python.
//
// It is the only file that includes pybind11, dynamics.cpp the only one that includes
// Pinocchio, so that no compile holds both (each stays under 1 GB). Load the module after
// `import pinocchio`: the Python package has already loaded libpinocchio_default.so, which
// the module needs by soname.
//
// The RODAS3 coefficients and the sane range (past which the closed loop has run away) are
// defined once, in Python (pd_ilc/sim/integrators.py: RODAS3; pd_ilc/sim/divergence.py:
// SANE_RANGE), and arrive with every run as dicts; they are not copied here.

#include "dynamics.hpp"
#include "lifted.hpp"
#include "lifted_sampled.hpp"
#include "sampled.hpp"
#include "trial.hpp"

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

namespace py = pybind11;

namespace {

using pd_ilc::Point;
using pd_ilc::RobotModel;
using pd_ilc::Vec;
using CArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

// The value of `name` in a dict given by Python; a ValueError naming it if it is missing.
double entry(const py::dict& d, const char* name, const char* what) {
  if (!d.contains(name)) {
    throw py::value_error(std::string(what) + " has no entry '" + name + "'");
  }
  return d[name].cast<double>();
}

void check_size(const py::dict& d, std::size_t n, const char* what) {
  if (d.size() != n) {
    throw py::value_error(std::string(what) + " must have " + std::to_string(n) +
                          " entries, got " + std::to_string(d.size()));
  }
}

// The RODAS3 tableau (pd_ilc.sim.integrators.Rodas3Tableau as a dict).
pd_ilc::Rodas3Tableau rodas3_tableau_of(const py::dict& d) {
  const char* what = "the RODAS3 tableau";
  check_size(d, 10, what);
  return {entry(d, "gamma", what), entry(d, "a31", what), entry(d, "c21", what),
          entry(d, "c31", what),   entry(d, "c32", what), entry(d, "c41", what),
          entry(d, "c42", what),   entry(d, "c43", what), entry(d, "gamma1", what),
          entry(d, "gamma2", what)};
}

// The sane range (pd_ilc.sim.divergence.SaneRange as a dict).
pd_ilc::SaneRange sane_range_of(const py::dict& d) {
  const char* what = "the sane range";
  check_size(d, 2, what);
  return {entry(d, "max_velocity", what), entry(d, "max_error", what)};
}

// The data of a (r, c) array, a ValueError naming it if it has another shape.
const double* rows(const CArray& a, py::ssize_t r, py::ssize_t c, const char* name) {
  if (a.ndim() != 2 || a.shape(0) != r || a.shape(1) != c) {
    throw py::value_error(std::string(name) + " has the wrong shape");
  }
  return a.data();
}

// The forcing at RODAS3's sub-grid midpoints, from Python (pd_ilc.sim.kernel.run_native:
// midpoints, midpoint). The midpoints of the first kTableDepths halving depths come from
// tables asked per block of kBlock grid intervals, at the first halving to that depth in the
// block (2**(d-1) points per grid interval at depth d); deeper midpoints are rare and asked
// point by point. The only times a trial takes the GIL.
class PythonMidpoints final : public pd_ilc::Midpoints {
 public:
  PythonMidpoints(Eigen::Index steps, Eigen::Index nv, py::object midpoint, py::object midpoints)
      : steps_(steps), n_(nv), midpoint_(std::move(midpoint)), midpoints_(std::move(midpoints)) {
    for (auto& tables : tables_) tables.resize((steps_ - 2) / kBlock + 1);
  }

  Point at(double time, Eigen::Index k, double fraction, int depth) override {
    if (depth <= kTableDepths) {
      // From the table of this depth's midpoints in k's block, asked at first use.
      Table& table = tables_[depth - 1][k / kBlock];
      const Eigen::Index m = Eigen::Index(1) << (depth - 1);
      const Eigen::Index start = (k / kBlock) * kBlock;
      if (!table.asked) {
        table.asked = true;
        const Eigen::Index stop = std::min(start + kBlock, steps_ - 1);
        py::gil_scoped_acquire gil;
        py::object parts = midpoints_(depth, start, stop);
        if (!parts.is_none()) {
          py::tuple tuple = parts;
          for (int i = 0; i < 4; ++i) {
            table.part.push_back(py::cast<CArray>(tuple[i]));
            if (table.part[i].size() != (stop - start) * m * n_) {
              throw py::value_error("the midpoint table has the wrong size");
            }
          }
          table.ok = true;
        }
      }
      if (table.ok) {
        // fraction = (2 j + 1) / 2**depth exactly, for sub-interval j.
        const auto j = static_cast<Eigen::Index>(std::floor(fraction * double(m)));
        const Eigen::Index offset = ((k - start) * m + j) * n_;
        auto row = [&](int i) {
          return Vec(Eigen::Map<const Vec>(table.part[i].data() + offset, n_));
        };
        return Point{row(0), row(1), row(2), row(3)};
      }
    }
    py::gil_scoped_acquire gil;
    py::tuple p = midpoint_(time, k, fraction);
    auto vec = [this](const py::handle& h) {
      const CArray a = py::cast<CArray>(h);
      if (a.size() != n_) throw py::value_error("the midpoint forcing has the wrong size");
      return Vec(Eigen::Map<const Vec>(a.data(), n_));
    };
    return Point{vec(p[0]), vec(p[1]), vec(p[2]), vec(p[3])};
  }

 private:
  static constexpr int kTableDepths = 6;
  static constexpr Eigen::Index kBlock = 64;

  const Eigen::Index steps_, n_;
  py::object midpoint_, midpoints_;
  struct Table {
    bool asked = false, ok = false;
    // c, dc, ta, dta: (intervals in the block, 2**(depth-1), nv); empty until asked (an
    // empty vector holds no Python object, so the tables cost nothing where no halving is)
    std::vector<CArray> part;
  };
  std::vector<Table> tables_[kTableDepths];  // per depth, per block of kBlock intervals
};

using LongArray = py::array_t<long, py::array::c_style | py::array::forcecast>;

// The model's arrays (pd_ilc::ModelArrays: their layout) after checking their sizes; the
// pointers are valid while the arrays are.
pd_ilc::ModelArrays model_arrays(const LongArray& types, const LongArray& parents,
                                 const CArray& axes, const CArray& placements,
                                 const CArray& inertias, const CArray& gravity,
                                 const CArray& armature, const CArray& viscous,
                                 const CArray& coulomb, double velocity_scale) {
  const py::ssize_t n = types.size();
  if (parents.size() != n || axes.size() != 3 * n || placements.size() != 12 * n ||
      inertias.size() != 13 * n || gravity.size() != 6 || viscous.size() != coulomb.size()) {
    throw py::value_error("model arrays of inconsistent sizes");
  }
  return {static_cast<long>(n),
          types.data(),
          parents.data(),
          axes.data(),
          placements.data(),
          inertias.data(),
          gravity.data(),
          armature.data(),
          static_cast<long>(armature.size()),
          viscous.data(),
          coulomb.data(),
          static_cast<long>(viscous.size()),
          velocity_scale};
}

// A robot model rebuilt once from its arrays (with its joint friction, if any); runs trials.
class Kernel {
 public:
  Kernel(const LongArray& types, const LongArray& parents, const CArray& axes,
         const CArray& placements, const CArray& inertias, const CArray& gravity,
         const CArray& armature, const CArray& viscous, const CArray& coulomb,
         double velocity_scale)
      : model_(model_arrays(types, parents, axes, placements, inertias, gravity, armature,
                            viscous, coulomb, velocity_scale)) {}

  int nq() const { return model_.nq(); }
  int nv() const { return model_.nv(); }
  bool has_friction() const { return model_.has_friction(); }

  void check_lift(const CArray& t, const CArray& q, const CArray& dq, const CArray& ddq,
                  const CArray& kp, const CArray& kd, const CArray& free) const {
    const py::ssize_t n = t.size(), nv = model_.nv();
    if (t.ndim() != 1 || n < 2) throw py::value_error("t must be 1-D with >= 2 times");
    for (const CArray* a : {&q, &dq, &ddq, &free}) {
      if (a->size() != n * nv) throw py::value_error("q, dq, ddq and free must be (n, nv)");
    }
    if (kp.size() != nv * nv || kd.size() != nv * nv) {
      throw py::value_error("kp and kd must be (nv, nv)");
    }
  }

  // The lifted model (pd_ilc.ilc.lifted.lift): (phi, gam0, gam1) of every grid interval.
  py::tuple lift(const CArray& t, const CArray& q, const CArray& dq, const CArray& ddq,
                 const CArray& kp, const CArray& kd, const CArray& free, int threads) const {
    const py::ssize_t n = t.size(), nv = model_.nv(), s = 2 * nv;
    check_lift(t, q, dq, ddq, kp, kd, free);
    CArray phi({n - 1, s, s}), gam0({n - 1, s, nv}), gam1({n - 1, s, nv});
    double *p = phi.mutable_data(), *g0 = gam0.mutable_data(), *g1 = gam1.mutable_data();
    {
      py::gil_scoped_release release;
      pd_ilc::lift(model_, static_cast<long>(n), t.data(), q.data(), dq.data(), ddq.data(),
                   kp.data(), kd.data(), free.data(), p, g0, g1, threads);
    }
    return py::make_tuple(phi, gam0, gam1);
  }

  // lift, then norm_optimal on it, pipelined (lifted.hpp): (phi, gam0, gam1, du).
  py::tuple lift_norm_optimal(const CArray& t, const CArray& q, const CArray& dq,
                              const CArray& ddq, const CArray& kp, const CArray& kd,
                              const CArray& free, const CArray& lin, const CArray& w,
                              int threads) const {
    const py::ssize_t n = t.size(), nv = model_.nv(), s = 2 * nv;
    check_lift(t, q, dq, ddq, kp, kd, free);
    if (lin.size() != n * 3 * nv || w.size() != 3 * nv) {
      throw py::value_error("lin must be (n, 3 nv) and w (3 nv,)");
    }
    CArray phi({n - 1, s, s}), gam0({n - 1, s, nv}), gam1({n - 1, s, nv}), du({n, nv});
    double *p = phi.mutable_data(), *g0 = gam0.mutable_data(), *g1 = gam1.mutable_data();
    double* d = du.mutable_data();
    {
      py::gil_scoped_release release;
      pd_ilc::lift_norm_optimal(model_, static_cast<long>(n), t.data(), q.data(), dq.data(),
                                ddq.data(), kp.data(), kd.data(), free.data(), lin.data(),
                                w.data(), p, g0, g1, d, threads);
    }
    return py::make_tuple(phi, gam0, gam1, du);
  }

  // The lifted model of the sampled loop (pd_ilc.ilc._lifted_sampled): (phi, gam0, gam1),
  // state size (3 + delay) nv; acc0, acc1 (n - 1, nv), free_ticks (n_ticks, nv).
  py::tuple lift_sampled(const CArray& t, const CArray& q, const CArray& dq, const CArray& acc0,
                         const CArray& acc1, const CArray& kp, const CArray& kd,
                         const CArray& free_ticks, long period, long delay,
                         int threads) const {
    const py::ssize_t n = t.size(), nv = model_.nv(), nz = (3 + delay) * nv;
    if (t.ndim() != 1 || n < 2) throw py::value_error("t must be 1-D with >= 2 times");
    if (period < 1 || delay < 0) throw py::value_error("period must be >= 1, delay >= 0");
    if (q.size() != n * nv || dq.size() != n * nv) throw py::value_error("q, dq must be (n, nv)");
    if (acc0.size() != (n - 1) * nv || acc1.size() != (n - 1) * nv) {
      throw py::value_error("acc0 and acc1 must be (n - 1, nv)");
    }
    if (kp.size() != nv * nv || kd.size() != nv * nv) {
      throw py::value_error("kp and kd must be (nv, nv)");
    }
    if (free_ticks.size() != ((n + period - 1) / period) * nv) {
      throw py::value_error("free_ticks must be (n_ticks, nv)");
    }
    CArray phi({n - 1, nz, nz}), gam0({n - 1, nz, nv}), gam1({n - 1, nz, nv});
    double *p = phi.mutable_data(), *g0 = gam0.mutable_data(), *g1 = gam1.mutable_data();
    {
      py::gil_scoped_release release;
      pd_ilc::lift_sampled(model_, static_cast<long>(n), t.data(), q.data(), dq.data(),
                           acc0.data(), acc1.data(), kp.data(), kd.data(), free_ticks.data(),
                           period, delay, p, g0, g1, threads);
    }
    return py::make_tuple(phi, gam0, gam1);
  }

  // One trial under the arm's sampled controller (period grid steps per tick, delay
  // ticks; ta_nodes (n - 1, kTaNodes, nv), or empty without a disturbance: sampled.hpp):
  // (states, torque, status, steps, max_ratio, fail_index, fail_t0, fail_h).
  py::tuple run_sampled(const CArray& grid, const CArray& c, const CArray& ta,
                        const CArray& ta_nodes, const CArray& qd, const CArray& k,
                        const CArray& limit, const CArray& y0, double rtol, double atol,
                        int max_halvings, long period, long delay,
                        const py::dict& sane_range) const {
    const py::ssize_t n = grid.size(), nv = model_.nv();
    if (grid.ndim() != 1 || n < 2) throw py::value_error("grid must be 1-D with >= 2 times");
    if (period < 1) throw py::value_error("period must be >= 1 grid steps");
    if (delay < 0) throw py::value_error("delay must be >= 0 ticks");
    const pd_ilc::TrialSettings settings{rtol,         atol, max_halvings, 1, pd_ilc::kDopri5,
                                         {},           sane_range_of(sane_range)};
    // The sampled loop reads c, Ta, qd (the sane range) and the gains only.
    pd_ilc::TrialInputs inputs{n,
                               grid.data(),
                               rows(c, n, nv, "c"),
                               rows(ta, n, nv, "ta"),
                               nullptr,
                               nullptr,
                               nullptr,
                               nullptr,
                               rows(qd, n, nv, "qd"),
                               rows(k, nv, 2 * nv, "k"),
                               nullptr,
                               y0.data()};
    if (y0.size() != 2 * nv) throw py::value_error("y0 has the wrong size");
    if (limit.size() > 0) {
      if (limit.size() != nv) throw py::value_error("limit has the wrong size");
      inputs.limit = limit.data();
    }
    const double* nodes = nullptr;
    if (ta_nodes.size() > 0) {
      if (ta_nodes.size() != (n - 1) * pd_ilc::kTaNodes * nv) {
        throw py::value_error("ta_nodes has the wrong size");
      }
      nodes = ta_nodes.data();
    }
    CArray states({n, 2 * nv}), torque({n, nv});
    double* out = states.mutable_data();
    double* applied = torque.mutable_data();
    pd_ilc::TrialOutcome outcome;
    {
      py::gil_scoped_release release;
      outcome = pd_ilc::run_sampled_trial(model_, inputs, settings, {period, delay}, nodes, out,
                                          applied);
    }
    return py::make_tuple(states, torque, outcome.status, outcome.n_steps_taken,
                          outcome.max_ratio, outcome.fail_index, outcome.fail_t0,
                          outcome.fail_h);
  }

  py::tuple run(const CArray& grid, const CArray& c, const CArray& ta, const CArray& dta,
                const CArray& dc0, const CArray& dcs, const CArray& g, const CArray& qd,
                const CArray& k, const CArray& limit, const CArray& y0, double rtol,
                double atol, int max_halvings, int max_stride, int method,
                const py::dict& tableau, const py::dict& sane_range, py::object midpoint,
                py::object midpoints) const {
    const py::ssize_t n = grid.size(), nv = model_.nv();
    if (grid.ndim() != 1 || n < 2) throw py::value_error("grid must be 1-D with >= 2 times");
    if (method != pd_ilc::kRodas3 && method != pd_ilc::kDopri5 && method != pd_ilc::kRodas4P2 &&
        method != pd_ilc::kBdf) {
      throw py::value_error("unknown method");
    }
    const pd_ilc::TrialSettings settings{rtol,
                                         atol,
                                         max_halvings,
                                         max_stride,
                                         static_cast<pd_ilc::Method>(method),
                                         rodas3_tableau_of(tableau),
                                         sane_range_of(sane_range)};
    pd_ilc::TrialInputs inputs{n,
                               grid.data(),
                               rows(c, n, nv, "c"),
                               rows(ta, n, nv, "ta"),
                               rows(dta, n, nv, "dta"),
                               rows(dc0, n - 1, nv, "dc0"),
                               rows(dcs, n, nv, "dcs"),
                               rows(g, n, nv, "g"),
                               rows(qd, n, nv, "qd"),
                               rows(k, nv, 2 * nv, "k"),
                               nullptr,
                               y0.data()};
    if (y0.size() != 2 * nv) throw py::value_error("y0 has the wrong size");
    if (limit.size() > 0) {
      if (limit.size() != nv) throw py::value_error("limit has the wrong size");
      inputs.limit = limit.data();
    }
    PythonMidpoints asked(n, nv, std::move(midpoint), std::move(midpoints));
    CArray states({n, 2 * nv});
    double* out = states.mutable_data();
    pd_ilc::TrialOutcome outcome;
    {
      py::gil_scoped_release release;
      outcome = pd_ilc::run_trial(model_, inputs, settings, asked, out);
    }
    return py::make_tuple(states, outcome.status, outcome.n_steps_taken, outcome.max_ratio,
                          outcome.fail_index, outcome.fail_t0, outcome.fail_h);
  }

 private:
  const RobotModel model_;  // read-only: shared by the trials that run concurrently
};

// The sizes (n, nv, s) of a lifted model's arrays (state size s >= 2 nv), checked against
// each other.
std::tuple<long, long, long> lifted_sizes(const CArray& phi, const CArray& gam0,
                                          const CArray& gam1) {
  if (phi.ndim() != 3 || gam0.ndim() != 3 || gam1.ndim() != 3 || phi.shape(1) != phi.shape(2)) {
    throw py::value_error("phi must be (n - 1, s, s), gam0 and gam1 (n - 1, s, nv)");
  }
  const long n = static_cast<long>(phi.shape(0)) + 1, s = static_cast<long>(phi.shape(1));
  const long nv = static_cast<long>(gam0.shape(2));
  if (s < 2 * nv) throw py::value_error("the state size s must be >= 2 nv");
  for (const CArray* g : {&gam0, &gam1}) {
    if (g->shape(0) != n - 1 || g->shape(1) != s || g->shape(2) != nv) {
      throw py::value_error("gam0 and gam1 must be (n - 1, s, nv)");
    }
  }
  return {n, nv, s};
}

// G v (LiftedModel.apply): u (n, nv, m) -> (n, s, m), the whole state.
CArray lifted_apply(const CArray& phi, const CArray& gam0, const CArray& gam1, const CArray& u) {
  const auto [n, nv, s] = lifted_sizes(phi, gam0, gam1);
  if (u.ndim() != 3 || u.shape(0) != n || u.shape(1) != nv) {
    throw py::value_error("u must be (n, nv, m)");
  }
  const long m = static_cast<long>(u.shape(2));
  CArray out({static_cast<py::ssize_t>(n), static_cast<py::ssize_t>(s),
              static_cast<py::ssize_t>(m)});
  double* o = out.mutable_data();
  {
    py::gil_scoped_release release;
    pd_ilc::lifted_apply(n, nv, s, m, phi.data(), gam0.data(), gam1.data(), u.data(), o);
  }
  return out;
}

// G^T w (LiftedModel.adjoint): w (n, s, m) -> (n, nv, m).
CArray lifted_adjoint(const CArray& phi, const CArray& gam0, const CArray& gam1,
                      const CArray& w) {
  const auto [n, nv, s] = lifted_sizes(phi, gam0, gam1);
  if (w.ndim() != 3 || w.shape(0) != n || w.shape(1) != s) {
    throw py::value_error("w must be (n, s, m)");
  }
  const long m = static_cast<long>(w.shape(2));
  CArray out({static_cast<py::ssize_t>(n), static_cast<py::ssize_t>(nv),
              static_cast<py::ssize_t>(m)});
  double* o = out.mutable_data();
  {
    py::gil_scoped_release release;
    pd_ilc::lifted_adjoint(n, nv, s, m, phi.data(), gam0.data(), gam1.data(), w.data(), o);
  }
  return out;
}

// The norm-optimal step's Riccati recursion (norm_optimal_step): lin (n, 3 nv), w (3 nv).
CArray norm_optimal(const CArray& phi, const CArray& gam0, const CArray& gam1, const CArray& lin,
                    const CArray& w) {
  const auto [n, nv, s] = lifted_sizes(phi, gam0, gam1);
  if (lin.size() != n * (s + nv) || w.size() != s + nv) {
    throw py::value_error("lin must be (n, s + nv) and w (s + nv,)");
  }
  CArray du({static_cast<py::ssize_t>(n), static_cast<py::ssize_t>(nv)});
  double* d = du.mutable_data();
  {
    py::gil_scoped_release release;
    pd_ilc::norm_optimal(n, nv, s, phi.data(), gam0.data(), gam1.data(), lin.data(), w.data(),
                         d);
  }
  return du;
}

}  // namespace

PYBIND11_MODULE(_kernel, m) {
  m.doc() =
      "The RODAS3, Rodas4P2, Dopri5 and BDF step loops of one pd-ilc trial, its sampled loop "
      "and its lifted model, on Pinocchio's C++ API (internal).";
  py::class_<Kernel>(m, "Kernel")
      .def(py::init<const LongArray&, const LongArray&, const CArray&, const CArray&,
                    const CArray&, const CArray&, const CArray&, const CArray&, const CArray&,
                    double>(),
           py::arg("types"), py::arg("parents"), py::arg("axes"), py::arg("placements"),
           py::arg("inertias"), py::arg("gravity"), py::arg("armature"), py::arg("viscous"),
           py::arg("coulomb"), py::arg("velocity_scale"))
      .def_property_readonly("nq", &Kernel::nq)
      .def_property_readonly("nv", &Kernel::nv)
      .def_property_readonly("has_friction", &Kernel::has_friction)
      .def("run", &Kernel::run, py::arg("grid"), py::arg("c"), py::arg("ta"), py::arg("dta"),
           py::arg("dc0"), py::arg("dcs"), py::arg("g"), py::arg("qd"), py::arg("k"),
           py::arg("limit"), py::arg("y0"), py::arg("rtol"), py::arg("atol"),
           py::arg("max_halvings"), py::arg("max_stride"), py::arg("method"),
           py::arg("tableau"), py::arg("sane_range"), py::arg("midpoint"), py::arg("midpoints"))
      .def("run_sampled", &Kernel::run_sampled, py::arg("grid"), py::arg("c"), py::arg("ta"),
           py::arg("ta_nodes"), py::arg("qd"), py::arg("k"), py::arg("limit"), py::arg("y0"),
           py::arg("rtol"), py::arg("atol"), py::arg("max_halvings"), py::arg("period"),
           py::arg("delay"), py::arg("sane_range"))
      .def("lift", &Kernel::lift, py::arg("t"), py::arg("q"), py::arg("dq"), py::arg("ddq"),
           py::arg("kp"), py::arg("kd"), py::arg("free"), py::arg("threads"))
      .def("lift_sampled", &Kernel::lift_sampled, py::arg("t"), py::arg("q"), py::arg("dq"),
           py::arg("acc0"), py::arg("acc1"), py::arg("kp"), py::arg("kd"), py::arg("free_ticks"),
           py::arg("period"), py::arg("delay"), py::arg("threads"))
      .def("lift_norm_optimal", &Kernel::lift_norm_optimal, py::arg("t"), py::arg("q"),
           py::arg("dq"), py::arg("ddq"), py::arg("kp"), py::arg("kd"), py::arg("free"),
           py::arg("lin"), py::arg("w"), py::arg("threads"));
  m.def("lifted_apply", &lifted_apply, py::arg("phi"), py::arg("gam0"), py::arg("gam1"),
        py::arg("u"));
  m.def("lifted_adjoint", &lifted_adjoint, py::arg("phi"), py::arg("gam0"), py::arg("gam1"),
        py::arg("w"));
  m.def("norm_optimal", &norm_optimal, py::arg("phi"), py::arg("gam0"), py::arg("gam1"),
        py::arg("lin"), py::arg("w"));
  // The Pinocchio the module was compiled against; pd_ilc.sim.native refuses to use the
  // module with another one (the libraries are shared with the Python package at run time).
  m.attr("PINOCCHIO_VERSION") = pd_ilc::pinocchio_version();
  m.attr("STATUS_OK") = static_cast<int>(pd_ilc::kOk);
  m.attr("STATUS_CONTROL") = static_cast<int>(pd_ilc::kControl);
  m.attr("STATUS_INTEGRATOR") = static_cast<int>(pd_ilc::kIntegrator);
  m.attr("METHOD_RODAS3") = static_cast<int>(pd_ilc::kRodas3);
  m.attr("METHOD_DOPRI5") = static_cast<int>(pd_ilc::kDopri5);
  m.attr("METHOD_RODAS4P2") = static_cast<int>(pd_ilc::kRodas4P2);
  m.attr("METHOD_BDF") = static_cast<int>(pd_ilc::kBdf);
  // The fractions of a grid interval at which run_sampled takes Ta (ta_nodes).
  m.attr("SAMPLED_TA_NODES") = py::make_tuple(pd_ilc::dopri5::kC[1], pd_ilc::dopri5::kC[2],
                                              pd_ilc::dopri5::kC[3], pd_ilc::dopri5::kC[4]);
}
