// Flatten + rasterise a 128×2048 range image (262,144 returns) on one thread.
// Prints the median and a per-stage breakdown; the NumPy alternative is timed
// in benchmarks/bench_flatten.py (same steps, same data) which prints the ratio.
#include <random>

#include "bench_common.hpp"
#include "bevstruct/bev/rasterize.hpp"
#include "bevstruct/cloud/flatten.hpp"

using namespace bevstruct;

int main() {
  cv::setNumThreads(1);
  const int rows = 128, cols = 2048;
  const auto model = SensorModel::uniform(rows, cols, deg2rad(-22.5), deg2rad(22.5));
  BeamLut<float> lut(model);
  // A 20 × 12 m room seen from inside: range to the walls along each beam, 2 cm noise.
  std::mt19937 rng(42);
  std::normal_distribution<float> noise(0.f, 0.02f);
  std::vector<float> range(std::size_t(rows) * cols);
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) {
      const std::size_t k = std::size_t(i) * cols + j;
      const Vec3f d = lut.dir(k);
      const float h = std::hypot(d.x(), d.y());
      const float tx = d.x() != 0 ? (d.x() > 0 ? 12.f : 8.f) / std::abs(d.x()) : 1e9f;
      const float ty = d.y() != 0 ? 6.f / std::abs(d.y()) : 1e9f;
      float t = std::min(tx, ty);
      if (d.z() * t < -0.7f) t = -0.7f / d.z();  // floor
      if (d.z() * t > 1.8f) t = 1.8f / d.z();    // ceiling
      (void)h;
      range[k] = t + noise(rng);
    }
  Flattener<float> fl;  // default z band [-0.3, 1.2] m
  RasterizeConfig rc;
  rc.grid = BevGrid(0.02, 1536, 1536);
  Rasterizer rast(rc);
  std::vector<Vec2f> pts;
  cv::Mat img;
  const std::span<const float> rs(range);
  auto flatten = [&] { fl.run_range_image(lut, rs, rows, cols, 1.0, pts); };
  auto raster = [&] { rast.run(std::span<const Vec2f>(pts), img); };
  auto both = [&] {
    flatten();
    raster();
  };
  flatten();
  std::printf("128x2048 range image: %zu returns, %zu points in the z band, image %dx%d\n", range.size(), pts.size(),
              img.cols ? img.cols : 1536, 1536);
  const auto s_flat = bench::run(flatten, 200, 10);
  const auto s_rast = bench::run(raster, 200, 10);
  const auto s_both = bench::run(both, 200, 10);
  bench::print("stage flatten (range image -> 2D band)", s_flat);
  bench::print("stage rasterise (2D -> 1536^2 CV_8U)", s_rast);
  bench::print("flatten + rasterise", s_both);
  std::printf("target: median <= 2 ms -> %s\n", s_both.median_ms <= 2.0 ? "MET" : "NOT MET");
  // The height test's cells (pipeline height.enabled): the plain visible top,
  // and the occlusion-aware one (height.occluder_gap_m, default 0.2 m).
  Flattener<float> fl_h(FlattenConfig{}, HeightCellsConfig{true, 2.5, 0.0});
  Flattener<float> fl_o(FlattenConfig{}, HeightCellsConfig{true, 2.5, 0.2});
  std::printf("height cells: %zu\n", fl_h.run_range_image(lut, rs, rows, cols, 1.0, pts).cells.cells.size());
  const auto s_h = bench::run([&] { fl_h.run_range_image(lut, rs, rows, cols, 1.0, pts); }, 200, 10);
  const auto s_o = bench::run([&] { fl_o.run_range_image(lut, rs, rows, cols, 1.0, pts); }, 200, 10);
  bench::print("flatten + height cells, plain visible top", s_h);
  bench::print("flatten + height cells, occlusion-aware top (0.2 m)", s_o);
  std::printf("occlusion-aware / plain: %.2fx\n", s_o.median_ms / s_h.median_ms);
  bench::keep(img);
  return 0;
}
