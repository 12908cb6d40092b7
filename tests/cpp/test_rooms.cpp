// Rooms (faces of the planar wall graph) and the relation graph.
#include "catch.hpp"
#include <random>

#include "bevstruct/map/global_map.hpp"
#include "bevstruct/postprocess/postprocess.hpp"
#include "bevstruct/postprocess/rooms.hpp"
#include "map_sim.hpp"

using namespace bevstruct;

namespace {
MapWall room_wall(int id, double x1, double y1, double x2, double y2) {
  MapWall w;
  w.id = id;
  w.line = PolarSegmentd::from_segment(Segment2d(x1, y1, x2, y2));
  w.segment = w.line.to_segment();
  w.hits = 10;
  w.status = ElementStatus::kConfirmed;
  return w;
}
// Area of a simple polygon by counting lattice samples inside (the oracle).
double sampled_area(const std::vector<Vec2d>& poly, double step) {
  Vec2d lo = poly[0], hi = poly[0];
  for (const auto& p : poly) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  int inside = 0;
  for (double x = lo.x() + step / 2; x < hi.x(); x += step)
    for (double y = lo.y() + step / 2; y < hi.y(); y += step) {
      bool in = false;
      for (std::size_t i = 0, j = poly.size() - 1; i < poly.size(); j = i++)
        if ((poly[i].y() > y) != (poly[j].y() > y) &&
            x < (poly[j].x() - poly[i].x()) * (y - poly[i].y()) / (poly[j].y() - poly[i].y()) + poly[i].x())
          in = !in;
      inside += in;
    }
  return inside * step * step;
}
}  // namespace

TEST_CASE("a closed room yields one polygon with its area", "[rooms]") {
  // Exactly closed, and with the small endpoint gaps a real map has.
  for (double gap : {0.0, 0.12}) {
    std::vector<MapWall> walls = {room_wall(1, 0, 0, 5 - gap, 0), room_wall(2, 5, gap, 5, 4 - gap), room_wall(3, 5 - gap, 4, gap, 4),
                                  room_wall(4, 0, 4 - gap, 0, gap)};
    RoomExtractor rx;
    const RoomsResult r = rx.run(walls);
    REQUIRE(r.rooms.size() == 1);
    CHECK(r.rooms[0].area_m2 == Approx(20.0).epsilon(0.02));
    CHECK(r.rooms[0].area_m2 == Approx(sampled_area(r.rooms[0].polygon, 0.01)).epsilon(0.01));
    CHECK(r.rooms[0].wall_ids == std::vector<int>{1, 2, 3, 4});
    CHECK(polygon_signed_area(r.rooms[0].polygon) > 0);  // counter-clockwise
  }
  // An open box is no room.
  std::vector<MapWall> open = {room_wall(1, 0, 0, 5, 0), room_wall(2, 5, 0, 5, 4), room_wall(3, 5, 4, 0, 4)};
  CHECK(RoomExtractor().run(open).rooms.empty());
  CHECK(RoomExtractor().run({}).rooms.empty());
}

TEST_CASE("a wall with a T junction splits a box into two rooms, and walls know their rooms", "[rooms]") {
  std::vector<MapWall> walls = {room_wall(1, 0, 0, 10, 0), room_wall(2, 10, 0, 10, 4), room_wall(3, 10, 4, 0, 4), room_wall(4, 0, 4, 0, 0),
                                room_wall(5, 4, 0.1, 4, 4), room_wall(6, 7, 1, 8, 2)};  // 5 divides; 6 dangles inside
  RoomExtractor rx;
  const RoomsResult r = rx.run(walls);
  REQUIRE(r.rooms.size() == 2);
  std::vector<double> areas = {r.rooms[0].area_m2, r.rooms[1].area_m2};
  std::sort(areas.begin(), areas.end());
  CHECK(areas[0] == Approx(16.0).epsilon(0.02));
  CHECK(areas[1] == Approx(24.0).epsilon(0.02));
  link_walls_to_rooms(walls, r.rooms);
  CHECK(walls[4].room_ids.size() == 2);  // the dividing wall bounds both
  CHECK(walls[0].room_ids.size() == 2);  // the long walls bound both
  CHECK(walls[1].room_ids.size() == 1);
  CHECK(walls[5].room_ids.empty());      // the dangling wall bounds none
}

TEST_CASE("the relation graph holds corners, parallel and perpendicular pairs with distances", "[rooms][relations]") {
  std::vector<MapWall> walls = {room_wall(1, 0, 0, 5, 0), room_wall(2, 5, 0, 5, 4), room_wall(3, 5, 4, 0, 4), room_wall(4, 0, 4, 0, 0)};
  std::vector<MapColumn> cols(1);
  cols[0].id = 1;
  cols[0].center_m = Vec2d(1, 1.5);
  cols[0].radius_m = 0.3;
  const RoomsResult r = RoomExtractor().run(walls, cols);
  int corners = 0, parallel = 0, perpendicular = 0;
  for (const auto& rel : r.relations) {
    CHECK(rel.wall_a < rel.wall_b);
    if (rel.kind == RelationKind::kCorner) {
      ++corners;
      CHECK(rel.angle_rad == Approx(kPi<double> / 2));
      CHECK(std::isfinite(rel.point_m.x()));
    } else if (rel.kind == RelationKind::kParallel) {
      ++parallel;
      CHECK((rel.distance_m == Approx(4.0) || rel.distance_m == Approx(5.0)));
    } else {
      ++perpendicular;
      CHECK(rel.distance_m == Approx(0.0).margin(1e-9));
    }
  }
  CHECK(corners == 4);
  CHECK(parallel == 2);
  CHECK(perpendicular == 4);
  REQUIRE(r.column_relations.size() == 1);
  CHECK(r.column_relations[0].wall == 4);
  CHECK(r.column_relations[0].distance_m == Approx(0.7));
}

TEST_CASE("room ids stay stable between outputs and are never reused", "[rooms]") {
  std::vector<MapWall> walls = {room_wall(1, 0, 0, 5, 0), room_wall(2, 5, 0, 5, 4), room_wall(3, 5, 4, 0, 4), room_wall(4, 0, 4, 0, 0)};
  RoomExtractor rx;
  RoomTracker tr;
  auto r1 = rx.run(walls).rooms;
  tr.assign(r1, 0.5);
  auto r2 = rx.run(walls).rooms;
  tr.assign(r2, 0.5);
  REQUIRE(r2.size() == 1);
  CHECK(r2[0].id == r1[0].id);
  std::vector<MapWall> other = {room_wall(11, 0, 0, 5, 0), room_wall(12, 5, 0, 5, 4), room_wall(13, 5, 4, 0, 4), room_wall(14, 0, 4, 0, 0)};
  auto r3 = rx.run(other).rooms;
  tr.assign(r3, 0.5);
  REQUIRE(r3.size() == 1);
  CHECK(r3[0].id != r1[0].id);
}

TEST_CASE("global fusion of a simulated closed room yields the room with the right area", "[rooms][map]") {
  mapsim::World world;
  world.walls = {{0, 0, 7, 0}, {7, 0, 7, 5}, {7, 5, 0, 5}, {0, 5, 0, 0}};
  GlobalMapper m;
  mapsim::SensorSpec spec;
  mapsim::Noise nz;
  std::mt19937 rng(12);
  for (int k = 0; k < 40; ++k) {
    const SE2d T(2.5 + 0.05 * k, 2.0 + 0.02 * k, 0.1 * k);
    m.run(mapsim::observe(world, T, spec, nz, rng), T, k);
  }
  PostProcessor post;  // one for the run: it keeps room ids stable between outputs
  const StructuralMap sm = post.run(m.tracked_map(), m.evidence());
  REQUIRE(sm.walls.size() == 4);
  REQUIRE(sm.rooms.size() == 1);
  CHECK(sm.rooms[0].area_m2 == Approx(35.0).epsilon(0.02));
  CHECK(sm.rooms[0].wall_ids.size() == 4);
  for (const auto& w : sm.walls) CHECK(w.room_ids == std::vector<int>{sm.rooms[0].id});
  CHECK(post.run(m.tracked_map(), m.evidence()).rooms.at(0).id == sm.rooms[0].id);
}

TEST_CASE("a tangle of crossing walls builds a consistent graph", "[rooms]") {
  // Many crossings and T junctions in a small area: every crossing creates a
  // node while the neighbour list of the current wall is being walked (this
  // once invalidated that list; the ASan build of this test caught it).
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0.0, 8.0);
  std::vector<MapWall> walls;
  for (int i = 0; i < 150; ++i) {
    const double x1 = u(rng), y1 = u(rng), x2 = u(rng), y2 = u(rng);
    if (std::hypot(x2 - x1, y2 - y1) < 0.5) continue;
    walls.push_back(room_wall(i + 1, x1, y1, x2, y2));
  }
  RoomExtractor rx;
  const RoomsResult r = rx.run(walls);
  double total = 0;
  for (const auto& room : r.rooms) {
    CHECK(room.area_m2 > 0);
    CHECK(room.polygon.size() >= 3);
    total += room.area_m2;
  }
  CHECK(total <= 64.0 * 1.05);  // faces tile at most the 8 × 8 m box
}
