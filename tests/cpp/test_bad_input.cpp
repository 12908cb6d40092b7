// Bad-input matrix, C++ side. Each row is a bad input and the clear
// error it must raise (exception type + a word naming the argument), or the
// correct empty result. Python-only rows (10^7 points, dtype, strides, PCD,
// ONNX built with python3-onnx) live in tests/python/test_bad_input.py; the
// whole list is in RELIABILITY.md.
#include "catch.hpp"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include <unistd.h>

#include "bevstruct/cloud/flatten.hpp"
#include "bevstruct/cloud/sensor_model.hpp"
#include "bevstruct/io/gt_json.hpp"
#include "bevstruct/io/kitti.hpp"
#include "bevstruct/io/map_json.hpp"
#include "bevstruct/pipeline/pipeline.hpp"

using namespace bevstruct;
namespace fs = std::filesystem;

namespace {
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr float kInf = std::numeric_limits<float>::infinity();

std::vector<Vec3f> small_cloud() {
  std::vector<Vec3f> c;
  for (int i = 0; i < 400; ++i) c.emplace_back(-4.0f + 0.02f * float(i), 3.0f, 0.2f + 0.003f * float(i % 300));
  return c;
}

fs::path tmp_dir() {
  const fs::path d = fs::temp_directory_path() / ("bevstruct_bad_input_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

void write_bytes(const fs::path& p, const std::string& bytes) {
  std::ofstream f(p, std::ios::binary);
  f << bytes;
}

// Expects `fn` to throw E whose message contains `word`.
template <class E>
void expect_throw(const std::function<void()>& fn, const std::string& word) {
  bool thrown = false;
  try {
    fn();
  } catch (const E& e) {
    thrown = true;
    INFO("message: " << e.what());
    CHECK(std::string(e.what()).find(word) != std::string::npos);
  }
  CHECK(thrown);
}
}  // namespace

TEST_CASE("bad input: pipeline points and poses", "[bad_input]") {
  struct Row {
    const char* name;
    std::vector<Vec3f> cloud;
    Mat4<double> pose;
    bool use_pose;
    bool throws;  // else: correct empty result
    const char* word;
  };
  auto with = [](std::vector<Vec3f> c, std::size_t i, int k, float v) {
    c[i][k] = v;
    return c;
  };
  Mat4<double> nan_pose = Mat4<double>::Identity(), inf_pose = Mat4<double>::Identity();
  nan_pose(1, 3) = std::nan("");
  inf_pose(0, 0) = std::numeric_limits<double>::infinity();
  const Mat4<double> I = Mat4<double>::Identity();
  Mat4<double> far_pose = I;
  far_pose(0, 3) = 1e9;
  const std::vector<Row> rows{
      {"nan x", with(small_cloud(), 7, 0, kNaN), I, false, true, "not finite"},
      {"nan z", with(small_cloud(), 7, 2, kNaN), I, false, true, "not finite"},
      {"inf y", with(small_cloud(), 0, 1, kInf), I, false, true, "not finite"},
      {"-inf z", with(small_cloud(), 399, 2, -kInf), I, false, true, "not finite"},
      {"pose nan", small_cloud(), nan_pose, true, true, "T_map_sensor"},
      {"pose inf", small_cloud(), inf_pose, true, true, "T_map_sensor"},
      {"empty cloud", {}, I, false, false, ""},
      {"one point", {Vec3f(1, 2, 0.5f)}, I, false, false, ""},
      {"all points at one location", std::vector<Vec3f>(5000, Vec3f(1, 1, 0.5f)), I, false, false, ""},
      {"points at 1e9 m", std::vector<Vec3f>(300, Vec3f(1e9f, -1e9f, 0.5f)), I, false, false, ""},
      {"pose at 1e9 m", small_cloud(), far_pose, true, false, ""},
  };
  for (const Row& r : rows) {
    SECTION(r.name) {
      Pipeline pipe;
      auto call = [&] { pipe.process(std::span<const Vec3f>(r.cloud), r.use_pose ? &r.pose : nullptr); };
      if (r.throws) {
        expect_throw<Error>(call, r.word);
        CHECK(pipe.frames() == 0);  // a refused frame is not counted …
        const auto ok = small_cloud();
        pipe.process(std::span<const Vec3f>(ok));  // … and the pipeline stays usable
        CHECK(pipe.frames() == 1);
      } else {
        call();
        CHECK(pipe.last().points_in == r.cloud.size());
        if (std::string(r.name) != "pose at 1e9 m") {
          CHECK(pipe.last().local.walls.empty());
          CHECK(pipe.map(true).walls.empty());
        }
        CHECK_NOTHROW(map_to_json_string(pipe.map()));
      }
    }
  }
}

TEST_CASE("bad input: 2D scans and huge range limits", "[bad_input]") {
  PipelineConfig cfg;
  cfg.flatten.max_range_m = 1e12;  // nothing filters the far points: the BEV grid must
  Pipeline pipe(cfg);
  std::vector<Vec3f> far(100, Vec3f(1e9f, 1e9f, 0.5f));
  CHECK_NOTHROW(pipe.process(std::span<const Vec3f>(far)));
  CHECK(pipe.last().local.walls.empty());
  std::vector<Vec2f> far2(100, Vec2f(-1e9f, 3e8f));
  CHECK_NOTHROW(pipe.process_2d(std::span<const Vec2f>(far2)));
  std::vector<Vec2f> bad2{{1, 1}, {kNaN, 0}};
  expect_throw<Error>([&] { pipe.process_2d(std::span<const Vec2f>(bad2)); }, "not finite");
  expect_throw<Error>([&] { pipe.process_2d(std::span<const Vec2f>(far2), SE2d(std::nan(""), 0, 0)); }, "finite");
}

TEST_CASE("bad input: zero, negative and NaN parameters name the field", "[bad_input]") {
  struct Row {
    const char* field;
    std::function<void(PipelineConfig&)> set;
  };
  const std::vector<Row> rows{
      {"max_range_m", [](PipelineConfig& c) { c.flatten.max_range_m = -1; }},
      {"max_range_m", [](PipelineConfig& c) { c.flatten.max_range_m = 0; }},
      {"min_range_m", [](PipelineConfig& c) { c.flatten.min_range_m = -1; }},
      {"z_min_m", [](PipelineConfig& c) { c.flatten.z_min_m = std::nan(""); }},
      {"z_min_m", [](PipelineConfig& c) { c.flatten.z_min_m = 5; }},
      {"vertical_cell_m", [](PipelineConfig& c) { c.flatten.vertical_cell_m = 0; }},
      {"dilation_px", [](PipelineConfig& c) { c.bev.dilation_px = -1; }},
      {"model_path", [](PipelineConfig& c) { c.detector = DetectorKind::kYolo; c.yolo.model_path = ""; }},
      {"input_px", [](PipelineConfig& c) { c.detector = DetectorKind::kYolo; c.yolo.input_px = 0; }},
      {"conf_threshold", [](PipelineConfig& c) { c.detector = DetectorKind::kYolo; c.yolo.conf_threshold = std::nan(""); }},
      {"detector", [](PipelineConfig& c) { c.detector = DetectorKind(17); }},
  };
  for (const Row& r : rows) {
    PipelineConfig cfg;
    r.set(cfg);
    INFO(r.field);
    expect_throw<Error>([&] { Pipeline p(cfg); }, r.field);
  }
  expect_throw<Error>([] { BevGrid(0.0, 100, 100); }, "");
  expect_throw<Error>([] { BevGrid(0.02, -1, 100); }, "");
  expect_throw<Error>([] { (void)SensorModel::uniform(0, 512, -0.2, 0.2); }, "rows");
  expect_throw<Error>([] { (void)SensorModel::uniform(16, -5, -0.2, 0.2); }, "columns");
}

TEST_CASE("bad input: a beam table that does not match the range image", "[bad_input]") {
  const BeamLut<float> lut(SensorModel::uniform(16, 512, -0.26, 0.26));
  Flattener<float> fl{FlattenConfig{}};
  std::vector<float> range(32 * 512, 5.0f);
  std::vector<Vec2f> out;
  expect_throw<Error>([&] { fl.run_range_image(lut, std::span<const float>(range), 32, 512, 1.0, out); }, "beam");
  expect_throw<Error>([&] { fl.run_range_image(lut, std::span<const float>(range), 16, 100, 1.0, out); }, "");
  std::vector<Vec3f> pts;
  expect_throw<Error>([&] { Flattener<float>::unproject(lut, std::span<const float>(range).first(100), 1.0, pts); },
                      "range");
  // NaN, negative and zero ranges are "no return": an empty, correct result.
  for (float v : {kNaN, -1.0f, 0.0f}) {
    std::vector<float> r(16 * 512, v);
    fl.run_range_image(lut, std::span<const float>(r), 16, 512, 1.0, out);
    CHECK(out.empty());
  }
}

TEST_CASE("bad input: truncated and corrupt files", "[bad_input]") {
  const fs::path d = tmp_dir();
  std::vector<Eigen::Vector4f> pts(10, Eigen::Vector4f(1, 2, 3, 4));
  write_velodyne_bin(d / "ok.bin", pts);
  std::string raw;
  {
    std::ifstream f(d / "ok.bin", std::ios::binary);
    raw.assign(std::istreambuf_iterator<char>(f), {});
  }
  REQUIRE(raw.size() == 160);
  for (std::size_t cut : {1, 2, 14, 18}) {
    write_bytes(d / "t.bin", raw.substr(0, raw.size() - cut));
    expect_throw<IoError>([&] { read_velodyne_bin(d / "t.bin"); }, "multiple of 16");
  }
  write_bytes(d / "e.bin", "");
  CHECK(read_velodyne_bin(d / "e.bin").empty());
  expect_throw<IoError>([&] { read_velodyne_bin(d / "missing.bin"); }, "cannot open");

  write_bytes(d / "poses.txt", "1 0 0 0 0 1 0 0 0 0 1\n");  // 11 numbers: truncated
  expect_throw<IoError>([&] { read_kitti_poses(d / "poses.txt"); }, "12 numbers");
  write_bytes(d / "poses.txt", "1 0 0 0 0 1 0 0 0 0 1 nan\n");
  expect_throw<IoError>([&] { read_kitti_poses(d / "poses.txt"); }, "");
  write_bytes(d / "poses.txt", "1 0 0 0 0 1 0 0 0 0 1 0 junk\n");
  expect_throw<IoError>([&] { read_kitti_poses(d / "poses.txt"); }, "");

  // map.json: truncated, not JSON, wrong types.
  Pipeline pipe;
  const std::string good = map_to_json_string(pipe.map());
  for (const std::string& bad : {good.substr(0, good.size() / 2), std::string("\x00\xff garbage", 10),
                                 std::string("{\"walls\": 3}"), std::string("[1, 2, 3]"), std::string("")}) {
    write_bytes(d / "map.json", bad);
    expect_throw<IoError>([&] { read_map_json((d / "map.json").string()); }, "map.json");
  }
  expect_throw<IoError>([&] { read_map_json((d / "nope.json").string()); }, "nope.json");
  // ground truth JSON
  // The last one overflows a double: nlohmann throws out_of_range, not parse_error (found by fuzz_json_readers).
  for (const std::string& bad : {std::string("{\"walls\": [[1, 2]]"), std::string("{\"walls\": \"x\"}"),
                                 std::string("{\"walls\": [{\"p1\": [-0.0004e948575619000002, 0], \"p2\": [1, 0]}]}")}) {
    bool thrown = false;
    try {
      parse_structure_json_text(bad, "gt.json");
    } catch (const Error&) {
      thrown = true;
    } catch (const IoError&) {
      thrown = true;
    }
    CHECK(thrown);
  }
  fs::remove_all(d);
}

TEST_CASE("bad input: missing or corrupt ONNX model, wrong output tensors", "[bad_input]") {
  const fs::path d = tmp_dir();
  PipelineConfig cfg;
  cfg.detector = DetectorKind::kYolo;
  cfg.yolo.input_px = 64;
  cfg.yolo.model_path = (d / "missing.onnx").string();
  expect_throw<IoError>([&] { Pipeline p(cfg); }, "not found");
  for (const std::string& bytes : {std::string(""), std::string("garbage garbage garbage"), std::string("\x08\x07\x12\x00\x01", 5)}) {
    write_bytes(d / "bad.onnx", bytes);
    cfg.yolo.model_path = (d / "bad.onnx").string();
    expect_throw<IoError>([&] { Pipeline p(cfg); }, "model");
  }
  // The decoder on tensors of the wrong layout: a clear IoError, never a read past the end.
  std::vector<ObbBox> boxes;
  const int bad_shape[3] = {1, 3, 10};
  cv::Mat three(3, bad_shape, CV_32F, cv::Scalar(0));
  expect_throw<IoError>([&] { decode_obb_output(three, 2, 0.25, 100, boxes); }, "output");
  cv::Mat ints(7, 10, CV_32S, cv::Scalar(0));
  expect_throw<IoError>([&] { decode_obb_output(ints, 2, 0.25, 100, boxes); }, "float32");
  cv::Mat nan7(7, 10, CV_32F, cv::Scalar(std::nan("")));
  decode_obb_output(nan7, 2, 0.25, 100, boxes);
  CHECK(boxes.empty());
  fs::remove_all(d);
}
