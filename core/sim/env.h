// Env: one robot as an RL environment with Gymnasium v4 semantics.
//
// Step sequence (exactly Gymnasium's): write the action into ctrl unclipped,
// mj_step frame_skip times, mj_rnePostConstraint once, then read observation
// and reward with no extra mj_forward. Reset: mj_resetData, add the robot's
// noise to qpos0/0, mj_forward.
//
// Threading: an Env and its mjData belong to one thread.
#ifndef ARO_CORE_SIM_ENV_H_
#define ARO_CORE_SIM_ENV_H_

#include <mujoco/mujoco.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "assets/api/aro_api.h"
#include "core/common/result.h"
#include "core/sim/robot.h"
#include "core/sim/step_data_builder.h"

namespace aro {

struct StepOutcome {
  double reward = 0;
  bool terminated = false;  // unhealthy (or the custom termination fired)
  bool truncated = false;   // time limit reached
};

// Values in Env::replay_state() for `model`.
int ReplayStateSize(const mjModel* model);
// Values in the replay state that aro wrote before 2026-12-22 (the state at
// the start of the step, replayed with all frame_skip substeps); buffers
// saved so are upgraded on load (Env::UpgradeLegacyReplayState).
int LegacyReplayStateSize(const mjModel* model);

class Env {
 public:
  static Result<std::unique_ptr<Env>> Create(const RobotSpec& spec);
  // by registry name or MJCF path
  static Result<std::unique_ptr<Env>> Create(const std::string& robot);
  ~Env();
  Env(const Env&) = delete;
  Env& operator=(const Env&) = delete;

  const RobotSpec& spec() const { return spec_; }
  const mjModel* model() const { return model_; }
  const mjData* data() const { return data_; }
  mjData* mutable_data() { return data_; }

  int obs_dim() const { return spec_.obs_dim; }
  int act_dim() const { return model_->nu; }
  const std::vector<double>& action_low() const { return action_low_; }
  const std::vector<double>& action_high() const { return action_high_; }
  double dt() const { return model_->opt.timestep * spec_.frame_skip; }
  int max_episode_steps() const { return spec_.max_episode_steps; }

  // Reseeds the reset-noise generator.
  void Seed(uint64_t seed);
  // Starts an episode; returns the observation (valid until the next call).
  const double* Reset();
  // Advances one env step with `action` (act_dim values, env units).
  StepOutcome Step(const double* action);

  const double* observation() const { return obs_.data(); }
  int episode_step() const { return episode_step_; }

  // Reward used by Step (default: the robot's standard reward; empty for
  // generic robots, which then give 0).
  void SetReward(RewardFunction reward) { reward_ = std::move(reward); }
  // Replaces the robot's termination rule; null restores it.
  void SetTermination(TerminationFunction termination) { termination_ = std::move(termination); }

  // Named terms of the last step's reward.
  const RewardTerms& last_terms() const { return terms_; }
  // The view of the last transition (valid until the next Step or Reset).
  const StepView& view() const { return view_; }

  // Sets qpos/qvel directly and runs mj_forward (used by replay and tests).
  void SetState(const double* qpos, const double* qvel);

  // The state the last Step can be taken again from, replay_state_size()
  // values (valid until the next Step or Replay). It holds what the step's
  // reward sees of "before" (qpos, qvel, xipos at the start of the step) and
  // the physics state at the start of its last substep: time, episode step,
  // qpos, qvel, act and qacc_warmstart (the constraint solver starts from
  // it). After mj_step MuJoCo's derived quantities come from the forward pass
  // of that substep, not from the new qpos, so the end state alone could not
  // reproduce them; starting from the last substep, a replay takes one
  // mj_step where the step took frame_skip. Enough for models without mocap
  // bodies or applied forces (ctrl is the action, which Replay sets).
  int replay_state_size() const;
  const double* replay_state() const { return replay_state_.data(); }
  // Restores `state` (a replay_state()) and takes that step again with
  // `action`: the outcome, the reward terms and the observation equal those
  // of the original step under the reward and termination set now.
  StepOutcome Replay(const double* state, const double* action);
  // Converts a legacy replay state (LegacyReplayStateSize values) of a step
  // taken with `action` into `state` (replay_state_size() values) by
  // simulating up to the step's last substep. Leaves the env mid-step: Reset
  // before stepping again.
  void UpgradeLegacyReplayState(const double* legacy, const double* action, double* state);

 private:
  Env(RobotSpec spec, mjModel* model);
  // the step up to its last substep, whose start it records in replay_state_
  void BeginStep(const double* action);
  // the last substep, then reward, termination and observation
  StepOutcome FinishStep(const double* action);
  void CaptureReplayState();
  void Observe();

  RobotSpec spec_;
  mjModel* model_ = nullptr;
  mjData* data_ = nullptr;
  Rng rng_;
  std::vector<double> obs_, action_low_, action_high_, replay_state_;
  RewardFunction reward_;
  TerminationFunction termination_;
  RewardTerms terms_;
  StepDataBuilder builder_;
  StepView view_;
  int episode_step_ = 0;
};

}  // namespace aro

#endif  // ARO_CORE_SIM_ENV_H_
