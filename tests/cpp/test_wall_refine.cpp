// Wall refinement against accumulated points (offline/wall_refine.hpp): the
// refit of an offset wall, trimming and splitting at door gaps, the kept and
// dropped cases, degenerate input (empty, vertical, through the origin,
// negative coordinates), bad input, and the grid index against a brute-force
// scan of every point.
#include "catch.hpp"
#include <cmath>
#include <random>
#include <vector>

#include "bevstruct/offline/wall_refine.hpp"

using namespace bevstruct;

namespace {

/// Points along the segment a→b every `step` m, offset `off` m to its left, with noise.
void add_line(std::vector<Vec2d>& pts, Vec2d a, Vec2d b, double step, double off, double noise, std::mt19937& rng) {
  std::normal_distribution<double> g(0.0, noise);
  const Vec2d d = b - a;
  const double L = d.norm();
  const Vec2d t = d / L, n(-t.y(), t.x());
  for (double s = 0; s <= L + 1e-9; s += step) pts.push_back(a + t * s + n * (off + (noise > 0 ? g(rng) : 0.0)));
}

double line_distance(const Segment2d& s, const Vec2d& p) {
  const Vec2d t = (s.p2 - s.p1).normalized();
  const Vec2d r = p - s.p1;
  return std::abs(r.x() * t.y() - r.y() * t.x());
}

}  // namespace

TEST_CASE("wall refine: a wall 4 cm off its points is moved onto them", "[refine]") {
  std::mt19937 rng(1);
  for (const auto& [a, b] : {std::pair{Vec2d(0, 2), Vec2d(6, 2)},          // horizontal
                             std::pair{Vec2d(3, -4), Vec2d(3, 4)},         // vertical
                             std::pair{Vec2d(-3, -3), Vec2d(3, 3)},        // a line through the origin
                             std::pair{Vec2d(-9, -1), Vec2d(-4, -6.5)}}) {  // negative coordinates, oblique
    std::vector<Vec2d> pts;
    add_line(pts, a, b, 0.02, 0.0, 0.01, rng);
    const Vec2d t = (b - a).normalized(), n(-t.y(), t.x());
    const Segment2d wall(a + n * 0.04, b + n * 0.04);
    const auto out = refine_walls(std::span<const Segment2d>(&wall, 1), pts);
    REQUIRE(out.size() == 1);
    CHECK(out[0].refit);
    CHECK(out[0].source == 0);
    CHECK(out[0].points == int(pts.size()));
    CHECK(line_distance(out[0].segment, a) < 0.005);
    CHECK(line_distance(out[0].segment, b) < 0.005);
    CHECK(out[0].segment.length() == Approx((b - a).norm()).margin(0.06));
  }
}

TEST_CASE("wall refine: a door gap splits the wall, a short gap is bridged, unsupported ends are trimmed", "[refine]") {
  std::mt19937 rng(2);
  std::vector<Vec2d> pts;
  add_line(pts, Vec2d(0, 0), Vec2d(3, 0), 0.02, 0.0, 0.0, rng);    // 3 m of wall
  add_line(pts, Vec2d(3.9, 0), Vec2d(6, 0), 0.02, 0.0, 0.0, rng);  // a 0.9 m door, then 2.1 m
  add_line(pts, Vec2d(6.3, 0), Vec2d(8, 0), 0.02, 0.0, 0.0, rng);  // a 0.3 m gap (bridged), then 1.7 m
  // The map's wall bridges the door and runs 1 m past the last point.
  const Segment2d wall(Vec2d(0, 0), Vec2d(9, 0));
  const auto out = refine_walls(std::span<const Segment2d>(&wall, 1), pts);
  REQUIRE(out.size() == 2);
  CHECK(out[0].segment.p1.x() == Approx(0.0).margin(0.05));
  CHECK(out[0].segment.p2.x() == Approx(3.0).margin(0.06));
  CHECK(out[1].segment.p1.x() == Approx(3.9).margin(0.06));
  CHECK(out[1].segment.p2.x() == Approx(8.0).margin(0.06));
  for (const auto& r : out) {
    CHECK(r.source == 0);
    CHECK(std::abs(r.segment.p1.y()) < 1e-6);
  }
  // A wider max_gap_m bridges the door too; a 0 gap splits at the 0.3 m gap as well.
  WallRefineConfig wide;
  wide.max_gap_m = 1.0;
  CHECK(refine_walls(std::span<const Segment2d>(&wall, 1), pts, wide).size() == 1);
  WallRefineConfig tight;
  tight.max_gap_m = 0.0;
  CHECK(refine_walls(std::span<const Segment2d>(&wall, 1), pts, tight).size() == 3);
}

TEST_CASE("wall refine: kept without evidence, dropped when supported nowhere, refit rejected past max_shift_m",
          "[refine]") {
  std::mt19937 rng(3);
  std::vector<Vec2d> pts;
  add_line(pts, Vec2d(0, 0), Vec2d(4, 0), 0.02, 0.0, 0.0, rng);
  // No points near it: kept as it is.
  const Segment2d far(Vec2d(0, 5), Vec2d(4, 5));
  auto out = refine_walls(std::span<const Segment2d>(&far, 1), pts);
  REQUIRE(out.size() == 1);
  CHECK(out[0].points == 0);
  CHECK_FALSE(out[0].refit);
  CHECK(out[0].segment.p1 == far.p1);
  CHECK(out[0].segment.p2 == far.p2);
  // Empty point set: every wall kept.
  out = refine_walls(std::span<const Segment2d>(&far, 1), std::span<const Vec2d>());
  REQUIRE(out.size() == 1);
  CHECK(out[0].segment.p1 == far.p1);
  // Empty wall list: nothing.
  CHECK(refine_walls(std::span<const Segment2d>(), pts).empty());
  // A wall 8 cm off (inside the 10 cm gather band) with max_shift_m 5 cm: the
  // refit is rejected, and against its own line no point is within 5 cm: dropped.
  const Segment2d off(Vec2d(0, 0.08), Vec2d(4, 0.08));
  WallRefineConfig strict;
  strict.max_shift_m = 0.05;
  out = refine_walls(std::span<const Segment2d>(&off, 1), pts, strict);
  CHECK(out.empty());
  // With the default 10 cm it is refitted onto the points.
  out = refine_walls(std::span<const Segment2d>(&off, 1), pts);
  REQUIRE(out.size() == 1);
  CHECK(out[0].refit);
  CHECK(std::abs(out[0].segment.p1.y()) < 1e-6);
  // A zero-length wall is kept as it is.
  const Segment2d dot(Vec2d(1, 0), Vec2d(1, 0));
  out = refine_walls(std::span<const Segment2d>(&dot, 1), pts);
  REQUIRE(out.size() == 1);
  CHECK(out[0].segment.p1 == dot.p1);
}

TEST_CASE("wall refine: clutter beside a wall does not pull the fit", "[refine]") {
  std::mt19937 rng(4);
  std::vector<Vec2d> pts;
  add_line(pts, Vec2d(0, 0), Vec2d(5, 0), 0.02, 0.0, 0.01, rng);
  add_line(pts, Vec2d(1, 0.09), Vec2d(2, 0.09), 0.01, 0.0, 0.0, rng);  // a shelf front 9 cm in front of it
  const Segment2d wall(Vec2d(0, 0.03), Vec2d(5, 0.03));
  const auto out = refine_walls(std::span<const Segment2d>(&wall, 1), pts);
  REQUIRE(out.size() == 1);
  CHECK(std::abs(out[0].segment.p1.y()) < 0.01);
  CHECK(std::abs(out[0].segment.p2.y()) < 0.01);
}

TEST_CASE("wall refine: the grid index gathers exactly what a scan of every point gathers", "[refine]") {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-12.0, 12.0), len(0.2, 8.0), ang(-3.2, 3.2);
  for (int trial = 0; trial < 20; ++trial) {
    std::vector<Vec2d> pts;
    std::vector<Segment2d> walls;
    for (int k = 0; k < 15; ++k) {
      const Vec2d a(u(rng), u(rng));
      const double th = ang(rng), L = len(rng);
      const Vec2d b = a + Vec2d(std::cos(th), std::sin(th)) * L;
      add_line(pts, a, b, 0.03, 0.0, 0.02, rng);
      walls.emplace_back(a + Vec2d(0.02, -0.03), b + Vec2d(-0.01, 0.04));
    }
    for (int k = 0; k < 2000; ++k) pts.emplace_back(u(rng), u(rng));  // scattered clutter
    walls.emplace_back(Vec2d(0, 0), Vec2d(0, 0));                     // degenerate
    WallRefineConfig cfg;
    cfg.cell_m = trial % 2 ? 0.3 : 1.7;
    WallRefiner r(cfg);
    r.set_points(pts);
    const auto a = r.run(walls), b = r.run_bruteforce(walls);
    REQUIRE(a.size() == b.size());
    for (std::size_t i = 0; i < a.size(); ++i) {
      CHECK(a[i].source == b[i].source);
      CHECK(a[i].points == b[i].points);
      CHECK(a[i].refit == b[i].refit);
      CHECK(a[i].segment.p1 == b[i].segment.p1);
      CHECK(a[i].segment.p2 == b[i].segment.p2);
    }
  }
}

TEST_CASE("wall refine: bad input is a named error", "[refine]") {
  WallRefineConfig c;
  c.fit_band_m = 0;
  CHECK_THROWS_WITH(c.validate(), bvt::Contains("fit_band_m"));
  c = {};
  c.min_points = 1;
  CHECK_THROWS_WITH(WallRefiner(c), bvt::Contains("min_points"));
  c = {};
  c.max_gap_m = std::nan("");
  CHECK_THROWS_WITH(c.validate(), bvt::Contains("max_gap_m"));
  WallRefiner r;
  std::vector<Vec2d> pts{Vec2d(0, 0), Vec2d(std::nan(""), 1.0)};
  CHECK_THROWS_WITH(r.set_points(pts), bvt::Contains("point 1 is not finite"));
  pts = {Vec2d(1e12, 0)};
  CHECK_THROWS_WITH(r.set_points(pts), bvt::Contains("beyond"));
  const Segment2d bad(Vec2d(0, 0), Vec2d(std::numeric_limits<double>::infinity(), 0));
  CHECK_THROWS_WITH(r.run(std::span<const Segment2d>(&bad, 1)), bvt::Contains("wall 0 has a non-finite end"));
}

TEST_CASE("wall refine: with min_scans a stretch seen by one scan only does not support the wall", "[refine]") {
  std::mt19937 rng(6);
  std::vector<Vec2d> pts;
  std::vector<int> ids;
  // x 0-3 m seen by scans 0, 1 and 2; x 3-6 m by scan 7 only (a person walking along it).
  for (int scan = 0; scan < 3; ++scan) {
    add_line(pts, Vec2d(0, 0), Vec2d(3, 0), 0.02, 0.0, 0.005, rng);
    ids.resize(pts.size(), scan);
  }
  add_line(pts, Vec2d(3.02, 0), Vec2d(6, 0), 0.02, 0.0, 0.005, rng);
  ids.resize(pts.size(), 7);
  const Segment2d wall(Vec2d(0, 0.01), Vec2d(6, 0.01));
  WallRefineConfig cfg;
  auto out = refine_walls(std::span<const Segment2d>(&wall, 1), pts, cfg, ids);  // min_scans 1: all of it
  REQUIRE(out.size() == 1);
  CHECK(out[0].segment.length() == Approx(6.0).margin(0.06));
  cfg.min_scans = 2;
  out = refine_walls(std::span<const Segment2d>(&wall, 1), pts, cfg, ids);
  REQUIRE(out.size() == 1);
  CHECK(out[0].segment.length() == Approx(3.0).margin(0.06));
  // The index and the brute-force scan agree with scan ids too.
  WallRefiner r(cfg);
  r.set_points(pts, ids);
  const auto a = r.run(std::span<const Segment2d>(&wall, 1)), b = r.run_bruteforce(std::span<const Segment2d>(&wall, 1));
  REQUIRE(a.size() == b.size());
  CHECK(a[0].segment.p2 == b[0].segment.p2);
  // min_scans > 1 without ids, or a length mismatch, is an error.
  CHECK_THROWS_WITH(r.set_points(pts), bvt::Contains("needs the points' scan ids"));
  ids.pop_back();
  CHECK_THROWS_WITH(r.set_points(pts, ids), bvt::Contains("scan ids for"));
  cfg.min_scans = 0;
  CHECK_THROWS_WITH(cfg.validate(), bvt::Contains("min_scans"));
}
