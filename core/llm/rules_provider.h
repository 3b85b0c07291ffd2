// The offline `rules` provider: deterministic, no language model. It reads
// the same rendered prompts an LLM gets (the "Module:", "Robot:" and "Task:"
// header lines and the BEGIN/END sections, see prompts.h) and answers in the
// same format (code in a ```cpp fence, verdict JSON in a ```json fence), so
// the parsers and the loop cannot tell it from a model.
//
//  EE   returns the programmatic description it was given.
//  RFG  composes a reward from a small library of terms, with the robot's
//       RulesDefaults from the robot registry (core/sim/robot.h; unknown
//       robots get the generic ones, built on the root body). The weights
//       are named constants (kForwardWeight, ...), and suggestions of the
//       form "... kXWeight from A to B ..." in the prompt set them to B.
//       Candidate k > 0 scales the main weight by 1.5, 0.75, 2, 0.5 (cycling),
//       a deterministic stand-in for sampling.
//  EFG  composes evaluation code: task_score and the quantities behind it.
//  PE   reads the PERFORMANCE JSON, compares the metrics with targets from
//       the sentence (TaskTargets) and says satisfied or suggests changes.
// A sentence it cannot interpret is an error naming what it understood;
// CheckTask gives that error before any module runs.
//
// Threads: Chat() and CheckTask() may be called from several threads at once.
#ifndef ARO_CORE_LLM_RULES_PROVIDER_H_
#define ARO_CORE_LLM_RULES_PROVIDER_H_

#include <map>
#include <optional>
#include <string>

#include "core/common/result.h"
#include "core/llm/provider.h"

namespace aro {

// kHop: hop in place (vertical motion without forward progress)
enum class Skill { kStand, kForward, kBackward, kJump, kHeight, kHop };

struct TaskSpec {
  Skill skill = Skill::kStand;
  // m/s (magnitude) for "at 2 m/s", and for "slowly" / "quickly" (the
  // robot's default speed scaled by kSlowFactor / kQuickFactor)
  std::optional<double> target_speed;
  bool fast = false;                    // "as fast as possible"
  std::optional<double> target_height;  // m, for "at a height of 1.2 m"
  // forward / backward while hopping, for robots that can hop but do not
  // move by hopping (RulesDefaults::moves_by_hopping)
  bool hop = false;
  // a posture the sentence names ("upright"): judged on the physics facts
  bool upright = false;
  // the sentence asks for flipping, lying or rolling: being upside down
  // does not count against it
  bool inversion_asked = false;
  std::string understood;               // e.g. "move forward at 2 m/s"
  std::string note;  // for people (`aro llm interpret`), never in the code
};

// "slowly" and "quickly": the robot's default speed for the direction times
inline constexpr double kSlowFactor = 0.5;
inline constexpr double kQuickFactor = 2.0;
// hopping: the fewest hops per second that count as hopping
inline constexpr double kMinHopRate = 1.0;

// What the sentence asks for, or an error naming what was understood and
// what was not, suggesting --llm openai. A sentence is refused, never half
// read: unknown words, negated skills ("don't move forward"), words that
// change the meaning of a skill it has ("walk in place"), contradictions,
// and targets beyond the robot (a speed over RulesDefaults::max_speed,
// hopping for a robot without a hop_height). `robot` is a registry name or
// an MJCF path (RobotIdentity); other names get the generic defaults.
Result<TaskSpec> InterpretTask(const std::string& sentence, const std::string& robot);

// The thresholds PE uses (also written into the evaluation code).
struct TaskTargets {
  double speed = 0;        // forward/backward: mean velocity along the direction
  double speed_tolerance = 0;  // speed targets: allowed |v - target|
  double max_drift = 0;    // stand: |displacement| over an episode (m)
  double height_gain = 0;  // jump: highest rise of the root (m)
  double height = 0, height_tolerance = 0;
  // hopping: at least hop_rate rises per second of the root to hop_height
  // above standing
  double hop_rate = 0, hop_height = 0;
  bool must_not_fall = true;
};
TaskTargets TargetsFor(const TaskSpec& task, const std::string& robot);

// weight overrides by constant name ("kForwardWeight" -> 1.5)
using WeightMap = std::map<std::string, double>;
// What the prompt's HISTORY table says of the last iteration: whether it
// scored below the best so far, and the best iteration's tunable constants.
struct RegressionView {
  bool regressed = false;
  int best_iteration = -1, last_iteration = -1;
  WeightMap best_weights;
};
RegressionView ReadRegression(const std::string& history);
// How many of the latest iterations, the judged one (scoring `score`, -1:
// none) included, did not raise the best task_score of those before them,
// after the prompt's HISTORY table: 0 when the judged one is the best so far.
// Counted only after the iteration that trained from scratch because a
// verdict asked for a fresh start ("fresh start asked" in the table).
int IterationsWithoutImprovement(const std::string& history, double score);
// The PE asks for a fresh start (training from scratch) after this many.
inline constexpr int kFreshStartAfter = 2;
// The velocity reward's cap (kSpeedCap) is never set below this ratio to the
// task's speed: an episode's mean velocity includes the start from rest and
// stride-to-stride variation, so a gait that meets the target on average must
// be paid for running faster than it. At a cap near the target, the Humanoid's
// next suggestion (0.31 m/s for a 0.3 m/s task) left no margin at all.
inline constexpr double kMinSpeedCapRatio = 1.5;
double SpeedCapFloor(double task_speed);

std::string RulesRewardCode(const TaskSpec& task, const std::string& robot,
                            const WeightMap& overrides, int candidate);
std::string RulesEvaluationCode(const TaskSpec& task, const std::string& robot);

// "kForwardWeight ... to 1.5" lines in suggestion text (the tunable constants:
// k...Weight and k...Cap)
WeightMap WeightChangesFromSuggestions(const std::string& suggestions);
// constexpr double kXWeight = v; (or kXCap) in code
WeightMap WeightsInCode(const std::string& code);

class RulesProvider : public LlmProvider {
 public:
  std::string name() const override { return "rules"; }
  std::string model() const override { return "rules-v1"; }
  Result<ChatReply> Chat(const std::vector<ChatMessage>& messages,
                         const ChatOptions& options) override;
  // InterpretTask's refusal, in full (ErrorCode::kInvalidInput)
  Status CheckTask(const std::string& robot, const std::string& task) override;
};

}  // namespace aro

#endif  // ARO_CORE_LLM_RULES_PROVIDER_H_
