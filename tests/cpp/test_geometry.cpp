// Axiom suites for the geometry stage, over float and double.
#include "catch.hpp"
#include <random>

#include "bevstruct/geometry/geometry.hpp"
#include "bevstruct/geometry/grid_key.hpp"

using namespace bevstruct;

template class bevstruct::SE2<float>;
template class bevstruct::SE2<double>;
template struct bevstruct::Segment2<float>;
template struct bevstruct::Segment2<double>;
template struct bevstruct::PolarSegment<float>;
template struct bevstruct::PolarSegment<double>;

namespace {
template <class T>
T tol() {
  return std::is_same_v<T, float> ? T(2e-4) : T(1e-9);
}
template <class T>
bool same_undirected(const Segment2<T>& a, const Segment2<T>& b, T eps) {
  return ((a.p1 - b.p1).norm() < eps && (a.p2 - b.p2).norm() < eps) ||
         ((a.p1 - b.p2).norm() < eps && (a.p2 - b.p1).norm() < eps);
}
template <class T>
void check_invariants(const PolarSegment<T>& s) {
  CHECK(s.rho >= T(0));
  CHECK(s.alpha > -kPi<T>);
  CHECK(s.alpha <= kPi<T>);
  CHECK(s.d1 <= s.d2);
  if (s.rho == T(0)) {
    CHECK(s.alpha > -kPi<T> / 2);
    CHECK(s.alpha <= kPi<T> / 2);
  }
}
}  // namespace

TEMPLATE_TEST_CASE("wrap_to_pi maps into the half-open turn around zero", "[geometry][angles]", float, double) {
  using T = TestType;
  CHECK(wrap_to_pi(kPi<T>) == Approx(kPi<T>));
  CHECK(wrap_to_pi(-kPi<T>) == Approx(kPi<T>));
  CHECK(wrap_to_pi(T(3) * kPi<T>) == Approx(kPi<T>));
  CHECK(wrap_to_pi(T(0)) == T(0));
  std::mt19937 rng(1);
  std::uniform_real_distribution<T> u(T(-50), T(50));
  for (int i = 0; i < 1000; ++i) {
    const T a = u(rng);
    const T w = wrap_to_pi(a);
    REQUIRE(w > -kPi<T>);
    REQUIRE(w <= kPi<T>);
    REQUIRE(std::cos(w) == Approx(std::cos(a)).margin(1e-4));
    REQUIRE(std::sin(w) == Approx(std::sin(a)).margin(1e-4));
  }
}

TEMPLATE_TEST_CASE("line_angle_diff is undirected, symmetric and at most a quarter turn", "[geometry][angles]", float, double) {
  using T = TestType;
  CHECK(line_angle_diff(T(0.01), kPi<T> - T(0.01)) == Approx(T(0.02)).margin(1e-5));
  CHECK(line_angle_diff(T(0), kPi<T>) == Approx(T(0)).margin(1e-6));
  CHECK(line_angle_diff(T(0), kPi<T> / 2) == Approx(kPi<T> / 2));
  std::mt19937 rng(2);
  std::uniform_real_distribution<T> u(T(-10), T(10));
  for (int i = 0; i < 1000; ++i) {
    const T a = u(rng), b = u(rng);
    const T d = line_angle_diff(a, b);
    REQUIRE(d >= T(0));
    REQUIRE(d <= kPi<T> / 2 + T(1e-6));
    REQUIRE(d == Approx(line_angle_diff(b, a)).margin(1e-5));
    REQUIRE(line_angle_diff(a + kPi<T>, b) == Approx(d).margin(1e-4));
  }
}

TEMPLATE_TEST_CASE("polar <-> endpoints round trip on random segments", "[geometry][polar]", float, double) {
  using T = TestType;
  std::mt19937 rng(3);
  std::uniform_real_distribution<T> u(T(-20), T(20));
  for (int i = 0; i < 2000; ++i) {
    Segment2<T> s(u(rng), u(rng), u(rng), u(rng));
    if (s.length() < T(1e-2)) continue;
    const auto p = PolarSegment<T>::from_segment(s);
    check_invariants(p);
    REQUIRE(same_undirected(p.to_segment(), s, T(50) * tol<T>()));
    // The foot is on the line and ρ is the distance of the line from the origin.
    REQUIRE(point_line_distance(Vec2<T>(Vec2<T>::Zero()), s) == Approx(p.rho).margin(50 * tol<T>()));
    // polar → segment → polar is the identity.
    const auto q = PolarSegment<T>::from_segment(p.to_segment());
    REQUIRE(q.rho == Approx(p.rho).margin(50 * tol<T>()));
    REQUIRE(std::abs(angle_diff(q.alpha, p.alpha)) < T(50) * tol<T>());
    REQUIRE(q.d1 == Approx(p.d1).margin(50 * tol<T>()));
    REQUIRE(q.d2 == Approx(p.d2).margin(50 * tol<T>()));
  }
}

TEMPLATE_TEST_CASE("vertical and horizontal lines", "[geometry][polar]", float, double) {
  using T = TestType;
  // x = 2 (vertical in the xy plane): normal +x, α = 0, ρ = 2.
  auto v = PolarSegment<T>::from_segment(Segment2<T>(2, -1, 2, 3));
  CHECK(v.rho == Approx(T(2)));
  CHECK(v.alpha == Approx(T(0)).margin(1e-6));
  CHECK(v.d1 == Approx(T(-1)));
  CHECK(v.d2 == Approx(T(3)));
  // y = −3: normal −y, α = −π/2.
  auto h = PolarSegment<T>::from_segment(Segment2<T>(4, -3, -1, -3));
  CHECK(h.rho == Approx(T(3)));
  CHECK(h.alpha == Approx(-kPi<T> / 2));
  // x = −1: normal −x, α = π (never −π).
  auto w = PolarSegment<T>::from_segment(Segment2<T>(-1, 0, -1, 5));
  CHECK(w.alpha == Approx(kPi<T>));
  CHECK(w.alpha > T(0));
  check_invariants(v);
  check_invariants(h);
  check_invariants(w);
}

TEMPLATE_TEST_CASE("a line through the origin follows the documented rule", "[geometry][polar]", float, double) {
  using T = TestType;
  for (T ang : {T(0), T(0.3), T(1.2), kPi<T> / 2, T(2.0), T(3.0), kPi<T>, T(-2.5)}) {
    const Vec2<T> d(std::cos(ang), std::sin(ang));
    Segment2<T> s(T(-2) * d, T(3) * d);
    const auto p = PolarSegment<T>::from_segment(s);
    CHECK(p.rho == T(0));
    check_invariants(p);
    CHECK(same_undirected(p.to_segment(), s, T(1e-4)));
    // Either orientation of the same segment gives the same representation.
    const auto q = PolarSegment<T>::from_segment(Segment2<T>(s.p2, s.p1));
    CHECK(q.alpha == Approx(p.alpha).margin(1e-5));
    CHECK(q.d1 == Approx(p.d1).margin(1e-5));
  }
  // y = 0: normal (0, 1), α = π/2.
  const auto x_axis = PolarSegment<T>::from_segment(Segment2<T>(-1, 0, 1, 0));
  CHECK(x_axis.alpha == Approx(kPi<T> / 2));
}

TEMPLATE_TEST_CASE("degenerate and non-finite segments are rejected", "[geometry][polar]", float, double) {
  using T = TestType;
  CHECK_THROWS_AS(PolarSegment<T>::from_segment(Segment2<T>(1, 1, 1, 1)), Error);
  CHECK_THROWS_AS(PolarSegment<T>::from_segment(Segment2<T>(std::numeric_limits<T>::quiet_NaN(), 0, 1, 1)), Error);
  CHECK_THROWS_AS(PolarSegment<T>::from_segment(Segment2<T>(0, 0, std::numeric_limits<T>::infinity(), 1)), Error);
  CHECK_THROWS_AS(SE2<T>(0, std::numeric_limits<T>::quiet_NaN(), 0), Error);
}

TEMPLATE_TEST_CASE("SE2 composition, inverse and polar transform agree", "[geometry][se2]", float, double) {
  using T = TestType;
  std::mt19937 rng(4);
  std::uniform_real_distribution<T> u(T(-10), T(10));
  std::uniform_real_distribution<T> ua(-kPi<T>, kPi<T>);
  for (int i = 0; i < 500; ++i) {
    const SE2<T> A(u(rng), u(rng), ua(rng)), B(u(rng), u(rng), ua(rng));
    const Vec2<T> p(u(rng), u(rng));
    REQUIRE(((A * B) * p - A * (B * p)).norm() < T(100) * tol<T>());
    REQUIRE((A.inverse() * (A * p) - p).norm() < T(100) * tol<T>());
    Segment2<T> s(u(rng), u(rng), u(rng), u(rng));
    if (s.length() < T(0.1)) continue;
    const auto ps = PolarSegment<T>::from_segment(s);
    const auto pt = transform(A, ps);
    check_invariants(pt);
    REQUIRE(same_undirected(pt.to_segment(), transform(A, s), T(200) * tol<T>()));
  }
}

TEMPLATE_TEST_CASE("distances and polar_align", "[geometry]", float, double) {
  using T = TestType;
  const Segment2<T> s(0, 0, 4, 0);
  CHECK(point_line_distance(Vec2<T>(10, 2), s) == Approx(T(2)));
  CHECK(point_segment_distance(Vec2<T>(2, -3), s) == Approx(T(3)));
  CHECK(point_segment_distance(Vec2<T>(7, 4), s) == Approx(T(5)));
  const auto p = PolarSegment<T>::from_segment(Segment2<T>(1, -1, 1, 1));
  CHECK(point_line_distance(Vec2<T>(3, 7), p) == Approx(T(2)));
  CHECK(point_segment_distance(Vec2<T>(1, 3), p) == Approx(T(2)));
  // polar_align flips to the normal near the reference and keeps the same line.
  const auto al = polar_align(p, kPi<T>);
  CHECK(al.rho == Approx(T(-1)));
  const auto back = PolarSegment<T>::canonical(al.alpha, al.rho, al.d1, al.d2);
  CHECK(back.alpha == Approx(p.alpha).margin(1e-6));
  CHECK(back.d1 == Approx(p.d1));
  CHECK(back.d2 == Approx(p.d2));
  // Intersection of x = 1 and y = 2.
  Vec2<T> X;
  REQUIRE(intersect_lines(p, PolarSegment<T>::from_segment(Segment2<T>(-5, 2, 5, 2)), X));
  CHECK(X.x() == Approx(T(1)));
  CHECK(X.y() == Approx(T(2)));
  CHECK_FALSE(intersect_lines(p, p, X));
}

TEST_CASE("grid keys: unpack inverts pack over the whole int32 range, and keys sort by cx then cy", "[geometry]") {
  const std::int32_t vals[] = {std::numeric_limits<std::int32_t>::min(), -70000, -1, 0, 1, 12345,
                               std::numeric_limits<std::int32_t>::max()};
  std::uint64_t prev = 0;
  bool first = true;
  for (std::int32_t cx : vals)
    for (std::int32_t cy : vals) {
      const std::uint64_t k = grid_cell_pack(cx, cy);
      std::int32_t x = 0, y = 0;
      grid_cell_unpack(k, x, y);
      CHECK(x == cx);
      CHECK(y == cy);
      if (!first) CHECK(k > prev);
      prev = k;
      first = false;
    }
}
