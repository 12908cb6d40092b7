// Simulator: scenes, floor plans, the four scenarios, the LiDAR and the
// sequence writer. Arrays returned are new numpy arrays (copies of the C++
// buffers); the long-running calls release the GIL.
#include <pybind11/eigen.h>
#include <pybind11/stl/filesystem.h>

#include "bevstruct/sim/bev_samples.hpp"
#include "bevstruct/sim/floorplan.hpp"
#include "bevstruct/sim/lidar.hpp"
#include "bevstruct/sim/scenarios.hpp"
#include "bevstruct/sim/scene.hpp"
#include "bevstruct/sim/visibility.hpp"
#include "common.hpp"

namespace py = pybind11;
using namespace bevstruct;
using namespace bevstruct::sim;

namespace {
template <class T>
py::array_t<T> vec_to_array(const std::vector<T>& v, int rows, int cols) {
  py::array_t<T> a({py::ssize_t(rows), py::ssize_t(cols)});
  std::memcpy(a.mutable_data(), v.data(), v.size() * sizeof(T));
  return a;
}

py::array_t<float> points_to_array(const std::vector<Eigen::Vector4f>& pts) {
  py::array_t<float> a({py::ssize_t(pts.size()), py::ssize_t(4)});
  if (!pts.empty()) std::memcpy(a.mutable_data(), pts.data(), pts.size() * sizeof(Eigen::Vector4f));
  return a;
}

py::dict frame_to_dict(const SimFrame& f) {
  py::dict d;
  d["points"] = points_to_array(f.points);
  d["range_m"] = vec_to_array(f.range_m, f.rows, f.cols);
  d["intensity"] = vec_to_array(f.intensity, f.rows, f.cols);
  d["surface"] = vec_to_array(f.surface, f.rows, f.cols);
  d["flags"] = vec_to_array(f.flags, f.rows, f.cols);
  d["prism"] = vec_to_array(f.prism, f.rows, f.cols);
  d["face"] = vec_to_array(f.face, f.rows, f.cols);
  py::array_t<std::int32_t> pix(py::ssize_t(f.point_pixel.size()));
  if (!f.point_pixel.empty()) std::memcpy(pix.mutable_data(), f.point_pixel.data(), f.point_pixel.size() * 4);
  d["point_pixel"] = pix;
  d["time_s"] = f.time_s;
  return d;
}

py::array_t<double> poses_to_array(const std::vector<Eigen::Matrix4d>& T) {
  py::array_t<double> a({py::ssize_t(T.size()), py::ssize_t(4), py::ssize_t(4)});
  auto m = a.mutable_unchecked<3>();
  for (std::size_t i = 0; i < T.size(); ++i)
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) m(py::ssize_t(i), r, c) = T[i](r, c);
  return a;
}

py::dict gt_to_dict(const GroundTruth& gt) {
  return py::module_::import("json").attr("loads")(ground_truth_to_json(gt, -1));
}

Eigen::Matrix4d pose_arg(const Eigen::Matrix4d& T) {
  BEVSTRUCT_CHECK(T.allFinite(), "T_map_sensor must be a finite 4x4 matrix");
  return T;
}

// (M, 9) float64: class, then the 4 corners normalised by the image side.
py::array_t<double> labels_to_array(const std::vector<ObbLabel>& labels, int n) {
  py::array_t<double> a({py::ssize_t(labels.size()), py::ssize_t(9)});
  auto v = a.mutable_unchecked<2>();
  for (std::size_t i = 0; i < labels.size(); ++i) {
    v(py::ssize_t(i), 0) = labels[i].cls;
    for (int k = 0; k < 4; ++k) {
      v(py::ssize_t(i), 1 + 2 * k) = labels[i].corners_px[std::size_t(k)].x() / n;
      v(py::ssize_t(i), 2 + 2 * k) = labels[i].corners_px[std::size_t(k)].y() / n;
    }
  }
  return a;
}

py::dict info_to_dict(const YoloSampleInfo& d) {
  py::dict o;
  o["scene_kind"] = d.scene_kind;
  o["scene_id"] = d.scene_id;
  o["sensor"] = d.sensor;
  o["range_noise_sigma_m"] = d.range_noise_sigma_m;
  o["T_map_sensor"] = d.T_map_sensor;
  o["bev_resolution_m_per_px"] = d.sample.bev_resolution_m_per_px;
  o["crop_half_extent_m"] = d.sample.crop_half_extent_m;
  o["rotation_rad"] = d.sample.rotation_rad;
  o["dilation_px"] = d.sample.dilation_px;
  o["speckle_per_m2"] = d.sample.speckle_per_m2;
  o["sector_dropouts"] = d.sample.sector_dropouts;
  o["image_size_px"] = d.sample.image_size_px;
  o["z_band_m"] = py::make_tuple(d.sample.flatten.z_min_m, d.sample.flatten.z_max_m);
  o["reach_top_filter"] = d.sample.flatten.reach_top_filter;
  return o;
}

std::vector<FloorPlan> plans_from_json(const std::vector<std::string>& texts) {
  std::vector<FloorPlan> v;
  for (const auto& t : texts) v.push_back(FloorPlan::from_json_string(t));
  return v;
}
}  // namespace

void define_sim(py::module_& m) {
  py::module_ s = m.def_submodule("sim", "LiDAR scene simulator (C++).");

  py::enum_<PrimitiveKind>(s, "PrimitiveKind")
      .value("WALL", PrimitiveKind::kWall)
      .value("COLUMN", PrimitiveKind::kColumn)
      .value("FURNITURE", PrimitiveKind::kFurniture)
      .value("VEHICLE", PrimitiveKind::kVehicle)
      .value("OTHER", PrimitiveKind::kOther);
  py::enum_<Material>(s, "Material").value("OPAQUE", Material::kOpaque).value("GLASS", Material::kGlass);
  py::enum_<HitSurface>(s, "HitSurface")
      .value("NONE", HitSurface::kNone)
      .value("SIDE", HitSurface::kSide)
      .value("CAP", HitSurface::kCap)
      .value("FLOOR", HitSurface::kFloor)
      .value("CEILING", HitSurface::kCeiling)
      .value("PEDESTRIAN", HitSurface::kPedestrian);
  s.attr("RAY_REFLECTED") = int(kRayReflected);
  s.attr("RAY_GLASS_RETURN") = int(kRayGlassReturn);
  s.attr("RAY_THROUGH_GLASS") = int(kRayThroughGlass);
  s.attr("RAY_DROPPED") = int(kRayDropped);

  py::class_<GlassOptics>(s, "GlassOptics", "Glass pane optics (probabilities).")
      .def(py::init<>())
      .def_readwrite("return_prob", &GlassOptics::return_prob)
      .def_readwrite("reflect_prob_normal", &GlassOptics::reflect_prob_normal)
      .def_readwrite("reflect_prob_grazing", &GlassOptics::reflect_prob_grazing)
      .def("validate", &GlassOptics::validate);

  py::class_<Pedestrian>(s, "Pedestrian", "A cylinder walking back and forth between a_m and b_m.")
      .def(py::init<>())
      .def_readwrite("a_m", &Pedestrian::a_m)
      .def_readwrite("b_m", &Pedestrian::b_m)
      .def_readwrite("speed_mps", &Pedestrian::speed_mps)
      .def_readwrite("phase", &Pedestrian::phase)
      .def_readwrite("radius_m", &Pedestrian::radius_m)
      .def_readwrite("height_m", &Pedestrian::height_m)
      .def("position_at", &Pedestrian::position_at, py::arg("t_s"));

  py::class_<Scene>(s, "Scene", "Extruded prisms + pedestrians + floor/ceiling; call build_index() after adding.")
      .def(py::init<>())
      .def_readwrite("floor_z_m", &Scene::floor_z_m)
      .def_readwrite("ceiling_z_m", &Scene::ceiling_z_m)
      .def(
          "add_wall",
          [](Scene& sc, const Vec2d& p1, const Vec2d& p2, double thickness_m, double z_min_m, double z_max_m,
             bool glass, int source_id) {
            return sc.add_wall(Segment2d(p1, p2), thickness_m, z_min_m, z_max_m,
                               glass ? Material::kGlass : Material::kOpaque, 0.6f, source_id);
          },
          py::arg("p1"), py::arg("p2"), py::arg("thickness_m"), py::arg("z_min_m") = 0.0, py::arg("z_max_m") = 2.8,
          py::arg("glass") = false, py::arg("source_id") = -1, "Box around the centre line p1→p2 (metres). Returns the prism index.")
      .def("add_box", &Scene::add_box, py::arg("center_m"), py::arg("half_size_m"), py::arg("yaw_rad"), py::arg("z_min_m"),
           py::arg("z_max_m"), py::arg("kind"), py::arg("material") = Material::kOpaque, py::arg("reflectivity") = 0.5f,
           py::arg("source_id") = -1)
      .def("add_disc", &Scene::add_disc, py::arg("center_m"), py::arg("radius_m"), py::arg("z_min_m"), py::arg("z_max_m"),
           py::arg("kind"), py::arg("material") = Material::kOpaque, py::arg("reflectivity") = 0.5f,
           py::arg("source_id") = -1)
      .def("add_pedestrian", &Scene::add_pedestrian, py::arg("pedestrian"))
      .def("set_glass_optics", &Scene::set_glass_optics, py::arg("prism"), py::arg("optics"))
      .def("build_index", &Scene::build_index, py::arg("cell_m") = 0.0, "2D grid; cell_m = 0 picks it from the scene density.")
      .def_property_readonly("indexed", &Scene::indexed)
      .def_property_readonly("num_prisms", [](const Scene& sc) { return sc.prisms().size(); })
      .def_property_readonly("num_faces", [](const Scene& sc) { return sc.faces().size(); })
      .def_property_readonly("cell_m", &Scene::cell_m)
      .def("clearance", &Scene::clearance, py::arg("p"), py::arg("max_m"), py::arg("z_lo") = -1e9, py::arg("z_hi") = 1e9,
           "Distance from p to the nearest footprint overlapping [z_lo, z_hi], capped at max_m [m].")
      .def(
          "faces",
          [](const Scene& sc) {
            py::array_t<double> a({py::ssize_t(sc.faces().size()), py::ssize_t(4)});
            auto v = a.mutable_unchecked<2>();
            for (std::size_t i = 0; i < sc.faces().size(); ++i) {
              const Face& f = sc.faces()[i];
              v(py::ssize_t(i), 0) = f.a.x();
              v(py::ssize_t(i), 1) = f.a.y();
              v(py::ssize_t(i), 2) = f.b.x();
              v(py::ssize_t(i), 3) = f.b.y();
            }
            return a;
          },
          "(F, 4) float64 face endpoints x1 y1 x2 y2 (a copy).")
      .def(
          "prism_kinds", [](const Scene& sc) {
            std::vector<int> k;
            for (const Prism& p : sc.prisms()) k.push_back(int(p.kind));
            return k;
          },
          "PrimitiveKind of every prism, as ints.")
      .def(
          "cast",
          [](Scene& sc, const Vec3d& origin, const Vec3d& direction, double t_max, bool use_grid) {
            BEVSTRUCT_CHECK(origin.allFinite() && direction.allFinite() && direction.norm() > 0,
                            "cast: origin and direction must be finite, direction non-zero");
            RayCaster rc(sc);
            const RayHit h = rc.cast(origin, direction.normalized(), 0.0, t_max, {}, use_grid);
            return py::make_tuple(h.hit() ? h.t : std::numeric_limits<double>::infinity(), int(h.surface), h.prism, h.face);
          },
          py::arg("origin"), py::arg("direction"), py::arg("t_max") = 100.0, py::arg("use_grid") = true,
          "One ray at time 0 → (range, HitSurface int, prism, face).");

  py::class_<FloorPlan>(s, "FloorPlan", "Walls as centre lines, columns, boxes, pedestrians (external-plan JSON).")
      .def(py::init<>())
      .def_static("from_json", &FloorPlan::from_json_string, py::arg("text"), "Parse the external-plan JSON text.")
      .def_static("from_json_file", &FloorPlan::from_json_file, py::arg("path"))
      .def("to_json", &FloorPlan::to_json, py::arg("indent") = 1)
      .def("build_scene", &FloorPlan::build_scene, py::arg("cell_m") = 0.0)
      .def(
          "add_door", [](FloorPlan& p, const Vec2d& a, const Vec2d& b) { return p.add_door(Segment2d(a, b)); },
          py::arg("p1"), py::arg("p2"), "Cut a door into the walls the segment lies on; returns walls cut.")
      .def_readwrite("ceiling_height_m", &FloorPlan::ceiling_height_m)
      .def_readwrite("pedestrians", &FloorPlan::pedestrians)
      .def_property_readonly("num_walls", [](const FloorPlan& p) { return p.walls.size(); })
      .def_property_readonly("num_boxes", [](const FloorPlan& p) { return p.boxes.size(); })
      .def_property_readonly("num_columns", [](const FloorPlan& p) { return p.columns.size(); });

  s.def(
      "generate_floor_plan",
      [](const std::string& kind, std::uint64_t seed, double clutter, double glass_prob, double non_manhattan_prob,
         double column_prob, int pedestrians) {
        ProceduralPlanConfig c;
        c.kind = kind;
        c.seed = seed;
        c.clutter = clutter;
        c.glass_prob = glass_prob;
        c.non_manhattan_prob = non_manhattan_prob;
        c.column_prob = column_prob;
        c.pedestrians = pedestrians;
        return generate_floor_plan(c);
      },
      py::arg("kind") = "office", py::arg("seed") = 0, py::arg("clutter") = 1.0, py::arg("glass_prob") = 0.3,
      py::arg("non_manhattan_prob") = 0.3, py::arg("column_prob") = 0.3, py::arg("pedestrians") = 2,
      "A procedural plan: kind 'office' (rooms off a corridor) or 'garage' (column grid, cars).");

  py::class_<LidarConfig>(s, "LidarConfig", "Sensor and measurement model (metres, radians).")
      .def(py::init<>())
      .def_static("preset", &LidarConfig::preset, py::arg("name"), "os2-32, os2-64, os2-128, vlp16, os1-64 or laser-2d")
      .def_readwrite("model", &LidarConfig::model)
      .def_readwrite("min_range_m", &LidarConfig::min_range_m)
      .def_readwrite("max_range_m", &LidarConfig::max_range_m)
      .def_readwrite("range_noise_sigma_m", &LidarConfig::range_noise_sigma_m)
      .def_readwrite("dropout_prob", &LidarConfig::dropout_prob)
      .def_readwrite("mount_height_m", &LidarConfig::mount_height_m)
      .def_readwrite("max_glass_events", &LidarConfig::max_glass_events)
      .def_readwrite("use_grid", &LidarConfig::use_grid)
      .def_readwrite("seed", &LidarConfig::seed)
      .def("validate", &LidarConfig::validate);

  py::class_<VisibilityConfig>(s, "VisibilityConfig", "The visible-face ground-truth rule (see visibility.hpp).")
      .def(py::init<>())
      .def_readwrite("z_min_m", &VisibilityConfig::z_min_m)
      .def_readwrite("z_max_m", &VisibilityConfig::z_max_m)
      .def_readwrite("max_range_m", &VisibilityConfig::max_range_m)
      .def_readwrite("bin_m", &VisibilityConfig::bin_m)
      .def_readwrite("min_hits_per_bin", &VisibilityConfig::min_hits_per_bin)
      .def_readwrite("max_gap_m", &VisibilityConfig::max_gap_m)
      .def_readwrite("min_length_m", &VisibilityConfig::min_length_m)
      .def_readwrite("min_column_hits", &VisibilityConfig::min_column_hits)
      .def_readwrite("include_glass", &VisibilityConfig::include_glass)
      .def("validate", &VisibilityConfig::validate);

  py::class_<LidarSimulator>(s, "LidarSimulator", "Ray-casts one scan per call along the BeamLut directions.")
      .def(py::init<const LidarConfig&>(), py::arg("config") = LidarConfig{})
      .def_property_readonly("config", &LidarSimulator::config)
      .def(
          "scan",
          [](LidarSimulator& sim, const Scene& scene, const Eigen::Matrix4d& T, double time_s, std::uint64_t frame_index) {
            SimFrame f;
            {
              py::gil_scoped_release rel;
              sim.run(scene, pose_arg(T), time_s, frame_index, f);
            }
            return frame_to_dict(f);
          },
          py::arg("scene"), py::arg("T_map_sensor"), py::arg("time_s") = 0.0, py::arg("frame_index") = 0,
          "One scan → dict: points (N, 4) float32 x y z intensity (sensor frame); range_m, intensity (rows, cols) "
          "float32; surface, flags (rows, cols) uint8; prism, face (rows, cols) int32; point_pixel (N,) int32. All copies.");

  py::class_<Scenario>(s, "Scenario", "A benchmark scenario: plan, scene and trajectory.")
      .def_readonly("name", &Scenario::name)
      .def_readonly("seed", &Scenario::seed)
      .def_readonly("plan", &Scenario::plan)
      .def_readonly("scene", &Scenario::scene)
      .def_readonly("rate_hz", &Scenario::rate_hz)
      .def_property_readonly("poses", [](const Scenario& sc) { return poses_to_array(sc.T_map_sensor); },
                             "(F, 4, 4) float64 T_map_sensor (a copy).")
      .def("time_s", &Scenario::time_s, py::arg("i"))
      .def("__len__", &Scenario::size);

  s.def("scenario_names", &scenario_names);
  s.def("make_scenario", &make_scenario, py::arg("name"), py::arg("seed") = 0, py::arg("frames") = 0,
        py::arg("mount_height_m") = 0.7, "garage, corridor, laboratory or hallway; frames <= 0 = the default (>= 100).");
  s.def(
      "trajectory_along",
      [](const std::vector<Vec2d>& waypoints, int frames, double mount_height_m, bool closed) {
        return poses_to_array(trajectory_along(waypoints, frames, mount_height_m, closed));
      },
      py::arg("waypoints"), py::arg("frames"), py::arg("mount_height_m") = 0.7, py::arg("closed") = false,
      "Evenly spaced level poses along a polyline → (F, 4, 4).");

  s.def(
      "simulate_to_disk",
      [](const Scenario& sc, const LidarConfig& lidar, const std::filesystem::path& out, const VisibilityConfig& vis) {
        SimulationSummary sum;
        {
          py::gil_scoped_release rel;
          sum = simulate_scenario_to_disk(sc, lidar, out, vis);
        }
        py::dict d;
        d["frames"] = sum.frames;
        d["points"] = sum.points;
        d["ground_truth"] = gt_to_dict(sum.ground_truth);
        return d;
      },
      py::arg("scenario"), py::arg("lidar"), py::arg("out_dir"), py::arg("visibility") = VisibilityConfig{},
      "Simulate every frame and write velodyne/, poses.txt, gt.json, plan.json, sim.json.");

  s.def(
      "custom_scenario",
      [](const FloorPlan& plan, const py::array_t<double>& poses, const std::string& name, double rate_hz) {
        BEVSTRUCT_CHECK(poses.ndim() == 3 && poses.shape(1) == 4 && poses.shape(2) == 4,
                        "poses: expected shape (F, 4, 4)");
        BEVSTRUCT_CHECK(rate_hz > 0, "rate_hz must be > 0");
        Scenario sc;
        sc.name = name;
        sc.plan = plan;
        sc.scene = plan.build_scene();
        sc.rate_hz = rate_hz;
        auto v = poses.unchecked<3>();
        for (py::ssize_t i = 0; i < poses.shape(0); ++i) {
          Eigen::Matrix4d T;
          for (int r = 0; r < 4; ++r)
            for (int c = 0; c < 4; ++c) T(r, c) = v(i, r, c);
          sc.T_map_sensor.push_back(pose_arg(T));
        }
        return sc;
      },
      py::arg("plan"), py::arg("poses"), py::arg("name") = "custom", py::arg("rate_hz") = 10.0,
      "A scenario from any floor plan and a (F, 4, 4) trajectory.");

  py::class_<BevSampleConfig>(s, "BevSampleConfig", "How one YOLO sample is rendered and labelled (see bev_samples.hpp).")
      .def(py::init<>())
      .def_readwrite("image_size_px", &BevSampleConfig::image_size_px)
      .def_readwrite("crop_half_extent_m", &BevSampleConfig::crop_half_extent_m)
      .def_readwrite("bev_resolution_m_per_px", &BevSampleConfig::bev_resolution_m_per_px)
      .def_readwrite("rotation_rad", &BevSampleConfig::rotation_rad)
      .def_readwrite("dilation_px", &BevSampleConfig::dilation_px)
      .def_readwrite("flatten", &BevSampleConfig::flatten)
      .def_readwrite("speckle_per_m2", &BevSampleConfig::speckle_per_m2)
      .def_readwrite("sector_dropouts", &BevSampleConfig::sector_dropouts)
      .def_readwrite("sector_width_rad", &BevSampleConfig::sector_width_rad)
      .def_readwrite("max_gap_m", &BevSampleConfig::max_gap_m)
      .def_readwrite("min_wall_points", &BevSampleConfig::min_wall_points)
      .def_readwrite("min_wall_length_m", &BevSampleConfig::min_wall_length_m)
      .def_readwrite("min_column_points", &BevSampleConfig::min_column_points)
      .def_readwrite("min_box_px", &BevSampleConfig::min_box_px)
      .def_readwrite("label_glass", &BevSampleConfig::label_glass)
      .def_property_readonly("bev_side_px", &BevSampleConfig::bev_side_px)
      .def("validate", &BevSampleConfig::validate);

  py::class_<YoloDatasetConfig>(s, "YoloDatasetConfig", "Randomisation of a YOLO dataset (sample i = f(seed, i)).")
      .def(py::init<>())
      .def_readwrite("sample", &YoloDatasetConfig::sample)
      .def_readwrite("bev_resolutions_m_per_px", &YoloDatasetConfig::bev_resolutions_m_per_px)
      .def_readwrite("crop_half_extents_m", &YoloDatasetConfig::crop_half_extents_m)
      .def_readwrite("sensors", &YoloDatasetConfig::sensors)
      .def_readwrite("noise_sigma_min_m", &YoloDatasetConfig::noise_sigma_min_m)
      .def_readwrite("noise_sigma_max_m", &YoloDatasetConfig::noise_sigma_max_m)
      .def_readwrite("dropout_max", &YoloDatasetConfig::dropout_max)
      .def_readwrite("dilation_prob", &YoloDatasetConfig::dilation_prob)
      .def_readwrite("speckle_max_per_m2", &YoloDatasetConfig::speckle_max_per_m2)
      .def_readwrite("sector_dropout_prob", &YoloDatasetConfig::sector_dropout_prob)
      .def_readwrite("garage_prob", &YoloDatasetConfig::garage_prob)
      .def_readwrite("external_prob", &YoloDatasetConfig::external_prob)
      .def_readwrite("frames_per_scene", &YoloDatasetConfig::frames_per_scene)
      .def_readwrite("mount_height_min_m", &YoloDatasetConfig::mount_height_min_m)
      .def_readwrite("mount_height_max_m", &YoloDatasetConfig::mount_height_max_m)
      .def_readwrite("planar_height_min_m", &YoloDatasetConfig::planar_height_min_m)
      .def_readwrite("planar_height_max_m", &YoloDatasetConfig::planar_height_max_m)
      .def_readwrite("floor_band_prob", &YoloDatasetConfig::floor_band_prob)
      .def_readwrite("band_wide_m", &YoloDatasetConfig::band_wide_m)
      .def_readwrite("band_narrow_m", &YoloDatasetConfig::band_narrow_m)
      .def_readwrite("narrow_up_rad", &YoloDatasetConfig::narrow_up_rad)
      .def_readwrite("ceiling_clearance_m", &YoloDatasetConfig::ceiling_clearance_m)
      .def_readwrite("seed", &YoloDatasetConfig::seed)
      .def("validate", &YoloDatasetConfig::validate);

  s.def(
      "render_bev_sample",
      [](const Scene& scene, const Eigen::Matrix4d& T, const LidarConfig& lidar, const BevSampleConfig& cfg,
         double time_s, std::uint64_t frame_index, std::uint64_t seed) {
        BevSample smp;
        {
          py::gil_scoped_release rel;
          LidarSimulator sim(lidar);
          SimFrame f;
          sim.run(scene, pose_arg(T), time_s, frame_index, f);
          BevSampleRenderer r;
          r.run(scene, f, T, cfg, seed, smp);
        }
        return py::make_tuple(py_detail::mat_to_array(smp.image), labels_to_array(smp.labels, cfg.image_size_px));
      },
      py::arg("scene"), py::arg("T_map_sensor"), py::arg("lidar"), py::arg("config") = BevSampleConfig{},
      py::arg("time_s") = 0.0, py::arg("frame_index") = 0, py::arg("seed") = 0,
      "Simulate one scan and render it → (image (N, N) uint8, labels (M, 9) float64: class, x1 y1 .. x4 y4 in 0..1 "
      "(unclamped)).");

  py::class_<YoloSampleGenerator>(s, "YoloSampleGenerator", "Sample i of a YOLO dataset (deterministic).")
      .def(py::init([](const YoloDatasetConfig& cfg, const std::vector<std::string>& plans) {
             return new YoloSampleGenerator(cfg, plans_from_json(plans));
           }),
           py::arg("config"), py::arg("plans_json") = std::vector<std::string>{})
      .def(
          "render",
          [](YoloSampleGenerator& g, std::uint64_t index) {
            BevSample smp;
            YoloSampleInfo info;
            {
              py::gil_scoped_release rel;
              info = g.render(index, smp);
            }
            return py::make_tuple(py_detail::mat_to_array(smp.image),
                                  labels_to_array(smp.labels, info.sample.image_size_px), info_to_dict(info));
          },
          py::arg("index"), "→ (image (N, N) uint8, labels (M, 9) float64 normalised, info dict).");

  s.def(
      "write_yolo_split",
      [](const std::filesystem::path& out, const std::string& split, std::uint64_t begin, std::uint64_t end,
         const YoloDatasetConfig& cfg, const std::vector<std::string>& plans, int threads) {
        const std::vector<FloorPlan> fp = plans_from_json(plans);
        py::gil_scoped_release rel;
        return write_yolo_split(out, split, begin, end, cfg, fp, threads);
      },
      py::arg("out_dir"), py::arg("split"), py::arg("begin"), py::arg("end"), py::arg("config"),
      py::arg("plans_json") = std::vector<std::string>{}, py::arg("threads") = 1,
      "Write samples [begin, end) as images/<split>/NNNNNNN.png + labels/<split>/NNNNNNN.txt; returns boxes written.");

}
