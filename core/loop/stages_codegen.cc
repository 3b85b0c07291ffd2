// [SECTION] checking generated code
// [SECTION] generation with repair
// [SECTION] EE
// [SECTION] RFG
// [SECTION] EFG
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <filesystem>
#include <map>

#include "core/codegen/smoke.h"
#include "core/codegen/worker.h"
#include "core/common/fs.h"
#include "core/llm/reply_parser.h"
#include "core/loop/stages.h"

namespace aro {
namespace {

namespace fs = std::filesystem;

//-----------------------------------------------------------------------------
// [SECTION] checking generated code
//-----------------------------------------------------------------------------

// Screens, compiles (into `dir`) and smoke-tests code in a sandboxed child.
CheckRecord CheckGeneratedCode(const std::string& code, CodeKind kind, const std::string& robot,
                               const std::string& dir) {
  CheckResult r = CheckCandidate(code, kind, robot, fs::absolute(dir).string());
  CheckRecord out;
  out.ok = r.ok;
  out.stage = r.ok ? CheckStage::kOk : ParseCheckStage(r.stage).value_or(CheckStage::kRun);
  out.diagnostics = r.Diagnostics();
  // the stage is its own field: the message does not repeat it
  // ("failed at compile: FAILED at compile: ..." in the status line)
  out.message = r.ok ? "OK" : r.message;
  if (r.ok) out.library = r.compile.library_path;
  return out;
}

//-----------------------------------------------------------------------------
// [SECTION] generation with repair
//-----------------------------------------------------------------------------

// the RFG prompt's inputs, with the last attempt's errors
RfgInputs RewardInputs(LoopContext& ctx, const IterationState& state, const std::string& last_code,
                       const std::string& errors) {
  RfgInputs in;
  in.robot = RobotIdentity(ctx.services.robot);
  in.task = ctx.carried.task;
  in.environment_description = state.description;
  in.example_code = ctx.ExampleCode(CodeKind::kReward);
  in.suggestions = state.suggestions;
  in.reward_reflection = ctx.carried.reward_reflection;
  in.previous_code = ctx.carried.previous_reward;
  in.history = ctx.History();
  in.last_code = last_code;
  in.errors = errors;
  return in;
}

// One request for code: the RFG or EFG prompt with the last attempt's errors.
Result<CodeResult> AskForCode(LoopContext& ctx, CodeKind kind, const IterationState& state,
                              int cand, int attempt, const std::string& last_code,
                              const std::string& errors) {
  const LlmModule module = CodeModule(kind);
  const int it = state.it;
  if (kind == CodeKind::kReward) {
    RfgInputs in = RewardInputs(ctx, state, last_code, errors);
    return ctx.Exchanged(RunRfg(ctx.Call(module, it, cand, attempt), in), module, it, cand, attempt);
  }
  EfgInputs in;
  in.robot = RobotIdentity(ctx.services.robot);
  in.task = ctx.carried.task;
  in.environment_description = state.description;
  in.example_code = ctx.ExampleCode(kind);
  in.suggestions = state.suggestions;
  in.last_code = last_code;
  in.errors = errors;
  return ctx.Exchanged(RunEfg(ctx.Call(module, it, cand, attempt), in), module, it, cand, attempt);
}

// A new attempt: ask, write the code, check it, record the check. An error
// return is a provider failure (network, key, a task the rules provider
// cannot read), which ends the repair; a reply without usable code is a
// failed attempt that the next one repairs. `asked` is the reply when it was
// asked for already (or the draft kept on disk).
Result<CodeAttempt> MakeAttempt(LoopContext& ctx, CodeKind kind, const IterationState& state,
                                int cand, int a, const std::string& last_code,
                                const std::string& errors, const Result<CodeResult>* asked) {
  const LlmModule module = CodeModule(kind);
  const int it = state.it;
  const std::string dir = ctx.services.store.AttemptDir(kind, it, cand, a);
  ctx.SafePoint();
  if (ctx.Stopping()) return MakeError("stopped", ErrorCode::kCancelled);
  auto extracted =
      asked != nullptr ? *asked : AskForCode(ctx, kind, state, cand, a, last_code, errors);
  if (!extracted && extracted.code() != ErrorCode::kUnusableReply)
    return MakeError(extracted.error(), extracted.code());  // it names its module
  CodeAttempt attempt;
  attempt.dir = dir;
  CheckRecord check;
  if (!extracted) {
    check.stage = CheckStage::kParse;
    check.message = extracted.error();
  } else {
    attempt.code = extracted->code;
    if (auto s = ctx.services.store.WriteAttemptCode(dir, kind, attempt.code); !s)
      return MakeError(s.error());
    ctx.Emit(EventType::kStageStarted, it, cand, std::string(LlmModuleName(module)) + "_check");
    check = CheckGeneratedCode(attempt.code, kind, RobotIdentity(ctx.services.robot), dir);
  }
  if (auto s = ctx.services.store.WriteAttemptCheck(dir, check); !s) return MakeError(s.error());
  attempt.check = check;
  return attempt;
}

}  // namespace

Result<AcceptedCode> GenerateWithRepair(LoopContext& ctx, CodeKind kind,
                                        const IterationState& state, int cand,
                                        const Result<CodeResult>* first_reply) {
  const LlmModule module = CodeModule(kind);
  const int it = state.it;
  std::string last_code, errors;
  for (int a = 0; a < ctx.services.config->repair_attempts; ++a) {
    if (ctx.Stopping()) return MakeError("stopped", ErrorCode::kCancelled);
    const std::string dir = ctx.services.store.AttemptDir(kind, it, cand, a);
    // a finished attempt on disk (resume): reuse its outcome
    // (a reply without usable code is finished too: its check says why)
    CodeAttempt attempt = ctx.services.store.ReadAttempt(dir, kind);
    if (attempt.check && (!attempt.code.empty() || attempt.check->stage == CheckStage::kParse)) {
      if (attempt.check->ok && !FileExists(attempt.check->library))
        attempt.check =
            CheckGeneratedCode(attempt.code, kind, RobotIdentity(ctx.services.robot), dir);
    } else {
      // a draft kept on disk before its check (a stop came between the two)
      // is checked, not asked for again
      const Result<CodeResult> kept(CodeResult{attempt.code});
      const Result<CodeResult>* asked = !attempt.code.empty() ? &kept
                                        : a == 0              ? first_reply
                                                              : nullptr;
      auto made = MakeAttempt(ctx, kind, state, cand, a, last_code, errors, asked);
      if (!made) return MakeError(made.error(), made.code());
      attempt = std::move(made).value();
    }
    const CheckRecord& check = *attempt.check;
    ctx.Emit(EventType::kCodeChecked, it, cand, LlmModuleName(module), check.message,
             {{"kind", CodeKindName(kind)},
              {"attempt", a},
              {"ok", check.ok},
              {"stage", CheckStageName(check.stage)}});
    if (check.ok) return AcceptedCode{attempt.code, check.library};
    last_code = attempt.code;
    errors = fmt::format("stage: {}\n{}", CheckStageName(check.stage), check.message);
  }
  return MakeError(fmt::format("{} failed after {} attempts; last error: {}", LlmModuleName(module),
                               ctx.services.config->repair_attempts,
                               errors.empty() ? std::string("no attempt made") : errors));
}

namespace {

//-----------------------------------------------------------------------------
// [SECTION] EE
//-----------------------------------------------------------------------------

class EeStage : public Stage {
 public:
  const char* name() const override { return "ee"; }
  bool Resume(LoopContext& ctx, IterationState& state) override {
    auto text = ctx.services.store.ReadEnvDescription(state.it);
    if (!text) return false;
    state.description = *text;
    return true;
  }
  Status Run(LoopContext& ctx, IterationState& state) override {
    ctx.Emit(EventType::kStageStarted, state.it, -1, "ee");
    EeInputs in;
    in.robot = RobotIdentity(ctx.services.robot);
    in.task = ctx.carried.task;
    in.environment_code = ctx.services.environment_code;
    in.programmatic_description = ctx.services.programmatic_description;
    in.suggestions = state.suggestions;
    ctx.SafePoint();
    if (ctx.Stopping()) return MakeError("stopped", ErrorCode::kCancelled);
    auto description = ctx.Exchanged(RunEe(ctx.Call(LlmModule::kEe, state.it, -1, 0), in),
                                     LlmModule::kEe, state.it, -1, 0);
    // the module's error names it ("ee: ...")
    if (!description) return MakeError(description.error(), description.code());
    if (auto s = ctx.services.store.WriteEnvDescription(state.it, *description); !s) return s;
    state.description = *description;
    ctx.Emit(EventType::kStageFinished, state.it, -1, "ee", "", {{"ok", true}});
    return Status::Ok();
  }
};

//-----------------------------------------------------------------------------
// [SECTION] RFG
//-----------------------------------------------------------------------------

class RfgStage : public Stage {
 public:
  const char* name() const override { return "rfg"; }

  bool Resume(LoopContext& ctx, IterationState& state) override {
    state.candidates.clear();
    for (int c = 0; c < ctx.services.config->candidates; ++c) {
      if (ctx.services.store.ReadAccepted(CodeKind::kReward, state.it, c))
        state.candidates.push_back(c);
      else if (ctx.StatusOf(state.it, c) != CandidateStatus::kFailed) return false;
    }
    return true;
  }

  Status Run(LoopContext& ctx, IterationState& state) override {
    ctx.Emit(EventType::kStageStarted, state.it, -1, "rfg");
    state.candidates.clear();
    const std::map<int, Result<CodeResult>> first = AskFirstAttempts(ctx, state);
    for (int c = 0; c < ctx.services.config->candidates; ++c) {
      ctx.SafePoint();
      if (ctx.Stopping()) return MakeError("stopped", ErrorCode::kCancelled);
      if (ctx.services.store.ReadAccepted(CodeKind::kReward, state.it, c)) {
        state.candidates.push_back(c);
        continue;
      }
      if (ctx.StatusOf(state.it, c) == CandidateStatus::kFailed) continue;  // RFG gave up earlier
      auto asked = first.find(c);
      const bool users = c == 0 && ctx.edits.has_reward();
      Result<AcceptedCode> gen =
          users ? CheckUserReward(ctx, state.it, c)
                : GenerateWithRepair(ctx, CodeKind::kReward, state, c,
                                     asked == first.end() ? nullptr : &asked->second);
      // an edit that passed when it was sent can fail now (the robot or the
      // API changed): RFG writes this candidate instead, so the iteration
      // still trains one; the edit's failed check stays in its user folder
      if (users && !gen && gen.code() != ErrorCode::kCancelled && !ctx.Stopping()) {
        spdlog::warn("iteration {}: {}; RFG writes candidate {} instead", state.it, gen.error(), c);
        gen = GenerateWithRepair(ctx, CodeKind::kReward, state, c);
      }
      if (ctx.Stopping()) return MakeError("stopped", ErrorCode::kCancelled);
      // a provider error or a reward that failed every check: this candidate
      // fails with the reason, the others go on
      if (!gen) {
        ctx.SetStatus(state.it, c, CandidateStatus::kFailed, gen.error());
        continue;
      }
      if (auto s = ctx.services.store.WriteAccepted(CodeKind::kReward, state.it, c, *gen); !s)
        return s;
      state.candidates.push_back(c);
    }
    ctx.Emit(EventType::kStageFinished, state.it, -1, "rfg", "",
             {{"ok", !state.candidates.empty()}, {"candidates", state.candidates}});
    return Status::Ok();
  }

 private:
  // The first attempts of the candidates that need one (no code on disk),
  // asked for as the choices of one request (n sampling: the prompt is the
  // same for all and is paid once where the provider can), one request per
  // run of consecutive candidates, since choices answer as consecutive
  // candidates. Repairs go per candidate. A single candidate asks alone.
  static std::map<int, Result<CodeResult>> AskFirstAttempts(LoopContext& ctx,
                                                            const IterationState& state) {
    std::vector<int> pending;
    for (int c = 0; c < ctx.services.config->candidates; ++c) {
      if (c == 0 && ctx.edits.has_reward()) continue;
      if (ctx.services.store.ReadAccepted(CodeKind::kReward, state.it, c) ||
          ctx.StatusOf(state.it, c) == CandidateStatus::kFailed)
        continue;
      CodeAttempt done = ctx.services.store.ReadAttempt(
          ctx.services.store.AttemptDir(CodeKind::kReward, state.it, c, 0), CodeKind::kReward);
      if (done.code.empty() && !done.check) pending.push_back(c);
    }
    std::map<int, Result<CodeResult>> out;
    if (pending.size() < 2) return out;
    ctx.SafePoint();
    if (ctx.Stopping()) return out;
    const RfgInputs in = RewardInputs(ctx, state, "", "");
    for (size_t i = 0; i < pending.size();) {
      std::vector<ModuleCall> calls;
      for (size_t j = i; j < pending.size() && pending[j] == pending[i] + int(j - i); ++j)
        calls.push_back(ctx.Call(LlmModule::kRfg, state.it, pending[j], 0));
      auto replies = RunRfgChoices(calls, in);
      for (size_t k = 0; k < replies.size(); ++k, ++i) {
        auto reply = ctx.Exchanged(std::move(replies[k]), LlmModule::kRfg, state.it, pending[i], 0);
        KeepDraft(ctx, state.it, pending[i], reply);
        out.emplace(pending[i], std::move(reply));
      }
    }
    return out;
  }

  // Every draft goes to its attempt folder as it arrives: the candidates
  // are checked and repaired one after another, and a stop before a later
  // one's turn must not lose the reply it was paid for (the resumed run
  // checks the kept code, or repairs the kept parse failure).
  static void KeepDraft(LoopContext& ctx, int it, int c, const Result<CodeResult>& reply) {
    const std::string dir = ctx.services.store.AttemptDir(CodeKind::kReward, it, c, 0);
    if (reply) {
      (void)ctx.Written(ctx.services.store.WriteAttemptCode(dir, CodeKind::kReward, reply->code));
    } else if (reply.code() == ErrorCode::kUnusableReply) {
      CheckRecord check;
      check.stage = CheckStage::kParse;
      check.message = reply.error();
      (void)ctx.Written(ctx.services.store.WriteAttemptCheck(dir, check));
    }
  }

  // the person's edited reward trains as candidate 0, checked like any other
  static Result<AcceptedCode> CheckUserReward(LoopContext& ctx, int it, int c) {
    std::string dir = ctx.services.store.UserAttemptDir(it, c);
    const std::string code = *ctx.edits.reward();
    if (Status s = ctx.Written(ctx.services.store.WriteAttemptCode(dir, CodeKind::kReward, code));
        !s)
      return MakeError(s.error());
    (void)ctx.edits.TakeReward();  // taken once it is on disk
    CheckRecord check =
        CheckGeneratedCode(code, CodeKind::kReward, RobotIdentity(ctx.services.robot), dir);
    if (Status s = ctx.Written(ctx.services.store.WriteAttemptCheck(dir, check)); !s)
      return MakeError(s.error());
    ctx.Emit(EventType::kCodeChecked, it, c, "rfg", check.message,
             {{"kind", "reward"}, {"attempt", 0}, {"ok", check.ok}, {"stage", CheckStageName(check.stage)}, {"user", true}});
    if (!check.ok) return MakeError("the edited reward did not pass its check: " + check.message);
    return AcceptedCode{code, check.library};
  }
};

//-----------------------------------------------------------------------------
// [SECTION] EFG
//-----------------------------------------------------------------------------

// once per iteration: all candidates are judged by the same function
class EfgStage : public Stage {
 public:
  const char* name() const override { return "efg"; }
  bool Resume(LoopContext& ctx, IterationState& state) override {
    state.eval = AcceptedCode();
    if (auto eval = ctx.services.store.ReadAccepted(CodeKind::kEval, state.it, -1);
        eval && FileExists(eval->library)) {
      state.eval = *eval;
      return true;
    }
    // nothing to evaluate: every candidate failed already
    for (int c : state.candidates)
      if (ctx.StatusOf(state.it, c) != CandidateStatus::kFailed) return false;
    return true;
  }
  Status Run(LoopContext& ctx, IterationState& state) override {
    ctx.Emit(EventType::kStageStarted, state.it, -1, "efg");
    auto gen = GenerateWithRepair(ctx, CodeKind::kEval, state, -1);
    if (ctx.Stopping()) return MakeError("stopped", ErrorCode::kCancelled);
    if (!gen) {
      // without an evaluation function nothing can be judged: no training
      for (int c : state.candidates)
        if (ctx.StatusOf(state.it, c) != CandidateStatus::kFailed)
          ctx.SetStatus(state.it, c, CandidateStatus::kFailed, "no evaluation function: " + gen.error());
    } else {
      state.eval = *gen;
      if (auto s = ctx.services.store.WriteAccepted(CodeKind::kEval, state.it, -1, state.eval); !s)
        return s;
    }
    ctx.Emit(EventType::kStageFinished, state.it, -1, "efg", "", {{"ok", gen.ok()}});
    return Status::Ok();
  }
};

}  // namespace

std::unique_ptr<Stage> MakeEeStage() { return std::make_unique<EeStage>(); }
std::unique_ptr<Stage> MakeRfgStage() { return std::make_unique<RfgStage>(); }
std::unique_ptr<Stage> MakeEfgStage() { return std::make_unique<EfgStage>(); }

}  // namespace aro
