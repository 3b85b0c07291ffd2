// Task tables: `aro bench tasks FILE` and `aro bench basic` run one ARO loop
// per robot<TAB>task row into OUT/NN-robot-task-words, and report them as
// JSON rows and Markdown. Finished runs are reused whatever budget they were
// made with, so an interrupted table resumes where it stopped; a run that
// ended not satisfied goes on when more iterations are asked for now; an
// unfinished run goes on with more steps when more are asked for.
#ifndef ARO_CORE_LOOP_TASK_TABLE_H_
#define ARO_CORE_LOOP_TASK_TABLE_H_

#include <functional>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/common/result.h"
#include "core/llm/settings.h"
#include "core/loop/loop.h"

namespace aro {

struct TaskRow {
  std::string robot, task;
};

// robot<TAB>task[<TAB>...] lines; '#' comments and a "robot" header skipped
Result<std::vector<TaskRow>> ReadTaskTable(const std::string& path);

struct TaskTableOptions {
  std::string out = "bench-results/tasks";
  RunConfig budget;
  std::map<std::string, long long> steps_per_robot;  // overrides budget.steps
  std::vector<std::string> only_robots;  // run these rows; report the others as they are
  bool report_only = false;  // read the runs that exist, start none
  bool no_render = false;
  int parallel_rows = 1;     // rows whose loops run at once, each in its own thread
  // unfinished runs go on with budget.backend and budget.slurm (worker
  // flags given now); otherwise each keeps the backend it was made with
  bool move_backend = false;
};

// Runs one row's loop to its end (the batch front end: status lines, Ctrl-C).
// With parallel_rows > 1 it is called from several threads at once.
using RunRowFunction = std::function<RunSummary(AroLoop& loop)>;

// Runs (or resumes, or just reads) every row, up to parallel_rows at once;
// returns the report's JSON rows in table order. After a row comes back
// cancelled (Ctrl-C) the rows not started yet are only read.
nlohmann::json RunTaskTable(const std::vector<TaskRow>& rows, const TaskTableOptions& options,
                            const LlmSettings& llm, const RunRowFunction& run);

// Seconds from the first row's run start to the last one's finish (each
// row's started/finished, from its run.json): the table's elapsed time over
// all the processes and sessions that worked on it. 0 without times.
double TableElapsedSeconds(const nlohmann::json& rows);

// The per-task table, and the method's skill x robot layout (bench basic).
std::string TaskMarkdown(const nlohmann::json& results);
std::string BasicTableMarkdown(const nlohmann::json& results);

}  // namespace aro

#endif  // ARO_CORE_LOOP_TASK_TABLE_H_
