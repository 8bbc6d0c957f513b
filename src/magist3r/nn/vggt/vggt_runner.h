// The VGGT network behind a torch-free API, for the rest of the system (the
// `vggt` point-map source, the command line). Weights come from a safetensors
// file (the released facebook/VGGT-1B model.pt converted with
// scripts/convert_vggt_checkpoint.py); loading is strict.
//
//   VggtRunnerOptions options;
//   options.weights = "vggt_1b.safetensors";
//   auto runner = VggtRunner::Create(options);
//   VggtPrediction p = runner->Predict(frames);   // frames: full-resolution RGB
//   p.frames[i].depth, .camera, .cam_from_world, .world_points, ...
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "magist3r/geometry/camera.h"
#include "magist3r/geometry/rigid3d.h"
#include "magist3r/io/image.h"
#include "magist3r/nn/vggt/preprocess.h"
#include "magist3r/nn/vggt/vggt_config.h"

namespace magist3r {

struct VggtRunnerOptions {
  // Safetensors weights (required unless random_weights). A parity-vector file
  // whose tensors are named "w.<name>" is accepted too.
  std::string weights;
  // JSON configuration; empty = the released VGGT-1B.
  std::string config;
  // Torch device: "cpu", "cuda", "cuda:1".
  std::string device = "cpu";
  // How Predict() brings frames to the network resolution.
  VggtPreprocessMode preprocess_mode = VggtPreprocessMode::kCrop;
  // Frames per chunk of the DPT heads (0 = all frames at once).
  int frames_chunk_size = 8;
  // Attention-score budget in MiB (queries are chunked to fit).
  int attention_chunk_mib = 256;
  // Keep the last aggregator layer's camera and patch tokens in the prediction.
  bool keep_tokens = false;
  // On CUDA: bf16 autocast for the aggregator (heads stay float32).
  bool cuda_bf16_autocast = true;
  // Intra-op threads for torch (0 = torch's default).
  int num_threads = 0;
  // Benchmarks only: random weights instead of a file.
  bool random_weights = false;

  // Throws magist3r::Error naming the bad field.
  void Check() const;
};

// A float tensor with its shape (row-major).
struct VggtTensor {
  std::string name;
  std::vector<std::int64_t> shape;
  std::vector<float> data;
};

// One frame at the network resolution.
struct VggtFrame {
  int width = 0;
  int height = 0;
  RgbImage image;                     // the preprocessed frame (8-bit)
  DepthImage depth;                   // z-depth (exp activation)
  ConfidenceImage depth_confidence;   // 1 + exp(.)
  // Point-head points in the world frame (the first camera), row-major.
  std::vector<Eigen::Vector3f> world_points;
  ConfidenceImage world_points_confidence;
  // From the field of view; principal point (W/2, H/2) exactly as VGGT sets
  // it (half a pixel off the (W-1)/2 centre of geometry/camera.h's pixel
  // convention), so that unprojecting `depth` with it reproduces VGGT's
  // unproject_depth_map_to_point_map.
  PinholeCamera camera;
  Rigid3d cam_from_world;     // from the pose encoding (quaternion xyzw, translation)
  Matrix3x4d extrinsic;       // the predicted [R | t] (cam_from_world)
  std::array<double, 9> pose_encoding{};  // T (3), quaternion xyzw (4), fov_h, fov_w
};

struct VggtPrediction {
  std::vector<VggtFrame> frames;
  // With keep_tokens: "camera_tokens" [S, 2C] and "patch_tokens" [S, h*w, 2C]
  // of the last aggregator layer (h, w: the patch grid).
  std::vector<VggtTensor> tokens;
  double seconds = 0;  // network time
};

class VggtRunner {
 public:
  // Loads the configuration and weights; throws magist3r::Error with
  // VggtWeightsHelp() when the weights file is missing, and a list of the
  // mismatching tensors when it does not fit the configuration.
  static std::unique_ptr<VggtRunner> Create(const VggtRunnerOptions& options);
  ~VggtRunner();

  // Preprocesses full-resolution frames (options.preprocess_mode) and runs the network.
  VggtPrediction Predict(const std::vector<RgbImage>& frames);
  // Runs on preprocessed frames.
  VggtPrediction Predict(const VggtInputBatch& batch);
  // Runs on images [S, 3, H, W] in [0, 1] and returns the raw outputs in the
  // layout of the parity vectors: pose_enc [S, 9], depth [S, H, W, 1],
  // depth_conf [S, H, W], world_points [S, H, W, 3], world_points_conf
  // [S, H, W], extrinsic [S, 3, 4], intrinsic [S, 3, 3].
  std::vector<VggtTensor> RunRaw(const std::vector<float>& images, int frames, int height, int width);

  const VggtConfig& config() const;
  const VggtRunnerOptions& options() const;
  std::string device() const;
  std::int64_t num_parameters() const;

 private:
  VggtRunner();
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Where to get the released checkpoint and how to convert it.
std::string VggtWeightsHelp();

}  // namespace magist3r
