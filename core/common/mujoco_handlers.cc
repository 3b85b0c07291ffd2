#include "core/common/mujoco_handlers.h"

#include <mujoco/mujoco.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>

#include "core/common/log.h"

namespace aro {
namespace {

// C callbacks: nothing here may throw
void OnWarning(const char* msg) noexcept {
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

}  // namespace aro
