#include "core/loop/backend.h"

#include <filesystem>

#include "core/codegen/smoke.h"
#include "core/codegen/worker.h"
#include "core/common/paths.h"

namespace aro {

nlohmann::json CodeCheckOutcome::ToJson() const {
  return {{"ok", ok}, {"stage", stage}, {"message", message}, {"library", library}};
}

CodeCheckOutcome CheckGeneratedCode(const std::string& code, const std::string& kind,
                                    const std::string& robot, const std::string& dir) {
  CodeCheckOutcome out;
  CodeKind k;
  if (!ParseCodeKind(kind, &k)) {
    out.stage = "screen";
    out.message = "unknown code kind " + kind;
    return out;
  }
  std::string abs = std::filesystem::absolute(dir).string();
  CheckResult r = CheckCandidate(code, k, robot, abs);
  out.ok = r.ok;
  out.stage = r.ok ? "ok" : r.stage;
  out.message = r.ok ? "OK" : r.Summary();
  if (r.ok) out.library = r.compile.library_path;
  return out;
}

Result<nlohmann::json> EvaluateEpisodes(const std::string& eval_library, const std::string& robot,
                                        const std::vector<std::string>& episode_files,
                                        const std::string& dir) {
  nlohmann::json request{{"library", eval_library}, {"robot", robot}, {"episodes", episode_files}};
  WorkerSpec spec;
  spec.args = {"worker", "evaluate", request.dump()};
  spec.sandbox = true;
  spec.sandbox_options.writable_dir = std::filesystem::absolute(dir).string();
  spec.sandbox_options.cpu_seconds = 120;
  spec.timeout_s = 180;
  auto worker = Worker::Start(spec);
  if (!worker) return MakeError(worker.error());
  const WorkerExit& exit = (*worker)->Wait();
  for (const auto& m : (*worker)->messages()) {
    if (m.value("type", "") == "result") return m;
    if (m.value("type", "") == "error") return MakeError(m.value("message", "evaluation failed"));
  }
  if (!exit.violation.empty()) return MakeError(exit.violation);
  return MakeError("evaluation worker " + exit.Describe());
}

Status RenderCandidate(const std::string& episode_file, const std::string& robot,
                       const std::string& video_path, const std::string& keyframes_path,
                       const std::string& quality) {
  (void)robot;  // the episode names its robot
  // a child process: GL contexts and MuJoCo's GL bindings stay out of the
  // loop's process (which may be the GUI)
  WorkerSpec spec;
  spec.args = {"render", episode_file, "--out", video_path, "--keyframes", keyframes_path,
               "--quality", quality};
  spec.timeout_s = 600;
  auto worker = Worker::Start(spec);
  if (!worker) return Status(MakeError(worker.error()));
  const WorkerExit& exit = (*worker)->Wait();
  if (exit.ok()) return Status::Ok();
  std::string tail = exit.stderr_tail.empty() ? "" : ": " + exit.stderr_tail.back();
  return Status(MakeError("render " + exit.Describe() + tail));
}

}  // namespace aro
