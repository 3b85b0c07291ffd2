#include "core/loop/workers.h"

#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>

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

}  // namespace

Result<SacConfig> TrainConfig(const JobRecord& job) {
  SacConfig config;
  const long long steps = job.steps;
  config.total_steps = steps;
  config.seed = job.seed;
  config.threads = job.threads;
  // short runs: fewer random warm-up steps than rl-zoo's 10000, a buffer no
  // larger than the run, evaluations at tenths of the run
  config.learning_starts = std::min<int64_t>(10000, std::max<int64_t>(1000, steps / 10));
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
  auto job_json = ReadJson(paths.job());
  if (!job_json) return Fail(channel, 2, job_json.error());
  const JobRecord job = JobRecord::FromJson(*job_json);
  auto env = Env::Create(job.robot);
  if (!env) return Fail(channel, 2, env.error());
  if (!job.robot_hash.empty() && RobotFileHash((*env)->spec()) != job.robot_hash)
    return Fail(channel, 2, "the robot's MJCF file " + (*env)->spec().mjcf_path +
                                " changed since the run started (its checksum differs)");
  auto code = GeneratedCode::Load(job.reward_library, CodeKind::kReward);
  if (!code) return Fail(channel, 2, "cannot load the reward library: " + code.error());

  // the task's evaluation function scores every periodic evaluation
  std::unique_ptr<GeneratedCode> eval_code;
  std::unique_ptr<mjModel, void (*)(mjModel*)> eval_model(nullptr, mj_deleteModel);
  if (!job.eval_library.empty()) {
    auto loaded = GeneratedCode::Load(job.eval_library, CodeKind::kEval);
    if (!loaded) return Fail(channel, 2, "cannot load the evaluation library: " + loaded.error());
    eval_code = std::move(loaded).value();
    auto model = LoadModel((*env)->spec().mjcf_path);
    if (!model) return Fail(channel, 2, model.error());
    eval_model.reset(*model);
  }

  auto config = TrainConfig(job);
  if (!config) return Fail(channel, 2, config.error());
  long long steps = job.steps;  // before the overrides

  // a write to the simulation ends the candidate (after the guard undid it):
  // the recorded episodes and metrics must come from physics alone
  auto state_written = [&channel](const char* entry) {
    return [&channel, entry](const StateWrite& write, int step) {
      Fail(channel, 4, DescribeStateWrite(write, "reward.cpp", entry, step));
      _exit(4);
    };
  };
  // a non-finite reward ends the candidate with a reason the LLM can use,
  // naming the out-of-range read when there was one (it reads NaN)
  RewardFunction generated = (*code)->AsRewardFunction(state_written("aro_reward"));
  TrainOptions options;
  // while a warm start relabels the source's steps (and scores its policy),
  // a non-finite reward fails the warm start, not the candidate
  bool warm_starting = job.warm_start.has_value();
  std::string warm_nonfinite;
  options.reward = [&channel, &warm_starting, &warm_nonfinite, generated,
                    robot = (*env)->spec().name](const StepView& s, RewardTerms& r) {
    generated(s, r);
    double total = r.total();
    if (!std::isfinite(total)) {
      std::string terms;
      for (int i = 0; i < r.count(); ++i)
        terms += fmt::format("{}{}={}", i ? ", " : "", r.name(i), r.value(i));
      std::string message =
          fmt::format("the reward returned a non-finite value at step {} ({})", s.step(), terms);
      if (const BadAccess* b = FirstBadAccess(s.raw().bad_access))
        message += ": " + DescribeBadAccess(*b, "reward.cpp", robot);
      if (warm_starting) {
        if (warm_nonfinite.empty()) warm_nonfinite = message;
        return;
      }
      Fail(channel, 4, message, true);
      _exit(4);
    }
  };
  options.termination = (*code)->AsTerminationFunction(state_written("aro_terminate"));
  options.out_dir = paths.train_dir();
  options.resume = FileExists(options.out_dir + "/" + kAgentFile);
  int64_t last_progress = -1;
  // the rate counts this process's steps only: a resumed run starts at its
  // checkpoint, and counting from 0 would claim thousands of steps per second
  int64_t first_step = -1;
  auto first_time = std::chrono::steady_clock::now();
  // the loop's requests (train/control.json), read at each log record: a cut
  // ends training like a spent budget; spare threads speed up the rest (fp32)
  std::string cut_reason;
  int threads = std::max(1, config->threads);
  auto poll_control = [&] {
    if (!FileExists(paths.train_control())) return;
    auto j = ReadJson(paths.train_control());
    if (!j.ok() || !j->is_object()) return;
    const TrainControlRecord control = TrainControlRecord::FromJson(*j);
    if (!control.cut.empty() && cut_reason.empty()) {
      cut_reason = control.cut;
      g_stop_training = true;
    }
    // spare cores speed up fp32 products only: bf16 products on two threads
    // ran slower than on one (docs/sac.md, "Threads")
    if (control.threads > threads && !config->UsesBf16Matmul()) {
      threads = control.threads;
      SetTorchThreads(threads);
    }
  };
  options.listener = [&](const TrainingRecord& record) {
    channel.Send(RecordToJson(record));  // a WorkerMessage's JSON too
    if (std::holds_alternative<LogRecord>(record)) poll_control();
    int64_t step = RecordStep(record);
    if (step == last_progress) return;
    last_progress = step;
    auto now = std::chrono::steady_clock::now();
    if (first_step < 0) {
      first_step = step;
      first_time = now;
    }
    double elapsed = std::chrono::duration<double>(now - first_time).count();
    double rate = elapsed > 1.0 ? (step - first_step) / elapsed : 0.0;
    Send(channel, ProgressMessage{step, steps, rate});
  };
  (*env)->SetReward(options.reward);
  if (options.termination) (*env)->SetTermination(options.termination);
  options.cancel = &g_stop_training;
  if (eval_code) options.score_episodes = TaskScorer(eval_model.get(), eval_code.get(), (*env)->spec().name);
  options.stop_after_successes = std::max(0, job.stop_after_successes);
  if (job.warm_start) {
    options.warm_start_from = dir + "/" + job.warm_start->checkpoint;
    if (!job.warm_start->agent.empty()) options.warm_start_agent = dir + "/" + job.warm_start->agent;
  }
  auto trainer = SacTrainer::Create(*config, **env, options);
  if (!trainer) return Fail(channel, 3, "training failed: " + trainer.error());
  warm_starting = false;
  if (auto warm = (*trainer)->result().warm_start) {
    if (warm->error.empty() && !warm_nonfinite.empty())
      warm->error = "on the source's steps " + warm_nonfinite;
    // a failed warm start trains from scratch with the full budget (and none
    // of what the failed one relabeled)
    if (!warm->error.empty()) {
      JobRecord fresh = job;
      fresh.warm_start.reset();
      fresh.steps = std::max(job.steps, job.warm_start->fallback_steps);
      config = TrainConfig(fresh);
      if (!config) return Fail(channel, 2, config.error());
      steps = fresh.steps;
      options.warm_start_from.clear();
      options.warm_start_agent.clear();
      trainer->reset();
      trainer = SacTrainer::Create(*config, **env, options);
      if (!trainer) return Fail(channel, 3, "training failed: " + trainer.error());
    }
    Send(channel, WarmStartReport(*warm, steps));
  }
  auto trained = (*trainer)->Run();
  if (!trained) return Fail(channel, 3, "training failed: " + trained.error());
  const bool cut = trained->cancelled && !cut_reason.empty();
  if (trained->cancelled && !cut) {
    Send(channel, StoppedMessage{trained->steps});
    return kTrainStoppedExit;
  }

  // the evaluated policy: the best periodic evaluation's (under this
  // candidate's own reward) unless the job asks for the last one
  std::string policy_file = kPolicyFile;
  if (job.policy == "best" &&
      FileExists(options.out_dir + "/" + kBestPolicyFile))
    policy_file = kBestPolicyFile;
  auto policy = Policy::Load(options.out_dir + "/" + policy_file);
  if (!policy) return Fail(channel, 3, "cannot load the trained policy: " + policy.error());
  if (Status s = RecordEpisodes(**env, *policy, job.eval_episodes, config->seed + 100003,
                                paths.eval_dir());
      !s)
    return Fail(channel, 3, "recording evaluation episodes: " + s.error());
  EvaluatedPolicyRecord used;
  used.policy = "train/" + policy_file;
  used.best_eval_step = trained->best_eval_step;
  if (std::isfinite(trained->best_eval_return)) used.best_eval_return = trained->best_eval_return;
  used.steps = trained->steps;
  if (Status s = WriteJsonAtomic(paths.evaluated_policy(), used.ToJson()); !s)
    return Fail(channel, 3, "recording which policy was evaluated: " + s.error());
  DoneMessage done;
  done.steps = trained->steps;
  done.wall_s = trained->wall_s;
  done.threads = threads;
  done.checkpoints = trained->checkpoints;
  done.checkpoint_s = trained->checkpoint_s;
  if (trained->stopped_early) done.stopped_early = EarlyStop{trained->stop_reason, trained->steps};
  if (cut) done.stopped_early = EarlyStop{cut_reason, trained->steps};
  done.scoring_error = trained->scoring_error;
  Send(channel, done);
  return 0;
}

int RunEvaluateWorker(const nlohmann::json& request, ChildChannel& channel) {
  if (Status s = EnterSandboxFromEnvironment(); !s) return Fail(channel, 3, "sandbox: " + s.error());
  auto spec = FindRobot(request.value("robot", ""));
  if (!spec) return Fail(channel, 2, spec.error());
  auto model = LoadModel(spec->mjcf_path);
  if (!model) return Fail(channel, 2, model.error());
  auto code = GeneratedCode::Load(request.value("library", ""), CodeKind::kEval);
  if (!code) return Fail(channel, 2, "cannot load the evaluation library: " + code.error());
  MetricsRecord result;
  for (const auto& file : request.value("episodes", std::vector<std::string>{})) {
    auto ep = LoadEpisode(file);
    if (!ep) return Fail(channel, 2, ep.error());
    auto row = EpisodeMetrics(*model, **code, *ep, spec->name, file);
    if (!row) return Fail(channel, 5, row.error());
    result.episodes.push_back(std::move(row).value());
  }
  mj_deleteModel(*model);
  result.metrics = AggregateMetrics(result.episodes);
  nlohmann::json message = result.ToJson();
  message.erase("reward_terms");  // the loop adds them from train.jsonl
  message["type"] = "result";
  channel.Send(message);
  return 0;
}

}  // namespace aro
