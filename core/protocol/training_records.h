// Typed records a training run produces instead of printing (part of the
// message library, core/protocol: what crosses a process or layer boundary).
// They go to DIR/train.jsonl (one JSON object per line, "type" first), over
// the training worker's channel, and to any in-process listener (the GUI
// draws them live). RecordToJson and RecordFromJson write and read each key
// in one place.
//
//   {"type":"episode","step":S,"episode":K,"return":R,"length":L,
//    "terminated":b,"terms":{"forward":...,...},"wall_s":T}
//   {"type":"log","step":S,"updates":U,"critic_loss":..,"actor_loss":..,
//    "ent_coef":..,"ent_coef_loss":..,"entropy":..,"env_steps_per_s":..,
//    "updates_per_s":..,"update_ms":..,"recent_return":..,"wall_s":T}
//   {"type":"eval","step":S,"returns":[...],"lengths":[...],"mean_return":..,
//    "std_return":..,"mean_length":..,"terms":{name: mean per episode},
//    "task_score":.., "successes":.. (only when the candidate's evaluation
//    function scored the round: mean task_score, episodes with success 1),
//    "wall_s":T}
#ifndef ARO_CORE_PROTOCOL_TRAINING_RECORDS_H_
#define ARO_CORE_PROTOCOL_TRAINING_RECORDS_H_

#include <cmath>
#include <cstdint>
#include <string>
#include <utility>
#include <variant>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/common/result.h"

namespace aro {

using NamedValues = std::vector<std::pair<std::string, double>>;

struct EpisodeRecord {
  int64_t step = 0;     // env steps done when the episode ended
  int64_t episode = 0;  // 0-based index
  double ret = 0;
  int length = 0;
  bool terminated = false;  // false: truncated by the time limit
  NamedValues terms;        // sum of each named reward term over the episode
  double wall_s = 0;
};

struct LogRecord {
  int64_t step = 0;
  int64_t updates = 0;
  // means over the updates since the previous log record (0 before training)
  double critic_loss = 0, actor_loss = 0, ent_coef = 0, ent_coef_loss = 0, entropy = 0;
  double env_steps_per_s = 0;  // full training throughput over the interval
  double updates_per_s = 0;    // gradient steps per second over the interval
  double update_ms = 0;        // mean time of one gradient step alone
  double recent_return = 0;    // mean of the last 10 episode returns (NaN if none)
  double wall_s = 0;
};

struct EvalRecord {
  int64_t step = 0;
  std::vector<double> returns;
  std::vector<int> lengths;
  double mean_return = 0, std_return = 0, mean_length = 0;
  NamedValues terms;  // mean over episodes of each term's episode sum
  double task_score = std::nan("");  // NaN: no evaluation function scored this round
  int successes = -1;  // episodes whose "success" metric was 1; -1: not reported
  // the round would have become the kept policy, so it took confirm_episodes
  // more episodes (the values above are over all of them)
  bool confirmed = false;
  double wall_s = 0;
};

using TrainingRecord = std::variant<EpisodeRecord, LogRecord, EvalRecord>;

nlohmann::json RecordToJson(const TrainingRecord& record);
// An error for what is no training record (another message, a bad line).
Result<TrainingRecord> RecordFromJson(const nlohmann::json& json);
int64_t RecordStep(const TrainingRecord& record);

}  // namespace aro

#endif  // ARO_CORE_PROTOCOL_TRAINING_RECORDS_H_
