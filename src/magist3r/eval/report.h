// Reports of an evaluation: metrics.json, metrics.md (Markdown tables) and
// report.html (self-contained, inline SVG plots: top-down trajectories, ground
// truth dashed and estimate solid, one colour per agent; error along each
// trajectory). Lengths in the reports are in cm.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "magist3r/eval/evaluate_run.h"

namespace magist3r {

nlohmann::ordered_json MetricsToJson(const EvalResult& result);
std::string MetricsMarkdown(const EvalResult& result);
std::string ReportHtml(const EvalResult& result);
// "loops: inter-agent precision P (tp/detected), recall R (tp/true) at
// overlap >= X", or "" when loops were not evaluated.
std::string LoopSummaryLine(const EvalResult& result);

// Writes OUT/metrics.json, OUT/metrics.md and OUT/report.html (creating OUT).
// Throws magist3r::Error naming a file that cannot be written.
void WriteEvalReports(const EvalResult& result, const std::string& out_dir);

// ---- plotting helpers (exposed for tests)

struct SvgSeries {
  std::string label;
  std::string color;  // CSS colour
  bool dashed = false;
  std::vector<Eigen::Vector2d> points;
};

// A line plot with axes, ticks and a legend. equal_aspect keeps one unit the
// same length on both axes (for maps).
std::string SvgLinePlot(const std::vector<SvgSeries>& series, const std::string& title,
                        const std::string& x_label, const std::string& y_label, bool equal_aspect,
                        int width = 640, int height = 480);

// The two coordinate axes (0 = x, 1 = y, 2 = z) of largest spread of the
// points, in increasing index order.
std::pair<int, int> LargestSpreadAxes(const std::vector<Eigen::Vector3d>& points);

}  // namespace magist3r
