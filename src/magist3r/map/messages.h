// What agents send the map server. Plain structs (no pointers into the
// agent's memory) so that a network transport can serialise them later.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "magist3r/frontend/submap.h"
#include "magist3r/geometry/sim3d.h"
#include "magist3r/loop/global_descriptor.h"
#include "magist3r/loop/orb_features.h"
#include "magist3r/map/agent_map.h"

namespace magist3r {

// One new submap of an agent: its data (frames and poses in the submap frame,
// downsampled points, the keyframe's dense data for retrieval and
// verification), where the agent placed it in its own frame, and the merge
// edge to the agent's previous submap when the merge succeeded.
struct SubmapMessage {
  std::string agent;
  Submap submap;  // submap.id is the agent-local index, 0, 1, 2, ...
  Sim3d agent_from_submap;
  bool has_edge_to_previous = false;
  // target = previous submap id, source = submap.id.
  SubmapEdge edge_to_previous;
  // The keyframe's retrieval descriptor and local features (ORB lifted to
  // 3D, the coarse depth for the dense check), computed on the agent's side
  // so that the server does no image work. Null: the server computes them
  // from the keyframe's colour and point map, which must then be in the
  // message.
  DescriptorVector descriptor;
  std::shared_ptr<const KeyframeFeatures> features;
};

// What goes into a message (MapServer::MessageNeeds() says what the server
// needs).
struct MessageOptions {
  // Compute the keyframe's descriptor and features here, on the agent's side,
  // with this descriptor (the server's vocabulary) and ORB options. Null: the
  // server computes them.
  std::shared_ptr<const GlobalDescriptor> descriptor;
  OrbOptions orb;
  // Keep all of the keyframe's dense data (colour, confidence, point map,
  // depth): the joint merger and server-side features read it. Otherwise
  // only the keyframe's depth travels (the free-space check of a link).
  bool keyframe_dense = true;
  // When only the keyframe's depth travels: resize it (nearest neighbour, the
  // camera scaled with it) to at most this width (0: as predicted). The
  // server's free-space check asks for LinkValidatorOptions::depth_width.
  int keyframe_depth_width = 0;
};

// The `joint` inter-agent merge asks the agents' point-map source for one
// prediction over frames of several agents (a joint window). In one process
// the request is answered from the agents' sequences; over a network it
// becomes a request to the agents for those frames (or the keyframe images
// travel with the submaps).
struct JointWindowRequest {
  struct Frame {
    std::string agent;
    int frame = 0;  // sequence frame index of that agent
  };
  std::vector<Frame> frames;
  int window_index = 0;  // unique per request (sources seed draws with it)
};
// Returns the prediction with one frame per requested frame, in order.
// Throws magist3r::Error when a frame cannot be read (the loop then fails).
using JointPredictor = std::function<WindowPrediction(const JointWindowRequest&)>;

// The message for submap `index` that has just entered an agent's map: the
// submap, its pose in the agent's frame, and the merge edge to the previous
// submap if the merge succeeded.
SubmapMessage MakeSubmapMessage(const AgentMap& map, int index, const MessageOptions& options = {});

// The bytes a message holds (the submap with its dense data, the descriptor,
// the features), before any encoding or compression: what run.json reports
// as bytes_per_submap.
std::size_t MessageBytes(const SubmapMessage& message);

}  // namespace magist3r
