#pragma once
/// @file The four benchmark scenarios (garage, corridor, laboratory, hallway),
/// trajectories, and simulation of a scenario into a KITTI-style sequence
/// with its gt.json.
///
/// Frames: map frame with the floor at z = 0; the sensor rides at
/// mount_height_m, level (roll = pitch = 0), yaw along the direction of
/// travel. Frame i is taken at time i / rate_hz.
///
///  - garage:     a 25 × 15 m hall, 3 × 2 grid of square columns (0.6 m),
///                two rows of parked cars, a 4 m gateway; a loop along the
///                driving lane. 200 frames.
///  - corridor:   19 × 1.6 m; the north wall is glass from x = 3 to 16 m (with
///                mullions) over a 6 m deep atrium, so specular reflections
///                draw a phantom corridor beyond the glass; three doors open
///                into rooms on the south. 120 frames.
///  - laboratory: 5.5 × 5.5 m, benches, shelves, an island table, equipment,
///                chairs; the east wall is glass onto a corridor. A loop
///                around the island. 120 frames.
///  - hallway:    11 × 2.5 m with thin (8 cm) walls; glass partitions on the
///                south reveal two furnished classrooms, doors on the north.
///                120 frames.
/// The seed changes the clutter, the cars, the pedestrians and a small
/// jitter of the trajectory; seed 0 is the reference layout.

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "bevstruct/core/error.hpp"
#include "bevstruct/io/kitti.hpp"
#include "bevstruct/sim/floorplan.hpp"
#include "bevstruct/sim/lidar.hpp"
#include "bevstruct/sim/scene.hpp"
#include "bevstruct/sim/visibility.hpp"

namespace bevstruct::sim {

/// Sensor pose of a level sensor at (x, y) with yaw, height z (map frame).
inline Eigen::Matrix4d level_pose(double x_m, double y_m, double yaw_rad, double z_m) {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.block<3, 3>(0, 0) = Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.block<3, 1>(0, 3) = Eigen::Vector3d(x_m, y_m, z_m);
  return T;
}

/// `frames` poses evenly spaced along the polyline `waypoints` (closed: back
/// to the first). Yaw is the heading of the chord over ±0.3 m of path plus
/// a sinusoidal wobble of amplitude yaw_wobble_rad. Requires ≥ 2 distinct
/// waypoints and frames ≥ 1.
inline std::vector<Eigen::Matrix4d> trajectory_along(const std::vector<Vec2d>& waypoints, int frames,
                                                     double mount_height_m, bool closed = false,
                                                     double yaw_wobble_rad = 0.0, double wobble_phase = 0.0) {
  BEVSTRUCT_CHECK(waypoints.size() >= 2, "trajectory_along: need >= 2 waypoints, got " << waypoints.size());
  BEVSTRUCT_CHECK(frames >= 1, "trajectory_along: frames must be >= 1, got " << frames);
  std::vector<Vec2d> pts = waypoints;
  if (closed) pts.push_back(waypoints.front());
  std::vector<double> cum{0.0};
  for (std::size_t i = 1; i < pts.size(); ++i) {
    BEVSTRUCT_CHECK(pts[i].allFinite(), "trajectory_along: waypoint " << i << " is not finite");
    cum.push_back(cum.back() + (pts[i] - pts[i - 1]).norm());
  }
  const double total = cum.back();
  BEVSTRUCT_CHECK(total > 0, "trajectory_along: the waypoints coincide");
  auto at = [&](double s) {
    if (closed) s = std::fmod(std::fmod(s, total) + total, total);
    s = std::clamp(s, 0.0, total);
    std::size_t i = std::size_t(std::upper_bound(cum.begin(), cum.end(), s) - cum.begin());
    i = std::clamp<std::size_t>(i, 1, pts.size() - 1);
    const double seg = cum[i] - cum[i - 1];
    const double a = seg > 0 ? (s - cum[i - 1]) / seg : 0.0;
    return Vec2d(pts[i - 1] + a * (pts[i] - pts[i - 1]));
  };
  std::vector<Eigen::Matrix4d> out;
  const double step = closed ? total / frames : (frames > 1 ? total / (frames - 1) : 0.0);
  for (int i = 0; i < frames; ++i) {
    const double s = i * step;
    const Vec2d p = at(s);
    const Vec2d d = at(s + 0.3) - at(s - 0.3);
    const double yaw = std::atan2(d.y(), d.x()) + yaw_wobble_rad * std::sin(0.5 * s + wobble_phase);
    out.push_back(level_pose(p.x(), p.y(), yaw, mount_height_m));
  }
  return out;
}

/// A scenario: the plan, its scene, and the trajectory.
struct Scenario {
  std::string name;                          ///< garage, corridor, laboratory or hallway
  std::uint64_t seed = 0;                    ///< layout seed
  FloorPlan plan;                            ///< the plan
  Scene scene;                               ///< plan.build_scene()
  std::vector<Eigen::Matrix4d> T_map_sensor; ///< one pose per frame
  double rate_hz = 10.0;                     ///< frame rate [Hz]
  double time_s(std::size_t i) const { return double(i) / rate_hz; }  ///< time of frame i [s]
  std::size_t size() const { return T_map_sensor.size(); }            ///< frames
};

/// The names make_scenario accepts.
inline std::vector<std::string> scenario_names() { return {"garage", "corridor", "laboratory", "hallway"}; }

namespace detail {
struct Builder {
  FloorPlan plan;
  std::mt19937_64 rng;
  explicit Builder(std::uint64_t seed) : rng(seed * 0xD1B54A32D192ED03ULL + 777) {}
  double u(double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng); }
  bool chance(double p) { return std::uniform_real_distribution<double>(0, 1)(rng) < p; }
  int wall(double x1, double y1, double x2, double y2, double th, Material m = Material::kOpaque) {
    WallSpec w;
    w.centre = Segment2d(x1, y1, x2, y2);
    w.thickness_m = th;
    w.material = m;
    if (m == Material::kGlass) w.mullion_spacing_m = 0;
    plan.walls.push_back(w);
    return int(plan.walls.size()) - 1;
  }
  void opening(int wi, double s0, double s1, double top = 2.05) { plan.walls[wi].openings.push_back({s0, s1, top, 0.0}); }
  void box(double cx, double cy, double sx, double sy, double h, double yaw = 0, PrimitiveKind k = PrimitiveKind::kFurniture,
           double z0 = 0) {
    BoxSpec b;
    b.center_m = Vec2d(cx, cy);
    b.size_m = Vec2d(sx, sy);
    b.height_m = h;
    b.yaw_rad = yaw;
    b.kind = k;
    b.z_min_m = z0;
    b.reflectivity = float(u(0.2, 0.8));
    plan.boxes.push_back(b);
  }
  void person(Vec2d a, Vec2d b, double speed) {
    Pedestrian p;
    p.a_m = a;
    p.b_m = b;
    p.speed_mps = speed;
    p.phase = u(0, 1);
    plan.pedestrians.push_back(p);
  }
  // Random clutter in [lo, hi] keeping `clear` m away from the path polyline.
  void clutter(Vec2d lo, Vec2d hi, int n, const std::vector<Vec2d>& path, double clear, bool closed) {
    for (int k = 0; k < n; ++k)
      for (int t = 0; t < 30; ++t) {
        const double sx = u(0.35, 0.9), sy = u(0.35, 0.9), h = u(0.4, 1.3);
        const Vec2d c(u(lo.x() + sx / 2, hi.x() - sx / 2), u(lo.y() + sy / 2, hi.y() - sy / 2));
        if (path_distance(c, path, closed) < clear + 0.5 * std::hypot(sx, sy)) continue;
        bool overlap = false;
        for (const BoxSpec& b : plan.boxes)
          overlap |= std::abs(b.center_m.x() - c.x()) < 0.5 * (b.size_m.x() + sx) + 0.05 &&
                     std::abs(b.center_m.y() - c.y()) < 0.5 * (b.size_m.y() + sy) + 0.05;
        if (overlap) continue;
        box(c.x(), c.y(), sx, sy, h, u(-0.3, 0.3));
        break;
      }
  }
  static double path_distance(const Vec2d& p, const std::vector<Vec2d>& path, bool closed) {
    double best = 1e9;
    const std::size_t n = path.size();
    for (std::size_t i = 0; i + 1 < n + (closed ? 1 : 0); ++i) {
      const Vec2d a = path[i], b = path[(i + 1) % n], e = b - a;
      const double s = std::clamp((p - a).dot(e) / std::max(1e-12, e.squaredNorm()), 0.0, 1.0);
      best = std::min(best, (a + s * e - p).norm());
    }
    return best;
  }
};
}  // namespace detail

/// Builds scenario `name` with layout seed `seed`. frames ≤ 0 uses the
/// scenario's default count (≥ 100). mount_height_m is the sensor height.
inline Scenario make_scenario(const std::string& name, std::uint64_t seed = 0, int frames = 0,
                              double mount_height_m = 0.7) {
  check_positive(mount_height_m, "make_scenario mount_height_m");
  detail::Builder B(seed);
  std::vector<Vec2d> path;
  bool closed = false;
  int default_frames = 120;
  const double jit = seed == 0 ? 0.0 : 1.0;
  if (name == "garage") {
    B.plan.ceiling_height_m = 2.7;
    const double th = 0.3, W = 25, H = 15;
    B.wall(0, 0, W, 0, th);
    B.wall(W, 0, W, H, th);
    const int top = B.wall(W, H, 0, H, th);
    B.wall(0, H, 0, 0, th);
    B.opening(top, 11.0, 15.0, 2.4);  // gateway x ∈ [10, 14]
    for (double x : {5.0, 12.5, 20.0})
      for (double y : {5.4, 9.6}) B.plan.columns.push_back({Vec2d(x, y), 0.3, true, 0.0});
    // Parking rows: nose to the long walls, 2.5 m bays, skipping columns and the gateway.
    for (int side = 0; side < 2; ++side)
      for (double x = 0.6; x + 2.5 <= W - 0.4; x += 2.5) {
        const double cx = x + 1.25;
        if (side == 1 && cx > 9.5 && cx < 14.5) continue;
        if (!B.chance(seed == 0 ? 0.7 : 0.6)) continue;
        const double len = B.u(4.2, 4.8), wid = B.u(1.72, 1.9), h = B.u(1.4, 1.85);
        const double cy = side == 0 ? 0.15 + 0.3 + len / 2 : H - 0.15 - 0.3 - len / 2;
        B.box(cx + B.u(-0.15, 0.15), cy, len, wid, h, kPi<double> / 2 + B.u(-0.05, 0.05), PrimitiveKind::kVehicle);
      }
    B.box(24.4, 7.5, 0.6, 1.2, 1.8);  // electrical cabinet on the east wall
    B.person(Vec2d(3, 6.2), Vec2d(22, 6.6), 1.2);
    B.person(Vec2d(12, 8.8), Vec2d(12.3, 14.5), 1.0);
    path = {Vec2d(2.0, 7.0 + 0.2 * jit * B.u(-1, 1)), Vec2d(23.0, 7.0), Vec2d(23.0, 8.1), Vec2d(2.0, 8.1)};
    closed = true;
    default_frames = 200;
  } else if (name == "corridor") {
    B.plan.ceiling_height_m = 2.6;
    const double L = 19.0, Wc = 1.6;
    // South wall with three doors into 3 m deep rooms.
    const int south = B.wall(0, -0.1, L, -0.1, 0.2);
    const double doors[3] = {2.5, 8.2, 14.0};
    for (double dx : doors) B.opening(south, dx, dx + 0.9);
    B.wall(0, -3.6, L, -3.6, 0.2);
    for (double x : {5.5, 11.0, 16.5}) B.wall(x, -0.2, x, -3.5, 0.1);
    // North: opaque ends, glass from 3 to 16 m over an atrium.
    B.wall(0, Wc + 0.1, 3.0, Wc + 0.1, 0.2);
    B.wall(16.0, Wc + 0.1, L, Wc + 0.1, 0.2);
    const int glass = B.wall(3.0, Wc + 0.01, 16.0, Wc + 0.01, 0.02, Material::kGlass);
    B.plan.walls[glass].mullion_spacing_m = 1.625;
    B.plan.walls[glass].extend_ends = false;
    B.wall(3.0, Wc + 0.01, 3.0, 7.6, 0.2);
    B.wall(16.0, Wc + 0.01, 16.0, 7.6, 0.2);
    B.wall(3.0, 7.6, 16.0, 7.6, 0.3);
    B.wall(0, -3.6, 0, Wc + 0.1, 0.2);
    B.wall(L, -3.6, L, Wc + 0.1, 0.2);
    for (int k = 0; k < 3; ++k) B.plan.columns.push_back({Vec2d(6.0 + 3.5 * k + B.u(-0.3, 0.3) * jit, 5.0), 0.2, false, 0});
    B.box(9.5, 3.5, 1.6, 0.5, 0.45);  // atrium bench
    for (int k = 0; k < 3; ++k) B.box(1.5 + 5.5 * k + B.u(0.5, 3.0), -2.9, B.u(1.0, 1.6), 0.7, 0.75);  // room desks
    B.person(Vec2d(18.0, 0.5), Vec2d(1.0, 0.4), 1.1);
    B.person(Vec2d(5.0, 4.0), Vec2d(14.0, 3.0), 0.9);
    path = {Vec2d(1.0, 0.8 + 0.1 * jit * B.u(-1, 1)), Vec2d(18.0, 0.8 + 0.1 * jit * B.u(-1, 1))};
  } else if (name == "laboratory") {
    B.plan.ceiling_height_m = 2.7;
    const double S = 5.5, th = 0.15;
    B.wall(0, -th / 2, S, -th / 2, th);
    B.wall(S, S + th / 2, 0, S + th / 2, th);
    const int west = B.wall(-th / 2, S, -th / 2, 0, th);
    B.opening(west, 3.9, 4.8);
    B.wall(S + 0.01, -th, S + 0.01, S + th, 0.02, Material::kGlass);
    B.plan.walls.back().extend_ends = false;
    B.wall(S + 2.0, -th, S + 2.0, S + th, 0.15);  // corridor behind the glass
    B.wall(S + 0.02, -th / 2, S + 2.0, -th / 2, th);
    B.wall(S + 0.02, S + th / 2, S + 2.0, S + th / 2, th);
    B.box(S + 1.7, 2.0, 0.5, 1.2, 1.1);  // something behind the glass
    B.person(Vec2d(S + 1.0, 0.4), Vec2d(S + 1.0, 5.1), 1.0);
    // Benches along south and north, shelves on the west, island in the middle.
    B.box(1.3 + B.u(-0.1, 0.1) * jit, 0.45, 2.2, 0.75, 0.9);
    B.box(3.9, 0.45, 1.8, 0.75, 0.9);
    B.box(1.6, S - 0.45, 2.6, 0.75, 0.9);
    B.box(4.3, S - 0.35, 1.4, 0.55, 1.9);  // tall cabinet
    B.box(0.3, 1.3, 0.45, 1.6, 2.0);       // shelf
    B.box(0.3, 2.9, 0.45, 1.0, 1.2);
    B.box(2.75 + B.u(-0.1, 0.1) * jit, 2.75, 1.6, 0.9, 0.9);  // island
    B.box(2.4, 2.75, 0.4, 0.3, 1.25, 0.0, PrimitiveKind::kFurniture, 0.9);  // instrument on the island
    B.box(4.95, 3.0, 0.6, 0.6, 1.5, 0.2);  // equipment rack near the glass
    B.plan.columns.push_back({Vec2d(S - 0.35, 0.35), 0.18, false, 0});
    path = {Vec2d(1.5, 1.6), Vec2d(4.0, 1.6), Vec2d(4.0, 3.9), Vec2d(1.5, 3.9)};
    closed = true;
    B.clutter(Vec2d(0.6, 0.9), Vec2d(S - 0.8, S - 0.9), seed == 0 ? 6 : 5 + int(B.u(0, 4)), path, 0.55, true);
  } else if (name == "hallway") {
    B.plan.ceiling_height_m = 2.7;
    const double L = 11.0, Wh = 2.5, th = 0.08;
    // South: two classrooms (5.5 × 6 m) behind glass partitions with doors.
    const int s1 = B.wall(0, 0, 1.0, 0, th);
    (void)s1;
    const int g1 = B.wall(1.0, 0, 4.5, 0, 0.02, Material::kGlass);
    B.plan.walls[g1].extend_ends = false;
    const int d1 = B.wall(4.5, 0, 6.5, 0, th);
    B.opening(d1, 0.2, 1.1);
    const int g2 = B.wall(6.5, 0, 10.0, 0, 0.02, Material::kGlass);
    B.plan.walls[g2].extend_ends = false;
    B.wall(10.0, 0, L, 0, th);
    B.wall(5.5, 0, 5.5, -6.0, th);
    B.wall(0, -6.0, L, -6.0, 0.2);
    // North: thin wall with two doors into rooms.
    const int north = B.wall(0, Wh, L, Wh, th);
    B.opening(north, 2.0, 2.9);
    B.opening(north, 7.6, 8.5);
    B.wall(0, Wh + 4.0, L, Wh + 4.0, 0.2);
    B.wall(5.2, Wh, 5.2, Wh + 4.0, th);
    B.wall(0, -6.0, 0, Wh + 4.0, 0.2);
    B.wall(L, -6.0, L, Wh + 4.0, 0.2);
    // Classroom furniture: rows of desks, a teacher's desk, cupboards.
    for (int room = 0; room < 2; ++room) {
      const double x0 = room * 5.5;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c)
          if (seed == 0 || B.chance(0.85))
            B.box(x0 + 1.2 + 1.5 * c + B.u(-0.1, 0.1), -1.6 - 1.3 * r + B.u(-0.1, 0.1), 1.2, 0.55, 0.74);
      B.box(x0 + 2.7, -5.3, 1.6, 0.7, 0.76);
      B.box(x0 + 0.3, -3.0, 0.4, 1.6, 1.9);
    }
    B.box(2.5, Wh + 3.5, 1.4, 0.6, 0.75);
    B.box(8.0, Wh + 3.5, 1.4, 0.6, 0.75);
    B.box(10.7, 1.25, 0.3, 0.6, 1.1);  // a bin/cabinet at the end of the hallway
    B.person(Vec2d(10.2, 1.6), Vec2d(0.8, 1.7), 1.2);
    B.person(Vec2d(2.0, -3.0), Vec2d(4.0, -3.5), 0.5);
    path = {Vec2d(0.8, 1.1 + 0.1 * jit * B.u(-1, 1)), Vec2d(10.2, 1.2 + 0.1 * jit * B.u(-1, 1))};
  } else {
    BEVSTRUCT_CHECK(false, "unknown scenario '" << name << "' (expected garage, corridor, laboratory or hallway)");
  }
  Scenario sc;
  sc.name = name;
  sc.seed = seed;
  sc.plan = B.plan;
  sc.scene = sc.plan.build_scene();
  const int n = frames > 0 ? frames : default_frames;
  sc.T_map_sensor = trajectory_along(path, n, mount_height_m, closed, 0.05 * jit, B.u(0, 6.28));
  return sc;
}

/// Summary of a simulated sequence.
struct SimulationSummary {
  std::size_t frames = 0;    ///< frames written
  std::size_t points = 0;    ///< returns written (all frames)
  GroundTruth ground_truth;  ///< what went into gt.json
};

/// Simulates every frame of `sc` with `lidar` and writes the sequence to
/// out_dir (velodyne/, poses.txt, gt.json from the visibility rule, plan.json
/// = the floor plan, sim.json = scenario and sensor description).
inline SimulationSummary simulate_scenario_to_disk(const Scenario& sc, const LidarConfig& lidar,
                                                   const std::filesystem::path& out_dir,
                                                   const VisibilityConfig& vis = {}) {
  LidarSimulator sim(lidar);
  VisibilityAccumulator acc(sc.scene, vis);
  KittiSequenceWriter writer(out_dir);
  SimFrame f;
  SimulationSummary sum;
  for (std::size_t i = 0; i < sc.size(); ++i) {
    sim.run(sc.scene, sc.T_map_sensor[i], sc.time_s(i), i, f);
    acc.add(f, sc.T_map_sensor[i]);
    writer.write_frame(f.points, sc.T_map_sensor[i]);
    sum.points += f.points.size();
  }
  writer.finish();
  sum.frames = sc.size();
  sum.ground_truth = acc.result();
  writer.write_ground_truth(sum.ground_truth);
  {
    std::ofstream pf(out_dir / "plan.json");
    pf << sc.plan.to_json() << '\n';
  }
  nlohmann::json meta = {{"scenario", sc.name},
                         {"seed", sc.seed},
                         {"frames", sc.size()},
                         {"rate_hz", sc.rate_hz},
                         {"sensor",
                          {{"rows", lidar.model.rows()},
                           {"columns", lidar.model.columns},
                           {"min_range_m", lidar.min_range_m},
                           {"max_range_m", lidar.max_range_m},
                           {"range_noise_sigma_m", lidar.range_noise_sigma_m},
                           {"dropout_prob", lidar.dropout_prob},
                           {"seed", lidar.seed},
                           {"altitude_rad", lidar.model.altitude_rad}}},
                         {"gt_rule",
                          {{"z_min_m", vis.z_min_m},
                           {"z_max_m", vis.z_max_m},
                           {"max_range_m", vis.max_range_m},
                           {"bin_m", vis.bin_m},
                           {"min_hits_per_bin", vis.min_hits_per_bin},
                           {"max_gap_m", vis.max_gap_m},
                           {"min_length_m", vis.min_length_m},
                           {"min_column_hits", vis.min_column_hits},
                           {"include_glass", vis.include_glass},
                           {"text",
                            "walls = faces of wall prisms hit by direct (non-phantom) returns inside the z band, "
                            "binned along each face line; gaps <= max_gap_m closed, pieces < min_length_m dropped; "
                            "columns hit by >= min_column_hits returns"}}}};
  std::ofstream mf(out_dir / "sim.json");
  mf << meta.dump(1) << '\n';
  BEVSTRUCT_CHECK_IO(mf.good(), "error writing '" << (out_dir / "sim.json").string() << "'");
  return sum;
}

}  // namespace bevstruct::sim
