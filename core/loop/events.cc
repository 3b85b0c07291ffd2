#include "core/loop/events.h"

#include <chrono>

namespace aro {
namespace {

double Now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace

int EventBus::Subscribe(Listener listener) {
  std::lock_guard<std::mutex> lock(mutex_);
  listeners_.emplace_back(next_id_, std::move(listener));
  return next_id_++;
}

void EventBus::Unsubscribe(int id) {
  std::lock_guard<std::mutex> lock(mutex_);
  for (auto it = listeners_.begin(); it != listeners_.end(); ++it)
    if (it->first == id) {
      listeners_.erase(it);
      return;
    }
}

void EventBus::Publish(Event event) {
  std::vector<Listener> listeners;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (start_ < 0) start_ = Now();
    event.seq = ++seq_;
    event.time = Now() - start_;
    for (auto& [id, l] : listeners_) listeners.push_back(l);
  }
  // outside the lock: a listener may publish or subscribe
  for (auto& l : listeners) l(event);
}

void EventLog::Append(const Event& e) {
  std::lock_guard<std::mutex> lock(mutex_);
  events_.push_back(e);
  if (events_.size() > capacity_) events_.pop_front();
}

std::vector<Event> EventLog::Since(uint64_t seq) const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<Event> out;
  for (auto it = events_.rbegin(); it != events_.rend() && it->seq > seq; ++it) out.push_back(*it);
  return {out.rbegin(), out.rend()};
}

uint64_t EventLog::last_seq() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return events_.empty() ? 0 : events_.back().seq;
}

void CommandQueue::Push(Command command) {
  std::lock_guard<std::mutex> lock(mutex_);
  queue_.push_back(std::move(command));
}

std::optional<Command> CommandQueue::TryPop() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (queue_.empty()) return std::nullopt;
  Command c = std::move(queue_.front());
  queue_.pop_front();
  return c;
}

bool CommandQueue::empty() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return queue_.empty();
}

}  // namespace aro
