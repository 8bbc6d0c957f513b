#include "magist3r/synthetic/scene.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>

#include "magist3r/synthetic/floor_grid.h"
#include "magist3r/synthetic/random.h"
#include "magist3r/synthetic/scene_parts.h"
#include "magist3r/util/check.h"

namespace magist3r::synthetic {

const char* TextureKindName(TextureKind kind) {
  switch (kind) {
    case TextureKind::kPaint: return "paint";
    case TextureKind::kWood: return "wood";
    case TextureKind::kPlanks: return "planks";
    case TextureKind::kTiles: return "tiles";
    case TextureKind::kCarpet: return "carpet";
    case TextureKind::kPainting: return "painting";
    case TextureKind::kBooks: return "books";
  }
  return "?";
}

void SceneOptions::Check() const {
  MAGIST3R_REQUIRE(type == "apartment" || type == "office",
                   "scene type: expected 'apartment' or 'office', got '", type, "'");
  MAGIST3R_REQUIRE(num_rooms >= 1 && num_rooms <= 6, "rooms: expected 1 to 6, got ", num_rooms);
  MAGIST3R_REQUIRE(!look_alike || num_rooms >= 2,
                   "look_alike: needs at least 2 rooms, got ", num_rooms);
  MAGIST3R_REQUIRE(room_height >= 2.2 && room_height <= 4.0,
                   "room_height: expected 2.2 to 4.0 m, got ", room_height);
  MAGIST3R_REQUIRE(furniture_per_room >= 0 && furniture_per_room <= 12,
                   "furniture_per_room: expected 0 to 12, got ", furniture_per_room);
  MAGIST3R_REQUIRE(paintings_per_room >= 0 && paintings_per_room <= 10,
                   "paintings_per_room: expected 0 to 10, got ", paintings_per_room);
  MAGIST3R_REQUIRE(plain_wall_fraction >= 0 && plain_wall_fraction <= 1,
                   "plain_wall_fraction: expected 0 to 1, got ", plain_wall_fraction);
}

std::vector<int> Scene::RoomRegions() const {
  std::vector<int> out;
  for (int i = 0; i < static_cast<int>(regions.size()); ++i)
    if (regions[i].kind == Region::kRoom) out.push_back(i);
  return out;
}

int Scene::RegionAt(const Eigen::Vector2d& xy) const {
  for (int i = 0; i < static_cast<int>(regions.size()); ++i)
    if (regions[i].box.contains(xy)) return i;
  return -1;
}

Eigen::AlignedBox3d Scene::Bounds() const {
  Eigen::AlignedBox3d b;
  for (const auto& v : mesh.vertices) b.extend(v.cast<double>());
  return b;
}
// ---------------------------------------------------------------- layout ----
using namespace detail;  // NOLINT: the pieces of this file's generator

namespace {

void GridShape(int n, int* cols, int* rows) {
  static const int kCols[7] = {1, 1, 2, 3, 2, 3, 3};
  *cols = kCols[n];
  *rows = (n + *cols - 1) / *cols;
}

// Disjoint-set forest for the spanning tree of doors.
int Find(std::vector<int>& parent, int i) {
  while (parent[i] != i) i = parent[i] = parent[parent[i]];
  return i;
}


}  // namespace

Scene GenerateScene(const SceneOptions& options) {
  options.Check();
  Scene scene;
  scene.options = options;
  scene.wall_thickness = kWall;
  Rng rng(options.seed);
  Rng layout_rng = rng.Fork(1);
  const bool office = options.type == "office";
  const int n = options.num_rooms;
  int cols, rows;
  GridShape(n, &cols, &rows);
  const double gap = office ? 0.0 : kWall;
  const double height = office ? std::max(options.room_height, 2.9) : options.room_height;

  std::vector<double> widths(cols), depths(rows);
  for (double& w : widths) w = office ? layout_rng.Uniform(5.2, 6.2) : layout_rng.Uniform(3.6, 5.4);
  for (double& d : depths) d = office ? layout_rng.Uniform(4.8, 5.6) : layout_rng.Uniform(3.4, 4.8);
  // Look-alike pair: same size.
  int twin_a = -1, twin_b = -1;
  if (options.look_alike) {
    twin_a = 0;
    if (cols >= 3) {
      twin_b = 2;
      widths[2] = widths[0];
    } else if (rows >= 2) {
      twin_b = cols;
      depths[1] = depths[0];
    } else {
      twin_b = 1;
      widths[1] = widths[0];
    }
  }
  const bool corridor = !office && options.corridors && rows >= 2;
  const double corridor_width = 1.5;

  // Region boxes.
  std::vector<double> xs(cols), ys(rows);
  for (int c = 0; c < cols; ++c) xs[c] = c == 0 ? 0.0 : xs[c - 1] + widths[c - 1] + gap;
  for (int r = 0; r < rows; ++r)
    ys[r] = r == 0 ? 0.0 : ys[r - 1] + depths[r - 1] + gap + (corridor ? corridor_width + gap : 0.0);
  const double total_width = xs[cols - 1] + widths[cols - 1];
  for (int i = 0; i < n; ++i) {
    const int c = i % cols, r = i / cols;
    Region reg;
    reg.kind = Region::kRoom;
    reg.name = (office ? "zone_" : "room_") + std::to_string(i);
    reg.box = AlignedBox2d(Vector2d(xs[c], ys[r]), Vector2d(xs[c] + widths[c], ys[r] + depths[r]));
    reg.height = height;
    scene.regions.push_back(reg);
  }
  if (twin_b >= 0) scene.regions[twin_b].look_alike_of = twin_a;
  int corridor_index = -1;
  if (corridor) {
    Region reg;
    reg.kind = Region::kCorridor;
    reg.name = "corridor_0";
    const double y = ys[0] + depths[0] + gap;
    reg.box = AlignedBox2d(Vector2d(0, y), Vector2d(total_width, y + corridor_width));
    reg.height = height;
    corridor_index = static_cast<int>(scene.regions.size());
    scene.regions.push_back(reg);
  }

  // Doors (apartments): every room on the corridor gets one; rooms side by
  // side are joined by a spanning tree plus a few extra doors (loops).
  if (!office) {
    std::vector<std::pair<int, int>> edges;
    for (int i = 0; i < n; ++i) {
      for (int j = i + 1; j < n; ++j) {
        const int ci = i % cols, ri = i / cols, cj = j % cols, rj = j / cols;
        const bool side_by_side = ri == rj && cj == ci + 1;
        const bool stacked = !corridor && ci == cj && rj == ri + 1;
        if ((side_by_side || stacked) && CanJoin(scene.regions[i].box, scene.regions[j].box))
          edges.emplace_back(i, j);
      }
    }
    layout_rng.Shuffle(edges);
    std::vector<int> parent(n);
    std::iota(parent.begin(), parent.end(), 0);
    if (corridor) {
      for (int i = 0; i < n; ++i) {
        scene.doors.push_back(MakeDoor(scene, i, corridor_index, layout_rng));
        parent[Find(parent, i)] = Find(parent, 0);
      }
    }
    for (const auto& [i, j] : edges) {
      const bool joins = Find(parent, i) != Find(parent, j);
      if (joins || layout_rng.Bernoulli(corridor ? 0.3 : 0.35)) {
        scene.doors.push_back(MakeDoor(scene, i, j, layout_rng));
        parent[Find(parent, i)] = Find(parent, j);
      }
    }
    for (int i = 1; i < n; ++i)
      MAGIST3R_CHECK(Find(parent, i) == Find(parent, 0), "apartment rooms not connected");
  }

  // Which sides of each region have walls (office zones are open to their
  // neighbours).
  const int num_regions = static_cast<int>(scene.regions.size());
  std::vector<std::array<bool, 4>> has_wall(num_regions, {true, true, true, true});
  std::vector<ContentSpec> specs(num_regions);
  for (int i = 0; i < num_regions; ++i) {
    const Region& reg = scene.regions[i];
    ContentSpec& s = specs[i];
    s.kind = reg.kind == Region::kCorridor ? ContentKind::kCorridor
                                           : (office ? ContentKind::kOfficeZone : ContentKind::kRoom);
    s.width = reg.box.sizes().x();
    s.depth = reg.box.sizes().y();
    s.height = reg.height;
    s.furniture = options.furniture_per_room;
    s.paintings = options.paintings_per_room;
    s.plain_wall_fraction = options.plain_wall_fraction;
    if (office) {
      const int c = i % cols, r = i / cols;
      auto exists = [&](int cc, int rr) {
        return cc >= 0 && rr >= 0 && cc < cols && rr < rows && rr * cols + cc < n;
      };
      const bool nb[4] = {exists(c, r - 1), exists(c + 1, r), exists(c, r + 1), exists(c - 1, r)};
      for (int side = 0; side < 4; ++side) {
        if (!nb[side]) continue;
        has_wall[i][side] = false;
        Opening o;
        o.side = side;
        o.lo = 0.3;
        o.hi = (side % 2 == 0 ? s.width : s.depth) - 0.3;
        AddOpeningConstraints(o, s.width, s.depth, &s, 0.5);
      }
    }
    s.wall = has_wall[i];
  }
  for (const Door& d : scene.doors) {
    for (int ri : {d.region_a, d.region_b}) {
      const Opening o = OpeningFor(scene.regions[ri], d, ri);
      AddOpeningConstraints(o, specs[ri].width, specs[ri].depth, &specs[ri]);
    }
  }
  // Look-alike rooms share constraints so the same content fits both.
  if (twin_b >= 0) {
    ContentSpec& a = specs[twin_a];
    ContentSpec& b = specs[twin_b];
    ContentSpec merged = a;
    merged.keepouts.insert(merged.keepouts.end(), b.keepouts.begin(), b.keepouts.end());
    merged.anchors.insert(merged.anchors.end(), b.anchors.begin(), b.anchors.end());
    for (int s = 0; s < 4; ++s)
      merged.holes[s].insert(merged.holes[s].end(), b.holes[s].begin(), b.holes[s].end());
    for (int s = 0; s < 4; ++s) merged.wall[s] = a.wall[s] && b.wall[s];
    a = merged;
    b = merged;
  }

  // Content of every region from its own random stream.
  std::vector<std::uint64_t> seeds(num_regions);
  for (int i = 0; i < num_regions; ++i) seeds[i] = HashCombine(options.seed, 1000 + i);
  if (twin_b >= 0) seeds[twin_b] = seeds[twin_a];
  std::vector<int> frame_mats(num_regions), floor_mats(num_regions);
  for (int i = 0; i < num_regions; ++i) {
    const RoomContent content = BuildRoomContent(specs[i], Rng(seeds[i]));
    int base = 0;
    EmitContent(content, i, &scene, &base);
    EmitShell(&scene, i, has_wall[i], content, base);
    frame_mats[i] = base + content.frame_mat;
    floor_mats[i] = base + content.floor_mat;
  }
  for (const Door& d : scene.doors)
    EmitDoorReveal(&scene, d, frame_mats[d.region_a], floor_mats[d.region_a]);

  // Office lights: a row of ceiling lamps shared by every zone.
  if (office) {
    Rng light_rng = rng.Fork(2);
    Eigen::AlignedBox2d all;
    for (const Region& r : scene.regions) all.extend(r.box);
    const int lamp_mat = static_cast<int>(scene.materials.size());
    Material lamp;
    lamp.color_a = lamp.color_b = Vector3f(0.95f, 0.95f, 0.92f);
    scene.materials.push_back(lamp);
    std::vector<PointLight> lights;
    MeshBuilder mb(&scene);
    for (int i = 0; i < n; i += 2) {
      // One lamp per pair of zones, at the centre of the pair.
      Eigen::AlignedBox2d pair = scene.regions[i].box;
      if (i + 1 < n && (i + 1) % cols != 0) pair.extend(scene.regions[i + 1].box);
      const Vector2d c = pair.center();
      PointLight l;
      l.position << c.x(), c.y(), height - 0.3;
      l.intensity = Vector3d(1.0, 0.98, 0.95) * light_rng.Uniform(1.1, 1.3) * 2.6 * 2.6;
      lights.push_back(l);
      Part p;
      p.cylinder = true;
      p.lo << c.x() - 0.5, c.y() - 0.15, height - 0.05;
      p.hi << c.x() + 0.5, c.y() + 0.15, height;
      p.face_mat = AllFaces(0);
      p.overhead = true;
      mb.Cylinder(p, lamp_mat, scene.RegionAt(c) >= 0 ? scene.RegionAt(c) : i);
    }
    for (Region& r : scene.regions) r.lights = lights;
  }
  return scene;
}

}  // namespace magist3r::synthetic

