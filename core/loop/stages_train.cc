// The train stage: one sandboxed aro_worker per reward candidate, at most
// config.jobs at once, through the loop's WorkerPool.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <mutex>
#include <optional>
#include <type_traits>
#include <variant>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "core/common/fs.h"
#include "core/loop/cut_rule.h"
#include "core/loop/stages.h"
#include "core/loop/workers.h"
#include "core/protocol/worker_messages.h"
#include "core/rl/trainer.h"

namespace aro {
namespace {

namespace fs = std::filesystem;

// how long stopped training workers get to write their checkpoint
constexpr double kStopGraceSeconds = 120;

// the replay buffer of a whole run, in MB: it never holds more transitions
// than steps
double ReplayBufferMb(int64_t transition_bytes, int64_t steps) {
  return static_cast<double>(std::max<int64_t>(steps, 0)) * transition_bytes / (1 << 20);
}

// the most transitions a buffer of iteration `it` can hold: a warm start's
// buffer carries the experience of every iteration before it
int64_t BufferStepsBound(const RunConfig& config, int it) {
  return config.steps + static_cast<int64_t>(it) * RefineSteps(config);
}

// whether the verdict of the last judged iteration before `it` asked for a
// fresh start
bool FreshStartAsked(const LoopContext& ctx, int it) {
  for (int earlier = it - 1; earlier >= 0; --earlier)
    if (auto verdict = ctx.services.store.ReadVerdict(earlier)) return verdict->fresh_start;
  return false;
}

double TrainTimeout(const RunConfig& config) {
  if (config.train_timeout_s > 0) return config.train_timeout_s;
  // generous: two workers share two cores at roughly 60-130 steps/s each
  return 600.0 + static_cast<double>(config.steps) / 15.0;
}

WorkerSpec TrainingSpec(const LoopContext& ctx, int it, int c) {
  const std::string dir = fs::absolute(ctx.services.store.paths().cand(it, c)).string();
  WorkerLimits limits;
  // CPU time, not wall time: a cut candidate's threads may go to this one
  limits.cpu_seconds = TrainTimeout(*ctx.services.config) * std::max(1, ctx.services.config->jobs);
  limits.timeout_s = TrainTimeout(*ctx.services.config);
  // LibTorch reserves a lot of address space, which RLIMIT_AS counts
  limits.memory_mb = TrainingMemoryLimitMb(ctx.services.transition_bytes,
                                           BufferStepsBound(*ctx.services.config, it));
  // the checkpoint holds the replay buffer, which the default 512 MB file
  // limit cannot: a humanoid checkpoint passes it at ~170k steps
  limits.file_size_mb = TrainingFileLimitMb(ctx.services.transition_bytes,
                                            BufferStepsBound(*ctx.services.config, it));
  return SandboxedWorkerSpec({"train", "--dir", dir}, dir, limits);
}

// job.json's warm_start gets what the worker's relabeling did
void RecordWarmStart(LoopContext& ctx, int it, int c, const WarmStartMessage& m) {
  auto job = ctx.services.store.ReadJob(it, c);
  if (!job || !job->warm_start) return;
  WarmStartRecord& w = *job->warm_start;
  w.outcome = m.outcome;
  if (m.steps > 0) job->steps = m.steps;  // the full budget after a failed warm start
  if (!ctx.Written(ctx.services.store.WriteJob(it, c, *job))) return;
  // the status printer and the workbench's log show it
  nlohmann::json event = MessageToJson(m);
  event["source"] = w.source;
  event["agent_kind"] = AgentKindName(w.agent_kind);
  ctx.Emit(EventType::kTrainingRecord, it, c, "train", "", event);
}

// A candidate of this iteration's training and the job it was given.
struct QueuedJob {
  int candidate;
  JobRecord job;
};

// The cut rule's watcher for one iteration's training, and what its orders
// do: train/control.json for the worker, an event for the status lines.
// Callbacks of the pool run on the loop's thread; the mutex keeps it safe
// should that change.
class CutTracker {
 public:
  CutTracker(LoopContext& ctx, int it, const std::vector<QueuedJob>& queue)
      : ctx_(ctx),
        it_(it),
        watcher_(Rule(*ctx.services.config), FreeableSlots(*ctx.services.config), Budgets(queue)) {}
  void Started(int c) {
    std::lock_guard<std::mutex> lock(mutex_);
    watcher_.Started(c);
  }
  void Ended(int c, bool ok) {
    std::lock_guard<std::mutex> lock(mutex_);
    Apply(watcher_.Ended(c, ok));
  }
  void Evaluated(int c, const EvalRecord& eval) {
    if (!std::isfinite(eval.task_score)) return;  // no evaluation function scored it
    std::lock_guard<std::mutex> lock(mutex_);
    Apply(watcher_.Evaluated(c, eval.step, eval.task_score));
  }
  void Restarted(int c, int64_t budget) {
    std::lock_guard<std::mutex> lock(mutex_);
    watcher_.Restarted(c, budget);
  }
  // A resumed iteration's scores from before the resume, so that a finished
  // leader still counts and a resumed candidate's staleness goes on. A
  // queued candidate's count only where its checkpoint is (without one it
  // trains again from step 0); a failed one's never.
  void RecordHistory(const std::vector<int>& candidates, const std::vector<QueuedJob>& queue) {
    std::lock_guard<std::mutex> lock(mutex_);
    for (int c : candidates) {
      const bool queued = std::any_of(queue.begin(), queue.end(),
                                      [c](const QueuedJob& q) { return q.candidate == c; });
      std::error_code ec;
      if (queued &&
          !fs::exists(fs::path(ctx_.services.store.paths().train_dir(it_, c)) / kAgentFile, ec))
        continue;
      if (!queued && ctx_.StatusOf(it_, c) == CandidateStatus::kFailed) continue;
      for (const TrainingRecord& record : ctx_.services.store.ReadTrainLog(it_, c))
        if (const auto* eval = std::get_if<EvalRecord>(&record); eval && std::isfinite(eval->task_score))
          watcher_.Recorded(c, eval->step, eval->task_score);
    }
  }

 private:
  void Apply(const std::vector<ControlOrder>& orders) {
    for (const ControlOrder& order : orders) {
      TrainControlRecord control;
      control.cut = order.cut;
      control.threads = order.threads;
      if (!ctx_.Written(ctx_.services.store.WriteTrainControl(it_, order.candidate, control)))
        return;
      if (!order.cut.empty())
        ctx_.Emit(EventType::kTrainingRecord, it_, order.candidate, "train", "",
                  TrainingEventToJson(CutNotice{order.cut, order.ahead}));
    }
  }
  // Local workers share this machine's cores, so one that ends frees a core
  // for the others; a Slurm job's cores are its own allocation, so 1 slot
  // (nothing to share).
  static int FreeableSlots(const RunConfig& config) {
    return config.backend == WorkerBackend::kLocal ? config.jobs : 1;
  }
  static CutRule Rule(const RunConfig& config) {
    CutRule rule;
    rule.patience = config.cut_patience;
    rule.margin = config.cut_margin;
    return rule;
  }
  static std::vector<std::pair<int, int64_t>> Budgets(const std::vector<QueuedJob>& queue) {
    std::vector<std::pair<int, int64_t>> budgets;
    for (const QueuedJob& q : queue) budgets.emplace_back(q.candidate, q.job.steps);
    return budgets;
  }

  LoopContext& ctx_;
  const int it_;
  CutWatcher watcher_;
  std::mutex mutex_;
};

// What a candidate's worker said, kept until it ends.
struct TrainingWorkerState {
  std::string error;
  std::optional<EarlyStop> stopped_early;
};

WorkerPool::Job TrainingJob(LoopContext& ctx, int it, int c, std::shared_ptr<CutTracker> cuts) {
  auto said = std::make_shared<TrainingWorkerState>();
  WorkerPool::Job job;
  job.spec = TrainingSpec(ctx, it, c);
  job.on_message = [&ctx, it, c, said, cuts](const nlohmann::json& line) {
    auto parsed = MessageFromJson(line);
    if (!parsed) {
      spdlog::warn("iteration {} candidate {}: {}", it, c, parsed.error());
      return;
    }
    std::visit(
        [&](const auto& m) {
          using T = std::decay_t<decltype(m)>;
          if constexpr (std::is_same_v<T, ProgressMessage>) {
            ctx.Emit(EventType::kTrainingProgress, it, c, "train", "", line);
          } else if constexpr (std::is_same_v<T, ErrorMessage>) {
            said->error = m.message;
          } else if constexpr (std::is_same_v<T, WarmStartMessage>) {
            RecordWarmStart(ctx, it, c, m);
            // trained from scratch instead: the step-0 score was not its own
            if (!m.outcome.error.empty()) cuts->Restarted(c, m.steps);
          } else if constexpr (!std::is_same_v<T, TextMessage>) {
            if constexpr (std::is_same_v<T, DoneMessage>) {
              said->stopped_early = m.stopped_early;
              if (!m.scoring_error.empty())
                spdlog::warn("iteration {} candidate {}: task scoring during training stopped: {}",
                             it, c, m.scoring_error);
            }
            ctx.Emit(EventType::kTrainingRecord, it, c, "train", "", line);
            if constexpr (std::is_same_v<T, EvalRecord>) cuts->Evaluated(c, m);
          }
        },
        *parsed);
  };
  job.on_state = [&ctx, it, c](const RunningWorker::State& s) {
    ctx.Emit(EventType::kWorkerJob, it, c, "train", s.state,
             {{"backend", s.backend}, {"job_id", s.job_id}, {"state", s.state},
              {"reason", s.reason}, {"submission", s.submission}, {"work", "train"}});
    // job.json lists every submission: which job trained which steps
    if (auto record = ctx.services.store.ReadJob(it, c);
        record && std::find(record->slurm_jobs.begin(), record->slurm_jobs.end(), s.job_id) ==
                      record->slurm_jobs.end()) {
      record->slurm_jobs.push_back(s.job_id);
      (void)ctx.Written(ctx.services.store.WriteJob(it, c, *record));
    }
  };
  job.on_start = [&ctx, it, c, cuts](bool started, const std::string& error) {
    cuts->Started(c);
    if (started) {
      ctx.SetStatus(it, c, CandidateStatus::kTraining);
    } else {
      // no exit will follow: its slot is free now
      cuts->Ended(c, false);
      ctx.SetStatus(it, c, CandidateStatus::kFailed,
                    "could not start the training worker: " + error);
    }
  };
  job.on_exit = [&ctx, it, c, said, cuts](const WorkerExit& exit, bool stopped) {
    cuts->Ended(c, exit.ok());
    if (exit.ok()) {
      if (said->stopped_early)
        spdlog::info("iteration {} candidate {} stopped early at step {}: {}", it, c,
                     said->stopped_early->step, said->stopped_early->reason);
      ctx.SetStatus(it, c, CandidateStatus::kTrained, "", -1, said->stopped_early);
    } else if (stopped) {
      // interrupted, not failed: resume retrains it from its checkpoint
      ctx.SetStatus(it, c, CandidateStatus::kInterrupted, "stopped by the user");
    } else {
      std::string reason = !said->error.empty() ? said->error : exit.Describe();
      if (!exit.violation.empty()) reason = exit.violation;
      std::string tail;
      for (const auto& l : exit.stderr_tail) tail += l + "\n";
      // without its output the failure is not recorded either: stopping,
      // the candidate stays as it was and resume trains it again
      if (!ctx.Written(ctx.services.store.WriteWorkerStderr(it, c, tail))) return;
      ctx.SetStatus(it, c, CandidateStatus::kFailed, reason);
      spdlog::warn("iteration {} candidate {} failed: {}", it, c, reason);
    }
  };
  return job;
}

class TrainStage : public Stage {
 public:
  const char* name() const override { return "train"; }
  bool Resume(LoopContext& ctx, IterationState& state) override {
    return Queue(ctx, state).empty();
  }
  Status Run(LoopContext& ctx, IterationState& state) override {
    std::vector<QueuedJob> queue;
    for (int c : Queue(ctx, state)) {
      JobRecord job = MakeTrainingJob(ctx, state.it, c);
      if (auto s = ctx.services.store.WriteJob(state.it, c, job); !s) return s;
      if (auto s = ctx.services.store.ClearTrainControl(state.it, c); !s) return s;
      queue.push_back({c, std::move(job)});
    }
    if (auto s = CheckSpace(ctx, state.it, queue); !s) return s;
    // each candidate's own budget goes with the start (a warm start's is
    // smaller), so a progress total is right before the workers report
    std::vector<int> candidates;
    std::vector<long long> budgets;
    for (const QueuedJob& q : queue) {
      candidates.push_back(q.candidate);
      budgets.push_back(q.job.steps);
    }
    ctx.Emit(EventType::kStageStarted, state.it, -1, "train", "",
             {{"candidates", candidates}, {"budgets", budgets}});
    auto cuts = std::make_shared<CutTracker>(ctx, state.it, queue);
    cuts->RecordHistory(state.candidates, queue);
    for (int c : candidates) ctx.pool->Submit(TrainingJob(ctx, state.it, c, cuts));
    bool finished = ctx.pool->RunAll([&ctx] { ctx.SafePoint(); }, [&ctx] { return ctx.Stopping(); },
                                     kStopGraceSeconds);
    if (!finished) return MakeError("stopped", ErrorCode::kCancelled);
    ctx.Emit(EventType::kStageFinished, state.it, -1, "train", "", {{"ok", true}});
    return Status::Ok();
  }

 private:
  // Before hours of training, not after them: every candidate's checkpoint
  // holds its replay buffer (about 1.3 GB for 300k Humanoid steps), and one
  // that cannot be written fails the candidate.
  static Status CheckSpace(const LoopContext& ctx, int it, const std::vector<QueuedJob>& queue) {
    std::vector<CheckpointPlan> plans;
    for (const QueuedJob& q : queue) {
      CheckpointPlan plan;
      plan.final_bytes =
          CheckpointBytes(*ctx.services.config, it, q.job, ctx.services.transition_bytes);
      std::error_code ec;
      const auto existing = fs::file_size(
          fs::path(ctx.services.store.paths().train_dir(it, q.candidate)) / kAgentFile, ec);
      if (!ec) plan.existing_bytes = static_cast<int64_t>(existing);
      plans.push_back(plan);
    }
    std::error_code ec;
    const fs::space_info space = fs::space(ctx.services.store.paths().root(), ec);
    if (ec) return Status::Ok();  // cannot tell: the writes will say
    return CheckCheckpointSpace(CheckpointDiskNeed(plans, ctx.services.config->jobs),
                                static_cast<int64_t>(space.available),
                                ctx.services.store.paths().root());
  }

  // a checkpoint's size at the end of the candidate's budget: its buffer
  // (a warm start's carries its source's), networks, optimiser and slack
  static int64_t CheckpointBytes(const RunConfig& config, int it, const JobRecord& job,
                                 int64_t transition_bytes) {
    int64_t transitions = BufferStepsBound(config, it);
    if (!job.warm_start)
      if (auto sac = TrainConfig(job)) transitions = std::min<int64_t>(sac->buffer_size, job.steps);
    constexpr int64_t kAgentAndSlackBytes = 64 << 20;
    return transitions * transition_bytes + kAgentAndSlackBytes;
  }

  // candidates with a reward and no final status
  static std::vector<int> Queue(const LoopContext& ctx, const IterationState& state) {
    std::vector<int> queue;
    for (int c : state.candidates)
      if (!IsFinal(ctx.StatusOf(state.it, c))) queue.push_back(c);
    return queue;
  }
};

}  // namespace

JobRecord MakeTrainingJob(const LoopContext& ctx, int it, int c) {
  const RunConfig& config = *ctx.services.config;
  JobRecord job;
  job.robot = RobotIdentity(ctx.services.robot);
  job.robot_hash = RobotFileHash(ctx.services.robot);
  auto reward = ctx.services.store.ReadAccepted(CodeKind::kReward, it, c);
  job.reward_library = reward ? reward->library : "";
  // EFG ran before training: the task's score of every periodic evaluation
  auto eval = ctx.services.store.ReadAccepted(CodeKind::kEval, it, -1);
  job.eval_library = eval ? eval->library : "";
  job.stop_after_successes = config.stop_after_successes;
  job.steps = config.steps;
  // a resumed candidate keeps the start it had; a new one looks for a source
  const std::optional<JobRecord> earlier = ctx.services.store.ReadJob(it, c);
  if (earlier && earlier->reward_library == job.reward_library)
    job.warm_start = earlier->warm_start;
  else
    job.warm_start = WarmStartSource(ctx, it, c);
  if (job.warm_start) {
    // one that failed trained from scratch with the full budget, and its
    // checkpoint is a from-scratch agent's: a resume goes on with that budget
    job.steps = job.warm_start->outcome.error.empty() ? RefineSteps(config) : config.steps;
    job.warm_start->fallback_steps = config.steps;
  }
  job.seed = config.seed + 1000ull * it + c;
  job.sac_overrides = config.sac_overrides;
  job.eval_episodes = config.eval_episodes;
  job.policy = config.best_checkpoint ? JudgedPolicy::kBest : JudgedPolicy::kLast;
  job.threads = 1;
  job.backend = config.backend;
  // a resumed candidate keeps the ids of its earlier jobs
  if (earlier) job.slurm_jobs = earlier->slurm_jobs;
  return job;
}

std::optional<WarmStartRecord> WarmStartSource(const LoopContext& ctx, int it, int c) {
  const RunConfig& config = *ctx.services.config;
  if (it == 0 || config.warm_start != WarmStartMode::kBest || c < config.fresh_candidates) return std::nullopt;
  if (FreshStartAsked(ctx, it)) return std::nullopt;
  const int best = PickBestIteration(ctx.carried.done);
  if (best < 0 || ctx.carried.done[best].best_candidate < 0) return std::nullopt;
  const int src_it = ctx.carried.done[best].iteration,
            src_c = ctx.carried.done[best].best_candidate;
  const fs::path job_dir = fs::absolute(ctx.services.store.paths().cand(it, c));
  const fs::path train = fs::absolute(ctx.services.store.paths().train_dir(src_it, src_c));
  if (!fs::exists(train / kAgentFile)) return std::nullopt;
  WarmStartRecord w;
  w.source = fs::relative(fs::absolute(ctx.services.store.paths().cand(src_it, src_c)),
                          fs::absolute(ctx.services.store.paths().root()))
                 .string();
  w.checkpoint = fs::relative(train / kAgentFile, job_dir).string();
  // The source's best agent, unless that is the one it inherited (a warm
  // start whose best evaluation is its step 0): starting there again would
  // throw away all the source trained and repeat its refinement from the
  // same point. Its last agent (in the checkpoint) carries that training on,
  // so iterations build on each other; the judged policy stays the best one.
  const auto src_job = ctx.services.store.ReadJob(src_it, src_c);
  const auto src_best = ReadJson((train / kBestEvalFile).string());
  const bool best_is_inherited = src_job && src_job->warm_start && src_best.ok() &&
                                 src_best->is_object() && src_best->value("step", -1LL) == 0;
  const bool use_best = !best_is_inherited && fs::exists(train / kBestAgentFile);
  if (use_best) w.agent = fs::relative(train / kBestAgentFile, job_dir).string();
  w.agent_kind = use_best ? AgentKind::kBest : AgentKind::kLast;
  return w;
}

int64_t RefineSteps(const RunConfig& config) {
  return config.refine_steps > 0 ? config.refine_steps : std::max<long long>(1, config.steps / 3);
}

int64_t TransitionBytes(int obs_dim, int act_dim, int state_dim) {
  return (2 * static_cast<int64_t>(std::max(obs_dim, 1)) + std::max(act_dim, 1) + 2) * sizeof(float) +
         static_cast<int64_t>(std::max(state_dim, 0)) * sizeof(double);
}

int64_t CheckpointDiskNeed(const std::vector<CheckpointPlan>& plans, int jobs) {
  int64_t growth = 0;
  std::vector<int64_t> sizes;
  for (const CheckpointPlan& p : plans) {
    growth += std::max<int64_t>(0, p.final_bytes - p.existing_bytes);
    sizes.push_back(p.final_bytes);
  }
  std::sort(sizes.rbegin(), sizes.rend());
  const size_t writing = std::min(sizes.size(), static_cast<size_t>(std::max(jobs, 1)));
  int64_t copies = 0;
  for (size_t i = 0; i < writing; ++i) copies += sizes[i];
  return growth + copies;
}

Status CheckCheckpointSpace(int64_t need, int64_t available, const std::string& run_dir) {
  if (need <= available) return Status::Ok();
  return MakeError(fmt::format(
      "not enough disk space for the training checkpoints (each holds its candidate's replay "
      "buffer): they need about {:.1f} GB more, and {:.1f} GB are free on the filesystem of {}. "
      "Free some space (earlier runs' train/agent.ckpt files are the large ones) and continue with "
      "`aro resume {}`, or train fewer --steps",
      need / 1e9, available / 1e9, run_dir, run_dir));
}

int64_t TrainingFileLimitMb(int64_t transition_bytes, int64_t steps) {
  // twice the buffer, plus the networks and optimiser state, with room to spare
  return std::max<int64_t>(512,
                           static_cast<int64_t>(2 * ReplayBufferMb(transition_bytes, steps)) + 256);
}

int64_t TrainingMemoryLimitMb(int64_t transition_bytes, int64_t steps) {
  // LibTorch reserves a lot of address space, which RLIMIT_AS counts; a
  // resume holds the buffer twice while it loads the checkpoint
  return 8192 + static_cast<int64_t>(2 * ReplayBufferMb(transition_bytes, steps));
}

std::unique_ptr<Stage> MakeTrainStage() { return std::make_unique<TrainStage>(); }

}  // namespace aro
