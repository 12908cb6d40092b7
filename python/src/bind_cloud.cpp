// Flatten: sensor models, range images and clouds → 2D points.
#include <pybind11/eigen.h>

#include "bevstruct/cloud/flatten.hpp"
#include "bevstruct/cloud/scene_probe.hpp"
#include "bevstruct/cloud/sensor_model.hpp"
#include "common.hpp"

namespace py = pybind11;
using namespace bevstruct;

namespace {
// A range image of float (metres) or uint16/uint32 (units of range_scale).
std::vector<Vec2f> flatten_range(Flattener<float>& fl, const BeamLut<float>& lut, const py::array& range,
                                 double range_scale) {
  if (range.ndim() != 2)
    throw py::value_error("range: expected a 2-D range image (rows, cols), got ndim " + std::to_string(range.ndim()));
  const int rows = int(range.shape(0)), cols = int(range.shape(1));
  std::vector<Vec2f> out;
  auto run = [&](auto tag) {
    using R = decltype(tag);
    auto a = py::array_t<R, py::array::c_style>::ensure(range);  // copies only if strided
    fl.run_range_image(lut, std::span<const R>(a.data(), std::size_t(a.size())), rows, cols, range_scale, out);
  };
  const auto dt = range.dtype();
  if (dt.is(py::dtype::of<float>())) run(float{});
  else if (dt.is(py::dtype::of<double>())) run(double{});
  else if (dt.is(py::dtype::of<std::uint16_t>())) run(std::uint16_t{});
  else if (dt.is(py::dtype::of<std::uint32_t>())) run(std::uint32_t{});
  else
    throw py::type_error("range: expected float32, float64, uint16 or uint32, got dtype " + std::string(py::str(py::handle(dt))));
  return out;
}
}  // namespace

void define_cloud(py::module_& m) {
  py::class_<SensorModel>(m, "SensorModel", "Beam tables of a spinning LiDAR (angles in rad, lengths in m).")
      .def(py::init<>())
      .def_static("uniform", &SensorModel::uniform, py::arg("rows"), py::arg("columns"), py::arg("vfov_min_rad"),
                  py::arg("vfov_max_rad"), "Evenly spread beams, row 0 at vfov_max_rad.")
      .def_static("from_ouster_json", &SensorModel::from_ouster_json, py::arg("path"),
                  "Read an Ouster metadata JSON file.")
      .def_static("from_ouster_json_string", &SensorModel::from_ouster_json_string, py::arg("text"))
      .def_readwrite("altitude_rad", &SensorModel::altitude_rad)
      .def_readwrite("azimuth_offset_rad", &SensorModel::azimuth_offset_rad)
      .def_readwrite("columns", &SensorModel::columns)
      .def_readwrite("origin_to_beam_m", &SensorModel::origin_to_beam_m)
      .def_readwrite("T_sensor_lidar", &SensorModel::T_sensor_lidar)
      .def_property_readonly("rows", &SensorModel::rows)
      .def("validate", &SensorModel::validate);

  py::class_<FlattenConfig>(m, "FlattenConfig", "Parameters of the flatten stage (metres).")
      .def(py::init<>())
      .def_readwrite("z_min_m", &FlattenConfig::z_min_m)
      .def_readwrite("z_max_m", &FlattenConfig::z_max_m)
      .def_readwrite("min_range_m", &FlattenConfig::min_range_m)
      .def_readwrite("max_range_m", &FlattenConfig::max_range_m)
      .def_readwrite("vertical_filter", &FlattenConfig::vertical_filter)
      .def_readwrite("vertical_cell_m", &FlattenConfig::vertical_cell_m)
      .def_readwrite("min_vertical_span_m", &FlattenConfig::min_vertical_span_m)
      .def_readwrite("reach_top_filter", &FlattenConfig::reach_top_filter,
                     "keep only cells whose highest return reaches min(z_max_m, r tan(sensor_fov_up_rad)) - tol")
      .def_readwrite("sensor_fov_up_rad", &FlattenConfig::sensor_fov_up_rad,
                     "elevation of the highest beam [rad]; 0 = auto (beam table or the frame's highest return)")
      .def_readwrite("top_tolerance_m", &FlattenConfig::top_tolerance_m, "slack of the reach-top test [m]")
      .def_readwrite("top_tolerance_per_m", &FlattenConfig::top_tolerance_per_m,
                     "more slack per metre of range [m/m]: one ring step under the band's top")
      .def_readwrite("overhang_filter", &FlattenConfig::overhang_filter,
                     "drop cells with free space seen under them (lintels, shelf boards, ducts)")
      .def_readwrite("overhang_clear_m", &FlattenConfig::overhang_clear_m,
                     "a cell is tested when its lowest band return is this far above z_min_m [m]")
      .def_readwrite("overhang_gap_m", &FlattenConfig::overhang_gap_m,
                     "how much farther than the cell the returns under it must be [m]")
      .def("validate", &FlattenConfig::validate);

  py::class_<SceneProbeConfig>(m, "SceneProbeConfig", "Parameters of the scene probe (cloud/scene_probe.hpp).")
      .def(py::init<>())
      .def_readwrite("planar_z_m", &SceneProbeConfig::planar_z_m, "every |z| at most this: a 2D scan [m]")
      .def_readwrite("ring_min_range_m", &SceneProbeConfig::ring_min_range_m, "nearer returns do not measure rings [m]")
      .def_readwrite("elevation_bin_rad", &SceneProbeConfig::elevation_bin_rad, "elevation histogram bin [rad]")
      .def_readwrite("ring_min_fraction", &SceneProbeConfig::ring_min_fraction, "occupied-bin share of the returns")
      .def_readwrite("floor_bin_m", &SceneProbeConfig::floor_bin_m, "z histogram bin [m]")
      .def_readwrite("min_clearance_m", &SceneProbeConfig::min_clearance_m, "floor below -this, ceiling above +this [m]")
      .def_readwrite("min_surface_fraction", &SceneProbeConfig::min_surface_fraction,
                     "a floor or ceiling bin holds at least this share of the returns")
      .def_readwrite("min_surface_returns", &SceneProbeConfig::min_surface_returns, "... and this many returns")
      .def("validate", &SceneProbeConfig::validate);

  py::class_<SceneProbeResult>(m, "SceneProbeResult", "What the scene probe measured (levelled sensor frame, m, rad).")
      .def_readonly("frames", &SceneProbeResult::frames)
      .def_readonly("returns", &SceneProbeResult::returns)
      .def_readonly("posed", &SceneProbeResult::posed)
      .def_readonly("planar", &SceneProbeResult::planar)
      .def_readonly("rings", &SceneProbeResult::rings)
      .def_readonly("non_repetitive", &SceneProbeResult::non_repetitive)
      .def_readonly("elevation_min_rad", &SceneProbeResult::elevation_min_rad)
      .def_readonly("elevation_max_rad", &SceneProbeResult::elevation_max_rad)
      .def_readonly("top_gap_rad", &SceneProbeResult::top_gap_rad)
      .def_readonly("mean_gap_rad", &SceneProbeResult::mean_gap_rad)
      .def_readonly("floor_z_m", &SceneProbeResult::floor_z_m, "None when no floor was found")
      .def_readonly("floor_fraction", &SceneProbeResult::floor_fraction)
      .def_readonly("ceiling_z_m", &SceneProbeResult::ceiling_z_m, "None when no ceiling was found")
      .def_readonly("ceiling_fraction", &SceneProbeResult::ceiling_fraction)
      .def_readonly("azimuth_coverage_rad", &SceneProbeResult::azimuth_coverage_rad)
      .def_readonly("azimuth_step_rad", &SceneProbeResult::azimuth_step_rad)
      .def_readonly("range_median_m", &SceneProbeResult::range_median_m)
      .def_readonly("range_p90_m", &SceneProbeResult::range_p90_m);

  py::class_<SceneProbe>(m, "SceneProbe", "Measures the sensor and the building from a few frames.")
      .def(py::init<const SceneProbeConfig&>(), py::arg("config") = SceneProbeConfig{})
      .def_property_readonly("config", &SceneProbe::config)
      .def(
          "run",
          [](SceneProbe& probe, const py::list& frames, const py::object& poses) {
            // Each frame (N, 3+) float; float32 (N, 3) is read in place, anything else copied once.
            std::vector<py::array_t<float, py::array::c_style>> keep;
            std::vector<std::vector<Vec3f>> copies;
            std::vector<std::span<const Vec3f>> spans;
            keep.reserve(frames.size());
            copies.reserve(frames.size());
            for (std::size_t f = 0; f < frames.size(); ++f) {
              const std::string name = "frames[" + std::to_string(f) + "]";
              auto a = py_detail::float_matrix<float>(frames[f], name.c_str(), 3, 64);
              if (a.shape(1) == 3) {
                spans.push_back(py_detail::as_points<float, 3>(a));
                keep.push_back(std::move(a));
              } else {
                std::vector<Vec3f>& xyz = copies.emplace_back(std::size_t(a.shape(0)));
                const float* s = a.data();
                for (py::ssize_t i = 0; i < a.shape(0); ++i)
                  xyz[std::size_t(i)] = Vec3f(s[i * a.shape(1)], s[i * a.shape(1) + 1], s[i * a.shape(1) + 2]);
                spans.emplace_back(xyz);
              }
            }
            std::vector<std::optional<Mat4<double>>> T;
            if (!poses.is_none()) {
              const py::list pl = poses.cast<py::list>();
              if (pl.size() != frames.size())
                throw py::value_error("poses: " + std::to_string(pl.size()) + " poses for " +
                                      std::to_string(frames.size()) + " frames");
              for (std::size_t f = 0; f < pl.size(); ++f) {
                if (pl[f].is_none()) {
                  T.emplace_back();
                  continue;
                }
                auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(pl[f]);
                if (!a || a.ndim() != 2 || a.shape(0) != 4 || a.shape(1) != 4)
                  throw py::value_error("poses[" + std::to_string(f) + "]: expected a 4x4 T_map_sensor or None");
                T.emplace_back(Eigen::Map<const Eigen::Matrix<double, 4, 4, Eigen::RowMajor>>(a.data()));
              }
            }
            py::gil_scoped_release rel;
            return probe.run(spans, T);
          },
          py::arg("frames"), py::arg("poses") = py::none(),
          "frames: list of (N, 3 or more) x y z [...] clouds, sensor frame; poses: None or a list of 4x4 "
          "T_map_sensor (or None) a frame. Returns a SceneProbeResult.");

  py::class_<BeamLut<float>>(m, "BeamLut", "Per-pixel lookup table of a SensorModel.")
      .def(py::init<const SensorModel&>(), py::arg("model"))
      .def_property_readonly("rows", &BeamLut<float>::rows)
      .def_property_readonly("cols", &BeamLut<float>::cols);

  py::class_<Flattener<float>>(m, "Flattener", "Flatten stage: 3D → 2D points in the z band (float32).")
      .def(py::init<const FlattenConfig&>(), py::arg("config") = FlattenConfig{})
      .def_property_readonly("config", &Flattener<float>::config)
      .def(
          "flatten_points",
          [](Flattener<float>& fl, py::handle pts) {
            // (N, 3+) float: the first three columns are x, y, z. float32 (N, 3)
            // C-contiguous is read in place; anything else is copied once.
            auto in = py_detail::float_matrix<float>(pts, "points", 3, 64);
            std::vector<Vec2f> out;
            if (in.shape(1) == 3) {
              fl.run(py_detail::as_points<float, 3>(in), out);
            } else {
              std::vector<Vec3f> xyz(in.shape(0));
              const float* s = in.data();
              for (py::ssize_t i = 0; i < in.shape(0); ++i) xyz[i] = Vec3f(s[i * in.shape(1)], s[i * in.shape(1) + 1], s[i * in.shape(1) + 2]);
              fl.run(std::span<const Vec3f>(xyz), out);
            }
            return py_detail::to_array<float, 2>(out);
          },
          py::arg("points"), "(N, 3 or more) x y z [...] -> (M, 2) float32 x y.")
      .def(
          "flatten_range_image",
          [](Flattener<float>& fl, const BeamLut<float>& lut, py::array range, double range_scale) {
            return py_detail::to_array<float, 2>(flatten_range(fl, lut, range, range_scale));
          },
          py::arg("lut"), py::arg("range"), py::arg("range_scale") = 1.0,
          "(rows, cols) range image (0 = no return), range_scale metres per unit -> (M, 2) float32.");

  m.def(
      "unproject_range_image",
      [](const BeamLut<float>& lut, py::array range, double range_scale) {
        auto a = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(range);
        if (!a || a.ndim() != 2) throw py::value_error("range: expected a 2-D range image");
        if (a.shape(0) != lut.rows() || a.shape(1) != lut.cols())
          throw py::value_error("range: image is " + std::to_string(a.shape(0)) + "x" + std::to_string(a.shape(1)) +
                                " but the beam table is " + std::to_string(lut.rows()) + "x" + std::to_string(lut.cols()));
        std::vector<Vec3f> out;
        Flattener<float>::unproject(lut, std::span<const float>(a.data(), std::size_t(a.size())), range_scale, out);
        return py_detail::to_array<float, 3>(out);
      },
      py::arg("lut"), py::arg("range"), py::arg("range_scale") = 1.0, "Range image -> (N, 3) float32 points.");
}
