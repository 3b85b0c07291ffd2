// MuJoCo error and warning handlers. MuJoCo 2.2's default error handler
// prints and waits for Enter, which would hang a batch job, so every main
// installs ours before anything else.
#ifndef ARO_CORE_COMMON_MUJOCO_HANDLERS_H_
#define ARO_CORE_COMMON_MUJOCO_HANDLERS_H_

#include <cstdint>
#include <string>

namespace aro {

// Installs the handlers: warnings are logged and counted; errors are logged
// and end the process with exit code 3 (MuJoCo cannot continue after one).
// Also checks that the loaded MuJoCo is 2.2.x; returns false (with a logged
// message) if not.
bool InstallMujocoHandlers();

// Number of MuJoCo warnings seen by this process (any thread).
uint64_t MujocoWarningCount();
std::string LastMujocoWarning();

}  // namespace aro

#endif  // ARO_CORE_COMMON_MUJOCO_HANDLERS_H_
