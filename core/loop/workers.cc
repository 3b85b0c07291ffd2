#include "core/loop/workers.h"

#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <variant>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "core/codegen/episode_view.h"
#include "core/codegen/loader.h"
#include "core/codegen/sandbox.h"
#include "core/common/fs.h"
#include "core/protocol/worker_messages.h"
#include "core/run/records.h"
#include "core/run/run_paths.h"
#include "core/rl/policy.h"
#include "core/rl/sac_agent.h"
#include "core/rl/trainer.h"
#include "core/sim/env.h"
#include "core/sim/episode.h"
#include "core/sim/rollout.h"

namespace aro {
namespace {

// set by SIGTERM: the loop's graceful stop (Ctrl-C, GUI cancel)
std::atomic<bool> g_stop_training{false};
void OnStopSignal(int) { g_stop_training.store(true); }

void Send(ChildChannel& channel, const WorkerMessage& message) { channel.Send(MessageToJson(message)); }

int Fail(ChildChannel& channel, int code, const std::string& message, bool nan = false) {
  Send(channel, ErrorMessage{message, nan});
  return code;
}

// Records `episodes` deterministic episodes of the policy under the
// candidate's reward into eval_dir/episode_EEE.json. Episode e is seeded
// with seed + 7919 e, the rule recorded evaluations were written with.
Status RecordEpisodes(Env& env, Policy& policy, int episodes, uint64_t seed,
                      const std::string& eval_dir) {
  if (auto s = MakeDirs(eval_dir); !s) return s;
  ActionSource actor = [&policy](const double* obs, double* action) {
    policy.Act(obs, /*deterministic=*/true, action);
  };
  EpisodeRecorder recorder;
  for (int e = 0; e < episodes; ++e) {
    Rollout(env, actor, seed + 7919ull * e, &recorder);
    if (auto s = SaveEpisode(EpisodePath(eval_dir, e), recorder.episode()); !s) return s;
  }
  return Status::Ok();
}

// One episode's metrics under the evaluation function, task_score clamped
// to [0, 1], plus the episode's return and length; `what` names the episode
// in errors.
Result<std::map<std::string, double>> EpisodeMetrics(const mjModel* model, GeneratedCode& code,
                                                     const RecordedEpisode& ep, const std::string& robot,
                                                     const std::string& what) {
  auto view = EpisodeView::Create(model, ep);
  if (!view) return MakeError(view.error());
  Metrics m;
  if (Status s = code.Evaluate(**view, m, "eval.cpp"); !s) return MakeError(s.error());
  if (!(*view)->lookup()->unknown_names().empty())
    return MakeError("the evaluation function asked for names the model lacks: " +
                     fmt::format("{}", fmt::join((*view)->lookup()->unknown_names(), ", ")));
  std::map<std::string, double> row;
  for (int i = 0; i < m.count(); ++i) {
    double v = m.value(i);
    if (!std::isfinite(v)) {
      std::string message = fmt::format("metric '{}' is not finite on {}", m.name(i), what);
      // an out-of-range read gives NaN: name it
      if (const BadAccess* b = (*view)->bad_access()) message += ": " + DescribeBadAccess(*b, "eval.cpp", robot);
      return MakeError(message);
    }
    row[m.name(i)] = v;
  }
  auto score = row.find("task_score");
  if (score == row.end()) return MakeError("the evaluation function did not set task_score");
  score->second = std::clamp(score->second, 0.0, 1.0);
  row["return"] = ep.total_return();
  row["length"] = ep.length();
  return row;
}

// The task's score of a periodic evaluation's episodes: mean task_score, and
// how many episodes set success to 1 (-1 when an episode did not set it).
EpisodeScorer TaskScorer(const mjModel* model, GeneratedCode* code, const std::string& robot) {
  return [model, code, robot](const std::vector<RecordedEpisode>& episodes) -> Result<TaskEvaluation> {
    TaskEvaluation t;
    double sum = 0;
    int successes = 0;
    bool reported = true;
    for (const RecordedEpisode& ep : episodes) {
      auto row = EpisodeMetrics(model, *code, ep, robot, "a training evaluation episode");
      if (!row) return MakeError(row.error());
      sum += row->at("task_score");
      auto success = row->find("success");
      reported = reported && success != row->end();
      if (success != row->end() && success->second >= 0.5) ++successes;
    }
    t.task_score = episodes.empty() ? 0 : sum / episodes.size();
    t.successes = reported ? successes : -1;
    return t;
  };
}

// what a warm start did, for the loop's job.json; `steps`: the budget now
WarmStartMessage WarmStartReport(const WarmStartResult& warm, int64_t steps) {
  WarmStartMessage m;
  m.source_step = warm.source_step;
  m.best_agent = warm.best_agent;
  m.critic_s = warm.critic_s;
  m.steps = steps;
  m.outcome.transitions = warm.relabel.transitions;
  m.outcome.relabel_s = warm.relabel.seconds;
  m.outcome.mismatched_obs = warm.relabel.mismatched_obs;
  m.outcome.changed_done = warm.relabel.changed_done;
  m.outcome.critic_updates = warm.critic_updates;
  m.outcome.learning_rate = warm.learning_rate;
  m.outcome.error = warm.error;
  return m;
}

// What a training worker loads before it trains: the job, the robot, the
// candidate's reward and the task's evaluation function.
struct TrainingInputs {
  JobRecord job;
  std::unique_ptr<Env> env;
  std::unique_ptr<GeneratedCode> reward;
  std::unique_ptr<GeneratedCode> eval;  // null: no evaluation function
  ModelPtr eval_model;                  // its episodes' model
};

// A failed step of the worker: its exit code and what it says.
struct WorkerFailure {
  int code;
  std::string message;
};

std::variant<TrainingInputs, WorkerFailure> LoadTrainingInputs(const CandidatePaths& paths) {
  TrainingInputs in;
  auto job_json = ReadJson(paths.job());
  if (!job_json) return WorkerFailure{2, job_json.error()};
  in.job = JobRecord::FromJson(*job_json);
  auto env = Env::Create(in.job.robot);
  if (!env) return WorkerFailure{2, env.error()};
  in.env = std::move(env).value();
  if (!in.job.robot_hash.empty() && RobotFileHash(in.env->spec()) != in.job.robot_hash)
    return WorkerFailure{2, "the robot's MJCF file " + in.env->spec().mjcf_path +
                                " changed since the run started (its checksum differs)"};
  auto code = GeneratedCode::Load(in.job.reward_library, CodeKind::kReward);
  if (!code) return WorkerFailure{2, "cannot load the reward library: " + code.error()};
  in.reward = std::move(code).value();
  // the task's evaluation function scores every periodic evaluation
  if (!in.job.eval_library.empty()) {
    auto loaded = GeneratedCode::Load(in.job.eval_library, CodeKind::kEval);
    if (!loaded) return WorkerFailure{2, "cannot load the evaluation library: " + loaded.error()};
    in.eval = std::move(loaded).value();
    auto model = LoadModel(in.env->spec().mjcf_path);
    if (!model) return WorkerFailure{2, model.error()};
    in.eval_model = std::move(model).value();
  }
  return in;
}

// The candidate's reward and termination as training calls them: under the
// read-only guard (a write to the simulation ends the candidate after the
// guard undid it: the episodes and metrics must come from physics alone),
// and a non-finite reward ends it with a reason the LLM can use, naming the
// out-of-range read when there was one (it reads NaN). While a warm start
// relabels the source's steps (`warm_starting`), a non-finite reward fails
// the warm start instead (`warm_nonfinite`), not the candidate.
void SetCandidateReward(const GeneratedCode& code, const std::string& robot, ChildChannel& channel,
                        const bool* warm_starting, std::string* warm_nonfinite,
                        TrainOptions* options) {
  auto state_written = [&channel](const char* entry) {
    return [&channel, entry](const StateWrite& write, int step) {
      Fail(channel, 4, DescribeStateWrite(write, "reward.cpp", entry, step));
      _exit(4);
    };
  };
  RewardFunction generated = code.AsRewardFunction(state_written("aro_reward"));
  options->reward = [&channel, warm_starting, warm_nonfinite, generated, robot](const StepView& s,
                                                                                RewardTerms& r) {
    generated(s, r);
    if (std::isfinite(r.total())) return;
    std::string terms;
    for (int i = 0; i < r.count(); ++i)
      terms += fmt::format("{}{}={}", i ? ", " : "", r.name(i), r.value(i));
    std::string message =
        fmt::format("the reward returned a non-finite value at step {} ({})", s.step(), terms);
    if (const BadAccess* b = FirstBadAccess(s.raw().bad_access))
      message += ": " + DescribeBadAccess(*b, "reward.cpp", robot);
    if (*warm_starting) {
      if (warm_nonfinite->empty()) *warm_nonfinite = message;
      return;
    }
    Fail(channel, 4, message, true);
    _exit(4);
  };
  options->termination = code.AsTerminationFunction(state_written("aro_terminate"));
}

// The loop's requests in train/control.json, read at each log record: a cut
// ends training like a spent budget; spare threads speed up the rest (fp32).
class ControlPoller {
 public:
  ControlPoller(std::string path, int threads, bool bf16) : path_(std::move(path)), threads_(threads), bf16_(bf16) {}
  void Poll() {
    if (!FileExists(path_)) return;
    auto j = ReadJson(path_);
    if (!j.ok() || !j->is_object()) return;
    const TrainControlRecord control = TrainControlRecord::FromJson(*j);
    if (!control.cut.empty() && cut_reason_.empty()) {
      cut_reason_ = control.cut;
      g_stop_training = true;
    }
    // spare cores speed up fp32 products only: bf16 products on two threads
    // ran slower than on one (docs/sac.md, "Threads")
    if (control.threads > threads_ && !bf16_) {
      threads_ = control.threads;
      SetTorchThreads(threads_);
    }
  }
  const std::string& cut_reason() const { return cut_reason_; }
  int threads() const { return threads_; }

 private:
  std::string path_;
  int threads_;
  bool bf16_;
  std::string cut_reason_;
};

// The training listener: every record goes to the loop, with a progress
// message per new step. The rate counts this process's steps only: a
// resumed run starts at its checkpoint, and counting from 0 would claim
// thousands of steps per second.
class ProgressSender {
 public:
  ProgressSender(ChildChannel& channel, ControlPoller& control, const int64_t* total)
      : channel_(channel), control_(control), total_(total) {}
  void operator()(const TrainingRecord& record) {
    channel_.Send(RecordToJson(record));  // a WorkerMessage's JSON too
    if (std::holds_alternative<LogRecord>(record)) control_.Poll();
    const int64_t step = RecordStep(record);
    if (step == last_) return;
    last_ = step;
    const auto now = std::chrono::steady_clock::now();
    if (first_step_ < 0) {
      first_step_ = step;
      first_time_ = now;
    }
    const double elapsed = std::chrono::duration<double>(now - first_time_).count();
    const double rate = elapsed > 1.0 ? (step - first_step_) / elapsed : 0.0;
    Send(channel_, ProgressMessage{step, *total_, rate});
  }

 private:
  ChildChannel& channel_;
  ControlPoller& control_;
  const int64_t* total_;
  int64_t last_ = -1, first_step_ = -1;
  std::chrono::steady_clock::time_point first_time_ = std::chrono::steady_clock::now();
};

// The trainer, warm-started when the job asks; a warm start that failed
// (here, or a non-finite reward on the source's steps) trains from scratch
// with the full budget and none of what it relabeled. Reports the warm
// start and updates `*steps` to the budget it trains.
Result<std::unique_ptr<SacTrainer>> StartTrainer(const JobRecord& job, const SacConfig& job_config,
                                                 const std::string& dir, Env& env,
                                                 TrainOptions& options, bool* warm_starting,
                                                 const std::string& warm_nonfinite,
                                                 int64_t* steps, ChildChannel& channel) {
  Result<SacConfig> config = job_config;
  if (job.warm_start) {
    options.warm_start_from = dir + "/" + job.warm_start->checkpoint;
    if (!job.warm_start->agent.empty()) options.warm_start_agent = dir + "/" + job.warm_start->agent;
  }
  auto trainer = SacTrainer::Create(*config, env, options);
  if (!trainer) return MakeError("training failed: " + trainer.error());
  *warm_starting = false;
  auto warm = (*trainer)->result().warm_start;
  if (!warm) return trainer;
  if (warm->error.empty() && !warm_nonfinite.empty())
    warm->error = "on the source's steps " + warm_nonfinite;
  if (!warm->error.empty()) {
    JobRecord fresh = job;
    fresh.warm_start.reset();
    fresh.steps = std::max(job.steps, job.warm_start->fallback_steps);
    config = TrainConfig(fresh);
    if (!config) return MakeError(config.error());
    *steps = fresh.steps;
    options.warm_start_from.clear();
    options.warm_start_agent.clear();
    trainer->reset();
    trainer = SacTrainer::Create(*config, env, options);
    if (!trainer) return MakeError("training failed: " + trainer.error());
  }
  Send(channel, WarmStartReport(*warm, *steps));
  return trainer;
}

// After training: the evaluated policy (the best periodic evaluation's,
// under this candidate's own reward, unless the job asks for the last one)
// plays the recorded evaluation episodes; eval/policy.json says which.
Status RecordEvaluation(const JobRecord& job, const CandidatePaths& paths, Env& env,
                        const TrainResult& trained, uint64_t seed) {
  const std::string train_dir = paths.train_dir();
  std::string policy_file = kPolicyFile;
  if (job.policy == JudgedPolicy::kBest && FileExists(train_dir + "/" + kBestPolicyFile))
    policy_file = kBestPolicyFile;
  auto policy = Policy::Load(train_dir + "/" + policy_file);
  if (!policy) return MakeError("cannot load the trained policy: " + policy.error());
  if (Status s = RecordEpisodes(env, *policy, job.eval_episodes, seed + 100003, paths.eval_dir()); !s)
    return MakeError("recording evaluation episodes: " + s.error());
  EvaluatedPolicyRecord used;
  used.policy = "train/" + policy_file;
  used.best_eval_step = trained.best_eval_step;
  if (std::isfinite(trained.best_eval_return)) used.best_eval_return = trained.best_eval_return;
  used.steps = trained.steps;
  if (Status s = WriteJsonAtomic(paths.evaluated_policy(), used.ToJson()); !s)
    return MakeError("recording which policy was evaluated: " + s.error());
  return Status::Ok();
}

DoneMessage DoneReport(const TrainResult& trained, int threads, const std::string& cut_reason) {
  DoneMessage done;
  done.steps = trained.steps;
  done.wall_s = trained.wall_s;
  done.threads = threads;
  done.checkpoints = trained.checkpoints;
  done.checkpoint_s = trained.checkpoint_s;
  if (trained.stopped_early) done.stopped_early = EarlyStop{trained.stop_reason, trained.steps};
  if (trained.cancelled && !cut_reason.empty()) done.stopped_early = EarlyStop{cut_reason, trained.steps};
  done.scoring_error = trained.scoring_error;
  return done;
}

}  // namespace

Result<SacConfig> TrainConfig(const JobRecord& job) {
  SacConfig config;
  const long long steps = job.steps;
  config.total_steps = steps;
  config.seed = job.seed;
  config.threads = job.threads;
  // short runs: fewer random warm-up steps than rl-zoo's 10000, a buffer no
  // larger than the run, evaluations at tenths of the run
  config.learning_starts = ShortRunLearningStarts(steps);
  // (a warm start's buffer grows past its budget by the source's
  // transitions: the trainer sizes it exactly)
  if (!job.warm_start)
    config.buffer_size = std::min<int64_t>(config.buffer_size, std::max<long long>(steps, 1000));
  // at least every 20k steps: the best of these evaluations is the judged
  // policy, and a million-step humanoid run should not pick among ten
  config.eval_interval = std::clamp<int64_t>(steps / 10, 1000, 20000);
  // five episodes, as SB3's EvalCallback: the best of these evaluations is
  // the policy the candidate is judged by, and two episodes let a lucky
  // checkpoint win (a hopper that survived both fell in 1 of 3 afterwards)
  config.eval_episodes = 5;
  // at most 10k steps apart: a killed run (the end of a batch session) then
  // loses minutes of humanoid training, not a tenth of it
  config.checkpoint_interval = std::clamp<int64_t>(steps / 10, 2000, 10000);
  if (auto s = config.SetAll(job.sac_overrides); !s) return MakeError("bad SAC setting: " + s.error());
  return config;
}

int RunTrainWorker(const std::string& dir, ChildChannel& channel) {
  // before the sandbox, which need not allow rt_sigaction
  struct sigaction stop {};
  stop.sa_handler = OnStopSignal;
  sigemptyset(&stop.sa_mask);
  sigaction(SIGTERM, &stop, nullptr);
  if (Status s = EnterSandboxFromEnvironment(); !s) return Fail(channel, 3, "sandbox: " + s.error());
  const CandidatePaths paths(dir);
  auto loaded = LoadTrainingInputs(paths);
  if (const auto* failed = std::get_if<WorkerFailure>(&loaded))
    return Fail(channel, failed->code, failed->message);
  TrainingInputs& in = std::get<TrainingInputs>(loaded);
  auto config = TrainConfig(in.job);
  if (!config) return Fail(channel, 2, config.error());
  int64_t steps = in.job.steps;  // before the overrides

  TrainOptions options;
  bool warm_starting = in.job.warm_start.has_value();
  std::string warm_nonfinite;
  SetCandidateReward(*in.reward, in.env->spec().name, channel, &warm_starting, &warm_nonfinite,
                     &options);
  options.out_dir = paths.train_dir();
  options.resume = FileExists(options.out_dir + "/" + kAgentFile);
  ControlPoller control(paths.train_control(), std::max(1, config->threads), config->UsesBf16Matmul());
  options.listener = ProgressSender(channel, control, &steps);
  in.env->SetReward(options.reward);
  if (options.termination) in.env->SetTermination(options.termination);
  options.cancel = &g_stop_training;
  if (in.eval) options.score_episodes = TaskScorer(in.eval_model.get(), in.eval.get(), in.env->spec().name);
  options.stop_after_successes = std::max(0, in.job.stop_after_successes);

  auto trainer = StartTrainer(in.job, *config, dir, *in.env, options, &warm_starting, warm_nonfinite,
                              &steps, channel);
  if (!trainer) return Fail(channel, 3, trainer.error());
  auto trained = (*trainer)->Run();
  if (!trained) return Fail(channel, 3, "training failed: " + trained.error());
  if (trained->cancelled && control.cut_reason().empty()) {
    Send(channel, StoppedMessage{trained->steps});
    return kTrainStoppedExit;
  }
  if (Status s = RecordEvaluation(in.job, paths, *in.env, *trained, config->seed); !s)
    return Fail(channel, 3, s.error());
  Send(channel, DoneReport(*trained, control.threads(), control.cut_reason()));
  return 0;
}

int RunEvaluateWorker(const EvaluateRequest& request, ChildChannel& channel) {
  if (Status s = EnterSandboxFromEnvironment(); !s) return Fail(channel, 3, "sandbox: " + s.error());
  auto spec = FindRobot(request.robot);
  if (!spec) return Fail(channel, 2, spec.error());
  auto model = LoadModel(spec->mjcf_path);
  if (!model) return Fail(channel, 2, model.error());
  auto code = GeneratedCode::Load(request.library, CodeKind::kEval);
  if (!code) return Fail(channel, 2, "cannot load the evaluation library: " + code.error());
  EpisodeMetricsMessage result;
  for (const std::string& file : request.episodes) {
    auto ep = LoadEpisode(file);
    if (!ep) return Fail(channel, 2, ep.error());
    auto row = EpisodeMetrics(model->get(), **code, *ep, spec->name, file);
    if (!row) return Fail(channel, 5, row.error());
    result.episodes.push_back(std::move(row).value());
  }
  Send(channel, result);
  return 0;
}

}  // namespace aro
