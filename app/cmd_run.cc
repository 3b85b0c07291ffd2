// `aro run`, `aro resume`, `aro report`, `aro bench tasks` and `aro bench
// basic`: the batch front end of the loop (status lines, Ctrl-C, tables).
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>
#include <thread>

#include <fmt/format.h>

#include "app/command.h"
#include "app/llm_options.h"
#include "app/worker_options.h"
#include "core/common/fs.h"
#include "core/common/paths.h"
#include "core/loop/loop.h"
#include "core/loop/progress.h"
#include "core/loop/task_table.h"
#include "core/protocol/worker_messages.h"
#include "core/report/html_report.h"
#include "core/sim/robot.h"
#ifdef ARO_HAVE_GUI
#include "ui/app.h"
#endif

namespace aro {
namespace {

namespace fs = std::filesystem;

// the loops this process runs (bench rows may run several at once)
constexpr int kMaxLoops = 64;
std::atomic<AroLoop*> g_running_loops[kMaxLoops];

std::atomic<int> g_interrupts{0};

void OnInterrupt(int) {
  // async-signal-safe: an atomic store and write(2); the loop stops at its
  // next safe point, after the training workers wrote their checkpoints
  if (g_interrupts.fetch_add(1) > 0) {
    // a second Ctrl-C: quit now, as kill -9 would (workers die with us;
    // resume repeats the steps since their last periodic checkpoint)
    _exit(130);
  }
  static const char kMessage[] =
      "\nstopping: training workers save a checkpoint first (Ctrl-C again to quit at once)\n";
  (void)!write(2, kMessage, sizeof(kMessage) - 1);
  for (auto& slot : g_running_loops)
    if (AroLoop* loop = slot.load()) loop->RequestStop();
}

// Ctrl-C stops every loop of this process while one runs: the handler is
// installed by the first and restored after the last.
class InterruptScope {
 public:
  explicit InterruptScope(AroLoop* loop) {
    std::lock_guard<std::mutex> lock(mutex_);
    for (auto& s : g_running_loops) {
      AroLoop* none = nullptr;
      if (s.compare_exchange_strong(none, loop)) {
        slot_ = &s;
        break;
      }
    }
    if (count_++ > 0) return;
    g_interrupts.store(0);
    struct sigaction sa {};
    sa.sa_handler = OnInterrupt;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, &old_int_);
    sigaction(SIGTERM, &sa, &old_term_);
  }
  ~InterruptScope() {
    std::lock_guard<std::mutex> lock(mutex_);
    if (slot_ != nullptr) slot_->store(nullptr);
    if (--count_ > 0) return;
    sigaction(SIGINT, &old_int_, nullptr);
    sigaction(SIGTERM, &old_term_, nullptr);
  }

 private:
  std::atomic<AroLoop*>* slot_ = nullptr;
  static inline std::mutex mutex_;
  static inline int count_ = 0;
  static inline struct sigaction old_int_ {}, old_term_ {};
};

std::string DefaultRunDir(const std::string& robot, const std::string& task) {
  std::time_t t = std::time(nullptr);
  char stamp[32];
  std::strftime(stamp, sizeof(stamp), "%Y%m%d-%H%M%S", std::localtime(&t));
  std::string words;
  int count = 0;
  std::string word;
  auto flush = [&] {
    if (!word.empty() && count < 5) {
      words += (words.empty() ? "" : "-") + word;
      ++count;
    }
    word.clear();
  };
  for (char ch : task) {
    if (std::isalnum(static_cast<unsigned char>(ch))) word += static_cast<char>(std::tolower(ch));
    else flush();
  }
  flush();
  std::string name = fs::path(robot).stem().string();
  return fmt::format("runs/{}-{}-{}", stamp, name, words.empty() ? "task" : words);
}

// One live status line per stage; a progress bar with ETA during training.
class StatusPrinter {
 public:
  // `prefix` starts every line (bench rows that run at once); no live bar then
  explicit StatusPrinter(long long total_steps, std::string prefix = "")
      : total_(total_steps), tty_(prefix.empty() && isatty(2)), prefix_(std::move(prefix)) {}

  void OnEvent(const Event& e) {
    std::lock_guard<std::mutex> lock(mutex_);
    switch (e.type) {
      case EventType::kStageStarted:
        Line(fmt::format("iter {} {}{}", e.iteration, Stage(e.stage),
                         e.candidate >= 0 ? fmt::format(" (candidate {})", e.candidate) : ""));
        if (e.stage == "train") progress_.Start(total_, e);
        break;
      case EventType::kCodeChecked: {
        bool ok = e.data.value("ok", false);
        CodeKind kind = CodeKind::kEval;
        Line(fmt::format("iter {} {} candidate {} attempt {}: {}", e.iteration,
                         ParseCodeKind(e.data.value("kind", ""), &kind) && kind == CodeKind::kReward
                             ? "reward"
                             : "evaluation",
                         std::max(e.candidate, 0), e.data.value("attempt", 0),
                         ok ? "compiled and smoke-tested" : "failed at " + e.data.value("stage", "") + ": " + FirstLine(e.text)));
        break;
      }
      case EventType::kTrainingProgress: {
        progress_.Update(e);
        long long done = progress_.done(), total = progress_.total();
        double rate = progress_.steps_per_s();
        auto eta_s = progress_.eta_s();
        std::string eta = eta_s ? Duration(*eta_s) : std::string("-");
        if (tty_ && e.time - last_bar_ > 0.25) {
          last_bar_ = e.time;
          int width = 30;
          int filled = total > 0 ? static_cast<int>(width * done / total) : 0;
          std::fprintf(stderr, "\r  training [%s%s] %lld/%lld steps  %.0f steps/s  ETA %s   ",
                       std::string(filled, '#').c_str(), std::string(width - filled, '.').c_str(),
                       done, total, rate, eta.c_str());
          bar_ = true;
        } else if (!tty_ && e.time - last_bar_ > 30) {
          last_bar_ = e.time;
          Line(fmt::format("  training {}/{} steps, {:.0f} steps/s, ETA {}", done, total, rate,
                           eta));
        }
        break;
      }
      case EventType::kTrainingRecord: {
        auto data = TrainingEventFromJson(e.data);
        if (!data) break;
        if (const auto* cut = std::get_if<CutNotice>(&*data)) {
          Line(fmt::format("  candidate {} {}", e.candidate, cut->reason));
          break;
        }
        const WorkerMessage& m = std::get<WorkerMessage>(*data);
        if (const auto* eval = std::get_if<EvalRecord>(&m))
          Line(fmt::format("  candidate {} eval at {} steps: return {:.1f}{}", e.candidate,
                           eval->step, eval->mean_return,
                           std::isfinite(eval->task_score)
                               ? fmt::format(", task_score {:.3f}", eval->task_score)
                               : ""));
        else if (std::holds_alternative<WarmStartMessage>(m))
          // the worker's message with the job's source: a WarmStartRecord's keys
          Line(fmt::format("  candidate {} {}", e.candidate, WarmStartRecord::FromJson(e.data).Describe()));
        break;
      }
      case EventType::kCandidateStatus: {
        const CandidateState state = CandidateState::FromJson(e.data);
        if (state.status == CandidateStatus::kFailed)
          Line(fmt::format("iter {} candidate {} FAILED: {}", e.iteration, e.candidate, FirstLine(e.text)));
        else if (state.status == CandidateStatus::kEvaluated)
          Line(fmt::format("iter {} candidate {} task_score {:.3f}", e.iteration, e.candidate,
                           state.task_score));
        else if (state.status == CandidateStatus::kTrained)
          Line(fmt::format("iter {} candidate {} trained", e.iteration, e.candidate));
        break;
      }
      case EventType::kVerdict:
        Line(fmt::format("iter {} verdict: {} ({})", e.iteration,
                         e.data.value("satisfied", false) ? "SATISFIED" : "not satisfied", FirstLine(e.text)));
        break;
      case EventType::kError:
        Line(fmt::format("error: {}", e.text));
        break;
      case EventType::kWorkerJob: {
        // a Slurm job's way through the queue: submitted, pending, running
        std::string reason = e.data.value("reason", "");
        int submission = e.data.value("submission", 1);
        Line(fmt::format("iter {} candidate {} {} job {} {}{}{}", e.iteration, e.candidate,
                         e.data.value("work", "worker"), e.data.value("job_id", ""),
                         e.data.value("state", ""), reason.empty() ? "" : " (" + reason + ")",
                         submission > 1 ? fmt::format(", resubmission {}", submission - 1) : ""));
        break;
      }
      case EventType::kPaused:
        Line("paused");
        break;
      case EventType::kResumed:
        Line("resumed");
        break;
      default:
        break;
    }
  }

 private:
  static std::string Stage(const std::string& s) {
    static const std::map<std::string, std::string> names = {
        {"ee", "EE: environment description"}, {"rfg", "RFG: reward candidates"},
        {"train", "training"}, {"efg", "EFG: evaluation function"}, {"evaluate", "evaluation"},
        {"render", "rendering video"}, {"pe", "PE: judging"}};
    auto it = names.find(s);
    return it == names.end() ? s : it->second;
  }
  static std::string FirstLine(const std::string& s) {
    std::string line = s.substr(0, s.find('\n'));
    return line.size() > 160 ? line.substr(0, 157) + "..." : line;
  }
  static std::string Duration(double s) {
    int t = static_cast<int>(s);
    return t >= 3600 ? fmt::format("{}h{:02d}m", t / 3600, (t / 60) % 60) : fmt::format("{}m{:02d}s", t / 60, t % 60);
  }
  void Line(const std::string& text) {
    if (bar_) std::fprintf(stderr, "\n");
    bar_ = false;
    std::fprintf(stderr, "%s%s\n", prefix_.c_str(), text.c_str());
  }

  std::mutex mutex_;
  long long total_;
  bool tty_;
  std::string prefix_;
  bool bar_ = false;
  double last_bar_ = -1e9;
  TrainingProgress progress_;
};

void PrintSummaryTable(const RunSummary& s, const std::string& run_dir) {
  std::printf("\n%-5s %-40s %-10s %-14s\n", "iter", "candidates (status:score)", "best", "verdict");
  for (const auto& it : s.iterations) {
    std::string cands;
    for (const auto& c : it.candidates)
      cands += fmt::format("{}{}:{}", cands.empty() ? "" : " ",
                           c.status == CandidateStatus::kEvaluated ? "ok" : CandidateStatusName(c.status),
                           ScoreText(c.task_score));
    std::printf("%-5d %-40s %-10s %-14s\n", it.iteration, cands.c_str(), ScoreText(it.best_score).c_str(),
                !it.judged ? "not judged" : it.satisfied ? "satisfied" : "not satisfied");
  }
  // for people: "not satisfied" (files and --json keep the name, not_satisfied)
  std::string status = RunStatusName(s.status);
  std::replace(status.begin(), status.end(), '_', ' ');
  std::printf("\nstatus:      %s\n", status.c_str());
  if (s.status == RunStatus::kStopped) std::printf("resume:      aro resume %s\n", run_dir.c_str());
  if (s.best_iteration >= 0) {
    std::printf("best:        iteration %d candidate %d, task_score %.3f\n", s.best_iteration,
                s.best_candidate, s.best_score);
    std::printf("best policy: %s\n", s.best_policy.c_str());
    const std::string video = RunStore(run_dir).paths().video(s.best_iteration, s.best_candidate);
    if (FileExists(video)) std::printf("best video:  %s\n", video.c_str());
    if (auto metrics = RunStore(run_dir).ReadMetrics(s.best_iteration, s.best_candidate)) {
      std::printf("\nbest metrics over %zu evaluation episodes:\n", metrics->episodes.size());
      std::printf("  %-24s %10s %10s %10s %10s\n", "metric", "mean", "std", "min", "max");
      for (const auto& [name, a] : metrics->metrics)
        std::printf("  %-24s %10.4g %10.4g %10.4g %10.4g\n", name.c_str(), a.mean, a.std, a.min,
                    a.max);
      if (metrics->physics_facts)
        std::printf("\nphysics facts (measured by aro from the same episodes):\n%s",
                    metrics->physics_facts->Describe().c_str());
      std::printf("\n");
    }
  }
  std::printf("run:         %s\n", run_dir.c_str());
  std::printf("wall time:   %.1f s\n", s.wall_s);
  std::printf("LLM tokens:  %d prompt + %d completion", s.prompt_tokens, s.completion_tokens);
  if (s.cost_usd > 0) std::printf(" (%.4f USD)", s.cost_usd);
  std::printf("\n");
  if (!s.message.empty()) std::printf("message:     %s\n", s.message.c_str());
}

nlohmann::json SummaryToJson(const RunSummary& s, const std::string& run_dir) {
  const RunStore store(run_dir);
  nlohmann::json its = nlohmann::json::array();
  for (const auto& it : s.iterations) {
    nlohmann::json cands = nlohmann::json::array();
    for (const auto& c : it.candidates) {
      auto metrics = store.ReadMetrics(it.iteration, c.candidate);
      cands.push_back({{"candidate", c.candidate}, {"status", CandidateStatusName(c.status)}, {"reason", c.reason},
                       {"task_score", c.task_score},
                       {"metrics", metrics ? metrics->MetricsJson() : nlohmann::json(nullptr)}});
    }
    its.push_back({{"iteration", it.iteration}, {"candidates", cands}, {"best_candidate", it.best_candidate},
                   {"best_score", it.best_score}, {"satisfied", it.satisfied}, {"analysis", it.analysis},
                   {"suggestions", it.suggestions}, {"wall_s", it.wall_s}});
  }
  return {{"run", run_dir},
          {"status", RunStatusName(s.status)},
          {"robot", s.config.robot},
          {"task", s.config.task},
          {"budget", {{"iterations", s.config.iterations}, {"candidates", s.config.candidates},
                      {"steps", s.config.steps}, {"eval_episodes", s.config.eval_episodes}}},
          {"iterations", its},
          {"best", {{"iteration", s.best_iteration}, {"candidate", s.best_candidate},
                    {"task_score", s.best_score}, {"dir", s.best_dir}}},
          {"wall_s", s.wall_s},
          {"tokens", {{"prompt", s.prompt_tokens}, {"completion", s.completion_tokens}}},
          {"message", s.message}};
}

int ExitCodeFor(const RunSummary& s) {
  switch (s.status) {
    case RunStatus::kSatisfied: return 0;
    case RunStatus::kFailed: return 3;
    default: return 1;  // not satisfied, or stopped (resumable)
  }
}

// Runs a loop in this thread with the batch status printer and Ctrl-C.
RunSummary RunLoopInBatch(AroLoop& loop, bool quiet, const std::string& prefix = "") {
  StatusPrinter printer(loop.config().steps, prefix);
  if (!quiet) loop.events().Subscribe([&printer](const Event& e) { printer.OnEvent(e); });
  RunSummary summary;
  {
    InterruptScope interrupts(&loop);
    summary = loop.Run();
  }
  if (summary.status == RunStatus::kStopped || summary.status == RunStatus::kCancelled)
    std::fprintf(stderr, "%s; continue with: aro resume %s\n", RunStatusName(summary.status),
                 loop.run_dir().c_str());
  return summary;
}

struct RunOptions {
  RunConfig config;
  std::string out;
  bool no_gui = false;
  bool quiet = false;
  bool no_render = false;
  LlmOverrides llm;
  WorkerOverrides workers;
};

void AddBudgetOptions(CLI::App* cmd, RunConfig* c) {
  cmd->add_option("--iterations", c->iterations, "Most ARO iterations")
      ->check(CLI::Range(1, 100))
      ->capture_default_str();
  cmd->add_option("--steps", c->steps, "SAC env steps per reward candidate")
      ->check(CLI::Range(100LL, 100000000LL))
      ->capture_default_str();
  cmd->add_option("--candidates", c->candidates, "Reward candidates per iteration (K)")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  cmd->add_option("--jobs", c->jobs, "Training workers at once (J; default: the number of cores)")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  cmd->add_option("--eval-episodes", c->eval_episodes, "Deterministic evaluation episodes per candidate (R)")
      ->check(CLI::Range(1, 100))
      ->capture_default_str();
  cmd->add_option("--repair-attempts", c->repair_attempts, "Attempts per generated function (N)")
      ->check(CLI::Range(1, 20))
      ->capture_default_str();
  cmd->add_option("--seed", c->seed, "Seed of training and evaluation")->capture_default_str();
  cmd->add_option("--sac", c->sac_overrides, "SAC setting key=value (repeatable), e.g. --sac learning_starts=5000");
  cmd->add_option("--train-timeout", c->train_timeout_s,
                  "Wall-clock limit per training worker, s (0: 600 + --steps/15)")
      ->capture_default_str();
  cmd->add_flag_callback(
      "--no-keyframes-to-pe", [c] { c->keyframes_to_pe = false; },
      "Send the judge (PE) no keyframe images (for text-only models; a server that rejects "
      "images is also retried without them)");
  cmd->add_option("--stop-after-successes", c->stop_after_successes,
                  "Stop a candidate's training once every episode of N periodic evaluations in a "
                  "row did the task (0: never; it trains its whole budget unless it is cut)")
      ->check(CLI::Range(0, 1000))
      ->capture_default_str();
  cmd->add_option_function<std::string>(
         "--warm-start",
         [c](const std::string& name) { c->warm_start = ParseWarmStartMode(name).value(); },
         "From the second iteration on, start candidates from the best agent so far with its "
         "replay buffer relabeled under the new reward (best; its last agent when its best "
         "is the one it inherited), or from scratch (none)")
      ->check(CLI::IsMember({WarmStartModeName(WarmStartMode::kBest),
                             WarmStartModeName(WarmStartMode::kNone)}))
      ->default_str(WarmStartModeName(c->warm_start));
  cmd->add_option("--refine-steps", c->refine_steps,
                  "Env steps of a warm-started candidate (0: a third of --steps)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option(
         "--fresh-candidates", c->fresh_candidates,
         "Train this many of each iteration's candidates (the first ones) from scratch with the "
         "full --steps, even when the others are warm-started")
      ->check(CLI::Range(0, 64))
      ->capture_default_str();
  cmd->add_option("--cut-patience", c->cut_patience,
                  "Cut a candidate whose task_score has not improved for this share of its budget while "
                  "another leads it by --cut-margin (0: never cut)")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  cmd->add_option("--cut-margin", c->cut_margin,
                  "The task_score lead that counts as clearly ahead for --cut-patience")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  cmd->add_flag_callback(
      "--last-policy", [c] { c->best_checkpoint = false; },
      "Evaluate each candidate's last policy, not its best periodic-evaluation one (policy_best.bin)");
}

void SetUpRun(CLI::App& root, CommandContext& context) {
  auto* cmd = root.add_subcommand("run", "Run the ARO loop: from a task sentence to a trained, judged policy");
  auto* o = new RunOptions();
  o->config.jobs = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  cmd->add_option("--robot", o->config.robot, "Registered robot or MJCF file")->required();
  cmd->add_option("--task", o->config.task, "The task, in one sentence")->required();
  cmd->add_option("--out", o->out, "Run directory (default runs/<time>-<robot>-<task words>)");
  cmd->add_flag("--no-gui", o->no_gui, "Batch mode: status lines on stderr, summary on stdout (the default when there is no display)");
  cmd->add_flag("--quiet", o->quiet, "No status lines");
  cmd->add_flag("--no-render", o->no_render, "Skip videos and keyframes");
  AddBudgetOptions(cmd, &o->config);
  AddWorkerOptions(cmd, &o->workers);
  AddLlmOptions(cmd, &o->llm);
  cmd->footer(
      "Exit code: 0 satisfied, 1 not satisfied (or stopped: resumable with `aro resume`), "
      "2 usage or input error, 3 the run failed (for example the LLM could not be reached).");
  cmd->callback([&context, o] {
    auto llm = ResolveLlmOptions(o->llm);
    if (!llm) {
      std::fprintf(stderr, "aro run: %s\n", llm.error().c_str());
      context.exit_code = 2;
      return;
    }
    o->config.render = !o->no_render;
    if (Status s = ResolveWorkerOptions(o->workers, o->llm, /*use_file=*/true, &o->config); !s) {
      std::fprintf(stderr, "aro run: %s\n", s.error().c_str());
      context.exit_code = 2;
      return;
    }
    std::string dir = o->out.empty() ? DefaultRunDir(o->config.robot, o->config.task) : o->out;
    auto loop = AroLoop::Create(dir, o->config, *llm);
    if (!loop) {
      std::fprintf(stderr, "aro run: %s\n", loop.error().c_str());
      context.exit_code = 2;
      return;
    }
    std::fprintf(stderr, "run directory: %s\n", dir.c_str());
#ifdef ARO_HAVE_GUI
    // without --no-gui, and with a display, the workbench runs the loop live
    const char* display = std::getenv("DISPLAY");
    const char* wayland = std::getenv("WAYLAND_DISPLAY");
    if (!o->no_gui && ((display && *display) || (wayland && *wayland))) {
      loop->reset();  // the workbench continues the run from its directory
      GuiOptions gui;
      gui.run_dir = dir;
      gui.run_loop = true;
      int rc = RunGui(gui);
      if (rc != 0) {
        context.exit_code = rc;
        return;
      }
      auto s = ReadRunSummary(dir);
      if (s) PrintSummaryTable(*s, dir);
      context.exit_code = s ? ExitCodeFor(*s) : 3;
      return;
    }
#endif
    RunSummary s = RunLoopInBatch(**loop, o->quiet);
    PrintSummaryTable(s, dir);
    context.exit_code = ExitCodeFor(s);
  });
}

void SetUpResume(CLI::App& root, CommandContext& context) {
  auto* cmd = root.add_subcommand("resume", "Continue a stopped or killed run without redoing finished stages");
  auto* dir = new std::string();
  auto* quiet = new bool(false);
  auto* llm = new LlmOverrides();
  auto* iterations = new int(0);
  auto* steps = new long long(0);
  cmd->add_option("run", *dir, "Run directory")->required();
  cmd->add_flag("--quiet", *quiet, "No status lines");
  auto* no_gui = new bool(false);
  cmd->add_flag("--no-gui", *no_gui,
                "Accepted as `aro run` takes it: resume always runs in batch mode (the "
                "workbench's New run > Continue here drives a run in the window)");
  cmd->add_option("--iterations", *iterations,
                  "Raise the most iterations: a run that ended not satisfied goes on")
      ->check(CLI::Range(1, 1000));
  cmd->add_option("--steps", *steps,
                  "Raise the SAC steps per candidate: candidates still training continue to it")
      ->check(CLI::Range(100LL, 100000000LL));
  auto* workers = new WorkerOverrides();
  auto* worker_flags = new CLI::App();
  AddWorkerOptions(cmd, workers);
  AddWorkerOptions(worker_flags, workers);  // only to know their names
  AddLlmOptions(cmd, llm);
  cmd->callback([&context, dir, quiet, llm, cmd, iterations, steps, workers, worker_flags] {
    std::unique_ptr<LlmSettings> override_settings;
    // LLM flags given on the command line replace the recorded ones
    bool any_flag = false;
    for (const auto* opt : cmd->get_options()) {
      const std::string& name = opt->get_name();
      if (opt->count() > 0 && name != "run" && name != "--quiet" && name != "--no-gui" &&
          name != "--iterations" && name != "--steps" &&
          worker_flags->get_option_no_throw(name) == nullptr)
        any_flag = true;
    }
    if (any_flag) {
      auto resolved = ResolveLlmOptions(*llm);
      if (!resolved) {
        std::fprintf(stderr, "aro resume: %s\n", resolved.error().c_str());
        context.exit_code = 2;
        return;
      }
      override_settings = std::make_unique<LlmSettings>(*resolved);
    }
    auto loop = AroLoop::Open(*dir, override_settings.get());
    if (!loop) {
      std::fprintf(stderr, "aro resume: %s\n", loop.error().c_str());
      context.exit_code = 2;
      return;
    }
    // a finished run has nothing to resume unless more iterations are asked
    // for; say so, and how to go on, instead of running nothing
    if (auto recorded = ReadRunSummary(*dir);
        recorded && (recorded->status == RunStatus::kSatisfied ||
                     recorded->status == RunStatus::kNotSatisfied) &&
        *iterations <= recorded->config.iterations) {
      const bool satisfied = recorded->status == RunStatus::kSatisfied;
      std::fprintf(stderr, "aro resume: nothing left to do: the run ended %s after %zu iteration(s)",
                   RunStatusName(recorded->status), recorded->iterations.size());
      if (!satisfied)
        std::fprintf(stderr, "; continue it with `aro resume %s --iterations %d`", dir->c_str(),
                     recorded->config.iterations + 1);
      if (*steps > 0)
        std::fprintf(stderr, " (--steps applies to candidates still training and to later "
                             "iterations: it takes effect with --iterations)");
      std::fprintf(stderr, "\n");
      PrintSummaryTable(*recorded, *dir);
      context.exit_code = ExitCodeFor(*recorded);
      return;
    }
    Status extended = (*loop)->ExtendIterations(*iterations);
    if (extended) extended = (*loop)->ExtendSteps(*steps);
    // worker flags move the run (a recorded backend is kept otherwise)
    if (extended && workers->any()) {
      RunConfig config = (*loop)->config();
      extended = ResolveWorkerOptions(*workers, *llm, /*use_file=*/false, &config);
      if (extended) extended = (*loop)->SetBackend(config.backend, config.slurm);
    }
    if (!extended) {
      std::fprintf(stderr, "aro resume: %s\n", extended.error().c_str());
      context.exit_code = 2;
      return;
    }
    RunSummary s = RunLoopInBatch(**loop, *quiet);
    PrintSummaryTable(s, *dir);
    context.exit_code = ExitCodeFor(s);
  });
}

void SetUpReport(CLI::App& root, CommandContext& context) {
  auto* cmd = root.add_subcommand("report", "Print the per-iteration table of a run");
  auto* dir = new std::string();
  auto* json = new bool(false);
  auto* html = new HtmlReportOptions();
  cmd->add_option("run", *dir, "Run directory")->required();
  cmd->add_flag("--json", *json, "JSON instead of a table");
  cmd->add_option("--html", html->out_file,
                  "Also write one self-contained HTML page of the run to FILE (opens offline)");
  cmd->add_flag("--embed-video", html->embed_video,
                "With --html: put the videos inside the page instead of linking them");
  cmd->callback([&context, dir, json, html] {
    auto s = ReadRunSummary(*dir);
    if (!s) {
      std::fprintf(stderr, "aro report: %s\n", s.error().c_str());
      context.exit_code = 2;
      return;
    }
    if (!html->out_file.empty()) {
      auto page = RunReportHtml(RunStore(*dir), *html);
      Status written = page ? WriteFileAtomic(html->out_file, *page) : Status(MakeError(page.error()));
      if (!written) {
        std::fprintf(stderr, "aro report: %s\n", written.error().c_str());
        context.exit_code = 2;
        return;
      }
      std::fprintf(stderr, "aro report: wrote %s\n", html->out_file.c_str());
    }
    if (*json) std::printf("%s\n", SummaryToJson(*s, *dir).dump(2).c_str());
    else PrintSummaryTable(*s, *dir);
  });
}

// how long ago `t` was, in the largest whole unit
std::string Age(fs::file_time_type t) {
  auto s = std::chrono::duration_cast<std::chrono::seconds>(fs::file_time_type::clock::now() - t).count();
  if (s < 120) return fmt::format("{} s", s);
  if (s < 7200) return fmt::format("{} min", s / 60);
  if (s < 172800) return fmt::format("{} h", s / 3600);
  return fmt::format("{} d", s / 86400);
}

void SetUpRuns(CLI::App& root, CommandContext& context) {
  auto* cmd = root.add_subcommand("runs", "List the runs in a folder: robot, task, status, best score, age");
  auto* dir = new std::string("runs");
  auto* json = new bool(false);
  cmd->add_option("dir", *dir, "Folder of run directories")->capture_default_str();
  cmd->add_flag("--json", *json, "JSON instead of a table");
  cmd->callback([&context, dir, json] {
    std::error_code ec;
    if (!fs::is_directory(*dir, ec)) {
      std::fprintf(stderr, "aro runs: no such folder: %s\n", dir->c_str());
      context.exit_code = 2;
      return;
    }
    struct Row {
      std::string dir;
      RunSummary summary;
      std::string task;
      fs::file_time_type updated;
    };
    std::vector<Row> rows;
    // runs in subfolders too (a bench table's rows, runs/gui/...), three
    // levels down at most; a run's own folders hold no runs
    constexpr int kMostDepth = 3;
    for (auto it = fs::recursive_directory_iterator(*dir, ec);
         !ec && it != fs::recursive_directory_iterator(); it.increment(ec)) {
      if (!it->is_directory(ec)) continue;
      const RunStore store(it->path().string());
      if (!FileExists(store.paths().run_json())) {
        if (it.depth() + 1 >= kMostDepth) it.disable_recursion_pending();
        continue;
      }
      it.disable_recursion_pending();
      auto run = store.ReadRun();
      auto summary = store.Summarize();
      if (!run || !summary) continue;
      rows.push_back({it->path().string(), *summary, run->task,
                      fs::last_write_time(store.paths().run_json(), ec)});
    }
    std::sort(rows.begin(), rows.end(), [](const Row& a, const Row& b) { return a.updated < b.updated; });
    if (*json) {
      nlohmann::json out = nlohmann::json::array();
      for (const Row& r : rows)
        out.push_back({{"run", r.dir}, {"robot", r.summary.config.robot}, {"task", r.task},
                       {"status", RunStatusName(r.summary.status)}, {"best_score", r.summary.best_score},
                       {"iterations", r.summary.iterations.size()}, {"age", Age(r.updated)}});
      std::printf("%s\n", out.dump(2).c_str());
      return;
    }
    std::printf("%-44s %-14s %-14s %6s %5s %8s  %s\n", "run", "robot", "status", "best", "iter", "age", "task");
    for (const Row& r : rows)
      std::printf("%-44s %-14s %-14s %6s %5zu %8s  %s\n", r.dir.c_str(),
                  fs::path(r.summary.config.robot).stem().string().c_str(), RunStatusName(r.summary.status),
                  ScoreText(r.summary.best_score).c_str(), r.summary.iterations.size(), Age(r.updated).c_str(),
                  r.task.c_str());
    if (rows.empty()) std::printf("(no runs in %s)\n", dir->c_str());
  });
}

//-----------------------------------------------------------------------------
// benchmark tables
//-----------------------------------------------------------------------------

// each row's loop in the calling thread, with the status lines and Ctrl-C;
// rows that run at once prefix their lines with the row's folder number
RunRowFunction BatchRowRunner(bool quiet, bool parallel) {
  return [quiet, parallel](AroLoop& loop) {
    std::string prefix = parallel ? "[" + fs::path(loop.run_dir()).filename().string().substr(0, 2) + "] " : "";
    return RunLoopInBatch(loop, quiet, prefix);
  };
}

struct BenchOptions {
  std::string table;
  TaskTableOptions run;
  LlmOverrides llm;
  WorkerOverrides workers;
  bool quiet = false;
  std::string html;  // also the table as one HTML page
};

void AddTableOptions(CLI::App* cmd, BenchOptions* o) {
  AddWorkerOptions(cmd, &o->workers);
  cmd->add_option("--parallel-rows", o->run.parallel_rows,
                  "Rows whose loops run at once (each row's workers as jobs with --backend slurm)")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
}

// the table's rows, its LLM settings and where workers run; false after an error
bool ResolveTable(const char* name, const std::string& table, BenchOptions* o, LlmSettings* llm,
                  std::vector<TaskRow>* rows, CommandContext& context) {
  auto read = ReadTaskTable(table);
  auto resolved = ResolveLlmOptions(o->llm);
  Status workers = ResolveWorkerOptions(o->workers, o->llm, /*use_file=*/true, &o->run.budget);
  if (!read || !resolved || !workers) {
    std::fprintf(stderr, "aro bench %s: %s\n", name,
                 (!read ? read.error() : !resolved ? resolved.error() : workers.error()).c_str());
    context.exit_code = 2;
    return false;
  }
  *rows = std::move(read).value();
  *llm = std::move(resolved).value();
  o->run.move_backend = o->workers.any();
  return true;
}

void FinishBench(const nlohmann::json& results, const BenchOptions& o, bool basic, CommandContext& context) {
  std::string md = TaskMarkdown(results);
  if (basic) md = "## Basic tasks (method layout)\n\n" + BasicTableMarkdown(results) + "\n## Per task\n\n" + md;
  const std::string& out = o.run.out;
  Status written = WriteFileAtomic(out + "/report.md", md);
  if (written)
    written = WriteJsonAtomic(out + "/report.json",
                              {{"elapsed_s", TableElapsedSeconds(results)}, {"rows", results}});
  std::printf("%s\n", md.c_str());
  if (written)
    std::printf("report: %s/report.md, %s/report.json\n", out.c_str(), out.c_str());
  else
    std::fprintf(stderr, "aro bench: the report was not saved: %s\n", written.error().c_str());
  if (!o.html.empty()) {
    Status written = WriteFileAtomic(o.html, TaskTableHtml(results, basic ? "ARO basic tasks" : "ARO task table"));
    std::printf("%s\n", written ? ("html report: " + o.html).c_str() : written.error().c_str());
  }
  int ok = 0;
  for (const auto& r : results) ok += r.value("success", false) ? 1 : 0;
  std::printf("bench_tasks_succeeded=%d\nbench_tasks_total=%zu\n", ok, results.size());
  context.exit_code = ok == static_cast<int>(results.size()) ? 0 : 1;
  if (!written) context.exit_code = 3;
}

void SetUpBenchTasks(CLI::App& root, CommandContext& context) {
  auto* bench = GetOrAddGroup(root, "bench", "Benchmarks (not tests): speed and learning quality");
  auto* tasks = bench->add_subcommand("tasks", "Run every task of a robot<TAB>task table; Markdown and JSON report");
  auto* o = new BenchOptions();
  o->run.budget.jobs = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  tasks->add_option("table", o->table, "TSV file: robot<TAB>task[<TAB>...], optional header")->required();
  tasks->add_option(
      "--out", o->run.out,
      "Folder for the runs and the report (finished runs are reused, failed ones resumed)");
  tasks->add_flag("--quiet", o->quiet, "No status lines");
  tasks->add_flag("--report-only", o->run.report_only, "Report the runs in --out without starting any");
  tasks->add_option("--html", o->html, "Also write the table as one HTML page with a thumbnail per row");
  tasks->add_option("--robot", o->run.only_robots,
                    "Run only this robot's rows (repeatable); the others are reported as they are");
  tasks->add_flag("--no-render", o->run.no_render, "Skip videos and keyframes");
  AddBudgetOptions(tasks, &o->run.budget);
  AddTableOptions(tasks, o);
  AddLlmOptions(tasks, &o->llm);
  tasks->callback([&context, o] {
    std::vector<TaskRow> rows;
    LlmSettings llm;
    if (!ResolveTable("tasks", o->table, o, &llm, &rows, context)) return;
    FinishBench(RunTaskTable(rows, o->run, llm, BatchRowRunner(o->quiet, o->run.parallel_rows > 1)), *o,
                false, context);
  });

  auto* basic = bench->add_subcommand(
      "basic", "The nine basic tasks (assets/tasks/basic.tsv) with documented budgets; the method's table");
  auto* b = new BenchOptions();
  b->run.out = "bench-results/basic";
  b->run.budget.jobs = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  b->run.budget.iterations = 3;
  b->run.budget.candidates = 2;
  // each robot's default is its registry entry's bench_steps
  auto* steps = new std::map<std::string, long long>();
  basic->add_option(
      "--out", b->run.out,
      "Folder for the runs and the report (finished runs are reused, failed ones resumed)");
  for (const RobotSpec& robot : RegisteredRobots()) {
    if (robot.bench_steps == 0) continue;  // not benchmarked
    std::string flag = robot.name;  // --half-cheetah-steps
    std::replace(flag.begin(), flag.end(), '_', '-');
    (*steps)[robot.name] = robot.bench_steps;
    basic->add_option("--" + flag + "-steps", (*steps)[robot.name],
                      "SAC steps per candidate for " + robot.name)
        ->capture_default_str();
  }
  basic->add_option("--iterations", b->run.budget.iterations, "Most ARO iterations per task")
      ->capture_default_str();
  basic->add_option("--candidates", b->run.budget.candidates, "Reward candidates per iteration")
      ->capture_default_str();
  basic->add_option("--jobs", b->run.budget.jobs, "Training workers at once")->capture_default_str();
  basic->add_flag("--quiet", b->quiet, "No status lines");
  basic->add_flag("--report-only", b->run.report_only, "Report the runs in --out without starting any");
  basic->add_option("--html", b->html, "Also write the table as one HTML page with a thumbnail per row");
  basic
      ->add_option("--robot", b->run.only_robots,
                   "Run only this robot's tasks (repeatable); the others are reported as they are")
      ->check(CLI::IsMember(RobotNames()));
  basic->add_flag("--no-render", b->run.no_render, "Skip videos and keyframes");
  AddTableOptions(basic, b);
  AddLlmOptions(basic, &b->llm);
  basic->callback([&context, b, steps] {
    b->run.steps_per_robot = *steps;
    std::vector<TaskRow> rows;
    LlmSettings llm;
    if (!ResolveTable("basic", AssetPath("tasks/basic.tsv"), b, &llm, &rows, context)) return;
    FinishBench(RunTaskTable(rows, b->run, llm, BatchRowRunner(b->quiet, b->run.parallel_rows > 1)), *b,
                true, context);
  });
}

ARO_REGISTER_COMMAND(20, SetUpRun);
ARO_REGISTER_COMMAND(21, SetUpResume);
ARO_REGISTER_COMMAND(22, SetUpReport);
ARO_REGISTER_COMMAND(23, SetUpRuns);
ARO_REGISTER_COMMAND(95, SetUpBenchTasks);

}  // namespace
}  // namespace aro
