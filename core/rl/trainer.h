// Train: SAC on one Env, with Stable-Baselines3's loop semantics (uniform
// random actions while step < learning_starts, one gradient step after each
// env step once step > learning_starts, time-limit truncation bootstraps,
// termination does not, next_obs of a final step is the true final
// observation).
//
// Run directory (when TrainOptions::out_dir is set):
//   config.json  the SacConfig plus robot, obs_dim, act_dim
//   train.jsonl  records (core/protocol/training_records.h), appended as they happen
//   events.out.tfevents.<secs>.<host>
//                the same records as TensorBoard scalars (core/rl/event_file.h),
//                a new file per process; a resumed one starts with a
//                SessionLog START just after its checkpoint's step
//   policy.bin   actor for rollouts (core/rl/policy.h), at checkpoints and end
//   policy_best.bin, best_eval.json
//                the actor at the evaluation with the highest mean return
//                so far (as SB3's EvalCallback keeps best_model), and that
//                evaluation's step and return. Evaluations run every
//                eval_interval steps and always at the last step, so the
//                final policy competes too (SAC's curves are noisy: the
//                last policy is often not the best one it had)
//   agent_best.bin
//                the agent (networks, optimisers, entropy coefficient, no
//                buffer) at that best evaluation: a warm start's agent
//   agent.ckpt   everything needed to resume (networks, Adam, log alpha,
//                replay buffer with each step's physics state, position,
//                generators, counters); also what a warm start starts from
//
// Reproducibility: the same config (seed, threads) gives the same records.
// The env is reseeded at every episode start from (seed, episode index), so
// a checkpoint taken at an episode boundary (periodic checkpoints are) lets a
// resumed run continue the same curve exactly. The final checkpoint and the
// one written on cancellation may be mid-episode: resuming from them starts
// a fresh episode.
//
// Threading: Train and a SacTrainer run on the calling thread; `listener`
// and `pause_hook` are called on it. `cancel` may be set from any thread.
#ifndef ARO_CORE_RL_TRAINER_H_
#define ARO_CORE_RL_TRAINER_H_

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/common/result.h"
#include "core/protocol/training_records.h"
#include "core/rl/relabel.h"
#include "core/rl/sac_config.h"
#include "core/sim/env.h"
#include "core/sim/rollout.h"

namespace aro {

// Task metrics of one periodic evaluation, from the run's evaluation function
struct TaskEvaluation {
  double task_score = 0;  // mean over the episodes
  int successes = -1;     // episodes whose "success" metric is 1; -1: none reported
};
using EpisodeScorer = std::function<Result<TaskEvaluation>(const std::vector<RecordedEpisode>&)>;

struct TrainOptions {
  std::string out_dir;  // empty: no files
  // resume from out_dir/agent.ckpt when it exists (records after the
  // checkpoint's step are dropped from train.jsonl); otherwise start fresh
  bool resume = false;
  std::function<void(const TrainingRecord&)> listener;
  const std::atomic<bool>* cancel = nullptr;  // polled between env steps
  std::function<void()> pause_hook;           // called between env steps; may block
  // when set, replace the reward / termination of the training env and of
  // the evaluation env (otherwise the env's own reward is used for training
  // and the robot's standard reward for evaluation)
  RewardFunction reward;
  TerminationFunction termination;
  // When set, every periodic evaluation records its episodes and scores them
  // with the task's evaluation function: eval records carry task_score and
  // successes, the kept policy (policy_best.bin) is the evaluation with the
  // best task_score (ties within 1e-9: the higher return), and training ends
  // early once `stop_after_successes` evaluations in a row had every episode
  // succeed (0: never). A scorer error turns scoring off for the rest of the
  // run (the error is in TrainResult::scoring_error).
  EpisodeScorer score_episodes;
  int stop_after_successes = 2;
  // Warm start: an agent checkpoint (another run's agent.ckpt) to start from
  // instead of from scratch, when there is no own checkpoint to resume. The
  // networks, optimisers and entropy coefficient continue; the replay buffer
  // is relabeled under this run's reward and termination (core/rl/relabel.h)
  // and grows by total_steps (up to buffer_size); Adam's step size becomes warm_learning_rate;
  // the critics then take warm_critic_updates gradient steps alone on it,
  // so they value the new reward before the actor follows them; no random
  // warm-up steps are taken (the buffer
  // already holds experience); steps, episodes and evaluations count from 0,
  // and an evaluation at step 0 scores the inherited policy, which competes
  // for policy_best.bin like every later one.
  std::string warm_start_from;
  // optional: an agent_best.bin whose networks, optimisers and entropy
  // coefficient replace the checkpoint's (the buffer still comes from it)
  std::string warm_start_agent;
};

struct WarmStartResult {
  std::string source;  // the checkpoint it started from
  int64_t source_step = 0;
  bool best_agent = false;  // the agent came from warm_start_agent
  RelabelStats relabel;
  int64_t critic_updates = 0;  // critic-only steps on the relabeled buffer
  double critic_s = 0;
  double learning_rate = 0;    // Adam's step size from then on (warm_learning_rate)
  // set when the warm start failed and training started from scratch
  std::string error;
};

struct TrainResult {
  int64_t steps = 0;
  int64_t episodes = 0;
  int64_t updates = 0;
  double learning_rate = 0;  // Adam's step size at the end (warm_learning_rate after a warm start)
  bool cancelled = false;
  double wall_s = 0;
  double last_eval_return = 0;  // NaN when no evaluation ran
  double best_eval_return = 0;  // NaN when no evaluation ran
  int64_t best_eval_step = -1;  // -1 when no evaluation ran
  double best_eval_task_score = 0;  // NaN when no evaluation was scored
  bool stopped_early = false;   // the task was done before the budget ran out
  std::string stop_reason;
  std::string scoring_error;    // why task scoring stopped, if it did
  int64_t checkpoints = 0;      // agent.ckpt writes of this process, periodic and final
  double checkpoint_s = 0;      // their wall time
  // set when this process warm-started (not when it resumed its own checkpoint)
  std::optional<WarmStartResult> warm_start;
};

// The training loop as an object, one env step at a time. Train runs it to
// the end; callers that drive training themselves (tests, step-by-step
// tools) call Step until finished(). Every record a step produces goes to
// train.jsonl and the listener and is also returned, so callers need no
// listener to see the metrics.
class SacTrainer {
 public:
  // Checks the config, creates the evaluation env and the run directory,
  // and restores out_dir/agent.ckpt when options.resume asks for it. `env`
  // must outlive the trainer.
  static Result<std::unique_ptr<SacTrainer>> Create(const SacConfig& config, Env& env,
                                                    const TrainOptions& options);
  ~SacTrainer();
  SacTrainer(const SacTrainer&) = delete;
  SacTrainer& operator=(const SacTrainer&) = delete;

  // Runs Step until finished(), then writes the final checkpoint.
  Result<TrainResult> Run();
  // One env step of the training episode (polling `cancel` and calling
  // `pause_hook` first), then the gradient steps, log record, evaluation
  // (periodic, or the last step's) and periodic checkpoint due at that
  // step. Returns the records it produced.
  Result<std::vector<TrainingRecord>> Step();
  // One evaluation round (config.eval_episodes deterministic episodes on the
  // evaluation env); keeps the best policy so far. An error when the config
  // has evaluation off.
  Result<EvalRecord> Evaluate();
  // Writes agent.ckpt and policy.bin (nothing when out_dir is empty).
  Status Checkpoint();

  bool finished() const;  // total_steps reached, or cancelled
  TrainResult result() const;

 private:
  class Impl;
  explicit SacTrainer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// SacTrainer::Create, then Run.
Result<TrainResult> Train(const SacConfig& config, Env& env, const TrainOptions& options);

// Called after each episode of RolloutPolicyFile (episode index, its
// result; the sink has seen the whole episode); an error stops the rollout.
using PolicyEpisodeCallback = std::function<Status(int episode, const RolloutResult& result)>;

// Runs `episodes` deterministic episodes of the policy file at `policy_path`
// on `env`, seeding episode k with (seed, k) as the trainer's first
// evaluation round does. `sink` (optional) sees every episode.
Result<std::vector<RolloutResult>> RolloutPolicyFile(const std::string& policy_path, Env& env,
                                                     int episodes, uint64_t seed,
                                                     const PolicyEpisodeCallback& after_episode = {},
                                                     EpisodeSink* sink = nullptr);
// RolloutPolicyFile's episode returns.
Result<std::vector<double>> EvaluatePolicyFile(const std::string& policy_path, Env& env,
                                               int episodes, uint64_t seed);

// The env step at which the agent checkpoint at `path` was taken (reads
// its header only).
Result<int64_t> CheckpointStep(const std::string& path);

// File names inside a run directory.
inline constexpr char kConfigFile[] = "config.json";
inline constexpr char kRecordsFile[] = "train.jsonl";
inline constexpr char kPolicyFile[] = "policy.bin";
inline constexpr char kAgentFile[] = "agent.ckpt";
inline constexpr char kBestPolicyFile[] = "policy_best.bin";
inline constexpr char kBestEvalFile[] = "best_eval.json";
inline constexpr char kBestAgentFile[] = "agent_best.bin";

}  // namespace aro

#endif  // ARO_CORE_RL_TRAINER_H_
