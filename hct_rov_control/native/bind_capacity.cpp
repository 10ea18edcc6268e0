// Python bindings: the static capacity (capacity.hpp).
#include <thread>

#include "bindings.hpp"
#include "capacity.hpp"

namespace py = pybind11;

namespace hct_rov {
namespace {

/// The core and the work arrays of its last prepared pose (what margin and limits read).
struct CapacityEvaluator {
  CapacityCore core;
  CapacityScratch scratch;
};

using RowMatrixXd = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

void check_case(const CapacityCore& core, int k) {
  if (k < 0 || k >= core.cases())
    throw std::invalid_argument("case: expected 0.." + std::to_string(core.cases() - 1) +
                                ", got " + std::to_string(k));
}

/// (hi (K, N), lo (K, N), full_rank (K, N)) over positions (N, 3) at one rotation, the
/// positions split over `threads` threads without the GIL.
py::tuple grid(const CapacityEvaluator& self, const Geometry& g, const Eigen::Matrix3d& R,
               const RowMatrixX3d& positions, const Vector6d& w0, const Vector6d& d,
               const Vector6d& r, int threads) {
  const Eigen::Index N = positions.rows();
  const int K = self.core.cases();
  RowMatrixXd hi(K, N), lo(K, N);
  Eigen::Matrix<bool, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> full(K, N);
  threads = std::max(1, std::min<int>(threads, static_cast<int>(std::max<Eigen::Index>(N, 1))));
  {
    py::gil_scoped_release release;
    std::vector<std::thread> pool;
    std::vector<std::exception_ptr> errors(threads);
    for (int t = 0; t < threads; ++t) {
      pool.emplace_back([&, t] {
        try {
          CapacityScratch s;
          for (Eigen::Index i = t; i < N; i += threads) {
            self.core.prepare(g, positions.row(i).transpose(), R, w0, d, r, s);
            for (int k = 0; k < K; ++k) {
              const CaseCapacity c = self.core.payload(k, s);
              hi(k, i) = c.hi;
              lo(k, i) = c.lo;
              full(k, i) = c.full_rank;
            }
          }
        } catch (...) {
          errors[t] = std::current_exception();
        }
      });
    }
    for (auto& th : pool) th.join();
    for (auto& e : errors)
      if (e) std::rethrow_exception(e);
  }
  return py::make_tuple(py::cast(hi), py::cast(lo), py::cast(full));
}

}  // namespace

void bind_capacity(py::module_& mod) {
  py::class_<CapacityEvaluator>(mod, "CapacityCore")
      .def(py::init([](Eigen::VectorXd x_min, Eigen::VectorXd x_max,
                       std::vector<std::vector<int>> removed) {
             return CapacityEvaluator{CapacityCore(std::move(x_min), std::move(x_max),
                                                   std::move(removed)),
                                      CapacityScratch{}};
           }),
           py::arg("x_min"), py::arg("x_max"), py::arg("removed"),
           "Bounds x_min, x_max (m + p) [N] of every actuator, and per fault case the columns "
           "it loses.")
      .def_property_readonly("cases", [](const CapacityEvaluator& e) { return e.core.cases(); })
      .def_property_readonly("subsets", [](const CapacityEvaluator& e) { return e.core.subsets(); })
      .def(
          "evaluate",
          [](CapacityEvaluator& self, const Geometry& g, InVector3 p, InMatrix3 R, InVector6 w0,
             InVector6 d, InVector6 r) {
            self.core.prepare(g, p, R, w0, d, r, self.scratch);
            const int K = self.core.cases();
            Eigen::VectorXd hi(K), lo(K);
            Eigen::VectorXi hi_facet(K), lo_facet(K);
            py::list full;
            for (int k = 0; k < K; ++k) {
              const CaseCapacity c = self.core.payload(k, self.scratch);
              hi(k) = c.hi, lo(k) = c.lo, hi_facet(k) = c.hi_facet, lo_facet(k) = c.lo_facet;
              full.append(c.full_rank);
            }
            return py::make_tuple(as_array(hi), as_array(lo), as_array(hi_facet),
                                  as_array(lo_facet), full);
          },
          py::arg("geometry"), py::arg("p"), py::arg("R"), py::arg("w0"), py::arg("d"),
          py::arg("r"),
          "Prepare the pose (position p [m], rotation R) and return, per case, the payload "
          "interval [lo, hi] of w0 + m d in the set shrunk by the box of half widths r: (hi, "
          "lo, hi_facet, lo_facet, full_rank).")
      .def(
          "margin",
          [](const CapacityEvaluator& self, int k, InVector6 w) {
            check_case(self.core, k);
            return self.core.margin(k, w, self.scratch);
          },
          py::arg("case"), py::arg("w"),
          "(margin [N, N m], facet) of wrench w in case k at the prepared pose.")
      .def(
          "limits",
          [](const CapacityEvaluator& self, int k, int facet) {
            check_case(self.core, k);
            return as_array(self.core.limits(k, facet, self.scratch));
          },
          py::arg("case"), py::arg("facet"),
          "Per actuator, +1 at x_max, -1 at x_min, 0 free on a facet at the prepared pose.")
      .def("grid", &grid, py::arg("geometry"), py::arg("R"), py::arg("positions"),
           py::arg("w0"), py::arg("d"), py::arg("r"), py::arg("threads"),
           "(hi, lo, full_rank), each (cases, N), over positions (N, 3) at rotation R.");
}

}  // namespace hct_rov
