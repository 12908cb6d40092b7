// libFuzzer: the whole pipeline on arbitrary point arrays, poses and configs
// (a small BEV so each run is fast). The config either validates or throws
// bevstruct::Error; process() either runs or throws Error (non-finite input);
// the map is always finite and writes to JSON.
#include <vector>

#include <opencv2/core.hpp>

#include "bevstruct/io/map_json.hpp"
#include "bevstruct/pipeline/pipeline.hpp"
#include "fuzz_common.hpp"

using namespace bevstruct;

// OpenCV's thread pool (TBB here) would park workers that spin beside the
// fuzzer and, in a long run beside a second fuzzer, cost more than they give:
// the detectors run on one thread, as the single-thread latency benchmarks do.
extern "C" int LLVMFuzzerInitialize(int*, char***) {
  cv::setNumThreads(1);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  fuzz::Bytes b(data, size);
  PipelineConfig cfg;
  const int px = 32 * b.range(1, 8);
  cfg.bev.grid = BevGrid(0.01 + 0.09 * (b.u8() / 255.0), px, px);
  cfg.detector = DetectorKind(b.range(0, 2));  // hough, lsd, ransac (YOLO needs a model file)
  cfg.flatten.z_min_m = b.f32(-2.f, 1.f);
  cfg.flatten.z_max_m = b.f32(-1.f, 3.f);
  cfg.flatten.min_range_m = b.f32(0.f, 1.f);
  cfg.flatten.max_range_m = b.f32(0.f, 40.f);
  cfg.flatten.vertical_filter = b.u8() & 1;
  cfg.level_with_pose = b.u8() & 1;
  const std::uint8_t h = b.u8();
  cfg.height.enabled = h & 1;  // height cells in flatten, height evidence and the clutter test in global fusion
  cfg.flatten.reach_top_filter = h & 2;
  cfg.height.z_top_m = b.f32(-1.f, 3.f);  // below z_min_m: the config must refuse it
  std::optional<Pipeline> pipe;
  try {
    pipe.emplace(cfg);
  } catch (const Error&) {
    return 0;
  }
  const int frames = b.range(1, 3);
  for (int f = 0; f < frames; ++f) {
    const int n = b.range(0, 400);
    const float ext = (b.u8() & 1) ? 6.f : 1e3f;
    std::vector<Vec3f> cloud;
    for (int i = 0; i < n && b.left() > 0; ++i) {
      if (b.u8() < 16 && !cloud.empty()) {
        cloud.push_back(cloud.back());
        continue;
      }
      cloud.emplace_back(b.f32(-ext, ext), b.f32(-ext, ext), b.f32(-1.f, 2.f));
    }
    const int pose_kind = b.range(0, 2);
    try {
      if (pose_kind == 0) {
        pipe->process(std::span<const Vec3f>(cloud));
      } else if (pose_kind == 1) {
        pipe->process(std::span<const Vec3f>(cloud), SE2d(b.f32(-50, 50), b.f32(-50, 50), b.f32(-4, 4)));
      } else {
        Mat4<double> T = Mat4<double>::Identity();
        const double roll = b.f32(-0.3f, 0.3f), pitch = b.f32(-0.3f, 0.3f), yaw = b.f32(-4, 4);
        T.topLeftCorner<3, 3>() = (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                                   Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                                   Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
                                      .toRotationMatrix();
        T(0, 3) = b.f32(-50, 50);
        T(1, 3) = b.f32(-50, 50);
        pipe->process(std::span<const Vec3f>(cloud), &T);
      }
    } catch (const Error&) {
      continue;
    }
  }
  const StructuralMap m = pipe->map(true);
  for (const auto& w : m.walls)
    if (!(std::isfinite(w.line.rho) && std::isfinite(w.line.alpha) && std::isfinite(w.tall_m) && w.tall_m >= 0 &&
          std::isfinite(w.low_m) && w.low_m >= 0))
      __builtin_trap();
  (void)map_to_json_string(m);
  return 0;
}
