// Logging: spdlog underneath, plus an in-memory ring of recent lines that the
// workbench's log panel reads. Any thread may log.
#ifndef ARO_CORE_COMMON_LOG_H_
#define ARO_CORE_COMMON_LOG_H_

#include <cstdint>
#include <string>
#include <vector>

#include <spdlog/spdlog.h>

namespace aro {

struct LogLine {
  uint64_t seq;
  int level;  // spdlog::level::level_enum
  std::string text;
};

// Sets up the default logger (stderr, plus the memory ring). Idempotent.
void InitLogging(bool verbose = false);

// Lines with seq > after, oldest first (at most the ring's capacity).
std::vector<LogLine> RecentLogLines(uint64_t after);

}  // namespace aro

#endif  // ARO_CORE_COMMON_LOG_H_
