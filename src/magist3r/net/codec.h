// Submap messages and pose updates on the wire (magist3r.proto, version 1).
//
// Decoding validates everything a remote agent could get wrong or forge:
// sizes against shapes, finite values, unit quaternions, positive scales and
// focal lengths, ids and indices in range, limits on counts. A bad message
// throws magist3r::Error naming the field ("submap.frames[2].camera.fx: ..."),
// which the service answers with INVALID_ARGUMENT; nothing reaches the map.
#pragma once

#include <optional>

#include <cstdint>
#include <string>

#include "magist3r/map/agent_pipeline.h"
#include "magist3r/map/map_server.h"
#include "magist3r/io/dataset.h"
#include "magist3r/map/messages.h"
#include "magist3r/net/magist3r.pb.h"

namespace magist3r::net {

constexpr std::uint32_t kProtocolVersion = 1;
// The words of the RESOURCE_EXHAUSTED that means "busy, retry" (back-pressure);
// any other RESOURCE_EXHAUSTED (a message over the size limit) is final.
extern const char* const kInboxFull;
// ... and the words of the one that means "too many submits a second, slow down".
extern const char* const kRateLimited;

struct DecodeLimits {
  int max_frames = 4096;           // per submap
  std::int64_t max_points = 20000000;  // per submap cloud
  int max_image_side = 16384;
  int max_keypoints = 100000;
  std::int64_t max_tensor_values = 100000000;
};

struct EncodeOptions {
  // The submap's points and confidence as 16-bit steps (about 11 bytes a
  // point with colours, instead of 19); lossy, at most half a step of
  // 1/65535 of the cloud's extent per axis. The dense frames' depth too:
  // 16-bit steps of 1/65534 of its range, 2 bytes a pixel instead of 4.
  bool quantise_points = false;
};
void EncodeSubmapMessage(const SubmapMessage& message, v1::SubmitRequest* out, const EncodeOptions& options = {});
SubmapMessage DecodeSubmapMessage(const v1::SubmitRequest& request, const DecodeLimits& limits = {});

void EncodePoses(const PublishedPoses& poses, v1::PoseUpdate* out);
PublishedPoses DecodePoses(const v1::PoseUpdate& update);

// A verified loop for the store (not decoded from remote input).
void EncodeLoopRecord(const LoopRecord& loop, v1::LoopRecord* out);
LoopRecord DecodeLoopRecord(const v1::LoopRecord& in);

// What the server needs of an agent's video to ask for its frames.
struct SequenceDescription {
  int num_frames = 0;
  PinholeCamera camera;
  bool has_depth = false, has_ground_truth = false;
  std::vector<double> timestamps;
};
void EncodeSequence(const AgentSequence& sequence, v1::SequenceInfo* out);
SequenceDescription DecodeSequence(const v1::SequenceInfo& in, const DecodeLimits& limits = {});

// One frame of an agent's video, as a Frames stream carries it.
struct RemoteFrame {
  RgbImage rgb;
  DepthImage depth;  // empty when not asked for
  std::optional<Rigid3d> world_from_cam;
};
// The agent's answer to a request: the frame read from `sequence`, or the
// reason it could not be read (FrameReply.error).
void ReadFrameReply(const AgentSequence& sequence, const v1::FrameRequest& request, v1::FrameReply* out);
// Checks a reply against the sequence it claims to be of (sizes, finite
// depth where given, a unit quaternion); throws naming the field.
RemoteFrame DecodeFrameReply(const v1::FrameReply& in, const SequenceDescription& sequence, bool depth,
                             const DecodeLimits& limits = {});

// An agent's statistics as Finish carries them (and the store keeps them).
void EncodeAgentStats(const AgentRunStats& stats, v1::AgentStats* out);
AgentRunStats DecodeAgentStats(const v1::AgentStats& in);

void EncodeOrbOptions(const OrbOptions& o, v1::OrbOptions* out);
OrbOptions DecodeOrbOptions(const v1::OrbOptions& o);

// An agent name the server accepts: 1-64 characters of [A-Za-z0-9_.-] (it
// names output files), not starting with '.'.
void CheckAgentName(const std::string& agent, const std::string& field);

}  // namespace magist3r::net
