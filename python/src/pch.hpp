// Precompiled once for the extension: the third-party headers that every
// binding file includes (pybind11, Eigen, OpenCV), parsed once per build
// instead of once per file.
#pragma once
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
