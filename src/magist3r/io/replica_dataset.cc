// ReplicaMultiagent / AriaMultiagent reader (see dataset_formats.h).
#include <algorithm>
#include <cctype>
#include <filesystem>

#include "magist3r/io/camera_json.h"
#include "magist3r/io/dataset_formats.h"
#include "magist3r/io/file_sequence.h"
#include "magist3r/io/file_utils.h"
#include "magist3r/io/image_io.h"
#include "magist3r/io/trajectory.h"
#include "magist3r/util/check.h"
#include "magist3r/util/logging.h"
#include "magist3r/util/strings.h"

namespace fs = std::filesystem;

namespace magist3r {
namespace {

constexpr double kReplicaDepthScale = 6553.5;

PinholeCamera ReplicaCamera() { return PinholeCamera(600, 600, 599.5, 339.5, 1200, 680); }
PinholeCamera AriaCamera() { return PinholeCamera(280, 280, 255.5, 255.5, 512, 512); }

struct Numbered {
  long long index;
  std::string path;
};

std::vector<Rigid3d> ReadReplicaPoses(const std::string& path) {
  std::vector<Rigid3d> poses;
  for (const TextLine& line : ReadDataLines(path)) {
    const std::string where = StrCat(path, ":", line.number);
    const std::vector<std::string> f = SplitWhitespace(line.text);
    MAGIST3R_REQUIRE(f.size() == 16, where,
                     ": expected 16 numbers (a row-major 4x4 camera-to-world matrix), got ",
                     f.size());
    Eigen::Matrix4d m;
    for (int i = 0; i < 16; ++i) m(i / 4, i % 4) = ParseDouble(f[i], where);
    poses.push_back(WorldFromCamMatrix(m, where));
  }
  return poses;
}

std::vector<double> ReadTimestamps(const std::string& path) {
  std::vector<double> t;
  for (const TextLine& line : ReadDataLines(path)) {
    const std::vector<std::string> f = SplitWhitespace(line.text);
    t.push_back(ParseDouble(f[0], StrCat(path, ":", line.number)));
  }
  return t;
}

std::unique_ptr<AgentSequence> OpenAgent(const fs::path& agent_dir, const fs::path& scene_dir,
                                         std::string* format, const DatasetOptions& options) {
  const fs::path results = agent_dir / "results";
  RequireDirectory(results, "results folder");
  std::vector<Numbered> rgb, depth;
  for (const fs::path& f : ListFiles(results)) {
    const long long fi = HasImageExtension(f.string()) ? NumberedName(f, "frame") : -1;
    if (fi >= 0) rgb.push_back({fi, f.string()});
    const long long di = LowerExtension(f) == ".png" ? NumberedName(f, "depth") : -1;
    if (di >= 0) depth.push_back({di, f.string()});
  }
  auto by_index = [](const Numbered& a, const Numbered& b) { return a.index < b.index; };
  std::sort(rgb.begin(), rgb.end(), by_index);
  std::sort(depth.begin(), depth.end(), by_index);
  MAGIST3R_REQUIRE(!rgb.empty(), results.string(), ": no RGB frames (frame%06d.jpg) in it");
  if (depth.empty()) {
    MAGIST3R_LOG(WARNING) << results.string() << ": no depth%06d.png files, agent has no depth";
  } else {
    MAGIST3R_REQUIRE(depth.size() == rgb.size(), results.string(), ": ", rgb.size(),
                     " RGB frames (frame*.jpg) but ", depth.size(),
                     " depth maps (depth*.png); the counts must agree");
    for (std::size_t i = 0; i < rgb.size(); ++i)
      MAGIST3R_REQUIRE(rgb[i].index == depth[i].index, results.string(), ": RGB frame ",
                       rgb[i].path, " has no depth map with the same number (next depth is ",
                       depth[i].path, ")");
  }

  std::vector<Rigid3d> poses;
  const fs::path traj = agent_dir / "traj.txt";
  std::error_code ec;
  if (fs::exists(traj, ec)) {
    poses = ReadReplicaPoses(traj.string());
    MAGIST3R_REQUIRE(poses.size() > static_cast<std::size_t>(rgb.back().index), traj.string(),
                     ": has ", poses.size(), " poses but ", results.string(), " has ", rgb.size(),
                     " frames numbered up to ", rgb.back().index,
                     "; need a pose per frame number (line k+1 is frame k)");
  } else {
    MAGIST3R_LOG(WARNING) << traj.string() << " not found: agent has no ground truth";
  }

  std::vector<double> times;
  const fs::path times_path = agent_dir / "timestamps.txt";
  if (fs::exists(times_path, ec)) {
    times = ReadTimestamps(times_path.string());
    MAGIST3R_REQUIRE(times.size() > static_cast<std::size_t>(rgb.back().index), times_path.string(),
                     ": has ", times.size(), " timestamps but ", results.string(), " has ",
                     rgb.size(), " frames numbered up to ", rgb.back().index,
                     "; need a timestamp per frame number (line k+1 is frame k)");
  }
  // Poses and timestamps belong to frame numbers, not list positions: a gap
  // in the numbering must not shift every later frame onto another's pose.
  const long long span = rgb.back().index - rgb.front().index + 1;
  if (span != static_cast<long long>(rgb.size())) {
    long long first_gap = rgb.front().index;
    for (std::size_t i = 0; i < rgb.size() && rgb[i].index == rgb.front().index + static_cast<long long>(i); ++i)
      first_gap = rgb[i].index + 1;
    MAGIST3R_LOG(WARNING) << results.string() << ": " << span - static_cast<long long>(rgb.size())
                          << " of the frame numbers " << rgb.front().index << ".." << rgb.back().index
                          << " have no image (first missing: frame " << first_gap << "); "
                          << rgb.size() << " frames are read, each with the pose and timestamp of "
                          << "its own number";
  }

  // Camera: camera.json (agent folder, then scene folder), else by format.
  std::optional<CameraFile> cam_file;
  for (const fs::path& dir : {agent_dir, scene_dir}) {
    if (fs::exists(dir / "camera.json", ec)) {
      cam_file = ReadCameraJson((dir / "camera.json").string());
      break;
    }
  }
  int w = 0, h = 0;
  ReadImageSize(rgb[0].path, &w, &h);
  if (*format == "auto") *format = (w == 512 && h == 512) ? "aria" : "replica";
  PinholeCamera camera = *format == "aria" ? AriaCamera() : ReplicaCamera();
  double depth_scale = kReplicaDepthScale;
  if (cam_file) {
    camera = cam_file->camera;
    if (cam_file->depth_scale) depth_scale = *cam_file->depth_scale;
  }
  MAGIST3R_REQUIRE(w == camera.width && h == camera.height, rgb[0].path, ": image is ", w, "x",
                   h, " but the ", cam_file ? "camera.json" : *format + " default",
                   " camera is ", camera.width, "x", camera.height,
                   (cam_file ? "" : "; put a camera.json in the scene folder"));

  std::vector<FileFrame> frames;
  for (std::size_t i = 0; i < rgb.size(); i += options.stride) {
    FileFrame f;
    const std::size_t number = static_cast<std::size_t>(rgb[i].index);
    f.timestamp = times.empty() ? static_cast<double>(number) / options.fps : times[number];
    f.rgb_path = rgb[i].path;
    if (!depth.empty()) f.depth_path = depth[i].path;
    if (!poses.empty()) f.world_from_cam = poses[number];
    frames.push_back(std::move(f));
  }
  return std::make_unique<FileSequence>(agent_dir.filename().string(), camera, depth_scale,
                                        std::move(frames));
}

}  // namespace

std::unique_ptr<Dataset> OpenReplicaDataset(const std::string& scene, const std::string& format,
                                            const DatasetOptions& options) {
  options.Check();
  MAGIST3R_REQUIRE(format == "replica" || format == "aria" || format == "auto",
                   "OpenReplicaDataset: format must be replica, aria or auto, got '", format, "'");
  RequireDirectory(scene, "scene folder");
  fs::path scene_dir = fs::path(scene);
  if (scene_dir.filename().empty()) scene_dir = scene_dir.parent_path();  // trailing '/'
  std::error_code ec;
  std::vector<fs::path> agent_dirs;
  fs::path camera_dir = scene_dir;
  if (fs::is_directory(scene_dir / "results", ec)) {
    agent_dirs.push_back(scene_dir);  // a single agent folder
    camera_dir = scene_dir.parent_path();
  }
  auto dataset = std::make_unique<Dataset>();
  dataset->root = scene;
  // An agent that cannot be read fails the whole dataset (naming it), or with
  // skip_bad_agents is left out with a warning; never silently.
  auto bad_agent = [&](const fs::path& dir, const std::string& why) {
    const std::string msg = StrCat("agent folder ", dir.string(), ": ", why);
    MAGIST3R_REQUIRE(options.skip_bad_agents, msg,
                     " (fix or remove it, or pass --skip-bad-agents to reconstruct the others)");
    MAGIST3R_LOG(WARNING) << msg << "; skipped (--skip-bad-agents)";
    dataset->skipped_agents.push_back(msg);
  };
  if (agent_dirs.empty()) {
    for (const fs::path& sub : ListSubdirectories(scene_dir)) {
      std::error_code sec;
      const fs::file_status st = fs::status(sub / "results", sec);
      if (fs::is_directory(st)) {
        agent_dirs.push_back(sub);
      } else if (fs::exists(st)) {
        bad_agent(sub, "results is not a folder");
      } else if (sec && sec != std::errc::no_such_file_or_directory) {
        bad_agent(sub, StrCat("cannot look into it (", sec.message(), ")"));
      }
    }
  }
  MAGIST3R_REQUIRE(!agent_dirs.empty() || !dataset->skipped_agents.empty(), scene,
                   ": no agent folders (subfolders containing results/) in the scene");
  std::string resolved = format;
  for (const fs::path& dir : agent_dirs) {
    try {
      dataset->agents.push_back(OpenAgent(dir, camera_dir, &resolved, options));
    } catch (const Error& e) {
      bad_agent(dir, e.what());
    }
  }
  MAGIST3R_REQUIRE(!dataset->agents.empty(), scene, ": every agent folder is bad (",
                   Join(dataset->skipped_agents, "; "), ")");
  dataset->format = resolved;
  return dataset;
}

}  // namespace magist3r
