#include "core/common/mujoco_handlers.h"

#include <mujoco/mujoco.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <cstring>
#include <mutex>

#include "core/common/log.h"

namespace aro {
namespace {

std::atomic<uint64_t> g_warnings{0};
std::mutex g_last_mutex;
char g_last_warning[512] = {0};

// C callbacks: nothing here may throw
void OnWarning(const char* msg) noexcept {
  g_warnings.fetch_add(1, std::memory_order_relaxed);
  {
    std::lock_guard<std::mutex> lock(g_last_mutex);
    std::snprintf(g_last_warning, sizeof(g_last_warning), "%s", msg);
  }
  try {
    spdlog::warn("MuJoCo warning: {}", msg);
  } catch (...) {
  }
}

void OnError(const char* msg) noexcept {
  // async-signal-safe path first, then give up: MuJoCo cannot continue
  const char prefix[] = "aro: MuJoCo error: ";
  ssize_t ignored = ::write(2, prefix, sizeof(prefix) - 1);
  ignored = ::write(2, msg, std::strlen(msg));
  ignored = ::write(2, "\n", 1);
  (void)ignored;
  _exit(3);
}

}  // namespace

bool InstallMujocoHandlers() {
  mju_user_warning = OnWarning;
  mju_user_error = OnError;
  int v = mj_version();
  if (v / 10 != 22) {
    std::fprintf(stderr, "aro: MuJoCo 2.2.x required, found %d.%d.%d\n", v / 100,
                 (v / 10) % 10, v % 10);
    return false;
  }
  return true;
}

uint64_t MujocoWarningCount() { return g_warnings.load(); }

std::string LastMujocoWarning() {
  std::lock_guard<std::mutex> lock(g_last_mutex);
  return g_last_warning;
}

}  // namespace aro
