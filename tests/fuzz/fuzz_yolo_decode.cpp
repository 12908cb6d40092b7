// libFuzzer: the YOLO-OBB output decoder and rotated NMS on arbitrary tensors
// (any shape header, any float bits). Decoding either throws IoError (wrong
// layout) or gives finite boxes of non-negative size; NMS keeps a subset.
#include <opencv2/core.hpp>
#include <vector>

#include "bevstruct/detect/yolo_obb.hpp"
#include "fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  fuzz::Bytes b(data, size);
  const int nc = b.range(1, 4);
  const int dims = b.range(2, 3);
  const int rows = b.range(1, 12), cols = b.range(0, 64);
  const double conf = 0.01 + 0.98 * (b.u8() / 255.0);
  const int max_cand = b.range(1, 80);
  cv::Mat out;
  if (dims == 3) {
    const int sz[3] = {b.range(1, 2), rows, cols};
    out.create(3, sz, CV_32F);
  } else {
    out.create(rows, cols, CV_32F);
  }
  float* p = out.ptr<float>();
  for (std::size_t i = 0; i < out.total(); ++i) p[i] = (b.u8() & 1) ? b.raw_f32() : b.f32(-2.f, 400.f);
  std::vector<bevstruct::ObbBox> boxes;
  try {
    bevstruct::decode_obb_output(out, nc, conf, max_cand, boxes);
  } catch (const bevstruct::IoError&) {
    return 0;
  }
  if (int(boxes.size()) > max_cand) __builtin_trap();
  for (const auto& x : boxes) {
    if (!(std::isfinite(x.cx) && std::isfinite(x.cy) && std::isfinite(x.w) && std::isfinite(x.h))) __builtin_trap();
    if (x.w < 0 || x.h < 0) __builtin_trap();
  }
  try {
    const int max_det = b.range(1, 50);
    const auto kept = bevstruct::rotated_nms(boxes, 0.05 + 0.9 * (b.u8() / 255.0), double(b.range(0, 4)), max_det);
    if (int(kept.size()) > max_det) __builtin_trap();
    if (kept.size() > boxes.size()) __builtin_trap();
  } catch (const bevstruct::Error&) {
  }
  return 0;
}
