// Self-contained HTML reports: one file that opens offline (no script, no
// font, no request beyond the run's own video when linked), for a run
// (`aro report RUN --html FILE`) and for a task table (`aro bench ... --html`).
#ifndef ARO_CORE_REPORT_HTML_REPORT_H_
#define ARO_CORE_REPORT_HTML_REPORT_H_

#include <string>

#include <nlohmann/json.hpp>

#include "core/common/result.h"
#include "core/run/run_store.h"

namespace aro {

struct HtmlReportOptions {
  // where the HTML file will be written: videos are linked relative to it
  std::string out_file;
  bool embed_video = false;  // the MP4s inline as data URLs instead of links
};

// The task and outcome on top, the iterations table and the task_score of
// every candidate across iterations; per iteration the reward code (with a
// diff against the previous iteration's best), the evaluation code, the
// metrics (mean, std, min, max), the verdict, training curves of every
// candidate overlaid (return, evaluation return, task_score, each reward
// term), the keyframe strips inline and the videos.
Result<std::string> RunReportHtml(const RunStore& store, const HtmlReportOptions& options);

// A task table's JSON rows (RunTaskTable) as one page: a row per task with
// its outcome, budget, time and a thumbnail of the best candidate's keyframes.
std::string TaskTableHtml(const nlohmann::json& results, const std::string& title);

}  // namespace aro

#endif  // ARO_CORE_REPORT_HTML_REPORT_H_
