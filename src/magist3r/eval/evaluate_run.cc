#include "magist3r/eval/evaluate_run.h"

#include <algorithm>
#include <filesystem>
#include <set>

#include "magist3r/io/ply.h"
#include "magist3r/util/check.h"
#include "magist3r/util/logging.h"

namespace fs = std::filesystem;

namespace magist3r {

void EvalOptions::Check() const {
  association.Check();
  trajectory.Check();
  MAGIST3R_REQUIRE(gt_cloud_source == "auto" || gt_cloud_source == "depth" ||
                       gt_cloud_source == "ply",
                   "EvalOptions.gt_cloud_source: unknown source '", gt_cloud_source,
                   "' (expected auto, depth or ply)");
  gt_cloud.Check();
  reconstruction.Check();
  MAGIST3R_REQUIRE(std::isfinite(est_voxel_size) && est_voxel_size >= 0,
                   "EvalOptions.est_voxel_size must be >= 0, got ", est_voxel_size);
}

Trajectory GroundTruthTrajectory(const AgentSequence& agent, AssociationMode mode) {
  Trajectory t;
  for (int f = 0; f < agent.NumFrames(); ++f) {
    const std::optional<Rigid3d> pose = agent.GroundTruthWorldFromCam(f);
    if (!pose) continue;
    t.push_back({mode == AssociationMode::kFrameIndex ? static_cast<double>(f) : agent.Timestamp(f),
                 *pose});
  }
  return t;
}

std::string AgentTrajectoryPath(const std::string& run_dir, const std::string& agent) {
  return (fs::path(run_dir) / (agent + ".tum")).string();
}

std::string FindRunCloud(const std::string& run_dir) {
  std::error_code ec;
  for (const char* name : {"map.ply", "global.ply"}) {
    const fs::path p = fs::path(run_dir) / name;
    if (fs::is_regular_file(p, ec)) return p.string();
  }
  ThrowError(run_dir, ": no reconstructed cloud (expected ",
             (fs::path(run_dir) / "map.ply").string(), " or ",
             (fs::path(run_dir) / "global.ply").string(),
             "; evaluate trajectories only with --no-recon)");
}

namespace {

std::string GtPointsPath(const Dataset& gt) {
  std::error_code ec;
  const fs::path root(gt.root);
  if (!fs::is_directory(root, ec)) return "";
  const fs::path p = root / "gt_points.ply";
  return fs::is_regular_file(p, ec) ? p.string() : "";
}

}  // namespace

EvalResult EvaluateRun(const Dataset& gt, const std::string& run_dir, const EvalOptions& options) {
  options.Check();
  std::error_code ec;
  MAGIST3R_REQUIRE(fs::is_directory(run_dir, ec), "run folder not found: ", run_dir);
  EvalResult result;
  result.gt_path = gt.root;
  result.run_dir = run_dir;
  result.options = options;

  std::vector<const AgentSequence*> agents;
  std::string names;
  for (const auto& a : gt.agents) {
    names += (names.empty() ? "" : ", ") + a->name();
    if (!a->HasGroundTruth()) continue;
    if (!options.agents.empty() &&
        std::find(options.agents.begin(), options.agents.end(), a->name()) == options.agents.end())
      continue;
    agents.push_back(a.get());
  }
  for (const std::string& wanted : options.agents) {
    bool found = false;
    for (const auto& a : gt.agents) found = found || (a->name() == wanted && a->HasGroundTruth());
    MAGIST3R_REQUIRE(found, gt.root, ": no ground-truth agent '", wanted,
                     "' to evaluate (option --agents; the dataset has: ", names, ")");
  }
  MAGIST3R_REQUIRE(!agents.empty(), gt.root, ": the dataset has no ground-truth poses (agents: ",
                   names, ")");

  std::vector<AssociatedTrajectory> associated;
  std::set<std::string> expected;
  for (const AgentSequence* agent : agents) {
    const std::string path = AgentTrajectoryPath(run_dir, agent->name());
    expected.insert(fs::path(path).filename().string());
    MAGIST3R_REQUIRE(fs::is_regular_file(path, ec), path, ": missing trajectory for agent '",
                     agent->name(), "' (the ground truth has agents: ", names, ")");
    const Trajectory est = ReadTumTrajectory(path);
    const Trajectory gt_traj = GroundTruthTrajectory(*agent, options.association.mode);
    associated.push_back(
        AssociateTrajectories(agent->name(), est, gt_traj, options.association, path));
  }
  for (const auto& entry : fs::directory_iterator(run_dir, ec)) {
    const std::string name = entry.path().filename().string();
    if (entry.path().extension() == ".tum" && !expected.count(name)) {
      MAGIST3R_LOG(WARNING) << entry.path().string()
                            << ": no ground-truth agent of this name; not evaluated";
    }
  }

  result.trajectory = EvaluateTrajectories(associated, options.trajectory);
  for (std::size_t k = 0; k < associated.size(); ++k) {
    const AssociatedTrajectory& t = associated[k];
    AgentPlotData p;
    p.agent = t.agent;
    p.timestamps = t.timestamps;
    for (int i = 0; i < t.size(); ++i) {
      p.gt_positions.push_back(t.gt[i].translation);
      p.est_positions.push_back(result.trajectory.joint_gt_from_est * t.est[i].translation);
    }
    p.errors = result.trajectory.agents[k].errors_joint;
    result.plots.push_back(std::move(p));
  }

  if (!options.evaluate_reconstruction) return result;
  result.est_cloud_path = FindRunCloud(run_dir);
  const PointCloud est_cloud = ReadPly(result.est_cloud_path);
  MAGIST3R_REQUIRE(!est_cloud.empty(), result.est_cloud_path, ": the point cloud is empty");
  std::vector<Eigen::Vector3f> est_points =
      TransformPoints(result.trajectory.joint_gt_from_est, est_cloud.points);
  if (options.est_voxel_size > 0) {
    VoxelCentroids v(options.est_voxel_size);
    for (const auto& p : est_points) v.Add(p.cast<double>());
    est_points = v.Centroids();
  }

  std::vector<Eigen::Vector3f> gt_points;
  const std::string ply = GtPointsPath(gt);
  const bool subset = !options.agents.empty() && agents.size() < gt.agents.size();
  if (options.gt_cloud_source == "ply" ||
      (options.gt_cloud_source == "auto" && !ply.empty() && !subset)) {
    MAGIST3R_REQUIRE(!ply.empty(), gt.root,
                     ": --gt-cloud ply needs a gt_points.ply in the dataset folder");
    gt_points = ReadPly(ply).points;
    MAGIST3R_REQUIRE(!gt_points.empty(), ply, ": the point cloud is empty");
    result.gt_cloud_origin = ply;
  } else {
    GroundTruthCloudOptions cloud_options = options.gt_cloud;
    if (subset)
      for (const AgentSequence* a : agents) cloud_options.agents.push_back(a->name());
    gt_points = BuildGroundTruthCloud(gt, cloud_options);
    result.gt_cloud_origin =
        StrCat("depth (every ", options.gt_cloud.frame_stride, " frames, every ",
               options.gt_cloud.pixel_stride, " pixels, ", options.gt_cloud.voxel_size,
               " m voxels)");
  }
  result.reconstruction = EvaluateReconstruction(est_points, gt_points, options.reconstruction);
  return result;
}

}  // namespace magist3r
