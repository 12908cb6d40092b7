#pragma once
// Tiny benchmark harness: warm-up, then N timed repetitions; prints the
// median, mean ± std, min and p95 in milliseconds. Single-threaded unless the
// benchmark says otherwise.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <numeric>
#include <string>
#include <vector>

namespace bench {

struct Stats {
  double median_ms = 0, mean_ms = 0, std_ms = 0, min_ms = 0, p95_ms = 0;
  int reps = 0;
};

inline Stats summarize(std::vector<double> ms) {
  Stats s;
  if (ms.empty()) return s;
  std::sort(ms.begin(), ms.end());
  s.reps = int(ms.size());
  s.median_ms = ms.size() % 2 ? ms[ms.size() / 2] : 0.5 * (ms[ms.size() / 2 - 1] + ms[ms.size() / 2]);
  s.mean_ms = std::accumulate(ms.begin(), ms.end(), 0.0) / ms.size();
  double v = 0;
  for (double x : ms) v += (x - s.mean_ms) * (x - s.mean_ms);
  s.std_ms = ms.size() > 1 ? std::sqrt(v / (ms.size() - 1)) : 0.0;
  s.min_ms = ms.front();
  s.p95_ms = ms[std::min(ms.size() - 1, std::size_t(std::ceil(0.95 * ms.size())) - 1)];
  return s;
}

/// Runs fn `warmup` times untimed, then `reps` times timed.
inline Stats run(const std::function<void()>& fn, int reps = 50, int warmup = 5) {
  for (int i = 0; i < warmup; ++i) fn();
  std::vector<double> ms;
  ms.reserve(reps);
  for (int i = 0; i < reps; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    fn();
    const auto t1 = std::chrono::steady_clock::now();
    ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
  }
  return summarize(ms);
}

inline void print(const std::string& name, const Stats& s) {
  std::printf("%-44s median %9.3f ms  mean %9.3f ± %7.3f  min %9.3f  p95 %9.3f  (n=%d)\n", name.c_str(), s.median_ms,
              s.mean_ms, s.std_ms, s.min_ms, s.p95_ms, s.reps);
}

/// Prevents the optimiser from removing a computed value.
template <class T>
inline void keep(T const& v) {
  asm volatile("" : : "g"(&v) : "memory");
}

}  // namespace bench
