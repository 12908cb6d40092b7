#pragma once
/// @file Umbrella header of the detect stage: the Detector interface and the
/// classic detectors (Hough, LSD, DBSCAN-aided RANSAC) with the envelope merge.
#include "bevstruct/detect/detections.hpp"
#include "bevstruct/detect/envelope_merge.hpp"
#include "bevstruct/detect/hough.hpp"
#include "bevstruct/detect/lsd.hpp"
#include "bevstruct/detect/ransac.hpp"
