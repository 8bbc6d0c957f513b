// Video reader (see dataset_formats.h): OpenCV VideoCapture, FFmpeg back end.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <mutex>
#include <numbers>

#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "magist3r/io/camera_json.h"
#include "magist3r/io/dataset_formats.h"
#include "magist3r/io/file_utils.h"
#include "magist3r/io/image_cv.h"
#include "magist3r/util/check.h"
#include "magist3r/util/logging.h"

namespace fs = std::filesystem;

namespace magist3r {
namespace {

void OpenCapture(cv::VideoCapture* cap, const std::string& path) {
  bool ok = false;
  try {
    ok = cap->open(path, cv::CAP_FFMPEG) && cap->isOpened();
  } catch (const cv::Exception& e) {
    ThrowError("cannot open video ", path, ": ", e.what());
  }
  MAGIST3R_REQUIRE(ok, "cannot open video ", path,
                   " (OpenCV's FFmpeg back end does not read it: unknown container or codec, "
                   "or a corrupt file)");
}

// Frames are decoded sequentially: reading frame k after frame j < k decodes
// the frames in between; reading backwards reopens the file. Thread-safe.
class VideoSequence : public AgentSequence {
 public:
  VideoSequence(const std::string& path, const DatasetOptions& options)
      : path_(path), name_(fs::path(path).stem().string()), stride_(options.stride) {
    RequireFile(path, "video file");
    OpenCapture(&cap_, path_);
    const double container_fps = cap_.get(cv::CAP_PROP_FPS);
    fps_ = (std::isfinite(container_fps) && container_fps > 0 && container_fps < 1000)
               ? container_fps
               : options.fps;
    const double container_frames = cap_.get(cv::CAP_PROP_FRAME_COUNT);
    // Count what decodes, once; the container's count can be wrong.
    cv::Mat first;
    MAGIST3R_REQUIRE(cap_.read(first) && !first.empty(), "video ", path_,
                     " opens but no frame decodes");
    int decoded = 1;
    while (cap_.grab()) ++decoded;
    next_ = decoded;  // the capture is at the end
    source_frames_ = decoded;
    if (container_frames > decoded) {
      // The file ends early (cut or damaged). FFmpeg decodes a partial last
      // packet into a partly grey frame without reporting an error, so the
      // last decoded frame is not trusted either.
      source_frames_ = std::max(1, decoded - 1);
      MAGIST3R_LOG(WARNING) << path_ << ": the container reports " << container_frames
                            << " frames but only " << decoded << " decode; using the first "
                            << source_frames_ << " (the last one may be incomplete)";
    }
    num_frames_ = (source_frames_ + stride_ - 1) / stride_;

    std::error_code ec;
    const fs::path cam_path = fs::path(path_).parent_path() / "camera.json";
    if (fs::exists(cam_path, ec)) {
      camera_ = ReadCameraJson(cam_path.string()).camera;
      MAGIST3R_REQUIRE(first.cols == camera_.width && first.rows == camera_.height, path_,
                       ": frames are ", first.cols, "x", first.rows, " but ", cam_path.string(),
                       " says ", camera_.width, "x", camera_.height);
    } else {
      camera_ = PinholeCamera::FromFov(first.cols, first.rows,
                                       options.default_hfov_deg * std::numbers::pi / 180.0);
    }
  }

  std::string name() const override { return name_; }
  int NumFrames() const override { return num_frames_; }
  double Timestamp(int frame) const override {
    RequireInRange(frame);
    return static_cast<double>(frame) * stride_ / fps_;
  }
  PinholeCamera Camera() const override { return camera_; }
  bool HasDepth() const override { return false; }
  bool HasGroundTruth() const override { return false; }
  std::optional<Rigid3d> GroundTruthWorldFromCam(int frame) const override {
    RequireInRange(frame);
    return std::nullopt;
  }
  DepthImage ReadDepth(int frame) const override {
    ThrowError("video ", path_, " has no depth (frame ", frame, ")");
  }
  std::string FrameSource(int frame) const override {
    return StrCat(path_, " frame ", static_cast<long long>(frame) * stride_);
  }

  RgbImage ReadRgb(int frame) const override {
    RequireInRange(frame);
    const int source = frame * stride_;
    std::lock_guard<std::mutex> lock(mu_);
    if (source < next_) {
      cap_.release();
      OpenCapture(&cap_, path_);
      next_ = 0;
    }
    while (next_ < source) {
      MAGIST3R_REQUIRE(cap_.grab(), path_, ": cannot decode frame ", next_, " (on the way to frame ",
                       source, ")");
      ++next_;
    }
    cv::Mat bgr;
    const bool ok = cap_.read(bgr);
    ++next_;
    MAGIST3R_REQUIRE(ok && !bgr.empty(), path_, ": cannot decode frame ", source);
    MAGIST3R_REQUIRE(bgr.type() == CV_8UC3, path_, ": frame ", source,
                     " is not 8-bit 3-channel (OpenCV type ", bgr.type(), ")");
    MAGIST3R_REQUIRE(bgr.cols == camera_.width && bgr.rows == camera_.height, path_, ": frame ",
                     source, " is ", bgr.cols, "x", bgr.rows, ", earlier frames are ",
                     camera_.width, "x", camera_.height);
    RgbImage image(bgr.cols, bgr.rows, 3);
    cv::Mat rgb(image.height, image.width, CV_8UC3, image.data.data());  // writes into image
    cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
    MAGIST3R_CHECK(rgb.data == image.data.data());
    return image;
  }

 private:
  void RequireInRange(int frame) const {
    MAGIST3R_REQUIRE(frame >= 0 && frame < num_frames_, path_, ": frame ", frame,
                     " is past the end of the video (", num_frames_, " frames",
                     stride_ > 1 ? StrCat(" at stride ", stride_) : std::string(),
                     " decode, from ", source_frames_, " video frames)");
  }

  std::string path_;
  std::string name_;
  int stride_;
  double fps_ = 30;
  int source_frames_ = 0;
  int num_frames_ = 0;
  PinholeCamera camera_;
  mutable std::mutex mu_;
  mutable cv::VideoCapture cap_;
  mutable int next_ = 0;  // source index the next grab() returns
};

}  // namespace

std::unique_ptr<Dataset> OpenVideoDataset(const std::string& path, const DatasetOptions& options) {
  options.Check();
  std::error_code ec;
  MAGIST3R_REQUIRE(fs::exists(path, ec), "video not found: ", path);
  std::vector<std::string> videos;
  if (fs::is_directory(path, ec)) {
    for (const fs::path& f : ListFiles(path))
      if (HasVideoExtension(f.string())) videos.push_back(f.string());
    MAGIST3R_REQUIRE(!videos.empty(), path, ": no video files in the folder");
  } else {
    videos.push_back(path);
  }
  auto dataset = std::make_unique<Dataset>();
  dataset->root = path;
  dataset->format = "video";
  for (const std::string& v : videos) dataset->agents.push_back(std::make_unique<VideoSequence>(v, options));
  return dataset;
}

}  // namespace magist3r
