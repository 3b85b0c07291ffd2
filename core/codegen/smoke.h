// The smoke tests of generated code (TestRFCode / TestEFCode): screen,
// compile, then in a sandboxed child process load the library and run it
// on the robot (a few hundred random-action steps through aro::Env for a
// reward, recorded random episodes for an evaluation function). Every value
// must be finite, every name known, every call under its time bound.
//
// The result is structured: ok, or the stage that failed ("screen",
// "compile", "load", "run") with a message written for the LLM.
//
// Threading: CheckCandidate blocks; call it from a job thread, never the GUI
// thread. It starts a child with Worker in exec mode by default
// (`aro worker smoke REQUEST`), so the calling program must dispatch that
// command to SmokeWorkerMain (the aro executable and the codegen test do).
#ifndef ARO_CORE_CODEGEN_SMOKE_H_
#define ARO_CORE_CODEGEN_SMOKE_H_

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/codegen/compiler.h"
#include "core/codegen/sandbox.h"
#include "core/codegen/screen.h"
#include "core/codegen/worker.h"
#include "core/protocol/code_check.h"
#include "core/protocol/smoke_messages.h"

namespace aro {

struct SmokeOptions {
  int steps = 300;              // reward: env steps; eval: max steps per episode
  int episodes = 2;             // eval: recorded random episodes
  uint64_t seed = 1;
  double reward_call_ms = 100;  // CPU-time bound per reward/termination call
  double eval_call_ms = 2000;   // CPU-time bound per evaluation call
  double timeout_s = 60;        // wall clock for the whole child
  SandboxOptions sandbox;       // writable_dir is set to the candidate folder
  bool fork_only = false;       // fork without exec (tests, single-threaded callers)
  std::string worker_program;   // exec mode: empty means DefaultSmokeWorkerProgram()
  std::vector<std::string> episode_files;  // eval: recorded episodes to use as well
};

struct CheckOptions {
  CompileOptions compile;
  SmokeOptions smoke;
};

struct CheckResult {
  bool ok = false;
  std::string stage;    // "ok", or "screen", "compile", "load", "run"
  std::string message;  // what went wrong, for the LLM
  ScreenResult screen;
  CompileResult compile;
  nlohmann::json run;   // the child's result message (statistics, sandbox layers)
  WorkerExit worker;
  // the screen's findings and the compiler's diagnostics, with their lines
  std::vector<CodeDiagnostic> Diagnostics() const;
  nlohmann::json ToJson() const;
  // prompt text: "OK" or "FAILED at compile: ..."
  std::string Summary() const;
};

// Screen + compile + smoke test of `source`; files go to candidate_dir
// (<kind>.cpp, <kind>.so).
CheckResult CheckCandidate(const std::string& source, CodeKind kind, const std::string& robot,
                           const std::string& candidate_dir, const CheckOptions& options = {});

// The smoke test alone, on an already compiled library.
CheckResult SmokeTest(const std::string& library, CodeKind kind, const std::string& robot,
                      const std::string& candidate_dir, const SmokeOptions& options = {});

// aro_smoke_worker next to the running executable if it exists (it starts
// in milliseconds), else the running executable itself.
std::string DefaultSmokeWorkerProgram();

// Child side. The request is the JSON that SmokeTest sends; the process must
// be sandboxed (exec mode: EnterSandboxFromEnvironment is called here).
int RunSmokeWorker(const SmokeRequest& request, ChildChannel& channel);

// Dispatches `PROGRAM worker smoke REQUEST` and `PROGRAM worker ping`;
// returns -1 when argv is neither, else the exit code.
int SmokeWorkerMain(int argc, char** argv);

}  // namespace aro

#endif  // ARO_CORE_CODEGEN_SMOKE_H_
