#include "magist3r/net/codec.h"

#include <cmath>
#include <functional>
#include <limits>

#include <gtest/gtest.h>

#include "magist3r/frontend/simulated_source.h"
#include "magist3r/loop/global_descriptor.h"
#include "magist3r/map/agent_pipeline.h"
#include "magist3r/testing/agent_messages.h"
#include "magist3r/util/check.h"

namespace magist3r::net {
namespace {

// The messages of one box-room agent, features computed on the agent's side.
std::vector<SubmapMessage> Messages(bool keyframe_dense, int views = 1) {
  MessageOptions mo;
  mo.descriptor = CreateGlobalDescriptor({});
  mo.keyframe_dense = keyframe_dense;
  mo.orb.views = views;
  return testing::BoxRoomAgentMessages(1, 24, mo)[0];
}

SubmapMessage RoundTrip(const SubmapMessage& m) {
  v1::SubmitRequest req;
  EncodeSubmapMessage(m, &req);
  v1::SubmitRequest parsed;
  EXPECT_TRUE(parsed.ParseFromString(req.SerializeAsString()));
  return DecodeSubmapMessage(parsed);
}

// Quantised points (--point-precision 16): each coordinate within half a
// step of 1/65535 of the cloud's extent, the confidence within half a step,
// the colours exact; the message about 40 % smaller. A bad quantised field is
// named.
TEST(Codec, QuantisedPointsStayWithinHalfAStep) {
  const std::vector<SubmapMessage> messages = Messages(false);
  EncodeOptions q;
  q.quantise_points = true;
  for (const SubmapMessage& m : messages) {
    v1::SubmitRequest full, small;
    EncodeSubmapMessage(m, &full);
    EncodeSubmapMessage(m, &small, q);
    EXPECT_LT(small.ByteSizeLong(), 0.7 * full.ByteSizeLong()) << small.ByteSizeLong() << " of " << full.ByteSizeLong();
    const SubmapMessage r = DecodeSubmapMessage(small);
    const PointCloud& a = m.submap.points;
    const PointCloud& b = r.submap.points;
    ASSERT_EQ(a.size(), b.size());
    const double step = small.submap().points_step();
    for (std::size_t i = 0; i < a.size(); ++i)
      ASSERT_LE((a.points[i] - b.points[i]).cast<double>().cwiseAbs().maxCoeff(), 0.5 * step + 1e-6) << i;
    EXPECT_EQ(a.colors, b.colors);
    ASSERT_EQ(a.confidence.size(), b.confidence.size());
    for (std::size_t i = 0; i < a.size(); ++i)
      ASSERT_NEAR(a.confidence[i], b.confidence[i], 0.5 * small.submap().confidence_step() + 1e-6);
    // The keyframe's depth: within half a step, no depth stays no depth,
    // 2 bytes a pixel.
    ASSERT_EQ(m.submap.dense.size(), r.submap.dense.size());
    for (std::size_t k = 0; k < m.submap.dense.size(); ++k) {
      const DepthImage& da = m.submap.dense[k].depth;
      const DepthImage& db = r.submap.dense[k].depth;
      ASSERT_FALSE(da.empty());
      ASSERT_EQ(da.width, db.width);
      ASSERT_EQ(da.height, db.height);
      const v1::DenseFrame& qd = small.submap().dense(static_cast<int>(k));
      EXPECT_TRUE(qd.depth().data().empty());
      EXPECT_EQ(qd.depth_q16().size(), 2 * da.data.size());
      int empty = 0;
      for (std::size_t i = 0; i < da.data.size(); ++i) {
        if (!(da.data[i] > 0)) {
          ASSERT_EQ(db.data[i], 0.0f) << i;
          ++empty;
          continue;
        }
        ASSERT_NEAR(da.data[i], db.data[i], 0.5 * qd.depth_step() + 1e-6) << i;
      }
      EXPECT_LT(empty, static_cast<int>(da.data.size()));
    }
  }
  const auto error_of = [](const v1::SubmitRequest& r) -> std::string {
    try {
      DecodeSubmapMessage(r);
    } catch (const Error& e) {
      return e.what();
    }
    return "";
  };
  v1::SubmitRequest bad;
  EncodeSubmapMessage(messages[0], &bad, q);
  bad.mutable_submap()->set_points_step(-1);
  EXPECT_NE(error_of(bad).find("submap.points_step"), std::string::npos) << error_of(bad);
  bad.Clear();
  EncodeSubmapMessage(messages[0], &bad, q);
  bad.mutable_submap()->mutable_points_q16()->push_back('x');
  EXPECT_NE(error_of(bad).find("6 bytes per point"), std::string::npos) << error_of(bad);
  bad.Clear();
  EncodeSubmapMessage(messages[0], &bad, q);
  ASSERT_GT(bad.submap().dense_size(), 0);
  bad.mutable_submap()->mutable_dense(0)->mutable_depth_q16()->push_back('x');
  EXPECT_NE(error_of(bad).find("submap.dense[0].depth_q16: 2 bytes per pixel"), std::string::npos) << error_of(bad);
  bad.Clear();
  EncodeSubmapMessage(messages[0], &bad, q);
  bad.mutable_submap()->mutable_dense(0)->set_depth_step(0);
  EXPECT_NE(error_of(bad).find("submap.dense[0].depth_min and depth_step"), std::string::npos) << error_of(bad);
  bad.Clear();
  EncodeSubmapMessage(messages[0], &bad, q);
  bad.mutable_submap()->mutable_dense(0)->mutable_depth()->add_data(1.0f);
  EXPECT_NE(error_of(bad).find("instead of depth.data"), std::string::npos) << error_of(bad);
}

// What an agent says of its video (Hello) and each frame it sends on demand
// are checked like submaps: the bad field is named.
TEST(Codec, BadSequenceDescriptionsAndFrameRepliesAreNamed) {
  const auto error_of = [](const std::function<void()>& f) -> std::string {
    try {
      f();
    } catch (const Error& e) {
      return e.what();
    }
    return "";
  };
  v1::SequenceInfo info;
  info.set_num_frames(2);
  info.mutable_camera()->set_fx(100);
  info.mutable_camera()->set_fy(100);
  info.mutable_camera()->set_width(4);
  info.mutable_camera()->set_height(2);
  info.add_timestamps(0);
  EXPECT_NE(error_of([&] { DecodeSequence(info); }).find("sequence.timestamps"), std::string::npos);
  info.add_timestamps(NAN);
  EXPECT_NE(error_of([&] { DecodeSequence(info); }).find("sequence.timestamps[1]"), std::string::npos);
  info.set_timestamps(1, 0.1);
  const SequenceDescription d = DecodeSequence(info);
  v1::FrameReply reply;
  reply.mutable_rgb()->set_width(4);
  reply.mutable_rgb()->set_height(2);
  reply.mutable_rgb()->set_channels(3);
  reply.mutable_rgb()->set_data(std::string(24, '\0'));
  EXPECT_EQ(error_of([&] { DecodeFrameReply(reply, d, false); }), "");
  reply.mutable_rgb()->set_width(2);
  reply.mutable_rgb()->set_data(std::string(12, '\0'));
  EXPECT_NE(error_of([&] { DecodeFrameReply(reply, d, false); }).find("frame.rgb: expected 4x2x3"), std::string::npos);
  reply.mutable_rgb()->set_width(4);
  reply.mutable_rgb()->set_data(std::string(24, '\0'));
  EXPECT_NE(error_of([&] { DecodeFrameReply(reply, d, true); }).find("frame.depth"), std::string::npos);
  reply.set_has_pose(true);
  reply.mutable_world_from_cam()->set_qw(2);
  EXPECT_NE(error_of([&] { DecodeFrameReply(reply, d, false); }).find("frame.world_from_cam"), std::string::npos);
}

TEST(Codec, SubmapMessagesSurviveTheWireUnchanged) {
  for (bool dense : {false, true}) {
    // Features of 3 views a submap (--loop-views 3) with the keyframe's depth alone.
    const std::vector<SubmapMessage> messages = Messages(dense, dense ? 1 : 3);
    ASSERT_GE(messages.size(), 3u);
    for (const SubmapMessage& m : messages) {
      const SubmapMessage r = RoundTrip(m);
      EXPECT_EQ(r.agent, m.agent);
      EXPECT_EQ(r.submap.id, m.submap.id);
      EXPECT_EQ(r.submap.agent, m.agent);
      ASSERT_EQ(r.submap.frames.size(), m.submap.frames.size());
      for (std::size_t i = 0; i < m.submap.frames.size(); ++i) {
        EXPECT_EQ(r.submap.frames[i].frame, m.submap.frames[i].frame);
        EXPECT_EQ(r.submap.frames[i].camera.fx, m.submap.frames[i].camera.fx);
        EXPECT_LT((r.submap.frames[i].submap_from_cam.translation - m.submap.frames[i].submap_from_cam.translation).norm(),
                  1e-12);
      }
      EXPECT_EQ(r.submap.keyframe, m.submap.keyframe);
      EXPECT_EQ(r.submap.points.points, m.submap.points.points);
      EXPECT_EQ(r.submap.points.colors, m.submap.points.colors);
      EXPECT_EQ(r.submap.points.confidence, m.submap.points.confidence);
      EXPECT_EQ(r.submap.median_depth, m.submap.median_depth);
      ASSERT_EQ(r.submap.dense.size(), m.submap.dense.size());
      for (std::size_t i = 0; i < m.submap.dense.size(); ++i) {
        EXPECT_EQ(r.submap.dense[i].depth.data, m.submap.dense[i].depth.data);
        EXPECT_EQ(r.submap.dense[i].rgb.data, m.submap.dense[i].rgb.data);
        ASSERT_EQ(r.submap.dense[i].point_map.size(), m.submap.dense[i].point_map.size());
        for (std::size_t p = 0; p < m.submap.dense[i].point_map.size(); ++p) {
          const Eigen::Vector3f a = r.submap.dense[i].point_map[p], b = m.submap.dense[i].point_map[p];
          EXPECT_TRUE((a.array().isNaN() == b.array().isNaN()).all() && (a.hasNaN() || a == b));
        }
      }
      EXPECT_NEAR(r.agent_from_submap.scale, m.agent_from_submap.scale, 1e-15);
      EXPECT_EQ(r.has_edge_to_previous, m.has_edge_to_previous);
      if (m.has_edge_to_previous) {
        EXPECT_EQ(r.edge_to_previous.target, m.edge_to_previous.target);
        EXPECT_EQ(r.edge_to_previous.information, m.edge_to_previous.information);
      }
      EXPECT_EQ(r.descriptor.indices, m.descriptor.indices);
      EXPECT_EQ(r.descriptor.values, m.descriptor.values);
      ASSERT_TRUE(r.features && m.features);
      EXPECT_EQ(r.features->orb.keypoints, m.features->orb.keypoints);
      EXPECT_EQ(r.features->orb.descriptors, m.features->orb.descriptors);
      EXPECT_EQ(r.features->coarse_depth.data, m.features->coarse_depth.data);
      EXPECT_EQ(r.features->points.size(), m.features->points.size());
      ASSERT_EQ(r.features->NumViews(), m.features->NumViews());
      if (!dense) EXPECT_GE(m.features->NumViews(), 2) << "submap " << m.submap.id;
      for (int v = 1; v < m.features->NumViews(); ++v) {
        EXPECT_EQ(r.features->View(v).orb.descriptors, m.features->View(v).orb.descriptors);
        EXPECT_EQ(r.features->View(v).coarse_depth.data, m.features->View(v).coarse_depth.data);
        EXPECT_LT((r.features->View(v).submap_from_cam.translation - m.features->View(v).submap_from_cam.translation)
                      .norm(),
                  1e-12);
      }
      EXPECT_EQ(MessageBytes(r), MessageBytes(m));
    }
  }
}

// Each corruption a remote agent could send, and the field the error names.
TEST(Codec, EveryBadFieldIsNamed) {
  const std::vector<SubmapMessage> messages = Messages(true, 3);
  v1::SubmitRequest good;
  EncodeSubmapMessage(messages[1], &good);
  ASSERT_NO_THROW(DecodeSubmapMessage(good));
  ASSERT_GE(good.features().other_views_size(), 1);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  struct Case {
    const char* field;
    std::function<void(v1::SubmitRequest&)> corrupt;
  };
  const std::vector<Case> cases = {
      {"agent", [](v1::SubmitRequest& r) { r.set_agent("../etc"); }},
      {"submap.frames[0].camera.fx", [](v1::SubmitRequest& r) { r.mutable_submap()->mutable_frames(0)->mutable_camera()->set_fx(NAN); }},
      {"submap.frames[1].submap_from_cam", [](v1::SubmitRequest& r) { r.mutable_submap()->mutable_frames(1)->mutable_submap_from_cam()->set_qw(3); }},
      {"submap.frames[1].frame", [](v1::SubmitRequest& r) { r.mutable_submap()->mutable_frames(1)->set_frame(-4); }},
      {"submap.keyframe", [](v1::SubmitRequest& r) { r.mutable_submap()->set_keyframe(99); }},
      {"submap.points", [](v1::SubmitRequest& r) { r.mutable_submap()->add_points(1.0f); }},
      {"submap.points[", [nan](v1::SubmitRequest& r) { r.mutable_submap()->set_points(4, nan); }},
      {"submap.colors", [](v1::SubmitRequest& r) { r.mutable_submap()->mutable_colors()->push_back('x'); }},
      {"submap.dense[0].depth", [](v1::SubmitRequest& r) { r.mutable_submap()->mutable_dense(0)->mutable_depth()->set_width(7); }},
      {"submap.dense[0].point_map", [](v1::SubmitRequest& r) { r.mutable_submap()->mutable_dense(0)->mutable_point_map()->RemoveLast(); }},
      {"agent_from_submap.scale", [](v1::SubmitRequest& r) { r.mutable_agent_from_submap()->set_scale(-1); }},
      {"edge_to_previous.information", [](v1::SubmitRequest& r) { r.mutable_edge_to_previous()->mutable_information()->RemoveLast(); }},
      {"edge_to_previous:", [](v1::SubmitRequest& r) { r.mutable_edge_to_previous()->set_target(5); }},
      {"retrieval_descriptor.indices", [](v1::SubmitRequest& r) {
         auto* d = r.mutable_retrieval_descriptor();
         if (d->indices_size() >= 2) d->set_indices(1, d->indices(0));
       }},
      {"retrieval_descriptor: one value per index", [](v1::SubmitRequest& r) { r.mutable_retrieval_descriptor()->add_values(0.5f); }},
      {"features.sizes", [](v1::SubmitRequest& r) { r.mutable_features()->mutable_sizes()->RemoveLast(); }},
      {"features.descriptors", [](v1::SubmitRequest& r) { r.mutable_features()->add_descriptors(7); }},
      {"features.coarse_depth", [](v1::SubmitRequest& r) { r.mutable_features()->mutable_coarse_depth()->set_data(0, -1.0f); }},
      {"features.other_views[0]: features.sizes",
       [](v1::SubmitRequest& r) { r.mutable_features()->mutable_other_views(0)->mutable_sizes()->RemoveLast(); }},
      {"features.other_views[0]: a view has no other views",
       [](v1::SubmitRequest& r) {
         auto* f = r.mutable_features();
         *f->mutable_other_views(0)->add_other_views() = f->other_views(0);
       }},
      {"features.other_views[0].metric_scale",
       [](v1::SubmitRequest& r) { r.mutable_features()->mutable_other_views(0)->set_metric_scale(!r.features().metric_scale()); }},
  };
  for (const Case& c : cases) {
    v1::SubmitRequest bad = good;
    c.corrupt(bad);
    try {
      DecodeSubmapMessage(bad);
      ADD_FAILURE() << c.field << ": the corrupt message decoded";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(c.field), std::string::npos) << c.field << " not in: " << e.what();
    }
  }
}

// What the server tells its agents to extract (hello): every ORB option and
// the views per submap; a server that predates views sends 0, read as 1.
TEST(Codec, OrbOptionsOfTheHelloRoundTrip) {
  OrbOptions o;
  o.max_features = 1500;
  o.fast_threshold = 7;
  o.coarse_depth_width = 48;
  o.views = 3;
  v1::OrbOptions p;
  EncodeOrbOptions(o, &p);
  const OrbOptions r = DecodeOrbOptions(p);
  EXPECT_EQ(r.max_features, 1500);
  EXPECT_EQ(r.fast_threshold, 7);
  EXPECT_EQ(r.coarse_depth_width, 48);
  EXPECT_EQ(r.views, 3);
  p.clear_views();
  EXPECT_EQ(DecodeOrbOptions(p).views, 1);
}

TEST(Codec, PoseUpdatesRoundTripAndMismatchedFlagsAreRefused) {
  PublishedPoses p;
  p.version = 4;
  p.clock = 17;
  p.world_from_submap = {Sim3d(), Sim3d(2.0, Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitY())),
                                        Eigen::Vector3d(1, 2, 3))};
  p.in_world = {true, false};
  v1::PoseUpdate u;
  EncodePoses(p, &u);
  const PublishedPoses r = DecodePoses(u);
  EXPECT_EQ(r.version, 4);
  EXPECT_EQ(r.clock, 17);
  ASSERT_EQ(r.world_from_submap.size(), 2u);
  EXPECT_NEAR(r.world_from_submap[1].scale, 2.0, 1e-15);
  EXPECT_LT((r.world_from_submap[1].translation - Eigen::Vector3d(1, 2, 3)).norm(), 1e-15);
  EXPECT_EQ(r.in_world, p.in_world);
  u.add_in_world(true);
  EXPECT_THROW(DecodePoses(u), Error);
}

}  // namespace
}  // namespace magist3r::net
