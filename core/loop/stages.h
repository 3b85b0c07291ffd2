// The stages of one ARO iteration, as small units the iteration driver
// (core/loop/loop.cc) runs in the order MakeIterationStages lists them
// (stages_judge.cc, the one place that order is stated). What each makes:
//
//   ee        environment description           done: env_description.md
//   rfg       K reward candidates, repaired     done: reward.cpp or failed, each
//   efg       the evaluation function           done: eval.cpp, or every candidate failed
//   train     SAC per candidate in workers,     done: every candidate final
//             scored by the evaluation function
//   evaluate  metrics per trained candidate     done: no candidate left trained
//   render    video and keyframes               done: every evaluated one has video
//   pe        the verdict                       done: verdict.json
//
// Each stage knows from the run store whether its output is there
// (Resume loads it into the iteration's state) and how to make it (Run).
// A stage that fails ends the run; a stopped one returns kCancelled.
#ifndef ARO_CORE_LOOP_STAGES_H_
#define ARO_CORE_LOOP_STAGES_H_

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/loop/loop_context.h"

namespace aro {

// What the stages of one iteration hand each other.
struct IterationState {
  int it = 0;
  double start_s = 0;               // MonotonicSeconds() at its start
  std::vector<std::string> suggestions;  // what its EE, RFG and EFG are given
  std::string description;          // EE
  std::vector<int> candidates;      // RFG: those with an accepted reward
  AcceptedCode eval;                // EFG (empty when none)
};

// The iteration's candidates (those with a reward) whose status is `status`.
std::vector<int> CandidatesWithStatus(const LoopContext& ctx, const IterationState& state,
                                      CandidateStatus status);

class Stage {
 public:
  virtual ~Stage() = default;
  virtual const char* name() const = 0;
  // True when the store holds this stage's output; loads it into `state`.
  virtual bool Resume(LoopContext& ctx, IterationState& state) = 0;
  virtual Status Run(LoopContext& ctx, IterationState& state) = 0;
};

// The iteration's stages in the order they run.
std::vector<std::unique_ptr<Stage>> MakeIterationStages();

// Generated code with repair: ask, extract, check; on failure ask again with
// the code and its errors, up to config.repair_attempts. Attempts already on
// disk (resume) are reused. `cand` is -1 for the evaluation function.
// `first_reply`, when set, is the reply to attempt 0 (RFG asks for all
// candidates' first attempts in one request).
Result<AcceptedCode> GenerateWithRepair(LoopContext& ctx, CodeKind kind,
                                        const IterationState& state, int cand,
                                        const Result<CodeResult>* first_reply = nullptr);

// RLIMIT_FSIZE for a training worker (MB): its largest file is the
// checkpoint, which holds the replay buffer.
int64_t TrainingFileLimitMb(int64_t transition_bytes, int64_t steps);
// RLIMIT_AS for a training worker (MB): LibTorch's reserve plus the buffer.
int64_t TrainingMemoryLimitMb(int64_t transition_bytes, int64_t steps);
// The candidate a warm start of (it, c) starts from: the best of the
// finished iterations (ctx.done, by the rule best.json uses), if its agent
// checkpoint is there. None in the first iteration, with --warm-start none,
// for the first fresh_candidates candidates, and after a verdict that asked
// for a fresh start.
std::optional<WarmStartRecord> WarmStartSource(const LoopContext& ctx, int it, int c);
// The budget of a warm-started candidate: refine_steps, or a third of steps.
int64_t RefineSteps(const RunConfig& config);
// The training job of candidate c of iteration it (its job.json): reward,
// evaluation function, budget, warm start, seed. A resumed candidate keeps
// the start it had, and a warm start that failed its full fallback budget.
JobRecord MakeTrainingJob(const LoopContext& ctx, int it, int c);
// Bytes of one replay-buffer transition: obs and next obs, action, reward
// and done as floats, the physics state (ReplayStateSize) as doubles.
int64_t TransitionBytes(int obs_dim, int act_dim, int state_dim);

// One candidate's checkpoint (train/agent.ckpt) in an iteration's training:
// how large it grows at the end of its budget, and what it takes already (a
// resumed candidate's).
struct CheckpointPlan {
  int64_t final_bytes = 0;
  int64_t existing_bytes = 0;
};
// Disk the checkpoints of one iteration's training still need: each one's
// growth to its final size, plus the copy being written (agent.ckpt.tmp
// before it replaces agent.ckpt) of the largest `jobs` of them at once.
int64_t CheckpointDiskNeed(const std::vector<CheckpointPlan>& plans, int jobs);
// Refuses the training when `need` bytes exceed the `available` ones on the
// run directory's filesystem, with both figures and what to do: a full disk
// would otherwise fail the candidates after their training.
Status CheckCheckpointSpace(int64_t need, int64_t available, const std::string& run_dir);

// What the judge (PE) is told of candidate c's training: its own budget
// (--refine-steps when warm-started), the steps it trained, the step of the
// policy it is judged by, and where a warm start came from or why it
// stopped early; a warm-started, cut or early-stopped candidate trained
// less than --steps, and the judge should know.
nlohmann::json JudgedTraining(const RunStore& store, int it, int c);

// The reward reflection the next RFG prompt gets: per-term reward means
// over training and the evaluation metrics.
std::string FormatReflection(const RewardTermHistory& terms, const MetricsRecord& metrics);

}  // namespace aro

#endif  // ARO_CORE_LOOP_STAGES_H_
