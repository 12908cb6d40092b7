// The composed pipeline. process() releases the GIL while the C++ stages run,
// so pipelines in different Python threads run in parallel.
#include <pybind11/eigen.h>

#include "bevstruct/detect/detect.hpp"
#include "bevstruct/io/map_json.hpp"
#include "bevstruct/pipeline/pipeline.hpp"
#include "common.hpp"

namespace py = pybind11;
using namespace bevstruct;

namespace {

// A pose from Python: None, SE2, (x, y, yaw), a 4×4 or 3×4 homogeneous matrix.
struct PyPose {
  bool given = false;
  bool se3 = false;
  SE2d planar;
  Mat4<double> M = Mat4<double>::Identity();
};

PyPose parse_pose(py::handle pose) {
  PyPose p;
  if (pose.is_none()) return p;
  p.given = true;
  if (py::isinstance<SE2d>(pose)) {
    p.planar = pose.cast<SE2d>();
    return p;
  }
  py::array arr = py::array::ensure(pose);
  // Only numbers convert: a string or object array would make forcecast fail
  // with no Python error set (ensure() clears it), so refuse it here.
  const char kind = arr ? arr.dtype().kind() : 'O';
  if (kind != 'f' && kind != 'i' && kind != 'u' && kind != 'b')
    throw py::type_error("pose: expected None, SE2, (x, y, yaw) or a 4x4 / 3x4 matrix of numbers");
  auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(arr);
  if (!a) throw py::type_error("pose: cannot convert to a float64 array");
  if (a.ndim() == 1 && a.shape(0) == 3) {
    p.planar = SE2d(a.at(0), a.at(1), a.at(2));  // SE2 checks finiteness
    return p;
  }
  if (a.ndim() == 2 && (a.shape(0) == 4 || a.shape(0) == 3) && a.shape(1) == 4) {
    p.se3 = true;
    for (py::ssize_t r = 0; r < a.shape(0); ++r)
      for (int c = 0; c < 4; ++c) p.M(r, c) = a.at(r, c);
    return p;
  }
  std::string shape = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) shape += std::to_string(a.shape(i)) + (i + 1 < a.ndim() ? ", " : "");
  throw py::value_error("pose: expected shape (3,), (4, 4) or (3, 4), got " + shape + ")");
}

py::array_t<double> local_walls_array(const LocalFusionResult& r) {
  py::array_t<double> out({py::ssize_t(r.walls.size()), py::ssize_t(4)});
  for (std::size_t i = 0; i < r.walls.size(); ++i) {
    const Segment2d s = r.walls[i].segment();
    double* o = out.mutable_data(py::ssize_t(i), 0);
    o[0] = s.p1.x();
    o[1] = s.p1.y();
    o[2] = s.p2.x();
    o[3] = s.p2.y();
  }
  return out;
}

py::array_t<double> local_columns_array(const LocalFusionResult& r) {
  py::array_t<double> out({py::ssize_t(r.columns.size()), py::ssize_t(3)});
  for (std::size_t i = 0; i < r.columns.size(); ++i) {
    double* o = out.mutable_data(py::ssize_t(i), 0);
    o[0] = r.columns[i].center_m.x();
    o[1] = r.columns[i].center_m.y();
    o[2] = r.columns[i].radius_m;
  }
  return out;
}

py::dict timings_dict(const StageTimings& t) {
  py::dict d;
  d["flatten"] = t.flatten_ms;
  d["bev"] = t.bev_ms;
  d["detect"] = t.detect_ms;
  d["local_fusion"] = t.local_fusion_ms;
  d["global_fusion"] = t.global_fusion_ms;
  d["height"] = t.height_ms;
  d["free_space"] = t.free_space_ms;
  d["total"] = t.total_ms();
  return d;
}

}  // namespace

void define_pipeline(py::module_& m) {
  py::enum_<DetectorKind>(m, "DetectorKind", "Which detector the pipeline runs.")
      .value("HOUGH", DetectorKind::kHough)
      .value("LSD", DetectorKind::kLsd)
      .value("RANSAC", DetectorKind::kRansac)
      .value("YOLO", DetectorKind::kYolo);

  py::class_<HeightEvidenceConfig>(m, "HeightEvidenceConfig",
                                   "Height evidence of the map's walls (see height/height_evidence.hpp).")
      .def(py::init<>())
      .def_readwrite("enabled", &HeightEvidenceConfig::enabled, "measure each wall's tall / low length (off by default)")
      .def_readwrite("z_top_m", &HeightEvidenceConfig::z_top_m, "top of the height band, sensor frame [m]")
      .def_readwrite("tolerance_m", &HeightEvidenceConfig::tolerance_m, "slack of 'reaches the top' [m]")
      .def_readwrite("tolerance_per_m", &HeightEvidenceConfig::tolerance_per_m,
                     "more slack per metre of the sample's range [m/m]: one ring step")
      .def_readwrite("margin_m", &HeightEvidenceConfig::margin_m, "low = this far below the visible top, beyond the tolerance [m]")
      .def_readwrite("step_m", &HeightEvidenceConfig::step_m, "sampling step along a wall [m]")
      .def_readwrite("window_m", &HeightEvidenceConfig::window_m, "length of the stretch whose highest return is tested [m]")
      .def_readwrite("min_returns", &HeightEvidenceConfig::min_returns, "a stretch is low only with this many returns in its cells")
      .def_readwrite("every_n_frames", &HeightEvidenceConfig::every_n_frames,
                     "each wall is measured in every n-th frame (staggered by wall id), 1 = every frame")
      .def_readwrite("occluder_gap_m", &HeightEvidenceConfig::occluder_gap_m,
                     "> 0: cap a cell's visible top where something this much nearer returned above it in its "
                     "azimuth (occlusion-aware); 0 = off [m]")
      .def_readwrite("memory", &HeightEvidenceConfig::memory, "HeightMemoryConfig: the map-frame height memory")
      .def("validate", &HeightEvidenceConfig::validate);

  py::class_<PipelineConfig>(m, "PipelineConfig", "Every parameter of every stage (metres, radians).")
      .def(py::init<>())
      .def_readwrite("flatten", &PipelineConfig::flatten)
      .def_readwrite("bev", &PipelineConfig::bev)
      .def_property(
          "detector", [](const PipelineConfig& c) { return std::string(to_string(c.detector)); },
          [](PipelineConfig& c, py::object v) {
            if (py::isinstance<DetectorKind>(v))
              c.detector = v.cast<DetectorKind>();
            else if (py::isinstance<py::str>(v))
              c.detector = detector_kind_from_string(v.cast<std::string>());
            else
              throw py::type_error("detector: expected 'hough', 'lsd', 'ransac', 'yolo' or a DetectorKind");
          },
          "'hough' | 'lsd' | 'ransac' | 'yolo' (a DetectorKind is accepted too)")
      .def_readwrite("hough", &PipelineConfig::hough)
      .def_readwrite("lsd", &PipelineConfig::lsd)
      .def_readwrite("ransac", &PipelineConfig::ransac)
      .def_readwrite("yolo", &PipelineConfig::yolo)
      .def_readwrite("local", &PipelineConfig::local)
      .def_readwrite("global_", &PipelineConfig::global, "GlobalMapConfig (named global_ in Python)")
      .def_readwrite("height", &PipelineConfig::height)
      .def_readwrite("free_space", &PipelineConfig::free_space, "FreeSpaceConfig: the free space kept for the rooms")
      .def_readwrite("post", &PipelineConfig::post, "PostProcessConfig: the output stages")
      .def_readwrite("level_with_pose", &PipelineConfig::level_with_pose)
      .def("validate", &PipelineConfig::validate);

  py::class_<StageTimings>(m, "StageTimings", "Per-stage wall-clock time of one frame [ms].")
      .def_readonly("flatten_ms", &StageTimings::flatten_ms)
      .def_readonly("bev_ms", &StageTimings::bev_ms)
      .def_readonly("detect_ms", &StageTimings::detect_ms)
      .def_readonly("local_fusion_ms", &StageTimings::local_fusion_ms)
      .def_readonly("global_fusion_ms", &StageTimings::global_fusion_ms)
      .def_readonly("height_ms", &StageTimings::height_ms, "the height stage (0 unless height.enabled)")
      .def_readonly("free_space_ms", &StageTimings::free_space_ms, "the free-space grid (0 unless free_space.enabled)")
      .def_property_readonly("total_ms", &StageTimings::total_ms)
      .def("as_dict", &timings_dict);

  py::class_<FrameResult>(m, "FrameResult", "What one Pipeline.process call produced (arrays are copies).")
      .def_readonly("frame_index", &FrameResult::frame_index)
      .def_readonly("points_in", &FrameResult::points_in)
      .def_readonly("points_2d", &FrameResult::points_2d)
      .def_readonly("T_map_sensor", &FrameResult::T_map_sensor)
      .def_readonly("timings", &FrameResult::timings)
      .def_property_readonly("timings_ms", [](const FrameResult& r) { return timings_dict(r.timings); },
                             "dict stage -> ms (flatten, bev, detect, local_fusion, global_fusion, total)")
      .def_property_readonly("walls", [](const FrameResult& r) { return local_walls_array(r.local); },
                             "(N, 4) fused walls of this frame, sensor frame [m]")
      .def_property_readonly("columns", [](const FrameResult& r) { return local_columns_array(r.local); },
                             "(M, 3) fused columns (cx, cy, r), sensor frame [m]")
      .def_property_readonly("detections", [](const FrameResult& r) { return py_detail::detections_to_dict(r.detections); },
                             "raw detector output (dict of arrays, sensor frame)")
      .def_readonly("local", &FrameResult::local, "LocalFusionResult of this frame");

  py::class_<Pipeline>(m, "Pipeline",
                       "flatten -> BEV -> detect -> local fusion -> global fusion. Not thread-safe: one per thread.")
      .def(py::init([](const PipelineConfig& c) {
             return std::make_unique<Pipeline>(
                 c, c.detector == DetectorKind::kYolo ? py_detail::python_onnxruntime_factory() : YoloInferFactory{});
           }),
           py::arg("config") = PipelineConfig{})
      .def_property_readonly("config", &Pipeline::config)
      .def_property_readonly("detector_name", &Pipeline::detector_name)
      .def_property_readonly("detector_backend", &Pipeline::detector_backend,
                             "the YOLO detector's inference backend ('' for the classic detectors)")
      .def_property_readonly("detector_backend_reason", &Pipeline::detector_backend_reason,
                             "why that backend was chosen ('' for the classic detectors)")
      .def_property_readonly("frames", &Pipeline::frames)
      .def_property_readonly("free_space", &Pipeline::free_space, py::return_value_policy::reference_internal,
                             "The FreeSpaceGrid kept so far (a view; valid while the pipeline lives)")
      .def(
          "process",
          [](Pipeline& p, py::handle points, py::handle pose) -> const FrameResult& {
            const PyPose pp = parse_pose(pose);
            auto a = py_detail::float_matrix<float>(points, "points", 2, 64);
            const py::ssize_t cols = a.shape(1);
            if (cols == 2) {  // a planar scan: an SE(3) pose contributes its x, y and yaw
              const SE2d T = pp.se3 ? level_pose(pp.M).T_map_level : pp.planar;
              py::gil_scoped_release nogil;
              return p.process_2d(py_detail::as_points<float, 2>(a), T);
            }
            std::vector<Vec3f> xyz;
            std::span<const Vec3f> pts;
            if (cols == 3) {
              pts = py_detail::as_points<float, 3>(a);  // zero copy
            } else {
              xyz.resize(std::size_t(a.shape(0)));  // (N, 4+): one copy of x, y, z
              const float* s = a.data();
              for (py::ssize_t i = 0; i < a.shape(0); ++i) xyz[std::size_t(i)] = Vec3f(s[i * cols], s[i * cols + 1], s[i * cols + 2]);
              pts = std::span<const Vec3f>(xyz);
            }
            py::gil_scoped_release nogil;
            if (pp.se3) return p.process(pts, &pp.M);
            if (pp.given) return p.process(pts, pp.planar);
            return p.process(pts);
          },
          py::arg("points"), py::arg("pose") = py::none(), py::return_value_policy::copy,
          "points: (N, 2) 2D scan, or (N, 3+) x y z [...] in the sensor frame (float32 (N, 2)/(N, 3) read in "
          "place; float64 / strided / wider arrays copied once). pose: None (static sensor), SE2, (x, y, yaw) or "
          "a 4x4 / 3x4 T_map_sensor (SE(3): roll and pitch level the cloud). Returns a FrameResult (a copy).")
      .def("map", py::overload_cast<bool>(&Pipeline::map), py::arg("include_candidates") = false,
           "The StructuralMap so far (confirmed elements unless include_candidates).")
      .def(
          "map_json", [](Pipeline& p, bool cand, int indent) { return map_to_json_string(p.map(cand), indent); },
          py::arg("include_candidates") = false, py::arg("indent") = 1, "map.json text (CONTRACTS.md schema).")
      .def(
          "save_map",
          [](Pipeline& p, const std::string& json_path, const std::string& svg_path, const std::string& png_path,
             bool cand) {
            const StructuralMap m = p.map(cand);
            if (!json_path.empty()) write_map_json(m, json_path);
            if (!svg_path.empty()) save_map_svg(m, svg_path);
            if (!png_path.empty()) save_map_png(m, png_path);
          },
          py::arg("json_path") = "", py::arg("svg_path") = "", py::arg("png_path") = "",
          py::arg("include_candidates") = false, "Write map.json / map.svg / map.png (empty path = skip).")
      .def_property_readonly("bev", [](const Pipeline& p) { return py_detail::mat_to_array(p.bev()); },
                             "last BEV image, (H, W) uint8 copy")
      .def_property_readonly("points_2d", [](const Pipeline& p) { return py_detail::to_array<float, 2>(p.points_2d()); },
                             "last flattened points, (N, 2) float32 copy, sensor frame")
      .def_property_readonly("last", &Pipeline::last, py::return_value_policy::copy)
      .def("reset", &Pipeline::reset, "Forget the map and the frame counter.");
}
