// The offline steps on a finished map and accumulated endpoints (map frame):
// the static rule, nearest-wall distances, the completion of a map and the
// SE(2) between two maps (include/bevstruct/offline/). python/bevstruct/refine.py
// and realdata.py are their glue. Inputs are read once into C++ values (float64
// copies unless already float64 C-contiguous); every array returned is new.
#include <pybind11/stl.h>

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "bevstruct/offline/map_align.hpp"
#include "bevstruct/offline/map_complete.hpp"
#include "bevstruct/offline/static_points.hpp"
#include "bevstruct/offline/wall_distance.hpp"
#include "common.hpp"

namespace py = pybind11;
using namespace bevstruct;

namespace {

/// (N, 4) float x1 y1 x2 y2 → segments (TypeError / ValueError name `name`).
std::vector<Segment2d> offline_segments(py::handle obj, const char* name) {
  const auto a = py_detail::float_matrix<double>(obj, name, 4, 4);
  std::vector<Segment2d> out;
  out.reserve(std::size_t(a.shape(0)));
  const double* d = a.data();
  for (py::ssize_t i = 0; i < a.shape(0); ++i) out.emplace_back(d[4 * i], d[4 * i + 1], d[4 * i + 2], d[4 * i + 3]);
  return out;
}

/// (n,) integer array → int64 values (TypeError on another dtype, ValueError on another shape).
std::vector<std::int64_t> offline_ids(py::handle obj, const char* name, py::ssize_t n) {
  py::array a = py::array::ensure(obj);
  if (!a || (a.dtype().kind() != 'i' && a.dtype().kind() != 'u'))
    throw py::type_error(std::string(name) + ": expected an integer array");
  if (a.ndim() != 1 || a.shape(0) != n)
    throw py::value_error(std::string(name) + ": expected shape (" + std::to_string(n) + ",) like points");
  if (a.dtype().kind() == 'u' && a.dtype().itemsize() == 8) {
    const auto u = py::array_t<std::uint64_t, py::array::c_style | py::array::forcecast>::ensure(a);
    for (py::ssize_t i = 0; i < n; ++i)
      if (u.data()[i] > std::uint64_t(std::numeric_limits<std::int64_t>::max()))
        throw py::value_error(std::string(name) + ": entry " + std::to_string(i) + " does not fit in int64");
  }
  const auto I = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>::ensure(a);
  return std::vector<std::int64_t>(I.data(), I.data() + n);
}

py::array_t<double> offline_segments_array(const std::vector<Segment2d>& segs) {
  py::array_t<double> a({static_cast<py::ssize_t>(segs.size()), py::ssize_t(4)});
  double* o = a.mutable_data();
  for (std::size_t i = 0; i < segs.size(); ++i) {
    o[4 * i] = segs[i].p1.x();
    o[4 * i + 1] = segs[i].p1.y();
    o[4 * i + 2] = segs[i].p2.x();
    o[4 * i + 3] = segs[i].p2.y();
  }
  return a;
}

}  // namespace

void define_offline(py::module_& m) {
#define BS_RW(Cls, field, doc) .def_readwrite(#field, &Cls::field, doc)
  py::class_<StaticPointsConfig>(m, "StaticPointsConfig",
                                 "The static rule for accumulated endpoints (see offline/static_points.hpp).")
      .def(py::init<>())
      BS_RW(StaticPointsConfig, cell_m, "grid cell [m]")
      BS_RW(StaticPointsConfig, min_scans, "distinct scans the 3 x 3 cell block needs")
      BS_RW(StaticPointsConfig, min_span, "... whose ids span at least this")
      .def("validate", &StaticPointsConfig::validate, "Raise ValueError naming the first bad field.");
  m.def(
      "static_mask",
      [](py::handle points, py::handle scan_ids, const StaticPointsConfig& cfg) {
        const auto P = py_detail::float_matrix<double>(points, "points", 2, 2);
        const std::vector<std::int64_t> ids = offline_ids(scan_ids, "scan_ids", P.shape(0));
        std::vector<std::uint8_t> mask;
        {
          py::gil_scoped_release nogil;
          StaticPoints s(cfg);
          mask = s.run(py_detail::as_points<double, 2>(P), ids);
        }
        py::array_t<bool> out(static_cast<py::ssize_t>(mask.size()));
        bool* o = out.mutable_data();
        for (std::size_t i = 0; i < mask.size(); ++i) o[i] = mask[i] != 0;
        return out;
      },
      py::arg("points"), py::arg("scan_ids"), py::arg("config") = StaticPointsConfig{},
      "(N,) bool: which of (N, 2) points (map frame) are static, given (N,) int scan_ids: the 3 x 3 cell block "
      "around the point was hit by >= config.min_scans distinct scans whose ids span >= config.min_span.");

  m.def(
      "distance_to_walls",
      [](py::handle points, py::handle walls, double max_m) {
        const auto P = py_detail::float_matrix<double>(points, "points", 2, 2);
        const std::vector<Segment2d> W = offline_segments(walls, "walls");
        std::vector<double> d;
        {
          py::gil_scoped_release nogil;
          d = distance_to_walls(py_detail::as_points<double, 2>(P), W, max_m);
        }
        py::array_t<double> out(static_cast<py::ssize_t>(d.size()));
        std::copy(d.begin(), d.end(), out.mutable_data());
        return out;
      },
      py::arg("points"), py::arg("walls"), py::arg("max_m"),
      "(N,) float64: exact distance of each of (N, 2) points to the nearest of (M, 4) walls x1 y1 x2 y2, inf "
      "beyond max_m (a segment grid of the walls, see offline/wall_distance.hpp).");

  m.def(
      "point_segment_distance",
      [](py::handle points, py::handle segments) {
        const auto P = py_detail::float_matrix<double>(points, "points", 2, 2);
        const std::vector<Segment2d> S = offline_segments(segments, "segments");
        if (py::ssize_t(S.size()) != P.shape(0))
          throw py::value_error("segments: " + std::to_string(S.size()) + " rows for " + std::to_string(P.shape(0)) +
                                " points (row-wise)");
        const auto pts = py_detail::as_points<double, 2>(P);
        py::array_t<double> out(P.shape(0));
        double* o = out.mutable_data();
        for (std::size_t i = 0; i < S.size(); ++i) o[i] = point_segment_distance(pts[i], S[i]);
        return out;
      },
      py::arg("points"), py::arg("segments"),
      "(N,) float64: exact distance of points[i] ((N, 2)) to segments[i] ((N, 4) x1 y1 x2 y2; a zero-length "
      "segment is its point).");

  m.def(
      "dominant_direction",
      [](py::handle alpha_rad, py::handle weight, int bins, double refine_window_rad) {
        const std::vector<double> a = py_detail::float_values(alpha_rad, "alpha_rad"), w = py_detail::float_values(weight, "weight");
        return dominant_direction(a, w, bins, refine_window_rad);
      },
      py::arg("alpha_rad"), py::arg("weight"), py::arg("bins") = 90, py::arg("refine_window_rad") = deg2rad(5.0),
      "Dominant Manhattan direction in [0, pi/2) of (N,) angles [rad] weighted by (N,) weights (histogram of "
      "alpha mod pi/2, then the circular mean of 4 alpha near its peak; postprocess/manhattan.hpp, the map's "
      "Manhattan optimiser). NaN when the weights sum to 0.");

  py::class_<WallAlignConfig>(m, "WallAlignConfig", "SE(2) between two maps from their walls (see offline/map_align.hpp).")
      .def(py::init<>())
      BS_RW(WallAlignConfig, tol_m, "wall offsets this close match [m]")
      BS_RW(WallAlignConfig, angle_tol_rad, "a wall this close to perpendicular to a normal counts along it [rad]")
      BS_RW(WallAlignConfig, histogram_bins, "bins of dominant_direction over [0, pi/2)")
      BS_RW(WallAlignConfig, refine_window_rad, "its refinement window [rad]")
      .def("validate", &WallAlignConfig::validate, "Raise ValueError naming the first bad field.");
  m.def(
      "wall_offset",
      [](py::handle walls1, py::handle walls2, const WallAlignConfig& cfg) {
        const std::vector<Segment2d> a = offline_segments(walls1, "walls1"), b = offline_segments(walls2, "walls2");
        WallOffset r;
        {
          py::gil_scoped_release nogil;
          WallAligner al(cfg);
          r = al.run(a, b);
        }
        return py::make_tuple(r.x_m, r.y_m, r.yaw_rad, r.score);
      },
      py::arg("walls1"), py::arg("walls2"), py::arg("config") = WallAlignConfig{},
      "(x, y, yaw, score): SE(2) of map 2 in map 1's frame from (N, 4) and (M, 4) walls x1 y1 x2 y2 alone (a "
      "point p of map 2 is R(yaw) p + (x, y) in map 1); score = matched length share of map 2. ValueError when "
      "a map has no walls.");

  py::class_<MapCompleteConfig>(m, "MapCompleteConfig",
                                "Completion of a finished map from accumulated endpoints (see offline/map_complete.hpp).")
      .def(py::init<>())
      BS_RW(MapCompleteConfig, tol_m, "static endpoints farther than this from every wall are unexplained [m]")
      BS_RW(MapCompleteConfig, resolution_m, "raster cell [m], at most 0.5")
      BS_RW(MapCompleteConfig, min_length_m, "shorter Hough lines are dropped [m]")
      BS_RW(MapCompleteConfig, votes_m, "Hough threshold as a length of occupied pixels [m] (unused with hough)")
      BS_RW(MapCompleteConfig, static_points, "the static rule")
      BS_RW(MapCompleteConfig, refine, "the refinement of each line (min_scans 2 by default)")
      BS_RW(MapCompleteConfig, hough,
            "the detector's config as given (None: defaults with threshold max(2, round(votes_m / resolution_m))); "
            "read as a copy, so assign a whole HoughConfig")
      .def("hough_config", &MapCompleteConfig::hough_config, "The HoughConfig the completion runs with.")
      .def("validate", &MapCompleteConfig::validate, "Raise ValueError naming the first bad field.");
#undef BS_RW
  m.def(
      "complete_walls",
      [](py::handle walls, py::handle points, py::handle scan_ids, const MapCompleteConfig& cfg) {
        const std::vector<Segment2d> W = offline_segments(walls, "walls");
        const auto P = py_detail::float_matrix<double>(points, "points", 2, 2);
        const std::vector<std::int64_t> ids = offline_ids(scan_ids, "scan_ids", P.shape(0));
        MapCompletion r;
        {
          py::gil_scoped_release nogil;
          MapCompleter mc(cfg);
          r = mc.run(W, py_detail::as_points<double, 2>(P), ids);
        }
        py::dict out;
        out["walls"] = offline_segments_array(r.added);
        out["candidates"] = r.candidates;
        out["hough_threshold"] = r.hough_threshold;
        return out;
      },
      py::arg("walls"), py::arg("points"), py::arg("scan_ids"), py::arg("config") = MapCompleteConfig{},
      "Walls to add to a map with (M, 4) walls x1 y1 x2 y2, from (N, 2) accumulated endpoints (map frame) and "
      "their (N,) int scan_ids: static endpoints no wall explains -> raster -> Hough -> refined lines. Returns a "
      "dict: walls (K, 4) float64 (the added segments), candidates (Hough lines kept before refinement), "
      "hough_threshold.");
}
