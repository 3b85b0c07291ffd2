#include "core/codegen/sandbox.h"

#include <fcntl.h>
#include <linux/sched.h>
#include <seccomp.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <sys/utsname.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "core/codegen/signal_safe.h"

namespace aro {
namespace {

// Landlock, defined here so that old kernel headers do not matter
#ifndef __NR_landlock_create_ruleset
#define __NR_landlock_create_ruleset 444
#define __NR_landlock_add_rule 445
#define __NR_landlock_restrict_self 446
#endif
constexpr uint32_t kLandlockCreateRulesetVersion = 1u << 0;
constexpr int kLandlockRulePathBeneath = 1;
constexpr uint64_t kFsWriteFile = 1ull << 1;
constexpr uint64_t kFsRemoveDir = 1ull << 4;
constexpr uint64_t kFsRemoveFile = 1ull << 5;
constexpr uint64_t kFsMakeChar = 1ull << 6;
constexpr uint64_t kFsMakeDir = 1ull << 7;
constexpr uint64_t kFsMakeReg = 1ull << 8;
constexpr uint64_t kFsMakeSock = 1ull << 9;
constexpr uint64_t kFsMakeFifo = 1ull << 10;
constexpr uint64_t kFsMakeBlock = 1ull << 11;
constexpr uint64_t kFsMakeSym = 1ull << 12;
constexpr uint64_t kFsRefer = 1ull << 13;     // ABI 2
constexpr uint64_t kFsTruncate = 1ull << 14;  // ABI 3
constexpr uint64_t kNetBindTcp = 1ull << 0;   // ABI 4
constexpr uint64_t kNetConnectTcp = 1ull << 1;
constexpr uint64_t kScopeAbstractUnix = 1ull << 0;  // ABI 6
constexpr uint64_t kScopeSignal = 1ull << 1;

struct LandlockRulesetAttr {
  uint64_t handled_access_fs;
  uint64_t handled_access_net;
  uint64_t scoped;
};
struct __attribute__((packed)) LandlockPathBeneathAttr {
  uint64_t allowed_access;
  int32_t parent_fd;
};

SandboxLayers g_layers;
int g_report_fd = -1;

// what each denied system call means, for the SIGSYS handler
struct Denied {
  const char* name;
  const char* what;
};
const Denied kDenied[] = {
    {"socket", "open a network socket"},
    {"socketpair", "open a socket"},
    {"connect", "connect to the network"},
    {"bind", "open a network port"},
    {"listen", "open a network port"},
    {"accept", "accept network connections"},
    {"accept4", "accept network connections"},
    {"execve", "run another program"},
    {"execveat", "run another program"},
    {"fork", "start a new process"},
    {"vfork", "start a new process"},
    {"clone", "start a new process"},
    {"ptrace", "inspect or control another process"},
    {"process_vm_readv", "read another process's memory"},
    {"process_vm_writev", "write another process's memory"},
    {"kill", "send a signal to another process"},
    {"tkill", "send a signal to another process"},
    {"tgkill", "send a signal to another process"},
    {"rt_sigqueueinfo", "send a signal to another process"},
    {"rt_tgsigqueueinfo", "send a signal to another process"},
    {"pidfd_send_signal", "send a signal to another process"},
    {"io_uring_setup", "use io_uring"},
    {"io_uring_enter", "use io_uring"},
    {"io_uring_register", "use io_uring"},
    {"mount", "mount a file system"},
    {"umount2", "unmount a file system"},
    {"pivot_root", "change the root file system"},
    {"chroot", "change the root directory"},
    {"unshare", "create namespaces"},
    {"setns", "enter namespaces"},
    {"reboot", "reboot the machine"},
    {"kexec_load", "load a kernel"},
    {"init_module", "load a kernel module"},
    {"finit_module", "load a kernel module"},
    {"delete_module", "unload a kernel module"},
    {"swapon", "change swap"},
    {"swapoff", "change swap"},
    {"setsid", "leave its session"},
    {"setpgid", "leave its process group"},
    // the write fallback (no Landlock)
    {"open", "write a file"},
    {"openat", "write a file"},
    {"creat", "write a file"},
    {"truncate", "truncate a file"},
    {"unlink", "delete a file"},
    {"unlinkat", "delete a file"},
    {"rename", "rename a file"},
    {"renameat", "rename a file"},
    {"renameat2", "rename a file"},
    {"mkdir", "create a directory"},
    {"mkdirat", "create a directory"},
    {"rmdir", "remove a directory"},
    {"symlink", "create a link"},
    {"symlinkat", "create a link"},
    {"link", "create a link"},
    {"linkat", "create a link"},
    {"mknod", "create a device file"},
    {"mknodat", "create a device file"},
};
constexpr int kNumDenied = sizeof(kDenied) / sizeof(kDenied[0]);
int g_denied_nr[kNumDenied];

using signal_safe::Append;
using signal_safe::AppendInt;
using signal_safe::WriteAll;

// async-signal-safe: only write(2) and a static table
void OnSigsys(int, siginfo_t* info, void*) {
  int nr = info->si_syscall;
  const char* name = "unknown";
  const char* what = "make a system call the sandbox denies";
  for (int i = 0; i < kNumDenied; ++i)
    if (g_denied_nr[i] == nr) {
      name = kDenied[i].name;
      what = kDenied[i].what;
      break;
    }
  char text[256];
  size_t n = 0;
  text[0] = 0;
  Append(text, &n, sizeof(text), "generated code tried to ");
  Append(text, &n, sizeof(text), what);
  Append(text, &n, sizeof(text), " (system call ");
  Append(text, &n, sizeof(text), name);
  Append(text, &n, sizeof(text), ", number ");
  AppendInt(text, &n, sizeof(text), nr < 0 ? 0 : nr);
  Append(text, &n, sizeof(text), ") and was stopped by the sandbox");
  char line[400];
  size_t m = 0;
  line[0] = 0;
  Append(line, &m, sizeof(line), "aro sandbox violation: ");
  Append(line, &m, sizeof(line), text);
  Append(line, &m, sizeof(line), "\n");
  WriteAll(2, line, m);
  if (g_report_fd >= 0) {
    char json[400];
    size_t j = 0;
    json[0] = 0;
    Append(json, &j, sizeof(json), "{\"type\":\"violation\",\"syscall\":\"");
    Append(json, &j, sizeof(json), name);
    Append(json, &j, sizeof(json), "\",\"message\":\"");
    Append(json, &j, sizeof(json), text);
    Append(json, &j, sizeof(json), "\"}\n");
    WriteAll(g_report_fd, json, j);
  }
  // die by SIGSYS (SA_RESETHAND restored the default action)
  raise(SIGSYS);
  _exit(128 + SIGSYS);
}

uint64_t HandledFs(int abi) {
  uint64_t fs = kFsWriteFile | kFsRemoveDir | kFsRemoveFile | kFsMakeChar | kFsMakeDir |
                kFsMakeReg | kFsMakeSock | kFsMakeFifo | kFsMakeBlock | kFsMakeSym;
  if (abi >= 2) fs |= kFsRefer;
  if (abi >= 3) fs |= kFsTruncate;
  return fs;
}

Status AddPathRule(int ruleset, const std::string& path, uint64_t access) {
  int fd = open(path.c_str(), O_PATH | O_CLOEXEC);
  if (fd < 0) return MakeError("sandbox: cannot open " + path + ": " + std::strerror(errno));
  LandlockPathBeneathAttr attr{access, fd};
  long r = syscall(__NR_landlock_add_rule, ruleset, kLandlockRulePathBeneath, &attr, 0);
  int err = errno;
  close(fd);
  if (r != 0) return MakeError("sandbox: landlock_add_rule(" + path + "): " + std::strerror(err));
  return Status::Ok();
}

// builds a ruleset fd in the calling process (restricts nothing yet)
Result<int> MakeRuleset(const SandboxOptions& o, int abi) {
  LandlockRulesetAttr attr{};
  attr.handled_access_fs = HandledFs(abi);
  size_t size = sizeof(uint64_t);
  if (abi >= 4) {
    attr.handled_access_net = kNetBindTcp | kNetConnectTcp;
    size = 2 * sizeof(uint64_t);
  }
  if (abi >= 6) {
    attr.scoped = kScopeAbstractUnix | kScopeSignal;
    size = sizeof(LandlockRulesetAttr);
  }
  int raw = static_cast<int>(syscall(__NR_landlock_create_ruleset, &attr, size, 0));
  if (raw < 0) return MakeError(std::string("sandbox: landlock_create_ruleset: ") + std::strerror(errno));
  // keep it clear of fds 0-3, which the worker's child overwrites
  int fd = fcntl(raw, F_DUPFD_CLOEXEC, 64);
  close(raw);
  if (fd < 0) return MakeError(std::string("sandbox: fcntl: ") + std::strerror(errno));
  std::vector<std::string> dirs;
  dirs.push_back(o.writable_dir.empty() ? std::string(".") : o.writable_dir);
  for (const auto& d : o.extra_writable) dirs.push_back(d);
  for (const auto& d : dirs) {
    Status s = AddPathRule(fd, d, attr.handled_access_fs);
    if (!s.ok()) {
      close(fd);
      return MakeError(s.error());
    }
  }
  // /dev/null stays writable: some libraries open it
  uint64_t file_rights = kFsWriteFile | (abi >= 3 ? kFsTruncate : 0);
  (void)AddPathRule(fd, "/dev/null", file_rights);
  return fd;
}

uint64_t Mb(int64_t mb) { return mb > 0 ? static_cast<uint64_t>(mb) << 20 : 0; }

int ApplyRlimits(uint64_t cpu, uint64_t mem, uint64_t fsize) {
  struct rlimit core {0, 0};
  if (setrlimit(RLIMIT_CORE, &core) != 0) return errno;
  if (cpu > 0) {
    struct rlimit r {cpu, cpu + 1};
    if (setrlimit(RLIMIT_CPU, &r) != 0) return errno;
  }
  if (mem > 0) {
    struct rlimit r {mem, mem};
    if (setrlimit(RLIMIT_AS, &r) != 0) return errno;
  }
  if (fsize > 0) {
    struct rlimit r {fsize, fsize};
    if (setrlimit(RLIMIT_FSIZE, &r) != 0) return errno;
  }
  return 0;
}

int Rule(scmp_filter_ctx ctx, const char* name, unsigned n = 0, scmp_arg_cmp a = {}) {
  int nr = seccomp_syscall_resolve_name(name);
  if (nr == __NR_SCMP_ERROR) return 0;  // not on this architecture
  return n == 0 ? seccomp_rule_add(ctx, SCMP_ACT_TRAP, nr, 0)
                : seccomp_rule_add(ctx, SCMP_ACT_TRAP, nr, 1, a);
}

}  // namespace

nlohmann::json SandboxOptions::ToJson() const {
  return {{"writable_dir", writable_dir},
          {"extra_writable", extra_writable},
          {"cpu_seconds", cpu_seconds},
          {"memory_mb", memory_mb},
          {"file_size_mb", file_size_mb},
          {"seccomp", seccomp},
          {"landlock", landlock},
          {"deny_writes_without_landlock", deny_writes_without_landlock}};
}

SandboxOptions SandboxOptions::FromJson(const nlohmann::json& j) {
  SandboxOptions o;
  o.writable_dir = j.value("writable_dir", o.writable_dir);
  o.extra_writable = j.value("extra_writable", o.extra_writable);
  o.cpu_seconds = j.value("cpu_seconds", o.cpu_seconds);
  o.memory_mb = j.value("memory_mb", o.memory_mb);
  o.file_size_mb = j.value("file_size_mb", o.file_size_mb);
  o.seccomp = j.value("seccomp", o.seccomp);
  o.landlock = j.value("landlock", o.landlock);
  o.deny_writes_without_landlock =
      j.value("deny_writes_without_landlock", o.deny_writes_without_landlock);
  return o;
}

std::string SandboxLayers::Describe() const {
  std::string s;
  s += std::string("rlimits ") + (rlimits ? "on" : "off");
  s += std::string(", no_new_privs ") + (no_new_privs ? "on" : "off");
  s += ", landlock " + (landlock ? "on (ABI " + std::to_string(landlock_abi) + ")" : std::string("off"));
  s += std::string(", seccomp ") + (seccomp ? "on" : "off");
  if (seccomp_write_fallback) s += " (+ write denial, no landlock)";
  return s;
}

nlohmann::json SandboxLayers::ToJson() const {
  return {{"rlimits", rlimits},           {"no_new_privs", no_new_privs},
          {"landlock", landlock},         {"landlock_abi", landlock_abi},
          {"seccomp", seccomp},           {"seccomp_write_fallback", seccomp_write_fallback}};
}

int LandlockAbi() {
  long abi = syscall(__NR_landlock_create_ruleset, nullptr, 0, kLandlockCreateRulesetVersion);
  return abi > 0 ? static_cast<int>(abi) : 0;
}

std::string DescribeSandboxSupport() {
  struct utsname u {};
  uname(&u);
  int abi = LandlockAbi();
  std::string s = std::string("kernel ") + u.release + ", landlock " +
                  (abi > 0 ? "ABI " + std::to_string(abi) : std::string("unavailable")) +
                  ", seccomp " + (prctl(PR_GET_SECCOMP) >= 0 ? "available" : "unavailable") +
                  " (libseccomp " + std::to_string(seccomp_version()->major) + "." +
                  std::to_string(seccomp_version()->minor) + "." +
                  std::to_string(seccomp_version()->micro) + ")";
  return s;
}

PreparedSandbox::~PreparedSandbox() {
  if (ruleset_fd_ >= 0) close(ruleset_fd_);
}

PreparedSandbox::PreparedSandbox(PreparedSandbox&& o) noexcept
    : ruleset_fd_(o.ruleset_fd_), abi_(o.abi_), dir_(std::move(o.dir_)), cpu_(o.cpu_),
      mem_(o.mem_), fsize_(o.fsize_) {
  o.ruleset_fd_ = -1;
}

PreparedSandbox& PreparedSandbox::operator=(PreparedSandbox&& o) noexcept {
  if (this != &o) {
    if (ruleset_fd_ >= 0) close(ruleset_fd_);
    ruleset_fd_ = o.ruleset_fd_;
    abi_ = o.abi_;
    dir_ = std::move(o.dir_);
    cpu_ = o.cpu_;
    mem_ = o.mem_;
    fsize_ = o.fsize_;
    o.ruleset_fd_ = -1;
  }
  return *this;
}

Result<PreparedSandbox> PreparedSandbox::Prepare(const SandboxOptions& o) {
  PreparedSandbox p;
  p.dir_ = o.writable_dir;
  p.cpu_ = o.cpu_seconds > 0 ? static_cast<uint64_t>(std::ceil(o.cpu_seconds)) : 0;
  p.mem_ = Mb(o.memory_mb);
  p.fsize_ = Mb(o.file_size_mb);
  if (o.landlock) {
    p.abi_ = LandlockAbi();
    if (p.abi_ > 0) {
      auto fd = MakeRuleset(o, p.abi_);
      if (!fd) return MakeError(fd.error());
      p.ruleset_fd_ = *fd;
    }
  }
  return p;
}

int PreparedSandbox::ApplyInChild() const {
  if (!dir_.empty() && chdir(dir_.c_str()) != 0) return errno;
  if (int e = ApplyRlimits(cpu_, mem_, fsize_)) return e;
  if (prctl(PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0) != 0) return errno;
  if (ruleset_fd_ >= 0) {
    if (syscall(__NR_landlock_restrict_self, ruleset_fd_, 0) != 0) return errno;
  }
  return 0;
}

Status ApplySeccomp(const SandboxOptions& o, bool landlock_active, int report_fd) {
  for (int i = 0; i < kNumDenied; ++i) g_denied_nr[i] = seccomp_syscall_resolve_name(kDenied[i].name);
  g_report_fd = report_fd;
  struct sigaction sa {};
  sa.sa_sigaction = &OnSigsys;
  sa.sa_flags = SA_SIGINFO | SA_RESETHAND | SA_NODEFER;
  sigemptyset(&sa.sa_mask);
  if (sigaction(SIGSYS, &sa, nullptr) != 0) return MakeError("sandbox: sigaction(SIGSYS) failed");
  // SIGSYS must not be blocked, or the kernel kills without our message
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGSYS);
  pthread_sigmask(SIG_UNBLOCK, &set, nullptr);

  if (prctl(PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0) != 0) return MakeError("sandbox: no_new_privs failed");
  scmp_filter_ctx ctx = seccomp_init(SCMP_ACT_ALLOW);
  if (ctx == nullptr) return MakeError("sandbox: seccomp_init failed");
  const pid_t self = getpid();
  int rc = 0;
  for (const char* name : {"socket", "socketpair", "connect", "bind", "listen", "accept", "accept4",
                           "execve", "execveat", "fork", "vfork", "ptrace", "process_vm_readv",
                           "process_vm_writev", "pidfd_send_signal", "io_uring_setup",
                           "io_uring_enter", "io_uring_register", "mount", "umount2", "pivot_root",
                           "chroot", "unshare", "setns", "reboot", "kexec_load", "init_module",
                           "finit_module", "delete_module", "swapon", "swapoff", "setsid",
                           "setpgid"}) {
    rc |= Rule(ctx, name);
  }
  // threads yes, processes no
  rc |= Rule(ctx, "clone", 1, SCMP_A0(SCMP_CMP_MASKED_EQ, CLONE_THREAD, 0));
  // clone3 hides its flags in memory: ENOSYS makes glibc fall back to clone
  rc |= seccomp_rule_add(ctx, SCMP_ACT_ERRNO(ENOSYS), SCMP_SYS(clone3), 0);
  // signals only to itself (abort and raise use tgkill on the own pid)
  for (const char* name : {"kill", "tgkill", "tkill", "rt_sigqueueinfo", "rt_tgsigqueueinfo"})
    rc |= Rule(ctx, name, 1, SCMP_A0(SCMP_CMP_NE, static_cast<scmp_datum_t>(self)));
  bool fallback = !landlock_active && o.deny_writes_without_landlock;
  if (fallback) {
    for (uint64_t flag : {static_cast<uint64_t>(O_WRONLY), static_cast<uint64_t>(O_RDWR),
                          static_cast<uint64_t>(O_CREAT), static_cast<uint64_t>(O_TRUNC)}) {
      rc |= Rule(ctx, "open", 1, SCMP_A1(SCMP_CMP_MASKED_EQ, flag, flag));
      rc |= Rule(ctx, "openat", 1, SCMP_A2(SCMP_CMP_MASKED_EQ, flag, flag));
    }
    for (const char* name : {"creat", "truncate", "unlink", "unlinkat", "rename", "renameat",
                             "renameat2", "mkdir", "mkdirat", "rmdir", "symlink", "symlinkat",
                             "link", "linkat", "mknod", "mknodat"})
      rc |= Rule(ctx, name);
  }
  if (rc != 0) {
    seccomp_release(ctx);
    return MakeError("sandbox: seccomp_rule_add failed");
  }
  rc = seccomp_load(ctx);
  seccomp_release(ctx);
  if (rc != 0) return MakeError(std::string("sandbox: seccomp_load failed: ") + std::strerror(-rc));
  g_layers.no_new_privs = true;
  g_layers.seccomp = true;
  g_layers.seccomp_write_fallback = fallback;
  return Status::Ok();
}

Status EnterSandbox(const SandboxOptions& options, int report_fd) {
  auto prepared = PreparedSandbox::Prepare(options);
  if (!prepared) return MakeError(prepared.error());
  if (int e = prepared->ApplyInChild())
    return MakeError(std::string("sandbox: ") + std::strerror(e));
  g_layers.rlimits = true;
  g_layers.no_new_privs = true;
  g_layers.landlock = prepared->landlock();
  g_layers.landlock_abi = prepared->landlock_abi();
  if (!options.seccomp) return Status::Ok();
  return ApplySeccomp(options, prepared->landlock(), report_fd);
}

Status EnterSandboxFromEnvironment() {
  const char* text = std::getenv(kSandboxEnv);
  if (text == nullptr || *text == 0) return Status::Ok();
  nlohmann::json j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return MakeError("sandbox: bad $ARO_SANDBOX");
  SandboxOptions o = SandboxOptions::FromJson(j.value("options", nlohmann::json::object()));
  g_layers.rlimits = true;
  g_layers.no_new_privs = true;
  g_layers.landlock = j.value("landlock", false);
  g_layers.landlock_abi = j.value("landlock_abi", 0);
  if (!o.seccomp) return Status::Ok();
  int fd = -1;
  if (const char* f = std::getenv(kWorkerFdEnv)) fd = std::atoi(f);
  return ApplySeccomp(o, g_layers.landlock, fd);
}

const SandboxLayers& ActiveSandbox() { return g_layers; }

}  // namespace aro
