#include "magist3r/map/submap_scheduler.h"

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "magist3r/util/check.h"

namespace magist3r {

void SchedulerOptions::Check() const {
  MAGIST3R_REQUIRE(std::isfinite(max_wait_seconds), "option max_wait_seconds must be finite, got ",
                   max_wait_seconds);
  MAGIST3R_REQUIRE(inbox_capacity >= 0, "option inbox_capacity must be >= 0, got ", inbox_capacity);
  for (std::size_t i = 0; i < replay.size(); ++i)
    MAGIST3R_REQUIRE(!replay[i].first.empty() && replay[i].second >= 0, "option replay: entry ", i,
                     " needs an agent name and a submap id >= 0");
}

const char* ServeReasonName(ServeReason r) {
  switch (r) {
    case ServeReason::kTurn:
      return "turn";
    case ServeReason::kTimeout:
      return "timeout";
    case ServeReason::kFull:
      return "full";
    case ServeReason::kDrain:
      return "drain";
    case ServeReason::kReplay:
      return "replay";
  }
  return "?";
}

SubmapScheduler::SubmapScheduler(const SchedulerOptions& options) : options_(options) {
  options_.Check();
  // A replayed order may ask for any agent's submap next: an inbox that
  // blocked its sender could then never be drained.
  if (!options_.replay.empty()) options_.inbox_capacity = 0;
}

void SubmapScheduler::Register(const std::string& agent) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    MAGIST3R_REQUIRE(!agent.empty(), "map server: an agent needs a name");
    MAGIST3R_REQUIRE(!inboxes_.count(agent), "agent '", agent, "' is registered twice");
    MAGIST3R_REQUIRE(!closed_, "map server: agent '", agent, "' registers after Finish");
    order_.push_back(agent);
    inboxes_[agent];
  }
  server_cv_.notify_all();
}

SubmapScheduler::Inbox& SubmapScheduler::Accept(const SubmapMessage& message) {
  const std::string& a = message.agent;
  const int id = message.submap.id;
  const auto it = inboxes_.find(a);
  MAGIST3R_REQUIRE(it != inboxes_.end(), "map server: submap from unregistered agent '", a, "'");
  Inbox& box = it->second;
  MAGIST3R_REQUIRE(!closed_ && !box.finished, "map server: submap ", id, " of agent '", a,
                   "' after the agent finished");
  MAGIST3R_REQUIRE(id == box.submitted, "map server: agent '", a, "' sent submap ", id, " but the next is ",
                   box.submitted, id < box.submitted ? " (a duplicate)" : " (out of order)");
  return box;
}

bool SubmapScheduler::Full(const Inbox& box) const {
  return options_.inbox_capacity > 0 && static_cast<int>(box.queue.size()) >= options_.inbox_capacity;
}

void SubmapScheduler::Enqueue(Inbox& box, SubmapMessage message) {
  box.submitted++;
  box.silent = false;
  const auto bytes = static_cast<std::int64_t>(MessageBytes(message));
  bytes_ += bytes;
  max_bytes_ = std::max(max_bytes_, bytes);
  box.queue.push_back(std::move(message));
}

void SubmapScheduler::Push(SubmapMessage message) {
  {
    std::unique_lock<std::mutex> lock(mutex_);
    Inbox* box = &Accept(message);
    if (Full(*box)) {
      blocked_pushes_++;
      server_cv_.notify_all();  // a full inbox is served at once
      room_cv_.wait(lock, [&] { return closed_ || !Full(*box); });
      box = &Accept(message);  // the agent may have been finished meanwhile
    }
    Enqueue(*box, std::move(message));
  }
  server_cv_.notify_all();
}

bool SubmapScheduler::TryPush(SubmapMessage& message) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    Inbox& box = Accept(message);
    if (Full(box)) return false;
    Enqueue(box, std::move(message));
  }
  server_cv_.notify_all();
  return true;
}

void SubmapScheduler::FinishAgent(const std::string& agent) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto it = inboxes_.find(agent);
    if (it != inboxes_.end()) it->second.finished = true;
  }
  server_cv_.notify_all();
}

void SubmapScheduler::Close() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    closed_ = true;
  }
  server_cv_.notify_all();
  room_cv_.notify_all();
}

std::optional<std::pair<SubmapMessage, ScheduleEntry>> SubmapScheduler::Next() {
  using Clock = std::chrono::steady_clock;
  std::unique_lock<std::mutex> lock(mutex_);
  const Clock::time_point since = Clock::now();
  for (;;) {
    const std::string* pick = nullptr;
    ServeReason reason = ServeReason::kTurn;
    bool wait_deadline = false;
    if (replayed_ < options_.replay.size()) {
      // Replay: exactly the logged order, however long it takes.
      const auto& [agent, submap] = options_.replay[replayed_];
      const auto it = inboxes_.find(agent);
      if (it != inboxes_.end() && !it->second.queue.empty()) {
        MAGIST3R_REQUIRE(it->second.queue.front().submap.id == submap, "replayed order: entry ", replayed_,
                         " expects submap ", submap, " of agent '", agent, "', but its next is ",
                         it->second.queue.front().submap.id);
        pick = &it->first;
        reason = ServeReason::kReplay;
      } else if (it != inboxes_.end() && (it->second.finished || closed_)) {
        MAGIST3R_REQUIRE(false, "replayed order: entry ", replayed_, " expects submap ", submap, " of agent '",
                         agent, "', but the agent finished after ", it->second.submitted, " submaps");
      } else if (it == inboxes_.end() && closed_) {
        MAGIST3R_REQUIRE(false, "replayed order: entry ", replayed_, " names agent '", agent,
                         "', which never registered");
      }
    } else {
      // The agent whose turn it is: the fewest served submaps among those
      // that may still send one (ties: registration order).
      const std::string* turn = nullptr;
      const std::string* full = nullptr;
      const std::string* ready = nullptr;
      bool any_open = false;
      for (const std::string& a : order_) {
        const Inbox& box = inboxes_.at(a);
        const bool done = closed_ || box.finished;
        if (done && box.queue.empty()) continue;
        any_open = true;
        // An agent that stayed silent past a wait loses its turn until it
        // sends again (one wait per silence, not one per submap).
        if (!box.silent && (turn == nullptr || box.served < inboxes_.at(*turn).served)) turn = &a;
        if (box.queue.empty()) continue;
        if (ready == nullptr || box.served < inboxes_.at(*ready).served) ready = &a;
        if (Full(box) && (full == nullptr || box.served < inboxes_.at(*full).served)) full = &a;
      }
      if (!any_open) {
        // Every agent done and drained: stop only once closed (an agent may
        // still be about to register).
        if (closed_) return std::nullopt;
      } else if (turn == nullptr) {
        // Every open agent is silent and none has sent: wait for one.
      } else if (!inboxes_.at(*turn).queue.empty()) {
        pick = turn;
        reason = closed_ ? ServeReason::kDrain : ServeReason::kTurn;
      } else if (full != nullptr) {
        pick = full;
        reason = ServeReason::kFull;
      } else if (ready != nullptr && options_.max_wait_seconds >= 0) {
        const auto waited = std::chrono::duration<double>(Clock::now() - since).count();
        if (waited >= options_.max_wait_seconds) {
          pick = ready;
          reason = ServeReason::kTimeout;
          inboxes_.at(*turn).silent = true;
        } else {
          wait_deadline = true;
        }
      }
    }
    if (pick != nullptr) {
      Inbox& box = inboxes_.at(*pick);
      std::pair<SubmapMessage, ScheduleEntry> out;
      out.first = std::move(box.queue.front());
      box.queue.pop_front();
      box.served++;
      out.second.clock = static_cast<std::int64_t>(log_.size());
      out.second.agent = *pick;
      out.second.submap = out.first.submap.id;
      out.second.reason = reason;
      log_.push_back(out.second);
      if (reason == ServeReason::kReplay) replayed_++;
      lock.unlock();
      room_cv_.notify_all();
      return out;
    }
    if (wait_deadline) {
      const auto deadline =
          since + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(options_.max_wait_seconds));
      server_cv_.wait_until(lock, deadline);
    } else {
      server_cv_.wait(lock);
    }
  }
}

std::vector<std::string> SubmapScheduler::agents() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return order_;
}

std::vector<ScheduleEntry> SubmapScheduler::log() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return log_;
}

std::int64_t SubmapScheduler::bytes_received() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return bytes_;
}

std::int64_t SubmapScheduler::max_message_bytes() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return max_bytes_;
}

int SubmapScheduler::blocked_pushes() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return blocked_pushes_;
}

std::vector<std::pair<std::string, int>> ReadServeOrder(const std::string& path) {
  std::filesystem::path file(path);
  if (std::filesystem::is_directory(file)) file /= "run.json";
  std::ifstream in(file);
  MAGIST3R_REQUIRE(in.good(), "--replay-order: cannot read '", file.string(), "'");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  } catch (const std::exception& e) {
    MAGIST3R_REQUIRE(false, "--replay-order: '", file.string(), "' is not JSON: ", e.what());
  }
  MAGIST3R_REQUIRE(j.is_object() && j.contains("server") && j["server"].is_object() &&
                       j["server"].contains("order") && j["server"]["order"].is_array(),
                   "--replay-order: '", file.string(), "' has no array server.order (a run.json of a run with the map server)");
  std::vector<std::pair<std::string, int>> order;
  const nlohmann::json& a = j["server"]["order"];
  for (std::size_t i = 0; i < a.size(); ++i) {
    const nlohmann::json& e = a[i];
    MAGIST3R_REQUIRE(e.is_array() && e.size() >= 2 && e[0].is_string() && e[1].is_number_integer() &&
                         e[1].get<int>() >= 0,
                     "--replay-order: '", file.string(), "': server.order[", i,
                     "] is not [agent, submap id >= 0, reason]");
    order.emplace_back(e[0].get<std::string>(), e[1].get<int>());
  }
  return order;
}

}  // namespace magist3r
