// Test and benchmark load: the submap messages of agents walking arcs of one
// analytic box room (testing_scene), made as agent processes make them
// (the simulated source, `mild`; features on the agent's side).
#pragma once

#include <vector>

#include "magist3r/map/messages.h"

namespace magist3r::testing {

// `agents` base agents, `frames` frames each (160 x 120, every 2nd frame,
// windows of 5), starting at evenly spaced angles so that they see the same
// places; each agent's messages are named "base" (rename them to use).
// `width`: the images' width (height 3/4 of it), the source predicting at it.
std::vector<std::vector<SubmapMessage>> BoxRoomAgentMessages(int agents, int frames, const MessageOptions& needs,
                                                             int width = 160);

}  // namespace magist3r::testing
