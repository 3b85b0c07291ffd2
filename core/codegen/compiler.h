// Compiling one candidate's source into a shared library with the system
// compiler ($CXX, default c++), fixed flags, against assets/api only. The
// result is cached by content hash (source, flags, compiler version, API
// header) so that an unchanged candidate never reaches the compiler twice.
//
// Threading: any thread; concurrent compiles of the same key are safe (the
// cache is written by atomic rename).
#ifndef ARO_CORE_CODEGEN_COMPILER_H_
#define ARO_CORE_CODEGEN_COMPILER_H_

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace aro {

struct CompileOptions {
  std::string cxx;        // empty: $CXX, else "c++"
  std::string api_dir;    // empty: AssetPath("api")
  std::string cache_dir;  // empty: $ARO_CODEGEN_CACHE, else ~/.cache/aro/codegen; "none": off
  int max_errors = 5;     // diagnostics kept in the condensed text
  double timeout_s = 60;  // the compiler is killed after this long
};

struct Diagnostic {
  std::string file;
  int line = 0, column = 0;
  std::string severity;     // "error", "warning", "fatal error"
  std::string message;
  std::string source_line;  // the offending line of the candidate's source
};

struct CompileResult {
  bool ok = false;
  std::string library_path;  // the .so in the candidate folder
  std::string source_path;
  std::vector<Diagnostic> diagnostics;  // errors first, then warnings
  int error_count = 0, warning_count = 0;
  std::string condensed;  // for a prompt: at most max_errors errors
  std::string raw_output; // the compiler's full output
  bool cache_hit = false;
  double seconds = 0;     // compile (or cache copy) wall time
  std::string key;        // content hash
  nlohmann::json ToJson() const;
};

// The fixed compiler flags (without -I and -o).
const std::vector<std::string>& CompileFlags();

// Writes `source` to out_dir/<name>.cpp and builds out_dir/<name>.so.
CompileResult CompileCandidate(const std::string& source, const std::string& out_dir,
                               const std::string& name, const CompileOptions& options = {});

// Parses gcc/clang output ("file:line:col: error: message") into
// diagnostics, attaching source lines from `source`.
std::vector<Diagnostic> ParseDiagnostics(const std::string& output, const std::string& source);

// The prompt text: "reward.cpp:5:12: error: ...\n    5 | offending line\n".
std::string CondenseDiagnostics(const std::vector<Diagnostic>& diagnostics, int max_errors);

// The default cache folder.
std::string DefaultCodegenCacheDir();

}  // namespace aro

#endif  // ARO_CORE_CODEGEN_COMPILER_H_
