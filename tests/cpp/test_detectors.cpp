// Tests of the classic detectors: Hough, LSD, envelope merge and
// DBSCAN-aided RANSAC, on synthetic scenes with known walls.
#include "catch.hpp"
#include <Eigen/Geometry>
#include <cstdio>
#include <random>

#include "bevstruct/bev/rasterize.hpp"
#include "bevstruct/detect/detect.hpp"

using namespace bevstruct;

namespace {

// --- synthetic scenes --------------------------------------------------------

/// Ray-casts `rays` beams from `sensor` against `walls` (metres, sensor frame
/// is the frame of the walls), adds N(0, sigma) range noise.
std::vector<Vec2f> cast_scene(const std::vector<Segment2d>& walls, const Vec2d& sensor, int rays, double sigma_m,
                              unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, sigma_m);
  std::vector<Vec2f> pts;
  for (int k = 0; k < rays; ++k) {
    const double a = 2.0 * kPi<double> * (k + 0.5) / rays;
    const Vec2d d(std::cos(a), std::sin(a));
    double best = 1e9;
    for (const auto& w : walls) {
      // sensor + r d = p1 + s (p2 − p1)
      const Vec2d e = w.p2 - w.p1;
      const double det = d.x() * (-e.y()) - d.y() * (-e.x());
      if (std::abs(det) < 1e-12) continue;
      const Vec2d q = w.p1 - sensor;
      const double r = (q.x() * (-e.y()) - q.y() * (-e.x())) / det;
      const double s = (d.x() * q.y() - d.y() * q.x()) / det;
      if (r > 0.05 && s >= 0.0 && s <= 1.0) best = std::min(best, r);
    }
    if (best > 1e8) continue;
    const double r = best + noise(rng);
    pts.emplace_back(float(sensor.x() + r * d.x()), float(sensor.y() + r * d.y()));
  }
  return pts;
}

/// The 6 × 4 m room, sensor off-centre (walls in the sensor frame).
std::vector<Segment2d> room_walls() {
  const double x0 = -2.6, x1 = 3.4, y0 = -1.7, y1 = 2.3;  // 6 × 4 m
  return {Segment2d(x0, y0, x1, y0), Segment2d(x1, y0, x1, y1), Segment2d(x1, y1, x0, y1), Segment2d(x0, y1, x0, y0)};
}

struct DetectorScene {
  std::vector<Vec2f> points;
  cv::Mat bev;
  BevGrid grid;
  Frame frame() const { return Frame{std::span<const Vec2f>(points), bev, grid}; }
};

DetectorScene make_scene(std::vector<Vec2f> pts, const BevGrid& grid = BevGrid()) {
  DetectorScene s;
  s.points = std::move(pts);
  s.grid = grid;
  RasterizeConfig rc;
  rc.grid = grid;
  Rasterizer r(rc);
  r.run(std::span<const Vec2f>(s.points), s.bev);
  return s;
}

struct Match {
  double angle_deg = 1e9, offset_m = 1e9, coverage = 0.0, endpoint_m = 1e9;
};

/// Best detection for a ground-truth wall: angle, worst distance of the GT
/// endpoints to the detected line, fraction of GT covered, worst endpoint error.
Match match_wall(const Segment2d& gt, const std::vector<WallDetection>& walls) {
  Match best;
  for (const auto& w : walls) {
    if (w.segment.length() <= 0) continue;
    const double ang = rad2deg(line_angle_diff(gt, w.segment));
    if (ang > 5.0) continue;
    const double off = std::max(point_line_distance(gt.p1, w.segment), point_line_distance(gt.p2, w.segment));
    if (off > 0.3) continue;
    const Vec2d t = gt.direction();
    const double g1 = 0.0, g2 = gt.length();
    double a = t.dot(w.segment.p1 - gt.p1), b = t.dot(w.segment.p2 - gt.p1);
    if (a > b) std::swap(a, b);
    const double cov = std::max(0.0, std::min(b, g2) - std::max(a, g1)) / gt.length();
    if (cov <= best.coverage) continue;
    best.angle_deg = ang;
    best.offset_m = off;
    best.coverage = cov;
    best.endpoint_m = std::max(std::abs(a - g1), std::abs(b - g2));
  }
  return best;
}

template <class D>
void check_recovers(D& det, const DetectorScene& s, const std::vector<Segment2d>& gt, double min_cov = 0.85) {
  const Detections d = det.run(s.frame());
  for (std::size_t i = 0; i < gt.size(); ++i) {
    const Match m = match_wall(gt[i], d.walls);
    INFO(D::name() << " wall " << i << ": angle " << m.angle_deg << " deg, offset " << m.offset_m << " m, coverage "
                   << m.coverage << ", endpoint " << m.endpoint_m << " m, detections " << d.walls.size());
    CHECK(m.angle_deg <= 0.5);
    CHECK(m.offset_m <= 0.03);
    CHECK(m.coverage >= min_cov);
    CHECK(m.endpoint_m <= 0.15);
  }
}

double longest_wall(const Detections& d) {
  double l = 0;
  for (const auto& w : d.walls) l = std::max(l, w.segment.length());
  return l;
}

DetectorScene speckle_scene(unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-10.f, 10.f);
  std::vector<Vec2f> pts;
  for (int i = 0; i < 3000; ++i) pts.emplace_back(u(rng), u(rng));
  return make_scene(std::move(pts));
}

}  // namespace

template class std::vector<WallDetection>;

// --- envelope merge ----------------------------------------------------------

TEST_CASE("envelope merge pairs the two faces of a band into its centre line", "[detect]") {
  EnvelopeMerger m;
  // Two faces 0.1 m apart, slightly different lengths, plus one unrelated wall.
  const std::vector<Segment2d> segs{Segment2d(0.0, 0.95, 4.0, 0.95), Segment2d(0.2, 1.05, 3.9, 1.05),
                                    Segment2d(5.0, -1.0, 5.0, 2.0)};
  const auto out = m.run(segs);
  REQUIRE(out.size() == 2);
  const MergedWall& w = out[0];
  CHECK(w.members == 2);
  CHECK(w.thickness_m == Approx(0.10).margin(1e-9));
  CHECK(w.segment.p1.y() == Approx(1.0).margin(1e-9));
  CHECK(w.segment.p2.y() == Approx(1.0).margin(1e-9));
  CHECK(std::min(w.segment.p1.x(), w.segment.p2.x()) == Approx(0.0).margin(1e-9));
  CHECK(std::max(w.segment.p1.x(), w.segment.p2.x()) == Approx(4.0).margin(1e-9));
  CHECK(out[1].members == 1);
  CHECK(std::isnan(out[1].thickness_m));  // a lone edge: thickness unknown
}

TEST_CASE("envelope merge respects the thickness, angle and overlap bounds", "[detect]") {
  EnvelopeMergeConfig cfg;
  cfg.max_thickness_m = 0.2;
  cfg.max_angle_rad = deg2rad(2.0);
  cfg.min_overlap = 0.5;
  EnvelopeMerger m(cfg);
  SECTION("too far apart") {
    const std::vector<Segment2d> s{Segment2d(0, 0, 3, 0), Segment2d(0, 0.25, 3, 0.25)};
    CHECK(m.run(s).size() == 2);
  }
  SECTION("too steep") {
    const std::vector<Segment2d> s{Segment2d(0, 0, 3, 0), Segment2d(0, 0.05, 3, 0.05 + 3 * std::tan(deg2rad(3.0)))};
    CHECK(m.run(s).size() == 2);
  }
  SECTION("no overlap along the length: collinear neighbours stay apart") {
    const std::vector<Segment2d> s{Segment2d(0, 0, 3, 0), Segment2d(3.2, 0.1, 6, 0.1)};
    CHECK(m.run(s).size() == 2);
  }
  SECTION("vertical and anti-parallel faces merge") {
    const std::vector<Segment2d> s{Segment2d(1.0, 0, 1.0, 3), Segment2d(1.12, 2.9, 1.12, 0.1)};
    const auto out = m.run(s);
    REQUIRE(out.size() == 1);
    CHECK(out[0].thickness_m == Approx(0.12).margin(1e-9));
    CHECK(out[0].segment.p1.x() == Approx(1.06).margin(1e-9));
  }
  SECTION("every input ends in exactly one output") {
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> u(-5, 5);
    std::vector<Segment2d> s;
    for (int i = 0; i < 200; ++i) s.emplace_back(u(rng), u(rng), u(rng), u(rng));
    int members = 0;
    for (const auto& w : m.run(s)) {
      members += w.members;
      CHECK((std::isnan(w.thickness_m) || w.thickness_m <= cfg.max_thickness_m + 1e-12));
    }
    CHECK(members == 200);
  }
  CHECK_THROWS_WITH(EnvelopeMerger(EnvelopeMergeConfig{-0.1, 0.1, 0.5, 0.0}), bvt::Contains("max_thickness_m"));
  CHECK_THROWS_WITH(EnvelopeMerger(EnvelopeMergeConfig{0.3, 0.1, 0.0, 0.0}), bvt::Contains("min_overlap"));
}

TEST_CASE("envelope merge of oriented edges: faces by direction, fragments joined across gaps", "[detect]") {
  EnvelopeMergeConfig cfg;
  cfg.oriented_edges = true;
  cfg.max_gap_m = 0.3;
  EnvelopeMerger m(cfg);
  SECTION("two anti-parallel faces give the centre and the thickness") {
    const std::vector<Segment2d> s{Segment2d(0.0, 2.0, 3.0, 2.0), Segment2d(3.0, 2.08, 0.0, 2.08)};
    const auto out = m.run(s);
    REQUIRE(out.size() == 1);
    CHECK(out[0].thickness_m == Approx(0.08).margin(1e-9));
    CHECK(out[0].segment.p1.y() == Approx(2.04).margin(1e-9));
  }
  SECTION("fragments of one face join across a small gap, thickness unknown") {
    const std::vector<Segment2d> s{Segment2d(0.0, 2.0, 1.0, 2.0), Segment2d(1.2, 2.0, 2.5, 2.0),
                                   Segment2d(2.7, 2.01, 4.0, 2.01)};
    const auto out = m.run(s);
    REQUIRE(out.size() == 1);
    CHECK(out[0].members == 3);
    CHECK(std::isnan(out[0].thickness_m));
    CHECK(out[0].segment.length() == Approx(4.0).margin(1e-3));
  }
  SECTION("faces that do not overlap enough along their length give no thickness") {
    const std::vector<Segment2d> s{Segment2d(0.0, 2.0, 2.0, 2.0), Segment2d(4.1, 2.1, 2.1, 2.1)};
    const auto out = m.run(s);
    REQUIRE(out.size() == 1);  // joined along the line (gap 0.1 m) ...
    CHECK(std::isnan(out[0].thickness_m));  // ... but never paired: they do not overlap
  }
  SECTION("a gap longer than max_gap_m keeps two walls") {
    const std::vector<Segment2d> s{Segment2d(0.0, 2.0, 2.0, 2.0), Segment2d(2.5, 2.0, 4.0, 2.0)};
    CHECK(m.run(s).size() == 2);
  }
}

// --- image detectors -----------------------------------------------------------

TEMPLATE_TEST_CASE("each detector recovers the 6x4 m room within 3 cm and 0.5 deg", "[detect]", HoughDetector,
                   LsdDetector, RansacDetector) {
  const auto gt = room_walls();
  const DetectorScene s = make_scene(cast_scene(gt, Vec2d::Zero(), 4096, 0.02, 1));
  TestType det;
  check_recovers(det, s, gt);
  const Detections d = det.run(s.frame());
  CHECK(d.walls.size() <= 8);
  for (const auto& w : d.walls) {
    CHECK(w.score >= 0.0);
    CHECK(w.score <= 1.0);
    CHECK(w.segment.is_finite());
  }
  if constexpr (!std::is_same_v<TestType, RansacDetector>) {
    CHECK(!d.raw.pixel_segments.empty());
    CHECK(d.raw.crop.area() > 0);
    CHECK(d.raw.crop.area() < s.bev.rows * s.bev.cols);
  } else {
    CHECK(d.raw.point_labels.size() == s.points.size());
  }
}

TEMPLATE_TEST_CASE("each detector finds vertical, horizontal and 45 deg walls", "[detect]", HoughDetector,
                   LsdDetector, RansacDetector) {
  const double c = std::sqrt(0.5);
  const std::vector<Segment2d> gt{Segment2d(4.0, -3.0, 4.0, 3.0),     // along y: vertical in the image
                                  Segment2d(-3.0, -5.0, 3.0, -5.0),   // along x: horizontal... in metres
                                  Segment2d(-6.0 + 0, 1.0, -6.0 + 4 * c, 1.0 + 4 * c)};  // 45 deg
  std::vector<Vec2f> pts;
  std::mt19937 rng(7);
  std::normal_distribution<double> n(0.0, 0.01);
  for (const auto& w : gt)
    for (int i = 0; i <= 600; ++i) {
      const Vec2d p = w.p1 + (w.p2 - w.p1) * (i / 600.0);
      pts.emplace_back(float(p.x() + n(rng)), float(p.y() + n(rng)));
    }
  const DetectorScene s = make_scene(std::move(pts));
  TestType det;
  check_recovers(det, s, gt, 0.9);
}

TEMPLATE_TEST_CASE("image detectors: empty image, speckle, 4096 px image, bad frames", "[detect]", HoughDetector,
                   LsdDetector) {
  TestType det;
  SECTION("empty image or no image gives nothing and no error") {
    const DetectorScene s = make_scene({});
    const Detections d = det.run(s.frame());
    CHECK(d.walls.empty());
    CHECK(d.columns.empty());
    Frame none;
    CHECK(det.run(none).walls.empty());
  }
  SECTION("random speckle gives no wall longer than 1 m") {
    for (unsigned seed : {1u, 2u, 3u}) CHECK(longest_wall(det.run(speckle_scene(seed).frame())) <= 1.0);
  }
  SECTION("a 4096 x 4096 image is handled") {
    const auto gt = room_walls();
    const DetectorScene s = make_scene(cast_scene(gt, Vec2d::Zero(), 4096, 0.02, 2), BevGrid(0.02, 4096, 4096));
    check_recovers(det, s, gt);
  }
  SECTION("a tiny image with a few pixels is handled") {
    std::vector<Vec2f> ten;
    for (int i = 0; i < 10; ++i) ten.emplace_back(0.01f * i, 0.0f);
    const DetectorScene s = make_scene(ten, BevGrid(0.02, 64, 64));
    CHECK(det.run(s.frame()).walls.empty());
    cv::Mat one = cv::Mat::zeros(64, 64, CV_8UC1);
    one.at<std::uint8_t>(0, 63) = kOccupied;  // a corner pixel: the crop touches the border
    CHECK(det.run(Frame{{}, one, BevGrid(0.02, 64, 64)}).walls.empty());
  }
  SECTION("a wrong image size or type is a clear error") {
    DetectorScene s = make_scene(cast_scene(room_walls(), Vec2d::Zero(), 512, 0.02, 3));
    Frame f = s.frame();
    f.grid = BevGrid(0.02, 512, 512);
    CHECK_THROWS_WITH(det.run(f), bvt::Contains("frame.grid"));
    cv::Mat f32;
    s.bev.convertTo(f32, CV_32F);
    f = s.frame();
    f.bev = f32;
    CHECK_THROWS_WITH(det.run(f), bvt::Contains("CV_8UC1"));
  }
  SECTION("same input gives the same output") {
    const DetectorScene s = make_scene(cast_scene(room_walls(), Vec2d::Zero(), 2048, 0.02, 4));
    const Detections a = det.run(s.frame()), b = det.run(s.frame());
    REQUIRE(a.walls.size() == b.walls.size());
    for (std::size_t i = 0; i < a.walls.size(); ++i) {
      CHECK(a.walls[i].segment.p1 == b.walls[i].segment.p1);
      CHECK(a.walls[i].segment.p2 == b.walls[i].segment.p2);
    }
  }
}

TEST_CASE("Hough and LSD configs reject bad values with a clear error", "[detect]") {
  auto hough_with = [](auto f) {
    HoughConfig c;
    f(c);
    return HoughDetector(c);
  };
  CHECK_THROWS_WITH(hough_with([](HoughConfig& c) { c.rho_px = -1; }), bvt::Contains("rho_px"));
  CHECK_THROWS_WITH(hough_with([](HoughConfig& c) { c.theta_rad = 0; }), bvt::Contains("theta_rad"));
  CHECK_THROWS_WITH(hough_with([](HoughConfig& c) { c.threshold = 0; }), bvt::Contains("threshold"));
  CHECK_THROWS_WITH(hough_with([](HoughConfig& c) { c.min_length_m = -0.1; }), bvt::Contains("min_length_m"));
  CHECK_THROWS_WITH(hough_with([](HoughConfig& c) { c.max_gap_m = -0.1; }), bvt::Contains("max_gap_m"));
  CHECK_THROWS_WITH(hough_with([](HoughConfig& c) { c.merge.max_angle_rad = -0.1; }), bvt::Contains("max_angle_rad"));
  CHECK_THROWS_WITH(LsdDetector([] { LsdConfig c; c.quant = -2; return c; }()), bvt::Contains("quant"));
  CHECK_THROWS_WITH(LsdDetector([] { LsdConfig c; c.scale = 0; return c; }()), bvt::Contains("scale"));
  CHECK_THROWS_WITH(LsdDetector([] { LsdConfig c; c.density_th = 2; return c; }()), bvt::Contains("density_th"));
  CHECK_THROWS_WITH(LsdDetector([] { LsdConfig c; c.min_length_m = -1; return c; }()), bvt::Contains("min_length_m"));
  // A minimum length longer than the image is only known at run time.
  const DetectorScene s = make_scene(cast_scene(room_walls(), Vec2d::Zero(), 512, 0.02, 5), BevGrid(0.02, 256, 256));
  HoughConfig hc;
  hc.min_length_m = 10.0;  // 500 px > 256 px
  HoughDetector h(hc);
  CHECK_THROWS_WITH(h.run(s.frame()), bvt::Contains("exceeds the image size"));
  LsdConfig lc;
  lc.min_wall_length_m = 10.0;
  LsdDetector l(lc);
  CHECK_THROWS_WITH(l.run(s.frame()), bvt::Contains("min_wall_length_m"));
}

TEST_CASE("Hough pre-processing variants all run and find the room", "[detect]") {
  const auto gt = room_walls();
  const DetectorScene s = make_scene(cast_scene(gt, Vec2d::Zero(), 4096, 0.02, 6));
  for (auto pp : {HoughPreprocess::kNone, HoughPreprocess::kEdges, HoughPreprocess::kThin}) {
    HoughConfig c;
    c.preprocess = pp;
    HoughDetector h(c);
    const Detections d = h.run(s.frame());
    INFO("preprocess " << int(pp));
    for (const auto& w : gt) CHECK(match_wall(w, d.walls).coverage > 0.8);
  }
}

// --- RANSAC --------------------------------------------------------------------

TEST_CASE("RANSAC: the global sequential baseline also recovers the room", "[detect]") {
  const auto gt = room_walls();
  const DetectorScene s = make_scene(cast_scene(gt, Vec2d(0.4, -0.3), 4096, 0.02, 8));
  RansacConfig c;
  c.use_clustering = false;
  RansacDetector det(c);
  check_recovers(det, s, gt);
  CHECK(det.stats().clusters == 1);
}

TEST_CASE("RANSAC: empty cloud, 10 points, speckle, same seed", "[detect]") {
  RansacDetector det;
  SECTION("empty cloud gives nothing and no error") {
    const Detections d = det.run(Frame{});
    CHECK(d.walls.empty());
    CHECK(d.columns.empty());
    CHECK(d.raw.point_labels.empty());
  }
  SECTION("a 10-point cloud is handled") {
    std::vector<Vec2f> pts;
    for (int i = 0; i < 10; ++i) pts.emplace_back(1.0f + 0.01f * i, 2.0f);
    const Detections d = det.run(Frame{std::span<const Vec2f>(pts), cv::Mat(), BevGrid()});
    CHECK(d.walls.empty());
    CHECK(d.raw.point_labels.size() == 10);
    std::vector<Vec2f> one{Vec2f(0.f, 0.f)};
    CHECK(det.run(Frame{std::span<const Vec2f>(one), cv::Mat(), BevGrid()}).walls.empty());
  }
  SECTION("random speckle gives no wall longer than 1 m") {
    for (unsigned seed : {1u, 2u, 3u}) {
      CHECK(longest_wall(det.run(speckle_scene(seed).frame())) <= 1.0);
      RansacConfig g;
      g.use_clustering = false;
      RansacDetector global(g);
      CHECK(longest_wall(global.run(speckle_scene(seed).frame())) <= 1.0);
    }
  }
  SECTION("the same seed gives the same output, run after run") {
    const DetectorScene s = make_scene(cast_scene(room_walls(), Vec2d::Zero(), 2048, 0.03, 9));
    RansacConfig c;
    c.seed = 1234;
    RansacDetector a(c), b(c);
    const Detections da = a.run(s.frame());
    (void)b.run(speckle_scene(4).frame());  // history must not matter
    const Detections db = b.run(s.frame());
    REQUIRE(da.walls.size() == db.walls.size());
    for (std::size_t i = 0; i < da.walls.size(); ++i) {
      CHECK(da.walls[i].segment.p1 == db.walls[i].segment.p1);
      CHECK(da.walls[i].segment.p2 == db.walls[i].segment.p2);
      CHECK(da.walls[i].score == db.walls[i].score);
    }
    CHECK(da.raw.point_labels == db.raw.point_labels);
  }
  SECTION("a non-finite point is a clear error") {
    std::vector<Vec2f> pts{Vec2f(1.f, 1.f), Vec2f(std::nanf(""), 0.f)};
    CHECK_THROWS_WITH(det.run(Frame{std::span<const Vec2f>(pts), cv::Mat(), BevGrid()}),
                      bvt::Contains("points_m[1]"));
  }
}

TEST_CASE("RANSAC: compact clusters become columns centred behind their arc; stubs and short runs do not",
          "[detect]") {
  std::vector<Vec2f> pts;
  std::mt19937 rng(10);
  std::normal_distribution<double> n(0.0, 0.01);
  // A round column of radius 0.3 m at (3, 0): the arc facing the sensor at the origin.
  const Vec2d col(3.0, 0.0);
  const double facing = std::atan2(-col.y(), -col.x());
  for (int i = 0; i < 90; ++i) {
    const double a = facing - 1.2 + 2.4 * i / 89.0;
    pts.emplace_back(float(col.x() + 0.3 * std::cos(a) + n(rng)), float(col.y() + 0.3 * std::sin(a) + n(rng)));
  }
  // A 0.6 m square column at (5, -2) seen on two faces (x = 4.7 and y = -1.7): its box is the whole square.
  const Vec2d sq(5.0, -2.0);
  for (int i = 0; i <= 40; ++i) {
    pts.emplace_back(float(4.7 + n(rng)), float(-2.3 + 0.6 * i / 40.0));
    pts.emplace_back(float(4.7 + 0.6 * i / 40.0), float(-1.7 + n(rng)));
  }
  // A long wall at x = -4 with a 0.35 m stub 1 m away along the same line
  // (its own cluster, too little support for a column) ...
  for (int i = 0; i <= 300; ++i) pts.emplace_back(-4.0f + float(n(rng)), float(-3.0 + 4.0 * i / 300.0));
  for (int i = 0; i <= 20; ++i) pts.emplace_back(-4.0f + float(n(rng)), float(2.0 + 0.35 * i / 20.0));
  // ... and a 2 m wall at y = 4, a 1 m wall up from its end at x = 0 and a 0.4 m
  // run along y = 5 from there (one cluster): the run is a wall fragment, not a column.
  for (int i = 0; i <= 200; ++i) pts.emplace_back(float(-2.0 + 2.0 * i / 200.0), 4.0f + float(n(rng)));
  for (int i = 1; i <= 100; ++i) pts.emplace_back(float(n(rng)), float(4.0 + 1.0 * i / 100.0));
  for (int i = 1; i <= 40; ++i) pts.emplace_back(float(0.4 * i / 40.0), 5.0f + float(n(rng)));
  // A straight 0.7 m stretch alone (compact, but a piece of wall seen between obstacles): a wall.
  for (int i = 0; i <= 35; ++i) pts.emplace_back(float(-1.0 + 0.7 * i / 35.0), -5.0f + float(n(rng)));
  RansacDetector det;
  const Detections d = det.run(Frame{std::span<const Vec2f>(pts), cv::Mat(), BevGrid()});
  CHECK(match_wall(Segment2d(-4, -3, -4, 1), d.walls).offset_m < 0.03);
  CHECK(match_wall(Segment2d(-2, 4, 0, 4), d.walls).offset_m < 0.03);
  const Match stretch = match_wall(Segment2d(-1.0, -5.0, -0.3, -5.0), d.walls);
  CHECK(stretch.offset_m < 0.03);
  CHECK(stretch.coverage > 0.9);
  REQUIRE(d.columns.size() == 2);
  bool round_found = false, square_found = false;
  for (const auto& c : d.columns) UNSCOPED_INFO(c.center_m.transpose() << " r " << c.radius_m);
  for (const auto& c : d.columns) {
    // The round column's box centre lies ≈ 0.2 m in front of its centre; the correction leaves ≈ 0.02 m.
    if ((c.center_m - col).norm() < 0.05) round_found = c.radius_m > 0.2 && c.radius_m < 0.35;
    if ((c.center_m - sq).norm() < 0.03) square_found = c.radius_m == Approx(0.3).margin(0.03);
  }
  CHECK(round_found);
  CHECK(square_found);
  for (const auto& w : d.walls) CHECK(w.segment.length() >= det.config().min_wall_length_m);
}

TEST_CASE("RANSAC splits a line at gaps longer than max_gap", "[detect]") {
  std::vector<Vec2f> pts;
  for (int i = 0; i <= 200; ++i) pts.emplace_back(float(-3.0 + 2.0 * i / 200.0), 2.0f);  // [-3, -1]
  for (int i = 0; i <= 200; ++i) pts.emplace_back(float(0.0 + 2.0 * i / 200.0), 2.0f);   // [0, 2], 1 m gap
  RansacConfig c;
  c.use_clustering = false;  // one cluster-free fit must still split
  RansacDetector det(c);
  const Detections d = det.run(Frame{std::span<const Vec2f>(pts), cv::Mat(), BevGrid()});
  REQUIRE(d.walls.size() == 2);
  for (const auto& w : d.walls) {
    CHECK(w.segment.length() == Approx(2.0).margin(0.03));
    CHECK(w.score > 0.9);
  }
}

TEST_CASE("RANSAC config errors name the field", "[detect]") {
  auto with = [](auto f) {
    RansacConfig c;
    f(c);
    return RansacDetector(c);
  };
  CHECK_THROWS_WITH(with([](RansacConfig& c) { c.dbscan.eps = 0.0; }), bvt::Contains("eps"));
  CHECK_THROWS_WITH(with([](RansacConfig& c) { c.dbscan.eps = -1.0; }), bvt::Contains("eps"));
  CHECK_THROWS_WITH(with([](RansacConfig& c) { c.inlier_threshold_m = -0.01; }), bvt::Contains("inlier_threshold_m"));
  CHECK_THROWS_WITH(with([](RansacConfig& c) { c.min_inliers = 1; }), bvt::Contains("min_inliers"));
  CHECK_THROWS_WITH(with([](RansacConfig& c) { c.max_iterations = 0; }), bvt::Contains("max_iterations"));
  CHECK_THROWS_WITH(with([](RansacConfig& c) { c.confidence = 1.0; }), bvt::Contains("confidence"));
  CHECK_THROWS_WITH(with([](RansacConfig& c) { c.max_gap_m = -1.0; }), bvt::Contains("max_gap_m"));
  CHECK_THROWS_WITH(with([](RansacConfig& c) { c.voxel_m = std::nan(""); }), bvt::Contains("voxel_m"));
  CHECK_THROWS_AS(with([](RansacConfig& c) { c.min_wall_length_m = -0.5; }), Error);
}

TEST_CASE("image columns: the boxes equal a flood-fill oracle on random sparse images", "[detect][property]") {
  // find_columns labels the dilated crop and takes each component's box from
  // its pixels. The oracle floods every 8-connected component of the dilated
  // image by brute force and applies the same size and pixel-count rule.
  const BevGrid grid(0.02, 200, 160);
  detail::ImageColumnConfig cfg;
  cfg.min_pixels = 6;
  const double max_side_px = 2.0 * cfg.max_radius_m / grid.resolution_m_per_px();
  for (unsigned seed = 1; seed <= 20; ++seed) {
    std::mt19937 rng(seed);
    cv::Mat img = cv::Mat::zeros(grid.height_px(), grid.width_px(), CV_8UC1);
    std::uniform_int_distribution<int> u(0, grid.width_px() - 1), v(0, grid.height_px() - 1), side(1, 60), kind(0, 2);
    for (int k = 0; k < 40; ++k) {
      const int x = u(rng), y = v(rng), s = side(rng);
      if (kind(rng) == 0) img.at<std::uint8_t>(y, x) = kOccupied;                                   // a dot
      else if (kind(rng) == 1) cv::rectangle(img, {x, y}, {x + s / 4, y + s / 4}, kOccupied, 1);  // a ring
      else cv::line(img, {x, y}, {x + s, y + s / 3}, kOccupied, 1);                                // a stroke
    }
    const cv::Rect crop = occupied_bounds(img, 2);
    detail::ColumnBuffers buf;
    Detections out;
    detail::find_columns(img(crop), crop, grid, cfg, buf, out);

    cv::Mat dil;
    cv::dilate(img, dil, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3)));
    cv::Mat seen = cv::Mat::zeros(img.size(), CV_8UC1);
    std::vector<std::array<int, 4>> expect;  // x, y, w, h of the column boxes, full image
    for (int y0 = 0; y0 < img.rows; ++y0)
      for (int x0 = 0; x0 < img.cols; ++x0) {
        if (dil.at<std::uint8_t>(y0, x0) == 0 || seen.at<std::uint8_t>(y0, x0)) continue;
        int x1 = x0, x2 = x0, y1 = y0, y2 = y0;
        std::vector<cv::Point> stack{{x0, y0}};
        seen.at<std::uint8_t>(y0, x0) = 1;
        while (!stack.empty()) {
          const cv::Point p = stack.back();
          stack.pop_back();
          x1 = std::min(x1, p.x), x2 = std::max(x2, p.x), y1 = std::min(y1, p.y), y2 = std::max(y2, p.y);
          for (int dy = -1; dy <= 1; ++dy)
            for (int dx = -1; dx <= 1; ++dx) {
              const cv::Point q(p.x + dx, p.y + dy);
              if (q.x < 0 || q.y < 0 || q.x >= img.cols || q.y >= img.rows) continue;
              if (dil.at<std::uint8_t>(q) == 0 || seen.at<std::uint8_t>(q)) continue;
              seen.at<std::uint8_t>(q) = 1;
              stack.push_back(q);
            }
        }
        const int w = std::max(1, x2 - x1 - 1), h = std::max(1, y2 - y1 - 1);  // less the dilation's pixel
        if (double(std::max(w, h)) > max_side_px) continue;
        if (cv::countNonZero(img(cv::Rect(x1 + 1, y1 + 1, w, h) & cv::Rect(0, 0, img.cols, img.rows))) < cfg.min_pixels)
          continue;
        expect.push_back({x1 + 1, y1 + 1, w, h});
      }
    std::vector<std::array<int, 4>> got;
    for (const cv::Rect& r : buf.boxes_px) got.push_back({r.x, r.y, r.width, r.height});
    std::sort(expect.begin(), expect.end());
    std::sort(got.begin(), got.end());
    INFO("seed " << seed);
    CHECK(got.size() > 0);
    CHECK(got == expect);
    CHECK(out.columns.size() == got.size());
  }
}
