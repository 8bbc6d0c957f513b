#include "magist3r/loop/loop_benchmark.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <optional>

#include "magist3r/geometry/rigid3d.h"
#include "magist3r/util/check.h"
#include "magist3r/util/timer.h"

namespace magist3r {

void LoopBenchmarkOptions::Check() const {
  windows.Check();
  source.Check();
  submap.Check();
  detector.Check();
  evaluation.Check();
}

namespace {

std::string Quantiles(std::vector<double> v) {
  if (v.empty()) return "none";
  std::sort(v.begin(), v.end());
  auto q = [&](double f) { return v[static_cast<std::size_t>(f * (v.size() - 1) + 0.5)]; };
  return StrCat("n=", v.size(), " p10 ", q(0.1), " median ", q(0.5), " p90 ", q(0.9));
}

// world_from_submap of a submap whose frame is its first camera, scaled:
// the scale is the median ratio of the keyframe's depth to the GT depth.
std::optional<Sim3d> TrueWorldFromSubmap(const Submap& s, const AgentSequence& seq) {
  const DenseFrame* d = s.Dense(s.Keyframe().frame);
  if (d == nullptr || !seq.HasDepth()) return std::nullopt;
  const DepthImage gt = seq.ReadDepth(s.Keyframe().frame);
  std::vector<double> r;
  for (int v = 0; v < d->depth.height; v += 2)
    for (int u = 0; u < d->depth.width; u += 2) {
      const int x = std::min(gt.width - 1, static_cast<int>((u + 0.5) * gt.width / d->depth.width));
      const int y = std::min(gt.height - 1, static_cast<int>((v + 0.5) * gt.height / d->depth.height));
      if (d->depth.at(u, v) > 0 && gt.at(x, y) > 0) r.push_back(d->depth.at(u, v) / gt.at(x, y));
    }
  if (r.empty()) return std::nullopt;
  std::nth_element(r.begin(), r.begin() + r.size() / 2, r.end());
  const Rigid3d w0 = *seq.GroundTruthWorldFromCam(s.frames.front().frame);
  return Sim3d(1.0 / r[r.size() / 2], w0.rotation, w0.translation);
}

}  // namespace

std::string LoopBenchmarkResult::Report() const {
  std::string fp;
  for (std::size_t i = 0; i < verified.false_positive_pairs.size(); ++i) {
    const LoopPair& p = verified.false_positive_pairs[i];
    fp += StrCat(i ? ", " : "", p.agent_a, "/", p.submap_a, "-", p.agent_b, "/", p.submap_b, " (overlap ",
                 verified.false_positive_overlaps[i], ")");
  }
  return StrCat("verified false positives: ", fp.empty() ? "none" : fp, "\n","submaps: ", num_submaps, "\nretrieval (score >= tau): ", retrieval.Summary(),
                "\nverified: ", verified.Summary(), "\nraw score, best true loop per query: ", Quantiles(raw_true),
                "\nraw score, best non-loop per query: ", Quantiles(raw_false),
                "\nraw score, temporal neighbour: ", Quantiles(raw_neighbour),
                "\nverified Sim3 rotation error (deg): ", Quantiles(rotation_error_deg),
                "\nverified Sim3 translation error / median depth: ", Quantiles(translation_error_rel),
                "\nverified Sim3 |log scale error|: ", Quantiles(scale_error_log), "\nseconds per query: ",
                seconds_per_query, ", per verification: ", seconds_per_verification, "\n");
}

LoopBenchmarkResult RunLoopBenchmark(const Dataset& dataset, const LoopBenchmarkOptions& options) {
  options.Check();
  std::vector<const AgentSequence*> agents;
  for (const auto& a : dataset.agents)
    if (options.agents.empty() ||
        std::find(options.agents.begin(), options.agents.end(), a->name()) != options.agents.end()) {
      MAGIST3R_REQUIRE(a->HasGroundTruth(), dataset.root, ": agent ", a->name(),
                       " has no ground truth; the loop benchmark needs it");
      agents.push_back(a.get());
    }
  MAGIST3R_REQUIRE(!agents.empty(), dataset.root, ": none of the requested agents exists");
  std::vector<std::vector<Window>> windows;
  std::vector<std::unique_ptr<PointMapSource>> sources;
  std::size_t most = 0;
  for (const AgentSequence* a : agents) {
    windows.push_back(PlanWindows(a->NumFrames(), options.windows));
    most = std::max(most, windows.back().size());
    sources.push_back(CreatePointMapSource(options.source));
  }
  LoopDetector detector(options.detector);
  LoopBenchmarkResult result;
  std::vector<LoopGroundTruthKeyframe> gt;
  std::vector<LoopPair> retrieved, verified;
  std::vector<std::pair<LoopPair, std::string>> rejected;
  std::map<std::pair<std::string, int>, Sim3d> world_from_submap;
  std::vector<std::pair<LoopPair, double>> ranked;  // (query, candidate), raw score
  double query_seconds = 0, verify_seconds = 0;
  int verifications = 0;
  for (std::size_t w = 0; w < most; ++w)
    for (std::size_t i = 0; i < agents.size(); ++i) {
      if (w >= windows[i].size()) continue;
      const AgentSequence& seq = *agents[i];
      const Window& window = windows[i][w];
      WindowInput in;
      in.sequence = &seq;
      in.frames = window.frames;
      in.window_index = window.index;
      for (int f : in.frames) {
        in.rgb.push_back(seq.ReadRgb(f));
        if (sources[i]->NeedsDepth()) in.depth.push_back(seq.ReadDepth(f));
      }
      const Submap s = BuildSubmap(sources[i]->Predict(in), window, seq, {}, options.submap, window.index);
      LoopGroundTruthKeyframe k;
      k.agent = s.agent;
      k.submap_id = s.id;
      k.camera = seq.Camera();
      k.world_from_cam = *seq.GroundTruthWorldFromCam(s.Keyframe().frame);
      if (seq.HasDepth()) k.depth = seq.ReadDepth(s.Keyframe().frame);
      gt.push_back(std::move(k));
      if (const auto w_s = TrueWorldFromSubmap(s, seq)) world_from_submap[{s.agent, s.id}] = *w_s;

      Timer timer;
      auto features = std::make_shared<const KeyframeFeatures>(ExtractKeyframeFeatures(s, options.detector.orb));
      DescriptorVector d = detector.descriptor().Compute(s, *features);
      const KeyframeQuery q = detector.database().Query(s.agent, d);
      if (q.has_reference) result.raw_neighbour.push_back(q.reference_score);
      for (const auto& c : q.ranked) ranked.push_back({{s.agent, s.id, c.agent, c.submap_id}, c.raw_score});
      for (const DetectedLoop& l : detector.Process(s.agent, s.id, std::move(d), features)) {
        retrieved.push_back({l.query_agent, l.query_submap, l.candidate_agent, l.candidate_submap});
        if (l.verification.verified) {
          verified.push_back(retrieved.back());
          const auto wq = world_from_submap.find({l.query_agent, l.query_submap});
          const auto wc = world_from_submap.find({l.candidate_agent, l.candidate_submap});
          if (wq != world_from_submap.end() && wc != world_from_submap.end()) {
            const Sim3d truth = wq->second.Inverse() * wc->second;
            const Sim3d& est = l.verification.query_submap_from_candidate_submap;
            result.rotation_error_deg.push_back(RotationAngle(est.rotation, truth.rotation) * 180 / M_PI);
            result.translation_error_rel.push_back((est.translation - truth.translation).norm() /
                                                   features->median_depth);
            result.scale_error_log.push_back(std::abs(std::log(est.scale / truth.scale)));
          }
        } else {
          rejected.push_back({retrieved.back(), l.verification.failure});
        }
        ++verifications;
      }
      query_seconds += timer.Seconds();
      ++result.num_submaps;
    }
  // Verification time alone: verify the retrieved pairs again.
  {
    std::map<std::pair<std::string, int>, int> entry;
    for (int e = 0; e < detector.database().size(); ++e)
      entry[{detector.database().entry(e).agent, detector.database().entry(e).submap_id}] = e;
    Timer timer;
    for (const LoopPair& p : retrieved)
      VerifyLoop(*detector.database().entry(entry[{p.agent_a, p.submap_a}]).features,
                 *detector.database().entry(entry[{p.agent_b, p.submap_b}]).features, options.detector.verification);
    verify_seconds = timer.Seconds();
  }
  result.retrieval = EvaluateLoops(gt, retrieved, options.evaluation);
  result.verified = EvaluateLoops(gt, verified, options.evaluation);
  // Raw scores of the best true and best false candidate of each query.
  std::map<std::pair<std::string, int>, int> index;
  for (std::size_t i = 0; i < gt.size(); ++i) index[{gt[i].agent, gt[i].submap_id}] = static_cast<int>(i);
  std::map<std::pair<std::string, int>, std::pair<double, double>> best;  // query -> (true, false)
  for (const auto& [p, raw] : ranked) {
    const auto& a = gt[index[{p.agent_a, p.submap_a}]];
    const auto& b = gt[index[{p.agent_b, p.submap_b}]];
    const bool truth = ViewOverlap(a, b, options.evaluation) >= options.evaluation.min_overlap;
    auto& bq = best.try_emplace({p.agent_a, p.submap_a}, -1.0, -1.0).first->second;
    if (truth)
      bq.first = std::max(bq.first, raw);
    else
      bq.second = std::max(bq.second, raw);
  }
  for (const auto& [p, why] : rejected)
    result.rejections.push_back(StrCat(p.agent_a, "/", p.submap_a, " - ", p.agent_b, "/", p.submap_b, " overlap ",
                                       ViewOverlap(gt[index[{p.agent_a, p.submap_a}]], gt[index[{p.agent_b, p.submap_b}]],
                                                   options.evaluation),
                                       ": ", why));
  for (const auto& [q, tf] : best) {
    if (tf.first >= 0) result.raw_true.push_back(tf.first);
    if (tf.second >= 0) result.raw_false.push_back(tf.second);
  }
  result.seconds_per_query = result.num_submaps > 0 ? query_seconds / result.num_submaps : 0;
  result.seconds_per_verification = verifications > 0 ? verify_seconds / verifications : 0;
  return result;
}

}  // namespace magist3r
