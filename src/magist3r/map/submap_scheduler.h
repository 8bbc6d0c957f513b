// The map server's inbox and the order in which it serves submaps.
//
// Agents push submaps from their own threads (later: from network handlers);
// the server thread takes them one at a time. The order decides the result
// (loops are searched against what the database holds at that moment), so it
// is chosen by a rule and written down:
//  - the logical clock: every submap the server takes gets the next tick
//    (0, 1, 2, ...); the log holds, per tick, the agent, its submap id and
//    why it was served then;
//  - the rule: serve the next submap of the agent with the fewest served
//    submaps (ties by registration order), so agents advance together and a
//    run whose agents keep pace is the same whatever the threads' timing;
//  - a silent agent does not stall the others: the server waits at most
//    `max_wait_seconds` for the agent whose turn it is, then serves the agent
//    with the fewest served submaps that has one queued (reason "timeout");
//    the silent agent then loses its turn until it sends again, so a silence
//    costs one wait, not one per submap;
//  - back-pressure: an agent's inbox holds at most `inbox_capacity` submaps;
//    Push blocks while it is full (TryPush refuses instead) and a full inbox
//    is served at once, whoever's turn it is (reason "full"), so an agent
//    that waits on the server is never made to wait on a silent one (one
//    thread that runs the agents one after the other cannot deadlock);
//  - replay: given the log of an earlier run, the server serves exactly that
//    order (waiting as long as it takes; the inbox is unbounded then), so a
//    run whose order depended on timing can be reproduced submap for submap.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "magist3r/map/messages.h"

namespace magist3r {

struct SchedulerOptions {
  // Longest wait (seconds) for the agent whose turn it is while another agent
  // has a submap queued; < 0: wait as long as it takes (lock-step).
  double max_wait_seconds = 10.0;
  // Submaps queued per agent before Push blocks (0: unbounded).
  int inbox_capacity = 8;
  // The order to serve (a log of an earlier run); empty: the rule above.
  // After the last entry the rule takes over.
  std::vector<std::pair<std::string, int>> replay;

  void Check() const;  // throws magist3r::Error naming the bad field
};

enum class ServeReason { kTurn, kTimeout, kFull, kDrain, kReplay };
const char* ServeReasonName(ServeReason r);

struct ScheduleEntry {
  std::int64_t clock = 0;  // the logical clock: 0, 1, 2, ...
  std::string agent;
  int submap = 0;
  ServeReason reason = ServeReason::kTurn;
};

class SubmapScheduler {
 public:
  explicit SubmapScheduler(const SchedulerOptions& options);

  // Thread-safe. A name registered twice, or after Close(), is an error.
  void Register(const std::string& agent);
  // Thread-safe. Queues the message (its submap.id must be the agent's next,
  // the agent registered and not finished: magist3r::Error otherwise, and
  // nothing changes); blocks while the agent's inbox is full.
  void Push(SubmapMessage message);
  // As Push, but returns false at once (nothing queued) when the inbox is full.
  bool TryPush(SubmapMessage& message);
  // The agent sends no more (thread-safe; unknown names are ignored).
  void FinishAgent(const std::string& agent);
  // No agent sends any more: Next() drains what is queued, then returns
  // nothing.
  void Close();

  // The server thread: blocks until a submap is to be served and returns it
  // with its log entry; nothing once every agent is finished (or the
  // scheduler closed) and every inbox is empty. Throws magist3r::Error when a
  // replayed order cannot be followed (an agent finished without the submap
  // the log expects).
  std::optional<std::pair<SubmapMessage, ScheduleEntry>> Next();

  // Thread-safe snapshots.
  std::vector<std::string> agents() const;
  std::vector<ScheduleEntry> log() const;
  std::int64_t bytes_received() const;
  std::int64_t max_message_bytes() const;
  // Times Push waited for room (back-pressure reached an agent).
  int blocked_pushes() const;

 private:
  struct Inbox {
    std::deque<SubmapMessage> queue;
    int submitted = 0;  // submaps accepted by Push
    int served = 0;
    bool finished = false;
    bool silent = false;  // timed out on its turn and has sent nothing since
  };
  // Under mutex_: checks the message against the agent's state.
  Inbox& Accept(const SubmapMessage& message);
  void Enqueue(Inbox& box, SubmapMessage message);
  bool Full(const Inbox& box) const;

  SchedulerOptions options_;
  mutable std::mutex mutex_;
  std::condition_variable server_cv_, room_cv_;
  std::vector<std::string> order_;  // registration order
  std::map<std::string, Inbox> inboxes_;
  std::vector<ScheduleEntry> log_;
  std::size_t replayed_ = 0;
  bool closed_ = false;
  std::int64_t bytes_ = 0, max_bytes_ = 0;
  int blocked_pushes_ = 0;
};

// The order of a run as run.json's "server.order" holds it: [[agent, submap,
// reason], ...]. Reads `path` (a run.json or a run folder); throws
// magist3r::Error naming the file and what is wrong.
std::vector<std::pair<std::string, int>> ReadServeOrder(const std::string& path);

}  // namespace magist3r
