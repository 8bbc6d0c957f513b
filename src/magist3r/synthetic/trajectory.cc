#include "magist3r/synthetic/trajectory.h"

#include <algorithm>
#include <cmath>
#include <queue>

#include "magist3r/synthetic/floor_grid.h"
#include "magist3r/synthetic/random.h"
#include "magist3r/util/check.h"
#include "magist3r/util/logging.h"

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
  MAGIST3R_REQUIRE(view_overlap == 0 || (view_overlap >= 0.05 && view_overlap <= 0.95),
                   "view_overlap: expected 0 (off) or 0.05 to 0.95, got ", view_overlap);
  MAGIST3R_REQUIRE(view_overlap_tolerance > 0 && view_overlap_tolerance <= 0.5,
                   "view_overlap_tolerance: expected (0, 0.5], got ", view_overlap_tolerance);
  MAGIST3R_REQUIRE(max_attempts >= 1 && max_attempts <= 50,
                   "max_attempts: expected 1 to 50, got ", max_attempts);
  covisibility.Check();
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
  // Whether a plan may start or end at `p`.
  bool CanPlanAt(const Vector2d& p) const { return Walkable(grid_.CellOf(p)); }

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
  // Of a few random goals in `region`, the one most nearly ahead (people
  // rarely turn back), with a random tie-break; false if none was found.
  bool PickGoalAhead(const Region& region, Rng& rng, Vector2d* goal) const {
    const Vector2d here = polyline.back();
    const Vector2d heading =
        polyline.size() > 1 ? Vector2d(here - polyline[polyline.size() - 2]) : Vector2d(1, 0);
    bool found = false;
    double best = 1e9;
    for (int k = 0; k < 6; ++k) {
      Vector2d g;
      if (!planner.RandomPoint(region, rng, &g)) continue;
      const Vector2d d = g - here;
      if (d.norm() < 1.2) continue;
      const double turn = std::acos(std::clamp(d.normalized().dot(heading.normalized()), -1.0, 1.0));
      const double score = turn + rng.Uniform(0.0, 1.0);
      if (score < best) {
        best = score;
        *goal = g;
        found = true;
      }
    }
    return found;
  }
};

// The rooms in breadth-first order over the doors and every agent's home
// rooms (see the header); draws one number from `rng`.
struct Homes {
  std::vector<int> order;
  std::vector<std::vector<int>> home;
  std::vector<std::vector<int>> adjacent;  // regions joined by a door or an open edge
};

Homes AssignHomes(const Scene& scene, const TrajectoryOptions& options, Rng& rng) {
  const std::vector<int> rooms = scene.RoomRegions();
  const int num_rooms = static_cast<int>(rooms.size());
  MAGIST3R_REQUIRE(options.num_agents <= 2 * num_rooms, "agents: ", options.num_agents,
                   " agents need at least ", (options.num_agents + 1) / 2,
                   " rooms (each room is home to at most 2 agents), but the scene has ",
                   num_rooms, " (raise --rooms or lower --agents)");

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
  return {order, home, adjacent};
}

// The walks of the shared tour (view_overlap = 0).
std::vector<AgentTrajectory> GenerateTourWalks(const Scene& scene, const TrajectoryOptions& options) {
  const int num_rooms = scene.NumRooms();
  const int num_agents = options.num_agents;
  Rng rng(HashCombine(options.seed, 0x7a11));
  const Homes homes = AssignHomes(scene, options, rng);
  const std::vector<int>& order = homes.order;
  const std::vector<std::vector<int>>& home = homes.home;
  const Planner planner(scene, options.clearance);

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
        if (!route.PickGoalAhead(scene.regions[current_room], arng, &goal)) {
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

// ---------------------------------------------------------------------------
// Meetings (view_overlap > 0).

// What later agents need of an earlier agent's walk.
struct Walk {
  std::vector<Vector2d> path;  // dense path
  std::vector<double> s;       // arc length of every path point
  std::vector<double> frames;  // arc length at every frame (increasing)
  std::vector<double> yaw;     // camera yaw at every frame (unwrapped)
  std::vector<char> claimed;   // frames on a followed stretch (as follower or followed)
};

std::vector<double> ArcLengths(const std::vector<Vector2d>& path) {
  std::vector<double> s(path.size(), 0.0);
  for (std::size_t i = 1; i < path.size(); ++i) s[i] = s[i - 1] + (path[i] - path[i - 1]).norm();
  return s;
}

// The camera yaw of `w` where it passed arc length `arc`.
double YawAt(const Walk& w, double arc) {
  const auto it = std::upper_bound(w.frames.begin(), w.frames.end(), arc);
  if (it == w.frames.begin()) return w.yaw.front();
  if (it == w.frames.end()) return w.yaw.back();
  const std::size_t i = static_cast<std::size_t>(it - w.frames.begin());
  const double t = (arc - w.frames[i - 1]) / std::max(1e-9, w.frames[i] - w.frames[i - 1]);
  return w.yaw[i - 1] + t * (w.yaw[i] - w.yaw[i - 1]);
}

// Adds goals in `rooms` to the route, mostly staying in the current room and
// preferring goals ahead, until it is `until` metres long; with `back_to`,
// heads there when the remaining length only allows that, and stops.
void Wander(RouteBuilder& route, const Scene& scene, const std::vector<int>& rooms, Rng& rng,
            double until, const Vector2d* back_to, int* current_room) {
  int failures = 0;
  while (route.length < until && failures < 200) {
    if (rooms.size() > 1 && rng.Bernoulli(0.35))
      *current_room = rooms[rng.UniformInt(0, static_cast<int>(rooms.size()) - 1)];
    Vector2d goal;
    if (!route.PickGoalAhead(scene.regions[*current_room], rng, &goal)) {
      ++failures;
      continue;
    }
    if (back_to != nullptr && route.polyline.size() > 1) {
      const double leg = route.LegLength(goal);
      if (leg >= 0 && route.length + leg + (goal - *back_to).norm() * 1.2 > until) {
        route.GoTo(*back_to);
        return;
      }
    }
    if (!route.GoTo(goal)) ++failures;
  }
}

// About how far an agent walks in its frames (slower at the start, in turns
// and near furniture than the mean speed).
double ExpectedWalkLength(const TrajectoryOptions& o) { return 0.7 * o.num_frames * o.speed / o.fps; }

// The stretch of an earlier agent's walk that an agent follows.
struct Stretch {
  int partner = -1;
  double s0 = 0, s1 = 0;  // arc lengths on the partner's path
  double travel = 0;      // planned walk from the agent's start to it (m)
};

// Frames of `w` whose arc length lies in [s0, s1]: [first, last) indices.
std::pair<std::size_t, std::size_t> FramesIn(const Walk& w, double s0, double s1) {
  const auto b = std::lower_bound(w.frames.begin(), w.frames.end(), s0);
  const auto e = std::upper_bound(w.frames.begin(), w.frames.end(), s1);
  return {static_cast<std::size_t>(b - w.frames.begin()), static_cast<std::size_t>(e - w.frames.begin())};
}

// Picks the stretch (about `length` metres) of an earlier walk for an agent
// whose home is at `home`: near it (the planned way), and bringing the
// partner's followed frames towards `target_frames` (weighted by `weight`
// of the partner): a partner at its target is best followed where others
// already follow it. Partner -1 if no stretch is reachable; `travel` is the
// planned way from `home`.
Stretch PickStretch(const Planner& planner, const std::vector<Walk>& walks, const Vector2d& home,
                    double length, double target_frames, double frame_length,
                    const std::vector<double>& weight, Rng& rng) {
  struct Candidate {
    double score;
    Stretch stretch;
  };
  std::vector<Candidate> candidates;
  for (std::size_t p = 0; p < walks.size(); ++p) {
    const Walk& w = walks[p];
    if (w.frames.empty()) continue;
    const double walked = w.frames.back();
    const double len = std::min(length, walked);
    std::vector<int> prefix(w.claimed.size() + 1, 0);
    for (std::size_t f = 0; f < w.claimed.size(); ++f) prefix[f + 1] = prefix[f] + w.claimed[f];
    const double claimed = prefix.back();
    for (double s0 = 0; s0 + len <= walked + 1e-9; s0 += 0.25) {
      const Vector2d p0 = PointAt(w.path, w.s, s0), p1 = PointAt(w.path, w.s, s0 + len);
      if (!planner.CanPlanAt(p0) || !planner.CanPlanAt(p1)) continue;
      const auto [b, e] = FramesIn(w, s0, s0 + len);
      const double added = static_cast<double>(e - b) - (prefix[e] - prefix[b]);
      const double towards = std::abs(claimed + added - target_frames) - std::abs(claimed - target_frames);
      Candidate c;
      c.stretch.partner = static_cast<int>(p);
      c.stretch.s0 = s0;
      c.stretch.s1 = s0 + len;
      c.score = 2.0 * weight[p] * towards * frame_length + rng.Uniform(0.0, 0.3);
      c.stretch.travel = (p0 - home).norm();
      candidates.push_back(c);
    }
  }
  auto order = [](const Candidate& x, const Candidate& y) {
    return x.score + x.stretch.travel < y.score + y.stretch.travel;
  };
  std::sort(candidates.begin(), candidates.end(), order);
  Stretch best;
  double best_cost = 1e300;
  const RouteBuilder probe{planner, {home}, 0.0};
  for (std::size_t k = 0; k < std::min<std::size_t>(8, candidates.size()); ++k) {
    const Candidate& c = candidates[k];
    const Walk& w = walks[c.stretch.partner];
    const double leg = probe.LegLength(PointAt(w.path, w.s, c.stretch.s0));
    if (leg < 0 || c.score + leg >= best_cost) continue;
    best_cost = c.score + leg;
    best = c.stretch;
    best.travel = leg;
  }
  return best;
}

struct MeetingWalk {
  AgentTrajectory trajectory;
  Walk walk;
};
// The walk of one agent: from `start`, first (if follow.partner >= 0) to the
// partner's stretch (wandering at home first when `at_home` and there is time)
// and along it, then wandering through its home rooms (and back towards the
// start).
MeetingWalk MakeMeetingWalk(const Scene& scene, const Planner& planner, const TrajectoryOptions& options,
                            const std::vector<int>& home, const Vector2d& start, bool at_home,
                            const Stretch& follow, const std::vector<Walk>& walks, Rng& arng) {
  const double frame_length = options.speed / options.fps;
  const double target_length = options.num_frames * frame_length * 1.15 + 1.0;
  // Separate streams for the parts, so that a longer or shorter stretch
  // changes the rest of the walk little.
  Rng pre_rng = arng.Fork(1), post_rng = arng.Fork(3),
      extend_rng = arng.Fork(4), motion_rng = arng.Fork(5);
  int current_room = home[0];
  const Vector2d* back_to = options.return_to_start ? &start : nullptr;
  std::vector<Vector2d> fixed;  // the dense path up to the current planned part
  double fixed_length = 0;
  auto append = [](std::vector<Vector2d>* path, const std::vector<Vector2d>& part) {
    for (const Vector2d& p : part)
      if (path->empty() || (p - path->back()).norm() > 1e-9) path->push_back(p);
  };
  RouteBuilder cur{planner, {start}, 0.0};
  double w0 = 1e300, w1 = -1e300;  // the stretch on this agent's path (arc lengths)
  if (follow.partner >= 0) {
    const Walk& w = walks[follow.partner];
    const double spare = ExpectedWalkLength(options) - follow.travel - (follow.s1 - follow.s0);
    const double before = spare > 2.0 && at_home ? (spare - 1.0) * pre_rng.Uniform(0.0, 0.5) : 0.0;
    const Vector2d p0 = PointAt(w.path, w.s, follow.s0);
    if (before > 0) Wander(cur, scene, home, pre_rng, before, nullptr, &current_room);
    if (!cur.GoTo(p0)) {
      cur.polyline = {start};
      cur.length = 0;
      cur.GoTo(p0);  // reachable: PickStretch planned it
    }
    cur.polyline.back() = p0;
    append(&fixed, planner.Smooth(cur.polyline));
    fixed_length = ArcLengths(fixed).back();
    w0 = fixed_length;
    std::vector<Vector2d> stretch{p0};
    for (std::size_t i = 0; i < w.path.size(); ++i)
      if (w.s[i] > follow.s0 && w.s[i] < follow.s1) stretch.push_back(w.path[i]);
    stretch.push_back(PointAt(w.path, w.s, follow.s1));
    append(&fixed, stretch);
    fixed_length = ArcLengths(fixed).back();
    w1 = fixed_length;
    cur.polyline = {stretch.back()};
    cur.length = 0;
  }
  Wander(cur, scene, home, post_rng, target_length - fixed_length, back_to, &current_room);

  std::vector<Vector2d> path;
  std::vector<double> frames;
  const double phase = motion_rng.Uniform(0, 2 * M_PI), period = motion_rng.Uniform(6, 10);
  for (int extend = 0; extend < 50; ++extend) {
    path = fixed;
    append(&path, planner.Smooth(cur.polyline));
    if (path.size() >= 2) {
      frames = TimeParameterize(path, options, phase, period, options.num_frames);
      if (static_cast<int>(frames.size()) >= options.num_frames) break;
    }
    Vector2d goal;
    for (int k = 0; k < 20; ++k) {
      const int r = home[extend_rng.UniformInt(0, static_cast<int>(home.size()) - 1)];
      if (planner.RandomPoint(scene.regions[r], extend_rng, &goal) &&
          (goal - cur.polyline.back()).norm() > 1.2 && cur.GoTo(goal))
        break;
    }
  }
  MAGIST3R_REQUIRE(static_cast<int>(frames.size()) >= options.num_frames, "scene: an agent starting in ",
                   scene.regions[home[0]].name, " could not make a walk of ", options.num_frames,
                   " frames");
  frames.resize(options.num_frames);
  const std::vector<double> s = ArcLengths(path);

  MeetingWalk out;
  AgentTrajectory& traj = out.trajectory;
  traj.home_rooms = home;
  const double deg = M_PI / 180.0;
  Rng& m = motion_rng;
  const double t1 = m.Uniform(5, 8), t2 = m.Uniform(2.5, 4), t3 = m.Uniform(4, 7), t4 = m.Uniform(3, 6);
  const double p1 = m.Uniform(0, 2 * M_PI), p2 = m.Uniform(0, 2 * M_PI), p3 = m.Uniform(0, 2 * M_PI),
               p4 = m.Uniform(0, 2 * M_PI);
  const double max_step = options.max_yaw_rate_deg * deg / options.fps;
  double yaw = 0;
  traj.world_from_cam.reserve(options.num_frames);
  out.walk.yaw.reserve(options.num_frames);
  for (int f = 0; f < options.num_frames; ++f) {
    const double t = f / options.fps;
    const Vector2d p = PointAt(path, s, frames[f]);
    const double look = options.look_around_deg * deg *
                        (0.65 * std::sin(2 * M_PI * t / t1 + p1) + 0.35 * std::sin(2 * M_PI * t / t2 + p2));
    double target;
    if (frames[f] >= w0 && frames[f] <= w1) {
      // Look where the partner looked there, plus a little of one's own looking around.
      target = YawAt(walks[follow.partner], follow.s0 + (frames[f] - w0)) + 0.3 * look;
      if (traj.follow_from_frame < 0) traj.follow_from_frame = f;
      traj.follow_to_frame = f;
    } else {
      Vector2d ahead = PointAt(path, s, frames[f] + 0.6) - p;
      if (ahead.norm() < 1e-3) ahead = p - PointAt(path, s, frames[f] - 0.6);
      target = std::atan2(ahead.y(), ahead.x()) + look;
    }
    if (f == 0) {
      yaw = target;
    } else {
      const double d = WrapAngle(target - yaw);
      yaw += std::clamp(0.2 * d, -max_step, max_step);
    }
    const double pitch =
        (options.pitch_deg + options.pitch_variation_deg * std::sin(2 * M_PI * t / t3 + p3)) * deg;
    const double roll = options.roll_deg * deg * std::sin(2 * M_PI * t / t4 + p4);
    const double speed_now = f > 0 ? (frames[f] - frames[f - 1]) * options.fps : 0.0;
    const double z = options.camera_height +
                     options.bob_amplitude * std::min(1.0, speed_now / options.speed) *
                         std::sin(2 * M_PI * options.step_frequency * t);
    traj.world_from_cam.push_back(CameraPose(Vector3d(p.x(), p.y(), z), yaw, pitch, roll));
    out.walk.yaw.push_back(yaw);
  }
  if (traj.follow_from_frame >= 0) {
    traj.follows_agent = follow.partner;
    traj.shared_from_frame = traj.follow_from_frame;
  }
  out.walk.path = std::move(path);
  out.walk.s = s;
  out.walk.frames = std::move(frames);
  return out;
}

// Where an agent starts: at `home` if its way to the stretch and the stretch
// fit in its walk, else on that way, as near to home as they allow. Updates
// follow->travel.
Vector2d MeetingStart(const Planner& planner, const std::vector<Walk>& walks, const Vector2d& home,
                      double budget, Stretch* follow) {
  const Walk& w = walks[follow->partner];
  const double allowed = std::max(1.0, budget - (follow->s1 - follow->s0));
  if (follow->travel <= allowed) return home;
  const std::vector<Vector2d> way = planner.Plan(home, PointAt(w.path, w.s, follow->s0));
  if (way.size() < 2) return home;
  const std::vector<double> s = ArcLengths(way);
  for (double at = std::max(0.0, s.back() - allowed); at < s.back(); at += 0.05) {
    const Vector2d p = PointAt(way, s, at);
    if (!planner.CanPlanAt(p)) continue;
    follow->travel = s.back() - at;
    return p;
  }
  return home;
}

// One attempt: the walks of every agent, in order; agent a follows about
// share[a] of a walk.
std::vector<AgentTrajectory> MeetingWalksOnce(const Scene& scene, const Planner& planner,
                                              const TrajectoryOptions& options, const Homes& homes,
                                              const std::vector<double>& share,
                                              const std::vector<double>& weight, std::uint64_t stream) {
  const int n = options.num_agents;
  const double walk_length = ExpectedWalkLength(options);
  const double frame_length = options.speed / options.fps;
  Rng rng(HashCombine(HashCombine(options.seed, 0x3ee7), stream));
  std::vector<AgentTrajectory> out;
  std::vector<Walk> walks;
  std::vector<Vector2d> homes_at;
  for (int a = 0; a < n; ++a) {
    Rng arng = rng.Fork(100 + a);
    Rng start_rng = arng.Fork(1), pick_rng = arng.Fork(2), walk_rng = arng.Fork(3);
    const std::vector<int>& home = homes.home[a];
    // Home: a place in the first home room, far from the other agents'
    // homes, from which the agent can walk somewhere.
    Vector2d at_home = Vector2d::Zero();
    bool have_home = false;
    for (int attempt = 0; attempt < 20 && !have_home; ++attempt) {
      double best = -1;
      for (int k = 0; k < 12; ++k) {
        Vector2d p;
        if (!planner.RandomPoint(scene.regions[home[0]], start_rng, &p)) continue;
        double d = 1e9;
        for (const Vector2d& q : homes_at) d = std::min(d, (p - q).norm());
        if (d > best) {
          best = d;
          at_home = p;
        }
      }
      MAGIST3R_REQUIRE(best >= 0, "scene: no free floor to start agent ", a, " in ",
                       scene.regions[home[0]].name);
      Vector2d goal;
      const RouteBuilder probe{planner, {at_home}, 0.0};
      for (int k = 0; k < 10 && !have_home; ++k)
        have_home = planner.RandomPoint(scene.regions[home[0]], start_rng, &goal) && probe.LegLength(goal) > 0;
    }
    MAGIST3R_REQUIRE(have_home, "scene: agent ", a, " cannot walk anywhere from its start in ",
                     scene.regions[home[0]].name);
    homes_at.push_back(at_home);
    Stretch follow;
    if (a > 0)
      follow = PickStretch(planner, walks, at_home, std::max(0.6, share[a] * walk_length),
                           options.view_overlap * options.num_frames, frame_length, weight, pick_rng);
    // Walk; if the stretch was not reached within the frames, start nearer to it.
    // A start on the way that leads nowhere else (between furniture) falls
    // back to the home without the stretch.
    MeetingWalk m;
    bool walked = false;
    for (double budget = 0.8 * walk_length; follow.partner >= 0; budget *= 0.6) {
      Stretch f = follow;
      const Vector2d start = MeetingStart(planner, walks, at_home, budget, &f);
      Rng r = walk_rng;
      try {
        m = MakeMeetingWalk(scene, planner, options, home, start, start == at_home, f, walks, r);
        walked = true;
      } catch (const Error&) {
        walked = false;
      }
      if ((walked && m.trajectory.follows_agent >= 0) || budget < 1.0) break;
    }
    if (!walked) m = MakeMeetingWalk(scene, planner, options, home, at_home, true, Stretch{}, walks, walk_rng);
    m.walk.claimed.assign(options.num_frames, 0);
    const AgentTrajectory& t = m.trajectory;
    if (t.follows_agent >= 0) {
      for (int f = t.follow_from_frame; f <= t.follow_to_frame; ++f) m.walk.claimed[f] = 1;
      // The partner's frames on the part of the stretch this agent walked.
      Walk& w = walks[t.follows_agent];
      const double walked = m.walk.frames[t.follow_to_frame] - m.walk.frames[t.follow_from_frame];
      const auto [b, e] = FramesIn(w, follow.s0, follow.s0 + walked);
      for (std::size_t f = b; f < e; ++f) w.claimed[f] = 1;
    }
    walks.push_back(std::move(m.walk));
    out.push_back(std::move(m.trajectory));
  }
  return out;
}

std::vector<std::vector<Rigid3d>> Poses(const std::vector<AgentTrajectory>& trajs) {
  std::vector<std::vector<Rigid3d>> poses;
  for (const AgentTrajectory& t : trajs) poses.push_back(t.world_from_cam);
  return poses;
}

std::vector<AgentTrajectory> GenerateMeetingWalks(const Renderer& renderer, const TrajectoryOptions& options,
                                                  const PinholeCamera& camera, CovisibilityReport* report) {
  const Scene& scene = renderer.scene();
  const int n = options.num_agents;
  Rng rng(HashCombine(options.seed, 0x7a11));
  const Homes homes = AssignHomes(scene, options, rng);
  const Planner planner(scene, options.clearance);
  const double target = options.view_overlap, tol = options.view_overlap_tolerance;
  // The share of its walk each agent follows, and how much later agents
  // care about each agent's followed share.
  // Frames near a stretch are co-visible too: start with a shorter one.
  std::vector<double> share(n, 0.6 * target), weight(n, 1.0);
  std::vector<AgentTrajectory> best;
  CovisibilityReport best_report;
  bool best_connected = false;
  double best_error = 1e300;
  std::uint64_t stream = 0;
  std::string last_error;
  for (int attempt = 0; attempt < options.max_attempts; ++attempt) {
    std::vector<AgentTrajectory> trajs;
    try {
      trajs = MeetingWalksOnce(scene, planner, options, homes, share, weight, stream);
    } catch (const Error& e) {  // a walk that got stuck: draw anew
      MAGIST3R_LOG(INFO) << "view overlap attempt " << attempt + 1 << ": " << e.what();
      last_error = e.what();
      ++stream;
      continue;
    }
    CovisibilityReport r = ComputeCovisibility(renderer, camera, Poses(trajs), options.covisibility);
    double error = 0;
    for (int a = 0; a < n; ++a) error = std::max(error, std::abs(r.share[a] - target));
    MAGIST3R_LOG(INFO) << "view overlap attempt " << attempt + 1 << ": largest deviation from "
                       << target << " is " << error << (r.connected ? "" : ", graph not connected");
    for (int a = 0; a < n; ++a)
      MAGIST3R_LOG(DEBUG) << "  agent " << a << ": share " << r.share[a] << ", follows agent "
                          << trajs[a].follows_agent << " in frames " << trajs[a].follow_from_frame << "-"
                          << trajs[a].follow_to_frame << " (asked " << share[a] << "), weight " << weight[a];
    const bool better = (r.connected && !best_connected) ||
                        (r.connected == best_connected && error < best_error);
    if (better) {
      best = trajs;
      best_report = r;
      best_connected = r.connected;
      best_error = error;
    }
    if (r.connected && error <= tol) break;
    // Lengthen or shorten the followed stretches by the ratio of target to
    // achieved share; make later agents mind the shares of agents off target.
    // An attempt no better than the best so far also draws the walks anew.
    for (int a = 0; a < n; ++a) {
      if (std::abs(r.share[a] - target) <= tol) continue;
      if (a > 0)
        share[a] = std::clamp(share[a] * std::pow(std::clamp(target / std::max(r.share[a], 0.05), 0.4, 2.5), 0.7),
                              0.02, 0.9);
      weight[a] *= 2;
    }
    if (!better) ++stream;  // no better than before: draw anew too
  }
  MAGIST3R_REQUIRE(!best.empty(), last_error);
  if (!best_connected && !options.allow_disconnected) {
    std::string parts;
    for (int a = 0; a < n; ++a)
      parts += StrCat(a == 0 ? "" : ", ", "agent_", a, ": component ", best_report.component[a]);
    ThrowError("view_overlap: the agents' co-visibility graph is not connected after ",
               options.max_attempts, " attempts (", parts,
               "); raise the view overlap or the frames, or allow it (--allow-disconnected)");
  }
  if (report != nullptr) *report = best_report;
  return best;
}
}  // namespace

std::vector<AgentTrajectory> GenerateTrajectories(const Scene& scene, const TrajectoryOptions& options) {
  options.Check();
  if (options.view_overlap <= 0) return GenerateTourWalks(scene, options);
  const Renderer renderer(scene);
  return GenerateMeetingWalks(renderer, options, PinholeCamera::FromFov(640, 360, M_PI / 2), nullptr);
}

std::vector<AgentTrajectory> GenerateTrajectories(const Renderer& renderer, const TrajectoryOptions& options,
                                                  const PinholeCamera& camera, CovisibilityReport* report) {
  options.Check();
  if (options.view_overlap <= 0) return GenerateTourWalks(renderer.scene(), options);
  camera.Check("camera");
  return GenerateMeetingWalks(renderer, options, camera, report);
}
}  // namespace magist3r::synthetic
