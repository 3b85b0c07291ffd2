// MuJoCo error and warning handlers. MuJoCo 2.2's default error handler
// prints and waits for Enter, which would hang a batch job, so every main
// installs ours before anything else.
#ifndef ARO_CORE_COMMON_MUJOCO_HANDLERS_H_
#define ARO_CORE_COMMON_MUJOCO_HANDLERS_H_

namespace aro {

// Installs the handlers: warnings are logged; errors are logged
// and end the process with exit code 3 (MuJoCo cannot continue after one).
// Also checks that the loaded MuJoCo is 2.2.x; returns false (with a logged
// message) if not.
bool InstallMujocoHandlers();

}  // namespace aro

#endif  // ARO_CORE_COMMON_MUJOCO_HANDLERS_H_
