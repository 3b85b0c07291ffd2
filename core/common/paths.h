// Where ARO finds its shipped assets (robots, API header, prompts, examples).
#ifndef ARO_CORE_COMMON_PATHS_H_
#define ARO_CORE_COMMON_PATHS_H_

#include <string>

namespace aro {

// $ARO_ASSETS if set, else the source tree's assets/ recorded at build time.
std::string AssetDir();
std::string AssetPath(const std::string& relative);

// The aro executable that worker processes run: $ARO_EXE if set (tests
// set it to the built aro), else the running executable (/proc/self/exe).
std::string SelfExecutable();

}  // namespace aro

#endif  // ARO_CORE_COMMON_PATHS_H_
