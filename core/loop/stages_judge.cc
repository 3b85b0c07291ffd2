// [SECTION] evaluate
// [SECTION] render
// [SECTION] PE
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <filesystem>
#include <type_traits>

#include "core/codegen/worker.h"
#include "core/common/fs.h"
#include "core/loop/stages.h"
#include "core/protocol/worker_messages.h"
#include "core/rl/trainer.h"
#include "core/sim/episode.h"
#include "core/sim/physics_facts.h"
#include "core/sim/robot.h"

namespace aro {

namespace fs = std::filesystem;

namespace {

// at most this many checkpoints of a long training go into the prompt:
// evenly spaced, the first and the last included
constexpr size_t kReflectionPoints = 10;

std::vector<size_t> ReflectionIndices(size_t n) {
  std::vector<size_t> out;
  if (n <= kReflectionPoints) {
    for (size_t i = 0; i < n; ++i) out.push_back(i);
    return out;
  }
  for (size_t k = 0; k < kReflectionPoints; ++k)
    out.push_back(k * (n - 1) / (kReflectionPoints - 1));
  return out;
}

// "[a, b, c]" with four significant digits: the LLM needs the trend, and
// sixteen digits per value cost tokens for nothing
template <typename T>
std::string SeriesText(const std::vector<T>& values, const std::vector<size_t>& at) {
  std::string out = "[";
  for (size_t k = 0; k < at.size(); ++k) {
    if (at[k] >= values.size()) continue;
    // steps whole ("10000", not "1e+04"); values to four digits
    if constexpr (std::is_integral_v<T>)
      out += fmt::format("{}{}", k ? ", " : "", values[at[k]]);
    else
      out += fmt::format("{}{:.4g}", k ? ", " : "", static_cast<double>(values[at[k]]));
  }
  return out + "]";
}

}  // namespace

std::vector<int> CandidatesWithStatus(const LoopContext& ctx, const IterationState& state,
                                      CandidateStatus status) {
  std::vector<int> out;
  for (int c : state.candidates)
    if (ctx.StatusOf(state.it, c) == status) out.push_back(c);
  return out;
}

nlohmann::json JudgedTraining(const RunStore& store, int it, int c) {
  nlohmann::json t = nlohmann::json::object();
  if (auto job = store.ReadJob(it, c)) {
    t["budget"] = job->steps;
    if (job->warm_start && job->warm_start->outcome.error.empty())
      t["warm_start"] = job->warm_start->source;
  }
  if (auto used = store.ReadEvaluatedPolicy(it, c)) {
    t["steps"] = used->steps;
    // the last policy is judged with --last-policy or when no evaluation kept one
    const bool best = fs::path(used->policy).filename() == kBestPolicyFile;
    t["judged_policy_step"] =
        best && used->best_eval_step >= 0 ? used->best_eval_step : used->steps;
  }
  if (auto stop = store.ReadCandidate(it, c).stopped_early)
    t["stopped_early"] = {{"reason", stop->reason}, {"step", stop->step}};
  return t;
}

std::string FormatReflection(const RewardTermHistory& terms, const MetricsRecord& metrics) {
  const std::vector<size_t> at = ReflectionIndices(terms.checkpoints.size());
  std::string out = "Per-term reward, mean per episode at each evaluation checkpoint (env steps ";
  out += SeriesText(terms.checkpoints, at);
  if (at.size() < terms.checkpoints.size())
    out += fmt::format("; {} of {} checkpoints", at.size(), terms.checkpoints.size());
  out += "):\n";
  for (const auto& [name, values] : terms.terms) out += "- " + name + ": " + SeriesText(values, at) + "\n";
  out += "Evaluation metrics of the trained policy (mean over episodes):\n";
  for (const auto& [name, agg] : metrics.metrics) out += fmt::format("- {}: {:.4g}\n", name, agg.mean);
  return out;
}

namespace {

//-----------------------------------------------------------------------------
// [SECTION] evaluate
//-----------------------------------------------------------------------------

// Runs the evaluation library over the recorded episodes in a sandboxed worker.
Result<MetricsRecord> EvaluateEpisodes(LoopContext& ctx, const std::string& eval_library,
                                       const std::vector<std::string>& episode_files,
                                       const std::string& dir) {
  const EvaluateRequest request{RobotIdentity(ctx.services.robot), eval_library, episode_files};
  WorkerLimits limits;
  limits.cpu_seconds = 120;
  limits.timeout_s = 180;
  WorkerSpec spec = SandboxedWorkerSpec({"evaluate", request.ToJson().dump()}, dir, limits);
  // a job may wait long in a cluster's queue: it pauses with the run and a
  // stop cancels it (a local evaluation is short and runs to its end)
  auto worker =
      ctx.services.config->backend == WorkerBackend::kSlurm
          ? ctx.pool->RunOne(
                std::move(spec), [&ctx] { ctx.SafePoint(); }, [&ctx] { return ctx.Stopping(); })
          : ctx.pool->RunOne(std::move(spec));
  if (!worker) return MakeError(worker.error());
  const WorkerExit& exit = (*worker)->exit();
  if (exit.killed && ctx.Stopping()) return MakeError("stopped", ErrorCode::kCancelled);
  for (const nlohmann::json& line : (*worker)->messages()) {
    auto m = MessageFromJson(line);
    if (!m) continue;
    if (const auto* result = std::get_if<EpisodeMetricsMessage>(&*m)) {
      MetricsRecord metrics;
      metrics.episodes = result->episodes;
      metrics.metrics = AggregateMetrics(metrics.episodes);
      return metrics;
    }
    if (const auto* error = std::get_if<ErrorMessage>(&*m))
      return MakeError(error->message.empty() ? "evaluation failed" : error->message);
  }
  if (!exit.violation.empty()) return MakeError(exit.violation);
  return MakeError("evaluation worker " + exit.Describe());
}

// The physics facts of the episodes (core/sim/physics_facts.h), measured in
// this process: no generated code runs. None (with a warning) when they
// cannot be measured; the metrics stand without them.
std::optional<PhysicsFacts> MeasureFacts(const LoopContext& ctx, int it, int c,
                                         const std::vector<std::string>& files) {
  auto model = LoadModel(ctx.services.robot.mjcf_path);
  std::vector<RecordedEpisode> episodes;
  for (const std::string& f : files)
    if (auto ep = LoadEpisode(f)) episodes.push_back(std::move(ep).value());
  Result<PhysicsFacts> facts = model ? MeasurePhysicsFacts(model->get(), episodes)
                                     : Result<PhysicsFacts>(MakeError(model.error()));
  if (facts) return std::move(facts).value();
  spdlog::warn("iteration {} candidate {}: no physics facts: {}", it, c, facts.error());
  return std::nullopt;
}

class EvaluateStage : public Stage {
 public:
  const char* name() const override { return "evaluate"; }
  bool Resume(LoopContext& ctx, IterationState& state) override {
    return state.eval.library.empty() || CandidatesWithStatus(ctx, state, CandidateStatus::kTrained).empty();
  }
  Status Run(LoopContext& ctx, IterationState& state) override {
    ctx.Emit(EventType::kStageStarted, state.it, -1, "evaluate");
    for (int c : CandidatesWithStatus(ctx, state, CandidateStatus::kTrained)) {
      if (ctx.Stopping()) return MakeError("stopped", ErrorCode::kCancelled);
      EvaluateOne(ctx, state, c);
    }
    ctx.Emit(EventType::kStageFinished, state.it, -1, "evaluate", "", {{"ok", true}});
    return Status::Ok();
  }

 private:
  static void EvaluateOne(LoopContext& ctx, const IterationState& state, int c) {
    const int it = state.it;
    auto files = ctx.services.store.EpisodeFiles(it, c);
    if (files.empty()) {
      ctx.SetStatus(it, c, CandidateStatus::kFailed, "training finished without evaluation episodes");
      return;
    }
    auto metrics =
        EvaluateEpisodes(ctx, state.eval.library, files, ctx.services.store.paths().cand(it, c));
    if (!metrics) {
      if (metrics.code() == ErrorCode::kCancelled) return;  // stopped: resume evaluates it
      ctx.SetStatus(it, c, CandidateStatus::kFailed, "evaluation function failed: " + metrics.error());
      return;
    }
    metrics->reward_terms = ctx.services.store.ReadRewardTerms(it, c);
    metrics->physics_facts = MeasureFacts(ctx, it, c, files);
    // unwritten metrics leave the candidate trained: resume evaluates it again
    if (!ctx.Written(ctx.services.store.WriteMetrics(it, c, *metrics))) return;
    ctx.Emit(EventType::kMetrics, it, c, "evaluate", "", metrics->MetricsJson());
    ctx.SetStatus(it, c, CandidateStatus::kEvaluated, "", metrics->task_score());
  }
};

//-----------------------------------------------------------------------------
// [SECTION] render
//-----------------------------------------------------------------------------

class RenderStage : public Stage {
 public:
  const char* name() const override { return "render"; }
  bool Resume(LoopContext& ctx, IterationState& state) override {
    return !ctx.services.config->render || Pending(ctx, state).empty();
  }
  Status Run(LoopContext& ctx, IterationState& state) override {
    for (int c : Pending(ctx, state)) {
      if (ctx.Stopping()) return MakeError("stopped", ErrorCode::kCancelled);
      auto files = ctx.services.store.EpisodeFiles(state.it, c);
      if (files.empty()) continue;
      ctx.Emit(EventType::kStageStarted, state.it, c, "render");
      const CandidatePaths cand = ctx.services.store.paths().candidate(state.it, c);
      Status s = RenderInWorker(*ctx.launcher, files.front(), cand.video(), cand.keyframes(),
                                ctx.services.config->render_quality);
      if (!s) {
        // a failed video never fails the run
        spdlog::warn("rendering iteration {} candidate {}: {}", state.it, c, s.error());
        ctx.Emit(EventType::kError, state.it, c, "render", s.error());
      }
      ctx.Emit(EventType::kStageFinished, state.it, c, "render", "", {{"ok", s.ok()}});
    }
    return Status::Ok();
  }

 private:
  // evaluated candidates without a video, that have an episode to show
  static std::vector<int> Pending(const LoopContext& ctx, const IterationState& state) {
    std::vector<int> out;
    for (int c : CandidatesWithStatus(ctx, state, CandidateStatus::kEvaluated))
      if (!FileExists(ctx.services.store.paths().video(state.it, c)) &&
          !ctx.services.store.EpisodeFiles(state.it, c).empty())
        out.push_back(c);
    return out;
  }
};

//-----------------------------------------------------------------------------
// [SECTION] PE
//-----------------------------------------------------------------------------

class PeStage : public Stage {
 public:
  const char* name() const override { return "pe"; }
  bool Resume(LoopContext& ctx, IterationState& state) override {
    return ctx.services.store.ReadVerdict(state.it).has_value();
  }
  Status Run(LoopContext& ctx, IterationState& state) override {
    const int it = state.it;
    IterationSummary s = ctx.services.store.SummarizeIteration(it, ctx.services.config->candidates);
    VerdictRecord verdict;
    if (s.best_candidate < 0) {
      // nothing trained: the next iteration gets the failure reasons
      verdict.analysis = "no candidate finished training and evaluation";
      for (auto& c : s.candidates)
        verdict.suggestions.push_back(
            fmt::format("candidate {} {}: {}", c.candidate, CandidateStatusName(c.status), c.reason));
    } else {
      auto judged = Judge(ctx, state, s);
      if (!judged) return Status(MakeError(judged.error(), judged.code()));
      verdict = *judged;
    }
    ctx.SafePoint();
    // an override that agrees with the PE changes nothing and is not one
    if (std::optional<bool> accept = ctx.edits.TakeVerdictOverride();
        accept && *accept != verdict.satisfied) {
      verdict.overridden = true;
      verdict.pe_satisfied = verdict.satisfied;
      verdict.satisfied = *accept;
    }
    verdict.reward_reflection = ctx.carried.reward_reflection;
    verdict.wall_s = MonotonicSeconds() - state.start_s;
    if (auto st = ctx.services.store.WriteVerdict(it, verdict); !st) return st;
    ctx.Emit(EventType::kVerdict, it, verdict.best_candidate, "pe", verdict.analysis, verdict.ToJson());
    return Status::Ok();
  }

 private:
  // the PE's verdict on the iteration's best candidate
  static Result<VerdictRecord> Judge(LoopContext& ctx, const IterationState& state,
                                     const IterationSummary& s) {
    const int it = state.it, c = s.best_candidate;
    ctx.Emit(EventType::kStageStarted, it, c, "pe");
    MetricsRecord metrics = ctx.services.store.ReadMetrics(it, c).value_or(MetricsRecord());
    auto reward = ctx.services.store.ReadAccepted(CodeKind::kReward, it, c);
    PeInputs in;
    in.robot = RobotIdentity(ctx.services.robot);
    in.task = ctx.carried.task;
    in.environment_description = state.description;
    in.example_code = ctx.ExampleCode(CodeKind::kReward, /*or_hopper=*/false);
    in.reward_code = reward ? reward->code : "";
    in.evaluation_code = state.eval.code;
    in.performance = {{"episodes", metrics.episodes.size()},
                      {"metrics", metrics.MetricsJson()},
                      {"reward_terms", metrics.reward_terms.ToJson()},
                      {"training", JudgedTraining(ctx.services.store, it, c)},
                      {"candidate", c},
                      {"iteration", it}};
    in.physics_facts = metrics.physics_facts;
    in.history = ctx.History();
    const std::string keyframes = ctx.services.store.paths().keyframes(it, c);
    if (ctx.services.config->keyframes_to_pe && FileExists(keyframes))
      if (auto png = ReadFile(keyframes)) in.keyframes_png.push_back(*png);
    ctx.SafePoint();
    if (ctx.Stopping()) return MakeError("stopped", ErrorCode::kCancelled);
    auto parsed =
        ctx.Exchanged(RunPe(ctx.Call(LlmModule::kPe, it, c, 0), in), LlmModule::kPe, it, c, 0);
    if (!parsed) return MakeError(parsed.error(), parsed.code());  // "pe: ..."
    VerdictRecord v;
    v.satisfied = parsed->satisfied;
    v.analysis = parsed->analysis;
    v.suggestions = parsed->suggestions;
    v.fresh_start = parsed->fresh_start;
    v.best_candidate = c;
    v.task_score = s.best_score;
    ctx.carried.reward_reflection = FormatReflection(metrics.reward_terms, metrics);
    ctx.carried.previous_reward = in.reward_code;
    return v;
  }
};

}  // namespace

std::unique_ptr<Stage> MakeEeStage();
std::unique_ptr<Stage> MakeRfgStage();
std::unique_ptr<Stage> MakeTrainStage();
std::unique_ptr<Stage> MakeEfgStage();

std::vector<std::unique_ptr<Stage>> MakeIterationStages() {
  std::vector<std::unique_ptr<Stage>> stages;
  stages.push_back(MakeEeStage());
  stages.push_back(MakeRfgStage());
  // the evaluation function needs the task, not a policy: written before
  // training, it scores every periodic evaluation (early stops, the kept policy)
  stages.push_back(MakeEfgStage());
  stages.push_back(MakeTrainStage());
  stages.push_back(std::make_unique<EvaluateStage>());
  stages.push_back(std::make_unique<RenderStage>());
  stages.push_back(std::make_unique<PeStage>());
  return stages;
}

}  // namespace aro
