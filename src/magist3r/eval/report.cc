#include "magist3r/eval/report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "magist3r/util/check.h"
#include "magist3r/viewer/viewer_page.h"
#include "magist3r/viewer/viewer_scene.h"

namespace fs = std::filesystem;

namespace magist3r {
namespace {

// Points of the report's 3D view (about 1.5 MB in the page, with three.js's 0.9 MB).
constexpr std::size_t kReport3dPoints = 100000;

constexpr double kCm = 100.0;
const char* const kPalette[] = {"#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd",
                                "#8c564b", "#e377c2", "#17becf", "#bcbd22", "#7f7f7f"};

std::string Color(std::size_t i) { return kPalette[i % (sizeof(kPalette) / sizeof(*kPalette))]; }

std::string Fmt(double v, int precision = 2) {
  if (!std::isfinite(v)) return "n/a";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", precision, v);
  return buf;
}

std::string Escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

nlohmann::ordered_json StatsCm(const ErrorStats& s, const std::string& prefix) {
  nlohmann::ordered_json j;
  j[prefix + "rmse_cm"] = s.rmse * kCm;
  j[prefix + "mean_cm"] = s.mean * kCm;
  j[prefix + "median_cm"] = s.median * kCm;
  j[prefix + "std_cm"] = s.std * kCm;
  j[prefix + "min_cm"] = s.min * kCm;
  j[prefix + "max_cm"] = s.max * kCm;
  return j;
}

nlohmann::ordered_json TransformJson(const Sim3d& T) {
  const Eigen::Quaterniond& q = T.rotation;
  return nlohmann::ordered_json{{"scale", T.scale},
          {"rotation_xyzw", {q.x(), q.y(), q.z(), q.w()}},
          {"translation", {T.translation.x(), T.translation.y(), T.translation.z()}}};
}

// A "nice" tick step for a range.
double TickStep(double range, int target = 6) {
  if (!(range > 0)) return 1.0;
  const double raw = range / target;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * p >= raw) return m * p;
  return 10 * p;
}

std::string TickLabel(double v, double step) {
  const int decimals = std::max(0, static_cast<int>(-std::floor(std::log10(step) + 1e-9)));
  if (std::abs(v) < step * 1e-6) v = 0;
  return Fmt(v, decimals);
}

nlohmann::ordered_json PairsJson(const std::vector<LoopPair>& pairs, const std::vector<double>& overlaps) {
  nlohmann::ordered_json out = nlohmann::ordered_json::array();
  for (std::size_t i = 0; i < pairs.size(); ++i)
    out.push_back({{"a", {pairs[i].agent_a, pairs[i].submap_a}},
                   {"b", {pairs[i].agent_b, pairs[i].submap_b}},
                   {"overlap", overlaps[i]}});
  return out;
}

nlohmann::ordered_json LoopJson(const LoopEvaluation& e, double min_overlap) {
  nlohmann::ordered_json by_pair = nlohmann::ordered_json::array();
  for (const AgentPairLoops& p : e.by_agent_pair)
    by_pair.push_back({{"agents", {p.agent_a, p.agent_b}},
                       {"true_loops", p.true_loops},
                       {"detected", p.detected},
                       {"true_positives", p.true_positives},
                       {"recall", p.recall},
                       {"precision", p.precision}});
  return nlohmann::ordered_json{{"pairs", e.num_pairs},
                                {"true_loops", e.true_loops},
                                {"detected", e.detected},
                                {"true_positives", e.true_positives},
                                {"false_positives", e.false_positives},
                                {"precision", e.precision},
                                {"recall", e.recall},
                                {"min_overlap", min_overlap},
                                {"missed", PairsJson(e.missed_pairs, e.missed_overlaps)},
                                {"false_positive_pairs", PairsJson(e.false_positive_pairs, e.false_positive_overlaps)},
                                {"by_agent_pair", by_pair}};
}

// Rows of the loop table: label and evaluation.
std::vector<std::pair<std::string, const LoopEvaluation*>> LoopRows(const EvalResult& r) {
  std::vector<std::pair<std::string, const LoopEvaluation*>> rows;
  if (r.loops) rows.emplace_back("all (intra + inter)", &*r.loops);
  if (r.inter_agent_loops) rows.emplace_back("inter-agent", &*r.inter_agent_loops);
  if (r.inter_agent_window_loops)
    rows.emplace_back("inter-agent, any frames of the windows", &*r.inter_agent_window_loops);
  return rows;
}

}  // namespace

std::string LoopSummaryLine(const EvalResult& r) {
  if (!r.inter_agent_loops) return "";
  const LoopEvaluation& e = *r.inter_agent_loops;
  return StrCat("loops: inter-agent precision ", Fmt(e.precision, 3), " (", e.true_positives, "/", e.detected,
                "), recall ", Fmt(e.recall, 3), " (", e.true_positives, "/", e.true_loops, ") at overlap >= ",
                r.options.loops.min_overlap);
}

std::pair<int, int> LargestSpreadAxes(const std::vector<Eigen::Vector3d>& points) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero(), var = Eigen::Vector3d::Zero();
  for (const auto& p : points) mean += p;
  if (!points.empty()) mean /= points.size();
  for (const auto& p : points) var += (p - mean).cwiseAbs2();
  int smallest = 0;
  for (int k = 1; k < 3; ++k)
    if (var(k) < var(smallest)) smallest = k;
  // Ties (e.g. no points) keep x and z, the floor plane of OpenCV-style frames.
  if (var.isZero()) smallest = 1;
  const int a = smallest == 0 ? 1 : 0;
  const int b = smallest == 2 ? 1 : 2;
  return {a, b};
}

std::string SvgLinePlot(const std::vector<SvgSeries>& series, const std::string& title,
                        const std::string& x_label, const std::string& y_label, bool equal_aspect,
                        int width, int height) {
  const double left = 70, right = 160, top = 36, bottom = 50;
  const double pw = width - left - right, ph = height - top - bottom;
  double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
  for (const auto& s : series)
    for (const auto& p : s.points) {
      if (!p.allFinite()) continue;
      x0 = std::min(x0, p.x());
      x1 = std::max(x1, p.x());
      y0 = std::min(y0, p.y());
      y1 = std::max(y1, p.y());
    }
  if (!(x0 <= x1)) x0 = 0, x1 = 1, y0 = 0, y1 = 1;
  if (x1 - x0 < 1e-9) x0 -= 0.5, x1 += 0.5;
  if (y1 - y0 < 1e-9) y0 -= 0.5, y1 += 0.5;
  // 4% margin.
  const double mx = 0.04 * (x1 - x0), my = 0.04 * (y1 - y0);
  x0 -= mx, x1 += mx, y0 -= my, y1 += my;
  if (equal_aspect) {
    const double scale = std::max((x1 - x0) / pw, (y1 - y0) / ph);
    const double cx = 0.5 * (x0 + x1), cy = 0.5 * (y0 + y1);
    x0 = cx - 0.5 * scale * pw, x1 = cx + 0.5 * scale * pw;
    y0 = cy - 0.5 * scale * ph, y1 = cy + 0.5 * scale * ph;
  }
  auto X = [&](double x) { return left + (x - x0) / (x1 - x0) * pw; };
  auto Y = [&](double y) { return top + (y1 - y) / (y1 - y0) * ph; };

  std::ostringstream o;
  o << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << width << "\" height=\"" << height
    << "\" viewBox=\"0 0 " << width << " " << height
    << "\" font-family=\"sans-serif\" font-size=\"12\">\n";
  o << "<rect x=\"0\" y=\"0\" width=\"" << width << "\" height=\"" << height
    << "\" fill=\"white\"/>\n";
  o << "<text x=\"" << left + pw / 2 << "\" y=\"20\" text-anchor=\"middle\" font-size=\"14\">"
    << Escape(title) << "</text>\n";
  o << "<rect x=\"" << left << "\" y=\"" << top << "\" width=\"" << pw << "\" height=\"" << ph
    << "\" fill=\"none\" stroke=\"#444\"/>\n";
  const double sx = TickStep(x1 - x0), sy = TickStep(y1 - y0);
  for (double v = std::ceil(x0 / sx) * sx; v <= x1 + 1e-12; v += sx) {
    o << "<line x1=\"" << X(v) << "\" y1=\"" << top << "\" x2=\"" << X(v) << "\" y2=\""
      << top + ph << "\" stroke=\"#ddd\"/>";
    o << "<text x=\"" << X(v) << "\" y=\"" << top + ph + 16 << "\" text-anchor=\"middle\">"
      << TickLabel(v, sx) << "</text>\n";
  }
  for (double v = std::ceil(y0 / sy) * sy; v <= y1 + 1e-12; v += sy) {
    o << "<line x1=\"" << left << "\" y1=\"" << Y(v) << "\" x2=\"" << left + pw << "\" y2=\""
      << Y(v) << "\" stroke=\"#ddd\"/>";
    o << "<text x=\"" << left - 6 << "\" y=\"" << Y(v) + 4 << "\" text-anchor=\"end\">"
      << TickLabel(v, sy) << "</text>\n";
  }
  o << "<text x=\"" << left + pw / 2 << "\" y=\"" << height - 12 << "\" text-anchor=\"middle\">"
    << Escape(x_label) << "</text>\n";
  o << "<text transform=\"translate(16," << top + ph / 2
    << ") rotate(-90)\" text-anchor=\"middle\">" << Escape(y_label) << "</text>\n";
  for (std::size_t k = 0; k < series.size(); ++k) {
    const SvgSeries& s = series[k];
    o << "<polyline fill=\"none\" stroke=\"" << s.color << "\" stroke-width=\"1.6\""
      << (s.dashed ? " stroke-dasharray=\"5,3\"" : "") << " points=\"";
    for (const auto& p : s.points)
      if (p.allFinite()) o << Fmt(X(p.x()), 1) << "," << Fmt(Y(p.y()), 1) << " ";
    o << "\"/>\n";
    const double ly = top + 14 + 18 * k;
    o << "<line x1=\"" << left + pw + 10 << "\" y1=\"" << ly - 4 << "\" x2=\"" << left + pw + 34
      << "\" y2=\"" << ly - 4 << "\" stroke=\"" << s.color << "\" stroke-width=\"2\""
      << (s.dashed ? " stroke-dasharray=\"5,3\"" : "") << "/>";
    o << "<text x=\"" << left + pw + 40 << "\" y=\"" << ly << "\">" << Escape(s.label)
      << "</text>\n";
  }
  o << "</svg>\n";
  return o.str();
}

nlohmann::ordered_json MetricsToJson(const EvalResult& r) {
  const TrajectoryMetrics& t = r.trajectory;
  nlohmann::ordered_json j;
  j["ground_truth"] = r.gt_path;
  j["run"] = r.run_dir;
  j["alignment"] = ToString(t.alignment);
  j["association"] = ToString(r.options.association.mode);
  j["rpe_delta"] = t.rpe_delta;
  int total = 0;
  for (const auto& a : t.agents) total += a.num_poses;
  if (r.has_world_trajectories) {
    nlohmann::ordered_json joint = StatsCm(t.ate_joint, "ate_");
    joint["num_poses"] = total;
    joint["agents_in_world"] = t.agents.size();
    joint["agents_scored"] = r.coverage.size();
    joint["coverage"] = r.team_coverage;
    joint["gt_from_est"] = TransformJson(t.joint_gt_from_est);
    j["joint"] = joint;
  } else {
    j["joint"] = nullptr;
  }
  nlohmann::ordered_json cov;
  cov["team"] = r.team_coverage;
  cov["covered_frames"] = r.team_covered_frames;
  cov["evaluated_frames"] = r.team_evaluated_frames;
  cov["definition"] =
      "share of each agent's evaluated frames (every window frame) that the run places in the world frame";
  const LinkableBound& lb = r.linkable;
  nlohmann::ordered_json bound;
  bound["known"] = lb.known;
  bound["definition"] =
      "agents joined to the world agent through co-visible ground-truth frames (the dataset's overlap.json "
      "covisibility graph); bound: their share of the evaluated frames; coverage_of_bound: covered frames / "
      "their evaluated frames";
  bound["world_agent"] = lb.world_agent;
  if (lb.known) {
    bound["source"] = lb.source;
    bound["agents"] = lb.linkable_agents;
    bound["linkable_frames"] = lb.linkable_frames;
    bound["bound"] = lb.bound;
    bound["coverage_of_bound"] = lb.coverage_of_bound;
  } else {
    bound["bound"] = nullptr;
    bound["coverage_of_bound"] = nullptr;
    bound["note"] = lb.note;
  }
  cov["linkable_bound"] = bound;
  cov["agents"] = nlohmann::ordered_json::array();
  for (const AgentCoverage& c : r.coverage)
    cov["agents"].push_back(nlohmann::ordered_json{{"name", c.agent},
                                                   {"in_world", c.note.empty()},
                                                   {"linkable", lb.known ? nlohmann::ordered_json(c.linkable)
                                                                         : nlohmann::ordered_json(nullptr)},
                                                   {"coverage", c.coverage},
                                                   {"covered_frames", c.covered_frames},
                                                   {"evaluated_frames", c.evaluated_frames},
                                                   {"frames_from", c.frames_origin},
                                                   {"note", c.note}});
  j["coverage"] = cov;
  j["parts"] = nlohmann::ordered_json::array();
  for (const PartMetrics& p : r.parts) {
    nlohmann::ordered_json pj;
    pj["label"] = p.label;
    pj["agents"] = p.agents;
    pj["files"] = p.files;
    pj["num_poses"] = p.num_poses;
    pj.update(StatsCm(p.ate, "ate_"));
    pj["gt_from_est"] = TransformJson(p.gt_from_est);
    j["parts"].push_back(pj);
  }
  j["agents"] = nlohmann::ordered_json::array();
  for (const auto& a : t.agents) {
    nlohmann::ordered_json aj;
    aj["name"] = a.agent;
    aj["num_poses"] = a.num_poses;
    aj.update(StatsCm(a.ate, "ate_"));
    aj.update(StatsCm(a.ate_joint, "ate_joint_"));
    aj.update(StatsCm(a.rpe_translation, "rpe_trans_"));
    aj["rpe_rot_rmse_deg"] = a.rpe_rotation_deg.rmse;
    aj["rpe_rot_mean_deg"] = a.rpe_rotation_deg.mean;
    aj["rpe_pairs"] = a.rpe_translation.count;
    aj["gt_from_est"] = TransformJson(a.gt_from_est);
    j["agents"].push_back(aj);
  }
  if (r.reconstruction) {
    const ReconstructionMetrics& m = *r.reconstruction;
    j["reconstruction"] = nlohmann::ordered_json{
        {"accuracy_cm", m.accuracy * kCm},
        {"accuracy_median_cm", m.accuracy_median * kCm},
        {"completeness_cm", m.completeness * kCm},
        {"completeness_median_cm", m.completeness_median * kCm},
        {"completion_ratio", m.completion_ratio},
        {"completion_threshold_cm", m.completion_threshold * kCm},
        {"precision", m.precision},
        {"recall", m.recall},
        {"fscore", m.fscore},
        {"fscore_threshold_cm", m.fscore_threshold * kCm},
        {"num_est_points", m.num_est_points},
        {"num_gt_points", m.num_gt_points},
        {"est_cloud", r.est_cloud_path},
        {"gt_cloud", r.gt_cloud_origin},
        {"gt_cloud_spacing_cm", r.gt_cloud_spacing * kCm},
        {"gt_cloud_note", r.gt_cloud_note},
    };
  } else {
    j["reconstruction"] = nullptr;
  }
  if (r.loops && r.inter_agent_loops) {
    const double min_overlap = r.options.loops.min_overlap;
    j["loops"] = nlohmann::ordered_json{{"all", LoopJson(*r.loops, min_overlap)},
                                        {"inter_agent", LoopJson(*r.inter_agent_loops, min_overlap)}};
    // True loops by any of the windows' first, key and last frames.
    if (r.inter_agent_window_loops)
      j["loops"]["inter_agent_windows"] = LoopJson(*r.inter_agent_window_loops, min_overlap);
  } else {
    j["loops"] = nullptr;
  }
  return j;
}

std::string MetricsMarkdown(const EvalResult& r) {
  const TrajectoryMetrics& t = r.trajectory;
  std::ostringstream o;
  o << "# Evaluation\n\n";
  o << "Ground truth `" << r.gt_path << "`, run `" << r.run_dir << "`, alignment `"
    << ToString(t.alignment) << "`, association by " << ToString(r.options.association.mode)
    << ", RPE delta " << t.rpe_delta << ".\n\n";
  o << "**Team: " << CoverageSummaryLine(r) << ".**\n\n";
  o << "## Coverage (frames placed in the world frame)\n\n";
  const LinkableBound& lb = r.linkable;
  o << "| agent | evaluated frames | in the world frame | coverage | linkable | note |\n";
  o << "| --- | ---: | ---: | ---: | --- | --- |\n";
  for (const AgentCoverage& c : r.coverage)
    o << "| " << c.agent << " | " << c.evaluated_frames << " | " << c.covered_frames << " | "
      << Fmt(100 * c.coverage, 1) << "% | " << (lb.known ? (c.linkable ? "yes" : "no") : "?") << " | "
      << (c.note.empty() ? "" : c.note) << " |\n";
  o << "| **team** | " << r.team_evaluated_frames << " | " << r.team_covered_frames << " | **"
    << Fmt(100 * r.team_coverage, 1) << "%** | | |\n\n";
  if (lb.known)
    o << "Linkable bound (agents joined to " << lb.world_agent
      << " through co-visible ground-truth frames, from `" << lb.source << "`): " << lb.linkable_agents.size()
      << " of " << r.coverage.size() << " agents, " << Fmt(100 * lb.bound, 1)
      << "% of the frames; coverage relative to the bound **" << Fmt(100 * lb.coverage_of_bound, 1)
      << "%** (plain coverage " << Fmt(100 * r.team_coverage, 1) << "%).\n\n";
  else
    o << "Linkable bound unknown: " << lb.note << ".\n\n";
  o << "## Trajectories in the world frame (cm, degrees)\n\n";
  o << "| agent | poses | ATE RMSE | ATE mean | ATE max | ATE RMSE (joint align) | RPE trans RMSE | "
       "RPE rot RMSE (deg) | scale |\n";
  o << "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n";
  int total = 0;
  for (const auto& a : t.agents) {
    total += a.num_poses;
    o << "| " << a.agent << " | " << a.num_poses << " | " << Fmt(a.ate.rmse * kCm) << " | "
      << Fmt(a.ate.mean * kCm) << " | " << Fmt(a.ate.max * kCm) << " | "
      << Fmt(a.ate_joint.rmse * kCm) << " | " << Fmt(a.rpe_translation.rmse * kCm) << " | "
      << Fmt(a.rpe_rotation_deg.rmse, 3) << " | " << Fmt(a.gt_from_est.scale, 4) << " |\n";
  }
  o << "| **all (joint)** | " << total << " | " << Fmt(t.ate_joint.rmse * kCm) << " | "
    << Fmt(t.ate_joint.mean * kCm) << " | " << Fmt(t.ate_joint.max * kCm) << " | "
    << Fmt(t.ate_joint.rmse * kCm) << " | | | " << Fmt(t.joint_gt_from_est.scale, 4) << " |\n\n";
  if (!r.parts.empty()) {
    o << "## Parts outside the world frame (each with its own alignment; not in the joint ATE)\n\n";
    o << "| part | agents | poses | ATE RMSE | ATE max | scale |\n| --- | --- | ---: | ---: | ---: | ---: |\n";
    for (const PartMetrics& p : r.parts) {
      std::string agents;
      for (const std::string& a : p.agents) agents += (agents.empty() ? "" : ", ") + a;
      o << "| " << p.label << " | " << agents << " | " << p.num_poses << " | " << Fmt(p.ate.rmse * kCm) << " | "
        << Fmt(p.ate.max * kCm) << " | " << Fmt(p.gt_from_est.scale, 4) << " |\n";
    }
    o << "\n";
  }
  if (r.reconstruction) {
    const ReconstructionMetrics& m = *r.reconstruction;
    o << "## Reconstruction (cm)\n\n";
    o << "| accuracy | completeness | completion ratio (<" << Fmt(m.completion_threshold * kCm, 0)
      << " cm) | precision | recall | F-score (<" << Fmt(m.fscore_threshold * kCm, 0)
      << " cm) | est points | GT points |\n";
    o << "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n";
    o << "| " << Fmt(m.accuracy * kCm) << " | " << Fmt(m.completeness * kCm) << " | "
      << Fmt(m.completion_ratio * 100, 1) << "% | " << Fmt(m.precision * 100, 1) << "% | "
      << Fmt(m.recall * 100, 1) << "% | " << Fmt(m.fscore * 100, 1) << "% | " << m.num_est_points
      << " | " << m.num_gt_points << " |\n\n";
    o << "Estimated cloud `" << r.est_cloud_path << "`; ground-truth cloud from "
      << r.gt_cloud_origin << ", points " << Fmt(r.gt_cloud_spacing * kCm, 2) << " cm apart (median).\n";
    if (!r.gt_cloud_note.empty()) o << "\n**Warning:** " << r.gt_cloud_note << ".\n";
  } else {
    o << (r.has_world_trajectories ? "Reconstruction not evaluated.\n"
                                   : "Reconstruction not evaluated: no agent is in the world frame.\n");
  }
  if (!LoopRows(r).empty()) {
    o << "\n## Loops (true loop: ground-truth view overlap >= " << Fmt(r.options.loops.min_overlap, 2)
      << ")\n\n";
    o << "| loops | pairs | true loops | detected | TP | FP | precision | recall |\n";
    o << "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n";
    for (const auto& [label, e] : LoopRows(r))
      o << "| " << label << " | " << e->num_pairs << " | " << e->true_loops << " | " << e->detected << " | "
        << e->true_positives << " | " << e->false_positives << " | " << Fmt(e->precision * 100, 1) << "% | "
        << Fmt(e->recall * 100, 1) << "% |\n";
    if (r.inter_agent_loops && !r.inter_agent_loops->by_agent_pair.empty()) {
      o << "\nInter-agent loops by pair of agents:\n\n";
      o << "| agents | true loops | detected | TP | precision | recall |\n";
      o << "| --- | ---: | ---: | ---: | ---: | ---: |\n";
      for (const AgentPairLoops& p : r.inter_agent_loops->by_agent_pair)
        o << "| " << p.agent_a << " - " << p.agent_b << " | " << p.true_loops << " | " << p.detected << " | "
          << p.true_positives << " | " << Fmt(p.precision * 100, 1) << "% | " << Fmt(p.recall * 100, 1) << "% |\n";
    }
  }
  return o.str();
}

std::string ReportHtml(const EvalResult& r) {
  std::vector<Eigen::Vector3d> all_gt;
  for (const auto& p : r.plots) all_gt.insert(all_gt.end(), p.gt_positions.begin(), p.gt_positions.end());
  const auto [a, b] = LargestSpreadAxes(all_gt);
  const char* axis_name[] = {"x", "y", "z"};
  std::vector<SvgSeries> map_series, error_series;
  for (std::size_t k = 0; k < r.plots.size(); ++k) {
    const AgentPlotData& p = r.plots[k];
    SvgSeries gt{p.agent + " GT", Color(k), true, {}};
    SvgSeries est{p.agent + " est", Color(k), false, {}};
    SvgSeries err{p.agent, Color(k), false, {}};
    for (std::size_t i = 0; i < p.gt_positions.size(); ++i) {
      gt.points.emplace_back(p.gt_positions[i](a), p.gt_positions[i](b));
      est.points.emplace_back(p.est_positions[i](a), p.est_positions[i](b));
      err.points.emplace_back(p.timestamps[i] - p.timestamps.front(), p.errors[i] * kCm);
    }
    map_series.push_back(std::move(gt));
    map_series.push_back(std::move(est));
    error_series.push_back(std::move(err));
  }
  std::string md = MetricsMarkdown(r);
  std::ostringstream o;
  o << "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>magist3r evaluation</title>\n"
       "<style>body{font-family:sans-serif;margin:2em;max-width:1100px}table{border-collapse:"
       "collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:4px 8px;text-align:right}"
       "td:first-child,th:first-child{text-align:left}</style></head><body>\n";
  o << "<h1>magist3r evaluation</h1>\n<p>Ground truth <code>" << Escape(r.gt_path)
    << "</code>, run <code>" << Escape(r.run_dir) << "</code>, alignment <b>"
    << ToString(r.trajectory.alignment) << "</b> (one alignment for all agents in the plots).</p>\n";
  // Tables, from the same numbers as metrics.md.
  const TrajectoryMetrics& t = r.trajectory;
  o << "<p><b>Team: " << Escape(CoverageSummaryLine(r)) << ".</b></p>\n";
  const LinkableBound& lb = r.linkable;
  o << "<h2>Coverage</h2>\n<table><tr><th>agent</th><th>evaluated frames</th><th>in the world frame</th>"
       "<th>coverage</th><th>linkable</th><th>note</th></tr>\n";
  for (const AgentCoverage& c : r.coverage)
    o << "<tr><td>" << Escape(c.agent) << "</td><td>" << c.evaluated_frames << "</td><td>" << c.covered_frames
      << "</td><td>" << Fmt(100 * c.coverage, 1) << "%</td><td>"
      << (lb.known ? (c.linkable ? "yes" : "no") : "?") << "</td><td>" << Escape(c.note) << "</td></tr>\n";
  o << "<tr><td><b>team</b></td><td>" << r.team_evaluated_frames << "</td><td>" << r.team_covered_frames
    << "</td><td><b>" << Fmt(100 * r.team_coverage, 1) << "%</b></td><td></td><td></td></tr></table>\n";
  if (lb.known)
    o << "<p>Linkable bound (agents joined to " << Escape(lb.world_agent)
      << " through co-visible ground-truth frames, from <code>" << Escape(lb.source) << "</code>): "
      << lb.linkable_agents.size() << " of " << r.coverage.size() << " agents, " << Fmt(100 * lb.bound, 1)
      << "% of the frames; coverage relative to the bound <b>" << Fmt(100 * lb.coverage_of_bound, 1)
      << "%</b> (plain coverage " << Fmt(100 * r.team_coverage, 1) << "%).</p>\n";
  else
    o << "<p>Linkable bound unknown: " << Escape(lb.note) << ".</p>\n";
  o << "<h2>Trajectories</h2>\n<table><tr><th>agent</th><th>poses</th><th>ATE RMSE (cm)</th>"
       "<th>ATE RMSE, joint alignment (cm)</th><th>RPE trans RMSE (cm)</th><th>RPE rot RMSE "
       "(deg)</th><th>scale</th></tr>\n";
  int total = 0;
  for (const auto& ag : t.agents) {
    total += ag.num_poses;
    o << "<tr><td>" << Escape(ag.agent) << "</td><td>" << ag.num_poses << "</td><td>"
      << Fmt(ag.ate.rmse * kCm) << "</td><td>" << Fmt(ag.ate_joint.rmse * kCm) << "</td><td>"
      << Fmt(ag.rpe_translation.rmse * kCm) << "</td><td>" << Fmt(ag.rpe_rotation_deg.rmse, 3)
      << "</td><td>" << Fmt(ag.gt_from_est.scale, 4) << "</td></tr>\n";
  }
  o << "<tr><td><b>all (joint)</b></td><td>" << total << "</td><td></td><td><b>"
    << Fmt(t.ate_joint.rmse * kCm) << "</b></td><td></td><td></td><td>"
    << Fmt(t.joint_gt_from_est.scale, 4) << "</td></tr></table>\n";
  if (r.reconstruction) {
    const ReconstructionMetrics& m = *r.reconstruction;
    o << "<h2>Reconstruction</h2>\n<table><tr><th>accuracy (cm)</th><th>completeness (cm)</th>"
         "<th>completion ratio</th><th>precision</th><th>recall</th><th>F-score</th></tr>\n<tr><td>"
      << Fmt(m.accuracy * kCm) << "</td><td>" << Fmt(m.completeness * kCm) << "</td><td>"
      << Fmt(m.completion_ratio * 100, 1) << "%</td><td>" << Fmt(m.precision * 100, 1)
      << "%</td><td>" << Fmt(m.recall * 100, 1) << "%</td><td>" << Fmt(m.fscore * 100, 1)
      << "%</td></tr></table>\n<p>Thresholds: completion " << Fmt(m.completion_threshold * kCm, 1)
      << " cm, F-score " << Fmt(m.fscore_threshold * kCm, 1) << " cm; " << m.num_est_points
      << " estimated and " << m.num_gt_points << " ground-truth points (" << Escape(r.gt_cloud_origin)
      << ").</p>\n";
  }
  if (!LoopRows(r).empty()) {
    o << "<h2>Loops</h2>\n<table><tr><th>loops</th><th>pairs</th><th>true loops</th><th>detected</th>"
         "<th>TP</th><th>FP</th><th>precision</th><th>recall</th></tr>\n";
    for (const auto& [label, e] : LoopRows(r))
      o << "<tr><td>" << Escape(label) << "</td><td>" << e->num_pairs << "</td><td>" << e->true_loops
        << "</td><td>" << e->detected << "</td><td>" << e->true_positives << "</td><td>" << e->false_positives
        << "</td><td>" << Fmt(e->precision * 100, 1) << "%</td><td>" << Fmt(e->recall * 100, 1)
        << "%</td></tr>\n";
    if (r.inter_agent_loops && !r.inter_agent_loops->by_agent_pair.empty()) {
      o << "</table>\n<h3>Inter-agent loops by pair of agents</h3>\n<table><tr><th>agents</th><th>true loops</th>"
           "<th>detected</th><th>TP</th><th>precision</th><th>recall</th></tr>\n";
      for (const AgentPairLoops& p : r.inter_agent_loops->by_agent_pair)
        o << "<tr><td>" << Escape(p.agent_a) << " - " << Escape(p.agent_b) << "</td><td>" << p.true_loops
          << "</td><td>" << p.detected << "</td><td>" << p.true_positives << "</td><td>"
          << Fmt(p.precision * 100, 1) << "%</td><td>" << Fmt(p.recall * 100, 1) << "%</td></tr>\n";
    }
    o << "</table>\n<p>A pair of keyframes is a true loop when their ground-truth views overlap by at least "
      << Fmt(r.options.loops.min_overlap, 2) << "; detections are the map server's accepted loops.</p>\n";
  }
  o << "<h2>Top-down view</h2>\n"
    << SvgLinePlot(map_series, "Trajectories (dashed: ground truth)",
                   std::string(axis_name[a]) + " [m]", std::string(axis_name[b]) + " [m]", true,
                   760, 560);
  o << "<h2>Position error along each trajectory</h2>\n"
    << SvgLinePlot(error_series, "Absolute position error (joint alignment)",
                   r.options.association.mode == AssociationMode::kFrameIndex
                       ? "frames since first pose"
                       : "time since first pose [s]",
                   "error [cm]", false, 760, 360);
  // The map in 3D, inside the page (opens from file:// with no server):
  // points thinned to a budget, trajectories, cameras and loops.
  o << "<h2>The map in 3D</h2>\n";
  try {
    const ViewerScene scene = LoadViewerScene(r.run_dir, kReport3dPoints);
    o << "<p>Drag to orbit, right-drag to pan, scroll to zoom; colour by agent in the panel. " << scene.first_points
      << " of " << scene.total_points() << " points of <code>global.ply</code>, evenly thinned; <code>magist3r view "
      << Escape(r.run_dir) << "</code> shows them all, more detail on request.</p>\n"
      << EmbeddedViewerSection(scene, ThreeJsSources(), 560);
  } catch (const Error& e) {
    o << "<p>No 3D view: " << Escape(e.what()) << "</p>\n";
  }
  o << "<h2>metrics.md</h2>\n<pre>" << Escape(md) << "</pre>\n</body></html>\n";
  return o.str();
}

void WriteEvalReports(const EvalResult& result, const std::string& out_dir) {
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  MAGIST3R_REQUIRE(fs::is_directory(out_dir, ec), out_dir, ": cannot create the output folder");
  auto write = [&](const std::string& name, const std::string& text) {
    const std::string path = (fs::path(out_dir) / name).string();
    std::ofstream f(path, std::ios::binary);
    MAGIST3R_REQUIRE(f.good(), path, ": cannot open for writing");
    f << text;
    f.close();
    MAGIST3R_REQUIRE(!f.fail(), path, ": write failed");
  };
  // replace: an agent name or path that is not UTF-8 must not abort the write.
  write("metrics.json", MetricsToJson(result).dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n");
  write("metrics.md", MetricsMarkdown(result));
  write("report.html", ReportHtml(result));
}

}  // namespace magist3r
