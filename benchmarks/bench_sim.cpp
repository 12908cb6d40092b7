// Simulator speed: frames/s of a 128 × 1024 scan in a ~200-prism scene on one
// thread, with the 2D grid and with brute-force ray casting (the alternative),
// plus the four scenarios and the sequence writer.
//   build/sim/benchmarks/bench_sim
#include <time.h>

#include <filesystem>
#include <random>

#include "bench_common.hpp"
#include "bevstruct/sim/bev_samples.hpp"
#include "bevstruct/sim/lidar.hpp"
#include "bevstruct/sim/scenarios.hpp"

using namespace bevstruct;
using namespace bevstruct::sim;

namespace {
// An office plan padded with furniture to exactly `n` prisms.
Scene office_with(int n, std::uint64_t seed, FloorPlan& plan) {
  ProceduralPlanConfig cfg;
  cfg.seed = seed;
  cfg.clutter = 1.5;
  for (;; ++cfg.seed) {
    plan = generate_floor_plan(cfg);
    if (plan.build_scene().prisms().size() <= std::size_t(n)) break;
  }
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> U(0, 1);
  Vec2d lo(1e9, 1e9), hi(-1e9, -1e9);
  for (const auto& w : plan.walls) {
    lo = lo.cwiseMin(w.centre.p1).cwiseMin(w.centre.p2);
    hi = hi.cwiseMax(w.centre.p1).cwiseMax(w.centre.p2);
  }
  while (plan.build_scene().prisms().size() < std::size_t(n)) {
    BoxSpec b;
    b.center_m = Vec2d(lo.x() + 0.5 + (hi.x() - lo.x() - 1) * U(rng), lo.y() + 0.5 + (hi.y() - lo.y() - 1) * U(rng));
    b.size_m = Vec2d(0.3 + 0.6 * U(rng), 0.3 + 0.6 * U(rng));
    b.height_m = 0.4 + U(rng);
    plan.boxes.push_back(b);
  }
  return plan.build_scene();
}
Eigen::Matrix4d free_pose(const Scene& s, const FloorPlan& plan, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> U(0, 1);
  Vec2d lo(1e9, 1e9), hi(-1e9, -1e9);
  for (const auto& w : plan.walls) {
    lo = lo.cwiseMin(w.centre.p1).cwiseMin(w.centre.p2);
    hi = hi.cwiseMax(w.centre.p1).cwiseMax(w.centre.p2);
  }
  for (;;) {
    const Vec2d p(lo.x() + (hi.x() - lo.x()) * U(rng), lo.y() + (hi.y() - lo.y()) * U(rng));
    if (s.clearance(p, 0.5) >= 0.5) return level_pose(p.x(), p.y(), 6.28 * U(rng), 0.7);
  }
}
// Median thread-CPU time of fn over reps runs [ms]: the cost of one thread,
// independent of how many other processes share the cores.
template <class F>
bench::Stats cpu_time(F&& fn, int reps) {
  std::vector<double> ms;
  for (int i = 0; i < reps; ++i) {
    timespec a{}, b{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &a);
    fn();
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &b);
    ms.push_back(double(b.tv_sec - a.tv_sec) * 1e3 + double(b.tv_nsec - a.tv_nsec) * 1e-6);
  }
  return bench::summarize(ms);
}
}  // namespace

int main() {
  std::printf("Simulator benchmark (one thread)\n");
  FloorPlan plan;
  const Scene scene = office_with(200, 3, plan);
  std::printf("scene: %zu prisms, %zu faces, %d x %d grid cells of %.2f m\n", scene.prisms().size(),
              scene.faces().size(), scene.grid_nx(), scene.grid_ny(), scene.cell_m());
  std::vector<Eigen::Matrix4d> poses;
  for (int i = 0; i < 16; ++i) poses.push_back(free_pose(scene, plan, 100 + i));

  LidarConfig grid_cfg = LidarConfig::os2_128();
  LidarConfig brute_cfg = grid_cfg;
  brute_cfg.use_grid = false;
  LidarSimulator grid(grid_cfg), brute(brute_cfg);
  SimFrame f;
  std::size_t k = 0;
  const bench::Stats sg = bench::run([&] { grid.run(scene, poses[k % poses.size()], 0.1 * k, k, f), ++k; }, 40, 4);
  bench::print("os2-128 (128x1024), 2D grid", sg);
  std::printf("  -> %.1f frames/s (wall clock)\n", 1000.0 / sg.median_ms);
  k = 0;
  const bench::Stats cg = cpu_time([&] { grid.run(scene, poses[k % poses.size()], 0.1 * k, k, f), ++k; }, 40);
  bench::print("os2-128, 2D grid, thread CPU time", cg);
  std::printf("  -> %.1f frames/s of one thread's CPU\n", 1000.0 / cg.median_ms);
  grid.run(scene, poses[0], 0, 0, f);
  std::printf("  returns/frame ~ %zu\n", f.points.size());
  k = 0;
  const bench::Stats sb = bench::run([&] { brute.run(scene, poses[k % poses.size()], 0.1 * k, k, f), ++k; }, 5, 1);
  bench::print("os2-128 (128x1024), brute force", sb);
  std::printf("  -> %.2f frames/s; grid speed-up %.1fx (wall clock)\n", 1000.0 / sb.median_ms, sb.median_ms / sg.median_ms);
  k = 0;
  const bench::Stats cb = cpu_time([&] { brute.run(scene, poses[k % poses.size()], 0.1 * k, k, f), ++k; }, 5);
  bench::print("os2-128, brute force, thread CPU time", cb);
  std::printf("  -> grid speed-up %.1fx (thread CPU time)\n", cb.median_ms / cg.median_ms);

  for (const char* name : {"os2-32", "os2-64", "laser-2d"}) {
    LidarSimulator s(LidarConfig::preset(name));
    k = 0;
    const bench::Stats st = bench::run([&] { s.run(scene, poses[k % poses.size()], 0.1 * k, k, f), ++k; }, 30, 3);
    bench::print(std::string(name) + ", 2D grid", st);
  }

  for (const std::string& name : scenario_names()) {
    const Scenario sc = make_scenario(name, 0);
    LidarSimulator s(LidarConfig::os2_128());
    k = 0;
    const bench::Stats st =
        bench::run([&] { s.run(sc.scene, sc.T_map_sensor[k % sc.size()], sc.time_s(k % sc.size()), k, f), ++k; }, 20, 2);
    char label[96];
    std::snprintf(label, sizeof(label), "scenario %s (%zu prisms), os2-128", name.c_str(), sc.scene.prisms().size());
    bench::print(label, st);
  }

  // Whole sequence to disk (simulation + ground truth + writing), os2-64.
  const auto dir = std::filesystem::temp_directory_path() / "bevstruct_bench_sim";
  const Scenario sc = make_scenario("hallway", 0);
  const auto t0 = std::chrono::steady_clock::now();
  const SimulationSummary sum = simulate_scenario_to_disk(sc, LidarConfig::os2_64(), dir);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("simulate_scenario_to_disk(hallway, os2-64): %zu frames, %zu points in %.2f s (%.1f frames/s)\n",
              sum.frames, sum.points, s, sum.frames / s);
  std::filesystem::remove_all(dir);

  // YOLO training data: render + PNG + labels, 320 px, default randomisation.
  for (int threads : {1, 2}) {
    const auto ydir = std::filesystem::temp_directory_path() / "bevstruct_bench_yolo";
    YoloDatasetConfig ycfg;
    const int n = 240;
    timespec c0{}, c1{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &c0);
    const auto y0 = std::chrono::steady_clock::now();
    const std::size_t boxes = write_yolo_split(ydir, "train", 0, n, ycfg, {}, threads);
    const double ys = std::chrono::duration<double>(std::chrono::steady_clock::now() - y0).count();
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &c1);
    const double cpu_s = double(c1.tv_sec - c0.tv_sec) + double(c1.tv_nsec - c0.tv_nsec) * 1e-9;
    std::printf("write_yolo_split 320 px, %d thread(s): %d images (%zu boxes) in %.2f s wall = %.1f images/s "
                "(10,000 ~ %.1f min); %.1f ms CPU per image (10,000 on 2 free cores ~ %.1f min)\n",
                threads, n, boxes, ys, n / ys, 10000.0 / (n / ys) / 60.0, 1e3 * cpu_s / n,
                10000.0 * cpu_s / n / 2 / 60.0);
    std::filesystem::remove_all(ydir);
  }
  return 0;
}
