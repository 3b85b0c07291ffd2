// RunView and RunModel: what the workbench knows about one run directory,
// and the reader that keeps it current. No ImGui, no GL: tests fill and
// check a RunView without a display.
//
// A RunModel reads the run directory through the run store
// (core/run/run_store.h) and follows it:
// every Update applies the new events of a live EventLog (an in-process
// loop), and at most every poll_s it rescans the files (run.json,
// status.json, metrics.json, verdict.json, reward code) and reads what was
// appended to transcript.jsonl, events.jsonl (when there is no live log) and
// each candidate's train/train.jsonl, from the byte offset where the last
// read stopped. That is how a GUI attaches to a run a batch process writes.
//
// Threading: a RunModel and its RunView belong to the GUI thread.
#ifndef ARO_UI_RUN_MODEL_H_
#define ARO_UI_RUN_MODEL_H_

#include <cstdint>
#include <map>
#include <optional>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "core/llm/transcript.h"
#include "core/loop/events.h"
#include "core/loop/loop.h"
#include "core/report/training_curves.h"
#include "core/run/run_store.h"

namespace aro {

// a compile diagnostic or screen issue next to its line
struct CodeNote {
  int line = 0;          // 1-based, 0: the whole file
  std::string severity;  // error, warning, screen
  std::string message;
};

struct CandidateView {
  int iteration = 0, candidate = 0;
  std::string dir;
  CandidateStatus status = CandidateStatus::kPending;
  std::string reason;
  double score = -1;  // mean task_score once evaluated
  long long budget = 0;  // env steps its job may train (job.json; 0: not written yet)
  // how its training started and ended, for the Training panel: "warm-started
  // from iter_00/cand_01 (30000 transitions relabeled, ...)" or empty (from
  // scratch), and "stopped early at step 4800: ..." or empty
  std::string training_start, training_end;
  std::string reward_code;    // reward.cpp, else the latest RFG attempt's
  std::string reward_origin;  // the file it came from
  int attempts = 0;           // RFG attempts on disk
  bool check_ok = false;
  std::string check_message;
  std::vector<CodeNote> notes;
  std::optional<MetricsRecord> metrics;  // metrics.json (none until evaluated)
  TrainingCurves curves;
  std::vector<std::string> episodes;  // eval/episode_*.json, in order
  std::string keyframes;              // keyframes.png if present
  std::string video;                  // video.mp4 if present
  // live training progress (events)
  long long progress_step = 0, progress_total = 0;
  double steps_per_s = 0;
  // the training worker's Slurm job (worker_job events): its state
  // (PENDING, RUNNING, SUSPENDED...) and "job 42 PENDING (Resources)"
  std::string job_state, job;
};

struct IterationView {
  int index = 0;
  std::string stage;  // running stage from events ("" when idle)
  std::string env_description;
  std::string eval_code;
  std::vector<CodeNote> eval_notes;
  std::optional<VerdictRecord> verdict;
  std::optional<SuggestionsRecord> suggestions;  // what its EE/RFG/EFG were given
  std::vector<CandidateView> candidates;
};

// reply text arriving from kLlmDelta events
struct LiveStream {
  std::string module;
  int iteration = -1, candidate = -1;
  std::string text;
  bool done = false;
};

struct RunView {
  std::string dir;
  bool loaded = false;
  std::string error;  // why the directory could not be read
  RunRecord run;  // run.json
  RunConfig config;
  // run.json's status, or the live one; none before either was read
  std::optional<RunStatus> status;
  // its name ("" when none), for text
  const char* status_name() const { return status ? RunStatusName(*status) : ""; }
  std::string task;
  std::string message;
  std::vector<IterationView> iterations;
  std::vector<TranscriptEntry> transcript;
  std::vector<LiveStream> streams;
  std::vector<Event> events;  // notable events (no deltas, no progress), capped
  int prompt_tokens = 0, completion_tokens = 0;
  int best_iteration = -1, best_candidate = -1;  // best.json: the run's output so far
  bool live = false;    // events come from an in-process loop
  bool paused = false;  // the loop said kPaused (and not kResumed since)
  std::string stage;    // latest stage started
  int stage_iteration = -1;
  uint64_t generation = 0;  // bumped whenever files were re-read
  // acknowledgements of commands.jsonl lines, by command id
  std::map<std::string, CommandAck> command_acks;
  // a person's suggestions no iteration has taken yet (pending_suggestions.json)
  PendingSuggestions pending_suggestions;

  const IterationView* iteration(int i) const;
  const CandidateView* candidate(int i, int c) const;
};

// Reads a JSON-lines file incrementally from a byte offset; a line without
// its '\n' yet is kept until the rest arrives.
class JsonlTail {
 public:
  JsonlTail() = default;
  explicit JsonlTail(std::string path) : path_(std::move(path)) {}
  const std::string& path() const { return path_; }
  // complete lines appended since the last call
  std::vector<std::string> ReadNew();
  uint64_t offset() const { return offset_; }

 private:
  std::string path_;
  uint64_t offset_ = 0;
  std::string partial_;
};


// Compile diagnostics and screen issues from a check.json, in either the
// loop's form ({ok, stage, message}) or CheckResult::ToJson's.
std::vector<CodeNote> NotesFromCheck(const nlohmann::json& check);

class RunModel {
 public:
  explicit RunModel(double poll_s = 0.5) : poll_s_(poll_s) {}

  // Starts following `run_dir`; `view` is reset and read at once.
  void Open(const std::string& run_dir, RunView* view);
  // Events from an in-process loop from now on (null: from events.jsonl).
  void SetLiveLog(const EventLog* log);
  // Applies new events; rescans files when `force` or poll_s has passed.
  void Update(RunView* view, double now_s, bool force = false);
  const std::string& dir() const { return dir_; }

 private:
  void Rescan(RunView* view);
  void ReadIteration(int index, RunView* view);
  void ReadCandidate(const RunStore& store, long long steps, CandidateView* c);
  void ApplyEvent(const Event& e, RunView* view);

  std::string dir_;
  double poll_s_;
  double last_poll_ = -1e300;
  const EventLog* live_ = nullptr;
  uint64_t cursor_ = 0;
  JsonlTail events_tail_, transcript_tail_;
  std::map<std::string, JsonlTail> train_tails_;
};

}  // namespace aro

#endif  // ARO_UI_RUN_MODEL_H_
