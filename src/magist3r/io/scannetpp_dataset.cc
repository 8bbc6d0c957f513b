// ScanNet++ iPhone reader (see dataset_formats.h, "scannetpp"), the layout
// of the ScanNet++ toolkit's prepare_iphone_data (frames extracted).
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "magist3r/io/dataset_formats.h"
#include "magist3r/io/file_sequence.h"
#include "magist3r/io/file_utils.h"
#include "magist3r/io/image_io.h"
#include "magist3r/io/trajectory.h"
#include "magist3r/util/check.h"
#include "magist3r/util/logging.h"

namespace fs = std::filesystem;

namespace magist3r {
namespace {

constexpr double kScanNetPPDepthScale = 1000.0;  // millimetres
constexpr double kScanNetPPFps = 60.0;          // the iPhone video's rate

// An n x n matrix written as n rows of n numbers.
Eigen::MatrixXd MatrixOf(const nlohmann::json& j, int n, const std::string& where) {
  MAGIST3R_REQUIRE(j.is_array() && static_cast<int>(j.size()) == n, where, ": expected a ", n, "x", n, " matrix (",
                   n, " rows)");
  Eigen::MatrixXd m(n, n);
  for (int r = 0; r < n; ++r) {
    MAGIST3R_REQUIRE(j[r].is_array() && static_cast<int>(j[r].size()) == n, where, ": row ", r, " must hold ", n,
                     " numbers");
    for (int c = 0; c < n; ++c) {
      MAGIST3R_REQUIRE(j[r][c].is_number(), where, ": entry (", r, ", ", c, ") is not a number");
      m(r, c) = j[r][c].get<double>();
    }
  }
  return m;
}

}  // namespace

std::unique_ptr<Dataset> OpenScanNetPPDataset(const std::string& scene, const DatasetOptions& options) {
  options.Check();
  RequireDirectory(scene, "ScanNet++ scene folder");
  fs::path root = fs::path(scene);
  if (root.filename().empty()) root = root.parent_path();
  std::error_code ec;
  // The scene folder (holding iphone/) or the iphone folder itself.
  const fs::path dir = fs::is_directory(root / "iphone", ec) ? root / "iphone" : root;
  const std::string name = dir == root ? root.parent_path().filename().string() : root.filename().string();
  RequireDirectory(dir / "rgb", "ScanNet++ iPhone rgb folder (frames extracted from rgb.mkv)");
  const std::string json_path = (dir / "pose_intrinsic_imu.json").string();
  RequireFile(json_path, "ScanNet++ poses and intrinsics");
  nlohmann::json meta;
  {
    std::ifstream in(json_path);
    try {
      meta = nlohmann::json::parse(in);
    } catch (const std::exception& e) {
      ThrowError(json_path, ": not valid JSON (", e.what(), ")");
    }
  }
  MAGIST3R_REQUIRE(meta.is_object(), json_path, ": expected an object keyed by frame name (frame_000000, ...)");

  struct Numbered {
    long long index;
    std::string stem, path;
  };
  std::vector<Numbered> color;
  for (const fs::path& f : ListFiles(dir / "rgb")) {
    const long long i = LowerExtension(f) == ".jpg" ? NumberedName(f, "frame_") : -1;
    if (i >= 0) color.push_back({i, f.stem().string(), f.string()});
  }
  std::sort(color.begin(), color.end(), [](const Numbered& a, const Numbered& b) { return a.index < b.index; });
  MAGIST3R_REQUIRE(!color.empty(), (dir / "rgb").string(), ": no frames (frame_<6 digits>.jpg) in it");
  const bool has_depth = fs::is_directory(dir / "depth", ec);

  // The colour camera: the first frame's intrinsic at the colour size; the
  // agent's camera is the depth camera (the toolkit scales the intrinsic by
  // depth width / colour width), the colour resampled into it.
  int cw = 0, ch = 0;
  ReadImageSize(color[0].path, &cw, &ch);
  const auto first = meta.find(color[0].stem);
  MAGIST3R_REQUIRE(first != meta.end() && first->contains("intrinsic"), json_path, ": no \"intrinsic\" for ",
                   color[0].stem, ", the first frame");
  const Eigen::Matrix3d K = MatrixOf((*first)["intrinsic"], 3, json_path + ": " + color[0].stem + ".intrinsic");
  MAGIST3R_REQUIRE(K(0, 0) > 0 && K(1, 1) > 0 && std::isfinite(K(0, 2)) && std::isfinite(K(1, 2)), json_path, ": ",
                   color[0].stem, ".intrinsic needs positive focal lengths");
  const PinholeCamera color_camera = PinholeCamera::FromK(K, cw, ch);
  PinholeCamera camera = color_camera;
  if (has_depth) {
    const std::string first_depth = (dir / "depth" / (color[0].stem + ".png")).string();
    RequireFile(first_depth, "depth map of the first frame");
    int dw = 0, dh = 0;
    ReadImageSize(first_depth, &dw, &dh);
    const double s = static_cast<double>(dw) / cw;
    MAGIST3R_REQUIRE(std::abs(dh - ch * s) < 1.0, first_depth, ": depth ", dw, "x", dh,
                     " has another aspect ratio than the colour frames (", cw, "x", ch, ")");
    camera = PinholeCamera(K(0, 0) * s, K(1, 1) * s, K(0, 2) * s, K(1, 2) * s, dw, dh);
  }

  std::vector<FileFrame> frames;
  int without_pose = 0;
  for (std::size_t k = 0; k < color.size(); k += options.stride) {
    const Numbered& c = color[k];
    FileFrame f;
    f.rgb_path = c.path;
    f.timestamp = static_cast<double>(c.index) / kScanNetPPFps;
    if (has_depth) {
      f.depth_path = (dir / "depth" / (c.stem + ".png")).string();
      RequireFile(f.depth_path, StrCat("depth map of frame ", c.path));
    }
    const auto e = meta.find(c.stem);
    if (e != meta.end() && e->is_object()) {
      const std::string where = json_path + ": " + c.stem;
      if (e->contains("timestamp") && (*e)["timestamp"].is_number()) f.timestamp = (*e)["timestamp"].get<double>();
      // aligned_pose: camera to the laser scan's frame (OpenCV axes); pose:
      // ARKit's own frame, when no alignment exists.
      const char* key = e->contains("aligned_pose") ? "aligned_pose" : (e->contains("pose") ? "pose" : nullptr);
      if (key != nullptr) {
        const Eigen::Matrix4d m = MatrixOf((*e)[key], 4, where + "." + key);
        if (m.allFinite())
          f.world_from_cam = WorldFromCamMatrix(m, where + "." + key);
        else
          ++without_pose;
      } else {
        ++without_pose;
      }
    } else {
      ++without_pose;
    }
    frames.push_back(std::move(f));
  }
  if (without_pose > 0)
    MAGIST3R_LOG(WARNING) << json_path << ": " << without_pose << " of " << frames.size()
                          << " frames have no pose: no ground truth for them";
  auto seq = std::make_unique<FileSequence>(name, camera, kScanNetPPDepthScale, std::move(frames));
  if (camera.width != color_camera.width || camera.height != color_camera.height) seq->SetRgbCamera(color_camera);
  auto dataset = std::make_unique<Dataset>();
  dataset->root = scene;
  dataset->agents.push_back(std::move(seq));
  return dataset;
}

}  // namespace magist3r
