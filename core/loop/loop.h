// The ARO loop: per iteration EE, RFG (K candidates, each repaired up to N
// attempts), training in sandboxed worker processes (at most J at once),
// EFG (repaired the same way), evaluation of R recorded episodes per
// candidate, rendering, and PE; suggestions feed the next iteration. The best
// candidate over all iterations is the run's output.
//
// Threading: Run() blocks the calling thread (the batch main thread or a GUI
// job thread). Commands may be pushed from any thread; events are published
// on the thread that runs the loop.
#ifndef ARO_CORE_LOOP_LOOP_H_
#define ARO_CORE_LOOP_LOOP_H_

#include <atomic>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/common/result.h"
#include "core/llm/provider.h"
#include "core/llm/settings.h"
#include "core/loop/events.h"

namespace aro {

struct RunConfig {
  std::string robot;
  std::string task;
  int iterations = 3;
  long long steps = 30000;       // env steps of SAC per candidate
  int candidates = 2;            // K reward candidates per iteration
  int jobs = 2;                  // J training workers at once
  int eval_episodes = 3;         // R deterministic evaluation episodes
  int repair_attempts = 3;       // N attempts per generated function
  unsigned long long seed = 0;
  std::vector<std::string> sac_overrides;  // "key=value" for SacConfig
  double train_timeout_s = 0;    // per worker wall clock; 0: derived from steps
  bool render = true;            // videos and keyframes per evaluated candidate
  std::string render_quality = "fast";
  bool keyframes_to_pe = true;   // send keyframes to providers that take images
  // evaluate each candidate's best periodic-evaluation policy (policy_best.bin)
  // rather than its last one
  bool best_checkpoint = true;
  nlohmann::json ToJson() const;
  static RunConfig FromJson(const nlohmann::json& j);
};

enum class RunStatus { kRunning, kSatisfied, kNotSatisfied, kFailed, kCancelled };
const char* RunStatusName(RunStatus status);

struct CandidateSummary {
  int iteration = 0, candidate = 0;
  std::string status;  // trained | evaluated | failed
  std::string reason;
  double task_score = -1;
  std::string dir;
};

struct IterationSummary {
  int iteration = 0;
  std::vector<CandidateSummary> candidates;
  int best_candidate = -1;
  double best_score = -1;
  bool judged = false;  // the PE's verdict is recorded
  bool satisfied = false;
  std::string analysis;
  std::vector<std::string> suggestions;
  double wall_s = 0;
};

struct RunSummary {
  RunConfig config;  // as recorded in run.json
  RunStatus status = RunStatus::kRunning;
  std::vector<IterationSummary> iterations;
  int best_iteration = -1, best_candidate = -1;
  double best_score = -1;
  std::string best_dir;
  std::string best_policy;  // the policy file the best candidate was evaluated with
  double wall_s = 0;
  int prompt_tokens = 0, completion_tokens = 0;
  double cost_usd = 0;
  std::string message;  // why a run failed
};

// The best-over-iterations rule: higher task_score wins; on a tie (within
// 1e-9) an iteration the PE judged satisfied wins, then the earlier one.
// Returns the index into `iterations`, or -1 if none has a scored candidate.
int PickBestIteration(const std::vector<IterationSummary>& iterations);

// RLIMIT_FSIZE for a training worker (MB): its largest file is the
// checkpoint, which holds the replay buffer.
int64_t TrainingFileLimitMb(int obs_dim, int64_t steps);
// RLIMIT_AS for a training worker (MB): LibTorch's reserve plus the buffer.
int64_t TrainingMemoryLimitMb(int obs_dim, int64_t steps);

class AroLoop {
 public:
  // Creates RUN (which must not hold another run) and writes run.json.
  static Result<std::unique_ptr<AroLoop>> Create(const std::string& run_dir, const RunConfig& config,
                                                 const LlmSettings& llm);
  // Opens RUN to continue it; LLM settings come from run.json unless given.
  static Result<std::unique_ptr<AroLoop>> Open(const std::string& run_dir,
                                               const LlmSettings* llm_override = nullptr);
  ~AroLoop();

  // Raises the most iterations of an opened run (run.json records it), so a
  // run that ended not satisfied goes on with its next iteration, from the
  // last verdict's suggestions. Never lowers it: finished iterations stay.
  Status ExtendIterations(int iterations);
  // Raises the SAC steps per candidate (run.json records it): candidates
  // still training continue from their checkpoint to the new total, later
  // iterations use it; trained candidates keep what they had.
  Status ExtendSteps(int64_t steps);

  // Runs (or continues) until satisfied, out of iterations, cancelled or
  // failed. Finished stages found on disk are not redone.
  RunSummary Run();

  EventBus& events() { return events_; }
  CommandQueue& commands() { return commands_; }
  // async-signal-safe: asks the loop to stop at the next safe point, stopping
  // workers (they checkpoint first) and leaving the run resumable (Ctrl-C)
  void RequestStop() { stop_requested_.store(true); }
  bool paused() const { return paused_.load(); }
  const RunConfig& config() const { return config_; }
  const std::string& run_dir() const { return run_dir_; }

 private:
  AroLoop() = default;
  Status RecordConfig(const RunConfig& config);  // run.json first, then config_
  struct Impl;
  friend struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string run_dir_;
  RunConfig config_;
  LlmSettings llm_;
  EventBus events_;
  CommandQueue commands_;
  std::atomic<bool> stop_requested_{false};
  std::atomic<bool> paused_{false};
};

// Reads a run directory into a summary (for `aro report`, the GUI, resume).
Result<RunSummary> ReadRunSummary(const std::string& run_dir);

}  // namespace aro

#endif  // ARO_CORE_LOOP_LOOP_H_
