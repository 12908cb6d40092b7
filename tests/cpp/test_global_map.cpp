// Global fusion: association, visibility, life cycle, id stability.
#include "catch.hpp"
#include <functional>
#include <map>
#include <random>
#include <set>

#include "bevstruct/map/global_map.hpp"
#include "map_sim.hpp"
#include "output_map.hpp"

using namespace bevstruct;


namespace {
LocalWall local_wall(double x1, double y1, double x2, double y2) {
  LocalWall w;
  w.line = PolarSegmentd::from_segment(Segment2d(x1, y1, x2, y2));
  return w;
}
PolarSegmentd seg(double x1, double y1, double x2, double y2) {
  return PolarSegmentd::from_segment(Segment2d(x1, y1, x2, y2));
}
// Brute-force optimal assignment cost over all injective partial maps.
double brute_force_optimum(const CostMatrix& C, double c0) {
  std::vector<char> used(C.cols, 0);
  std::function<double(int)> rec = [&](int r) -> double {
    if (r == C.rows) return 0.0;
    double best = c0 + rec(r + 1);
    for (int c = 0; c < C.cols; ++c)
      if (!used[c] && std::isfinite(C(r, c))) {
        used[c] = 1;
        best = std::min(best, C(r, c) + rec(r + 1));
        used[c] = 0;
      }
    return best;
  };
  return rec(0);
}
}  // namespace

TEST_CASE("wall match score: perpendicular distance, angle and overlap with their gates", "[map][association]") {
  AssociationConfig cfg;
  const PolarSegmentd w = seg(0, 0, 4, 0);
  const auto same = wall_match_score(seg(0, 0, 4, 0), w, cfg);
  CHECK(same.cost == Approx(0.0).margin(1e-12));
  CHECK(same.overlap_ratio == Approx(1.0));
  const auto off = wall_match_score(seg(1, 0.1, 3, 0.1), w, cfg);
  CHECK(off.perpendicular_m == Approx(0.1));
  CHECK_FALSE(off.gated());
  CHECK(wall_match_score(seg(1, 0.4, 3, 0.4), w, cfg).gated());                        // too far
  CHECK(wall_match_score(seg(0, 0, 4, 4 * std::tan(deg2rad(15.0))), w, cfg).gated());  // too steep
  CHECK(wall_match_score(seg(5, 0, 8, 0), w, cfg).gated());                            // no overlap
  const auto half = wall_match_score(seg(2, 0, 6, 0), w, cfg);
  CHECK(half.overlap_ratio == Approx(0.5));
  // Undirected: the same line with reversed endpoints and a flipped normal scores the same.
  CHECK(wall_match_score(seg(3, 0.1, 1, 0.1), w, cfg).cost == Approx(off.cost));
  // A line through the origin, whose α may flip by π, still matches itself.
  CHECK(wall_match_score(seg(-1, -1e-13, 1, 1e-13), seg(1, 0, -1, 0), cfg).cost == Approx(0.0).margin(1e-9));
}

TEST_CASE("Hungarian assignment equals the brute-force optimum and never loses to greedy", "[map][association]") {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Assigner as;
  for (int trial = 0; trial < 300; ++trial) {
    CostMatrix C;
    const int r = 1 + int(rng() % 5), c = int(rng() % 6);
    C.reset(r, c);
    for (int i = 0; i < r; ++i)
      for (int j = 0; j < c; ++j)
        if (u(rng) < 0.6) C(i, j) = u(rng);
    const double c0 = 0.3 + u(rng);
    const double opt = brute_force_optimum(C, c0);
    const Assignment h = as.hungarian(C, c0);
    REQUIRE(h.total_cost == Approx(opt).margin(1e-9));
    std::set<int> cols;
    for (int i = 0; i < r; ++i) {
      const int x = h.row_to_col[i];
      if (x < 0) continue;
      REQUIRE(std::isfinite(C(i, x)));
      REQUIRE(cols.insert(x).second);
    }
    const Assignment g = as.greedy(C, c0);
    REQUIRE(g.total_cost >= opt - 1e-9);
  }
  CostMatrix empty;
  empty.reset(0, 3);
  CHECK(as.hungarian(empty, 1.0).row_to_col.empty());
}

TEST_CASE("greedy and Hungarian differ when the cheapest pair steals another wall's only partner", "[map][association]") {
  // Two faces of a thick wall, 0.25 m apart: W1 at y = 0, W2 at y = 0.25.
  // Measurement A (y = 0.08) fits both, slightly better W1; measurement B
  // (y = −0.10) fits only W1 (it is 0.35 m from W2, beyond the 0.30 m gate).
  // Greedy takes the cheapest pair A–W1 first and B is left with nothing: it
  // would become a duplicate of W1. Hungarian pays a little more for A–W2 and
  // matches both, which is the lower total Σ C + c₀·#unmatched.
  AssociationConfig cfg;
  const PolarSegmentd W1 = seg(0, 0, 4, 0), W2 = seg(0, 0.25, 4, 0.25);
  const PolarSegmentd A = seg(0, 0.08, 4, 0.08), B = seg(0, -0.10, 4, -0.10);
  CostMatrix C;
  C.reset(2, 2);
  C(0, 0) = wall_match_score(A, W1, cfg).cost;
  C(0, 1) = wall_match_score(A, W2, cfg).cost;
  C(1, 0) = wall_match_score(B, W1, cfg).cost;
  C(1, 1) = wall_match_score(B, W2, cfg).cost;
  REQUIRE(std::isinf(C(1, 1)));
  REQUIRE(C(0, 0) < C(1, 0));
  Assigner as;
  const Assignment g = as.greedy(C, cfg.no_match_cost);
  CHECK(g.row_to_col == std::vector<int>{0, -1});
  const Assignment h = as.hungarian(C, cfg.no_match_cost);
  CHECK(h.row_to_col == std::vector<int>{1, 0});
  CHECK(h.total_cost < g.total_cost);

  // The same frame through the mapper: greedy creates a duplicate candidate, Hungarian does not.
  for (auto policy : {AssociationPolicy::kGreedy, AssociationPolicy::kHungarian}) {
    GlobalMapConfig mc;
    mc.association.policy = policy;
    mc.absorb_duplicates = false;
    mc.merge_duplicates = false;
    GlobalMapper m(mc);
    m.insert_wall(W1, 10, 0);
    m.insert_wall(W2, 10, 0);
    LocalFusionResult f;
    f.walls = {local_wall(0, 0.08, 4, 0.08), local_wall(0, -0.10, 4, -0.10)};
    const auto st = m.run(f, SE2d(), 1);
    CHECK(st.walls_created == (policy == AssociationPolicy::kGreedy ? 1 : 0));
    CHECK(st.walls_matched == (policy == AssociationPolicy::kGreedy ? 1 : 2));
  }
}

TEST_CASE("the angular depth buffer sees exactly what brute-force ray casting sees", "[map][visibility]") {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-10.0, 10.0), ur(0.1, 0.8);
  for (int trial = 0; trial < 40; ++trial) {
    VisibilityConfig vc;
    vc.bins = 360 + int(rng() % 400);
    vc.max_range_m = 12;
    vc.fov_rad = trial % 2 ? 2 * kPi<double> : deg2rad(200.0);
    std::vector<Segment2d> walls;
    std::vector<Circle2d> cols;
    for (int k = 0; k < 15; ++k) walls.emplace_back(u(rng), u(rng), u(rng), u(rng));
    for (int k = 0; k < 4; ++k) cols.push_back({Vec2d(u(rng), u(rng)), ur(rng)});
    const Vec2d s(0.3 * u(rng), 0.3 * u(rng));
    const double heading = 0.3 * u(rng);
    AngularDepthBuffer buf(vc);
    buf.reset(s, heading);
    for (const auto& w : walls) buf.add_segment(w);
    for (const auto& c : cols) buf.add_circle(c);
    for (const auto& w : walls)
      REQUIRE(buf.visible_length(w) == Approx(visible_length_bruteforce(w, walls, cols, s, heading, vc)).margin(1e-9));
  }
  // A wall hidden behind a nearer one has no visible length; unhidden it has about its length.
  VisibilityConfig vc;
  AngularDepthBuffer buf(vc);
  buf.reset(Vec2d(0, 0), 0.0);
  const Segment2d front(5, -3, 5, 3), back(8, -2, 8, 2);
  buf.add_segment(front);
  buf.add_segment(back);
  CHECK(buf.visible_length(back) == 0.0);
  CHECK(buf.visible_length(front) == Approx(6.0).epsilon(0.03));
  buf.reset(Vec2d(0, 0), 0.0);
  buf.add_segment(back);
  CHECK(buf.visible_length(back) == Approx(4.0).epsilon(0.03));
}

TEST_CASE("local walls are transformed into the map frame and re-polarised with rho >= 0", "[map][frames]") {
  GlobalMapConfig cfg;
  cfg.confirm_hits = 1;
  GlobalMapper m(cfg);
  // In the sensor frame the wall is x = 2 (ρ = 2, α = 0); the sensor sits at (5, 1) facing +y.
  LocalFusionResult f;
  f.walls = {local_wall(2, -1, 2, 1)};
  m.run(f, SE2d(5, 1, kPi<double> / 2), 0);
  const StructuralMap sm = m.tracked_map();
  REQUIRE(sm.walls.size() == 1);
  const MapWall& w = sm.walls[0];
  // In the map the wall is y = 3 from x = 4 to 6.
  CHECK(w.line.rho == Approx(3.0));
  CHECK(w.line.alpha == Approx(kPi<double> / 2));
  CHECK(w.line.rho >= 0.0);
  CHECK(std::min(w.segment.p1.x(), w.segment.p2.x()) == Approx(4.0));
  CHECK(std::max(w.segment.p1.x(), w.segment.p2.x()) == Approx(6.0));
  CHECK(w.segment.p1.y() == Approx(3.0));
  // A wall the pose moves onto the other side of the map origin flips its normal, keeping ρ ≥ 0.
  GlobalMapper m2(cfg);
  m2.run(f, SE2d(-7, 0, 0), 0);  // x = 2 in the sensor = x = −5 in the map
  const StructuralMap s2 = m2.tracked_map();
  REQUIRE(s2.walls.size() == 1);
  CHECK(s2.walls[0].line.rho == Approx(5.0));
  CHECK(std::abs(s2.walls[0].line.alpha) == Approx(kPi<double>));
}

TEST_CASE("a static noisy sequence converges and its variance falls", "[map][kalman]") {
  for (auto model : {WallFilterModel::kLine2, WallFilterModel::kJoint4}) {
    GlobalMapConfig cfg;
    cfg.wall_filter = model;
    cfg.process_noise_rho_m = 0;
    cfg.process_noise_alpha_rad = 0;
    cfg.process_noise_extent_m = 0;
    GlobalMapper m(cfg);
    mapsim::World world;
    world.walls = {{4, -3, 4, 3}};
    mapsim::SensorSpec spec;
    mapsim::Noise nz;
    std::mt19937 rng(11);
    std::vector<double> var_rho, var_alpha;
    for (int k = 0; k < 200; ++k) {
      m.run(mapsim::observe(world, SE2d(), spec, nz, rng), SE2d(), k);
      const StructuralMap sm = m.tracked_map(true);
      REQUIRE(sm.walls.size() == 1);
      var_rho.push_back(sm.walls[0].cov(0, 0));
      var_alpha.push_back(sm.walls[0].cov(1, 1));
    }
    for (std::size_t k = 1; k < var_rho.size(); ++k) {
      REQUIRE(var_rho[k] <= var_rho[k - 1] * (1 + 1e-9));
      REQUIRE(var_alpha[k] <= var_alpha[k - 1] * (1 + 1e-9));
    }
    CHECK(var_rho.back() < var_rho.front() / 50);
    CHECK(var_alpha.back() < var_alpha.front() / 50);
    const MapWall w = m.tracked_map().walls.at(0);
    CHECK(w.status == ElementStatus::kConfirmed);
    CHECK(w.hits == 200);
    CHECK(w.misses == 0);
    CHECK(w.line.rho == Approx(4.0).margin(0.01));
    CHECK(std::abs(w.line.alpha) < 0.003);
    CHECK(std::min(w.segment.p1.y(), w.segment.p2.y()) == Approx(-3.0).margin(0.1));
    CHECK(std::max(w.segment.p1.y(), w.segment.p2.y()) == Approx(3.0).margin(0.1));
  }
}

TEST_CASE("a wall seen only partly later does not shrink, and grows when more is seen", "[map][extent]") {
  for (auto model : {WallFilterModel::kLine2, WallFilterModel::kJoint4}) {
    GlobalMapConfig cfg;
    cfg.wall_filter = model;
    GlobalMapper m(cfg);
    LocalFusionResult full, part, longer;
    full.walls = {local_wall(3, -2, 3, 2)};
    part.walls = {local_wall(3, 0.5, 3, 2)};
    longer.walls = {local_wall(3, 0, 3, 5)};
    int k = 0;
    for (; k < 10; ++k) m.run(full, SE2d(), k);
    for (; k < 40; ++k) m.run(part, SE2d(), k);
    StructuralMap sm = m.tracked_map();
    REQUIRE(sm.walls.size() == 1);
    CHECK(sm.walls[0].length_m() == Approx(4.0).margin(0.02));
    for (; k < 45; ++k) m.run(longer, SE2d(), k);
    sm = m.tracked_map();
    REQUIRE(sm.walls.size() == 1);
    CHECK(std::min(sm.walls[0].segment.p1.y(), sm.walls[0].segment.p2.y()) == Approx(-2.0).margin(0.02));
    CHECK(std::max(sm.walls[0].segment.p1.y(), sm.walls[0].segment.p2.y()) == Approx(5.0).margin(0.05));
  }
}

TEST_CASE("extent support: an end moves out only where extent_support_hits measurements reach", "[map][extent]") {
  // Oracle, a brute-force replay of the rule: a wall first seen over y in
  // [-2, 2], then measured over [-2, t_i] with every t_i past the gate of the
  // end at that time (past or short of the pending ones); with support k the
  // top end is the k-th farthest of t_i and the pending ends still past the
  // gate, the k − 1 farthest of those more than the gate beyond it stay
  // pending; while fewer than k reach, the end stays.
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> top(2.0, 7.0);
  for (auto model : {WallFilterModel::kLine2, WallFilterModel::kJoint4})
    for (int k = 1; k <= 4; ++k)
      for (int trial = 0; trial < 25; ++trial) {
        GlobalMapConfig cfg;
        cfg.wall_filter = model;
        cfg.extent_support_hits = k;
        GlobalMapper m(cfg);
        LocalFusionResult full;
        full.walls = {local_wall(3, -2, 3, 2)};
        int f = 0;
        for (; f < 6; ++f) m.run(full, SE2d(), f);
        double end = 2.0;
        std::vector<double> pending;
        const int n = 1 + int(rng() % 6);
        for (int i = 0; i < n; ++i, ++f) {
          double t = top(rng);
          while (t - end <= cfg.extent_gate_m + 0.01) t += 0.5;  // past the gate: no Kalman refinement
          LocalFusionResult z;
          z.walls = {local_wall(3, -2, 3, t)};
          m.run(z, SE2d(), f);
          std::vector<double> here{t};
          for (double q : pending)
            if (q - end > cfg.extent_gate_m) here.push_back(q);
          std::sort(here.rbegin(), here.rend());
          pending.clear();
          if (int(here.size()) >= k) {
            end = here[std::size_t(k - 1)];
            for (int j = 0; j < k - 1; ++j)
              if (here[std::size_t(j)] - end > cfg.extent_gate_m) pending.push_back(here[std::size_t(j)]);
          } else {
            pending = here;
          }
          INFO("filter " << to_string(model) << ", k " << k << ", trial " << trial << ", measurement " << i
                         << " to " << t);
          const StructuralMap sm = m.tracked_map();
          REQUIRE(sm.walls.size() == 1);
          CHECK(std::max(sm.walls[0].segment.p1.y(), sm.walls[0].segment.p2.y()) == Approx(end).margin(0.01));
          CHECK(std::min(sm.walls[0].segment.p1.y(), sm.walls[0].segment.p2.y()) == Approx(-2.0).margin(0.01));
        }
      }
}

TEST_CASE("extent support: two measurements reaching 1 m further move the end there, one does not", "[map][extent]") {
  for (auto model : {WallFilterModel::kLine2, WallFilterModel::kJoint4}) {
    GlobalMapConfig cfg;
    cfg.wall_filter = model;
    cfg.extent_support_hits = 2;
    GlobalMapper m(cfg);
    LocalFusionResult full, longer;
    full.walls = {local_wall(3, -2, 3, 2)};
    longer.walls = {local_wall(3, -2, 3, 3)};
    int f = 0;
    for (; f < 6; ++f) m.run(full, SE2d(), f);
    m.run(longer, SE2d(), f++);
    auto top = [&] {
      const StructuralMap sm = m.tracked_map();
      REQUIRE(sm.walls.size() == 1);
      return std::max(sm.walls[0].segment.p1.y(), sm.walls[0].segment.p2.y());
    };
    INFO("filter " << to_string(model));
    CHECK(top() == Approx(2.0).margin(0.02));  // one measurement: pending
    for (int i = 0; i < 3; ++i) m.run(full, SE2d(), f++);  // partial views keep it pending
    CHECK(top() == Approx(2.0).margin(0.02));
    m.run(longer, SE2d(), f++);
    CHECK(top() == Approx(3.0).margin(0.02));  // the second reaches as far
    // The other end was never pending: it stayed.
    const StructuralMap sm = m.tracked_map();
    CHECK(std::min(sm.walls[0].segment.p1.y(), sm.walls[0].segment.p2.y()) == Approx(-2.0).margin(0.02));
  }
  GlobalMapConfig bad;
  bad.extent_support_hits = 0;
  CHECK_THROWS_WITH(GlobalMapper(bad), Catch::Contains("extent_support_hits"));
  bad.extent_support_hits = 5;
  CHECK_THROWS_WITH(GlobalMapper(bad), Catch::Contains("extent_support_hits"));
}

TEST_CASE("simulated walk: every real wall keeps one id from start to end and no id is reused", "[map][ids]") {
  // Pieces of one wall that are seen apart (through two doors, say) are two
  // walls until the gap between them is seen; they are then merged and the
  // id confirmed first survives. So the id a real wall shows when it first
  // appears in the output is the id it keeps to the end.
  for (auto model : {WallFilterModel::kLine2, WallFilterModel::kJoint4})
    for (auto policy : {AssociationPolicy::kHungarian, AssociationPolicy::kGreedy}) {
      GlobalMapConfig cfg;
      cfg.wall_filter = model;
      cfg.association.policy = policy;
      cfg.visibility.max_range_m = 15;
      GlobalMapper m(cfg);
      const mapsim::World world = mapsim::building();
      const auto poses = mapsim::building_walk();
      mapsim::SensorSpec spec;
      mapsim::Noise nz;
      nz.pose_xy = 0.01;
      nz.pose_yaw = 0.002;
      std::mt19937 rng(5);
      std::map<int, int> first_id;                // truth wall → first output id that matched it
      std::map<int, std::set<int>> truth_of_id;   // output id → truth walls ever matched
      std::set<int> gone, prev;                   // ids that left the output
      INFO("filter " << to_string(model) << ", policy " << to_string(policy));
      for (int k = 0; k < int(poses.size()); ++k) {
        m.run(mapsim::observe(world, poses[k], spec, nz, rng), mapsim::noisy_pose(poses[k], nz, rng), k);
        const StructuralMap sm = m.tracked_map();
        std::set<int> now;
        for (const auto& w : sm.walls) {
          INFO("frame " << k << ", id " << w.id);
          REQUIRE_FALSE(gone.count(w.id));  // never reused
          now.insert(w.id);
          for (int g = 0; g < int(world.walls.size()); ++g)
            if (mapsim::matches_truth(w.segment, world.walls[g])) {
              first_id.emplace(g, w.id);
              truth_of_id[w.id].insert(g);
            }
        }
        for (const auto& [g, id] : first_id) {
          INFO("frame " << k << ": truth wall " << g << " lost its id " << id);
          REQUIRE(now.count(id));
        }
        for (int id : prev)
          if (!now.count(id)) gone.insert(id);
        prev = now;
      }
      const StructuralMap final_map = test::output_map(m, test::without_rooms());
      for (int g = 0; g < int(world.walls.size()); ++g) {
        INFO("truth wall " << g);
        REQUIRE(first_id.count(g));
        int matching = 0;
        for (const auto& w : final_map.walls) matching += mapsim::matches_truth(w.segment, world.walls[g]);
        CHECK(matching == 1);
        const MapWall* w = final_map.find_wall(first_id[g]);
        REQUIRE(w != nullptr);
        CHECK(mapsim::matches_truth(w->segment, world.walls[g], deg2rad(1.0), 0.05, 0.9));
      }
      for (const auto& [id, gs] : truth_of_id) CHECK(gs.size() == 1);
      CHECK(final_map.walls.size() == world.walls.size());
      CHECK(final_map.columns.size() == world.columns.size());
      for (const auto& c : final_map.columns) {
        double best = 1e9;
        for (const auto& t : world.columns) best = std::min(best, (t.center_m - c.center_m).norm());
        CHECK(best < 0.05);
      }
    }
}

TEST_CASE("pedestrians walking through the scene leave no wall and no column", "[map][dynamic]") {
  GlobalMapConfig cfg;
  GlobalMapper m(cfg);
  mapsim::World room;
  room.walls = {{0, 0, 10, 0}, {10, 0, 10, 8}, {10, 8, 0, 8}, {0, 8, 0, 0}};
  mapsim::SensorSpec spec;
  mapsim::Noise nz;
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  struct Walker {
    Vec2d p, v;
    bool as_wall;
  };
  std::vector<Walker> walkers;
  for (int i = 0; i < 6; ++i) {
    const double speed = 0.06 + 0.1 * u(rng);  // 0.6–1.6 m/s at 10 Hz
    const double dir = 2 * kPi<double> * u(rng);
    walkers.push_back({Vec2d(2 + 6 * u(rng), 1.5 + 5 * u(rng)), speed * Vec2d(std::cos(dir), std::sin(dir)), i % 2 == 0});
  }
  const SE2d T(5, 4, 0.3);
  int confirmed_dynamic_frames = 0;
  for (int k = 0; k < 300; ++k) {
    mapsim::World world = room;
    for (auto& w : walkers) {
      w.p += w.v;
      if (w.p.x() < 1 || w.p.x() > 9) w.v.x() = -w.v.x();
      if (w.p.y() < 1 || w.p.y() > 7) w.v.y() = -w.v.y();
      if ((w.p - T.translation()).norm() < 1.0) w.p += 2 * w.v;  // do not walk into the sensor
      if (w.as_wall) {
        const Vec2d side = Vec2d(-w.v.y(), w.v.x()).normalized() * 0.3;  // a 0.6 m body, across the walk
        world.walls.emplace_back(w.p - side, w.p + side);
      } else {
        world.columns.push_back({w.p, 0.2});
      }
    }
    spec.min_piece_m = 0.3;
    auto local = mapsim::observe(world, T, spec, nz, rng);
    m.run(local, T, k);
    const StructuralMap sm = test::output_map(m, test::without_rooms());
    bool dynamic = !sm.columns.empty();
    for (const auto& w : sm.walls) {
      bool real = false;
      for (const auto& g : room.walls) real = real || mapsim::matches_truth(w.segment, g);
      dynamic = dynamic || !real;
    }
    confirmed_dynamic_frames += dynamic;
  }
  const StructuralMap sm = test::output_map(m, test::without_rooms());
  CHECK(sm.columns.empty());
  REQUIRE(sm.walls.size() == 4);
  for (const auto& w : sm.walls) {
    bool ok = false;
    for (const auto& g : room.walls) ok = ok || mapsim::matches_truth(w.segment, g);
    CHECK(ok);
  }
  // A slow walker can look static for a few frames; it must not stay.
  CHECK(confirmed_dynamic_frames <= 15);
}

TEST_CASE("an occluded wall is not pruned, a visible wall that is not detected is", "[map][occlusion]") {
  // B (y = 10) is first seen from y = 7; from y = 0 it is hidden behind A (y = 5).
  const Segment2d A(-3, 5, 9, 5), B(0, 10, 6, 10);
  mapsim::SensorSpec spec;
  mapsim::Noise nz;
  for (bool occluded : {true, false}) {
    GlobalMapConfig cfg;
    GlobalMapper m(cfg);
    std::mt19937 rng(2);
    mapsim::World world;
    world.walls = occluded ? std::vector<Segment2d>{A, B} : std::vector<Segment2d>{B};
    int k = 0;
    const SE2d near(3, 7, 0), far(3, 0, 0);
    for (; k < 3; ++k) m.run(mapsim::observe(world, near, spec, nz, rng), near, k);
    StructuralMap sm = test::output_map(m, test::without_rooms(), true);
    int id_b = 0;
    for (const auto& w : sm.walls)
      if (mapsim::matches_truth(w.segment, B)) id_b = w.id;
    REQUIRE(id_b != 0);
    // From far away: with A present, B is hidden; without A, B is in plain view but
    // the detector reports nothing of it (it is treated as not there).
    for (; k < 60; ++k) {
      auto local = mapsim::observe(world, far, spec, nz, rng);
      if (!occluded) local.walls.clear();
      m.run(local, far, k);
    }
    sm = test::output_map(m, test::without_rooms(), true);
    const MapWall* b = sm.find_wall(id_b);
    if (occluded) {
      REQUIRE(b != nullptr);
      CHECK(b->misses == 0);
      for (; k < 63; ++k) m.run(mapsim::observe(world, near, spec, nz, rng), near, k);
      const StructuralMap after = test::output_map(m, test::without_rooms());
      const MapWall* b2 = after.find_wall(id_b);
      REQUIRE(b2 != nullptr);
      CHECK(b2->status == ElementStatus::kConfirmed);
    } else {
      CHECK(b == nullptr);
    }
  }
}

TEST_CASE("a confirmed wall survives short contradictions and is removed after long ones", "[map][lifecycle]") {
  GlobalMapConfig cfg;
  cfg.confirmed_max_consecutive_misses = 20;
  GlobalMapper m(cfg);
  LocalFusionResult seen, empty;
  seen.walls = {local_wall(4, -2, 4, 2)};
  int k = 0;
  for (; k < 30; ++k) m.run(seen, SE2d(), k);  // 30 hits: the limit is confirmed_max_consecutive_misses
  REQUIRE(test::output_map(m, test::without_rooms()).walls.size() == 1);
  for (; k < 45; ++k) m.run(empty, SE2d(), k);  // 15 misses
  REQUIRE(test::output_map(m, test::without_rooms()).walls.size() == 1);
  CHECK(test::output_map(m, test::without_rooms()).walls[0].misses == 15);
  m.run(seen, SE2d(), k++);  // the streak resets
  for (int i = 0; i < 19; ++i) m.run(empty, SE2d(), k++);
  REQUIRE(test::output_map(m, test::without_rooms()).walls.size() == 1);
  m.run(empty, SE2d(), k++);
  CHECK(test::output_map(m, test::without_rooms()).walls.empty());
  CHECK(m.last_wall_id() == 1);
}

TEST_CASE("the spatial index and the depth buffer give the same map as brute force", "[map][index]") {
  GlobalMapConfig fast, slow;
  slow.use_spatial_index = false;
  slow.use_angular_buffer = false;
  GlobalMapper a(fast), b(slow);
  const mapsim::World world = mapsim::building();
  const auto poses = mapsim::building_walk(0.3);
  mapsim::SensorSpec spec;
  mapsim::Noise nz;
  std::mt19937 rng(9);
  for (int k = 0; k < int(poses.size()); ++k) {
    const auto local = mapsim::observe(world, poses[k], spec, nz, rng);
    const auto sa = a.run(local, poses[k], k);
    const auto sb = b.run(local, poses[k], k);
    REQUIRE(sa.walls_matched == sb.walls_matched);
    REQUIRE(sa.walls_missed == sb.walls_missed);
    REQUIRE(sa.association_pairs <= sb.association_pairs);
  }
  const StructuralMap ma = a.tracked_map(true), mb = b.tracked_map(true);
  REQUIRE(ma.walls.size() == mb.walls.size());
  for (std::size_t i = 0; i < ma.walls.size(); ++i) {
    CHECK(ma.walls[i].id == mb.walls[i].id);
    CHECK(ma.walls[i].line.rho == Approx(mb.walls[i].line.rho).margin(1e-12));
    CHECK(ma.walls[i].hits == mb.walls[i].hits);
    CHECK(ma.walls[i].misses == mb.walls[i].misses);
  }
}

TEST_CASE("global fusion rejects bad input and bad configs with named errors", "[map][errors]") {
  GlobalMapper m;
  LocalFusionResult f;
  f.walls = {local_wall(1, 0, 1, 2)};
  f.walls[0].line.rho = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_WITH(m.run(f, SE2d(), 0), bvt::Contains("local wall 0"));
  LocalFusionResult ok;
  m.run(ok, SE2d(), 5);
  CHECK_THROWS_WITH(m.run(ok, SE2d(), 4), bvt::Contains("frame_index"));
  LocalFusionResult badc;
  badc.columns = {LocalColumn{Vec2d(std::nan(""), 0), 0.2}};
  CHECK_THROWS_AS(m.run(badc, SE2d(), 6), Error);
  GlobalMapConfig c;
  c.confirm_hits = 0;
  CHECK_THROWS_WITH(GlobalMapper(c), bvt::Contains("confirm_hits"));
  c = GlobalMapConfig{};
  c.association.max_angle_rad = 3.0;
  CHECK_THROWS_WITH(GlobalMapper(c), bvt::Contains("max_angle_rad"));
  c = GlobalMapConfig{};
  c.visibility.bins = 2;
  CHECK_THROWS_WITH(GlobalMapper(c), bvt::Contains("bins"));
  // Empty input is a correct empty update.
  GlobalMapper e;
  const auto st = e.run(LocalFusionResult{});
  CHECK(st.walls_in == 0);
  CHECK(test::output_map(e).walls.empty());
}

TEST_CASE("a wall first seen as a tilted stub survives being seen along its whole length", "[map][dynamic]") {
  // csail regression: a 12 m corridor wall was first seen as a 0.5 m stub at
  // grazing incidence (its angle 3 deg off), then along 4 m windows as the
  // robot drove by. Measured against the stub's line, a window's midpoint 6 m
  // on is 6 tan 3° = 0.31 m off (over max_drift_m = 0.25), and the confirmed
  // wall was removed as a pedestrian.
  for (double tilt_deg : {-3.0, 3.0}) {
    GlobalMapConfig cfg;
    GlobalMapper m(cfg);
    const double tilt = deg2rad(tilt_deg);
    int k = 0;
    auto observe_map = [&](const Segment2d& g, const SE2d& T) {
      LocalFusionResult local;
      const Segment2d e = transform(T.inverse(), g);
      local.walls.push_back(local_wall(e.p1.x(), e.p1.y(), e.p2.x(), e.p2.y()));
      m.run(local, T, k++);
    };
    const SE2d T0(0.5, 1.5, 0.0);
    observe_map(Segment2d(0, 0, 0.5 * std::cos(tilt), 0.5 * std::sin(tilt)), T0);
    for (double x = 0.0; x + 4.0 <= 12.0; x += 0.5) observe_map(Segment2d(x, 0, x + 4.0, 0), SE2d(x + 2.0, 1.5, 0.0));
    const StructuralMap sm = test::output_map(m, test::without_rooms());
    REQUIRE(sm.walls.size() == 1);
    CHECK(sm.walls[0].segment.length() > 11.5);
    CHECK(mapsim::matches_truth(sm.walls[0].segment, Segment2d(0, 0, 12, 0)));
  }
}

TEST_CASE("drift: a walker seen along a wall's line is still removed", "[map][dynamic]") {
  // The overlap test must not miss a pedestrian: a 0.6 m body shuffling away at
  // 0.3 m/s (3 cm a frame at 10 Hz, slow enough to be associated every frame)
  // overlaps its first observation along the line. With the drift test off
  // (max_drift_m huge) the same track is confirmed and stays: the check below
  // is the drift test's doing.
  for (bool drift_test : {true, false}) {
    GlobalMapConfig cfg;
    cfg.min_confirm_length_m = 0.3;  // as configs/apartment.yaml: a 0.6 m body could be confirmed
    if (!drift_test) cfg.max_drift_m = 100.0;
    GlobalMapper m(cfg);
    const SE2d T(0, 0, 0);
    for (int k = 0; k < 20; ++k) {
      LocalFusionResult local;
      local.walls.push_back(local_wall(3.0 + 0.03 * k, -0.3, 3.0 + 0.03 * k, 0.3));  // walking away, body across
      m.run(local, T, k);
    }
    CHECK(test::output_map(m, test::without_rooms()).walls.empty() == drift_test);
  }
}

TEST_CASE("a wall seen from both sides is one centre line with its thickness; from one side, a face", "[map][thickness]") {
  GlobalMapConfig cfg;
  cfg.confirm_hits = 1;
  // Faces of a 0.25 m wall at y = 0 (seen from y = −2) and y = 0.25 (seen from y = 2.25), x in [0, 5].
  // In each sensor's frame (heading 0) the face it sees is 2 m away.
  LocalFusionResult from_below, from_above;
  from_below.walls = {local_wall(-2.5, 2, 2.5, 2)};
  from_above.walls = {local_wall(-2.5, -2, 2.5, -2)};
  const SE2d below(2.5, -2, 0), above(2.5, 2.25, 0);
  GlobalMapper m(cfg);
  for (int f = 0; f < 12; ++f) m.run(f % 2 ? from_above : from_below, f % 2 ? above : below, f);
  StructuralMap sm = m.tracked_map();
  REQUIRE(sm.walls.size() == 1);  // the faces are within the association gate: one track
  const MapWall& w = sm.walls[0];
  CHECK(w.thickness_m == Approx(0.25).margin(0.01));
  CHECK(w.segment.p1.y() == Approx(0.125).margin(0.01));
  CHECK(w.segment.p2.y() == Approx(0.125).margin(0.01));
  // Seen from one side only, the line is that face and the thickness unknown.
  GlobalMapper one(cfg);
  for (int f = 0; f < 6; ++f) one.run(from_below, below, f);
  sm = one.tracked_map();
  REQUIRE(sm.walls.size() == 1);
  CHECK(std::isnan(sm.walls[0].thickness_m));
  CHECK(sm.walls[0].segment.p1.y() == Approx(0.0).margin(1e-6));
  // A thin partition at y = 0 seen from both sides: thickness 0, the line stays on it.
  LocalFusionResult thin_above;
  thin_above.walls = {local_wall(-2.5, -2.25, 2.5, -2.25)};
  GlobalMapper thin(cfg);
  for (int f = 0; f < 12; ++f) thin.run(f % 2 ? thin_above : from_below, f % 2 ? above : below, f);
  sm = thin.tracked_map();
  REQUIRE(sm.walls.size() == 1);
  CHECK(sm.walls[0].thickness_m == Approx(0.0).margin(1e-6));
  CHECK(sm.walls[0].segment.p1.y() == Approx(0.0).margin(1e-6));
  // The same wall across the map origin (its normal flips as the track moves): the sides still hold.
  GlobalMapper origin(cfg);
  LocalFusionResult b2, a2;
  b2.walls = {local_wall(-2.5, 0.5, 2.5, 0.5)};    // sensor 0.5 m below the face y = 0
  a2.walls = {local_wall(-2.5, -0.75, 2.5, -0.75)};  // sensor 0.5 m above the face y = 0.25 (y = 1.0 - 0.75)
  for (int f = 0; f < 12; ++f) origin.run(f % 2 ? a2 : b2, f % 2 ? SE2d(0, 1.0, 0) : SE2d(0, -0.5, 0), f);
  sm = origin.tracked_map();
  REQUIRE(sm.walls.size() == 1);
  CHECK(sm.walls[0].thickness_m == Approx(0.25).margin(0.01));
  CHECK(sm.walls[0].segment.p1.y() == Approx(0.125).margin(0.01));
}

TEST_CASE("the tracker merges pieces of one wall across a gap up to merge_max_gap_m, never across a door", "[map][merge]") {
  // The one duplicate-merge step of the map (the output stages merge nothing).
  for (double gap : {0.05, 0.09, 0.3, 0.9}) {
    GlobalMapConfig mc;
    GlobalMapper m(mc);
    const int a = m.insert_wall(seg(0, 0, 4, 0), 10, 0);
    const int b = m.insert_wall(seg(4 + gap, 0.03, 8, 0.03), 10, 0);
    LocalFusionResult f;
    f.walls = {local_wall(0, 0, 4, 0)};  // touches piece a; the merge test runs on touched walls
    const auto st = m.run(f, SE2d(), 1);
    INFO("gap " << gap);
    const bool merged = gap <= mc.merge_max_gap_m;
    CHECK(st.walls_merged == (merged ? 1 : 0));
    const StructuralMap sm = m.tracked_map(true);
    REQUIRE(int(sm.walls.size()) == (merged ? 1 : 2));
    if (merged) {
      REQUIRE(m.last_merges().size() == 1);
      CHECK(m.last_merges()[0] == std::pair<int, int>(a, b));  // the older id survives
      CHECK(sm.walls[0].length_m() == Approx(8.0).margin(0.05));
    }
  }
}

TEST_CASE("a short wall (a door jamb) is kept for the room stage, left out of the output, and shown once long enough",
          "[map][lifecycle][short]") {
  GlobalMapConfig cfg;  // confirm_hits 5, min_confirm_length_m 0.8, min_short_length_m 0.3
  REQUIRE(cfg.min_short_length_m < cfg.min_confirm_length_m);
  LocalFusionResult jamb, stub, whole;
  jamb.walls = {local_wall(2, -0.25, 2, 0.25)};  // 0.5 m
  stub.walls = {local_wall(2, -0.12, 2, 0.12)};  // 0.24 m: under min_short_length_m
  whole.walls = {local_wall(2, -0.6, 2, 0.6)};   // 1.2 m, the same line
  GlobalMapper m(cfg);
  int k = 0, confirmed = 0;
  for (; k < 4; ++k) confirmed += m.run(jamb, SE2d(), k).walls_confirmed;
  CHECK(m.tracked_map().short_walls.empty());  // 4 hits: a candidate still
  for (; k < 8; ++k) confirmed += m.run(jamb, SE2d(), k).walls_confirmed;
  StructuralMap t = m.tracked_map();
  CHECK(t.walls.empty());
  REQUIRE(t.short_walls.size() == 1);
  const int id = t.short_walls[0].id;
  CHECK(t.short_walls[0].status == ElementStatus::kConfirmed);
  CHECK(t.short_walls[0].segment.length() == Approx(0.5).margin(0.02));
  CHECK(confirmed == 0);  // not counted as confirmed: it is not shown
  CHECK(test::output_map(m, test::without_rooms()).walls.empty());
  // Listed with the candidates (and then not handed over twice).
  t = m.tracked_map(true);
  REQUIRE(t.walls.size() == 1);
  CHECK(t.walls[0].status == ElementStatus::kCandidate);
  CHECK(t.short_walls.empty());
  // Seen whole, it is shown under its id, once.
  for (; k < 11; ++k) confirmed += m.run(whole, SE2d(), k).walls_confirmed;
  t = m.tracked_map();
  CHECK(t.short_walls.empty());
  REQUIRE(t.walls.size() == 1);
  CHECK(t.walls[0].id == id);
  CHECK(t.walls[0].segment.length() == Approx(1.2).margin(0.05));
  CHECK(confirmed == 1);
  // Under min_short_length_m nothing is kept; min_short_length_m >= min_confirm_length_m turns short walls off.
  GlobalMapper s(cfg);
  for (int f = 0; f < 10; ++f) s.run(stub, SE2d(), f);
  CHECK(s.tracked_map().short_walls.empty());
  cfg.min_short_length_m = cfg.min_confirm_length_m;
  GlobalMapper off(cfg);
  for (int f = 0; f < 10; ++f) off.run(jamb, SE2d(), f);
  CHECK(off.tracked_map().short_walls.empty());
  CHECK(off.tracked_map(true).walls.size() == 1);
  cfg.min_short_length_m = -0.1;
  CHECK_THROWS_WITH(GlobalMapper(cfg), Catch::Contains("min_short_length_m"));
}
