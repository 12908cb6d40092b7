// Uses the installed headers end to end: points → BEV image.
#include <bevstruct/bevstruct.hpp>
#include <cstdio>
#include <vector>

int main() {
  std::vector<bevstruct::Vec2f> pts;
  for (int i = 0; i < 100; ++i) pts.emplace_back(2.0f, -1.0f + 0.02f * float(i));
  bevstruct::RasterizeConfig cfg;
  cfg.grid = bevstruct::BevGrid(0.02, 512, 512);
  bevstruct::Rasterizer rast(cfg);
  cv::Mat img;
  const auto st = rast.run(std::span<const bevstruct::Vec2f>(pts), img);
  std::printf("bevstruct %s: %zu points in image, %d occupied pixels\n", bevstruct::version(), st.points_in_image,
              cv::countNonZero(img));
  return (st.points_in_image == 100 && cv::countNonZero(img) == 100) ? 0 : 1;
}
