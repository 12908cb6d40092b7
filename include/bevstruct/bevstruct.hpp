#pragma once
/// @file Umbrella header: the whole pipeline, in the order data flows.
/// (The simulator, bevstruct/sim/*, is a tool for tests and experiments and is
/// included on its own.)
#include "bevstruct/version.hpp"
#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/geometry.hpp"
// 1. flatten
#include "bevstruct/cloud/sensor_model.hpp"
#include "bevstruct/cloud/flatten.hpp"
#include "bevstruct/cloud/level.hpp"
#include "bevstruct/cloud/scene_probe.hpp"
// 2. BEV image
#include "bevstruct/bev/bev_grid.hpp"
#include "bevstruct/bev/rasterize.hpp"
// 3. detect
#include "bevstruct/detect/detect.hpp"
#include "bevstruct/detect/yolo_obb.hpp"
// 4. local fusion
#include "bevstruct/cluster/dbscan.hpp"
#include "bevstruct/cluster/segment_metric.hpp"
#include "bevstruct/fusion/local_fusion.hpp"
// 5. global fusion (tracking), with the generic Kalman filter it uses
#include "bevstruct/estimation/kalman.hpp"
#include "bevstruct/map/global_map.hpp"
#include "bevstruct/map/free_space.hpp"
#include "bevstruct/height/height_stage.hpp"
// 6. the output stages: reflections, clutter, hidden stretches, Manhattan, rooms
#include "bevstruct/postprocess/postprocess.hpp"
#include "bevstruct/postprocess/room_segmentation.hpp"
// offline: steps on a finished map against accumulated points, and between two maps
#include "bevstruct/offline/wall_refine.hpp"
#include "bevstruct/offline/static_points.hpp"
#include "bevstruct/offline/wall_distance.hpp"
#include "bevstruct/offline/map_complete.hpp"
#include "bevstruct/offline/map_align.hpp"
// 7. output
#include "bevstruct/io/map_json.hpp"
#include "bevstruct/io/gt_json.hpp"
#include "bevstruct/io/kitti.hpp"
// 8. evaluate
#include "bevstruct/eval/metrics.hpp"
#include "bevstruct/eval/rooms.hpp"
// the composed pipeline
#include "bevstruct/pipeline/pipeline.hpp"
