// Room shells (walls with their openings, floors, ceilings), doors and the
// placement of a region's content in the world mesh.
#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>

#include "magist3r/synthetic/floor_grid.h"
#include "magist3r/synthetic/random.h"
#include "magist3r/synthetic/scene_parts.h"
#include "magist3r/util/check.h"

namespace magist3r::synthetic::detail {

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
                           double depth) {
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

}  // namespace magist3r::synthetic::detail
