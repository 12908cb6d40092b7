// Benchmark of the classic detectors on one thread.
//
// Frames (synthetic, ground truth known):
//  - "hall": a 25 x 15 m hall with 6 columns, seen by a 128-beam, 1024-column
//    spinning LiDAR (vertical FOV +-22.5 deg) 0.8 m above the floor, 2 cm range
//    noise, flattened to the default z band [-0.3, 1.2] m: the standard sparse frame;
//  - "cluttered": the same hall plus 25 boxes (0.3-1.2 m) and 3 % random outliers.
// BEV: 2 cm/px, 1600 x 1600 px (+-16 m), sensor at the centre.
// For each detector: median / mean +- std time, accuracy against the 4 hall
// walls, and the alternatives a user would pick (Hough pre-processing, LSD on
// the full image, one global sequential RANSAC), with the ratios.
//
// Run: build/<dir>/benchmarks/bench_detectors [reps]
#include <opencv2/core.hpp>
#include <opencv2/core/utility.hpp>
#include <time.h>

#include <cstdio>
#include <random>

#include "bench_common.hpp"
#include "bevstruct/bev/rasterize.hpp"
#include "bevstruct/detect/detect.hpp"

using namespace bevstruct;

namespace {

// Thread CPU time of fn, median over reps after a warm-up. On a loaded
// machine this stays close to the unloaded single-thread cost, where wall time
// does not (the detectors run on the calling thread: cv::setNumThreads(1)).
double cpu_median_ms(const std::function<void()>& fn, int reps) {
  auto now = [] {
    timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
  };
  fn();
  std::vector<double> ms;
  for (int i = 0; i < reps; ++i) {
    const double t0 = now();
    fn();
    ms.push_back(now() - t0);
  }
  return bench::summarize(ms).median_ms;
}

struct Circle {
  Vec2d c;
  double r;
};

struct Scene {
  std::vector<Segment2d> walls;    // all reflecting segments
  std::vector<Segment2d> gt_walls;  // the hall walls (accuracy reference)
  std::vector<Circle> columns;
};

// Hall in the sensor frame: sensor at (0, 0), hall x in [-10, 15], y in [-6, 9].
Scene hall(bool cluttered, unsigned seed) {
  Scene s;
  const double x0 = -10, x1 = 15, y0 = -6, y1 = 9;
  s.gt_walls = {Segment2d(x0, y0, x1, y0), Segment2d(x1, y0, x1, y1), Segment2d(x1, y1, x0, y1),
                Segment2d(x0, y1, x0, y0)};
  s.walls = s.gt_walls;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 2; ++j) s.columns.push_back({Vec2d(-4.0 + 7.0 * i, -1.0 + 5.0 * j), 0.3});
  if (cluttered) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> ux(x0 + 1, x1 - 1), uy(y0 + 1, y1 - 1), us(0.3, 1.2), ua(0, kPi<double>);
    for (int k = 0; k < 25; ++k) {
      const Vec2d c(ux(rng), uy(rng));
      if (c.norm() < 1.5) continue;
      const double w = us(rng), h = us(rng), a = ua(rng);
      const Vec2d ex(std::cos(a) * w / 2, std::sin(a) * w / 2), ey(-std::sin(a) * h / 2, std::cos(a) * h / 2);
      const Vec2d p[4] = {c - ex - ey, c + ex - ey, c + ex + ey, c - ex + ey};
      for (int e = 0; e < 4; ++e) s.walls.emplace_back(p[e], p[(e + 1) % 4]);
    }
  }
  return s;
}

// Horizontal range along azimuth `a` to the nearest surface.
double cast(const Scene& s, double a) {
  const Vec2d d(std::cos(a), std::sin(a));
  double best = 1e9;
  for (const auto& w : s.walls) {
    const Vec2d e = w.p2 - w.p1;
    const double det = -d.x() * e.y() + d.y() * e.x();
    if (std::abs(det) < 1e-12) continue;
    const Vec2d q = w.p1;
    const double r = (-q.x() * e.y() + q.y() * e.x()) / det;
    const double u = (d.x() * q.y() - d.y() * q.x()) / det;
    if (r > 0.05 && u >= 0 && u <= 1) best = std::min(best, r);
  }
  for (const auto& c : s.columns) {  // |r d − c|² = R²
    const double b = d.dot(c.c), disc = b * b - (c.c.squaredNorm() - c.r * c.r);
    if (disc < 0) continue;
    const double r = b - std::sqrt(disc);
    if (r > 0.05) best = std::min(best, r);
  }
  return best;
}

// 128 beams x 1024 columns, +-22.5 deg, sensor 0.8 m above the floor; the
// flatten band [-0.3, 1.2] m keeps the wall returns between those heights.
std::vector<Vec2f> scan(const Scene& s, bool outliers, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, 0.02);
  std::uniform_real_distribution<double> u01(0, 1);
  const int beams = 128, cols = 1024;
  const double zmin = -0.3, zmax = 1.2;
  std::vector<Vec2f> pts;
  for (int j = 0; j < cols; ++j) {
    const double a = 2 * kPi<double> * j / cols;
    const double d = cast(s, a);
    if (d > 1e8) continue;
    for (int i = 0; i < beams; ++i) {
      const double phi = deg2rad(-22.5 + 45.0 * i / (beams - 1));
      const double z = d * std::tan(phi);
      if (z < zmin || z > zmax) continue;
      double r = d / std::cos(phi) + noise(rng);
      if (outliers && u01(rng) < 0.03) r = u01(rng) * d;
      const double h = r * std::cos(phi);
      pts.emplace_back(float(h * std::cos(a)), float(h * std::sin(a)));
    }
  }
  return pts;
}

struct Accuracy {
  double recall = 0, angle_deg = 0, offset_m = 0;  // angle / offset: mean over the matched GT walls
  int walls = 0, matched = 0;
};

// Length-weighted coverage of the GT walls by detections within 5 cm and 1
// deg, and the mean angle / offset of the best match of each GT wall.
Accuracy accuracy(const Scene& s, const Detections& d) {
  Accuracy acc;
  acc.walls = int(d.walls.size());
  double total = 0;
  for (const auto& g : s.gt_walls) {
    const Vec2d t = g.direction();
    const double L = g.length();
    total += L;
    std::vector<std::pair<double, double>> iv;
    double best_cov = 0, best_ang = 90, best_off = 1;
    for (const auto& w : d.walls) {
      const double ang = rad2deg(line_angle_diff(g, w.segment));
      const double off = std::max(point_line_distance(w.segment.p1, g), point_line_distance(w.segment.p2, g));
      if (ang > 1.0 || off > 0.05) continue;
      double a = t.dot(w.segment.p1 - g.p1), b = t.dot(w.segment.p2 - g.p1);
      if (a > b) std::swap(a, b);
      a = std::max(a, 0.0);
      b = std::min(b, L);
      if (b <= a) continue;
      iv.emplace_back(a, b);
      if (b - a > best_cov) best_cov = b - a, best_ang = ang, best_off = off;
    }
    std::sort(iv.begin(), iv.end());
    double cov = 0, end = -1;
    for (auto [a, b] : iv) {
      if (a > end) cov += b - a, end = b;
      else if (b > end) cov += b - end, end = b;
    }
    acc.recall += cov;
    if (best_cov > 0) {
      acc.angle_deg += best_ang;
      acc.offset_m += best_off;
      ++acc.matched;
    }
  }
  acc.recall /= total;
  if (acc.matched) acc.angle_deg /= acc.matched, acc.offset_m /= acc.matched;
  return acc;
}

void report(const char* name, const bench::Stats& st, const Accuracy& a) {
  bench::print(name, st);
  std::printf("%-44s   walls %3d  GT coverage %5.1f %%  matched GT walls %d/4  mean angle %.3f deg  mean offset %.1f mm\n",
              "", a.walls, 100 * a.recall, a.matched, a.angle_deg, 1000 * a.offset_m);
}

// Wall-clock stats plus the thread-CPU median (printed on one extra line).
struct Timed : bench::Stats {
  double cpu_ms = 0.0;
};
Timed timed(const char* name, const std::function<void()>& fn, int reps, int warmup = 5) {
  Timed t;
  static_cast<bench::Stats&>(t) = bench::run(fn, reps, warmup);
  t.cpu_ms = cpu_median_ms(fn, reps);
  std::printf("%-44s   [%s] thread-CPU median %.3f ms\n", "", name, t.cpu_ms);
  return t;
}
void ratio(const char* what, const Timed& num, const Timed& den) {
  std::printf("%-44s   RATIO %s = %.2fx (thread CPU), %.2fx (wall median)\n", "", what, num.cpu_ms / den.cpu_ms,
              num.median_ms / den.median_ms);
}

}  // namespace

int main(int argc, char** argv) {
  const int reps = argc > 1 ? std::atoi(argv[1]) : 30;
  cv::setNumThreads(1);  // one thread, as the targets say
  const BevGrid grid(0.02, 1600, 1600);
  RasterizeConfig rc;
  rc.grid = grid;
  Rasterizer rast(rc);

  for (bool cluttered : {false, true}) {
    const Scene s = hall(cluttered, 5);
    const std::vector<Vec2f> pts = scan(s, cluttered, 6);
    cv::Mat bev;
    const auto rst = bench::run([&] { rast.run(std::span<const Vec2f>(pts), bev); }, reps);
    const Frame f{std::span<const Vec2f>(pts), bev, grid};
    const cv::Rect crop = occupied_bounds(bev);
    std::printf("\n=== %s frame: %zu points, %d occupied px, BEV %dx%d, crop %dx%d ===\n",
                cluttered ? "cluttered" : "hall (sparse)", pts.size(), cv::countNonZero(bev), bev.cols, bev.rows,
                crop.width, crop.height);
    bench::print("rasterize (context, not a detector)", rst);

    // --- Hough and its pre-processing alternatives -----------------------
    Timed hough_none;
    for (auto pp : {HoughPreprocess::kNone, HoughPreprocess::kEdges, HoughPreprocess::kThin}) {
      HoughConfig hc;
      hc.preprocess = pp;
      HoughDetector h(hc);
      Detections d;
      const auto st = timed("hough", [&] { d = h.run(f); }, reps);
      const char* nm = pp == HoughPreprocess::kNone ? "hough (binary, default)"
                       : pp == HoughPreprocess::kEdges ? "hough + edge step" : "hough + thinning";
      report(nm, st, accuracy(s, d));
      if (pp == HoughPreprocess::kNone) hough_none = st;
      else ratio("vs binary", st, hough_none);
    }
    {
      HoughConfig hc;
      hc.theta_rad = deg2rad(0.5);
      HoughDetector h(hc);
      Detections d;
      const auto st = timed("hough", [&] { d = h.run(f); }, reps);
      report("hough, theta 0.5 deg (default 1 deg)", st, accuracy(s, d));
    }
    {
      HoughConfig hc;
      hc.refine = false;
      HoughDetector h(hc);
      Detections d;
      const auto st = timed("hough", [&] { d = h.run(f); }, reps);
      report("hough without pixel refinement", st, accuracy(s, d));
      std::vector<cv::Vec4i> lines;
      const cv::Mat roi = bev(occupied_bounds(bev, hc.crop_margin_px));
      const auto raw = timed("HoughLinesP", 
          [&] { cv::HoughLinesP(roi, lines, hc.rho_px, hc.theta_rad, hc.threshold, hc.min_length_m / 0.02, hc.max_gap_m / 0.02); },
          reps);
      bench::print("  stage: cv::HoughLinesP on the crop", raw);
    }

    // --- LSD on the crop vs the full image ---------------------------------
    {
      LsdDetector lsd;
      LsdConfig full_cfg;
      full_cfg.use_crop = false;
      LsdDetector lsd_full(full_cfg);
      Detections d, dfull;
      const auto st = timed("lsd crop", [&] { d = lsd.run(f); }, reps);
      report("lsd on the occupied crop (default)", st, accuracy(s, d));
      {
        LsdConfig nd;
        nd.dilate_px = 0;
        LsdDetector lsd_nd(nd);
        Detections dn;
        const auto stn = timed("lsd no dilation", [&] { dn = lsd_nd.run(f); }, reps);
        report("lsd on the crop without dilation", stn, accuracy(s, dn));
      }
      const auto stf = timed("lsd full", [&] { dfull = lsd_full.run(f); }, std::max(5, reps / 3), 1);
      report("lsd on the full image", stf, accuracy(s, dfull));
      ratio("LSD full image / crop", stf, st);
      {  // stages of the default: dilation, cv LSD, the rest (merge + refinement)
        const LsdConfig& lc = lsd.config();
        const cv::Mat roi = bev(occupied_bounds(bev, lc.crop_margin_px));
        cv::Mat dil;
        const auto sd = bench::run([&] {
          cv::dilate(roi, dil, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * lc.dilate_px + 1, 2 * lc.dilate_px + 1)));
        }, reps);
        auto cvlsd = cv::createLineSegmentDetector(cv::LSD_REFINE_STD, lc.scale, lc.sigma_scale, lc.quant,
                                                   rad2deg(lc.angle_tolerance_rad), lc.log_eps, lc.density_th, lc.n_bins);
        std::vector<cv::Vec4f> lines;
        const auto sl = timed("cv LSD", [&] { cvlsd->detect(dil, lines); }, reps);
        bench::print("  stage: dilation of the crop", sd);
        bench::print("  stage: cv LSD on the dilated crop", sl);
        auto cvlsd_none = cv::createLineSegmentDetector(cv::LSD_REFINE_NONE, lc.scale, lc.sigma_scale, lc.quant,
                                                        rad2deg(lc.angle_tolerance_rad), lc.log_eps, lc.density_th, lc.n_bins);
        bench::print("  (cv LSD with LSD_REFINE_NONE, for reference)", bench::run([&] { cvlsd_none->detect(dil, lines); }, reps));
      }
      // The same frame in a 4096 x 4096 BEV (+-41 m): the crop matters more.
      const BevGrid big(0.02, 4096, 4096);
      RasterizeConfig rb;
      rb.grid = big;
      Rasterizer rbig(rb);
      cv::Mat bev_big;
      rbig.run(std::span<const Vec2f>(pts), bev_big);
      const Frame fb{std::span<const Vec2f>(pts), bev_big, big};
      Detections db, dbf;
      const auto stb = timed("lsd crop 4096", [&] { db = lsd.run(fb); }, reps);
      const auto stbf = timed("lsd full 4096", [&] { dbf = lsd_full.run(fb); }, 3, 1);
      bench::print("lsd crop, 4096^2 BEV", stb);
      bench::print("lsd full 4096^2 BEV", stbf);
      ratio("LSD full / crop (4096^2)", stbf, stb);
    }

    // --- RANSAC: DBSCAN-aided vs one global sequential RANSAC ---------------
    {
      RansacDetector r;
      Detections d;
      const auto st = timed("ransac dbscan", [&] { d = r.run(f); }, reps);
      report("ransac, DBSCAN-aided (default)", st, accuracy(s, d));
      const auto& rs = r.stats();
      std::printf("%-44s   stages (last run): reduce %.2f ms, dbscan %.2f ms, fit %.2f ms; %zu -> %zu pts, %d "
                  "clusters, %lld hypotheses, %lld distance evals, %zu columns\n",
                  "", rs.reduce_ms, rs.cluster_ms, rs.fit_ms, rs.points_in, rs.points_reduced, rs.clusters,
                  rs.hypotheses, rs.distance_evals, d.columns.size());
      RansacConfig gc;
      gc.use_clustering = false;
      gc.max_lines_per_cluster = 200;  // one "cluster" holds every wall
      RansacDetector g(gc);
      Detections dg;
      const auto stg = timed("ransac global", [&] { dg = g.run(f); }, std::max(5, reps / 3), 1);
      report("ransac, one global sequential RANSAC", stg, accuracy(s, dg));
      const auto& gs = g.stats();
      std::printf("%-44s   stages (last run): reduce %.2f ms, fit %.2f ms; %lld hypotheses, %lld distance evals\n",
                  "", gs.reduce_ms, gs.fit_ms, gs.hypotheses, gs.distance_evals);
      ratio("global RANSAC / DBSCAN-aided", stg, st);
    }
  }
  // Hough pre-processing over several scenes: mean GT coverage (accuracy only).
  std::printf("\n=== Hough pre-processing, mean over 8 cluttered halls (seeds 10..17) ===\n");
  for (auto pp : {HoughPreprocess::kNone, HoughPreprocess::kEdges, HoughPreprocess::kThin}) {
    HoughConfig hc;
    hc.preprocess = pp;
    HoughDetector h(hc);
    double cov = 0, ang = 0, off = 0, walls = 0, cpu = 0, matched = 0;
    for (unsigned seed = 10; seed < 18; ++seed) {
      const Scene s = hall(true, seed);
      const std::vector<Vec2f> pts = scan(s, true, seed + 100);
      cv::Mat bev;
      rast.run(std::span<const Vec2f>(pts), bev);
      const Frame f{std::span<const Vec2f>(pts), bev, grid};
      Detections d;
      cpu += cpu_median_ms([&] { d = h.run(f); }, 5) / 8;
      const Accuracy a = accuracy(s, d);
      cov += a.recall / 8, ang += a.angle_deg / 8, off += a.offset_m / 8, walls += a.walls / 8.0;
      matched += a.matched / 8.0;
    }
    std::printf("%-18s mean GT coverage %5.1f %%  matched %.2f/4  angle %.3f deg  offset %.1f mm  walls %.1f  "
                "thread-CPU %.2f ms\n",
                pp == HoughPreprocess::kNone ? "binary" : pp == HoughPreprocess::kEdges ? "edge step" : "thinning",
                100 * cov, matched, ang, 1000 * off, walls, cpu);
  }
  return 0;
}
