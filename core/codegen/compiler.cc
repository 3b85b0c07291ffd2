#include "core/codegen/compiler.h"

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <mutex>
#include <regex>

#include <unistd.h>

#include "core/codegen/worker.h"
#include "core/common/fs.h"
#include "core/common/paths.h"
#include "core/common/text.h"

namespace aro {
namespace {

namespace fs = std::filesystem;

std::string Hex(uint64_t v) {
  char buf[17];
  std::snprintf(buf, sizeof(buf), "%016llx", static_cast<unsigned long long>(v));
  return buf;
}

// two FNV-1a 64 lanes: stable across runs and builds, unlike std::hash
std::string ContentHash(const std::vector<std::string>& parts) {
  uint64_t a = 1469598103934665603ull, b = 0x9e3779b97f4a7c15ull;
  for (const auto& p : parts) {
    for (unsigned char c : p) {
      a = (a ^ c) * 1099511628211ull;
      b = (b ^ c) * 0x100000001b3ull + 0x1f;
    }
    a = (a ^ 0xff) * 1099511628211ull;  // part separator
    b = (b ^ 0xfe) * 0x100000001b3ull;
  }
  return Hex(a) + Hex(b);
}

struct RunOutput {
  bool started = false;
  WorkerExit exit;
  std::string output;
  std::string error;
};

RunOutput RunTool(const std::string& program, const std::vector<std::string>& args, double timeout_s,
                  const std::string& cwd) {
  RunOutput out;
  WorkerSpec spec;
  spec.program = program;
  spec.args = args;
  spec.cwd = cwd;
  spec.timeout_s = timeout_s;
  spec.stderr_lines = 400;
  // plain ASCII quotes in diagnostics: in a UTF-8 locale GCC writes U+2018/
  // U+2019, which the workbench's font shows as '?' and the LLM pays for
  spec.env = {{"LC_ALL", "C"}};
  auto worker = Worker::Start(std::move(spec));
  if (!worker) {
    out.error = worker.error();
    return out;
  }
  out.started = true;
  out.exit = (*worker)->Wait();
  for (const auto& l : out.exit.stderr_tail) out.output += l + "\n";
  return out;
}

std::string ResolveCxx(const CompileOptions& o) {
  if (!o.cxx.empty()) return o.cxx;
  if (const char* env = std::getenv("CXX"); env && *env) return env;
  return "c++";
}

// execve needs a path: search $PATH like a shell would
std::string FindProgram(const std::string& name) {
  if (name.find('/') != std::string::npos) return name;
  const char* path = std::getenv("PATH");
  std::string p = path ? path : "/usr/bin:/bin";
  size_t start = 0;
  while (start <= p.size()) {
    size_t end = p.find(':', start);
    std::string dir = p.substr(start, end == std::string::npos ? std::string::npos : end - start);
    if (!dir.empty()) {
      std::string full = dir + "/" + name;
      if (access(full.c_str(), X_OK) == 0) return full;
    }
    if (end == std::string::npos) break;
    start = end + 1;
  }
  return name;
}

// `cxx --version`, once per compiler per process
std::string CompilerVersion(const std::string& cxx) {
  static std::mutex mu;
  static std::map<std::string, std::string> cache;
  std::lock_guard<std::mutex> lock(mu);
  auto it = cache.find(cxx);
  if (it != cache.end()) return it->second;
  RunOutput r = RunTool(cxx, {"--version"}, 10, "");
  std::string v = r.started && r.exit.ok() ? r.output : std::string();
  cache[cxx] = v;
  return v;
}


}  // namespace

const std::vector<std::string>& CompileFlags() {
  static const std::vector<std::string> kFlags = {
      "-std=c++17", "-O2",  "-fPIC", "-shared", "-pipe", "-Wall", "-Werror=return-type",
      "-fno-exceptions", "-fdiagnostics-color=never"};
  return kFlags;
}

std::string DefaultCodegenCacheDir() {
  if (const char* env = std::getenv("ARO_CODEGEN_CACHE"); env && *env) return env;
  if (const char* xdg = std::getenv("XDG_CACHE_HOME"); xdg && *xdg)
    return std::string(xdg) + "/aro/codegen";
  if (const char* home = std::getenv("HOME"); home && *home)
    return std::string(home) + "/.cache/aro/codegen";
  return (fs::temp_directory_path() / "aro-codegen-cache").string();
}

nlohmann::json CompileResult::ToJson() const {
  nlohmann::json diags = nlohmann::json::array();
  for (const auto& d : diagnostics)
    diags.push_back({{"file", d.file},
                     {"line", d.line},
                     {"column", d.column},
                     {"severity", d.severity},
                     {"message", d.message},
                     {"source_line", d.source_line}});
  return {{"ok", ok},          {"library", library_path}, {"errors", error_count},
          {"warnings", warning_count}, {"condensed", condensed}, {"cache_hit", cache_hit},
          {"seconds", seconds}, {"key", key},               {"diagnostics", diags}};
}

std::vector<Diagnostic> ParseDiagnostics(const std::string& output, const std::string& source) {
  static const std::regex kLine(R"(^(.*?):(\d+):(\d+): (fatal error|error|warning): (.*)$)");
  static const std::regex kLinkErr(R"(^(.*?): (undefined reference to .*|error: .*)$)");
  std::vector<std::string> src = SplitLines(source);
  std::vector<Diagnostic> errors, warnings;
  for (const std::string& line : SplitLines(output)) {
    std::smatch m;
    if (std::regex_match(line, m, kLine)) {
      Diagnostic d;
      d.file = fs::path(m[1].str()).filename().string();
      d.line = std::stoi(m[2].str());
      d.column = std::stoi(m[3].str());
      d.severity = m[4].str();
      d.message = m[5].str();
      if (d.line >= 1 && d.line <= static_cast<int>(src.size())) d.source_line = src[d.line - 1];
      (d.severity == "warning" ? warnings : errors).push_back(d);
    } else if (line.find("collect2") == std::string::npos && std::regex_match(line, m, kLinkErr) &&
               line.find(": note:") == std::string::npos) {
      Diagnostic d;
      d.file = fs::path(m[1].str()).filename().string();
      d.severity = "error";
      d.message = m[2].str();
      errors.push_back(d);
    }
  }
  errors.insert(errors.end(), warnings.begin(), warnings.end());
  return errors;
}

std::string CondenseDiagnostics(const std::vector<Diagnostic>& diagnostics, int max_errors) {
  std::string out;
  int shown = 0, errors = 0;
  for (const auto& d : diagnostics) {
    if (d.severity == "warning") continue;
    ++errors;
    if (shown >= max_errors) continue;
    ++shown;
    out += d.file;
    if (d.line > 0) out += ":" + std::to_string(d.line) + ":" + std::to_string(d.column);
    out += ": " + d.severity + ": " + d.message + "\n";
    if (!d.source_line.empty()) {
      char num[16];
      std::snprintf(num, sizeof(num), "%5d", d.line);
      out += std::string(num) + " | " + d.source_line + "\n";
    }
  }
  if (errors > shown) out += "... and " + std::to_string(errors - shown) + " more errors\n";
  // warnings only matter when nothing else is wrong
  if (errors == 0) {
    for (const auto& d : diagnostics) {
      if (shown >= max_errors) break;
      ++shown;
      out += d.file + ":" + std::to_string(d.line) + ":" + std::to_string(d.column) +
             ": warning: " + d.message + "\n";
    }
  }
  return out;
}

CompileResult CompileCandidate(const std::string& source, const std::string& out_dir,
                               const std::string& name, const CompileOptions& o) {
  CompileResult r;
  double t0 = MonotonicSeconds();
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  r.source_path = (fs::path(out_dir) / (name + ".cpp")).string();
  r.library_path = (fs::path(out_dir) / (name + ".so")).string();
  Status written = WriteFileAtomic(r.source_path, source);
  if (!written.ok()) {
    r.condensed = "cannot write the source: " + written.error();
    return r;
  }
  const std::string cxx = FindProgram(ResolveCxx(o));
  const std::string api_dir = o.api_dir.empty() ? AssetPath("api") : o.api_dir;
  auto header = ReadFile(api_dir + "/aro_api.h");
  if (!header) {
    r.condensed = "cannot read the API header: " + header.error();
    return r;
  }
  const std::string version = CompilerVersion(cxx);
  if (version.empty()) {
    r.condensed = "the compiler " + cxx + " does not run (set $CXX to a C++17 compiler)";
    return r;
  }
  std::vector<std::string> parts = {source, cxx, version, *header};
  for (const auto& f : CompileFlags()) parts.push_back(f);
  r.key = ContentHash(parts);

  std::string cache_dir = o.cache_dir.empty() ? DefaultCodegenCacheDir() : o.cache_dir;
  bool use_cache = cache_dir != "none";
  std::string cached = use_cache ? cache_dir + "/" + r.key + ".so" : std::string();
  std::string tmp = r.library_path + ".tmp" + std::to_string(getpid());
  if (use_cache && fs::exists(cached, ec)) {
    // copy, then rename: a reader never sees half a library
    if (fs::copy_file(cached, tmp, fs::copy_options::overwrite_existing, ec) &&
        (fs::rename(tmp, r.library_path, ec), !ec)) {
      r.ok = true;
      r.cache_hit = true;
      r.seconds = MonotonicSeconds() - t0;
      return r;
    }
    fs::remove(tmp, ec);
  }

  std::vector<std::string> args = CompileFlags();
  args.push_back("-I" + api_dir);
  args.push_back(name + ".cpp");
  args.push_back("-o");
  args.push_back(fs::path(tmp).filename().string());
  // run in the candidate folder so diagnostics name "reward.cpp"
  RunOutput run = RunTool(cxx, args, o.timeout_s, out_dir);
  r.raw_output = run.output;
  r.diagnostics = ParseDiagnostics(run.output, source);
  for (const auto& d : r.diagnostics) (d.severity == "warning" ? r.warning_count : r.error_count)++;
  r.condensed = CondenseDiagnostics(r.diagnostics, o.max_errors);
  r.seconds = MonotonicSeconds() - t0;
  if (!run.started) {
    r.condensed = "cannot run the compiler " + cxx + ": " + run.error;
    return r;
  }
  if (!run.exit.ok()) {
    if (run.exit.timed_out) r.condensed += "the compiler timed out after " +
                                           std::to_string(static_cast<int>(o.timeout_s)) + " s\n";
    if (r.condensed.empty()) r.condensed = run.output.empty() ? run.exit.Describe() : run.output;
    fs::remove(tmp, ec);
    return r;
  }
  fs::rename(tmp, r.library_path, ec);
  if (ec) {
    r.condensed = "cannot move the library into place: " + ec.message();
    return r;
  }
  r.ok = true;
  if (use_cache) {
    fs::create_directories(cache_dir, ec);
    std::string ctmp = cached + ".tmp" + std::to_string(getpid());
    if (fs::copy_file(r.library_path, ctmp, fs::copy_options::overwrite_existing, ec))
      fs::rename(ctmp, cached, ec);
    if (ec) fs::remove(ctmp, ec);
  }
  return r;
}

}  // namespace aro
