// The offline steps on accumulated endpoints (offline/static_points.hpp,
// wall_distance.hpp, map_align.hpp, map_complete.hpp): the static rule and the
// nearest-wall distance against brute-force oracles (every pair of points,
// every wall), the SE(2) between two maps on known motions (quarter-turn
// wraps, one wall direction), the completion of a map on a small scene, and
// bad input.
#include "catch.hpp"

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <set>
#include <vector>

#include "bevstruct/offline/map_align.hpp"
#include "bevstruct/offline/map_complete.hpp"
#include "bevstruct/offline/static_points.hpp"
#include "bevstruct/offline/wall_distance.hpp"

using namespace bevstruct;

namespace offline_map_test {

/// The static rule by brute force: for point i, the scans of every point whose
/// cell is within one cell of i's in x and y.
std::vector<std::uint8_t> brute_static(const std::vector<Vec2d>& p, const std::vector<std::int64_t>& ids,
                                       const StaticPointsConfig& c) {
  std::vector<std::uint8_t> out(p.size(), 0);
  for (std::size_t i = 0; i < p.size(); ++i) {
    const double cx = std::floor(p[i].x() / c.cell_m), cy = std::floor(p[i].y() / c.cell_m);
    std::set<std::int64_t> scans;
    for (std::size_t j = 0; j < p.size(); ++j)
      if (std::abs(std::floor(p[j].x() / c.cell_m) - cx) <= 1 && std::abs(std::floor(p[j].y() / c.cell_m) - cy) <= 1)
        scans.insert(ids[j]);
    out[i] = int(scans.size()) >= c.min_scans && *scans.rbegin() - *scans.begin() >= c.min_span;
  }
  return out;
}

/// The nearest-wall distance by brute force over every wall.
double brute_distance(const Vec2d& p, const std::vector<Segment2d>& walls, double max_m) {
  double d = std::numeric_limits<double>::infinity();
  for (const auto& w : walls) d = std::min(d, point_segment_distance(p, w));
  return d <= max_m ? d : std::numeric_limits<double>::infinity();
}

Segment2d transformed(const Segment2d& s, double x, double y, double yaw) {
  const double c = std::cos(yaw), sn = std::sin(yaw);
  const auto f = [&](const Vec2d& p) { return Vec2d(c * p.x() - sn * p.y() + x, sn * p.x() + c * p.y() + y); };
  return {f(s.p1), f(s.p2)};
}

/// The walls as seen from a sensor at pose (x, y, yaw) of their frame.
std::vector<Segment2d> seen_from(const std::vector<Segment2d>& w, double x, double y, double yaw) {
  const double c = std::cos(yaw), s = std::sin(yaw);
  const double ix = -(c * x + s * y), iy = -(-s * x + c * y);
  std::vector<Segment2d> out;
  for (const auto& seg : w) out.push_back(transformed(seg, ix, iy, -yaw));
  return out;
}

double wrapped(double a) { return std::atan2(std::sin(a), std::cos(a)); }

const std::vector<Segment2d> kFlat = {{0, 0, 6, 0}, {6, 0, 6, 3}, {6, 3, 2.5, 3}, {2.5, 3, 2.5, 5},
                                      {2.5, 5, 0, 5}, {0, 5, 0, 0}, {4, 0, 4, 1.5}};

/// Points along a→b every `step` m with Gaussian noise, all of scan `scan`.
void scan_line(std::vector<Vec2d>& pts, std::vector<std::int64_t>& ids, Vec2d a, Vec2d b, double step,
               double noise, std::int64_t scan, std::mt19937& rng) {
  std::normal_distribution<double> g(0.0, noise);
  const int n = int((b - a).norm() / step);
  for (int k = 0; k <= n; ++k) {
    pts.push_back(a + (b - a) * (double(k) / n) + Vec2d(g(rng), g(rng)));
    ids.push_back(scan);
  }
}

}  // namespace offline_map_test

using namespace offline_map_test;

TEST_CASE("offline: the static rule equals a brute-force scan over point pairs", "[offline]") {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 40; ++trial) {
    std::uniform_int_distribution<int> lattice(-8, 8), scan(0, 6 + trial % 5);
    std::uniform_real_distribution<double> jitter(0.0, 0.02);
    std::vector<Vec2d> p;
    std::vector<std::int64_t> ids;
    const int n = 1 + trial * 7;
    for (int i = 0; i < n; ++i) {
      p.emplace_back(lattice(rng) * 0.05 + jitter(rng), lattice(rng) * 0.05 - jitter(rng));
      ids.push_back(std::int64_t(scan(rng)) * 5 - 12);
    }
    StaticPointsConfig c;
    c.cell_m = 0.04 + 0.01 * (trial % 7);
    c.min_scans = 1 + trial % 4;
    c.min_span = (trial * 3) % 13;
    StaticPoints sp(c);
    const auto got = sp.run(p, ids);
    CHECK(got == brute_static(p, ids, c));
    CHECK(sp.run(p, ids) == got);  // reused buffers: the same answer again
  }
}

TEST_CASE("offline: the static rule by hand", "[offline]") {
  // a wall point seen by scans 0, 20, 40; a person at scans 5, 6, 7; a place seen twice; a neighbour cell
  const std::vector<Vec2d> p = {{2, 3}, {2, 3}, {2, 3}, {5, 5}, {5.02, 5.01}, {5, 4.99}, {8, 8}, {8, 8}, {2.09, 3}};
  const std::vector<std::int64_t> ids = {0, 20, 40, 5, 6, 7, 3, 50, 60};
  StaticPointsConfig c;
  c.min_span = 10;
  CHECK(static_mask(p, ids, c) == std::vector<std::uint8_t>{1, 1, 1, 0, 0, 0, 0, 0, 1});
  CHECK(static_mask({}, {}, c).empty());
  // extreme ids: the span is computed without overflow
  const std::vector<Vec2d> q = {{0, 0}, {0, 0}, {0, 0}};
  const std::vector<std::int64_t> big = {std::numeric_limits<std::int64_t>::min(), 0,
                                         std::numeric_limits<std::int64_t>::max()};
  CHECK(static_mask(q, big) == std::vector<std::uint8_t>{1, 1, 1});
  CHECK_THROWS_WITH(static_mask(q, std::vector<std::int64_t>{1, 2}), bvt::Contains("2 scan ids for 3 points"));
  CHECK_THROWS_WITH(static_mask(std::vector<Vec2d>{{0, NAN}}, std::vector<std::int64_t>{0}),
                    bvt::Contains("point 0 is not finite"));
  CHECK_THROWS_WITH(static_mask(std::vector<Vec2d>{{1e12, 0}}, std::vector<std::int64_t>{0}),
                    bvt::Contains("beyond 2^30 cells"));
  StaticPointsConfig bad;
  bad.cell_m = 0;
  CHECK_THROWS_WITH(StaticPoints(bad), bvt::Contains("StaticPointsConfig.cell_m"));
  bad = {};
  bad.min_span = -1;
  CHECK_THROWS_WITH(StaticPoints(bad), bvt::Contains("StaticPointsConfig.min_span"));
}

TEST_CASE("offline: nearest-wall distance equals a brute-force scan over every wall", "[offline]") {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-4, 4), q(-5, 5);
  std::vector<Segment2d> walls = {{1, 1, 1, 1}, {-3, 0, 3, 0}, {0, -3, 0, 3}, {-50, -50, 60, 40}};
  for (int i = 0; i < 30; ++i) walls.emplace_back(u(rng), u(rng), u(rng), u(rng));
  std::vector<Vec2d> pts;
  for (int i = 0; i < 3000; ++i) pts.emplace_back(q(rng), q(rng));
  for (double max_m : {0.02, 0.1, 0.3, 2.0}) {
    WallDistance wd(WallDistanceConfig{max_m});
    wd.set_walls(walls);
    const std::vector<double> got = wd.run(pts);
    int finite = 0;
    for (std::size_t i = 0; i < pts.size(); ++i) {
      const double ref = brute_distance(pts[i], walls, max_m);
      finite += std::isfinite(ref);
      CHECK(got[i] == ref);  // the same candidate formula, so the same double
    }
    CHECK(finite > 0);
    CHECK(finite < int(pts.size()));
  }
  CHECK(std::isinf(distance_to_walls(std::vector<Vec2d>{{0, 0}}, {}, 0.1)[0]));
  CHECK(distance_to_walls({}, walls, 0.1).empty());
  CHECK_THROWS_WITH(WallDistance(WallDistanceConfig{0.0}), bvt::Contains("WallDistanceConfig.max_m"));
  CHECK_THROWS_WITH(distance_to_walls(std::vector<Vec2d>{{0, 0}}, std::vector<Segment2d>{{0, 0, NAN, 1}}, 0.1),
                    bvt::Contains("wall 0 has a non-finite end"));
}

TEST_CASE("offline: wall offset recovers known motions, through the quarter-turn wraps", "[offline]") {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> t(-3, 3), a(-kPi<double>, kPi<double>), tilt(-0.8, 0.8);
  std::vector<std::array<double, 4>> cases = {{0.7, -1.1, kPi<double> / 4 - 1e-4, 0.0},
                                              {0.7, -1.1, -kPi<double> / 4 + 1e-4, kPi<double> / 4},
                                              {0.7, -1.1, kPi<double> / 2, kPi<double> / 2 - 1e-4},
                                              {0.0, 0.0, 0.0, 0.0}};
  for (int i = 0; i < 50; ++i) cases.push_back({t(rng), t(rng), a(rng), tilt(rng)});
  for (const auto& [x, y, yaw, tl] : cases) {
    std::vector<Segment2d> room;
    for (const auto& s : kFlat) room.push_back(transformed(s, 0.3, -0.2, tl));
    const WallOffset r = wall_offset(room, seen_from(room, x, y, yaw));
    CHECK(std::abs(wrapped(r.yaw_rad - yaw)) < 1e-6);
    CHECK(std::abs(r.x_m - x) < 0.05);
    CHECK(std::abs(r.y_m - y) < 0.05);
    CHECK(r.score == Approx(1.0));
  }
}

TEST_CASE("offline: wall offset with one wall direction and bad input", "[offline]") {
  // vertical walls only: x observable, y (along them) is not and stays 0
  const std::vector<Segment2d> corridor = {{0, 0, 0, 9}, {2.2, 1, 2.2, 7}, {5.0, -1, 5.0, 3}};
  const WallOffset r = wall_offset(corridor, seen_from(corridor, 0.6, 1.4, 0.25));
  CHECK(std::abs(wrapped(2 * (r.yaw_rad - 0.25))) < 1e-6);
  CHECK(std::abs(r.x_m - 0.6) < 0.05);
  CHECK(std::abs(r.y_m) < 1e-9);
  CHECK(r.score == Approx(1.0));
  CHECK_THROWS_WITH(wall_offset(kFlat, {}), bvt::Contains("both maps need walls"));
  CHECK_THROWS_WITH(wall_offset(kFlat, std::vector<Segment2d>{{1, 1, 1, 1}}), bvt::Contains("zero length"));
  WallAlignConfig bad;
  bad.angle_tol_rad = 1.0;
  CHECK_THROWS_WITH(WallAligner(bad), bvt::Contains("WallAlignConfig.angle_tol_rad"));
  // the dominant direction is the Manhattan optimiser's, in [0, π/2)
  const double th = dominant_wall_direction(seen_from(kFlat, 0, 0, -0.3));
  CHECK(th >= 0);
  CHECK(th < kPi<double> / 2);
  CHECK(std::abs(wrap_to_quarter(th - 0.3)) < 1e-9);
  CHECK(std::isnan(dominant_wall_direction(std::vector<Segment2d>{{1, 1, 1, 1}})));
}

TEST_CASE("offline: completion adds the unmapped wall only", "[offline]") {
  // wall A is mapped; B (vertical, 4 m) is not; C is one scan's stroke (a person)
  std::mt19937 rng(2);
  std::vector<Vec2d> pts;
  std::vector<std::int64_t> ids;
  for (int s = 0; s < 4; ++s) {
    scan_line(pts, ids, {0, 0}, {6, 0}, 0.02, 0.005, s, rng);
    scan_line(pts, ids, {8, 1}, {8, 5}, 0.02, 0.005, s, rng);
  }
  scan_line(pts, ids, {2, 3}, {4, 3}, 0.02, 0.0, 9, rng);
  const std::vector<Segment2d> walls = {{0, 0, 6, 0}};
  MapCompleter mc;
  const MapCompletion r = mc.run(walls, pts, ids);
  CHECK(r.hough_threshold == 16);
  CHECK(r.candidates >= 1);
  REQUIRE(r.added.size() == 1);
  const Segment2d& b = r.added[0];
  CHECK(std::abs(b.p1.x() - 8) < 0.03);
  CHECK(std::abs(b.p2.x() - 8) < 0.03);
  CHECK(std::abs(std::min(b.p1.y(), b.p2.y()) - 1) < 0.1);
  CHECK(std::abs(std::max(b.p1.y(), b.p2.y()) - 5) < 0.1);
  // with B mapped too, nothing is added; the same input gives the same output
  const std::vector<Segment2d> both = {walls[0], b};
  CHECK(mc.run(both, pts, ids).added.empty());
  const MapCompletion again = mc.run(walls, pts, ids);
  REQUIRE(again.added.size() == 1);
  CHECK(again.added[0].p1 == b.p1);
  CHECK(again.added[0].p2 == b.p2);
  // nothing to work on
  CHECK(mc.run(walls, {}, {}).candidates == 0);
}

TEST_CASE("offline: completion config and bad input", "[offline]") {
  MapCompleteConfig c;
  CHECK(c.hough_config().threshold == 16);
  c.votes_m = 2.25;
  c.resolution_m = 0.5;  // 4.5 votes: round half to even, as Python's round()
  CHECK(c.hough_config().threshold == 4);
  c.votes_m = 0.01;
  CHECK(c.hough_config().threshold == 2);  // at least 2
  c = {};
  c.resolution_m = 0.6;
  CHECK_THROWS_WITH(MapCompleter(c), bvt::Contains("too coarse"));
  c = {};
  c.tol_m = NAN;
  CHECK_THROWS_WITH(MapCompleter(c), bvt::Contains("MapCompleteConfig.tol_m"));
  c = {};
  c.refine.min_scans = 0;
  CHECK_THROWS_WITH(MapCompleter(c), bvt::Contains("WallRefineConfig.min_scans"));
  c = {};
  c.hough = HoughConfig{};
  c.hough->threshold = 0;
  CHECK_THROWS_WITH(MapCompleter(c), bvt::Contains("HoughConfig.threshold"));
  MapCompleter mc;
  const std::vector<Vec2d> p = {{0, 0}, {1, 0}};
  CHECK_THROWS_WITH(mc.run({}, p, std::vector<std::int64_t>{0}), bvt::Contains("1 scan ids for 2 points"));
  CHECK_THROWS_WITH(mc.run({}, p, std::vector<std::int64_t>{0, std::int64_t(1) << 40}), bvt::Contains("int32"));
  CHECK_THROWS_WITH(mc.run(std::vector<Segment2d>{{0, 0, 1, NAN}}, p, std::vector<std::int64_t>{0, 1}),
                    bvt::Contains("wall 0 has a non-finite end"));
  // static points 5 km apart: over the image size limit
  std::vector<Vec2d> far;
  std::vector<std::int64_t> fid;
  for (int s = 0; s < 3; ++s) {
    far.push_back({0, 0});
    far.push_back({5000, 0});
    fid.push_back(s);
    fid.push_back(s);
  }
  CHECK_THROWS_WITH(mc.run({}, far, fid), bvt::Contains("16384 px"));
}
