// Mirror phantoms behind glass: the reflection test (postprocess/reflection_filter.hpp) against a
// brute-force oracle, and its use in GlobalMapper::map().
#include "catch.hpp"
#include <random>
#include <set>

#include "bevstruct/io/map_json.hpp"
#include "bevstruct/map/global_map.hpp"
#include "output_map.hpp"

using namespace bevstruct;

namespace {
PolarSegmentd seg(double x1, double y1, double x2, double y2) {
  return PolarSegmentd::from_segment(Segment2d(x1, y1, x2, y2));
}

// The file comment's three conditions, by exhaustive search over every wall as G and as W.
std::set<int> brute_force_phantoms(const std::vector<PolarSegmentd>& walls, const std::vector<Vec2d>& obs,
                                   const ReflectionConfig& c) {
  std::set<int> out;
  const int n = int(walls.size());
  for (int p = 0; p < n; ++p) {
    if (!obs[p].allFinite()) continue;
    const Segment2d P = walls[p].to_segment();
    const Vec2d mp = P.midpoint();
    // The first wall along the sight line that P lies behind (condition 1).
    int g = -1;
    double u_first = std::numeric_limits<double>::infinity();
    for (int k = 0; k < n; ++k) {
      if (k == p) continue;
      const PolarSegmentd& G = walls[k];
      const double so = G.signed_distance(obs[p]), sp = G.signed_distance(mp);
      if (!(so * sp < 0) || std::abs(sp) <= c.distance_m) continue;
      const double u = so / (so - sp);
      const double t = G.project(obs[p] + u * (mp - obs[p]));
      if (t < G.d1 - c.glass_margin_m || t > G.d2 + c.glass_margin_m) continue;
      if (u < u_first) {
        u_first = u;
        g = k;
      }
    }
    if (g < 0) continue;
    const PolarSegmentd& G = walls[g];
    const double so = G.signed_distance(obs[p]);
    const Segment2d img(ReflectionFilter::mirror(G, P.p1), ReflectionFilter::mirror(G, P.p2));
    for (int w = 0; w < n; ++w) {
      if (w == p || w == g) continue;
      const Segment2d Ws = walls[w].to_segment();
      if (G.signed_distance(Ws.midpoint()) * so <= 0) continue;
      if (line_angle_diff(img, Ws) > c.angle_rad) continue;
      if (point_line_distance(img.midpoint(), walls[w]) > c.distance_m) continue;
      if (line_angle_diff(P, Ws) <= c.angle_rad && point_line_distance(mp, walls[w]) <= c.distance_m) continue;
      const double a = walls[w].project(img.p1), b = walls[w].project(img.p2);
      const double ov = std::min(std::max(a, b), walls[w].d2) - std::max(std::min(a, b), walls[w].d1);
      if (ov >= c.min_overlap * img.length()) {
        out.insert(p);
        break;
      }
    }
  }
  return out;
}
}  // namespace

TEST_CASE("a wall behind glass that mirrors a wall in front of it is a reflection", "[map][reflections]") {
  // Corridor along x: solid wall W at y = -1.5, glass G at y = 1, the phantom P of W at
  // y = 3.5 (its mirror image across y = 1), a real wall R at y = 6.7 behind the glass
  // (not at 6: from y = 5 the glass would then be R's exact mirror image in P).
  const std::vector<PolarSegmentd> walls = {seg(-6, -1.5, 6, -1.5), seg(-6, 1, 6, 1), seg(-6, 3.5, 6, 3.5),
                                            seg(-6, 6.7, 6, 6.7)};
  const std::vector<Vec2d> obs(4, Vec2d(0.5, 0.0));
  ReflectionFilter f;
  const auto r = f.run(walls, obs);
  REQUIRE(r.size() == 1);
  CHECK(r[0].phantom == 2);
  CHECK(r[0].glass == 1);
  CHECK(r[0].source == 0);

  SECTION("no glass between the sensor and it: kept") {
    // The same four lines seen from y = 5, between P and R: nothing is behind G from there.
    const std::vector<Vec2d> above(4, Vec2d(0.5, 5.0));
    CHECK(f.run(walls, above).empty());
  }
  SECTION("the mirror image misses the wall in front: kept") {
    auto w2 = walls;
    w2[2] = seg(-6, 3.5, 6, 3.5 + 12 * std::tan(deg2rad(10.0)));  // 10° off
    CHECK(f.run(w2, obs).empty());
    w2[2] = seg(-6, 3.9, 6, 3.9);  // 0.4 m off
    CHECK(f.run(w2, obs).empty());
    w2[2] = seg(10, 3.5, 20, 3.5);  // mirrors to x 10..20, beyond W and beyond the glass
    CHECK(f.run(w2, obs).empty());
  }
  SECTION("a wall perpendicular to the glass that runs on behind it: kept") {
    // x = 2 from y = -1 to 0.5 in front of the pane and from 2 to 5 behind it: the part behind
    // mirrors onto the line of the part in front, but it is the same wall.
    auto w2 = walls;
    w2.push_back(seg(2, -1, 2, 0.5));
    w2.push_back(seg(2, 2, 2, 5));
    std::vector<Vec2d> o2(w2.size(), Vec2d(0.5, 0.0));
    const auto r2 = f.run(w2, o2);
    REQUIRE(r2.size() == 1);
    CHECK(r2[0].phantom == 2);
  }
  SECTION("seen directly from its closest view: kept") {
    std::vector<Vec2d> second(4, Vec2d(0.5, 0.0));
    second[2] = Vec2d(0.5, 5.0);  // between P and R: P in plain view
    CHECK(f.run(walls, obs, second).empty());
    second[2] = Vec2d(3.0, -0.5);  // behind the glass from here too
    CHECK(f.run(walls, obs, second).size() == 1);
  }
  SECTION("the sight line passes beside the glass pane: kept") {
    auto w2 = walls;
    w2[1] = seg(4, 1, 6, 1);  // a short pane far to the side
    CHECK(f.run(w2, obs).empty());
  }
  SECTION("unknown observer, or disabled: kept") {
    std::vector<Vec2d> unk = obs;
    unk[2] = Vec2d::Constant(std::numeric_limits<double>::quiet_NaN());
    CHECK(f.run(walls, unk).empty());
    ReflectionConfig off;
    off.enabled = false;
    CHECK(ReflectionFilter(off).run(walls, obs).empty());
  }
  SECTION("vertical glass and a line through the origin") {
    // Vertical walls: W on x = 0 (a line through the origin, ρ = 0), glass on x = −1, phantom on x = −2.
    const std::vector<PolarSegmentd> v = {seg(0, -6, 0, 6), seg(-1, -6, -1, 6), seg(-2, -6, -2, 6)};
    const std::vector<Vec2d> o(3, Vec2d(-0.5, 0.3));
    const auto rv = f.run(v, o);
    REQUIRE(rv.size() == 1);
    CHECK(rv[0].phantom == 2);
    CHECK(rv[0].source == 0);
  }
}

TEST_CASE("the indexed reflection test equals the brute-force oracle on random scenes", "[map][reflections][property]") {
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> U(-10, 10), A(-kPi<double>, kPi<double>), L(0.5, 6), N(-0.1, 0.1);
  ReflectionConfig cfg;
  ReflectionFilter f(cfg);
  int positives = 0;
  for (int trial = 0; trial < 300; ++trial) {
    std::vector<PolarSegmentd> walls;
    std::vector<Vec2d> obs;
    const int n_random = 2 + int(rng() % 12);
    for (int i = 0; i < n_random; ++i) {
      const Vec2d c(U(rng), U(rng));
      const double a = A(rng), l = L(rng);
      const Vec2d d(std::cos(a), std::sin(a));
      walls.push_back(PolarSegmentd::from_segment(Segment2d(c - 0.5 * l * d, c + 0.5 * l * d)));
      obs.push_back(Vec2d(U(rng), U(rng)));
    }
    // A planted glass / wall / noisy mirror image triple, seen from the wall's side.
    const double a = A(rng);
    const Vec2d n(std::cos(a), std::sin(a)), t(-n.y(), n.x()), c(U(rng), U(rng));
    const double depth = 0.5 + L(rng) * 0.5;
    const PolarSegmentd G = PolarSegmentd::from_segment(Segment2d(c - 6 * t, c + 6 * t));
    const Segment2d W(c - depth * n - 3 * t, c - depth * n + 3 * t);
    const Segment2d P(ReflectionFilter::mirror(G, W.p1) + Vec2d(N(rng), N(rng)),
                      ReflectionFilter::mirror(G, W.p2) + Vec2d(N(rng), N(rng)));
    walls.push_back(G);
    obs.push_back(c - 0.3 * depth * n);
    walls.push_back(PolarSegmentd::from_segment(W));
    obs.push_back(c - 0.3 * depth * n);
    walls.push_back(PolarSegmentd::from_segment(P));
    obs.push_back(c - 0.3 * depth * n + Vec2d(N(rng), N(rng)));
    std::set<int> got;
    for (const auto& r : f.run(walls, obs)) {
      CHECK(got.insert(r.phantom).second);  // each phantom once
      CHECK(r.glass != r.phantom);
      CHECK(r.source != r.phantom);
      CHECK(r.source != r.glass);
    }
    const std::set<int> want = brute_force_phantoms(walls, obs, cfg);
    CHECK(got == want);
    positives += int(want.size());
  }
  CHECK(positives >= 250);  // the planted phantom is found in most trials, so the comparison is not vacuous
}

TEST_CASE("global fusion withholds mirror phantoms from the map and lists their ids", "[map][reflections]") {
  // The corridor of the first test, driven along x; every frame sees W, G, P and R.
  auto frame = [](double xs) {
    LocalFusionResult r;
    for (double y : {-1.5, 1.0, 3.5, 6.7}) {
      LocalWall w;
      w.line = seg(-6 - xs, y, 6 - xs, y);
      r.walls.push_back(w);
    }
    return r;
  };
  for (int variant : {0, 1, 2}) {  // reflections on; off; off with hidden-stretch trimming on
    const bool enabled = variant == 0;
    PostProcessConfig cfg;
    cfg.reflections.enabled = enabled;
    cfg.hidden.enabled = variant != 1;  // on by default; variant 1 keeps every wall
    cfg.manhattan.enabled = false;
    GlobalMapper m;
    for (int k = 0; k < 10; ++k) {
      const double xs = -2.0 + 0.4 * k;
      m.run(frame(xs), SE2d(xs, 0.0, 0.0), k);
    }
    const StructuralMap sm = test::output_map(m, cfg);
    std::set<double> ys;
    for (const auto& w : sm.walls) {
      ys.insert(std::round(w.segment.midpoint().y() * 10) / 10);
      CHECK(w.observer_m.allFinite());
      CHECK(w.observer_m.y() == Approx(0.0).margin(1e-9));
      CHECK(w.observer_m.x() == Approx(-0.2).margin(1e-9));  // mean of the 10 sensor positions
      CHECK(w.nearest_observer_m.allFinite());
    }
    if (enabled) {
      CHECK(ys == std::set<double>{-1.5, 1.0, 6.7});
      REQUIRE(sm.reflection_ids.size() == 1);
      CHECK(sm.find_wall(sm.reflection_ids[0]) == nullptr);
      // map.json carries the withheld ids and reads them back.
      const StructuralMap back = map_from_json_string(map_to_json_string(sm));
      CHECK(back.reflection_ids == sm.reflection_ids);
    } else if (variant == 1) {
      CHECK(ys == std::set<double>{-1.5, 1.0, 3.5, 6.7});
      CHECK(sm.reflection_ids.empty());
    } else {
      // With the phantom at 3.5 kept, the wall at 6.7 is seen only through two mapped walls
      // (1.0 and 3.5) from every place: the hidden-stretch step withholds it. With the
      // reflection test on (variant 0) 3.5 goes first and 6.7 is seen through one.
      CHECK(ys == std::set<double>{-1.5, 1.0, 3.5});
      CHECK(sm.reflection_ids.size() == 1);
    }
  }
}

TEST_CASE("reflection config errors name the field", "[map][reflections][errors]") {
  ReflectionConfig c;
  c.angle_rad = 0;
  CHECK_THROWS_WITH(c.validate(), bvt::Contains("angle_rad"));
  c = {};
  c.distance_m = -1;
  CHECK_THROWS_WITH(c.validate(), bvt::Contains("distance_m"));
  c = {};
  c.min_overlap = 1.5;
  CHECK_THROWS_WITH(c.validate(), bvt::Contains("min_overlap"));
  c = {};
  c.glass_margin_m = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_WITH(c.validate(), bvt::Contains("glass_margin_m"));
  PostProcessConfig g;
  g.reflections.index_cell_m = 0;
  CHECK_THROWS_WITH(g.validate(), bvt::Contains("index_cell_m"));
  CHECK_THROWS_WITH(PostProcessor(g), bvt::Contains("index_cell_m"));
  ReflectionFilter f;
  CHECK_THROWS_WITH(f.run({seg(0, 0, 1, 0)}, {}), bvt::Contains("observers"));
  CHECK(f.run({}, {}).empty());
}
