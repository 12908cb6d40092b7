#pragma once
// Shared numpy helpers for the bindings.
//
// Layout policy (documented in python/bevstruct/_core.pyi and the README):
//  - point arrays are (N, 2) or (N, 3) (or wider, see each function);
//  - float32 C-contiguous input is used in place (zero copy);
//  - float64, or a strided / non-contiguous float array, is converted once
//    into a float32 C-contiguous temporary (one copy, documented per call);
//  - any other dtype is a TypeError, any other shape a ValueError, and both
//    name the argument.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <opencv2/core.hpp>
#include <span>
#include <string>
#include <vector>

#include "bevstruct/core/error.hpp"
#include "bevstruct/detect/detections.hpp"
#include "bevstruct/detect/yolo_obb.hpp"
#include "bevstruct/geometry/types.hpp"

namespace bevstruct::py_detail {
namespace py = pybind11;

/// Returns `obj` as a C-contiguous array of `Scalar` after checking that its
/// dtype is floating point (TypeError otherwise) and that it has ndim 2 with
/// min_cols ≤ shape[1] ≤ max_cols (ValueError otherwise). Copies only when
/// the dtype or the strides differ.
template <class Scalar>
inline py::array_t<Scalar, py::array::c_style> float_matrix(py::handle obj, const char* name, int min_cols,
                                                              int max_cols) {
  py::array arr = py::array::ensure(obj);
  if (!arr) throw py::type_error(std::string(name) + ": expected a numpy array, got " + std::string(py::str(py::type::handle_of(obj))));
  const char kind = arr.dtype().kind();
  if (kind != 'f')
    throw py::type_error(std::string(name) + ": expected a float32 or float64 array, got dtype " +
                         std::string(py::str(py::handle(arr.dtype()))));
  if (arr.ndim() != 2 || arr.shape(1) < min_cols || arr.shape(1) > max_cols) {
    std::string shape = "(";
    for (py::ssize_t i = 0; i < arr.ndim(); ++i) shape += std::to_string(arr.shape(i)) + (i + 1 < arr.ndim() ? ", " : "");
    shape += arr.ndim() == 1 ? ",)" : ")";
    throw py::value_error(std::string(name) + ": expected shape (N, " + std::to_string(min_cols) +
                          (max_cols > min_cols ? ".." + std::to_string(max_cols) : std::string()) + "), got " + shape);
  }
  // Already checked to be floating point, so a float64 → float32 cast is the
  // documented conversion, not a silent reinterpretation.
  auto out = py::array_t<Scalar, py::array::c_style | py::array::forcecast>::ensure(arr);
  if (!out) throw py::error_already_set();
  return out;
}

/// A (n,) float array as float64 values (TypeError on another dtype,
/// ValueError on another shape).
inline std::vector<double> float_values(py::handle obj, const char* name) {
  py::array a = py::array::ensure(obj);
  if (!a || a.dtype().kind() != 'f') throw py::type_error(std::string(name) + ": expected a float array");
  if (a.ndim() != 1) throw py::value_error(std::string(name) + ": expected a 1-D array, got ndim " + std::to_string(a.ndim()));
  const auto f = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(a);
  return std::vector<double>(f.data(), f.data() + f.shape(0));
}

/// Points as a span of fixed-size Eigen vectors over the (contiguous) array.
/// The array must have exactly D columns.
template <class Scalar, int D>
inline std::span<const Eigen::Matrix<Scalar, D, 1>> as_points(const py::array_t<Scalar, py::array::c_style>& a) {
  static_assert(sizeof(Eigen::Matrix<Scalar, D, 1>) == D * sizeof(Scalar));
  return {reinterpret_cast<const Eigen::Matrix<Scalar, D, 1>*>(a.data()), static_cast<std::size_t>(a.shape(0))};
}

/// Copies a vector of fixed-size vectors into a new (N, D) numpy array.
template <class Scalar, int D>
inline py::array_t<Scalar> to_array(const std::vector<Eigen::Matrix<Scalar, D, 1>>& v) {
  py::array_t<Scalar> out({static_cast<py::ssize_t>(v.size()), static_cast<py::ssize_t>(D)});
  auto* dst = out.mutable_data();
  for (std::size_t i = 0; i < v.size(); ++i)
    for (int k = 0; k < D; ++k) dst[i * D + k] = v[i][k];
  return out;
}

}  // namespace bevstruct::py_detail
namespace bevstruct::py_detail {
/// Detections → dict of new numpy arrays (defined in bind_detect.cpp; keys
/// walls, wall_scores, wall_thickness_m, wall_support, columns, column_scores,
/// pixel_segments, point_labels, crop).
py::dict detections_to_dict(const Detections& d);

/// The YOLO backend's ONNX Runtime through the onnxruntime Python package
/// (bind_yolo.cpp): empty when this build links ONNX Runtime itself, or when
/// the package is not installed.
YoloInferFactory python_onnxruntime_factory();

/// Copies a CV_8UC1 image into a new (H, W) uint8 array (defined in bind_bev.cpp).
py::array_t<std::uint8_t> mat_to_array(const cv::Mat& img);
/// Wraps a (H, W) uint8 array as a CV_8UC1 Mat: zero copy when C-contiguous,
/// otherwise one copy. TypeError/ValueError name `name`. Keep `keep` alive.
inline cv::Mat array_to_mat(py::handle obj, const char* name, py::array_t<std::uint8_t, py::array::c_style>& keep) {
  py::array arr = py::array::ensure(obj);
  if (!arr || !arr.dtype().is(py::dtype::of<std::uint8_t>()))
    throw py::type_error(std::string(name) + ": expected a uint8 image");
  if (arr.ndim() != 2) throw py::value_error(std::string(name) + ": expected a 2-D (H, W) image, got ndim " + std::to_string(arr.ndim()));
  keep = py::array_t<std::uint8_t, py::array::c_style>::ensure(arr);
  if (!keep) throw py::error_already_set();
  return cv::Mat(int(keep.shape(0)), int(keep.shape(1)), CV_8UC1, const_cast<std::uint8_t*>(keep.data()));
}

/// Builds a Frame from the optional numpy inputs of a detector's run(points,
/// image, grid), runs `det.run(frame)` with the GIL released and returns
/// detections_to_dict of its result. D is any detector with that run().
template <class D>
py::dict run_detector(D& det, py::object points, py::object image, py::object grid) {
  py::array_t<float, py::array::c_style> pts_keep;
  py::array_t<std::uint8_t, py::array::c_style> img_keep;
  Frame f;
  if (!points.is_none()) {
    pts_keep = float_matrix<float>(points, "points", 2, 2);  // float32 C-contiguous: zero copy
    f.points_m = as_points<float, 2>(pts_keep);
  }
  if (!image.is_none()) {
    f.bev = array_to_mat(image, "image", img_keep);  // uint8 C-contiguous: zero copy
    if (grid.is_none()) throw py::value_error("grid: a BevGrid is required with image");
  }
  if (!grid.is_none()) f.grid = grid.cast<BevGrid>();
  Detections d;
  {
    py::gil_scoped_release nogil;
    d = det.run(f);
  }
  return detections_to_dict(d);
}

}  // namespace bevstruct::py_detail
