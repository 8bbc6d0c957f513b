// TUM RGB-D reader (see dataset_formats.h).
#include <algorithm>
#include <cmath>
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

constexpr double kTumDepthScale = 5000.0;

struct TimedFile {
  double timestamp;
  std::string path;
  int line = 0;
};

// rgb.txt / depth.txt: "timestamp filename" per line, paths relative to `dir`.
std::vector<TimedFile> ReadFileList(const fs::path& list, const fs::path& dir) {
  std::vector<TimedFile> out;
  for (const TextLine& line : ReadDataLines(list.string())) {
    const std::string where = StrCat(list.string(), ":", line.number);
    const std::vector<std::string> f = SplitWhitespace(line.text);
    MAGIST3R_REQUIRE(f.size() == 2, where, ": expected 'timestamp filename', got ", f.size(),
                     " fields");
    const fs::path file = dir / f[1];
    RequireFile(file, "file listed at " + where);
    const double t = ParseDouble(f[0], where);
    MAGIST3R_REQUIRE(std::isfinite(t), where, ": timestamp '", f[0], "' is not a finite number");
    out.push_back({t, file.string(), line.number});
  }
  std::stable_sort(out.begin(), out.end(),
                   [](const TimedFile& a, const TimedFile& b) { return a.timestamp < b.timestamp; });
  // Frames are matched to depth and poses by time: two frames with one
  // timestamp would get the same pose, so equal timestamps are an error.
  int repeated = 0;
  const TimedFile* first = nullptr;
  for (std::size_t i = 1; i < out.size(); ++i) {
    if (out[i].timestamp != out[i - 1].timestamp) continue;
    if (repeated++ == 0) first = &out[i];
  }
  if (repeated > 0) {
    const TimedFile* other = first - 1;
    ThrowError(list.string(), ": ", repeated, " of its ", out.size(),
               " lines repeat the timestamp of another line (first: lines ", other->line, " and ",
               first->line, ", both ", FormatDouble(first->timestamp),
               "); every frame needs its own timestamp, or frames are matched to the wrong depth "
               "and poses");
  }
  return out;
}

// Index of the entry of `sorted` nearest to t (by timestamp), or -1 if none is
// within `tolerance`.
template <typename T, typename TimeOf>
int Nearest(const std::vector<T>& sorted, double t, double tolerance, TimeOf time_of) {
  const auto it = std::lower_bound(sorted.begin(), sorted.end(), t,
                                   [&](const T& a, double v) { return time_of(a) < v; });
  int best = -1;
  double best_dt = tolerance;
  for (auto c : {it, it == sorted.begin() ? it : it - 1}) {
    if (c == sorted.end()) continue;
    const double dt = std::abs(time_of(*c) - t);
    if (dt <= best_dt) {
      best_dt = dt;
      best = static_cast<int>(c - sorted.begin());
    }
  }
  return best;
}

}  // namespace

std::unique_ptr<Dataset> OpenTumDataset(const std::string& folder, const DatasetOptions& options) {
  options.Check();
  RequireDirectory(folder, "TUM dataset folder");
  fs::path dir(folder);
  if (dir.filename().empty()) dir = dir.parent_path();
  const fs::path rgb_list = dir / "rgb.txt";
  RequireFile(rgb_list, "TUM rgb.txt");
  const std::vector<TimedFile> rgb = ReadFileList(rgb_list, dir);
  MAGIST3R_REQUIRE(!rgb.empty(), rgb_list.string(), ": lists no images");

  std::error_code ec;
  const fs::path depth_list = dir / "depth.txt";
  const bool has_depth = fs::exists(depth_list, ec);
  std::vector<TimedFile> depth;
  if (has_depth) {
    depth = ReadFileList(depth_list, dir);
    MAGIST3R_REQUIRE(!depth.empty(), depth_list.string(), ": lists no depth images");
  }
  const fs::path gt_path = dir / "groundtruth.txt";
  Trajectory gt;
  if (fs::exists(gt_path, ec)) {
    gt = ReadTumTrajectory(gt_path.string());
    std::stable_sort(gt.begin(), gt.end(), [](const TimedPose& a, const TimedPose& b) {
      return a.timestamp < b.timestamp;
    });
  } else {
    MAGIST3R_LOG(INFO) << gt_path.string() << " not found: no ground truth";
  }

  const double tol = options.tum_max_time_difference;
  std::vector<FileFrame> associated;
  int dropped = 0;
  for (const TimedFile& r : rgb) {
    FileFrame f;
    f.timestamp = r.timestamp;
    f.rgb_path = r.path;
    if (has_depth) {
      const int d = Nearest(depth, r.timestamp, tol, [](const TimedFile& x) { return x.timestamp; });
      if (d < 0) {
        ++dropped;
        continue;
      }
      f.depth_path = depth[d].path;
    }
    const int g = Nearest(gt, r.timestamp, tol, [](const TimedPose& x) { return x.timestamp; });
    if (g >= 0) f.world_from_cam = gt[g].world_from_cam;
    associated.push_back(std::move(f));
  }
  if (dropped > 0) {
    MAGIST3R_LOG(WARNING) << folder << ": " << dropped << " of " << rgb.size()
                          << " RGB frames have no depth frame within " << tol << " s; dropped";
  }
  MAGIST3R_REQUIRE(!associated.empty(), folder, ": no RGB frame of rgb.txt has a depth frame of ",
                   "depth.txt within ", tol, " s (tum_max_time_difference)");
  std::vector<FileFrame> frames;
  for (std::size_t i = 0; i < associated.size(); i += options.stride)
    frames.push_back(std::move(associated[i]));

  PinholeCamera camera(517.3, 516.5, 318.6, 255.3, 640, 480);
  double depth_scale = kTumDepthScale;
  const fs::path cam_path = dir / "camera.json";
  const bool has_cam_file = fs::exists(cam_path, ec);
  if (has_cam_file) {
    const CameraFile cf = ReadCameraJson(cam_path.string());
    camera = cf.camera;
    if (cf.depth_scale) depth_scale = *cf.depth_scale;
  }
  int w = 0, h = 0;
  ReadImageSize(frames[0].rgb_path, &w, &h);
  MAGIST3R_REQUIRE(w == camera.width && h == camera.height, frames[0].rgb_path, ": image is ", w,
                   "x", h, " but the ", has_cam_file ? "camera.json" : "TUM fr1 default",
                   " camera is ", camera.width, "x", camera.height,
                   (has_cam_file ? "" : "; put a camera.json in the folder"));

  auto dataset = std::make_unique<Dataset>();
  dataset->root = folder;
  dataset->format = "tum";
  dataset->agents.push_back(std::make_unique<FileSequence>(dir.filename().string(), camera,
                                                           depth_scale, std::move(frames)));
  return dataset;
}

}  // namespace magist3r
