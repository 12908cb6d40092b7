// Speed of the map metrics: the sampled, grid-indexed Evaluator
// against the brute-force alternative (every piece against every segment),
// on a garage-sized map. Run: build/<dir>/benchmarks/bench_eval
#include <cstdio>
#include <random>
#include <vector>

#include "bench_common.hpp"
#include "bevstruct/eval/metrics.hpp"

using namespace bevstruct;

namespace {

// Brute-force coverage of `a`'s pieces by any segment of `b` (the gates of
// metrics.hpp, no index): O(pieces × |b|).
double brute_force_covered(const std::vector<Segment2d>& a, const std::vector<Segment2d>& b,
                           const Evaluatord::Config& c) {
  double covered = 0;
  for (const auto& g : a) {
    const double L = g.length();
    const int n = Evaluatord::piece_count(L, c.sample_step_m);
    if (n == 0) continue;
    const double h = L / n;
    const Vec2d t = (g.p2 - g.p1) / L;
    for (int i = 0; i < n; ++i) {
      const Vec2d q = g.p1 + (i + 0.5) * h * t;
      for (const auto& p : b) {
        if (line_angle_diff(p, g) > c.angle_tol_rad) continue;
        if (Evaluatord::covers(q, p, c.distance_tol_m)) {
          covered += h;
          break;
        }
      }
    }
  }
  return covered;
}

}  // namespace

int main() {
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> ux(0, 25), uy(0, 15), ul(0.5, 6), ua(-kPi<double>, kPi<double>);
  std::normal_distribution<double> noise(0, 0.05);
  std::vector<Segment2d> gt = {Segment2d(0, 0, 25, 0), Segment2d(25, 0, 25, 15), Segment2d(25, 15, 0, 15),
                               Segment2d(0, 15, 0, 0)};
  // Column faces and car-sized clutter as extra GT walls: ~120 walls in all.
  while (gt.size() < 120) {
    const Vec2d a(ux(rng), uy(rng));
    const double th = std::round(ua(rng) / (kPi<double> / 2)) * (kPi<double> / 2);
    gt.emplace_back(a, a + ul(rng) * Vec2d(std::cos(th), std::sin(th)));
  }
  std::vector<Segment2d> pred;
  for (const auto& g : gt) {  // one or two noisy copies per wall, plus clutter
    for (int k = 0; k < 1 + int(rng() % 2); ++k)
      pred.emplace_back(g.p1 + Vec2d(noise(rng), noise(rng)), g.p2 + Vec2d(noise(rng), noise(rng)));
  }
  for (int i = 0; i < 60; ++i) {
    const Vec2d a(ux(rng), uy(rng));
    const double th = ua(rng);
    pred.emplace_back(a, a + ul(rng) * Vec2d(std::cos(th), std::sin(th)));
  }
  double gt_len = 0;
  for (const auto& g : gt) gt_len += g.length();
  std::printf("map: %zu GT walls (%.0f m), %zu predicted walls, 1 cm pieces\n", gt.size(), gt_len, pred.size());

  for (const auto& [name, cfg] : {std::pair{"loose", Evaluatord::Config::loose()},
                                  std::pair{"strict", Evaluatord::Config::strict()}}) {
    Evaluatord ev(cfg);
    EvalResult<double> r;
    const auto s_grid = bench::run([&] { r = ev.run(std::span<const Segment2d>(pred), std::span<const Segment2d>(gt)); },
                                   30, 3);
    double covered = 0, matched = 0;
    const auto s_bf = bench::run(
        [&] {
          covered = brute_force_covered(gt, pred, cfg);
          matched = brute_force_covered(pred, gt, cfg);
        },
        5, 1);
    bench::keep(matched);
    bench::print(std::string("Evaluator.run (grid index, claims) ") + name, s_grid);
    bench::print(std::string("brute force recall+precision ") + name, s_bf);
    std::printf("  F1 %.3f; recall %.4f (brute force %.4f); brute force / grid = %.1fx\n", r.walls.f1,
                r.walls.recall, covered / gt_len, s_bf.median_ms / s_grid.median_ms);
  }
  return 0;
}
