// YOLO-OBB detector, on the backend its config names (YoloAutoBackend: ONNX
// Runtime, linked or through the onnxruntime package, else OpenCV DNN). Its
// run() takes and returns what the classic detectors' run() does
// (bind_detect.cpp): a dict of new numpy arrays.
#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include "bevstruct/detect/yolo_obb.hpp"
#include "common.hpp"

namespace py = pybind11;
using namespace bevstruct;

namespace {

py::array_t<float> boxes_to_array(const std::vector<ObbBox>& v) {
  py::array_t<float> a({py::ssize_t(v.size()), py::ssize_t(7)});
  for (std::size_t i = 0; i < v.size(); ++i) {
    const auto& b = v[i];
    const float row[7] = {b.cx, b.cy, b.w, b.h, b.angle_rad, b.score, float(b.class_id)};
    for (int k = 0; k < 7; ++k) a.mutable_at(py::ssize_t(i), k) = row[k];
  }
  return a;
}

std::vector<ObbBox> array_to_boxes(py::handle obj) {
  auto a = py_detail::float_matrix<float>(obj, "boxes", 7, 7);
  std::vector<ObbBox> v(std::size_t(a.shape(0)));
  for (py::ssize_t i = 0; i < a.shape(0); ++i)
    v[std::size_t(i)] = {a.at(i, 0), a.at(i, 1), a.at(i, 2), a.at(i, 3), a.at(i, 4), a.at(i, 5), int(a.at(i, 6))};
  return v;
}

/// (C, N) or (1, C, N) float32 array → a CV_32F Mat over a contiguous copy-free view.
cv::Mat output_mat(py::array_t<float, py::array::c_style | py::array::forcecast>& a) {
  if (a.ndim() == 3) return cv::Mat(std::vector<int>{int(a.shape(0)), int(a.shape(1)), int(a.shape(2))}, CV_32F,
                                    a.mutable_data());
  if (a.ndim() == 2) return cv::Mat(int(a.shape(0)), int(a.shape(1)), CV_32F, a.mutable_data());
  throw py::value_error("output: expected a (C, N) or (1, C, N) array, got ndim " + std::to_string(a.ndim()));
}

using YoloDet = YoloObbDetector<YoloAutoBackend>;

// One onnxruntime.InferenceSession and its output buffer. Python objects are
// released with the GIL held (the pipeline drops it while it runs).
struct PyOrtSession {
  py::object session;
  std::string input_name;
  cv::Mat out;
  PyOrtSession() = default;
  PyOrtSession(const PyOrtSession&) = delete;
  PyOrtSession& operator=(const PyOrtSession&) = delete;
  ~PyOrtSession() {
    py::gil_scoped_acquire gil;
    session = py::object();
  }
};

}  // namespace

YoloInferFactory bevstruct::py_detail::python_onnxruntime_factory() {
  if (YoloAutoBackend::has_cpp_onnxruntime()) return {};
  // Called from a binding's constructor: the GIL is held.
  if (py::module_::import("importlib.util").attr("find_spec")("onnxruntime").is_none()) return {};
  return [](const std::string& path, int threads) -> YoloInferFn {
    py::gil_scoped_acquire gil;
    auto st = std::make_shared<PyOrtSession>();
    try {
      py::module_ ort = py::module_::import("onnxruntime");
      py::object so = ort.attr("SessionOptions")();
      so.attr("intra_op_num_threads") = threads;
      so.attr("inter_op_num_threads") = 1;
      so.attr("log_severity_level") = 3;
      st->session = ort.attr("InferenceSession")(path, py::arg("sess_options") = so,
                                                  py::arg("providers") = py::make_tuple("CPUExecutionProvider"));
      st->input_name = st->session.attr("get_inputs")()[py::int_(0)].attr("name").cast<std::string>();
    } catch (py::error_already_set& e) {
      throw IoError("YOLO model '" + path + "' cannot be loaded by the onnxruntime package: " + e.what());
    }
    return [st](const cv::Mat& blob) -> cv::Mat {
      py::gil_scoped_acquire gil;
      BEVSTRUCT_CHECK(blob.type() == CV_32F && blob.isContinuous(), "YOLO blob must be continuous float32");
      std::vector<py::ssize_t> shape(blob.size.p, blob.size.p + blob.dims);
      // A view of the blob (no copy): it outlives the call.
      py::array_t<float> in(shape, reinterpret_cast<const float*>(blob.data), py::capsule(blob.data, [](void*) {}));
      py::dict feeds;
      feeds[py::str(st->input_name)] = in;
      py::array_t<float, py::array::c_style> o;
      try {
        py::object outs = st->session.attr("run")(py::none(), feeds);
        o = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(outs[py::int_(0)]);
      } catch (py::error_already_set& e) {
        throw IoError(std::string("ONNX Runtime (Python package) inference failed: ") + e.what());
      }
      BEVSTRUCT_CHECK_IO(o && o.ndim() >= 1 && o.ndim() <= 4,
                         "ONNX Runtime (Python package): the model's first output is not a float tensor of rank 1-4");
      std::vector<int> dims(std::size_t(o.ndim()));
      for (py::ssize_t i = 0; i < o.ndim(); ++i) dims[std::size_t(i)] = int(o.shape(i));
      st->out.create(int(dims.size()), dims.data(), CV_32F);
      std::memcpy(st->out.data, o.data(), sizeof(float) * st->out.total());
      return st->out;
    };
  };
}

void define_yolo(py::module_& m) {
  py::class_<YoloObbConfig>(m, "YoloObbConfig", "Configuration of the YOLO-OBB detector (see yolo_obb.hpp).")
      .def(py::init<>())
      .def_readwrite("model_path", &YoloObbConfig::model_path, "ONNX file (Ultralytics OBB output layout)")
      .def_readwrite("input_px", &YoloObbConfig::input_px, "model input side [px], multiple of 32")
      .def_readwrite("input_channels", &YoloObbConfig::input_channels, "1 (bevstruct models) or 3 (Ultralytics)")
      .def_readwrite("num_classes", &YoloObbConfig::num_classes, "classes of the model")
      .def_readwrite("crop_half_extent_m", &YoloObbConfig::crop_half_extent_m, "half side of the crop [m]")
      .def_readwrite("conf_threshold", &YoloObbConfig::conf_threshold, "minimum class score")
      .def_readwrite("nms_iou_threshold", &YoloObbConfig::nms_iou_threshold, "rotated NMS IoU threshold")
      .def_readwrite("nms_min_side_px", &YoloObbConfig::nms_min_side_px, "side floor for the NMS IoU [input px]")
      .def_readwrite("nms_containment", &YoloObbConfig::nms_containment,
                     "drop a box with at least this share of its area inside a kept one (> 1 = off)")
      .def_readwrite("nms_max_short_side_px", &YoloObbConfig::nms_max_short_side_px,
                     "short side cap for the NMS overlap [input px]")
      .def_readwrite("collinear_angle_rad", &YoloObbConfig::collinear_angle_rad, "collinear wall suppression angle [rad]")
      .def_readwrite("collinear_dist_px", &YoloObbConfig::collinear_dist_px, "… distance [input px]; 0 = off")
      .def_readwrite("collinear_overlap", &YoloObbConfig::collinear_overlap, "… length share in (0, 1]")
      .def_readwrite("max_candidates", &YoloObbConfig::max_candidates, "boxes kept before NMS")
      .def_readwrite("max_detections", &YoloObbConfig::max_detections, "boxes kept after NMS")
      .def_readwrite("wall_class", &YoloObbConfig::wall_class, "class id of walls (-1 = none)")
      .def_readwrite("column_class", &YoloObbConfig::column_class, "class id of columns (-1 = none)")
      .def_readwrite("backend", &YoloObbConfig::backend,
                     "'auto' (ONNX Runtime where there, else OpenCV DNN) | 'opencv-dnn' | 'onnxruntime'")
      .def_readwrite("threads", &YoloObbConfig::threads, "ONNX Runtime intra-op threads, in [1, 64]")
      .def("validate", &YoloObbConfig::validate);

  py::class_<YoloDet>(m, "YoloObbDetector",
                                "YOLO-OBB detector (backend: config.backend). Raises RuntimeError for a missing, corrupt or "
                                "wrong-layout model and for a model exported for another input size.")
      .def(py::init([](const YoloObbConfig& c) {
             return std::make_unique<YoloDet>(c, YoloAutoBackend(c, py_detail::python_onnxruntime_factory()));
           }),
           py::arg("config") = YoloObbConfig{})
      .def_property_readonly("backend", &YoloDet::backend_name,
                             "the inference backend in use: 'onnxruntime (C++)', 'onnxruntime (Python package)' "
                             "or 'opencv-dnn'")
      .def_property_readonly("backend_reason", &YoloDet::backend_reason, "why that backend was chosen")
      .def_property_readonly("config", &YoloDet::config)
      .def_property_readonly_static("name", [](py::object) { return YoloDet::name(); })
      .def(
          "run",
          [](YoloDet& d, py::object points, py::object image, py::object grid) {
            if (image.is_none()) throw py::value_error("image: the YOLO-OBB detector runs on a BEV image (with its grid)");
            return py_detail::run_detector(d, points, image, grid);
          },
          py::arg("points") = py::none(), py::arg("image") = py::none(), py::arg("grid") = py::none(),
          "Run on one BEV image (H, W) uint8 of grid's size (points are not used). Returns the same dict "
          "as the classic detectors: walls (K, 4) x1 y1 x2 y2 [m, sensor frame], wall_scores, "
          "wall_thickness_m, wall_support, columns (M, 3) cx cy r [m], column_scores, pixel_segments, "
          "point_labels, crop (x0, y0, side, side) in BEV px. All arrays are new copies.")
      .def(
          "preprocess",
          [](YoloDet& d, py::handle bev, const BevGrid& grid) {
            py::array_t<std::uint8_t, py::array::c_style> keep;
            const cv::Mat img = py_detail::array_to_mat(bev, "bev", keep);
            d.preprocess(img, grid);
            const cv::Mat& in = d.input();
            py::array_t<float> out({py::ssize_t(in.rows), py::ssize_t(in.cols)});
            std::memcpy(out.mutable_data(), in.ptr<float>(), sizeof(float) * in.total());
            return out;
          },
          py::arg("bev"), py::arg("grid"), "BEV -> model input (S, S) float32 in [0, 1] (a copy).")
      .def(
          "infer",
          [](YoloDet& d, py::array_t<float, py::array::c_style | py::array::forcecast> input) {
            if (input.ndim() != 2) throw py::value_error("input: expected an (S, S) float32 image");
            const cv::Mat in(int(input.shape(0)), int(input.shape(1)), CV_32F, input.mutable_data());
            const cv::Mat out = d.infer(in);
            std::vector<py::ssize_t> shape(std::size_t(out.dims));
            for (int i = 0; i < out.dims; ++i) shape[std::size_t(i)] = out.size[i];
            py::array_t<float> res(shape);
            std::memcpy(res.mutable_data(), out.ptr<float>(), sizeof(float) * out.total());
            return res;
          },
          py::arg("input"), "(S, S) float32 model input -> raw output tensor (1, 4 + nc + 1, N) (a copy).")
      .def("boxes", [](const YoloDet& d) { return boxes_to_array(d.boxes()); },
           "Boxes kept by the last run: (K, 7) [cx, cy, w, h, angle_rad, score, class] in input px.")
      .def("last_timing", [](const YoloDet& d) {
        const auto& t = d.last_timing();
        py::dict o;
        o["preprocess_ms"] = t.preprocess_ms;
        o["inference_ms"] = t.inference_ms;
        o["postprocess_ms"] = t.postprocess_ms;
        return o;
      });

  m.def(
      "decode_obb_output",
      [](py::array_t<float, py::array::c_style | py::array::forcecast> output, int num_classes, double conf,
         int max_candidates) {
        std::vector<ObbBox> v;
        decode_obb_output(output_mat(output), num_classes, conf, max_candidates, v);
        return boxes_to_array(v);
      },
      py::arg("output"), py::arg("num_classes") = 2, py::arg("conf") = 0.25, py::arg("max_candidates") = 2000,
      "(1, 4 + nc + 1, N) or (C, N) output -> (K, 7) boxes [cx, cy, w, h, angle_rad, score, class] above conf.");
  m.def(
      "rotated_nms",
      [](py::handle boxes, double iou, double min_side_px, int max_det, double containment, double max_short) {
        return boxes_to_array(rotated_nms(array_to_boxes(boxes), iou, min_side_px, max_det, containment, max_short));
      },
      py::arg("boxes"), py::arg("iou_threshold") = 0.45, py::arg("min_side_px") = 6.0, py::arg("max_det") = 200,
      py::arg("containment") = 1.01, py::arg("max_short_side_px") = 1e9,
      "Class-wise rotated NMS on (K, 7) boxes (copied in and out).");
}
