#include "core/run/run_lock.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "core/run/run_store.h"

namespace aro {
namespace {

std::string LockPath(const std::string& run_dir) { return run_dir + "/lock"; }

std::string HostName() {
  char host[256] = {};
  if (gethostname(host, sizeof(host) - 1) != 0) return "?";
  return host;
}

std::string ReadAll(int fd) {
  std::string text;
  char buf[1024];
  for (off_t at = 0;;) {
    ssize_t n = pread(fd, buf, sizeof(buf), at);
    if (n <= 0) break;
    text.append(buf, static_cast<size_t>(n));
    at += n;
  }
  return text;
}

// The record of the process holding the lock. One that has just taken the
// lock writes its record right after (Acquire), and a released lock leaves
// the file empty (Release): a reader that finds no record retries briefly
// rather than report pid 0.
RunLockHolder ReadHolder(int fd) {
  RunLockHolder h;
  nlohmann::json j;
  for (int attempt = 0; attempt < 20; ++attempt) {
    j = nlohmann::json::parse(ReadAll(fd), nullptr, /*allow_exceptions=*/false);
    if (j.is_object()) break;
    ::usleep(5000);
  }
  if (!j.is_object()) return h;
  h.pid = j.value("pid", 0);
  h.host = j.value("host", "");
  h.command = j.value("command", "");
  h.since = j.value("since", "");
  return h;
}

}  // namespace

std::string RunLockHolder::Describe() const {
  std::string out = fmt::format("pid {} on {}", pid, host.empty() ? "?" : host);
  if (!command.empty() || !since.empty())
    out += fmt::format(" ({}{}{})", command, command.empty() || since.empty() ? "" : ", ",
                       since.empty() ? "" : "since " + since);
  return out;
}

std::string ThisProcessName() { return fmt::format("pid {} on {}", getpid(), HostName()); }

std::string ThisCommandLine() {
  std::ifstream in("/proc/self/cmdline", std::ios::binary);
  std::string raw((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::string out;
  for (char ch : raw) out += ch == '\0' ? ' ' : ch;
  while (!out.empty() && out.back() == ' ') out.pop_back();
  return out.size() > 200 ? out.substr(0, 197) + "..." : out;
}

Result<RunLock> RunLock::Acquire(const std::string& run_dir, const std::string& command) {
  int fd = ::open(LockPath(run_dir).c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0)
    return MakeError(fmt::format("cannot open {}: {}", LockPath(run_dir), std::strerror(errno)));
  // a reader's probe (Holder) holds a shared lock for microseconds: retry
  // briefly before calling the run busy
  int locked = -1, err = 0;
  for (int attempt = 0; attempt < 50; ++attempt) {
    locked = ::flock(fd, LOCK_EX | LOCK_NB);
    err = errno;
    if (locked == 0 || err != EWOULDBLOCK) break;
    ::usleep(10000);
  }
  if (locked != 0) {
    RunLockHolder holder = ReadHolder(fd);
    ::close(fd);
    if (err == EWOULDBLOCK)
      return MakeError(fmt::format("{} is being driven by another process: {}. Wait for it to "
                                   "end, or stop it first (Ctrl-C, or kill {}); the GUI can "
                                   "follow it meanwhile (`aro gui {}`)",
                                   run_dir, holder.Describe(), holder.pid, run_dir),
                       ErrorCode::kBusy);
    return MakeError(fmt::format("cannot lock {}: {}", LockPath(run_dir), std::strerror(err)));
  }
  nlohmann::json j{{"pid", static_cast<int>(getpid())},
                   {"host", HostName()},
                   {"command", command},
                   {"since", NowIso()}};
  const std::string text = j.dump() + "\n";
  // the holder's record is written in place: the lock belongs to this
  // open file, so the file must not be replaced by a rename
  if (::ftruncate(fd, 0) != 0 || ::pwrite(fd, text.data(), text.size(), 0) < 0) {
    ::close(fd);
    return MakeError(fmt::format("cannot write {}: {}", LockPath(run_dir), std::strerror(errno)));
  }
  return RunLock(fd);
}

std::optional<RunLockHolder> RunLock::Holder(const std::string& run_dir) {
  int fd = ::open(LockPath(run_dir).c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return std::nullopt;  // never locked
  std::optional<RunLockHolder> holder;
  if (::flock(fd, LOCK_SH | LOCK_NB) != 0 && errno == EWOULDBLOCK) holder = ReadHolder(fd);
  ::close(fd);  // also releases the shared lock, if it was taken
  return holder;
}

namespace {

// A clean release empties the record before the lock goes, so the next
// holder's readers never take this process's record for theirs (ReadHolder
// waits for a record while the file is empty).
void Release(int fd) {
  if (fd < 0) return;
  (void)::ftruncate(fd, 0);
  ::close(fd);
}

}  // namespace

RunLock& RunLock::operator=(RunLock&& other) noexcept {
  if (this != &other) {
    Release(fd_);
    fd_ = other.fd_;
    other.fd_ = -1;
  }
  return *this;
}

RunLock::~RunLock() { Release(fd_); }

}  // namespace aro
