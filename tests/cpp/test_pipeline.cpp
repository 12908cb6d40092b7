// The composed pipeline on a synthetic 3D room: floor, ceiling, four walls.
#include "catch.hpp"
#include <random>

#include "bevstruct/pipeline/pipeline.hpp"

using namespace bevstruct;

namespace {
// A 6 × 4 m room centred on (1, 0.5) in the map; the sensor sits at `sensor`
// (map frame, 0.7 m above the floor). Points are returned in the sensor frame.
std::vector<Vec3f> room_cloud(const SE2d& T_map_sensor, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, 0.01);
  std::vector<Vec2d> corners{{-2, -1.5}, {4, -1.5}, {4, 2.5}, {-2, 2.5}};
  std::vector<Vec3f> out;
  const SE2d T_sensor_map = T_map_sensor.inverse();
  for (int w = 0; w < 4; ++w) {
    const Vec2d a = corners[w], b = corners[(w + 1) % 4];
    const int n_along = int((b - a).norm() / 0.01);
    for (int i = 0; i <= n_along; ++i)
      for (double z = -0.55; z <= 1.6; z += 0.1) {  // layers clear of the band edges
        const Vec2d p = a + (b - a) * (double(i) / n_along);
        const Vec2d q = T_sensor_map * p;
        out.emplace_back(float(q.x() + n(rng)), float(q.y() + n(rng)), float(z));
      }
  }
  for (int i = 0; i < 4000; ++i) {  // floor and ceiling
    std::uniform_real_distribution<double> ux(-2, 4), uy(-1.5, 2.5);
    const Vec2d q = T_sensor_map * Vec2d(ux(rng), uy(rng));
    out.emplace_back(float(q.x()), float(q.y()), i % 2 ? -0.7f : 1.7f);
  }
  return out;
}
}  // namespace

TEST_CASE("pipeline maps a synthetic room with each classic detector", "[pipeline]") {
  for (auto kind : {DetectorKind::kHough, DetectorKind::kLsd, DetectorKind::kRansac}) {
    PipelineConfig cfg;
    cfg.detector = kind;
    Pipeline pipe(cfg);
    CHECK(pipe.detector_name() == to_string(kind));
    for (int f = 0; f < 6; ++f) {
      const SE2d T(0.1 * f, 0.05 * f, 0.02 * f);
      const auto cloud = room_cloud(T, 10 + f);
      const FrameResult& r = pipe.process(std::span<const Vec3f>(cloud), T);
      REQUIRE(r.frame_index == f);
      CHECK(r.points_2d > 0);
      CHECK(r.points_2d < r.points_in);  // floor and ceiling dropped
      CHECK(r.timings.total_ms() > 0.0);
    }
    const StructuralMap m = pipe.map();
    INFO("detector " << to_string(kind) << " walls " << m.walls.size());
    REQUIRE(m.walls.size() == 4);
    double total = 0;
    for (const auto& w : m.walls) total += w.length_m();
    CHECK(total == Approx(20.0).margin(1.0));
    CHECK(m.rooms.size() == 1);
    // Its edges within 0.15 m of the 6 × 4 m walls (rooms are cut from a 10 cm raster).
    if (!m.rooms.empty()) {
      CHECK(m.rooms[0].area_m2 > 5.85 * 3.85);
      CHECK(m.rooms[0].area_m2 < 6.15 * 4.15);
    }
  }
}

TEST_CASE("pipeline levels a tilted cloud with an SE(3) pose", "[pipeline]") {
  // Rotate the sensor by 10° of pitch: without levelling, the z band would cut
  // the far walls. The map must still hold the 4 walls.
  PipelineConfig cfg;
  // The band alone: the reach-top filter's per-cell thresholds would turn the
  // float rounding of levelling into a few whole cells more or less.
  cfg.flatten.reach_top_filter = false;
  Pipeline pipe(cfg);
  const double pitch = deg2rad(10.0);
  Mat4<double> T = Mat4<double>::Identity();
  T.topLeftCorner<3, 3>() = Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()).toRotationMatrix();
  const auto level_cloud = room_cloud(SE2d(), 3);
  std::vector<Vec3f> tilted;
  const Eigen::Matrix3f Rt = T.topLeftCorner<3, 3>().transpose().cast<float>();
  for (const auto& p : level_cloud) tilted.push_back(Rt * p);
  for (int f = 0; f < 6; ++f) pipe.process(std::span<const Vec3f>(tilted), &T);
  CHECK(pipe.map().walls.size() == 4);
  // Levelled, the tilted cloud keeps exactly the band of the level cloud
  // (up to float rounding at the band edges); unlevelled it does not.
  Pipeline level_pipe(cfg);
  const std::size_t n_level = level_pipe.process(std::span<const Vec3f>(level_cloud)).points_2d;
  CHECK(std::abs(double(pipe.last().points_2d) - double(n_level)) <= 0.001 * n_level);
  PipelineConfig no_level = cfg;
  no_level.level_with_pose = false;
  Pipeline raw_pipe(no_level);
  const std::size_t n_raw = raw_pipe.process(std::span<const Vec3f>(tilted), &T).points_2d;
  CHECK(std::abs(double(n_raw) - double(n_level)) > 0.02 * n_level);
}

TEST_CASE("pipeline: empty frames, bad input and bad configs", "[pipeline]") {
  Pipeline pipe;
  std::vector<Vec3f> empty;
  const auto& r = pipe.process(std::span<const Vec3f>(empty));
  CHECK(r.points_2d == 0);
  CHECK(r.detections.walls.empty());
  CHECK(pipe.map().walls.empty());
  std::vector<Vec3f> bad{{1, 2, 0}, {std::nanf(""), 0, 0}};
  CHECK_THROWS_AS(pipe.process(std::span<const Vec3f>(bad)), Error);
  Mat4<double> nan_pose = Mat4<double>::Identity();
  nan_pose(0, 3) = std::nan("");
  std::vector<Vec3f> one{{1, 2, 0}};
  CHECK_THROWS_AS(pipe.process(std::span<const Vec3f>(one), &nan_pose), Error);
  PipelineConfig cfg;
  cfg.flatten.z_min_m = 5;
  CHECK_THROWS_WITH(Pipeline(cfg), bvt::Contains("z_min_m"));
  CHECK_THROWS_AS(detector_kind_from_string("sonar"), Error);
  PipelineConfig yolo;
  yolo.detector = DetectorKind::kYolo;
  yolo.yolo.model_path = "/nonexistent/model.onnx";
  CHECK_THROWS_WITH(Pipeline(yolo), bvt::Contains("/nonexistent/model.onnx"));
}

TEST_CASE("pipeline: same input gives the same map", "[pipeline]") {
  auto run = [] {
    PipelineConfig cfg;
    cfg.detector = DetectorKind::kRansac;
    Pipeline pipe(cfg);
    for (int f = 0; f < 3; ++f) {
      const auto cloud = room_cloud(SE2d(0.2 * f, 0, 0), 5 + f);
      pipe.process(std::span<const Vec3f>(cloud), SE2d(0.2 * f, 0, 0));
    }
    return pipe.map();
  };
  const auto a = run(), b = run();
  REQUIRE(a.walls.size() == b.walls.size());
  for (std::size_t i = 0; i < a.walls.size(); ++i) {
    CHECK(a.walls[i].id == b.walls[i].id);
    CHECK(a.walls[i].line.rho == b.walls[i].line.rho);
    CHECK(a.walls[i].line.alpha == b.walls[i].line.alpha);
  }
}
