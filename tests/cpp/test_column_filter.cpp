// The column filter (ColumnFilter): a column on a mapped wall is withheld; a
// column where a person stood still, whose core later frames saw free, is
// withheld; a real column, never seen into, is kept; the grid's point query against its dense raster; no
// free space or off = untouched; a map.json round trip; config
// errors.
#include "catch.hpp"
#include <cmath>
#include <limits>
#include <vector>

#include "bevstruct/io/map_json.hpp"
#include "bevstruct/postprocess/postprocess.hpp"

using namespace bevstruct;

namespace {

// One 2D scan from the sensor at `s` (map frame, yaw 0): per bearing the
// nearest hit of the circles `obj` (centre, radius) and of a circle of
// radius `room` around the origin (the walls), in the sensor frame.
std::vector<Vec2f> scan(const Vec2d& s, const std::vector<std::pair<Vec2d, double>>& obj, double room = 6.0,
                        int beams = 1440) {
  std::vector<Vec2f> pts;
  for (int b = 0; b < beams; ++b) {
    const double a = -kPi<double> + (b + 0.5) * 2 * kPi<double> / beams;
    const Vec2d d(std::cos(a), std::sin(a));
    // The room circle: |s + t d| = room, the positive root.
    const double sd = s.dot(d), disc = sd * sd - (s.squaredNorm() - room * room);
    double best = -sd + std::sqrt(std::max(0.0, disc));
    for (const auto& [c, r] : obj) {
      const Vec2d o = s - c;
      const double od = o.dot(d), q = od * od - (o.squaredNorm() - r * r);
      if (q < 0) continue;
      const double t = -od - std::sqrt(q);
      if (t > 0 && t < best) best = t;
    }
    pts.emplace_back(float(best * d.x()), float(best * d.y()));
  }
  return pts;
}

MapColumn column(int id, double x, double y, double r) {
  MapColumn c;
  c.id = id;
  c.status = ElementStatus::kConfirmed;
  c.center_m = Vec2d(x, y);
  c.radius_m = r;
  return c;
}

}  // namespace

TEST_CASE("column filter: a person who stood still and walked on is no column; a real column is",
          "[postprocess][free_space][columns]") {
  const Vec2d person(2.0, 0.0), pillar(0.0, 3.0);
  FreeSpaceGrid free;
  // The person stands for three frames, seen from two places, then walks off; the pillar stays.
  for (const Vec2d& s : {Vec2d(0, 0), Vec2d(-1, -1), Vec2d(0, 0)})
    free.integrate(scan(s, {{person, 0.2}, {pillar, 0.25}}), SE2d(s.x(), s.y(), 0));
  StructuralMap m;
  m.columns = {column(1, person.x(), person.y(), 0.2), column(2, pillar.x(), pillar.y(), 0.25)};
  MapEvidence ev;
  ev.free_space = &free;
  ColumnFilter filter;
  // While the person stood there, neither core was seen free.
  CHECK(filter.free_fraction(m.columns[0], free) == 0.0);
  CHECK(filter.run(m, ev).columns.size() == 2);
  for (const Vec2d& s : {Vec2d(0, 0), Vec2d(1, -1.5)}) free.integrate(scan(s, {{pillar, 0.25}}), SE2d(s.x(), s.y(), 0));
  CHECK(filter.free_fraction(m.columns[0], free) == 1.0);
  CHECK(filter.free_fraction(m.columns[1], free) == 0.0);
  const StructuralMap out = filter.run(m, ev);
  REQUIRE(out.columns.size() == 1);
  CHECK(out.columns[0].id == 2);
  CHECK(out.seen_through_ids == std::vector<int>{1});

  // The same through the composed stages; off, or without free space, nothing is withheld.
  PostProcessConfig pc;
  pc.rooms.enabled = false;
  CHECK(PostProcessor(pc).run(m, ev).seen_through_ids == std::vector<int>{1});
  pc.columns.enabled = false;
  CHECK(PostProcessor(pc).run(m, ev).columns.size() == 2);
  CHECK(filter.run(m, MapEvidence{}).columns.size() == 2);
  FreeSpaceGrid empty;
  ev.free_space = &empty;
  CHECK(filter.run(m, ev).columns.size() == 2);

  // A person half gone: a core seen free in part stays below a higher bar.
  ColumnFilterConfig strict;
  strict.min_free_fraction = 1.0;
  CHECK(ColumnFilter(strict).free_fraction(m.columns[0], free) == 1.0);
}

TEST_CASE("free space: seen_free agrees with the raster of its tiles, cell by cell",
          "[free_space][columns]") {
  // The point query (one hash lookup) against the dense raster of every tile, free and not
  // occupied, over every third cell of four frames with objects that come and go.
  const std::vector<Vec2d> places = {Vec2d(0, 0), Vec2d(1.5, 0.5), Vec2d(-2, 1), Vec2d(0.5, -2)};
  const std::vector<std::vector<std::pair<Vec2d, double>>> objects = {
      {{Vec2d(2, 0), 0.3}}, {{Vec2d(0, 2.5), 0.4}}, {{Vec2d(2, 0), 0.3}, {Vec2d(-1, -2), 0.2}}, {}};
  FreeSpaceGrid grid;
  for (std::size_t f = 0; f < places.size(); ++f)
    grid.integrate(scan(places[f], objects[f]), SE2d(places[f].x(), places[f].y(), 0));
  const FreeRaster r = grid.raster();
  REQUIRE(!r.free.empty());
  int agree = 0, n = 0, free_cells = 0;
  for (int v = 0; v < r.free.rows; v += 3)
    for (int u = 0; u < r.free.cols; u += 3) {
      const Vec2d c = r.origin_m + Vec2d((u + 0.5) * r.cell_m, (v + 0.5) * r.cell_m);
      const bool expect = r.free.at<std::uint8_t>(v, u) != 0 && r.occupied.at<std::uint8_t>(v, u) == 0;
      agree += grid.seen_free(c) == expect;
      free_cells += expect;
      ++n;
    }
  CHECK(agree == n);
  CHECK(free_cells > n / 4);
  CHECK_FALSE(grid.seen_free(Vec2d(1e9, 0)));
  CHECK_FALSE(grid.seen_free(Vec2d(std::numeric_limits<double>::quiet_NaN(), 0)));
  CHECK_FALSE(FreeSpaceGrid().seen_free(Vec2d(0, 0)));
}

TEST_CASE("column filter: a real column whose returns one far frame dropped is kept while its face holds a return",
          "[postprocess][free_space][columns]") {
  // From 20 m the 0.6 m pillar subtends 1.7 degrees. A far frame without its returns (as when the
  // reach-top test drops them) bridges the gap and claims the core free, and clears the face.
  const Vec2d pillar(20.0, 0.0);
  auto without_pillar = [&](const Vec2d& s) {
    std::vector<Vec2f> kept;
    for (const Vec2f& p : scan(s, {{pillar, 0.3}}, 30.0))
      if ((Vec2d(p.x(), p.y()) + s - pillar).norm() > 0.35) kept.push_back(p);
    return kept;
  };
  StructuralMap m;
  m.columns = {column(4, pillar.x(), pillar.y(), 0.3)};
  FreeSpaceGrid free;
  free.integrate(scan(Vec2d(17, 0), {{pillar, 0.3}}, 30.0), SE2d(17, 0, 0));  // near: the face is hit
  free.integrate(without_pillar(Vec2d(0, 0)), SE2d());                       // far: returns dropped
  MapEvidence ev;
  ev.free_space = &free;
  ColumnFilter filter;
  CHECK(filter.free_fraction(m.columns[0], free) >= 0.5);  // the bridge claimed the core
  CHECK_FALSE(filter.face_occupied(m.columns[0], free));   // and cleared the face: withheld
  CHECK(filter.run(m, ev).seen_through_ids == std::vector<int>{4});
  free.integrate(scan(Vec2d(17, 1), {{pillar, 0.3}}, 30.0), SE2d(17, 1, 0));  // near again
  CHECK(filter.face_occupied(m.columns[0], free));
  const StructuralMap out = filter.run(m, ev);
  CHECK(out.columns.size() == 1);
  CHECK(out.seen_through_ids.empty());
}

TEST_CASE("column filter: a column centred on a wall is a piece of it; one beside a wall stays", "[postprocess][columns]") {
  StructuralMap m;
  MapWall w;
  w.id = 1;
  w.segment = Segment2d(0.0, 0.0, 4.0, 0.0);
  m.walls = {w};
  // On the wall (a jamb at its end, a bump on its face); beside it (0.3 m off, radius 0.25); far.
  m.columns = {column(1, 4.05, 0.0, 0.2), column(2, 2.0, 0.09, 0.2), column(3, 2.0, 0.3, 0.25), column(4, 9, 9, 0.3)};
  ColumnFilter filter;
  const StructuralMap out = filter.run(m);  // no free space: only the wall test runs
  CHECK(out.on_wall_column_ids == std::vector<int>{1, 2});
  REQUIRE(out.columns.size() == 2);
  CHECK(out.columns[0].id == 3);
  CHECK(out.columns[1].id == 4);
  // Against the brute-force rule on random columns and walls.
  std::uint64_t seed = 7;
  auto uni = [&](double lo, double hi) {
    seed = seed * 6364136223846793005ULL + 1442695040888963407ULL;
    return lo + (hi - lo) * double(seed >> 11) / double(1ULL << 53);
  };
  StructuralMap r;
  for (int i = 0; i < 20; ++i) {
    MapWall x;
    x.id = i + 1;
    x.segment = Segment2d(uni(0, 10), uni(0, 10), uni(0, 10), uni(0, 10));
    r.walls.push_back(x);
  }
  for (int i = 0; i < 200; ++i) r.columns.push_back(column(i + 1, uni(0, 10), uni(0, 10), uni(0.05, 0.5)));
  const StructuralMap rout = filter.run(r);
  int held_n = 0;
  for (const MapColumn& c : r.columns) {
    double best = 1e9;
    for (const MapWall& x : r.walls)  // sampled along the wall: the distance to within 1 mm
      for (int k = 0; k <= 20000; ++k) {
        const Vec2d q = x.segment.p1 + (x.segment.p2 - x.segment.p1) * (k / 20000.0);
        best = std::min(best, (q - c.center_m).norm());
      }
    const bool held = std::binary_search(rout.on_wall_column_ids.begin(), rout.on_wall_column_ids.end(), c.id);
    held_n += held;
    CAPTURE(c.id, best, c.radius_m);
    if (best < 0.5 * c.radius_m - 1e-3) CHECK(held);
    if (best > 0.5 * c.radius_m + 1e-3) CHECK_FALSE(held);
  }
  CHECK(held_n > 5);
  CHECK(rout.columns.size() + rout.on_wall_column_ids.size() == r.columns.size());
  ColumnFilterConfig off;
  off.on_wall_fraction = 0;
  CHECK(ColumnFilter(off).run(m).columns.size() == 4);
}

TEST_CASE("column filter: map.json keeps the withheld ids; config errors", "[postprocess][columns][io]") {
  StructuralMap m;
  m.seen_through_ids = {3, 7};
  const StructuralMap back = map_from_json(map_to_json(m));
  CHECK(back.seen_through_ids == std::vector<int>{3, 7});
  m.on_wall_column_ids = {2};
  CHECK(map_from_json(map_to_json(m)).on_wall_column_ids == std::vector<int>{2});
  ColumnFilterConfig bad;
  bad.core_fraction = 1.5;
  CHECK_THROWS_WITH(bad.validate(), bvt::Contains("core_fraction"));
  bad = {};
  bad.min_free_fraction = 0;
  CHECK_THROWS_WITH(bad.validate(), bvt::Contains("min_free_fraction"));
  bad.min_free_fraction = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_WITH(ColumnFilter{bad}, bvt::Contains("min_free_fraction"));
  bad = {};
  bad.on_wall_fraction = -1;
  CHECK_THROWS_WITH(bad.validate(), bvt::Contains("on_wall_fraction"));
  bad = {};
  bad.face_margin_m = -0.1;
  CHECK_THROWS_WITH(bad.validate(), bvt::Contains("face_margin_m"));
}
