// BEV grid and rasteriser. Images are returned as (H, W) uint8 numpy arrays
// that own a copy of the cv::Mat data.
#include <pybind11/eigen.h>

#include "bevstruct/bev/bev_grid.hpp"
#include "bevstruct/bev/rasterize.hpp"
#include "common.hpp"

namespace py = pybind11;
using namespace bevstruct;

namespace bevstruct::py_detail {
py::array_t<std::uint8_t> mat_to_array(const cv::Mat& img) {
  py::array_t<std::uint8_t> out({py::ssize_t(img.rows), py::ssize_t(img.cols)});
  for (int r = 0; r < img.rows; ++r) std::memcpy(out.mutable_data(r, 0), img.ptr<std::uint8_t>(r), std::size_t(img.cols));
  return out;
}
}  // namespace bevstruct::py_detail

void define_bev(py::module_& m) {
  m.attr("OCCUPIED") = int(kOccupied);
  py::class_<BevGrid>(m, "BevGrid",
                      "BEV image geometry. u = cu - y/res, v = cv - x/res (x forward is image up, y left is image "
                      "left); pixel centres at integer (u, v); occupied = 255.")
      .def(py::init<>())
      .def(py::init<double, int, int>(), py::arg("resolution_m_per_px"), py::arg("width_px"), py::arg("height_px"))
      .def(py::init<double, int, int, double, double>(), py::arg("resolution_m_per_px"), py::arg("width_px"),
           py::arg("height_px"), py::arg("sensor_col_px"), py::arg("sensor_row_px"))
      .def_static("centered", &BevGrid::centered, py::arg("resolution_m_per_px"), py::arg("half_extent_m"))
      .def_property_readonly("resolution_m_per_px", &BevGrid::resolution_m_per_px)
      .def_property_readonly("width_px", &BevGrid::width_px)
      .def_property_readonly("height_px", &BevGrid::height_px)
      .def_property_readonly("sensor_col_px", &BevGrid::sensor_col_px)
      .def_property_readonly("sensor_row_px", &BevGrid::sensor_row_px)
      .def(
          "metric_to_pixel",
          [](const BevGrid& g, py::handle pts) {
            auto a = py_detail::float_matrix<double>(pts, "points_m", 2, 2);
            std::vector<Vec2d> out;
            out.reserve(a.shape(0));
            for (const auto& p : py_detail::as_points<double, 2>(a)) out.push_back(g.metric_to_pixel(p));
            return py_detail::to_array<double, 2>(out);
          },
          py::arg("points_m"), "(N, 2) metres -> (N, 2) continuous pixel (u, v), float64.")
      .def(
          "pixel_to_metric",
          [](const BevGrid& g, py::handle pts) {
            auto a = py_detail::float_matrix<double>(pts, "pixels", 2, 2);
            std::vector<Vec2d> out;
            out.reserve(a.shape(0));
            for (const auto& p : py_detail::as_points<double, 2>(a)) out.push_back(g.pixel_to_metric(p));
            return py_detail::to_array<double, 2>(out);
          },
          py::arg("pixels"), "(N, 2) pixel (u, v) -> (N, 2) metres, float64.")
      .def("__eq__", &BevGrid::operator==)
      .def("__repr__", [](const BevGrid& g) {
        return "BevGrid(resolution_m_per_px=" + std::to_string(g.resolution_m_per_px()) +
               ", width_px=" + std::to_string(g.width_px()) + ", height_px=" + std::to_string(g.height_px()) + ")";
      });

  py::class_<RasterizeConfig>(m, "RasterizeConfig")
      .def(py::init<>())
      .def_readwrite("grid", &RasterizeConfig::grid)
      .def_readwrite("dilation_px", &RasterizeConfig::dilation_px)
      .def("validate", &RasterizeConfig::validate);

  py::class_<Rasterizer>(m, "Rasterizer", "2D points -> binary uint8 BEV image (255 = occupied).")
      .def(py::init<const RasterizeConfig&>(), py::arg("config") = RasterizeConfig{})
      .def_property_readonly("config", &Rasterizer::config)
      .def(
          "rasterize",
          [](Rasterizer& r, py::handle pts) {
            auto a = py_detail::float_matrix<float>(pts, "points", 2, 2);  // float32 contiguous: zero copy
            cv::Mat img;
            r.run(py_detail::as_points<float, 2>(a), img);
            return py_detail::mat_to_array(img);
          },
          py::arg("points"), "(N, 2) metres -> (H, W) uint8 image (a copy of the C++ buffer).");

  m.def(
      "occupied_bounds",
      [](py::array_t<std::uint8_t, py::array::c_style> img, int margin_px) {
        if (img.ndim() != 2) throw py::value_error("image: expected a 2-D uint8 array");
        const cv::Mat mat(int(img.shape(0)), int(img.shape(1)), CV_8UC1, const_cast<std::uint8_t*>(img.data()));
        const cv::Rect r = occupied_bounds(mat, margin_px);
        return py::make_tuple(r.x, r.y, r.width, r.height);
      },
      py::arg("image"), py::arg("margin_px") = 0, "Bounding box (x, y, w, h) of the occupied pixels; (0,0,0,0) if none.");
}
