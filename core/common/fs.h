// File helpers. Every write that a run directory depends on is atomic: the
// content goes to a temporary file in the same folder, is flushed, and is
// renamed over the target, so a kill -9 leaves either the old or the new file.
#ifndef ARO_CORE_COMMON_FS_H_
#define ARO_CORE_COMMON_FS_H_

#include <functional>
#include <ostream>
#include <string>

#include <nlohmann/json.hpp>

#include "core/common/result.h"

namespace aro {

Result<std::string> ReadFile(const std::string& path);
Status WriteFileAtomic(const std::string& path, const std::string& content);
// The same for content too large to build in memory first (a checkpoint with
// its replay buffer): `write` streams it into the temporary file.
Status WriteStreamAtomic(const std::string& path, const std::function<void(std::ostream&)>& write);
Status WriteJsonAtomic(const std::string& path, const nlohmann::json& value);
Result<nlohmann::json> ReadJson(const std::string& path);
// Appends one line (a '\n' is added) in one O_APPEND write, so lines of
// concurrent writers never interleave. Not fsynced: a kill -9 loses nothing
// written, a power cut may lose the last lines.
Status AppendLine(const std::string& path, const std::string& line);
Status MakeDirs(const std::string& path);
// A new, empty folder under the system's temporary folder, named
// PREFIX_XXXXXX (mkdtemp); "" when it cannot be made.
std::string MakeUniqueTempDir(const std::string& prefix);
// Deletes, under `dir`, the temporary files that writes of processes no
// longer alive left behind (NAME.tmp.PID[.N]); a checkpoint's can be
// gigabytes. Files of live processes are kept. Returns how many went.
int RemoveStaleTemporaries(const std::string& dir);
bool FileExists(const std::string& path);

}  // namespace aro

#endif  // ARO_CORE_COMMON_FS_H_
