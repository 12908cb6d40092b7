// Evaluation metrics: hand-computed cases, the sampled coverage against a
// brute-force and an analytic oracle, and the gt.json/map.json reader.
#include <algorithm>
#include <Eigen/Geometry>
#include "catch.hpp"
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "bevstruct/eval/metrics.hpp"
#include "bevstruct/io/gt_json.hpp"

using namespace bevstruct;

template class bevstruct::Evaluator<double>;
template class bevstruct::Evaluator<float>;
template class bevstruct::detail::StaticSegmentGrid<double>;
template class bevstruct::detail::StaticSegmentGrid<float>;

namespace {

using Cfg = Evaluatord::Config;

Cfg cfg_of(double dist_m, double angle_deg) {
  Cfg c;
  c.distance_tol_m = dist_m;
  c.angle_tol_rad = deg2rad(angle_deg);
  c.column_distance_tol_m = dist_m;
  return c;
}

// A 10 × 6 m room and two columns.
StructureSetd room() {
  StructureSetd s;
  s.walls = {Segment2d(0, 0, 10, 0), Segment2d(10, 0, 10, 6), Segment2d(10, 6, 0, 6), Segment2d(0, 6, 0, 0)};
  s.columns = {{Vec2d(3, 3), 0.2}, {Vec2d(7, 3), 0.25}};
  return s;
}

StructureSetd shifted(const StructureSetd& s, const Vec2d& d) {
  StructureSetd o = s;
  for (auto& w : o.walls) w = Segment2d(w.p1 + d, w.p2 + d);
  for (auto& c : o.columns) c.center_m += d;
  return o;
}

// Sampling error: at most one piece per end of each covered interval.
constexpr double kStep = 0.01;

}  // namespace

TEST_CASE("eval: a perfect map scores 1 at both tolerances", "[eval]") {
  const auto gt = room();
  for (const Cfg& c : {Cfg::strict(), Cfg::loose()}) {
    const auto r = evaluate(gt, gt, c);
    CHECK(r.walls.recall == Approx(1.0));
    CHECK(r.walls.precision == Approx(1.0));
    CHECK(r.walls.f1 == Approx(1.0));
    CHECK(r.walls.distance_error_m == Approx(0.0).margin(1e-12));
    CHECK(r.walls.angle_error_rad == Approx(0.0).margin(1e-12));
    CHECK(r.walls.gt_length_m == Approx(32.0));
    CHECK(r.walls.duplicate_pred_length_m == 0.0);
    CHECK(r.wall_matches.size() == 4);
    CHECK(r.columns.precision == 1.0);
    CHECK(r.columns.recall == 1.0);
    CHECK(r.columns.center_error_m == Approx(0.0).margin(1e-12));
    REQUIRE(r.gt_covered.size() == 4);
    for (const auto& iv : r.gt_covered) {
      CHECK(iv.s0_m == 0.0);
      CHECK(iv.s1_m == Approx(gt.walls[iv.wall].length()));
    }
    CHECK(r.pred_duplicate.empty());
  }
}

TEMPLATE_TEST_CASE("eval: perfect map in float and double", "[eval]", float, double) {
  std::vector<Segment2<TestType>> gt = {Segment2<TestType>(0, 0, 4, 0), Segment2<TestType>(4, 0, 4, 3)};
  Evaluator<TestType> ev;
  const auto r = ev.run(std::span<const Segment2<TestType>>(gt), std::span<const Segment2<TestType>>(gt));
  CHECK(r.walls.f1 == Approx(1.0).epsilon(1e-5));
}

TEST_CASE("eval: a shifted map, by hand", "[eval]") {
  const auto gt = room();
  // Shift by 5 cm in x: the 10 m walls slide along themselves (overlap 9.95 m,
  // distance 0), the 6 m walls move 5 cm sideways (fully covered, distance 0.05).
  {
    const auto pred = shifted(gt, Vec2d(0.05, 0));
    for (const Cfg& c : {Cfg::strict(), Cfg::loose()}) {
      const auto r = evaluate(pred, gt, c);
      const double covered = 2 * 9.95 + 2 * 6.0;
      CHECK(r.walls.recall == Approx(covered / 32.0).margin(4 * kStep / 32));
      CHECK(r.walls.precision == Approx(covered / 32.0).margin(4 * kStep / 32));
      CHECK(r.walls.distance_error_m == Approx(2 * 6.0 * 0.05 / covered).margin(1e-3));
      CHECK(r.walls.angle_error_rad == Approx(0.0).margin(1e-12));
      CHECK(r.columns.recall == 1.0);
      CHECK(r.columns.center_error_m == Approx(0.05));
    }
  }
  // Shift by 20 cm: beyond the strict gate for the 6 m walls and the columns.
  {
    const auto pred = shifted(gt, Vec2d(0.20, 0));
    const auto strict = evaluate(pred, gt, Cfg::strict());
    CHECK(strict.walls.recall == Approx(2 * 9.8 / 32).margin(4 * kStep / 32));
    CHECK(strict.walls.distance_error_m == Approx(0.0).margin(1e-12));
    CHECK(strict.columns.recall == 0.0);
    CHECK(strict.columns.precision == 0.0);
    CHECK(std::isnan(strict.columns.center_error_m));
    const auto loose = evaluate(pred, gt, Cfg::loose());
    const double covered = 2 * 9.8 + 2 * 6.0;
    CHECK(loose.walls.recall == Approx(covered / 32).margin(4 * kStep / 32));
    CHECK(loose.walls.distance_error_m == Approx(2 * 6.0 * 0.2 / covered).margin(1e-3));
    CHECK(loose.columns.recall == 1.0);
    CHECK(loose.columns.center_error_m == Approx(0.2));
  }
}

TEST_CASE("eval: half-length walls are credited for what they cover", "[eval]") {
  StructureSetd gt;
  gt.walls = {Segment2d(0, 0, 4, 0)};
  SECTION("a prediction over half of the wall") {
    StructureSetd pred;
    pred.walls = {Segment2d(0, 0.02, 2, 0.02)};
    const auto r = evaluate(pred, gt, Cfg::strict());
    CHECK(r.walls.recall == Approx(0.5).margin(kStep / 4));
    CHECK(r.walls.precision == Approx(1.0));
    CHECK(r.walls.f1 == Approx(2 * 0.5 / 1.5).margin(0.01));
    CHECK(r.walls.distance_error_m == Approx(0.02));
    REQUIRE(r.gt_covered.size() == 1);
    CHECK(r.gt_covered[0].s0_m == 0.0);
    CHECK(r.gt_covered[0].s1_m == Approx(2.0).margin(kStep));
  }
  SECTION("a long prediction of which only half lies over the wall") {
    StructureSetd pred;
    pred.walls = {Segment2d(10, 0, 2, 0)};  // 8 m, reversed, 2 m over the wall
    const auto r = evaluate(pred, gt, Cfg::strict());
    CHECK(r.walls.recall == Approx(0.5).margin(kStep / 4));
    CHECK(r.walls.precision == Approx(2.0 / 8.0).margin(kStep / 8));
    CHECK(r.walls.matched_pred_length_m == Approx(2.0).margin(kStep));
    REQUIRE(r.pred_matched.size() == 1);
    // Arc length from the prediction's p1 = (10, 0): the matched part is s ∈ [6, 8].
    CHECK(r.pred_matched[0].s0_m == Approx(6.0).margin(kStep));
    CHECK(r.pred_matched[0].s1_m == Approx(8.0));
  }
}

TEST_CASE("eval: a duplicated wall is counted once", "[eval]") {
  StructureSetd gt;
  gt.walls = {Segment2d(0, 0, 4, 0)};
  SECTION("two identical predictions") {
    StructureSetd pred;
    pred.walls = {Segment2d(0, 0, 4, 0), Segment2d(0, 0.01, 4, 0.01)};
    const auto r = evaluate(pred, gt, Cfg::loose());
    CHECK(r.walls.recall == Approx(1.0));
    CHECK(r.walls.precision == Approx(0.5));
    CHECK(r.walls.f1 == Approx(2 * 0.5 / 1.5));
    CHECK(r.walls.duplicate_pred_length_m == Approx(4.0));
    CHECK(r.pred_duplicate.size() == 1);
    CHECK(r.wall_matches.size() == 1);
  }
  SECTION("two overlapping predictions: the overlap is credited once") {
    StructureSetd pred;
    pred.walls = {Segment2d(0, 0, 3, 0), Segment2d(1, 0, 4, 0)};
    const auto r = evaluate(pred, gt, Cfg::loose());
    CHECK(r.walls.recall == Approx(1.0));
    CHECK(r.walls.matched_pred_length_m == Approx(4.0).margin(2 * kStep));
    CHECK(r.walls.duplicate_pred_length_m == Approx(2.0).margin(2 * kStep));
    CHECK(r.walls.precision == Approx(4.0 / 6.0).margin(kStep));
  }
}

TEST_CASE("eval: a rotated wall, by hand", "[eval]") {
  StructureSetd gt;
  gt.walls = {Segment2d(0, 0, 4, 0)};
  auto rotated = [](double deg) {
    const double a = deg2rad(deg);
    const Vec2d mid(2, 0), h(2 * std::cos(a), 2 * std::sin(a));
    StructureSetd p;
    p.walls = {Segment2d(mid - h, mid + h)};
    return p;
  };
  // 3°: outside the strict 2° gate; inside the loose one, where every point
  // is within 2·sin 3° = 0.105 m < 0.30 m of the other line.
  const auto strict = evaluate(rotated(3), gt, Cfg::strict());
  CHECK(strict.walls.f1 == 0.0);
  CHECK(std::isnan(strict.walls.angle_error_rad));
  const auto loose = evaluate(rotated(3), gt, Cfg::loose());
  CHECK(loose.walls.recall == Approx(1.0));
  CHECK(loose.walls.precision == Approx(1.0));
  CHECK(loose.walls.angle_error_rad == Approx(deg2rad(3.0)));
  CHECK(loose.walls.distance_error_m == Approx(0.0).margin(1e-3));
  // 4° with gates (0.10 m, 5°): a point s metres from the pivot is |s| sin 4°
  // from the other line, so |s| ≤ 0.1 / sin 4° = 1.4336 m is matched on both sides.
  const auto partial = evaluate(rotated(4), gt, cfg_of(0.10, 5));
  const double frac = 2 * 0.1 / std::sin(deg2rad(4.0)) / 4.0;
  CHECK(partial.walls.recall == Approx(frac).margin(2 * kStep / 4));
  CHECK(partial.walls.precision == Approx(frac).margin(2 * kStep / 4));
  CHECK(partial.walls.angle_error_rad == Approx(deg2rad(4.0)));
  CHECK(partial.walls.distance_error_m == Approx(0.0).margin(2e-3));
}

TEST_CASE("eval: empty prediction and empty ground truth", "[eval]") {
  const auto gt = room();
  const StructureSetd empty;
  {
    const auto r = evaluate(empty, gt, Cfg::loose());
    CHECK(r.walls.recall == 0.0);
    CHECK(r.walls.precision == 1.0);  // 0/0 := 1: nothing wrong was predicted
    CHECK(r.walls.f1 == 0.0);
    CHECK(std::isnan(r.walls.distance_error_m));
    CHECK(r.columns.recall == 0.0);
    CHECK(r.columns.f1 == 0.0);
    CHECK(r.gt_covered.empty());
  }
  {
    const auto r = evaluate(gt, empty, Cfg::loose());
    CHECK(r.walls.recall == 1.0);  // 0/0 := 1
    CHECK(r.walls.precision == 0.0);
    CHECK(r.walls.f1 == 0.0);
    CHECK(r.columns.precision == 0.0);
    CHECK(r.pred_matched.empty());
  }
  {
    const auto r = evaluate(empty, empty, Cfg::loose());
    CHECK(r.walls.f1 == 1.0);
    CHECK(r.columns.f1 == 1.0);
  }
}

TEST_CASE("eval: columns are matched one to one by centre distance", "[eval]") {
  StructureSetd gt, pred;
  gt.columns = {{Vec2d(0, 0), 0.2}, {Vec2d(5, 0), 0.2}};
  pred.columns = {{Vec2d(0.06, 0), 0.3}, {Vec2d(0.05, 0), 0.25}, {Vec2d(5.5, 0), 0.2}};
  const auto r = evaluate(pred, gt, Cfg::strict());
  CHECK(r.columns.n_matched == 1);
  CHECK(r.columns.precision == Approx(1.0 / 3));
  CHECK(r.columns.recall == Approx(0.5));
  CHECK(r.columns.center_error_m == Approx(0.05));
  CHECK(r.columns.radius_error_m == Approx(0.05));
  REQUIRE(r.column_matches.size() == 1);
  CHECK(r.column_matches[0].pred == 1);
  CHECK(r.column_matches[0].gt == 0);
}

TEST_CASE("eval: degenerate walls count nothing and bad input throws", "[eval]") {
  StructureSetd gt, pred;
  gt.walls = {Segment2d(0, 0, 4, 0), Segment2d(1, 1, 1, 1)};
  pred.walls = {Segment2d(0, 0, 4, 0), Segment2d(2, 2, 2, 2)};
  const auto r = evaluate(pred, gt, Cfg::loose());
  CHECK(r.walls.f1 == Approx(1.0));
  pred.walls.push_back(Segment2d(0, 0, std::nan(""), 1));
  CHECK_THROWS_AS(evaluate(pred, gt, Cfg::loose()), Error);
  CHECK_THROWS_WITH(evaluate(pred, gt, Cfg::loose()), bvt::Contains("prediction walls[2]"));
  pred.walls.pop_back();
  pred.columns = {{Vec2d(0, 0), -1.0}};
  CHECK_THROWS_WITH(evaluate(pred, gt, Cfg::loose()), bvt::Contains("radius"));
  Cfg c;
  c.angle_tol_rad = 2.0;
  CHECK_THROWS_WITH(Evaluatord(c), bvt::Contains("angle_tol_rad"));
  c = Cfg{};
  c.sample_step_m = 0.0;
  CHECK_THROWS_WITH(Evaluatord(c), bvt::Contains("sample_step_m"));
  c = Cfg{};
  c.distance_tol_m = -1;
  CHECK_THROWS_WITH(Evaluatord(c), bvt::Contains("distance_tol_m"));
}

namespace {

// Brute-force oracle of the GT coverage: every piece against every
// prediction, with the same pieces as the documented rule.
std::vector<double> brute_force_covered(const std::vector<Segment2d>& pred, const std::vector<Segment2d>& gt,
                                        const Cfg& c) {
  std::vector<double> out(gt.size(), 0.0);
  for (std::size_t g = 0; g < gt.size(); ++g) {
    const double L = gt[g].length();
    const int n = Evaluatord::piece_count(L, c.sample_step_m);
    if (n == 0) continue;
    const double h = L / n;
    const Vec2d t = (gt[g].p2 - gt[g].p1) / L;
    for (int i = 0; i < n; ++i) {
      const Vec2d q = gt[g].p1 + (i + 0.5) * h * t;
      for (const auto& p : pred) {
        if (p.length() <= 0 || line_angle_diff(p, gt[g]) > c.angle_tol_rad) continue;
        // covered iff the projection lies inside p and the perpendicular distance is within the gate
        const Vec2d d = p.p2 - p.p1;
        const double u = (q - p.p1).dot(d) / d.squaredNorm();
        if (u >= 0 && u <= 1 && point_line_distance(q, p) <= c.distance_tol_m) {
          out[g] += h;
          break;
        }
      }
    }
  }
  return out;
}

// Analytic coverage: for each prediction, the interval of GT arc length s at
// which the GT point lies within the gate of the prediction (the distance to
// a line is affine in s, the projection is affine in s), then their union.
std::vector<double> analytic_covered(const std::vector<Segment2d>& pred, const std::vector<Segment2d>& gt,
                                     const Cfg& c, std::vector<int>& n_intervals) {
  std::vector<double> out(gt.size(), 0.0);
  n_intervals.assign(gt.size(), 0);
  for (std::size_t g = 0; g < gt.size(); ++g) {
    const double L = gt[g].length();
    if (L <= 0) continue;
    const Vec2d t = (gt[g].p2 - gt[g].p1) / L;
    std::vector<std::pair<double, double>> iv;
    for (const auto& p : pred) {
      const double Lp = p.length();
      if (Lp <= 0 || line_angle_diff(p, gt[g]) > c.angle_tol_rad) continue;
      const Vec2d tp = (p.p2 - p.p1) / Lp;
      const Vec2d np(-tp.y(), tp.x());
      double lo = 0, hi = L;
      // constraint a + b·s within [lo_c, hi_c]
      auto clip = [&](double a, double b, double lo_c, double hi_c) {
        if (std::abs(b) < 1e-15) {
          if (a < lo_c || a > hi_c) hi = -1;
          return;
        }
        double s0 = (lo_c - a) / b, s1 = (hi_c - a) / b;
        if (s0 > s1) std::swap(s0, s1);
        lo = std::max(lo, s0);
        hi = std::min(hi, s1);
      };
      const Vec2d w0 = gt[g].p1 - p.p1;
      clip(tp.dot(w0), tp.dot(t), 0.0, Lp);
      clip(np.dot(w0), np.dot(t), -c.distance_tol_m, c.distance_tol_m);
      if (hi > lo) iv.push_back({lo, hi});
    }
    std::sort(iv.begin(), iv.end());
    double cur0 = -1, cur1 = -1;
    for (const auto& [a, b] : iv) {
      if (a > cur1) {
        if (cur1 > cur0) {
          out[g] += cur1 - cur0;
          ++n_intervals[g];
        }
        cur0 = a;
        cur1 = b;
      } else {
        cur1 = std::max(cur1, b);
      }
    }
    if (cur1 > cur0) {
      out[g] += cur1 - cur0;
      ++n_intervals[g];
    }
  }
  return out;
}

}  // namespace

TEST_CASE("eval: sampled coverage equals the brute-force oracle and the analytic union", "[eval]") {
  std::mt19937 rng(GENERATE(1u, 2u, 3u, 4u, 5u));
  std::uniform_real_distribution<double> pos(-15, 15), len(0.5, 8), ang(-kPi<double>, kPi<double>);
  std::normal_distribution<double> jitter(0, 0.08), tilt(0, deg2rad(2.5));
  std::vector<Segment2d> gt, pred;
  for (int i = 0; i < 40; ++i) {
    const Vec2d a(pos(rng), pos(rng));
    const double th = ang(rng), l = len(rng);
    gt.emplace_back(a, a + l * Vec2d(std::cos(th), std::sin(th)));
  }
  gt.emplace_back(Vec2d(0, -3), Vec2d(0, 3));  // vertical
  gt.emplace_back(Vec2d(-2, 0), Vec2d(2, 0));  // through the origin
  for (const auto& g : gt) {
    // 0–3 noisy, rotated, partial predictions per wall, plus clutter.
    const int k = int(rng() % 4);
    for (int j = 0; j < k; ++j) {
      const double th = tilt(rng);
      const Vec2d mid = g.midpoint() + Vec2d(jitter(rng), jitter(rng));
      const double l = g.length() * std::uniform_real_distribution<double>(0.2, 1.3)(rng);
      const Vec2d d = Eigen::Rotation2Dd(th) * g.direction();
      const Vec2d off = std::uniform_real_distribution<double>(-0.4, 0.4)(rng) * g.length() * g.direction();
      pred.emplace_back(mid + off - 0.5 * l * d, mid + off + 0.5 * l * d);
    }
  }
  for (int i = 0; i < 30; ++i) {
    const Vec2d a(pos(rng), pos(rng));
    const double th = ang(rng);
    pred.emplace_back(a, a + len(rng) * Vec2d(std::cos(th), std::sin(th)));
  }
  for (const Cfg& c : {Cfg::strict(), Cfg::loose()}) {
    Evaluatord ev(c);
    const auto r = ev.run(std::span<const Segment2d>(pred), std::span<const Segment2d>(gt));
    const auto oracle = brute_force_covered(pred, gt, c);
    std::vector<int> nint;
    const auto exact = analytic_covered(pred, gt, c, nint);
    double total_oracle = 0;
    for (std::size_t g = 0; g < gt.size(); ++g) {
      INFO("wall " << g);
      CHECK(r.gt_covered_m[g] == Approx(oracle[g]).margin(1e-9));
      const double h = gt[g].length() / Evaluatord::piece_count(gt[g].length(), c.sample_step_m);
      CHECK(std::abs(r.gt_covered_m[g] - exact[g]) <= 2 * h * nint[g] + 1e-9);
      total_oracle += oracle[g];
    }
    CHECK(r.walls.covered_gt_length_m == Approx(total_oracle).margin(1e-9));
    // The intervals cover exactly the covered length.
    double iv_sum = 0;
    for (const auto& iv : r.gt_covered) iv_sum += iv.s1_m - iv.s0_m;
    CHECK(iv_sum == Approx(r.walls.covered_gt_length_m).margin(1e-6));
    // Precision and recall do not depend on the prediction order, and the
    // matched plus duplicate plus unmatched length is the predicted length.
    std::vector<Segment2d> rev(pred.rbegin(), pred.rend());
    const auto r2 = ev.run(std::span<const Segment2d>(rev), std::span<const Segment2d>(gt));
    CHECK(r2.walls.recall == Approx(r.walls.recall).margin(1e-12));
    CHECK(r2.walls.precision == Approx(r.walls.precision).margin(0.02));
    double unmatched = 0;
    for (std::size_t p = 0; p < pred.size(); ++p) unmatched += pred[p].length();
    unmatched -= r.walls.matched_pred_length_m + r.walls.duplicate_pred_length_m;
    CHECK(unmatched >= -1e-6);
    CHECK(r.walls.precision <= 1.0);
    CHECK(r.walls.recall <= 1.0);
  }
}

TEST_CASE("eval: precision of non-overlapping predictions equals a brute-force check", "[eval]") {
  // Without duplicates the claims never conflict, so each prediction's matched
  // length is its pieces that lie within the gate of some GT wall.
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-0.2, 0.2);
  std::vector<Segment2d> gt, pred;
  for (int i = 0; i < 20; ++i) {
    const double y = 2.0 * i;
    gt.emplace_back(Vec2d(0, y), Vec2d(6, y));
    pred.emplace_back(Vec2d(-1 + u(rng), y + u(rng)), Vec2d(5 + u(rng), y + u(rng)));
  }
  const Cfg c = Cfg::strict();
  Evaluatord ev(c);
  const auto r = ev.run(std::span<const Segment2d>(pred), std::span<const Segment2d>(gt));
  const auto oracle = brute_force_covered(gt, pred, c);  // roles swapped: GT covers prediction pieces
  for (std::size_t p = 0; p < pred.size(); ++p) {
    INFO("prediction " << p);
    CHECK(r.pred_matched_m[p] == Approx(oracle[p]).margin(1e-9));
  }
  CHECK(r.walls.duplicate_pred_length_m == 0.0);
}

namespace {

// A thick wall's two faces: the centre line offset by ±t/2 along its normal.
void append_faces(const Segment2d& s, double t, std::vector<Segment2d>& out) {
  const Vec2d n(-s.direction().y(), s.direction().x());
  out.emplace_back(s.p1 - 0.5 * t * n, s.p2 - 0.5 * t * n);
  out.emplace_back(s.p1 + 0.5 * t * n, s.p2 + 0.5 * t * n);
}

// Brute force of a thick prediction's matched length when no claim
// conflicts: its pieces of which either face point lies within the gate of
// some GT wall (projection inside, angle and distance gates).
std::vector<double> brute_force_thick_matched(const std::vector<Segment2d>& pred, const std::vector<double>& th,
                                              const std::vector<Segment2d>& gt, const Cfg& c) {
  std::vector<double> out(pred.size(), 0.0);
  for (std::size_t p = 0; p < pred.size(); ++p) {
    const double L = pred[p].length();
    const int n = Evaluatord::piece_count(L, c.sample_step_m);
    if (n == 0) continue;
    const double h = L / n;
    const Vec2d t = pred[p].direction(), nrm(-t.y(), t.x());
    for (int i = 0; i < n; ++i) {
      bool hit = false;
      for (const double sgn : {-1.0, 1.0}) {
        const Vec2d q = pred[p].p1 + (i + 0.5) * h * t + sgn * 0.5 * th[p] * nrm;
        for (const auto& g : gt) {
          if (line_angle_diff(pred[p], g) > c.angle_tol_rad) continue;
          const Vec2d d = g.p2 - g.p1;
          const double u = (q - g.p1).dot(d) / d.squaredNorm();
          if (u >= 0 && u <= 1 && point_line_distance(q, g) <= c.distance_tol_m) hit = true;
        }
      }
      if (hit) out[p] += h;
    }
  }
  return out;
}

}  // namespace

TEST_CASE("eval: a wall with a thickness is credited on either face", "[eval]") {
  // The two faces of a 0.25 m wall, and its centre line between them.
  const std::vector<Segment2d> faces{Segment2d(0, 0, 5, 0), Segment2d(0, 0.25, 5, 0.25)};
  const std::vector<Segment2d> centre{Segment2d(0, 0.125, 5, 0.125)};
  const std::vector<double> t25{0.25};
  Evaluatord strict(Cfg::strict());
  using SW = std::span<const Segment2d>;
  using SC = std::span<const Circle2d>;
  using ST = std::span<const double>;
  // A plain centre line lies on neither face: nothing at 0.10 m.
  auto r = strict.run(SW(centre), SW(faces));
  CHECK(r.walls.f1 == 0.0);
  // With its thickness it stands for both faces.
  r = strict.run(SW(centre), SW(faces), SC(), SC(), ST(t25));
  CHECK(r.walls.precision == Approx(1.0));
  CHECK(r.walls.recall == Approx(1.0));
  CHECK(r.walls.distance_error_m == Approx(0.0).margin(1e-9));
  CHECK(r.walls.duplicate_pred_length_m == 0.0);
  // When only one face was observed, the other face is not a false positive.
  const std::vector<Segment2d> one_face{faces[0]};
  r = strict.run(SW(centre), SW(one_face), SC(), SC(), ST(t25));
  CHECK(r.walls.precision == Approx(1.0));
  CHECK(r.walls.recall == Approx(1.0));
  // A line on the face with a wrong thickness puts its faces 0.25 m away.
  const std::vector<Segment2d> on_face{faces[0]};
  const std::vector<double> t50{0.5};
  r = strict.run(SW(on_face), SW(one_face), SC(), SC(), ST(t50));
  CHECK(r.walls.f1 == 0.0);
  // NaN and 0 are plain lines.
  const std::vector<double> t_nan{std::numeric_limits<double>::quiet_NaN()}, t0{0.0};
  CHECK(strict.run(SW(on_face), SW(one_face), SC(), SC(), ST(t_nan)).walls.f1 == Approx(1.0));
  CHECK(strict.run(SW(on_face), SW(one_face), SC(), SC(), ST(t0)).walls.f1 == Approx(1.0));
  // A thick ground-truth wall is covered by a prediction on either face.
  r = strict.run(SW(one_face), SW(centre), SC(), SC(), ST(), ST(t25));
  CHECK(r.walls.precision == Approx(1.0));
  CHECK(r.walls.recall == Approx(1.0));
  // A thin wall (both faces within the gate of one GT line) is credited once.
  const std::vector<double> t4{0.04};
  r = strict.run(SW(on_face), SW(one_face), SC(), SC(), ST(t4));
  REQUIRE(r.wall_matches.size() == 1);
  CHECK(r.wall_matches[0].matched_length_m == Approx(5.0).margin(kStep));
  // A second prediction on a face the thick wall already claimed is a duplicate.
  std::vector<Segment2d> both{centre[0], faces[1]};
  const std::vector<double> t_both{0.25, std::numeric_limits<double>::quiet_NaN()};
  r = strict.run(SW(both), SW(faces), SC(), SC(), ST(t_both));
  CHECK(r.walls.duplicate_pred_length_m == Approx(5.0).margin(kStep));
  CHECK(r.walls.recall == Approx(1.0));
}

TEST_CASE("eval: thick-wall coverage equals its two faces, and precision a brute-force check", "[eval]") {
  std::mt19937 rng(GENERATE(11u, 12u, 13u));
  std::uniform_real_distribution<double> pos(-12, 12), len(0.5, 6), ang(-kPi<double>, kPi<double>),
      thick(0.0, 0.4), jit(-0.15, 0.15);
  std::vector<Segment2d> gt, pred, expanded;
  std::vector<double> th;
  for (int i = 0; i < 30; ++i) {
    const Vec2d a(pos(rng), pos(rng));
    const double a0 = ang(rng), l = len(rng);
    gt.emplace_back(a, a + l * Vec2d(std::cos(a0), std::sin(a0)));
  }
  gt.emplace_back(Vec2d(0, -3), Vec2d(0, 3));  // vertical, through the origin
  for (const auto& g : gt) {
    const double t = thick(rng);
    const Vec2d n(-g.direction().y(), g.direction().x());
    const Vec2d off = (0.5 * t + jit(rng)) * n + jit(rng) * g.direction();
    pred.emplace_back(g.p1 + off, g.p2 + off);
    th.push_back(t);
  }
  for (std::size_t p = 0; p < pred.size(); ++p) append_faces(pred[p], th[p], expanded);
  for (const Cfg& c : {Cfg::strict(), Cfg::loose()}) {
    Evaluatord ev(c);
    const auto r = ev.run(std::span<const Segment2d>(pred), std::span<const Segment2d>(gt), {}, {},
                          std::span<const double>(th));
    // Recall: a GT piece is covered by a thick wall iff one of its faces covers it.
    const auto oracle = brute_force_covered(expanded, gt, c);
    for (std::size_t g = 0; g < gt.size(); ++g) {
      INFO("wall " << g);
      CHECK(r.gt_covered_m[g] == Approx(oracle[g]).margin(1e-9));
    }
  }
  // Precision, with GT walls far apart so that no claim conflicts.
  std::vector<Segment2d> gt2, pred2;
  std::vector<double> th2;
  for (int i = 0; i < 20; ++i) {
    const double y = 3.0 * i, t = thick(rng);
    gt2.emplace_back(Vec2d(0, y), Vec2d(6, y));
    pred2.emplace_back(Vec2d(-1 + jit(rng), y + 0.5 * t + jit(rng)), Vec2d(5 + jit(rng), y + 0.5 * t + jit(rng)));
    th2.push_back(t);
  }
  const Cfg c = Cfg::strict();
  Evaluatord ev(c);
  const auto r = ev.run(std::span<const Segment2d>(pred2), std::span<const Segment2d>(gt2), {}, {},
                        std::span<const double>(th2));
  const auto oracle = brute_force_thick_matched(pred2, th2, gt2, c);
  for (std::size_t p = 0; p < pred2.size(); ++p) {
    INFO("prediction " << p);
    CHECK(r.pred_matched_m[p] == Approx(oracle[p]).margin(1e-9));
  }
  CHECK(r.walls.duplicate_pred_length_m == 0.0);
}

TEST_CASE("eval: bad wall thicknesses are rejected by name", "[eval]") {
  const std::vector<Segment2d> w{Segment2d(0, 0, 1, 0)};
  Evaluatord ev(Cfg::strict());
  const std::vector<double> two{0.1, 0.1}, neg{-0.1}, inf{std::numeric_limits<double>::infinity()};
  using SW = std::span<const Segment2d>;
  CHECK_THROWS_WITH(ev.run(SW(w), SW(w), {}, {}, std::span<const double>(two)),
                    bvt::Contains("prediction wall thickness: 2 values for 1 walls"));
  CHECK_THROWS_WITH(ev.run(SW(w), SW(w), {}, {}, {}, std::span<const double>(neg)),
                    bvt::Contains("ground-truth wall thickness[0]"));
  CHECK_THROWS_AS(ev.run(SW(w), SW(w), {}, {}, std::span<const double>(inf)), Error);
  // The reader: "thickness" is read, null is unknown, a bad value is named.
  const auto s = parse_structure_json_text(
      R"({"walls": [{"p1": [0, 0], "p2": [1, 0], "thickness": 0.2}, {"p1": [0, 1], "p2": [1, 1], "thickness": null},
                    {"p1": [0, 2], "p2": [1, 2]}]})",
      "map.json");
  REQUIRE(s.wall_thickness_m.size() == 3);
  CHECK(s.wall_thickness_m[0] == 0.2);
  CHECK(std::isnan(s.wall_thickness_m[1]));
  CHECK(std::isnan(s.wall_thickness_m[2]));
  CHECK_THROWS_WITH(parse_structure_json_text(R"({"walls": [{"p1": [0, 0], "p2": [1, 0], "thickness": -1}]})", "m.json"),
                    bvt::Contains("walls[0].thickness"));
}

TEST_CASE("io: gt.json and map.json walls and columns", "[eval]") {
  const std::string gt =
      R"({"units": "m", "frame": "map", "walls": [{"p1": [0, 0], "p2": [4, 0.5]}],
          "columns": [{"center": [1, 2], "radius": 0.3}]})";
  const auto s = parse_structure_json_text(gt, "gt.json");
  REQUIRE(s.walls.size() == 1);
  CHECK(s.walls[0].p2.y() == 0.5);
  REQUIRE(s.columns.size() == 1);
  CHECK(s.columns[0].radius_m == 0.3);
  CHECK(s.frame == "map");
  const std::string map =
      R"({"frame": "map", "units": "m", "walls": [{"id": 7, "p1": [0, 0], "p2": [1, 0], "rho": 0.0, "alpha": 1.57,
          "hits": 12, "cov": [[0, 0], [0, 0]]}], "columns": [], "rooms": [{"id": 1, "polygon": [[0, 0]], "walls": [7]}]})";
  CHECK(parse_structure_json_text(map, "map.json").walls.size() == 1);
  CHECK(parse_structure_json_text("{}", "x").walls.empty());
  CHECK_THROWS_AS(parse_structure_json_text("[1]", "x"), IoError);
  CHECK_THROWS_AS(parse_structure_json_text("{not json", "x"), IoError);
  CHECK_THROWS_WITH(parse_structure_json_text(R"({"units": "cm"})", "gt.json"), bvt::Contains("units"));
  CHECK_THROWS_WITH(parse_structure_json_text(R"({"walls": [{"p1": [0, 0], "p2": [1]}]})", "gt.json"),
                    bvt::Contains("walls[0].p2"));
  CHECK_THROWS_WITH(parse_structure_json_text(R"({"columns": [{"center": [0, 0], "radius": -1}]})", "gt.json"),
                    bvt::Contains("columns[0].radius"));
  CHECK_THROWS_AS(read_structure_json("/nonexistent/gt.json"), IoError);
}
