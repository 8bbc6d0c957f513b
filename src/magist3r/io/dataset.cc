#include "magist3r/io/dataset.h"

#include <cctype>
#include <cmath>
#include <filesystem>

#include "magist3r/io/dataset_formats.h"
#include "magist3r/io/file_utils.h"
#include "magist3r/util/check.h"
#include "magist3r/util/strings.h"

namespace fs = std::filesystem;

namespace magist3r {

void DatasetOptions::Check() const {
  static const char* kFormats[] = {"auto", "replica", "aria", "tum", "scannet", "scannetpp", "ase", "images", "video"};
  bool known = false;
  for (const char* f : kFormats) known = known || format == f;
  MAGIST3R_REQUIRE(known, "--format: unknown format '", format,
                   "' (auto, replica, aria, tum, scannet, scannetpp, ase, images, video)");
  MAGIST3R_REQUIRE(ase_size >= 16 && ase_size <= 4096, "--ase-size must be in [16, 4096], got ", ase_size);
  MAGIST3R_REQUIRE(stride >= 1, "DatasetOptions.stride must be >= 1, got ", stride);
  MAGIST3R_REQUIRE(std::isfinite(fps) && fps > 0, "DatasetOptions.fps must be positive, got ",
                   fps);
  MAGIST3R_REQUIRE(std::isfinite(default_hfov_deg) && default_hfov_deg > 0 &&
                       default_hfov_deg < 180,
                   "DatasetOptions.default_hfov_deg must be in (0, 180), got ", default_hfov_deg);
  MAGIST3R_REQUIRE(std::isfinite(tum_max_time_difference) && tum_max_time_difference > 0,
                   "DatasetOptions.tum_max_time_difference must be positive, got ",
                   tum_max_time_difference);
}

const AgentSequence& Dataset::Agent(const std::string& name) const {
  std::string known;
  for (const auto& a : agents) {
    if (a->name() == name) return *a;
    known += (known.empty() ? "" : ", ") + a->name();
  }
  ThrowError("dataset ", root, " has no agent '", name, "' (agents: ", known, ")");
}

bool HasVideoExtension(const std::string& path) {
  static const char* kExt[] = {".mp4", ".avi", ".mov", ".mkv", ".webm",
                               ".m4v", ".mpg", ".mpeg", ".wmv", ".flv"};
  const std::string ext = LowerExtension(path);
  for (const char* e : kExt)
    if (ext == e) return true;
  return false;
}

bool HasImageExtension(const std::string& path) {
  const std::string ext = LowerExtension(path);
  return ext == ".jpg" || ext == ".jpeg" || ext == ".png";
}

long long NumberedName(const fs::path& file, const std::string& prefix) {
  const std::string stem = file.stem().string();
  if (!StartsWith(stem, prefix) || stem.size() == prefix.size() || stem.size() - prefix.size() > 18) return -1;
  for (std::size_t i = prefix.size(); i < stem.size(); ++i)
    if (!std::isdigit(static_cast<unsigned char>(stem[i]))) return -1;
  return std::stoll(stem.substr(prefix.size()));
}

namespace {

// The format of a folder, from what it contains; "" when nothing fits.
std::string DetectFolderFormat(const fs::path& dir) {
  std::error_code ec;
  if (fs::is_regular_file(dir / "rgb.txt", ec)) return "tum";
  if (fs::is_directory(dir / "color", ec) && fs::is_directory(dir / "depth", ec) &&
      fs::is_directory(dir / "pose", ec) && fs::is_directory(dir / "intrinsic", ec))
    return "scannet";
  if (fs::is_regular_file(dir / "iphone" / "pose_intrinsic_imu.json", ec) ||
      fs::is_regular_file(dir / "pose_intrinsic_imu.json", ec))
    return "scannetpp";
  if (fs::is_directory(dir / "rgb", ec) && fs::is_regular_file(dir / "trajectory.csv", ec)) return "ase";
  if (fs::is_directory(dir / "results", ec)) return "auto-replica";
  // A subfolder with any results entry (even a broken one) makes a
  // Replica-layout scene, so that the reader names what is wrong with it.
  for (const fs::path& sub : ListSubdirectories(dir)) {
    std::error_code sec;
    const fs::file_status st = fs::status(sub / "results", sec);
    if (fs::exists(st) || (sec && sec != std::errc::no_such_file_or_directory)) return "auto-replica";
  }
  bool images = false, videos = false;
  for (const fs::path& f : ListFiles(dir)) {
    images = images || HasImageExtension(f.string());
    videos = videos || HasVideoExtension(f.string());
  }
  if (images) return "images";
  if (videos) return "video";
  return "";
}

}  // namespace

std::unique_ptr<Dataset> OpenDataset(const std::string& path, const DatasetOptions& options) {
  options.Check();
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  MAGIST3R_REQUIRE(fs::exists(st), "dataset not found: ", path);
  std::string format = options.format;
  if (!fs::is_directory(st)) {
    MAGIST3R_REQUIRE(format == "auto" || format == "video", "dataset ", path,
                     " is a file; format '", format, "' needs a folder");
    MAGIST3R_REQUIRE(HasVideoExtension(path), "dataset ", path,
                     " is a file without a video extension (.mp4 .avi .mov .mkv .webm .m4v .mpg "
                     ".mpeg .wmv .flv); datasets are folders or video files");
    return OpenVideoDataset(path, options);
  }
  std::string replica_format = format;
  if (format == "auto") {
    format = DetectFolderFormat(path);
    MAGIST3R_REQUIRE(!format.empty(), "cannot tell the dataset format of folder ", path,
                     ": no rgb.txt (tum), no color/ depth/ pose/ intrinsic/ folders (scannet), no "
                     "iphone/pose_intrinsic_imu.json (scannetpp), no rgb/ with trajectory.csv (ase), no subfolder "
                     "with results/ (replica/aria), no .jpg/.png "
                     "images and no videos in it");
    if (format == "auto-replica") {
      format = "replica";
      replica_format = "auto";
    }
  }
  if (format == "replica" || format == "aria") return OpenReplicaDataset(path, replica_format, options);
  if (format == "tum") return OpenTumDataset(path, options);
  if (format == "scannet") return OpenScanNetDataset(path, options);
  if (format == "scannetpp") return OpenScanNetPPDataset(path, options);
  if (format == "ase") return OpenAseDataset(path, options);
  if (format == "images") return OpenImageFolderDataset(path, options);
  MAGIST3R_CHECK(format == "video", format);
  return OpenVideoDataset(path, options);
}

}  // namespace magist3r
