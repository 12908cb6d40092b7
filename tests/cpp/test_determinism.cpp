// Determinism and threads: the same frames and config give a
// byte-identical map.json across runs, across OpenCV thread counts (1 and 2)
// and when two Pipelines run at once in two std::threads.
#include "catch.hpp"

#include <opencv2/core/utility.hpp>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "bevstruct/io/map_json.hpp"
#include "bevstruct/pipeline/pipeline.hpp"

using namespace bevstruct;

namespace {
// A 6 × 4 m room with a column, seen from `T_map_sensor`; points in the sensor
// frame with seeded noise (the same seed gives the same cloud).
std::vector<Vec3f> room_cloud(const SE2d& T_map_sensor, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, 0.01);
  const std::vector<Vec2d> corners{{-2, -1.5}, {4, -1.5}, {4, 2.5}, {-2, 2.5}};
  std::vector<Vec3f> out;
  const SE2d T_sensor_map = T_map_sensor.inverse();
  for (int w = 0; w < 4; ++w) {
    const Vec2d a = corners[w], b = corners[(w + 1) % 4];
    const int n_along = int((b - a).norm() / 0.02);
    for (int i = 0; i <= n_along; ++i)
      for (double z = -0.5; z <= 1.6; z += 0.15) {
        const Vec2d q = T_sensor_map * (a + (b - a) * (double(i) / n_along));
        out.emplace_back(float(q.x() + n(rng)), float(q.y() + n(rng)), float(z));
      }
  }
  for (int i = 0; i < 200; ++i)  // a column of radius 0.2 m at (2, 1)
    for (double z = -0.5; z <= 1.6; z += 0.3) {
      const double t = 2 * M_PI * i / 200;
      const Vec2d q = T_sensor_map * Vec2d(2 + 0.2 * std::cos(t), 1 + 0.2 * std::sin(t));
      out.emplace_back(float(q.x() + n(rng)), float(q.y() + n(rng)), float(z));
    }
  return out;
}

struct Frames {
  std::vector<std::vector<Vec3f>> clouds;
  std::vector<SE2d> poses;
};

Frames make_frames() {
  Frames f;
  for (int k = 0; k < 4; ++k) {
    const SE2d T(0.15 * k, 0.05 * k, 0.03 * k);
    f.poses.push_back(T);
    f.clouds.push_back(room_cloud(T, 100 + k));
  }
  return f;
}

std::string run(const Frames& f, DetectorKind d, bool height = false) {
  PipelineConfig cfg;
  cfg.detector = d;
  cfg.height.enabled = height;  // height cells (radix-sorted), evidence and the clutter test
  cfg.height.z_top_m = 1.4;     // the synthetic walls end at 1.6 m,
  cfg.height.tolerance_m = 0.2; // in rings 0.15 m apart: a wall's top return can sit 0.15 m low
  cfg.flatten.reach_top_filter = height;
  Pipeline pipe(cfg);
  for (std::size_t k = 0; k < f.clouds.size(); ++k) pipe.process(std::span<const Vec3f>(f.clouds[k]), f.poses[k]);
  return map_to_json_string(pipe.map(true));
}
}  // namespace

TEST_CASE("determinism: same input, same map.json bytes, across runs and thread counts", "[determinism]") {
  const Frames f = make_frames();
  const int threads_before = cv::getNumThreads();
  for (DetectorKind d : {DetectorKind::kHough, DetectorKind::kLsd, DetectorKind::kRansac}) {
    INFO(to_string(d));
    cv::setNumThreads(1);
    const std::string one_a = run(f, d), one_b = run(f, d);
    cv::setNumThreads(2);
    const std::string two = run(f, d);
    CHECK(one_a == one_b);
    CHECK(one_a == two);
    CHECK(one_a.find("\"walls\"") != std::string::npos);
    cv::setNumThreads(1);
    const std::string h1 = run(f, d, true), h2 = run(f, d, true);
    cv::setNumThreads(2);
    const std::string h3 = run(f, d, true);
    CHECK(h1 == h2);
    CHECK(h1 == h3);
    CHECK(h1.find("\"tall\"") != std::string::npos);
  }
  cv::setNumThreads(threads_before);
  // The map is not trivially empty (else the byte comparison proves nothing).
  PipelineConfig cfg;
  Pipeline pipe(cfg);
  for (std::size_t k = 0; k < f.clouds.size(); ++k) pipe.process(std::span<const Vec3f>(f.clouds[k]), f.poses[k]);
  CHECK(pipe.map(true).walls.size() >= 3);
}

TEST_CASE("determinism: two pipelines in two threads at once match sequential runs", "[determinism]") {
  const Frames f = make_frames();
  const std::string ref_h = run(f, DetectorKind::kHough), ref_r = run(f, DetectorKind::kRansac);
  for (int rep = 0; rep < 2; ++rep) {
    std::string a, b, c;
    // Distinct instances share nothing: Hough and RANSAC, then Hough twice.
    std::thread t1([&] { a = run(f, DetectorKind::kHough); });
    std::thread t2([&] { b = run(f, DetectorKind::kRansac); });
    std::thread t3([&] { c = run(f, DetectorKind::kHough); });
    t1.join();
    t2.join();
    t3.join();
    CHECK(a == ref_h);
    CHECK(b == ref_r);
    CHECK(c == ref_h);
  }
}
