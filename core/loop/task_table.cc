// [SECTION] reading a table
// [SECTION] running and reporting rows
// [SECTION] Markdown
#include "core/loop/task_table.h"

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cstdio>
#include <ctime>
#include <optional>
#include <mutex>
#include <sstream>
#include <thread>

#include <fmt/format.h>

#include "core/common/fs.h"

namespace aro {
namespace {

std::string Slug(const std::string& s) {
  std::string out;
  for (char ch : s) {
    if (std::isalnum(static_cast<unsigned char>(ch))) out += static_cast<char>(std::tolower(ch));
    else if (!out.empty() && out.back() != '-') out += '-';
  }
  while (!out.empty() && out.back() == '-') out.pop_back();
  return out.substr(0, 48);
}

// The "reward generation (iteration 1)" column's record of one iteration.
nlohmann::json IterationResult(const IterationSummary& it) {
  return {{"task_score", it.best_score}, {"satisfied", it.satisfied}};
}

// when the row's run was created and last written (run.json), for the
// table's elapsed time
void AddRunTimes(const std::string& dir, nlohmann::json* row) {
  auto run = RunStore(dir).ReadRun();
  if (!run) return;
  (*row)["started"] = run->created;
  (*row)["finished"] = run->updated;
}

// A row whose run has not finished: what it has judged so far, so a long
// run that spans sessions shows its first iteration and its best score.
nlohmann::json UnfinishedRow(const TaskRow& row, const std::string& dir,
                             const nlohmann::json& budget, const RunSummary* existing,
                             const std::string& state) {
  nlohmann::json r{{"robot", row.robot}, {"task", row.task}, {"run", dir}, {"budget", budget},
                   {"error", state}};
  if (!existing) return r;
  AddRunTimes(dir, &r);
  int judged = 0;  // the iteration in training has no verdict yet
  for (const auto& it : existing->iterations) judged += it.judged ? 1 : 0;
  r["iterations"] = judged;
  r["wall_s"] = existing->wall_s;
  r["final"] = {{"task_score", existing->best_score}};
  if (!existing->iterations.empty() && existing->iterations.front().judged)
    r["first_iteration"] = IterationResult(existing->iterations.front());
  if (judged > 0) r["error"] = fmt::format("{}; best so far {:.2f}", state, existing->best_score);
  return r;
}

std::string Cell(const nlohmann::json& r, bool first) {
  // an unfinished run has its first iteration's result once that is judged
  const bool first_judged = r.contains("first_iteration") && !r["first_iteration"].is_null();
  if (r.contains("error") && !(first && first_judged)) return r["error"].get<std::string>();
  if (first) {
    const auto& f = r["first_iteration"];
    if (f.is_null()) return "-";
    return fmt::format("{} ({:.2f})", f.value("satisfied", false) ? "yes" : "no", f.value("task_score", -1.0));
  }
  return fmt::format("{} ({:.2f})", r.value("success", false) ? "yes" : "FAILED",
                     r["final"].value("task_score", -1.0));
}

}  // namespace

//-----------------------------------------------------------------------------
// [SECTION] reading a table
//-----------------------------------------------------------------------------

Result<std::vector<TaskRow>> ReadTaskTable(const std::string& path) {
  auto text = ReadFile(path);
  if (!text) return MakeError(text.error());
  std::vector<TaskRow> rows;
  std::istringstream in(*text);
  std::string line;
  bool header = true;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    auto tab = line.find('\t');
    if (tab == std::string::npos) return MakeError("not a robot<TAB>task table: " + path);
    std::string robot = line.substr(0, tab);
    std::string rest = line.substr(tab + 1);
    std::string task = rest.substr(0, rest.find('\t'));
    if (header && robot == "robot") {
      header = false;
      continue;
    }
    header = false;
    rows.push_back({robot, task});
  }
  return rows;
}

//-----------------------------------------------------------------------------
// [SECTION] running and reporting rows
//-----------------------------------------------------------------------------

namespace {

// What one row needs from the table's run: its options, the LLM, the row
// runner, and what the rows share (a stop after Ctrl-C, one loop opening at
// a time: opening loads the robot's model).
struct TableRun {
  TableRun(const std::vector<TaskRow>& r, const TaskTableOptions& options, const LlmSettings& l,
           const RunRowFunction& f)
      : rows(r), o(options), llm(l), run(f) {}
  const std::vector<TaskRow>& rows;
  const TaskTableOptions& o;
  const LlmSettings& llm;
  const RunRowFunction& run;
  std::atomic<bool> stopped{false};
  std::mutex open_mutex;
};

// The report row of row i, after running it if it needs to run.
nlohmann::json RunRow(TableRun& t, size_t i) {
  const TaskRow& row = t.rows[i];
  const TaskTableOptions& o = t.o;
  const LlmSettings& llm = t.llm;
  const bool stopped = t.stopped.load();
  nlohmann::json results = nlohmann::json::array();  // the one row, once known
  {
    std::string dir = fmt::format("{}/{:02d}-{}-{}", o.out, i, row.robot, Slug(row.task));
    RunConfig config = o.budget;
    config.robot = row.robot;
    config.task = row.task;
    if (o.no_render) config.render = false;
    if (auto it = o.steps_per_robot.find(row.robot); it != o.steps_per_robot.end()) config.steps = it->second;
    const bool selected =
        o.only_robots.empty() ||
        std::find(o.only_robots.begin(), o.only_robots.end(), row.robot) != o.only_robots.end();
    if (selected && !o.report_only && !stopped)
      std::fprintf(stderr, "== task %zu/%zu: %s: %s\n", i + 1, t.rows.size(), row.robot.c_str(),
                   row.task.c_str());
    RunSummary s;
    std::unique_lock<std::mutex> opening(t.open_mutex);
    auto existing = ReadRunSummary(dir);
    // the budget a run was made with (its run.json), which is what the report
    // shows: finished runs are reused whatever budget is asked for now
    const RunConfig& made = existing ? existing->config : config;
    const nlohmann::json budget{
        {"steps", made.steps}, {"candidates", made.candidates}, {"iterations", made.iterations}};
    // a run that ended not satisfied goes on when more iterations are asked
    // for now than it was made with; any other finished run is reused
    const bool extend = existing && existing->status == RunStatus::kNotSatisfied &&
                        existing->config.iterations < config.iterations;
    // a run that failed (an LLM outage, a full disk) is resumed as `aro
    // resume` would: what made it fail may be gone
    const bool retry = existing && existing->status == RunStatus::kFailed;
    if (existing && existing->status != RunStatus::kRunning &&
        existing->status != RunStatus::kCancelled && existing->status != RunStatus::kStopped &&
        !((extend || retry) && selected && !o.report_only && !stopped)) {
      s = *existing;  // finished earlier: the table is resumable
    } else if (o.report_only || !selected || stopped) {
      results.push_back(UnfinishedRow(row, dir, budget, existing ? &*existing : nullptr,
                                      existing ? "unfinished (resumable)" : "not run"));
      return results[0];
    } else {
      auto loop = existing ? AroLoop::Open(dir) : AroLoop::Create(dir, config, llm);
      if (loop && extend) {
        if (Status extended = (*loop)->ExtendIterations(config.iterations); !extended)
          loop = Error{extended.error()};
      }
      // an unfinished run goes on with the steps asked for now, if more
      if (loop && existing && existing->status != RunStatus::kNotSatisfied) {
        if (Status raised = (*loop)->ExtendSteps(config.steps); !raised)
          loop = Error{raised.error()};
      }
      if (loop && existing && o.move_backend) {
        if (Status moved = (*loop)->SetBackend(config.backend, config.slurm); !moved)
          loop = Error{moved.error()};
      }
      if (!loop) {
        results.push_back({{"robot", row.robot}, {"task", row.task}, {"run", dir}, {"error", loop.error()}});
        return results[0];
      }
      opening.unlock();
      s = t.run(**loop);
      // run.json holds the wall time of every session of the run
      auto recorded = ReadRunSummary(dir);
      if (s.status == RunStatus::kStopped || s.status == RunStatus::kCancelled) {
        results.push_back(UnfinishedRow(row, dir, budget, recorded ? &*recorded : nullptr,
                                        "stopped (resumable)"));
        t.stopped.store(true);
        return results[0];
      }
      if (recorded) s.wall_s = recorded->wall_s;
    }
    nlohmann::json first = nullptr;
    if (!s.iterations.empty()) first = IterationResult(s.iterations.front());
    results.push_back({{"robot", row.robot},
                       {"task", row.task},
                       {"run", dir},
                       {"budget",
                        {{"steps", s.config.steps},
                         {"candidates", s.config.candidates},
                         {"iterations", s.config.iterations}}},
                       {"status", RunStatusName(s.status)},
                       {"success", s.status == RunStatus::kSatisfied},
                       {"first_iteration", first},
                       {"final", {{"task_score", s.best_score}, {"iteration", s.best_iteration}}},
                       {"iterations", s.iterations.size()},
                       {"wall_s", s.wall_s},
                       {"tokens", s.prompt_tokens + s.completion_tokens},
                       {"message", s.message}});
    AddRunTimes(dir, &results[0]);
  }
  return results[0];
}

}  // namespace

nlohmann::json RunTaskTable(const std::vector<TaskRow>& rows, const TaskTableOptions& o,
                            const LlmSettings& llm, const RunRowFunction& run) {
  TableRun t(rows, o, llm, run);
  std::vector<nlohmann::json> out(rows.size());
  std::atomic<size_t> next{0};
  auto work = [&] {
    for (size_t i; (i = next.fetch_add(1)) < rows.size();) out[i] = RunRow(t, i);
  };
  const int threads = std::clamp<int>(o.parallel_rows, 1, static_cast<int>(std::max<size_t>(rows.size(), 1)));
  if (threads == 1) {
    work();
  } else {
    std::vector<std::thread> pool;
    for (int k = 0; k < threads; ++k) pool.emplace_back(work);
    for (auto& th : pool) th.join();
  }
  nlohmann::json results = nlohmann::json::array();
  for (auto& r : out) results.push_back(std::move(r));
  return results;
}

double TableElapsedSeconds(const nlohmann::json& rows) {
  auto parse = [](const std::string& iso) -> std::optional<std::time_t> {
    std::tm tm{};
    if (strptime(iso.c_str(), "%Y-%m-%dT%H:%M:%SZ", &tm) == nullptr) return std::nullopt;
    return timegm(&tm);
  };
  std::optional<std::time_t> first, last;
  for (const auto& r : rows) {
    auto a = parse(r.value("started", "")), b = parse(r.value("finished", ""));
    if (!a || !b) continue;
    first = first ? std::min(*first, *a) : *a;
    last = last ? std::max(*last, *b) : *b;
  }
  return first ? static_cast<double>(*last - *first) : 0.0;
}

//-----------------------------------------------------------------------------
// [SECTION] Markdown
//-----------------------------------------------------------------------------

std::string TaskMarkdown(const nlohmann::json& results) {
  std::string md =
      "| robot | task | reward generation (iteration 1) | ARO output (final) | iterations | budget "
      "| wall time | "
      "tokens |\n"
      "|---|---|---|---|---|---|---|---|\n";
  double total = 0;
  int ok = 0;
  for (const auto& r : results) {
    total += r.value("wall_s", 0.0);
    ok += r.value("success", false) ? 1 : 0;
    std::string budget = "-";
    if (r.contains("budget") && r["budget"].is_object()) {
      const auto& b = r["budget"];
      budget = fmt::format("{} x {} x {}k", b.value("iterations", 0), b.value("candidates", 0),
                           b.value("steps", 0LL) / 1000);
    }
    md += fmt::format("| {} | {} | {} | {} | {} | {} | {:.0f} s | {} |\n", r.value("robot", ""),
                      r.value("task", ""), Cell(r, true), Cell(r, false), r.value("iterations", 0),
                      budget, r.value("wall_s", 0.0), r.value("tokens", 0));
  }
  md += fmt::format(
      "\nBudget: most iterations x reward candidates per iteration x SAC env steps per candidate.\n"
      "{} of {} tasks succeeded; total wall time {:.0f} s ({:.1f} min); elapsed from the first "
      "run's start to the last one's finish {:.0f} s ({:.1f} h).\n",
      ok, results.size(), total, total / 60, TableElapsedSeconds(results),
      TableElapsedSeconds(results) / 3600);
  return md;
}

// the layout of the method's basic-results table
std::string BasicTableMarkdown(const nlohmann::json& results) {
  auto find = [&](const std::string& robot, const std::string& kind) -> std::string {
    for (const auto& r : results) {
      if (r.value("robot", "") != robot) continue;
      std::string task = r.value("task", "");
      std::string lower;
      for (char ch : task) lower += static_cast<char>(std::tolower(ch));
      bool match = (kind == "stand" && lower.find("still") != std::string::npos) ||
                   (kind == "forward" && lower.find("forward") != std::string::npos) ||
                   (kind == "backward" && lower.find("backward") != std::string::npos);
      if (match) return Cell(r, false);
    }
    return "-";
  };
  std::string md = "| skill | Humanoid | Hopper | HalfCheetah |\n|---|---|---|---|\n";
  for (auto [label, kind] : std::vector<std::pair<std::string, std::string>>{
           {"Stand still", "stand"}, {"Move forward", "forward"}, {"Move backward", "backward"}})
    md += fmt::format("| {} | {} | {} | {} |\n", label, find("humanoid", kind), find("hopper", kind),
                      find("half_cheetah", kind));
  return md;
}

}  // namespace aro
