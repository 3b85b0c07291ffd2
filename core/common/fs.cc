#include "core/common/fs.h"

#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <ext/stdio_filebuf.h>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

namespace aro {

Result<std::string> ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return MakeError("cannot read " + path + ": " + std::strerror(errno));
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

Status WriteStreamAtomic(const std::string& path, const std::function<void(std::ostream&)>& write) {
  std::filesystem::path target(path);
  if (target.has_parent_path()) {
    std::error_code ec;
    std::filesystem::create_directories(target.parent_path(), ec);
  }
  // unique per process and call, so two threads writing one path never share
  // a temporary file
  static std::atomic<uint64_t> counter{0};
  std::string tmp = path + ".tmp." + std::to_string(getpid()) + "." + std::to_string(counter++);
  // O_CLOEXEC: a compiler or worker forked meanwhile must not inherit it
  int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return MakeError("cannot write " + tmp + ": " + std::strerror(errno));
  bool written = false;
  std::string err;
  {
    // the buffer owns fd and closes it; fsync below goes through the same fd
    __gnu_cxx::stdio_filebuf<char> buf(fd, std::ios::out | std::ios::binary, 1 << 16);
    std::ostream out(&buf);
    errno = 0;
    try {
      write(out);
      out.flush();
      written = static_cast<bool>(out);
      if (!written) err = errno != 0 ? std::strerror(errno) : "the stream failed";
    } catch (const std::exception& e) {
      // a serializer that throws must not leave its half file behind
      err = e.what();
    }
    if (written && ::fsync(fd) != 0) {
      written = false;
      err = std::string("fsync: ") + std::strerror(errno);
    }
  }
  if (!written) {
    ::unlink(tmp.c_str());
    return MakeError("cannot write " + path + ": " + err);
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    err = std::strerror(errno);  // before unlink can change errno
    ::unlink(tmp.c_str());
    return MakeError("cannot rename " + tmp + " to " + path + ": " + err);
  }
  return Status::Ok();
}

Status WriteFileAtomic(const std::string& path, const std::string& content) {
  return WriteStreamAtomic(path,
                           [&](std::ostream& out) { out.write(content.data(), content.size()); });
}

Status WriteJsonAtomic(const std::string& path, const nlohmann::json& value) {
  return WriteFileAtomic(path, value.dump(2) + "\n");
}

Result<nlohmann::json> ReadJson(const std::string& path) {
  auto text = ReadFile(path);
  if (!text) return MakeError(text.error());
  auto parsed = nlohmann::json::parse(*text, nullptr, /*allow_exceptions=*/false);
  if (parsed.is_discarded()) return MakeError("malformed JSON in " + path);
  return parsed;
}

Status AppendLine(const std::string& path, const std::string& line) {
  int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd < 0) return MakeError("cannot append to " + path + ": " + std::strerror(errno));
  const std::string buf = line + "\n";
  size_t written = 0;
  int error = 0;
  while (written < buf.size()) {
    ssize_t n = ::write(fd, buf.data() + written, buf.size() - written);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      error = n < 0 ? errno : EIO;
      break;
    }
    written += static_cast<size_t>(n);
  }
  // a torn line (full disk, file-size limit) is cut off again, so the next
  // append after the cause is fixed starts a line of its own
  if (error != 0 && written > 0) {
    const off_t end = ::lseek(fd, 0, SEEK_CUR);
    if (end >= static_cast<off_t>(written)) (void)!::ftruncate(fd, end - static_cast<off_t>(written));
  }
  ::close(fd);
  if (error != 0) return MakeError("cannot append to " + path + ": " + std::strerror(error));
  return Status::Ok();
}

Status MakeDirs(const std::string& path) {
  std::error_code ec;
  std::filesystem::create_directories(path, ec);
  if (ec) return MakeError("cannot create " + path + ": " + ec.message());
  return Status::Ok();
}

int RemoveStaleTemporaries(const std::string& dir) {
  static const std::regex kTemporary(R"(.+\.tmp\.(\d+)(\.\d+)?)");
  int removed = 0;
  std::error_code ec;
  for (auto it = std::filesystem::recursive_directory_iterator(
           dir, std::filesystem::directory_options::skip_permission_denied, ec);
       !ec && it != std::filesystem::recursive_directory_iterator(); it.increment(ec)) {
    if (!it->is_regular_file(ec)) continue;
    std::smatch m;
    const std::string name = it->path().filename().string();
    if (!std::regex_match(name, m, kTemporary)) continue;
    const long pid = std::strtol(m[1].str().c_str(), nullptr, 10);
    // kill(pid, 0) fails with ESRCH only when no such process exists
    if (pid <= 0 || ::kill(static_cast<pid_t>(pid), 0) == 0 || errno != ESRCH) continue;
    std::error_code rm;
    if (std::filesystem::remove(it->path(), rm)) ++removed;
  }
  return removed;
}

bool FileExists(const std::string& path) {
  std::error_code ec;
  return std::filesystem::exists(path, ec);
}

std::string MakeUniqueTempDir(const std::string& prefix) {
  std::string pattern = (std::filesystem::temp_directory_path() / (prefix + "_XXXXXX")).string();
  char* made = mkdtemp(pattern.data());
  return made ? std::string(made) : std::string();
}

}  // namespace aro
