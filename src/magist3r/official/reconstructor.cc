#include "magist3r/official/reconstructor.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <optional>
#include <random>

#include <Eigen/Geometry>

#include "magist3r/official/pose_graph.h"
#include "magist3r/util/check.h"

namespace magist3r::official {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// What the database and the previous-window pool keep of a frame
// (recon.py's frame_entry), behind KeyframeEntry::tokens / ::points.
struct EntryTokens {
  std::vector<float> vggt, pose, salad;
};
struct EntryPoints {
  std::vector<Eigen::Vector3f> pts;  // global frame
  std::vector<bool> valid;           // top ref_keep_ratio by confidence
  Eigen::Matrix4d c2w;
};

const EntryPoints& PointsOf(const KeyframeEntry& e) { return *static_cast<const EntryPoints*>(e.points.get()); }
const EntryTokens& TokensOf(const KeyframeEntry& e) { return *static_cast<const EntryTokens*>(e.tokens.get()); }

Sim3d SimFromMatrix(const Eigen::Matrix4d& m) { return Sim3d::FromMatrix(Matrix3x4d(m.topRows<3>())); }

Eigen::Matrix4d MatrixOf(const Sim3d& s) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = s.scale * s.RotationMatrix();
  m.topRightCorner<3, 1>() = s.translation;
  return m;
}

// T * p for a 4x4 with a similarity in its top rows.
std::vector<Eigen::Vector3f> Transform(const Eigen::Matrix4d& t, const std::vector<Eigen::Vector3f>& p) {
  std::vector<Eigen::Vector3f> out(p.size());
  const Eigen::Matrix3d a = t.topLeftCorner<3, 3>();
  const Eigen::Vector3d b = t.topRightCorner<3, 1>();
  for (std::size_t i = 0; i < p.size(); ++i) out[i] = (a * p[i].cast<double>() + b).cast<float>();
  return out;
}

std::vector<Eigen::Vector3f> Transform(const Sim3d& t, const std::vector<Eigen::Vector3f>& p) {
  return Transform(MatrixOf(t), p);
}

// A Sim(3) applied to a camera pose: R' = R_T R, t' = s_T R_T t + t_T.
Eigen::Matrix4d ApplyToPose(const Sim3d& t, const Eigen::Matrix4d& c2w) {
  Eigen::Matrix4d out = Eigen::Matrix4d::Identity();
  const Eigen::Matrix3d r = t.RotationMatrix();
  out.topLeftCorner<3, 3>() = r * c2w.topLeftCorner<3, 3>();
  out.topRightCorner<3, 1>() = t.scale * (r * c2w.topRightCorner<3, 1>()) + t.translation;
  return out;
}

bool Finite(const Eigen::Vector3f& p) { return p.allFinite(); }

void AppendFloats(std::vector<float>* out, const std::vector<Eigen::Vector3f>& pts, double divide,
                  const std::vector<bool>& valid) {
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const bool v = valid[i];
    for (int k = 0; k < 3; ++k) out->push_back(v ? static_cast<float>(pts[i][k] / divide) : 0.0f);
  }
}

void AppendTokens(MergeInput* in, const MergeView& v) {
  in->vggt_tokens.insert(in->vggt_tokens.end(), v.vggt_tokens->begin(), v.vggt_tokens->end());
  in->pose_tokens.insert(in->pose_tokens.end(), v.pose_tokens->begin(), v.pose_tokens->end());
  in->salad_tokens.insert(in->salad_tokens.end(), v.salad_tokens->begin(), v.salad_tokens->end());
}

}  // namespace

double PrepareMergeInput(const std::vector<MergeView>& refs, const std::vector<MergeView>& news, MergeInput* in) {
  std::vector<const std::vector<Eigen::Vector3f>*> ref_ptrs;
  std::vector<const std::vector<bool>*> ref_valid;
  for (const MergeView& r : refs) {
    ref_ptrs.push_back(r.points);
    ref_valid.push_back(r.valid);
  }
  const double s = MultiviewScale(ref_ptrs, ref_valid);
  in->num_refs = static_cast<int>(refs.size());
  in->num_new = static_cast<int>(news.size());
  for (const MergeView& r : refs) {
    AppendFloats(&in->ref_pts, *r.points, s, *r.valid);
    AppendTokens(in, r);
  }
  for (const MergeView& n : news) {
    AppendFloats(&in->src_pts, *n.points, MultiviewScale({n.points}, {n.valid}), *n.valid);
    AppendTokens(in, n);
  }
  return s;
}

double PrepareWindowMerge(const std::vector<FrameFeatures>& refs, const std::vector<FrameFeatures>& news,
                          double ref_keep_ratio, double depth_conf_thres, MergeInput* out,
                          std::vector<std::vector<bool>>* new_valid) {
  std::vector<std::vector<bool>> ref_mask, new_mask;
  for (const FrameFeatures& f : refs)
    ref_mask.push_back(TopRatioMask(std::vector<double>(f.depth_conf.begin(), f.depth_conf.end()), ref_keep_ratio));
  for (const FrameFeatures& f : news) {
    new_mask.emplace_back(f.depth_conf.size());
    for (std::size_t i = 0; i < f.depth_conf.size(); ++i)
      new_mask.back()[i] = f.depth_conf[i] > depth_conf_thres && f.cam_points[i].allFinite();
  }
  std::vector<MergeView> ref_views, new_views;
  for (std::size_t k = 0; k < refs.size(); ++k)
    ref_views.push_back({&refs[k].world_points, &ref_mask[k], &refs[k].vggt_tokens, &refs[k].pose_tokens,
                         &refs[k].salad_tokens});
  for (std::size_t k = 0; k < news.size(); ++k)
    new_views.push_back({&news[k].cam_points, &new_mask[k], &news[k].vggt_tokens, &news[k].pose_tokens,
                         &news[k].salad_tokens});
  const double s = PrepareMergeInput(ref_views, new_views, out);
  if (new_valid) *new_valid = std::move(new_mask);
  return s;
}

void OfficialOptions::Check() const {
  MAGIST3R_REQUIRE(res >= 1 && res <= 4096, "official option res must be in [1, 4096], got ", res);
  MAGIST3R_REQUIRE(win_len >= 2 && win_len <= 256, "official option win_len must be in [2, 256], got ", win_len);
  MAGIST3R_REQUIRE(win_stride >= 1 && win_stride < win_len, "official option win_stride must be in [1, win_len), got ",
                   win_stride);
  for (int k : keyframe_ids)
    MAGIST3R_REQUIRE(k >= 0 && k < win_len, "official option keyframe_ids: ", k, " is outside a window of ", win_len);
  MAGIST3R_REQUIRE(references.num_refs >= 1, "official option num_refs must be >= 1, got ", references.num_refs);
  MAGIST3R_REQUIRE(ref_keep_ratio > 0 && ref_keep_ratio <= 1, "official option ref_keep_ratio must be in (0, 1], got ",
                   ref_keep_ratio);
  MAGIST3R_REQUIRE(ply_keep_ratio > 0 && ply_keep_ratio <= 1, "official option ply_keep_ratio must be in (0, 1], got ",
                   ply_keep_ratio);
  MAGIST3R_REQUIRE(num_points >= 1, "official option num_points must be >= 1, got ", num_points);
}

Eigen::Matrix4d ExtrinsicFromPoseEncoding(const float* e) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  const Eigen::Quaterniond q(e[6], e[3], e[4], e[5]);  // xyzw in the encoding
  m.topLeftCorner<3, 3>() = q.normalized().toRotationMatrix();
  m.topRightCorner<3, 1>() = Eigen::Vector3d(e[0], e[1], e[2]);
  return m;
}

OfficialResult Reconstruct(const std::vector<int>& selected, FeatureSource& source, Merger& merger,
                           const OfficialOptions& o) {
  o.Check();
  MAGIST3R_REQUIRE(selected.size() >= 2, "the official pipeline needs at least 2 frames, got ", selected.size());
  const std::size_t pixels = static_cast<std::size_t>(o.res) * o.res;
  std::vector<std::vector<int>> windows;
  for (const auto& w : MakeWindows(static_cast<int>(selected.size()), o.win_len, o.win_stride)) {
    windows.emplace_back();
    for (int k : w) windows.back().push_back(selected[k]);
  }
  const auto is_keyframe = [&](int j) {
    return std::find(o.keyframe_ids.begin(), o.keyframe_ids.end(), j) != o.keyframe_ids.end();
  };

  OfficialResult result;
  KeyframeDatabase db;
  std::map<int, KeyframeEntry> prev_pool;
  std::map<int, Sim3d> nodes;
  std::map<int, WindowEdge> anchors, loops;

  for (std::size_t w = 0; w < windows.size(); ++w) {
    const std::vector<int>& win = windows[w];
    const std::size_t V = win.size();
    WindowReport report;
    report.window = static_cast<int>(w);
    report.frames = win;
    // The anchor: the previous window's last frame, predicted again with this window.
    const KeyframeEntry* anchor_entry = nullptr;
    std::vector<int> batch = win;
    if (w > 0) {
      auto it = prev_pool.find(windows[w - 1].back());
      if (it != prev_pool.end()) {
        anchor_entry = &it->second;
        batch.push_back(it->first);
      }
    }
    std::vector<FrameFeatures> feats = source.Predict(batch);
    MAGIST3R_REQUIRE(feats.size() == batch.size(), "feature source: ", feats.size(), " frames for ", batch.size());
    for (const FrameFeatures& f : feats) {
      MAGIST3R_REQUIRE(f.world_points.size() == pixels && f.cam_points.size() == pixels && f.depth_conf.size() == pixels,
                       "feature source: frame ", f.frame, " maps are not ", o.res, "x", o.res);
    }
    std::optional<FrameFeatures> anchor_feats;
    if (anchor_entry) {
      anchor_feats = std::move(feats.back());
      feats.pop_back();
    }
    for (const FrameFeatures& f : feats)
      if (f.rgb.size() == 3 * pixels) result.rgb.emplace(f.frame, f.rgb);  // setdefault
    std::vector<std::vector<bool>> conf_masks(V, std::vector<bool>(pixels));
    for (std::size_t j = 0; j < V; ++j)
      for (std::size_t i = 0; i < pixels; ++i) conf_masks[j][i] = feats[j].depth_conf[i] > o.depth_conf_thres;

    auto frame_entry = [&](std::size_t j, const std::vector<Eigen::Vector3f>& pts, const std::vector<float>& conf,
                           const Eigen::Matrix4d& c2w, bool low_conf, double score) {
      KeyframeEntry e;
      e.window = static_cast<int>(w);
      e.low_conf = low_conf;
      e.score = score;
      e.descriptor = feats[j].descriptor;
      auto tokens = std::make_shared<EntryTokens>();
      tokens->vggt = feats[j].vggt_tokens;
      tokens->pose = feats[j].pose_tokens;
      tokens->salad = feats[j].salad_tokens;
      e.tokens = tokens;
      auto points = std::make_shared<EntryPoints>();
      points->pts = pts;
      points->valid = TopRatioMask(std::vector<double>(conf.begin(), conf.end()), o.ref_keep_ratio);
      points->c2w = c2w;
      e.points = points;
      return e;
    };

    std::map<int, KeyframeEntry> new_pool;
    if (w == 0) {
      // The first window's first camera is the global frame.
      const Eigen::Matrix4d to_global = feats[0].window_from_cam.inverse();
      nodes[0] = SimFromMatrix(to_global);
      for (std::size_t j = 0; j < V; ++j) {
        const std::vector<Eigen::Vector3f> pts = Transform(to_global, feats[j].world_points);
        const Eigen::Matrix4d c2w = j == 0 ? Eigen::Matrix4d::Identity() : Eigen::Matrix4d(to_global * feats[j].window_from_cam);
        OfficialFrame& fr = result.frames[win[j]];
        fr = OfficialFrame{c2w, pts, feats[j].depth_conf, conf_masks[j], kInf, 0};
        KeyframeEntry e = frame_entry(j, pts, feats[j].depth_conf, c2w, false, kInf);
        if (is_keyframe(static_cast<int>(j))) db.AddOrUpdate(win[j], e);
        new_pool[win[j]] = std::move(e);
      }
      prev_pool = std::move(new_pool);
      report.placement = "first";
      report.reason = "defines the global frame";
      result.windows.push_back(report);
      if (o.progress) o.progress(static_cast<int>(w) + 1, static_cast<int>(windows.size()));
      continue;
    }

    // References: retrieval by SALAD similarity (the window's best frame per candidate).
    std::vector<std::vector<float>> query;
    for (const auto& f : feats) query.push_back(f.descriptor);
    std::map<int, KeyframeEntry> pool;
    const Retrieval refs = SelectReferences(db, prev_pool, static_cast<int>(w), query, o.references, &pool);
    report.references = refs.frames;
    report.top_similarity = refs.top_similarity;
    const Eigen::Matrix4d P0 = PointsOf(pool.at(refs.frames[0])).c2w;
    const Eigen::Matrix4d to_primary = P0.inverse();
    std::vector<std::vector<Eigen::Vector3f>> ref_local;
    for (int f : refs.frames) ref_local.push_back(Transform(to_primary, PointsOf(pool.at(f)).pts));
    std::vector<MergeView> ref_views, new_views;
    for (std::size_t k = 0; k < refs.frames.size(); ++k) {
      const KeyframeEntry& e = pool.at(refs.frames[k]);
      const EntryTokens& t = TokensOf(e);
      ref_views.push_back({&ref_local[k], &PointsOf(e).valid, &t.vggt, &t.pose, &t.salad});
    }
    for (std::size_t j = 0; j < V; ++j)
      new_views.push_back({&feats[j].cam_points, &conf_masks[j], &feats[j].vggt_tokens, &feats[j].pose_tokens,
                           &feats[j].salad_tokens});
    MergeInput in;
    const double s = PrepareMergeInput(ref_views, new_views, &in);
    const MergeOutput pred = merger.Merge(in);
    const std::size_t R = refs.frames.size();
    MAGIST3R_REQUIRE(pred.pts3d.size() == (R + V) * pixels * 3 && pred.conf.size() == (R + V) * pixels &&
                         pred.pose_enc.size() == (R + V) * 9,
                     "merger output sizes do not match ", R, " references and ", V, " new views at ", o.res, "x", o.res);

    // MAGMA's points of the new views, back in the global frame.
    std::vector<std::vector<Eigen::Vector3f>> l2w_pts(V);
    std::vector<std::vector<float>> l2w_conf(V);
    for (std::size_t j = 0; j < V; ++j) {
      std::vector<Eigen::Vector3f> p(pixels);
      for (std::size_t i = 0; i < pixels; ++i) {
        const std::size_t b = ((R + j) * pixels + i) * 3;
        p[i] = Eigen::Vector3f(pred.pts3d[b], pred.pts3d[b + 1], pred.pts3d[b + 2]) * static_cast<float>(s);
      }
      l2w_pts[j] = Transform(P0, p);
      l2w_conf[j].assign(pred.conf.begin() + (R + j) * pixels, pred.conf.begin() + (R + j + 1) * pixels);
    }
    std::vector<Eigen::Vector3d> src, dst;
    std::vector<double> conf;
    std::vector<std::pair<std::size_t, std::size_t>> where;
    for (std::size_t j = 0; j < V; ++j) {
      for (std::size_t i = 0; i < pixels; ++i) {
        if (!conf_masks[j][i] || !Finite(feats[j].world_points[i]) || !Finite(l2w_pts[j][i])) continue;
        src.push_back(feats[j].world_points[i].cast<double>());
        dst.push_back(l2w_pts[j][i].cast<double>());
        conf.push_back(l2w_conf[j][i]);
        where.emplace_back(j, i);
      }
    }
    RansacSim3Options ro = o.ransac;
    ro.seed = o.ransac.seed + w;
    Sim3Estimate sol;
    if (src.size() >= static_cast<std::size_t>(ro.sample_size)) sol = RansacSim3(src, dst, conf, ro);
    std::vector<std::vector<bool>> inl(V, std::vector<bool>(pixels, false));
    double inlier_conf = 0;
    int inlier_count = 0;
    for (std::size_t k = 0; k < sol.inliers.size(); ++k) {
      if (!sol.inliers[k]) continue;
      inl[where[k].first][where[k].second] = true;
      inlier_conf += conf[k];
      ++inlier_count;
    }
    inlier_conf = inlier_count ? inlier_conf / inlier_count : 0.0;

    std::optional<AnchorEstimate> anchor_est;
    if (anchor_feats) {
      anchor_est = EstimateAnchor(
          [&] {
            std::vector<Eigen::Vector3d> v;
            for (const auto& p : anchor_feats->world_points) v.push_back(p.cast<double>());
            return v;
          }(),
          std::vector<double>(anchor_feats->depth_conf.begin(), anchor_feats->depth_conf.end()),
          [&] {
            std::vector<Eigen::Vector3d> v;
            for (const auto& p : PointsOf(*anchor_entry).pts) v.push_back(p.cast<double>());
            return v;
          }(),
          o.placement);
    }
    const PlacementDecision d = DecidePlacement(sol, inlier_conf, anchor_est, o.placement);
    report.placement = PlacementName(d.placement);
    report.reason = d.reason;
    report.inlier_ratio = sol.inlier_ratio;
    report.inlier_conf = inlier_conf;
    Sim3d t_use = d.global_from_local;
    if (d.placement == Placement::kPerFrame) {
      nodes[w] = src.size() >= 3 ? WeightedUmeyama(src, dst, conf) : Sim3d();
    } else {
      nodes[w] = t_use;
    }
    if (anchor_est && anchor_entry->window >= 0) {
      anchors[static_cast<int>(w)] = WindowEdge{anchor_entry->window, anchor_est->global_from_local, anchor_est->rel_residual};
      report.has_anchor = true;
      report.anchor_rel_residual = anchor_est->rel_residual;
    }
    const int prim = refs.frames[0];
    if (d.placement == Placement::kMagma && win[0] - prim > o.loop_min_gap && pool.at(prim).window >= 0) {
      loops[static_cast<int>(w)] = WindowEdge{pool.at(prim).window, sol.dst_from_src, sol.inlier_ratio * inlier_conf};
      report.loop = true;
    }

    for (std::size_t j = 0; j < V; ++j) {
      std::vector<Eigen::Vector3f> pts;
      std::vector<float> fconf;
      Eigen::Matrix4d c2w;
      double score = 0;
      std::optional<bool> frame_low;
      if (d.placement != Placement::kPerFrame) {
        pts = Transform(t_use, feats[j].world_points);
        c2w = ApplyToPose(t_use, feats[j].window_from_cam);
        if (d.placement == Placement::kAnchor) frame_low = anchor_entry->low_conf;
        fconf = feats[j].depth_conf;
        double sum = 0, all = 0;
        int n = 0;
        for (std::size_t i = 0; i < pixels; ++i) {
          all += l2w_conf[j][i];
          if (inl[j][i]) {
            sum += l2w_conf[j][i];
            ++n;
          }
        }
        score = n ? sum / n : all / static_cast<double>(pixels);
      } else {
        pts = l2w_pts[j];
        fconf = l2w_conf[j];
        score = std::accumulate(fconf.begin(), fconf.end(), 0.0) / static_cast<double>(pixels);
        Eigen::Matrix4d rel = ExtrinsicFromPoseEncoding(&pred.pose_enc[(R + j) * 9]).inverse();
        rel.topRightCorner<3, 1>() *= s;
        c2w = P0 * rel;
      }
      auto it = result.frames.find(win[j]);
      if (it == result.frames.end() || score > it->second.score)
        result.frames[win[j]] = OfficialFrame{c2w, pts, fconf, conf_masks[j], score, static_cast<int>(w)};
      const bool low = d.placement == Placement::kPerFrame ? true : (frame_low ? *frame_low : score < o.l2w_conf_thres);
      KeyframeEntry e = frame_entry(j, pts, fconf, c2w, low, score);
      if (is_keyframe(static_cast<int>(j))) db.AddOrUpdate(win[j], e);
      new_pool[win[j]] = std::move(e);
    }
    prev_pool = std::move(new_pool);
    ++result.placements[report.placement];
    result.windows.push_back(report);
    if (o.progress) o.progress(static_cast<int>(w) + 1, static_cast<int>(windows.size()));
  }

  // The pose graph over the windows, and its corrections of every frame.
  std::vector<Sim3d> init;
  for (std::size_t w = 0; w < windows.size(); ++w) init.push_back(nodes.at(static_cast<int>(w)));
  const OfficialPgoResult pgo = OptimizeWindows(init, anchors, loops);
  result.nodes = pgo.nodes;
  result.pose_graph_report = pgo.report;
  result.num_anchor_edges = static_cast<int>(anchors.size());
  result.num_loop_edges = static_cast<int>(pgo.loop_information.size());
  for (auto& [f, fr] : result.frames) {
    const Sim3d& c = pgo.corrections[fr.window];
    fr.points = Transform(c, fr.points);
    fr.global_from_cam = ApplyToPose(c, fr.global_from_cam);
  }
  return result;
}

std::vector<double> Covisibility(FeatureSource& source, int a, const std::vector<int>& bs,
                                 const FrameSelectionOptions& o) {
  std::vector<double> out;
  const int res = o.res;
  for (int b : bs) {
    const std::vector<FrameFeatures> f = source.Predict({a, b});
    MAGIST3R_REQUIRE(f.size() == 2 && f[0].world_points.size() == static_cast<std::size_t>(res) * res,
                     "feature source: a frame pair must give two ", res, "x", res, " predictions");
    std::vector<Eigen::Vector3d> P;
    for (std::size_t i = 0; i < f[0].world_points.size(); ++i)
      if (f[0].depth_conf[i] > o.depth_conf_thres && f[0].world_points[i].allFinite())
        P.push_back(f[0].world_points[i].cast<double>());
    if (P.size() < 50) {
      out.push_back(0.0);
      continue;
    }
    const Eigen::Matrix4d w2c = f[1].window_from_cam.inverse();
    const Eigen::Matrix3d& K = f[1].intrinsics;
    int hits = 0;
    for (const Eigen::Vector3d& p : P) {
      const Eigen::Vector3d pc = w2c.topLeftCorner<3, 3>() * p + w2c.topRightCorner<3, 1>();
      const double z = pc.z();
      const Eigen::Vector3d uv = K * pc;
      const double u = uv.x() / std::max(z, 1e-6), v = uv.y() / std::max(z, 1e-6);
      if (!(z > 0 && u >= 0 && u <= res - 1 && v >= 0 && v <= res - 1)) continue;
      const std::size_t i = static_cast<std::size_t>(std::nearbyint(v)) * res + static_cast<std::size_t>(std::nearbyint(u));
      const double d = f[1].cam_points[i].z();
      if (d > 0 && std::abs(z - d) < 0.1 * d) ++hits;
    }
    out.push_back(static_cast<double>(hits) / static_cast<double>(P.size()));
  }
  return out;
}

std::vector<int> SelectFrames(int n, FeatureSource& source, const FrameSelectionOptions& o, int* pairs) {
  MAGIST3R_REQUIRE(n >= 1, "frame selection: no frames");
  MAGIST3R_REQUIRE(o.overlap_coarse_step >= 1 && o.overlap_max_gap >= 1 && o.overlap_min_gap >= 1,
                   "frame selection: gaps and step must be >= 1");
  std::vector<int> sel = {0};
  int count = 0;
  auto covis = [&](int f, const std::vector<int>& ks) {
    std::vector<int> bs;
    for (int k : ks) bs.push_back(f + k);
    count += static_cast<int>(bs.size());
    return Covisibility(source, f, bs, o);
  };
  while (sel.back() < n - 1) {
    const int f = sel.back();
    const int max_k = std::min(o.overlap_max_gap, n - 1 - f);
    std::vector<int> coarse;
    for (int k = o.overlap_coarse_step; k <= max_k; k += o.overlap_coarse_step) coarse.push_back(k);
    if (coarse.empty()) coarse.push_back(max_k);
    const std::vector<double> cov = covis(f, coarse);
    int fail = -1;
    for (std::size_t i = 0; i < cov.size(); ++i) {
      if (cov[i] < o.overlap_thres) {
        fail = static_cast<int>(i);
        break;
      }
    }
    int lo, hi;
    if (fail < 0) {
      lo = coarse.back();
      hi = max_k + 1;
    } else {
      lo = fail > 0 ? coarse[fail - 1] : 0;
      hi = coarse[fail];
    }
    if (hi - 1 < o.overlap_min_gap) {
      lo = hi - 1;
    }
    int k = lo;
    std::vector<int> fine;
    for (int kk = lo + 1; kk < hi; ++kk) fine.push_back(kk);
    if (!fine.empty()) {
      const std::vector<double> c = covis(f, fine);
      for (std::size_t i = 0; i < fine.size(); ++i) {
        if (c[i] < o.overlap_thres) break;
        k = fine[i];
      }
    }
    sel.push_back(f + std::max({k, std::min(o.overlap_min_gap, n - 1 - f), 1}));
  }
  if (pairs) *pairs = count;
  return sel;
}

void SampleCloud(const OfficialResult& result, const OfficialOptions& o, std::vector<Eigen::Vector3f>* points,
                 std::vector<Eigen::Matrix<std::uint8_t, 3, 1>>* colors) {
  points->clear();
  colors->clear();
  if (result.frames.empty()) return;
  std::mt19937_64 rng(o.seed);
  const std::size_t budget = std::max<std::size_t>(1, o.num_points / result.frames.size());
  for (const auto& [f, fr] : result.frames) {
    const std::size_t n = fr.points.size();
    std::vector<bool> finite(n), m(n);
    bool any = false;
    for (std::size_t i = 0; i < n; ++i) {
      finite[i] = fr.points[i].allFinite();
      m[i] = finite[i] && fr.valid[i];
      any = any || m[i];
    }
    if (!any) m = finite;
    std::vector<double> c;
    for (std::size_t i = 0; i < n; ++i)
      if (m[i]) c.push_back(fr.conf[i]);
    if (c.empty()) continue;
    // np.quantile (linear) of the kept confidences.
    std::sort(c.begin(), c.end());
    const double pos = (1.0 - o.ply_keep_ratio) * static_cast<double>(c.size() - 1);
    const std::size_t lo = static_cast<std::size_t>(pos), hi = std::min(lo + 1, c.size() - 1);
    const double thr = c[lo] + (pos - static_cast<double>(lo)) * (c[hi] - c[lo]);
    std::vector<std::size_t> idx;
    for (std::size_t i = 0; i < n; ++i)
      if (m[i] && fr.conf[i] >= thr) idx.push_back(i);
    if (idx.size() > budget) {
      std::shuffle(idx.begin(), idx.end(), rng);
      idx.resize(budget);
      std::sort(idx.begin(), idx.end());
    }
    auto it = result.rgb.find(f);
    for (std::size_t i : idx) {
      points->push_back(fr.points[i]);
      if (it != result.rgb.end() && it->second.size() == 3 * n)
        colors->emplace_back(it->second[3 * i], it->second[3 * i + 1], it->second[3 * i + 2]);
      else
        colors->emplace_back(128, 128, 128);
    }
  }
}

}  // namespace magist3r::official
