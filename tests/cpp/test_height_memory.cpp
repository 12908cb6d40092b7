// Height memory (height/height_memory.hpp, HeightMemory): the map-frame record
// of the highest return and the highest dense visible top per place, against
// a brute-force oracle over random frames and poses (tiles, negative
// coordinates, once-per-frame counting), the low / not-low decision on
// hand-built cases (a far low face; a sparse glass-like face with one high
// return; a noise-split wall face), degenerate input, the cell cap, config
// errors, and the map side: a wall first mapped from close up over a place
// seen low from far is withheld, unless the low part is too small a share.
#include "catch.hpp"
#include <cmath>
#include <limits>
#include <map>
#include <random>
#include <span>
#include <vector>

#include "bevstruct/map/global_map.hpp"
#include "bevstruct/height/height_memory.hpp"
#include "output_map.hpp"

using namespace bevstruct;

namespace {

HeightCell make_cell(std::int32_t cx, std::int32_t cy, float top, float vis, std::uint32_t count) {
  HeightCell c;
  c.key = grid_cell_pack(cx, cy);
  c.top_m = top;
  c.visible_top_m = vis;
  c.count = count;
  return c;
}

/// Cells (0.05 m) of a face on the line x = x0 (sensor frame), |y| ≤ half_w.
std::vector<HeightCell> face(double x0, double half_w, float top, float vis, std::uint32_t count) {
  std::vector<HeightCell> v;
  const std::int32_t cx = grid_cell_of(x0, 20.0);
  for (std::int32_t cy = grid_cell_of(-half_w, 20.0); cy <= grid_cell_of(half_w, 20.0); ++cy)
    v.push_back(make_cell(cx, cy, top, vis, count));
  std::sort(v.begin(), v.end(), [](const HeightCell& a, const HeightCell& b) { return a.key < b.key; });
  return v;
}

/// The oracle: every recorded (frame, map cell, cell) kept in a list.
struct Record {
  int frame;
  std::int64_t mx, my;
  HeightCell c;
};

double oracle_low_length(const std::vector<Record>& recs, const HeightMemoryConfig& cfg, const Segment2d& seg) {
  const double len = seg.length();
  if (!(len > 0)) return 0.0;
  const double inv = 1.0 / cfg.cell_m;
  const int n = std::max(1, int(std::ceil(len * inv)));
  const Vec2d d = seg.p2 - seg.p1;
  const bool along_x = std::abs(d.x()) >= std::abs(d.y());
  double out = 0;
  for (int k = 0; k < n; ++k) {
    const Vec2d p = seg.p1 + d * ((k + 0.5) / n);
    const std::int64_t cx = grid_cell_of(p.x(), inv), cy = grid_cell_of(p.y(), inv);
    float top = -std::numeric_limits<float>::infinity(), vis = top;
    int frames = 0;
    for (int j = -1; j <= 1; ++j) {
      const std::int64_t x = along_x ? cx : cx + j, y = along_x ? cy + j : cy;
      std::map<int, bool> dense_frames;
      for (const Record& r : recs) {
        if (r.mx != x || r.my != y || !(r.c.visible_top_m >= float(cfg.min_visible_m))) continue;
        top = std::max(top, r.c.top_m);
        if (r.c.count >= std::uint32_t(cfg.min_cell_returns)) {
          vis = std::max(vis, r.c.visible_top_m);
          dense_frames[r.frame] = true;
        }
      }
      frames = std::max(frames, int(dense_frames.size()));
    }
    if (frames >= cfg.min_frames && double(vis) >= cfg.min_visible_m + cfg.min_below_m &&
        double(top) < double(vis) - cfg.min_below_m)
      out += len / n;
  }
  return out;
}

}  // namespace

TEST_CASE("height memory: low length equals a brute-force record of every frame (random poses, negative cells)",
          "[height][memory]") {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  HeightMemoryConfig cfg;
  cfg.min_frames = 2;
  for (int trial = 0; trial < 10; ++trial) {
    HeightMemory mem(cfg);
    std::vector<Record> recs;
    const Vec2d origin(U(rng) * 6.4 * 3, U(rng) * 6.4 * 3);  // around tile corners, both signs
    for (int f = 0; f < 6; ++f) {
      const SE2d T(origin.x() + U(rng), origin.y() + U(rng), U(rng) * 3.0);
      std::vector<HeightCell> cells;
      for (int i = 0; i < 300; ++i) {
        const std::int32_t cx = std::int32_t(std::lround(U(rng) * 40)), cy = std::int32_t(std::lround(U(rng) * 40));
        const float vis = float(0.2 + 1.4 * (U(rng) + 1) / 2), top = float(vis - 0.8 * (U(rng) + 1) / 2);
        cells.push_back(make_cell(cx, cy, top, vis, std::uint32_t((U(rng) + 1) * 6)));
      }
      std::sort(cells.begin(), cells.end(), [](const HeightCell& a, const HeightCell& b) { return a.key < b.key; });
      cells.erase(std::unique(cells.begin(), cells.end(), [](const HeightCell& a, const HeightCell& b) { return a.key == b.key; }),
                  cells.end());
      mem.add(std::span<const HeightCell>(cells), 0.05, T, f);
      for (const HeightCell& c : cells) {
        const double x = (double(std::int64_t(c.key >> 32) - 2147483648LL) + 0.5) * 0.05;
        const double y = (double(std::int64_t(c.key & 0xffffffffu) - 2147483648LL) + 0.5) * 0.05;
        const Vec2d q = T.rotation() * Vec2d(x, y) + T.translation();
        recs.push_back({f, grid_cell_of(q.x(), 1.0 / cfg.cell_m), grid_cell_of(q.y(), 1.0 / cfg.cell_m), c});
      }
    }
    for (int s = 0; s < 30; ++s) {
      const Vec2d a = origin + Vec2d(U(rng) * 2.5, U(rng) * 2.5);
      const Vec2d b = s % 3 == 0 ? a + Vec2d(0.0, U(rng) * 2) : a + Vec2d(U(rng) * 2.5, U(rng) * 2.5);  // vertical too
      const Segment2d seg(a, b);
      CHECK(mem.low_length(seg) == Approx(oracle_low_length(recs, cfg, seg)).margin(1e-9));
    }
  }
}

TEST_CASE("height memory: far low faces are low; sparse high returns, close views and split faces are not",
          "[height][memory]") {
  HeightMemoryConfig cfg;  // cell 0.1, ≥ 5 returns, visible ≥ 0.3, 0.3 below, 2 frames
  const Segment2d line(Vec2d(8.0, -1.0), Vec2d(8.0, 1.0));
  SECTION("a face stopping 0.8 m under a 1.6 m visible top, seen twice: low over its length") {
    HeightMemory mem(cfg);
    const auto cells = face(8.0, 1.0, 0.8f, 1.6f, 20);
    mem.add(std::span<const HeightCell>(cells), 0.05, SE2d(), 0);
    CHECK(mem.low_length(line) == 0.0);  // one frame is not enough
    mem.add(std::span<const HeightCell>(cells), 0.05, SE2d(), 0);
    CHECK(mem.low_length(line) == 0.0);  // the same frame index counts once
    mem.add(std::span<const HeightCell>(cells), 0.05, SE2d(), 1);
    CHECK(mem.low_length(line) == Approx(2.0).margin(0.11));
    // A later close view (visible top 0.4 m, reached) changes nothing: it is not recorded below 0.3 m
    // visible, and above it it can only raise the highest return to 0.4 m.
    const auto close = face(8.0, 1.0, 0.4f, 0.4f, 30);
    mem.add(std::span<const HeightCell>(close), 0.05, SE2d(), 2);
    CHECK(mem.low_length(line) == Approx(2.0).margin(0.11));
    // The same place seen in one frame reaching 1.5 m (a wall) is not low any more.
    const auto high = face(8.0, 1.0, 1.5f, 1.6f, 2);
    mem.add(std::span<const HeightCell>(high), 0.05, SE2d(), 3);
    CHECK(mem.low_length(line) == 0.0);
  }
  SECTION("a sparse glass-like face: low dense views, but one sparse return near the top") {
    HeightMemory mem(cfg);
    for (int f = 0; f < 5; ++f) {
      auto cells = face(8.0, 1.0, 0.3f, 1.6f, 6);
      for (std::size_t i = std::size_t(f); i < cells.size(); i += 5) cells[i].top_m = 1.55f, cells[i].count = 1;
      mem.add(std::span<const HeightCell>(cells), 0.05, SE2d(), f);
    }
    CHECK(mem.low_length(line) < 0.25);
  }
  SECTION("a wall face split by range noise over two cells: the cell across holds the top rings") {
    HeightMemory mem(cfg);
    for (int f = 0; f < 4; ++f) {
      std::vector<HeightCell> cells = face(8.0, 1.0, 0.6f, 1.6f, 12);  // lower rings in x ∈ [8.00, 8.05)
      const auto top_half = face(7.96, 1.0, 1.6f, 1.6f, 12);           // top rings in x ∈ [7.95, 8.00)
      cells.insert(cells.end(), top_half.begin(), top_half.end());
      std::sort(cells.begin(), cells.end(), [](const HeightCell& a, const HeightCell& b) { return a.key < b.key; });
      mem.add(std::span<const HeightCell>(cells), 0.05, SE2d(), f);
    }
    CHECK(mem.low_length(line) == 0.0);
  }
  SECTION("seen only from close (visible top 0.5 m): never low, whatever it reaches") {
    HeightMemory mem(cfg);
    const auto cells = face(2.5, 1.0, 0.1f, 0.5f, 40);
    for (int f = 0; f < 4; ++f) mem.add(std::span<const HeightCell>(cells), 0.05, SE2d(), f);
    CHECK(mem.low_length(Segment2d(Vec2d(2.5, -1.0), Vec2d(2.5, 1.0))) == 0.0);  // 0.5 < 0.3 + 0.3
  }
  SECTION("a pose moves the record into the map frame") {
    HeightMemory mem(cfg);
    const auto cells = face(8.0, 1.0, 0.8f, 1.6f, 20);
    const SE2d T(-3.0, 2.0, kPi<double> / 2);  // sensor x axis = map y axis
    for (int f = 0; f < 2; ++f) mem.add(std::span<const HeightCell>(cells), 0.05, T, f);
    CHECK(mem.low_length(line) == 0.0);
    CHECK(mem.low_length(Segment2d(Vec2d(-4.0, 10.0), Vec2d(-2.0, 10.0))) == Approx(2.0).margin(0.11));
  }
}

TEST_CASE("height memory: degenerate input, the cell cap and config errors", "[height][memory]") {
  HeightMemory mem;
  CHECK(mem.size() == 0);
  CHECK(mem.low_length(Segment2d(Vec2d(0, 0), Vec2d(1, 0))) == 0.0);  // empty memory
  mem.add(HeightCells(), 0.05, SE2d(), 0);                             // empty frame
  CHECK(mem.size() == 0);
  const auto cells = face(8.0, 1.0, 0.8f, 1.6f, 20);
  for (int f = 0; f < 2; ++f) mem.add(std::span<const HeightCell>(cells), 0.05, SE2d(), f);
  CHECK(mem.size() > 0);
  CHECK(mem.low_length(Segment2d(Vec2d(8, 0), Vec2d(8, 0))) == 0.0);  // zero length
  const double nan = std::numeric_limits<double>::quiet_NaN();
  CHECK(mem.low_length(Segment2d(Vec2d(nan, 0), Vec2d(8, 0))) == 0.0);
  CHECK(mem.low_length(Segment2d(Vec2d(8e30, 0), Vec2d(8e30, 1))) == 0.0);  // far beyond any tile
  CHECK_THROWS_WITH(mem.add(std::span<const HeightCell>(cells), 0.0, SE2d(), 3), bvt::Contains("cell_m must be > 0"));
  mem.clear();
  CHECK(mem.size() == 0);

  HeightMemoryConfig capped;
  capped.max_cells = 1;  // one 64² tile at most
  HeightMemory small(capped);
  std::vector<HeightCell> two = {make_cell(0, 0, 0.1f, 1.6f, 9), make_cell(1000, 0, 0.1f, 1.6f, 9)};
  small.add(std::span<const HeightCell>(two), 0.05, SE2d(), 0);
  CHECK(small.size() == 64 * 64);

  auto bad = [](auto edit, const char* what) {
    HeightMemoryConfig c;
    edit(c);
    CHECK_THROWS_WITH(c.validate(), bvt::Contains(what));
    CHECK_THROWS_WITH(HeightMemory(c), bvt::Contains(what));
  };
  bad([](HeightMemoryConfig& c) { c.cell_m = 0; }, "cell_m");
  bad([](HeightMemoryConfig& c) { c.cell_m = std::numeric_limits<double>::infinity(); }, "cell_m");
  bad([](HeightMemoryConfig& c) { c.min_cell_returns = 0; }, "min_cell_returns");
  bad([](HeightMemoryConfig& c) { c.min_visible_m = std::numeric_limits<double>::quiet_NaN(); }, "min_visible_m");
  bad([](HeightMemoryConfig& c) { c.min_below_m = -0.1; }, "min_below_m");
  bad([](HeightMemoryConfig& c) { c.min_frames = 0; }, "min_frames");
  bad([](HeightMemoryConfig& c) { c.max_cells = 0; }, "max_cells");
  bad([](HeightMemoryConfig& c) { c.every_n_frames = 0; }, "every_n_frames");
  PostProcessConfig g;
  g.clutter.memory_min_fraction = 1.5;
  CHECK_THROWS_WITH(g.validate(), bvt::Contains("memory_min_fraction"));
  CHECK_THROWS_WITH(ClutterFilter(g.clutter), bvt::Contains("memory_min_fraction"));
  HeightEvidenceConfig h;
  h.memory.min_frames = 0;
  CHECK_THROWS_WITH(h.validate(), bvt::Contains("min_frames"));
}

TEST_CASE("clutter filter: a wall mapped from close over a place seen low from far is withheld", "[height][memory]") {
  // Two far frames see a low face at x = 8 (no wall there yet: the reach-top filter
  // dropped it); then a wall is created there from close up. With the memory it is
  // withheld; without it, or when the low part is a small share of a longer wall, it is kept.
  const auto far = face(8.0, 1.0, 0.8f, 1.6f, 20);
  HeightEvidenceConfig hc;
  hc.every_n_frames = 1;
  for (int variant = 0; variant < 3; ++variant) {
    GlobalMapper gm;
    HeightMemory memory(HeightMemoryConfig{});
    for (int f = 0; f < 2; ++f) {
      gm.run(LocalFusionResult{}, SE2d(), f);
      memory.add(std::span<const HeightCell>(far), 0.05, SE2d(), f);
    }
    const Segment2d seg = variant == 2 ? Segment2d(Vec2d(8.0, -1.0), Vec2d(8.0, 4.0))  // 2 of 5 m low
                                       : Segment2d(Vec2d(8.0, -1.0), Vec2d(8.0, 1.0));
    const int id = gm.insert_wall(PolarSegmentd::from_segment(seg), 10, 2);
    const StructuralMap m = test::output_map(gm, {}, false, variant != 1 ? &memory : nullptr);
    if (variant == 0) {
      CHECK(m.find_wall(id) == nullptr);
      REQUIRE(m.clutter_ids.size() == 1);
      CHECK(m.clutter_ids[0] == id);
      // One dense view is not enough (min_frames = 2).
      HeightMemory once(HeightMemoryConfig{});
      once.add(std::span<const HeightCell>(far), 0.05, SE2d(), 0);
      CHECK(test::output_map(gm, {}, false, &once).find_wall(id) != nullptr);
      // The remembered length is added to the wall's low length: read it with a filter that keeps every wall.
      ClutterConfig keep;
      keep.min_low_m = 1e9;
      MapEvidence ev = gm.evidence();
      ev.height_memory = &memory;
      const StructuralMap kept = ClutterFilter(keep).run(gm.tracked_map(false), ev);
      const MapWall* w = kept.find_wall(id);
      REQUIRE(w != nullptr);
      CHECK(w->low_m == Approx(2.0).margin(0.11));  // from the memory alone: the wall never saw a far frame
      CHECK(w->tall_m == 0.0);
      CHECK(gm.tracked_map(false).find_wall(id)->low_m == 0.0);  // the tracked map is untouched
    } else {
      CHECK(m.find_wall(id) != nullptr);
      CHECK(m.clutter_ids.empty());
    }
  }
}
