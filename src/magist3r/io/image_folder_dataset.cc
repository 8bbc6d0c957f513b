// Folder-of-images reader (see dataset_formats.h).
#include <cmath>
#include <filesystem>
#include <numbers>

#include "magist3r/io/camera_json.h"
#include "magist3r/io/dataset_formats.h"
#include "magist3r/io/file_sequence.h"
#include "magist3r/io/file_utils.h"
#include "magist3r/io/image_io.h"
#include "magist3r/util/check.h"

namespace fs = std::filesystem;

namespace magist3r {

std::unique_ptr<Dataset> OpenImageFolderDataset(const std::string& folder,
                                                const DatasetOptions& options) {
  options.Check();
  RequireDirectory(folder, "image folder");
  fs::path dir(folder);
  if (dir.filename().empty()) dir = dir.parent_path();
  std::vector<std::string> images;
  for (const fs::path& f : ListFiles(dir))
    if (HasImageExtension(f.string())) images.push_back(f.string());
  MAGIST3R_REQUIRE(!images.empty(), folder, ": no .jpg, .jpeg or .png images in the folder");

  int w = 0, h = 0;
  ReadImageSize(images[0], &w, &h);
  PinholeCamera camera =
      PinholeCamera::FromFov(w, h, options.default_hfov_deg * std::numbers::pi / 180.0);
  std::error_code ec;
  const fs::path cam_path = dir / "camera.json";
  if (fs::exists(cam_path, ec)) {
    camera = ReadCameraJson(cam_path.string()).camera;
    MAGIST3R_REQUIRE(w == camera.width && h == camera.height, images[0], ": image is ", w, "x", h,
                     " but ", cam_path.string(), " says ", camera.width, "x", camera.height);
  }

  std::vector<FileFrame> frames;
  for (std::size_t i = 0; i < images.size(); i += options.stride) {
    FileFrame f;
    f.timestamp = static_cast<double>(i) / options.fps;
    f.rgb_path = images[i];
    frames.push_back(std::move(f));
  }
  auto dataset = std::make_unique<Dataset>();
  dataset->root = folder;
  dataset->format = "images";
  dataset->agents.push_back(
      std::make_unique<FileSequence>(dir.filename().string(), camera, 1.0, std::move(frames)));
  return dataset;
}

}  // namespace magist3r
