#include "magist3r/synthetic/scene.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>

#include "magist3r/synthetic/floor_grid.h"
#include "magist3r/synthetic/random.h"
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

namespace {

using Eigen::AlignedBox2d;
using Eigen::Vector2d;
using Eigen::Vector3d;
using Eigen::Vector3f;

constexpr double kWall = 0.12;        // wall thickness (gap between regions)
constexpr double kPlanClearance = 0.42;  // free corridor kept around furniture
constexpr double kCell = 0.05;

// Sides of a rectangular region: 0 = south (y min), 1 = east (x max),
// 2 = north (y max), 3 = west (x min).
enum Side { kSouth = 0, kEast = 1, kNorth = 2, kWest = 3 };

// ---------------------------------------------------------------- parts ----
// An axis-aligned box (or a cylinder inscribed in its footprint) with one
// material per face: -x, +x, -y, +y, -z, +z (-1 = face left out).
struct Part {
  bool cylinder = false;
  Vector3d lo, hi;
  std::array<int, 6> face_mat{-1, -1, -1, -1, -1, -1};
  bool overhead = false;  // hidden in the top-down map (ceilings, lamps)
};

std::array<int, 6> AllFaces(int m) { return {m, m, m, m, m, m}; }

// A piece of furniture built in its own frame (x across, y from the wall into
// the room, z up, centred on x = 0) and placed with a quarter turn about z.
struct Placement {
  Vector2d origin = Vector2d::Zero();
  int quarter = 0;  // rotation by quarter * 90 degrees
  Vector2d Rotate(const Vector2d& v) const {
    switch (quarter & 3) {
      case 0: return v;
      case 1: return {-v.y(), v.x()};
      case 2: return {-v.x(), -v.y()};
      default: return {v.y(), -v.x()};
    }
  }
  Part Apply(const Part& p) const {
    Part out = p;
    const Vector2d a = origin + Rotate(p.lo.head<2>());
    const Vector2d b = origin + Rotate(p.hi.head<2>());
    out.lo << std::min(a.x(), b.x()), std::min(a.y(), b.y()), p.lo.z();
    out.hi << std::max(a.x(), b.x()), std::max(a.y(), b.y()), p.hi.z();
    // Face normals rotate with the part.
    for (int f = 0; f < 4; ++f) {
      const int axis = f / 2;
      const double sign = (f % 2) ? 1.0 : -1.0;
      Vector2d n = Vector2d::Zero();
      n[axis] = sign;
      const Vector2d rn = Rotate(n);
      const int waxis = std::abs(rn.x()) > 0.5 ? 0 : 1;
      const int wf = waxis * 2 + (rn[waxis] > 0 ? 1 : 0);
      out.face_mat[wf] = p.face_mat[f];
    }
    return out;
  }
};

// --------------------------------------------------------------- palettes --
Vector3f Jitter(Rng& rng, const Vector3f& c, double amount) {
  Vector3f out;
  const double s = 1.0 + rng.Uniform(-amount, amount);
  for (int k = 0; k < 3; ++k)
    out[k] = static_cast<float>(std::clamp(c[k] * s * (1.0 + rng.Uniform(-amount, amount) * 0.5),
                                           0.02, 0.98));
  return out;
}

Vector3f PickColor(Rng& rng, const std::vector<Vector3f>& palette, double jitter = 0.08) {
  return Jitter(rng, palette[rng.UniformInt(0, static_cast<int>(palette.size()) - 1)], jitter);
}

const std::vector<Vector3f>& PaintPalette() {
  static const std::vector<Vector3f> p = {
      {0.85f, 0.83f, 0.78f}, {0.80f, 0.78f, 0.72f}, {0.72f, 0.76f, 0.80f}, {0.70f, 0.78f, 0.70f},
      {0.86f, 0.80f, 0.70f}, {0.78f, 0.74f, 0.78f}, {0.66f, 0.68f, 0.70f}, {0.88f, 0.86f, 0.84f}};
  return p;
}
const std::vector<Vector3f>& WoodPalette() {
  static const std::vector<Vector3f> p = {
      {0.62f, 0.42f, 0.24f}, {0.45f, 0.28f, 0.15f}, {0.72f, 0.56f, 0.36f}, {0.35f, 0.20f, 0.12f},
      {0.78f, 0.64f, 0.46f}};
  return p;
}
const std::vector<Vector3f>& TilePalette() {
  static const std::vector<Vector3f> p = {
      {0.85f, 0.85f, 0.82f}, {0.55f, 0.55f, 0.56f}, {0.70f, 0.40f, 0.28f}, {0.35f, 0.45f, 0.60f},
      {0.20f, 0.22f, 0.24f}, {0.80f, 0.74f, 0.60f}};
  return p;
}
const std::vector<Vector3f>& FabricPalette() {
  static const std::vector<Vector3f> p = {
      {0.45f, 0.46f, 0.50f}, {0.25f, 0.32f, 0.50f}, {0.62f, 0.55f, 0.44f}, {0.55f, 0.18f, 0.16f},
      {0.25f, 0.42f, 0.32f}, {0.70f, 0.66f, 0.60f}};
  return p;
}
const std::vector<Vector3f>& VividPalette() {
  static const std::vector<Vector3f> p = {
      {0.85f, 0.20f, 0.15f}, {0.95f, 0.70f, 0.10f}, {0.15f, 0.45f, 0.80f}, {0.10f, 0.60f, 0.35f},
      {0.55f, 0.25f, 0.65f}, {0.95f, 0.50f, 0.20f}, {0.10f, 0.10f, 0.12f}, {0.92f, 0.90f, 0.85f},
      {0.40f, 0.75f, 0.85f}, {0.80f, 0.45f, 0.60f}};
  return p;
}

// --------------------------------------------------------- room content ----
// Everything inside one region, in the region's own frame: x in [0, W],
// y in [0, D], z up. Materials are defined in that frame too, so the same
// content placed at two origins looks the same (look-alike rooms).
struct RoomContent {
  std::vector<Material> materials;
  std::vector<Part> parts;
  std::vector<Obstacle> obstacles;  // footprints in the local frame
  std::vector<PointLight> lights;
  std::array<int, 4> wall_mat{};
  int floor_mat = 0, ceiling_mat = 0, frame_mat = 0;
};

enum class ContentKind { kRoom, kCorridor, kOfficeZone };

struct ContentSpec {
  ContentKind kind = ContentKind::kRoom;
  double width = 4, depth = 4, height = 2.6;
  std::array<bool, 4> wall{true, true, true, true};  // sides that have a wall
  // Local floor rectangles that must stay clear (in front of doors and open
  // edges), and points that must stay connected.
  std::vector<AlignedBox2d> keepouts;
  std::vector<Vector2d> anchors;
  // Intervals along each wall (local coordinate along the wall) with openings.
  std::array<std::vector<std::pair<double, double>>, 4> holes;
  int furniture = 5;
  int paintings = 3;
  double plain_wall_fraction = 0.6;
  int office_lights_per_zone = 0;  // unused for rooms
};

class ContentBuilder {
 public:
  ContentBuilder(const ContentSpec& spec, Rng rng) : spec_(spec), rng_(std::move(rng)) {}

  RoomContent Build() {
    MakeSurfaces();
    if (spec_.kind == ContentKind::kOfficeZone) MakeDeskCluster();
    const int n_furniture =
        spec_.kind == ContentKind::kCorridor
            ? 0
            : std::max(0, spec_.furniture + rng_.UniformInt(-1, 1) -
                              (spec_.kind == ContentKind::kOfficeZone ? 2 : 0));
    for (int i = 0; i < n_furniture; ++i) PlaceFurniture();
    if (spec_.kind == ContentKind::kRoom && rng_.Bernoulli(0.5)) PlaceRug();
    const int n_paint = std::max(0, spec_.paintings + rng_.UniformInt(-1, 1) -
                                        (spec_.kind == ContentKind::kCorridor ? 1 : 0));
    for (int i = 0; i < n_paint; ++i) PlacePainting();
    MakeLights();
    return std::move(c_);
  }

 private:
  int AddMaterial(Material m) {
    m.seed = rng_.Next();
    c_.materials.push_back(std::move(m));
    return static_cast<int>(c_.materials.size()) - 1;
  }
  int Paint(const Vector3f& color) {
    Material m;
    m.kind = TextureKind::kPaint;
    m.color_a = color;
    m.color_b = color * 0.93f;
    m.scale = 1.5f;
    return AddMaterial(m);
  }
  int Wood(int axis, float specular = 0.08f) {
    Material m;
    m.kind = TextureKind::kWood;
    m.color_a = PickColor(rng_, WoodPalette());
    m.color_b = m.color_a * static_cast<float>(rng_.Uniform(0.6, 0.8));
    m.scale = static_cast<float>(rng_.Uniform(0.02, 0.05));
    m.axis = axis;
    m.specular = specular;
    return AddMaterial(m);
  }
  int Fabric() {
    Material m;
    m.kind = TextureKind::kCarpet;
    m.color_a = PickColor(rng_, FabricPalette());
    m.color_b = m.color_a * static_cast<float>(rng_.Uniform(0.55, 0.8));
    m.scale = static_cast<float>(rng_.Uniform(0.01, 0.03));
    return AddMaterial(m);
  }
  int Books(int axis) {
    Material m;
    m.kind = TextureKind::kBooks;
    m.color_a = PickColor(rng_, VividPalette());
    m.color_b = PickColor(rng_, VividPalette());
    m.scale = static_cast<float>(rng_.Uniform(0.025, 0.045));
    m.axis = axis;
    return AddMaterial(m);
  }

  void MakeSurfaces() {
    // Floor.
    Material floor;
    const double r = rng_.Uniform();
    if (spec_.kind == ContentKind::kOfficeZone) {
      floor.kind = TextureKind::kCarpet;
      floor.color_a = PickColor(rng_, FabricPalette());
      floor.color_b = floor.color_a * 0.7f;
      floor.scale = 0.05f;
    } else if (r < 0.45) {
      floor.kind = TextureKind::kPlanks;
      floor.color_a = PickColor(rng_, WoodPalette());
      floor.color_b = floor.color_a * 0.7f;
      floor.scale = static_cast<float>(rng_.Uniform(0.12, 0.2));
      floor.axis = rng_.UniformInt(0, 1);
      floor.specular = 0.15f;
    } else if (r < 0.75) {
      floor.kind = TextureKind::kTiles;
      floor.color_a = PickColor(rng_, TilePalette());
      floor.color_b = rng_.Bernoulli(0.3) ? PickColor(rng_, TilePalette()) : floor.color_a;
      floor.scale = static_cast<float>(rng_.Uniform(0.25, 0.6));
      floor.specular = 0.25f;
    } else {
      floor.kind = TextureKind::kCarpet;
      floor.color_a = PickColor(rng_, FabricPalette());
      floor.color_b = floor.color_a * 0.75f;
      floor.scale = static_cast<float>(rng_.Uniform(0.03, 0.08));
    }
    c_.floor_mat = AddMaterial(floor);
    c_.ceiling_mat = Paint(Jitter(rng_, Vector3f(0.9f, 0.9f, 0.88f), 0.03));
    // Walls: most plain (low texture), some patterned; one accent wall.
    const Vector3f base = PickColor(rng_, PaintPalette());
    const int plain = Paint(base);
    int patterned = plain;
    if (!rng_.Bernoulli(spec_.plain_wall_fraction)) {
      Material m;
      if (rng_.Bernoulli(0.5)) {
        m.kind = TextureKind::kTiles;
        m.color_a = PickColor(rng_, TilePalette());
        m.color_b = m.color_a;
        m.scale = static_cast<float>(rng_.Uniform(0.15, 0.3));
        m.specular = 0.2f;
      } else {
        m.kind = TextureKind::kCarpet;  // textured plaster / wallpaper
        m.color_a = PickColor(rng_, PaintPalette());
        m.color_b = m.color_a * 0.8f;
        m.scale = static_cast<float>(rng_.Uniform(0.05, 0.15));
      }
      patterned = AddMaterial(m);
    }
    const int accent = rng_.UniformInt(0, 3);
    for (int s = 0; s < 4; ++s) c_.wall_mat[s] = s == accent ? patterned : plain;
    c_.frame_mat = Wood(2, 0.05f);
  }

  // True when `fp` (local footprint) fits: inside the room, clear of doors and
  // of other furniture, and the free floor stays connected.
  bool Fits(const AlignedBox2d& fp, bool check_connectivity = true) {
    const AlignedBox2d room(Vector2d(0.02, 0.02), Vector2d(spec_.width - 0.02, spec_.depth - 0.02));
    if (!room.contains(fp)) return false;
    for (const auto& k : spec_.keepouts)
      if (k.intersects(fp)) return false;
    for (const auto& o : c_.obstacles) {
      AlignedBox2d g(o.footprint.min() - Vector2d::Constant(0.08),
                     o.footprint.max() + Vector2d::Constant(0.08));
      if (g.intersects(fp)) return false;
    }
    if (!check_connectivity) return true;
    return Connected(fp);
  }

  bool Connected(const AlignedBox2d& extra) const {
    const AlignedBox2d room(Vector2d::Zero(), Vector2d(spec_.width, spec_.depth));
    FloorGrid grid(room, kCell);
    grid.MarkFree(room);
    for (int s = 0; s < 4; ++s) {
      // Walls block; open edges (office zones) do not.
      if (!spec_.wall[s]) continue;
      AlignedBox2d w;
      switch (s) {
        case kSouth: w = AlignedBox2d(Vector2d(-1, -1), Vector2d(spec_.width + 1, 0)); break;
        case kNorth:
          w = AlignedBox2d(Vector2d(-1, spec_.depth), Vector2d(spec_.width + 1, spec_.depth + 1));
          break;
        case kWest: w = AlignedBox2d(Vector2d(-1, -1), Vector2d(0, spec_.depth + 1)); break;
        default:
          w = AlignedBox2d(Vector2d(spec_.width, -1), Vector2d(spec_.width + 1, spec_.depth + 1));
      }
      grid.MarkBlocked(w, kPlanClearance);
    }
    for (const auto& o : c_.obstacles) grid.MarkBlocked(o.footprint, kPlanClearance);
    grid.MarkBlocked(extra, kPlanClearance);
    // Components by flood fill.
    std::vector<int> label(static_cast<std::size_t>(grid.width()) * grid.height(), -1);
    std::vector<int> sizes;
    std::vector<Eigen::Vector2i> stack;
    for (int y = 0; y < grid.height(); ++y) {
      for (int x = 0; x < grid.width(); ++x) {
        const Eigen::Vector2i c0(x, y);
        if (!grid.IsFree(c0) || label[grid.Index(c0)] >= 0) continue;
        const int id = static_cast<int>(sizes.size());
        sizes.push_back(0);
        stack.push_back(c0);
        label[grid.Index(c0)] = id;
        while (!stack.empty()) {
          const Eigen::Vector2i c = stack.back();
          stack.pop_back();
          sizes[id]++;
          const Eigen::Vector2i nb[4] = {c + Eigen::Vector2i(1, 0), c - Eigen::Vector2i(1, 0),
                                         c + Eigen::Vector2i(0, 1), c - Eigen::Vector2i(0, 1)};
          for (const auto& n : nb) {
            if (grid.IsFree(n) && label[grid.Index(n)] < 0) {
              label[grid.Index(n)] = id;
              stack.push_back(n);
            }
          }
        }
      }
    }
    if (sizes.empty()) return false;
    const int largest =
        static_cast<int>(std::max_element(sizes.begin(), sizes.end()) - sizes.begin());
    const double free_area = sizes[largest] * kCell * kCell;
    const double inner = std::max(0.0, spec_.width - 2 * kPlanClearance) *
                         std::max(0.0, spec_.depth - 2 * kPlanClearance);
    if (free_area < 0.45 * inner) return false;
    for (const auto& a : spec_.anchors) {
      const Eigen::Vector2i c = grid.CellOf(a);
      if (!grid.IsFree(c) || label[grid.Index(c)] != largest) return false;
    }
    return true;
  }

  void Commit(const std::vector<Part>& local_parts, const Placement& pl, const std::string& kind,
              const AlignedBox2d& footprint, bool obstacle = true) {
    for (const Part& p : local_parts) c_.parts.push_back(pl.Apply(p));
    if (obstacle) {
      Obstacle o;
      o.footprint = footprint;
      o.kind = kind;
      c_.obstacles.push_back(o);
    }
  }

  static AlignedBox2d Footprint(const std::vector<Part>& parts, const Placement& pl) {
    AlignedBox2d fp;
    for (const Part& p : parts) {
      const Part w = pl.Apply(p);
      fp.extend(Vector2d(w.lo.head<2>()));
      fp.extend(Vector2d(w.hi.head<2>()));
    }
    return fp;
  }

  // A placement against wall `side` at position `t` along it.
  Placement WallPlacement(int side, double t) const {
    Placement pl;
    switch (side) {
      case kSouth: pl.origin = {t, 0}; pl.quarter = 0; break;
      case kEast: pl.origin = {spec_.width, t}; pl.quarter = 1; break;
      case kNorth: pl.origin = {t, spec_.depth}; pl.quarter = 2; break;
      default: pl.origin = {0, t}; pl.quarter = 3; break;
    }
    return pl;
  }
  double WallLength(int side) const { return (side % 2 == 0) ? spec_.width : spec_.depth; }

  static Part Box(double x0, double y0, double z0, double x1, double y1, double z1, int mat) {
    Part p;
    p.lo << x0, y0, z0;
    p.hi << x1, y1, z1;
    p.face_mat = AllFaces(mat);
    return p;
  }

  // ---- furniture, in the local item frame (front faces +y) ----
  std::vector<Part> Shelf(double w, double d, double h) {
    const int wood = Wood(rng_.Bernoulli(0.5) ? 0 : 2);
    std::vector<Part> parts;
    const double t = 0.025;
    parts.push_back(Box(-w / 2, 0, 0, w / 2, t, h, wood));                   // back
    parts.push_back(Box(-w / 2, t, 0, -w / 2 + t, d, h, wood));              // sides
    parts.push_back(Box(w / 2 - t, t, 0, w / 2, d, h, wood));
    const int levels = std::max(3, static_cast<int>(h / 0.38));
    for (int i = 0; i <= levels; ++i) {
      const double z = i == levels ? h - t : (h - t) * i / levels;
      parts.push_back(Box(-w / 2 + t, t, z, w / 2 - t, d, z + t, wood));
      if (i == levels) break;
      // Books on this level (a run of book spines, sometimes a gap).
      const double level_h = (h - t) / levels - t;
      const double bh = level_h * rng_.Uniform(0.6, 0.9);
      double x = -w / 2 + t + rng_.Uniform(0.0, 0.1);
      while (x < w / 2 - t - 0.1) {
        const double run = std::min(w / 2 - t - x, rng_.Uniform(0.15, 0.6));
        if (rng_.Bernoulli(0.8)) {
          Part b = Box(x, t + 0.01, z + t, x + run, d - rng_.Uniform(0.02, 0.08), z + t + bh,
                       Books(0));
          parts.push_back(b);
        }
        x += run + rng_.Uniform(0.02, 0.2);
      }
    }
    return parts;
  }
  std::vector<Part> Cabinet(double w, double d, double h) {
    const int mat = rng_.Bernoulli(0.6) ? Wood(0) : Paint(PickColor(rng_, PaintPalette()) * 0.8f);
    std::vector<Part> parts{Box(-w / 2, 0, 0, w / 2, d, h, mat)};
    parts.back().face_mat[4] = -1;
    // Something on top: a vase (cylinder) or a box.
    if (h < 1.3 && rng_.Bernoulli(0.6)) {
      Part v;
      v.cylinder = true;
      const double r = rng_.Uniform(0.05, 0.1);
      const double x = rng_.Uniform(-w / 2 + r + 0.02, w / 2 - r - 0.02);
      v.lo << x - r, d / 2 - r, h;
      v.hi << x + r, d / 2 + r, h + rng_.Uniform(0.15, 0.4);
      v.face_mat = AllFaces(Paint(PickColor(rng_, VividPalette())));
      parts.push_back(v);
    }
    return parts;
  }
  std::vector<Part> Table(double w, double d, double h, int top_mat) {
    std::vector<Part> parts;
    const double t = 0.04, leg = 0.05;
    parts.push_back(Box(-w / 2, 0, h - t, w / 2, d, h, top_mat));
    const double xs[2] = {-w / 2 + 0.03, w / 2 - 0.03 - leg};
    const double ys[2] = {0.03, d - 0.03 - leg};
    for (double x : xs)
      for (double y : ys) parts.push_back(Box(x, y, 0, x + leg, y + leg, h - t, top_mat));
    return parts;
  }
  std::vector<Part> Sofa(double w, double d) {
    const int fab = Fabric();
    std::vector<Part> parts;
    parts.push_back(Box(-w / 2, 0, 0, w / 2, 0.2, 0.8, fab));          // back
    parts.push_back(Box(-w / 2, 0.2, 0, w / 2, d, 0.42, fab));         // seat
    parts.push_back(Box(-w / 2, 0.2, 0.42, -w / 2 + 0.15, d, 0.6, fab));  // arms
    parts.push_back(Box(w / 2 - 0.15, 0.2, 0.42, w / 2, d, 0.6, fab));
    for (auto& p : parts) p.face_mat[4] = -1;
    return parts;
  }
  std::vector<Part> Cylinder(double r, double h, int mat) {
    Part p;
    p.cylinder = true;
    p.lo << -r, 0, 0;
    p.hi << r, 2 * r, h;
    p.face_mat = AllFaces(mat);
    return {p};
  }
  std::vector<Part> Chair(int mat) {
    std::vector<Part> parts;
    parts.push_back(Box(-0.23, 0, 0.42, 0.23, 0.46, 0.48, mat));
    parts.push_back(Box(-0.23, 0.40, 0.48, 0.23, 0.46, 0.95, mat));
    parts.push_back(Box(-0.04, 0.19, 0, 0.04, 0.27, 0.42, mat));
    return parts;
  }

  void PlaceFurniture() {
    for (int attempt = 0; attempt < 30; ++attempt) {
      const double r = rng_.Uniform();
      std::vector<Part> parts;
      Placement pl;
      std::string kind;
      bool against_wall = true;
      if (r < 0.25) {
        kind = "shelf";
        parts = Shelf(rng_.Uniform(0.8, 1.6), rng_.Uniform(0.3, 0.4), rng_.Uniform(1.5, 2.1));
      } else if (r < 0.45) {
        kind = "cabinet";
        parts = Cabinet(rng_.Uniform(0.5, 1.2), rng_.Uniform(0.4, 0.6), rng_.Uniform(0.5, 1.2));
      } else if (r < 0.62) {
        kind = "table";
        against_wall = rng_.Bernoulli(0.3);
        const double w = rng_.Uniform(0.8, 1.6), d = rng_.Uniform(0.6, 1.0);
        parts = Table(w, d, rng_.Uniform(0.7, 0.78), Wood(0, 0.12));
        // Things on the table.
        const int items = rng_.UniformInt(0, 3);
        for (int i = 0; i < items; ++i) {
          const double s = rng_.Uniform(0.08, 0.25);
          const double x = rng_.Uniform(-w / 2 + 0.05, w / 2 - 0.05 - s);
          const double y = rng_.Uniform(0.05, d - 0.05 - s);
          const double h0 = parts[0].hi.z();
          if (rng_.Bernoulli(0.5)) {
            Part p = Box(x, y, h0, x + s, y + s * rng_.Uniform(0.5, 1.0), h0 + rng_.Uniform(0.03, 0.3),
                         Paint(PickColor(rng_, VividPalette())));
            parts.push_back(p);
          } else {
            Part p;
            p.cylinder = true;
            p.lo << x, y, h0;
            p.hi << x + s * 0.6, y + s * 0.6, h0 + rng_.Uniform(0.08, 0.3);
            p.face_mat = AllFaces(Paint(PickColor(rng_, VividPalette())));
            parts.push_back(p);
          }
        }
      } else if (r < 0.78) {
        kind = "sofa";
        parts = Sofa(rng_.Uniform(1.4, 2.2), rng_.Uniform(0.8, 0.95));
      } else if (r < 0.95) {
        kind = "cylinder";
        against_wall = rng_.Bernoulli(0.5);
        const Vector3f pot = PickColor(rng_, VividPalette());
        parts = Cylinder(rng_.Uniform(0.15, 0.3), rng_.Uniform(0.4, 1.1), Paint(pot));
        if (rng_.Bernoulli(0.6)) {  // a plant: a green textured cylinder on top
          Material leaves;
          leaves.kind = TextureKind::kCarpet;
          leaves.color_a = Jitter(rng_, Vector3f(0.2f, 0.5f, 0.15f), 0.2);
          leaves.color_b = leaves.color_a * 0.4f;
          leaves.scale = 0.03f;
          const double pr = parts[0].hi.x();
          Part p;
          p.cylinder = true;
          p.lo << -pr * 1.3, pr - pr * 1.3, parts[0].hi.z();
          p.hi << pr * 1.3, pr + pr * 1.3, parts[0].hi.z() + rng_.Uniform(0.3, 0.7);
          p.face_mat = AllFaces(AddMaterial(leaves));
          parts.push_back(p);
        }
      } else {
        kind = "column";
        against_wall = false;
        parts = Cylinder(rng_.Uniform(0.15, 0.25), spec_.height, Paint(PickColor(rng_, PaintPalette())));
      }
      if (against_wall) {
        const int side = rng_.UniformInt(0, 3);
        if (!spec_.wall[side]) continue;
        const double len = WallLength(side);
        const double half = 0.5 * Footprint(parts, Placement()).sizes().x();
        if (len < 2 * half + 0.1) continue;
        pl = WallPlacement(side, rng_.Uniform(half + 0.05, len - half - 0.05));
        // A small gap to the wall.
        pl.origin += pl.Rotate(Vector2d(0, 0.02));
      } else {
        pl.quarter = rng_.UniformInt(0, 3);
        pl.origin = Vector2d(rng_.Uniform(0.5, spec_.width - 0.5), rng_.Uniform(0.5, spec_.depth - 0.5));
      }
      const AlignedBox2d fp = Footprint(parts, pl);
      if (!Fits(fp)) continue;
      Commit(parts, pl, kind, fp);
      return;
    }
  }

  void MakeDeskCluster() {
    // Two facing pairs of desks in the middle of the zone (one obstacle),
    // chairs on the outside.
    const double dw = rng_.Uniform(1.2, 1.5), dd = rng_.Uniform(0.65, 0.8);
    const int desk_mat = rng_.Bernoulli(0.5) ? Wood(0, 0.15) : Paint(Vector3f(0.85f, 0.85f, 0.83f));
    const int chair_mat = Fabric();
    const int screen_mat = Paint(Vector3f(0.05f, 0.05f, 0.06f));
    const Vector2d centre(spec_.width / 2 + rng_.Uniform(-0.2, 0.2),
                          spec_.depth / 2 + rng_.Uniform(-0.2, 0.2));
    std::vector<Part> cluster;
    std::vector<std::pair<std::vector<Part>, Placement>> chairs;
    for (int row = 0; row < 2; ++row) {
      for (int col = 0; col < 2; ++col) {
        // Desk frame: y = 0 at the shared edge of the pair, the chair at y > dd.
        std::vector<Part> parts = Table(dw, dd, 0.74, desk_mat);
        const double sx = rng_.Uniform(0.4, 0.6);
        parts.push_back(Box(-sx / 2, 0.05, 0.74, sx / 2, 0.1, 0.74 + sx * 0.6, screen_mat));
        if (rng_.Bernoulli(0.7))
          parts.push_back(Box(-0.2, 0.25, 0.74, 0.2, 0.4, 0.76, Paint(Vector3f(0.2f, 0.2f, 0.2f))));
        Placement pl;
        pl.quarter = row == 0 ? 2 : 0;
        pl.origin = centre + Vector2d((col == 0 ? -0.5 : 0.5) * dw, 0);
        for (const Part& p : parts) cluster.push_back(pl.Apply(p));
        Placement cp;
        cp.quarter = pl.quarter;
        cp.origin = pl.origin + pl.Rotate(Vector2d(rng_.Uniform(-0.2, 0.2), dd + 0.2));
        chairs.emplace_back(Chair(chair_mat), cp);
      }
    }
    const AlignedBox2d fp = Footprint(cluster, Placement());
    if (!Fits(fp)) return;
    Commit(cluster, Placement(), "desks", fp);
    for (const auto& [parts, cp] : chairs) {
      const AlignedBox2d cfp = Footprint(parts, cp);
      if (Fits(cfp)) Commit(parts, cp, "chair", cfp);
    }
  }

  void PlaceRug() {
    Material m;
    m.kind = rng_.Bernoulli(0.5) ? TextureKind::kCarpet : TextureKind::kTiles;
    m.color_a = PickColor(rng_, FabricPalette());
    m.color_b = PickColor(rng_, VividPalette()) * 0.7f;
    m.scale = m.kind == TextureKind::kTiles ? 0.2f : 0.02f;
    const int mat = AddMaterial(m);
    const double w = rng_.Uniform(1.2, std::max(1.3, spec_.width - 1.5));
    const double d = rng_.Uniform(0.8, std::max(0.9, spec_.depth - 1.5));
    const double x = rng_.Uniform(0.6, std::max(0.61, spec_.width - 0.6 - w));
    const double y = rng_.Uniform(0.6, std::max(0.61, spec_.depth - 0.6 - d));
    Part p = Box(x, y, 0, std::min(x + w, spec_.width - 0.3), std::min(y + d, spec_.depth - 0.3),
                 0.008, mat);
    p.face_mat[4] = -1;
    c_.parts.push_back(p);
  }

  void PlacePainting() {
    for (int attempt = 0; attempt < 20; ++attempt) {
      const int side = rng_.UniformInt(0, 3);
      if (!spec_.wall[side]) continue;
      const double len = WallLength(side);
      const double w = rng_.Uniform(0.4, 1.3);
      const double h = std::clamp(w * rng_.Uniform(0.6, 1.4), 0.35, 1.1);
      if (len < w + 0.4) continue;
      const double t = rng_.Uniform(0.2 + w / 2, len - 0.2 - w / 2);
      const double zc = rng_.Uniform(1.35, 1.75);
      bool clash = false;
      for (const auto& [a, b] : spec_.holes[side])
        if (t + w / 2 > a - 0.1 && t - w / 2 < b + 0.1) clash = true;
      for (const auto& [s, a, b] : paintings_)
        if (s == side && t + w / 2 > a - 0.1 && t - w / 2 < b + 0.1) clash = true;
      if (clash) continue;
      // Keep clear of tall furniture against that wall.
      const Placement pl = WallPlacement(side, t);
      const AlignedBox2d fp = Footprint({Box(-w / 2, 0, 0, w / 2, 0.5, 1, 0)}, pl);
      bool behind = false;
      for (const auto& o : c_.obstacles)
        if (o.footprint.intersects(fp)) behind = true;
      if (behind) continue;
      paintings_.push_back({side, t - w / 2, t + w / 2});
      const double depth = 0.025;
      // The picture frame in local room coordinates (front face of the box).
      Material m;
      m.kind = TextureKind::kPainting;
      m.color_a = PickColor(rng_, VividPalette(), 0.2);
      m.color_b = PickColor(rng_, WoodPalette());
      const Vector2d p0 = pl.origin + pl.Rotate(Vector2d(-w / 2, depth + 0.01));
      const Vector2d p1 = pl.origin + pl.Rotate(Vector2d(w / 2, depth + 0.01));
      m.origin = Vector3f(static_cast<float>(p0.x()), static_cast<float>(p0.y()),
                          static_cast<float>(zc - h / 2));
      m.u_axis = Vector3f(static_cast<float>(p1.x() - p0.x()), static_cast<float>(p1.y() - p0.y()), 0);
      m.v_axis = Vector3f(0, 0, static_cast<float>(h));
      const int n_shapes = rng_.UniformInt(4, 14);
      for (int i = 0; i < n_shapes; ++i) {
        PaintingShape s;
        s.type = static_cast<PaintingShape::Type>(rng_.UniformInt(0, 3));
        s.center = Eigen::Vector2f(static_cast<float>(rng_.Uniform(0.05, 0.95)),
                                   static_cast<float>(rng_.Uniform(0.05, 0.95)));
        s.half_size = Eigen::Vector2f(static_cast<float>(rng_.Uniform(0.04, 0.35)),
                                      static_cast<float>(rng_.Uniform(0.04, 0.35)));
        s.angle = static_cast<float>(rng_.Uniform(0, 3.14159265));
        s.color = PickColor(rng_, VividPalette(), 0.15);
        m.shapes.push_back(s);
      }
      const int pm = AddMaterial(m);
      Part p = Box(-w / 2, 0.01, zc - h / 2, w / 2, 0.01 + depth, zc + h / 2, c_.frame_mat);
      p.face_mat[3] = pm;  // front (+y in the item frame)
      p.face_mat[2] = -1;  // against the wall
      c_.parts.push_back(pl.Apply(p));
      return;
    }
  }

  void MakeLights() {
    const double h = spec_.height;
    const Vector3d warm(1.0, 0.93, 0.82), neutral(1.0, 1.0, 0.97);
    const Vector3d tint = rng_.Bernoulli(0.5) ? warm : neutral;
    if (spec_.kind == ContentKind::kOfficeZone) return;  // office lights are shared (see below)
    const int lamp_mat = Paint(Vector3f(0.95f, 0.95f, 0.9f));
    auto add_lamp = [&](const Vector2d& xy, double power) {
      Part p;
      p.cylinder = true;
      p.lo << xy.x() - 0.2, xy.y() - 0.2, h - 0.06;
      p.hi << xy.x() + 0.2, xy.y() + 0.2, h;
      p.face_mat = AllFaces(lamp_mat);
      p.overhead = true;
      c_.parts.push_back(p);
      PointLight l;
      l.position << xy.x(), xy.y(), h - 0.25;
      // About 1 on the floor right below the lamp.
      l.intensity = tint * power * (h - 0.25) * (h - 0.25);
      c_.lights.push_back(l);
    };
    const double area = spec_.width * spec_.depth;
    if (spec_.kind == ContentKind::kCorridor) {
      // Lamps every 4 m or so along the corridor.
      const bool along_x = spec_.width > spec_.depth;
      const double len = along_x ? spec_.width : spec_.depth;
      const int count = std::max(1, static_cast<int>(std::ceil(len / 4.0)));
      for (int i = 0; i < count; ++i) {
        const double t = len * (i + 0.5) / count;
        add_lamp(along_x ? Vector2d(t, spec_.depth / 2) : Vector2d(spec_.width / 2, t), 0.9);
      }
    } else if (spec_.kind == ContentKind::kRoom && area > 15 && rng_.Bernoulli(0.7)) {
      const bool along_x = spec_.width > spec_.depth;
      const double f = rng_.Uniform(0.3, 0.36);
      const Vector2d a = along_x ? Vector2d(spec_.width * f, spec_.depth / 2)
                                 : Vector2d(spec_.width / 2, spec_.depth * f);
      const Vector2d b = along_x ? Vector2d(spec_.width * (1 - f), spec_.depth / 2)
                                 : Vector2d(spec_.width / 2, spec_.depth * (1 - f));
      add_lamp(a, rng_.Uniform(0.7, 0.9));
      add_lamp(b, rng_.Uniform(0.5, 0.8));
    } else {
      add_lamp(Vector2d(spec_.width / 2 + rng_.Uniform(-0.3, 0.3),
                        spec_.depth / 2 + rng_.Uniform(-0.3, 0.3)),
               rng_.Uniform(1.0, 1.25));
    }
  }

  ContentSpec spec_;
  Rng rng_;
  RoomContent c_;
  std::vector<std::tuple<int, double, double>> paintings_;
};

// ---------------------------------------------------------- mesh output ----
class MeshBuilder {
 public:
  explicit MeshBuilder(Scene* scene) : scene_(scene) {}

  void Quad(const Vector3d& p0, const Vector3d& p1, const Vector3d& p2, const Vector3d& p3, int mat,
            int region, bool overhead = false) {
    auto& m = scene_->mesh;
    const int base = static_cast<int>(m.vertices.size());
    for (const Vector3d* p : {&p0, &p1, &p2, &p3}) m.vertices.push_back(p->cast<float>());
    m.triangles.emplace_back(base, base + 1, base + 2);
    m.triangles.emplace_back(base, base + 2, base + 3);
    for (int k = 0; k < 2; ++k) {
      m.triangle_material.push_back(mat);
      m.triangle_region.push_back(region);
      m.triangle_overhead.push_back(overhead ? 1 : 0);
    }
  }

  // Axis-aligned box with per-face materials (remapped by `mat_base`).
  void Box(const Part& p, int mat_base, int region) {
    const Vector3d& a = p.lo;
    const Vector3d& b = p.hi;
    auto face = [&](int f, const Vector3d& p0, const Vector3d& p1, const Vector3d& p2,
                    const Vector3d& p3) {
      if (p.face_mat[f] >= 0) Quad(p0, p1, p2, p3, mat_base + p.face_mat[f], region, p.overhead);
    };
    face(0, {a.x(), a.y(), a.z()}, {a.x(), b.y(), a.z()}, {a.x(), b.y(), b.z()}, {a.x(), a.y(), b.z()});
    face(1, {b.x(), a.y(), a.z()}, {b.x(), a.y(), b.z()}, {b.x(), b.y(), b.z()}, {b.x(), b.y(), a.z()});
    face(2, {a.x(), a.y(), a.z()}, {a.x(), a.y(), b.z()}, {b.x(), a.y(), b.z()}, {b.x(), a.y(), a.z()});
    face(3, {a.x(), b.y(), a.z()}, {b.x(), b.y(), a.z()}, {b.x(), b.y(), b.z()}, {a.x(), b.y(), b.z()});
    face(4, {a.x(), a.y(), a.z()}, {b.x(), a.y(), a.z()}, {b.x(), b.y(), a.z()}, {a.x(), b.y(), a.z()});
    face(5, {a.x(), a.y(), b.z()}, {a.x(), b.y(), b.z()}, {b.x(), b.y(), b.z()}, {b.x(), a.y(), b.z()});
  }

  // A vertical cylinder inscribed in the part's footprint (elliptic if the
  // footprint is not square), 24 sides, with caps.
  void Cylinder(const Part& p, int mat_base, int region) {
    constexpr int kSides = 24;
    auto& m = scene_->mesh;
    const Vector2d c = 0.5 * (p.lo.head<2>() + p.hi.head<2>());
    const Vector2d r = 0.5 * (p.hi.head<2>() - p.lo.head<2>());
    const int side_mat = mat_base + p.face_mat[0];
    const int cap_mat = mat_base + p.face_mat[5];
    const int base = static_cast<int>(m.vertices.size());
    for (int i = 0; i < kSides; ++i) {
      const double a = 2 * M_PI * i / kSides;
      const double x = c.x() + r.x() * std::cos(a), y = c.y() + r.y() * std::sin(a);
      m.vertices.emplace_back(static_cast<float>(x), static_cast<float>(y), static_cast<float>(p.lo.z()));
      m.vertices.emplace_back(static_cast<float>(x), static_cast<float>(y), static_cast<float>(p.hi.z()));
    }
    m.vertices.emplace_back(static_cast<float>(c.x()), static_cast<float>(c.y()), static_cast<float>(p.hi.z()));
    m.vertices.emplace_back(static_cast<float>(c.x()), static_cast<float>(c.y()), static_cast<float>(p.lo.z()));
    const int top = base + 2 * kSides, bottom = top + 1;
    auto tri = [&](int i0, int i1, int i2, int mat) {
      m.triangles.emplace_back(i0, i1, i2);
      m.triangle_material.push_back(mat);
      m.triangle_region.push_back(region);
      m.triangle_overhead.push_back(p.overhead ? 1 : 0);
    };
    for (int i = 0; i < kSides; ++i) {
      const int j = (i + 1) % kSides;
      const int a0 = base + 2 * i, a1 = a0 + 1, b0 = base + 2 * j, b1 = b0 + 1;
      tri(a0, b0, b1, side_mat);
      tri(a0, b1, a1, side_mat);
      tri(a1, b1, top, cap_mat);
      tri(a0, bottom, b0, cap_mat);
    }
  }

 private:
  Scene* scene_;
};

// Local frame origin of a region (its floor corner).
Vector3d RegionOrigin(const Region& r) { return Vector3d(r.box.min().x(), r.box.min().y(), 0); }

// Appends content at the region's origin: materials shifted into the world.
void EmitContent(const RoomContent& c, int region_index, Scene* scene, int* mat_base_out) {
  Region& region = scene->regions[region_index];
  const Vector3d o = RegionOrigin(region);
  const Eigen::Vector3f of = o.cast<float>();
  const int mat_base = static_cast<int>(scene->materials.size());
  for (Material m : c.materials) {
    // Textures are evaluated at (p - offset): store the shift in the frame.
    m.origin += of;
    scene->materials.push_back(std::move(m));
  }
  MeshBuilder mb(scene);
  for (Part p : c.parts) {
    p.lo += o;
    p.hi += o;
    if (p.cylinder)
      mb.Cylinder(p, mat_base, region_index);
    else
      mb.Box(p, mat_base, region_index);
  }
  for (Obstacle ob : c.obstacles) {
    ob.footprint.translate(o.head<2>());
    ob.region = region_index;
    scene->obstacles.push_back(ob);
  }
  for (PointLight l : c.lights) {
    l.position += o;
    region.lights.push_back(l);
  }
  *mat_base_out = mat_base;
}

// Wall side of region `r` that faces region `other` (they are separated by a
// wall gap along one axis).
int FacingSide(const AlignedBox2d& r, const AlignedBox2d& other) {
  if (other.min().x() >= r.max().x() - 1e-9) return kEast;
  if (other.max().x() <= r.min().x() + 1e-9) return kWest;
  if (other.min().y() >= r.max().y() - 1e-9) return kNorth;
  return kSouth;
}

// The overlap of the two boxes along the wall between them.
std::pair<double, double> SharedInterval(const AlignedBox2d& a, const AlignedBox2d& b, int side) {
  const int axis = (side == kEast || side == kWest) ? 1 : 0;
  return {std::max(a.min()[axis], b.min()[axis]), std::min(a.max()[axis], b.max()[axis])};
}

bool CanJoin(const AlignedBox2d& a, const AlignedBox2d& b) {
  const int side = FacingSide(a, b);
  const auto [lo, hi] = SharedInterval(a, b, side);
  return hi - lo >= 1.8;
}

Door MakeDoor(const Scene& scene, int ia, int ib, Rng& rng) {
  const AlignedBox2d& a = scene.regions[ia].box;
  const AlignedBox2d& b = scene.regions[ib].box;
  const int side = FacingSide(a, b);
  const auto [lo, hi] = SharedInterval(a, b, side);
  const double w = std::min(rng.Uniform(1.0, 1.2), hi - lo - 0.6);
  const double c = rng.Uniform(lo + 0.3 + w / 2, hi - 0.3 - w / 2);
  Door d;
  d.region_a = ia;
  d.region_b = ib;
  d.height = 2.1;
  if (side == kEast || side == kWest) {
    const double x0 = side == kEast ? a.max().x() : b.max().x();
    const double x1 = side == kEast ? b.min().x() : a.min().x();
    const double xm = 0.5 * (x0 + x1);
    d.a = {xm, c - w / 2};
    d.b = {xm, c + w / 2};
    d.passage = AlignedBox2d(Vector2d(x0 - 0.05, c - w / 2), Vector2d(x1 + 0.05, c + w / 2));
  } else {
    const double y0 = side == kNorth ? a.max().y() : b.max().y();
    const double y1 = side == kNorth ? b.min().y() : a.min().y();
    const double ym = 0.5 * (y0 + y1);
    d.a = {c - w / 2, ym};
    d.b = {c + w / 2, ym};
    d.passage = AlignedBox2d(Vector2d(c - w / 2, y0 - 0.05), Vector2d(c + w / 2, y1 + 0.05));
  }
  return d;
}

// Door (or open edge) geometry as seen from one region, in local coordinates.
struct Opening {
  int side;
  double lo, hi;  // along the wall, local
};

Opening OpeningFor(const Region& r, const Door& d, int self) {
  const int other_box = d.region_a == self ? d.region_b : d.region_a;
  (void)other_box;
  Opening o;
  const bool vertical_wall = std::abs(d.a.x() - d.b.x()) < 1e-9;
  if (vertical_wall) {
    o.side = d.a.x() > r.box.center().x() ? kEast : kWest;
    o.lo = std::min(d.a.y(), d.b.y()) - r.box.min().y();
    o.hi = std::max(d.a.y(), d.b.y()) - r.box.min().y();
  } else {
    o.side = d.a.y() > r.box.center().y() ? kNorth : kSouth;
    o.lo = std::min(d.a.x(), d.b.x()) - r.box.min().x();
    o.hi = std::max(d.a.x(), d.b.x()) - r.box.min().x();
  }
  return o;
}

// Keep-out rectangle and anchor point in front of an opening (local).
// `depth`: how far into the room the floor stays clear.
void AddOpeningConstraints(const Opening& o, double w, double d, ContentSpec* spec,
                           double depth = 1.0) {
  const double margin = 0.25;
  const double inset = std::min(0.5, depth);
  AlignedBox2d k;
  Vector2d anchor;
  const double mid = 0.5 * (o.lo + o.hi);
  switch (o.side) {
    case kSouth:
      k = AlignedBox2d(Vector2d(o.lo - margin, 0), Vector2d(o.hi + margin, depth));
      anchor = {mid, inset};
      break;
    case kNorth:
      k = AlignedBox2d(Vector2d(o.lo - margin, d - depth), Vector2d(o.hi + margin, d));
      anchor = {mid, d - inset};
      break;
    case kWest:
      k = AlignedBox2d(Vector2d(0, o.lo - margin), Vector2d(depth, o.hi + margin));
      anchor = {inset, mid};
      break;
    default:
      k = AlignedBox2d(Vector2d(w - depth, o.lo - margin), Vector2d(w, o.hi + margin));
      anchor = {w - inset, mid};
  }
  spec->keepouts.push_back(k);
  spec->anchors.push_back(anchor);
  spec->holes[o.side].emplace_back(o.lo, o.hi);
}

// Walls of a region with holes for its openings; floor and ceiling.
void EmitShell(Scene* scene, int ri, const std::array<bool, 4>& has_wall, const RoomContent& c,
               int mat_base) {
  const Region r = scene->regions[ri];
  MeshBuilder mb(scene);
  const double x0 = r.box.min().x(), y0 = r.box.min().y();
  const double x1 = r.box.max().x(), y1 = r.box.max().y();
  const double h = r.height;
  mb.Quad({x0, y0, 0}, {x1, y0, 0}, {x1, y1, 0}, {x0, y1, 0}, mat_base + c.floor_mat, ri);
  mb.Quad({x0, y0, h}, {x0, y1, h}, {x1, y1, h}, {x1, y0, h}, mat_base + c.ceiling_mat, ri, true);
  std::array<std::vector<std::pair<double, double>>, 4> holes;
  for (const Door& d : scene->doors) {
    if (d.region_a != ri && d.region_b != ri) continue;
    const Opening o = OpeningFor(r, d, ri);
    holes[o.side].emplace_back(o.lo, o.hi);
  }
  for (int s = 0; s < 4; ++s) {
    if (!has_wall[s]) continue;
    auto& hs = holes[s];
    std::sort(hs.begin(), hs.end());
    const double len = (s % 2 == 0) ? (x1 - x0) : (y1 - y0);
    // Point on wall s at local position t, height z.
    auto P = [&](double t, double z) -> Vector3d {
      switch (s) {
        case kSouth: return {x0 + t, y0, z};
        case kNorth: return {x0 + t, y1, z};
        case kWest: return {x0, y0 + t, z};
        default: return {x1, y0 + t, z};
      }
    };
    const int mat = mat_base + c.wall_mat[s];
    auto rect = [&](double ta, double tb, double za, double zb) {
      if (tb - ta < 1e-6 || zb - za < 1e-6) return;
      mb.Quad(P(ta, za), P(tb, za), P(tb, zb), P(ta, zb), mat, ri);
    };
    double t = 0;
    for (const auto& [a, b] : hs) {
      rect(t, a, 0, h);
      rect(a, b, 2.1, h);  // lintel
      t = b;
    }
    rect(t, len, 0, h);
  }
}

// Jambs, lintel soffit and threshold of a door (the faces inside the wall gap).
void EmitDoorReveal(Scene* scene, const Door& d, int frame_mat, int floor_mat) {
  MeshBuilder mb(scene);
  const double h = d.height;
  const AlignedBox2d& p = d.passage;
  const bool vertical_wall = std::abs(d.a.x() - d.b.x()) < 1e-9;
  const int ri = d.region_a;
  if (vertical_wall) {
    const double xa = p.min().x() + 0.05, xb = p.max().x() - 0.05;
    const double ya = p.min().y(), yb = p.max().y();
    mb.Quad({xa, ya, 0}, {xb, ya, 0}, {xb, ya, h}, {xa, ya, h}, frame_mat, ri);
    mb.Quad({xa, yb, 0}, {xa, yb, h}, {xb, yb, h}, {xb, yb, 0}, frame_mat, ri);
    mb.Quad({xa, ya, h}, {xb, ya, h}, {xb, yb, h}, {xa, yb, h}, frame_mat, ri);
    mb.Quad({xa, ya, 0}, {xa, yb, 0}, {xb, yb, 0}, {xb, ya, 0}, floor_mat, ri);
  } else {
    const double ya = p.min().y() + 0.05, yb = p.max().y() - 0.05;
    const double xa = p.min().x(), xb = p.max().x();
    mb.Quad({xa, ya, 0}, {xa, yb, 0}, {xa, yb, h}, {xa, ya, h}, frame_mat, ri);
    mb.Quad({xb, ya, 0}, {xb, ya, h}, {xb, yb, h}, {xb, yb, 0}, frame_mat, ri);
    mb.Quad({xa, ya, h}, {xa, yb, h}, {xb, yb, h}, {xb, ya, h}, frame_mat, ri);
    mb.Quad({xa, ya, 0}, {xb, ya, 0}, {xb, yb, 0}, {xa, yb, 0}, floor_mat, ri);
  }
}

// Columns and rows of the room grid for n rooms.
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
    const RoomContent content = ContentBuilder(specs[i], Rng(seeds[i])).Build();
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
