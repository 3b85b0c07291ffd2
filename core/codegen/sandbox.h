// Sandbox for every process that runs generated code (smoke tests, training
// workers, evaluation). Layers, each independent of the others:
//   - rlimits: CPU seconds (SIGXCPU, then SIGKILL one second later), address
//     space (allocations fail: std::bad_alloc ends the child with SIGABRT),
//     file size, no core files;
//   - no_new_privs, then Landlock (kernel >= 5.13, probed at run time): every
//     write, create, remove or rename outside writable_dir (and
//     extra_writable) fails with EACCES; reads stay allowed. With ABI >= 4
//     TCP bind/connect are denied too, with ABI >= 6 signals to processes
//     outside the sandbox and abstract unix sockets;
//   - seccomp (libseccomp): socket, connect, bind, listen, accept, execve,
//     execveat, fork, vfork, clone without CLONE_THREAD (threads stay
//     allowed: LibTorch and OpenMP need them), ptrace, process_vm_*, kill and
//     friends aimed at another process, io_uring, mount and other admin
//     calls. A denied call raises SIGSYS; the handler writes "aro sandbox
//     violation: generated code tried to open a network socket (socket)" to
//     stderr and to the message fd, and the child dies with SIGSYS.
//     Where Landlock is missing and deny_writes_without_landlock is set,
//     seccomp also denies opening files for writing and changing the file
//     tree anywhere (the candidate folder included).
// All of it is irreversible for the process that enters it.
#ifndef ARO_CORE_CODEGEN_SANDBOX_H_
#define ARO_CORE_CODEGEN_SANDBOX_H_

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/common/result.h"

namespace aro {

// environment variable through which Worker passes the options to an exec'd child
inline constexpr char kSandboxEnv[] = "ARO_SANDBOX";
// environment variable naming the child's message fd
inline constexpr char kWorkerFdEnv[] = "ARO_WORKER_FD";

struct SandboxOptions {
  std::string writable_dir;                 // chdir here; the only writable tree
  std::vector<std::string> extra_writable;  // more writable trees (a run folder)
  double cpu_seconds = 120;                 // RLIMIT_CPU, 0: unlimited
  int64_t memory_mb = 4096;                 // RLIMIT_AS, 0: unlimited
  int64_t file_size_mb = 512;               // RLIMIT_FSIZE, 0: unlimited
  bool seccomp = true;
  bool landlock = true;
  bool deny_writes_without_landlock = true;

  nlohmann::json ToJson() const;
  static SandboxOptions FromJson(const nlohmann::json& j);
};

// What holds in this process.
struct SandboxLayers {
  bool rlimits = false;
  bool no_new_privs = false;
  bool landlock = false;
  int landlock_abi = 0;
  bool seccomp = false;
  bool seccomp_write_fallback = false;
  std::string Describe() const;
  nlohmann::json ToJson() const;
};

// Landlock ABI version of the running kernel, 0 when unavailable.
int LandlockAbi();

// One line about this machine: kernel release, Landlock ABI, seccomp.
std::string DescribeSandboxSupport();

// The pre-exec part (rlimits, no_new_privs, Landlock, chdir), prepared in
// the parent so that the forked child only makes raw system calls.
class PreparedSandbox {
 public:
  PreparedSandbox() = default;
  ~PreparedSandbox();
  PreparedSandbox(PreparedSandbox&& o) noexcept;
  PreparedSandbox& operator=(PreparedSandbox&& o) noexcept;
  PreparedSandbox(const PreparedSandbox&) = delete;

  static Result<PreparedSandbox> Prepare(const SandboxOptions& options);
  // In the forked child: async-signal-safe. Returns 0, or an errno value.
  int ApplyInChild() const;
  bool landlock() const { return ruleset_fd_ >= 0; }
  int landlock_abi() const { return abi_; }

 private:
  int ruleset_fd_ = -1;
  int abi_ = 0;
  std::string dir_;
  uint64_t cpu_ = 0, mem_ = 0, fsize_ = 0;
};

// Installs the seccomp filter and the SIGSYS reporter in this process.
// `landlock_active` decides whether the write fallback is needed; `report_fd`
// (or -1) also receives the violation as a JSON line.
Status ApplySeccomp(const SandboxOptions& options, bool landlock_active, int report_fd);

// Whole sandbox for the calling process (rlimits, Landlock, chdir, seccomp).
Status EnterSandbox(const SandboxOptions& options, int report_fd = -1);

// In a child that Worker exec'ed with a sandbox: installs seccomp (the rest
// was applied before exec). Ok and a no-op when $ARO_SANDBOX is not set.
Status EnterSandboxFromEnvironment();

// The layers active in this process (all false before any of the above).
const SandboxLayers& ActiveSandbox();

}  // namespace aro

#endif  // ARO_CORE_CODEGEN_SANDBOX_H_
