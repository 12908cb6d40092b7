// Local fusion: fragments → walls, with the cases of the method (gaps, band
// faces, parallel walls, door gaps, angle wrap, lines through the origin),
// columns, corners, covariance and policy equivalence.
#include "catch.hpp"
#include <random>

#include "bevstruct/fusion/local_fusion.hpp"

using namespace bevstruct;

namespace {

WallDetection fusion_wall(double x1, double y1, double x2, double y2, double score = 1.0) {
  WallDetection w;
  w.segment = Segment2d(x1, y1, x2, y2);
  w.score = score;
  w.support = 10;
  return w;
}

/// Cuts p1→p2 into `pieces` fragments separated by `gap_m`, with optional
/// lateral noise and per-fragment tilt, shifted by `offset_m` along the normal.
void add_fragments(Detections& det, Vec2d p1, Vec2d p2, int pieces, double gap_m, std::mt19937* rng = nullptr,
                   double noise_m = 0.0, double tilt_rad = 0.0, double offset_m = 0.0) {
  const Vec2d t = (p2 - p1).normalized(), n(-t.y(), t.x());
  const double L = (p2 - p1).norm();
  const double piece = (L - gap_m * (pieces - 1)) / pieces;
  REQUIRE(piece > 0);
  std::normal_distribution<double> g(0.0, 1.0);
  for (int k = 0; k < pieces; ++k) {
    const double s0 = k * (piece + gap_m), s1 = s0 + piece;
    Vec2d a = p1 + s0 * t + offset_m * n, b = p1 + s1 * t + offset_m * n;
    if (rng) {
      const double tilt = tilt_rad * g(*rng);
      const Vec2d c = 0.5 * (a + b) + noise_m * g(*rng) * n;
      const Vec2d tt(std::cos(tilt) * t.x() - std::sin(tilt) * t.y(), std::sin(tilt) * t.x() + std::cos(tilt) * t.y());
      a = c - 0.5 * piece * tt;
      b = c + 0.5 * piece * tt;
    }
    det.walls.push_back(fusion_wall(a.x(), a.y(), b.x(), b.y()));
  }
}

/// Max distance of the reference segment's endpoints from the fused line, and
/// the endpoint mismatch (undirected).
double line_error(const LocalWall& w, Vec2d p1, Vec2d p2) {
  return std::max(point_line_distance(p1, w.line), point_line_distance(p2, w.line));
}
double endpoint_error(const LocalWall& w, Vec2d p1, Vec2d p2) {
  const Segment2d s = w.segment();
  return std::min(std::max((s.p1 - p1).norm(), (s.p2 - p2).norm()), std::max((s.p1 - p2).norm(), (s.p2 - p1).norm()));
}

void check_canonical(const LocalWall& w) {
  CHECK(w.line.rho >= 0);
  CHECK(w.line.alpha > -kPi<double>);
  CHECK(w.line.alpha <= kPi<double>);
  CHECK(w.line.d1 <= w.line.d2);
  CHECK(w.cov.allFinite());
  CHECK(w.cov(0, 1) == Approx(w.cov(1, 0)));
  CHECK(w.cov(0, 0) * w.cov(1, 1) - w.cov(0, 1) * w.cov(1, 0) > 0);  // positive definite
  CHECK(w.cov(0, 0) > 0);
}

}  // namespace

TEST_CASE("LocalFusionConfig rejects absurd parameters naming the field", "[local_fusion]") {
  LocalFusionConfig c;
  CHECK_NOTHROW(c.validate());
  c.tau_d_m = -1;
  CHECK_THROWS_WITH(LocalFusion(c), bvt::Contains("tau_d_m"));
  c = {};
  c.tau_theta_rad = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_WITH(c.validate(), bvt::Contains("tau_theta_rad"));
  c = {};
  c.min_samples = 0;
  CHECK_THROWS_WITH(c.validate(), bvt::Contains("min_samples"));
  c = {};
  c.corner_min_angle_rad = 3;
  CHECK_THROWS_WITH(c.validate(), bvt::Contains("corner_min_angle_rad"));
  c = {};
  c.min_length_m = -0.1;
  CHECK_THROWS_WITH(c.validate(), bvt::Contains("min_length_m"));
}

TEST_CASE("local fusion of nothing is nothing, and bad input names the detection", "[local_fusion]") {
  LocalFusion lf;
  const auto r = lf.run(Detections{});
  CHECK(r.walls.empty());
  CHECK(r.columns.empty());
  CHECK(r.corners.empty());
  CHECK(r.labels.empty());
  Detections d;
  d.walls.push_back(fusion_wall(0, 0, 1, 0));
  d.walls.push_back(fusion_wall(0, 0, std::numeric_limits<double>::infinity(), 0));
  CHECK_THROWS_WITH(lf.run(d), bvt::Contains("walls[1]"));
  d.walls.pop_back();
  d.walls[0].thickness_m = -1;
  CHECK_THROWS_WITH(lf.run(d), bvt::Contains("walls[0].thickness_m"));
  d.walls[0].thickness_m = 0.1;
  ColumnDetection c;
  c.radius_m = std::numeric_limits<double>::quiet_NaN();
  d.columns.push_back(c);
  CHECK_THROWS_WITH(lf.run(d), bvt::Contains("columns[0].radius_m"));
}

TEST_CASE("a single clean detection is a wall and short ones are dropped", "[local_fusion]") {
  Detections d;
  d.walls.push_back(fusion_wall(1, 2, 4, 2, 0.8));
  d.walls.push_back(fusion_wall(10, 10, 10.05, 10));  // shorter than tau_len = 0.10 m
  d.walls.push_back(fusion_wall(20, 20, 20, 20));     // zero length
  LocalFusion lf;
  const auto r = lf.run(d);
  REQUIRE(r.walls.size() == 1);
  CHECK(r.labels == std::vector<int>{0, kNoise, kNoise});
  const auto& w = r.walls[0];
  check_canonical(w);
  CHECK(w.members == 1);
  CHECK(w.total_length_m == Approx(3.0));
  CHECK(w.score == Approx(0.8));
  CHECK(w.support == 10);
  CHECK(std::isnan(w.thickness_m));
  CHECK(w.line.rho == Approx(2.0));
  CHECK(w.line.alpha == Approx(kPi<double> / 2));
  CHECK(endpoint_error(w, {1, 2}, {4, 2}) < 1e-12);
  // Prior only: var(h) = σ²/2 at the centroid, var(α) = σ²/(2·1.5²).
  const double s2 = 0.05 * 0.05;
  const double s_bar = 2.5;  // centroid position along t = (−1, 0)·(2.5, 2) = −2.5 → s̄² = 6.25
  CHECK(w.cov(1, 1) == Approx(s2 / 4.5));
  CHECK(w.cov(0, 0) == Approx(s2 / 2 + s_bar * s_bar * s2 / 4.5));
}

TEST_CASE("collinear fragments with small gaps fuse into one wall", "[local_fusion]") {
  std::mt19937 rng(1);
  Detections d;
  const Vec2d p1(-2, 3), p2(6, 4);
  add_fragments(d, p1, p2, 12, 0.15, &rng, 0.01, deg2rad(0.5));
  LocalFusion lf;
  const auto r = lf.run(d);
  REQUIRE(r.walls.size() == 1);
  const auto& w = r.walls[0];
  check_canonical(w);
  CHECK(w.members == 12);
  CHECK(line_error(w, p1, p2) < 0.03);
  CHECK(endpoint_error(w, p1, p2) < 0.05);
  CHECK(w.total_length_m == Approx(8.062 - 11 * 0.15).epsilon(0.01));
  for (int l : r.labels) CHECK(l == 0);
  // More, longer support shrinks the covariance relative to one fragment.
  Detections one;
  one.walls.push_back(d.walls[5]);
  const auto r1 = lf.run(one);
  CHECK(w.cov(1, 1) < r1.walls[0].cov(1, 1));
}

TEST_CASE("the two faces of one band fuse into one wall", "[local_fusion]") {
  // A 0.08 m thick partition seen as two faces (thinner than tau_d = 0.10 m).
  Detections d;
  const Vec2d p1(1, -4), p2(1, 4);
  add_fragments(d, p1, p2, 5, 0.1, nullptr, 0, 0, +0.04);
  add_fragments(d, p1, p2, 4, 0.2, nullptr, 0, 0, -0.04);
  for (auto& w : d.walls) w.thickness_m = 0.08;
  const auto r = LocalFusion().run(d);
  REQUIRE(r.walls.size() == 1);
  const auto& w = r.walls[0];
  check_canonical(w);
  CHECK(w.members == 9);
  CHECK(w.line.rho == Approx(1.0).margin(0.01));
  CHECK(w.thickness_m == Approx(0.08));
  // The face separation shows up in the offset variance (≫ the prior alone).
  Detections one_face;
  add_fragments(one_face, p1, p2, 9, 0.05);
  const auto r1 = LocalFusion().run(one_face);
  REQUIRE(r1.walls.size() == 1);
  CHECK(w.cov(0, 0) > 2 * r1.walls[0].cov(0, 0));
}

TEST_CASE("parallel walls 0.20 m apart stay separate with tau_d = 0.10 m", "[local_fusion]") {
  Detections d;
  add_fragments(d, {0, 2}, {5, 2}, 4, 0.1);
  add_fragments(d, {0, 2.2}, {5, 2.2}, 4, 0.1);
  LocalFusion lf;
  const auto r = lf.run(d);
  REQUIRE(r.walls.size() == 2);
  CHECK(r.walls[0].line.rho == Approx(2.0));
  CHECK(r.walls[1].line.rho == Approx(2.2));
  CHECK(r.walls[0].members == 4);
  // The same with a wider tau_d merges them: the separation is what decides.
  LocalFusionConfig c;
  c.tau_d_m = 0.25;
  CHECK(LocalFusion(c).run(d).walls.size() == 1);
}

TEST_CASE("collinear walls with a 2 m door gap stay separate with tau_o = 0.30 m", "[local_fusion]") {
  Detections d;
  add_fragments(d, {-5, -1}, {-1, -1}, 3, 0.2);
  add_fragments(d, {1, -1}, {5, -1}, 3, 0.2);
  const auto r = LocalFusion().run(d);
  REQUIRE(r.walls.size() == 2);
  CHECK(endpoint_error(r.walls[0], {-5, -1}, {-1, -1}) < 1e-9);
  CHECK(endpoint_error(r.walls[1], {1, -1}, {5, -1}) < 1e-9);
  CHECK(r.labels == std::vector<int>{0, 0, 0, 1, 1, 1});
  // A 0.25 m gap is bridged.
  Detections d2;
  add_fragments(d2, {-5, -1}, {-1.125, -1}, 3, 0.2);
  add_fragments(d2, {-0.875, -1}, {5, -1}, 3, 0.2);
  CHECK(LocalFusion().run(d2).walls.size() == 1);
}

TEST_CASE("orientations near 0 and pi and normals near +-pi fuse", "[local_fusion]") {
  // A horizontal wall whose tilted fragments have orientations on both sides
  // of 0 (≈ 0.005 and ≈ π − 0.005), and a vertical wall at x = −3 whose
  // fragments' normals wrap between π − ε and −π + ε.
  for (const double yaw : {0.0, kPi<double> / 2}) {
    Detections d;
    const Vec2d p1 = yaw == 0 ? Vec2d(-4, -2) : Vec2d(-3, -4), p2 = yaw == 0 ? Vec2d(4, -2) : Vec2d(-3, 4);
    const int pieces = 8;
    const Vec2d t = (p2 - p1).normalized();
    for (int k = 0; k < pieces; ++k) {
      const double tilt = (k % 2 ? 1 : -1) * 0.005;
      const Vec2d c = p1 + (k + 0.5) * (p2 - p1) / pieces;
      const Vec2d tt(std::cos(tilt) * t.x() - std::sin(tilt) * t.y(), std::sin(tilt) * t.x() + std::cos(tilt) * t.y());
      // Alternate the endpoint order too: directions differ by π.
      const Vec2d a = c - 0.45 * tt, b = c + 0.45 * tt;
      d.walls.push_back(k % 3 ? fusion_wall(a.x(), a.y(), b.x(), b.y()) : fusion_wall(b.x(), b.y(), a.x(), a.y()));
    }
    const auto r = LocalFusion().run(d);
    INFO("yaw " << yaw);
    REQUIRE(r.walls.size() == 1);
    const auto& w = r.walls[0];
    check_canonical(w);
    CHECK(line_error(w, p1, p2) < 1e-3);
    CHECK(endpoint_error(w, p1 + 0.05 * t, p2 - 0.05 * t) < 0.01);
    CHECK(w.line.rho == Approx(yaw == 0 ? 2.0 : 3.0).margin(1e-3));
    CHECK(std::abs(angle_diff(w.line.alpha, yaw == 0 ? -kPi<double> / 2 : kPi<double>)) < 1e-3);
    CHECK(w.cov(1, 1) < 1e-3);
  }
}

TEST_CASE("a wall through the sensor origin fuses correctly", "[local_fusion]") {
  for (const double ang : {0.3, kPi<double> / 2, 0.0, -1.2}) {
    std::mt19937 rng(9);
    Detections d;
    const Vec2d t(std::cos(ang), std::sin(ang));
    const Vec2d p1 = -3.0 * t, p2 = 3.0 * t;
    add_fragments(d, p1, p2, 10, 0.1, &rng, 0.005, 0.002);
    // Canonical α of the members flips between the two sides of the origin.
    const auto r = LocalFusion().run(d);
    INFO("angle " << ang);
    REQUIRE(r.walls.size() == 1);
    const auto& w = r.walls[0];
    check_canonical(w);
    CHECK(w.line.rho < 0.01);
    CHECK(line_error(w, p1, p2) < 0.01);
    CHECK(endpoint_error(w, p1, p2) < 0.02);
    CHECK(w.cov(1, 1) < 1e-3);
    CHECK(w.cov(0, 0) < 1e-3);
  }
}

TEST_CASE("fusion commutes with a rigid motion of the frame", "[local_fusion][property]") {
  std::mt19937 rng(4);
  Detections d;
  add_fragments(d, {-2, 3}, {6, 4}, 10, 0.1, &rng, 0.01, 0.003);
  add_fragments(d, {6, 4}, {6.5, -3}, 6, 0.1, &rng, 0.01, 0.003);
  add_fragments(d, {-8, -8}, {-8, 8}, 12, 0.2, &rng, 0.01, 0.003);
  const auto r = LocalFusion().run(d);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int trial = 0; trial < 20; ++trial) {
    const SE2d T(5 * u(rng), 5 * u(rng), kPi<double> * u(rng));
    Detections dt = d;
    for (auto& w : dt.walls) w.segment = transform(T, w.segment);
    const auto rt = LocalFusion().run(dt);
    REQUIRE(rt.walls.size() == r.walls.size());
    REQUIRE(rt.labels == r.labels);
    for (std::size_t k = 0; k < r.walls.size(); ++k) {
      const Segment2d want = transform(T, r.walls[k].segment());
      CHECK(endpoint_error(rt.walls[k], want.p1, want.p2) < 1e-9);
      CHECK(rt.walls[k].cov(1, 1) == Approx(r.walls[k].cov(1, 1)).epsilon(1e-6));
    }
  }
}

TEST_CASE("columns detected twice merge and distinct ones do not", "[local_fusion]") {
  Detections d;
  d.columns.push_back({Vec2d(2, 2), 0.3, 0.9});
  d.columns.push_back({Vec2d(5, 1), 0.2, 0.5});
  d.columns.push_back({Vec2d(2.1, 2.0), 0.32, 0.7});
  d.columns.push_back({Vec2d(2.05, 2.2), 0.28, 0.8});
  const auto r = LocalFusion().run(d);
  REQUIRE(r.columns.size() == 2);
  CHECK(r.columns[0].members == 3);
  CHECK(r.columns[0].center_m.x() == Approx(2.05));
  CHECK(r.columns[0].center_m.y() == Approx(6.2 / 3));
  CHECK(r.columns[0].radius_m == Approx(0.3));
  CHECK(r.columns[0].score == Approx(0.8));
  CHECK(r.columns[1].members == 1);
  CHECK(r.columns[1].center_m.x() == Approx(5));
}

TEST_CASE("corners are reported where two walls meet near both endpoints", "[local_fusion]") {
  Detections d;
  add_fragments(d, {0, 0}, {4, 0}, 3, 0.1);      // wall 0
  add_fragments(d, {4.1, 0.1}, {4.1, 3}, 2, 0.1);  // wall 1: an L with wall 0 (gap 0.1 m)
  add_fragments(d, {2, 0.4}, {2, 3}, 2, 0.1);    // wall 2: a T onto wall 0's middle: no corner
  add_fragments(d, {0, 5}, {4, 5.4}, 2, 0.1);    // wall 3: ≈84° to wall 1 but ≈2.4 m from its end
  const auto r = LocalFusion().run(d);
  REQUIRE(r.walls.size() == 4);
  bool l_corner = false;
  for (const auto& c : r.corners) {
    CHECK(c.wall_a < c.wall_b);
    const bool is01 = c.wall_a == 0 && c.wall_b == 1;
    CHECK((c.wall_a == 2 || c.wall_b == 2) == false);
    if (is01) {
      l_corner = true;
      CHECK(c.point_m.x() == Approx(4.1).margin(1e-9));
      CHECK(c.point_m.y() == Approx(0.0).margin(1e-9));
    }
  }
  CHECK(l_corner);
  // Walls 1 and 3 are far apart at their ends (≈ 2 m): no corner.
  for (const auto& c : r.corners) CHECK(!(c.wall_a == 1 && c.wall_b == 3));
  // Two nearly collinear walls meeting end to end are not a corner.
  Detections e;
  e.walls.push_back(fusion_wall(0, 0, 2, 0));
  e.walls.push_back(fusion_wall(2.05, 0.0, 4, 0.5));  // 14° off, but τθ = 10° keeps them apart
  const auto re = LocalFusion().run(e);
  REQUIRE(re.walls.size() == 2);
  CHECK(re.corners.empty());
}

TEST_CASE("local fusion gives the same walls with every neighbour policy", "[local_fusion][property]") {
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> u(0, 1);
  Detections d;
  for (int w = 0; w < 30; ++w) {
    const Vec2d a(20 * u(rng) - 10, 20 * u(rng) - 10);
    const double ang = 2 * kPi<double> * u(rng), L = 1 + 6 * u(rng);
    add_fragments(d, a, a + L * Vec2d(std::cos(ang), std::sin(ang)), 2 + int(rng() % 6), 0.1 * u(rng), &rng, 0.02,
                  deg2rad(2.0));
  }
  for (int k = 0; k < 300; ++k) {
    const double x = 20 * u(rng) - 10, y = 20 * u(rng) - 10, ang = kPi<double> * u(rng), L = 0.05 + 0.5 * u(rng);
    d.walls.push_back(fusion_wall(x, y, x + L * std::cos(ang), y + L * std::sin(ang)));
  }
  for (int ms : {1, 2, 3}) {
    LocalFusionConfig c;
    c.min_samples = ms;
    const auto rg = LocalFusion(c).run(d);
    c.query = SegmentQuery::brute_force;
    const auto rb = LocalFusion(c).run(d);
    c.query = SegmentQuery::precomputed;
    const auto rp = LocalFusion(c).run(d);
    REQUIRE(rg.labels == rb.labels);
    REQUIRE(rp.labels == rb.labels);
    REQUIRE(rg.walls.size() == rb.walls.size());
    for (std::size_t k = 0; k < rg.walls.size(); ++k) {
      CHECK(rg.walls[k].line.rho == rb.walls[k].line.rho);
      CHECK(rg.walls[k].line.alpha == rb.walls[k].line.alpha);
      check_canonical(rg.walls[k]);
    }
    CHECK(rg.corners.size() == rb.corners.size());
  }
}
