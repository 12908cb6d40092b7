// YOLO-OBB runner: decoding, NMS, transforms, metric conversion, model loading
// and the committed model on a bundled synthetic frame.
#include "catch.hpp"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <opencv2/imgcodecs.hpp>
#include <random>

#include "bevstruct/detect/yolo_obb.hpp"

using namespace bevstruct;
namespace fs = std::filesystem;

template class bevstruct::YoloObbDetector<bevstruct::OpenCvDnnBackend>;

namespace {
constexpr double PI = std::numbers::pi;
const std::string kModel = std::string(BEVSTRUCT_SOURCE_DIR) + "/python/bevstruct/models/yolo_obb.onnx";
const std::string kFixtures = std::string(BEVSTRUCT_SOURCE_DIR) + "/tests/fixtures/yolo";

/// A [1, 4 + nc + 1, N] tensor holding `boxes` in its first columns, zeros elsewhere.
cv::Mat make_output(const std::vector<ObbBox>& boxes, int nc, int n) {
  cv::Mat out(std::vector<int>{1, 4 + nc + 1, n}, CV_32F, cv::Scalar(0));
  float* p = out.ptr<float>();
  for (int i = 0; i < int(boxes.size()); ++i) {
    const auto& b = boxes[std::size_t(i)];
    p[0 * n + i] = b.cx;
    p[1 * n + i] = b.cy;
    p[2 * n + i] = b.w;
    p[3 * n + i] = b.h;
    for (int c = 0; c < nc; ++c) p[(4 + c) * n + i] = (c == b.class_id) ? b.score : 0.01f;
    p[(4 + nc) * n + i] = b.angle_rad;
  }
  return out;
}

/// Wall match used by the validation report (python/bevstruct/train/metrics.py):
/// angle ≤ 10°, midpoint-to-line distance ≤ max(0.15 m, band/2), 1D IoU ≥ 0.5.
bool wall_matches(const Segment2d& p, const Segment2d& g, double band) {
  const Vec2d gd = g.p2 - g.p1, pd = p.p2 - p.p1;
  const double gl = gd.norm(), pl = pd.norm();
  if (gl < 1e-9 || pl < 1e-9) return false;
  const Vec2d gu = gd / gl, pu = pd / pl;
  if (std::abs(gu.dot(pu)) < std::cos(10.0 * PI / 180.0)) return false;
  const Vec2d n(-gu.y(), gu.x());
  if (std::abs((0.5 * (p.p1 + p.p2) - g.p1).dot(n)) > std::max(0.15, band / 2)) return false;
  double a = (p.p1 - g.p1).dot(gu), b = (p.p2 - g.p1).dot(gu);
  if (a > b) std::swap(a, b);
  const double inter = std::max(0.0, std::min(b, gl) - std::max(a, 0.0));
  const double uni = std::max(b, gl) - std::min(a, 0.0);
  return inter / uni >= 0.5;
}

// The model ships in the package (python/bevstruct/models/): its absence is a failure, not a skip.
bool have_model() {
  INFO("the shipped model " << kModel);
  REQUIRE(fs::is_regular_file(kModel));
  return true;
}
}  // namespace

TEST_CASE("yolo decode keeps known boxes of both classes above the threshold", "[yolo]") {
  const int nc = 2, n = 64;
  std::vector<ObbBox> in = {{100.f, 50.f, 80.f, 4.f, 0.3f, 0.9f, 0},
                            {20.f, 30.f, 10.f, 10.f, 0.0f, 0.7f, 1},
                            {200.f, 200.f, 30.f, 3.f, 1.0f, 0.2f, 0}};  // below 0.25
  std::vector<ObbBox> out;
  decode_obb_output(make_output(in, nc, n), nc, 0.25, 100, out);
  REQUIRE(out.size() == 2);
  std::sort(out.begin(), out.end(), [](auto& a, auto& b) { return a.score > b.score; });
  CHECK(out[0].class_id == 0);
  CHECK(out[0].cx == Approx(100));
  CHECK(out[0].cy == Approx(50));
  CHECK(out[0].w == Approx(80));
  CHECK(out[0].h == Approx(4));
  CHECK(out[0].angle_rad == Approx(0.3));
  CHECK(out[1].class_id == 1);
  CHECK(out[1].score == Approx(0.7));
  // 2-D [C, N] form is accepted too.
  cv::Mat t = make_output(in, nc, n);
  cv::Mat t2(2, std::vector<int>{4 + nc + 1, n}.data(), CV_32F, t.ptr<float>());
  decode_obb_output(t2, nc, 0.25, 100, out);
  CHECK(out.size() == 2);
  // max_candidates keeps the best.
  decode_obb_output(t, nc, 0.25, 1, out);
  REQUIRE(out.size() == 1);
  CHECK(out[0].score == Approx(0.9));
}

TEST_CASE("yolo decode rejects wrong layouts with clear errors", "[yolo]") {
  std::vector<ObbBox> out;
  cv::Mat wrong_rows(std::vector<int>{1, 6, 10}, CV_32F, cv::Scalar(0));
  CHECK_THROWS_AS(decode_obb_output(wrong_rows, 2, 0.25, 10, out), IoError);
  CHECK_THROWS_WITH(decode_obb_output(wrong_rows, 2, 0.25, 10, out), bvt::Contains("4 + nc + 1 = 7"));
  cv::Mat four_d(std::vector<int>{1, 7, 10, 1}, CV_32F, cv::Scalar(0));
  CHECK_THROWS_AS(decode_obb_output(four_d, 2, 0.25, 10, out), IoError);
  cv::Mat ints(std::vector<int>{1, 7, 10}, CV_32S, cv::Scalar(0));
  CHECK_THROWS_AS(decode_obb_output(ints, 2, 0.25, 10, out), IoError);
}

TEST_CASE("yolo decode skips non-finite boxes", "[yolo]") {
  std::vector<ObbBox> in = {{10.f, 10.f, 5.f, 5.f, 0.f, 0.9f, 0}, {20.f, 20.f, 5.f, 5.f, 0.f, 0.9f, 1}};
  cv::Mat t = make_output(in, 2, 8);
  t.ptr<float>()[0] = std::numeric_limits<float>::quiet_NaN();  // cx of box 0
  std::vector<ObbBox> out;
  decode_obb_output(t, 2, 0.25, 10, out);
  REQUIRE(out.size() == 1);
  CHECK(out[0].class_id == 1);
}

TEST_CASE("yolo wall from a box is the long-axis centre line for any angle and side order", "[yolo]") {
  const BevGrid grid(0.02, 1024, 1024);
  const CropTransform t = CropTransform::make(grid, 320, 8.0);
  // Around the wrap-around of the head's range [−π/4, 3π/4) and of ±π.
  for (double ang : {-PI / 4, -PI / 4 + 1e-4, 0.0, PI / 2 - 1e-4, PI / 2, 3 * PI / 4 - 1e-4, PI - 1e-4, -PI}) {
    const float L = 100.f, T = 3.f;
    const ObbBox a{160.f, 120.f, L, T, float(ang), 0.9f, 0};                         // w along θ
    const ObbBox b{160.f, 120.f, T, L, float(ang - PI / 2), 0.9f, 0};               // the same box, sides swapped
    const ObbBox c{160.f, 120.f, L, T, float(ang + PI), 0.9f, 0};                   // θ + π
    const WallDetection wa = obb_to_wall(a, t, grid), wb = obb_to_wall(b, t, grid), wc = obb_to_wall(c, t, grid);
    const double m_per_in = t.scale * grid.resolution_m_per_px();
    CHECK(wa.thickness_m == Approx(T * m_per_in));
    CHECK(wb.thickness_m == Approx(T * m_per_in));
    CHECK((wa.segment.p2 - wa.segment.p1).norm() == Approx(L * m_per_in));
    // Same segment up to endpoint order.
    const auto same = [](const Segment2d& s, const Segment2d& r) {
      const double d1 = (s.p1 - r.p1).norm() + (s.p2 - r.p2).norm();
      const double d2 = (s.p1 - r.p2).norm() + (s.p2 - r.p1).norm();
      return std::min(d1, d2) < 1e-4;
    };
    CHECK(same(wa.segment, wb.segment));
    CHECK(same(wa.segment, wc.segment));
    // The midpoint is the box centre mapped through the transform and BevGrid.
    const Vec2d mid = 0.5 * (wa.segment.p1 + wa.segment.p2);
    const Vec2d want = grid.pixel_to_metric(t.input_to_bev(Vec2d(160, 120)));
    CHECK((mid - want).norm() < 1e-6);
  }
}

TEST_CASE("yolo crop transform is exact and inverts through BevGrid", "[yolo]") {
  for (double res : {0.02, 0.025, 0.04, 0.05}) {
    const BevGrid grid(res, 1024, 1024);
    const CropTransform t = CropTransform::make(grid, 320, 8.0);
    CHECK(t.scale == Approx(double(t.side) / 320.0));
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> U(-7.5, 7.5);
    for (int i = 0; i < 50; ++i) {
      const Vec2d p_m(U(rng), U(rng));
      const Vec2d q = t.bev_to_input(grid.metric_to_pixel(p_m));
      const Vec2d back = grid.pixel_to_metric(t.input_to_bev(q));
      CHECK((back - p_m).norm() < 1e-9);
    }
    // The sensor lands in the centre of the input within one BEV pixel.
    const Vec2d qs = t.bev_to_input(grid.metric_to_pixel(Vec2d(0, 0)));
    CHECK(std::abs(qs.x() - 160.0) <= 1.0 / t.scale);
    CHECK(std::abs(qs.y() - 160.0) <= 1.0 / t.scale);
  }
}

TEST_CASE("yolo preprocessing crops around the sensor and pads outside the image", "[yolo]") {
  const BevGrid grid(0.02, 200, 100);  // smaller than the ±8 m crop: padded
  cv::Mat bev = cv::Mat::zeros(100, 200, CV_8UC1);
  bev.at<std::uint8_t>(50, 100) = 255;  // the sensor pixel
  const CropTransform t = CropTransform::make(grid, 320, 8.0);
  cv::Mat crop, cropf, input;
  preprocess_bev(bev, t, crop, cropf, input);
  REQUIRE(input.type() == CV_32FC1);
  REQUIRE(input.rows == 320);
  // Area resize preserves the mass: one pixel of value 1 over scale² input px.
  CHECK(cv::sum(input)[0] == Approx(1.0 / (t.scale * t.scale)).epsilon(1e-4));
  double mx;
  cv::Point at;
  cv::minMaxLoc(input, nullptr, &mx, nullptr, &at);
  const Vec2d q = t.bev_to_input(Vec2d(100, 50));
  CHECK(std::abs(at.x + 0.5 - q.x()) <= 1.0);
  CHECK(std::abs(at.y + 0.5 - q.y()) <= 1.0);
  CHECK_THROWS_AS(preprocess_bev(cv::Mat(), t, crop, cropf, input), Error);
}

TEST_CASE("yolo NMS keeps one box for overlapping duplicates", "[yolo]") {
  std::vector<ObbBox> boxes = {
      {100.f, 100.f, 80.f, 4.f, 0.20f, 0.9f, 0},
      {101.f, 100.5f, 78.f, 4.f, 0.21f, 0.8f, 0},   // duplicate of the first
      {100.f, 102.f, 80.f, 2.f, 0.20f, 0.7f, 0},    // thin duplicate offset by 2 px across
      {100.f, 200.f, 80.f, 4.f, 0.20f, 0.85f, 0},   // another wall
      {100.f, 100.f, 10.f, 10.f, 0.0f, 0.6f, 1},    // a column on top: other class, kept
      {101.f, 101.f, 10.f, 10.f, 0.1f, 0.5f, 1},    // its duplicate
  };
  const auto kept = rotated_nms(boxes, 0.45, 6.0, 100);
  REQUIRE(kept.size() == 3);
  CHECK(kept[0].score == Approx(0.9));
  CHECK(kept[1].score == Approx(0.85));
  CHECK(kept[2].class_id == 1);
  CHECK(kept[2].score == Approx(0.6));
  // Without the side floor the thin duplicate survives: the floor is what removes it.
  CHECK(rotated_nms(boxes, 0.45, 0.0, 100).size() == 4);
  CHECK(rotated_nms(boxes, 0.45, 6.0, 2).size() == 2);
  // A fragment lying inside a longer, stronger wall box: dropped by containment only.
  const std::vector<ObbBox> frag = {{100.f, 100.f, 120.f, 4.f, 0.5f, 0.9f, 0},
                                    {100.f + 30.f * std::cos(0.5f), 100.f + 30.f * std::sin(0.5f), 40.f, 4.f, 0.5f, 0.6f, 0}};
  CHECK(rotated_nms(frag, 0.45, 6.0, 100, 0.7).size() == 1);
  CHECK(rotated_nms(frag, 0.45, 6.0, 100, 1.01).size() == 2);
  CHECK(rotated_nms({}, 0.45, 6.0, 10).empty());
}

TEST_CASE("yolo config validation names the field", "[yolo]") {
  YoloObbConfig c;
  CHECK_NOTHROW(c.validate());
  c.input_px = 300;
  CHECK_THROWS_WITH(c.validate(), bvt::Contains("input_px"));
  c = {};
  c.conf_threshold = 1.5;
  CHECK_THROWS_WITH(c.validate(), bvt::Contains("conf_threshold"));
  c = {};
  c.crop_half_extent_m = -1;
  CHECK_THROWS_WITH(c.validate(), bvt::Contains("crop_half_extent_m"));
  c = {};
  c.column_class = 0;
  CHECK_THROWS_WITH(c.validate(), bvt::Contains("differ"));
}

TEST_CASE("yolo missing and corrupt models give IoError", "[yolo]") {
  YoloObbConfig c;
  c.model_path = "/nonexistent/dir/model.onnx";
  CHECK_THROWS_AS(YoloObbDetectorCv(c), IoError);
  CHECK_THROWS_WITH(YoloObbDetectorCv(c), bvt::Contains("not found"));
  const fs::path bad = fs::temp_directory_path() / "bevstruct_test_corrupt_yolo.onnx";
  {
    std::ofstream f(bad, std::ios::binary);
    f << "this is not an onnx protobuf \x01\x02\x03";
  }
  c.model_path = bad.string();
  CHECK_THROWS_AS(YoloObbDetectorCv(c), IoError);
  fs::remove(bad);
}

TEST_CASE("yolo model with the wrong output layout gives IoError", "[yolo]") {
  const std::string p = kFixtures + "/wrong_layout.onnx";  // a 1-conv model with output [1, 6, N]
  if (!fs::exists(p)) {
    WARN("fixture wrong_layout.onnx absent");
    return;
  }
  YoloObbConfig c;
  c.model_path = p;
  c.input_px = 320;  // the size the fixture was exported at
  CHECK_THROWS_AS(YoloObbDetectorCv(c), IoError);
  CHECK_THROWS_WITH(YoloObbDetectorCv(c), bvt::Contains("Ultralytics OBB layout"));
}

TEST_CASE("yolo committed model rejects a wrong input size", "[yolo]") {
  if (!have_model()) return;
  YoloObbConfig c;
  c.model_path = kModel;
  c.input_px = 256;
  CHECK_THROWS_AS(YoloObbDetectorCv(c), IoError);
  c.input_channels = 3;
  c.input_px = 640;  // the right size, but the model has 1 input channel
  CHECK_THROWS_AS(YoloObbDetectorCv(c), IoError);
}

namespace {
// Wall-segment F1 of the committed model on the bundled frames (-1: no model).
double committed_model_f1() {
  if (!have_model()) return -1.0;
  YoloObbConfig c;
  c.model_path = kModel;
  YoloObbDetectorCv det(c);
  STATIC_REQUIRE(Detector<YoloObbDetectorCv>);
  int tp = 0, fp = 0, fn = 0, frames = 0;
  for (const auto& entry : fs::directory_iterator(kFixtures)) {
    if (entry.path().extension() != ".json" || entry.path().stem().string().rfind("frame_", 0) != 0) continue;
    std::ifstream f(entry.path());
    const auto j = nlohmann::json::parse(f);
    const cv::Mat bev = cv::imread((kFixtures + "/" + j["image"].get<std::string>()), cv::IMREAD_GRAYSCALE);
    REQUIRE(!bev.empty());
    const BevGrid grid(j["resolution_m_per_px"].get<double>(), bev.cols, bev.rows, j["sensor_col_px"].get<double>(),
                       j["sensor_row_px"].get<double>());
    Frame fr;
    fr.bev = bev;
    fr.grid = grid;
    const Detections d = det.run(fr);
    std::vector<bool> used(j["walls"].size(), false);
    for (const auto& w : d.walls) {
      bool hit = false;
      for (std::size_t k = 0; k < j["walls"].size() && !hit; ++k) {
        const auto& g = j["walls"][k];
        const Segment2d gs(Vec2d(g["p1"][0], g["p1"][1]), Vec2d(g["p2"][0], g["p2"][1]));
        if (!used[k] && wall_matches(w.segment, gs, g["band_m"].get<double>())) used[k] = hit = true;
      }
      (hit ? tp : fp)++;
    }
    for (bool u : used) fn += !u;
    ++frames;
    CHECK(d.raw.crop.width > 0);
    CHECK(d.raw.pixel_segments.size() == d.walls.size());
  }
  REQUIRE(frames > 0);
  const double P = tp / std::max(1.0, double(tp + fp)), R = tp / std::max(1.0, double(tp + fn));
  const double F1 = (P + R) > 0 ? 2 * P * R / (P + R) : 0.0;
  INFO("frames " << frames << " tp " << tp << " fp " << fp << " fn " << fn << " F1 " << F1);
  return F1;
}
}  // namespace

// The acceptance bar: the shipped model with the default config finds the walls of the
// bundled synthetic frames. Measured F1 0.95 (21 walls, 3 short ones missed; python/bevstruct/models/MODEL_CARD.md).
TEST_CASE("yolo committed model reaches F1 0.9 on the bundled frames", "[yolo]") {
  const double F1 = committed_model_f1();
  REQUIRE(F1 >= 0);  // < 0: the model file is missing
  CHECK(F1 >= 0.9);
}

TEST_CASE("yolo detector rejects bad frames", "[yolo]") {
  if (!have_model()) return;
  YoloObbConfig c;
  c.model_path = kModel;
  YoloObbDetectorCv det(c);
  // The frame checks: a wrong-sized image is a clear error.
  Frame bad;
  bad.bev = cv::Mat::zeros(10, 10, CV_8UC1);
  bad.grid = BevGrid(0.02, 1024, 1024);
  CHECK_THROWS_AS(det.run(bad), Error);
  bad.bev = cv::Mat();
  CHECK_THROWS_AS(det.run(bad), Error);
}

namespace {
// The detections of the bundled frame_000 through `det`.
template <class D>
Detections yolo_first_frame_detections(D& det) {
  std::ifstream f(kFixtures + "/frame_000.json");
  const auto j = nlohmann::json::parse(f);
  const cv::Mat bev = cv::imread(kFixtures + "/" + j["image"].get<std::string>(), cv::IMREAD_GRAYSCALE);
  REQUIRE(!bev.empty());
  Frame fr;
  fr.bev = bev;
  fr.grid = BevGrid(j["resolution_m_per_px"].get<double>(), bev.cols, bev.rows, j["sensor_col_px"].get<double>(),
                    j["sensor_row_px"].get<double>());
  return det.run(fr);
}
}  // namespace

TEST_CASE("yolo backend: the config names it, auto says what it chose and why", "[yolo]") {
  if (!have_model()) return;
  YoloObbConfig c;
  c.model_path = kModel;
  c.backend = "opencv-dnn";
  YoloObbDetector<> cv_det(c);
  CHECK(cv_det.backend_name() == "opencv-dnn");
  CHECK(cv_det.backend_reason() == "backend = opencv-dnn");

  c.backend = "auto";
  YoloObbDetector<> auto_det(c);
  if (YoloAutoBackend::has_cpp_onnxruntime()) {
    CHECK(auto_det.backend_name() == "onnxruntime (C++)");
  } else {
    CHECK(auto_det.backend_name() == "opencv-dnn");
    CHECK_THAT(auto_det.backend_reason(), bvt::Contains("no ONNX Runtime"));
    c.backend = "onnxruntime";  // asked for, but nothing can run it: a clear error
    CHECK_THROWS_WITH(YoloObbDetector<>(c), bvt::Contains("links no ONNX Runtime"));
  }
  c.backend = "tensorrt";
  CHECK_THROWS_WITH(YoloObbDetector<>(c), bvt::Contains("YoloObbConfig.backend"));
  c.backend = "auto";
  c.threads = 0;
  CHECK_THROWS_WITH(YoloObbDetector<>(c), bvt::Contains("YoloObbConfig.threads"));
}

TEST_CASE("yolo backend: a supplied runtime runs the model, with the same detections", "[yolo]") {
  if (!have_model()) return;
  // A stand-in for a runtime this build does not link: OpenCV DNN behind the factory.
  int loads = 0, calls = 0;
  const YoloInferFactory factory = [&](const std::string& path, int threads) -> YoloInferFn {
    CHECK(threads == 3);
    ++loads;
    auto b = std::make_shared<OpenCvDnnBackend>();
    b->load(path);
    return [b, &calls](const cv::Mat& blob) {
      ++calls;
      return b->infer(blob);
    };
  };
  YoloObbConfig c;
  c.model_path = kModel;
  c.threads = 3;
  c.backend = "onnxruntime";
  YoloObbDetector<> ext(c, YoloAutoBackend(c, factory, "stand-in"));
  if (YoloAutoBackend::has_cpp_onnxruntime()) {
    CHECK(ext.backend_name() == "onnxruntime (C++)");  // the linked one wins
  } else {
    CHECK(loads == 1);
    CHECK(ext.backend_name() == "stand-in");
    CHECK_THAT(ext.backend_reason(), bvt::Contains("through stand-in"));
  }
  c.backend = "opencv-dnn";
  YoloObbDetector<> ref(c);
  const Detections a = yolo_first_frame_detections(ext), b = yolo_first_frame_detections(ref);
  if (!YoloAutoBackend::has_cpp_onnxruntime()) CHECK(calls >= 2);  // the load check and the frame
  REQUIRE(a.walls.size() == b.walls.size());
  REQUIRE(!a.walls.empty());
  for (std::size_t i = 0; i < a.walls.size(); ++i) {
    CHECK((a.walls[i].segment.p1 - b.walls[i].segment.p1).norm() < 1e-3);
    CHECK((a.walls[i].segment.p2 - b.walls[i].segment.p2).norm() < 1e-3);
  }
  // A factory that cannot load the model fails as a load does.
  const YoloInferFactory broken = [](const std::string& path, int) -> YoloInferFn {
    throw IoError("cannot load '" + path + "'");
  };
  c.backend = "auto";
  if (!YoloAutoBackend::has_cpp_onnxruntime())
    CHECK_THROWS_AS(YoloObbDetector<>(c, YoloAutoBackend(c, broken)), IoError);
}
