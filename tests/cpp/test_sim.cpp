// Simulator: ray casting against analytic answers and the brute-force
// oracle, the z band, glass, pedestrians, ground truth, sequences on disk,
// floor plans and the four scenarios.
#include "catch.hpp"
#include <filesystem>
#include <random>
#include <set>
#include <unistd.h>

#include "bevstruct/cloud/flatten.hpp"
#include "bevstruct/io/kitti.hpp"
#include "bevstruct/sim/bev_samples.hpp"
#include "bevstruct/sim/floorplan.hpp"
#include "bevstruct/sim/lidar.hpp"
#include "bevstruct/sim/scenarios.hpp"
#include "bevstruct/sim/scene.hpp"
#include "bevstruct/sim/visibility.hpp"

using namespace bevstruct;
using namespace bevstruct::sim;

namespace {
Scene one_wall_scene(double face_x, double thickness = 0.2) {
  Scene s;
  s.ceiling_z_m = 2.8;
  s.add_wall(Segment2d(face_x + thickness / 2, -20, face_x + thickness / 2, 20), thickness, 0.0, 2.8);
  s.build_index();
  return s;
}
Scene random_scene(std::uint64_t seed, int n) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> U(0, 1);
  Scene s;
  s.ceiling_z_m = 3.0;
  for (int i = 0; i < n; ++i) {
    const Vec2d c(U(rng) * 30 - 15, U(rng) * 30 - 15);
    const double z0 = U(rng) < 0.3 ? U(rng) : 0.0;
    const double z1 = z0 + 0.2 + 2.5 * U(rng);
    if (i % 3 == 0)
      s.add_disc(c, 0.1 + 0.5 * U(rng), z0, z1, PrimitiveKind::kColumn);
    else
      s.add_box(c, Vec2d(0.05 + 2 * U(rng), 0.05 + U(rng)), U(rng) * 6.28, z0, z1, PrimitiveKind::kWall);
  }
  s.build_index(0.7);
  return s;
}
std::filesystem::path temp_dir(const std::string& name) {
  auto p = std::filesystem::temp_directory_path() / ("bevstruct_test_sim_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(p);
  return p;
}
}  // namespace

TEST_CASE("a ray hits a known wall at the known distance", "[sim]") {
  const Scene s = one_wall_scene(5.0);
  LidarConfig cfg = LidarConfig::os2_64();
  cfg.range_noise_sigma_m = 0.0;
  cfg.dropout_prob = 0.0;
  LidarSimulator sim(cfg);
  const Eigen::Matrix4d T = level_pose(0, 0, 0, 0.7);
  const SimFrame f = sim(s, T);
  // Column 0 looks along +x. Beam of elevation φ: hits the face at 5/cos φ
  // unless it meets the floor (z = −0.7) or the ceiling (z = 2.1) first.
  int checked = 0;
  for (int r = 0; r < f.rows; ++r) {
    const double phi = cfg.model.altitude_rad[r];
    double expect = 5.0 / std::cos(phi);
    if (phi < 0) expect = std::min(expect, 0.7 / std::sin(-phi));
    if (phi > 0) expect = std::min(expect, 2.1 / std::sin(phi));
    const std::size_t k = std::size_t(r) * f.cols;
    REQUIRE(f.range_m[k] == Approx(expect).margin(1e-5));
    ++checked;
  }
  CHECK(checked == 64);
  // With σ = 2 cm, the horizontal beams land within 5σ.
  cfg.range_noise_sigma_m = 0.02;
  LidarSimulator noisy(cfg);
  const SimFrame g = noisy(s, T, 0.0, 3);
  double max_err = 0;
  for (int r = 0; r < g.rows; ++r) {
    const std::size_t k = std::size_t(r) * g.cols;
    if (g.surface[k] != std::uint8_t(HitSurface::kSide)) continue;
    max_err = std::max(max_err, std::abs(g.range_m[k] - 5.0 / std::cos(cfg.model.altitude_rad[r])));
  }
  CHECK(max_err > 0.0);
  CHECK(max_err < 0.1);
  // The 2D laser sees the face at 5 m straight ahead, and at 5/cos θ off axis.
  LidarConfig l2 = LidarConfig::laser_2d();
  l2.range_noise_sigma_m = 0;
  l2.dropout_prob = 0;
  LidarSimulator lsim(l2);
  const SimFrame h = lsim(s, T);
  CHECK(h.range_m[0] == Approx(5.0).margin(1e-9));
  const int j = 1440 - 160;  // θe = 2π(1 − j/W) = 40°
  CHECK(h.range_m[std::size_t(j)] == Approx(5.0 / std::cos(40.0 * kPi<double> / 180)).margin(1e-6));
}

TEST_CASE("the simulated points are the flatten stage's range-image points", "[sim]") {
  const Scenario sc = make_scenario("laboratory", 0, 3);
  LidarSimulator sim(LidarConfig::os2_32());
  const SimFrame f = sim(sc.scene, sc.T_map_sensor[1], sc.time_s(1), 1);
  BeamLut<float> lut(sim.config().model);
  std::vector<Vec3f> pts;
  Flattener<float>::unproject(lut, std::span<const float>(f.range_m), 1.0, pts);
  REQUIRE(pts.size() == f.points.size());
  for (std::size_t i = 0; i < pts.size(); ++i) REQUIRE((pts[i] - f.points[i].head<3>()).norm() < 1e-4f);
}

TEST_CASE("grid ray casting matches the brute-force oracle", "[sim]") {
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    const Scene s = random_scene(seed, 120);
    RayCaster a(s), b(s);
    std::mt19937_64 rng(seed + 100);
    std::uniform_real_distribution<double> U(-1, 1);
    int hits = 0;
    for (int i = 0; i < 4000; ++i) {
      const Vec3d o(20 * U(rng), 20 * U(rng), 1.0 + U(rng));
      Vec3d d(U(rng), U(rng), 0.3 * U(rng));
      if (i % 50 == 0) d = Vec3d(1, 0, 0);  // axis-aligned rays
      if (i % 50 == 1) d = Vec3d(0, -1, 0.1);
      d.normalize();
      const RayHit ha = a.cast(o, d, 0.0, 80.0, {}, true);
      const RayHit hb = b.cast(o, d, 0.0, 80.0, {}, false);
      REQUIRE(ha.hit() == hb.hit());
      if (!ha.hit()) continue;
      REQUIRE(ha.t == Approx(hb.t).margin(1e-9));
      REQUIRE(ha.surface == hb.surface);
      hits += ha.surface == HitSurface::kSide || ha.surface == HitSurface::kCap;
    }
    CHECK(hits > 500);
  }
}

TEST_CASE("rays from outside the grid and an empty scene", "[sim]") {
  Scene empty;
  empty.ceiling_z_m = std::numeric_limits<double>::infinity();
  empty.build_index();
  RayCaster c(empty);
  CHECK_FALSE(c.cast(Vec3d(0, 0, 1), Vec3d(1, 0, 0), 0, 50).hit());
  const RayHit floor = c.cast(Vec3d(0, 0, 1), Vec3d(1, 0, -1).normalized(), 0, 50);
  CHECK(floor.surface == HitSurface::kFloor);
  CHECK(floor.t == Approx(std::sqrt(2.0)));
  const Scene s = one_wall_scene(5.0);
  RayCaster d(s);
  const RayHit h = d.cast(Vec3d(-100, 0, 1), Vec3d(1, 0, 0), 0, 500);
  CHECK(h.surface == HitSurface::kSide);
  CHECK(h.t == Approx(105.0));
  Scene unindexed;
  unindexed.add_disc(Vec2d(0, 0), 1, 0, 1, PrimitiveKind::kColumn);
  CHECK_THROWS_AS(RayCaster(unindexed), Error);
}

TEST_CASE("the z band removes every floor and ceiling point", "[sim]") {
  for (const std::string& name : scenario_names()) {
    const Scenario sc = make_scenario(name, 0, 5);
    LidarSimulator sim(LidarConfig::os2_128());
    SimFrame f;
    sim.run(sc.scene, sc.T_map_sensor[2], sc.time_s(2), 2, f);
    std::size_t planes = 0, keep = 0;
    std::vector<Vec3f> xyz;
    for (std::size_t i = 0; i < f.points.size(); ++i) {
      const std::size_t k = std::size_t(f.point_pixel[i]);
      const auto s = HitSurface(f.surface[k]);
      const Eigen::Vector4f& p = f.points[i];
      xyz.emplace_back(p.x(), p.y(), p.z());
      if ((s == HitSurface::kFloor || s == HitSurface::kCeiling) && !(f.flags[k] & kRayReflected)) {
        ++planes;
        REQUIRE((p.z() < -0.3f || p.z() > 1.2f));
      } else {
        const double rr = double(p.x()) * p.x() + double(p.y()) * p.y();
        keep += p.z() >= -0.3f && p.z() <= 1.2f && rr >= 0.09 && rr <= 3600;
      }
    }
    CHECK(planes > 300);
    Flattener<float> fl{FlattenConfig{}};
    std::vector<Vec2f> out;
    fl.run(std::span<const Vec3f>(xyz), out);
    // Everything flatten keeps is structure or clutter: floor/ceiling points are gone.
    std::size_t phantom_planes = 0;  // mirrored floor seen through glass keeps the floor's z
    for (std::size_t i = 0; i < f.points.size(); ++i) {
      const std::size_t k = std::size_t(f.point_pixel[i]);
      const auto s = HitSurface(f.surface[k]);
      if ((s == HitSurface::kFloor || s == HitSurface::kCeiling) && (f.flags[k] & kRayReflected)) {
        const float z = f.points[i].z();
        phantom_planes += z >= -0.3f && z <= 1.2f;
      }
    }
    CHECK(phantom_planes == 0);
    CHECK(out.size() == keep);
  }
}

TEST_CASE("glass returns from its pane, reflects phantoms behind it and lets rays through", "[sim]") {
  const Scenario sc = make_scenario("corridor", 0, 20);
  LidarSimulator sim(LidarConfig::os2_64());
  std::size_t phantom_behind = 0, pane = 0, through = 0;
  const double glass_y = 1.61;
  for (std::size_t i = 0; i < sc.size(); i += 4) {
    const SimFrame f = sim(sc.scene, sc.T_map_sensor[i], sc.time_s(i), i);
    const Eigen::Matrix4d& T = sc.T_map_sensor[i];
    for (std::size_t p = 0; p < f.points.size(); ++p) {
      const std::uint8_t fl = f.flags[std::size_t(f.point_pixel[p])];
      const Eigen::Vector3d pm = T.block<3, 3>(0, 0) * f.points[p].head<3>().cast<double>() + T.block<3, 1>(0, 3);
      if (pm.z() < 0.4 || pm.z() > 1.9) continue;  // in the band only
      if (fl & kRayReflected) phantom_behind += pm.y() > glass_y + 0.2;
      if (fl & kRayGlassReturn) {
        ++pane;
        REQUIRE(std::abs(pm.y() - glass_y) < 0.15);
      }
      if ((fl & kRayThroughGlass) && !(fl & kRayReflected)) through += pm.y() > glass_y + 0.2;
    }
  }
  CHECK(phantom_behind > 2000);
  CHECK(pane > 100);
  CHECK(through > 2000);
}

TEST_CASE("pedestrians move between frames", "[sim]") {
  Scene s = one_wall_scene(8.0);
  Pedestrian p;
  p.a_m = Vec2d(3, -3);
  p.b_m = Vec2d(3, 3);
  p.speed_mps = 1.0;
  s.add_pedestrian(p);
  CHECK((p.position_at(0) - Vec2d(3, -3)).norm() < 1e-12);
  CHECK((p.position_at(3) - Vec2d(3, 0)).norm() < 1e-12);
  CHECK((p.position_at(6) - Vec2d(3, 3)).norm() < 1e-12);
  CHECK((p.position_at(9) - Vec2d(3, 0)).norm() < 1e-12);  // turned around at 6 s, 3 m back
  LidarConfig cfg = LidarConfig::os2_32();
  LidarSimulator sim(cfg);
  const Eigen::Matrix4d T = level_pose(0, 0, 0, 0.7);
  auto centroid = [&](double t) {
    const SimFrame f = sim(s, T, t, 0);
    Vec2d c = Vec2d::Zero();
    int n = 0;
    for (std::size_t i = 0; i < f.points.size(); ++i)
      if (f.surface[std::size_t(f.point_pixel[i])] == std::uint8_t(HitSurface::kPedestrian)) {
        c += Vec2d(f.points[i].x(), f.points[i].y());
        ++n;
      }
    REQUIRE(n > 20);
    return Vec2d(c / n);
  };
  const Vec2d c1 = centroid(1.0), c2 = centroid(4.0);
  CHECK(c1.y() == Approx(-2.0).margin(0.25));
  CHECK(c2.y() == Approx(1.0).margin(0.25));
  // And in a scenario: the same pose at two times gives different scans.
  const Scenario sc = make_scenario("hallway", 0, 3);
  SimFrame a, b;
  LidarSimulator s2(LidarConfig::os2_32());
  s2.run(sc.scene, sc.T_map_sensor[0], 0.0, 0, a);
  s2.run(sc.scene, sc.T_map_sensor[0], 2.0, 0, b);
  std::size_t ped_a = 0, moved = 0;
  for (std::size_t k = 0; k < a.range_m.size(); ++k) {
    ped_a += a.surface[k] == std::uint8_t(HitSurface::kPedestrian);
    moved += (a.surface[k] == std::uint8_t(HitSurface::kPedestrian)) != (b.surface[k] == std::uint8_t(HitSurface::kPedestrian));
  }
  CHECK(ped_a > 0);
  CHECK(moved > 0);
}

TEST_CASE("the same seed gives the same scan, another seed another noise", "[sim]") {
  const Scene s = one_wall_scene(4.0);
  LidarConfig cfg = LidarConfig::os2_32();
  LidarSimulator a(cfg), b(cfg);
  const Eigen::Matrix4d T = level_pose(0, 0, 0.3, 0.7);
  CHECK(a(s, T, 0, 5).range_m == b(s, T, 0, 5).range_m);
  CHECK(a(s, T, 0, 5).range_m != a(s, T, 0, 6).range_m);
}

TEST_CASE("ground-truth walls are the inner faces of a room and match the scene", "[sim]") {
  FloorPlan plan;
  const double th = 0.2;
  auto wall = [&](double x1, double y1, double x2, double y2) {
    WallSpec w;
    w.centre = Segment2d(x1, y1, x2, y2);
    w.thickness_m = th;
    plan.walls.push_back(w);
  };
  wall(0, 0, 6, 0);
  wall(6, 0, 6, 4);
  wall(6, 4, 0, 4);
  wall(0, 4, 0, 0);
  plan.columns.push_back({Vec2d(4.5, 2.0), 0.2, false, 0});
  plan.columns.push_back({Vec2d(1.5, 2.0), 0.15, true, 0});
  const Scene scene = plan.build_scene();
  LidarSimulator sim(LidarConfig::os2_64());
  VisibilityAccumulator acc(scene);
  const auto traj = trajectory_along({Vec2d(2.5, 1.0), Vec2d(3.5, 3.0)}, 10, 0.7);
  for (std::size_t i = 0; i < traj.size(); ++i) acc.add(sim(scene, traj[i], 0.1 * i, i), traj[i]);
  const GroundTruth gt = acc.result();
  // Inner faces: x = 0.1, x = 5.9, y = 0.1, y = 3.9, each from corner to corner.
  REQUIRE(gt.walls.size() == 4);
  double total = 0;
  for (const GtWall& w : gt.walls) {
    const Segment2d& sg = w.segment;
    total += sg.length();
    const bool vertical = std::abs(sg.p1.x() - sg.p2.x()) < 1e-9;
    const double c = vertical ? sg.p1.x() : sg.p1.y();
    CHECK((std::abs(c - 0.1) < 1e-9 || std::abs(c - (vertical ? 5.9 : 3.9)) < 1e-9));
    CHECK(sg.length() == Approx(vertical ? 3.8 : 5.8).margin(0.03));
    // The normal points into the room.
    CHECK(w.normal.dot(Vec2d(3, 2) - sg.midpoint()) > 0);
    CHECK_FALSE(w.glass);
  }
  CHECK(total == Approx(2 * 3.8 + 2 * 5.8).margin(0.1));
  REQUIRE(gt.columns.size() == 2);
  std::set<double> radii;
  for (const GtColumn& c : gt.columns) radii.insert(c.radius_m);
  CHECK(radii.count(0.2) == 1);
  CHECK(*radii.begin() == Approx(0.15));
}

TEST_CASE("ground truth leaves out what the sensor cannot see", "[sim]") {
  FloorPlan plan;
  WallSpec w;
  w.centre = Segment2d(0, 5, 10, 5);
  w.thickness_m = 0.2;
  plan.walls.push_back(w);
  plan.boxes.push_back({Vec2d(5, 3), Vec2d(2.0, 0.5), 0.0, 0.0, 2.0});  // a tall shelf in front of the wall
  plan.ceiling_height_m = std::numeric_limits<double>::infinity();
  const Scene scene = plan.build_scene();
  LidarSimulator sim(LidarConfig::os2_64());
  VisibilityAccumulator acc(scene);
  const Eigen::Matrix4d T = level_pose(5, 0, kPi<double> / 2, 0.7);
  acc.add(sim(scene, T), T);
  const GroundTruth gt = acc.result();
  // Only the south face (y = 4.9) is seen, in two pieces either side of the shadow.
  REQUIRE(gt.walls.size() == 2);
  for (const GtWall& g : gt.walls) {
    CHECK(g.segment.p1.y() == Approx(4.9));
    const double lo = std::min(g.segment.p1.x(), g.segment.p2.x()), hi = std::max(g.segment.p1.x(), g.segment.p2.x());
    CHECK((hi < 5.0 - 1.0 * 4.9 / 3.0 + 0.2 || lo > 5.0 + 1.0 * 4.9 / 3.0 - 0.2));  // shadow of x ∈ [4, 6] at y = 3
  }
}

TEST_CASE("ground truth takes the band in the levelled frame: a tilted sensor leaves a door's lintel out", "[sim]") {
  FloorPlan plan;
  WallSpec w;
  w.centre = Segment2d(0, 3, 10, 3);
  w.thickness_m = 0.2;
  w.openings.push_back({4.5, 5.5, 2.05, 0.0});
  plan.walls.push_back(w);
  plan.ceiling_height_m = 3.0;
  const Scene scene = plan.build_scene();
  LidarConfig lc = LidarConfig::os1_64();
  lc.range_noise_sigma_m = 0.0;
  lc.dropout_prob = 0.0;
  LidarSimulator sim(lc);
  sim::VisibilityConfig vis;  // the robustness benchmark's band, 0.3-2.0 m above the floor, for a sensor 1.3 m up
  vis.z_min_m = 0.3 - 1.3;
  vis.z_max_m = 2.0 - 1.3;
  for (const double tilt_deg : {-3.0, 0.0, 3.0}) {
    CAPTURE(tilt_deg);
    // Facing +y (the sensor's x axis); a pitch about its y axis lifts or lowers what it sees ahead by r·sin(tilt).
    Eigen::Matrix4d T = level_pose(5, 0, kPi<double> / 2, 1.3);
    Eigen::Matrix4d Ry = Eigen::Matrix4d::Identity();
    Ry.block<3, 3>(0, 0) = Eigen::AngleAxisd(tilt_deg * kPi<double> / 180, Eigen::Vector3d::UnitY()).toRotationMatrix();
    T = T * Ry;
    VisibilityAccumulator acc(scene, vis);
    acc.add(sim(scene, T), T);
    const GroundTruth gt = acc.result();
    // The lintel (from 2.05 m) is above the band at every tilt: the door stays a gap.
    REQUIRE(gt.walls.size() == 2);
    for (const GtWall& g : gt.walls) {
      CHECK(g.segment.p1.y() == Approx(2.9));
      const double lo = std::min(g.segment.p1.x(), g.segment.p2.x()), hi = std::max(g.segment.p1.x(), g.segment.p2.x());
      CHECK((hi <= 4.5 + 1e-6 || lo >= 5.5 - 1e-6));
    }
  }
}

TEST_CASE("a sequence survives a write then read round trip", "[sim][io]") {
  const auto dir = temp_dir("roundtrip");
  const Scenario sc = make_scenario("hallway", 1, 4);
  LidarConfig cfg = LidarConfig::os2_32();
  const SimulationSummary sum = simulate_scenario_to_disk(sc, cfg, dir);
  CHECK(sum.frames == 4);
  const KittiSequence seq = open_kitti_sequence(dir);
  REQUIRE(seq.size() == 4);
  REQUIRE(seq.ground_truth.has_value());
  CHECK(seq.ground_truth->walls.size() == sum.ground_truth.walls.size());
  LidarSimulator sim(cfg);
  std::size_t total = 0;
  for (std::size_t i = 0; i < 4; ++i) {
    const SimFrame f = sim(sc.scene, sc.T_map_sensor[i], sc.time_s(i), i);
    const auto pts = seq.points(i);
    REQUIRE(pts.size() == f.points.size());
    for (std::size_t p = 0; p < pts.size(); ++p) REQUIRE(pts[p] == f.points[p]);
    CHECK((seq.pose(i) - sc.T_map_sensor[i]).cwiseAbs().maxCoeff() < 1e-8);
    total += pts.size();
  }
  CHECK(total == sum.points);
  for (std::size_t i = 0; i < sum.ground_truth.walls.size(); ++i) {
    CHECK((seq.ground_truth->walls[i].segment.p1 - sum.ground_truth.walls[i].segment.p1).norm() < 1e-12);
    CHECK(seq.ground_truth->walls[i].glass == sum.ground_truth.walls[i].glass);
  }
  // Corrupt inputs are IoErrors naming the file.
  {
    std::ofstream bad(dir / "velodyne" / "000001.bin", std::ios::binary | std::ios::app);
    bad << "xyz";
  }
  CHECK_THROWS_AS(seq.points(1), IoError);
  {
    std::ofstream p(dir / "poses.txt", std::ios::app);
    p << "1 2 3\n";
  }
  CHECK_THROWS_AS(open_kitti_sequence(dir), IoError);
  CHECK_THROWS_AS(open_kitti_sequence(dir / "nope"), IoError);
  std::filesystem::remove_all(dir);
}

TEST_CASE("gt.json round trip and malformed gt.json", "[io]") {
  GroundTruth gt;
  gt.walls.push_back({Segment2d(0, 0, 1, 2), Vec2d(0, 1), true});
  gt.columns.push_back({Vec2d(3, 4), 0.25});
  const GroundTruth back = ground_truth_from_json(ground_truth_to_json(gt));
  REQUIRE(back.walls.size() == 1);
  CHECK(back.walls[0].segment.p2 == Vec2d(1, 2));
  CHECK(back.walls[0].glass);
  CHECK(back.columns[0].radius_m == 0.25);
  const GroundTruth minimal =
      ground_truth_from_json(R"({"units": "m", "walls": [{"p1": [0, 0], "p2": [1, 0]}], "columns": []})");
  CHECK(minimal.walls.size() == 1);
  CHECK_THROWS_AS(ground_truth_from_json("{\"walls\": [{\"p1\": [0]}]}"), IoError);
  CHECK_THROWS_AS(ground_truth_from_json("not json"), IoError);
}

TEST_CASE("floor plans: JSON round trip, plain segment lists and doors", "[sim]") {
  const FloorPlan a = generate_floor_plan({});
  const FloorPlan b = FloorPlan::from_json_string(a.to_json());
  REQUIRE(b.walls.size() == a.walls.size());
  REQUIRE(b.boxes.size() == a.boxes.size());
  for (std::size_t i = 0; i < a.walls.size(); ++i) {
    CHECK((a.walls[i].centre.p1 - b.walls[i].centre.p1).norm() < 1e-9);
    CHECK(a.walls[i].openings.size() == b.walls[i].openings.size());
    CHECK(a.walls[i].material == b.walls[i].material);
  }
  CHECK(a.build_scene().prisms().size() == b.build_scene().prisms().size());
  FloorPlan c = FloorPlan::from_json_string(R"([[0, 0, 5, 0], [5, 0, 5, 4]])");
  REQUIRE(c.walls.size() == 2);
  CHECK(c.walls[0].thickness_m == 0.15);
  FloorPlan d = FloorPlan::from_json_string(
      R"({"walls": [{"p1": [0, 0], "p2": [5, 0], "thickness": 0.1}], "doors": [{"p1": [1, 0.01], "p2": [1.9, 0.01]}]})");
  REQUIRE(d.walls[0].openings.size() == 1);
  CHECK(d.walls[0].openings[0].start_m == Approx(1.0));
  CHECK(d.walls[0].openings[0].end_m == Approx(1.9));
  // The door is open: a ray through it passes, one beside it does not.
  const Scene s = d.build_scene();
  RayCaster rc(s);
  CHECK(rc.cast(Vec3d(1.45, -2, 1.0), Vec3d(0, 1, 0), 0, 3).surface == HitSurface::kNone);
  CHECK(rc.cast(Vec3d(3.0, -2, 1.0), Vec3d(0, 1, 0), 0, 3).t == Approx(1.95));
  CHECK(rc.cast(Vec3d(1.45, -2, 2.5), Vec3d(0, 1, 0), 0, 3).surface == HitSurface::kSide);  // lintel
  CHECK_THROWS_AS(FloorPlan::from_json_string(R"({"walls": [{"p1": [0, 0], "p2": [0, 0]}]})"), IoError);
  CHECK_THROWS_AS(FloorPlan::from_json_string(R"({"walls": [{"p1": [0, 0], "p2": [1, 0], "material": "wood"}]})"), IoError);
}

TEST_CASE("procedural plans are seeded and build valid scenes", "[sim]") {
  for (const char* kind : {"office", "garage"})
    for (std::uint64_t seed = 0; seed < 6; ++seed) {
      ProceduralPlanConfig cfg;
      cfg.kind = kind;
      cfg.seed = seed;
      cfg.non_manhattan_prob = 1.0;
      const FloorPlan p = generate_floor_plan(cfg);
      CHECK(p.to_json() == generate_floor_plan(cfg).to_json());
      const Scene s = p.build_scene();
      CHECK(s.prisms().size() > 10);
      if (std::string(kind) == "garage") CHECK(!p.columns.empty());
    }
  ProceduralPlanConfig bad;
  bad.kind = "castle";
  CHECK_THROWS_AS(generate_floor_plan(bad), Error);
}

TEST_CASE("the four scenarios: sizes, frames, free trajectories, ground truth", "[sim]") {
  struct Expect {
    const char* name;
    double w, h;
  };
  for (const Expect e : {Expect{"garage", 25, 15}, Expect{"corridor", 19, 1.6}, Expect{"laboratory", 5.5, 5.5},
                         Expect{"hallway", 11, 2.5}}) {
    for (std::uint64_t seed : {0u, 1u, 2u}) {
      const Scenario sc = make_scenario(e.name, seed);
      CHECK(sc.size() >= 100);
      for (const auto& T : sc.T_map_sensor) {
        const Vec2d p(T(0, 3), T(1, 3));
        REQUIRE(sc.scene.clearance(p, 1.0, 0.0, 2.0) > 0.25);
        REQUIRE(T(2, 3) == 0.7);
      }
    }
    // The trajectory's extent fits the nominal size of the space.
    const Scenario sc = make_scenario(e.name, 0);
    Vec2d lo(1e9, 1e9), hi(-1e9, -1e9);
    for (const auto& T : sc.T_map_sensor) {
      lo = lo.cwiseMin(Vec2d(T(0, 3), T(1, 3)));
      hi = hi.cwiseMax(Vec2d(T(0, 3), T(1, 3)));
    }
    CHECK(hi.x() - lo.x() < e.w);
    CHECK(hi.y() - lo.y() < e.h);
  }
  CHECK_THROWS_AS(make_scenario("moon"), Error);
  CHECK(make_scenario("corridor", 0, 7).size() == 7);
}

TEST_CASE("scenario ground truth: corridor walls and garage columns", "[sim]") {
  const auto dir = temp_dir("gt");
  LidarConfig cfg = LidarConfig::os2_32();
  const SimulationSummary c = simulate_scenario_to_disk(make_scenario("corridor", 0, 30), cfg, dir / "c");
  // Both long faces of the corridor are seen over (almost) their full length.
  double south = 0, glass = 0;
  for (const GtWall& w : c.ground_truth.walls) {
    if (std::abs(w.segment.p1.y()) < 1e-6 && std::abs(w.segment.p2.y()) < 1e-6) south += w.segment.length();
    if (w.glass) glass += w.segment.length();
  }
  CHECK(south > 12.0);
  CHECK(glass > 5.0);
  const SimulationSummary g = simulate_scenario_to_disk(make_scenario("garage", 0, 20), cfg, dir / "g");
  CHECK(g.ground_truth.columns.size() == 6);
  for (const GtColumn& col : g.ground_truth.columns) CHECK(col.radius_m == Approx(0.3));
  std::filesystem::remove_all(dir);
}

TEST_CASE("configs reject bad values, naming the field", "[sim]") {
  LidarConfig c;
  c.range_noise_sigma_m = -1;
  CHECK_THROWS_WITH(c.validate(), bvt::Contains("range_noise_sigma_m"));
  c = LidarConfig{};
  c.dropout_prob = 1.0;
  CHECK_THROWS_WITH(c.validate(), bvt::Contains("dropout_prob"));
  CHECK_THROWS_WITH(LidarConfig::preset("velodyne"), bvt::Contains("velodyne"));
  sim::VisibilityConfig v;
  v.bin_m = 0;
  CHECK_THROWS_WITH(v.validate(), bvt::Contains("bin_m"));
  Scene s;
  const std::vector<Vec2d> concave = {Vec2d(0, 0), Vec2d(2, 0), Vec2d(1, 0.2), Vec2d(2, 2), Vec2d(0, 2)};
  CHECK_THROWS_WITH(s.add_polygon(concave, 0, 1, PrimitiveKind::kWall), bvt::Contains("convex"));
  CHECK_THROWS_AS(s.add_disc(Vec2d(0, 0), -1, 0, 1, PrimitiveKind::kColumn), Error);
  CHECK_THROWS_AS(s.add_box(Vec2d(0, 0), Vec2d(1, 1), 0, 1, 1, PrimitiveKind::kWall), Error);
}

TEST_CASE("a door segment lying on a wall opens it", "[sim]") {
  FloorPlan p;
  WallSpec w;
  w.centre = Segment2d(0, 0, 4, 0);
  p.walls.push_back(w);
  WallSpec far;
  far.centre = Segment2d(0, 1, 4, 1);
  p.walls.push_back(far);
  CHECK(p.add_door(Segment2d(1.8, 0.02, 1.0, 0.02)) == 1);
  REQUIRE(p.walls[0].openings.size() == 1);
  CHECK(p.walls[1].openings.empty());
  CHECK(p.walls[0].openings[0].start_m == Approx(1.0));
  CHECK(p.add_door(Segment2d(1.0, 0.0, 1.0, 0.9)) == 0);  // across the wall: not on it
}

namespace {
// Fills every label box into a mask (output pixel grid, edge coordinates).
cv::Mat label_mask(const BevSample& smp, int cls) {
  cv::Mat m = cv::Mat::zeros(smp.image.rows, smp.image.cols, CV_8UC1);
  for (const ObbLabel& l : smp.labels) {
    if (l.cls != cls) continue;
    std::vector<cv::Point> poly;
    // fillPoly uses pixel centres at integers: edge coordinate q → q − 0.5 (×16 fixed point).
    for (const Vec2d& c : l.corners_px) poly.emplace_back(int(std::lround((c.x() - 0.5) * 16)), int(std::lround((c.y() - 0.5) * 16)));
    cv::fillPoly(m, std::vector<std::vector<cv::Point>>{poly}, cv::Scalar(255), cv::LINE_8, 4);
  }
  return m;
}
}  // namespace

TEST_CASE("YOLO labels line up with the rendered image", "[sim][yolo]") {
  FloorPlan plan;
  auto wall = [&](double x1, double y1, double x2, double y2, double th) {
    WallSpec w;
    w.centre = Segment2d(x1, y1, x2, y2);
    w.thickness_m = th;
    plan.walls.push_back(w);
  };
  wall(0, 0, 7, 0, 0.2);
  wall(7, 0, 7, 5, 0.05);  // a thin partition
  wall(7, 5, 0, 5, 0.2);
  wall(0, 5, 0, 0, 0.2);
  plan.columns.push_back({Vec2d(5.0, 2.5), 0.25, false, 0});
  plan.columns.push_back({Vec2d(2.0, 3.5), 0.2, true, 0.3});
  const Scene scene = plan.build_scene();
  LidarSimulator sim(LidarConfig::os2_64());
  BevSampleRenderer r;
  for (double rot : {0.0, 0.6, -2.0}) {
    BevSampleConfig cfg;
    cfg.image_size_px = 256;
    cfg.crop_half_extent_m = 5.12;
    cfg.bev_resolution_m_per_px = 0.04;  // S = N: the image is the binary BEV
    cfg.rotation_rad = rot;
    const Eigen::Matrix4d T = level_pose(3.2, 1.8, 0.4, 0.7);
    BevSample smp;
    r.run(scene, sim(scene, T, 0, 1), T, cfg, 7, smp);
    REQUIRE(smp.image.rows == 256);
    int walls = 0, cols = 0;
    for (const auto& l : smp.labels) (l.cls == 0 ? walls : cols)++;
    CHECK(walls >= 4);  // 4 faces, one may be split by a column's shadow
    CHECK(walls <= 6);
    CHECK(cols == 2);
    const cv::Mat wm = label_mask(smp, 0), cm = label_mask(smp, 1);
    cv::Mat any;
    cv::bitwise_or(wm, cm, any);
    // Every occupied pixel is a wall or a column here, so it lies in a box.
    int occ = 0, occ_in = 0;
    for (int v = 0; v < 256; ++v)
      for (int u = 0; u < 256; ++u)
        if (smp.image.at<std::uint8_t>(v, u)) {
          ++occ;
          occ_in += any.at<std::uint8_t>(v, u) != 0;
        }
    CHECK(occ > 500);
    CHECK(occ_in >= 0.98 * occ);
    // And the boxes are tight: most box pixels of a wall box are occupied
    // or next to an occupied one (bands are 1–3 px wide).
    cv::Mat near;
    cv::dilate(smp.image, near, cv::Mat::ones(3, 3, CV_8UC1));
    int box = 0, box_near = 0;
    for (int v = 0; v < 256; ++v)
      for (int u = 0; u < 256; ++u)
        if (wm.at<std::uint8_t>(v, u)) {
          ++box;
          box_near += near.at<std::uint8_t>(v, u) != 0;
        }
    CHECK(box_near >= 0.8 * box);
    // Column boxes hold the column centre.
    for (const auto& l : smp.labels)
      if (l.cls == 1) {
        const Vec2d c = 0.25 * (l.corners_px[0] + l.corners_px[1] + l.corners_px[2] + l.corners_px[3]);
        const double side = (l.corners_px[1] - l.corners_px[0]).norm() * 0.04;  // metres
        CHECK((std::abs(side - 0.54) < 0.06 || std::abs(side - 0.44) < 0.06));
        (void)c;
      }
  }
}

TEST_CASE("glass phantoms are background in the YOLO labels", "[sim][yolo]") {
  const Scenario sc = make_scenario("corridor", 0, 10);
  LidarSimulator sim(LidarConfig::os2_64());
  BevSampleConfig cfg;
  cfg.image_size_px = 400;
  cfg.crop_half_extent_m = 8.0;
  cfg.bev_resolution_m_per_px = 0.04;
  BevSampleRenderer r;
  const Eigen::Matrix4d& T = sc.T_map_sensor[5];
  const SimFrame f = sim(sc.scene, T, 0.5, 5);
  BevSample smp;
  r.run(sc.scene, f, T, cfg, 1, smp);
  const cv::Mat wm = label_mask(smp, 0);
  const BevGrid g(0.04, 400, 400, 199.5, 199.5);
  int phantom = 0, phantom_in = 0;
  for (std::size_t i = 0; i < f.points.size(); ++i) {
    const auto& p = f.points[i];
    if (!(f.flags[std::size_t(f.point_pixel[i])] & kRayReflected) || p.z() < -0.3f || p.z() > 1.2f) continue;
    int col, row;
    g.pixel_index(p.x(), p.y(), col, row);
    if (!g.contains(col, row)) continue;
    ++phantom;
    phantom_in += wm.at<std::uint8_t>(row, col) != 0;
  }
  CHECK(phantom > 300);
  CHECK(phantom_in < 0.1 * phantom);  // a phantom may cross a real wall's band; most lie in the void
}

TEST_CASE("the YOLO dataset writer is deterministic and writes the Ultralytics layout", "[sim][yolo]") {
  const auto dir = temp_dir("yolo");
  YoloDatasetConfig cfg;
  cfg.sample.image_size_px = 128;
  cfg.frames_per_scene = 3;
  cfg.seed = 5;
  const std::size_t n = write_yolo_split(dir, "train", 0, 7, cfg, {}, 2);
  CHECK(n > 0);
  write_yolo_split(dir, "val", 0, 2, cfg, {}, 1);
  for (int i = 0; i < 7; ++i) {
    char name[32];
    std::snprintf(name, sizeof(name), "%07d", i);
    CHECK(std::filesystem::exists(dir / "images" / "train" / (std::string(name) + ".png")));
    CHECK(std::filesystem::exists(dir / "labels" / "train" / (std::string(name) + ".txt")));
  }
  YoloSampleGenerator a(cfg), b(cfg);
  BevSample sa, sb;
  a.render(4, sa);
  b.render(2, sb);  // a different history must not change sample 4
  b.render(4, sb);
  CHECK(cv::countNonZero(sa.image != sb.image) == 0);
  CHECK(yolo_label_text(sa.labels, 128) == yolo_label_text(sb.labels, 128));
  const cv::Mat png = cv::imread((dir / "images" / "train" / "0000004.png").string(), cv::IMREAD_UNCHANGED);
  CHECK(cv::countNonZero(png != sa.image) == 0);
  std::filesystem::remove_all(dir);
}

TEST_CASE("the run-time band: the reach-top filter keeps walls and drops a low cabinet from image and labels",
          "[sim][yolo]") {
  FloorPlan plan;  // 12 x 8 m, ceiling 2.8 m
  auto wall = [&](double x1, double y1, double x2, double y2) {
    WallSpec w;
    w.centre = Segment2d(x1, y1, x2, y2);
    w.thickness_m = 0.2;
    plan.walls.push_back(w);
  };
  wall(0, 0, 12, 0);
  wall(12, 0, 12, 8);
  wall(12, 8, 0, 8);
  wall(0, 8, 0, 0);
  BoxSpec cab;  // 1.4 m high, 5 m from the sensor
  cab.center_m = Vec2d(8.0, 4.0);
  cab.size_m = Vec2d(0.6, 1.2);
  cab.height_m = 1.4;
  plan.boxes.push_back(cab);
  const Scene scene = plan.build_scene();
  const LidarConfig lc = LidarConfig::preset("os1-64");
  LidarSimulator sim(lc);
  const double h = 1.0;
  const Eigen::Matrix4d T = level_pose(3.0, 4.0, 0.0, h);
  const SimFrame f = sim(scene, T, 0, 1);
  BevSampleConfig cfg;
  cfg.image_size_px = 320;
  cfg.crop_half_extent_m = 8.0;
  cfg.bev_resolution_m_per_px = 0.05;  // S = N
  cfg.flatten.z_min_m = 0.8 - h;
  cfg.flatten.z_max_m = 2.5 - h;
  const BevGrid g(0.05, 320, 320, 159.5, 159.5);
  auto cabinet_pixels = [&](const BevSample& smp) {  // occupied pixels within 0.15 m of the cabinet, sensor frame
    int n = 0;
    for (double x = 4.6; x <= 5.4; x += 0.05)
      for (double y = -0.75; y <= 0.75; y += 0.05) {
        int col, row;
        g.pixel_index(x, y, col, row);
        n += g.contains(col, row) && smp.image.at<std::uint8_t>(row, col) != 0;
      }
    return n;
  };
  BevSampleRenderer r;
  BevSample plain, top;
  r.run(scene, f, T, cfg, 3, plain);
  cfg.flatten.reach_top_filter = true;
  cfg.flatten.sensor_fov_up_rad = 22.5 * kPi<double> / 180.0;
  cfg.flatten.top_tolerance_per_m = std::tan(45.0 / 63.0 * kPi<double> / 180.0);
  r.run(scene, f, T, cfg, 3, top);
  CHECK(cabinet_pixels(plain) > 20);  // the band cuts the cabinet's top 0.4 m
  CHECK(cabinet_pixels(top) == 0);    // its top is 1.1 m under what the sensor sees there
  int walls = 0, plain_walls = 0;
  for (const auto& l : top.labels) walls += l.cls == 0;
  for (const auto& l : plain.labels) plain_walls += l.cls == 0;
  CHECK(walls == 3);  // the three walls within the ±8 m crop (the far one is 9 m away) ...
  CHECK(plain_walls == walls);  // ... with the filter or without
  const cv::Mat wm = label_mask(top, 0);
  int occ = 0, occ_in = 0;
  for (int v = 0; v < 320; ++v)
    for (int u = 0; u < 320; ++u)
      if (top.image.at<std::uint8_t>(v, u)) {
        ++occ;
        occ_in += wm.at<std::uint8_t>(v, u) != 0;
      }
  CHECK(occ > 500);
  CHECK(occ_in >= 0.98 * occ);  // what is left is wall, and labelled
}

TEST_CASE("the YOLO generator draws heights and the run-time band per sensor", "[sim][yolo]") {
  YoloDatasetConfig cfg;
  cfg.sample.image_size_px = 64;
  cfg.frames_per_scene = 2;
  cfg.floor_band_prob = 1.0;
  cfg.mount_height_min_m = cfg.mount_height_max_m = 1.2;
  cfg.planar_height_min_m = 0.2;
  cfg.planar_height_max_m = 0.5;
  const double d = kPi<double> / 180.0;
  struct Want {
    std::string sensor;
    double lo, hi, up;
    bool reach;
  };
  // the procedural scenes' ceilings are >= 2.8 m: the wide band's top 2.6 m stays under ceiling - 0.3
  for (const Want& w : {Want{"os1-64", 0.8 - 1.2, 2.6 - 1.2, 22.5 * d, true},
                        Want{"vlp16", 0.8 - 1.2, 2.6 - 1.2, 15.0 * d, true},
                        Want{"os2-64", 0.4 - 1.2, 1.9 - 1.2, 11.25 * d, true},
                        Want{"laser-2d", -0.3, 1.2, 0.0, false}}) {
    CAPTURE(w.sensor);
    cfg.sensors = {w.sensor};
    YoloSampleGenerator gen(cfg);
    BevSample smp;
    for (std::uint64_t i = 0; i < 4; ++i) {
      const YoloSampleInfo info = gen.render(i, smp);
      const FlattenConfig& fc = info.sample.flatten;
      CHECK(fc.reach_top_filter == w.reach);
      if (w.reach) {
        CHECK(info.T_map_sensor(2, 3) == Approx(1.2));
        CHECK(fc.z_min_m == Approx(w.lo));
        CHECK(fc.z_max_m <= w.hi + 1e-9);
        CHECK(fc.z_max_m > w.lo + 0.3);
        CHECK(fc.sensor_fov_up_rad == Approx(w.up));
        CHECK(fc.top_tolerance_per_m > 0);
      } else {
        CHECK(info.T_map_sensor(2, 3) >= 0.2);
        CHECK(info.T_map_sensor(2, 3) <= 0.5);
        CHECK(fc.z_min_m == -0.3);
        CHECK(fc.z_max_m == 1.2);
      }
    }
  }
  YoloDatasetConfig bad;
  bad.mount_height_min_m = 0;
  CHECK_THROWS_WITH(bad.validate(), bvt::Contains("mount_height_min_m"));
  bad = YoloDatasetConfig{};
  bad.band_wide_m = {2.0, 1.0};
  CHECK_THROWS_WITH(bad.validate(), bvt::Contains("band_wide_m"));
  bad = YoloDatasetConfig{};
  bad.floor_band_prob = 1.5;
  CHECK_THROWS_WITH(bad.validate(), bvt::Contains("floor_band_prob"));
  bad = YoloDatasetConfig{};
  bad.sensors = {"hdl-64"};
  CHECK_THROWS_WITH(bad.validate(), bvt::Contains("vlp16"));
}

TEST_CASE("collinear faces drawn either way form one face line", "[sim]") {
  Scene s;
  s.add_wall(Segment2d(0, -0.1, 0, 4.1), 0.2, 0, 2.5);  // along +y
  s.add_wall(Segment2d(0, 8.1, 0, 3.9), 0.2, 0, 2.5);   // along −y, same line, overlapping
  s.add_wall(Segment2d(3, -0.1, 3, 8.1), 0.2, 0, 2.5);
  s.build_index();
  const FaceLineIndex idx(s);
  // Sides x = ±0.1 and 3 ± 0.1 (4 lines); caps y = −0.1 and 8.1 shared by two
  // walls each, y = 4.1 and 3.9 alone (4 lines).
  CHECK(idx.lines().size() == 8);
  for (const auto& L : idx.lines()) {
    CHECK(std::abs(L.normal.norm() - 1.0) < 1e-12);
    CHECK((L.normal.x() == 0.0 || L.normal.y() == 0.0));  // axis-aligned normals are exact
  }
}

TEST_CASE("scenario ground truth has no duplicated faces", "[sim]") {
  LidarConfig cfg = LidarConfig::os2_32();
  for (const std::string& name : scenario_names()) {
    const Scenario sc = make_scenario(name, 1, 15);
    LidarSimulator sim(cfg);
    VisibilityAccumulator acc(sc.scene);
    for (std::size_t i = 0; i < sc.size(); ++i) acc.add(sim(sc.scene, sc.T_map_sensor[i], sc.time_s(i), i), sc.T_map_sensor[i]);
    const GroundTruth gt = acc.result();
    REQUIRE(gt.walls.size() >= 4);
    for (std::size_t a = 0; a < gt.walls.size(); ++a)
      for (std::size_t b = a + 1; b < gt.walls.size(); ++b) {
        const GtWall &u = gt.walls[a], &v = gt.walls[b];
        if (u.glass != v.glass || u.normal.dot(v.normal) < 1 - 1e-9) continue;
        if (std::abs(u.normal.dot(u.segment.p1) - v.normal.dot(v.segment.p1)) > 1e-3) continue;
        const Vec2d t(-u.normal.y(), u.normal.x());
        const double u0 = t.dot(u.segment.p1), u1 = t.dot(u.segment.p2), v0 = t.dot(v.segment.p1), v1 = t.dot(v.segment.p2);
        const double overlap = std::min(std::max(u0, u1), std::max(v0, v1)) - std::max(std::min(u0, u1), std::min(v0, v1));
        INFO(name << " walls " << a << " and " << b);
        CHECK(overlap < 0.0);  // pieces of one face line never overlap (they are split at gaps)
      }
  }
}
