// The vggt source on the small dev weights of data/vggt/parity (the real
// checkpoint format and structure with small sizes).
#include <cmath>

#include <gtest/gtest.h>

#include "magist3r/frontend/source_factory.h"
#include "magist3r/testing/testing_scene.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

// The parity vectors made by scripts/make_vggt_vectors.py (data/vggt/README.md).
const std::string kParity = std::string(MAGIST3R_SOURCE_DIR) + "/data/vggt/parity/";

TEST(VggtSource, PredictsAWindowWithTheDevWeights) {
  PointMapSourceOptions o;
  o.name = "vggt";
  o.vggt.weights = kParity + "dev.safetensors";
  o.vggt.config = kParity + "dev.json";
  auto source = CreatePointMapSource(o);
  EXPECT_TRUE(source->ThreadSafe());
  EXPECT_FALSE(source->NeedsDepth());
  testing::BoxRoomOptions ro;
  ro.width = 160;
  ro.height = 120;
  const auto seq = testing::MakeBoxRoomSequence(ro);
  WindowInput in;
  in.sequence = seq.get();
  in.frames = {0, 3};
  for (int f : in.frames) in.rgb.push_back(seq->ReadRgb(f));
  const WindowPrediction p = source->Predict(in);
  ASSERT_EQ(p.frames.size(), 2u);
  EXPECT_FALSE(p.metric_scale);
  for (const FramePrediction& f : p.frames) {
    EXPECT_EQ(f.depth.width, 518);  // crop mode: width 518, height a multiple of 14
    EXPECT_EQ(f.depth.height % 14, 0);
    EXPECT_EQ(f.confidence.width, f.depth.width);
    EXPECT_EQ(f.rgb.width, f.depth.width);
    EXPECT_EQ(f.point_map.size(), f.depth.data.size());
    for (float c : f.confidence.data) EXPECT_GE(c, 1.0f);  // 1 + exp(.)
    // Points are the depth unprojected with the predicted camera.
    const int u = f.depth.width / 3, v = f.depth.height / 2;
    const float d = f.depth.at(u, v);
    ASSERT_GT(d, 0);
    const Eigen::Vector3d expected = f.window_from_cam * f.camera.Unproject(Eigen::Vector2d(u, v), d);
    EXPECT_LT((f.point_map[v * f.depth.width + u].cast<double>() - expected).norm(), 1e-4 * (1 + expected.norm()));
  }
}

TEST(VggtSource, MissingWeightsSayWhereToGetThem) {
  PointMapSourceOptions o;
  o.name = "vggt";
  o.vggt.weights = "/nonexistent/vggt.safetensors";
  try {
    CreatePointMapSource(o);
    FAIL();
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("/nonexistent/vggt.safetensors"), std::string::npos) << m;
    EXPECT_NE(m.find("convert_vggt_checkpoint.py"), std::string::npos) << m;
  }
  o.vggt.weights = "";
  EXPECT_THROW(CreatePointMapSource(o), Error);
}

TEST(VggtSource, WrongCheckpointListsTheMismatch) {
  PointMapSourceOptions o;
  o.name = "vggt";
  o.vggt.weights = kParity + "dev.safetensors";  // dev weights with the released 1B config
  try {
    CreatePointMapSource(o);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("shape"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace magist3r
