// Loading a compiled candidate (dlopen) and adapting its entry points to the
// host's reward and termination functions. Generated code is untrusted: Load
// refuses to run outside a sandboxed process unless the caller says the code
// is trusted (the shipped examples, benchmarks).
#ifndef ARO_CORE_CODEGEN_LOADER_H_
#define ARO_CORE_CODEGEN_LOADER_H_

#include <functional>
#include <memory>
#include <string>

#include "assets/api/aro_api.h"
#include "core/codegen/episode_view.h"
#include "core/codegen/read_only_guard.h"
#include "core/codegen/screen.h"
#include "core/common/result.h"
#include "core/sim/robot.h"

namespace aro {

using RewardEntry = void (*)(const StepView&, RewardTerms&);
using TerminateEntry = bool (*)(const StepView&);
using EvaluateEntry = void (*)(const Episode&, Metrics&);
// Called when generated code wrote what it was shown (the write is already
// undone); `step` is the view's step.
using StateWriteHandler = std::function<void(const StateWrite& write, int step)>;

class GeneratedCode {
 public:
  // dlopen(RTLD_NOW | RTLD_LOCAL) and dlsym of the entry point for `kind`.
  static Result<std::unique_ptr<GeneratedCode>> Load(const std::string& library, CodeKind kind,
                                                     bool trusted = false);
  ~GeneratedCode();
  GeneratedCode(const GeneratedCode&) = delete;
  GeneratedCode& operator=(const GeneratedCode&) = delete;

  // The raw entries, for callers that guard the call themselves (the smoke
  // test times the call alone) or run trusted code (benchmarks).
  RewardEntry reward() const { return reward_; }
  TerminateEntry terminate() const { return terminate_; }  // may be null
  EvaluateEntry evaluate() const { return evaluate_; }
  // For Env::SetReward / SetTermination (a null function if absent). Each
  // call runs under a ReadOnlyGuard: a write to the simulation it was shown
  // is undone and reported to `on_write`, which fails the candidate.
  RewardFunction AsRewardFunction(StateWriteHandler on_write) const;
  TerminationFunction AsTerminationFunction(StateWriteHandler on_write) const;
  // aro_evaluate over `view`, under a ReadOnlyGuard: an error naming the
  // write (for `file`, e.g. "eval.cpp") if it changed what it read.
  Status Evaluate(const EpisodeView& view, Metrics& metrics, const std::string& file) const;

 private:
  GeneratedCode() = default;
  void* handle_ = nullptr;
  RewardEntry reward_ = nullptr;
  TerminateEntry terminate_ = nullptr;
  EvaluateEntry evaluate_ = nullptr;
};

}  // namespace aro

#endif  // ARO_CORE_CODEGEN_LOADER_H_
