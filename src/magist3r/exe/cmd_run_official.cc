// The official MAGiSt3R reconstruction behind `magist3r run --align magma`
// (exe/official_run.h).
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "magist3r/exe/official_run.h"
#include "magist3r/geometry/point_cloud.h"
#include "magist3r/io/ply.h"
#include "magist3r/io/trajectory.h"
#include "magist3r/official/point_map_features.h"
#include "magist3r/official/reconstructor.h"
#include "magist3r/util/check.h"
#include "magist3r/util/progress.h"
#ifdef MAGIST3R_HAVE_VGGT
#include "magist3r/nn/magma/magma_backbones.h"
#include "magist3r/nn/magma/magma_runner.h"
#include "magist3r/official/backbone_features.h"
#include "magist3r/official/magma_merger.h"
#endif

namespace magist3r::cli {

#ifdef MAGIST3R_HAVE_VGGT
namespace {

using official::BackbonesFeatureSource;

nlohmann::json WindowJson(const official::WindowReport& w) {
  return {{"window", w.window},
          {"frames", w.frames},
          {"references", w.references},
          {"top_similarity", w.top_similarity},
          {"placement", w.placement},
          {"reason", w.reason},
          {"inlier_ratio", w.inlier_ratio},
          {"inlier_conf", w.inlier_conf},
          {"anchor", w.has_anchor},
          {"anchor_rel_residual", w.anchor_rel_residual},
          {"loop", w.loop}};
}

}  // namespace

std::vector<std::string> RunOfficialAgents(const OfficialRunArgs& args) {
  namespace fs = std::filesystem;
  MAGIST3R_REQUIRE(args.dataset != nullptr, "official run without a dataset");
  MAGIST3R_REQUIRE(args.stride >= 1, "--stride must be >= 1, got ", args.stride);
  MAGIST3R_REQUIRE(args.magma_random_weights || !args.magma_weights.empty(),
                   "--align magma needs --magma-weights FILE (", MagmaWeightsHelp(),
                   "), or --magma-random-weights to exercise the pipeline's logic without a checkpoint");
  MAGIST3R_REQUIRE(!(args.magma_random_weights && !args.magma_weights.empty()),
                   "--magma-weights and --magma-random-weights exclude each other");
  MagmaRunnerOptions mo;
  mo.weights = args.magma_weights;
  mo.config = args.magma_config;
  mo.device = args.device;
  mo.num_threads = args.threads;
  mo.random_weights = args.magma_random_weights;
  auto runner = MagmaRunner::Create(mo);
  const MagmaConfig& c = runner->config();
  official::TokenSizes sizes;  // for --synthetic-tokens: MAGMA's sizes, SALAD's released descriptor
  sizes.grid = c.l2w_grid;
  sizes.vggt_dim = c.vggt_dim;
  sizes.num_pose_tokens = c.num_pose_tokens;
  sizes.salad_dim = c.salad_dim;
  official::OfficialOptions oo;
  oo.res = c.l2w_res;
  if (args.paper) {
    oo.win_len = 10;
    oo.win_stride = 5;
    oo.references.salad_thres = 0.6;
  }

  std::unique_ptr<MagmaBackbones> backbones;
  // Another source's point maps with the backbones' tokens (BackboneTokensSource).
  const bool token_overlay = args.source.name != "vggt-omega" && !args.vggt_omega_weights.empty();
  if (args.source.name == "vggt-omega" || token_overlay) {
    MAGIST3R_REQUIRE(!args.synthetic_tokens, "--synthetic-tokens does not go with --source vggt-omega, which "
                     "computes the tokens");
    MAGIST3R_REQUIRE(args.resolution >= 16 && args.resolution <= 4096, "--backbone-resolution must be in [16, 4096], "
                     "got ", args.resolution);
    MagmaBackbonesOptions bo;
    bo.vggt_omega_weights = args.vggt_omega_weights;
    bo.vggt_omega_config = args.vggt_omega_config;
    bo.salad_weights = args.salad_weights;
    bo.salad_config = args.salad_config;
    bo.device = args.device;
    bo.num_threads = args.threads;
    bo.l2w_res = c.l2w_res;
    bo.l2w_grid = c.l2w_grid;
    backbones = MagmaBackbones::Create(bo);
  }
  std::vector<const AgentSequence*> seqs;
  if (args.agents.empty() || (args.agents.size() == 1 && args.agents[0] == "all")) {
    for (const auto& a : args.dataset->agents) seqs.push_back(a.get());
  } else {
    for (const std::string& name : args.agents) seqs.push_back(&args.dataset->Agent(name));
  }
  MAGIST3R_REQUIRE(!seqs.empty(), "no agents to reconstruct (option --agents)");
  auto path = [&](const std::string& name) { return (fs::path(args.out) / name).string(); };
  nlohmann::json agents = nlohmann::json::object();
  std::vector<std::string> written;
  PointCloud world;
  for (std::size_t k = 0; k < seqs.size(); ++k) {
    const AgentSequence& seq = *seqs[k];
    std::vector<int> candidates;
    for (int f = 0; f < seq.NumFrames(); f += args.stride) candidates.push_back(f);
    MAGIST3R_REQUIRE(candidates.size() >= 2, "agent ", seq.name(), ": ", candidates.size(), " frame(s) at --stride ",
                     args.stride, "; the official pipeline needs at least 2");
    std::unique_ptr<PointMapSource> points;
    std::unique_ptr<official::FeatureSource> features;
    BackbonesFeatureSource* from_backbones = nullptr;
    std::unique_ptr<official::FeatureSource> point_features;
    std::unique_ptr<BackbonesFeatureSource> token_features;
    if (token_overlay) {
      points = CreatePointMapSource(args.source);
      auto p = std::make_unique<official::PointMapFeatureSource>(*points, seq, oo.res, sizes, false);
      p->LeaveMissingTokensEmpty();
      point_features = std::move(p);
      token_features = std::make_unique<BackbonesFeatureSource>(*backbones, seq, args.resolution, oo.res);
      from_backbones = token_features.get();
      features = std::make_unique<official::BackboneTokensSource>(*point_features, *token_features);
    } else if (backbones) {
      auto b = std::make_unique<BackbonesFeatureSource>(*backbones, seq, args.resolution, oo.res);
      from_backbones = b.get();
      features = std::move(b);
    } else {
      points = CreatePointMapSource(args.source);
      features = std::make_unique<official::PointMapFeatureSource>(*points, seq, oo.res, sizes, args.synthetic_tokens);
    }
    // Frame selection: recon.py's covisibility search over the candidates (a
    // source over candidate positions, so that gaps count candidates).
    std::vector<int> frames = candidates;
    int selection_pairs = 0;
    if (args.covisibility_selection) {
      class Candidates : public official::FeatureSource {
       public:
        Candidates(official::FeatureSource& s, const std::vector<int>& c) : source_(s), c_(c) {}
        std::vector<official::FrameFeatures> Predict(const std::vector<int>& positions) override {
          std::vector<int> f;
          for (int p : positions) f.push_back(c_.at(p));
          return source_.Predict(f);
        }

       private:
        official::FeatureSource& source_;
        const std::vector<int>& c_;
      } over_candidates(*features, candidates);
      official::FrameSelectionOptions fso;
      fso.res = oo.res;
      frames.clear();
      for (int p : official::SelectFrames(static_cast<int>(candidates.size()), over_candidates, fso, &selection_pairs))
        frames.push_back(candidates[p]);
      std::printf("%s: %zu of %zu frames selected by covisibility (%d pair predictions)\n", seq.name().c_str(),
                  frames.size(), candidates.size(), selection_pairs);
    }
    MAGIST3R_REQUIRE(frames.size() >= 2, "agent ", seq.name(), ": frame selection kept ", frames.size(),
                     " frame(s); the official pipeline needs at least 2");
    official::MagmaMerger merger(*runner);
    const int windows =
        static_cast<int>(official::MakeWindows(static_cast<int>(frames.size()), oo.win_len, oo.win_stride).size());
    ProgressBar bar(seq.name() + " windows", static_cast<std::size_t>(windows), args.progress);
    oo.progress = [&](int, int) { bar.Tick(); };
    const official::OfficialResult r = official::Reconstruct(frames, *features, merger, oo);
    bar.Finish();

    Trajectory traj;
    for (const auto& [f, fr] : r.frames) {
      TimedPose p;
      p.timestamp = seq.Timestamp(f);
      p.world_from_cam.rotation = Eigen::Quaterniond(Eigen::Matrix3d(fr.global_from_cam.topLeftCorner<3, 3>())).normalized();
      p.world_from_cam.translation = fr.global_from_cam.topRightCorner<3, 1>();
      traj.push_back(p);
    }
    WriteTumTrajectory(path(seq.name() + ".tum"), traj);
    PointCloud cloud;
    official::SampleCloud(r, oo, &cloud.points, &cloud.colors);
    WritePly(path(seq.name() + ".ply"), cloud);
    if (k == 0) world = cloud;
    nlohmann::json windows_json = nlohmann::json::array();
    for (const auto& w : r.windows) windows_json.push_back(WindowJson(w));
    agents[seq.name()] = {{"in_world", k == 0},
                          {"frames_used", static_cast<int>(frames.size())},
                          {"files", {seq.name() + ".tum", seq.name() + ".ply"}},
                          {"official",
                           {{"windows", windows_json},
                            {"placements", r.placements},
                            {"anchor_edges", r.num_anchor_edges},
                            {"loop_edges", r.num_loop_edges},
                            {"pose_graph", r.pose_graph_report},
                            {"magma_seconds", merger.seconds},
                            {"backbone_seconds", from_backbones ? from_backbones->seconds : 0.0},
                            {"frames_selected", frames},
                            {"window", oo.win_len},
                            {"window_stride", oo.win_stride},
                            {"salad_thres", oo.references.salad_thres},
                            {"selection_pairs", selection_pairs}}}};
    if (k > 0) agents[seq.name()]["link_failure"] = "the official pipeline reconstructs each agent on its own";
    std::string counts;
    for (const auto& [name, n] : r.placements) counts += StrCat(counts.empty() ? "" : ", ", n, " ", name);
    std::printf("%s: %zu frames, %d windows of %d every %d (%s), %d anchor and %d loop edges, MAGMA %.1f s\n",
                seq.name().c_str(), frames.size(), windows, oo.win_len, oo.win_stride,
                counts.empty() ? "first only" : counts.c_str(), r.num_anchor_edges, r.num_loop_edges, merger.seconds);
    written.push_back(seq.name());
  }
  MAGIST3R_REQUIRE(!world.empty(), "the reconstructed map has no points (map.ply would be empty)");
  WritePly(path("map.ply"), world);
  nlohmann::json run = {{"options", args.options_json}, {"agents", agents},
                        {"pipeline", "official (ZoranGong/magist3r recon.py, one agent at a time)"},
                        {"magma", {{"config", nlohmann::json::parse(c.ToJson())},
                                   {"weights", args.magma_random_weights ? "random" : args.magma_weights}}}};
  std::FILE* f = std::fopen(path("run.json").c_str(), "w");
  MAGIST3R_REQUIRE(f != nullptr, "cannot write ", path("run.json"));
  const std::string text = run.dump(2) + "\n";
  std::fwrite(text.data(), 1, text.size(), f);
  std::fclose(f);
  return written;
}
#else
std::vector<std::string> RunOfficialAgents(const OfficialRunArgs&) {
  ThrowError("--align magma: this binary was built without LibTorch (MAGIST3R_WITH_TORCH=OFF), so MAGMA is absent");
}
#endif

}  // namespace magist3r::cli
