// Manhattan optimiser: dominant direction, snapping, corners, and
// walls that must keep their angle.
#include "catch.hpp"
#include <Eigen/Geometry>
#include <random>

#include "bevstruct/postprocess/manhattan.hpp"

using namespace bevstruct;

namespace {
MapWall manhattan_wall(int id, double x1, double y1, double x2, double y2, int hits = 10, int first = 0) {
  MapWall w;
  w.id = id;
  w.line = PolarSegmentd::from_segment(Segment2d(x1, y1, x2, y2));
  w.segment = w.line.to_segment();
  w.hits = hits;
  w.first_frame = first;
  w.status = ElementStatus::kConfirmed;
  return w;
}
// A w × h rectangle rotated by th about the origin, walls with noise on their angle.
std::vector<MapWall> rotated_box(double th, double w, double h, std::mt19937& rng, double angle_noise) {
  std::normal_distribution<double> N(0.0, angle_noise);
  const Vec2d c[4] = {{0, 0}, {w, 0}, {w, h}, {0, h}};
  std::vector<MapWall> out;
  for (int i = 0; i < 4; ++i) {
    Vec2d a = c[i], b = c[(i + 1) % 4];
    const double e = N(rng);
    const Vec2d m = 0.5 * (a + b);
    const Eigen::Rotation2Dd Re(e), R(th);
    a = R * (m + Re * (a - m));
    b = R * (m + Re * (b - m));
    out.push_back(manhattan_wall(i + 1, a.x(), a.y(), b.x(), b.y()));
  }
  return out;
}
double axis_residual(const MapWall& w, double th) { return std::abs(wrap_to_quarter(w.line.alpha - th)); }
}  // namespace

TEST_CASE("dominant direction is found for any rotation, including near the 0/90 degree seam", "[manhattan]") {
  std::mt19937 rng(3);
  for (double deg : {0.0, 0.4, 17.0, 44.0, 46.0, 89.6, 123.0, -30.0}) {
    const double th = deg2rad(deg);
    auto walls = rotated_box(th, 8, 5, rng, deg2rad(1.0));
    std::vector<double> a, w;
    for (const auto& x : walls) {
      a.push_back(x.line.alpha);
      w.push_back(x.length_m() * x.hits);
    }
    const double est = dominant_direction(a, w, 90, deg2rad(5.0));
    INFO("rotation " << deg << " deg, estimate " << rad2deg(est));
    CHECK(est >= 0.0);
    CHECK(est < kPi<double> / 2);
    CHECK(std::abs(wrap_to_quarter(est - th)) < deg2rad(1.0));
  }
  std::vector<double> none;
  CHECK(std::isnan(dominant_direction(none, none, 90, 0.1)));
}

TEST_CASE("snapping makes walls exactly parallel or perpendicular, about their midpoints", "[manhattan]") {
  std::mt19937 rng(5);
  const double th = deg2rad(12.0);
  auto walls = rotated_box(th, 10, 6, rng, deg2rad(2.0));
  const auto before = walls;
  ManhattanConfig cfg;
  cfg.close_corners = false;
  ManhattanOptimizer opt(cfg);
  const ManhattanResult r = opt.run(walls);
  CHECK(r.snapped == 4);
  for (std::size_t i = 0; i < walls.size(); ++i) {
    CHECK(axis_residual(walls[i], r.dominant_angle_rad) < 1e-12);
    CHECK((walls[i].segment.midpoint() - before[i].segment.midpoint()).norm() < 1e-9);
    CHECK(walls[i].length_m() == Approx(before[i].length_m()));
    CHECK(walls[i].line.rho >= 0);
  }
  for (std::size_t i = 1; i < walls.size(); ++i) {
    const double d = line_angle_diff(walls[0].line.alpha, walls[i].line.alpha);
    CHECK((d < 1e-12 || std::abs(d - kPi<double> / 2) < 1e-12));
  }
}

TEST_CASE("a 45 degree wall and a curved facade keep their angles", "[manhattan]") {
  std::vector<MapWall> walls = {manhattan_wall(1, 0, 0, 12, 0), manhattan_wall(2, 12, 0, 12, 8), manhattan_wall(3, 12, 8, 0, 8), manhattan_wall(4, 0, 8, 0, 0),
                                manhattan_wall(5, 3, 2, 6, 5)};  // the 45° wall inside
  // A curved façade: facets of an arc from 15° to 75°, each turning 7.5°.
  const Vec2d c(20, 0);
  const double R = 6;
  for (int k = 0; k < 8; ++k) {
    const double a0 = deg2rad(15.0 + 7.5 * k), a1 = deg2rad(15.0 + 7.5 * (k + 1));
    walls.push_back(manhattan_wall(10 + k, c.x() + R * std::cos(a0), c.y() + R * std::sin(a0), c.x() + R * std::cos(a1),
                         c.y() + R * std::sin(a1)));
  }
  const auto before = walls;
  ManhattanOptimizer opt;
  const ManhattanResult r = opt.run(walls);
  REQUIRE(walls.size() == before.size());
  CHECK(std::abs(wrap_to_quarter(r.dominant_angle_rad)) < 1e-9);
  for (std::size_t i = 0; i < walls.size(); ++i) {
    if (before[i].id < 5) continue;
    INFO("wall " << before[i].id);
    CHECK(walls[i].id == before[i].id);
    CHECK(walls[i].line.alpha == Approx(before[i].line.alpha).margin(1e-12));
    CHECK((walls[i].segment.p1 - before[i].segment.p1).norm() < 1e-9);
    CHECK((walls[i].segment.p2 - before[i].segment.p2).norm() < 1e-9);
  }
}

TEST_CASE("corner closure moves near-perpendicular endpoints onto the intersection", "[manhattan]") {
  std::vector<MapWall> walls = {manhattan_wall(1, 0, 0.05, 4.8, 0.02), manhattan_wall(2, 5.1, 0.3, 5.03, 4)};
  ManhattanOptimizer opt;
  const ManhattanResult r = opt.run(walls);
  CHECK(r.corners_closed == 1);
  auto near_corner = [](const Segment2d& s) { return (s.p1 - Vec2d(5, 0)).norm() < (s.p2 - Vec2d(5, 0)).norm() ? s.p1 : s.p2; };
  const Vec2d a = near_corner(walls[0].segment), b = near_corner(walls[1].segment);
  CHECK((a - b).norm() < 1e-9);
  Vec2d x;
  REQUIRE(intersect_lines(walls[0].line, walls[1].line, x));
  CHECK((a - x).norm() < 1e-9);
  // Too far apart: nothing moves.
  std::vector<MapWall> far = {manhattan_wall(1, 0, 0, 4, 0), manhattan_wall(2, 5, 1, 5, 4)};
  const auto before = far;
  CHECK(ManhattanOptimizer().run(far).corners_closed == 0);
  CHECK((far[1].segment.p1 - before[1].segment.p1).norm() < 1e-9);
  // A T junction: the stem's end moves onto the bar, the bar keeps its ends.
  std::vector<MapWall> t = {manhattan_wall(1, 0, 0, 10, 0), manhattan_wall(2, 5, 0.25, 5, 4)};
  ManhattanOptimizer().run(t);
  CHECK(std::min(t[1].segment.p1.y(), t[1].segment.p2.y()) == Approx(0.0).margin(1e-9));
  CHECK(t[0].length_m() == Approx(10.0));
}

TEST_CASE("the optimiser merges nothing: collinear overlapping walls stay as the tracker left them", "[manhattan]") {
  // Duplicates are merged once, by the tracker (test_global_map); snapping only turns and closes.
  std::vector<MapWall> walls = {manhattan_wall(7, 0, 0, 5, 0, 20, 3), manhattan_wall(3, 4, 0.05, 9, 0.05, 10, 1),
                                manhattan_wall(9, 10.5, 0, 14, 0, 5, 0)};
  ManhattanConfig cfg;
  cfg.close_corners = false;
  ManhattanOptimizer(cfg).run(walls);
  REQUIRE(walls.size() == 3);
  CHECK(walls[0].id == 7);
  CHECK(walls[1].id == 3);
  CHECK(walls[2].id == 9);
  CHECK(walls[1].hits == 10);
}

TEST_CASE("the Manhattan step can be switched off", "[manhattan]") {
  std::mt19937 rng(1);
  auto walls = rotated_box(deg2rad(7.0), 6, 4, rng, deg2rad(2.0));
  const auto before = walls;
  ManhattanConfig cfg;
  cfg.enabled = false;
  const ManhattanResult r = ManhattanOptimizer(cfg).run(walls);
  CHECK(std::isfinite(r.dominant_angle_rad));
  CHECK(r.snapped == 0);
  for (std::size_t i = 0; i < walls.size(); ++i) CHECK(walls[i].line.alpha == before[i].line.alpha);
  ManhattanConfig bad;
  bad.snap_tolerance_rad = 1.0;
  CHECK_THROWS_WITH(ManhattanOptimizer(bad), bvt::Contains("snap_tolerance_rad"));
}

namespace {
// A user's element: only the line (ManhattanElement); no id, hits or frames.
struct BareWall {
  PolarSegmentd line;
};
}  // namespace

TEST_CASE("the optimiser runs on any element with a line, as it does on map walls", "[manhattan]") {
  std::mt19937 rng(5);
  for (double th : {0.0, 0.3, -0.7}) {
    std::vector<MapWall> walls = rotated_box(th, 6.0, 4.0, rng, deg2rad(1.5));
    for (auto& w : walls) w.hits = 1;  // a bare element weighs max(1, hits) = 1
    walls.push_back(manhattan_wall(9, 0.2, -0.02, 3.0, 0.01, 1));  // collinear with a box side after rotation 0 only
    std::vector<BareWall> bare;
    for (const auto& w : walls) bare.push_back(BareWall{w.line});
    ManhattanOptimizer a, b;
    const ManhattanResult ra = a.run(walls), rb = b.run(bare);
    CHECK(rb.dominant_angle_rad == Approx(ra.dominant_angle_rad).margin(1e-12));
    CHECK(rb.snapped == ra.snapped);
    CHECK(rb.corners_closed == ra.corners_closed);
    REQUIRE(bare.size() == walls.size());
    for (std::size_t i = 0; i < walls.size(); ++i) {
      CHECK(bare[i].line.rho == Approx(walls[i].line.rho).margin(1e-9));
      CHECK(bare[i].line.alpha == Approx(walls[i].line.alpha).margin(1e-12));
      CHECK(bare[i].line.d1 == Approx(walls[i].line.d1).margin(1e-9));
      CHECK(bare[i].line.d2 == Approx(walls[i].line.d2).margin(1e-9));
      CHECK(walls[i].segment.p1.isApprox(walls[i].line.to_segment().p1));  // map walls keep segment in step
    }
  }
  std::vector<BareWall> none;
  CHECK(std::isnan(ManhattanOptimizer().run(none).dominant_angle_rad));
}
