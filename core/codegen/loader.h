// Loading a compiled candidate (dlopen) and adapting its entry points to the
// host's reward and termination functions. Generated code is untrusted: Load
// refuses to run outside a sandboxed process unless the caller says the code
// is trusted (the shipped examples, benchmarks).
#ifndef ARO_CORE_CODEGEN_LOADER_H_
#define ARO_CORE_CODEGEN_LOADER_H_

#include <memory>
#include <string>

#include "assets/api/aro_api.h"
#include "core/codegen/screen.h"
#include "core/common/result.h"
#include "core/sim/robot.h"

namespace aro {

using RewardEntry = void (*)(const StepView&, RewardTerms&);
using TerminateEntry = bool (*)(const StepView&);
using EvaluateEntry = void (*)(const Episode&, Metrics&);

class GeneratedCode {
 public:
  // dlopen(RTLD_NOW | RTLD_LOCAL) and dlsym of the entry point for `kind`.
  static Result<std::unique_ptr<GeneratedCode>> Load(const std::string& library, CodeKind kind,
                                                     bool trusted = false);
  ~GeneratedCode();
  GeneratedCode(const GeneratedCode&) = delete;
  GeneratedCode& operator=(const GeneratedCode&) = delete;

  RewardEntry reward() const { return reward_; }
  TerminateEntry terminate() const { return terminate_; }  // may be null
  EvaluateEntry evaluate() const { return evaluate_; }
  // for Env::SetReward / SetTermination (null function if absent)
  RewardFunction AsRewardFunction() const;
  TerminationFunction AsTerminationFunction() const;

 private:
  GeneratedCode() = default;
  void* handle_ = nullptr;
  RewardEntry reward_ = nullptr;
  TerminateEntry terminate_ = nullptr;
  EvaluateEntry evaluate_ = nullptr;
};

}  // namespace aro

#endif  // ARO_CORE_CODEGEN_LOADER_H_
