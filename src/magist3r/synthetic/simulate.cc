#include "magist3r/synthetic/simulate.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <unordered_map>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "magist3r/geometry/point_cloud.h"
#include "magist3r/io/camera_json.h"
#include "magist3r/io/file_utils.h"
#include "magist3r/io/image_io.h"
#include "magist3r/io/ply.h"
#include "magist3r/synthetic/random.h"
#include "magist3r/util/check.h"
#include "magist3r/util/logging.h"
#include "magist3r/util/progress.h"
#include "magist3r/util/timer.h"

namespace magist3r::synthetic {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr double kDepthScale = 6553.5;

void SimulateOptions::Check() const {
  scene.Check();
  trajectory.Check();
  render.Check();
  noise.Check();
  MAGIST3R_REQUIRE(width >= 16 && width <= 8192 && height >= 16 && height <= 8192,
                   "width/height: expected 16 to 8192 pixels, got ", width, "x", height);
  MAGIST3R_REQUIRE(focal > 0 || (hfov_deg >= 20 && hfov_deg <= 150),
                   "hfov: expected 20 to 150 degrees, got ", hfov_deg);
  MAGIST3R_REQUIRE(focal >= 0, "focal: must be positive (or 0 to use --hfov), got ", focal);
  MAGIST3R_REQUIRE(exposure_variation >= 0 && exposure_variation <= 1,
                   "exposure_variation: expected 0 to 1, got ", exposure_variation);
  MAGIST3R_REQUIRE(gt_frame_stride >= 1, "gt_frame_stride: must be >= 1, got ", gt_frame_stride);
  MAGIST3R_REQUIRE(gt_voxel >= 0.005 && gt_voxel <= 0.5, "gt_voxel: expected 0.005 to 0.5 m, got ",
                   gt_voxel);
  MAGIST3R_REQUIRE(overlap_voxel >= 0.01 && overlap_voxel <= 1,
                   "overlap_voxel: expected 0.01 to 1 m, got ", overlap_voxel);
  MAGIST3R_REQUIRE(jpeg_quality >= 1 && jpeg_quality <= 100,
                   "jpeg_quality: expected 1 to 100, got ", jpeg_quality);
}

PinholeCamera SimulateOptions::Camera() const {
  if (focal > 0)
    return PinholeCamera(focal, focal, 0.5 * (width - 1), 0.5 * (height - 1), width, height);
  return PinholeCamera::FromFov(width, height, hfov_deg * M_PI / 180.0);
}

std::vector<std::string> PresetNames() { return {"replica-like", "aria-like"}; }

void ApplyPreset(const std::string& name, SimulateOptions* o) {
  if (name == "replica-like") {
    // ReplicaMultiagent: 2 agents, 1200x680, f = 600, smooth (robot-like)
    // trajectories, a single room unless more rooms are asked for.
    o->trajectory.num_agents = 2;
    o->width = 1200;
    o->height = 680;
    o->focal = 600;
    o->scene.num_rooms = 1;
    o->trajectory.bob_amplitude = 0.0;
    o->trajectory.look_around_deg = 25;
    o->trajectory.roll_deg = 0.0;
    o->exposure_variation = 0.0;
    // The two agents walk through the same room(s) and see the same places;
    // assumed: about 40 % of each agent's frames co-visible with the other's
    // (ReplicaMultiagent publishes no such figure; its agents share the room).
    o->trajectory.view_overlap = 0.4;
  } else if (name == "aria-like") {
    // AriaMultiagent: 3 agents, 512x512 rectified, f = 280, head-worn
    // cameras (bobbing, looking around, auto exposure) in an apartment.
    o->trajectory.num_agents = 3;
    o->width = 512;
    o->height = 512;
    o->focal = 280;
    o->scene.num_rooms = 3;
    o->trajectory.bob_amplitude = 0.025;
    o->trajectory.look_around_deg = 40;
    o->trajectory.roll_deg = 3.0;
    o->trajectory.pitch_variation_deg = 8.0;
    o->exposure_variation = 0.15;
    // The three agents live in one apartment and pass through each other's
    // rooms; assumed: about a third of each agent's frames co-visible with
    // another agent's (AriaMultiagent publishes no such figure).
    o->trajectory.view_overlap = 0.35;
  } else {
    ThrowError("preset: unknown preset '", name, "' (known: replica-like, aria-like)");
  }
  o->preset = name;
}

json ParametersToJson(const SimulateOptions& o) {
  json p;
  p["preset"] = o.preset;
  const SceneOptions& s = o.scene;
  p["scene"] = {{"type", s.type},
                {"rooms", s.num_rooms},
                {"look_alike", s.look_alike},
                {"corridors", s.corridors},
                {"room_height", s.room_height},
                {"furniture_per_room", s.furniture_per_room},
                {"paintings_per_room", s.paintings_per_room},
                {"plain_wall_fraction", s.plain_wall_fraction},
                {"seed", s.seed}};
  const TrajectoryOptions& t = o.trajectory;
  p["trajectory"] = {{"agents", t.num_agents},
                     {"frames", t.num_frames},
                     {"fps", t.fps},
                     {"speed", t.speed},
                     {"speed_variation", t.speed_variation},
                     {"overlap", t.overlap},
                     {"camera_height", t.camera_height},
                     {"bob_amplitude", t.bob_amplitude},
                     {"step_frequency", t.step_frequency},
                     {"look_around_deg", t.look_around_deg},
                     {"pitch_deg", t.pitch_deg},
                     {"pitch_variation_deg", t.pitch_variation_deg},
                     {"roll_deg", t.roll_deg},
                     {"max_yaw_rate_deg", t.max_yaw_rate_deg},
                     {"clearance", t.clearance},
                     {"return_to_start", t.return_to_start},
                     {"view_overlap", t.view_overlap},
                     {"view_overlap_tolerance", t.view_overlap_tolerance},
                     {"max_attempts", t.max_attempts},
                     {"allow_disconnected", t.allow_disconnected},
                     {"seed", t.seed}};
  const CovisibilityOptions& c = t.covisibility;
  p["covisibility"] = {{"frame_stride", c.frame_stride},       {"grid_width", c.grid_width},
                       {"sample_step", c.sample_step},         {"min_overlap", c.min_overlap},
                       {"depth_tolerance", c.depth_tolerance}, {"max_depth", c.max_depth},
                       {"max_view_angle_deg", c.max_view_angle_deg},
                       {"max_scale_ratio", c.max_scale_ratio}};
  const RenderOptions& r = o.render;
  p["render"] = {{"supersample", r.supersample}, {"shadows", r.shadows},
                 {"ambient", r.ambient},         {"specular_exponent", r.specular_exponent},
                 {"max_depth", r.max_depth},     {"gamma", r.gamma}};
  const PinholeCamera cam = o.Camera();
  p["camera"] = {{"width", o.width}, {"height", o.height}, {"hfov_deg", o.hfov_deg},
                 {"focal", o.focal}, {"fx", cam.fx},      {"fy", cam.fy},
                 {"cx", cam.cx},     {"cy", cam.cy}};
  p["depth_noise"] = {{"enabled", o.depth_noise},
                      {"base_sigma", o.noise.base_sigma},
                      {"quadratic", o.noise.quadratic},
                      {"z0", o.noise.z0},
                      {"grazing_angle_deg", o.noise.grazing_angle_deg},
                      {"dropout", o.noise.dropout}};
  p["exposure_variation"] = o.exposure_variation;
  p["gt_frame_stride"] = o.gt_frame_stride;
  p["gt_voxel"] = o.gt_voxel;
  p["overlap_voxel"] = o.overlap_voxel;
  p["jpeg_quality"] = o.jpeg_quality;
  p["depth_scale"] = kDepthScale;
  return p;
}

bool CheckOutputFolder(const std::string& out_dir, const json& parameters) {
  std::error_code ec;
  const fs::path dir(out_dir);
  if (!fs::exists(dir, ec)) return false;
  MAGIST3R_REQUIRE(fs::is_directory(dir, ec), out_dir, ": exists and is not a folder");
  if (fs::is_empty(dir, ec)) return false;
  const fs::path scene_json = dir / "scene.json";
  MAGIST3R_REQUIRE(fs::exists(scene_json, ec), out_dir,
                   ": the folder is not empty and has no scene.json, so it is not a dataset of "
                   "`magist3r simulate`; refusing to write into it (choose a new or empty --out)");
  json old;
  try {
    std::ifstream in(scene_json);
    old = json::parse(in);
  } catch (const json::exception& e) {
    ThrowError(scene_json.string(), ": not valid JSON (", e.what(),
               "); refusing to overwrite the folder");
  }
  MAGIST3R_REQUIRE(old.is_object() && old.contains("parameters"), scene_json.string(),
                   ": has no \"parameters\"; refusing to overwrite the folder");
  // Compare as the file will store them (through text).
  const json now = json::parse(parameters.dump());
  const json patch = json::diff(old["parameters"], now);
  if (!patch.empty()) {
    const json& op = patch[0];
    const std::string path = op.value("path", std::string("?"));
    std::string before = "(absent)";
    try {
      before = old["parameters"].at(json::json_pointer(path)).dump();
    } catch (const json::exception&) {
    }
    std::string after = op.contains("value") ? op["value"].dump() : "(absent)";
    ThrowError(out_dir, ": already holds a different dataset (scene.json parameter ", path, " is ",
               before, " there but ", after, " now); nothing was written. Choose another --out "
               "or remove the folder");
  }
  return true;
}

namespace {

std::uint64_t VoxelKey(const Eigen::Vector3d& p, double inv_voxel) {
  auto q = [&](double v) {
    const auto i = static_cast<std::int64_t>(std::floor(v * inv_voxel)) + (1 << 20);
    return static_cast<std::uint64_t>(std::clamp<std::int64_t>(i, 0, (1 << 21) - 1));
  };
  return (q(p.x()) << 42) | (q(p.y()) << 21) | q(p.z());
}

struct VoxelAccumulator {
  double sum[3] = {0, 0, 0};
  double color[3] = {0, 0, 0};
  int count = 0;
};

std::string AgentName(int a) { return "agent_" + std::to_string(a); }

std::string FrameName(const char* prefix, int f, const char* ext) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%s%06d.%s", prefix, f, ext);
  return buf;
}

void WriteText(const fs::path& path, const std::string& text) {
  WriteFileBytes(path.string(), text.data(), text.size());
}

cv::Mat ToBgr(const RgbImage& rgb) {
  cv::Mat m(rgb.height, rgb.width, CV_8UC3, const_cast<std::uint8_t*>(rgb.data.data()));
  cv::Mat bgr;
  cv::cvtColor(m, bgr, cv::COLOR_RGB2BGR);
  return bgr;
}

cv::Mat DepthColor(const DepthImage& depth) {
  // Colour scale up to the 98th percentile of the valid depth.
  std::vector<float> valid;
  for (float d : depth.data)
    if (d > 0) valid.push_back(d);
  double max_depth = 1.0;
  if (!valid.empty()) {
    std::nth_element(valid.begin(), valid.begin() + valid.size() * 98 / 100, valid.end());
    max_depth = std::max(0.5f, valid[valid.size() * 98 / 100]);
  }
  cv::Mat grey(depth.height, depth.width, CV_8U);
  for (int v = 0; v < depth.height; ++v)
    for (int u = 0; u < depth.width; ++u) {
      const float d = depth.at(u, v);
      grey.at<std::uint8_t>(v, u) =
          d > 0 ? static_cast<std::uint8_t>(std::clamp(255.0 * d / max_depth, 0.0, 255.0)) : 0;
    }
  cv::Mat color;
  cv::applyColorMap(grey, color, cv::COLORMAP_TURBO);
  for (int v = 0; v < depth.height; ++v)
    for (int u = 0; u < depth.width; ++u)
      if (!(depth.at(u, v) > 0)) color.at<cv::Vec3b>(v, u) = cv::Vec3b(0, 0, 0);
  return color;
}

// Smooth per-frame exposure factor of an agent.
struct Exposure {
  double sigma, t1, t2, p1, p2;
  Exposure(double s, Rng rng)
      : sigma(s),
        t1(rng.Uniform(4, 8)),
        t2(rng.Uniform(1.5, 3)),
        p1(rng.Uniform(0, 2 * M_PI)),
        p2(rng.Uniform(0, 2 * M_PI)) {}
  double At(double t) const {
    if (sigma <= 0) return 1.0;
    const double x = 0.8 * std::sin(2 * M_PI * t / t1 + p1) + 0.6 * std::sin(2 * M_PI * t / t2 + p2);
    return std::exp(sigma * x);
  }
};

json DescribeScene(const Scene& scene, const std::vector<AgentTrajectory>& trajs) {
  json d;
  d["world_frame"] = "metres, z up, floor at z = 0";
  d["pose_convention"] =
      "traj.txt: one row-major 4x4 world_from_cam (camera-to-world) per frame, OpenCV camera "
      "axes (x right, y down, z forward)";
  d["depth"] = "16-bit PNG, z-depth along the optical axis, metres = value / 6553.5, 0 = invalid";
  d["triangles"] = scene.mesh.NumTriangles();
  d["materials"] = scene.materials.size();
  json regions = json::array();
  for (const Region& r : scene.regions) {
    regions.push_back({{"name", r.name},
                       {"kind", r.kind == Region::kRoom ? "room" : "corridor"},
                       {"min", {r.box.min().x(), r.box.min().y()}},
                       {"max", {r.box.max().x(), r.box.max().y()}},
                       {"height", r.height},
                       {"look_alike_of", r.look_alike_of >= 0 ? json(scene.regions[r.look_alike_of].name)
                                                              : json(nullptr)},
                       {"lights", r.lights.size()}});
  }
  d["regions"] = regions;
  json doors = json::array();
  for (const Door& door : scene.doors)
    doors.push_back({{"between", {scene.regions[door.region_a].name, scene.regions[door.region_b].name}},
                     {"a", {door.a.x(), door.a.y()}},
                     {"b", {door.b.x(), door.b.y()}}});
  d["doors"] = doors;
  d["obstacles"] = scene.obstacles.size();
  json agents = json::array();
  for (std::size_t a = 0; a < trajs.size(); ++a) {
    json home = json::array();
    for (int r : trajs[a].home_rooms) home.push_back(scene.regions[r].name);
    agents.push_back({{"name", AgentName(static_cast<int>(a))},
                      {"frames", trajs[a].world_from_cam.size()},
                      {"home_rooms", home},
                      {"shared_route_from_frame", trajs[a].shared_from_frame},
                      {"follows", trajs[a].follows_agent < 0
                                      ? json(nullptr)
                                      : json{{"agent", AgentName(trajs[a].follows_agent)},
                                             {"from_frame", trajs[a].follow_from_frame},
                                             {"to_frame", trajs[a].follow_to_frame}}}});
  }
  d["agents"] = agents;
  return d;
}

void WriteMap(const Renderer& renderer, const std::vector<AgentTrajectory>& trajs,
              const fs::path& path, int threads) {
  const Renderer::TopDownMap map = renderer.RenderTopDown(40.0, 0.3, threads);
  cv::Mat img = ToBgr(map.image);
  static const cv::Scalar kColors[] = {{40, 40, 230}, {230, 120, 30}, {40, 200, 40},
                                       {200, 40, 200}, {30, 200, 230}, {230, 230, 40}};
  for (std::size_t a = 0; a < trajs.size(); ++a) {
    std::vector<cv::Point> pts;
    for (const Rigid3d& pose : trajs[a].world_from_cam) {
      const Eigen::Vector2d px = map.ToPixel(pose.translation.head<2>());
      pts.emplace_back(static_cast<int>(std::lround(px.x())), static_cast<int>(std::lround(px.y())));
    }
    const cv::Scalar c = kColors[a % 6];
    cv::polylines(img, pts, false, c, 2, cv::LINE_AA);
    if (!pts.empty()) {
      cv::circle(img, pts.front(), 6, c, cv::FILLED, cv::LINE_AA);
      cv::circle(img, pts.back(), 6, c, 2, cv::LINE_AA);
    }
  }
  cv::imwrite(path.string(), img, {cv::IMWRITE_PNG_COMPRESSION, 9});
}

// Two views of one place: agent 0 on the shared route, and the closest view
// of agent 1 (or agent 0 a second later with a single agent).
void WritePreview(const Renderer& renderer, const SimulateOptions& o,
                  const std::vector<AgentTrajectory>& trajs, const fs::path& path) {
  const auto& t0 = trajs[0].world_from_cam;
  int f0 = trajs[0].shared_from_frame >= 0
               ? std::min<int>(static_cast<int>(t0.size()) - 1, trajs[0].shared_from_frame + 45)
               : static_cast<int>(t0.size()) / 2;
  int a1 = trajs.size() > 1 ? 1 : 0;
  int f1 = std::min<int>(static_cast<int>(t0.size()) - 1, f0 + 30);
  if (a1 == 1) {
    double best = 1e300;
    const auto& t1 = trajs[1].world_from_cam;
    for (int f = 0; f < static_cast<int>(t1.size()); ++f) {
      const double d = (t1[f].translation - t0[f0].translation).norm() +
                       0.8 * t1[f].rotation.angularDistance(t0[f0].rotation);
      if (d < best) {
        best = d;
        f1 = f;
      }
    }
  }
  const PinholeCamera cam = o.Camera();
  std::vector<cv::Mat> rows;
  const int tile_w = std::min(400, o.width / 2);
  const int tile_h = std::max(1, static_cast<int>(std::lround(1.0 * tile_w * o.height / o.width)));
  for (const auto& [a, f] : {std::pair<int, int>{0, f0}, std::pair<int, int>{a1, f1}}) {
    const RenderResult r = renderer.Render(cam, trajs[a].world_from_cam[f], o.render);
    cv::Mat rgb, depth, row;
    cv::resize(ToBgr(r.rgb), rgb, cv::Size(tile_w, tile_h), 0, 0, cv::INTER_AREA);
    cv::resize(DepthColor(r.depth), depth, cv::Size(tile_w, tile_h), 0, 0,
               cv::INTER_NEAREST);
    cv::hconcat(rgb, depth, row);
    rows.push_back(row);
  }
  cv::Mat out;
  cv::vconcat(rows, out);
  cv::imwrite(path.string(), out, {cv::IMWRITE_PNG_COMPRESSION, 9});
}

}  // namespace

json CovisibilityToJson(const CovisibilityReport& r, const TrajectoryOptions& t) {
  const CovisibilityOptions& c = t.covisibility;
  json j;
  j["definition"] = StrCat(
      "every ", c.frame_stride, "th frame of every agent is measured; two frames of different agents "
      "are co-visible when each sees (inside its image, in front of it, not occluded, from rays at most ",
      c.max_view_angle_deg, " degrees and a distance ratio of ", c.max_scale_ratio,
      " from the other's) at least ", c.min_overlap,
      " of the surface points the other sees, sampled on a ", c.grid_width,
      "-column depth grid from the ground truth (synthetic/covisibility.h)");
  j["frame_stride"] = c.frame_stride;
  j["min_overlap"] = c.min_overlap;
  j["target_share"] = t.view_overlap > 0 ? json(t.view_overlap) : json(nullptr);
  json names = json::array();
  for (int a = 0; a < r.num_agents; ++a) names.push_back(AgentName(a));
  j["agents"] = names;
  j["frames"] = r.frames;
  j["share"] = r.share;
  j["share_definition"] =
      "share[i]: share of agent i's measured frames with a co-visible frame of any other agent";
  j["pair_frames"] = r.pairs;
  j["pair_frames_definition"] = "pair_frames[i][j]: co-visible frame pairs of agents i and j";
  j["pair_share"] = r.pair_share;
  j["pair_share_definition"] =
      "pair_share[i][j]: share of agent i's measured frames with a co-visible frame of agent j";
  json edges = json::array();
  for (const auto& [a, b] : r.edges) edges.push_back({AgentName(a), AgentName(b)});
  json linked = json::array();
  for (int a : r.linked_to_first) linked.push_back(AgentName(a));
  j["graph"] = {{"edges", edges},
                {"connected", r.connected},
                {"component", r.component},
                {"linked_to_first", linked}};
  return j;
}

int GroundTruthPixelStride(const PinholeCamera& camera) {
  return std::max(1, static_cast<int>(camera.fx / 300.0));
}

void AddObservedVoxels(const DepthImage& depth, const PinholeCamera& cam, const Rigid3d& pose,
                       double inv_voxel, int pixel_stride, VoxelSet* keys) {
  const Eigen::Matrix3d R = pose.RotationMatrix();
  for (int v = 0; v < cam.height; v += pixel_stride) {
    for (int u = 0; u < cam.width; u += pixel_stride) {
      const float z = depth.at(u, v);
      if (!(z > 0)) continue;
      const Eigen::Vector3d p = R * cam.Unproject(Eigen::Vector2d(u, v), z) + pose.translation;
      keys->push_back(VoxelKey(p, inv_voxel));
    }
  }
  std::sort(keys->begin(), keys->end());
  keys->erase(std::unique(keys->begin(), keys->end()), keys->end());
}

VoxelSet ObservedVoxels(const Renderer& renderer, const PinholeCamera& camera,
                        const std::vector<Rigid3d>& poses, int frame_stride, double voxel,
                        const RenderOptions& options) {
  MAGIST3R_REQUIRE(frame_stride >= 1 && voxel > 0, "ObservedVoxels: bad stride or voxel");
  VoxelSet keys;
  for (std::size_t f = 0; f < poses.size(); f += frame_stride) {
    const RenderResult r = renderer.Render(camera, poses[f], options);
    AddObservedVoxels(r.depth, camera, poses[f], 1.0 / voxel, GroundTruthPixelStride(camera), &keys);
  }
  return keys;
}

OverlapReport ComputeOverlap(const std::vector<VoxelSet>& sets) {
  const std::size_t n = sets.size();
  OverlapReport rep;
  rep.fraction.assign(n, 0.0);
  rep.pairwise.assign(n, std::vector<double>(n, 0.0));
  for (std::size_t i = 0; i < n; ++i) rep.voxels.push_back(sets[i].size());
  for (std::size_t i = 0; i < n; ++i) {
    if (sets[i].empty()) continue;
    std::vector<char> seen(sets[i].size(), 0);
    for (std::size_t j = 0; j < n; ++j) {
      if (i == j) {
        rep.pairwise[i][j] = 1.0;
        continue;
      }
      std::size_t a = 0, b = 0, common = 0;
      while (a < sets[i].size() && b < sets[j].size()) {
        if (sets[i][a] < sets[j][b]) {
          ++a;
        } else if (sets[j][b] < sets[i][a]) {
          ++b;
        } else {
          ++common;
          seen[a] = 1;
          ++a;
          ++b;
        }
      }
      rep.pairwise[i][j] = static_cast<double>(common) / sets[i].size();
    }
    rep.fraction[i] =
        static_cast<double>(std::count(seen.begin(), seen.end(), 1)) / sets[i].size();
  }
  return rep;
}

SimulateSummary SimulateDataset(const SimulateOptions& o, const std::string& out_dir) {
  Timer total;
  o.Check();
  const json parameters = ParametersToJson(o);
  const bool same = CheckOutputFolder(out_dir, parameters);
  // Everything that can fail on the input runs before anything is written.
  const Scene scene = GenerateScene(o.scene);
  const PinholeCamera cam = o.Camera();
  const Renderer renderer(scene);
  CovisibilityReport covis;
  const std::vector<AgentTrajectory> trajs = GenerateTrajectories(renderer, o.trajectory, cam, &covis);
  std::vector<std::vector<Rigid3d>> poses;
  for (const AgentTrajectory& t : trajs) poses.push_back(t.world_from_cam);
  if (o.trajectory.view_overlap <= 0) covis = ComputeCovisibility(renderer, cam, poses, o.trajectory.covisibility);
  if (same) {
    MAGIST3R_LOG(INFO) << out_dir << ": same parameters as before; regenerating";
  }

  const fs::path dir(out_dir);
  fs::create_directories(dir);
  json scene_json;
  scene_json["generator"] = "magist3r simulate";
  scene_json["format_version"] = 1;
  scene_json["parameters"] = parameters;
  scene_json["description"] = DescribeScene(scene, trajs);
  WriteText(dir / "scene.json", scene_json.dump(2, ' ', false, json::error_handler_t::replace) + "\n");
  WriteCameraJson((dir / "camera.json").string(), cam, kDepthScale);

  const int num_agents = static_cast<int>(trajs.size());
  const int frames = o.trajectory.num_frames;
  ProgressBar bar("simulate", static_cast<std::size_t>(num_agents) * frames, o.progress);
  const double inv_gt = 1.0 / o.gt_voxel, inv_ov = 1.0 / o.overlap_voxel;
  const int pixel_stride = GroundTruthPixelStride(cam);
  std::unordered_map<std::uint64_t, VoxelAccumulator> gt;
  std::vector<VoxelSet> agent_voxels(num_agents);
  double render_seconds = 0, render_cpu_seconds = 0;
  Rng master(HashCombine(o.scene.seed, o.trajectory.seed));
  for (int a = 0; a < num_agents; ++a) {
    const fs::path agent_dir = dir / AgentName(a);
    const fs::path results = agent_dir / "results";
    fs::create_directories(results);
    const Exposure exposure(o.exposure_variation, master.Fork(a));
    std::string traj_text;
    for (const Rigid3d& pose : trajs[a].world_from_cam) {
      const Eigen::Matrix4d m = pose.ToMatrix4();
      char buf[64];
      for (int i = 0; i < 16; ++i) {
        std::snprintf(buf, sizeof(buf), "%.12e%c", m(i / 4, i % 4), i == 15 ? '\n' : ' ');
        traj_text += buf;
      }
    }
    WriteText(agent_dir / "traj.txt", traj_text);
    std::vector<std::uint64_t> keys;
    for (int f = 0; f < frames; ++f) {
      const Rigid3d& pose = trajs[a].world_from_cam[f];
      Timer render_timer;
      const std::clock_t cpu0 = std::clock();
      const RenderResult r = renderer.Render(cam, pose, o.render, exposure.At(f / o.trajectory.fps));
      render_seconds += render_timer.Seconds();
      render_cpu_seconds += static_cast<double>(std::clock() - cpu0) / CLOCKS_PER_SEC;
      WriteRgbImage((results / FrameName("frame", f, "jpg")).string(), r.rgb, o.jpeg_quality);
      const DepthImage depth =
          o.depth_noise
              ? ApplyDepthNoise(r.depth, r.incidence, o.noise,
                                HashCombine(HashCombine(o.scene.seed ^ o.trajectory.seed, a), f))
              : r.depth;
      WriteDepthPng((results / FrameName("depth", f, "png")).string(), depth, kDepthScale);
      if (f % o.gt_frame_stride == 0) {
        const Eigen::Matrix3d R = pose.RotationMatrix();
        for (int v = 0; v < cam.height; v += pixel_stride) {
          for (int u = 0; u < cam.width; u += pixel_stride) {
            const float z = r.depth.at(u, v);
            if (!(z > 0)) continue;
            const Eigen::Vector3d p = R * cam.Unproject(Eigen::Vector2d(u, v), z) + pose.translation;
            VoxelAccumulator& acc = gt[VoxelKey(p, inv_gt)];
            for (int k = 0; k < 3; ++k) {
              acc.sum[k] += p[k];
              acc.color[k] += r.rgb.at(u, v, k);
            }
            acc.count++;
          }
        }
        AddObservedVoxels(r.depth, cam, pose, inv_ov, pixel_stride, &keys);
      }
      bar.Tick();
    }
    agent_voxels[a] = std::move(keys);
  }
  bar.Finish();

  // Ground-truth points, sorted by voxel key.
  std::vector<std::pair<std::uint64_t, const VoxelAccumulator*>> sorted;
  sorted.reserve(gt.size());
  for (const auto& [key, acc] : gt) sorted.emplace_back(key, &acc);
  std::sort(sorted.begin(), sorted.end(),
            [](const auto& x, const auto& y) { return x.first < y.first; });
  PointCloud cloud;
  cloud.points.reserve(sorted.size());
  cloud.colors.reserve(sorted.size());
  for (const auto& [key, acc] : sorted) {
    const double n = acc->count;
    cloud.points.emplace_back(static_cast<float>(acc->sum[0] / n), static_cast<float>(acc->sum[1] / n),
                              static_cast<float>(acc->sum[2] / n));
    cloud.colors.emplace_back(static_cast<std::uint8_t>(std::lround(acc->color[0] / n)),
                              static_cast<std::uint8_t>(std::lround(acc->color[1] / n)),
                              static_cast<std::uint8_t>(std::lround(acc->color[2] / n)));
  }
  WritePly((dir / "gt_points.ply").string(), cloud);

  SimulateSummary summary;
  summary.overlap = ComputeOverlap(agent_voxels);
  json ov;
  ov["voxel_size"] = o.overlap_voxel;
  ov["frame_stride"] = o.gt_frame_stride;
  ov["definition"] =
      "fraction[i]: share of agent i's observed surface voxels that another agent also observed; "
      "pairwise[i][j]: share of agent i's voxels that agent j observed";
  json names = json::array();
  for (int a = 0; a < num_agents; ++a) names.push_back(AgentName(a));
  ov["agents"] = names;
  ov["fraction"] = summary.overlap.fraction;
  ov["pairwise"] = summary.overlap.pairwise;
  ov["voxels"] = summary.overlap.voxels;
  ov["covisibility"] = CovisibilityToJson(covis, o.trajectory);
  summary.covisibility = covis;
  // Look-alike rooms: could the walks tell them apart (covisibility.h)?
  std::vector<Eigen::Vector3d> offsets;
  json rooms = json::array();
  for (const Region& r : scene.regions)
    if (r.look_alike_of >= 0) {
      const Region& original = scene.regions[r.look_alike_of];
      const Eigen::Vector2d d = r.box.min() - original.box.min();
      offsets.emplace_back(d.x(), d.y(), 0.0);
      rooms.push_back({original.name, r.name});
    }
  if (!offsets.empty()) {
    const LookAlikeOptions lo;
    summary.look_alike =
        ComputeLookAlikeContrast(renderer, cam, poses, offsets, o.trajectory.covisibility, lo);
    json pairs = json::array();
    bool any = false;
    for (const LookAlikeContrast& c : summary.look_alike) {
      any = any || c.distinguishable;
      pairs.push_back({{"agents", {AgentName(c.agent_i), AgentName(c.agent_j)}},
                       {"shift", {c.shift.x(), c.shift.y(), c.shift.z()}},
                       {"agree", c.agree},
                       {"contradict", c.contradict},
                       {"contradiction", c.contradiction},
                       {"worst_view", c.worst_view},
                       {"distinguishable", c.distinguishable}});
    }
    ov["look_alike"] = {
        {"definition",
         "under the false hypothesis (agent j's world moved by the look-alike room's offset, the sign that makes "
         "more samples agree), the samples of each agent's co-visibility frames against the other's ground-truth "
         "depth: agree within the tolerance, contradict when in front of it (in the free space it saw); "
         "distinguishable: some frame with at least min_view_samples comparable samples has at least "
         "min_view_share of them contradicting (synthetic/covisibility.h)"},
        {"tolerance", lo.tolerance},
        {"min_view_share", lo.min_view_share},
        {"min_view_samples", lo.min_view_samples},
        {"rooms", rooms},
        {"pairs", pairs},
        {"distinguishable", any}};
  }
  WriteText(dir / "overlap.json", ov.dump(2) + "\n");

  WriteMap(renderer, trajs, dir / "map.png", o.render.num_threads);
  WritePreview(renderer, o, trajs, dir / "preview.png");

  summary.num_agents = num_agents;
  summary.frames_per_agent = frames;
  summary.gt_points = cloud.size();
  summary.render_seconds = render_seconds;
  summary.render_cpu_seconds = render_cpu_seconds;
  summary.total_seconds = total.Seconds();
  return summary;
}

}  // namespace magist3r::synthetic
