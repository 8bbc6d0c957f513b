#include "magist3r/net/map_service.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include <grpcpp/grpcpp.h>

#include "magist3r/net/frame_broker.h"
#include "magist3r/net/magist3r.grpc.pb.h"
#include "magist3r/util/check.h"
#include "magist3r/util/logging.h"

namespace magist3r::net {

const char* const kInboxFull = "its inbox on the server is full, retry";
const char* const kRateLimited = "over the server's rate bound, retry later";

void MapServiceOptions::Check() const {
  MAGIST3R_REQUIRE(std::isfinite(max_submits_per_second) && max_submits_per_second >= 0,
                   "--max-submits-per-second must be >= 0 (0: no bound), got ", max_submits_per_second);
  MAGIST3R_REQUIRE(max_agents >= 1, "--max-agents must be >= 1, got ", max_agents);
  MAGIST3R_REQUIRE(max_message_bytes >= 1024, "--max-message-mb: the message size bound is too small");
}

namespace {
const char* const kBadToken = "missing or wrong token (--token-file)";
}  // namespace

Recovery RecoverFromStore(MapStore& store, MapServer& server, const DecodeLimits& limits,
                          const std::function<void(const SubmapMessage&)>& on_submap) {
  Recovery r;
  const std::vector<StoredAgent> agents = store.Agents();
  for (const StoredAgent& a : agents) {
    server.RegisterAgent(a.name);
    ++r.agents;
  }
  store.ForEachSubmap([&](const std::string& agent, int id, const std::string& bytes) {
    v1::SubmitRequest request;
    MAGIST3R_REQUIRE(request.ParseFromString(bytes), "--store ", store.path(), ": stored submap ", id, " of agent '",
                     agent, "' does not decode");
    try {
      SubmapMessage message = DecodeSubmapMessage(request, limits);
      if (on_submap) on_submap(message);
      server.Submit(std::move(message));
    } catch (const Error& e) {
      ThrowError("--store ", store.path(), ": stored submap ", id, " of agent '", agent, "': ", e.what());
    }
    ++r.submaps;
  });
  for (const StoredAgent& a : agents) {
    if (!a.finished) continue;
    server.FinishAgent(a.name);
    ++r.finished_agents;
  }
  return r;
}

class MapService::Impl final : public v1::MapService::Service {
 public:
  explicit Impl(MapService& service) : s_(service) {}

  // Agents that said Hello, with the next submap id each expects.
  struct AgentState {
    std::mutex mutex;  // one Submit (or Finish) of an agent at a time
    // Written under `mutex`; Status reads them without it.
    std::atomic<int> durable{0};
    std::atomic<bool> finished{false};
    // The rate bound's token bucket (under `bucket_mutex`).
    std::mutex bucket_mutex;
    double tokens = -1;  // -1: full, not used yet
    std::chrono::steady_clock::time_point refilled;
  };
  std::mutex mutex_;
  std::map<std::string, std::unique_ptr<AgentState>> agents_;
  std::set<std::string> finished_;

  AgentState* Find(const std::string& agent) {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = agents_.find(agent);
    return it == agents_.end() ? nullptr : it->second.get();
  }

  // Takes a token from the agent's bucket; false when it is empty.
  bool WithinRate(AgentState& state) {
    const double rate = s_.options_.max_submits_per_second;
    if (rate <= 0) return true;
    const double capacity = std::max(1.0, 2 * rate);
    std::lock_guard<std::mutex> lock(state.bucket_mutex);
    const auto now = std::chrono::steady_clock::now();
    if (state.tokens < 0) state.tokens = capacity;
    else state.tokens = std::min(capacity, state.tokens + rate * std::chrono::duration<double>(now - state.refilled).count());
    state.refilled = now;
    if (state.tokens < 1) return false;
    state.tokens -= 1;
    return true;
  }

  grpc::Status Reject(grpc::StatusCode code, const std::string& what, grpc::ServerContext* ctx) {
    ++s_.rejected_;
    MAGIST3R_LOG(WARNING) << "map service: refused a call from " << ctx->peer() << ": " << what;
    return grpc::Status(code, what);
  }

  bool Authorised(grpc::ServerContext* ctx) const {
    if (s_.options_.token.empty()) return true;
    const auto& md = ctx->client_metadata();
    auto it = md.find("authorization");
    if (it == md.end()) return false;
    const std::string got(it->second.data(), it->second.size());
    const std::string want = "Bearer " + s_.options_.token;
    // Constant time in the token's length.
    unsigned diff = got.size() != want.size();
    for (std::size_t i = 0; i < want.size(); ++i) diff |= (i < got.size() ? got[i] : 0) ^ want[i];
    return diff == 0;
  }

  grpc::Status Hello(grpc::ServerContext* ctx, const v1::HelloRequest* req, v1::HelloReply* reply) override {
    if (!Authorised(ctx)) return Reject(grpc::StatusCode::UNAUTHENTICATED, kBadToken, ctx);
    if (req->protocol_version() != kProtocolVersion)
      return Reject(grpc::StatusCode::FAILED_PRECONDITION,
                    StrCat("protocol_version: the agent speaks ", req->protocol_version(), ", this server ",
                           kProtocolVersion),
                    ctx);
    try {
      CheckAgentName(req->agent(), "agent");
      if (s_.stopping_ || s_.closing_) return grpc::Status(grpc::StatusCode::UNAVAILABLE, "the server is shutting down");
      std::lock_guard<std::mutex> lock(mutex_);
      if (agents_.count(req->agent()) == 0 && static_cast<int>(agents_.size()) >= s_.options_.max_agents)
        return Reject(grpc::StatusCode::RESOURCE_EXHAUSTED,
                      StrCat("agent: '", req->agent(), "' would be agent ", agents_.size() + 1, "; this server takes ",
                             s_.options_.max_agents, " (--max-agents)"),
                      ctx);
      auto& state = agents_[req->agent()];
      if (!state) {
        // New to the server and to its store (the store's agents were loaded at start).
        state = std::make_unique<AgentState>();
        if (s_.store_) s_.store_->AddAgent(req->agent());
        s_.server_.RegisterAgent(req->agent());
      }
      const MessageOptions needs = s_.server_.MessageNeeds();
      reply->set_protocol_version(kProtocolVersion);
      reply->set_server_version("magist3r 0.1.0");
      reply->set_descriptor_name(needs.descriptor ? needs.descriptor->name() : "");
      reply->set_descriptor_dimension(needs.descriptor ? needs.descriptor->dimension() : 0);
      EncodeOrbOptions(needs.orb, reply->mutable_orb());
      reply->set_keyframe_dense(needs.keyframe_dense);
      reply->set_keyframe_depth_width(needs.keyframe_depth_width);
      reply->set_durable_submaps(state->durable);
      if (s_.options_.frames) {
        if (req->has_sequence())
          s_.options_.frames->SetSequence(req->agent(), DecodeSequence(req->sequence(), s_.options_.limits));
        reply->set_serve_frames(true);
      }
    } catch (const Error& e) {
      return Reject(grpc::StatusCode::INVALID_ARGUMENT, e.what(), ctx);
    }
    return grpc::Status::OK;
  }

  grpc::Status Submit(grpc::ServerContext* ctx, const v1::SubmitRequest* req, v1::SubmitReply* reply) override {
    if (!Authorised(ctx)) return Reject(grpc::StatusCode::UNAUTHENTICATED, kBadToken, ctx);
    if (s_.stopping_ || s_.closing_) return grpc::Status(grpc::StatusCode::UNAVAILABLE, "the server is shutting down");
    // The rate bound, before the work of decoding (an agent that has not said
    // Hello is refused below, naming the field).
    if (AgentState* early = Find(req->agent()); early && !WithinRate(*early)) {
      ++s_.rate_limited_;
      return grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                          StrCat("agent '", req->agent(), "': ", kRateLimited, " (",
                                 s_.options_.max_submits_per_second, " submits a second)"));
    }
    SubmapMessage message;
    try {
      message = DecodeSubmapMessage(*req, s_.options_.limits);
    } catch (const Error& e) {
      return Reject(grpc::StatusCode::INVALID_ARGUMENT, StrCat("Submit: ", e.what()), ctx);
    }
    AgentState* state = Find(message.agent);
    if (!state)
      return Reject(grpc::StatusCode::FAILED_PRECONDITION,
                    StrCat("agent: '", message.agent, "' has not said Hello to this server"), ctx);
    std::lock_guard<std::mutex> lock(state->mutex);
    const int id = message.submap.id;
    reply->set_durable_submaps(state->durable);
    if (id < state->durable) {
      ++s_.duplicates_;
      reply->set_result(v1::SubmitReply::DUPLICATE);
      return grpc::Status::OK;
    }
    if (state->finished)
      return Reject(grpc::StatusCode::FAILED_PRECONDITION,
                    StrCat("agent '", message.agent, "' has finished; submap ", id, " comes after its end"), ctx);
    if (id > state->durable.load())
      return Reject(grpc::StatusCode::FAILED_PRECONDITION,
                    StrCat("submap.id: ", id, " of agent '", message.agent, "', but the next one must be ",
                           state->durable, " (submaps are sent in order)"),
                    ctx);
    try {
      if (s_.store_) s_.store_->PutSubmap(message.agent, id, req->SerializeAsString());
    } catch (const Error& e) {
      // Not durable, so not acknowledged: the agent retries.
      MAGIST3R_LOG(ERROR) << "map service: " << e.what();
      return grpc::Status(grpc::StatusCode::UNAVAILABLE, StrCat("the map store failed: ", e.what()));
    }
    // The live view's copy, kept only once the server took the submap.
    std::unique_ptr<SubmapMessage> copy;
    if (s_.options_.on_accepted) copy = std::make_unique<SubmapMessage>(message);
    try {
      if (!s_.server_.TrySubmit(message)) {
        if (s_.store_) s_.store_->RemoveSubmap(message.agent, id);
        return grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                            StrCat("agent '", message.agent, "': ", kInboxFull));
      }
    } catch (const Error& e) {
      if (s_.store_) s_.store_->RemoveSubmap(message.agent, id);
      return Reject(grpc::StatusCode::INVALID_ARGUMENT, StrCat("Submit: ", e.what()), ctx);
    }
    if (copy) s_.options_.on_accepted(*copy);
    ++state->durable;
    ++s_.accepted_;
    reply->set_result(v1::SubmitReply::ACCEPTED);
    reply->set_durable_submaps(state->durable);
    return grpc::Status::OK;
  }

  // The agent's frames on demand: its first message names it, then the
  // broker's requests go down and the replies come up (one reader thread).
  grpc::Status Frames(grpc::ServerContext* ctx,
                      grpc::ServerReaderWriter<v1::FrameRequest, v1::FrameReply>* stream) override {
    if (!Authorised(ctx)) return Reject(grpc::StatusCode::UNAUTHENTICATED, kBadToken, ctx);
    FrameBroker* broker = s_.options_.frames;
    if (!broker)
      return Reject(grpc::StatusCode::FAILED_PRECONDITION, "Frames: this server asks for no frames (its merge is "
                    "points or ricp)", ctx);
    v1::FrameReply first;
    if (!stream->Read(&first)) return grpc::Status::OK;
    const std::string agent = first.agent();
    if (!Find(agent))
      return Reject(grpc::StatusCode::FAILED_PRECONDITION,
                    StrCat("Frames: agent '", agent, "' has not said Hello to this server"), ctx);
    if (!broker->Sequence(agent))
      return Reject(grpc::StatusCode::FAILED_PRECONDITION,
                    StrCat("Frames: agent '", agent, "' described no video in its Hello (HelloRequest.sequence)"), ctx);
    const std::int64_t generation = broker->Attach(agent);
    ++s_.frame_streams_;
    std::atomic<bool> ended{false};
    std::thread reader([&] {
      v1::FrameReply r;
      while (stream->Read(&r)) broker->Deliver(agent, r);
      ended = true;
    });
    v1::FrameRequest request;
    bool broken = false;
    while (!ended && !s_.stopping_ && !ctx->IsCancelled() && broker->Current(agent, generation)) {
      if (broker->NextRequest(agent, generation, 0.2, &request) && !stream->Write(request)) {
        broken = true;
        break;
      }
    }
    // The server needs no more frames (or a newer stream of the agent took
    // over): the agent is told so and closes its side; a stream that does not
    // close within 2 s is cancelled.
    if (!ended && !broken && !ctx->IsCancelled()) {
      v1::FrameRequest end;
      end.set_end(true);
      stream->Write(end);
      for (int i = 0; i < 20 && !ended; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    if (!ended) ctx->TryCancel();
    reader.join();
    --s_.frame_streams_;
    return grpc::Status::OK;
  }

  grpc::Status Finish(grpc::ServerContext* ctx, const v1::FinishRequest* req, v1::FinishReply*) override {
    if (!Authorised(ctx)) return Reject(grpc::StatusCode::UNAUTHENTICATED, kBadToken, ctx);
    if (s_.stopping_ || s_.closing_) return grpc::Status(grpc::StatusCode::UNAVAILABLE, "the server is shutting down");
    AgentState* state = Find(req->agent());
    if (!state)
      return Reject(grpc::StatusCode::FAILED_PRECONDITION,
                    StrCat("agent: '", req->agent(), "' has not said Hello to this server"), ctx);
    {
      std::lock_guard<std::mutex> lock(state->mutex);
      if (!state->finished) {
        try {
          if (s_.store_) s_.store_->FinishAgent(req->agent(), req->stats().SerializeAsString());
        } catch (const Error& e) {
          return grpc::Status(grpc::StatusCode::UNAVAILABLE, StrCat("the map store failed: ", e.what()));
        }
        s_.server_.FinishAgent(req->agent());
        state->finished = true;
      }
    }
    {
      std::lock_guard<std::mutex> lock(s_.mutex_);
      finished_.insert(req->agent());
    }
    s_.cv_.notify_all();
    return grpc::Status::OK;
  }

  grpc::Status Poses(grpc::ServerContext* ctx, const v1::PosesRequest* req,
                     grpc::ServerWriter<v1::PoseUpdate>* writer) override {
    if (!Authorised(ctx)) return Reject(grpc::StatusCode::UNAUTHENTICATED, kBadToken, ctx);
    if (!Find(req->agent()))
      return Reject(grpc::StatusCode::FAILED_PRECONDITION,
                    StrCat("agent: '", req->agent(), "' has not said Hello to this server"), ctx);
    std::int64_t last = req->after_version();
    while (!ctx->IsCancelled() && !s_.stopping_) {
      const PublishedPoses p = s_.server_.Poses(req->agent());
      if (p.version > last) {
        v1::PoseUpdate update;
        EncodePoses(p, &update);
        if (!writer->Write(update)) break;
        last = p.version;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return grpc::Status::OK;
  }

  grpc::Status Status(grpc::ServerContext* ctx, const v1::StatusRequest*, v1::StatusReply* reply) override {
    if (!Authorised(ctx)) return Reject(grpc::StatusCode::UNAUTHENTICATED, kBadToken, ctx);
    reply->set_protocol_version(kProtocolVersion);
    std::lock_guard<std::mutex> lock(mutex_);
    std::int64_t total = 0;
    for (const auto& [name, state] : agents_) {
      v1::AgentStatus* a = reply->add_agents();
      a->set_agent(name);
      a->set_durable_submaps(state->durable);
      a->set_finished(state->finished);
      const PublishedPoses p = s_.server_.Poses(name);
      bool in_world = false;
      for (bool b : p.in_world) in_world = in_world || b;
      a->set_in_world(in_world);
      total += state->durable;
    }
    reply->set_submaps(total);
    reply->set_rejected_messages(s_.rejected_);
    reply->set_rate_limited_calls(s_.rate_limited_);
    return grpc::Status::OK;
  }

 private:
  MapService& s_;
};

MapService::MapService(MapServer& server, MapStore* store, const MapServiceOptions& options)
    : impl_(std::make_unique<Impl>(*this)), server_(server), store_(store), options_(options) {
  MAGIST3R_REQUIRE(options.tls_cert_pem.empty() == options.tls_key_pem.empty(),
                   "--tls-cert and --tls-key go together");
  options.Check();
  // Agents the store knows are known again (a restart): their next ids.
  if (store_) {
    for (const StoredAgent& a : store_->Agents()) {
      auto state = std::make_unique<Impl::AgentState>();
      state->durable = a.submaps;
      state->finished = a.finished;
      if (a.finished) impl_->finished_.insert(a.name);
      impl_->agents_[a.name] = std::move(state);
    }
  }
  for (const std::string& name : options.agents) {
    CheckAgentName(name, "--world-agent");
    if (impl_->agents_.count(name)) continue;
    impl_->agents_[name] = std::make_unique<Impl::AgentState>();
    if (store_) store_->AddAgent(name);
    server_.RegisterAgent(name);
  }
  grpc::ServerBuilder builder;
  std::shared_ptr<grpc::ServerCredentials> creds = grpc::InsecureServerCredentials();
  if (!options.tls_cert_pem.empty()) {
    grpc::SslServerCredentialsOptions ssl;
    ssl.pem_key_cert_pairs.push_back({options.tls_key_pem, options.tls_cert_pem});
    creds = grpc::SslServerCredentials(ssl);
  }
  builder.AddListeningPort(options.listen, creds, &port_);
  builder.SetMaxReceiveMessageSize(options.max_message_bytes);
  builder.SetMaxSendMessageSize(options.max_message_bytes);
  builder.RegisterService(impl_.get());
  grpc_ = builder.BuildAndStart();
  MAGIST3R_REQUIRE(grpc_ && port_ > 0, "--listen ", options.listen,
                   ": cannot listen there (address in use, not an address of this machine, or no permission)");
  if (store_) poses_thread_ = std::thread([this] {
    while (!stopping_) {
      SavePoses();
      std::unique_lock<std::mutex> lock(mutex_);
      cv_.wait_for(lock, std::chrono::duration<double>(options_.poses_store_period), [this] { return stopping_.load(); });
    }
  });
}

MapService::~MapService() { Shutdown(); }

void MapService::SavePoses() {
  if (!store_) return;
  std::vector<std::string> agents;
  {
    std::lock_guard<std::mutex> lock(impl_->mutex_);
    for (const auto& [name, state] : impl_->agents_) agents.push_back(name);
  }
  for (const std::string& a : agents) {
    const PublishedPoses p = server_.Poses(a);
    if (p.version == 0 || stored_versions_[a] == p.version) continue;
    v1::PoseUpdate update;
    EncodePoses(p, &update);
    try {
      store_->PutPoses(a, p.version, p.clock, update.SerializeAsString());
      stored_versions_[a] = p.version;
    } catch (const Error& e) {
      MAGIST3R_LOG(ERROR) << "map service: " << e.what();
    }
  }
  // The verified loops, when they changed (new ones, or PCM entered one).
  std::vector<std::string> loops;
  for (const LoopRecord& l : server_.VerifiedLoops()) {
    v1::LoopRecord r;
    EncodeLoopRecord(l, &r);
    loops.push_back(r.SerializeAsString());
  }
  if (loops == stored_loops_) return;
  try {
    store_->PutLoops(loops);
    stored_loops_ = std::move(loops);
  } catch (const Error& e) {
    MAGIST3R_LOG(ERROR) << "map service: " << e.what();
  }
}

bool MapService::WaitForAgents(int agents, const std::atomic<bool>& stop) {
  std::unique_lock<std::mutex> lock(mutex_);
  for (;;) {
    std::size_t finished;
    {
      std::lock_guard<std::mutex> l(impl_->mutex_);
      finished = impl_->finished_.size();
    }
    if (agents > 0 && finished >= static_cast<std::size_t>(agents)) return true;
    if (stop) return false;
    cv_.wait_for(lock, std::chrono::milliseconds(100));
  }
}

void MapService::StopTakingSubmaps() { closing_ = true; }

void MapService::Shutdown() {
  if (!grpc_) return;
  stopping_ = true;
  cv_.notify_all();
  if (options_.frames) {
    // The frame streams tell their agents to stop before the server goes.
    options_.frames->Close();
    for (int i = 0; i < 40 && frame_streams_ > 0; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  grpc_->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(2));
  grpc_->Wait();
  grpc_.reset();
  if (poses_thread_.joinable()) poses_thread_.join();
  SavePoses();
}

}  // namespace magist3r::net
