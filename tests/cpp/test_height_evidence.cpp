// Height evidence (height/height_evidence.hpp, height/height_stage.hpp): the flatten stage's height cells
// against a brute-force oracle, the tall / low / undecided classification on
// hand-built faces, degenerate segments, and the map-side clutter test in
// global fusion and the pipeline (a low box seen from far is withheld, the wall
// behind it is kept).
#include <algorithm>
#include "catch.hpp"
#include <cmath>
#include <limits>
#include <map>
#include <memory>
#include <random>
#include <span>
#include <vector>

#include "bevstruct/io/map_json.hpp"
#include "bevstruct/map/global_map.hpp"
#include "bevstruct/height/height_stage.hpp"
#include "bevstruct/pipeline/pipeline.hpp"
#include "output_map.hpp"

using namespace bevstruct;

namespace {

constexpr double kPhiUp = 0.19635;  // 11.25°, the OS2's highest beam

/// Returns on the vertical face x = x0 (|y - y0| ≤ half_w) of an object of height `top`
/// (sensor frame), as beams of elevation 0 … φ_up see it: z = r·tan e ≤ top.
void add_face(std::vector<Vec3f>& pts, double x0, double y0, double half_w, double top) {
  for (double y = y0 - half_w; y <= y0 + half_w + 1e-9; y += 0.01)
    for (int k = 0; k <= 64; ++k) {
      const double e = kPhiUp * k / 64.0;
      const double r = std::hypot(x0, y);
      const double z = r * std::tan(e);
      if (z <= top) pts.emplace_back(float(x0), float(y), float(z));
    }
}

HeightCellsConfig collect(double z_top, double occluder_gap_m = 0.0) { return {true, z_top, occluder_gap_m}; }

std::vector<HeightCell> copy_cells(const HeightCells& v) { return {v.cells.begin(), v.cells.end()}; }

// The height cells of `cloud` from a flatten stage that collects them up to z_top.
std::vector<HeightCell> cells_of(const std::vector<Vec3f>& cloud, double z_top, const FlattenConfig& fc) {
  Flattener<float> fl(fc, collect(z_top));
  std::vector<Vec2f> out;
  return copy_cells(fl.run(std::span<const Vec3f>(cloud), out).cells);
}

}  // namespace

TEST_CASE("height cells match a brute-force per-cell maximum and leave the 2D output alone", "[height]") {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> xy(-6.f, 6.f), z(-0.5f, 2.0f);
  std::vector<Vec3f> cloud;
  for (int i = 0; i < 5000; ++i) cloud.emplace_back(xy(rng), xy(rng), z(rng));
  cloud.emplace_back(4.f, 0.f, 0.8f);  // the highest elevation: tan φ = 0.2
  FlattenConfig cfg;
  cfg.sensor_fov_up_rad = std::atan(0.2);
  Flattener<float> plain(cfg), collecting(cfg, collect(1.6));
  std::vector<Vec2f> a, b;
  CHECK(plain.run(std::span<const Vec3f>(cloud), a).cells.empty());
  const FlattenOutput<float> got = collecting.run(std::span<const Vec3f>(cloud), b);
  CHECK(got.points.data() == b.data());
  CHECK(got.points.size() == b.size());
  // Same 2D points (the order may differ: the collecting path groups them by cell).
  auto key = [](const Vec2f& p) { return std::make_pair(p.x(), p.y()); };
  std::multiset<std::pair<float, float>> sa, sb;
  for (const auto& p : a) sa.insert(key(p));
  for (const auto& p : b) sb.insert(key(p));
  CHECK(sa == sb);
  // Oracle: per cell, the highest z in [z_min, 1.6] within the range limits and the count.
  std::map<std::uint64_t, std::pair<float, int>> oracle;
  for (const auto& p : cloud) {
    const double r = std::hypot(double(p.x()), double(p.y()));
    if (p.z() < cfg.z_min_m || p.z() > 1.6 || r < cfg.min_range_m || r > cfg.max_range_m) continue;
    auto& o = oracle.try_emplace(collecting.cell_key(p.x(), p.y()), -1e9f, 0).first->second;
    o.first = std::max(o.first, p.z());
    ++o.second;
  }
  const std::span<const HeightCell> cells = got.cells.cells;
  REQUIRE(cells.size() == oracle.size());
  for (std::size_t i = 1; i < cells.size(); ++i) REQUIRE(cells[i - 1].key < cells[i].key);
  for (const auto& c : cells) {
    const auto& o = oracle.at(c.key);
    CHECK(c.top_m == o.first);
    CHECK(int(c.count) == o.second);
    CHECK(c.visible_top_m <= 1.6f + 1e-6f);
  }
  CHECK(got.tan_up == Approx(0.2));
  // Cells spanning more than 2^32 (points 1e6 m apart): the std::sort path, same contract.
  FlattenConfig wide = cfg;
  wide.max_range_m = 1e7;
  Flattener<float> wf(wide, collect(1.6));
  std::vector<Vec3f> far = cloud;
  far.emplace_back(1e6f, -1e6f, 0.5f);
  far.emplace_back(-1e6f, 1e6f, 0.5f);
  std::vector<Vec2f> c2;
  const std::vector<HeightCell> wide_cells = copy_cells(wf.run(std::span<const Vec3f>(far), c2).cells);
  CHECK(c2.size() == b.size() + 2);
  REQUIRE(wide_cells.size() == cells.size() + 2);
  for (std::size_t i = 1; i < wide_cells.size(); ++i) REQUIRE(wide_cells[i - 1].key < wide_cells[i].key);
  // Bad top: named error.
  CHECK_THROWS_WITH(Flattener<float>(cfg, collect(std::nan(""))), bvt::Contains("HeightCellsConfig.z_top_m"));
  CHECK_THROWS_WITH(Flattener<float>(cfg, collect(-1.0)), bvt::Contains("must be finite and > z_min_m"));
}

TEST_CASE("height evidence: a far low face is low, a wall reaching the band top is tall, close up is undecided",
          "[height]") {
  HeightEvidenceConfig hc;  // z_top 1.6, tolerance 0.05, margin 0.05
  FlattenConfig fc;
  fc.z_max_m = 1.2;
  fc.sensor_fov_up_rad = kPhiUp;
  // Evidence of the 2 m segment on the face x = x0 of an object `top` above the sensor,
  // keeping every `keep_every`-th return.
  auto face_evidence = [&](double x0, double top, std::size_t keep_every = 1) {
    std::vector<Vec3f> pts, kept;
    add_face(pts, x0, 0.0, 1.0, top);
    for (std::size_t i = 0; i < pts.size(); i += keep_every) kept.push_back(pts[i]);
    const auto cells = cells_of(kept, hc.z_top_m, fc);
    return measure_height_evidence(std::span<const HeightCell>(cells), fc.vertical_cell_m,
                                   Segment2d(x0, -1.0, x0, 1.0), hc);
  };
  SECTION("car-like face (0.8 m above the sensor) at 8 m: visible top 1.59 m, low over its whole length") {
    const HeightEvidence e = face_evidence(8.0, 0.8);
    CHECK(e.tall_m == 0.0);
    CHECK(e.low_m == Approx(2.0).margin(0.11));
  }
  SECTION("wall (3 m tall) at 9 m reaches the band top: tall") {
    const HeightEvidence e = face_evidence(9.0, 3.0);
    CHECK(e.low_m == 0.0);
    CHECK(e.tall_m == Approx(2.0).margin(0.11));
  }
  SECTION("the same low face at 2 m: the top beam does not pass over it, undecided") {
    const HeightEvidence e = face_evidence(2.0, 0.8);
    CHECK(e.low_m == 0.0);
    CHECK(e.tall_m == 0.0);
  }
  SECTION("a sparse (glass-like) low face has too few returns to be low") {
    CHECK(face_evidence(8.0, 0.8, 200).low_m == 0.0);  // ~0.5 % of the rays
  }
  SECTION("degenerate segments and an empty frame give no evidence") {
    std::vector<Vec3f> pts;
    add_face(pts, 8.0, 0.0, 1.0, 0.8);
    const auto cells = cells_of(pts, hc.z_top_m, fc);
    const std::span<const HeightCell> cs(cells);
    const HeightEvidence zero = measure_height_evidence(cs, 0.05, Segment2d(8.0, 0.0, 8.0, 0.0), hc);
    CHECK((zero.tall_m == 0.0 && zero.low_m == 0.0));
    const double inf = std::numeric_limits<double>::infinity();
    const HeightEvidence huge = measure_height_evidence(cs, 0.05, Segment2d(8.0, -inf, 8.0, inf), hc);
    CHECK((huge.tall_m == 0.0 && huge.low_m == 0.0));
    const HeightEvidence none = measure_height_evidence(std::span<const HeightCell>(), 0.05,
                                                        Segment2d(8.0, -1.0, 8.0, 1.0), hc);
    CHECK((none.tall_m == 0.0 && none.low_m == 0.0));
    // A line through the sensor's origin (ρ = 0) along the x axis: the face's cells are not on it.
    const HeightEvidence origin = measure_height_evidence(cs, 0.05, Segment2d(-3.0, 0.0, 3.0, 0.0), hc);
    CHECK((origin.tall_m == 0.0 && origin.low_m == 0.0));
  }
}

TEST_CASE("height evidence config: bad values are named errors", "[height]") {
  HeightEvidenceConfig h;
  h.step_m = 0;
  CHECK_THROWS_WITH(h.validate(), bvt::Contains("HeightEvidenceConfig.step_m"));
  h = {};
  h.z_top_m = std::nan("");
  CHECK_THROWS_WITH(h.validate(), bvt::Contains("HeightEvidenceConfig.z_top_m"));
  h = {};
  h.min_returns = -1;
  CHECK_THROWS_WITH(h.validate(), bvt::Contains("min_returns"));
  PipelineConfig pc;
  pc.height.enabled = true;
  pc.height.z_top_m = -1.0;  // below the band's bottom (-0.3)
  CHECK_THROWS_WITH(Pipeline(pc), bvt::Contains("height.z_top_m"));
  ClutterConfig cc;
  cc.max_tall_fraction = 1.5;
  CHECK_THROWS_WITH(cc.validate(), bvt::Contains("max_tall_fraction"));
}

TEST_CASE("pipeline: a low box seen from far is withheld as clutter, the wall behind it is kept", "[height]") {
  // A 6 m wall at x = 12 (3 m tall) and a 2 m wide box face at x = 8 (0.5 m above the
  // sensor), seen from the origin: the wall reaches the band top, the box stops
  // 1.1 m below the visible top (1.59 m at 8 m).
  std::vector<Vec3f> cloud;
  add_face(cloud, 12.0, 0.0, 3.0, 3.0);
  add_face(cloud, 8.0, 0.0, 1.0, 0.5);
  for (auto& p : cloud)
    if (p.x() > 10 && std::abs(p.y() * 8.0f / p.x()) <= 1.0f && p.z() * 8.0f / p.x() <= 0.5f) p.z() = 100.f;  // the box occludes
  std::erase_if(cloud, [](const Vec3f& p) { return p.z() > 50.f; });
  for (bool enabled : {false, true}) {
    PipelineConfig cfg;
    cfg.flatten.sensor_fov_up_rad = kPhiUp;
    cfg.height.enabled = enabled;
    cfg.global.confirm_hits = 2;
    Pipeline pipe(cfg);
    for (int f = 0; f < 6; ++f) pipe.process(std::span<const Vec3f>(cloud));
    const StructuralMap m = pipe.map();
    bool wall = false, box = false;
    for (const auto& w : m.walls) {
      const double x = w.segment.midpoint().x();
      if (std::abs(x - 12.0) < 0.1 && w.length_m() > 4.0) {
        wall = true;
        CHECK(w.low_m == 0.0);
        if (enabled) CHECK(w.tall_m > 10.0);
      }
      if (std::abs(x - 8.0) < 0.1) box = true;
    }
    CHECK(wall);
    if (!enabled) {
      CHECK(box);  // without the test the box face is a wall
      CHECK(m.clutter_ids.empty());
    } else {
      CHECK_FALSE(box);
      REQUIRE(m.clutter_ids.size() >= 1);
      // The withheld wall is in the tracked map, and its evidence in the height stage.
      const StructuralMap raw = pipe.global_mapper().tracked_map(false);
      const MapWall* c = raw.find_wall(m.clutter_ids[0]);
      REQUIRE(c != nullptr);
      CHECK(std::abs(c->segment.midpoint().x() - 8.0) < 0.1);
      const HeightTally t = pipe.height_stage().tally(c->id);
      CHECK(t.low_m > t.tall_m);
      // map.json keeps the ids and the evidence.
      const StructuralMap back = map_from_json(map_to_json(m));
      CHECK(back.clutter_ids == m.clutter_ids);
    }
  }
}

TEST_CASE("height stage: evidence sums over frames by wall id, follows merges and removals, 2D scans add none",
          "[height]") {
  GlobalMapper gm;
  const int id = gm.insert_wall(PolarSegmentd::from_segment(Segment2d(8.0, -1.0, 8.0, 1.0)), 10, 0);
  std::vector<Vec3f> pts;
  add_face(pts, 8.0, 0.0, 1.0, 0.8);
  FlattenConfig fc;
  fc.sensor_fov_up_rad = kPhiUp;
  const auto cells = cells_of(pts, 1.6, fc);
  HeightEvidenceConfig hc;
  hc.every_n_frames = 1;  // no run(): the mapper tests every wall for range
  HeightStage hs(hc, 0.05, true);
  for (int f = 0; f < 3; ++f) hs.run(std::span<const HeightCell>(cells), SE2d(), f, gm);
  StructuralMap raw = gm.tracked_map(false);
  REQUIRE(raw.find_wall(id) != nullptr);
  CHECK(raw.find_wall(id)->low_m == 0.0);  // the tracker holds no heights
  hs.annotate(raw);
  CHECK(raw.find_wall(id)->low_m == Approx(6.0).margin(0.35));
  CHECK(hs.tally(id).low_m == raw.find_wall(id)->low_m);
  const StructuralMap m = test::output_map(gm, hs);
  CHECK(m.find_wall(id) == nullptr);
  REQUIRE(m.clutter_ids.size() == 1);
  CHECK(m.clutter_ids[0] == id);
  // Without the height stage's sums the same map withholds nothing.
  CHECK(test::output_map(gm).find_wall(id) != nullptr);
  CHECK(test::output_map(gm).clutter_ids.empty());
  // Out of range (the sensor 100 m away): nothing added.
  hs.run(std::span<const HeightCell>(cells), SE2d(100.0, 0.0, 0.0), 3, gm);
  CHECK(hs.tally(id).low_m == Approx(raw.find_wall(id)->low_m));
  CHECK_THROWS_WITH(HeightStage(hc, 0.0, true), bvt::Contains("cell_m must be > 0"));
  // Staggered: with every_n_frames = 2 a wall is measured when (id + frame) is even.
  {
    HeightEvidenceConfig h2 = hc;
    h2.every_n_frames = 2;
    HeightStage st(h2, 0.05, false);
    for (int f = 0; f < 4; ++f) st.run(std::span<const HeightCell>(cells), SE2d(), f, gm);
    CHECK(st.tally(id).low_m == Approx(2.0 * hs.tally(id).low_m / 3.0));  // 2 of 4 frames against 3 of 3
    CHECK(st.memory().size() == 0);  // no memory kept
  }
  // A duplicate merge moves the removed wall's sums to the kept one.
  {
    std::vector<Vec3f> long_face;
    add_face(long_face, 8.0, 0.75, 1.75, 0.8);  // y from -1 to 2.5
    const auto long_cells = cells_of(long_face, 1.6, fc);
    GlobalMapper g2;
    const int a = g2.insert_wall(PolarSegmentd::from_segment(Segment2d(8.0, -1.0, 8.0, 1.0)), 10, 0);
    const int b = g2.insert_wall(PolarSegmentd::from_segment(Segment2d(8.0, 1.05, 8.0, 2.5)), 10, 0);
    HeightStage st(hc, 0.05, false);
    st.run(std::span<const HeightCell>(long_cells), SE2d(), 0, g2);
    const double low_a = st.tally(a).low_m, low_b = st.tally(b).low_m;
    REQUIRE(low_a > 1.0);
    REQUIRE(low_b > 0.5);
    // Frame 1 observes a again: the duplicate test then merges b (collinear, 5 cm gap) into it.
    LocalFusionResult obs;
    LocalWall w;
    w.line = PolarSegmentd::from_segment(Segment2d(8.0, -1.0, 8.0, 1.0));
    obs.walls.push_back(w);
    g2.run(obs, SE2d(), 1);
    REQUIRE(g2.last_merges().size() == 1);
    CHECK(g2.last_merges()[0] == std::make_pair(a, b));
    st.run(HeightCells{}, SE2d(), 1, g2);  // no cells: the bookkeeping only
    CHECK(st.tally(a).low_m == Approx(low_a + low_b));
    CHECK(st.tally(b).low_m == 0.0);
  }
  // The pipeline's 2D path measures nothing.
  PipelineConfig pc;
  pc.height.enabled = true;
  Pipeline pipe(pc);
  std::vector<Vec2f> scan;
  for (double y = -2; y <= 2; y += 0.01) scan.emplace_back(5.f, float(y));
  for (int f = 0; f < 6; ++f) pipe.process_2d(std::span<const Vec2f>(scan));
  for (const auto& w : pipe.map().walls) CHECK((w.tall_m == 0.0 && w.low_m == 0.0));
}

TEST_CASE("height evidence equals a brute-force scan of the 3 cells across the line (signs, zero crossings)", "[height]") {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> xy(-3.f, 3.f), z(-0.3f, 1.6f);
  std::uniform_real_distribution<double> u(-3.0, 3.0);
  HeightEvidenceConfig hc;
  hc.min_returns = 2;
  hc.window_m = 0.3;
  for (int trial = 0; trial < 30; ++trial) {
    std::vector<Vec3f> cloud;
    for (int i = 0; i < (trial % 2 ? 3000 : 6000); ++i) cloud.emplace_back(xy(rng), xy(rng), z(rng));  // std::sort / radix
    FlattenConfig fc;
    fc.sensor_fov_up_rad = 0.3;
    fc.min_range_m = 0.0;
    Flattener<float> fl(fc, collect(1.6));
    std::vector<Vec2f> flat;
    const HeightCells indexed = fl.run(std::span<const Vec3f>(cloud), flat).cells;  // with its column index
    const std::vector<HeightCell> cells = copy_cells(indexed);
    const double cm = fc.vertical_cell_m;
    // Brute force: every cell whose (cx, cy) is within one of the sample's.
    auto brute = [&](const Segment2d& seg) {
      HeightEvidence e;
      const double len = seg.length();
      if (!(len > 0)) return e;
      const int n = std::max(1, int(len / hc.step_m));
      std::vector<float> top(n, -INFINITY), vis(n, -INFINITY);
      std::vector<std::uint64_t> cnt(n, 0);
      for (int k = 0; k < n; ++k) {
        const Vec2d p = seg.p1 + (seg.p2 - seg.p1) * ((k + 0.5) / n);
        const long sx = long(std::floor(p.x() * (1.0 / cm))), sy = long(std::floor(p.y() * (1.0 / cm)));  // as the grid
        for (const auto& c : cells) {
          const long cx = long(std::int64_t(c.key >> 32) - 2147483648LL), cy = long(std::int64_t(c.key & 0xffffffff) - 2147483648LL);
          const bool along_x = std::abs(seg.p2.x() - seg.p1.x()) >= std::abs(seg.p2.y() - seg.p1.y());
          if (along_x ? (cx == sx && std::abs(cy - sy) <= 1) : (cy == sy && std::abs(cx - sx) <= 1)) {
            top[k] = std::max(top[k], c.top_m);
            vis[k] = std::max(vis[k], c.visible_top_m);
            cnt[k] += c.count;
          }
        }
      }
      const int half = std::max(0, int(std::lround(0.5 * hc.window_m / (len / n))));
      for (int k = 0; k < n; ++k) {
        if (top[k] == -INFINITY) continue;
        float t = -INFINITY, v = INFINITY;
        std::uint64_t r = 0;
        for (int j = std::max(0, k - half); j <= std::min(n - 1, k + half); ++j) {
          if (top[j] == -INFINITY) continue;
          t = std::max(t, top[j]);
          v = std::min(v, vis[j]);
          r += cnt[j];
        }
        if (t >= hc.z_top_m - hc.tolerance_m)
          e.tall_m += len / n;
        else if (r >= std::uint64_t(hc.min_returns) && t < v - hc.tolerance_m - hc.margin_m)
          e.low_m += len / n;
      }
      return e;
    };
    for (int s = 0; s < 20; ++s) {
      // Segments through and around the origin, vertical and horizontal ones included.
      Segment2d seg(u(rng), u(rng), u(rng), u(rng));
      if (s % 5 == 0) seg = Segment2d(seg.p1.x(), -2.0, seg.p1.x(), 2.0);  // vertical
      if (s % 5 == 1) seg = Segment2d(-2.0, 0.0, 2.0, 0.0);               // through the origin, on cy = 0
      if (s % 5 == 2) seg = Segment2d(2.0, -0.01, -2.0, 0.01);            // crosses y = 0 (cy −1 / 0)
      const HeightEvidence a = measure_height_evidence(std::span<const HeightCell>(cells), cm, seg, hc);  // search all
      const HeightEvidence ai = measure_height_evidence(indexed, cm, seg, hc);  // column index
      const HeightEvidence b = brute(seg);
      REQUIRE(a.tall_m == Approx(b.tall_m).margin(1e-9));
      REQUIRE(a.low_m == Approx(b.low_m).margin(1e-9));
      REQUIRE(ai.tall_m == Approx(b.tall_m).margin(1e-9));
      REQUIRE(ai.low_m == Approx(b.low_m).margin(1e-9));
    }
  }
}

namespace {
/// Returns on the vertical face y = y0 (|x - x0| ≤ half_w) of an object of height `top`.
void add_face_y(std::vector<Vec3f>& pts, double y0, double x0, double half_w, double top) {
  for (double x = x0 - half_w; x <= x0 + half_w + 1e-9; x += 0.01)
    for (int k = 0; k <= 64; ++k) {
      const double z = std::hypot(x, y0) * std::tan(kPhiUp * k / 64.0);
      if (z <= top) pts.emplace_back(float(x), float(y0), float(z));
    }
}
}  // namespace

TEST_CASE("clutter corner rule: a no-evidence face meeting a firmly low face at a corner is withheld", "[height]") {
  // A car's front at x = 8 (|y| ≤ 1, 0.8 m above the sensor, seen from the
  // origin: low). Around it, walls the height test says nothing about
  // (inserted after the evidence) and one with tall evidence:
  //  A  the flank from the front's end (8, 1) towards +x: withheld;
  //  B  collinear with the front, beyond its end: kept (not a corner);
  //  C  perpendicular at the other end (towards -x) but 5.9 m long: kept (longer than an object);
  //  D  meets the front's middle, not an end: kept;
  //  E  the other flank, with tall evidence of its own: kept.
  std::vector<Vec3f> pts;
  add_face(pts, 8.0, 0.0, 1.0, 0.8);
  add_face_y(pts, -1.1, 9.1, 0.95, 3.0);  // E's face, 3 m tall
  FlattenConfig fc;
  fc.sensor_fov_up_rad = kPhiUp;
  const auto cells = cells_of(pts, 1.6, fc);
  HeightEvidenceConfig hc;
  hc.every_n_frames = 1;
  HeightStage hs(hc, 0.05, false);
  const auto build = [&](std::map<char, int>& ids) {
    auto gm = std::make_unique<GlobalMapper>();
    hs.reset();
    const auto ins = [&](Segment2d s) { return gm->insert_wall(PolarSegmentd::from_segment(s), 10, 0); };
    ids['F'] = ins(Segment2d(8.0, -1.0, 8.0, 1.0));
    ids['E'] = ins(Segment2d(8.15, -1.1, 10.05, -1.1));
    for (int f = 0; f < 3; ++f) hs.run(std::span<const HeightCell>(cells), SE2d(), f, *gm);
    ids['A'] = ins(Segment2d(8.1, 1.05, 10.5, 1.05));
    ids['B'] = ins(Segment2d(8.0, 1.2, 8.0, 3.0));
    ids['C'] = ins(Segment2d(7.9, -1.05, 2.0, -1.05));
    ids['D'] = ins(Segment2d(5.0, 0.0, 7.9, 0.0));
    return gm;
  };
  const auto kept = [](const StructuralMap& m, int id) { return m.find_wall(id) != nullptr; };
  {
    std::map<char, int> ids;
    const auto gm = build(ids);
    StructuralMap raw = gm->tracked_map(false);
    hs.annotate(raw);
    REQUIRE(raw.find_wall(ids['F']) != nullptr);
    CHECK(raw.find_wall(ids['F'])->low_m > 1.5);  // firm: above corner_min_low_m
    CHECK(raw.find_wall(ids['E'])->tall_m > 0.0);
    CHECK(raw.find_wall(ids['A'])->tall_m == 0.0);
    const StructuralMap m = test::output_map(*gm, hs);
    CHECK_FALSE(kept(m, ids['F']));
    CHECK_FALSE(kept(m, ids['A']));
    CHECK(kept(m, ids['B']));
    CHECK(kept(m, ids['C']));
    CHECK(kept(m, ids['D']));
    CHECK(kept(m, ids['E']));
    CHECK(m.clutter_ids == std::vector<int>{std::min(ids['F'], ids['A']), std::max(ids['F'], ids['A'])});
  }
  {  // corner_gap_m = 0: the rule is off; a source below corner_min_low_m does not spread.
    for (int variant = 0; variant < 2; ++variant) {
      PostProcessConfig cfg;
      if (variant == 0) cfg.clutter.corner_gap_m = 0.0;
      else cfg.clutter.corner_min_low_m = 100.0;
      std::map<char, int> ids;
      const auto gm = build(ids);
      const StructuralMap m = test::output_map(*gm, hs, cfg);
      CHECK_FALSE(kept(m, ids['F']));
      CHECK(kept(m, ids['A']));
      CHECK(m.clutter_ids == std::vector<int>{ids['F']});
    }
  }
  {  // Bad values are named errors.
    ClutterConfig cc;
    cc.corner_gap_m = -0.1;
    CHECK_THROWS_WITH(cc.validate(), bvt::Contains("corner_gap_m"));
    cc = {};
    cc.corner_min_angle_rad = 2.0;
    CHECK_THROWS_WITH(cc.validate(), bvt::Contains("corner_min_angle_rad"));
    cc = {};
    cc.corner_min_low_m = std::nan("");
    CHECK_THROWS_WITH(cc.validate(), bvt::Contains("corner_min_low_m"));
  }
}

TEST_CASE("height evidence: a wall seen under a lintel is not low with the occlusion-aware top; a car still is",
          "[height]") {
  // R2V plan 0009: an alcove's back wall seen from 8 m through a door. The
  // door's lintel, 0.3 m in front of the wall, stops every ray above 1.35 m
  // (sensor frame), so the wall's highest return is 8 / 7.7 · 1.35 = 1.40 m
  // while r·tan φ_up = 1.59 m: "stops short", although the sensor never saw
  // higher. occluder_gap_m > 0 caps the visible top where something nearer
  // returned above the cell's top in its azimuth.
  FlattenConfig fc;
  fc.z_max_m = 1.2;
  fc.sensor_fov_up_rad = kPhiUp;
  const double xw = 8.0, xl = 7.7, lintel_lo = 1.35, lintel_hi = 1.6;
  std::vector<Vec3f> door;
  for (double y = -0.3; y <= 0.3 + 1e-9; y += 0.01)
    for (int k = 0; k <= 64; ++k) {
      const double t = std::tan(kPhiUp * k / 64.0);  // ray z / range
      const double r_l = std::hypot(xl, y * xl / xw), r_w = std::hypot(xw, y);
      if (r_l * t >= lintel_lo && r_l * t <= lintel_hi)
        door.emplace_back(float(xl), float(y * xl / xw), float(r_l * t));  // the lintel's underside and face
      else if (r_l * t < lintel_lo)
        door.emplace_back(float(xw), float(y), float(r_w * t));  // under the lintel: the wall behind
    }
  std::vector<Vec3f> car;  // a 0.8 m-high face at 8 m with nothing above it
  add_face(car, 8.0, 0.0, 0.3, 0.8);
  HeightEvidenceConfig hc;
  const Segment2d wall(xw, -0.3, xw, 0.3);
  auto evidence = [&](const std::vector<Vec3f>& cloud, double gap) {
    Flattener<float> fl(fc, collect(hc.z_top_m, gap));
    std::vector<Vec2f> out;
    const std::vector<HeightCell> cells = copy_cells(fl.run(std::span<const Vec3f>(cloud), out).cells);
    return measure_height_evidence(std::span<const HeightCell>(cells), fc.vertical_cell_m, wall, hc);
  };
  const HeightEvidence plain = evidence(door, 0.0), aware = evidence(door, 0.2);
  CHECK(plain.low_m > 0.4);  // the old test calls the wall low
  CHECK(aware.low_m == 0.0);
  CHECK(aware.tall_m == 0.0);  // undecided: the sensor did not see its top
  CHECK(evidence(car, 0.2).low_m == Approx(evidence(car, 0.0).low_m));
  CHECK(evidence(car, 0.2).low_m > 0.4);
  CHECK_THROWS_WITH(Flattener<float>(fc, collect(1.6, -0.1)), bvt::Contains("occluder_gap_m"));
  // Elevations far outside the grid (fuzz_pipeline: tan φ ~ 1e21) are clamped, not cast out of range.
  {
    FlattenConfig wide = fc;
    wide.min_range_m = 0.0;
    wide.max_range_m = 1e7;
    wide.z_min_m = -1e30;
    Flattener<float> steep(wide, collect(1e30, 0.2));
    std::vector<Vec3f> odd = {{1e-5f, 0.f, 1e16f}, {1e-5f, 1e-5f, -1e16f}, {3.f, 0.f, 0.5f}};
    std::vector<Vec2f> out;
    std::size_t n_cells = 0;
    CHECK_NOTHROW(n_cells = steep.run(std::span<const Vec3f>(odd), out).cells.cells.size());
    CHECK(n_cells == 2);  // the two steep points share the cell at the origin
  }
  HeightEvidenceConfig bad;
  bad.occluder_gap_m = std::nan("");
  CHECK_THROWS_WITH(bad.validate(), bvt::Contains("occluder_gap_m"));
}

TEST_CASE("first_below (the occlusion grid's block-skipping scan) agrees with a linear scan", "[height][property]") {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(0.f, 10.f);
  for (int trial = 0; trial < 2000; ++trial) {
    const int block = 1 + int(rng() % 9), nblk = 1 + int(rng() % 6), n = block * nblk;
    std::vector<float> bins(std::size_t(n), std::numeric_limits<float>::infinity());
    std::vector<float> blocks(static_cast<std::size_t>(nblk));
    for (int e = 0; e < n; ++e)
      if (rng() % 4 == 0) bins[std::size_t(e)] = u(rng);  // mostly empty, like the grid
    for (int b = 0; b < nblk; ++b)
      blocks[std::size_t(b)] = *std::min_element(bins.begin() + b * block, bins.begin() + (b + 1) * block);
    const int e0 = int(rng() % std::uint32_t(n)), e1 = int(rng() % std::uint32_t(n + 1)) - 1;  // e1 < e0 is empty
    const float near = u(rng);
    int expect = -1;
    for (int e = e0; e <= e1 && expect < 0; ++e)
      if (bins[std::size_t(e)] < near) expect = e;
    REQUIRE(first_below(bins.data(), blocks.data(), block, e0, e1, near) == expect);
  }
}

TEST_CASE("cell sort (radix above 4096 band points, std::sort below): points come out by cell key, then input order",
          "[height][property]") {
  std::mt19937 rng(5);
  for (const int n : {300, 3000, 4096, 6000, 40000}) {
    const float span = n > 10000 ? 12.f : 3.f;
    std::uniform_real_distribution<float> xy(-span, span), z(-0.5f, 2.0f);
    std::vector<Vec3f> cloud;
    for (int i = 0; i < n; ++i) cloud.emplace_back(xy(rng), xy(rng), z(rng));
    for (int i = 0; i < n / 10; ++i) cloud.push_back(cloud[std::size_t(rng() % std::uint32_t(n))]);  // shared cells, ties
    FlattenConfig fc;
    fc.min_range_m = 0.0;
    Flattener<float> fl(fc, collect(1.6));
    std::vector<Vec2f> out;
    fl.run(std::span<const Vec3f>(cloud), out);
    // Oracle: the 2D-band points, stable-sorted by cell key (every cell with a 2D-band return is kept here).
    std::vector<std::pair<std::uint64_t, std::size_t>> want;
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      const Vec3f& p = cloud[i];
      const double r = std::hypot(double(p.x()), double(p.y()));
      if (p.z() >= fc.z_min_m && p.z() <= fc.z_max_m && r <= fc.max_range_m) want.emplace_back(fl.cell_key(p.x(), p.y()), i);
    }
    std::stable_sort(want.begin(), want.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    REQUIRE(out.size() == want.size());
    for (std::size_t k = 0; k < out.size(); ++k) {
      const Vec3f& p = cloud[want[k].second];
      REQUIRE(out[k].x() == p.x());
      REQUIRE(out[k].y() == p.y());
    }
  }
}
