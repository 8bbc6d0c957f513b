// The MAGMA port against the reference (ZoranGong/magist3r d28279d8) on the
// vectors of scripts/make_magma_vectors.py (data/magma/parity/): every output
// within 1e-4 relative error; the released model's names and shapes
// (data/magma/magma_state_dict.tsv); the configuration and the loader's errors.
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <torch/torch.h>

#include "magist3r/io/safetensors.h"
#include "magist3r/nn/magma/magma_backbones.h"
#include "magist3r/nn/magma/magma_config.h"
#include "magist3r/nn/magma/magma_model.h"
#include "magist3r/nn/magma/magma_runner.h"
#include "magist3r/nn/parity_testing.h"
#include "magist3r/util/check.h"

namespace magist3r::magma {
namespace {

using nn_testing::ReadStateDictTsv;
using nn_testing::RelativeError;
using nn_testing::ShapeOnlyOptions;
using nn_testing::ToTensor;
using ::testing::HasSubstr;
using ::testing::Not;

const std::string kData = std::string(MAGIST3R_SOURCE_DIR) + "/data/magma/";
const std::string kParity = kData + "parity/";
constexpr double kTolerance = 1e-4;

std::string ConfigError(const std::string& text) {
  try {
    MagmaConfig::FromJsonText(text, "test.json");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(MagmaConfig, DefaultsAreTheReleasedModelAndEveryKeyIsRead) {
  const MagmaConfig d;
  EXPECT_EQ(d.patch, 16);
  EXPECT_EQ(d.dec_dim, 768);
  EXPECT_EQ(d.dec_depth, 12);
  EXPECT_EQ(d.num_tokens(), 196);
  EXPECT_EQ(d.num_pose_tokens, 17);
  EXPECT_EQ(d.pose_head.dim_in, 2048);
  const MagmaConfig c = MagmaConfig::FromFile(kParity + "dev.json");
  EXPECT_EQ(c.patch, 8);
  EXPECT_EQ(c.enc_dim, 24);
  EXPECT_EQ(c.dec_dim, 32);
  EXPECT_EQ(c.dec_depth, 2);
  EXPECT_EQ(c.dec_heads, 2);
  EXPECT_EQ(c.l2w_res, 32);
  EXPECT_EQ(c.l2w_grid, 4);
  EXPECT_EQ(c.num_pose_tokens, 3);
  EXPECT_EQ(c.vggt_dim, 40);
  EXPECT_EQ(c.salad_dim, 24);
  EXPECT_EQ(c.pose_head.dim_in, 32);
  // What ToJson writes reads back the same.
  EXPECT_EQ(MagmaConfig::FromJsonText(c.ToJson(), "round trip").ToJson(), c.ToJson());
  // Absent keys keep the released values.
  EXPECT_EQ(MagmaConfig::FromJsonText(R"({"dec_depth": 2})", "t").dec_dim, 768);
}

TEST(MagmaConfig, BadFieldsAreNamed) {
  EXPECT_THAT(ConfigError(R"({"dec_dims": 32})"), HasSubstr("unknown MAGMA config field 'dec_dims'"));
  EXPECT_THAT(ConfigError(R"({"pose_head": {"depth": 2}})"), HasSubstr("'pose_head.depth'"));
  EXPECT_THAT(ConfigError(R"({"pose_head": 3})"), HasSubstr("'pose_head' must be an object"));
  EXPECT_THAT(ConfigError(R"({"dec_depth": 2.5})"), HasSubstr("'dec_depth' has the wrong type"));
  EXPECT_THAT(ConfigError(R"({"l2w_res": 200})"), HasSubstr("l2w_res (200) must be l2w_grid (14) times patch (16)"));
  EXPECT_THAT(ConfigError(R"({"dec_heads": 7})"), HasSubstr("multiple of dec_heads"));
  EXPECT_THAT(ConfigError(R"({"dec_dim": 24, "dec_heads": 4})"), HasSubstr("multiple of 4"));
  EXPECT_THAT(ConfigError(R"({"pose_head": {"dim_in": 40}})"), HasSubstr("multiple of 16"));
  EXPECT_THAT(ConfigError(R"({"vggt_dim": 0})"), HasSubstr("vggt_dim must be in [1, 8192]"));
  EXPECT_THAT(ConfigError("[1]"), HasSubstr("must be a JSON object"));
  EXPECT_THAT(ConfigError("{"), HasSubstr("not valid JSON"));
  for (const std::string& e : {ConfigError(R"({"x": 1})"), ConfigError(R"({"dec_heads": 7})")})
    EXPECT_THAT(e, HasSubstr("test.json"));
}

TEST(MagmaStructure, TheReleasedModelHasTheCheckpointsNamesAndShapes) {
  const auto want = ReadStateDictTsv(kData + "magma_state_dict.tsv");
  ASSERT_EQ(want.size(), 694u);
  MagmaModel model(MagmaConfig{}, ShapeOnlyOptions());
  const auto got = vggt_omega::StateDictShapes(*model);
  EXPECT_EQ(got.size(), want.size());
  for (const auto& [name, shape] : got) {
    auto it = want.find(name);
    if (it == want.end()) {
      ADD_FAILURE() << "not in the released state_dict: " << name;
      continue;
    }
    EXPECT_EQ(shape, it->second) << name;
  }
  std::int64_t values = 0;
  for (const auto& [name, shape] : got) {
    std::int64_t n = 1;
    for (auto d : shape) n *= d;
    values += n;
  }
  EXPECT_EQ(values, 444869129);  // as the reference counts
}

class MagmaParity : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    file_ = SafetensorsFile::Open(kParity + "dev.safetensors").release();
    model_ = new MagmaModel(MagmaConfig::FromFile(kParity + "dev.json"), torch::TensorOptions());
    LoadMagmaWeights(**model_, *file_, DetectMagmaPrefix(*file_));
    (*model_)->eval();
  }
  static void TearDownTestSuite() {
    delete model_;
    delete file_;
  }
  static MagmaInputs Inputs(const std::string& c) {
    MagmaInputs in;
    in.ref_pts = ToTensor(file_->Get("in." + c + ".ref_pts"));
    in.src_pts = ToTensor(file_->Get("in." + c + ".src_pts"));
    in.vggt_tokens = ToTensor(file_->Get("in." + c + ".vggt_tokens"));
    in.pose_tokens = ToTensor(file_->Get("in." + c + ".pose_tokens"));
    in.salad_tokens = ToTensor(file_->Get("in." + c + ".salad_tokens"));
    return in;
  }
  void Check(const std::string& key, const torch::Tensor& got) {
    nn_testing::ExpectMatchesReference(*file_, key, got, kTolerance);
  }
  static SafetensorsFile* file_;
  static MagmaModel* model_;
};
SafetensorsFile* MagmaParity::file_ = nullptr;
MagmaModel* MagmaParity::model_ = nullptr;

TEST_F(MagmaParity, EveryOutputMatchesTheReference) {
  torch::NoGradGuard no_grad;
  for (const std::string c : {"case0", "case1"}) {
    const MagmaOutput out = (*model_)->forward(Inputs(c));
    Check("out." + c + ".pts3d", out.pts3d);
    Check("out." + c + ".conf", out.conf);
    Check("out." + c + ".pose_enc", out.pose_enc);
    EXPECT_GE(out.conf.min().item<double>(), 1.0);
  }
}

TEST_F(MagmaParity, TheResultDependsOnTheOtherSideAndOnItsOrderOnlyThroughIt) {
  // Sensitivity: the references' outputs change when a new view changes
  // (cross-attention), so a port that ignored one stack fails here too.
  torch::NoGradGuard no_grad;
  MagmaInputs in = Inputs("case0");
  const MagmaOutput base = (*model_)->forward(in);
  in.src_pts = in.src_pts * 1.5;
  const MagmaOutput moved = (*model_)->forward(in);
  EXPECT_GT(RelativeError(moved.pts3d.narrow(0, 0, 2), base.pts3d.narrow(0, 0, 2)), 1e-3);
  // Swapping two new views (tokens and points together) swaps their outputs
  // and leaves the references' (the max over views is order-free).
  MagmaInputs sw = Inputs("case0");
  const std::vector<int64_t> order = {0, 1, 3, 2, 4};
  const torch::Tensor idx = torch::tensor(order);
  sw.src_pts = sw.src_pts.index_select(0, torch::tensor(std::vector<int64_t>{1, 0, 2}));
  sw.vggt_tokens = sw.vggt_tokens.index_select(0, idx);
  sw.pose_tokens = sw.pose_tokens.index_select(0, idx);
  sw.salad_tokens = sw.salad_tokens.index_select(0, idx);
  const MagmaOutput swapped = (*model_)->forward(sw);
  EXPECT_LT(RelativeError(swapped.pts3d.index_select(0, idx), base.pts3d), 1e-5);
}

TEST_F(MagmaParity, InputsOfTheWrongShapeAreNamed) {
  MagmaInputs in = Inputs("case1");
  in.salad_tokens = in.salad_tokens.narrow(2, 0, 10);
  try {
    (*model_)->forward(in);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("MAGMA input salad_tokens must be [2, 16, 24], got [2, 16, 10]"));
  }
  in = Inputs("case1");
  in.src_pts = in.src_pts.narrow(0, 0, 0);
  EXPECT_THROW((*model_)->forward(in), Error);
}

// make_magma_vectors.formula_values: sin(0.61803 i + phase(name)) over the
// flat index, in double, scaled by the kind of tensor, then float.
uint64_t Fnv1a64(const std::string& s) {
  uint64_t h = 0xCBF29CE484222325ull;
  for (unsigned char c : s) h = (h ^ c) * 0x100000001B3ull;
  return h;
}

torch::Tensor FormulaValues(const std::string& name, const std::vector<int64_t>& shape, const std::string& kind) {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  const double phase = static_cast<double>(Fnv1a64(name) % 10007) / 10007.0 * 2 * M_PI;
  // As the script computes it: torch's float64 sin of the same arguments.
  torch::Tensor t = torch::sin(torch::arange(n, torch::kFloat64) * 0.61803 + phase);
  if (kind == "gamma") t = 0.3 + 0.1 * t;
  else if (kind == "norm") t = 1 + 0.1 * t;
  else if (kind == "bias") t = 0.02 * t;
  else if (kind == "embed") t = 0.5 * t;
  else if (kind == "weight") t = t * std::sqrt(3.0 / static_cast<double>(n / shape[0]));
  torch::Tensor out = t.to(torch::kFloat32);
  return out.reshape(shape);
}

std::string ParameterKind(const std::string& name, const torch::Tensor& t) {
  const std::string leaf = name.substr(name.rfind('.') + 1);
  if (leaf == "gamma") return "gamma";
  if (t.dim() == 1 && leaf == "weight") return "norm";
  if (leaf.size() >= 4 && leaf.compare(leaf.size() - 4, 4, "bias") == 0) return "bias";
  if (leaf == "pose_pos_embed" || leaf == "void_pe_token") return "embed";
  return "weight";
}

// The released widths and depths, which are too big to commit as weights:
// the weights and inputs are formulas of their names, computed here and in
// the vector script alike; the reference's outputs are stored (maps at every
// 7th pixel).
TEST(MagmaParityReal, TheReleasedWidthsMatchTheReferenceWithFormulaWeights) {
  torch::NoGradGuard no_grad;
  MagmaModel model(MagmaConfig{}, torch::TensorOptions());
  RandomizeMagmaWeights(*model, 0);  // the bias masks
  for (auto& item : model->named_parameters(true))
    item.value().copy_(FormulaValues(item.key(), item.value().sizes().vec(), ParameterKind(item.key(), item.value())));
  MagmaInputs in;
  in.ref_pts = FormulaValues("in.ref_pts", {2, 224, 224, 3}, "raw");
  in.src_pts = FormulaValues("in.src_pts", {2, 224, 224, 3}, "raw") + torch::tensor({0.0f, 0.0f, 1.5f});
  in.vggt_tokens = FormulaValues("in.vggt_tokens", {4, 196, 2048}, "raw");
  in.pose_tokens = FormulaValues("in.pose_tokens", {4, 17, 2048}, "raw");
  in.salad_tokens = FormulaValues("in.salad_tokens", {4, 196, 768}, "raw");
  const MagmaOutput out = model->forward(in);
  auto file = SafetensorsFile::Open(kParity + "real.safetensors");
  using torch::indexing::None;
  using torch::indexing::Slice;
  const std::pair<const char*, torch::Tensor> outputs[] = {
      {"out.real.pts3d_sub", out.pts3d.index({Slice(), Slice(None, None, 7), Slice(None, None, 7)})},
      {"out.real.conf_sub", out.conf.index({Slice(), Slice(None, None, 7), Slice(None, None, 7)})},
      {"out.real.pose_enc", out.pose_enc}};
  for (const auto& [key, got] : outputs) nn_testing::ExpectMatchesReference(*file, key, got, kTolerance);
}

// The release's Backbones (backbones.py) around the small VGGT-Omega and SALAD
// of their parity data, on 416x416 formula images: every output MAGMA and the
// official pipeline read, against Backbones.forward
// (make_magma_vectors.py --backbones).
TEST(MagmaBackbones, TheReleasesBackbonesPathMatchesTheReference) {
  const std::string data = std::string(MAGIST3R_SOURCE_DIR) + "/data/";
  MagmaBackbonesOptions o;
  o.vggt_omega_weights = data + "vggt_omega/parity/dev.safetensors";
  o.vggt_omega_config = data + "vggt_omega/parity/dev.json";
  o.salad_weights = data + "salad/parity/dev.safetensors";
  o.salad_config = data + "salad/parity/dev.json";
  auto backbones = MagmaBackbones::Create(o);
  const torch::Tensor images = (0.5 + 0.5 * FormulaValues("in.backbones.images", {2, 3, 416, 416}, "raw")).contiguous();
  const BackboneFeatures f =
      backbones->Run(std::vector<float>(images.data_ptr<float>(), images.data_ptr<float>() + images.numel()), 2, 416, 416);
  auto file = SafetensorsFile::Open(kParity + "backbones.safetensors");
  auto tensor = [](const std::vector<float>& v, std::vector<int64_t> shape) {
    return torch::tensor(v).reshape(shape);
  };
  using torch::indexing::None;
  using torch::indexing::Slice;
  const auto sub = [](const torch::Tensor& t) { return t.index({Slice(), Slice(None, None, 7), Slice(None, None, 7)}); };
  const int64_t g2 = f.grid * f.grid;
  ASSERT_EQ(f.res, 224);
  ASSERT_EQ(f.grid, 14);
  nn_testing::ExpectMatchesReference(*file, "out.vggt_tokens", tensor(f.vggt_tokens, {2, g2, f.vggt_dim}), kTolerance);
  nn_testing::ExpectMatchesReference(*file, "out.pose_tokens", tensor(f.pose_tokens, {2, f.num_pose_tokens, f.vggt_dim}),
                                     kTolerance);
  nn_testing::ExpectMatchesReference(*file, "out.cam_points_sub", sub(tensor(f.cam_points, {2, 224, 224, 3})), kTolerance);
  nn_testing::ExpectMatchesReference(*file, "out.world_points_sub", sub(tensor(f.world_points, {2, 224, 224, 3})),
                                     kTolerance);
  nn_testing::ExpectMatchesReference(*file, "out.depth_conf_sub", sub(tensor(f.depth_conf, {2, 224, 224})), kTolerance);
  std::vector<float> c2w(f.c2w.begin(), f.c2w.end());
  nn_testing::ExpectMatchesReference(*file, "out.vggt_c2w", tensor(c2w, {2, 4, 4}), kTolerance);
  nn_testing::ExpectMatchesReference(*file, "out.pose_enc", tensor(f.pose_enc, {2, 9}), kTolerance);
  nn_testing::ExpectMatchesReference(*file, "out.salad_tokens", tensor(f.salad_tokens, {2, g2, f.salad_dim}), kTolerance);
  nn_testing::ExpectMatchesReference(*file, "out.global_descriptor", tensor(f.descriptor, {2, f.descriptor_dim}),
                                     kTolerance);
}

std::string LoadError(MagmaModelImpl& model, const SafetensorsFile& file, const std::string& prefix) {
  try {
    LoadMagmaWeights(model, file, prefix);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(MagmaWeights, WrongOrPartialCheckpointsAreListedAndEncoderBlocksSkipped) {
  auto file = SafetensorsFile::Open(kParity + "dev.safetensors");
  MagmaModel big(MagmaConfig{}, ShapeOnlyOptions());
  std::string msg = LoadError(*big, *file, "w.");
  EXPECT_THAT(msg, HasSubstr("MAGMA weights"));
  EXPECT_THAT(msg, HasSubstr("do not match the model configuration"));
  EXPECT_THAT(msg, HasSubstr("void_pe_token: file [1, 1, 32], model [1, 1, 768]"));
  EXPECT_THAT(msg, HasSubstr("convert_magma_checkpoint.py"));

  // The checkpoint as released: no prefix, the unused enc_blocks.* present
  // (skipped), one tensor missing, one of the wrong shape, one unexpected.
  const std::string partial = ::testing::TempDir() + "/magma_partial.safetensors";
  {
    SafetensorsWriter writer;
    for (const auto& [name, view] : file->tensors()) {
      if (name.rfind("w.", 0) != 0 || name == "w.ponit_embedder.bias") continue;
      std::vector<int64_t> shape = view.shape;
      if (name == "w.dec_norm.bias") shape = {2, 16};
      writer.AddF32(name.substr(2), shape, view.ToFloat());
    }
    writer.AddF32("enc_blocks.0.attn.qkv.weight", {72, 24}, std::vector<float>(72 * 24, 0.5f));
    writer.AddF32("mv_dec_blocks1.7.norm1.weight", {32}, std::vector<float>(32, 1.0f));
    writer.Write(partial);
  }
  auto pfile = SafetensorsFile::Open(partial);
  EXPECT_EQ(DetectMagmaPrefix(*pfile), "");
  MagmaModel model(MagmaConfig::FromFile(kParity + "dev.json"), torch::TensorOptions());
  msg = LoadError(*model, *pfile, "");
  EXPECT_THAT(msg, HasSubstr("missing (1):\n    ponit_embedder.bias [32]"));
  EXPECT_THAT(msg, HasSubstr("wrong shape (1):\n    dec_norm.bias: file [2, 16], model [32]"));
  EXPECT_THAT(msg, HasSubstr("unexpected (1):\n    mv_dec_blocks1.7.norm1.weight [32]"));
  EXPECT_THAT(msg, Not(HasSubstr("enc_blocks.0")));  // skipped, as load_model does
  std::remove(partial.c_str());

  const std::string other = ::testing::TempDir() + "/not_magma.safetensors";
  {
    SafetensorsWriter writer;
    writer.AddF32("aggregator.camera_token", {1}, std::vector<float>{1});
    writer.Write(other);
  }
  try {
    DetectMagmaPrefix(*SafetensorsFile::Open(other));
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("does not look like MAGMA weights"));
    EXPECT_THAT(e.what(), HasSubstr("magist3r.pth"));
  }
  std::remove(other.c_str());
}

TEST(MagmaRunner, RunsTheDevWeightsThroughTheTorchFreeApi) {
  MagmaRunnerOptions o;
  o.weights = kParity + "dev.safetensors";
  o.config = kParity + "dev.json";
  auto runner = MagmaRunner::Create(o);
  auto file = SafetensorsFile::Open(o.weights);
  MagmaInput in;
  in.num_refs = 1;
  in.num_new = 1;
  in.ref_pts = file->Get("in.case1.ref_pts").ToFloat();
  in.src_pts = file->Get("in.case1.src_pts").ToFloat();
  in.vggt_tokens = file->Get("in.case1.vggt_tokens").ToFloat();
  in.pose_tokens = file->Get("in.case1.pose_tokens").ToFloat();
  in.salad_tokens = file->Get("in.case1.salad_tokens").ToFloat();
  const MagmaResult r = runner->Run(in);
  ASSERT_EQ(r.num_views, 2);
  const std::vector<float> want = file->Get("out.case1.pose_enc").ToFloat();
  ASSERT_EQ(r.pose_enc.size(), want.size());
  for (std::size_t i = 0; i < want.size(); ++i) EXPECT_NEAR(r.pose_enc[i], want[i], 1e-4 * (1 + std::fabs(want[i])));
  in.salad_tokens.pop_back();
  try {
    runner->Run(in);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("MAGMA input salad_tokens"));
  }
  MagmaRunnerOptions none;
  try {
    MagmaRunner::Create(none);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("--weights"));
    EXPECT_THAT(e.what(), HasSubstr("convert_magma_checkpoint.py"));
  }
}

}  // namespace
}  // namespace magist3r::magma
