// Local fusion and the segment DBSCAN: grid index vs brute force, on
// LSD-like fragments of real walls and on uniform clutter, 100 / 1,000 /
// 10,000 segments, one thread. Target: 10,000 segments ≤ 20 ms.
//
//   build/<you>/benchmarks/bench_local_fusion [--quick]
//
// The sklearn comparison (DBSCAN(metric='precomputed')) is in
// benchmarks/bench_sklearn_dbscan.py, on the same scenes.
#include <cstdio>
#include <functional>
#include <cstring>
#include <ctime>
#include <random>
#include <string>
#include <vector>

#include "bench_common.hpp"
#include "bevstruct/fusion/local_fusion.hpp"

using namespace bevstruct;

namespace {

/// LSD-like fragments of a floor plan: a grid of rooms (≈4.5 m) whose walls
/// are 0.08 m bands seen as two faces, with 0.9 m door gaps; every face is cut
/// into fragments of 0.1–0.9 m with 0–0.08 m gaps, 1 cm lateral noise and
/// 0.7° tilt; plus 10 % short clutter. Rooms are added until n segments exist.
std::vector<WallDetection> fragments_of_walls(int n, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::normal_distribution<double> g(0, 1);
  std::vector<WallDetection> out;
  const int n_clutter = n / 10;
  const double room = 4.5;
  auto add_face = [&](Vec2d a, Vec2d b) {
    const Vec2d t = (b - a).normalized(), nn(-t.y(), t.x());
    const double L = (b - a).norm();
    double s = 0;
    while (s < L && int(out.size()) < n - n_clutter) {
      const double len = std::min(0.1 + 0.8 * u(rng), L - s);
      if (len > 0.02) {
        const double tilt = deg2rad(0.7) * g(rng);
        const Vec2d tt(std::cos(tilt) * t.x() - std::sin(tilt) * t.y(), std::sin(tilt) * t.x() + std::cos(tilt) * t.y());
        const Vec2d c = a + (s + 0.5 * len) * t + 0.01 * g(rng) * nn;
        WallDetection w;
        w.segment = Segment2d(c - 0.5 * len * tt, c + 0.5 * len * tt);
        w.support = int(len / 0.05);
        out.push_back(w);
      }
      s += len + 0.08 * u(rng);
    }
  };
  auto add_wall = [&](Vec2d a, Vec2d b) {
    const Vec2d t = (b - a).normalized(), nn(-t.y(), t.x());
    const double L = (b - a).norm();
    const double door = 0.3 + (L - 1.5) * u(rng);  // a 0.9 m door somewhere
    for (const double off : {-0.04, 0.04}) {
      add_face(a + off * nn, a + door * t + off * nn);
      add_face(a + (door + 0.9) * t + off * nn, b + off * nn);
    }
  };
  for (int k = 0; int(out.size()) < n - n_clutter; ++k) {
    // Rooms on a square spiral-free raster, row by row, 8 per row.
    const double x0 = (k % 8) * room, y0 = (k / 8) * room;
    add_wall({x0, y0}, {x0 + room, y0});
    add_wall({x0, y0}, {x0, y0 + room});
  }
  const double extent = std::max(room, std::sqrt(double(n) / 40.0) * room);
  while (int(out.size()) < n) {
    const double x = extent * u(rng), y = extent * u(rng), a = kPi<double> * u(rng), l = 0.1 + 0.3 * u(rng);
    WallDetection w;
    w.segment = Segment2d(x, y, x + l * std::cos(a), y + l * std::sin(a));
    out.push_back(w);
  }
  return out;
}

/// Uniform clutter: random positions in a 40 m × 40 m square (a 20 m sensor
/// range), random orientation, lengths 0.1–1.0 m.
std::vector<WallDetection> uniform_clutter(int n, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<WallDetection> out(static_cast<std::size_t>(n));
  for (auto& w : out) {
    const double x = 40 * u(rng) - 20, y = 40 * u(rng) - 20, a = kPi<double> * u(rng), l = 0.1 + 0.9 * u(rng);
    w.segment = Segment2d(x, y, x + l * std::cos(a), y + l * std::sin(a));
  }
  return out;
}

/// Median thread CPU time of fn [ms]: robust to other processes sharing the
/// cores (the wall-clock numbers of bench::run are printed next to it).
double cpu_median_ms(const std::function<void()>& fn, int reps) {
  std::vector<double> ms;
  for (int i = 0; i < reps; ++i) {
    timespec a{}, b{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &a);
    fn();
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &b);
    ms.push_back((b.tv_sec - a.tv_sec) * 1e3 + (b.tv_nsec - a.tv_nsec) * 1e-6);
  }
  return bench::summarize(ms).median_ms;
}

}  // namespace

int main(int argc, char** argv) {
  const bool quick = argc > 1 && std::strcmp(argv[1], "--quick") == 0;
  std::printf("bench_local_fusion: one thread, Release; default LocalFusionConfig (tau_d 0.10 m, tau_theta 10 deg, "
              "tau_o 0.30 m, min_samples 1)\n\n");
  for (const std::string scene : {"walls", "clutter"}) {
    for (const int n : {100, 1000, 10000}) {
      Detections det;
      det.walls = scene == "walls" ? fragments_of_walls(n, 1) : uniform_clutter(n, 1);
      std::vector<Segment2d> segs;
      for (const auto& w : det.walls) segs.push_back(w.segment);
      LocalFusionConfig cfg;
      LocalFusion grid(cfg);
      cfg.query = SegmentQuery::brute_force;
      LocalFusion brute(cfg);
      const auto r = grid.run(det);
      if (brute.run(det).labels != r.labels) {
        std::printf("MISMATCH between grid and brute force labels\n");
        return 1;
      }
      const int reps_fast = quick ? 5 : 50, reps_slow = n >= 10000 ? (quick ? 1 : 3) : (quick ? 3 : 10);
      DbscanConfig dc;
      dc.eps = 1.0;
      dc.min_samples = 1;
      const auto metric = LocalFusionConfig{}.metric();
      std::printf("--- %s, n = %d: %zu walls, %zu corners\n", scene.c_str(), n, r.walls.size(), r.corners.size());
      const auto s_db = bench::run([&] { bench::keep(dbscan_segments<double>(segs, metric, dc, SegmentQuery::grid)); },
                                   reps_fast, 3);
      const auto s_lf = bench::run([&] { bench::keep(grid.run(det)); }, reps_fast, 3);
      const auto s_bf_db = bench::run(
          [&] { bench::keep(dbscan_segments<double>(segs, metric, dc, SegmentQuery::brute_force)); }, reps_slow, 1);
      const auto s_bf = bench::run([&] { bench::keep(brute.run(det)); }, reps_slow, 1);
      bench::print("  dbscan_segments, grid (fresh buffers)", s_db);
      bench::print("  local fusion total, grid index", s_lf);
      {
        // Per-step breakdown: median over reps of LocalFusion::timings().
        std::vector<double> c, f, k;
        for (int i = 0; i < reps_fast; ++i) {
          bench::keep(grid.run(det));
          c.push_back(grid.timings().cluster_ms);
          f.push_back(grid.timings().fuse_ms);
          k.push_back(grid.timings().corners_ms);
        }
        std::printf("    breakdown (medians): cluster (prepare + dbscan) %.3f ms, fuse %.3f ms, corners %.3f ms\n",
                    bench::summarize(c).median_ms, bench::summarize(f).median_ms, bench::summarize(k).median_ms);
      }
      bench::print("  dbscan_segments, brute force", s_bf_db);
      bench::print("  local fusion total, brute force", s_bf);
      std::printf("  ratio brute/grid (wall): dbscan %.1fx, local fusion %.1fx\n", s_bf_db.median_ms / s_db.median_ms,
                  s_bf.median_ms / s_lf.median_ms);
      const double cpu_lf = cpu_median_ms([&] { bench::keep(grid.run(det)); }, reps_fast);
      const double cpu_bf = cpu_median_ms([&] { bench::keep(brute.run(det)); }, reps_slow);
      std::printf("  thread CPU time (median): local fusion grid %.3f ms, brute force %.3f ms, ratio %.1fx\n", cpu_lf,
                  cpu_bf, cpu_bf / cpu_lf);
      if (n == 10000)
        std::printf("  target 10,000 segments <= 20 ms (local fusion, grid): wall %.2f ms %s, CPU %.2f ms %s\n",
                    s_lf.median_ms, s_lf.median_ms <= 20.0 ? "MET" : "NOT MET", cpu_lf, cpu_lf <= 20.0 ? "MET" : "NOT MET");
      std::printf("\n");
    }
  }
  return 0;
}
