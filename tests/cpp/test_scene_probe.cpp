#include "catch.hpp"
#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <optional>
#include <random>
#include <vector>

#include "bevstruct/cloud/flatten.hpp"
#include "bevstruct/cloud/scene_probe.hpp"
#include "bevstruct/cloud/sensor_model.hpp"

using namespace bevstruct;

namespace {
// A spinning sensor `h` above the floor in a box room (half sizes ax, ay;
// ceiling c above the floor): the first surface each beam hits, exactly.
std::vector<Vec3f> box_room_scan(const std::vector<double>& elev_rad, int cols, double h, double ceiling, double ax,
                                 double ay) {
  std::vector<Vec3f> out;
  for (double e : elev_rad)
    for (int c = 0; c < cols; ++c) {
      const double a = 2 * kPi<double> * c / cols;
      const Vec3d d(std::cos(e) * std::cos(a), std::cos(e) * std::sin(a), std::sin(e));
      double t = std::numeric_limits<double>::infinity();
      if (std::abs(d.x()) > 1e-12) t = std::min(t, ax / std::abs(d.x()));
      if (std::abs(d.y()) > 1e-12) t = std::min(t, ay / std::abs(d.y()));
      if (d.z() < -1e-12) t = std::min(t, h / -d.z());
      if (d.z() > 1e-12) t = std::min(t, (ceiling - h) / d.z());
      out.push_back((t * d).cast<float>());
    }
  return out;
}

std::vector<double> uniform_rings(int n, double lo_deg, double hi_deg) {
  std::vector<double> e;
  for (int i = 0; i < n; ++i) e.push_back(deg2rad(lo_deg + (hi_deg - lo_deg) * i / std::max(n - 1, 1)));
  return e;
}

SceneProbeResult probe(const std::vector<Vec3f>& pts, std::optional<Mat4<double>> pose = std::nullopt) {
  SceneProbe p;
  const std::span<const Vec3f> frames[1] = {std::span<const Vec3f>(pts)};
  if (!pose) return p.run(frames);
  const std::optional<Mat4<double>> poses[1] = {pose};
  return p.run(frames, poses);
}
}  // namespace

TEST_CASE("scene probe: rings, their top step, floor and ceiling of a box room", "[scene_probe]") {
  struct Sensor {
    int rings;
    double lo, hi;
  };
  const auto [s, h] = GENERATE(std::pair{Sensor{16, -15.0, 15.0}, 0.4}, std::pair{Sensor{32, -30.67, 10.67}, 1.1},
                               std::pair{Sensor{64, -22.5, 22.5}, 0.7}, std::pair{Sensor{128, -45.0, 45.0}, 1.6});
  CAPTURE(s.rings, h);
  const double ceiling = 6.0;  // a hall: the top rings reach the ceiling beyond ring_min_range_m
  const auto pts = box_room_scan(uniform_rings(s.rings, s.lo, s.hi), 512, h, ceiling, 12.0, 9.0);
  const SceneProbeResult r = probe(pts);
  CHECK_FALSE(r.planar);
  CHECK_FALSE(r.non_repetitive);
  CHECK(r.returns == pts.size());
  // A ring whose returns all lie nearer than ring_min_range_m is not seen:
  // the steep downward rings hit the floor within 3 m.
  CHECK(r.rings <= s.rings);
  CHECK(r.rings >= s.rings / 2);
  const double step = deg2rad((s.hi - s.lo) / (s.rings - 1));
  CHECK(r.top_gap_rad == Approx(step).margin(0.001));
  CHECK(r.elevation_max_rad == Approx(deg2rad(s.hi)).margin(0.001));
  REQUIRE(r.floor_z_m.has_value());
  CHECK(*r.floor_z_m == Approx(-h).margin(0.01));
  // The ceiling where the top beam reaches it inside the room; none where no
  // beam can (a near-horizontal ring on the walls is a narrow z peak too, and
  // must not be taken for one).
  const double top_reach = std::tan(deg2rad(s.hi));
  if (top_reach * 9.0 > ceiling - h) {
    REQUIRE(r.ceiling_z_m.has_value());
    CHECK(*r.ceiling_z_m == Approx(ceiling - h).margin(0.01));
  } else if (top_reach * std::hypot(12.0, 9.0) < ceiling - h) {
    CHECK_FALSE(r.ceiling_z_m.has_value());
  }
  CHECK(r.azimuth_coverage_rad == Approx(2 * kPi<double>).margin(0.02));
  CHECK(r.azimuth_step_rad == Approx(2 * kPi<double> / 512).margin(1e-4));
}

TEST_CASE("scene probe: under a low ceiling the highest ring seen beyond ring_min_range_m is the top", "[scene_probe]") {
  // 45 deg beams hit a ceiling 1.2 m up within 1.2 m: the rings measured are
  // those that reach 3 m, the visible top the reach-top test needs there.
  const auto pts = box_room_scan(uniform_rings(128, -45.0, 45.0), 512, 1.6, 2.8, 9.0, 6.0);
  const SceneProbeResult r = probe(pts);
  CHECK(r.elevation_max_rad <= std::atan2(1.2, 3.0) + 0.001);
  CHECK(r.elevation_max_rad >= std::atan2(1.2, 3.0) - deg2rad(1.0));
  CHECK(r.top_gap_rad == Approx(deg2rad(90.0 / 127)).margin(0.001));
}

TEST_CASE("scene probe: the floor of a tilted sensor is found once levelled with its pose", "[scene_probe]") {
  const double h = 0.9, tilt = deg2rad(3.0);
  const auto level = box_room_scan(uniform_rings(64, -22.5, 22.5), 512, h, 2.7, 8.0, 5.0);
  // The sensor pitched by `tilt`: its points are R^T p_level.
  const Eigen::Matrix3d R = Eigen::AngleAxisd(tilt, Eigen::Vector3d::UnitY()).toRotationMatrix();
  std::vector<Vec3f> tilted;
  for (const auto& p : level) tilted.push_back((R.transpose() * p.cast<double>()).cast<float>());
  Mat4<double> T = Mat4<double>::Identity();
  T.block<3, 3>(0, 0) = R;
  T(2, 3) = h;
  const SceneProbeResult posed = probe(tilted, T);
  CHECK(posed.posed);
  REQUIRE(posed.floor_z_m.has_value());
  CHECK(*posed.floor_z_m == Approx(-h).margin(0.01));
  CHECK_FALSE(probe(tilted).posed);
}

TEST_CASE("scene probe: a 2D scan is planar, with its half-plane coverage and beam step", "[scene_probe]") {
  std::vector<Vec3f> pts;
  for (int i = 0; i <= 180; ++i) {  // 1 deg beams over the front half-plane, a wall 4 m ahead
    const double a = deg2rad(-90.0 + i);
    if (i % 7 == 3) continue;  // some beams return nothing
    const double r = std::cos(a) > 0.2 ? 4.0 / std::cos(a) : 20.0;
    pts.emplace_back(float(r * std::cos(a)), float(r * std::sin(a)), 0.f);
  }
  const SceneProbeResult r = probe(pts);
  CHECK(r.planar);
  CHECK(r.rings == 0);
  CHECK_FALSE(r.floor_z_m.has_value());
  CHECK(r.azimuth_coverage_rad == Approx(kPi<double>).margin(deg2rad(2.0)));
  CHECK(r.azimuth_step_rad == Approx(deg2rad(1.0)).margin(1e-4));
}

TEST_CASE("scene probe: irregular elevations that fill the field of view are non-repetitive", "[scene_probe]") {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> U(deg2rad(-7.0), deg2rad(52.0));
  std::vector<Vec3f> pts;
  for (int k = 0; k < 60000; ++k) {  // every return at its own elevation (a rosette over many frames)
    const double e = U(rng), a = 2 * kPi<double> * (k % 997) / 997.0;
    const double r = 6.0;
    pts.emplace_back(float(r * std::cos(a)), float(r * std::sin(a)), float(r * std::tan(e)));
  }
  const SceneProbeResult r = probe(pts);
  CHECK(r.non_repetitive);
  CHECK(r.rings == 0);
  CHECK(r.top_gap_rad > 0);
  CHECK(r.top_gap_rad < deg2rad(0.1));
}

TEST_CASE("scene probe: empty input, no returns, bad points and mismatched poses", "[scene_probe]") {
  SceneProbe p;
  const SceneProbeResult none = p.run({});
  CHECK(none.frames == 0);
  CHECK(none.returns == 0);
  const std::vector<Vec3f> on_axis{Vec3f(0, 0, 1), Vec3f(0, 0, -1)};  // no planar range: no return counted
  CHECK(probe(on_axis).returns == 0);
  std::vector<Vec3f> bad{Vec3f(1, 2, 0), Vec3f(std::nanf(""), 0, 0)};
  CHECK_THROWS_WITH(probe(bad), bvt::Contains("point 1 is not finite"));
  const std::span<const Vec3f> frames[2] = {std::span<const Vec3f>(on_axis), std::span<const Vec3f>(on_axis)};
  const std::optional<Mat4<double>> one_pose[1] = {Mat4<double>::Identity()};
  CHECK_THROWS_WITH(p.run(frames, one_pose), bvt::Contains("1 poses for 2 frames"));
  SceneProbeConfig c;
  c.elevation_bin_rad = 0;
  CHECK_THROWS_WITH(SceneProbe(c), bvt::Contains("elevation_bin_rad"));
  c = {};
  c.min_surface_fraction = 1.5;
  CHECK_THROWS_WITH(SceneProbe(c), bvt::Contains("min_surface_fraction"));
}

TEST_CASE("reach-top filter: the per-metre slack keeps a wall whose top ring sits a ring step low", "[flatten]") {
  // A wall at 10 m whose highest return in the band sits 0.30 m under the
  // band top, as with 2 deg rings; a box at 10 m that stops 0.9 m under it.
  std::vector<Vec3f> pts;
  for (float z = -0.2f; z <= 0.9f; z += 0.05f) pts.emplace_back(10.0f, 0.0f, z);
  for (float z = -0.2f; z <= 0.3f; z += 0.05f) pts.emplace_back(0.0f, 10.0f, z);
  FlattenConfig cfg;
  cfg.z_max_m = 1.2;
  cfg.reach_top_filter = true;
  cfg.sensor_fov_up_rad = deg2rad(15.0);  // visible top at 10 m: 2.7 m, capped by the band's 1.2
  std::vector<Vec2f> out;
  Flattener<float> strict(cfg);
  strict.run(std::span<const Vec3f>(pts), out);
  CHECK(out.empty());  // 0.9 < 1.2 - 0.1: the wall is dropped with the box
  cfg.top_tolerance_per_m = std::tan(deg2rad(2.0));  // 0.35 m at 10 m
  Flattener<float> slack(cfg);
  slack.run(std::span<const Vec3f>(pts), out);
  REQUIRE_FALSE(out.empty());
  for (const auto& p : out) CHECK(p.x() == Approx(10.0f));  // the wall only
  cfg.top_tolerance_per_m = 2.0;
  CHECK_THROWS_WITH(Flattener<float>(cfg), bvt::Contains("top_tolerance_per_m"));
}
