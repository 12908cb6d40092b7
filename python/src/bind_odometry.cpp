// The 2D scan matcher (odometry/scan_matcher_2d.hpp): poses for 2D laser
// scans that come without them.
#include "bevstruct/odometry/scan_matcher_2d.hpp"
#include "common.hpp"

namespace py = pybind11;
using namespace bevstruct;

void define_odometry(py::module_& m) {
#define BS_RW(field, doc) .def_readwrite(#field, &ScanMatcher2DConfig::field, doc)
  py::class_<ScanMatcher2DConfig>(m, "ScanMatcher2DConfig",
                                  "Parameters of the 2D scan matcher (see odometry/scan_matcher_2d.hpp).")
      .def(py::init<>())
      BS_RW(voxel_m, "scan thinning and map cell [m], > 0")
      BS_RW(min_range_m, "scan points closer than this are dropped [m]")
      BS_RW(max_range_m, "and farther than this [m]")
      BS_RW(max_correspondence_m, "a scan point's map neighbour must be this close [m], > voxel_m")
      BS_RW(normal_radius_m, "neighbours of a map point that give its line [m], > voxel_m")
      BS_RW(max_planarity, "smallest / largest scatter eigenvalue of a usable neighbourhood, in (0, 1]")
      BS_RW(huber_m, "Huber threshold of the point-to-line residual [m]")
      BS_RW(max_iterations, "Gauss-Newton iterations per scan")
      BS_RW(convergence_m, "stop when the translation step is below this [m]")
      BS_RW(convergence_rad, "and the rotation step below this [rad]")
      BS_RW(min_correspondences, "fewer matched points: the scan keeps its prediction, >= 3")
      BS_RW(recover_rms_m, "an RMS residual over this starts the rotation search [m]")
      BS_RW(recover_step_rad, "the rotation search's step [rad]")
      BS_RW(recover_max_rad, "its largest turn [rad] (0 = no search)")
      BS_RW(keyframe_distance_m, "a scan this far from the last keyframe is added to the map [m]")
      BS_RW(keyframe_angle_rad, "or turned this much [rad]")
      BS_RW(map_radius_m, "map points farther than this from the newest keyframe are dropped [m]")
      .def("validate", &ScanMatcher2DConfig::validate);
#undef BS_RW

  py::class_<ScanMatcher2D>(m, "ScanMatcher2D",
                            "Scan-to-map point-to-line ICP for 2D scans; the first scan is the map frame's origin.")
      .def(py::init<const ScanMatcher2DConfig&>(), py::arg("config") = ScanMatcher2DConfig{})
      .def_property_readonly("config", &ScanMatcher2D::config)
      .def_property_readonly("scans", &ScanMatcher2D::scans, "scans registered since the last reset")
      .def_property_readonly("map_size", &ScanMatcher2D::map_size, "points in the local map")
      .def("reset", &ScanMatcher2D::reset, "Forgets the map and the motion.")
      .def(
          "run",
          [](ScanMatcher2D& sm, py::handle points) {
            const auto a = py_detail::float_matrix<float>(points, "points", 2, 2);  // float32 C-contiguous: zero copy
            const std::span<const Vec2f> scan = py_detail::as_points<float, 2>(a);
            ScanMatch2D r;
            {
              py::gil_scoped_release nogil;
              r = sm.run(scan);
            }
            py::dict d;
            d["pose"] = py::make_tuple(r.T_map_sensor.x_m, r.T_map_sensor.y_m, r.T_map_sensor.yaw_rad);
            d["matched"] = r.matched;
            d["keyframe"] = r.keyframe;
            d["recovered"] = r.recovered;
            d["iterations"] = r.iterations;
            d["correspondences"] = r.correspondences;
            d["inliers"] = r.inliers;
            d["rms_m"] = r.rms_m;
            return d;
          },
          py::arg("points"),
          "Registers one scan, (N, 2) float points [m] in the sensor frame. Returns a dict: pose (x, y, yaw) "
          "in the map frame, matched (False: too few correspondences, the pose is the constant-velocity "
          "prediction), keyframe, recovered (the pose came from the rotation search), iterations, "
          "correspondences, inliers, rms_m. Raises ValueError on a non-finite point or a first scan too "
          "sparse to start a map.");
}
