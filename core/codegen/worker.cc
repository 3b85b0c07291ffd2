#include "core/codegen/worker.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>

#include "core/common/paths.h"
#include "core/protocol/smoke_messages.h"

extern char** environ;

namespace aro {
namespace {

constexpr size_t kMaxLine = 2000;
constexpr int kChildMsgFd = 3;

void CloseFd(int* fd) {
  if (*fd >= 0) close(*fd);
  *fd = -1;
}

// the child reports a setup failure through this exit code
constexpr int kSetupFailedExit = 125;

void ChildFail(const char* what, int err) {
  const char* e = strerror(err);
  (void)!write(2, "aro worker: ", 12);
  (void)!write(2, what, strlen(what));
  (void)!write(2, ": ", 2);
  (void)!write(2, e, strlen(e));
  (void)!write(2, "\n", 1);
  _exit(kSetupFailedExit);
}

}  // namespace

double MonotonicSeconds() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return ts.tv_sec + ts.tv_nsec * 1e-9;
}

std::string SignalName(int sig) {
  switch (sig) {
    case SIGSEGV: return "SIGSEGV";
    case SIGFPE: return "SIGFPE";
    case SIGABRT: return "SIGABRT";
    case SIGKILL: return "SIGKILL";
    case SIGXCPU: return "SIGXCPU";
    case SIGSYS: return "SIGSYS";
    case SIGBUS: return "SIGBUS";
    case SIGILL: return "SIGILL";
    case SIGTRAP: return "SIGTRAP";
    case SIGTERM: return "SIGTERM";
    case SIGINT: return "SIGINT";
    case SIGPIPE: return "SIGPIPE";
    case SIGALRM: return "SIGALRM";
    case SIGXFSZ: return "SIGXFSZ";
    default: {
      const char* abbrev = sigabbrev_np(sig);
      return abbrev ? std::string("SIG") + abbrev : "signal " + std::to_string(sig);
    }
  }
}

std::string SignalMeaning(int sig) {
  switch (sig) {
    case SIGSEGV: return "invalid memory access (out-of-bounds index or bad pointer?)";
    case SIGFPE: return "arithmetic trap (integer division by zero?)";
    case SIGABRT: return "aborted (an uncaught exception, a failed check or out of memory)";
    case SIGKILL: return "killed (timeout, CPU hard limit or out of memory)";
    case SIGXCPU: return "CPU time limit exceeded (an endless loop?)";
    case SIGSYS: return "a system call blocked by the sandbox";
    case SIGBUS: return "bus error (bad memory access)";
    case SIGILL: return "illegal instruction";
    case SIGXFSZ: return "file size limit exceeded";
    default: return "terminated by a signal";
  }
}

std::string WorkerExit::Describe() const {
  std::string s;
  if (!scheduler.empty()) {
    s = scheduler;
  } else if (timed_out) {
    s = "timed out after " + std::to_string(static_cast<int>(seconds + 0.5)) +
        " s (wall clock) and was killed: an endless loop or far too slow code";
  } else if (killed) {
    s = "killed by the parent";
  } else if (signal != 0) {
    s = "crashed with " + signal_name + ": " + SignalMeaning(signal);
  } else if (exited) {
    s = "exited with code " + std::to_string(exit_code);
  } else {
    s = "still running";
  }
  if (!violation.empty()) s += "; " + violation;
  for (const auto& l : stderr_tail) {
    if (l.find("bad_alloc") != std::string::npos) {
      s += "; it ran out of memory (std::bad_alloc): allocate less";
      break;
    }
  }
  return s;
}

nlohmann::json WorkerExit::ToJson() const {
  nlohmann::json j = {{"exited", exited},       {"exit_code", exit_code}, {"signal", signal_name},
          {"timed_out", timed_out}, {"killed", killed},       {"seconds", seconds},
          {"violation", violation}, {"stderr_tail", stderr_tail}, {"description", Describe()}};
  if (!scheduler.empty()) j["scheduler"] = scheduler;
  return j;
}

WorkerExit WorkerExit::FromJson(const nlohmann::json& j) {
  WorkerExit e;
  if (!j.is_object()) return e;
  e.exited = j.value("exited", false);
  e.exit_code = j.value("exit_code", -1);
  e.signal_name = j.value("signal", "");
  for (int sig = 1; sig < 65 && !e.signal_name.empty(); ++sig)
    if (SignalName(sig) == e.signal_name) {
      e.signal = sig;
      break;
    }
  e.timed_out = j.value("timed_out", false);
  e.killed = j.value("killed", false);
  e.seconds = j.value("seconds", 0.0);
  e.violation = j.value("violation", "");
  e.scheduler = j.value("scheduler", "");
  e.stderr_tail = j.value("stderr_tail", std::vector<std::string>{});
  return e;
}

ChildChannel ChildChannel::FromEnvironment() {
  const char* fd = std::getenv(kWorkerFdEnv);
  return ChildChannel(fd ? std::atoi(fd) : 1, 0);
}

bool ChildChannel::Send(const nlohmann::json& message) {
  std::string line = message.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
  const char* p = line.data();
  size_t n = line.size();
  while (n > 0) {
    ssize_t w = write(out_fd_, p, n);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) return false;
    p += w;
    n -= static_cast<size_t>(w);
  }
  return true;
}

bool ChildChannel::ReadLine(std::string* line) {
  for (;;) {
    size_t nl = pending_.find('\n');
    if (nl != std::string::npos) {
      *line = pending_.substr(0, nl);
      pending_.erase(0, nl + 1);
      return true;
    }
    char buf[4096];
    ssize_t r = read(in_fd_, buf, sizeof(buf));
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) {
      if (pending_.empty()) return false;
      *line = pending_;
      pending_.clear();
      return true;
    }
    pending_.append(buf, static_cast<size_t>(r));
  }
}

namespace {

using EnvList = std::vector<std::pair<std::string, std::string>>;

// Pointers into `strings`, null-terminated, as execve takes them.
std::vector<char*> CStringArray(std::vector<std::string>& strings) {
  std::vector<char*> out;
  for (auto& a : strings) out.push_back(a.data());
  out.push_back(nullptr);
  return out;
}

// What the child gets on top of the parent's environment.
EnvList ChildEnvAdditions(const WorkerSpec& s, const PreparedSandbox& sandbox) {
  EnvList env_add = s.env;
  env_add.emplace_back(kWorkerFdEnv, std::to_string(kChildMsgFd));
  if (s.sandbox) {
    nlohmann::json j = {{"options", s.sandbox_options.ToJson()},
                        {"landlock", sandbox.landlock()},
                        {"landlock_abi", sandbox.landlock_abi()}};
    env_add.emplace_back(kSandboxEnv, j.dump());
  }
  return env_add;
}

// The parent's environment less what `env_add` replaces, then `env_add`; an
// inherited sandbox setting never passes on.
std::vector<std::string> ChildEnvironment(const EnvList& env_add) {
  std::vector<std::string> env_s;
  for (char** e = environ; e && *e; ++e) {
    std::string kv = *e;
    std::string key = kv.substr(0, kv.find('='));
    bool replaced = key == kSandboxEnv;
    for (const auto& [k, v] : env_add) replaced = replaced || k == key;
    if (!replaced) env_s.push_back(kv);
  }
  for (const auto& [k, v] : env_add) env_s.push_back(k + "=" + v);
  return env_s;
}

// The three pipes of a worker, both ends, all O_CLOEXEC; -1 where not open.
struct WorkerPipes {
  int in[2] = {-1, -1};   // parent writes, the child's fd 0
  int msg[2] = {-1, -1};  // the child's fd 3, JSON lines
  int err[2] = {-1, -1};  // the child's fd 1 and fd 2

  void CloseAll() {
    for (int* fd : {&in[0], &in[1], &msg[0], &msg[1], &err[0], &err[1]}) CloseFd(fd);
  }
};

Status OpenPipes(WorkerPipes* p) {
  if (pipe2(p->in, O_CLOEXEC) != 0 || pipe2(p->msg, O_CLOEXEC) != 0 ||
      pipe2(p->err, O_CLOEXEC) != 0) {
    p->CloseAll();
    return MakeError("worker: pipe failed");
  }
  return Status::Ok();
}

// Everything the child reads, all built before fork: between fork and exec
// it may only make async-signal-safe calls (no allocation, no locks).
struct ChildLaunch {
  const WorkerSpec& spec;
  const PreparedSandbox& sandbox;
  const WorkerPipes& pipes;
  const std::string& program;
  const std::vector<char*>& argv;
  const std::vector<char*>& envp;
  const EnvList& env_add;
  const std::string& cwd;
  bool exec_mode;
  pid_t parent;
};

// child: a fresh process of its own, tied to the parent's life
void ResetChildProcess(pid_t parent) {
  // own process group, so Kill reaches compilers' children too
  setpgid(0, 0);
  // a worker never outlives its parent (kill -9 of a batch run): resume
  // must not find an orphan still writing the candidate's files
  prctl(PR_SET_PDEATHSIG, SIGKILL);
  if (getppid() != parent) _exit(kSetupFailedExit);
  // default signal dispositions and an empty mask, as a fresh process
  sigset_t none;
  sigemptyset(&none);
  sigprocmask(SIG_SETMASK, &none, nullptr);
  for (int sig : {SIGPIPE, SIGINT, SIGTERM, SIGCHLD}) signal(sig, SIG_DFL);
}

// child: the pipes onto fds 0-3
void WireChildFds(const WorkerPipes& p) {
  // lift the sources above the targets first: a pipe end may sit on 0-3
  int in_src = fcntl(p.in[0], F_DUPFD, 16);
  int err_src = fcntl(p.err[1], F_DUPFD, 16);
  int msg_src = fcntl(p.msg[1], F_DUPFD, 16);
  if (in_src < 0 || err_src < 0 || msg_src < 0) ChildFail("fcntl", errno);
  if (dup2(in_src, 0) < 0 || dup2(err_src, 1) < 0 || dup2(err_src, 2) < 0 ||
      dup2(msg_src, kChildMsgFd) < 0)
    ChildFail("dup2", errno);
}

// child, fork mode: the rest of the sandbox, then the entry point
[[noreturn]] void RunEntryInChild(const ChildLaunch& c) {
  for (const auto& [k, v] : c.env_add) setenv(k.c_str(), v.c_str(), 1);
  if (c.spec.sandbox) {
    Status st = EnterSandboxFromEnvironment();
    if (!st.ok()) {
      (void)!write(2, st.error().data(), st.error().size());
      (void)!write(2, "\n", 1);
      _exit(kSetupFailedExit);
    }
  }
  ChildChannel channel(kChildMsgFd, 0);
  int code = 0;
  // an exception must end the child as it would a fresh process, never
  // unwind into the parent's copy of the stack
  try {
    code = c.spec.entry(channel);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "terminate called after throwing an exception: %s\n", e.what());
    std::abort();
  } catch (...) {
    std::fprintf(stderr, "terminate called after throwing an unknown exception\n");
    std::abort();
  }
  fflush(stdout);
  fflush(stderr);
  _exit(code);
}

// child, right after fork: never returns
[[noreturn]] void RunChild(const ChildLaunch& c) {
  ResetChildProcess(c.parent);
  WireChildFds(c.pipes);
  if (!c.cwd.empty() && chdir(c.cwd.c_str()) != 0) ChildFail("chdir", errno);
  if (c.spec.sandbox) {
    if (int e = c.sandbox.ApplyInChild()) ChildFail("sandbox", e);
  }
  // nothing of the parent's leaks into the child beyond fds 0-3
  if (syscall(SYS_close_range, kChildMsgFd + 1, ~0u, 0) != 0) {
    for (int fd = kChildMsgFd + 1; fd < 4096; ++fd) close(fd);
  }
  if (c.exec_mode) {
    execve(c.program.c_str(), c.argv.data(), c.envp.data());
    ChildFail("execve", errno);
  }
  RunEntryInChild(c);
}

}  // namespace

Result<std::unique_ptr<Worker>> Worker::Start(WorkerSpec spec, MessageCallback on_message) {
  std::unique_ptr<Worker> w(new Worker());
  w->spec_ = std::move(spec);
  w->on_message_ = std::move(on_message);
  const WorkerSpec& s = w->spec_;
  const bool exec_mode = !s.entry;

  // everything the child needs is built before fork: it may only make raw calls
  PreparedSandbox sandbox;
  if (s.sandbox) {
    auto prepared = PreparedSandbox::Prepare(s.sandbox_options);
    if (!prepared) return MakeError(prepared.error());
    sandbox = std::move(*prepared);
  }
  std::string program = s.program.empty() ? SelfExecutable() : s.program;
  std::vector<std::string> argv_s;
  argv_s.push_back(program);
  for (const auto& a : s.args) argv_s.push_back(a);
  const std::vector<char*> argv = CStringArray(argv_s);
  const EnvList env_add = ChildEnvAdditions(s, sandbox);
  std::vector<std::string> env_s = ChildEnvironment(env_add);
  const std::vector<char*> envp = CStringArray(env_s);
  std::string cwd = s.sandbox && !s.sandbox_options.writable_dir.empty() ? std::string() : s.cwd;

  WorkerPipes pipes;
  if (Status opened = OpenPipes(&pipes); !opened.ok()) return MakeError(opened.error());
  w->start_ = MonotonicSeconds();
  const ChildLaunch launch{
      s, sandbox, pipes, program, argv, envp, env_add, cwd, exec_mode, getpid(),
  };
  pid_t pid = fork();
  if (pid < 0) {
    pipes.CloseAll();
    return MakeError(std::string("worker: fork failed: ") + std::strerror(errno));
  }
  if (pid == 0) RunChild(launch);

  // parent
  setpgid(pid, pid);  // also here, against the race with the child's own call
  w->pid_ = pid;
  close(pipes.in[0]);
  close(pipes.msg[1]);
  close(pipes.err[1]);
  w->in_fd_ = pipes.in[1];
  w->msg_fd_ = pipes.msg[0];
  w->err_fd_ = pipes.err[0];
  fcntl(w->msg_fd_, F_SETFL, O_NONBLOCK);
  fcntl(w->err_fd_, F_SETFL, O_NONBLOCK);
  w->deadline_ = s.timeout_s > 0 ? w->start_ + s.timeout_s : 0;
  return w;
}

Worker::~Worker() {
  if (!finished_) {
    Kill();
    Reap(/*block=*/true);
  }
  CloseFd(&in_fd_);
  CloseFd(&msg_fd_);
  CloseFd(&err_fd_);
}

void Worker::HandleLine(const std::string& line, bool messages) {
  if (messages) {
    nlohmann::json j = nlohmann::json::parse(line, nullptr, /*allow_exceptions=*/false);
    if (j.is_discarded() || !j.is_object()) j = {{"type", "text"}, {"text", line}};
    if (auto violation = ParseViolation(j)) exit_.violation = violation->message;
    messages_.push_back(j);
    if (on_message_) on_message_(j);
    return;
  }
  if (line.rfind("aro sandbox violation: ", 0) == 0 && exit_.violation.empty())
    exit_.violation = line.substr(23);
  tail_.push_back(line.size() > kMaxLine ? line.substr(0, kMaxLine) + "..." : line);
  while (static_cast<int>(tail_.size()) > std::max(1, spec_.stderr_lines)) tail_.pop_front();
  if (spec_.on_stderr) spec_.on_stderr(line);
}

void Worker::ReadFrom(int* fd, std::string* buffer, bool messages) {
  char buf[8192];
  for (;;) {
    ssize_t r = read(*fd, buf, sizeof(buf));
    if (r < 0 && errno == EINTR) continue;
    if (r < 0) return;  // EAGAIN
    if (r == 0) {
      if (!buffer->empty()) HandleLine(*buffer, messages);
      buffer->clear();
      CloseFd(fd);
      return;
    }
    buffer->append(buf, static_cast<size_t>(r));
    size_t start = 0;
    for (size_t nl; (nl = buffer->find('\n', start)) != std::string::npos; start = nl + 1)
      HandleLine(buffer->substr(start, nl - start), messages);
    buffer->erase(0, start);
    // a runaway line without newline must not grow forever
    if (!messages && buffer->size() > 16 * kMaxLine) {
      HandleLine(*buffer, messages);
      buffer->clear();
    }
  }
}

void Worker::Reap(bool block) {
  if (finished_ || pid_ < 0) return;
  int status = 0;
  pid_t r;
  do {
    r = waitpid(pid_, &status, block ? 0 : WNOHANG);
  } while (r < 0 && errno == EINTR);
  if (r == 0) return;
  finished_ = true;
  exit_.seconds = MonotonicSeconds() - start_;
  if (r > 0 && WIFEXITED(status)) {
    exit_.exited = true;
    exit_.exit_code = WEXITSTATUS(status);
  } else if (r > 0 && WIFSIGNALED(status)) {
    exit_.signal = WTERMSIG(status);
    exit_.signal_name = SignalName(exit_.signal);
  }
  exit_.timed_out = timed_out_;
  exit_.killed = killed_;
  // drain what is left in the pipes (the child is gone, so this ends)
  for (int i = 0; i < 100 && (msg_fd_ >= 0 || err_fd_ >= 0); ++i) {
    struct pollfd fds[2];
    int n = 0;
    if (msg_fd_ >= 0) fds[n++] = {msg_fd_, POLLIN, 0};
    if (err_fd_ >= 0) fds[n++] = {err_fd_, POLLIN, 0};
    // a grandchild may hold the pipe open: give up after a short wait
    if (poll(fds, n, 20) <= 0) break;
    if (msg_fd_ >= 0) ReadFrom(&msg_fd_, &msg_buf_, true);
    if (err_fd_ >= 0) ReadFrom(&err_fd_, &err_buf_, false);
  }
  if (!msg_buf_.empty()) HandleLine(msg_buf_, true), msg_buf_.clear();
  if (!err_buf_.empty()) HandleLine(err_buf_, false), err_buf_.clear();
  exit_.stderr_tail.assign(tail_.begin(), tail_.end());
  CloseFd(&in_fd_);
}

bool Worker::Poll(int timeout_ms) {
  if (finished_) return false;
  double now = MonotonicSeconds();
  if (deadline_ > 0 && now >= deadline_) {
    timed_out_ = true;
    kill(-pid_, SIGKILL);
    kill(pid_, SIGKILL);
    Reap(/*block=*/true);
    return false;
  }
  if (deadline_ > 0) {
    int left = static_cast<int>((deadline_ - now) * 1000) + 1;
    if (timeout_ms < 0 || timeout_ms > left) timeout_ms = left;
  }
  struct pollfd fds[2];
  int n = 0;
  if (msg_fd_ >= 0) fds[n++] = {msg_fd_, POLLIN, 0};
  if (err_fd_ >= 0) fds[n++] = {err_fd_, POLLIN, 0};
  if (n > 0) {
    int r = poll(fds, n, timeout_ms);
    if (r > 0) {
      if (msg_fd_ >= 0) ReadFrom(&msg_fd_, &msg_buf_, true);
      if (err_fd_ >= 0) ReadFrom(&err_fd_, &err_buf_, false);
    }
  } else {
    // both pipes closed: wait for the exit in small steps
    struct timespec ts {0, 1000000L * std::min(timeout_ms < 0 ? 5 : timeout_ms, 5)};
    nanosleep(&ts, nullptr);
  }
  Reap(/*block=*/false);
  return !finished_;
}

const WorkerExit& Worker::Wait() {
  while (Poll(-1)) {
  }
  return exit_;
}

void Worker::Terminate() {
  if (finished_ || pid_ < 0) return;
  kill(pid_, SIGTERM);
}

void Worker::Kill() {
  if (finished_ || pid_ < 0) return;
  killed_ = true;
  kill(-pid_, SIGKILL);
  kill(pid_, SIGKILL);
}

Status Worker::SendLine(const std::string& line) {
  if (in_fd_ < 0 || finished_) return MakeError("worker: the child is not running");
  std::string data = line + "\n";
  // a dead reader must give EPIPE here, not a SIGPIPE that kills the parent
  sigset_t pipe_set, old;
  sigemptyset(&pipe_set);
  sigaddset(&pipe_set, SIGPIPE);
  pthread_sigmask(SIG_BLOCK, &pipe_set, &old);
  size_t off = 0;
  bool ok = true;
  while (off < data.size()) {
    ssize_t w = write(in_fd_, data.data() + off, data.size() - off);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) {
      ok = false;
      break;
    }
    off += static_cast<size_t>(w);
  }
  if (!ok && errno == EPIPE) {
    struct timespec zero {0, 0};
    sigtimedwait(&pipe_set, nullptr, &zero);
  }
  pthread_sigmask(SIG_SETMASK, &old, nullptr);
  if (!ok) return MakeError("worker: the child closed its input");
  return Status::Ok();
}


}  // namespace aro
