// The generic DBSCAN (bevstruct/cluster/dbscan.hpp) on a type and a metric of
// the user's own: GPS fixes of a fleet of robots, in degrees, under the
// great-circle (haversine) distance in metres, to find the places where the
// robots stop. Dbscan<Elem, Metric, Query> takes any element type, any
// functor `metric(a, b) -> distance`, and a neighbour-query policy:
//  - BruteForceQuery (the library's, the default): every pair, O(n²); the oracle;
//  - PrecomputedQuery (the library's): the n×n distance matrix, O(n²) memory;
//  - LatitudeBandQuery (below, the user's own): an index for this metric.
// Every exact policy gives the same labels (sklearn's semantics); the program
// checks that and exits 1 if a policy disagrees with brute force.
#include <bevstruct/cluster/dbscan.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <numbers>
#include <numeric>
#include <random>
#include <span>
#include <type_traits>
#include <vector>

/// A GPS fix: latitude and longitude [deg] (WGS-84, on a sphere here).
struct GeoFix {
  double lat_deg = 0, lon_deg = 0;
};

constexpr double kEarthRadiusM = 6371008.8;  // mean Earth radius [m]
constexpr double kRadPerDeg = std::numbers::pi / 180.0;

/// Great-circle distance [m]: d = 2R·asin(√(sin²(Δφ/2) + cos φa cos φb sin²(Δλ/2))).
/// Symmetric, d(a, a) = 0, and d(a, b) ≥ R·|Δφ|, which the index below relies on.
struct HaversineMetric {
  double operator()(const GeoFix& a, const GeoFix& b) const {
    const double s_lat = std::sin(0.5 * (b.lat_deg - a.lat_deg) * kRadPerDeg);
    const double s_lon = std::sin(0.5 * (b.lon_deg - a.lon_deg) * kRadPerDeg);
    const double cos_cos = std::cos(a.lat_deg * kRadPerDeg) * std::cos(b.lat_deg * kRadPerDeg);
    const double h = s_lat * s_lat + cos_cos * s_lon * s_lon;
    return 2.0 * kEarthRadiusM * std::asin(std::min(1.0, std::sqrt(h)));
  }
};

/// A neighbour-query policy of our own: the fixes sorted by latitude. Since
/// d(a, b) ≥ R·|Δφ|, every neighbour of a lies in the band |Δφ| ≤ eps/R, found
/// by binary search; each candidate then gets the same exact test as brute
/// force (metric ≤ eps), so ties at eps are decided identically.
struct LatitudeBandQuery {
  std::vector<std::uint32_t> order;  // indices sorted by latitude
  std::vector<double> lat;           // latitudes in that order [deg]
  std::size_t candidates = 0;        // metric evaluations in the last run (brute force: n²)

  void prepare(std::span<const GeoFix> fixes, const HaversineMetric&, double) {
    order.resize(fixes.size());
    std::iota(order.begin(), order.end(), 0u);
    std::sort(order.begin(), order.end(), [&](auto i, auto j) { return fixes[i].lat_deg < fixes[j].lat_deg; });
    lat.resize(fixes.size());
    for (std::size_t k = 0; k < order.size(); ++k) lat[k] = fixes[order[k]].lat_deg;
    candidates = 0;
  }
  void neighbours(std::size_t i, std::span<const GeoFix> fixes, const HaversineMetric& metric, double eps_m,
                  std::vector<std::uint32_t>& out) {
    const double band_deg = eps_m / kEarthRadiusM / kRadPerDeg * (1.0 + 1e-9);  // padded for rounding
    const auto lo = std::lower_bound(lat.begin(), lat.end(), fixes[i].lat_deg - band_deg);
    const auto hi = std::upper_bound(lat.begin(), lat.end(), fixes[i].lat_deg + band_deg);
    for (auto it = lo; it != hi; ++it, ++candidates) {
      const std::uint32_t j = order[std::size_t(it - lat.begin())];
      if (metric(fixes[i], fixes[j]) <= eps_m) out.push_back(j);  // the order of `out` does not matter
    }
  }
};

/// Runs one policy, prints its result and time, returns its labels.
template <class Query>
std::vector<int> run(const char* name, std::span<const GeoFix> fixes, const bevstruct::DbscanConfig& cfg) {
  bevstruct::Dbscan<GeoFix, HaversineMetric, Query> dbscan(cfg);  // the policy is a template parameter
  const auto t0 = std::chrono::steady_clock::now();
  const bevstruct::DbscanResult r = dbscan.run(fixes);
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  const auto noise = std::count(r.labels.begin(), r.labels.end(), bevstruct::kNoise);
  std::printf("  %-18s %d stops, %4td noise fixes, %8.1f ms", name, r.num_clusters, noise, ms);
  if constexpr (std::is_same_v<Query, LatitudeBandQuery>)
    std::printf(", %zu metric calls (brute force: %zu)", dbscan.query().candidates, fixes.size() * fixes.size());
  std::printf("\n");
  return r.labels;
}

int main() {
  // Seeded fixes: 4 stops around Madrid, 250 fixes each with 6 m of GPS
  // scatter, and 500 fixes on the way between them, spread over ±2 km.
  std::mt19937 rng(7);
  std::normal_distribution<double> scatter_m(0.0, 6.0);
  std::uniform_real_distribution<double> route_m(-2000.0, 2000.0);
  const double lat0 = 40.4168, lon0 = -3.7038, m_per_deg_lat = kEarthRadiusM * kRadPerDeg;
  const double m_per_deg_lon = m_per_deg_lat * std::cos(lat0 * kRadPerDeg);
  const double stops_m[4][2] = {{-1200, 300}, {150, -800}, {900, 900}, {1500, -1400}};  // east, north [m]
  std::vector<GeoFix> fixes;
  auto add = [&](double east_m, double north_m) {  // a local east/north offset [m] -> degrees
    fixes.push_back({lat0 + north_m / m_per_deg_lat, lon0 + east_m / m_per_deg_lon});
  };
  for (const auto& s : stops_m)
    for (int k = 0; k < 250; ++k) add(s[0] + scatter_m(rng), s[1] + scatter_m(rng));
  for (int k = 0; k < 500; ++k) add(route_m(rng), route_m(rng));

  const bevstruct::DbscanConfig cfg{.eps = 10.0, .min_samples = 8};  // eps in the metric's unit: metres
  std::printf("DBSCAN of %zu GPS fixes, eps %.0f m, min_samples %d:\n", fixes.size(), cfg.eps, cfg.min_samples);
  const std::vector<int> oracle = run<bevstruct::BruteForceQuery>("brute force", fixes, cfg);
  const std::vector<int> matrix = run<bevstruct::PrecomputedQuery>("precomputed matrix", fixes, cfg);
  const std::vector<int> band = run<LatitudeBandQuery>("latitude band", fixes, cfg);
  const bool same = matrix == oracle && band == oracle;
  std::printf("labels identical to brute force: %s\n", same ? "yes" : "NO");
  return same ? 0 : 1;
}
