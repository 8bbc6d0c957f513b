// An agent's side of the map service: Hello, Submit with retries, Finish,
// and a background stream of its optimised poses.
//
// Faults a robot meets are retried with exponential back-off up to
// `retry_seconds` in all: the server unreachable or restarting (UNAVAILABLE),
// a call past its deadline, the agent's inbox full or the server's rate
// bound reached (RESOURCE_EXHAUSTED with kInboxFull or kRateLimited). A
// retried Submit is harmless: the server answers DUPLICATE for a submap it
// already holds. What the server refuses (a bad message, a wrong token, a
// newer protocol) is not retried: it throws magist3r::Error with the
// server's message.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "magist3r/io/dataset.h"
#include "magist3r/map/agent_pipeline.h"
#include "magist3r/map/map_server.h"
#include "magist3r/map/messages.h"

namespace grpc {
class Channel;
}

namespace magist3r::net {

struct AgentClientOptions {
  std::string server;  // host:port
  std::string agent;
  std::string token;       // sent as "authorization: Bearer <token>" (empty: none)
  std::string tls_ca_pem;  // TLS with this root certificate (PEM contents); empty: plaintext
  double deadline_seconds = 60;  // per call
  double retry_seconds = 120;    // retries of one call stop after this long
  int max_message_bytes = 256 << 20;
  // Points as 16-bit steps (magist3r agent --point-precision 16): about 40 %
  // smaller messages, at most half a step of 1/65535 of a submap's extent.
  bool quantise_points = false;

  void Check() const;
};

struct HelloResult {
  std::string descriptor;  // the server's retrieval descriptor
  int descriptor_dimension = 0;
  OrbOptions orb;
  bool keyframe_dense = false;
  int keyframe_depth_width = 0;  // 0: as predicted
  int durable_submaps = 0;
  bool serve_frames = false;  // the server will ask for frames (joint, magma)
};

struct ClientStats {
  int accepted = 0;
  int duplicates = 0;
  int retries = 0;
  std::int64_t bytes_sent = 0;  // encoded submit messages, before compression
  std::int64_t pose_updates = 0;
  double submit_seconds = 0;  // in Submit: encoding, the calls, their retries
  std::int64_t frames_served = 0;     // frames on demand
  std::int64_t frame_bytes_sent = 0;
};

struct ServerStatus {
  struct Agent {
    std::string name;
    int durable_submaps = 0;
    bool finished = false;
    bool in_world = false;
  };
  std::vector<Agent> agents;
  std::int64_t submaps = 0;
  std::int64_t refused_calls = 0;
  std::int64_t rate_limited_calls = 0;
};

class AgentClient {
 public:
  explicit AgentClient(const AgentClientOptions& options);
  ~AgentClient();

  // `sequence`: this agent's video, described to the server so that it can
  // ask for frames (null: it serves none).
  HelloResult Hello(const AgentSequence* sequence = nullptr);
  // Returns true when the server took it, false when it already had it.
  bool Submit(const SubmapMessage& message);
  void Finish(const AgentRunStats& stats);

  // Reads the pose stream in a thread until StopPoseStream (reconnecting
  // when the server restarts).
  void StartPoseStream();
  void StopPoseStream();
  PublishedPoses LatestPoses() const;

  // Frames on demand (net/frame_broker.h): answers the server's requests for
  // frames of `sequence` in a thread (reconnecting), until the server closes
  // the stream or StopServingFrames. `sequence` must outlive it and must not
  // be read by another thread (open the dataset twice).
  void StartServingFrames(const AgentSequence* sequence);
  // True once the server closed the stream (it needs no more frames), false
  // after `seconds`.
  bool WaitUntilFramesEnd(double seconds);
  void StopServingFrames();

  ClientStats stats() const;
  // The server's agents and counts (one call, no retries).
  ServerStatus Status();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// One Status call (no retries; `options.agent` is not used). Throws
// magist3r::Error with the server's message, or naming --server when it
// cannot be reached within the deadline.
ServerStatus QueryServerStatus(const AgentClientOptions& options);

}  // namespace magist3r::net
