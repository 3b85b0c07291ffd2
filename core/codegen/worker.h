// Worker processes: run a child (the aro executable itself, another program,
// or a forked function), exchange JSON-line messages with it, capture the
// tail of its stderr, enforce a wall-clock timeout, and report how it ended
// (exit code, or the signal by name: SIGSEGV, SIGFPE, SIGABRT, SIGKILL,
// SIGXCPU, SIGSYS). The parent survives anything the child does.
//
// Channels, as the child sees them:
//   fd 0  lines from the parent (Worker::Send)
//   fd 1, fd 2  captured together; the last `stderr_lines` lines are kept
//   fd 3  JSON lines to the parent ($ARO_WORKER_FD names it); see ChildChannel
//
// Sandbox: with `sandbox` set, the child is placed in its own process group,
// chdir'ed to sandbox.writable_dir, gets the rlimits and (where the kernel
// has it) the Landlock write restriction before exec; the seccomp filter is
// installed by the child program itself with EnterSandboxFromEnvironment()
// (core/codegen/sandbox.h), before it loads generated code. In fork mode
// (`entry` set) all of it happens in the child before `entry` runs.
//
// Threading: a Worker belongs to the thread that started it. Fork mode is
// meant for single-threaded callers (tests, worker processes); a GUI or a
// multi-threaded parent should use exec mode.
#ifndef ARO_CORE_CODEGEN_WORKER_H_
#define ARO_CORE_CODEGEN_WORKER_H_

#include <sys/types.h>

#include <deque>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/codegen/sandbox.h"
#include "core/common/result.h"

namespace aro {

// The child's side of the message channel.
class ChildChannel {
 public:
  explicit ChildChannel(int out_fd, int in_fd = 0) : out_fd_(out_fd), in_fd_(in_fd) {}
  // the channel set up by Worker ($ARO_WORKER_FD, else stdout)
  static ChildChannel FromEnvironment();
  // writes one JSON line; false if the parent is gone
  bool Send(const nlohmann::json& message);
  // blocks for one line from the parent; false at end of input
  bool ReadLine(std::string* line);
  int out_fd() const { return out_fd_; }

 private:
  int out_fd_;
  int in_fd_;
  std::string pending_;
};

struct WorkerSpec {
  // exec mode: program (empty: SelfExecutable()) and its arguments (argv[1..])
  std::string program;
  std::vector<std::string> args;
  // fork mode when set: runs in the forked child, its return is the exit code
  std::function<int(ChildChannel&)> entry;
  std::string cwd;  // empty: inherit (the sandbox's writable_dir wins)
  std::vector<std::pair<std::string, std::string>> env;  // added or replaced
  bool sandbox = false;
  SandboxOptions sandbox_options;
  double timeout_s = 0;     // wall clock, 0: none
  int stderr_lines = 40;    // how many lines of stderr to keep
  // a line of stdout/stderr, as it arrives (optional)
  std::function<void(const std::string&)> on_stderr;
};

struct WorkerExit {
  bool exited = false;      // returned or called exit
  int exit_code = -1;
  int signal = 0;           // terminating signal, 0 if none
  std::string signal_name;  // "SIGSEGV"
  bool timed_out = false;   // killed by the wall-clock timeout
  bool killed = false;      // killed by Kill()
  double seconds = 0;       // wall time from start to exit
  std::vector<std::string> stderr_tail;
  std::string violation;    // sandbox violation message, if the child reported one
  std::string scheduler;    // how a batch job ended, when the scheduler says (Slurm)
  bool ok() const { return exited && exit_code == 0; }
  // one line: "killed by SIGSEGV (invalid memory access)" etc.
  std::string Describe() const;
  nlohmann::json ToJson() const;
  // the inverse of ToJson (a Slurm job's exit record, core/loop/slurm.h)
  static WorkerExit FromJson(const nlohmann::json& j);
};

// "SIGSEGV" and a short explanation for `signal`.
std::string SignalName(int signal);
std::string SignalMeaning(int signal);

class Worker {
 public:
  using MessageCallback = std::function<void(const nlohmann::json&)>;

  // Starts the child. `on_message` gets every JSON line the child sends
  // (lines that are not JSON arrive as {"type":"text","text":...}).
  static Result<std::unique_ptr<Worker>> Start(WorkerSpec spec, MessageCallback on_message = {});
  ~Worker();  // kills a child that is still running
  Worker(const Worker&) = delete;
  Worker& operator=(const Worker&) = delete;

  // Pumps the pipes for up to timeout_ms; true while the child runs.
  bool Poll(int timeout_ms = 0);
  // Blocks until the child ends (or the timeout kills it).
  const WorkerExit& Wait();
  // SIGKILL to the child's process group.
  void Kill();
  // SIGTERM to the child alone: a request to stop that it may handle.
  void Terminate();
  // Writes one line (a '\n' is added) to the child's stdin.
  Status SendLine(const std::string& line);
  Status Send(const nlohmann::json& message) { return SendLine(message.dump()); }

  pid_t pid() const { return pid_; }
  bool running() const { return !finished_; }
  const WorkerExit& exit() const { return exit_; }
  const std::vector<nlohmann::json>& messages() const { return messages_; }

 private:
  Worker() = default;
  void ReadFrom(int* fd, std::string* buffer, bool messages);
  void HandleLine(const std::string& line, bool messages);
  void Reap(bool block);

  WorkerSpec spec_;
  MessageCallback on_message_;
  pid_t pid_ = -1;
  int in_fd_ = -1, msg_fd_ = -1, err_fd_ = -1;
  std::string msg_buf_, err_buf_;
  std::deque<std::string> tail_;
  std::vector<nlohmann::json> messages_;
  double start_ = 0, deadline_ = 0;
  bool finished_ = false;
  bool timed_out_ = false, killed_ = false;
  WorkerExit exit_;
};

// Monotonic seconds.
double MonotonicSeconds();

}  // namespace aro

#endif  // ARO_CORE_CODEGEN_WORKER_H_
