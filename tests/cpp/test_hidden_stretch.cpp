// Hidden-stretch trimming of the output map (HiddenStretchTrimmer): a wall
// stretch that every place the sensor has been sees only through two mapped
// walls (glass, then an opaque outer wall) is trimmed; a wall seen through one
// (a room behind glass) is kept; a wall wholly hidden is withheld with the
// mirror images; a place on the far side keeps everything; off = untouched;
// degenerate maps; config errors.
#include "catch.hpp"
#include <limits>

#include "bevstruct/map/global_map.hpp"
#include "output_map.hpp"

using namespace bevstruct;

namespace {

const MapWall* hidden_wall(const StructuralMap& m, int id) { return m.find_wall(id); }

struct Lab {
  int glass, outer, south, behind_glass, behind_both;
};

// The laboratory of the accuracy benchmark, reduced: a glass wall x = 5.5, the
// corridor's outer wall x = 7.42, the south wall y = 0 mapped on to x = 10.1
// (its last 2.7 m a mirror image), a wall of the corridor seen through the
// glass, and a wall beyond the outer wall.
Lab build(GlobalMapper& gm) {
  Lab l{};
  l.glass = gm.insert_wall(PolarSegmentd::from_segment(Segment2d(5.5, 0.0, 5.5, 5.5)), 20, 0);
  l.outer = gm.insert_wall(PolarSegmentd::from_segment(Segment2d(7.42, 0.0, 7.42, 5.5)), 20, 0);
  l.south = gm.insert_wall(PolarSegmentd::from_segment(Segment2d(0.0, 0.0, 10.1, 0.0)), 20, 0);
  l.behind_glass = gm.insert_wall(PolarSegmentd::from_segment(Segment2d(6.0, 3.0, 7.0, 3.0)), 20, 0);
  l.behind_both = gm.insert_wall(PolarSegmentd::from_segment(Segment2d(9.0, 1.0, 9.0, 3.0)), 20, 0);
  return l;
}

PostProcessConfig plain() {
  PostProcessConfig c;
  c.reflections.enabled = false;  // judge this test alone
  c.manhattan.close_corners = false;
  c.rooms.enabled = false;
  return c;
}

}  // namespace

TEST_CASE("hidden stretches: seen only through two walls are trimmed, through one kept", "[map][hidden]") {
  GlobalMapper gm;
  for (int f = 0; f < 3; ++f) gm.run(LocalFusionResult{}, SE2d(2.0 + 0.5 * f, 2.5, 0.0), f);  // in the room
  const Lab l = build(gm);
  const StructuralMap m = test::output_map(gm, plain());
  const MapWall* s = hidden_wall(m, l.south);
  REQUIRE(s != nullptr);
  const double x_end = std::max(s->segment.p1.x(), s->segment.p2.x());
  CHECK(x_end > 7.42);  // the corner region is not judged (end margin)
  CHECK(x_end < 8.3);   // the mirror stretch is gone
  CHECK(std::min(s->segment.p1.x(), s->segment.p2.x()) == Approx(0.0).margin(1e-9));  // the near end untouched
  CHECK(s->segment.p1.y() == Approx(0.0).margin(1e-9));
  CHECK(s->line.length() == Approx(s->segment.length()));
  CHECK(hidden_wall(m, l.behind_glass) != nullptr);  // one crossing: could be glass
  CHECK(hidden_wall(m, l.glass) != nullptr);
  CHECK(hidden_wall(m, l.outer) != nullptr);
  CHECK(hidden_wall(m, l.behind_both) == nullptr);  // wholly hidden: withheld with the mirror images
  CHECK(m.reflection_ids == std::vector<int>{l.behind_both});
  // The filter state is untouched: the raw map keeps the full wall.
  const StructuralMap raw_map = gm.tracked_map(false);  // keep the map alive: find_wall points into it
  const MapWall* raw = raw_map.find_wall(l.south);
  REQUIRE(raw != nullptr);
  CHECK(std::max(raw->segment.p1.x(), raw->segment.p2.x()) == Approx(10.1));
}

TEST_CASE("hidden stretches: a place beyond the glass, the switch, and degenerate maps", "[map][hidden]") {
  SECTION("a place in the corridor sees the far stretch through one wall: nothing trimmed") {
    GlobalMapper gm;
    gm.run(LocalFusionResult{}, SE2d(2.5, 2.5, 0.0), 0);
    gm.run(LocalFusionResult{}, SE2d(6.5, 2.5, 0.0), 1);
    const Lab l = build(gm);
    const StructuralMap m = test::output_map(gm, plain());
    REQUIRE(hidden_wall(m, l.south) != nullptr);
    CHECK(std::max(hidden_wall(m, l.south)->segment.p1.x(), hidden_wall(m, l.south)->segment.p2.x()) == Approx(10.1));
    CHECK(hidden_wall(m, l.behind_both) != nullptr);
    CHECK(m.reflection_ids.empty());
  }
  SECTION("off: untouched; no place known: untouched") {
    PostProcessConfig c = plain();
    c.hidden.enabled = false;
    GlobalMapper off;
    off.run(LocalFusionResult{}, SE2d(2.5, 2.5, 0.0), 0);
    build(off);
    CHECK(test::output_map(off, c).walls.size() == 5);
    GlobalMapper none;  // walls inserted, the sensor never placed
    build(none);
    CHECK(test::output_map(none, plain()).walls.size() == 5);
  }
  SECTION("every place out of range: nothing is judged") {
    GlobalMapConfig c;
    c.visibility.max_range_m = 1.0;
    GlobalMapper gm(c);
    gm.run(LocalFusionResult{}, SE2d(2.5, 2.5, 0.0), 0);
    const Lab l = build(gm);
    REQUIRE(hidden_wall(test::output_map(gm, plain()), l.behind_both) != nullptr);
  }
  SECTION("empty map, a 1 mm wall") {
    GlobalMapper gm;
    gm.run(LocalFusionResult{}, SE2d(0.0, 0.0, 0.0), 0);
    CHECK(test::output_map(gm, plain()).walls.empty());
    gm.insert_wall(PolarSegmentd::from_segment(Segment2d(1.0, -1.0, 1.0, 1.0)), 20, 0);
    gm.insert_wall(PolarSegmentd::from_segment(Segment2d(3.0, 0.0, 3.0, 0.001)), 20, 0);  // 1 mm (0 m is refused)
    gm.insert_wall(PolarSegmentd::from_segment(Segment2d(2.0, -1.0, 2.0, 1.0)), 20, 0);
    CHECK_NOTHROW(test::output_map(gm, plain()));
  }
  SECTION("reset forgets the places") {
    GlobalMapper gm;
    gm.run(LocalFusionResult{}, SE2d(2.5, 2.5, 0.0), 0);
    gm.reset();
    const Lab l = build(gm);
    CHECK(hidden_wall(test::output_map(gm, plain()), l.behind_both) != nullptr);
  }
}

TEST_CASE("hidden stretches: bad config values are named errors", "[map][hidden]") {
  auto bad = [](auto edit, const char* what) {
    PostProcessConfig c;
    edit(c.hidden);
    CHECK_THROWS_WITH(c.validate(), bvt::Contains(what));
    CHECK_THROWS_WITH(PostProcessor(c), bvt::Contains(what));
    CHECK_THROWS_WITH(HiddenStretchTrimmer(c.hidden), bvt::Contains(what));
  };
  bad([](HiddenStretchConfig& h) { h.min_walls_crossed = 0; }, "min_walls_crossed");
  bad([](HiddenStretchConfig& h) { h.step_m = 0; }, "step_m");
  bad([](HiddenStretchConfig& h) { h.step_m = std::numeric_limits<double>::quiet_NaN(); }, "step_m");
  bad([](HiddenStretchConfig& h) { h.end_margin_m = -1; }, "end_margin_m");
  bad([](HiddenStretchConfig& h) { h.near_margin_m = -1; }, "near_margin_m");
  bad([](HiddenStretchConfig& h) { h.min_length_m = -1; }, "min_length_m");
  // The places the trimmer reads are kept by the tracker.
  GlobalMapConfig g;
  g.observer_cell_m = 0;
  CHECK_THROWS_WITH(GlobalMapper(g), bvt::Contains("observer_cell_m"));
  g = GlobalMapConfig{};
  g.max_observers = 0;
  CHECK_THROWS_WITH(GlobalMapper(g), bvt::Contains("max_observers"));
}
