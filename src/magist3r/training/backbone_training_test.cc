// Training the backbones' last blocks with MAGMA (MagmaTrainOptions::
// train_vggt_omega_blocks / train_salad_blocks) on merges of a generated
// scene, with magma-tiny and the small random VGGT-Omega and SALAD of
// data/*/parity as backbones: before any step the tail recomputes exactly
// the tokens the frozen backbones gave; steps move only the trained blocks
// and lower the loss; the backbones written load where the released ones do;
// resume continues the same run; mismatches are named.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "magist3r/io/safetensors.h"
#include "magist3r/nn/magma/magma_backbones.h"
#include "magist3r/nn/magma/magma_config.h"
#include "magist3r/nn/magma/magma_trainer.h"
#include "magist3r/testing/magma_merges.h"
#include "magist3r/training/magma_samples.h"
#include "magist3r/util/check.h"

namespace magist3r::training {
namespace {

using ::testing::HasSubstr;

const std::string kData = testing::SourceData();

MagmaBackbonesOptions DevBackbones() {
  MagmaBackbonesOptions bo = testing::TinyBackbones();
  bo.num_threads = 2;
  return bo;
}

// Merges of 4 references and 4 new views, with the tokens that enter the
// last `vggt_blocks` / `salad_blocks` blocks kept.
std::vector<MagmaTrainSample> Samples(int vggt_blocks, int salad_blocks, int count) {
  MagmaBackbonesOptions bo = DevBackbones();
  bo.tail_vggt_omega_blocks = vggt_blocks;
  bo.tail_salad_blocks = salad_blocks;
  return testing::TinyMerges(bo, 4, 4, count, 5);
}

MagmaTrainOptions TailOptions(int vggt_blocks, int salad_blocks) {
  const MagmaBackbonesOptions bo = DevBackbones();
  MagmaTrainOptions o;
  o.config = kData + "magma/magma_tiny.json";
  o.vggt_omega_weights = bo.vggt_omega_weights;
  o.vggt_omega_config = bo.vggt_omega_config;
  o.salad_weights = bo.salad_weights;
  o.salad_config = bo.salad_config;
  o.train_vggt_omega_blocks = vggt_blocks;
  o.train_salad_blocks = salad_blocks;
  o.lr = 1e-3;
  o.warmup_steps = 1;
  o.total_steps = 20;
  o.num_threads = 2;
  o.seed = 3;
  return o;
}

std::vector<const MagmaTrainSample*> Pointers(const std::vector<MagmaTrainSample>& s) {
  std::vector<const MagmaTrainSample*> p;
  for (const auto& x : s) p.push_back(&x);
  return p;
}

double MaxAbsDiff(const std::vector<float>& a, const std::vector<float>& b) {
  EXPECT_EQ(a.size(), b.size());
  double m = 0;
  for (std::size_t i = 0; i < std::min(a.size(), b.size()); ++i) m = std::max(m, std::abs(double(a[i]) - b[i]));
  return m;
}

// The shared fixture: samples with both tails kept (2 VGGT-Omega blocks of
// the dev model's 5, 1 SALAD block of its DINOv2's 3).
const std::vector<MagmaTrainSample>& TailSamples() {
  static const std::vector<MagmaTrainSample> s = Samples(2, 1, 3);
  return s;
}

TEST(MagmaBackboneTraining, BeforeAnyStepTheTailGivesTheFrozenBackbonesTokens) {
  const std::vector<MagmaTrainSample>& samples = TailSamples();
  ASSERT_EQ(samples.size(), 3u);
  const MagmaTrainSample& s = samples[0];
  EXPECT_FALSE(s.vggt_pre_tail.empty());
  EXPECT_FALSE(s.salad_pre_tail.empty());
  EXPECT_EQ(s.patch_h, 14);  // 224 px, VGGT-Omega's patch 16
  // Same MAGMA initialisation: with the tails untrained, MAGMA sees the
  // tokens the samples hold, so its outputs agree with a frozen run's.
  auto frozen = MagmaTrainer::Create(TailOptions(0, 0));
  auto tails = MagmaTrainer::Create(TailOptions(2, 1));
  EXPECT_FALSE(frozen->TrainsBackbones());
  EXPECT_TRUE(tails->TrainsBackbones());
  std::vector<float> p0, c0, e0, p1, c1, e1;
  frozen->Predict(s, &p0, &c0, &e0);
  tails->Predict(s, &p1, &c1, &e1);
  double scale = 0;
  for (float x : p0) scale = std::max(scale, double(std::abs(x)));
  const double same_grouping = MaxAbsDiff(p0, p1);
  EXPECT_LT(same_grouping, 1e-5 * scale);
  EXPECT_LT(MaxAbsDiff(e0, e1), 1e-5);

  // The references and the new views are two forward passes: one pass over
  // all eight views (inter-frame attention across both) gives other tokens,
  // which the tail must not reproduce. Those are the samples' pre-tail
  // tokens put through the tail as if all were references.
  MagmaTrainSample one_pass = s;
  one_pass.num_refs = s.num_views() - 1;
  one_pass.num_new = 1;
  MagmaTrainSample split = s;
  split.num_refs = s.num_views() - 1;
  split.num_new = 1;
  split.ref_pts.resize(static_cast<std::size_t>(split.num_refs) * s.res * s.res * 3, 0.0f);
  split.src_pts.resize(static_cast<std::size_t>(s.res) * s.res * 3, 0.0f);
  one_pass.ref_pts = split.ref_pts;
  one_pass.src_pts = split.src_pts;
  // Frozen: the stored tokens (two passes); tails: the tail over 7 + 1 views.
  frozen->Predict(split, &p0, &c0, &e0);
  tails->Predict(one_pass, &p1, &c1, &e1);
  EXPECT_GT(MaxAbsDiff(p0, p1), 1e-4 * scale) << "the grouping of the tail's passes does not matter; with the "
                                                  "samples' grouping: " << same_grouping;
}

TEST(MagmaBackboneTraining, StepsMoveOnlyTheTrainedBlocksAndLowerTheLoss) {
  const std::vector<MagmaTrainSample>& samples = TailSamples();
  const std::vector<const MagmaTrainSample*> batch = Pointers(samples);
  auto trainer = MagmaTrainer::Create(TailOptions(2, 1));
  const MagmaLossValues before = trainer->Evaluate(batch);
  for (int i = 0; i < 12; ++i) trainer->Step(batch);
  const MagmaLossValues after = trainer->Evaluate(batch);
  EXPECT_LT(after.total, before.total - 0.1 * std::abs(before.total)) << before.total << " -> " << after.total;

  const std::string dir = ::testing::TempDir() + "/magma_backbone_training";
  std::filesystem::create_directories(dir);
  trainer->SaveBackbones(dir + "/vggt_omega.safetensors", dir + "/salad.safetensors");
  // Only the trained blocks differ from the checkpoints the run started from.
  const MagmaBackbonesOptions bo = DevBackbones();
  auto check = [](const std::string& original, const std::string& trained, const std::string& prefix,
                  const std::vector<std::string>& moved) {
    auto a = SafetensorsFile::Open(original), b = SafetensorsFile::Open(trained);
    int changed = 0, same = 0;
    for (const std::string& name : b->Names()) {
      const std::string key = prefix + name;
      ASSERT_TRUE(a->Contains(key)) << name;
      const bool in_tail = std::any_of(moved.begin(), moved.end(), [&](const std::string& m) {
        return name.rfind(m, 0) == 0;
      });
      const double d = MaxAbsDiff(a->Get(key).ToFloat(), b->Get(name).ToFloat());
      if (in_tail) {
        changed += d > 0;
      } else {
        EXPECT_EQ(d, 0.0) << name << " moved but is not trained";
        ++same;
      }
    }
    EXPECT_GT(changed, 10) << trained;
    EXPECT_GT(same, 10) << trained;
  };
  auto omega = SafetensorsFile::Open(bo.vggt_omega_weights);
  const std::string omega_prefix = omega->Contains("w.aggregator.camera_token") ? "w." : "";
  check(bo.vggt_omega_weights, dir + "/vggt_omega.safetensors", omega_prefix,
        {"aggregator.frame_blocks.3.", "aggregator.frame_blocks.4.", "aggregator.inter_frame_blocks.3.",
         "aggregator.inter_frame_blocks.4."});
  auto salad = SafetensorsFile::Open(bo.salad_weights);
  const std::string salad_prefix = salad->Contains("w.backbone.model.cls_token") ? "w." : "";
  const int salad_depth = 3;  // data/salad/parity/dev.json
  check(bo.salad_weights, dir + "/salad.safetensors", salad_prefix,
        {"backbone.model.blocks." + std::to_string(salad_depth - 1) + ".", "backbone.model.norm."});

  // The backbones written load as the released files do, and give other tokens.
  MagmaBackbonesOptions tuned = bo;
  tuned.vggt_omega_weights = dir + "/vggt_omega.safetensors";
  tuned.salad_weights = dir + "/salad.safetensors";
  auto original = MagmaBackbones::Create(bo), trained = MagmaBackbones::Create(tuned);
  std::vector<float> images(2 * 3 * 224 * 224);
  for (std::size_t i = 0; i < images.size(); ++i) images[i] = static_cast<float>((i * 7919) % 255) / 255.0f;
  const BackboneFeatures f0 = original->Run(images, 2, 224, 224), f1 = trained->Run(images, 2, 224, 224);
  EXPECT_GT(MaxAbsDiff(f0.vggt_tokens, f1.vggt_tokens), 1e-4);
  EXPECT_GT(MaxAbsDiff(f0.salad_tokens, f1.salad_tokens), 1e-4);
}

TEST(MagmaBackboneTraining, ResumeContinuesTheRunAndMismatchesAreNamed) {
  const std::vector<MagmaTrainSample>& samples = TailSamples();
  const std::vector<const MagmaTrainSample*> batch = Pointers(samples);
  const std::string dir = ::testing::TempDir() + "/magma_backbone_resume";
  std::filesystem::create_directories(dir);
  auto straight = MagmaTrainer::Create(TailOptions(2, 1));
  straight->Step(batch);
  straight->SaveCheckpoint(dir + "/ckpt.safetensors");
  const MagmaLossValues next = straight->Step(batch);
  straight->SaveBackbones(dir + "/o1.safetensors", dir + "/s1.safetensors");
  auto resumed = MagmaTrainer::Resume(dir + "/ckpt.safetensors", TailOptions(2, 1));
  const MagmaLossValues again = resumed->Step(batch);
  resumed->SaveBackbones(dir + "/o2.safetensors", dir + "/s2.safetensors");
  EXPECT_EQ(again.total, next.total);
  for (const auto& [x, y] : {std::pair<std::string, std::string>{"o1", "o2"}, {"s1", "s2"}}) {
    auto a = SafetensorsFile::Open(dir + "/" + x + ".safetensors"), b = SafetensorsFile::Open(dir + "/" + y + ".safetensors");
    for (const std::string& name : a->Names()) EXPECT_EQ(a->Get(name).ToFloat(), b->Get(name).ToFloat()) << name;
  }
  // Another number of trained blocks than the checkpoint's.
  try {
    MagmaTrainer::Resume(dir + "/ckpt.safetensors", TailOptions(1, 1));
    FAIL() << "resumed with another tail";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("trained the backbones' blocks vggt_omega_blocks=2 salad_blocks=1"));
    EXPECT_THAT(e.what(), HasSubstr("this run trains vggt_omega_blocks=1 salad_blocks=1"));
  }
}

TEST(MagmaBackboneTraining, BadTailsAreNamed) {
  auto error_of = [](const MagmaTrainOptions& o) {
    try {
      MagmaTrainer::Create(o);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_THAT(error_of(TailOptions(6, 0)), HasSubstr("--train-vggt-omega-blocks 6: VGGT-Omega's aggregator has 5"));
  EXPECT_THAT(error_of(TailOptions(0, 4)), HasSubstr("--train-salad-blocks 4: SALAD's DINOv2 has 3"));
  EXPECT_THAT(error_of(TailOptions(-1, 0)), HasSubstr("must be >= 0"));
  MagmaTrainOptions no_weights = TailOptions(1, 0);
  no_weights.vggt_omega_weights.clear();
  EXPECT_THAT(error_of(no_weights), HasSubstr("needs the VGGT-Omega weights (--vggt-omega-weights)"));
  // Samples prepared without the tail's tokens.
  MagmaTrainSample plain = TailSamples()[0];
  plain.vggt_pre_tail.clear();
  auto trainer = MagmaTrainer::Create(TailOptions(2, 1));
  try {
    trainer->Step({&plain});
    FAIL() << "a sample without pre-tail tokens was trained on";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("vggt_pre_tail has 0 values"));
    EXPECT_THAT(e.what(), HasSubstr(plain.origin));
  }
}

}  // namespace
}  // namespace magist3r::training
