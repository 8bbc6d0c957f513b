// Procedural indoor scenes with exact geometry: apartments of 1-6 rooms joined
// by doors (and a corridor between rows of rooms), and an open-plan office.
//
// World frame: metres, z up, the floor at z = 0; rooms are axis-aligned
// rectangles in the x-y plane. Everything is a triangle mesh with one material
// per triangle; materials are procedural textures evaluated at the hit point
// (texture.h), so no image files are needed.
//
// Each scene is a function of SceneOptions alone (the seed included): the same
// options give the same scene on every run.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace magist3r::synthetic {

enum class TextureKind {
  kPaint,     // plain colour with a faint large-scale variation (low texture)
  kWood,      // wood grain (rings along one axis) for furniture
  kPlanks,    // floor boards: wood grain in planks with per-plank tint and seams
  kTiles,     // square tiles with grout lines and per-tile tint
  kCarpet,    // fine multi-octave noise
  kPainting,  // a picture of random shapes (posters, paintings), in its own frame
  kBooks,     // vertical stripes of random colours (book spines)
};
const char* TextureKindName(TextureKind kind);

// One shape of a painting, in the picture's unit square [0,1]^2.
struct PaintingShape {
  enum Type { kDisk, kRect, kStripe, kTriangle } type = kDisk;
  Eigen::Vector2f center{0.5f, 0.5f};
  Eigen::Vector2f half_size{0.1f, 0.1f};  // radii / half extents
  float angle = 0;                        // radians
  Eigen::Vector3f color{1, 1, 1};
};

struct Material {
  TextureKind kind = TextureKind::kPaint;
  // Linear RGB albedos in [0, 1]; the texture mixes between them.
  Eigen::Vector3f color_a{0.8f, 0.8f, 0.8f};
  Eigen::Vector3f color_b{0.6f, 0.6f, 0.6f};
  // Feature size in metres (tile size, plank width, grain period, noise scale).
  float scale = 0.3f;
  // Weight of a Blinn-Phong highlight (0 = Lambertian only): makes appearance
  // change slightly with the viewpoint.
  float specular = 0.0f;
  // Axis along which wood grain runs / planks are laid (0 = x, 1 = y, 2 = z).
  int axis = 0;
  std::uint64_t seed = 0;
  // The texture's frame: patterns are evaluated at (p - origin), so a room and
  // its look-alike copy (same content, other origin) show the same patterns.
  // kPainting: the picture spans origin + s * u_axis + t * v_axis for s, t in
  // [0, 1], its shapes drawn in order over color_a, with a color_b frame.
  Eigen::Vector3f origin = Eigen::Vector3f::Zero();
  Eigen::Vector3f u_axis = Eigen::Vector3f::UnitX();
  Eigen::Vector3f v_axis = Eigen::Vector3f::UnitZ();
  std::vector<PaintingShape> shapes;
};

struct TriangleMesh {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<Eigen::Vector3i> triangles;
  std::vector<int> triangle_material;  // index into Scene::materials
  std::vector<int> triangle_region;    // index into Scene::regions
  // 1 for ceilings and what hangs from them (left out of the top-down map).
  std::vector<std::uint8_t> triangle_overhead;
  std::size_t NumTriangles() const { return triangles.size(); }
};

struct PointLight {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Vector3d intensity = Eigen::Vector3d::Ones();  // linear RGB, at 1 m
};

// A walkable floor area bounded by walls: a room, a corridor or the office.
struct Region {
  enum Kind { kRoom, kCorridor } kind = kRoom;
  std::string name;                // "room_0", "corridor_0", ...
  Eigen::AlignedBox2d box;         // inner floor rectangle (x, y)
  double height = 2.6;             // ceiling height
  int look_alike_of = -1;          // a room whose layout and textures this one repeats
  std::vector<PointLight> lights;  // the lights that illuminate this region
};

// An opening in the wall between two regions. `a` and `b` are the ends of the
// opening on the wall's centre line; agents pass through the rectangle that
// spans the wall gap between them.
struct Door {
  int region_a = -1, region_b = -1;
  Eigen::Vector2d a = Eigen::Vector2d::Zero(), b = Eigen::Vector2d::Zero();
  double height = 2.1;
  // The walkable passage through the wall (a thin rectangle).
  Eigen::AlignedBox2d passage;
};

// The floor footprint of something agents cannot walk through (furniture).
struct Obstacle {
  Eigen::AlignedBox2d footprint;
  int region = -1;
  std::string kind;  // "box", "table", "shelf", "cylinder", "desk", "chair", ...
};

struct SceneOptions {
  // "apartment" (rooms joined by doors and corridors) or "office" (one large
  // open room with rows of desks).
  std::string type = "apartment";
  // Apartment: number of rooms (1-6). Office: number of desk zones the open
  // room is made of (1-6); each zone counts as a room for agent placement.
  int num_rooms = 3;
  // Make one room repeat another's size, furniture and textures (look-alike
  // places that fool loop detection). Needs at least 2 rooms in a row.
  bool look_alike = false;
  // Join rows of rooms through a corridor (apartments with more than one row).
  bool corridors = true;
  // Ceiling height in metres.
  double room_height = 2.6;
  // Furniture pieces per room (mean; the count varies by +-1).
  int furniture_per_room = 5;
  // Paintings and posters per room (mean).
  int paintings_per_room = 3;
  // Fraction of walls painted plain (low texture) rather than patterned.
  double plain_wall_fraction = 0.6;
  std::uint64_t seed = 0;

  void Check() const;  // throws magist3r::Error naming the bad field
};

struct Scene {
  SceneOptions options;
  std::vector<Material> materials;
  TriangleMesh mesh;
  std::vector<Region> regions;
  std::vector<Door> doors;
  std::vector<Obstacle> obstacles;
  double wall_thickness = 0.12;

  // Indices of the regions that are rooms (not corridors); for the office the
  // desk zones.
  std::vector<int> RoomRegions() const;
  int NumRooms() const { return static_cast<int>(RoomRegions().size()); }
  // The region whose floor rectangle contains (x, y), or -1.
  int RegionAt(const Eigen::Vector2d& xy) const;
  Eigen::AlignedBox3d Bounds() const;
};

// Builds the scene; throws magist3r::Error for bad options.
Scene GenerateScene(const SceneOptions& options);

}  // namespace magist3r::synthetic
