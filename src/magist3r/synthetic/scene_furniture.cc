// What fills a region: surfaces, furniture placed with a free corridor kept,
// rugs, paintings and lights.
#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>

#include "magist3r/synthetic/floor_grid.h"
#include "magist3r/synthetic/random.h"
#include "magist3r/synthetic/scene_parts.h"
#include "magist3r/util/check.h"

namespace magist3r::synthetic::detail {
namespace {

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


}  // namespace

RoomContent BuildRoomContent(const ContentSpec& spec, Rng rng) { return ContentBuilder(spec, std::move(rng)).Build(); }

}  // namespace magist3r::synthetic::detail
