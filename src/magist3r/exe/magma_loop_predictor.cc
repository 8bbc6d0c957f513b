#include "magist3r/exe/magma_loop_predictor.h"

#include <mutex>
#include <utility>
#include <vector>

#include "magist3r/official/backbone_features.h"
#include "magist3r/official/magma_merger.h"
#include "magist3r/official/point_map_features.h"
#include "magist3r/official/registration.h"
#include "magist3r/util/check.h"

namespace magist3r::cli {

namespace {

struct Group {
  WindowPrediction prediction;
  std::vector<official::FrameFeatures> features;
};

Group PredictGroup(const MagmaLoopNetworks& n, const JointWindowRequest& r) {
  MAGIST3R_REQUIRE(!r.frames.empty(), "magma: an empty group of frames");
  const auto it = n.sequences.find(r.frames[0].agent);
  MAGIST3R_REQUIRE(it != n.sequences.end(), "magma: unknown agent '", r.frames[0].agent, "'");
  const AgentSequence& seq = *it->second;
  std::vector<std::pair<const AgentSequence*, int>> list;
  std::vector<int> frames;
  for (const auto& f : r.frames) {
    MAGIST3R_REQUIRE(f.agent == r.frames[0].agent, "magma: a group mixes agents ", r.frames[0].agent, " and ",
                     f.agent);
    list.emplace_back(&seq, f.frame);
    frames.push_back(f.frame);
  }
  Group g;
  g.prediction = n.source->Predict(ReadJointWindow(list, n.source->NeedsDepth(), r.window_index));
  for (FramePrediction& f : g.prediction.frames) SanitizePrediction(f);
  const MagmaConfig& c = n.magma->config();
  official::PointMapFeatureSource points(*n.source, seq, c.l2w_res, official::TokenSizes{}, false);
  points.LeaveMissingTokensEmpty();
  g.features = points.FeaturesOf(g.prediction, frames);
  official::BackbonesFeatureSource tokens(*n.backbones, seq, n.backbone_resolution, c.l2w_res);
  std::vector<official::FrameFeatures> t = tokens.Predict(frames);
  for (std::size_t k = 0; k < t.size(); ++k) {
    g.features[k].vggt_tokens = std::move(t[k].vggt_tokens);
    g.features[k].pose_tokens = std::move(t[k].pose_tokens);
    g.features[k].salad_tokens = std::move(t[k].salad_tokens);
  }
  return g;
}

}  // namespace

MagmaPredictor MakeMagmaLoopPredictor(MagmaLoopNetworks networks) {
  auto n = std::make_shared<MagmaLoopNetworks>(std::move(networks));
  auto mutex = std::make_shared<std::mutex>();
  return [n, mutex](const MagmaMergeRequest& request) {
    std::lock_guard<std::mutex> lock(*mutex);
    Group refs = PredictGroup(*n, request.references);
    Group news = PredictGroup(*n, request.new_views);
    const std::size_t px = refs.features.empty() ? 0 : refs.features[0].depth_conf.size();
    std::vector<std::vector<bool>> ref_valid, new_valid;
    std::vector<official::MergeView> ref_views, new_views;
    for (const auto& f : refs.features)
      ref_valid.push_back(official::TopRatioMask(std::vector<double>(f.depth_conf.begin(), f.depth_conf.end()),
                                                 n->ref_keep_ratio));
    for (const auto& f : news.features) {
      new_valid.emplace_back(px);
      for (std::size_t i = 0; i < px; ++i)
        new_valid.back()[i] = f.depth_conf[i] > n->depth_conf_thres && f.cam_points[i].allFinite();
    }
    for (std::size_t k = 0; k < refs.features.size(); ++k) {
      const auto& f = refs.features[k];
      ref_views.push_back({&f.world_points, &ref_valid[k], &f.vggt_tokens, &f.pose_tokens, &f.salad_tokens});
    }
    for (std::size_t k = 0; k < news.features.size(); ++k) {
      const auto& f = news.features[k];
      new_views.push_back({&f.cam_points, &new_valid[k], &f.vggt_tokens, &f.pose_tokens, &f.salad_tokens});
    }
    official::MergeInput in;
    const double s = official::PrepareMergeInput(ref_views, new_views, &in);
    official::MagmaMerger merger(*n->magma);
    const official::MergeOutput out = merger.Merge(in);
    MagmaMergePrediction p;
    const std::size_t R = refs.features.size();
    for (std::size_t j = 0; j < news.features.size(); ++j) {
      for (std::size_t i = 0; i < px; ++i) {
        const Eigen::Vector3f& src = news.features[j].world_points[i];
        const std::size_t b = ((R + j) * px + i) * 3;
        const Eigen::Vector3d dst(out.pts3d[b] * s, out.pts3d[b + 1] * s, out.pts3d[b + 2] * s);
        if (!new_valid[j][i] || !src.allFinite() || !dst.allFinite()) continue;
        p.source.push_back(src.cast<double>());
        p.target.push_back(dst);
        p.confidence.push_back(out.conf[(R + j) * px + i]);
      }
    }
    p.references = std::move(refs.prediction);
    p.new_views = std::move(news.prediction);
    return p;
  };
}

}  // namespace magist3r::cli
