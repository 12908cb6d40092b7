// Clustering and local fusion: the segment metric, DBSCAN on numpy
// points / segments / distance matrices with a choice of neighbour query, and
// the LocalFusion stage. Every input array is converted once to float64
// C-contiguous (no copy when it already is); every output is a new array.
#include <pybind11/eigen.h>

#include <cmath>
#include <string>

#include "bevstruct/cluster/dbscan.hpp"
#include "bevstruct/cluster/segment_metric.hpp"
#include "bevstruct/fusion/local_fusion.hpp"
#include "common.hpp"

namespace py = pybind11;
using namespace bevstruct;
using namespace pybind11::literals;

namespace {

using Arr = py::array_t<double, py::array::c_style>;

SegmentQuery parse_query(py::handle q) {
  if (py::isinstance<SegmentQuery>(q)) return q.cast<SegmentQuery>();
  if (!py::isinstance<py::str>(q)) throw py::type_error("query: expected 'grid', 'brute_force', 'precomputed' or a SegmentQuery");
  const std::string s = q.cast<std::string>();
  if (s == "grid") return SegmentQuery::grid;
  if (s == "brute_force") return SegmentQuery::brute_force;
  if (s == "precomputed") return SegmentQuery::precomputed;
  throw py::value_error("query: expected 'grid', 'brute_force' or 'precomputed', got '" + s + "'");
}

std::vector<Segment2d> as_segments(const Arr& a, const char* name) {
  std::vector<Segment2d> out;
  out.reserve(std::size_t(a.shape(0)));
  const double* d = a.data();
  for (py::ssize_t i = 0; i < a.shape(0); ++i) {
    const Segment2d s(d[4 * i], d[4 * i + 1], d[4 * i + 2], d[4 * i + 3]);
    BEVSTRUCT_CHECK(s.is_finite(), name << "[" << i << "] is not finite");
    out.push_back(s);
  }
  return out;
}

Segment2d one_segment(py::handle obj, const char* name) {
  // A single segment is small: any numeric sequence of 4 is accepted (one copy).
  py::object arr = py::module_::import("numpy").attr("asarray")(obj, "dtype"_a = "float64").attr("reshape")(1, -1);
  Arr a = py_detail::float_matrix<double>(arr, name, 4, 4);
  return as_segments(a, name)[0];
}

py::dict dbscan_to_dict(const DbscanResult& r) {
  const auto n = py::ssize_t(r.labels.size());
  py::array_t<std::int32_t> labels(n);
  py::array_t<bool> core(n);
  for (py::ssize_t i = 0; i < n; ++i) {
    labels.mutable_at(i) = r.labels[std::size_t(i)];
    core.mutable_at(i) = r.core[std::size_t(i)] != 0;
  }
  py::dict d;
  d["labels"] = labels;
  d["core"] = core;
  d["num_clusters"] = r.num_clusters;
  d["num_neighbours"] = r.num_neighbours;
  return d;
}

DbscanConfig make_dbscan_config(double eps, int min_samples) {
  DbscanConfig c;
  c.eps = eps;
  c.min_samples = min_samples;
  c.validate();
  return c;
}

py::dict dbscan_points_py(py::handle points, double eps, int min_samples, py::handle query) {
  const DbscanConfig c = make_dbscan_config(eps, min_samples);
  Arr a = py_detail::float_matrix<double>(points, "points", 2, 2);
  const auto pts = py_detail::as_points<double, 2>(a);
  for (std::size_t i = 0; i < pts.size(); ++i) BEVSTRUCT_CHECK(pts[i].allFinite(), "points[" << i << "] is not finite");
  const SegmentQuery q = parse_query(query);
  DbscanResult r;
  {
    py::gil_scoped_release nogil;
    switch (q) {
      case SegmentQuery::grid: r = dbscan_points<double>(pts, c); break;
      case SegmentQuery::brute_force: r = Dbscan<Vec2d, L2Metric, BruteForceQuery>(c).run(pts); break;
      case SegmentQuery::precomputed: r = Dbscan<Vec2d, L2Metric, PrecomputedQuery>(c).run(pts); break;
    }
  }
  return dbscan_to_dict(r);
}

py::dict dbscan_segments_py(py::handle segments, const SegmentMetric<double>& metric, double eps, int min_samples,
                            py::handle query) {
  const DbscanConfig c = make_dbscan_config(eps, min_samples);
  Arr a = py_detail::float_matrix<double>(segments, "segments", 4, 4);
  const auto segs = as_segments(a, "segments");
  const SegmentQuery q = parse_query(query);
  DbscanResult r;
  {
    py::gil_scoped_release nogil;
    r = dbscan_segments<double>(segs, metric, c, q);
  }
  return dbscan_to_dict(r);
}

py::dict dbscan_precomputed_py(py::handle matrix, double eps, int min_samples) {
  const DbscanConfig c = make_dbscan_config(eps, min_samples);
  py::array arr = py::array::ensure(matrix);
  if (!arr || arr.ndim() != 2 || arr.shape(0) != arr.shape(1))
    throw py::value_error("distances: expected a square (N, N) array");
  Arr a = py_detail::float_matrix<double>(arr, "distances", int(arr.shape(0)), int(arr.shape(0)));
  const std::size_t n = std::size_t(a.shape(0));
  DbscanResult r;
  {
    py::gil_scoped_release nogil;
    r = dbscan_precomputed(std::span<const double>(a.data(), n * n), n, c);
  }
  return dbscan_to_dict(r);
}

/// Reads an optional (N,) float array named `name`, or fills `fallback`.
std::vector<double> optional_vector(py::handle obj, std::size_t n, double fallback, const char* name) {
  std::vector<double> v(n, fallback);
  if (obj.is_none()) return v;
  py::array_t<double, py::array::c_style | py::array::forcecast> a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(obj);
  if (!a || a.ndim() != 1 || std::size_t(a.shape(0)) != n)
    throw py::value_error(std::string(name) + ": expected shape (" + std::to_string(n) + ",)");
  std::copy(a.data(), a.data() + n, v.begin());
  return v;
}

/// Builds Detections from numpy arrays (copies into the C++ structs).
Detections detections_from_arrays(py::handle walls, py::handle scores, py::handle thickness, py::handle support,
                                  py::handle columns, py::handle column_scores) {
  Detections d;
  if (!walls.is_none()) {
    Arr w = py_detail::float_matrix<double>(walls, "walls", 4, 4);
    const auto segs = as_segments(w, "walls");
    const auto sc = optional_vector(scores, segs.size(), 1.0, "scores");
    const auto th = optional_vector(thickness, segs.size(), std::numeric_limits<double>::quiet_NaN(), "thickness_m");
    const auto sp = optional_vector(support, segs.size(), 0.0, "support");
    d.walls.resize(segs.size());
    for (std::size_t i = 0; i < segs.size(); ++i) d.walls[i] = {segs[i], sc[i], th[i], int(sp[i])};
  }
  if (!columns.is_none()) {
    Arr c = py_detail::float_matrix<double>(columns, "columns", 3, 3);
    const std::size_t m = std::size_t(c.shape(0));
    const auto cs = optional_vector(column_scores, m, 1.0, "column_scores");
    d.columns.resize(m);
    for (std::size_t i = 0; i < m; ++i) d.columns[i] = {Vec2d(c.at(i, 0), c.at(i, 1)), c.at(i, 2), cs[i]};
  }
  return d;
}

py::object attr_or(py::handle obj, const char* name) {
  if (py::isinstance<py::dict>(obj)) {
    py::dict d = py::reinterpret_borrow<py::dict>(obj);
    if (d.contains(name)) return py::object(d[name]);
    return py::none();
  }
  if (py::hasattr(obj, name)) return py::object(obj.attr(name));
  return py::none();
}

template <class Get>
py::array_t<double> wall_column(const LocalFusionResult& r, Get get) {
  py::array_t<double> a(py::ssize_t(r.walls.size()));
  for (std::size_t i = 0; i < r.walls.size(); ++i) a.mutable_at(py::ssize_t(i)) = get(r.walls[i]);
  return a;
}

}  // namespace

void define_cluster(py::module_& m) {
  // The detector bindings may have bound DbscanConfig already; bind it once.
  if (!py::detail::get_type_info(typeid(DbscanConfig))) {
    py::class_<DbscanConfig>(m, "DbscanConfig", "DBSCAN parameters (scikit-learn meaning).")
        .def(py::init<>())
        .def(py::init([](double eps, int min_samples) { return DbscanConfig{eps, min_samples}; }), py::arg("eps"),
             py::arg("min_samples"))
        .def_readwrite("eps", &DbscanConfig::eps, "neighbourhood radius, > 0; neighbours have d <= eps")
        .def_readwrite("min_samples", &DbscanConfig::min_samples, "neighbours (self included) of a core point, >= 1")
        .def("validate", &DbscanConfig::validate);
  }

  py::enum_<SegmentQuery>(m, "SegmentQuery", "Neighbour query of DBSCAN: grid index, brute force or full matrix.")
      .value("grid", SegmentQuery::grid)
      .value("brute_force", SegmentQuery::brute_force)
      .value("precomputed", SegmentQuery::precomputed);

  m.attr("NOISE") = kNoise;

  py::class_<SegmentMetric<double>>(m, "SegmentMetric",
                                    "Local-fusion segment metric D = max(dd/tau_d, dtheta/tau_theta, do/tau_o); "
                                    "neighbours have D <= 1. Symmetric, D(s, s) = 0.")
      .def(py::init([](double tau_d_m, double tau_theta_rad, double tau_o_m) {
             SegmentMetric<double> mm{tau_d_m, tau_theta_rad, tau_o_m};
             mm.validate();
             return mm;
           }),
           py::arg("tau_d_m") = 0.10, py::arg("tau_theta_rad") = deg2rad(10.0), py::arg("tau_o_m") = 0.30)
      .def_readwrite("tau_d_m", &SegmentMetric<double>::tau_d_m, "normaliser of dd (endpoint-to-line distance) [m]")
      .def_readwrite("tau_theta_rad", &SegmentMetric<double>::tau_theta_rad, "normaliser of dtheta [rad]")
      .def_readwrite("tau_o_m", &SegmentMetric<double>::tau_o_m, "normaliser of do (gap along the bisector) [m]")
      .def("validate", &SegmentMetric<double>::validate)
      .def(
          "__call__",
          [](const SegmentMetric<double>& mm, py::handle a, py::handle b) {
            mm.validate();
            return mm(one_segment(a, "a"), one_segment(b, "b"));
          },
          py::arg("a"), py::arg("b"), "D between two segments [x1, y1, x2, y2] (dimensionless).")
      .def(
          "components",
          [](const SegmentMetric<double>& mm, py::handle a, py::handle b) {
            (void)mm;
            const auto c = SegmentMetric<double>::components(PreparedSegment<double>::from(one_segment(a, "a")),
                                                             PreparedSegment<double>::from(one_segment(b, "b")));
            return py::make_tuple(c.delta_d_m, c.delta_theta_rad, c.delta_o_m);
          },
          py::arg("a"), py::arg("b"), "(dd [m], dtheta [rad], do [m]) between two segments.")
      .def(
          "pairwise",
          [](const SegmentMetric<double>& mm, py::handle segments) {
            mm.validate();
            Arr a = py_detail::float_matrix<double>(segments, "segments", 4, 4);
            const auto segs = as_segments(a, "segments");
            std::vector<PreparedSegment<double>> p;
            for (std::size_t i = 0; i < segs.size(); ++i) {
              BEVSTRUCT_CHECK(segs[i].length() > 0, "segments[" << i << "] has zero length");
              p.push_back(PreparedSegment<double>::from(segs[i]));
            }
            const auto n = py::ssize_t(p.size());
            py::array_t<double> out({n, n});
            double* o = out.mutable_data();
            {
              py::gil_scoped_release nogil;
              for (py::ssize_t i = 0; i < n; ++i)
                for (py::ssize_t j = 0; j < n; ++j) o[i * n + j] = mm(p[std::size_t(i)], p[std::size_t(j)]);
            }
            return out;
          },
          py::arg("segments"),
          "(N, N) float64 matrix of D over (N, 4) segments (O(N^2) memory: for sklearn's metric='precomputed').")
      .def("__repr__", [](const SegmentMetric<double>& mm) {
        return "SegmentMetric(tau_d_m=" + std::to_string(mm.tau_d_m) + ", tau_theta_rad=" +
               std::to_string(mm.tau_theta_rad) + ", tau_o_m=" + std::to_string(mm.tau_o_m) + ")";
      });

  m.def("dbscan_points", &dbscan_points_py, py::arg("points"), py::arg("eps"), py::arg("min_samples") = 5,
        py::arg("query") = "grid",
        "DBSCAN of (N, 2) points under the Euclidean distance, sklearn semantics (self counts toward "
        "min_samples, d <= eps, noise = -1, clusters numbered by first core point). query: 'grid' (default), "
        "'brute_force' or 'precomputed'. Input: one float64 copy unless already float64 C-contiguous. "
        "Returns a dict: labels (N,) int32, core (N,) bool, num_clusters, num_neighbours.");
  m.def("dbscan_segments", &dbscan_segments_py, py::arg("segments"), py::arg("metric") = SegmentMetric<double>{},
        py::arg("eps") = 1.0, py::arg("min_samples") = 1, py::arg("query") = "grid",
        "DBSCAN of (N, 4) segments [x1, y1, x2, y2] under a SegmentMetric (eps = 1 means D <= 1). "
        "query: 'grid' (exact index, default), 'brute_force' or 'precomputed'. Same result dict as dbscan_points.");
  m.def("dbscan_precomputed", &dbscan_precomputed_py, py::arg("distances"), py::arg("eps"), py::arg("min_samples") = 5,
        "DBSCAN on an (N, N) distance matrix, like sklearn's DBSCAN(metric='precomputed'): N(i) = {j : D[i, j] "
        "<= eps}. Entries must be finite and >= 0. One float64 copy unless already float64 C-contiguous.");

  py::class_<LocalFusionConfig>(m, "LocalFusionConfig", "Parameters of LocalFusion (metres, radians).")
      .def(py::init<>())
      .def_readwrite("min_length_m", &LocalFusionConfig::min_length_m, "tau_len: shorter walls are dropped [m]")
      .def_readwrite("tau_d_m", &LocalFusionConfig::tau_d_m, "tau_d: endpoint-to-line distance of neighbours [m]")
      .def_readwrite("tau_theta_rad", &LocalFusionConfig::tau_theta_rad, "tau_theta: orientation difference [rad]")
      .def_readwrite("tau_o_m", &LocalFusionConfig::tau_o_m, "tau_o: gap along the common direction [m]")
      .def_readwrite("min_samples", &LocalFusionConfig::min_samples, "DBSCAN min_samples (1: one detection is a wall)")
      .def_readwrite("query", &LocalFusionConfig::query, "neighbour query: grid (default), brute_force, precomputed")
      .def_readwrite("endpoint_sigma_m", &LocalFusionConfig::endpoint_sigma_m,
                     "lateral sigma of a detected endpoint, covariance prior [m]")
      .def_readwrite("column_merge_distance_m", &LocalFusionConfig::column_merge_distance_m,
                     "columns with centres this close are one column [m]")
      .def_readwrite("corner_distance_m", &LocalFusionConfig::corner_distance_m,
                     "max intersection-to-endpoint distance of a corner [m]")
      .def_readwrite("corner_min_angle_rad", &LocalFusionConfig::corner_min_angle_rad,
                     "walls meeting at a smaller angle make no corner [rad]")
      .def("validate", &LocalFusionConfig::validate)
      .def("metric", &LocalFusionConfig::metric, "The SegmentMetric of these tau's.")
      .def("__repr__", [](const LocalFusionConfig& c) {
        return "LocalFusionConfig(min_length_m=" + std::to_string(c.min_length_m) + ", tau_d_m=" +
               std::to_string(c.tau_d_m) + ", tau_theta_rad=" + std::to_string(c.tau_theta_rad) +
               ", tau_o_m=" + std::to_string(c.tau_o_m) + ", min_samples=" + std::to_string(c.min_samples) + ")";
      });

  py::class_<LocalFusionResult>(m, "LocalFusionResult",
                                "One frame's fused walls, columns and corners (sensor frame). Every property "
                                "returns a new numpy array (a copy).")
      .def_property_readonly("walls",
                             [](const LocalFusionResult& r) {
                               std::vector<Eigen::Matrix<double, 4, 1>> v;
                               for (const auto& w : r.walls) {
                                 const auto s = w.segment();
                                 v.emplace_back(s.p1.x(), s.p1.y(), s.p2.x(), s.p2.y());
                               }
                               return py_detail::to_array<double, 4>(v);
                             },
                             "(K, 4) float64 fused walls x1 y1 x2 y2 [m]")
      .def_property_readonly("walls_polar",
                             [](const LocalFusionResult& r) {
                               std::vector<Eigen::Matrix<double, 4, 1>> v;
                               for (const auto& w : r.walls) v.emplace_back(w.line.rho, w.line.alpha, w.line.d1, w.line.d2);
                               return py_detail::to_array<double, 4>(v);
                             },
                             "(K, 4) float64 canonical polar form rho alpha d1 d2")
      .def_property_readonly("wall_cov",
                             [](const LocalFusionResult& r) {
                               py::array_t<double> a({py::ssize_t(r.walls.size()), py::ssize_t(2), py::ssize_t(2)});
                               for (std::size_t i = 0; i < r.walls.size(); ++i)
                                 for (int u = 0; u < 2; ++u)
                                   for (int v = 0; v < 2; ++v) a.mutable_at(py::ssize_t(i), u, v) = r.walls[i].cov(u, v);
                               return a;
                             },
                             "(K, 2, 2) float64 covariance of (rho [m], alpha [rad])")
      .def_property_readonly("wall_members",
                             [](const LocalFusionResult& r) {
                               py::array_t<std::int32_t> a(py::ssize_t(r.walls.size()));
                               for (std::size_t i = 0; i < r.walls.size(); ++i) a.mutable_at(py::ssize_t(i)) = r.walls[i].members;
                               return a;
                             },
                             "(K,) int32 detections fused into each wall")
      .def_property_readonly("wall_support",
                             [](const LocalFusionResult& r) {
                               py::array_t<std::int32_t> a(py::ssize_t(r.walls.size()));
                               for (std::size_t i = 0; i < r.walls.size(); ++i) a.mutable_at(py::ssize_t(i)) = r.walls[i].support;
                               return a;
                             },
                             "(K,) int32 summed detector support")
      .def_property_readonly("wall_total_length_m",
                             [](const LocalFusionResult& r) { return wall_column(r, [](const LocalWall& w) { return w.total_length_m; }); },
                             "(K,) float64 summed member length [m]")
      .def_property_readonly("wall_thickness_m",
                             [](const LocalFusionResult& r) { return wall_column(r, [](const LocalWall& w) { return w.thickness_m; }); },
                             "(K,) float64 thickness [m], NaN = unknown")
      .def_property_readonly("wall_scores",
                             [](const LocalFusionResult& r) { return wall_column(r, [](const LocalWall& w) { return w.score; }); },
                             "(K,) float64 mean member score")
      .def_property_readonly("columns",
                             [](const LocalFusionResult& r) {
                               std::vector<Eigen::Matrix<double, 3, 1>> v;
                               for (const auto& c : r.columns) v.emplace_back(c.center_m.x(), c.center_m.y(), c.radius_m);
                               return py_detail::to_array<double, 3>(v);
                             },
                             "(M, 3) float64 merged columns cx cy r [m]")
      .def_property_readonly("column_members",
                             [](const LocalFusionResult& r) {
                               py::array_t<std::int32_t> a(py::ssize_t(r.columns.size()));
                               for (std::size_t i = 0; i < r.columns.size(); ++i) a.mutable_at(py::ssize_t(i)) = r.columns[i].members;
                               return a;
                             },
                             "(M,) int32 detections merged into each column")
      .def_property_readonly("column_scores",
                             [](const LocalFusionResult& r) {
                               py::array_t<double> a(py::ssize_t(r.columns.size()));
                               for (std::size_t i = 0; i < r.columns.size(); ++i) a.mutable_at(py::ssize_t(i)) = r.columns[i].score;
                               return a;
                             },
                             "(M,) float64 mean member score")
      .def_property_readonly("corners",
                             [](const LocalFusionResult& r) {
                               py::array_t<std::int32_t> a({py::ssize_t(r.corners.size()), py::ssize_t(2)});
                               for (std::size_t i = 0; i < r.corners.size(); ++i) {
                                 a.mutable_at(py::ssize_t(i), 0) = r.corners[i].wall_a;
                                 a.mutable_at(py::ssize_t(i), 1) = r.corners[i].wall_b;
                               }
                               return a;
                             },
                             "(C, 2) int32 wall index pairs (a < b) of each corner")
      .def_property_readonly("corner_points",
                             [](const LocalFusionResult& r) {
                               std::vector<Vec2d> v;
                               for (const auto& c : r.corners) v.push_back(c.point_m);
                               return py_detail::to_array<double, 2>(v);
                             },
                             "(C, 2) float64 corner points [m]")
      .def_property_readonly("labels",
                             [](const LocalFusionResult& r) {
                               py::array_t<std::int32_t> a(py::ssize_t(r.labels.size()));
                               std::copy(r.labels.begin(), r.labels.end(), a.mutable_data());
                               return a;
                             },
                             "(N,) int32 wall index per input detection, -1 = dropped (short) or noise")
      .def("__len__", [](const LocalFusionResult& r) { return r.walls.size(); })
      .def("__repr__", [](const LocalFusionResult& r) {
        return "LocalFusionResult(walls=" + std::to_string(r.walls.size()) + ", columns=" +
               std::to_string(r.columns.size()) + ", corners=" + std::to_string(r.corners.size()) + ")";
      });

  py::class_<LocalFusion>(m, "LocalFusion",
                          "Local fusion: one frame's fragmented wall detections -> clean walls, merged columns, "
                          "corners (see fusion/local_fusion.hpp).")
      .def(py::init<const LocalFusionConfig&>(), py::arg("config") = LocalFusionConfig{})
      .def_property_readonly("config", &LocalFusion::config)
      .def_static("name", &LocalFusion::name)
      .def(
          "run",
          [](LocalFusion& lf, py::object walls, py::object scores, py::object thickness_m, py::object support,
             py::object columns, py::object column_scores) {
            // A detector output (bevstruct.detect.Detections or its dict) is accepted as `walls`.
            const bool is_np = walls.is_none() || py::isinstance<py::array>(walls) || py::isinstance<py::list>(walls) ||
                               py::isinstance<py::tuple>(walls);
            Detections d;
            if (is_np) {
              d = detections_from_arrays(walls, scores, thickness_m, support, columns, column_scores);
            } else {
              d = detections_from_arrays(attr_or(walls, "walls"), attr_or(walls, "wall_scores"),
                                         attr_or(walls, "wall_thickness_m"), attr_or(walls, "wall_support"),
                                         attr_or(walls, "columns"), attr_or(walls, "column_scores"));
            }
            LocalFusionResult out;
            {
              py::gil_scoped_release nogil;
              lf.run(d, out);
            }
            return out;
          },
          py::arg("walls") = py::none(), py::arg("scores") = py::none(), py::arg("thickness_m") = py::none(),
          py::arg("support") = py::none(), py::arg("columns") = py::none(), py::arg("column_scores") = py::none(),
          "Fuse one frame. walls: (N, 4) x1 y1 x2 y2 [m] (or a detector output with walls/wall_scores/"
          "wall_thickness_m/wall_support/columns/column_scores); scores (N,), thickness_m (N,) (NaN = unknown), "
          "support (N,); columns (M, 3) cx cy r [m] with column_scores (M,). Inputs are copied once into the C++ "
          "Detections. Returns a LocalFusionResult.")
      .def("timings",
           [](const LocalFusion& lf) {
             const auto& t = lf.timings();
             py::dict d;
             d["cluster_ms"] = t.cluster_ms;
             d["fuse_ms"] = t.fuse_ms;
             d["columns_ms"] = t.columns_ms;
             d["corners_ms"] = t.corners_ms;
             d["total_ms"] = t.total_ms();
             return d;
           },
           "Per-step wall-clock times of the last run() [ms].");
}
