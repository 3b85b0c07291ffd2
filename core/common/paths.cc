#include "core/common/paths.h"

#include <unistd.h>

#include <cstdlib>

namespace aro {

std::string AssetDir() {
  if (const char* env = std::getenv("ARO_ASSETS"); env && *env) return env;
  return ARO_ASSET_DIR;
}

std::string AssetPath(const std::string& relative) { return AssetDir() + "/" + relative; }

std::string SelfExecutable() {
  // test programs start workers with the real aro executable
  if (const char* env = std::getenv("ARO_EXE"); env && *env) return env;
  char buf[4096];
  ssize_t n = readlink("/proc/self/exe", buf, sizeof(buf) - 1);
  if (n <= 0) return "aro";
  buf[n] = 0;
  return buf;
}

}  // namespace aro
