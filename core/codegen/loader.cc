#include "core/codegen/loader.h"

#include <dlfcn.h>

#include "core/codegen/sandbox.h"

namespace aro {

Result<std::unique_ptr<GeneratedCode>> GeneratedCode::Load(const std::string& library,
                                                           CodeKind kind, bool trusted) {
  if (!trusted && !ActiveSandbox().seccomp)
    return MakeError("refusing to load generated code outside the sandbox (" + library + ")");
  std::unique_ptr<GeneratedCode> code(new GeneratedCode());
  dlerror();
  code->handle_ = dlopen(library.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (code->handle_ == nullptr) {
    const char* e = dlerror();
    return MakeError(std::string("cannot load the library: ") + (e ? e : "unknown error"));
  }
  if (kind == CodeKind::kReward) {
    code->reward_ = reinterpret_cast<RewardEntry>(dlsym(code->handle_, "aro_reward"));
    code->terminate_ = reinterpret_cast<TerminateEntry>(dlsym(code->handle_, "aro_terminate"));
    if (code->reward_ == nullptr)
      return MakeError(
          "the library does not export aro_reward: define it exactly as extern \"C\" void "
          "aro_reward(const aro::StepView& s, aro::RewardTerms& r) (extern \"C\" is required)");
  } else {
    code->evaluate_ = reinterpret_cast<EvaluateEntry>(dlsym(code->handle_, "aro_evaluate"));
    if (code->evaluate_ == nullptr)
      return MakeError(
          "the library does not export aro_evaluate: define it exactly as extern \"C\" void "
          "aro_evaluate(const aro::Episode& ep, aro::Metrics& m) (extern \"C\" is required)");
  }
  return code;
}

GeneratedCode::~GeneratedCode() {
  if (handle_ != nullptr) dlclose(handle_);
}

RewardFunction GeneratedCode::AsRewardFunction(StateWriteHandler on_write) const {
  if (reward_ == nullptr) return {};
  auto guard = std::make_shared<ReadOnlyGuard>();
  return [fn = reward_, guard, on_write](const StepView& s, RewardTerms& r) {
    guard->SnapshotStep(s.raw());
    fn(s, r);
    if (auto write = guard->RestoreIfWritten()) on_write(*write, s.step());
  };
}

TerminationFunction GeneratedCode::AsTerminationFunction(StateWriteHandler on_write) const {
  if (terminate_ == nullptr) return {};
  auto guard = std::make_shared<ReadOnlyGuard>();
  return [fn = terminate_, guard, on_write](const StepView& s) {
    guard->SnapshotStep(s.raw());
    bool done = fn(s);
    if (auto write = guard->RestoreIfWritten()) on_write(*write, s.step());
    return done;
  };
}

Status GeneratedCode::Evaluate(const EpisodeView& view, Metrics& metrics,
                               const std::string& file) const {
  ReadOnlyGuard guard;
  view.Watch(&guard);
  guard.Snapshot();
  evaluate_(view.episode(), metrics);
  if (auto write = guard.RestoreIfWritten())
    return MakeError(DescribeStateWrite(*write, file, "aro_evaluate", -1));
  return Status::Ok();
}

}  // namespace aro
