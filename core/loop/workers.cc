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
#include "core/rl/policy.h"
#include "core/rl/trainer.h"
#include "core/sim/env.h"
#include "core/sim/episode.h"
#include "core/sim/rollout.h"

namespace aro {
namespace {

// set by SIGTERM: the loop's graceful stop (Ctrl-C, GUI cancel)
std::atomic<bool> g_stop_training{false};
void OnStopSignal(int) { g_stop_training.store(true); }

int Fail(ChildChannel& channel, int code, const std::string& message, bool nan = false) {
  channel.Send({{"type", "error"}, {"message", message}, {"nan", nan}});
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
    std::string path = fmt::format("{}/episode_{:03d}.json", eval_dir, e);
    if (auto s = SaveEpisode(path, recorder.episode()); !s) return s;
  }
  return Status::Ok();
}

constexpr long long kDefaultTrainSteps = 30000;

// The SAC settings of a candidate's training run: the job's steps and seed,
// schedules scaled to the run's length, then the job's overrides.
Result<SacConfig> TrainConfig(const nlohmann::json& job) {
  SacConfig config;
  long long steps = job.value("steps", kDefaultTrainSteps);
  config.total_steps = steps;
  config.seed = job.value("seed", 0ULL);
  config.threads = job.value("threads", 1);
  // short runs: fewer random warm-up steps than rl-zoo's 10000, a buffer no
  // larger than the run, evaluations at tenths of the run
  config.learning_starts = std::min<int64_t>(10000, std::max<int64_t>(1000, steps / 10));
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
  auto overrides = job.value("sac_overrides", std::vector<std::string>{});
  if (auto s = config.SetAll(overrides); !s) return MakeError("bad SAC setting: " + s.error());
  return config;
}

}  // namespace

int RunTrainWorker(const std::string& dir, ChildChannel& channel) {
  // before the sandbox, which need not allow rt_sigaction
  struct sigaction stop {};
  stop.sa_handler = OnStopSignal;
  sigemptyset(&stop.sa_mask);
  sigaction(SIGTERM, &stop, nullptr);
  if (Status s = EnterSandboxFromEnvironment(); !s) return Fail(channel, 3, "sandbox: " + s.error());
  auto job = ReadJson(dir + "/job.json");
  if (!job) return Fail(channel, 2, job.error());
  std::string robot = job->value("robot", "");
  auto env = Env::Create(robot);
  if (!env) return Fail(channel, 2, env.error());
  auto code = GeneratedCode::Load(job->value("reward_library", ""), CodeKind::kReward);
  if (!code) return Fail(channel, 2, "cannot load the reward library: " + code.error());

  auto config = TrainConfig(*job);
  if (!config) return Fail(channel, 2, config.error());
  const long long steps = job->value("steps", kDefaultTrainSteps);  // before the overrides

  // a non-finite reward ends the candidate with a reason the LLM can use
  RewardFunction generated = (*code)->AsRewardFunction();
  TrainOptions options;
  options.reward = [&channel, generated](const StepView& s, RewardTerms& r) {
    generated(s, r);
    double total = r.total();
    if (!std::isfinite(total)) {
      std::string terms;
      for (int i = 0; i < r.count(); ++i)
        terms += fmt::format("{}{}={}", i ? ", " : "", r.name(i), r.value(i));
      Fail(channel, 4, fmt::format("the reward returned a non-finite value at step {} ({})", s.step(), terms),
           true);
      _exit(4);
    }
  };
  options.termination = (*code)->AsTerminationFunction();
  options.out_dir = dir + "/train";
  options.resume = FileExists(options.out_dir + "/" + kAgentFile);
  int64_t last_progress = -1;
  // the rate counts this process's steps only: a resumed run starts at its
  // checkpoint, and counting from 0 would claim thousands of steps per second
  int64_t first_step = -1;
  auto first_time = std::chrono::steady_clock::now();
  options.listener = [&](const Record& record) {
    channel.Send(RecordToJson(record));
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
    channel.Send({{"type", "progress"}, {"step", step}, {"total", steps}, {"steps_per_s", rate}});
  };
  (*env)->SetReward(options.reward);
  if (options.termination) (*env)->SetTermination(options.termination);
  options.cancel = &g_stop_training;
  auto trained = Train(*config, **env, options);
  if (!trained) return Fail(channel, 3, "training failed: " + trained.error());
  if (trained->cancelled) {
    channel.Send({{"type", "stopped"}, {"steps", trained->steps}});
    return kTrainStoppedExit;
  }

  // the evaluated policy: the best periodic evaluation's (under this
  // candidate's own reward) unless the job asks for the last one
  std::string policy_file = kPolicyFile;
  if (job->value("policy", std::string("best")) == "best" &&
      FileExists(options.out_dir + "/" + kBestPolicyFile))
    policy_file = kBestPolicyFile;
  auto policy = Policy::Load(options.out_dir + "/" + policy_file);
  if (!policy) return Fail(channel, 3, "cannot load the trained policy: " + policy.error());
  int episodes = job->value("eval_episodes", 3);
  if (Status s = RecordEpisodes(**env, *policy, episodes, config->seed + 100003, dir + "/eval"); !s)
    return Fail(channel, 3, "recording evaluation episodes: " + s.error());
  (void)WriteJsonAtomic(dir + "/eval/policy.json",
                        {{"policy", "train/" + policy_file},
                         {"best_eval_step", trained->best_eval_step},
                         {"best_eval_return", std::isfinite(trained->best_eval_return)
                                                  ? nlohmann::json(trained->best_eval_return)
                                                  : nlohmann::json(nullptr)},
                         {"steps", trained->steps}});
  channel.Send({{"type", "done"}, {"steps", trained->steps}, {"wall_s", trained->wall_s}});
  return 0;
}

nlohmann::json AggregateMetrics(const nlohmann::json& per_episode) {
  std::map<std::string, std::vector<double>> values;
  for (const auto& ep : per_episode)
    for (auto& [name, v] : ep.items())
      if (v.is_number()) values[name].push_back(v.get<double>());
  nlohmann::json out = nlohmann::json::object();
  for (auto& [name, xs] : values) {
    double mean = 0, lo = xs[0], hi = xs[0];
    for (double x : xs) {
      mean += x;
      lo = std::min(lo, x);
      hi = std::max(hi, x);
    }
    mean /= xs.size();
    double var = 0;
    for (double x : xs) var += (x - mean) * (x - mean);
    out[name] = {{"mean", mean}, {"std", std::sqrt(var / xs.size())}, {"min", lo}, {"max", hi}, {"n", xs.size()}};
  }
  return out;
}

int RunEvaluateWorker(const nlohmann::json& request, ChildChannel& channel) {
  if (Status s = EnterSandboxFromEnvironment(); !s) return Fail(channel, 3, "sandbox: " + s.error());
  auto spec = FindRobot(request.value("robot", ""));
  if (!spec) return Fail(channel, 2, spec.error());
  auto model = LoadModel(spec->mjcf_path);
  if (!model) return Fail(channel, 2, model.error());
  auto code = GeneratedCode::Load(request.value("library", ""), CodeKind::kEval);
  if (!code) return Fail(channel, 2, "cannot load the evaluation library: " + code.error());
  nlohmann::json per_episode = nlohmann::json::array();
  for (const auto& file : request.value("episodes", std::vector<std::string>{})) {
    auto ep = LoadEpisode(file);
    if (!ep) return Fail(channel, 2, ep.error());
    auto view = EpisodeView::Create(*model, *ep);
    if (!view) return Fail(channel, 2, view.error());
    Metrics m;
    (*code)->evaluate()((*view)->episode(), m);
    if (!(*view)->lookup()->unknown_names().empty())
      return Fail(channel, 5, "the evaluation function asked for names the model lacks: " +
                                  fmt::format("{}", fmt::join((*view)->lookup()->unknown_names(), ", ")));
    nlohmann::json row = nlohmann::json::object();
    bool has_score = false;
    for (int i = 0; i < m.count(); ++i) {
      double v = m.value(i);
      if (!std::isfinite(v))
        return Fail(channel, 5, fmt::format("metric '{}' is not finite on {}", m.name(i), file));
      row[m.name(i)] = v;
      has_score = has_score || std::strcmp(m.name(i), "task_score") == 0;
    }
    if (!has_score) return Fail(channel, 5, "the evaluation function did not set task_score");
    double score = row["task_score"].get<double>();
    if (score < 0 || score > 1) row["task_score"] = std::clamp(score, 0.0, 1.0);
    row["return"] = ep->total_return();
    row["length"] = ep->length();
    per_episode.push_back(row);
  }
  mj_deleteModel(*model);
  channel.Send({{"type", "result"}, {"episodes", per_episode}, {"metrics", AggregateMetrics(per_episode)}});
  return 0;
}

}  // namespace aro
