// [SECTION] opening a run
// [SECTION] the iteration driver
// [SECTION] the run
#include "core/loop/loop.h"

#include <filesystem>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "core/codegen/worker.h"
#include "core/common/fs.h"
#include "core/llm/transcript.h"
#include "core/loop/loop_context.h"
#include "core/loop/slurm.h"
#include "core/loop/stages.h"
#include "core/rl/sac_config.h"
#include "core/run/run_lock.h"
#include "core/sim/describe.h"
#include "core/sim/env.h"
#include "core/sim/robot.h"

namespace aro {

namespace fs = std::filesystem;

// What the loop owns behind the services it hands the stages.
struct LoopOwned {
  std::unique_ptr<LlmProvider> provider;
  std::unique_ptr<TranscriptWriter> transcript;
  std::unique_ptr<UsageMeter> usage = std::make_unique<UsageMeter>();
  std::unique_ptr<RecordingProvider> recording;
  std::unique_ptr<PromptLibrary> prompts;
};

struct AroLoop::Impl {
  Impl(LoopServices services, LoopOwned owned, RunLock held)
      : owned(std::move(owned)), ctx(std::move(services)), lock(std::move(held)) {}

  LoopOwned owned;
  LoopContext ctx;
  RunLock lock;  // this process drives the run while the loop exists
  std::unique_ptr<WorkerLauncher> launcher = std::make_unique<LocalLauncher>();
  bool launcher_set = false;  // by SetLauncher: the config's backend does not apply
  bool launcher_ready = false;
  std::vector<std::unique_ptr<Stage>> stages = MakeIterationStages();

  // The config's launcher, checked once per session before its first worker.
  Status PrepareLauncher() {
    if (launcher_ready) return Status::Ok();
    if (!launcher_set && ctx.services.config->backend == WorkerBackend::kSlurm)
      launcher =
          std::make_unique<SlurmLauncher>(ctx.services.config->slurm, ctx.services.store.root());
    if (Status s = launcher->Prepare(); !s) return s;
    launcher_ready = true;
    return Status::Ok();
  }

  // Runs the stages of iteration `it` that the store does not show as done.
  Status RunIteration(int it) {
    IterationState state;
    state.it = it;
    state.start_s = MonotonicSeconds();
    if (Status s = ctx.Written(MakeDirs(ctx.services.store.paths().iter(it))); !s) return s;
    state.suggestions = ctx.StartSuggestions(it);
    WorkerPool pool(launcher.get(), ctx.services.config->jobs);
    ctx.launcher = launcher.get();
    ctx.pool = &pool;
    Status status = Status::Ok();
    for (auto& stage : stages) {
      if (ctx.Stopping()) break;
      if (stage->Resume(ctx, state)) continue;
      status = stage->Run(ctx, state);
      if (!status) break;
    }
    ctx.pool = nullptr;
    if (!ctx.write_failure().empty()) return MakeError(ctx.write_failure());
    if (ctx.Stopping()) return Status(MakeError("stopped", ErrorCode::kCancelled));
    return status;
  }

  // An iteration finished in an earlier session: its outcome and what it
  // hands the next one.
  void TakeFinished(int it, const VerdictRecord& verdict) {
    IterationSummary s = ctx.services.store.SummarizeIteration(it, ctx.services.config->candidates);
    ctx.carried.done.push_back(s);
    ctx.carried.judge_suggestions = s.suggestions;
    ctx.carried.reward_reflection = verdict.reward_reflection;
    if (verdict.best_candidate >= 0)
      if (auto reward =
              ctx.services.store.ReadAccepted(CodeKind::kReward, it, verdict.best_candidate))
        ctx.carried.previous_reward = reward->code;
  }
};

//-----------------------------------------------------------------------------
// [SECTION] opening a run
//-----------------------------------------------------------------------------

AroLoop::~AroLoop() = default;

Result<std::unique_ptr<AroLoop>> AroLoop::Create(const std::string& run_dir, const RunConfig& config,
                                                 const LlmSettings& llm) {
  if (config.task.find_first_not_of(" \t\n") == std::string::npos)
    return MakeError("the task is empty: say in a sentence what the robot should do",
                     ErrorCode::kInvalidInput);
  auto robot = FindRobot(config.robot);
  if (!robot) return MakeError(robot.error(), ErrorCode::kInvalidInput);
  // settings a worker would reject, and a task the LLM provider refuses to
  // read, fail here, before anything is created
  if (Status s = SacConfig().SetAll(config.sac_overrides); !s)
    return MakeError("bad --sac setting: " + s.error(), ErrorCode::kInvalidInput);
  {
    auto provider = MakeProvider(llm);
    if (!provider) return MakeError(provider.error(), ErrorCode::kInvalidInput);
    if (Status s = (*provider)->CheckTask(RobotIdentity(*robot), config.task); !s)
      return MakeError(s.error(), ErrorCode::kInvalidInput);
  }
  RunRecord record;
  record.config = config;
  // one identity in every process: a name, or the absolute path of the file
  record.config.robot = RobotIdentity(*robot);
  record.llm = llm;
  record.task = config.task;
  record.robot = record.config.robot;
  auto store = RunStore::Create(run_dir, record);
  if (!store) return MakeError(store.error());
  return Open(run_dir, &llm);
}

Result<std::unique_ptr<AroLoop>> AroLoop::Open(const std::string& run_dir,
                                               const LlmSettings* llm_override) {
  // absolute: workers run with the candidate folder as their working directory
  auto store = RunStore::Open(fs::absolute(run_dir).lexically_normal().string());
  if (!store) return MakeError(store.error());
  auto run = store->ReadRun();
  if (!run) return MakeError(run.error());
  auto lock = RunLock::Acquire(store->root(), ThisCommandLine());
  if (!lock) return MakeError(lock.error(), lock.code());
  std::unique_ptr<AroLoop> loop(new AroLoop());
  loop->run_dir_ = run_dir;
  loop->config_ = run->config;
  loop->llm_ = llm_override ? *llm_override : run->llm;
  LoopServices services{*store, &loop->config_};
  services.events = &loop->events_;
  services.commands = &loop->commands_;
  services.stop_requested = &loop->stop_requested_;
  services.cancel_requested = &loop->cancel_requested_;
  services.paused = &loop->paused_;
  auto robot = FindRobot(loop->config_.robot);
  if (!robot) return MakeError(robot.error());
  services.robot = *robot;
  auto model = LoadModel(robot->mjcf_path);
  if (!model) return MakeError(model.error());
  const mjModel* m = model->get();
  services.programmatic_description = DescribeEnvironment(*robot, m);
  services.transition_bytes = TransitionBytes(robot->obs_dim, m->nu, ReplayStateSize(m));
  auto mjcf = ReadFile(robot->mjcf_path);
  services.environment_code = mjcf ? *mjcf : "";
  LoopOwned owned;
  auto provider = MakeProvider(loop->llm_);
  if (!provider) return MakeError(provider.error());
  owned.provider = std::move(provider).value();
  owned.transcript = std::make_unique<TranscriptWriter>(store->paths().transcript());
  owned.usage->SetPrices(loop->llm_.price_input_per_mtok, loop->llm_.price_output_per_mtok);
  owned.recording = std::make_unique<RecordingProvider>(owned.provider.get(),
                                                        owned.transcript.get(), owned.usage.get());
  owned.prompts = std::make_unique<PromptLibrary>(loop->llm_.prompt_dir);
  services.llm = owned.recording.get();
  services.prompts = owned.prompts.get();
  auto impl =
      std::make_unique<Impl>(std::move(services), std::move(owned), std::move(lock).value());
  LoopContext& ctx = impl->ctx;
  ctx.carried.task = run->task;
  // commands an earlier loop acknowledged are not applied again; what was
  // sent before this process took the lock is older than this session
  ctx.command_offset = store->DrainedCommandOffset();
  ctx.session_offset = store->CommandsSize();
  ctx.edits.RestoreSuggestions(store->ReadPendingSuggestions());
  impl->owned.recording->SetRecordFailureHandler([&ctx](const Status& s) { (void)ctx.Written(s); });
  loop->impl_ = std::move(impl);
  return loop;
}

void AroLoop::SetLauncher(std::unique_ptr<WorkerLauncher> launcher) {
  impl_->launcher = std::move(launcher);
  impl_->launcher_set = true;
  impl_->launcher_ready = false;
}

Status AroLoop::SetBackend(WorkerBackend backend, const SlurmSettings& slurm) {
  RunConfig changed = config_;
  changed.backend = backend;
  changed.slurm = slurm;
  impl_->launcher_ready = false;
  return RecordConfig(changed);
}

Status AroLoop::ExtendIterations(int iterations) {
  if (iterations <= config_.iterations) return Status::Ok();
  RunConfig raised = config_;
  raised.iterations = iterations;
  return RecordConfig(raised);
}

Status AroLoop::ExtendSteps(int64_t steps) {
  if (steps <= config_.steps) return Status::Ok();
  RunConfig raised = config_;
  raised.steps = steps;
  return RecordConfig(raised);
}

Status AroLoop::RecordConfig(const RunConfig& config) {
  if (Status s = impl_->ctx.services.store.UpdateRun([&](RunRecord& r) { r.config = config; }); !s)
    return s;
  config_ = config;
  return Status::Ok();
}

//-----------------------------------------------------------------------------
// [SECTION] the run
//-----------------------------------------------------------------------------

namespace {

// run.json's wall_s covers every session of the run; it is brought up to
// date after each iteration and, while training, once a minute
// (SetWallTimeInterval), so a report on a run that is still going (or was
// killed) counts all but its last minute
class SessionClock {
 public:
  explicit SessionClock(const RunStore& store) : start_(MonotonicSeconds()) {
    auto run = store.ReadRun();
    earlier_s_ = run ? run->wall_s : 0.0;
  }
  double session_s() const { return MonotonicSeconds() - start_; }
  double total_s() const { return earlier_s_ + session_s(); }

 private:
  double start_;
  double earlier_s_ = 0;
};

// run.json as the session ends: the status, the task now, every session's
// wall time and tokens, which the summary then says as `aro report` will
Status RecordRunEnd(const RunStore& store, const std::string& task, double wall_s,
                    const UsageTotals& usage, RunSummary* summary) {
  return store.UpdateRun([&](RunRecord& r) {
    r.status = summary->status;
    r.task = task;
    r.updated = NowIso();
    r.wall_s = wall_s;
    r.prompt_tokens += usage.prompt_tokens;
    r.completion_tokens += usage.completion_tokens;
    if (!summary->message.empty()) r.message = summary->message;
    summary->wall_s = r.wall_s;
    summary->prompt_tokens = r.prompt_tokens;
    summary->completion_tokens = r.completion_tokens;
  });
}

}  // namespace

RunSummary AroLoop::Run() {
  LoopContext& ctx = impl_->ctx;
  const RunStore& store = ctx.services.store;
  RunSummary summary;
  SessionClock clock(store);
  double recorded_at_s = 0;  // the session's time when run.json last got it
  auto record_progress = [&] {
    recorded_at_s = clock.session_s();
    (void)ctx.Written(store.UpdateRun([&](RunRecord& r) {
      r.status = RunStatus::kRunning;
      r.updated = NowIso();
      r.wall_s = clock.total_s();
    }));
  };
  // the event stream is kept on disk so a GUI can attach to a batch run
  int sub = events_.Subscribe([&](const Event& e) {
    // a humanoid iteration trains for over an hour: a session killed in it
    // keeps the time it trained (progress comes on the loop's thread)
    if (e.type == EventType::kTrainingProgress && clock.session_s() - recorded_at_s >= wall_time_interval_s_)
      record_progress();
    if (e.type == EventType::kLlmDelta || e.type == EventType::kTrainingProgress) return;
    (void)ctx.Written(store.AppendEvent(e));
  });
  ctx.Emit(EventType::kRunStarted, -1, -1, "", ctx.carried.task, config_.ToJson());
  // a killed run can leave half-written checkpoints of hundreds of MB
  if (int stale = RemoveStaleTemporaries(store.root()); stale > 0)
    spdlog::info("removed {} temporary file(s) of interrupted writes", stale);
  record_progress();
  bool best_written = false;  // by this session, after an iteration it finished
  auto finish = [&](RunStatus status) {
    UsageTotals usage = impl_->owned.usage->Total();
    summary.cost_usd = usage.cost_usd;
    summary.config = config_;
    summary.iterations = ctx.carried.done;
    // best.json from every finished iteration when this session wrote none:
    // an earlier session's write of it may have failed after its verdict
    if (!ctx.carried.done.empty() && !best_written)
      (void)ctx.Written(store.WriteBest(ctx.carried.done));
    if (!ctx.write_failure().empty()) {
      summary.message = ctx.write_failure();
      status = RunStatus::kFailed;
      ctx.Emit(EventType::kError, -1, -1, "", summary.message);
    }
    summary.status = status;
    store.FillBest(&summary);
    Status recorded = RecordRunEnd(store, ctx.carried.task, clock.total_s(), usage, &summary);
    // run.json keeps saying running, which a report shows as stopped (resumable)
    if (!recorded) {
      (void)ctx.Written(recorded);
      summary.status = status = RunStatus::kFailed;
      if (summary.message.empty()) summary.message = ctx.write_failure();
    }
    ctx.RefuseCommandsLeft(fmt::format("the run ended ({}) before a safe point took it",
                                       RunStatusName(status)));
    ctx.Emit(EventType::kRunFinished, -1, -1, "", summary.message,
             {{"status", RunStatusName(status)}, {"best_score", summary.best_score}});
    events_.Unsubscribe(sub);
    return summary;
  };

  for (int it = 0; it < config_.iterations; ++it) {
    if (auto verdict = store.ReadVerdict(it)) {
      // finished earlier (resume): take its outcome and suggestions
      impl_->TakeFinished(it, *verdict);
      if (ctx.carried.done.back().satisfied) return finish(RunStatus::kSatisfied);
      continue;
    }
    ctx.SafePoint();
    if (ctx.Stopping())
      return finish(ctx.services.cancel_requested->load() ? RunStatus::kCancelled
                                                          : RunStatus::kStopped);
    if (Status s = impl_->PrepareLauncher(); !s) {
      summary.message = s.error();
      ctx.Emit(EventType::kError, it, -1, "", summary.message);
      return finish(RunStatus::kFailed);
    }
    if (Status s = impl_->RunIteration(it); !s) {
      if (ctx.Stopping())
        return finish(ctx.services.cancel_requested->load() ? RunStatus::kCancelled
                                                            : RunStatus::kStopped);
      summary.message = s.error();
      ctx.Emit(EventType::kError, it, -1, "", summary.message);
      return finish(RunStatus::kFailed);
    }
    IterationSummary s = store.SummarizeIteration(it, config_.candidates);
    ctx.carried.done.push_back(s);
    if (!ctx.Written(store.WriteBest(ctx.carried.done))) return finish(RunStatus::kFailed);
    best_written = true;
    if (s.satisfied) return finish(RunStatus::kSatisfied);
    record_progress();
    ctx.carried.judge_suggestions = s.suggestions;
  }
  return finish(RunStatus::kNotSatisfied);
}

}  // namespace aro
