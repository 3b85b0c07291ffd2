#include "core/common/fs.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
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
  std::string tmp = path + ".tmp." + std::to_string(getpid());
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return MakeError("cannot write " + tmp + ": " + std::strerror(errno));
    write(out);
    out.flush();
    if (!out) {
      std::string err = std::strerror(errno);
      ::unlink(tmp.c_str());
      return MakeError("cannot write " + tmp + ": " + err);
    }
  }
  // fsync through a second descriptor: std::ofstream does not expose its own
  int fd = ::open(tmp.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd >= 0) {
    ::fsync(fd);
    ::close(fd);
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    std::string err = std::strerror(errno);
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
  std::string buf = line + "\n";
  ssize_t n = ::write(fd, buf.data(), buf.size());
  ::close(fd);
  if (n != static_cast<ssize_t>(buf.size())) return MakeError("short write to " + path);
  return Status::Ok();
}

Status MakeDirs(const std::string& path) {
  std::error_code ec;
  std::filesystem::create_directories(path, ec);
  if (ec) return MakeError("cannot create " + path + ": " + ec.message());
  return Status::Ok();
}

bool FileExists(const std::string& path) {
  std::error_code ec;
  return std::filesystem::exists(path, ec);
}

}  // namespace aro
