// `aro train` and `aro bench sac`: SAC from the command line.
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "app/command.h"
#include "core/codegen/smoke.h"
#include "core/common/fs.h"
#include "core/loop/stages.h"
#include "core/loop/worker_pool.h"
#include "core/loop/workers.h"
#include "core/rl/policy.h"
#include "core/protocol/training_records.h"
#include "core/protocol/worker_messages.h"
#include "core/rl/sac_agent.h"
#include "core/rl/sac_config.h"
#include "core/rl/trainer.h"
#include "core/run/records.h"
#include "core/run/run_paths.h"
#include "core/sim/env.h"

namespace aro {
namespace {

// A trainer sharing the cores with others must not spin: OpenMP's default
// active wait collapsed SAC updates from ~104/s to 1-3/s here. libgomp
// reads OMP_WAIT_POLICY when it loads, so set it (and OPENBLAS_NUM_THREADS)
// and re-execute once, before anything runs. ARO_WORKER_ENV=0 opts out.
void EnsureWorkerEnvironment(int threads) {
  const char* done = std::getenv("ARO_WORKER_ENV");
  if (done != nullptr) return;
  bool change = false;
  if (std::getenv("OMP_WAIT_POLICY") == nullptr) setenv("OMP_WAIT_POLICY", "PASSIVE", 1), change = true;
  if (threads == 1 && std::getenv("OPENBLAS_NUM_THREADS") == nullptr)
    setenv("OPENBLAS_NUM_THREADS", "1", 1), change = true;
  setenv("ARO_WORKER_ENV", "1", 1);
  if (!change) return;
  std::ifstream in("/proc/self/cmdline", std::ios::binary);
  std::vector<std::string> args;
  std::string arg;
  while (std::getline(in, arg, '\0')) args.push_back(arg);
  if (args.empty()) return;
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  execv("/proc/self/exe", argv.data());
  // exec failed: carry on in this process
}

std::string Duration(double s) {
  if (!std::isfinite(s) || s < 0) return "?";
  int t = static_cast<int>(s + 0.5);
  char buf[32];
  if (t >= 3600)
    std::snprintf(buf, sizeof buf, "%dh%02dm", t / 3600, (t / 60) % 60);
  else
    std::snprintf(buf, sizeof buf, "%dm%02ds", t / 60, t % 60);
  return buf;
}

std::string Number(double v, const char* format = "%.1f") {
  if (!std::isfinite(v)) return "-";
  char buf[32];
  std::snprintf(buf, sizeof buf, format, v);
  return buf;
}

// The progress line and the summary of one training, from its records: the
// trainer's own in this process, or a training worker's messages.
class TrainProgress {
 public:
  TrainProgress(const SacConfig& config, bool quiet)
      : total_(config.total_steps), learning_starts_(config.learning_starts), quiet_(quiet) {}

  void OnRecord(const TrainingRecord& r) {
    if (auto* e = std::get_if<EpisodeRecord>(&r)) {
      recent_ = std::isnan(recent_) ? e->ret : 0.9 * recent_ + 0.1 * e->ret;
      episodes_ = e->episode + 1;
    }
    if (auto* v = std::get_if<EvalRecord>(&r)) last_eval_ = v->mean_return;
    auto* l = std::get_if<LogRecord>(&r);
    if (l == nullptr) return;
    updates_ = l->updates;
    if (!quiet_) PrintLine(*l);
  }
  // ends the progress line
  void Finish() {
    if (!quiet_ && tty_) std::fprintf(stderr, "\n");
  }
  double last_eval() const { return last_eval_; }
  int64_t episodes() const { return episodes_; }
  int64_t updates() const { return updates_; }

 private:
  void PrintLine(const LogRecord& l) {
    double frac = static_cast<double>(l.step) / std::max<int64_t>(1, total_);
    int filled = std::clamp(static_cast<int>(frac * 20), 0, 20);
    std::string bar(filled, '#');
    bar += std::string(20 - filled, '.');
    // random actions run far faster than training: an ETA from them lies
    std::string eta = l.step <= learning_starts_
                          ? "warm-up (random actions to step " + std::to_string(learning_starts_) + ")"
                          : "ETA " + Duration((total_ - l.step) / std::max(l.env_steps_per_s, 1e-9));
    std::fprintf(stderr, "%s[%s] %lld/%lld steps  %.0f steps/s  return %s  eval %s  %s   %s",
                 tty_ ? "\r" : "", bar.c_str(), static_cast<long long>(l.step),
                 static_cast<long long>(total_), l.env_steps_per_s, Number(recent_).c_str(),
                 Number(last_eval_).c_str(), eta.c_str(), tty_ ? "" : "\n");
    std::fflush(stderr);
  }

  const int64_t total_, learning_starts_;
  const bool quiet_;
  const bool tty_ = isatty(STDERR_FILENO);
  double recent_ = std::nan(""), last_eval_ = std::nan("");
  int64_t episodes_ = 0, updates_ = 0;
};

void PrintTrainSummary(int64_t steps, int64_t episodes, int64_t updates, double wall_s,
                       double last_eval, double best_eval, int64_t best_step, const std::string& out) {
  std::printf("trained %lld steps, %lld episodes, %lld updates in %s; last eval return %s",
              static_cast<long long>(steps), static_cast<long long>(episodes),
              static_cast<long long>(updates), Duration(wall_s).c_str(),
              Number(last_eval, "%.2f").c_str());
  if (best_step >= 0)
    std::printf("; best %s at step %lld (%s)", Number(best_eval, "%.2f").c_str(),
                static_cast<long long>(best_step), kBestPolicyFile);
  std::printf("\nrun directory: %s\n", out.c_str());
}

struct TrainArgs {
  std::string robot, out, reward;
  int64_t steps = 0;
  uint64_t seed = 0;
  int threads = 1;
  bool resume = false;
  bool force = false;
  bool quiet = false;
  std::vector<std::string> config;
};

// What a folder holds of an earlier training.
struct ExistingTraining {
  enum Kind { kNone, kStarted, kUnfinished, kFinished } kind = kNone;
  int64_t step = 0, total = 0;
};

ExistingTraining InspectTraining(const std::string& dir) {
  ExistingTraining t;
  const std::string agent = dir + "/" + kAgentFile;
  const bool has_agent = FileExists(agent), has_policy = FileExists(dir + "/" + kPolicyFile);
  if (!has_agent && !has_policy && !FileExists(dir + "/" + kConfigFile) &&
      !FileExists(dir + "/" + kRecordsFile))
    return t;
  t.kind = ExistingTraining::kStarted;
  if (auto config = ReadJson(dir + "/" + kConfigFile); config.ok() && config->contains("sac"))
    t.total = (*config)["sac"].value("total_steps", int64_t{0});
  if (has_agent) {
    auto step = CheckpointStep(agent);
    t.step = step.ok() ? *step : 0;
    t.kind = step.ok() && t.step < t.total ? ExistingTraining::kUnfinished : ExistingTraining::kFinished;
  } else if (has_policy) {
    t.kind = ExistingTraining::kFinished;
  }
  return t;
}

// Refuses (false, with the message) to start over a training that --out
// already holds, unless --force; --resume continues one of the same kind
// (with or without --reward).
bool MayTrainInto(const TrainArgs& a) {
  // a run's folder is the run store's alone, --force or not
  if (FileExists(RunPaths(a.out).run_json())) {
    std::fprintf(stderr,
                 "aro train: %s is a run folder (run.json): its files would mix with the "
                 "training's; choose another --out (a run's candidates train with `aro resume`)\n",
                 a.out.c_str());
    return false;
  }
  const std::string own = a.reward.empty() ? a.out : CandidatePaths(a.out).train_dir();
  const std::string other = a.reward.empty() ? CandidatePaths(a.out).train_dir() : a.out;
  if (a.force) return true;
  for (const std::string& dir : {own, other}) {
    ExistingTraining t = InspectTraining(dir);
    if (t.kind == ExistingTraining::kNone || (a.resume && dir == own)) continue;
    if (dir != own)
      std::fprintf(stderr,
                   "aro train: %s holds a training %s --reward; add --force to overwrite it, or "
                   "choose another --out\n",
                   a.out.c_str(), a.reward.empty() ? "with" : "without");
    else if (t.kind == ExistingTraining::kUnfinished)
      std::fprintf(stderr,
                   "aro train: %s holds an unfinished training (checkpoint at step %lld of %lld); "
                   "add --resume to continue it, or --force to start over\n",
                   a.out.c_str(), static_cast<long long>(t.step), static_cast<long long>(t.total));
    else if (t.kind == ExistingTraining::kFinished)
      std::fprintf(stderr,
                   "aro train: %s holds a finished training (%s); add --force to overwrite it, "
                   "--resume with more --steps to continue it, or choose another --out\n",
                   a.out.c_str(), kPolicyFile);
    else
      std::fprintf(stderr,
                   "aro train: %s holds the records of a training stopped before its first "
                   "checkpoint; add --force to start over, or choose another --out\n",
                   a.out.c_str());
    return false;
  }
  return true;
}

// Every setting of `config` as key=value: the worker then trains with the
// same settings as `aro train` without --reward, not the loop's schedule.
// A run no longer than its random warm-up never updates the networks (5000
// steps against the default learning_starts of 10000 "trained" and learned
// nothing): unless the user chose learning_starts, it is scaled as `aro
// run` scales it; a chosen one that leaves no update is warned about.
void WarnOrScaleWarmUp(const std::vector<std::string>& settings, SacConfig* config) {
  if (config->learning_starts < config->total_steps) return;
  const bool chosen = std::any_of(settings.begin(), settings.end(), [](const std::string& s) {
    return s.rfind("learning_starts=", 0) == 0;
  });
  if (chosen) {
    std::fprintf(stderr,
                 "aro train: warning: learning_starts=%lld is not below the %lld steps: the "
                 "networks are never updated (nothing is learned)\n",
                 static_cast<long long>(config->learning_starts),
                 static_cast<long long>(config->total_steps));
    return;
  }
  int64_t scaled = ShortRunLearningStarts(config->total_steps);
  if (scaled >= config->total_steps)
    scaled = std::max<int64_t>(config->batch_size, config->total_steps / 2);
  std::fprintf(stderr,
               "aro train: note: %lld steps are within the default warm-up of %lld random steps; "
               "learning_starts is %lld for this run, as `aro run` scales it (--sac "
               "learning_starts=N to choose)\n",
               static_cast<long long>(config->total_steps),
               static_cast<long long>(config->learning_starts), static_cast<long long>(scaled));
  config->learning_starts = scaled;
}

std::vector<std::string> AllSettings(const SacConfig& config) {
  std::vector<std::string> out;
  const nlohmann::json settings = config.ToJson();
  for (const auto& [key, value] : settings.items())
    out.push_back(key + "=" + (value.is_string() ? value.get<std::string>() : value.dump()));
  return out;
}

std::atomic<bool> g_stop_requested{false};
void OnStopRequest(int) { g_stop_requested.store(true); }

int Failed(const std::string& message, int code) {
  std::fprintf(stderr, "aro train: %s\n", message.c_str());
  return code;
}

// `aro train ROBOT --reward FILE`: the reward is checked (screen, compile,
// sandboxed smoke test) and SAC runs in the loop's sandboxed training
// worker on OUT laid out as a candidate folder (OUT/job.json, OUT/train/,
// OUT/eval/), so the generated code never loads in this process. Ctrl-C
// asks the worker to checkpoint and stop.
int TrainWithReward(const TrainArgs& a, const SacConfig& config, const Env& env,
                    TrainProgress& progress) {
  auto source = ReadFile(a.reward);
  if (!source) return Failed(source.error(), 2);
  const CandidatePaths paths(std::filesystem::absolute(a.out).string());
  if (Status s = MakeDirs(paths.dir()); !s) return Failed(s.error(), 2);
  std::error_code ec;
  if (a.force)
    for (const std::string& d : {paths.train_dir(), paths.eval_dir()}) std::filesystem::remove_all(d, ec);
  const std::string robot = RobotIdentity(env.spec());
  CheckResult check = CheckCandidate(*source, CodeKind::kReward, robot, paths.dir());
  if (!check.ok) return Failed(a.reward + ": " + check.Summary(), 2);

  JobRecord job;
  job.robot = robot;
  job.robot_hash = RobotFileHash(env.spec());
  job.reward_library = check.compile.library_path;
  job.steps = config.total_steps;
  job.seed = config.seed;
  job.sac_overrides = AllSettings(config);
  job.eval_episodes = 3;
  job.threads = config.threads;
  if (Status s = WriteJsonAtomic(paths.job(), job.ToJson()); !s) return Failed(s.error(), 3);

  WorkerLimits limits;
  const int64_t transition_bytes =
      TransitionBytes(env.obs_dim(), env.act_dim(), env.replay_state_size());
  limits.memory_mb = TrainingMemoryLimitMb(transition_bytes, config.total_steps);
  limits.file_size_mb = TrainingFileLimitMb(transition_bytes, config.total_steps);
  WorkerSpec spec = SandboxedWorkerSpec({"train", "--dir", paths.dir()}, paths.dir(), limits);
  spec.sandbox_options.cpu_seconds = 0;  // the person's own training: Ctrl-C ends it
  for (auto& [key, value] : spec.env)
    if (key == "OMP_NUM_THREADS" || key == "OPENBLAS_NUM_THREADS") value = std::to_string(config.threads);
  std::string error;
  int64_t steps = 0;
  double wall_s = 0;
  LocalLauncher launcher;
  auto worker = launcher.Launch(std::move(spec), [&](const nlohmann::json& line) {
    auto m = MessageFromJson(line);
    if (!m) return;
    if (const auto* e = std::get_if<ErrorMessage>(&*m)) {
      error = e->message;
    } else if (const auto* done = std::get_if<DoneMessage>(&*m)) {
      steps = done->steps;
      wall_s = done->wall_s;
    } else if (const auto* stopped = std::get_if<StoppedMessage>(&*m)) {
      steps = stopped->steps;
    } else if (auto record = AsTrainingRecord(*m)) {
      progress.OnRecord(*record);
    }
  });
  if (!worker) return Failed(worker.error(), 3);
  g_stop_requested.store(false);
  struct sigaction sa {}, old_int {}, old_term {};
  sa.sa_handler = OnStopRequest;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, &old_int);
  sigaction(SIGTERM, &sa, &old_term);
  bool asked = false;
  while ((*worker)->Poll(200)) {
    if (g_stop_requested.load() && !asked) (*worker)->Terminate(), asked = true;
  }
  sigaction(SIGINT, &old_int, nullptr);
  sigaction(SIGTERM, &old_term, nullptr);
  progress.Finish();
  const WorkerExit& exit = (*worker)->exit();
  if (exit.exited && exit.exit_code == kTrainStoppedExit) {
    std::fprintf(stderr, "stopped at step %lld; continue with: aro train %s --reward %s --out %s --resume\n",
                 static_cast<long long>(steps), a.robot.c_str(), a.reward.c_str(), a.out.c_str());
    return 130;
  }
  if (!exit.ok()) {
    std::string why = !exit.violation.empty() ? exit.violation : !error.empty() ? error : exit.Describe();
    for (const auto& line : exit.stderr_tail) why += "\n  " + line;
    return Failed("the training worker failed: " + why, 3);
  }
  EvaluatedPolicyRecord used;
  if (auto j = ReadJson(paths.evaluated_policy()); j.ok()) used = EvaluatedPolicyRecord::FromJson(*j);
  PrintTrainSummary(steps, progress.episodes(), progress.updates(), wall_s, progress.last_eval(),
                    used.best_eval_return.value_or(std::nan("")), used.best_eval_step, a.out);
  std::printf("reward: %s (checked; it runs only in the sandboxed worker)\n", paths.reward().c_str());
  return 0;
}

void SetUpTrain(CLI::App& root, CommandContext& context) {
  auto* a = new TrainArgs();
  auto* cmd = root.add_subcommand(
      "train", "Train SAC on a robot with its standard reward, or with --reward FILE.cpp");
  cmd->add_option("robot", a->robot, "Registry name or MJCF path")->required();
  cmd->add_option("--steps", a->steps, "Env steps (default: config total_steps)");
  cmd->add_option("--seed", a->seed, "Seed");
  cmd->add_option("--out", a->out,
                  "Run directory (train.jsonl, config.json, policy.bin, policy_best.bin, agent.ckpt; "
                  "with --reward: job.json, reward.cpp, train/, eval/)")
      ->required();
  cmd->add_option("--reward", a->reward,
                  "Reward source (C++ against aro_api.h): checked like generated code, then trained "
                  "in a sandboxed worker (Ctrl-C: it checkpoints and stops, exit 130)");
  cmd->add_option("--config,--sac", a->config,
                  "SAC setting key=value (repeatable), e.g. learning_starts=1000");
  cmd->add_option("--threads", a->threads, "Intra-op threads (default 1)")->check(CLI::PositiveNumber);
  cmd->add_flag("--resume", a->resume, "Continue from DIR/agent.ckpt if present");
  cmd->add_flag("--force", a->force, "Start over even if --out holds a training (deletes its results)");
  cmd->add_flag("-q,--quiet", a->quiet, "No progress line");
  cmd->callback([&context, a] {
    EnsureWorkerEnvironment(a->threads);
    SacConfig config;
    config.seed = a->seed;
    config.threads = a->threads;
    if (Status s = config.SetAll(a->config); !s.ok()) {
      context.exit_code = Failed(s.error(), 2);
      return;
    }
    if (a->steps > 0) config.total_steps = a->steps;
    WarnOrScaleWarmUp(a->config, &config);
    auto env = Env::Create(a->robot);
    if (!env) {
      context.exit_code = Failed(env.error(), 2);
      return;
    }
    if (!MayTrainInto(*a)) {
      context.exit_code = 2;
      return;
    }
    TrainProgress progress(config, a->quiet);
    if (!a->reward.empty()) {
      context.exit_code = TrainWithReward(*a, config, **env, progress);
      return;
    }
    TrainOptions opt;
    opt.out_dir = a->out;
    opt.resume = a->resume;
    opt.listener = [&progress](const TrainingRecord& r) { progress.OnRecord(r); };
    auto result = Train(config, **env, opt);
    progress.Finish();
    if (!result) {
      context.exit_code = Failed(result.error(), 3);
      return;
    }
    PrintTrainSummary(result->steps, result->episodes, result->updates, result->wall_s,
                      result->last_eval_return, result->best_eval_return, result->best_eval_step,
                      a->out);
  });
}

struct BenchArgs {
  std::string robot = "hopper";
  int64_t steps = 2000;
  int64_t learning_starts = 1000;
  int threads = 1;
  double gemm_seconds = 3;
  std::vector<std::string> config;
};

// Rollout latency of the policy a training in `dir` saved (NaN without one).
double PolicyActMicroseconds(const std::string& dir, const Env& env) {
  auto policy = Policy::Load(dir + "/" + kPolicyFile);
  if (!policy) return std::nan("");
  std::vector<double> obs(env.obs_dim(), 0.1), act(env.act_dim());
  for (int i = 0; i < 200; ++i) policy->Act(obs.data(), true, act.data());
  auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < 5000; ++i) policy->Act(obs.data(), true, act.data());
  return std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count() / 5000;
}

// A warm start from the checkpoint of the training in `dir`: relabeling its
// whole buffer under another reward is what it costs (transitions per
// second, NaN if it failed; `*relabeled` gets how many).
double RelabelRate(const SacConfig& trained, const std::string& dir, Env& env, int64_t* relabeled) {
  SacConfig warm = trained;
  warm.total_steps = 1;
  TrainOptions wo;
  wo.out_dir = dir + "/warm";
  wo.warm_start_from = dir + "/" + kAgentFile;
  wo.reward = [](const StepView& s, RewardTerms& r) { r.add("forward", s.com_velocity().x); };
  auto w = Train(warm, env, wo);
  if (!w || !w->warm_start || !w->warm_start->error.empty()) return std::nan("");
  *relabeled = w->warm_start->relabel.transitions;
  return w->warm_start->relabel.per_second();
}

void SetUpBenchSac(CLI::App& root, CommandContext& context) {
  auto* a = new BenchArgs();
  auto* bench = GetOrAddGroup(root, "bench", "Benchmarks (not tests): speed and learning quality");
  auto* cmd = bench->add_subcommand(
      "sac", "SAC training speed after learning_starts, against the GEMM bound, and the cost of "
             "relabeling a warm start's replay buffer");
  cmd->add_option("--robot", a->robot, "Robot (default hopper)");
  cmd->add_option("--steps", a->steps, "Training steps measured after the random prefill")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--prefill", a->learning_starts, "Random steps before training (>= batch)");
  cmd->add_option("--threads", a->threads, "Intra-op threads")->check(CLI::PositiveNumber);
  cmd->add_option("--config,--sac", a->config,
                  "SAC setting key=value (repeatable), e.g. matmul=bf16");
  cmd->callback([&context, a] {
    EnsureWorkerEnvironment(a->threads);
    auto env = Env::Create(a->robot);
    if (!env) {
      std::fprintf(stderr, "aro bench sac: %s\n", env.error().c_str());
      context.exit_code = 2;
      return;
    }
    SacConfig c;
    if (Status s = c.SetAll(a->config); !s.ok()) {
      std::fprintf(stderr, "aro bench sac: %s\n", s.error().c_str());
      context.exit_code = 2;
      return;
    }
    c.threads = a->threads;
    c.learning_starts = std::max<int64_t>(a->learning_starts, c.batch_size);
    c.log_interval = 250;
    c.total_steps = c.learning_starts + a->steps;
    c.eval_interval = 0;
    c.checkpoint_interval = 0;
    std::string dir = (std::filesystem::temp_directory_path() /
                       ("aro_bench_sac_" + std::to_string(getpid()))).string();
    TrainOptions opt;
    opt.out_dir = dir;
    double steps_sum = 0, secs = 0, update_ms = 0;
    int n_update = 0;
    opt.listener = [&](const TrainingRecord& r) {
      auto* l = std::get_if<LogRecord>(&r);
      // only intervals that lie wholly after learning_starts
      if (l == nullptr || l->step - c.log_interval < c.learning_starts) return;
      steps_sum += c.log_interval;
      secs += c.log_interval / l->env_steps_per_s;
      update_ms += l->update_ms;
      ++n_update;
    };
    std::printf("SAC on %s, %d thread(s), batch %d, hidden %d, %s products: %lld random steps, then %lld training steps\n",
                a->robot.c_str(), c.threads, c.batch_size, c.hidden_size,
                c.MatmulInUse(),
                static_cast<long long>(c.learning_starts), static_cast<long long>(a->steps));
    auto result = Train(c, **env, opt);
    if (!result || n_update == 0) {
      std::fprintf(stderr, "aro bench sac: %s\n", result ? "no measurement" : result.error().c_str());
      context.exit_code = 3;
      return;
    }
    double env_rate = steps_sum / secs;
    double update_rate = 1e3 / (update_ms / n_update);
    double bound = GemmBoundUpdatesPerSecond(c, (*env)->obs_dim(), (*env)->act_dim(), a->gemm_seconds);
    double gflop = FlopsPerUpdate(c, (*env)->obs_dim(), (*env)->act_dim()) / 1e9;
    double mm_gflops = MatmulGflops(c.hidden_size, 1.0);
    double load = 0;
    std::ifstream("/proc/loadavg") >> load;
    const double act_us = PolicyActMicroseconds(dir, **env);
    int64_t relabeled = 0;
    const double relabel_rate = RelabelRate(c, dir, **env, &relabeled);
    std::error_code ec;
    std::filesystem::remove_all(dir, ec);
    // the bound times the fp32 products; with bf16 products it is what they beat
    const char* bound_name = c.UsesBf16Matmul() ? "fp32 GEMM bound" : "GEMM bound";
    std::printf("full training:       %8.1f env steps/s   (%.0f%% of the %s)\n", env_rate,
                100 * env_rate / bound, bound_name);
    std::printf("gradient step alone: %8.1f updates/s     (%.0f%% of the %s)\n", update_rate,
                100 * update_rate / bound, bound_name);
    std::printf("GEMM bound:          %8.1f updates/s     (the same matrix products alone, fp32)\n",
                bound);
    std::printf("arithmetic:          %8.3f GFLOP per update; the bound runs them at %.1f GFLOP/s, "
                "a plain %dx%d at::mm at %.1f GFLOP/s (%.0f updates/s)\n",
                gflop, gflop * bound, c.hidden_size, c.hidden_size, mm_gflops, mm_gflops / gflop);
    std::printf("machine load:        %8.2f (1-minute load average; rates scale down when busy)\n", load);
    std::printf("policy act:          %8.1f us per action (deterministic, one observation)\n", act_us);
    std::printf("relabel:             %8.0f transitions/s (a warm start's buffer of %lld under a new reward)\n",
                relabel_rate, static_cast<long long>(relabeled));
    std::printf("sac_matmul=%s\n", c.MatmulInUse());
    std::printf("sac_env_steps_per_s=%.1f\n", env_rate);
    std::printf("sac_updates_per_s=%.1f\n", update_rate);
    std::printf("sac_gemm_bound_updates_per_s=%.1f\n", bound);
    std::printf("sac_env_steps_vs_bound=%.3f\n", env_rate / bound);
    std::printf("sac_updates_vs_bound=%.3f\n", update_rate / bound);
    std::printf("sac_policy_act_us=%.1f\n", act_us);
    std::printf("sac_gflop_per_update=%.3f\n", gflop);
    std::printf("sac_matmul_gflops=%.1f\n", mm_gflops);
    std::printf("sac_relabel_transitions_per_s=%.0f\n", relabel_rate);
    std::printf("load_average=%.2f\n", load);
  });
}

}  // namespace

ARO_REGISTER_COMMAND(40, SetUpTrain);
ARO_REGISTER_COMMAND(92, SetUpBenchSac);

}  // namespace aro
