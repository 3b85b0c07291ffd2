#include "core/codegen/screen.h"

#include "core/common/text.h"

#include <algorithm>
#include <cctype>
#include <cstring>
#include <set>

namespace aro {
namespace {

constexpr size_t kMaxSourceBytes = 64 * 1024;

// identifiers rejected wherever they appear (after comments and strings are
// removed), with the reason and the alternative
struct Banned {
  const char* word;
  const char* why;
};
const Banned kBannedWords[] = {
    {"asm", "inline assembly is not allowed; write plain C++"},
    {"__asm", "inline assembly is not allowed; write plain C++"},
    {"__asm__", "inline assembly is not allowed; write plain C++"},
    {"__attribute__", "attributes are not allowed; write plain C++"},
    {"system", "running commands is not allowed; compute the value from the StepView"},
    {"popen", "running commands is not allowed; compute the value from the StepView"},
    {"fork", "creating processes is not allowed; reward code runs in one thread"},
    {"vfork", "creating processes is not allowed; reward code runs in one thread"},
    {"clone", "creating processes is not allowed; reward code runs in one thread"},
    {"posix_spawn", "creating processes is not allowed"},
    {"execl", "running programs is not allowed"},
    {"execlp", "running programs is not allowed"},
    {"execle", "running programs is not allowed"},
    {"execv", "running programs is not allowed"},
    {"execvp", "running programs is not allowed"},
    {"execve", "running programs is not allowed"},
    {"execvpe", "running programs is not allowed"},
    {"fexecve", "running programs is not allowed"},
    {"syscall", "system calls are not allowed"},
    {"dlopen", "loading libraries is not allowed"},
    {"dlsym", "loading libraries is not allowed"},
    {"FILE", "file access is not allowed; reward and evaluation code only reads the StepView"},
    {"fopen", "file access is not allowed; reward and evaluation code only reads the StepView"},
    {"freopen", "file access is not allowed; reward and evaluation code only reads the StepView"},
    {"fdopen", "file access is not allowed; reward and evaluation code only reads the StepView"},
    {"ofstream", "file access is not allowed; reward and evaluation code only reads the StepView"},
    {"ifstream", "file access is not allowed; reward and evaluation code only reads the StepView"},
    {"fstream", "file access is not allowed; reward and evaluation code only reads the StepView"},
    {"printf", "printing is not allowed; report values as reward terms or metrics"},
    {"fprintf", "printing is not allowed; report values as reward terms or metrics"},
    {"puts", "printing is not allowed; report values as reward terms or metrics"},
    {"cout", "printing is not allowed; report values as reward terms or metrics"},
    {"cerr", "printing is not allowed; report values as reward terms or metrics"},
    {"socket", "network access is not allowed"},
    {"connect", "network access is not allowed"},
    {"gethostbyname", "network access is not allowed"},
    {"getaddrinfo", "network access is not allowed"},
    {"thread", "threads are not allowed; reward code runs in one thread"},
    {"async", "threads are not allowed; reward code runs in one thread"},
    {"signal", "signal handling is not allowed"},
    {"sigaction", "signal handling is not allowed"},
    {"raise", "signals are not allowed"},
    {"kill", "signals are not allowed"},
    {"setjmp", "non-local jumps are not allowed"},
    {"longjmp", "non-local jumps are not allowed"},
    {"exit", "ending the process is not allowed; return from the function instead"},
    {"_exit", "ending the process is not allowed; return from the function instead"},
    {"_Exit", "ending the process is not allowed; return from the function instead"},
    {"quick_exit", "ending the process is not allowed; return from the function instead"},
    {"abort", "ending the process is not allowed; return from the function instead"},
    {"throw", "exceptions are not allowed; return a finite value instead"},
    {"_Pragma", "pragmas are not allowed"},
    {"getenv", "the environment is not available; use only the StepView"},
};

// identifiers rejected only when called, since the words are common names
struct BannedCall {
  const char* word;
  const char* why;
};
const BannedCall kBannedCalls[] = {
    {"open", "file access is not allowed"},
    {"creat", "file access is not allowed"},
    {"write", "file access is not allowed"},
    {"read", "file access is not allowed"},
    {"unlink", "file access is not allowed"},
    {"rename", "file access is not allowed"},
    {"mmap", "memory mapping is not allowed"},
    {"bind", "network access is not allowed"},
    {"listen", "network access is not allowed"},
    {"accept", "network access is not allowed"},
    {"send", "network access is not allowed"},
    {"recv", "network access is not allowed"},
    {"sleep", "sleeping is not allowed"},
    {"usleep", "sleeping is not allowed"},
};

const char* kPrefixBanned[][2] = {
    {"pthread_", "threads are not allowed; reward code runs in one thread"},
    {"__NR_", "system calls are not allowed"},
    {"__builtin_ia32", "machine-specific builtins are not allowed"},
};

// Blanks comments (and optionally string/char literal contents) keeping
// newlines, so line numbers survive.
std::string StripComments(const std::string& src, bool blank_strings) {
  std::string out = src;
  enum { kCode, kLine, kBlock, kString, kChar } state = kCode;
  for (size_t i = 0; i < src.size(); ++i) {
    char c = src[i], n = i + 1 < src.size() ? src[i + 1] : 0;
    switch (state) {
      case kCode:
        if (c == '/' && n == '/') {
          state = kLine;
          out[i] = ' ';
        } else if (c == '/' && n == '*') {
          state = kBlock;
          out[i] = out[i + 1] = ' ';
          ++i;
        } else if (c == '"') {
          state = kString;
        } else if (c == '\'' && !(i > 0 && std::isxdigit(static_cast<unsigned char>(src[i - 1])))) {
          // a quote after a digit is a digit separator (1'000)
          state = kChar;
        }
        break;
      case kLine:
        if (c == '\n') state = kCode;
        else out[i] = ' ';
        break;
      case kBlock:
        if (c == '*' && n == '/') {
          out[i] = out[i + 1] = ' ';
          ++i;
          state = kCode;
        } else if (c != '\n') {
          out[i] = ' ';
        }
        break;
      case kString:
      case kChar: {
        char quote = state == kString ? '"' : '\'';
        if (c == '\\' && n != 0 && n != '\n') {
          if (blank_strings) out[i] = out[i + 1] = ' ';
          ++i;
        } else if (c == quote || c == '\n') {
          state = kCode;
        } else if (blank_strings) {
          out[i] = ' ';
        }
        break;
      }
    }
  }
  return out;
}


std::string Trim(const std::string& s) {
  size_t a = s.find_first_not_of(" \t\r"), b = s.find_last_not_of(" \t\r");
  return a == std::string::npos ? std::string() : s.substr(a, b - a + 1);
}

bool IsIdent(char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_'; }

std::string AllowedList() {
  std::string list;
  for (const auto& h : AllowedHeaders()) list += (list.empty() ? "<" : ", <") + h + ">";
  return list + " and \"aro_api.h\"";
}

void Add(ScreenResult* r, int line, std::string what, std::string message) {
  // one issue per construct and line is enough
  for (const auto& i : r->issues)
    if (i.line == line && i.what == what) return;
  r->issues.push_back(ScreenIssue{line, std::move(what), std::move(message)});
}

void CheckDirective(const std::string& line, int number, ScreenResult* r) {
  std::string body = Trim(line.substr(line.find('#') + 1));
  std::string name;
  size_t k = 0;
  while (k < body.size() && IsIdent(body[k])) name += body[k++];
  std::string rest = Trim(body.substr(k));
  if (name == "include") {
    if (rest.size() > 2 && rest.front() == '<' && rest.find('>') != std::string::npos) {
      std::string header = rest.substr(1, rest.find('>') - 1);
      const auto& ok = AllowedHeaders();
      if (std::find(ok.begin(), ok.end(), header) != ok.end()) return;
      Add(r, number, "#include <" + header + ">",
          "#include <" + header + "> is not allowed: generated code may include only " +
              AllowedList() + ". Remove it and compute everything from the StepView "
              "(no file, console, network, thread or container APIs are available).");
      return;
    }
    if (rest.size() > 2 && rest.front() == '"') {
      std::string header = rest.substr(1, rest.find('"', 1) - 1);
      if (header == "aro_api.h") return;
      Add(r, number, "#include \"" + header + "\"",
          "#include \"" + header + "\" is not allowed: the only local header is \"aro_api.h\"; "
          "put all code in this one file.");
      return;
    }
    Add(r, number, "#include " + rest,
        "#include must name a header directly (<cmath> or \"aro_api.h\"); macros in "
        "#include are not allowed.");
    return;
  }
  if (name == "define") {
    if (line.find("##") != std::string::npos || line.find("include") != std::string::npos) {
      Add(r, number, "#define " + rest.substr(0, 40),
          "macros that paste tokens (##) or mention include are not allowed; write the code "
          "out directly.");
    }
    return;
  }
  static const std::set<std::string> kAllowed = {"undef", "if",   "ifdef", "ifndef", "else",
                                                 "elif",  "endif", "error", "warning", ""};
  if (kAllowed.count(name)) return;
  if (name == "pragma" && Trim(rest) == "once") return;
  Add(r, number, "#" + name,
      "the preprocessor directive #" + name + " is not allowed; use only #include of "
      "allowed headers, #define, #if/#ifdef/#endif.");
}

}  // namespace

const char* CodeKindName(CodeKind kind) { return kind == CodeKind::kReward ? "reward" : "eval"; }

bool ParseCodeKind(const std::string& text, CodeKind* kind) {
  if (text == "reward") return *kind = CodeKind::kReward, true;
  if (text == "eval" || text == "evaluation") return *kind = CodeKind::kEval, true;
  return false;
}

const std::vector<std::string>& AllowedHeaders() {
  static const std::vector<std::string> kHeaders = {
      "cmath",   "algorithm", "array",  "numeric", "limits",   "cstdint",  "cstddef",
      "utility", "cfloat",    "climits", "math.h", "stdint.h", "stddef.h", "float.h",
      "limits.h"};
  return kHeaders;
}

std::string ScreenResult::Summary() const {
  std::string s;
  for (const auto& i : issues) {
    if (i.line > 0) s += "line " + std::to_string(i.line) + ": ";
    s += i.message + "\n";
  }
  return s;
}

ScreenResult ScreenSource(const std::string& source, CodeKind kind) {
  ScreenResult r;
  if (source.size() > kMaxSourceBytes) {
    Add(&r, 0, "size",
        "the file has " + std::to_string(source.size()) + " bytes; the limit is " +
            std::to_string(kMaxSourceBytes) + ". Keep the function short.");
    return r;
  }
  if (source.find('\0') != std::string::npos) {
    Add(&r, 0, "NUL", "the file contains a NUL byte; send plain C++ text.");
    return r;
  }
  // (trigraphs are gone in C++17; line splices are rejected below)
  const std::string code = StripComments(source, /*blank_strings=*/true);
  const std::string with_strings = StripComments(source, /*blank_strings=*/false);
  const std::vector<std::string> lines = SplitLines(code);
  const std::vector<std::string> raw_lines = SplitLines(with_strings);

  for (size_t li = 0; li < lines.size(); ++li) {
    const std::string& line = lines[li];
    const int number = static_cast<int>(li) + 1;
    std::string t = Trim(line);
    if (!t.empty() && t.back() == '\\') {
      Add(&r, number, "\\", "line continuations (a backslash at the end of a line) are not "
          "allowed; write each statement on its own lines.");
    }
    if (!t.empty() && t[0] == '#') {
      // directives keep their <...> and "..." text
      CheckDirective(Trim(raw_lines[li]), number, &r);
      continue;
    }
    for (size_t i = 0; i < line.size();) {
      if (!IsIdent(line[i]) || std::isdigit(static_cast<unsigned char>(line[i]))) {
        // skip numbers whole, so 1e5f is not read as an identifier
        if (std::isdigit(static_cast<unsigned char>(line[i]))) {
          while (i < line.size() && (IsIdent(line[i]) || line[i] == '.')) ++i;
        } else {
          ++i;
        }
        continue;
      }
      size_t start = i;
      while (i < line.size() && IsIdent(line[i])) ++i;
      std::string word = line.substr(start, i - start);
      size_t next = line.find_first_not_of(" \t", i);
      bool called = next != std::string::npos && line[next] == '(';
      for (const Banned& b : kBannedWords) {
        if (word == b.word) {
          Add(&r, number, word, "`" + word + "` is not allowed: " + b.why + ".");
        }
      }
      for (const BannedCall& b : kBannedCalls) {
        if (called && word == b.word) {
          Add(&r, number, word + "()", "calling `" + word + "()` is not allowed: " + b.why +
                                           "; use only the StepView and plain arithmetic.");
        }
      }
      for (const auto& p : kPrefixBanned) {
        if (word.rfind(p[0], 0) == 0) Add(&r, number, word, "`" + word + "` is not allowed: " + p[1] + ".");
      }
      if (word == "extern") {
        // only the entry points may be declared extern "C"
        std::string after = Trim(raw_lines[li].substr(std::min(raw_lines[li].size(), i)));
        bool entry = after.rfind("\"C\"", 0) == 0 &&
                     (after.find("aro_reward") != std::string::npos ||
                      after.find("aro_terminate") != std::string::npos ||
                      after.find("aro_evaluate") != std::string::npos);
        if (!entry) {
          Add(&r, number, "extern",
              "`extern` is allowed only on the entry points (extern \"C\" void aro_reward(...), "
              "extern \"C\" bool aro_terminate(...), extern \"C\" void aro_evaluate(...)); do not "
              "declare library functions, use the API and the allowed headers.");
        }
      }
    }
  }

  const char* entry = kind == CodeKind::kReward ? "aro_reward" : "aro_evaluate";
  bool defined = false;
  for (size_t pos = code.find(entry); pos != std::string::npos; pos = code.find(entry, pos + 1)) {
    bool left = pos == 0 || !IsIdent(code[pos - 1]);
    bool right = pos + std::strlen(entry) >= code.size() || !IsIdent(code[pos + std::strlen(entry)]);
    if (left && right) defined = true;
  }
  if (!defined) {
    Add(&r, 0, entry,
        kind == CodeKind::kReward
            ? "the reward function is missing: define exactly extern \"C\" void aro_reward(const "
              "aro::StepView& s, aro::RewardTerms& r) { ... }"
            : "the evaluation function is missing: define exactly extern \"C\" void "
              "aro_evaluate(const aro::Episode& ep, aro::Metrics& m) { ... } and set "
              "\"task_score\" in [0, 1]");
  }
  if (kind == CodeKind::kEval && with_strings.find("\"task_score\"") == std::string::npos) {
    Add(&r, 0, "task_score",
        "the evaluation function must set the metric \"task_score\" in [0, 1]: "
        "m.set(\"task_score\", aro::clamp01(...));");
  }
  return r;
}

}  // namespace aro
