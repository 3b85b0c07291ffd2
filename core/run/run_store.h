// RunStore: the one owner of a run directory (docs/run-format.md). The loop,
// `aro report`, `aro bench`, the workbench's run model and the test fixtures
// read and write a run only through it, in typed records
// (core/run/records.h), so the format is known in one place.
//
// Every file is written atomically (temp file + rename) and each stage's
// output doubles as its "done" marker, so a resumed run skips finished
// stages after a kill -9 anywhere. Append-only logs (transcript.jsonl,
// events.jsonl, train/train.jsonl) grow line by line.
//
// Threading: a RunStore holds no mutable state beyond its paths; any thread
// may read. Writers of one run directory are one process (RunLock).
#ifndef ARO_CORE_RUN_RUN_STORE_H_
#define ARO_CORE_RUN_RUN_STORE_H_

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "core/common/result.h"
#include "core/run/event.h"
#include "core/protocol/training_records.h"
#include "core/run/records.h"
#include "core/run/run_paths.h"

namespace aro {

// What a report needs of one candidate, one iteration, one run.
struct CandidateSummary {
  int iteration = 0, candidate = 0;
  CandidateStatus status = CandidateStatus::kPending;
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
  bool fresh_start = false;  // the verdict asked the next iteration to train from scratch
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
  long long prompt_tokens = 0, completion_tokens = 0;
  double cost_usd = 0;
  std::string message;  // why a run failed
};

// The best-over-iterations rule: an iteration the PE judged satisfied wins
// over one it did not; among equals the higher task_score wins (within
// 1e-9), then the earlier one.
// Returns the index into `iterations`, or -1 if none has a scored candidate.
int PickBestIteration(const std::vector<IterationSummary>& iterations);

// A line of commands.jsonl as the loop drains it: the command, or why the
// line is none; `end` is the byte offset just past the line.
struct QueuedCommand {
  std::optional<Command> command;
  std::string error;
  std::string id;  // the line's id even when it is no command
  uint64_t end = 0;
};

// One attempt at generated code as it lies in its attempt folder.
struct CodeAttempt {
  std::string dir;
  std::string code;                  // "" when the reply had no usable code
  std::optional<CheckRecord> check;  // set once the attempt was checked
  // check.json as written: also CheckResult::ToJson's long form with
  // compile diagnostics and screen issues, for views that show them
  nlohmann::json check_details;
};

// A candidate's training log as RunStore reads it; iterates its records.
struct TrainLog {
  std::vector<TrainingRecord> records;
  int unreadable = 0;
  auto begin() const { return records.begin(); }
  auto end() const { return records.end(); }
};

class RunStore {
 public:
  explicit RunStore(std::string root) : paths_(std::move(root)) {}

  // Makes `dir` (which must not hold a run) and writes its run.json.
  static Result<RunStore> Create(const std::string& dir, const RunRecord& record);
  // A run directory whose run.json is readable and not of a newer format.
  static Result<RunStore> Open(const std::string& dir);

  const RunPaths& paths() const { return paths_; }
  const std::string& root() const { return paths_.root(); }

  // run.json
  Result<RunRecord> ReadRun() const;
  Status WriteRun(const RunRecord& record) const;
  // read, edit, write back
  Status UpdateRun(const std::function<void(RunRecord&)>& edit) const;

  // EE
  std::optional<std::string> ReadEnvDescription(int it) const;
  Status WriteEnvDescription(int it, const std::string& text) const;

  // Generated code. `cand` is ignored for CodeKind::kEval, which is one per
  // iteration. Attempt folders: rfg|efg/attempt_AA.
  std::string AttemptDir(CodeKind kind, int it, int cand, int attempt) const;
  // the person's edited reward, checked like an attempt
  std::string UserAttemptDir(int it, int cand) const;
  std::vector<int> AttemptNumbers(CodeKind kind, int it, int cand) const;
  CodeAttempt ReadAttempt(const std::string& attempt_dir, CodeKind kind) const;
  Status WriteAttemptCode(const std::string& attempt_dir, CodeKind kind,
                          const std::string& code) const;
  Status WriteAttemptCheck(const std::string& attempt_dir, const CheckRecord& check) const;
  // the accepted code (done marker of RFG or EFG); nullopt until accepted
  std::optional<AcceptedCode> ReadAccepted(CodeKind kind, int it, int cand) const;
  Status WriteAccepted(CodeKind kind, int it, int cand, const AcceptedCode& code) const;

  // candidates
  std::vector<int> CandidateNumbers(int it) const;  // cand_CC folders on disk
  CandidateState ReadCandidate(int it, int cand) const;
  Status WriteCandidate(int it, int cand, const CandidateState& state) const;
  Status WriteJob(int it, int cand, const JobRecord& job) const;
  std::optional<JobRecord> ReadJob(int it, int cand) const;
  // train/control.json, which the candidate's training worker polls
  Status WriteTrainControl(int it, int cand, const TrainControlRecord& control) const;
  // before a (re)start: what an earlier session asked is not for this one
  Status ClearTrainControl(int it, int cand) const;
  std::optional<MetricsRecord> ReadMetrics(int it, int cand) const;
  Status WriteMetrics(int it, int cand, const MetricsRecord& metrics) const;
  std::vector<std::string> EpisodeFiles(int it, int cand) const;  // sorted
  // the policy the evaluation episodes came from (eval/policy.json; nullopt
  // before the candidate was evaluated), and its path relative to the
  // candidate folder (older runs: the last policy)
  std::optional<EvaluatedPolicyRecord> ReadEvaluatedPolicy(int it, int cand) const;
  std::string EvaluatedPolicy(int it, int cand) const;
  // train/train.jsonl as typed records, and how many lines were none
  // (a torn last line of a killed worker, a newer aro's record)
  TrainLog ReadTrainLog(int it, int cand) const;
  // per-term reward means at each periodic evaluation, from train.jsonl
  RewardTermHistory ReadRewardTerms(int it, int cand) const;
  Status WriteWorkerStderr(int it, int cand, const std::string& text) const;

  // iterations
  bool HasIteration(int it) const;
  std::optional<VerdictRecord> ReadVerdict(int it) const;
  std::optional<SuggestionsRecord> ReadSuggestions(int it) const;
  Status WriteSuggestions(int it, const SuggestionsRecord& record) const;
  // A person's suggestions that no iteration has taken yet (kept across
  // sessions: a taken command is not applied again); none when absent.
  PendingSuggestions ReadPendingSuggestions() const;
  // Writes them, or removes the file when there are none.
  Status WritePendingSuggestions(const PendingSuggestions& pending) const;
  Status WriteVerdict(int it, const VerdictRecord& verdict) const;
  std::optional<BestRecord> ReadBest() const;
  // best.json from the best iteration of `iterations` (PickBestIteration)
  Status WriteBest(const std::vector<IterationSummary>& iterations) const;

  // events.jsonl
  Status AppendEvent(const Event& event) const;
  std::vector<Event> ReadEvents() const;
  // the events from byte `offset` on (complete lines); *end: where they stop
  std::vector<Event> ReadEventsFrom(uint64_t offset, uint64_t* end) const;
  uint64_t EventsSize() const;

  // commands.jsonl: commands from other processes, appended with one
  // O_APPEND write each, so concurrent senders never interleave lines (on a
  // local filesystem; NFS does not promise O_APPEND). Fills in an id and
  // the time when they are empty; returns the command as written.
  Result<Command> AppendCommand(Command command) const;
  // the complete lines from byte `offset` on (a line still being written
  // waits for its newline)
  std::vector<QueuedCommand> ReadCommands(uint64_t offset) const;
  uint64_t CommandsSize() const;
  // acknowledgements (command_taken, command_refused events), oldest first
  std::vector<CommandAck> ReadCommandAcks() const;
  // how far the loops of this run drained commands.jsonl: the end of the
  // last acknowledged line (0: none)
  uint64_t DrainedCommandOffset() const;

  // summaries for reports, resume and the bench table
  IterationSummary SummarizeIteration(int it, int candidates) const;
  Result<RunSummary> Summarize() const;
  // best_* fields of `summary` from its iterations
  void FillBest(RunSummary* summary) const;
  // run.json's status, except that a run recorded `running` whose driving
  // process is gone (kill -9, SIGPIPE, a crash) reads as stopped (kStopped:
  // resumable); `why` then says so
  RunStatus LiveStatus(const RunRecord& run, std::string* why = nullptr) const;

 private:
  RunPaths paths_;
};

// Reads a run directory into a summary (for `aro report`, the GUI, resume).
Result<RunSummary> ReadRunSummary(const std::string& run_dir);

// NOW in ISO 8601, UTC ("2026-12-15T09:30:00Z"), as run.json records times.
std::string NowIso();

}  // namespace aro

#endif  // ARO_CORE_RUN_RUN_STORE_H_
