// Evaluation: the map metrics and the gt.json / map.json reader.
//
// Layout: walls are (N, 4) float64 [x1, y1, x2, y2], columns (K, 3) float64
// [cx, cy, radius]. Inputs are copied once into std::vector<Segment2d> /
// std::vector<Circle2d> (float32 input is widened); results are new arrays.
#include <pybind11/stl.h>

#include <cmath>

#include "bevstruct/eval/metrics.hpp"
#include "bevstruct/eval/rooms.hpp"
#include "bevstruct/io/gt_json.hpp"
#include "common.hpp"

namespace py = pybind11;
using namespace bevstruct;

namespace {

// A list of (K, 2) float arrays (K >= 3) as polygons [m]; None = none.
std::vector<std::vector<Vec2d>> polygons_from(py::handle obj, const char* name) {
  std::vector<std::vector<Vec2d>> out;
  if (obj.is_none()) return out;
  if (!py::isinstance<py::sequence>(obj) || py::isinstance<py::str>(obj))
    throw py::type_error(std::string(name) + ": expected a list of (K, 2) arrays");
  const py::sequence seq = py::reinterpret_borrow<py::sequence>(obj);
  for (std::size_t i = 0; i < seq.size(); ++i) {
    const std::string where = std::string(name) + "[" + std::to_string(i) + "]";
    const auto a = py_detail::float_matrix<double>(seq[i], where.c_str(), 2, 2);
    if (a.shape(0) < 3) throw py::value_error(where + ": a polygon needs at least 3 vertices, got " + std::to_string(a.shape(0)));
    const auto pts = py_detail::as_points<double, 2>(a);
    out.emplace_back(pts.begin(), pts.end());
  }
  return out;
}

// (N, 2) door midpoints [m]; None = none.
std::vector<Vec2d> door_points_from(py::handle obj, const char* name) {
  if (obj.is_none()) return {};
  const auto a = py_detail::float_matrix<double>(obj, name, 2, 2);
  const auto pts = py_detail::as_points<double, 2>(a);
  return {pts.begin(), pts.end()};
}

py::dict score_dict(const MatchScore& s) {
  py::dict d;
  d["predicted"] = s.predicted;
  d["truth"] = s.truth;
  d["matched"] = s.matched;
  d["precision"] = s.precision;
  d["recall"] = s.recall;
  d["f1"] = s.f1;
  return d;
}

std::vector<Segment2d> walls_from(py::handle obj, const char* name) {
  std::vector<Segment2d> out;
  if (obj.is_none()) return out;
  auto a = py_detail::float_matrix<double>(obj, name, 4, 4);
  const double* d = a.data();
  out.reserve(std::size_t(a.shape(0)));
  for (py::ssize_t i = 0; i < a.shape(0); ++i) out.emplace_back(d[4 * i], d[4 * i + 1], d[4 * i + 2], d[4 * i + 3]);
  return out;
}

std::vector<Circle2d> columns_from(py::handle obj, const char* name) {
  std::vector<Circle2d> out;
  if (obj.is_none()) return out;
  auto a = py_detail::float_matrix<double>(obj, name, 3, 3);
  const double* d = a.data();
  out.reserve(std::size_t(a.shape(0)));
  for (py::ssize_t i = 0; i < a.shape(0); ++i) out.push_back({Vec2d(d[3 * i], d[3 * i + 1]), d[3 * i + 2]});
  return out;
}

// A new (N, C) float64 array whose row i is written by fill(i, row pointer).
template <int C, class Fill>
py::array_t<double> rows_to(std::size_t n, Fill&& fill) {
  py::array_t<double> out({py::ssize_t(n), py::ssize_t(C)});
  auto* o = out.mutable_data();
  for (std::size_t i = 0; i < n; ++i) fill(i, o + C * i);
  return out;
}

py::array_t<double> walls_to(const std::vector<Segment2d>& w) {
  return rows_to<4>(w.size(), [&](std::size_t i, double* r) {
    r[0] = w[i].p1.x(); r[1] = w[i].p1.y(); r[2] = w[i].p2.x(); r[3] = w[i].p2.y();
  });
}

py::array_t<double> columns_to(const std::vector<Circle2d>& c) {
  return rows_to<3>(c.size(), [&](std::size_t i, double* r) {
    r[0] = c[i].center_m.x(); r[1] = c[i].center_m.y(); r[2] = c[i].radius_m;
  });
}

py::array_t<double> intervals_to(const std::vector<CoverageInterval<double>>& v) {
  return rows_to<3>(v.size(), [&](std::size_t i, double* r) {
    r[0] = double(v[i].wall); r[1] = v[i].s0_m; r[2] = v[i].s1_m;
  });
}

std::vector<double> thickness_from(py::handle obj, std::size_t n_walls, const char* name) {
  std::vector<double> out;
  if (obj.is_none()) return out;
  out = py_detail::float_values(obj, name);
  if (out.size() != n_walls)
    throw py::value_error(std::string(name) + ": " + std::to_string(out.size()) + " values for " +
                          std::to_string(n_walls) + " walls (one per wall)");
  return out;
}

py::dict structure_to_dict(const StructureSetd& s) {
  py::dict d;
  d["frame"] = s.frame;
  d["walls"] = walls_to(s.walls);
  d["columns"] = columns_to(s.columns);
  d["wall_thickness_m"] = py::array_t<double>(py::ssize_t(s.wall_thickness_m.size()), s.wall_thickness_m.data());
  return d;
}

py::dict result_to_dict(const EvalResult<double>& r) {
  py::dict walls;
  walls["recall"] = r.walls.recall;
  walls["precision"] = r.walls.precision;
  walls["f1"] = r.walls.f1;
  walls["distance_error_m"] = r.walls.distance_error_m;
  walls["angle_error_rad"] = r.walls.angle_error_rad;
  walls["gt_length_m"] = r.walls.gt_length_m;
  walls["pred_length_m"] = r.walls.pred_length_m;
  walls["covered_gt_length_m"] = r.walls.covered_gt_length_m;
  walls["matched_pred_length_m"] = r.walls.matched_pred_length_m;
  walls["duplicate_pred_length_m"] = r.walls.duplicate_pred_length_m;
  walls["n_gt"] = r.walls.n_gt;
  walls["n_pred"] = r.walls.n_pred;
  py::dict cols;
  cols["precision"] = r.columns.precision;
  cols["recall"] = r.columns.recall;
  cols["f1"] = r.columns.f1;
  cols["center_error_m"] = r.columns.center_error_m;
  cols["radius_error_m"] = r.columns.radius_error_m;
  cols["n_gt"] = r.columns.n_gt;
  cols["n_pred"] = r.columns.n_pred;
  cols["n_matched"] = r.columns.n_matched;
  py::array_t<double> wm = rows_to<5>(r.wall_matches.size(), [&](std::size_t i, double* o) {
    const auto& m = r.wall_matches[i];
    o[0] = m.pred; o[1] = m.gt; o[2] = m.matched_length_m; o[3] = m.distance_m; o[4] = m.angle_rad;
  });
  py::array_t<double> cm = rows_to<3>(r.column_matches.size(), [&](std::size_t i, double* o) {
    const auto& m = r.column_matches[i];
    o[0] = m.pred; o[1] = m.gt; o[2] = m.distance_m;
  });
  py::dict d;
  d["walls"] = walls;
  d["columns"] = cols;
  d["wall_matches"] = wm;
  d["column_matches"] = cm;
  d["gt_covered_m"] = py::array_t<double>(py::ssize_t(r.gt_covered_m.size()), r.gt_covered_m.data());
  d["pred_matched_m"] = py::array_t<double>(py::ssize_t(r.pred_matched_m.size()), r.pred_matched_m.data());
  d["gt_covered"] = intervals_to(r.gt_covered);
  d["pred_matched"] = intervals_to(r.pred_matched);
  d["pred_duplicate"] = intervals_to(r.pred_duplicate);
  return d;
}

}  // namespace

void define_eval(py::module_& m) {
  using Cfg = Evaluatord::Config;
  py::class_<Cfg>(m, "EvalConfig",
                  "One matching tolerance of the map metrics (see include/bevstruct/eval/metrics.hpp for the rules).")
      .def(py::init([](double distance_tol_m, double angle_tol_rad, double column_distance_tol_m, double sample_step_m) {
             Cfg c;
             c.distance_tol_m = distance_tol_m;
             c.angle_tol_rad = angle_tol_rad;
             c.column_distance_tol_m = column_distance_tol_m;
             c.sample_step_m = sample_step_m;
             c.validate();
             return c;
           }),
           py::arg("distance_tol_m") = Cfg{}.distance_tol_m, py::arg("angle_tol_rad") = Cfg{}.angle_tol_rad,
           py::arg("column_distance_tol_m") = Cfg{}.column_distance_tol_m,
           py::arg("sample_step_m") = Cfg{}.sample_step_m)
      .def_readwrite("distance_tol_m", &Cfg::distance_tol_m, "Gate on the perpendicular distance [m], > 0.")
      .def_readwrite("angle_tol_rad", &Cfg::angle_tol_rad, "Gate on the angle between lines [rad], (0, pi/2].")
      .def_readwrite("column_distance_tol_m", &Cfg::column_distance_tol_m, "Gate on column centre distance [m].")
      .def_readwrite("sample_step_m", &Cfg::sample_step_m, "Longest coverage-sampling piece [m], [1e-4, 1].")
      .def("validate", &Cfg::validate, "Raise ValueError naming the first bad field.")
      .def_static("strict", &Cfg::strict, "0.10 m, 2 deg, columns 0.10 m.")
      .def_static("loose", &Cfg::loose, "0.30 m, 5 deg, columns 0.30 m (the method's tolerance).")
      .def("__repr__", [](const Cfg& c) {
        return "EvalConfig(distance_tol_m=" + std::to_string(c.distance_tol_m) +
               ", angle_tol_rad=" + std::to_string(c.angle_tol_rad) +
               ", column_distance_tol_m=" + std::to_string(c.column_distance_tol_m) +
               ", sample_step_m=" + std::to_string(c.sample_step_m) + ")";
      });

  m.def(
      "evaluate_rooms",
      [](py::handle pred, py::handle truth, py::handle pred_doors, py::handle true_doors, py::handle ignore,
         double iou_threshold, double cell_m, double door_tolerance_m) {
        const auto P = polygons_from(pred, "pred_rooms"), T = polygons_from(truth, "true_rooms");
        const auto I = polygons_from(ignore, "ignore");
        const auto pd = door_points_from(pred_doors, "pred_doors"), td = door_points_from(true_doors, "true_doors");
        RoomEvalConfig cfg;
        cfg.iou_threshold = iou_threshold;
        cfg.cell_m = cell_m;
        cfg.door_tolerance_m = door_tolerance_m;
        RoomEvaluation r;
        {
          py::gil_scoped_release release;
          r = RoomEvaluator(cfg).run(P, T, std::span<const Vec2d>(pd), std::span<const Vec2d>(td), I);
        }
        py::dict d;
        d["rooms"] = score_dict(r.rooms);
        d["doors"] = score_dict(r.doors);
        d["mean_iou"] = r.mean_iou;
        py::list matches;
        for (const auto& [i, j, iou] : r.room_matches) matches.append(py::make_tuple(i, j, iou));
        d["room_matches"] = matches;
        d["ignored"] = r.ignored;
        return d;
      },
      py::arg("pred_rooms"), py::arg("true_rooms"), py::arg("pred_doors") = py::none(),
      py::arg("true_doors") = py::none(), py::kw_only(), py::arg("ignore") = py::none(),
      py::arg("iou_threshold") = RoomEvalConfig{}.iou_threshold, py::arg("cell_m") = RoomEvalConfig{}.cell_m,
      py::arg("door_tolerance_m") = RoomEvalConfig{}.door_tolerance_m,
      "Room and door scores (eval/rooms.hpp), as RoomFormer and HEAT report them. Rooms: lists of (K, 2)\n"
      "polygons [m]; a predicted room matches a true one at IoU >= iou_threshold, one to one, the highest IoU\n"
      "first (IoU on a raster of cell_m cells). Doors: (N, 2) midpoints [m], matched within door_tolerance_m.\n"
      "ignore: true rooms the sensor never entered; a predicted room mostly inside them is left out.\n"
      "Returns a dict: 'rooms' and 'doors' (predicted, truth, matched, precision, recall, f1), 'mean_iou'\n"
      "(NaN when none matched), 'room_matches' [(pred, true, iou)] and 'ignored' (predicted indices).");

  m.def(
      "evaluate_structure",
      [](py::handle pred_walls, py::handle gt_walls, py::handle pred_columns, py::handle gt_columns, const Cfg& cfg,
         py::handle pred_thickness, py::handle gt_thickness) {
        const auto pw = walls_from(pred_walls, "pred_walls");
        const auto gw = walls_from(gt_walls, "gt_walls");
        const auto pc = columns_from(pred_columns, "pred_columns");
        const auto gc = columns_from(gt_columns, "gt_columns");
        const auto pt = thickness_from(pred_thickness, pw.size(), "pred_thickness_m");
        const auto gtt = thickness_from(gt_thickness, gw.size(), "gt_thickness_m");
        EvalResult<double> r;
        {
          py::gil_scoped_release release;
          Evaluatord ev(cfg);
          r = ev.run(std::span<const Segment2d>(pw), std::span<const Segment2d>(gw), std::span<const Circle2d>(pc),
                     std::span<const Circle2d>(gc), std::span<const double>(pt), std::span<const double>(gtt));
        }
        return result_to_dict(r);
      },
      py::arg("pred_walls"), py::arg("gt_walls"), py::arg("pred_columns") = py::none(),
      py::arg("gt_columns") = py::none(), py::arg("config") = Cfg{}, py::kw_only(),
      py::arg("pred_thickness_m") = py::none(), py::arg("gt_thickness_m") = py::none(),
      "Score predicted walls (N, 4) [x1, y1, x2, y2] and columns (K, 3) [cx, cy, r] against ground truth\n"
      "(same frame, metres). None means empty. Inputs are copied once into C++ vectors.\n"
      "pred_thickness_m / gt_thickness_m: (N,) per-wall thickness [m] (NaN: a plain line); a wall with one\n"
      "is credited on either face, at +-thickness/2 from its line. None: every wall plain.\n"
      "Returns a dict: 'walls' and 'columns' (score dicts), 'wall_matches' (M, 5) [pred, gt, length_m,\n"
      "distance_m, angle_rad], 'column_matches' (K, 3) [pred, gt, distance_m], 'gt_covered_m' (N_gt,),\n"
      "'pred_matched_m' (N_pred,), and 'gt_covered' / 'pred_matched' / 'pred_duplicate' intervals (I, 3)\n"
      "[wall, s0_m, s1_m] as arc length from the wall's p1. Releases the GIL while scoring.");

  m.def(
      "read_structure_json", [](const std::string& path) { return structure_to_dict(read_structure_json(path)); },
      py::arg("path"),
      "Read the walls and columns of a gt.json or map.json: {'frame': str, 'walls': (N, 4), 'columns': (K, 3),\n"
      "'wall_thickness_m': (N,) (NaN where a wall has none)}.\n"
      "Raises RuntimeError naming the file and field on a bad file.");
  m.def(
      "parse_structure_json",
      [](const std::string& text, const std::string& source) {
        return structure_to_dict(parse_structure_json_text(text, source));
      },
      py::arg("text"), py::arg("source") = "json", "Same as read_structure_json, from a JSON string.");
}
