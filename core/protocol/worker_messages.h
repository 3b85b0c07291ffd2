// The messages a training worker (`aro_worker train`, core/loop/workers.h)
// sends the loop over its channel, one JSON object per line: its training
// records (training_records.h), then these. Each type has one ToJson and one
// FromJson, so a key is written in one place and a new field is a compile
// error wherever it matters; JSON appears only at the pipe and the file.
//
//   progress     step, total, steps_per_s               while it trains
//   warm_start   what relabeling the source's buffer did, once, when the
//                job asked for a warm start
//   stopped      steps                                  SIGTERM: checkpointed
//   done         steps, wall_s, threads, checkpoints, checkpoint_s,
//                stopped_early?, scoring_error?         the last message
//   error        message, nan                           before a failing exit
//   text         a line that was no JSON object (a library printing)
//
// An evaluation worker (`aro_worker evaluate REQUEST`, an EvaluateRequest)
// answers with one `result` (EpisodeMetricsMessage) or an error.
#ifndef ARO_CORE_PROTOCOL_WORKER_MESSAGES_H_
#define ARO_CORE_PROTOCOL_WORKER_MESSAGES_H_

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/common/result.h"
#include "core/protocol/training_records.h"

namespace aro {

// How a training ended before its budget: the rule that stopped it.
struct EarlyStop {
  std::string reason;
  long long step = 0;
  nlohmann::json ToJson() const;
  static EarlyStop FromJson(const nlohmann::json& j);
};

// What relabeling a warm start's source buffer did; the worker reports it
// and job.json keeps it (WarmStartRecord), with these keys.
struct WarmStartOutcome {
  long long transitions = -1;  // relabeled
  double relabel_s = 0;
  long long mismatched_obs = -1;
  long long changed_done = -1;
  long long critic_updates = -1;  // critic-only steps on the relabeled buffer
  double learning_rate = 0;       // Adam's step size while refining (0 until reported)
  std::string error;              // why the worker trained from scratch instead
  // adds these keys to the object `j`
  void AddTo(nlohmann::json* j) const;
  static WarmStartOutcome FromJson(const nlohmann::json& j);
};

struct ProgressMessage {
  int64_t step = 0;
  int64_t total = 0;
  double steps_per_s = 0;  // this process's steps only (0 in its first second)
};

struct WarmStartMessage {
  WarmStartOutcome outcome;
  int64_t source_step = 0;
  bool best_agent = false;  // the source's best-evaluation agent, not its last
  double critic_s = 0;
  int64_t steps = 0;        // the budget it trains now (the full one after a failure)
};

struct StoppedMessage {
  int64_t steps = 0;
};

struct DoneMessage {
  int64_t steps = 0;
  double wall_s = 0;
  int threads = 1;
  int64_t checkpoints = 0;
  double checkpoint_s = 0;
  std::optional<EarlyStop> stopped_early;
  std::string scoring_error;  // why task scoring during training stopped ("" none)
};

struct ErrorMessage {
  std::string message;
  bool nan = false;  // a non-finite reward
};

struct TextMessage {
  std::string text;
};

// What an evaluation worker scores: the task's evaluation library over
// recorded episodes of `robot` (its RobotIdentity).
struct EvaluateRequest {
  std::string robot;
  std::string library;
  std::vector<std::string> episodes;  // episode files
  nlohmann::json ToJson() const;
  static EvaluateRequest FromJson(const nlohmann::json& j);
};

// Its answer: the metrics of each episode in the request's order (with
// task_score clamped to [0, 1], and the episode's return and length); the
// loop aggregates them.
struct EpisodeMetricsMessage {
  std::vector<std::map<std::string, double>> episodes;
};

using WorkerMessage = std::variant<EpisodeRecord, LogRecord, EvalRecord, ProgressMessage,
                                   WarmStartMessage, StoppedMessage, DoneMessage, ErrorMessage,
                                   TextMessage, EpisodeMetricsMessage>;

nlohmann::json MessageToJson(const WorkerMessage& message);
// The one parser of the channel's lines: an error names an unknown type.
Result<WorkerMessage> MessageFromJson(const nlohmann::json& json);
// The training record a message is, if it is one.
std::optional<TrainingRecord> AsTrainingRecord(const WorkerMessage& message);

// The cut rule's order to a running candidate (the loop's, not a worker's):
// it stops training as if its budget were spent.
struct CutNotice {
  std::string reason;
  double ahead = 0;  // how far the leader is ahead in task_score
};

// The data of a training_record event: a training worker's message as the
// loop passed it on (a warm_start's also carries its job's "source" and
// "agent_kind": WarmStartRecord::FromJson reads it whole), or a cut.
using TrainingEventData = std::variant<WorkerMessage, CutNotice>;
nlohmann::json TrainingEventToJson(const TrainingEventData& data);
Result<TrainingEventData> TrainingEventFromJson(const nlohmann::json& json);

}  // namespace aro

#endif  // ARO_CORE_PROTOCOL_WORKER_MESSAGES_H_
