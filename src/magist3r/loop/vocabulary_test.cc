#include <cstdio>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "magist3r/testing/testing_scene.h"
#include "magist3r/loop/global_descriptor.h"
#include "magist3r/loop/orb_vocabulary.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

namespace fs = std::filesystem;

std::vector<std::vector<OrbDescriptor>> BoxRoomDescriptors(int frames, int step) {
  testing::BoxRoomOptions bo;
  bo.width = 320;
  bo.height = 240;
  const auto seq = testing::MakeBoxRoomSequence(bo);
  std::vector<std::vector<OrbDescriptor>> out;
  for (int f = 0; f < frames; f += step) out.push_back(ExtractOrb(seq->ReadRgb(f), OrbOptions()).descriptors);
  return out;
}

fs::path TempFile(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / "magist3r_loop_test";
  fs::create_directories(dir);
  return dir / name;
}

std::string ErrorOf(const std::string& path) {
  try {
    OrbVocabulary::Load(path);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(OrbFeatures, ExtractsDescriptorsOnTexturedImages) {
  const auto images = BoxRoomDescriptors(1, 1);
  EXPECT_GT(images[0].size(), 300u);
}

TEST(OrbVocabulary, TrainsATreeWithTfIdfBags) {
  const auto images = BoxRoomDescriptors(60, 6);
  VocabularyOptions vo;
  vo.branching = 6;
  vo.levels = 3;
  const OrbVocabulary voc = OrbVocabulary::Train(images, vo);
  EXPECT_GT(voc.NumWords(), 100);
  EXPECT_LE(voc.NumWords(), 216);
  EXPECT_EQ(voc.num_training_images(), images.size());
  const BowVector a = voc.Transform(images[0]);
  double sum = 0;
  for (const auto& [w, v] : a) {
    EXPECT_GT(v, 0);
    sum += v;
  }
  EXPECT_NEAR(sum, 1.0, 1e-5);
  EXPECT_NEAR(OrbVocabulary::Score(a, a), 1.0, 1e-5);
  // Neighbouring views are more alike than views of other walls.
  const double near = OrbVocabulary::Score(a, voc.Transform(images[1]));
  const double far = OrbVocabulary::Score(a, voc.Transform(images[8]));
  EXPECT_GT(near, far);
  EXPECT_GE(far, 0.0);
}

TEST(OrbVocabulary, SaveLoadRoundTrip) {
  const auto images = BoxRoomDescriptors(30, 10);
  VocabularyOptions vo;
  vo.branching = 5;
  vo.levels = 2;
  const OrbVocabulary voc = OrbVocabulary::Train(images, vo);
  const fs::path path = TempFile("roundtrip.bin");
  voc.Save(path.string());
  const OrbVocabulary back = OrbVocabulary::Load(path.string());
  EXPECT_TRUE(back == voc);
  EXPECT_EQ(back.Transform(images[1]), voc.Transform(images[1]));
}

TEST(OrbVocabulary, BadFilesAreErrorsNamingTheFile) {
  const auto images = BoxRoomDescriptors(20, 10);
  VocabularyOptions vo;
  vo.branching = 4;
  vo.levels = 2;
  const fs::path good = TempFile("good.bin");
  OrbVocabulary::Train(images, vo).Save(good.string());
  std::vector<char> bytes(fs::file_size(good));
  std::ifstream(good, std::ios::binary).read(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  auto write = [&](const std::string& name, const std::vector<char>& b) {
    const fs::path p = TempFile(name);
    std::ofstream(p, std::ios::binary).write(b.data(), static_cast<std::streamsize>(b.size()));
    return p.string();
  };

  const std::string missing = TempFile("does_not_exist.bin").string();
  EXPECT_NE(ErrorOf(missing).find(missing), std::string::npos);

  std::vector<char> truncated(bytes.begin(), bytes.begin() + bytes.size() / 2);
  const std::string t = write("truncated.bin", truncated);
  EXPECT_NE(ErrorOf(t).find(t), std::string::npos);
  EXPECT_NE(ErrorOf(t).find("truncated"), std::string::npos);

  std::vector<char> flipped = bytes;
  flipped[bytes.size() / 2] ^= 0x10;
  const std::string f = write("flipped.bin", flipped);
  EXPECT_NE(ErrorOf(f).find(f), std::string::npos);
  EXPECT_NE(ErrorOf(f).find("checksum"), std::string::npos);

  std::vector<char> magic = bytes;
  magic[0] = 'X';
  const std::string m = write("magic.bin", magic);
  EXPECT_NE(ErrorOf(m).find("bad magic"), std::string::npos);

  std::vector<char> version = bytes;
  version[8] = 7;
  const std::string v = write("version.bin", version);
  EXPECT_NE(ErrorOf(v).find("version 7"), std::string::npos);

  const std::string empty = write("empty.bin", {});
  EXPECT_NE(ErrorOf(empty).find(empty), std::string::npos);
}

TEST(OrbVocabulary, BadOptionsAreErrors) {
  VocabularyOptions vo;
  vo.branching = 1;
  EXPECT_THROW(vo.Check(), Error);
  vo = VocabularyOptions();
  vo.levels = 0;
  EXPECT_THROW(vo.Check(), Error);
  EXPECT_THROW(OrbVocabulary::Train({{}, {}}, VocabularyOptions()), Error);
}

TEST(GlobalDescriptor, ShippedVocabularyLoadsAndRanksViews) {
  GlobalDescriptorOptions o;
  o.vocabulary = MAGIST3R_SOURCE_DIR "/data/orb_vocabulary.bin";
  const auto d = CreateGlobalDescriptor(o);
  EXPECT_EQ(d->name(), "bow-orb");
  EXPECT_GT(d->dimension(), 1000);
  testing::BoxRoomOptions bo;
  bo.width = 320;
  bo.height = 240;
  const auto seq = testing::MakeBoxRoomSequence(bo);
  const DescriptorVector a = d->ComputeFromImage(seq->ReadRgb(20));
  const DescriptorVector b = d->ComputeFromImage(seq->ReadRgb(22));
  const DescriptorVector c = d->ComputeFromImage(seq->ReadRgb(55));
  EXPECT_NEAR(d->Score(a, a), 1.0, 1e-5);
  EXPECT_GT(d->Score(a, b), d->Score(a, c));
}

TEST(GlobalDescriptor, UnknownNameAndMissingVocabularyAreErrors) {
  GlobalDescriptorOptions o;
  o.name = "netvlad";
  try {
    CreateGlobalDescriptor(o);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--descriptor"), std::string::npos);
  }
  o = GlobalDescriptorOptions();
  o.vocabulary = "/nonexistent/voc.bin";
  try {
    CreateGlobalDescriptor(o);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/voc.bin"), std::string::npos);
  }
}

}  // namespace
}  // namespace magist3r
