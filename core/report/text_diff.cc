#include "core/report/text_diff.h"

#include <dtl/dtl.hpp>

namespace aro {

std::vector<std::string> SplitLines(const std::string& text) {
  std::vector<std::string> lines;
  size_t start = 0;
  while (start < text.size()) {
    size_t nl = text.find('\n', start);
    if (nl == std::string::npos) nl = text.size();
    lines.push_back(text.substr(start, nl - start));
    start = nl + 1;
  }
  return lines;
}

std::vector<DiffLine> LineDiff(const std::string& old_text, const std::string& new_text) {
  std::vector<std::string> a = SplitLines(old_text), b = SplitLines(new_text);
  dtl::Diff<std::string> diff(a, b);
  diff.compose();
  std::vector<DiffLine> out;
  for (const auto& [line, info] : diff.getSes().getSequence()) {
    DiffLine d;
    d.text = line;
    if (info.type == dtl::SES_ADD) {
      d.kind = DiffLine::kAdded;
      d.new_line = static_cast<int>(info.afterIdx);
    } else if (info.type == dtl::SES_DELETE) {
      d.kind = DiffLine::kRemoved;
      d.old_line = static_cast<int>(info.beforeIdx);
    } else {
      d.old_line = static_cast<int>(info.beforeIdx);
      d.new_line = static_cast<int>(info.afterIdx);
    }
    out.push_back(std::move(d));
  }
  return out;
}

}  // namespace aro
