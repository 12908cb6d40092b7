#pragma once
/// @file Zhang–Suen thinning (T. Y. Zhang, C. Y. Suen, CACM 27(3), 1984) of a
/// binary CV_8UC1 image: repeatedly peels boundary pixels whose removal keeps
/// 8-connectivity, in two alternating sub-iterations, until nothing changes.
/// Only used as the optional `HoughPreprocess::kThin` step (see hough.hpp for
/// the measured decision). Internal (namespace detail).

#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

namespace bevstruct::detail {

/// Thins `img` in place (non-zero = foreground; output 0 / 255). `marks` is a
/// reusable buffer.
inline void zhang_suen_thin(cv::Mat& img, std::vector<std::pair<int, int>>& marks) {
  CV_Assert(img.type() == CV_8UC1);
  const int H = img.rows, W = img.cols;
  auto at = [&](int r, int c) -> int { return (r >= 0 && c >= 0 && r < H && c < W && img.at<std::uint8_t>(r, c)) ? 1 : 0; };
  bool changed = true;
  while (changed) {
    changed = false;
    for (int pass = 0; pass < 2; ++pass) {
      marks.clear();
      for (int r = 0; r < H; ++r) {
        const std::uint8_t* row = img.ptr<std::uint8_t>(r);
        for (int c = 0; c < W; ++c) {
          if (!row[c]) continue;
          // Neighbours P2..P9 clockwise from north.
          const int p2 = at(r - 1, c), p3 = at(r - 1, c + 1), p4 = at(r, c + 1), p5 = at(r + 1, c + 1);
          const int p6 = at(r + 1, c), p7 = at(r + 1, c - 1), p8 = at(r, c - 1), p9 = at(r - 1, c - 1);
          const int B = p2 + p3 + p4 + p5 + p6 + p7 + p8 + p9;
          if (B < 2 || B > 6) continue;
          const int A = (!p2 && p3) + (!p3 && p4) + (!p4 && p5) + (!p5 && p6) + (!p6 && p7) + (!p7 && p8) +
                        (!p8 && p9) + (!p9 && p2);
          if (A != 1) continue;
          if (pass == 0 ? ((p2 && p4 && p6) || (p4 && p6 && p8)) : ((p2 && p4 && p8) || (p2 && p6 && p8))) continue;
          marks.emplace_back(r, c);
        }
      }
      for (auto [r, c] : marks) img.at<std::uint8_t>(r, c) = 0;
      changed = changed || !marks.empty();
    }
  }
}

}  // namespace bevstruct::detail
