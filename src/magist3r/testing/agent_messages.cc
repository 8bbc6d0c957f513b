#include "magist3r/testing/agent_messages.h"

#include "magist3r/frontend/simulated_source.h"
#include "magist3r/map/agent_pipeline.h"
#include "magist3r/testing/testing_scene.h"

namespace magist3r::testing {

std::vector<std::vector<SubmapMessage>> BoxRoomAgentMessages(int base, int frames, const MessageOptions& needs,
                                                             int width) {
  std::vector<std::vector<SubmapMessage>> out(base);
  for (int i = 0; i < base; ++i) {
    BoxRoomOptions b;
    b.width = width;
    b.height = width * 3 / 4;
    b.num_frames = frames;
    b.arc = 6.0;
    b.start_angle = 6.28318 * i / base;
    b.name = "base";
    auto seq = MakeBoxRoomSequence(b);
    SimulatedSourceOptions so = SimulatedSourceOptions::Preset("mild");
    so.width = 0;
    so.seed = i;
    SimulatedSource source(so);
    AgentPipelineOptions po;
    po.window.frame_stride = 2;
    po.window.window_size = 5;
    po.progress = false;
    AgentPipeline pipeline(*seq, source, po);
    pipeline.SetSubmapCallback([&, i](const AgentMap& map, int index) {
      out[i].push_back(MakeSubmapMessage(map, index, needs));
    });
    pipeline.Run();
  }
  return out;
}

}  // namespace magist3r::testing
