#include "core/llm/reply_parser.h"

#include <algorithm>
#include <cctype>
#include <regex>
#include <set>
#include <sstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

namespace aro {
namespace {

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  return s;
}

std::string Trim(const std::string& s) {
  size_t a = s.find_first_not_of(" \t\r\n");
  if (a == std::string::npos) return "";
  size_t b = s.find_last_not_of(" \t\r\n");
  return s.substr(a, b - a + 1);
}

bool IsCppTag(const std::string& tag) {
  static const std::set<std::string> kTags = {"", "cpp", "c++", "cc", "cxx", "c",
                                              "h", "hpp", "hh", "cplusplus"};
  return kTags.count(tag) > 0;
}

bool IsPythonTag(const std::string& tag) {
  return tag == "python" || tag == "py" || tag == "python3";
}

bool Defines(const std::string& code, const std::string& function) {
  std::regex def("\\b" + function + "\\s*\\([^;{]*\\)\\s*\\{");
  return std::regex_search(code, def);
}

bool LooksLikePython(const std::string& code, const std::string& function) {
  std::regex def("(^|\\n)\\s*def\\s+" + function + "\\s*\\(");
  return std::regex_search(code, def);
}

// names of functions defined in `code` (helper detection for merging)
std::set<std::string> DefinedFunctions(const std::string& code) {
  std::set<std::string> names;
  static const std::regex def("\\b([A-Za-z_]\\w*)\\s*\\([^;{}()]*\\)\\s*(const\\s*)?\\{");
  static const std::set<std::string> kKeywords = {"if", "for", "while", "switch",
                                                  "catch", "return"};
  for (auto it = std::sregex_iterator(code.begin(), code.end(), def);
       it != std::sregex_iterator(); ++it) {
    std::string name = (*it)[1];
    if (!kKeywords.count(name)) names.insert(name);
  }
  return names;
}

// the unfenced code of a reply: from the first line that looks like C++ to
// the brace that closes the required function
std::string UnfencedCode(const std::string& reply, const std::string& function) {
  std::regex def("\\b" + function + "\\s*\\(");
  std::smatch m;
  if (!std::regex_search(reply, m, def)) return "";
  size_t def_pos = m.position(0);
  // start: the earliest code-looking line before the definition that is
  // followed by code lines only
  static const std::regex code_line(
      "^\\s*(#include|#define|extern|static|constexpr|const |namespace|double|"
      "float|int |bool|inline|void|struct|using|//|/\\*|\\*|\\}|\\{|$)");
  std::vector<std::pair<size_t, std::string>> lines;
  size_t pos = 0;
  while (pos <= reply.size()) {
    size_t nl = reply.find('\n', pos);
    if (nl == std::string::npos) nl = reply.size();
    lines.emplace_back(pos, reply.substr(pos, nl - pos));
    pos = nl + 1;
  }
  size_t def_line = 0;
  for (size_t i = 0; i < lines.size(); ++i)
    if (lines[i].first <= def_pos) def_line = i;
  size_t start_line = def_line;
  while (start_line > 0 && std::regex_search(lines[start_line - 1].second, code_line))
    --start_line;
  while (start_line < def_line && Trim(lines[start_line].second).empty()) ++start_line;
  size_t start = lines[start_line].first;
  // end: matching brace of the definition's body
  size_t open = reply.find('{', def_pos);
  if (open == std::string::npos) return "";
  int depth = 0;
  size_t end = std::string::npos;
  for (size_t i = open; i < reply.size(); ++i) {
    if (reply[i] == '{') ++depth;
    if (reply[i] == '}' && --depth == 0) {
      end = i + 1;
      break;
    }
  }
  if (end == std::string::npos) return "";
  return reply.substr(start, end - start);
}

std::string Finish(std::string code, const std::string& function,
                   std::vector<std::string>* notes) {
  code = Trim(code) + "\n";
  if (code.find("aro_api.h") == std::string::npos) {
    code = "#include \"aro_api.h\"\n" + code;
    notes->push_back("added #include \"aro_api.h\"");
  }
  // the host looks the function up by its C name
  std::regex with_c("extern\\s+\"C\"[^;{]*\\b" + function + "\\s*\\(");
  if (!std::regex_search(code, with_c)) {
    std::regex bare("(^|\\n)(\\s*)((?:void|bool)\\s+" + function + "\\s*\\()");
    std::string fixed = std::regex_replace(code, bare, "$1$2extern \"C\" $3",
                                           std::regex_constants::format_first_only);
    if (fixed != code) {
      code = fixed;
      notes->push_back("added extern \"C\" to " + function);
    }
  }
  return code;
}

// removes trailing commas before } or ] outside strings
std::string StripTrailingCommas(const std::string& s) {
  std::string out;
  bool in_string = false;
  for (size_t i = 0; i < s.size(); ++i) {
    char c = s[i];
    if (in_string) {
      out += c;
      if (c == '\\' && i + 1 < s.size()) out += s[++i];
      else if (c == '"') in_string = false;
      continue;
    }
    if (c == '"') in_string = true;
    if (c == ',') {
      size_t j = s.find_first_not_of(" \t\r\n", i + 1);
      if (j != std::string::npos && (s[j] == '}' || s[j] == ']')) continue;
    }
    out += c;
  }
  return out;
}

// the balanced {...} objects in text; `truncated` is set when one never closes
std::vector<std::string> JsonObjects(const std::string& text, bool* truncated) {
  std::vector<std::string> objects;
  size_t i = 0;
  while ((i = text.find('{', i)) != std::string::npos) {
    int depth = 0;
    bool in_string = false;
    size_t end = std::string::npos;
    for (size_t j = i; j < text.size(); ++j) {
      char c = text[j];
      if (in_string) {
        if (c == '\\') ++j;
        else if (c == '"') in_string = false;
        continue;
      }
      if (c == '"') in_string = true;
      else if (c == '{') ++depth;
      else if (c == '}' && --depth == 0) {
        end = j + 1;
        break;
      }
    }
    if (end == std::string::npos) {
      *truncated = true;
      break;
    }
    objects.push_back(text.substr(i, end - i));
    i = end;
  }
  return objects;
}

bool TruthValue(const nlohmann::json& v, bool* out) {
  if (v.is_boolean()) {
    *out = v.get<bool>();
    return true;
  }
  if (v.is_number()) {
    *out = v.get<double>() != 0;
    return true;
  }
  if (v.is_string()) {
    std::string s = Lower(Trim(v.get<std::string>()));
    if (s == "true" || s == "yes" || s == "1") return *out = true, true;
    if (s == "false" || s == "no" || s == "0") return *out = false, true;
  }
  return false;
}

}  // namespace

std::vector<CodeBlock> FindCodeBlocks(const std::string& reply) {
  std::vector<CodeBlock> blocks;
  std::istringstream in(reply);
  std::string line;
  bool inside = false;
  std::string fence;
  CodeBlock current;
  while (std::getline(in, line)) {
    std::string t = Trim(line);
    if (!inside) {
      if (t.rfind("```", 0) == 0 || t.rfind("~~~", 0) == 0) {
        fence = t.substr(0, 3);
        inside = true;
        current = CodeBlock{};
        std::string tag = Trim(t.substr(3));
        // "```cpp title" or "```{.cpp}": keep the first word, without dots/braces
        tag = tag.substr(0, tag.find_first_of(" \t"));
        tag.erase(std::remove_if(tag.begin(), tag.end(),
                                 [](char c) { return c == '{' || c == '}' || c == '.'; }),
                  tag.end());
        current.language = Lower(tag);
      }
      continue;
    }
    if (t.rfind(fence, 0) == 0 && Trim(t.substr(3)).empty()) {
      inside = false;
      blocks.push_back(current);
      continue;
    }
    current.code += line + "\n";
  }
  if (inside) {
    current.closed = false;
    blocks.push_back(current);
  }
  return blocks;
}

Result<ExtractedCode> ExtractCode(const std::string& reply, const std::string& function) {
  ExtractedCode out;
  std::vector<CodeBlock> blocks = FindCodeBlocks(reply);
  std::vector<size_t> cpp, defining;
  bool python = false;
  for (size_t i = 0; i < blocks.size(); ++i) {
    const CodeBlock& b = blocks[i];
    if (IsPythonTag(b.language) || LooksLikePython(b.code, function)) {
      python = true;
      continue;
    }
    if (!IsCppTag(b.language)) continue;
    cpp.push_back(i);
    if (Defines(b.code, function)) defining.push_back(i);
  }
  std::string signature = function == kEvaluateFunction ? kEvaluateSignature
                          : function == kRewardFunction  ? kRewardSignature
                                                         : function + "(...)";
  if (!defining.empty()) {
    size_t chosen = defining.back();
    const CodeBlock& main = blocks[chosen];
    if (!main.closed)
      return MakeError(fmt::format(
          "the code block defining {} is cut off (the reply ended inside the "
          "fence; was max_tokens too small?)", function));
    // helpers defined in other blocks and called from the chosen one
    std::string merged;
    std::set<std::string> own = DefinedFunctions(main.code);
    int merged_count = 0;
    for (size_t i : cpp) {
      if (i == chosen || Defines(blocks[i].code, function)) continue;
      for (const std::string& name : DefinedFunctions(blocks[i].code)) {
        if (own.count(name)) continue;
        if (std::regex_search(main.code, std::regex("\\b" + name + "\\s*\\("))) {
          merged += blocks[i].code + "\n";
          ++merged_count;
          break;
        }
      }
    }
    if (merged_count > 0)
      out.notes.push_back(fmt::format("merged {} helper block{}", merged_count,
                                      merged_count == 1 ? "" : "s"));
    if (defining.size() > 1)
      out.notes.push_back(fmt::format("{} blocks define {}; used the last",
                                      defining.size(), function));
    out.code = Finish(merged + main.code, function, &out.notes);
    return out;
  }
  if (python)
    return MakeError(fmt::format(
        "the reply contains Python code; ARO needs C++17 written against "
        "aro_api.h that defines {}", signature));
  // no fence defines it: maybe the whole reply (or its tail) is code
  if (std::regex_search(reply, std::regex("\\bdef\\s+" + function + "\\s*\\(")))
    return MakeError(fmt::format(
        "the reply contains Python code; ARO needs C++17 written against "
        "aro_api.h that defines {}", signature));
  if (Defines(reply, function)) {
    std::string code = UnfencedCode(reply, function);
    if (!code.empty()) {
      out.notes.push_back("the reply had no code fence");
      out.code = Finish(code, function, &out.notes);
      return out;
    }
  }
  if (std::regex_search(reply, std::regex("\\b" + function + "\\s*\\(")) &&
      !blocks.empty() && !blocks.back().closed)
    return MakeError(fmt::format(
        "the reply is cut off inside a code block before {} is complete "
        "(was max_tokens too small?)", function));
  if (blocks.empty())
    return MakeError(fmt::format("the reply contains no code block; expected one "
                                 "```cpp block that defines {}", signature));
  std::vector<std::string> tags;
  for (const CodeBlock& b : blocks) tags.push_back(b.language.empty() ? "untagged" : b.language);
  return MakeError(fmt::format(
      "none of the reply's {} code block{} ({}) defines {}", blocks.size(),
      blocks.size() == 1 ? "" : "s", fmt::join(tags, ", "), signature));
}

Result<Verdict> ParseVerdict(const std::string& reply) {
  // fenced JSON first, then any object in the prose
  std::vector<std::string> texts;
  for (const CodeBlock& b : FindCodeBlocks(reply))
    if (b.language == "json" || b.language.empty() || b.language == "jsonc")
      texts.push_back(b.code);
  texts.push_back(reply);
  bool truncated = false;
  std::string problem;
  for (const std::string& text : texts) {
    for (const std::string& object : JsonObjects(text, &truncated)) {
      nlohmann::json j = nlohmann::json::parse(StripTrailingCommas(object), nullptr, false);
      if (j.is_discarded() || !j.is_object()) {
        if (problem.empty()) problem = "the verdict is not valid JSON: " + object.substr(0, 120);
        continue;
      }
      if (!j.contains("satisfied")) {
        if (problem.empty())
          problem = "the verdict JSON has no \"satisfied\" field";
        continue;
      }
      Verdict v;
      if (!TruthValue(j["satisfied"], &v.satisfied))
        return MakeError("\"satisfied\" in the verdict must be true or false, got " +
                         j["satisfied"].dump());
      if (j.contains("analysis")) {
        v.analysis = j["analysis"].is_string() ? j["analysis"].get<std::string>()
                                               : j["analysis"].dump();
      }
      // optional advice: anything but a truth value is no request
      if (j.contains("fresh_start") && !TruthValue(j["fresh_start"], &v.fresh_start))
        v.fresh_start = false;
      if (j.contains("suggestions")) {
        const auto& s = j["suggestions"];
        if (s.is_string()) {
          if (!Trim(s.get<std::string>()).empty()) v.suggestions.push_back(s.get<std::string>());
        } else if (s.is_array()) {
          for (const auto& item : s)
            v.suggestions.push_back(item.is_string() ? item.get<std::string>() : item.dump());
        }
      }
      return v;
    }
  }
  if (!problem.empty()) return MakeError(problem);
  if (truncated)
    return MakeError("the verdict JSON is incomplete (the reply ends before its "
                     "closing brace; was max_tokens too small?)");
  return MakeError("the reply contains no JSON verdict object");
}

Result<std::string> ParseDescription(const std::string& reply) {
  std::string text = Trim(reply);
  std::vector<CodeBlock> blocks = FindCodeBlocks(text);
  if (blocks.size() == 1 && (text.rfind("```", 0) == 0 || text.rfind("~~~", 0) == 0) &&
      (text.size() >= 3 && (text.compare(text.size() - 3, 3, "```") == 0 ||
                            text.compare(text.size() - 3, 3, "~~~") == 0)) &&
      blocks[0].language != "cpp")
    text = Trim(blocks[0].code);
  if (text.empty()) return MakeError("the environment description reply is empty");
  return text;
}

std::string CodeFollowUp(const std::string& problem, const std::string& function) {
  std::string signature = function == kEvaluateFunction ? kEvaluateSignature
                          : function == kRewardFunction  ? kRewardSignature
                                                         : function + "(...)";
  return fmt::format(
      "Your previous reply could not be used: {}.\n\n"
      "Reply again with the complete C++17 code in exactly one ```cpp fenced "
      "block. It must #include \"aro_api.h\", use only the API in that header "
      "(plus <cmath> and <algorithm>), and define\n\n    {} {{ ... }}\n\n"
      "Do not use Python and do not leave anything out.",
      problem, signature);
}

std::string VerdictFollowUp(const std::string& problem) {
  return fmt::format(
      "Your previous reply could not be used: {}.\n\n"
      "Reply again with only one JSON object in a ```json fenced block, "
      "exactly of this form:\n\n```json\n{{\"satisfied\": false, \"analysis\": "
      "\"what the metrics show\", \"suggestions\": [\"one concrete change\", "
      "\"another\"], \"fresh_start\": false}}\n```",
      problem);
}

}  // namespace aro
