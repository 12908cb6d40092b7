// bevstruct._core: one define_x() per bindings file, composed here.
#include <pybind11/pybind11.h>

#include "bevstruct/version.hpp"

namespace py = pybind11;

void define_geometry(py::module_& m);
void define_cloud(py::module_& m);
void define_bev(py::module_& m);
void define_sim(py::module_& m);
void define_detect(py::module_& m);
void define_eval(py::module_& m);
void define_cluster(py::module_& m);
void define_map(py::module_& m);
void define_pipeline(py::module_& m);
void define_yolo(py::module_& m);
void define_odometry(py::module_& m);
void define_offline(py::module_& m);

PYBIND11_MODULE(_core, m) {
  m.doc() = "bevstruct C++ core: LiDAR → BEV → structural map (private; use the bevstruct package).";
  m.attr("__version__") = bevstruct::version();
  define_geometry(m);
  define_cloud(m);
  define_bev(m);
  define_sim(m);
  define_detect(m);
  define_eval(m);
  define_cluster(m);
  define_map(m);
  define_pipeline(m);
  define_yolo(m);
  define_odometry(m);
  define_offline(m);
}
