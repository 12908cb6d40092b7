// Support trimming of the output map (SupportTrimmer): a wall's ends move back
// to where occupied cells of the free-space grid lie beside it; the sample test
// against a brute force over every occupied cell of the raster; a wall with no
// return beside it, or trimmed too short, is withheld; thick walls are
// supported on their faces; off, or without free space, nothing changes;
// map.json keeps the withheld ids; config errors.
#include "catch.hpp"
#include <cmath>
#include <random>
#include <vector>

#include "bevstruct/io/map_json.hpp"
#include "bevstruct/postprocess/postprocess.hpp"

using namespace bevstruct;

namespace support_trim_test {

// A frame from the sensor at `s` (map frame, yaw 0) whose returns are `hits` (map frame).
void st_integrate(FreeSpaceGrid& g, const Vec2d& s, const std::vector<Vec2d>& hits) {
  std::vector<Vec2f> pts;
  for (const Vec2d& h : hits) pts.emplace_back(float(h.x() - s.x()), float(h.y() - s.y()));
  g.integrate(pts, SE2d(s.x(), s.y(), 0));
}

// Returns every 2 cm along (x0, y) → (x1, y).
std::vector<Vec2d> st_line(double x0, double x1, double y) {
  std::vector<Vec2d> out;
  for (double x = x0; x <= x1 + 1e-9; x += 0.02) out.emplace_back(x, y);
  return out;
}

MapWall st_wall(int id, const Segment2d& s, double thickness = std::numeric_limits<double>::quiet_NaN()) {
  MapWall w;
  w.id = id;
  w.status = ElementStatus::kConfirmed;
  w.line = PolarSegmentd::from_segment(s);
  w.segment = w.line.to_segment();
  w.thickness_m = thickness;
  return w;
}

SupportTrimConfig st_on() {
  SupportTrimConfig c;
  c.enabled = true;
  return c;
}

double st_min_x(const MapWall& w) { return std::min(w.segment.p1.x(), w.segment.p2.x()); }
double st_max_x(const MapWall& w) { return std::max(w.segment.p1.x(), w.segment.p2.x()); }

}  // namespace support_trim_test

using namespace support_trim_test;

TEST_CASE("support trim: a wall's overshooting ends move back to the returns beside it", "[postprocess][support]") {
  FreeSpaceGrid g;
  st_integrate(g, Vec2d(1.5, 1.0), st_line(0.0, 3.0, 0.0));  // returns on y = 0, x 0 … 3
  StructuralMap m;
  m.walls = {st_wall(1, Segment2d(-0.8, 0.0, 4.0, 0.0)),    // 0.8 m past one end, 1 m past the other
             st_wall(2, Segment2d(0.5, 0.03, 2.5, 0.03)),   // inside the returns, 3 cm off: untouched
             st_wall(3, Segment2d(0.0, 2.0, 3.0, 2.0)),     // nothing beside it: withheld
             st_wall(4, Segment2d(2.8, 0.0, 3.9, 0.0))};    // 0.35 m of it supported: kept at 0.3 m
  MapEvidence ev;
  ev.free_space = &g;
  const StructuralMap out = SupportTrimmer(st_on()).run(m, ev);
  REQUIRE(out.walls.size() == 3);
  const MapWall* w1 = out.find_wall(1);
  REQUIRE(w1 != nullptr);
  // The first supported sample lies within along_m (0.15 m) of the last return.
  CHECK(st_min_x(*w1) == Approx(-0.1).margin(0.07));
  CHECK(st_max_x(*w1) == Approx(3.1).margin(0.07));
  CHECK(w1->segment.p1.y() == Approx(0.0).margin(1e-9));
  const MapWall* w2 = out.find_wall(2);
  REQUIRE(w2 != nullptr);
  CHECK(st_min_x(*w2) == Approx(0.5).margin(1e-9));
  CHECK(st_max_x(*w2) == Approx(2.5).margin(1e-9));
  CHECK(out.unsupported_ids == std::vector<int>{3});
  const MapWall* w4 = out.find_wall(4);
  REQUIRE(w4 != nullptr);
  CHECK(st_max_x(*w4) - st_min_x(*w4) >= 0.3);

  // A longer minimum withholds wall 4 too.
  SupportTrimConfig c = st_on();
  c.min_length_m = 0.5;
  CHECK(SupportTrimmer(c).run(m, ev).unsupported_ids == std::vector<int>{3, 4});

  // Off, without free space, or with an empty grid: nothing changes.
  SupportTrimConfig off;
  off.enabled = false;
  CHECK(SupportTrimmer(off).run(m, ev).walls.size() == 4);
  CHECK(SupportTrimmer().run(m, ev).unsupported_ids == std::vector<int>{3});  // on by default
  CHECK(SupportTrimmer(st_on()).run(m, MapEvidence{}).walls.size() == 4);
  FreeSpaceGrid empty;
  ev.free_space = &empty;
  CHECK(SupportTrimmer(st_on()).run(m, ev).walls.size() == 4);

  // Through the composed stages, and map.json keeps the ids.
  ev.free_space = &g;
  PostProcessConfig pc;
  pc.rooms.enabled = false;
  pc.manhattan.enabled = false;
  const StructuralMap post = PostProcessor(pc).run(m, ev);
  pc.support.enabled = false;
  CHECK(PostProcessor(pc).run(m, ev).unsupported_ids.empty());
  CHECK(post.unsupported_ids == std::vector<int>{3});
  const StructuralMap back = map_from_json(map_to_json(post));
  CHECK(back.unsupported_ids == std::vector<int>{3});
}

TEST_CASE("support trim: min_supported_share withholds a wall with returns only at its ends", "[postprocess][support]") {
  FreeSpaceGrid g;
  std::vector<Vec2d> hits = st_line(0.0, 0.5, 0.0), far = st_line(2.5, 3.0, 0.0);
  hits.insert(hits.end(), far.begin(), far.end());
  st_integrate(g, Vec2d(1.5, 1.0), hits);
  StructuralMap m;
  m.walls = {st_wall(1, Segment2d(0.0, 0.0, 3.0, 0.0)), st_wall(2, Segment2d(0.0, 0.02, 0.5, 0.02))};
  MapEvidence ev;
  ev.free_space = &g;
  // Samples every 5 cm over 3 m: those within 0.15 m of a return (x <= 0.65 or x >= 2.35) are
  // supported, 28 of 61; wall 2 is supported all along.
  SupportTrimConfig c = st_on();
  CHECK(SupportTrimmer(c).run(m, ev).walls.size() == 2);  // off by default
  c.min_supported_share = 0.4;
  CHECK(SupportTrimmer(c).run(m, ev).walls.size() == 2);
  c.min_supported_share = 0.5;
  const StructuralMap out = SupportTrimmer(c).run(m, ev);
  REQUIRE(out.walls.size() == 1);
  CHECK(out.walls[0].id == 2);
  CHECK(out.unsupported_ids == std::vector<int>{1});
  c.min_supported_share = 1.5;
  CHECK_THROWS_WITH(SupportTrimmer(c), Catch::Contains("min_supported_share"));
}

TEST_CASE("support trim: a thick wall is supported on its faces, not only on its centre line",
          "[postprocess][support]") {
  FreeSpaceGrid g;
  st_integrate(g, Vec2d(1.5, 1.0), st_line(0.0, 3.0, 0.12));    // the north face
  st_integrate(g, Vec2d(1.5, -1.0), st_line(0.0, 3.0, -0.12));  // the south face
  StructuralMap m;
  m.walls = {st_wall(1, Segment2d(-0.5, 0.0, 3.5, 0.0), 0.24), st_wall(2, Segment2d(-0.5, 0.0, 3.5, 0.0))};
  MapEvidence ev;
  ev.free_space = &g;
  const StructuralMap out = SupportTrimmer(st_on()).run(m, ev);
  REQUIRE(out.walls.size() == 1);  // the same line without a thickness: 12 cm from every return
  CHECK(out.walls[0].id == 1);
  CHECK(st_min_x(out.walls[0]) == Approx(-0.1).margin(0.07));
  CHECK(st_max_x(out.walls[0]) == Approx(3.1).margin(0.07));
  CHECK(out.unsupported_ids == std::vector<int>{2});
}

TEST_CASE("support trim: the sample test and the trimmed ends agree with a brute force over every occupied cell",
          "[postprocess][support]") {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> U(-3.0, 3.0), A(0.0, 2 * kPi<double>), T(0.0, 0.3);
  for (int trial = 0; trial < 6; ++trial) {
    // Without clearing, the hit cells are the occupied cells of the raster.
    FreeSpaceConfig fc;
    fc.clear_occupied = false;
    FreeSpaceGrid g(fc);
    // Scattered returns from three places (their nearest per bearing bin become occupied cells).
    for (int f = 0; f < 3; ++f) {
      std::vector<Vec2d> hits;
      for (int k = 0; k < 200; ++k) hits.emplace_back(U(rng), U(rng));
      st_integrate(g, Vec2d(U(rng) * 0.3, U(rng) * 0.3), hits);
    }
    const FreeRaster r = g.raster(1);
    std::vector<Vec2d> occ;
    for (int v = 0; v < r.occupied.rows; ++v)
      for (int u = 0; u < r.occupied.cols; ++u)
        if (r.occupied.at<std::uint8_t>(v, u)) occ.push_back(r.origin_m + Vec2d((u + 0.5) * r.cell_m, (v + 0.5) * r.cell_m));
    REQUIRE(!occ.empty());
    SupportTrimConfig c = st_on();
    c.tol_m = 0.05 + 0.02 * trial;
    c.along_m = 0.05 * trial;
    SupportTrimmer trim(c);
    auto brute = [&](const Vec2d& p, const Vec2d& u, double half_t) {
      const Vec2d n(-u.y(), u.x());
      for (const Vec2d& q : occ) {
        const Vec2d d = q - p;
        const double off = std::abs(d.dot(n));
        if (std::abs(d.dot(u)) <= c.along_m && (off <= c.tol_m || std::abs(off - half_t) <= c.tol_m)) return true;
      }
      return false;
    };
    for (int k = 0; k < 300; ++k) {
      const double a = A(rng), half_t = trial % 2 ? T(rng) : 0.0;
      const Vec2d p(U(rng), U(rng)), u(std::cos(a), std::sin(a));
      INFO("trial " << trial << " sample " << k);
      CHECK(trim.supported(g, p, u, half_t) == brute(p, u, half_t));
    }
    // The trimmed ends: the first supported sample from each end, by brute force.
    StructuralMap m;
    for (int k = 0; k < 20; ++k) {
      const double a = A(rng);
      const Vec2d p(U(rng), U(rng));
      m.walls.push_back(st_wall(k + 1, Segment2d(p, p + 2.5 * Vec2d(std::cos(a), std::sin(a)))));
    }
    MapEvidence ev;
    ev.free_space = &g;
    const StructuralMap out = trim.run(m, ev);
    for (const MapWall& w : m.walls) {
      const double len = w.segment.length();
      const Vec2d a = w.segment.p1, u = (w.segment.p2 - w.segment.p1) / len;
      const int n = int(std::floor(len / c.step_m));
      double lo = -1, hi = -1;
      for (int s = 0; s <= n && lo < 0; ++s)
        if (brute(a + u * std::min(len, s * c.step_m), u, 0.0)) lo = std::min(len, s * c.step_m);
      for (int s = 0; s <= n && lo >= 0 && hi < 0; ++s) {
        const double t = std::max(lo, len - s * c.step_m);
        if (brute(a + u * t, u, 0.0) || t <= lo) hi = t;
      }
      const MapWall* o = out.find_wall(w.id);
      INFO("trial " << trial << " wall " << w.id);
      if (lo < 0 || hi - lo < c.min_length_m) {
        CHECK(o == nullptr);
        continue;
      }
      REQUIRE(o != nullptr);
      const double d1 = (o->segment.p1 - a).dot(u), d2 = (o->segment.p2 - a).dot(u);
      CHECK(std::min(d1, d2) == Approx(lo).margin(1e-6));
      CHECK(std::max(d1, d2) == Approx(hi).margin(1e-6));
    }
  }
}

TEST_CASE("support trim: degenerate walls and bad parameters", "[postprocess][support]") {
  FreeSpaceGrid g;
  st_integrate(g, Vec2d(0, 1), st_line(-1, 1, 0));
  StructuralMap m;
  MapWall dot;  // zero length: kept as it is
  dot.id = 1;
  dot.segment = Segment2d(Vec2d(0.2, 0), Vec2d(0.2, 0));
  m.walls = {dot};
  MapEvidence ev;
  ev.free_space = &g;
  CHECK(SupportTrimmer(st_on()).run(m, ev).walls.size() == 1);
  CHECK(SupportTrimmer(st_on()).run(StructuralMap{}, ev).walls.empty());
  // A vertical wall through the origin, the returns on it.
  FreeSpaceGrid v;
  std::vector<Vec2d> hits;
  for (double y = -1; y <= 1; y += 0.02) hits.emplace_back(0.0, y);
  st_integrate(v, Vec2d(1, 0), hits);
  m.walls = {st_wall(2, Segment2d(0, -2, 0, 2))};
  ev.free_space = &v;
  const StructuralMap out = SupportTrimmer(st_on()).run(m, ev);
  REQUIRE(out.walls.size() == 1);
  CHECK(std::min(out.walls[0].segment.p1.y(), out.walls[0].segment.p2.y()) == Approx(-1.1).margin(0.07));
  CHECK(std::max(out.walls[0].segment.p1.y(), out.walls[0].segment.p2.y()) == Approx(1.1).margin(0.07));
  SupportTrimConfig c = st_on();
  c.tol_m = 0;
  CHECK_THROWS_WITH(SupportTrimmer(c), Catch::Contains("tol_m"));
  c = st_on();
  c.along_m = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_WITH(SupportTrimmer(c), Catch::Contains("along_m"));
  c = st_on();
  c.step_m = 0;
  CHECK_THROWS_WITH(SupportTrimmer(c), Catch::Contains("step_m"));
  c = st_on();
  c.min_length_m = -1;
  CHECK_THROWS_WITH(SupportTrimmer(c), Catch::Contains("min_length_m"));
  PostProcessConfig pc;
  pc.support.tol_m = 5;
  CHECK_THROWS_WITH(PostProcessor(pc), Catch::Contains("SupportTrimConfig.tol_m"));
}

TEST_CASE("support trim: a wall's cells that a later frame saw free still support it", "[postprocess][support][free_space]") {
  FreeSpaceGrid g;  // clear_occupied (the default)
  st_integrate(g, Vec2d(1.5, 1.0), st_line(0.0, 3.0, 0.0));
  // A later frame, its returns 12 cm farther: its free polygon covers the first frame's wall cells.
  st_integrate(g, Vec2d(1.5, 1.0), st_line(0.0, 3.0, -0.12));
  const Vec2d on_wall(1.5, 0.01);
  CHECK_FALSE(g.occupied(on_wall));
  CHECK(g.seen_free(on_wall));
  CHECK(g.hit(on_wall));
  CHECK_FALSE(g.hit(Vec2d(1.5, 0.5)));
  const FreeRaster r = g.raster(1);
  const int u = int(std::floor((on_wall.x() - r.origin_m.x()) / r.cell_m)), v = int(std::floor((on_wall.y() - r.origin_m.y()) / r.cell_m));
  CHECK(r.occupied.at<std::uint8_t>(v, u) == 0);  // the raster is what is occupied now
  CHECK(g.raster(2).occupied.at<std::uint8_t>(v / 2, u / 2) == 0);
  StructuralMap m;
  m.walls = {st_wall(1, Segment2d(-0.5, 0.0, 3.5, 0.0))};
  MapEvidence ev;
  ev.free_space = &g;
  const StructuralMap out = SupportTrimmer(st_on()).run(m, ev);
  REQUIRE(out.walls.size() == 1);
  CHECK(st_max_x(out.walls[0]) == Approx(3.1).margin(0.07));
}
