// Generic DBSCAN: sklearn semantics on hand-made cases, every policy against
// the brute-force oracle on random inputs, and the segment metric's axioms.
#include "catch.hpp"
#include <array>
#include <random>

#include "bevstruct/cluster/dbscan.hpp"
#include "bevstruct/cluster/segment_metric.hpp"

using namespace bevstruct;

template class bevstruct::Dbscan<Vec2f, L2Metric, BruteForceQuery>;
template class bevstruct::Dbscan<Vec2d, L2Metric, PointGridQuery>;
template class bevstruct::Dbscan<Vec2d, L2Metric, PrecomputedQuery>;
template class bevstruct::Dbscan<PreparedSegment<float>, SegmentMetric<float>, SegmentGridQuery<float>>;
template class bevstruct::Dbscan<PreparedSegment<double>, SegmentMetric<double>, SegmentGridQuery<double>>;
template struct bevstruct::SegmentMetric<float>;
template struct bevstruct::SegmentMetric<double>;
template struct bevstruct::PreparedSegment<float>;
template struct bevstruct::PreparedSegment<double>;
template struct bevstruct::SegmentGridQuery<float>;
template struct bevstruct::SegmentGridQuery<double>;

namespace {

template <class T>
std::vector<Vec2<T>> on_x(std::initializer_list<double> xs) {
  std::vector<Vec2<T>> v;
  for (double x : xs) v.emplace_back(T(x), T(0));
  return v;
}

/// Independent oracle of sklearn's labelling written the textbook way
/// (breadth-first expansion, neighbourhoods from an explicit O(n²) scan):
/// it must agree with the CSR/DFS implementation on every input.
template <class Elem, class Metric>
std::vector<int> textbook_dbscan(const std::vector<Elem>& e, const Metric& m, double eps, int min_samples) {
  const std::size_t n = e.size();
  std::vector<std::vector<std::size_t>> nb(n);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < n; ++j)
      if (double(m(e[i], e[j])) <= eps) nb[i].push_back(j);
  std::vector<int> lab(n, kNoise);
  int c = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (lab[i] != kNoise || int(nb[i].size()) < min_samples) continue;
    std::vector<std::size_t> queue{i};
    lab[i] = c;
    for (std::size_t q = 0; q < queue.size(); ++q) {
      const std::size_t p = queue[q];
      if (int(nb[p].size()) < min_samples) continue;
      for (std::size_t j : nb[p])
        if (lab[j] == kNoise) {
          lab[j] = c;
          queue.push_back(j);
        }
    }
    ++c;
  }
  return lab;
}

template <class T>
std::vector<Vec2<T>> random_points(std::mt19937& rng, int n, double extent, int kind) {
  std::uniform_real_distribution<double> u(0.0, extent);
  std::vector<Vec2<T>> p(static_cast<std::size_t>(n));
  if (kind == 2) {  // all points equal
    for (auto& q : p) q = Vec2<T>(T(1.25), T(-3.5));
    return p;
  }
  for (auto& q : p) q = Vec2<T>(T(u(rng)), T(u(rng)));
  if (kind == 1)  // many exact duplicates
    for (int k = 0; k < n / 3; ++k) p[rng() % n] = p[rng() % n];
  return p;
}

/// Random segments designed to stress the segment index: near-collinear
/// fragments of a few lines, long segments at small angles (the infinite-line
/// Δd reaches far), perpendicular clutter, duplicates, or all equal.
template <class T>
std::vector<Segment2<T>> random_segments(std::mt19937& rng, int n, int kind) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<Segment2<T>> s;
  s.reserve(std::size_t(n));
  if (kind == 3) {
    for (int i = 0; i < n; ++i) s.emplace_back(T(0.5), T(0.5), T(1.5), T(0.75));
    return s;
  }
  const int nlines = 1 + n / 20;
  std::vector<std::array<double, 3>> lines;  // x, y, angle
  for (int l = 0; l < nlines; ++l) lines.push_back({u(rng) * 12, u(rng) * 12, u(rng) * 2 * kPi<double>});
  for (int i = 0; i < n; ++i) {
    const auto& L = lines[std::size_t(rng() % nlines)];
    double a = L[2] + 0.06 * g(rng), len = 0.05 + 1.2 * u(rng);
    if (kind == 1 && u(rng) < 0.2) len = 4 + 20 * u(rng);  // long, reaches far
    if (kind == 2 && u(rng) < 0.5) a += kPi<double> / 2 * (u(rng) < 0.5 ? 1 : -1);
    const double along = 4 * g(rng), across = 0.08 * g(rng);
    const double cx = L[0] + along * std::cos(L[2]) - across * std::sin(L[2]);
    const double cy = L[1] + along * std::sin(L[2]) + across * std::cos(L[2]);
    s.emplace_back(T(cx - 0.5 * len * std::cos(a)), T(cy - 0.5 * len * std::sin(a)), T(cx + 0.5 * len * std::cos(a)),
                   T(cy + 0.5 * len * std::sin(a)));
  }
  if (kind == 1)
    for (int k = 0; k < n / 4; ++k) s[rng() % n] = s[rng() % n];
  return s;
}

template <class T>
std::vector<PreparedSegment<T>> prepare_all(const std::vector<Segment2<T>>& s) {
  std::vector<PreparedSegment<T>> p;
  for (const auto& x : s) p.push_back(PreparedSegment<T>::from(x));
  return p;
}

}  // namespace

TEST_CASE("DbscanConfig rejects absurd parameters naming the field", "[dbscan]") {
  DbscanConfig c;
  CHECK_NOTHROW(c.validate());
  c.eps = 0;
  CHECK_THROWS_WITH(c.validate(), bvt::Contains("eps"));
  c.eps = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_AS(c.validate(), Error);
  c.eps = std::numeric_limits<double>::infinity();
  CHECK_THROWS_AS(c.validate(), Error);
  c.eps = 1;
  c.min_samples = 0;
  CHECK_THROWS_WITH(c.validate(), bvt::Contains("min_samples"));
  CHECK_THROWS_AS((Dbscan<Vec2d, L2Metric>(c)), Error);
}

TEMPLATE_TEST_CASE("DBSCAN of an empty input is empty under every policy", "[dbscan]", float, double) {
  using T = TestType;
  const std::vector<Vec2<T>> none;
  DbscanConfig c;
  for (const auto& r : {dbscan_points<T>(none, c), Dbscan<Vec2<T>, L2Metric>(c).run(none),
                        Dbscan<Vec2<T>, L2Metric, PrecomputedQuery>(c).run(none)}) {
    CHECK(r.labels.empty());
    CHECK(r.num_clusters == 0);
  }
  const std::vector<Segment2<T>> nos;
  CHECK(dbscan_segments<T>(nos, SegmentMetric<T>{}, c).labels.empty());
}

TEMPLATE_TEST_CASE("a point counts itself and min_samples 1 makes every point a cluster or core", "[dbscan]", float,
                   double) {
  using T = TestType;
  DbscanConfig c;
  c.eps = 0.5;
  c.min_samples = 1;
  const auto p = on_x<T>({0.0, 10.0, 20.0});
  const auto r = dbscan_points<T>(p, c);
  CHECK(r.num_clusters == 3);
  CHECK(r.labels == std::vector<int>{0, 1, 2});
  c.min_samples = 2;
  const auto r2 = dbscan_points<T>(p, c);
  CHECK(r2.num_clusters == 0);
  CHECK(r2.labels == std::vector<int>{kNoise, kNoise, kNoise});
  // Distance exactly eps is a neighbour (d <= eps), as in sklearn.
  c.eps = 1.0;
  const auto r3 = dbscan_points<T>(on_x<T>({0.0, 1.0}), c);
  CHECK(r3.labels == std::vector<int>{0, 0});
}

TEST_CASE("clusters are numbered by their first core point and a shared border point joins the first", "[dbscan]") {
  // eps 1, min_samples 4. Core A at x=0 (neighbours -0.9, -0.5, 0, 1), core B
  // at x=2 (1, 2, 2.5, 2.9); the border point x=1 has only 3 neighbours.
  DbscanConfig c;
  c.eps = 1.0;
  c.min_samples = 4;
  const auto a_first = on_x<double>({-0.9, -0.5, 0.0, 1.0, 2.0, 2.5, 2.9, 9.0});
  auto r = dbscan_points<double>(a_first, c);
  CHECK(r.num_clusters == 2);
  CHECK(r.labels == std::vector<int>{0, 0, 0, 0, 1, 1, 1, kNoise});
  CHECK(r.core == std::vector<std::uint8_t>{0, 0, 1, 0, 1, 0, 0, 0});
  const auto b_first = on_x<double>({2.9, 2.5, 2.0, 1.0, 0.0, -0.5, -0.9, 9.0});
  r = dbscan_points<double>(b_first, c);
  CHECK(r.labels == std::vector<int>{0, 0, 0, 0, 1, 1, 1, kNoise});
  // Brute force and the textbook oracle agree on both.
  CHECK(Dbscan<Vec2d, L2Metric>(c).run(a_first).labels == textbook_dbscan(a_first, L2Metric{}, 1.0, 4));
}

TEMPLATE_TEST_CASE("every point policy gives the brute-force labels on random inputs", "[dbscan][property]", float,
                   double) {
  using T = TestType;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int trial = 0; trial < 120; ++trial) {
    const int kind = trial % 3;
    const int n = 1 + int(rng() % 400);
    const auto pts = random_points<T>(rng, n, 1 + 30 * u(rng), kind);
    DbscanConfig c;
    c.eps = 0.02 + 1.5 * u(rng);
    c.min_samples = 1 + int(rng() % 8);
    const auto brute = Dbscan<Vec2<T>, L2Metric, BruteForceQuery>(c).run(pts);
    const auto grid = dbscan_points<T>(pts, c);
    const auto pre = Dbscan<Vec2<T>, L2Metric, PrecomputedQuery>(c).run(pts);
    INFO("trial " << trial << " n " << n << " eps " << c.eps << " min_samples " << c.min_samples);
    REQUIRE(grid.labels == brute.labels);
    REQUIRE(grid.core == brute.core);
    REQUIRE(grid.num_clusters == brute.num_clusters);
    REQUIRE(pre.labels == brute.labels);
    REQUIRE(brute.labels == textbook_dbscan(pts, L2Metric{}, c.eps, c.min_samples));
    if (kind == 2) {
      CHECK(brute.num_clusters == (n >= c.min_samples ? 1 : 0));
    }
  }
}

TEST_CASE("a precomputed matrix means what sklearn's metric='precomputed' means", "[dbscan]") {
  // Asymmetric rows are taken as given: N(i) = {j : D(i, j) <= eps}.
  const std::vector<double> D = {0, 0.5, 9,  //
                                 0.5, 0, 9,  //
                                 9, 9, 0};
  DbscanConfig c;
  c.eps = 1.0;
  c.min_samples = 2;
  const auto r = dbscan_precomputed(D, 3, c);
  CHECK(r.labels == std::vector<int>{0, 0, kNoise});
  CHECK_THROWS_AS(dbscan_precomputed(D, 2, c), Error);
  std::vector<double> bad = D;
  bad[4] = -1;
  CHECK_THROWS_WITH(dbscan_precomputed(bad, 3, c), bvt::Contains("finite and >= 0"));
  // Same labels as the metric on points.
  std::mt19937 rng(3);
  const auto pts = random_points<double>(rng, 150, 5.0, 1);
  std::vector<double> M(pts.size() * pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i)
    for (std::size_t j = 0; j < pts.size(); ++j) M[i * pts.size() + j] = (pts[i] - pts[j]).norm();
  c.eps = 0.4;
  c.min_samples = 3;
  CHECK(dbscan_precomputed(M, pts.size(), c).labels == textbook_dbscan(pts, L2Metric{}, c.eps, c.min_samples));
}

TEST_CASE("dbscan_points rejects non-finite points naming the index", "[dbscan]") {
  std::vector<Vec2d> p = {{0, 0}, {std::numeric_limits<double>::quiet_NaN(), 0}};
  CHECK_THROWS_WITH(dbscan_points<double>(p, DbscanConfig{}), bvt::Contains("points_m[1]"));
}

TEST_CASE("a far outlier does not break the point grid", "[dbscan]") {
  std::vector<Vec2d> p;
  for (int i = 0; i < 50; ++i) p.emplace_back(0.01 * i, 0.0);
  p.emplace_back(1e7, -1e7);
  DbscanConfig c;
  c.eps = 0.015;
  c.min_samples = 2;
  const auto r = dbscan_points<double>(p, c);
  CHECK(r.num_clusters == 1);
  CHECK(r.labels.back() == kNoise);
  CHECK(r.labels == Dbscan<Vec2d, L2Metric>(c).run(p).labels);
}

// ----------------------------------------------------------------------------
// The segment metric

TEMPLATE_TEST_CASE("the segment metric is symmetric bit for bit and zero on itself", "[metric][property]", float,
                   double) {
  using T = TestType;
  std::mt19937 rng(11);
  for (int kind = 0; kind < 3; ++kind) {
    const auto s = prepare_all(random_segments<T>(rng, 300, kind));
    const SegmentMetric<T> m;
    for (std::size_t i = 0; i < s.size(); ++i) {
      REQUIRE(m(s[i], s[i]) == T(0));
      for (std::size_t j = i; j < s.size(); j += 7) {
        REQUIRE(m(s[i], s[j]) == m(s[j], s[i]));
        REQUIRE(m(s[i], s[j]) >= T(0));
        REQUIRE(m.within(s[i], s[j], 1.0) == (m(s[i], s[j]) <= T(1)));
      }
    }
  }
}

TEMPLATE_TEST_CASE("segment metric components match their definitions", "[metric]", float, double) {
  using T = TestType;
  using M = SegmentMetric<T>;
  using P = PreparedSegment<T>;
  const auto tol = Approx::custom().margin(std::is_same_v<T, float> ? 1e-5 : 1e-12);
  // Parallel walls 0.20 m apart, overlapping.
  auto c = M::components(P::from({T(0), T(0), T(4), T(0)}), P::from({T(1), T(0.2), T(5), T(0.2)}));
  CHECK(c.delta_d_m == tol(0.2));
  CHECK(c.delta_theta_rad == tol(0.0));
  CHECK(c.delta_o_m == tol(0.0));
  // Collinear with a 2 m door gap, one of them reversed.
  c = M::components(P::from({T(0), T(0), T(3), T(0)}), P::from({T(8), T(0), T(5), T(0)}));
  CHECK(c.delta_d_m == tol(0.0));
  CHECK(c.delta_o_m == tol(2.0));
  // Angle wrap: orientations 0.01 and π − 0.01 differ by 0.02.
  const T e = T(0.01);
  c = M::components(P::from({T(0), T(0), std::cos(e), std::sin(e)}), P::from({T(0), T(1), std::cos(-e), T(1) + std::sin(-e)}));
  CHECK(c.delta_theta_rad == Approx(0.02).margin(1e-5));
  // Perpendicular: Δθ = π/2; the L meets so Δd = 0.
  c = M::components(P::from({T(0), T(0), T(2), T(0)}), P::from({T(2), T(0), T(2), T(3)}));
  CHECK(c.delta_theta_rad == Approx(kPi<double> / 2).margin(1e-6));
  CHECK(c.delta_d_m == tol(0.0));
  // Δd is the minimum of the four endpoint-to-line distances (oracle: geometry).
  std::mt19937 rng(5);
  const auto segs = random_segments<T>(rng, 200, 2);
  for (std::size_t i = 0; i + 1 < segs.size(); ++i) {
    const auto &a = segs[i], &b = segs[i + 1];
    const double want = std::min({double(point_line_distance(a.p1, b)), double(point_line_distance(a.p2, b)),
                                  double(point_line_distance(b.p1, a)), double(point_line_distance(b.p2, a))});
    REQUIRE(double(M::delta_d(P::from(a), P::from(b))) == Approx(want).margin(std::is_same_v<T, float> ? 1e-3 : 1e-9));
    REQUIRE(double(M::delta_theta(P::from(a), P::from(b))) ==
            Approx(double(line_angle_diff(a, b))).margin(std::is_same_v<T, float> ? 1e-5 : 1e-12));
  }
  // D is the max of the normalised components.
  const M m{T(0.1), T(0.2), T(0.3)};
  const auto a = P::from({T(0), T(0), T(1), T(0)}), b = P::from({T(1.6), T(0.05), T(3), T(0.05)});
  CHECK(m(a, b) == Approx(0.6 / 0.3).epsilon(1e-5));
  CHECK_THROWS_AS(P::from({T(1), T(1), T(1), T(1)}), Error);
  M bad;
  bad.tau_o_m = 0;
  CHECK_THROWS_WITH(bad.validate(), bvt::Contains("tau_o_m"));
}

TEMPLATE_TEST_CASE("the segment grid gives the brute-force labels on random segments", "[dbscan][property]", float,
                   double) {
  using T = TestType;
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int trial = 0; trial < 80; ++trial) {
    const int kind = trial % 4;
    const int n = 1 + int(rng() % 500);
    const auto segs = random_segments<T>(rng, n, kind);
    SegmentMetric<T> m;
    m.tau_d_m = T(0.02 + 0.3 * u(rng));
    m.tau_theta_rad = T(0.02 + (trial % 9 == 0 ? 2.0 : 0.4) * u(rng));
    m.tau_o_m = T(0.05 + 0.6 * u(rng));
    DbscanConfig c;
    c.eps = 0.3 + 1.5 * u(rng);
    c.min_samples = 1 + int(rng() % 5);
    INFO("trial " << trial << " kind " << kind << " n " << n);
    const auto brute = dbscan_segments<T>(segs, m, c, SegmentQuery::brute_force);
    const auto grid = dbscan_segments<T>(segs, m, c, SegmentQuery::grid);
    const auto pre = dbscan_segments<T>(segs, m, c, SegmentQuery::precomputed);
    REQUIRE(grid.labels == brute.labels);
    REQUIRE(grid.num_neighbours == brute.num_neighbours);
    REQUIRE(pre.labels == brute.labels);
    if (trial < 20) {
      REQUIRE(brute.labels == textbook_dbscan(prepare_all(segs), m, c.eps, c.min_samples));
    }
    if (kind == 3) {
      CHECK(brute.num_clusters == (n >= c.min_samples ? 1 : 0));
    }
  }
}

TEST_CASE("10000 random segments give the same clusters under every policy", "[dbscan][property]") {
  std::mt19937 rng(2024);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<Segment2d> segs;
  // Half clutter over 60 m × 60 m, half fragments of 80 walls.
  for (int i = 0; i < 5000; ++i) {
    const double x = 60 * u(rng), y = 60 * u(rng), a = kPi<double> * u(rng), l = 0.1 + 1.5 * u(rng);
    segs.emplace_back(x, y, x + l * std::cos(a), y + l * std::sin(a));
  }
  const auto walls = random_segments<double>(rng, 5000, 0);
  segs.insert(segs.end(), walls.begin(), walls.end());
  const SegmentMetric<double> m;
  DbscanConfig c;
  c.eps = 1.0;
  c.min_samples = 2;
  const auto grid = dbscan_segments<double>(segs, m, c, SegmentQuery::grid);
  const auto brute = dbscan_segments<double>(segs, m, c, SegmentQuery::brute_force);
  REQUIRE(grid.labels == brute.labels);
  REQUIRE(grid.num_neighbours == brute.num_neighbours);
  CHECK(grid.num_clusters > 10);
  const auto pre = dbscan_segments<double>(segs, m, c, SegmentQuery::precomputed);  // 800 MB matrix
  REQUIRE(pre.labels == brute.labels);
}
