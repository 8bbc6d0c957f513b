#include "magist3r/net/agent_client.h"

#include <chrono>
#include <cmath>
#include <condition_variable>
#include <functional>

#include <grpcpp/grpcpp.h>

#include "magist3r/net/codec.h"
#include "magist3r/net/magist3r.grpc.pb.h"
#include "magist3r/util/check.h"
#include "magist3r/util/logging.h"
#include "magist3r/util/strings.h"

namespace magist3r::net {

void AgentClientOptions::Check() const {
  SplitHostPort(server, "--server", 1);
  CheckAgentName(agent, "--agent");
  MAGIST3R_REQUIRE(std::isfinite(deadline_seconds) && deadline_seconds > 0 && deadline_seconds <= 86400,
                   "--deadline must be in (0, 86400] seconds, got ", deadline_seconds);
  MAGIST3R_REQUIRE(std::isfinite(retry_seconds) && retry_seconds >= 0 && retry_seconds <= 86400 * 7,
                   "--retry-for must be in [0, 604800] seconds, got ", retry_seconds);
}

struct AgentClient::Impl {
  AgentClientOptions options;
  std::shared_ptr<grpc::Channel> channel;
  std::unique_ptr<v1::MapService::Stub> stub;
  mutable std::mutex mutex;
  ClientStats stats;
  PublishedPoses latest;
  std::atomic<bool> stop{false};
  std::thread poses;
  std::shared_ptr<grpc::ClientContext> stream_context;
  // Frames on demand.
  std::thread frames;
  std::atomic<bool> stop_frames{false};
  bool frames_ended = false;  // the server closed the stream (under mutex)
  std::condition_variable frames_cv;
  std::shared_ptr<grpc::ClientContext> frames_context;

  void Prepare(grpc::ClientContext* ctx) const {
    ctx->set_deadline(std::chrono::system_clock::now() +
                      std::chrono::microseconds(static_cast<std::int64_t>(options.deadline_seconds * 1e6)));
    if (!options.token.empty()) ctx->AddMetadata("authorization", "Bearer " + options.token);
  }

  static bool Retryable(const grpc::Status& s) {
    if (s.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED)
      return s.error_message().find(kInboxFull) != std::string::npos ||  // not "larger than max"
             s.error_message().find(kRateLimited) != std::string::npos;
    return s.error_code() == grpc::StatusCode::UNAVAILABLE || s.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED ||
           s.error_code() == grpc::StatusCode::ABORTED;
  }

  // A context for a long-lived stream (no deadline; it waits for the
  // server), kept in `slot` so that stopping can cancel it; null once `stop`
  // is set.
  std::shared_ptr<grpc::ClientContext> StreamContext(std::shared_ptr<grpc::ClientContext>* slot,
                                                     const std::atomic<bool>& stop) {
    auto ctx = std::make_shared<grpc::ClientContext>();
    if (!options.token.empty()) ctx->AddMetadata("authorization", "Bearer " + options.token);
    ctx->set_wait_for_ready(true);
    std::lock_guard<std::mutex> lock(mutex);
    if (stop) return nullptr;
    *slot = ctx;
    return ctx;
  }
  void EndStream(std::shared_ptr<grpc::ClientContext>* slot) {
    std::lock_guard<std::mutex> lock(mutex);
    slot->reset();
  }
  // Sets `stop`, cancels the stream in `slot` and waits for its thread.
  void StopStream(std::atomic<bool>* stop, std::shared_ptr<grpc::ClientContext>* slot, std::thread* thread) {
    *stop = true;
    {
      std::lock_guard<std::mutex> lock(mutex);
      if (*slot) (*slot)->TryCancel();
    }
    if (thread->joinable()) thread->join();
  }

  // Runs `call` until it succeeds, fails for good, or the retry budget ends.
  void Call(const char* what, const std::function<grpc::Status(grpc::ClientContext*)>& call) {
    const auto start = std::chrono::steady_clock::now();
    double backoff = 0.05;
    for (;;) {
      grpc::ClientContext ctx;
      Prepare(&ctx);
      const grpc::Status s = call(&ctx);
      if (s.ok()) return;
      const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      if (!Retryable(s))
        ThrowError("map server ", options.server, " refused ", what, " of agent '", options.agent, "': ",
                   s.error_message());
      MAGIST3R_REQUIRE(elapsed + backoff <= options.retry_seconds, "map server ", options.server, ": ", what,
                       " of agent '", options.agent, "' failed for ", static_cast<int>(elapsed),
                       " s (--retry-for ", options.retry_seconds, "): ", s.error_message());
      {
        std::lock_guard<std::mutex> lock(mutex);
        ++stats.retries;
      }
      MAGIST3R_LOG(WARNING) << "agent " << options.agent << ": " << what << ": " << s.error_message() << "; retrying in "
                            << backoff << " s";
      std::this_thread::sleep_for(std::chrono::duration<double>(backoff));
      backoff = std::min(2.0, backoff * 2);
    }
  }
};

AgentClient::AgentClient(const AgentClientOptions& options) : impl_(std::make_unique<Impl>()) {
  options.Check();
  impl_->options = options;
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(options.max_message_bytes);
  args.SetMaxSendMessageSize(options.max_message_bytes);
  // Reconnect quickly after a server restart.
  args.SetInt(GRPC_ARG_INITIAL_RECONNECT_BACKOFF_MS, 100);
  args.SetInt(GRPC_ARG_MAX_RECONNECT_BACKOFF_MS, 1000);
  std::shared_ptr<grpc::ChannelCredentials> creds = grpc::InsecureChannelCredentials();
  if (!options.tls_ca_pem.empty()) {
    grpc::SslCredentialsOptions ssl;
    ssl.pem_root_certs = options.tls_ca_pem;
    creds = grpc::SslCredentials(ssl);
  }
  impl_->channel = grpc::CreateCustomChannel(options.server, creds, args);
  impl_->stub = v1::MapService::NewStub(impl_->channel);
}

AgentClient::~AgentClient() {
  StopServingFrames();
  StopPoseStream();
}

HelloResult AgentClient::Hello(const AgentSequence* sequence) {
  v1::HelloRequest req;
  req.set_agent(impl_->options.agent);
  if (sequence) EncodeSequence(*sequence, req.mutable_sequence());
  req.set_protocol_version(kProtocolVersion);
  v1::HelloReply reply;
  impl_->Call("Hello", [&](grpc::ClientContext* ctx) {
    ctx->set_wait_for_ready(true);  // the server may not be up yet
    return impl_->stub->Hello(ctx, req, &reply);
  });
  HelloResult r;
  r.descriptor = reply.descriptor_name();
  r.descriptor_dimension = reply.descriptor_dimension();
  r.orb = DecodeOrbOptions(reply.orb());
  r.keyframe_dense = reply.keyframe_dense();
  r.keyframe_depth_width = reply.keyframe_depth_width();
  r.durable_submaps = reply.durable_submaps();
  r.serve_frames = reply.serve_frames();
  return r;
}

bool AgentClient::Submit(const SubmapMessage& message) {
  const auto start = std::chrono::steady_clock::now();
  v1::SubmitRequest req;
  EncodeOptions eo;
  eo.quantise_points = impl_->options.quantise_points;
  EncodeSubmapMessage(message, &req, eo);
  v1::SubmitReply reply;
  impl_->Call("Submit", [&](grpc::ClientContext* ctx) {
    ctx->set_wait_for_ready(true);
    return impl_->stub->Submit(ctx, req, &reply);
  });
  std::lock_guard<std::mutex> lock(impl_->mutex);
  impl_->stats.submit_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  impl_->stats.bytes_sent += static_cast<std::int64_t>(req.ByteSizeLong());
  if (reply.result() == v1::SubmitReply::DUPLICATE) {
    ++impl_->stats.duplicates;
    return false;
  }
  ++impl_->stats.accepted;
  return true;
}

void AgentClient::Finish(const AgentRunStats& s) {
  v1::FinishRequest req;
  req.set_agent(impl_->options.agent);
  EncodeAgentStats(s, req.mutable_stats());
  v1::FinishReply reply;
  impl_->Call("Finish", [&](grpc::ClientContext* ctx) {
    ctx->set_wait_for_ready(true);
    return impl_->stub->Finish(ctx, req, &reply);
  });
}

void AgentClient::StartPoseStream() {
  if (impl_->poses.joinable()) return;
  impl_->stop = false;
  impl_->poses = std::thread([impl = impl_.get()] {
    std::int64_t last = 0;
    while (!impl->stop) {
      const auto ctx = impl->StreamContext(&impl->stream_context, impl->stop);
      if (!ctx) break;
      v1::PosesRequest req;
      req.set_agent(impl->options.agent);
      req.set_after_version(last);
      auto reader = impl->stub->Poses(ctx.get(), req);
      v1::PoseUpdate update;
      while (reader->Read(&update)) {
        try {
          PublishedPoses p = DecodePoses(update);
          std::lock_guard<std::mutex> lock(impl->mutex);
          last = p.version;
          impl->latest = std::move(p);
          ++impl->stats.pose_updates;
        } catch (const Error& e) {
          MAGIST3R_LOG(WARNING) << "agent " << impl->options.agent << ": a pose update did not decode: " << e.what();
        }
      }
      reader->Finish();
      impl->EndStream(&impl->stream_context);
      // A server restart publishes versions from 1 again.
      last = 0;
      if (!impl->stop) std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
  });
}

void AgentClient::StopPoseStream() { impl_->StopStream(&impl_->stop, &impl_->stream_context, &impl_->poses); }

void AgentClient::StartServingFrames(const AgentSequence* sequence) {
  if (impl_->frames.joinable()) return;
  impl_->stop_frames = false;
  impl_->frames = std::thread([impl = impl_.get(), sequence] {
    double backoff = 0.1;
    while (!impl->stop_frames) {
      const auto ctx = impl->StreamContext(&impl->frames_context, impl->stop_frames);
      if (!ctx) break;
      auto stream = impl->stub->Frames(ctx.get());
      v1::FrameReply first;
      first.set_agent(impl->options.agent);
      bool ok = stream->Write(first);
      v1::FrameRequest request;
      bool told_to_end = false;
      while (ok && stream->Read(&request)) {
        if (request.end()) {
          told_to_end = true;
          break;
        }
        v1::FrameReply reply;
        ReadFrameReply(*sequence, request, &reply);
        {
          std::lock_guard<std::mutex> lock(impl->mutex);
          ++impl->stats.frames_served;
          impl->stats.frame_bytes_sent += static_cast<std::int64_t>(reply.ByteSizeLong());
        }
        ok = stream->Write(reply);
      }
      stream->WritesDone();
      const grpc::Status s = stream->Finish();
      impl->EndStream(&impl->frames_context);
      // The server said it needs no more frames, or refused the stream for
      // good: this agent is done serving.
      if (told_to_end || (!s.ok() && !Impl::Retryable(s) && s.error_code() != grpc::StatusCode::CANCELLED)) {
        if (!s.ok()) {
          MAGIST3R_LOG(WARNING) << "agent " << impl->options.agent << ": the server refused its frames: "
                                << s.error_message();
        }
        std::lock_guard<std::mutex> lock(impl->mutex);
        impl->frames_ended = true;
        impl->frames_cv.notify_all();
        break;
      }
      if (!impl->stop_frames) std::this_thread::sleep_for(std::chrono::duration<double>(backoff));
      backoff = std::min(2.0, backoff * 2);
    }
  });
}

bool AgentClient::WaitUntilFramesEnd(double seconds) {
  std::unique_lock<std::mutex> lock(impl_->mutex);
  return impl_->frames_cv.wait_for(lock, std::chrono::duration<double>(seconds), [&] { return impl_->frames_ended; });
}

void AgentClient::StopServingFrames() {
  impl_->StopStream(&impl_->stop_frames, &impl_->frames_context, &impl_->frames);
}

PublishedPoses AgentClient::LatestPoses() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->latest;
}

ClientStats AgentClient::stats() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->stats;
}

ServerStatus QueryServerStatus(const AgentClientOptions& options) {
  AgentClientOptions o = options;
  o.agent = "status";  // a valid name for the checks; Status does not use it
  AgentClient client(o);  // checks --server, --deadline
  return client.Status();
}

ServerStatus AgentClient::Status() {
  v1::StatusRequest req;
  v1::StatusReply reply;
  grpc::ClientContext ctx;
  impl_->Prepare(&ctx);
  const grpc::Status s = impl_->stub->Status(&ctx, req, &reply);
  if (!s.ok()) {
    MAGIST3R_REQUIRE(s.error_code() != grpc::StatusCode::UNAVAILABLE &&
                         s.error_code() != grpc::StatusCode::DEADLINE_EXCEEDED,
                     "--server ", impl_->options.server, ": no map server answers there (", s.error_message(), ")");
    ThrowError("map server ", impl_->options.server, " refused Status: ", s.error_message());
  }
  ServerStatus out;
  for (const v1::AgentStatus& a : reply.agents())
    out.agents.push_back({a.agent(), a.durable_submaps(), a.finished(), a.in_world()});
  out.submaps = reply.submaps();
  out.refused_calls = reply.rejected_messages();
  out.rate_limited_calls = reply.rate_limited_calls();
  return out;
}

}  // namespace magist3r::net
