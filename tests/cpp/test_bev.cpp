#include "catch.hpp"
#include <random>

#include "bevstruct/bev/bev_grid.hpp"
#include "bevstruct/bev/rasterize.hpp"

using namespace bevstruct;

TEST_CASE("BevGrid metre <-> pixel round trips are exact", "[bev]") {
  const BevGrid g(0.02, 1024, 768);
  CHECK(g.sensor_col_px() == 512);
  CHECK(g.sensor_row_px() == 384);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-30, 30);
  for (int i = 0; i < 10000; ++i) {
    const Vec2d p(u(rng), u(rng));
    REQUIRE((g.pixel_to_metric(g.metric_to_pixel(p)) - p).norm() < 1e-12);
    const Vec2d uv(u(rng) * 10, u(rng) * 10);
    REQUIRE((g.metric_to_pixel(g.pixel_to_metric(uv)) - uv).norm() < 1e-9);
  }
  // Axis conventions: forward (+x) is up (smaller row), left (+y) is left (smaller col).
  const Vec2d fwd = g.metric_to_pixel(Vec2d(1.0, 0.0));
  CHECK(fwd.x() == Approx(512));
  CHECK(fwd.y() == Approx(384 - 50));
  const Vec2d left = g.metric_to_pixel(Vec2d(0.0, 1.0));
  CHECK(left.x() == Approx(512 - 50));
  int c, r;
  g.pixel_index(0.0, 0.0, c, r);
  CHECK(c == 512);
  CHECK(r == 384);
  g.pixel_index(0.0101, -0.0099, c, r);  // just over half a pixel forward
  CHECK(r == 383);
  CHECK(c == 512);
}

TEST_CASE("BevGrid rejects absurd parameters with a clear error", "[bev]") {
  CHECK_THROWS_WITH(BevGrid(0.0, 10, 10), bvt::Contains("resolution_m_per_px"));
  CHECK_THROWS_WITH(BevGrid(-0.02, 10, 10), bvt::Contains("resolution_m_per_px"));
  CHECK_THROWS_WITH(BevGrid(std::nan(""), 10, 10), bvt::Contains("resolution_m_per_px"));
  CHECK_THROWS_WITH(BevGrid(0.02, 0, 10), bvt::Contains("width_px"));
  CHECK_THROWS_WITH(BevGrid(0.02, 10, 16385), bvt::Contains("height_px"));
  CHECK_THROWS_AS(BevGrid::centered(0.001, 100.0), Error);
  CHECK_NOTHROW(BevGrid(0.02, 16384, 1));
}

TEST_CASE("rasterize sets exactly the pixels of the points", "[bev]") {
  RasterizeConfig cfg;
  cfg.grid = BevGrid(0.05, 200, 100);
  Rasterizer rast(cfg);
  std::vector<Vec2f> pts;
  std::mt19937 rng(6);
  std::uniform_real_distribution<float> u(-8.f, 8.f);
  for (int i = 0; i < 3000; ++i) pts.emplace_back(u(rng), u(rng));
  cv::Mat img;
  const auto st = rast.run(std::span<const Vec2f>(pts), img);
  REQUIRE(img.type() == CV_8UC1);
  cv::Mat oracle = cv::Mat::zeros(100, 200, CV_8UC1);
  std::size_t inside = 0;
  for (const auto& p : pts) {
    int c, r;
    cfg.grid.pixel_index(p.x(), p.y(), c, r);
    if (cfg.grid.contains(c, r)) {
      oracle.at<std::uint8_t>(r, c) = kOccupied;
      ++inside;
    }
  }
  CHECK(st.points_in_image == inside);
  CHECK(cv::countNonZero(img != oracle) == 0);
  // Only 0 and 255 appear.
  CHECK(cv::countNonZero((img != 0) & (img != 255)) == 0);
}

TEST_CASE("rasterize: empty input, dilation, non-finite points", "[bev]") {
  RasterizeConfig cfg;
  cfg.grid = BevGrid(0.02, 64, 64);
  cfg.dilation_px = 1;
  Rasterizer rast(cfg);
  cv::Mat img;
  std::vector<Vec2d> none;
  CHECK(rast.run(std::span<const Vec2d>(none), img).points_in_image == 0);
  CHECK(cv::countNonZero(img) == 0);
  CHECK(occupied_bounds(img).area() == 0);
  std::vector<Vec2d> one{Vec2d(0, 0)};
  rast.run(std::span<const Vec2d>(one), img);
  CHECK(cv::countNonZero(img) == 9);
  const cv::Rect r = occupied_bounds(img, 2);
  CHECK(r == cv::Rect(31 - 2, 31 - 2, 3 + 4, 3 + 4));
  std::vector<Vec2d> bad{Vec2d(std::nan(""), 0)};
  CHECK_THROWS_AS(rast.run(std::span<const Vec2d>(bad), img), Error);
  RasterizeConfig badcfg;
  badcfg.dilation_px = -1;
  CHECK_THROWS_AS(Rasterizer(badcfg), Error);
}

TEST_CASE("occupied pixels and bounds equal OpenCV's on random images, odd widths and views", "[bev][property]") {
  // for_each_occupied skips 32-byte zero blocks; the oracle is cv::findNonZero
  // (row-major too) and cv::boundingRect, on whole images and on views into a
  // larger one (rows not contiguous), with widths that are not whole blocks.
  std::mt19937 rng(7);
  for (int trial = 0; trial < 40; ++trial) {
    const int rows = 1 + int(rng() % 90), cols = 1 + int(rng() % 150);
    cv::Mat big = cv::Mat::zeros(rows + 6, cols + 9, CV_8UC1);
    cv::Mat img = trial % 2 ? big(cv::Rect(5, 3, cols, rows)) : cv::Mat(cv::Mat::zeros(rows, cols, CV_8UC1));
    const int n = trial % 5 == 0 ? 0 : 1 + int(rng() % 40);
    for (int k = 0; k < n; ++k) img.at<std::uint8_t>(int(rng() % unsigned(rows)), int(rng() % unsigned(cols))) = 255;
    if (trial % 2) big.at<std::uint8_t>(0, 0) = 255;  // outside the view: must not count
    std::vector<cv::Point> got, expect;
    for_each_occupied(img, [&](int u, int v) { got.emplace_back(u, v); });
    if (cv::countNonZero(img) > 0) cv::findNonZero(img, expect);
    INFO("trial " << trial << " " << rows << "x" << cols);
    CHECK(got == expect);
    const cv::Rect r = cv::boundingRect(img);
    CHECK(occupied_bounds(img) == (r.area() ? r : cv::Rect()));
    const cv::Rect g = occupied_bounds(img, 3);
    CHECK(g == (r.area() ? cv::Rect(r.x - 3, r.y - 3, r.width + 6, r.height + 6) & cv::Rect(0, 0, cols, rows) : cv::Rect()));
  }
}
