// What agents send the map server. Plain structs (no pointers into the
// agent's memory) so that a network transport can serialise them later.
#pragma once

#include <string>

#include "magist3r/frontend/submap.h"
#include "magist3r/geometry/sim3d.h"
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
};

// The message for submap `index` that has just entered an agent's map: the
// submap, its pose in the agent's frame, and the merge edge to the previous
// submap if the merge succeeded.
SubmapMessage MakeSubmapMessage(const AgentMap& map, int index);

}  // namespace magist3r
