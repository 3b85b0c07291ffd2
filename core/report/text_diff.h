// Line diff of two texts (libdtl's shortest edit script), for the Code
// panel's and the HTML report's "changes against the previous iteration".
// Any thread.
#ifndef ARO_CORE_REPORT_TEXT_DIFF_H_
#define ARO_CORE_REPORT_TEXT_DIFF_H_

#include <string>
#include <vector>

namespace aro {

struct DiffLine {
  enum Kind { kSame, kAdded, kRemoved };
  Kind kind = kSame;
  int old_line = 0;  // 1-based in the old text, 0 for added lines
  int new_line = 0;  // 1-based in the new text, 0 for removed lines
  std::string text;
};

std::vector<std::string> SplitLines(const std::string& text);

// Every line of both texts in order: common, removed (old only), added.
std::vector<DiffLine> LineDiff(const std::string& old_text, const std::string& new_text);

}  // namespace aro

#endif  // ARO_CORE_REPORT_TEXT_DIFF_H_
