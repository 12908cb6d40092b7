// Precompiled once for the test executable: the heavy third-party headers and
// the library itself, which every test file would otherwise parse again.
#pragma once
#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <nlohmann/json.hpp>
#include "bevstruct/bevstruct.hpp"
#include "catch.hpp"
