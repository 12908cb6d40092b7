// Global fusion: one update with a 500-wall map, with the spatial index and
// the angular depth buffer versus brute force; the output step (Manhattan +
// rooms); and the map quality of the two wall filters (line2 vs joint4).
//
//   cmake --build build/<you> --target bench_global_map && build/<you>/benchmarks/bench_global_map
#include <cstdio>
#include <map>
#include <random>

#include "../tests/cpp/map_sim.hpp"
#include "bench_common.hpp"
#include "bevstruct/map/global_map.hpp"
#include "bevstruct/postprocess/postprocess.hpp"

using namespace bevstruct;

namespace {
// A grid of rooms: cols × rows cells of `cell` metres; each cell edge is a
// wall with a `door` metre opening at each end (so collinear walls stay
// separate walls and the sensor sees into the neighbouring rooms).
mapsim::World grid_building(int cols, int rows, double cell, double door) {
  mapsim::World w;
  const double h = 0.5 * door;
  for (int i = 0; i <= cols; ++i)
    for (int j = 0; j < rows; ++j) w.walls.emplace_back(i * cell, j * cell + h, i * cell, (j + 1) * cell - h);
  for (int j = 0; j <= rows; ++j)
    for (int i = 0; i < cols; ++i) w.walls.emplace_back(i * cell + h, j * cell, (i + 1) * cell - h, j * cell);
  for (int i = 0; i < cols; i += 3)  // a column in every third room
    for (int j = 0; j < rows; j += 3) w.columns.push_back({Vec2d((i + 0.5) * cell, (j + 0.5) * cell), 0.25});
  return w;
}

struct Quality {
  double endpoint_m = 0, offset_m = 0, angle_deg = 0;
  int walls = 0, truth_found = 0, spurious = 0;
};

// Map quality on the building walk: for each truth wall, the best matching map
// wall's endpoint error (both ends), midpoint offset and angle error.
Quality walk_quality(WallFilterModel model, int seed, double pose_noise) {
  GlobalMapConfig cfg;
  cfg.wall_filter = model;
  cfg.visibility.max_range_m = 15;
  GlobalMapper m(cfg);
  const auto world = mapsim::building();
  const auto poses = mapsim::building_walk();
  mapsim::SensorSpec spec;
  mapsim::Noise nz;
  nz.pose_xy = pose_noise;
  nz.pose_yaw = pose_noise / 5;
  std::mt19937 rng(seed);
  for (int k = 0; k < int(poses.size()); ++k)
    m.run(mapsim::observe(world, poses[k], spec, nz, rng), mapsim::noisy_pose(poses[k], nz, rng), k);
  const StructuralMap sm = m.tracked_map();
  Quality q;
  q.walls = int(sm.walls.size());
  for (const auto& w : sm.walls) {
    bool real = false;
    for (const auto& g : world.walls) real = real || mapsim::matches_truth(w.segment, g);
    q.spurious += !real;
  }
  for (const auto& g : world.walls) {
    for (const auto& w : sm.walls) {
      if (!mapsim::matches_truth(w.segment, g)) continue;
      const double e = std::min((w.segment.p1 - g.p1).norm() + (w.segment.p2 - g.p2).norm(),
                                (w.segment.p1 - g.p2).norm() + (w.segment.p2 - g.p1).norm());
      q.endpoint_m += 0.5 * e;
      q.offset_m += point_line_distance(w.segment.midpoint(), PolarSegmentd::from_segment(g));
      q.angle_deg += rad2deg(line_angle_diff(w.segment, g));
      ++q.truth_found;
      break;
    }
  }
  if (q.truth_found) {
    q.endpoint_m /= q.truth_found;
    q.offset_m /= q.truth_found;
    q.angle_deg /= q.truth_found;
  }
  return q;
}
}  // namespace

int main() {
  std::printf("== Global fusion update, map of 500 walls, one thread ==\n");
  const mapsim::World world = grid_building(15, 16, 5.0, 1.2);  // 511 walls, 75 m x 80 m
  std::printf("map: %zu walls (3.8 m each, 1.2 m doors), %zu columns, sensor range 25 m, 720 visibility rays\n",
              world.walls.size(), world.columns.size());
  // Frames along a diagonal walk, simulated once (not timed).
  mapsim::SensorSpec spec;
  spec.range_m = 25;
  mapsim::Noise nz;
  std::mt19937 rng(1);
  std::vector<LocalFusionResult> frames;
  std::vector<SE2d> poses;
  for (int k = 0; k < 20; ++k) {
    const SE2d T(30.0 + 0.4 * k + 2.5, 30.0 + 0.3 * k + 1.5, 0.05 * k);
    poses.push_back(T);
    frames.push_back(mapsim::observe(world, T, spec, nz, rng));
  }
  double local_walls = 0;
  for (const auto& f : frames) local_walls += double(f.walls.size());
  std::printf("local walls per frame: %.1f (mean)\n\n", local_walls / frames.size());

  auto make = [&](bool index, bool buffer, AssociationPolicy policy) {
    GlobalMapConfig cfg;
    cfg.visibility.max_range_m = 25;
    cfg.use_spatial_index = index;
    cfg.use_angular_buffer = buffer;
    cfg.association.policy = policy;
    GlobalMapper m(cfg);
    std::normal_distribution<double> N(0.0, 0.01);
    for (const auto& s : world.walls) {
      Segment2d e(s.p1 + Vec2d(N(rng), N(rng)), s.p2 + Vec2d(N(rng), N(rng)));
      m.insert_wall(PolarSegmentd::from_segment(e), 50, 0);
    }
    // Columns enter through one frame seen from everywhere (confirm_hits frames).
    LocalFusionResult cols;
    for (const auto& c : world.columns) cols.columns.push_back(LocalColumn{c.center_m, c.radius_m});
    GlobalMapConfig cfg2 = m.config();
    (void)cfg2;
    for (int k = 0; k < m.config().confirm_hits; ++k) m.run(cols, SE2d(), 0);
    return m;
  };
  struct Variant {
    const char* name;
    bool index, buffer;
    AssociationPolicy policy;
  };
  const Variant variants[] = {
      {"update: grid index + depth buffer (Hungarian)", true, true, AssociationPolicy::kHungarian},
      {"update: grid index + depth buffer (greedy)", true, true, AssociationPolicy::kGreedy},
      {"update: brute-force association + buffer", false, true, AssociationPolicy::kHungarian},
      {"update: grid index + brute-force rays", true, false, AssociationPolicy::kHungarian},
      {"update: brute force (both)", false, false, AssociationPolicy::kHungarian},
  };
  std::vector<bench::Stats> stats;
  for (const auto& v : variants) {
    GlobalMapper m = make(v.index, v.buffer, v.policy);
    int k = 1;
    int pairs = 0;
    const auto s = bench::run(
        [&] {
          const auto st = m.run(frames[k % frames.size()], poses[k % poses.size()], k);
          pairs = st.association_pairs;
          ++k;
          bench::keep(st);
        },
        200, 20);
    bench::print(v.name, s);
    std::printf("    map walls %d, columns %d, score evaluations per update %d\n", m.wall_count(), m.column_count(), pairs);
    stats.push_back(s);
  }
  std::printf("\nratio brute force / index+buffer (median): %.1fx  (association only: %.1fx, visibility only: %.1fx)\n",
              stats[4].median_ms / stats[0].median_ms, stats[2].median_ms / stats[0].median_ms,
              stats[3].median_ms / stats[0].median_ms);
  std::printf("target <= 1 ms per update: %s (median %.3f ms, p95 %.3f ms)\n\n",
              stats[0].median_ms <= 1.0 ? "met" : "NOT met", stats[0].median_ms, stats[0].p95_ms);

  {
    GlobalMapper m = make(true, true, AssociationPolicy::kHungarian);
    const auto s_raw = bench::run([&] { bench::keep(m.tracked_map()); }, 20, 2);
    PostProcessor post;
    const auto s_map = bench::run([&] { bench::keep(post.run(m.tracked_map(), m.evidence())); }, 20, 2);
    bench::print("output: tracked_map() (copy only)", s_raw);
    bench::print("output: PostProcessor (filters + Manhattan + rooms + relations)", s_map);
    const StructuralMap sm = post.run(m.tracked_map(), m.evidence());
    std::printf("    %zu walls, %zu rooms, %zu relations\n\n", sm.walls.size(), sm.rooms.size(), sm.relations.size());
  }

  std::printf("== Wall filter quality on the simulated building walk (8 walls, %zu frames, 5 seeds) ==\n",
              mapsim::building_walk().size());
  for (double pn : {0.0, 0.02}) {
    for (auto model : {WallFilterModel::kLine2, WallFilterModel::kJoint4}) {
      Quality acc;
      const int seeds = 5;
      for (int s = 0; s < seeds; ++s) {
        const Quality q = walk_quality(model, 100 + s, pn);
        acc.endpoint_m += q.endpoint_m / seeds;
        acc.offset_m += q.offset_m / seeds;
        acc.angle_deg += q.angle_deg / seeds;
        acc.walls += q.walls;
        acc.truth_found += q.truth_found;
        acc.spurious += q.spurious;
      }
      std::printf("%-7s pose noise %.2f m: endpoint err %.4f m, offset err %.4f m, angle err %.4f deg, "
                  "truth walls found %d/%d, spurious %d\n",
                  to_string(model), pn, acc.endpoint_m, acc.offset_m, acc.angle_deg, acc.truth_found, 8 * seeds,
                  acc.spurious);
    }
  }
  return 0;
}
