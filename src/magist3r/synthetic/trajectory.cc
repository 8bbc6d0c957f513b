#include "magist3r/synthetic/trajectory.h"

#include <algorithm>
#include <cmath>
#include <queue>

#include "magist3r/synthetic/floor_grid.h"
#include "magist3r/synthetic/random.h"
#include "magist3r/util/check.h"

namespace magist3r::synthetic {

using Eigen::Vector2d;
using Eigen::Vector2i;
using Eigen::Vector3d;

void TrajectoryOptions::Check() const {
  MAGIST3R_REQUIRE(num_agents >= 1, "agents: need at least 1, got ", num_agents);
  MAGIST3R_REQUIRE(num_frames >= 1, "frames: need at least 1, got ", num_frames);
  MAGIST3R_REQUIRE(fps > 0 && fps <= 240, "fps: expected (0, 240], got ", fps);
  MAGIST3R_REQUIRE(speed > 0.05 && speed <= 3, "speed: expected (0.05, 3] m/s, got ", speed);
  MAGIST3R_REQUIRE(speed_variation >= 0 && speed_variation <= 0.5,
                   "speed_variation: expected 0 to 0.5, got ", speed_variation);
  MAGIST3R_REQUIRE(overlap >= 0 && overlap <= 1, "overlap: expected 0 to 1, got ", overlap);
  MAGIST3R_REQUIRE(camera_height > 0.3 && camera_height < 2.1,
                   "camera_height: expected 0.3 to 2.1 m, got ", camera_height);
  MAGIST3R_REQUIRE(bob_amplitude >= 0 && bob_amplitude <= 0.1,
                   "bob_amplitude: expected 0 to 0.1 m, got ", bob_amplitude);
  MAGIST3R_REQUIRE(step_frequency > 0, "step_frequency: must be positive, got ", step_frequency);
  MAGIST3R_REQUIRE(look_around_deg >= 0 && look_around_deg <= 90,
                   "look_around_deg: expected 0 to 90, got ", look_around_deg);
  MAGIST3R_REQUIRE(std::abs(pitch_deg) <= 45, "pitch_deg: expected -45 to 45, got ", pitch_deg);
  MAGIST3R_REQUIRE(pitch_variation_deg >= 0 && pitch_variation_deg <= 30,
                   "pitch_variation_deg: expected 0 to 30, got ", pitch_variation_deg);
  MAGIST3R_REQUIRE(std::abs(roll_deg) <= 20, "roll_deg: expected -20 to 20, got ", roll_deg);
  MAGIST3R_REQUIRE(max_yaw_rate_deg > 0, "max_yaw_rate_deg: must be positive");
  MAGIST3R_REQUIRE(clearance >= 0.1 && clearance <= 0.4,
                   "clearance: expected 0.1 to 0.4 m, got ", clearance);
}

Rigid3d CameraPose(const Vector3d& position, double yaw, double pitch, double roll) {
  const Vector3d forward(std::cos(pitch) * std::cos(yaw), std::cos(pitch) * std::sin(yaw),
                         std::sin(pitch));
  const Vector3d up = Vector3d::UnitZ();
  Vector3d right = forward.cross(up).normalized();
  Vector3d down = forward.cross(right);
  // Roll about the optical axis.
  const double c = std::cos(roll), s = std::sin(roll);
  const Vector3d r2 = c * right + s * down;
  const Vector3d d2 = -s * right + c * down;
  Eigen::Matrix3d R;
  R.col(0) = r2;
  R.col(1) = d2;
  R.col(2) = forward;
  return Rigid3d(R, position);
}

namespace {

constexpr double kCell = 0.05;
constexpr double kSample = 0.01;  // spacing of the dense path (m)

class Planner {
 public:
  Planner(const Scene& scene, double clearance)
      : grid_(BuildFloorGrid(scene, kCell)),
        min_clear_(clearance + 0.5 * kCell),
        plan_clear_(clearance + 0.12) {}

  const FloorGrid& grid() const { return grid_; }

  // A random point of `region` with room to stand and turn.
  bool RandomPoint(const Region& region, Rng& rng, Vector2d* out) const {
    for (int i = 0; i < 300; ++i) {
      const Vector2d p(rng.Uniform(region.box.min().x(), region.box.max().x()),
                       rng.Uniform(region.box.min().y(), region.box.max().y()));
      if (grid_.ClearanceAt(p) >= plan_clear_ + 0.25) {
        *out = grid_.CellCenter(grid_.CellOf(p));
        return true;
      }
    }
    return false;
  }

  // A* over cells with clearance >= plan_clear_, preferring the middle of
  // free space; then string pulling. Empty if unreachable.
  std::vector<Vector2d> Plan(const Vector2d& from, const Vector2d& to) const {
    const Vector2i s = grid_.CellOf(from), g = grid_.CellOf(to);
    if (!Walkable(s) || !Walkable(g)) return {};
    const int w = grid_.width();
    const std::size_t n = static_cast<std::size_t>(w) * grid_.height();
    std::vector<double> cost(n, 1e300);
    std::vector<int> parent(n, -1);
    using Entry = std::pair<double, int>;
    std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> open;
    const int si = static_cast<int>(grid_.Index(s)), gi = static_cast<int>(grid_.Index(g));
    cost[si] = 0;
    open.emplace(0.0, si);
    auto h = [&](int i) {
      const double dx = i % w - g.x(), dy = i / w - g.y();
      return std::sqrt(dx * dx + dy * dy);
    };
    static const int kDx[8] = {1, -1, 0, 0, 1, 1, -1, -1};
    static const int kDy[8] = {0, 0, 1, -1, 1, -1, 1, -1};
    while (!open.empty()) {
      const auto [f, i] = open.top();
      open.pop();
      if (i == gi) break;
      if (f - h(i) > cost[i] + 1e-9) continue;
      const Vector2i c(i % w, i / w);
      for (int k = 0; k < 8; ++k) {
        const Vector2i nb(c.x() + kDx[k], c.y() + kDy[k]);
        if (!Walkable(nb)) continue;
        const int j = static_cast<int>(grid_.Index(nb));
        const double clear = grid_.Clearance(nb);
        const double penalty = 1.0 + 3.0 * std::max(0.0, 1.0 - clear) ;
        const double step = (k < 4 ? 1.0 : M_SQRT2) * penalty;
        if (cost[i] + step < cost[j]) {
          cost[j] = cost[i] + step;
          parent[j] = i;
          open.emplace(cost[j] + h(j), j);
        }
      }
    }
    if (parent[gi] < 0 && gi != si) return {};
    std::vector<Vector2d> cells;
    for (int i = gi; i >= 0; i = parent[i]) {
      cells.push_back(grid_.CellCenter(Vector2i(i % w, i / w)));
      if (i == si) break;
    }
    std::reverse(cells.begin(), cells.end());
    // String pulling: keep a vertex only where the straight line is blocked.
    std::vector<Vector2d> out{cells.front()};
    std::size_t anchor = 0;
    while (anchor + 1 < cells.size()) {
      std::size_t next = anchor + 1;
      for (std::size_t k = cells.size() - 1; k > anchor + 1; --k) {
        if (LineClear(cells[anchor], cells[k], plan_clear_)) {
          next = k;
          break;
        }
      }
      out.push_back(cells[next]);
      anchor = next;
    }
    return out;
  }

  bool LineClear(const Vector2d& a, const Vector2d& b, double clear) const {
    const double len = (b - a).norm();
    const int steps = std::max(1, static_cast<int>(std::ceil(len / (0.5 * kCell))));
    for (int i = 0; i <= steps; ++i) {
      const Vector2d p = a + (b - a) * (static_cast<double>(i) / steps);
      if (grid_.ClearanceAt(p) < clear) return false;
    }
    return true;
  }

  // Rounds the corners of a polyline with quadratic Bezier arcs and samples
  // it every kSample metres; corners whose arc would come too close to an
  // obstacle are rounded less.
  std::vector<Vector2d> Smooth(const std::vector<Vector2d>& poly) const {
    std::vector<Vector2d> out;
    if (poly.empty()) return out;
    auto append_line = [&](const Vector2d& a, const Vector2d& b) {
      const double len = (b - a).norm();
      const int steps = std::max(1, static_cast<int>(std::ceil(len / kSample)));
      for (int i = out.empty() ? 0 : 1; i <= steps; ++i)
        out.push_back(a + (b - a) * (static_cast<double>(i) / steps));
    };
    Vector2d cur = poly.front();
    for (std::size_t i = 1; i + 1 < poly.size(); ++i) {
      const Vector2d& p = poly[i];
      const Vector2d din = poly[i - 1] - p, dout = poly[i + 1] - p;
      const double lin = din.norm(), lout = dout.norm();
      if (lin < 1e-9 || lout < 1e-9) continue;
      double r = std::min({0.8, 0.45 * lin, 0.45 * lout, (cur - p).norm()});
      std::vector<Vector2d> arc;
      for (int attempt = 0; attempt < 6; ++attempt, r *= 0.5) {
        const Vector2d a = p + din / lin * r, b = p + dout / lout * r;
        const int steps = std::max(2, static_cast<int>(std::ceil(2 * r / kSample)));
        arc.clear();
        bool ok = true;
        for (int k = 0; k <= steps; ++k) {
          const double t = static_cast<double>(k) / steps;
          const Vector2d q = (1 - t) * (1 - t) * a + 2 * (1 - t) * t * p + t * t * b;
          if (grid_.ClearanceAt(q) < min_clear_) ok = false;
          arc.push_back(q);
        }
        if (ok) break;
        arc.clear();
      }
      if (arc.empty()) {  // a sharp corner is still collision-free
        append_line(cur, p);
        cur = p;
        continue;
      }
      append_line(cur, arc.front());
      for (std::size_t k = 1; k < arc.size(); ++k) out.push_back(arc[k]);
      cur = arc.back();
    }
    append_line(cur, poly.back());
    return out;
  }

 private:
  bool Walkable(const Vector2i& c) const { return grid_.Clearance(c) >= plan_clear_; }

  FloorGrid grid_;
  double min_clear_;
  double plan_clear_;
};

// Frames of a walk along a dense path: arc length at every frame.
std::vector<double> TimeParameterize(const std::vector<Vector2d>& path,
                                     const TrajectoryOptions& opt, double phase,
                                     double period, std::size_t max_frames) {
  const std::size_t n = path.size();
  std::vector<double> s(n, 0.0);
  for (std::size_t i = 1; i < n; ++i) s[i] = s[i - 1] + (path[i] - path[i - 1]).norm();
  // Speed limit from curvature (lateral acceleration <= 0.6 m/s^2).
  std::vector<double> vmax(n, opt.speed * (1 + opt.speed_variation));
  const int win = 10;  // samples on each side (about 10 cm)
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t a = i >= win ? i - win : 0, b = std::min(n - 1, i + win);
    if (b <= i || i <= a) continue;
    const Vector2d d1 = path[i] - path[a], d2 = path[b] - path[i];
    if (d1.norm() < 1e-6 || d2.norm() < 1e-6) continue;
    const double ang = std::acos(std::clamp(d1.normalized().dot(d2.normalized()), -1.0, 1.0));
    const double kappa = ang / std::max(1e-6, 0.5 * (d1.norm() + d2.norm()));
    if (kappa > 1e-6) vmax[i] = std::min(vmax[i], std::max(0.35, std::sqrt(0.6 / kappa)));
  }
  // Bounded acceleration (0.8 m/s^2) forwards and backwards; start and end slowly.
  const double acc = 0.8;
  vmax[0] = std::min(vmax[0], 0.35);
  for (std::size_t i = 1; i < n; ++i)
    vmax[i] = std::min(vmax[i], std::sqrt(vmax[i - 1] * vmax[i - 1] + 2 * acc * (s[i] - s[i - 1])));
  for (std::size_t i = n - 1; i > 0; --i)
    vmax[i - 1] = std::min(vmax[i - 1], std::sqrt(vmax[i] * vmax[i] + 2 * acc * (s[i] - s[i - 1])));
  std::vector<double> frames{0.0};
  double pos = 0;
  std::size_t idx = 0;
  while (frames.size() < max_frames) {
    const double t = static_cast<double>(frames.size()) / opt.fps;
    const double nominal =
        opt.speed * (1 + opt.speed_variation * std::sin(2 * M_PI * t / period + phase));
    while (idx + 1 < n && s[idx + 1] <= pos) ++idx;
    const double v = std::min(nominal, vmax[idx]);
    pos += v / opt.fps;
    if (pos > s[n - 1]) break;
    frames.push_back(pos);
  }
  return frames;
}

Vector2d PointAt(const std::vector<Vector2d>& path, const std::vector<double>& s, double pos) {
  if (pos <= 0) return path.front();
  if (pos >= s.back()) return path.back();
  const auto it = std::upper_bound(s.begin(), s.end(), pos);
  const std::size_t i = static_cast<std::size_t>(it - s.begin());
  const double t = (pos - s[i - 1]) / std::max(1e-12, s[i] - s[i - 1]);
  return path[i - 1] + t * (path[i] - path[i - 1]);
}

double WrapAngle(double a) {
  while (a > M_PI) a -= 2 * M_PI;
  while (a < -M_PI) a += 2 * M_PI;
  return a;
}

struct RouteBuilder {
  const Planner& planner;
  std::vector<Vector2d> polyline;  // vertices of the whole walk (after string pulling)
  double length = 0;

  // Appends the planned leg to `goal`; false if unreachable.
  bool GoTo(const Vector2d& goal) {
    const std::vector<Vector2d> leg = planner.Plan(polyline.back(), goal);
    if (leg.size() < 2) return false;
    for (std::size_t i = 1; i < leg.size(); ++i) {
      length += (leg[i] - polyline.back()).norm();
      polyline.push_back(leg[i]);
    }
    return true;
  }
  double LegLength(const Vector2d& goal) const {
    const std::vector<Vector2d> leg = planner.Plan(polyline.back(), goal);
    if (leg.size() < 2) return -1;
    double l = 0;
    for (std::size_t i = 1; i < leg.size(); ++i) l += (leg[i] - leg[i - 1]).norm();
    return l;
  }
};

}  // namespace

std::vector<AgentTrajectory> GenerateTrajectories(const Scene& scene,
                                                  const TrajectoryOptions& options) {
  options.Check();
  const std::vector<int> rooms = scene.RoomRegions();
  const int num_rooms = static_cast<int>(rooms.size());
  MAGIST3R_REQUIRE(options.num_agents <= 2 * num_rooms, "agents: ", options.num_agents,
                   " agents need at least ", (options.num_agents + 1) / 2,
                   " rooms (each room is home to at most 2 agents), but the scene has ",
                   num_rooms, " (raise --rooms or lower --agents)");
  Rng rng(HashCombine(options.seed, 0x7a11));
  const Planner planner(scene, options.clearance);

  // Rooms in breadth-first order over doors (and open edges between office
  // zones) from a random room, so that consecutive rooms are neighbours.
  const int num_regions = static_cast<int>(scene.regions.size());
  std::vector<std::vector<int>> adjacent(num_regions);
  for (const Door& d : scene.doors) {
    adjacent[d.region_a].push_back(d.region_b);
    adjacent[d.region_b].push_back(d.region_a);
  }
  for (int i = 0; i < num_regions; ++i)
    for (int j = i + 1; j < num_regions; ++j) {
      const Eigen::AlignedBox2d& bi = scene.regions[i].box;
      const Eigen::AlignedBox2d& bj = scene.regions[j].box;
      const Eigen::AlignedBox2d inter = bi.intersection(bj);
      // Touching boxes (no wall gap) share an open edge.
      if (!inter.isEmpty() && inter.sizes().maxCoeff() > 1.0) {
        adjacent[i].push_back(j);
        adjacent[j].push_back(i);
      }
    }
  std::vector<int> order;
  {
    std::vector<char> seen(num_regions, 0);
    std::vector<int> queue{rooms[rng.UniformInt(0, num_rooms - 1)]};
    seen[queue[0]] = 1;
    for (std::size_t q = 0; q < queue.size(); ++q) {
      const int r = queue[q];
      if (scene.regions[r].kind == Region::kRoom) order.push_back(r);
      for (int n : adjacent[r])
        if (!seen[n]) {
          seen[n] = 1;
          queue.push_back(n);
        }
    }
    for (int r : rooms)  // unreachable rooms (should not happen) go last
      if (!seen[r]) order.push_back(r);
  }
  // Home rooms: contiguous runs of that order, one run per agent; with more
  // agents than rooms, two agents share a room.
  const int num_agents = options.num_agents;
  std::vector<std::vector<int>> home(num_agents);
  if (num_agents <= num_rooms) {
    for (int a = 0; a < num_agents; ++a)
      for (int k = a * num_rooms / num_agents; k < (a + 1) * num_rooms / num_agents; ++k)
        home[a].push_back(order[k]);
  } else {
    for (int a = 0; a < num_agents; ++a) home[a].push_back(order[a % num_rooms]);
  }

  // The shared route: a closed tour through the rooms in that order. Each
  // agent joins it in its own first home room and walks round it.
  const double frame_length = options.speed / options.fps;
  const double target_length = options.num_frames * frame_length * 1.15 + 1.0;
  std::vector<Vector2d> tour;
  std::vector<int> tour_room;
  {
    Rng srng = rng.Fork(1);
    const int per_room = std::max(1, (3 + num_rooms - 1) / num_rooms);
    for (int r : order)
      for (int k = 0; k < per_room; ++k) {
        Vector2d p;
        if (planner.RandomPoint(scene.regions[r], srng, &p)) {
          tour.push_back(p);
          tour_room.push_back(r);
        }
      }
  }

  std::vector<AgentTrajectory> out(num_agents);
  std::vector<Vector2d> starts;
  for (int a = 0; a < num_agents; ++a) {
    Rng arng = rng.Fork(100 + a);
    AgentTrajectory& traj = out[a];
    traj.home_rooms = home[a];
    // Where this agent joins the tour: in its first home room; a second agent
    // in the same room joins half a tour later.
    std::size_t entry = 0;
    for (std::size_t k = 0; k < tour.size(); ++k)
      if (tour_room[k] == home[a][0]) {
        entry = k;
        break;
      }
    if (a >= num_rooms) entry = (entry + tour.size() / 2) % std::max<std::size_t>(1, tour.size());
    const bool private_walk = options.overlap < 1.0 || tour.empty();
    // A start can sit in a pocket of free floor that no goal is reachable
    // from (between furniture); then the agent starts again elsewhere in its
    // room. Scenes whose first start works draw exactly as before.
    constexpr int kStartAttempts = 20;
    for (int attempt = 0;; ++attempt) {
    Vector2d start = tour.empty() ? Vector2d::Zero() : tour[entry];
    if (private_walk) {
      // A start in the home room, far from other agents' starts.
      bool have_start = false;
      double best = -1;
      for (int k = 0; k < 12; ++k) {
        Vector2d p;
        if (!planner.RandomPoint(scene.regions[home[a][0]], arng, &p)) continue;
        double d = 1e9;
        for (const Vector2d& s : starts) d = std::min(d, (p - s).norm());
        if (d > best) {
          best = d;
          start = p;
          have_start = true;
        }
      }
      MAGIST3R_REQUIRE(have_start, "scene: no free floor to start agent ", a, " in ",
                       scene.regions[home[a][0]].name);
    }
    starts.push_back(start);
    RouteBuilder route{planner, {start}, 0.0};
    const double private_length = private_walk ? target_length * (1.0 - options.overlap) : 0.0;
    int failures = 0;
    double shared_start_length = -1;
    std::size_t shared_index = entry;
    if (!private_walk) {
      shared_start_length = 0;
      shared_index = entry + 1;
    }
    int current_room = home[a][0];
    while (route.length < target_length && failures < 200) {
      const bool shared_phase = route.length >= private_length && !tour.empty();
      Vector2d goal;
      if (shared_phase) {
        if (shared_start_length < 0) shared_start_length = route.length;
        goal = tour[shared_index % tour.size()];
        ++shared_index;
      } else {
        // Mostly stay in the current home room, sometimes move to another.
        if (home[a].size() > 1 && arng.Bernoulli(0.35))
          current_room = home[a][arng.UniformInt(0, static_cast<int>(home[a].size()) - 1)];
        // Of a few candidates, prefer one ahead (people rarely turn back).
        const Vector2d here = route.polyline.back();
        const Vector2d heading =
            route.polyline.size() > 1 ? Vector2d(here - route.polyline[route.polyline.size() - 2])
                                      : Vector2d(1, 0);
        bool found = false;
        double best = 1e9;
        for (int k = 0; k < 6; ++k) {
          Vector2d g;
          if (!planner.RandomPoint(scene.regions[current_room], arng, &g)) continue;
          const Vector2d d = g - here;
          if (d.norm() < 1.2) continue;
          const double turn = std::acos(std::clamp(
              d.normalized().dot(heading.normalized()), -1.0, 1.0));
          const double score = turn + arng.Uniform(0.0, 1.0);
          if (score < best) {
            best = score;
            goal = g;
            found = true;
          }
        }
        if (!found) {
          ++failures;
          continue;
        }
      }
      // Head back to the start when the remaining budget only allows it.
      if (options.return_to_start && route.polyline.size() > 1) {
        const double leg = route.LegLength(goal);
        const double back_from_goal = leg < 0 ? -1 : (goal - start).norm();
        if (leg >= 0 && route.length + leg + back_from_goal * 1.2 > target_length) {
          route.GoTo(start);
          break;
        }
      }
      if (!route.GoTo(goal)) ++failures;
    }
    if (route.polyline.size() < 2 && private_walk && attempt + 1 < kStartAttempts) {
      starts.pop_back();
      continue;
    }
    MAGIST3R_REQUIRE(route.polyline.size() >= 2, "scene: agent ", a,
                     " cannot walk anywhere from its start in ", scene.regions[home[a][0]].name,
                     " (", attempt + 1, " starts tried)");
    // Dense, smooth path and its timing; extend with more goals if the walk
    // is too short for the frame count.
    std::vector<Vector2d> path;
    std::vector<double> frames;
    const double phase = arng.Uniform(0, 2 * M_PI), period = arng.Uniform(6, 10);
    for (int extend = 0; extend < 50; ++extend) {
      path = planner.Smooth(route.polyline);
      frames = TimeParameterize(path, options, phase, period, options.num_frames);
      if (static_cast<int>(frames.size()) >= options.num_frames) break;
      // Wander on through the home rooms.
      Vector2d goal;
      for (int k = 0; k < 20; ++k) {
        const int r = home[a][arng.UniformInt(0, static_cast<int>(home[a].size()) - 1)];
        if (planner.RandomPoint(scene.regions[r], arng, &goal) &&
            (goal - route.polyline.back()).norm() > 1.2 && route.GoTo(goal))
          break;
      }
    }
    MAGIST3R_REQUIRE(static_cast<int>(frames.size()) >= options.num_frames, "scene: agent ", a,
                     " could not make a walk of ", options.num_frames, " frames");
    std::vector<double> s(path.size(), 0.0);
    for (std::size_t i = 1; i < path.size(); ++i) s[i] = s[i - 1] + (path[i] - path[i - 1]).norm();

    // Orientation: walking direction (looking ahead) plus looking around.
    const double deg = M_PI / 180.0;
    const double t1 = arng.Uniform(5, 8), t2 = arng.Uniform(2.5, 4), t3 = arng.Uniform(4, 7),
                 t4 = arng.Uniform(3, 6);
    const double p1 = arng.Uniform(0, 2 * M_PI), p2 = arng.Uniform(0, 2 * M_PI),
                 p3 = arng.Uniform(0, 2 * M_PI), p4 = arng.Uniform(0, 2 * M_PI);
    const double max_step = options.max_yaw_rate_deg * deg / options.fps;
    double yaw = 0;
    double shared_from = shared_start_length < 0 ? 1e300 : shared_start_length;
    traj.world_from_cam.reserve(options.num_frames);
    for (int f = 0; f < options.num_frames; ++f) {
      const double t = f / options.fps;
      const Vector2d p = PointAt(path, s, frames[f]);
      Vector2d ahead = PointAt(path, s, frames[f] + 0.6) - p;
      if (ahead.norm() < 1e-3) ahead = p - PointAt(path, s, frames[f] - 0.6);
      const double heading = std::atan2(ahead.y(), ahead.x());
      const double look = options.look_around_deg * deg *
                          (0.65 * std::sin(2 * M_PI * t / t1 + p1) +
                           0.35 * std::sin(2 * M_PI * t / t2 + p2));
      const double target = heading + look;
      if (f == 0) {
        yaw = target;
      } else {
        const double d = WrapAngle(target - yaw);
        yaw += std::clamp(0.2 * d, -max_step, max_step);
      }
      const double pitch =
          (options.pitch_deg + options.pitch_variation_deg * std::sin(2 * M_PI * t / t3 + p3)) * deg;
      const double roll = options.roll_deg * deg * std::sin(2 * M_PI * t / t4 + p4);
      const double speed_now =
          f > 0 ? (frames[f] - frames[f - 1]) * options.fps : 0.0;
      const double z = options.camera_height +
                       options.bob_amplitude * std::min(1.0, speed_now / options.speed) *
                           std::sin(2 * M_PI * options.step_frequency * t);
      traj.world_from_cam.push_back(CameraPose(Vector3d(p.x(), p.y(), z), yaw, pitch, roll));
      if (traj.shared_from_frame < 0 && frames[f] >= shared_from) traj.shared_from_frame = f;
    }
    break;
    }  // attempts
  }
  return out;
}

}  // namespace magist3r::synthetic
