// Precompiled once for the test executable: the heavy third-party headers,
// which every test file would otherwise parse again. (The library itself is
// left out: with it the PCH is 400 MB, and loading it cost the small test
// files more than it saved the large ones.)
#pragma once
#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <nlohmann/json.hpp>
#include "catch.hpp"
