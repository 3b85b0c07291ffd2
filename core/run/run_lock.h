// RunLock: one process drives a run directory at a time. The driving
// process (aro run, aro resume, a workbench that runs the loop, a bench row)
// holds an exclusive flock(2) on RUN/lock for as long as its loop exists;
// the kernel drops it when the process ends however it ends (exit, kill -9,
// SIGPIPE), so a lock is never stale. The file also names the holder (pid,
// host, command, start time) for the message a second process gets.
//
// The lock file is opened close-on-exec, so worker processes never hold it.
#ifndef ARO_CORE_RUN_RUN_LOCK_H_
#define ARO_CORE_RUN_RUN_LOCK_H_

#include <optional>
#include <string>

#include "core/common/result.h"

namespace aro {

struct RunLockHolder {
  int pid = 0;
  std::string host;
  std::string command;
  std::string since;  // ISO 8601, UTC
  // "pid 1234 on host (aro run ..., since ...)"
  std::string Describe() const;
};

class RunLock {
 public:
  // Takes the lock of `run_dir` for this process; an error with
  // ErrorCode::kBusy names the live holder.
  static Result<RunLock> Acquire(const std::string& run_dir, const std::string& command);
  // The process driving `run_dir` now, if any.
  static std::optional<RunLockHolder> Holder(const std::string& run_dir);

  RunLock(RunLock&& other) noexcept : fd_(other.fd_) { other.fd_ = -1; }
  RunLock& operator=(RunLock&& other) noexcept;
  RunLock(const RunLock&) = delete;
  RunLock& operator=(const RunLock&) = delete;
  ~RunLock();

 private:
  explicit RunLock(int fd) : fd_(fd) {}
  int fd_ = -1;
};

// The command line of this process, for RunLockHolder::command.
std::string ThisCommandLine();
// "pid 1234 on host": this process, as a Command's origin names it
std::string ThisProcessName();

}  // namespace aro

#endif  // ARO_CORE_RUN_RUN_LOCK_H_
