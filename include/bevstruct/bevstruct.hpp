#pragma once
/// @file Umbrella header: the whole pipeline, in the order data flows.
#include "bevstruct/version.hpp"
#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/geometry.hpp"
#include "bevstruct/cloud/sensor_model.hpp"
#include "bevstruct/cloud/flatten.hpp"
#include "bevstruct/cloud/level.hpp"
#include "bevstruct/bev/bev_grid.hpp"
#include "bevstruct/bev/rasterize.hpp"
#include "bevstruct/map/global_map.hpp"
#include "bevstruct/io/map_json.hpp"
