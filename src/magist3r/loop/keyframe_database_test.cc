#include <cmath>

#include <gtest/gtest.h>

#include "magist3r/loop/keyframe_database.h"
#include "magist3r/util/check.h"

namespace magist3r {
namespace {

// A dense descriptor with cosine score mapped to [0, 1] by max(0, cos): the
// shape a learned descriptor has, to check that the database is generic.
class DenseTestDescriptor : public GlobalDescriptor {
 public:
  std::string name() const override { return "dense-test"; }
  int dimension() const override { return 2; }
  DescriptorVector Compute(const Submap&, const KeyframeFeatures&) const override { return {}; }
  DescriptorVector ComputeFromImage(const RgbImage&) const override { return {}; }
  double Score(const DescriptorVector& a, const DescriptorVector& b) const override {
    return std::max(0.0, static_cast<double>(a.values[0] * b.values[0] + a.values[1] * b.values[1]));
  }
};

// A unit vector at `deg` degrees: the score of two is cos of their angle.
DescriptorVector At(double deg) {
  DescriptorVector d;
  d.dimension = 2;
  d.values = {static_cast<float>(std::cos(deg * M_PI / 180)), static_cast<float>(std::sin(deg * M_PI / 180))};
  return d;
}

KeyframeEntry Entry(const std::string& agent, int id, double deg) {
  return KeyframeEntry{agent, id, At(deg), std::make_shared<KeyframeFeatures>()};
}

KeyframeDatabaseOptions Absolute(double tau, int exclusion) {
  KeyframeDatabaseOptions o;
  o.normalisation = "absolute";
  o.tau_loop = tau;
  o.temporal_exclusion = exclusion;
  return o;
}

TEST(KeyframeDatabase, TemporalExclusionSkipsTheAgentsLastSubmaps) {
  KeyframeDatabase db(std::make_shared<DenseTestDescriptor>(), Absolute(0.5, 2));
  for (int i = 0; i < 5; ++i) db.Add(Entry("a", i, 0.0));  // all identical to the query
  const KeyframeQuery q = db.Query("a", At(0.0));
  ASSERT_EQ(q.candidates.size(), 3u);
  for (const auto& c : q.candidates) EXPECT_LE(c.submap_id, 2);
  // Another agent's query excludes nothing of agent a.
  EXPECT_EQ(db.Query("b", At(0.0)).candidates.size(), 5u);
  // With no exclusion the newest entries come back too.
  KeyframeDatabase db0(std::make_shared<DenseTestDescriptor>(), Absolute(0.5, 0));
  for (int i = 0; i < 5; ++i) db0.Add(Entry("a", i, 0.0));
  EXPECT_EQ(db0.Query("a", At(0.0)).candidates.size(), 5u);
}

TEST(KeyframeDatabase, ExclusionCountsOnlyTheQueryingAgentsSubmaps) {
  KeyframeDatabase db(std::make_shared<DenseTestDescriptor>(), Absolute(0.5, 1));
  db.Add(Entry("a", 0, 0.0));
  db.Add(Entry("b", 0, 0.0));
  db.Add(Entry("b", 1, 0.0));
  // a's last submap (a/0) is excluded even though b's were added after it.
  const KeyframeQuery q = db.Query("a", At(0.0));
  ASSERT_EQ(q.candidates.size(), 2u);
  EXPECT_EQ(q.candidates[0].agent, "b");
  EXPECT_EQ(q.candidates[1].agent, "b");
}

TEST(KeyframeDatabase, TopKAboveTauBestFirst) {
  KeyframeDatabaseOptions o = Absolute(0.8, 0);
  o.top_k = 2;
  KeyframeDatabase db(std::make_shared<DenseTestDescriptor>(), o);
  db.Add(Entry("b", 0, 30.0));  // 0.866
  db.Add(Entry("b", 1, 10.0));  // 0.985
  db.Add(Entry("b", 2, 60.0));  // 0.5
  db.Add(Entry("b", 3, 20.0));  // 0.940
  const KeyframeQuery q = db.Query("a", At(0.0));
  ASSERT_EQ(q.candidates.size(), 2u);
  EXPECT_EQ(q.candidates[0].submap_id, 1);
  EXPECT_EQ(q.candidates[1].submap_id, 3);
  EXPECT_NEAR(q.candidates[0].score, std::cos(10 * M_PI / 180), 1e-6);
  o.top_k = 5;
  KeyframeDatabase db2(std::make_shared<DenseTestDescriptor>(), o);
  for (int i = 0; i < 4; ++i) db2.Add(db.entry(i));
  const KeyframeQuery q2 = db2.Query("a", At(0.0));
  EXPECT_EQ(q2.candidates.size(), 3u);  // 60 degrees is under tau
  EXPECT_EQ(q2.ranked.size(), 4u);
}

TEST(KeyframeDatabase, NeighbourNormalisation) {
  KeyframeDatabaseOptions o;
  o.normalisation = "neighbour";
  o.tau_loop = 0.6;
  o.temporal_exclusion = 1;
  KeyframeDatabase db(std::make_shared<DenseTestDescriptor>(), o);
  db.Add(Entry("b", 0, 50.0));  // raw cos(40) = 0.766
  db.Add(Entry("b", 1, 85.0));  // raw cos(75) = 0.259
  // No temporal neighbour for agent a yet: no candidates.
  EXPECT_TRUE(db.Query("a", At(10.0)).candidates.empty());
  EXPECT_FALSE(db.Query("a", At(10.0)).has_reference);
  db.Add(Entry("a", 0, 70.0));  // the neighbour: raw cos(60) = 0.5
  const KeyframeQuery q = db.Query("a", At(10.0));
  ASSERT_TRUE(q.has_reference);
  EXPECT_NEAR(q.reference_score, 0.5, 1e-6);
  ASSERT_EQ(q.candidates.size(), 1u);
  EXPECT_EQ(q.candidates[0].submap_id, 0);
  EXPECT_NEAR(q.candidates[0].score, 1.0, 1e-9);  // 0.766 / 0.5 clamped
  EXPECT_NEAR(q.candidates[0].raw_score, std::cos(40 * M_PI / 180), 1e-6);
  // b/1 scores 0.259 / 0.5 = 0.52 < 0.6.
  for (const auto& c : q.ranked)
    if (c.agent == "b" && c.submap_id == 1) {
      EXPECT_NEAR(c.score, std::cos(75 * M_PI / 180) / 0.5, 1e-6);
    }
}

TEST(KeyframeDatabase, BadOptionsAreErrors) {
  KeyframeDatabaseOptions o;
  o.tau_loop = 1.5;
  EXPECT_THROW(o.Check(), Error);
  o = KeyframeDatabaseOptions();
  o.normalisation = "max";
  try {
    o.Check();
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("normalisation"), std::string::npos);
  }
  o = KeyframeDatabaseOptions();
  o.temporal_exclusion = -1;
  EXPECT_THROW(o.Check(), Error);
  o = KeyframeDatabaseOptions();
  o.top_k = 0;
  EXPECT_THROW(o.Check(), Error);
}

}  // namespace
}  // namespace magist3r
