// Events out of the loop and commands into it.
//
// The loop publishes typed events (stage started/finished, streamed LLM text,
// training records, metrics, verdicts, errors) to an EventBus. Listeners are
// called on the publishing thread and must be quick; the batch status line is
// one listener, the GUI's append-only EventLog another (it copies from a
// cursor each frame, never blocking the loop for long).
//
// Commands (pause, resume, cancel, user-edited reward, task or suggestions,
// verdict override) go into a CommandQueue from any thread; the loop drains
// it at safe points: between stages, between LLM calls, and while it waits
// on training workers. Other processes send the same commands through
// RUN/commands.jsonl, drained at the same safe points (LoopContext).
#ifndef ARO_CORE_LOOP_EVENTS_H_
#define ARO_CORE_LOOP_EVENTS_H_

#include <cstdint>
#include <deque>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/run/event.h"
#include "core/run/records.h"

namespace aro {

class EventBus {
 public:
  using Listener = std::function<void(const Event&)>;
  // any thread; returns an id for Unsubscribe
  int Subscribe(Listener listener);
  void Unsubscribe(int id);
  // any thread; stamps seq and time
  void Publish(Event event);

 private:
  std::mutex mutex_;
  std::vector<std::pair<int, Listener>> listeners_;
  int next_id_ = 1;
  uint64_t seq_ = 0;
  double start_ = -1;
};

// Append-only copy of events for a GUI: Since(cursor) returns what is new.
class EventLog {
 public:
  explicit EventLog(size_t capacity = 200000) : capacity_(capacity) {}
  void Append(const Event& e);
  std::vector<Event> Since(uint64_t seq) const;
  uint64_t last_seq() const;

 private:
  mutable std::mutex mutex_;
  std::deque<Event> events_;
  size_t capacity_;
};

// Command and CommandType: core/run/records.h (commands.jsonl uses the same record)
class CommandQueue {
 public:
  void Push(Command command);
  std::optional<Command> TryPop();
  bool empty() const;

 private:
  mutable std::mutex mutex_;
  std::deque<Command> queue_;
};

}  // namespace aro

#endif  // ARO_CORE_LOOP_EVENTS_H_
