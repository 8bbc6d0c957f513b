// Co-visibility of the agents' frames, measured from the ground truth (the
// scene's exact geometry and the ground-truth poses).
//
// Definition. Every `frame_stride`-th frame of every agent is measured (frames
// 0, k, 2k, ...). A frame's view is its depth on a coarse grid of rays (the
// dataset camera scaled down to `grid_width` columns, same field of view),
// ray-cast into the scene's mesh up to `max_depth`; its samples are the
// surface points hit by every `sample_step`-th ray of that grid. Frame B sees
// a sample p of frame A when p projects inside B's image, at least 5 cm in
// front of B, B is on the side of p's surface that A saw it from (no seeing a
// wall from both sides), B sees p from a viewpoint like A's (the rays from A
// and from B to p at most max_view_angle_deg apart, their lengths at most
// max_scale_ratio apart: what a feature matcher and a place recognizer can
// match), and p is not occluded there: its depth in B is at most the largest
// of B's grid depths around that pixel (the 2x2 neighbours) times
// (1 + depth_tolerance) plus 2 cm. The view overlap of A and B is the smaller
// of the two shares: of A's samples that B sees, and of B's that A sees. Two
// frames are co-visible when their view overlap is at least `min_overlap`.
// This is the view overlap the loop evaluation (eval/loop_evaluation.h) uses
// for a true loop, on a coarse grid so that 32 agents x 600 frames take
// seconds, made stricter for frames that a place recognizer links reliably:
// half of the samples (not 0.3), seen from rays within 30 degrees and
// distances within a factor of 1.5. Without the viewpoint condition two
// cameras 5 m apart looking across an open office at 120 degrees to each
// other count as co-visible; with the looser thresholds (0.3, 40 degrees, 2x)
// an agent that walks once through another's room makes nearly all of that
// agent's frames co-visible, and the share stops saying how much they meet.
//
// Why not the simpler pose criterion (camera centres within 1 m, viewing
// directions within 30 degrees): it misses two agents that look at the same
// wall one 2 m behind the other, which a place recognizer matches, and it
// counts two cameras on either side of a wall. The geometric overlap is what
// can be matched, and it costs little on a coarse grid.
//
// The co-visibility graph has one node per agent and an edge between two
// agents with at least one co-visible frame pair; agents linkable to the world
// agent (agent_0, the first) are those in its connected component.
#pragma once

#include <cstdint>
#include <vector>

#include "magist3r/geometry/camera.h"
#include "magist3r/geometry/rigid3d.h"
#include "magist3r/synthetic/renderer.h"

namespace magist3r::synthetic {

struct CovisibilityOptions {
  // Every k-th frame of every agent is measured.
  int frame_stride = 5;
  // Columns of the coarse depth grid (rows keep the camera's aspect ratio).
  int grid_width = 32;
  // Every k-th ray of the grid (along each axis) is a sample.
  int sample_step = 2;
  // View overlap that makes two frames co-visible, in (0, 1].
  double min_overlap = 0.5;
  // Relative depth slack of the occlusion test.
  double depth_tolerance = 0.05;
  // Rays that hit nothing nearer (metres) see nothing.
  double max_depth = 10.0;
  // A sample counts as seen by the other frame only from a similar viewpoint:
  // the rays of the two cameras to it at most this far apart (degrees), their
  // lengths at most this ratio apart.
  double max_view_angle_deg = 30.0;
  double max_scale_ratio = 1.5;

  void Check() const;  // throws magist3r::Error naming the bad field
};

struct CovisibilityReport {
  int num_agents = 0;
  int frame_stride = 1;
  // Measured (subsampled) frames per agent.
  std::vector<int> frames;
  // pairs[i][j] (i != j, symmetric): co-visible frame pairs of agents i and j;
  // pairs[i][i] = 0.
  std::vector<std::vector<long long>> pairs;
  // pair_share[i][j]: share of agent i's measured frames with a co-visible
  // frame of agent j (pair_share[i][i] = 0).
  std::vector<std::vector<double>> pair_share;
  // share[i]: share of agent i's measured frames with a co-visible frame of
  // any other agent.
  std::vector<double> share;
  // frame_covisible[i][k]: measured frame k (frame k * frame_stride) of agent i
  // has a co-visible frame of another agent.
  std::vector<std::vector<char>> frame_covisible;
  // Edges of the co-visibility graph (i < j, pairs[i][j] > 0), sorted.
  std::vector<std::pair<int, int>> edges;
  // Connected component per agent, numbered in order of their lowest agent
  // (agent 0's component is 0).
  std::vector<int> component;
  bool connected = true;
  // Agents in agent 0's component (agent 0 included), ascending.
  std::vector<int> linked_to_first;
};

// Measures the co-visibility of the agents' frames (world_from_cam[a][f]) as
// seen by `camera` (only its field of view and aspect ratio matter).
// Deterministic. Throws magist3r::Error for bad options.
CovisibilityReport ComputeCovisibility(const Renderer& renderer, const PinholeCamera& camera,
                                       const std::vector<std::vector<Rigid3d>>& world_from_cam,
                                       const CovisibilityOptions& options);

// Look-alike rooms (SceneOptions::look_alike: one room repeats another's
// size, furniture and textures at another origin) and whether the agents'
// walks could tell them apart, from the ground truth. The false hypothesis
// of a pair of agents i < j moves agent j's world by `offset` (the copy's
// origin minus the original's) or its opposite, whichever makes more of
// what j saw agree with what i saw: exactly what a false link would do.
// Under it, the samples of every measured frame of each agent (the
// co-visibility grid's) are projected into every measured frame of the
// other and compared with its ground-truth depth: within `tolerance` of the
// depth they agree; nearer than that they lie in the free space that frame
// saw (a contradiction); farther they are hidden. On noise-free depth a
// contradiction is real: the walks saw a part of the rooms that differs (a
// door, a wall behind the other room's door). The pair is distinguishable
// when some measured frame has at least min_view_share of at least
// min_view_samples comparable samples contradicting the hypothesis; when it
// is not, no check of geometry or appearance can refuse a link between the
// two rooms, and a link there is not evidence of a fault
// (scripts/look_alike_check.sh prints, per seed, which it is).
struct LookAlikeOptions {
  double tolerance = 0.2;
  double min_view_share = 0.1;
  int min_view_samples = 20;
  void Check() const;
};

struct LookAlikeContrast {
  int agent_i = 0, agent_j = 0;
  Eigen::Vector3d shift = Eigen::Vector3d::Zero();  // applied to agent j's world
  long long agree = 0, contradict = 0;  // samples, both directions pooled
  double contradiction = 0;  // contradict / (agree + contradict)
  double worst_view = 0;     // the largest share in one measured frame (enough samples)
  bool distinguishable = false;
};

// Every pair of agents against the look-alike offsets (one per pair of
// look-alike rooms; none: empty). Deterministic.
std::vector<LookAlikeContrast> ComputeLookAlikeContrast(const Renderer& renderer, const PinholeCamera& camera,
                                                        const std::vector<std::vector<Rigid3d>>& world_from_cam,
                                                        const std::vector<Eigen::Vector3d>& offsets,
                                                        const CovisibilityOptions& covisibility,
                                                        const LookAlikeOptions& options);

// Graph figures (edges, components, connected, linked_to_first) of a report
// whose num_agents and pairs are set.
void FinishCovisibilityGraph(CovisibilityReport* report);

}  // namespace magist3r::synthetic
