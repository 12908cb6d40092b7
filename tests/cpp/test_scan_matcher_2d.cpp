// The 2D scan matcher (odometry/scan_matcher_2d.hpp): poses of simulated
// planar laser scans against the simulator's true poses, the degenerate and
// bad inputs.
#include <cmath>
#include <span>
#include <string>
#include <vector>

#include "bevstruct/odometry/scan_matcher_2d.hpp"
#include "bevstruct/sim/lidar.hpp"
#include "bevstruct/sim/scenarios.hpp"
#include "catch.hpp"

using namespace bevstruct;

namespace {

// The simulated laser's scans of scenario `name` (sensor frame, 2D) and the true poses relative to the first.
struct Walk2D {
  std::vector<std::vector<Vec2f>> scans;
  std::vector<SE2d> truth;
};

Walk2D walk_2d(const char* name, int frames) {
  const sim::Scenario sc = sim::make_scenario(name, 0, frames);
  sim::LidarSimulator lidar(sim::LidarConfig::laser_2d());
  sim::SimFrame fr;
  Walk2D w;
  const SE2d T0 = SE2d::from_matrix4(sc.T_map_sensor[0]);
  for (std::size_t i = 0; i < sc.size(); ++i) {
    lidar.run(sc.scene, sc.T_map_sensor[i], sc.time_s(i), i, fr);
    std::vector<Vec2f> s;
    for (const auto& p : fr.points) s.emplace_back(p.x(), p.y());
    w.scans.push_back(std::move(s));
    w.truth.push_back(T0.inverse() * SE2d::from_matrix4(sc.T_map_sensor[i]));
  }
  return w;
}

}  // namespace

TEST_CASE("2D scan matcher: simulated laser walks are tracked within a few cm and a degree", "[odometry]") {
  // 60 frames: 0.15-0.3 m a scan; the garage at its default 200 (0.22 m a scan), whose walk turns 36° in its first step.
  for (const char* name : {"garage", "corridor", "laboratory", "hallway"}) {
    INFO(name);
    const Walk2D w = walk_2d(name, std::string(name) == "garage" ? 0 : 60);
    ScanMatcher2D sm;
    double worst_m = 0, worst_rad = 0;
    int matched = 0;
    for (std::size_t i = 0; i < w.scans.size(); ++i) {
      const ScanMatch2D r = sm.run(std::span<const Vec2f>(w.scans[i]));
      matched += r.matched;
      const SE2d e = w.truth[i].inverse() * r.T_map_sensor;
      worst_m = std::max(worst_m, std::hypot(e.x_m, e.y_m));
      worst_rad = std::max(worst_rad, std::abs(e.yaw_rad));
    }
    CHECK(matched == int(w.scans.size()));
    CHECK(worst_m < 0.10);
    CHECK(worst_rad < deg2rad(1.0));
    CHECK(sm.scans() == int(w.scans.size()));
    CHECK(sm.map_size() > 0);
  }
}

TEST_CASE("2D scan matcher: same input, same poses; reset starts a new map frame", "[odometry]") {
  const Walk2D w = walk_2d("corridor", 20);
  ScanMatcher2D a, b;
  for (const auto& s : w.scans) {
    const ScanMatch2D ra = a.run(std::span<const Vec2f>(s)), rb = b.run(std::span<const Vec2f>(s));
    REQUIRE(ra.T_map_sensor.x_m == rb.T_map_sensor.x_m);
    REQUIRE(ra.T_map_sensor.y_m == rb.T_map_sensor.y_m);
    REQUIRE(ra.T_map_sensor.yaw_rad == rb.T_map_sensor.yaw_rad);
  }
  a.reset();
  CHECK(a.scans() == 0);
  const ScanMatch2D first = a.run(std::span<const Vec2f>(w.scans.back()));
  CHECK(first.T_map_sensor.x_m == 0.0);
  CHECK(first.keyframe);
}

TEST_CASE("2D scan matcher: a scan seen again from a known offset is registered to it", "[odometry]") {
  // A room with walls in both directions, scanned once, then the same scan
  // moved by a known motion (the scan of a sensor that moved by its inverse).
  std::vector<Vec2f> room;
  for (double t = -4; t <= 4; t += 0.02) {
    room.emplace_back(float(t), 3.f);
    room.emplace_back(float(t), -3.f);
  }
  for (double t = -3; t <= 3; t += 0.02) {
    room.emplace_back(4.f, float(t));
    room.emplace_back(-4.f, float(t));
  }
  for (double t = 0; t <= 1.5; t += 0.02) room.emplace_back(1.f + float(t), 0.5f);  // an inner wall, not symmetric
  const SE2d motion(0.15, -0.08, deg2rad(3.0));
  std::vector<Vec2f> moved;
  for (const Vec2f& p : room) moved.push_back((motion.inverse() * Vec2d(p.cast<double>())).cast<float>());
  ScanMatcher2D sm;
  sm.run(std::span<const Vec2f>(room));
  const ScanMatch2D r = sm.run(std::span<const Vec2f>(moved));
  REQUIRE(r.matched);
  CHECK(r.T_map_sensor.x_m == Approx(motion.x_m).margin(0.005));
  CHECK(r.T_map_sensor.y_m == Approx(motion.y_m).margin(0.005));
  CHECK(r.T_map_sensor.yaw_rad == Approx(motion.yaw_rad).margin(1e-3));
  CHECK(r.rms_m < 0.01);
}

TEST_CASE("2D scan matcher: bad input is a named error; a scan with nothing to match keeps its prediction",
          "[odometry]") {
  ScanMatcher2D sm;
  std::vector<Vec2f> bad = {{1.f, 2.f}, {std::nanf(""), 0.f}};
  CHECK_THROWS_WITH(sm.run(std::span<const Vec2f>(bad)), bvt::Contains("scan point 1 is not finite"));
  const std::vector<Vec2f> empty;
  CHECK_THROWS_WITH(sm.run(std::span<const Vec2f>(empty)), bvt::Contains("the first scan has 0 points"));
  std::vector<Vec2f> wall;
  for (double t = -3; t <= 3; t += 0.02) wall.emplace_back(2.f, float(t));
  sm.run(std::span<const Vec2f>(wall));
  const ScanMatch2D none = sm.run(std::span<const Vec2f>(empty));
  CHECK_FALSE(none.matched);
  CHECK_FALSE(none.keyframe);
  CHECK(none.T_map_sensor.x_m == 0.0);
  ScanMatcher2DConfig c;
  c.max_correspondence_m = 0.01;
  CHECK_THROWS_WITH(c.validate(), bvt::Contains("max_correspondence_m"));
  c = {};
  c.min_correspondences = 2;
  CHECK_THROWS_WITH(ScanMatcher2D(c), bvt::Contains("min_correspondences"));
}
