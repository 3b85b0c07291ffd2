// Small text helpers shared by the modules.
#ifndef ARO_CORE_COMMON_TEXT_H_
#define ARO_CORE_COMMON_TEXT_H_

#include <string>
#include <vector>

namespace aro {

// Splits at '\n'; a trailing newline yields a last empty line, as editors count.
inline std::vector<std::string> SplitLines(const std::string& text) {
  std::vector<std::string> lines;
  size_t start = 0;
  for (;;) {
    size_t end = text.find('\n', start);
    lines.push_back(text.substr(start, end == std::string::npos ? std::string::npos : end - start));
    if (end == std::string::npos) break;
    start = end + 1;
  }
  return lines;
}

}  // namespace aro

#endif  // ARO_CORE_COMMON_TEXT_H_
