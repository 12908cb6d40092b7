// Geometry: polar segments, SE(2), angle helpers. Scalars are float64 in Python.
#include <pybind11/eigen.h>

#include "bevstruct/geometry/geometry.hpp"
#include "common.hpp"

namespace py = pybind11;
using namespace bevstruct;

void define_geometry(py::module_& m) {
  m.def("wrap_to_pi", &wrap_to_pi<double>, py::arg("angle_rad"), "Wrap an angle to (-pi, pi].");
  m.def("line_angle_diff", py::overload_cast<double, double>(&line_angle_diff<double>), py::arg("a_rad"),
        py::arg("b_rad"), "Unsigned difference of two undirected line orientations, in [0, pi/2].");

  py::class_<SE2d>(m, "SE2", "Planar pose (x, y, yaw); p_map = T_map_sensor * p_sensor.")
      .def(py::init<double, double, double>(), py::arg("x_m") = 0.0, py::arg("y_m") = 0.0, py::arg("yaw_rad") = 0.0)
      .def_readonly("x_m", &SE2d::x_m)
      .def_readonly("y_m", &SE2d::y_m)
      .def_readonly("yaw_rad", &SE2d::yaw_rad)
      .def("inverse", &SE2d::inverse)
      .def("__mul__", [](const SE2d& a, const SE2d& b) { return a * b; })
      .def("apply",
           [](const SE2d& T, py::handle pts) {
             auto a = py_detail::float_matrix<double>(pts, "points", 2, 2);
             std::vector<Vec2d> out;
             out.reserve(a.shape(0));
             for (const auto& p : py_detail::as_points<double, 2>(a)) out.push_back(T * p);
             return py_detail::to_array<double, 2>(out);
           },
           py::arg("points"), "Transform an (N, 2) array of points (one float64 copy in, one out).")
      .def("__repr__", [](const SE2d& T) {
        return "SE2(x_m=" + std::to_string(T.x_m) + ", y_m=" + std::to_string(T.y_m) +
               ", yaw_rad=" + std::to_string(T.yaw_rad) + ")";
      });

  py::class_<PolarSegmentd>(m, "PolarSegment",
                            "Polar segment (rho, alpha, d1, d2): rho >= 0, alpha in (-pi, pi] is the normal angle, "
                            "endpoints are rho*n + d*t with t = (-sin a, cos a), d1 <= d2.")
      .def(py::init([](double rho, double alpha, double d1, double d2) {
             check_finite(rho, "rho");
             check_finite(alpha, "alpha");
             check_finite(d1, "d1");
             check_finite(d2, "d2");
             return PolarSegmentd::canonical(alpha, rho, d1, d2);
           }),
           py::arg("rho"), py::arg("alpha"), py::arg("d1"), py::arg("d2"),
           "Build and canonicalise (a negative rho flips the normal).")
      .def_static("from_endpoints",
                  [](const Vec2d& p1, const Vec2d& p2) { return PolarSegmentd::from_segment(Segment2d(p1, p2)); },
                  py::arg("p1"), py::arg("p2"))
      .def_readonly("rho", &PolarSegmentd::rho)
      .def_readonly("alpha", &PolarSegmentd::alpha)
      .def_readonly("d1", &PolarSegmentd::d1)
      .def_readonly("d2", &PolarSegmentd::d2)
      .def_property_readonly("length", &PolarSegmentd::length)
      .def("endpoints",
           [](const PolarSegmentd& s) {
             const auto e = s.to_segment();
             return py::make_tuple(Vec2d(e.p1), Vec2d(e.p2));
           })
      .def("transformed", [](const PolarSegmentd& s, const SE2d& T) { return transform(T, s); }, py::arg("T"))
      .def("distance_to_line", [](const PolarSegmentd& s, const Vec2d& p) { return point_line_distance(p, s); })
      .def("distance_to_segment", [](const PolarSegmentd& s, const Vec2d& p) { return point_segment_distance(p, s); })
      .def("__repr__", [](const PolarSegmentd& s) {
        return "PolarSegment(rho=" + std::to_string(s.rho) + ", alpha=" + std::to_string(s.alpha) +
               ", d1=" + std::to_string(s.d1) + ", d2=" + std::to_string(s.d2) + ")";
      });

  m.def(
      "segments_to_polar",
      [](py::handle segs) {
        auto a = py_detail::float_matrix<double>(segs, "segments", 4, 4);
        py::array_t<double> out({a.shape(0), py::ssize_t(4)});
        auto* o = out.mutable_data();
        const double* s = a.data();
        for (py::ssize_t i = 0; i < a.shape(0); ++i) {
          const auto p = PolarSegmentd::from_segment(Segment2d(s[4 * i], s[4 * i + 1], s[4 * i + 2], s[4 * i + 3]));
          o[4 * i] = p.rho;
          o[4 * i + 1] = p.alpha;
          o[4 * i + 2] = p.d1;
          o[4 * i + 3] = p.d2;
        }
        return out;
      },
      py::arg("segments"), "(N, 4) [x1, y1, x2, y2] -> (N, 4) [rho, alpha, d1, d2] (float64).");
  m.def(
      "polar_to_segments",
      [](py::handle pol) {
        auto a = py_detail::float_matrix<double>(pol, "polar", 4, 4);
        py::array_t<double> out({a.shape(0), py::ssize_t(4)});
        auto* o = out.mutable_data();
        const double* s = a.data();
        for (py::ssize_t i = 0; i < a.shape(0); ++i) {
          for (int k = 0; k < 4; ++k) check_finite(s[4 * i + k], "polar");
          const auto e = PolarSegmentd::canonical(s[4 * i + 1], s[4 * i], s[4 * i + 2], s[4 * i + 3]).to_segment();
          o[4 * i] = e.p1.x();
          o[4 * i + 1] = e.p1.y();
          o[4 * i + 2] = e.p2.x();
          o[4 * i + 3] = e.p2.y();
        }
        return out;
      },
      py::arg("polar"), "(N, 4) [rho, alpha, d1, d2] -> (N, 4) [x1, y1, x2, y2] (float64).");
}
