#include "magist3r/nn/magma/magma_trainer.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <random>
#include <sstream>

#include <Eigen/Geometry>
#include <torch/torch.h>

#include "magist3r/io/safetensors.h"
#include "magist3r/nn/magma/backbone_tails.h"
#include "magist3r/nn/magma/magma_model.h"
#include "magist3r/nn/magma/magma_runner.h"
#include "magist3r/nn/data_parallel.h"
#include "magist3r/nn/torch_runtime.h"
#include "magist3r/nn/vggt/weights.h"
#include "magist3r/util/check.h"

namespace magist3r {

namespace {

constexpr const char* kFormat = "magist3r-magma-train-1";
constexpr double kVisibleDepthTolerance = 0.02;

std::size_t Pixels(const MagmaTrainSample& s) { return static_cast<std::size_t>(s.res) * s.res; }

// Mean distance to the origin of the valid ground-truth points (ẑ), >= 1e-8.
double GroundTruthScale(const MagmaTrainSample& s) {
  double sum = 0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < s.gt_valid.size(); ++i) {
    if (!s.gt_valid[i]) continue;
    sum += Eigen::Vector3d(s.gt_pts[3 * i], s.gt_pts[3 * i + 1], s.gt_pts[3 * i + 2]).norm();
    ++n;
  }
  return std::max(1e-8, n ? sum / n : 0.0);
}

// Pixels of view j and the pixels of view k they land on (ground truth).
std::pair<std::vector<int64_t>, std::vector<int64_t>> Correspondences(const MagmaTrainSample& s, int j, int k) {
  std::pair<std::vector<int64_t>, std::vector<int64_t>> out;
  const std::size_t px = Pixels(s);
  const int res = s.res;
  Eigen::Matrix4d ck;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) ck(r, c) = s.gt_c2w[k * 16 + r * 4 + c];
  const Eigen::Matrix4d kc = ck.inverse();
  const float* K = &s.gt_intrinsics[k * 9];
  for (std::size_t i = 0; i < px; ++i) {
    const std::size_t a = j * px + i;
    if (!s.gt_valid[a]) continue;
    const Eigen::Vector4d w(s.gt_pts[3 * a], s.gt_pts[3 * a + 1], s.gt_pts[3 * a + 2], 1.0);
    const Eigen::Vector4d c = kc * w;
    if (!(c.z() > 1e-9)) continue;
    const double u = K[0] * c.x() / c.z() + K[2], v = K[4] * c.y() / c.z() + K[5];
    const long x = std::lround(u), y = std::lround(v);
    if (x < 0 || y < 0 || x >= res || y >= res) continue;
    const std::size_t b = k * px + static_cast<std::size_t>(y) * res + x;
    if (!s.gt_valid[b]) continue;
    const double zk = s.gt_cam_pts[3 * b + 2];
    if (std::abs(zk - c.z()) > kVisibleDepthTolerance * c.z()) continue;
    out.first.push_back(static_cast<int64_t>(a));
    out.second.push_back(static_cast<int64_t>(b));
  }
  return out;
}

// The sample's views j (a new view) and k (another view) at step `step`.
std::pair<int, int> DrawPair(const MagmaTrainSample& s, std::uint64_t seed, int step, int index) {
  std::seed_seq seq{static_cast<std::uint32_t>(seed), static_cast<std::uint32_t>(seed >> 32),
                    static_cast<std::uint32_t>(step), static_cast<std::uint32_t>(index), 0x6d61676du};
  std::mt19937_64 rng(seq);
  const int v = s.num_views();
  const int j = s.num_refs + static_cast<int>(rng() % static_cast<std::uint64_t>(s.num_new));
  int k = static_cast<int>(rng() % static_cast<std::uint64_t>(v - 1));
  if (k >= j) ++k;
  return {j, k};
}

// A quaternion (x, y, z, w; any norm) [..., 4] to a rotation [..., 3, 3].
torch::Tensor QuaternionToRotation(const torch::Tensor& q) {
  const torch::Tensor x = q.select(-1, 0), y = q.select(-1, 1), z = q.select(-1, 2), w = q.select(-1, 3);
  const torch::Tensor s = 2.0 / (q * q).sum(-1).clamp_min(1e-12);
  const auto row = [](torch::Tensor a, torch::Tensor b, torch::Tensor c) { return torch::stack({a, b, c}, -1); };
  return torch::stack({row(1 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w)),
                       row(s * (x * y + z * w), 1 - s * (x * x + z * z), s * (y * z - x * w)),
                       row(s * (x * z - y * w), s * (y * z + x * w), 1 - s * (x * x + y * y))},
                      -2);
}

struct Terms {
  torch::Tensor reg, pose, geo, total;
};

// The losses of one sample (see the header).
Terms ComputeTerms(const MagmaTrainSample& s, const torch::Tensor& pts3d, const torch::Tensor& conf,
                   const torch::Tensor& pose_enc, int j, int k, const MagmaTrainOptions& o) {
  const torch::Device dev = pts3d.device();
  const int64_t v = s.num_views(), res = s.res;
  const double zh = GroundTruthScale(s);
  const torch::Tensor valid =
      torch::from_blob(const_cast<std::uint8_t*>(s.gt_valid.data()), {v, res, res}, torch::kUInt8).to(dev).to(torch::kBool);
  const torch::Tensor gt = torch::where(valid.unsqueeze(-1), nn::FromHost(s.gt_pts, {v, res, res, 3}, dev),
                                        torch::zeros({1}, pts3d.options()));
  const torch::Tensor n_valid = valid.sum().clamp_min(1).to(torch::kFloat32);
  const torch::Tensor pred = torch::where(valid.unsqueeze(-1), pts3d, torch::zeros({1}, pts3d.options()));
  const torch::Tensor z = (pred.norm(2, -1).sum() / n_valid).clamp_min(1e-8);
  const torch::Tensor dist = (pts3d / z - gt / zh).norm(2, -1);
  Terms t;
  const torch::Tensor per_pixel = conf * dist - o.beta * torch::log(conf);
  t.reg = torch::where(valid, per_pixel, torch::zeros({1}, per_pixel.options())).sum() / n_valid;

  // Ground-truth pose encodings (camera from global), translation / ẑ.
  std::vector<float> gt_enc;
  for (int64_t i = 0; i < v; ++i) {
    Eigen::Matrix4d c2w;
    Eigen::Matrix3d K;
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) c2w(r, c) = s.gt_c2w[i * 16 + r * 4 + c];
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) K(r, c) = s.gt_intrinsics[i * 9 + r * 3 + c];
    const Eigen::Matrix<double, 4, 4, Eigen::RowMajor> w2c = c2w.inverse();
    const Eigen::Matrix<double, 3, 3, Eigen::RowMajor> Kr = K;
    const std::vector<float> e = PoseEncodingOf(w2c.data(), Kr.data(), s.res, s.res, zh);
    gt_enc.insert(gt_enc.end(), e.begin(), e.end());
  }
  t.pose = (pose_enc - nn::FromHost(gt_enc, {v, 9}, dev)).norm(2, -1).mean();

  // Geometric consistency between views j and k.
  const auto [pj, pk] = Correspondences(s, j, k);
  if (pj.empty()) {
    t.geo = torch::zeros({}, pts3d.options());
  } else {
    const int64_t m = static_cast<int64_t>(pj.size());
    const torch::Tensor cam = nn::FromHost(s.gt_cam_pts, {v * res * res, 3}, dev) / zh;
    const torch::Tensor ij = torch::from_blob(const_cast<int64_t*>(pj.data()), {m}, torch::kInt64).to(dev);
    const torch::Tensor ik = torch::from_blob(const_cast<int64_t*>(pk.data()), {m}, torch::kInt64).to(dev);
    const auto place = [&](int view, const torch::Tensor& idx) {
      const torch::Tensor e = pose_enc[view];
      const torch::Tensor R = QuaternionToRotation(e.narrow(0, 3, 4));  // camera from global
      const torch::Tensor T = e.narrow(0, 0, 3);
      return torch::matmul(cam.index_select(0, idx) - T, R);  // R^T (x - T) per row
    };
    t.geo = (place(j, ij) - place(k, ik)).norm(2, -1).mean();
  }
  t.total = o.w_reg * t.reg + o.w_pose * t.pose + o.w_geo * t.geo;
  return t;
}

MagmaLossValues ValuesOf(const Terms& t) {
  MagmaLossValues v;
  v.total = t.total.item<double>();
  v.reg = t.reg.item<double>();
  v.pose = t.pose.item<double>();
  v.geo = t.geo.item<double>();
  return v;
}

std::string StateKey(const torch::Tensor& p) {
  std::ostringstream s;
  s << p.unsafeGetTensorImpl();
  return s.str();
}

}  // namespace

MagmaInput MagmaTrainSample::ToMagmaInput() const {
  MagmaInput in;
  in.num_refs = num_refs;
  in.num_new = num_new;
  in.ref_pts = ref_pts;
  in.src_pts = src_pts;
  in.vggt_tokens = vggt_tokens;
  in.pose_tokens = pose_tokens;
  in.salad_tokens = salad_tokens;
  return in;
}

void MagmaTrainSample::Check(const MagmaConfig& c) const {
  const std::size_t v = num_views(), px = static_cast<std::size_t>(res) * res, g2 = c.num_tokens();
  MAGIST3R_REQUIRE(num_refs >= 1 && num_new >= 1, origin, ": a training sample needs references and new views, got ",
                   num_refs, " and ", num_new);
  MAGIST3R_REQUIRE(res == c.l2w_res, origin, ": sample resolution ", res, " is not the model's l2w_res ", c.l2w_res);
  const std::pair<const char*, std::pair<std::size_t, std::size_t>> sizes[] = {
      {"ref_pts", {ref_pts.size(), num_refs * px * 3}},
      {"src_pts", {src_pts.size(), num_new * px * 3}},
      {"vggt_tokens", {vggt_tokens.size(), v * g2 * c.vggt_dim}},
      {"pose_tokens", {pose_tokens.size(), v * c.num_pose_tokens * c.vggt_dim}},
      {"salad_tokens", {salad_tokens.size(), v * g2 * c.salad_dim}},
      {"gt_pts", {gt_pts.size(), v * px * 3}},
      {"gt_valid", {gt_valid.size(), v * px}},
      {"gt_cam_pts", {gt_cam_pts.size(), v * px * 3}},
      {"gt_c2w", {gt_c2w.size(), v * 16}},
      {"gt_intrinsics", {gt_intrinsics.size(), v * 9}}};
  for (const auto& [name, n] : sizes)
    MAGIST3R_REQUIRE(n.first == n.second, origin, ": training sample array ", name, " has ", n.first,
                     " values, expected ", n.second);
}

void MagmaTrainOptions::Check() const {
  MAGIST3R_REQUIRE(lr > 0 && lr < 1, "--lr must be in (0, 1), got ", lr);
  MAGIST3R_REQUIRE(min_lr_ratio >= 0 && min_lr_ratio <= 1, "--min-lr-ratio must be in [0, 1], got ", min_lr_ratio);
  MAGIST3R_REQUIRE(weight_decay >= 0 && weight_decay < 1, "--weight-decay must be in [0, 1), got ", weight_decay);
  MAGIST3R_REQUIRE(warmup_steps >= 0, "--warmup must be >= 0, got ", warmup_steps);
  MAGIST3R_REQUIRE(total_steps >= 1, "--steps must be >= 1, got ", total_steps);
  MAGIST3R_REQUIRE(clip_grad_norm > 0, "--clip-grad must be > 0, got ", clip_grad_norm);
  MAGIST3R_REQUIRE(beta >= 0, "--beta must be >= 0, got ", beta);
  MAGIST3R_REQUIRE(w_reg >= 0 && w_pose >= 0 && w_geo >= 0 && w_reg + w_pose + w_geo > 0,
                   "loss weights (--w-reg, --w-pose, --w-geo) must be >= 0 and not all 0, got ", w_reg, ", ", w_pose,
                   ", ", w_geo);
  MAGIST3R_REQUIRE(num_threads >= 0 && num_threads <= 1024, "--threads must be in [0, 1024], got ", num_threads);
  MAGIST3R_REQUIRE(mixed_precision == "off" || mixed_precision == "bf16",
                   "--mixed-precision must be off or bf16 (float16 needs a gradient scaler, which LibTorch's C++ API "
                   "lacks), got '", mixed_precision, "'");
  const MagmaDataParallel& d = data_parallel;
  MAGIST3R_REQUIRE(d.world_size >= 1 && d.world_size <= 1024, "--world-size must be in [1, 1024], got ", d.world_size);
  MAGIST3R_REQUIRE(d.rank >= 0 && d.rank < d.world_size, "--rank must be in [0, --world-size ", d.world_size,
                   "), got ", d.rank);
  MAGIST3R_REQUIRE(train_vggt_omega_blocks >= 0 && train_salad_blocks >= 0,
                   "--train-vggt-omega-blocks and --train-salad-blocks must be >= 0, got ", train_vggt_omega_blocks,
                   " and ", train_salad_blocks);
  MAGIST3R_REQUIRE(train_vggt_omega_blocks == 0 || !vggt_omega_weights.empty(),
                   "--train-vggt-omega-blocks needs the VGGT-Omega weights (--vggt-omega-weights)");
  MAGIST3R_REQUIRE(train_salad_blocks == 0 || !salad_weights.empty(),
                   "--train-salad-blocks needs the SALAD weights (--salad-weights)");
  MAGIST3R_REQUIRE(d.world_size == 1 || nn::DataParallelAvailable(), "--world-size ", d.world_size,
                   ": this binary was built without c10d Gloo (install libgloo-dev and rebuild), so it trains in "
                   "one process only");
}

bool MagmaDataParallelAvailable() { return nn::DataParallelAvailable(); }

std::vector<float> PoseEncodingOf(const double* cam_from_global, const double* intrinsics, int width, int height,
                                  double scale) {
  Eigen::Matrix3d R;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) R(r, c) = cam_from_global[r * 4 + c];
  Eigen::Quaterniond q(R);
  q.normalize();
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  const double fov_h = 2.0 * std::atan(0.5 * height / intrinsics[4]);
  const double fov_w = 2.0 * std::atan(0.5 * width / intrinsics[0]);
  return {static_cast<float>(cam_from_global[3] / scale), static_cast<float>(cam_from_global[7] / scale),
          static_cast<float>(cam_from_global[11] / scale), static_cast<float>(q.x()), static_cast<float>(q.y()),
          static_cast<float>(q.z()), static_cast<float>(q.w()), static_cast<float>(fov_h),
          static_cast<float>(fov_w)};
}

MagmaLossValues MagmaLossesOf(const MagmaTrainSample& s, const std::vector<float>& pts3d,
                              const std::vector<float>& conf, const std::vector<float>& pose_enc, int j, int k,
                              const MagmaTrainOptions& o) {
  const int64_t v = s.num_views(), res = s.res;
  MAGIST3R_REQUIRE(pts3d.size() == static_cast<std::size_t>(v * res * res * 3) &&
                       conf.size() == static_cast<std::size_t>(v * res * res) &&
                       pose_enc.size() == static_cast<std::size_t>(v * 9),
                   "MagmaLossesOf: prediction sizes do not match ", v, " views at ", res, "x", res);
  const torch::Device cpu(torch::kCPU);
  return ValuesOf(ComputeTerms(s, nn::FromHost(pts3d, {v, res, res, 3}, cpu), nn::FromHost(conf, {v, res, res}, cpu),
                               nn::FromHost(pose_enc, {v, 9}, cpu), j, k, o));
}

struct MagmaTrainer::Impl {
  MagmaTrainOptions options;
  MagmaConfig config;
  torch::Device device{torch::kCPU};
  magma::MagmaModel model{nullptr};
  std::unique_ptr<magma::BackboneTails> tails;  // the backbones' trained blocks, if any
  std::unique_ptr<torch::optim::AdamW> optimizer;
  std::vector<std::pair<std::string, torch::Tensor>> params;  // trainable, by checkpoint name
  int step = 0;
  std::unique_ptr<nn::DataParallelGroup> group;  // world size > 1 only

  int world() const { return group ? group->world_size() : 1; }

  // MAGMA's forward, under bf16 autocast when asked; outputs in float32.
  magma::MagmaOutput Forward(const MagmaTrainSample& s) {
    magma::MagmaOutput out;
    {
      nn::Bf16Autocast autocast(options.mixed_precision == "bf16", device.is_cuda());
      out = model->forward(Inputs(s));
    }
    out.pts3d = out.pts3d.to(torch::kFloat32);
    out.conf = out.conf.to(torch::kFloat32);
    out.pose_enc = out.pose_enc.to(torch::kFloat32);
    return out;
  }
  int rank() const { return group ? group->rank() : 0; }

  // Gradients and the batch's loss sums summed over the ranks.
  void AllReduce(MagmaLossValues* sum) {
    if (!group) return;
    // A parameter some rank's samples reached has a gradient everywhere
    // (zeros where they did not), as one process's batch would give it.
    torch::Tensor defined = torch::zeros({static_cast<int64_t>(params.size())}, torch::kFloat32);
    for (std::size_t i = 0; i < params.size(); ++i)
      if (params[i].second.grad().defined()) defined[static_cast<int64_t>(i)] = 1.0f;
    std::vector<torch::Tensor> flags = {defined};
    group->AllReduceSum(flags);
    std::vector<torch::Tensor> grads;
    for (std::size_t i = 0; i < params.size(); ++i) {
      if (flags[0][static_cast<int64_t>(i)].item<float>() == 0) continue;
      torch::Tensor& p = params[i].second;
      if (!p.grad().defined()) p.mutable_grad() = torch::zeros_like(p);
      grads.push_back(p.grad());
    }
    group->AllReduceSum(grads);
    std::vector<torch::Tensor> losses = {
        torch::tensor({sum->total, sum->reg, sum->pose, sum->geo}, torch::kFloat64)};
    group->AllReduceSum(losses);
    sum->total = losses[0][0].item<double>();
    sum->reg = losses[0][1].item<double>();
    sum->pose = losses[0][2].item<double>();
    sum->geo = losses[0][3].item<double>();
  }

  magma::MagmaInputs Inputs(const MagmaTrainSample& s) const {
    s.Check(config);
    const int64_t r = s.num_refs, n = s.num_new, v = r + n, res = s.res, g2 = config.num_tokens();
    magma::MagmaInputs in;
    in.ref_pts = nn::FromHost(s.ref_pts, {r, res, res, 3}, device);
    in.src_pts = nn::FromHost(s.src_pts, {n, res, res, 3}, device);
    in.vggt_tokens = nn::FromHost(s.vggt_tokens, {v, g2, config.vggt_dim}, device);
    in.pose_tokens = nn::FromHost(s.pose_tokens, {v, config.num_pose_tokens, config.vggt_dim}, device);
    in.salad_tokens = nn::FromHost(s.salad_tokens, {v, g2, config.salad_dim}, device);
    if (tails->enabled()) {
      magma::TailTokens t = tails->Forward(s);
      if (t.vggt.defined()) {
        in.vggt_tokens = t.vggt;
        in.pose_tokens = t.pose;
      }
      if (t.salad.defined()) in.salad_tokens = t.salad;
    }
    return in;
  }
};

MagmaTrainer::MagmaTrainer() : impl_(std::make_unique<Impl>()) {}
MagmaTrainer::~MagmaTrainer() = default;

std::unique_ptr<MagmaTrainer> MagmaTrainer::Create(const MagmaTrainOptions& options) {
  options.Check();
  std::unique_ptr<MagmaTrainer> t(new MagmaTrainer());
  Impl& impl = *t->impl_;
  impl.options = options;
  impl.config = options.config.empty() ? MagmaConfig{} : MagmaConfig::FromFile(options.config);
  impl.device = nn::OpenDevice(options.device, options.num_threads);
  torch::manual_seed(options.seed);
  impl.model = magma::MagmaModel(impl.config, torch::TensorOptions().dtype(torch::kFloat32).device(impl.device));
  if (!options.init_weights.empty()) {
    MAGIST3R_REQUIRE(std::filesystem::exists(options.init_weights), "--init-weights: file not found: ",
                     options.init_weights);
    auto file = SafetensorsFile::Open(options.init_weights);
    magma::LoadMagmaWeights(*impl.model, *file, magma::DetectMagmaPrefix(*file));
  } else {
    magma::RandomizeMagmaWeights(*impl.model, options.seed);
  }
  impl.model->train();
  impl.tails = std::make_unique<magma::BackboneTails>(options, impl.config.l2w_grid, impl.device);
  if (options.data_parallel.world_size > 1) {
    nn::DataParallelOptions d;
    d.world_size = options.data_parallel.world_size;
    d.rank = options.data_parallel.rank;
    d.master = options.data_parallel.master;
    d.timeout_seconds = options.data_parallel.timeout_seconds;
    impl.group = std::make_unique<nn::DataParallelGroup>(d);
    std::vector<torch::Tensor> weights;
    for (const auto& item : impl.model->named_parameters(true)) weights.push_back(item.value());
    impl.group->Broadcast(weights);
  }
  std::vector<torch::Tensor> tensors;
  // The port registers its parameters without gradients (inference); all of MAGMA trains.
  for (const auto& item : impl.model->named_parameters(true)) {
    item.value().requires_grad_(true);
    impl.params.emplace_back(item.key(), item.value());
    tensors.push_back(item.value());
  }
  for (const auto& [name, p] : impl.tails->parameters()) {
    impl.params.emplace_back(name, p);
    tensors.push_back(p);
  }
  impl.optimizer = std::make_unique<torch::optim::AdamW>(
      tensors, torch::optim::AdamWOptions(options.lr).weight_decay(options.weight_decay));
  return t;
}

std::unique_ptr<MagmaTrainer> MagmaTrainer::Resume(const std::string& path, const MagmaTrainOptions& options) {
  MAGIST3R_REQUIRE(std::filesystem::exists(path), "--resume: checkpoint not found: ", path);
  std::unique_ptr<SafetensorsFile> file;
  try {
    file = SafetensorsFile::Open(path);
  } catch (const Error& e) {
    ThrowError("--resume: ", path, " is not a readable checkpoint: ", e.what());
  }
  const auto& meta = file->metadata();
  const auto fmt = meta.find("format");
  MAGIST3R_REQUIRE(fmt != meta.end() && fmt->second == kFormat, "--resume: ", path,
                   " is not a MAGMA training checkpoint (metadata format '", kFormat,
                   "' missing; weights-only files go to --init-weights)");
  MagmaTrainOptions o = options;
  o.init_weights.clear();
  std::unique_ptr<MagmaTrainer> t = Create(o);
  Impl& impl = *t->impl_;
  const auto cfg = meta.find("config");
  MAGIST3R_REQUIRE(cfg != meta.end() && cfg->second == impl.config.ToJson(), "--resume: ", path,
                   " was written for another MAGMA configuration (its config: ",
                   cfg == meta.end() ? std::string("none") : cfg->second, "; this run's: ", impl.config.ToJson(), ")");
  const auto blocks = meta.find("backbone_blocks");
  const std::string written = blocks == meta.end() ? magma::BackboneTails::kNone : blocks->second;
  MAGIST3R_REQUIRE(written == impl.tails->Describe(), "--resume: ", path, " trained the backbones' blocks ", written,
                   "; this run trains ", impl.tails->Describe(),
                   " (--train-vggt-omega-blocks, --train-salad-blocks must be those of the run)");
  try {
    vggt::LoadWeights(*impl.model, *file, "model.", "MAGMA checkpoint", "", {"enc_blocks."});
  } catch (const Error& e) {
    ThrowError("--resume: ", path, ": ", e.what());
  }
  {
    torch::NoGradGuard no_grad;
    for (const auto& [name, p] : impl.tails->parameters()) {
      MAGIST3R_REQUIRE(file->Contains(name), "--resume: ", path, ": no tensor '", name, "'");
      p.copy_(nn::ToFloatTensor(file->Get(name, p.sizes().vec())).to(impl.device));
    }
  }
  auto& state = impl.optimizer->state();
  for (const auto& [name, p] : impl.params) {
    const std::string base = "optim." + name;
    if (!file->Contains(base + ".exp_avg")) continue;
    const std::vector<int64_t> shape = p.sizes().vec();
    auto read = [&](const std::string& key) {
      MAGIST3R_REQUIRE(file->Contains(key), "--resume: ", path, ": no tensor '", key, "'");
      std::vector<float> v = file->Get(key, shape).ToFloat();
      return torch::from_blob(v.data(), shape, torch::kFloat32).clone().to(impl.device);
    };
    auto st = std::make_unique<torch::optim::AdamWParamState>();
    st->exp_avg(read(base + ".exp_avg"));
    st->exp_avg_sq(read(base + ".exp_avg_sq"));
    MAGIST3R_REQUIRE(file->Contains(base + ".step"), "--resume: ", path, ": no tensor '", base, ".step'");
    st->step(file->Get(base + ".step", {1}).ToInt64()[0]);
    state[StateKey(p)] = std::move(st);
  }
  const auto step = meta.find("step");
  MAGIST3R_REQUIRE(step != meta.end(), "--resume: ", path, ": no 'step' in the metadata");
  try {
    impl.step = std::stoi(step->second);
  } catch (const std::exception&) {
    ThrowError("--resume: ", path, ": metadata step '", step->second, "' is not a number");
  }
  MAGIST3R_REQUIRE(impl.step >= 0, "--resume: ", path, ": negative step ", impl.step);
  return t;
}

double MagmaTrainer::LearningRate(int step) const {
  const MagmaTrainOptions& o = impl_->options;
  if (step < o.warmup_steps) return o.lr * (step + 1) / o.warmup_steps;
  const double span = std::max(1, o.total_steps - o.warmup_steps);
  const double progress = std::min(1.0, (step - o.warmup_steps) / span);
  const double lo = o.lr * o.min_lr_ratio;
  return lo + 0.5 * (o.lr - lo) * (1.0 + std::cos(M_PI * progress));
}

MagmaLossValues MagmaTrainer::Step(const std::vector<const MagmaTrainSample*>& batch) {
  Impl& impl = *impl_;
  MAGIST3R_REQUIRE(!batch.empty(), "MagmaTrainer::Step: empty batch");
  impl.model->train();
  impl.optimizer->zero_grad();
  MagmaLossValues sum;
  const double b = static_cast<double>(batch.size());
  for (std::size_t i = 0; i < batch.size(); ++i) {
    if (static_cast<int>(i % impl.world()) != impl.rank()) continue;  // another rank's share
    const MagmaTrainSample& s = *batch[i];
    const magma::MagmaOutput out = impl.Forward(s);
    const auto [j, k] = DrawPair(s, impl.options.seed, impl.step, static_cast<int>(i));
    const Terms t = ComputeTerms(s, out.pts3d, out.conf, out.pose_enc, j, k, impl.options);
    MAGIST3R_REQUIRE(std::isfinite(t.total.item<double>()), s.origin, ": the training loss is not finite at step ",
                     impl.step, " (reg ", t.reg.item<double>(), ", pose ", t.pose.item<double>(), ", geo ",
                     t.geo.item<double>(), ")");
    (t.total / b).backward();
    const MagmaLossValues v = ValuesOf(t);
    sum.total += v.total / b;
    sum.reg += v.reg / b;
    sum.pose += v.pose / b;
    sum.geo += v.geo / b;
  }
  impl.AllReduce(&sum);
  std::vector<torch::Tensor> tensors;
  for (const auto& [name, p] : impl.params)
    if (p.grad().defined()) tensors.push_back(p);
  sum.grad_norm = torch::nn::utils::clip_grad_norm_(tensors, impl.options.clip_grad_norm);
  sum.lr = LearningRate(impl.step);
  for (auto& group : impl.optimizer->param_groups())
    static_cast<torch::optim::AdamWOptions&>(group.options()).lr(sum.lr);
  impl.optimizer->step();
  ++impl.step;
  return sum;
}

MagmaLossValues MagmaTrainer::Evaluate(const std::vector<const MagmaTrainSample*>& samples) {
  Impl& impl = *impl_;
  MAGIST3R_REQUIRE(!samples.empty(), "MagmaTrainer::Evaluate: no samples");
  torch::NoGradGuard no_grad;
  impl.model->eval();
  MagmaLossValues sum;
  const double n = static_cast<double>(samples.size());
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const MagmaTrainSample& s = *samples[i];
    const magma::MagmaOutput out = impl.Forward(s);
    // Validation draws its pairs from the sample index only, the same at every step.
    const auto [j, k] = DrawPair(s, impl.options.seed, -1, static_cast<int>(i));
    const MagmaLossValues v = ValuesOf(ComputeTerms(s, out.pts3d, out.conf, out.pose_enc, j, k, impl.options));
    sum.total += v.total / n;
    sum.reg += v.reg / n;
    sum.pose += v.pose / n;
    sum.geo += v.geo / n;
  }
  impl.model->train();
  return sum;
}

void MagmaTrainer::Predict(const MagmaTrainSample& s, std::vector<float>* pts3d, std::vector<float>* conf,
                           std::vector<float>* pose_enc) {
  torch::NoGradGuard no_grad;
  impl_->model->eval();
  const magma::MagmaOutput out = impl_->Forward(s);
  impl_->model->train();
  auto flat = [](const torch::Tensor& t, std::vector<float>* v) {
    const torch::Tensor c = t.to(torch::kCPU, torch::kFloat32).contiguous();
    v->assign(c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
  };
  flat(out.pts3d, pts3d);
  flat(out.conf, conf);
  flat(out.pose_enc, pose_enc);
}

void MagmaTrainer::SaveCheckpoint(const std::string& path) const {
  const Impl& impl = *impl_;
  SafetensorsWriter w;
  auto add = [&](const std::string& name, const torch::Tensor& t) { nn::AddTensor(w, name, t); };
  nn::AddModule(w, *impl.model, "model.");
  for (const auto& [name, p] : impl.tails->parameters()) add(name, p);
  const auto& state = impl.optimizer->state();
  for (const auto& [name, p] : impl.params) {
    const auto it = state.find(StateKey(p));
    if (it == state.end()) continue;
    const auto& st = static_cast<const torch::optim::AdamWParamState&>(*it->second);
    add("optim." + name + ".exp_avg", st.exp_avg());
    add("optim." + name + ".exp_avg_sq", st.exp_avg_sq());
    w.AddI64("optim." + name + ".step", {1}, {st.step()});
  }
  w.SetMetadata("format", kFormat);
  w.SetMetadata("step", std::to_string(impl.step));
  w.SetMetadata("seed", std::to_string(impl.options.seed));
  w.SetMetadata("config", impl.config.ToJson());
  w.SetMetadata("backbone_blocks", impl.tails->Describe());
  nn::WriteAtomically(w, path);
}

void MagmaTrainer::SaveWeights(const std::string& path) const {
  SafetensorsWriter w;
  nn::AddModule(w, *impl_->model);
  w.SetMetadata("config", impl_->config.ToJson());
  w.SetMetadata("step", std::to_string(impl_->step));
  nn::WriteAtomically(w, path);
}

bool MagmaTrainer::TrainsBackbones() const { return impl_->tails->enabled(); }

void MagmaTrainer::SaveBackbones(const std::string& vggt_omega_path, const std::string& salad_path) const {
  MAGIST3R_REQUIRE(impl_->tails->enabled(), "SaveBackbones: no backbone block is trained");
  impl_->tails->SaveBackbones(vggt_omega_path, salad_path);
}

int MagmaTrainer::step() const { return impl_->step; }
const MagmaConfig& MagmaTrainer::config() const { return impl_->config; }
std::int64_t MagmaTrainer::num_parameters() const { return nn::NumParameters(*impl_->model); }
std::int64_t MagmaTrainer::num_trained_backbone_parameters() const {
  std::int64_t n = 0;
  for (const auto& [name, p] : impl_->tails->parameters()) n += p.numel();
  return n;
}

}  // namespace magist3r
