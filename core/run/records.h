// Typed records of the run directory (docs/run-format.md). Each struct is
// one file's content; its ToJson/FromJson pair is the only place that knows
// the file's keys, so a field added here is added to every reader and
// writer at once. Readers are lenient (missing keys keep their defaults) so
// directories written by earlier versions still open.
#ifndef ARO_CORE_RUN_RECORDS_H_
#define ARO_CORE_RUN_RECORDS_H_

#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/codegen/screen.h"
#include "core/llm/provider.h"
#include "core/llm/settings.h"
#include "core/protocol/code_check.h"
#include "core/protocol/physics_facts.h"
#include "core/protocol/worker_messages.h"

namespace aro {

// run.json's "format": a reader refuses a newer one instead of misreading it
constexpr int kRunFormatVersion = 1;

// kStopped: stopped on request (Ctrl-C, the workbench's Stop) or by the death
// of its process, to be resumed; kCancelled: a person cancelled it (it can
// still be resumed, but nobody asked for more)
enum class RunStatus { kRunning, kSatisfied, kNotSatisfied, kFailed, kCancelled, kStopped };
const char* RunStatusName(RunStatus status);
std::optional<RunStatus> ParseRunStatus(std::string_view name);

// status.json of a candidate. kTrained, kEvaluated and kFailed are final: a
// resumed run does not train such a candidate again.
enum class CandidateStatus { kPending, kTraining, kInterrupted, kTrained, kEvaluated, kFailed };
const char* CandidateStatusName(CandidateStatus status);
std::optional<CandidateStatus> ParseCandidateStatus(std::string_view name);
bool IsFinal(CandidateStatus status);

// Where each kind of generated code (core/codegen/screen.h) lives.
LlmModule CodeModule(CodeKind kind);         // RFG writes rewards, EFG evaluations
const char* CodeFileName(CodeKind kind);     // "reward.cpp" | "eval.cpp"

// Where the loop's workers run: local children, or Slurm batch jobs
// (core/loop/slurm.h, docs/cluster.md).
enum class WorkerBackend { kLocal, kSlurm };
const char* WorkerBackendName(WorkerBackend backend);
std::optional<WorkerBackend> ParseWorkerBackend(std::string_view name);

// Where candidates of the second iteration on start (--warm-start): from the
// best agent so far ("best") or from scratch ("none").
enum class WarmStartMode { kBest, kNone };
const char* WarmStartModeName(WarmStartMode mode);
std::optional<WarmStartMode> ParseWarmStartMode(std::string_view name);

// Which of its policies a candidate's recorded episodes use: its best
// periodic evaluation's ("best") or its last ("last").
enum class JudgedPolicy { kBest, kLast };
const char* JudgedPolicyName(JudgedPolicy policy);
std::optional<JudgedPolicy> ParseJudgedPolicy(std::string_view name);

// Which of a warm start's source agents a candidate inherited: the source's
// best-evaluation agent ("best") or its checkpoint's, the last ("last");
// kUnknown in runs made before it was recorded ("").
enum class AgentKind { kUnknown, kBest, kLast };
const char* AgentKindName(AgentKind kind);
std::optional<AgentKind> ParseAgentKind(std::string_view name);

// The sbatch options of a run with the Slurm backend (run.json "config"."slurm").
struct SlurmSettings {
  std::string partition, account, qos;  // empty: the cluster's default
  std::vector<std::string> sbatch_args;  // passed to sbatch as they are
  int retries = 2;       // resubmissions of a job lost to the cluster (node, preemption, time)
  std::string worker;    // aro_worker as the nodes see it; empty: the one next to aro
  nlohmann::json ToJson() const;
  static SlurmSettings FromJson(const nlohmann::json& j);
};

// The loop's settings (run.json "config").
struct RunConfig {
  std::string robot;
  std::string task;
  int iterations = 3;
  long long steps = 30000;       // env steps of SAC per candidate
  int candidates = 2;            // K reward candidates per iteration
  int jobs = 2;                  // J training workers at once
  int eval_episodes = 10;        // R deterministic evaluation episodes (video: the first)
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
  // training stops once every episode of this many periodic evaluations in a
  // row did the task (the evaluation function's "success"); 0: never
  int stop_after_successes = 2;
  // From the second iteration on, candidates start from the best agent so
  // far with its replay buffer relabeled, or from scratch.
  WarmStartMode warm_start = WarmStartMode::kBest;
  // env steps of a warm-started candidate; 0: a third of `steps`
  long long refine_steps = 0;
  // of each iteration's K candidates, this many (the first ones) train from
  // scratch with the full `steps` even when the others are warm-started
  int fresh_candidates = 0;
  // the cut rule (core/loop/cut_rule.h): a candidate whose task_score has
  // not improved for cut_patience of its budget while another leads it by
  // cut_margin stops training; cut_patience 0: never
  double cut_patience = 0.3;
  double cut_margin = 0.2;
  WorkerBackend backend = WorkerBackend::kLocal;
  SlurmSettings slurm;
  nlohmann::json ToJson() const;
  static RunConfig FromJson(const nlohmann::json& j);
};

// run.json: the run's identity, settings and progress.
struct RunRecord {
  int format = kRunFormatVersion;
  std::string created, updated;  // ISO 8601, UTC
  RunStatus status = RunStatus::kRunning;
  RunConfig config;
  LlmSettings llm;  // every setting; the key itself is never written
  std::string task;   // the task now (the GUI may edit it)
  std::string robot;
  double wall_s = 0;  // all sessions together
  long long prompt_tokens = 0, completion_tokens = 0;
  std::string message;  // why the run failed
  nlohmann::json ToJson() const;
  static RunRecord FromJson(const nlohmann::json& j);
};

// status.json
// why a candidate's training ended before its budget

struct CandidateState {
  CandidateStatus status = CandidateStatus::kPending;
  std::string reason;
  double task_score = -1;  // set once evaluated
  std::string time;
  std::optional<EarlyStop> stopped_early;
  nlohmann::json ToJson() const;
  static CandidateState FromJson(const nlohmann::json& j);
};

// check.json of a code attempt (the loop's short form)
struct CheckRecord {
  bool ok = false;
  CheckStage stage = CheckStage::kOk;  // where it failed (kOk when it passed)
  std::string message;  // for the LLM: what failed and where
  std::string library;  // the compiled shared library when ok
  // the screen's and the compiler's findings at their lines (none in runs
  // made before they were kept)
  std::vector<CodeDiagnostic> diagnostics;
  nlohmann::json ToJson() const;
  static CheckRecord FromJson(const nlohmann::json& j);
};

// reward.json / eval.json: the accepted code's compiled library
struct AcceptedCode {
  std::string code;
  std::string library;
};

// job.json: what a training worker runs
// job.json's warm_start: where a warm-started candidate came from and what
// relabeling its buffer did (the counts are -1 until the worker reports)
struct WarmStartRecord {
  std::string source;      // "iter_00/cand_01", relative to the run folder
  std::string checkpoint;  // the source's agent checkpoint, relative to the job's folder
  std::string agent;       // the source's best-evaluation agent, if it kept one (same)
  // which of the source's agents: its best (`agent`) or its last (the
  // checkpoint's: the source kept no best agent, or its best was the one it
  // inherited); kUnknown in older runs
  AgentKind agent_kind = AgentKind::kUnknown;
  long long fallback_steps = 0;  // the budget should the warm start fail (--steps)
  // what the worker's relabeling did (its warm_start message); its error
  // says why the worker trained from scratch instead
  WarmStartOutcome outcome;
  // one line on how the training started: the status line of `aro run` and
  // the workbench's Training panel
  std::string Describe() const;
  nlohmann::json ToJson() const;
  static WarmStartRecord FromJson(const nlohmann::json& j);
};

struct JobRecord {
  std::string robot;        // RobotIdentity: a registry name or an absolute MJCF path
  std::string robot_hash;   // RobotFileHash when the job was written
  std::string reward_library;
  // the iteration's evaluation function: task metrics of every periodic
  // evaluation during training (empty: none, returns only)
  std::string eval_library;
  int stop_after_successes = 2;  // RunConfig's
  long long steps = 30000;
  unsigned long long seed = 0;
  std::vector<std::string> sac_overrides;
  int eval_episodes = 3;
  JudgedPolicy policy = JudgedPolicy::kBest;  // the policy whose episodes are recorded
  int threads = 1;
  WorkerBackend backend = WorkerBackend::kLocal;  // where it trained
  std::vector<std::string> slurm_jobs;  // its Slurm job ids, one per submission
  std::optional<WarmStartRecord> warm_start;  // unset: trained from scratch
  nlohmann::json ToJson() const;
  static JobRecord FromJson(const nlohmann::json& j);
};

// train/control.json: what the loop asks of a training worker while it runs
// (the worker reads it at each log record): stop now as if the budget were
// spent, with the reason (the cut rule), or use more threads (the core of a
// cut or finished local candidate goes to the others; taken only with fp32
// products)
struct TrainControlRecord {
  std::string cut;  // non-empty: stop training, then evaluate as usual
  int threads = 0;  // > 0: intra-op threads from now on
  nlohmann::json ToJson() const;
  static TrainControlRecord FromJson(const nlohmann::json& j);
};

// eval/policy.json: which policy file the evaluation episodes came from
struct EvaluatedPolicyRecord {
  std::string policy = "train/policy.bin";  // relative to the candidate folder
  long long best_eval_step = -1;
  std::optional<double> best_eval_return;
  long long steps = 0;
  nlohmann::json ToJson() const;
  static EvaluatedPolicyRecord FromJson(const nlohmann::json& j);
};

struct MetricStats {
  double mean = 0, std = 0, min = 0, max = 0;
  int n = 0;
};

// per-term reward means at each periodic training evaluation
struct RewardTermHistory {
  std::vector<long long> checkpoints;  // env steps
  std::map<std::string, std::vector<double>> terms;
  nlohmann::json ToJson() const;
  static RewardTermHistory FromJson(const nlohmann::json& j);
};

// metrics.json (and the evaluation worker's result)
struct MetricsRecord {
  std::vector<std::map<std::string, double>> episodes;
  std::map<std::string, MetricStats> metrics;
  RewardTermHistory reward_terms;
  // measured by the loop from the same episodes (none in runs made before)
  std::optional<PhysicsFacts> physics_facts;
  double task_score() const;  // mean task_score, 0 if absent
  nlohmann::json MetricsJson() const;  // just the "metrics" object
  nlohmann::json ToJson() const;
  static MetricsRecord FromJson(const nlohmann::json& j);
};

// Mean, std, min and max of each metric over episodes.
std::map<std::string, MetricStats> AggregateMetrics(
    const std::vector<std::map<std::string, double>>& episodes);

// verdict.json: the PE's verdict, the done marker of an iteration
struct VerdictRecord {
  bool satisfied = false;
  std::string analysis;
  std::vector<std::string> suggestions;
  int best_candidate = -1;
  double task_score = -1;
  std::string reward_reflection;
  double wall_s = 0;
  bool overridden = false;
  std::optional<bool> pe_satisfied;  // the PE's own answer when overridden
  // the PE asks the next iteration to train from scratch
  bool fresh_start = false;
  nlohmann::json ToJson() const;
  static VerdictRecord FromJson(const nlohmann::json& j);
};

// suggestions.json: what this iteration's EE, RFG and EFG were given: the
// previous verdict's suggestions, a person's (merged after them, or in their
// place), and the list that was used
struct SuggestionsRecord {
  std::vector<std::string> judge, user, used;
  bool user_replaces = false;
  nlohmann::json ToJson() const;
  static SuggestionsRecord FromJson(const nlohmann::json& j);
  // `used` from the other fields
  static SuggestionsRecord Combine(std::vector<std::string> judge, std::vector<std::string> user,
                                   bool user_replaces);
};

// A person's suggestions waiting for the next iteration to start (they
// accumulate over commands; PendingEdits): the data of a
// suggestions_pending event and of a suggestions command's acknowledgement.
struct PendingSuggestions {
  std::vector<std::string> lines;
  bool replace = false;  // in place of the judge's, else after them
  nlohmann::json ToJson() const;
  static PendingSuggestions FromJson(const nlohmann::json& j);
};

// A command into a running loop (pause, resume, cancel, and edits for what
// comes next). The workbench that runs the loop queues them in process
// (core/loop/events.h); any other process appends them to
// RUN/commands.jsonl (RunStore::AppendCommand), which the loop drains at
// its safe points and acknowledges in events.jsonl (CommandAck).
enum class CommandType {
  kPause,
  kResume,
  kCancel,
  kReplaceReward,    // text: reward code for the next training
  kEditTask,         // text: the new task sentence
  kEditSuggestions,  // lines: added to the pending suggestions (none: clear them); flag: in
                     // place of the judge's; clear: empty the pending ones first
  kOverrideVerdict,  // flag: accept (true) or reject (false) the next verdict
};
// "pause", "resume", "cancel", "reward", "task", "suggestions", "verdict"
const char* CommandTypeName(CommandType type);
std::optional<CommandType> ParseCommandType(std::string_view name);
// pause, resume, cancel: meant for the loop running when sent, never for a
// later one (edits of what comes next are)
bool IsLoopControl(CommandType type);

// one line of commands.jsonl
struct Command {
  CommandType type = CommandType::kPause;
  std::string text;
  std::vector<std::string> lines;
  bool flag = false;
  bool clear = false;  // suggestions: the lines replace the pending ones
  // set by RunStore::AppendCommand: the acknowledgement names the id
  std::string id;
  std::string origin;  // who sent it ("aro control, pid 12 on host")
  std::string time;    // ISO 8601, UTC
  nlohmann::json ToJson() const;
  // nullopt when `j` is no command (unknown type, missing fields)
  static std::optional<Command> FromJson(const nlohmann::json& j);
};

// The data of a command_taken / command_refused event: the loop applied
// the command (or will, for edits of what comes next) or refused it.
// `offset` is where the command's line ends in commands.jsonl: a later
// loop drains the file from the last acknowledged offset on.
struct CommandAck {
  std::string id;
  std::string command;  // CommandTypeName, or "?" for a line that is no command
  bool taken = false;
  std::string reason;   // why it was refused
  uint64_t offset = 0;
  // a suggestions command: what is pending after it was taken
  std::optional<PendingSuggestions> pending;
  nlohmann::json ToJson() const;
  static CommandAck FromJson(const nlohmann::json& j);
};

// A task_score as reports print it: 3 decimals, "-" when unscored (< 0).
std::string ScoreText(double task_score);

// best.json: the best candidate over all iterations
struct BestRecord {
  int iteration = -1, candidate = -1;
  double task_score = -1;
  bool satisfied = false;
  std::string dir, policy;  // relative to the run folder
  nlohmann::json ToJson() const;
  static BestRecord FromJson(const nlohmann::json& j);
};

}  // namespace aro

#endif  // ARO_CORE_RUN_RECORDS_H_
