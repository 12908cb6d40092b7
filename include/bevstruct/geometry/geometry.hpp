#pragma once
/// @file Umbrella header of the geometry stage.
#include "bevstruct/geometry/angles.hpp"
#include "bevstruct/geometry/circle.hpp"
#include "bevstruct/geometry/collinear.hpp"
#include "bevstruct/geometry/se2.hpp"
#include "bevstruct/geometry/segment.hpp"
#include "bevstruct/geometry/types.hpp"
