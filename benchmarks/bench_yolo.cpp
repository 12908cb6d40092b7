// YOLO-OBB detector speed: model inference per size and input size on 1 and 2
// threads, the whole detector per frame with its stage breakdown, peak RSS,
// and the classic detectors (LSD, Hough) on the same frame as the alternative.
//
// Usage: bench_yolo [MODELS_DIR=models] [FIXTURE_PNG=tests/fixtures/yolo/frame_000.png]
// Looks for MODELS_DIR/yolo_obb.onnx (default: xs at 640 px), yolo_obb_<size>.onnx (320 px)
// and yolo_obb_<size>_<px>.onnx (other input sizes; see BENCHMARKS.md for the
// export command). Missing files are reported and skipped.
#include <sys/resource.h>

#include <cstdio>
#include <filesystem>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "bench_common.hpp"
#include "bevstruct/detect/hough.hpp"
#include "bevstruct/detect/lsd.hpp"
#include "bevstruct/detect/yolo_obb.hpp"

using namespace bevstruct;
namespace fs = std::filesystem;

static double peak_rss_mb() {
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  return double(ru.ru_maxrss) / 1024.0;  // Linux: KiB
}

int main(int argc, char** argv) {
  const std::string dir = argc > 1 ? argv[1] : "python/bevstruct/models";
  const std::string fixture = argc > 2 ? argv[2] : "tests/fixtures/yolo/frame_000.png";
  // A 2048² BEV at 2 cm/px (the pipeline default, ±20.5 m): the bundled 5 cm
  // fixture frame (±8 m) upsampled (nearest) to 800² and pasted around the sensor.
  cv::Mat small = cv::imread(fixture, cv::IMREAD_GRAYSCALE);
  if (small.empty()) {
    std::fprintf(stderr, "cannot read %s\n", fixture.c_str());
    return 1;
  }
  const BevGrid grid(0.02, 2048, 2048);
  cv::Mat bev = cv::Mat::zeros(2048, 2048, CV_8UC1), up;
  cv::resize(small, up, cv::Size(800, 800), 0, 0, cv::INTER_NEAREST);
  cv::threshold(up, up, 0, 255, cv::THRESH_BINARY);
  up.copyTo(bev(cv::Rect(624, 624, 800, 800)));
  Frame frame;
  frame.bev = bev;
  frame.grid = grid;

  std::printf("== whole detector per frame, default config (2048² BEV, 2 cm/px, crop ±16 m → 640 px)\n");
  const std::string def = dir + "/yolo_obb.onnx";
  double t_yolo_1 = 0;
  if (fs::exists(def)) {
    YoloObbConfig c;
    c.model_path = def;
    YoloObbDetectorCv det(c);
    for (int threads : {1, 2}) {
      cv::setNumThreads(threads);
      std::vector<double> pre, inf, post;
      const auto st = bench::run(
          [&] {
            auto d = det.run(frame);
            bench::keep(d);
            pre.push_back(det.last_timing().preprocess_ms);
            inf.push_back(det.last_timing().inference_ms);
            post.push_back(det.last_timing().postprocess_ms);
          },
          30, 5);
      bench::print("yolo detector run(), threads=" + std::to_string(threads), st);
      const auto m = [](std::vector<double> v) { return bench::summarize(std::move(v)).median_ms; };
      std::printf("   stages (median): preprocess %.2f ms, inference %.2f ms, decode+NMS+metric %.2f ms; walls %zu\n",
                  m(pre), m(inf), m(post), det.run(frame).walls.size());
      if (threads == 1) t_yolo_1 = st.median_ms;
    }
    std::printf("peak RSS after loading the default model and running it: %.1f MB (paper: 570 MB)\n", peak_rss_mb());
  } else {
    std::printf("%s absent: skipped\n", def.c_str());
  }

  std::printf("\n== alternative: classic detectors on the same frame (threads=1)\n");
  cv::setNumThreads(1);
  {
    LsdDetector lsd;
    const auto st = bench::run([&] { bench::keep(lsd.run(frame)); }, 30, 3);
    bench::print("lsd detector run()", st);
    if (t_yolo_1 > 0) std::printf("   yolo / lsd = %.2f\n", t_yolo_1 / st.median_ms);
  }
  {
    HoughDetector hough;
    const auto st = bench::run([&] { bench::keep(hough.run(frame)); }, 30, 3);
    bench::print("hough detector run()", st);
    if (t_yolo_1 > 0) std::printf("   yolo / hough = %.2f\n", t_yolo_1 / st.median_ms);
  }

  std::printf("\n== model inference only (OpenCV DNN), per model size and input size\n");
  for (const std::string size : {"s", "xs"}) {
    for (int px : {256, 320, 384, 640}) {
      const std::string p = px == 320 ? dir + "/yolo_obb_" + size + ".onnx"
                                      : dir + "/yolo_obb_" + size + "_" + std::to_string(px) + ".onnx";
      if (!fs::exists(p)) {
        std::printf("%-44s absent: skipped\n", p.c_str());
        continue;
      }
      YoloObbConfig c;
      c.model_path = p;
      c.input_px = px;
      c.crop_half_extent_m = 0.025 * px;  // keep 5 cm per input pixel
      YoloObbDetectorCv det(c);
      det.preprocess(bev, grid);
      const cv::Mat input = det.input().clone();
      double t1 = 0;
      for (int threads : {1, 2}) {
        cv::setNumThreads(threads);
        const auto st = bench::run([&] { bench::keep(det.infer(input)); }, 30, 5);
        bench::print("infer " + size + " @" + std::to_string(px) + " threads=" + std::to_string(threads), st);
        if (threads == 1) t1 = st.median_ms;
        else std::printf("   1-thread / 2-thread = %.2f\n", t1 / st.median_ms);
      }
    }
  }
  std::printf("\npeak RSS of the whole benchmark (all models loaded): %.1f MB\n", peak_rss_mb());
  return 0;
}
