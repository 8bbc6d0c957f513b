// Internal to synthetic/: the pieces GenerateScene (scene.cc) is built
// from, one file each: palettes (scene_palettes.cc), the furniture and
// surfaces inside a room (scene_furniture.cc), the shells, doors and mesh
// output (scene_shell.cc). Not installed, not for other folders.
#pragma once

#include <array>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "magist3r/synthetic/random.h"
#include "magist3r/synthetic/scene.h"

namespace magist3r::synthetic::detail {

using Eigen::AlignedBox2d;
using Eigen::Vector2d;
using Eigen::Vector3d;
using Eigen::Vector3f;

inline constexpr double kWall = 0.12;        // wall thickness (gap between regions)
inline constexpr double kPlanClearance = 0.42;  // free corridor kept around furniture
inline constexpr double kCell = 0.05;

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

inline std::array<int, 6> AllFaces(int m) { return {m, m, m, m, m, m}; }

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


// ------------------------------------------------------------- palettes ----
Vector3f Jitter(Rng& rng, const Vector3f& c, double amount);
Vector3f PickColor(Rng& rng, const std::vector<Vector3f>& palette, double jitter = 0.08);
const std::vector<Vector3f>& PaintPalette();
const std::vector<Vector3f>& WoodPalette();
const std::vector<Vector3f>& TilePalette();
const std::vector<Vector3f>& FabricPalette();
const std::vector<Vector3f>& VividPalette();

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


// Surfaces, furniture, paintings and lights of one region (scene_furniture.cc).
RoomContent BuildRoomContent(const ContentSpec& spec, Rng rng);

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


// Door (or open edge) geometry as seen from one region, in local coordinates.
struct Opening {
  int side;
  double lo, hi;  // along the wall, local
};

// ------------------------------------------------- shells and doors ----
// (scene_shell.cc)
Vector3d RegionOrigin(const Region& r);
void EmitContent(const RoomContent& c, int region_index, Scene* scene, int* mat_base_out);
int FacingSide(const AlignedBox2d& r, const AlignedBox2d& other);
std::pair<double, double> SharedInterval(const AlignedBox2d& a, const AlignedBox2d& b, int side);
bool CanJoin(const AlignedBox2d& a, const AlignedBox2d& b);
Door MakeDoor(const Scene& scene, int ia, int ib, Rng& rng);
Opening OpeningFor(const Region& r, const Door& d, int self);
void AddOpeningConstraints(const Opening& o, double w, double d, ContentSpec* spec, double depth = 1.0);
void EmitShell(Scene* scene, int ri, const std::array<bool, 4>& has_wall, const RoomContent& c,
               int mat_base);
void EmitDoorReveal(Scene* scene, const Door& d, int frame_mat, int floor_mat);

}  // namespace magist3r::synthetic::detail
