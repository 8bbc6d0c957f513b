// ScanNet reader, the layout of ScanNet's SensReader export (see
// dataset_formats.h).
#include <algorithm>
#include <cmath>
#include <filesystem>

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

constexpr double kScanNetDepthScale = 1000.0;  // millimetres

// Sixteen numbers of a 4x4 matrix, whitespace-separated over any lines.
Eigen::Matrix4d ReadMatrix4(const std::string& path) {
  RequireFile(path, "4x4 matrix file");
  std::vector<std::string> numbers;
  for (const TextLine& line : ReadDataLines(path))
    for (std::string& f : SplitWhitespace(line.text)) numbers.push_back(std::move(f));
  MAGIST3R_REQUIRE(numbers.size() == 16, path, ": expected a 4x4 matrix (16 numbers), got ", numbers.size(),
                   " numbers");
  Eigen::Matrix4d m;
  for (int i = 0; i < 16; ++i) {
    // ScanNet marks frames without a pose with -inf (or nan) entries.
    const std::string lower = ToLower(numbers[i]);
    if (lower == "-inf" || lower == "inf" || lower == "nan" || lower == "-nan")
      m(i / 4, i % 4) = std::nan("");
    else
      m(i / 4, i % 4) = ParseDouble(numbers[i], path);
  }
  return m;
}

PinholeCamera CameraFromIntrinsic(const std::string& path, int width, int height) {
  const Eigen::Matrix4d K = ReadMatrix4(path);
  MAGIST3R_REQUIRE(K.allFinite() && K(0, 0) > 0 && K(1, 1) > 0, path,
                   ": the intrinsic matrix needs positive finite fx (row 1) and fy (row 2)");
  MAGIST3R_REQUIRE(std::abs(K(0, 1)) < 1e-9 && std::abs(K(1, 0)) < 1e-9 && std::abs(K(2, 2) - 1) < 1e-9, path,
                   ": not a pinhole intrinsic matrix (fx 0 cx / 0 fy cy / 0 0 1)");
  return PinholeCamera(K(0, 0), K(1, 1), K(0, 2), K(1, 2), width, height);
}

}  // namespace

std::unique_ptr<Dataset> OpenScanNetDataset(const std::string& scene, const DatasetOptions& options) {
  options.Check();
  RequireDirectory(scene, "ScanNet scene folder");
  fs::path dir = fs::path(scene);
  if (dir.filename().empty()) dir = dir.parent_path();
  for (const char* sub : {"color", "depth", "pose", "intrinsic"})
    RequireDirectory(dir / sub, StrCat("ScanNet ", sub, " folder"));

  struct Numbered {
    long long index;
    std::string path;
  };
  std::vector<Numbered> color;
  for (const fs::path& f : ListFiles(dir / "color")) {
    const long long i = HasImageExtension(f.string()) ? NumberedName(f, "") : -1;
    if (i >= 0) color.push_back({i, f.string()});
  }
  std::sort(color.begin(), color.end(), [](const Numbered& a, const Numbered& b) { return a.index < b.index; });
  MAGIST3R_REQUIRE(!color.empty(), (dir / "color").string(), ": no colour frames (<number>.jpg) in it");

  const std::string first_depth = (dir / "depth" / (std::to_string(color[0].index) + ".png")).string();
  RequireFile(first_depth, "depth map of the first colour frame");
  int cw = 0, ch = 0, dw = 0, dh = 0;
  ReadImageSize(color[0].path, &cw, &ch);
  ReadImageSize(first_depth, &dw, &dh);
  const PinholeCamera depth_camera =
      CameraFromIntrinsic((dir / "intrinsic" / "intrinsic_depth.txt").string(), dw, dh);
  const PinholeCamera color_camera =
      CameraFromIntrinsic((dir / "intrinsic" / "intrinsic_color.txt").string(), cw, ch);

  std::vector<FileFrame> frames;
  int without_pose = 0;
  for (std::size_t k = 0; k < color.size(); k += options.stride) {
    const std::string n = std::to_string(color[k].index);
    FileFrame f;
    f.timestamp = static_cast<double>(color[k].index) / options.fps;
    f.rgb_path = color[k].path;
    f.depth_path = (dir / "depth" / (n + ".png")).string();
    RequireFile(f.depth_path, StrCat("depth map of colour frame ", color[k].path));
    const std::string pose_path = (dir / "pose" / (n + ".txt")).string();
    const Eigen::Matrix4d m = ReadMatrix4(pose_path);
    if (m.allFinite())
      f.world_from_cam = WorldFromCamMatrix(m, pose_path);
    else
      ++without_pose;
    frames.push_back(std::move(f));
  }
  if (without_pose > 0)
    MAGIST3R_LOG(WARNING) << dir.string() << ": " << without_pose << " of " << frames.size()
                          << " frames have no pose (-inf in pose/*.txt): no ground truth for them";
  auto seq = std::make_unique<FileSequence>(dir.filename().string(), depth_camera, kScanNetDepthScale,
                                            std::move(frames));
  if (color_camera.width != depth_camera.width || color_camera.height != depth_camera.height ||
      color_camera.fx != depth_camera.fx || color_camera.fy != depth_camera.fy ||
      color_camera.cx != depth_camera.cx || color_camera.cy != depth_camera.cy)
    seq->SetRgbCamera(color_camera);
  auto dataset = std::make_unique<Dataset>();
  dataset->root = scene;
  dataset->agents.push_back(std::move(seq));
  return dataset;
}

}  // namespace magist3r
