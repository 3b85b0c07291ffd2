// The ARO loop: per iteration EE, RFG (K candidates, each repaired up to N
// attempts), training in sandboxed worker processes (at most J at once),
// EFG (repaired the same way), evaluation of R recorded episodes per
// candidate, rendering, and PE (core/loop/stages.h); suggestions feed the
// next iteration. The best candidate over all iterations is the run's
// output. Everything it keeps goes through the run store (core/run).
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
#include "core/loop/worker_pool.h"
#include "core/run/run_store.h"

namespace aro {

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

  // Where workers run from now on (run.json records it): `aro resume
  // --backend`. Without a launcher set by SetLauncher, Run starts them
  // locally or as Slurm jobs (core/loop/slurm.h) as the config says.
  Status SetBackend(WorkerBackend backend, const SlurmSettings& slurm);

  // Replaces how workers are started (before Run; tests).
  void SetLauncher(std::unique_ptr<WorkerLauncher> launcher);
  // How often run.json's wall_s is brought up to date while candidates train
  // (60 s; tests set less).
  void SetWallTimeInterval(double seconds) { wall_time_interval_s_ = seconds; }

  EventBus& events() { return events_; }
  CommandQueue& commands() { return commands_; }
  // async-signal-safe: asks the loop to stop at the next safe point, stopping
  // workers (they checkpoint first) and leaving the run resumable (Ctrl-C)
  void RequestStop() { stop_requested_.store(true); }
  bool paused() const { return paused_.load(); }
  const RunConfig& config() const { return config_; }
  const LlmSettings& llm() const { return llm_; }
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
  std::atomic<bool> cancel_requested_{false};  // the stop is a Cancel: the run ends cancelled
  std::atomic<bool> paused_{false};
  double wall_time_interval_s_ = 60;
};

}  // namespace aro

#endif  // ARO_CORE_LOOP_LOOP_H_
