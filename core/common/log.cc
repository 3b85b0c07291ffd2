#include "core/common/log.h"

#include <deque>
#include <mutex>

#include <spdlog/sinks/base_sink.h>
#include <spdlog/sinks/stdout_color_sinks.h>

namespace aro {
namespace {

constexpr size_t kRingCapacity = 4000;

class RingSink : public spdlog::sinks::base_sink<std::mutex> {
 public:
  std::vector<LogLine> Since(uint64_t after) {
    std::lock_guard<std::mutex> lock(mutex_);
    std::vector<LogLine> out;
    for (const auto& l : lines_)
      if (l.seq > after) out.push_back(l);
    return out;
  }

 protected:
  void sink_it_(const spdlog::details::log_msg& msg) override {
    spdlog::memory_buf_t formatted;
    formatter_->format(msg, formatted);
    std::string text(formatted.data(), formatted.size());
    while (!text.empty() && (text.back() == '\n' || text.back() == '\r')) text.pop_back();
    lines_.push_back(LogLine{++seq_, static_cast<int>(msg.level), std::move(text)});
    if (lines_.size() > kRingCapacity) lines_.pop_front();
  }
  void flush_() override {}

 private:
  std::deque<LogLine> lines_;
  uint64_t seq_ = 0;
};

std::shared_ptr<RingSink>& Ring() {
  static auto* ring = new std::shared_ptr<RingSink>(std::make_shared<RingSink>());
  return *ring;
}

}  // namespace

void InitLogging(bool verbose) {
  static std::once_flag once;
  std::call_once(once, [] {
    auto console = std::make_shared<spdlog::sinks::stderr_color_sink_mt>();
    console->set_pattern("[%H:%M:%S] %^%l%$ %v");
    Ring()->set_pattern("%H:%M:%S %l %v");
    auto logger = std::make_shared<spdlog::logger>(
        "aro", spdlog::sinks_init_list{console, Ring()});
    spdlog::set_default_logger(logger);
  });
  spdlog::set_level(verbose ? spdlog::level::debug : spdlog::level::info);
}

std::vector<LogLine> RecentLogLines(uint64_t after) { return Ring()->Since(after); }

}  // namespace aro
