// EpisodeView turns a RecordedEpisode (qpos/qvel per state, the actions)
// into the aro::Episode that evaluation code reads: one StepData per step,
// each with its own buffers, filled by setting the state and running
// mj_forward and mj_rnePostConstraint. Step i is the transition from state
// i to state i+1 under action i.
//
// Note: a live Env step reads xpos/xipos as left by mj_step (computed before
// the last integration); here they are recomputed at the state itself, so
// body positions can differ from the live view by one physics substep.
//
// Threading: one thread; the view owns its buffers and is not copyable.
#ifndef ARO_CORE_CODEGEN_EPISODE_VIEW_H_
#define ARO_CORE_CODEGEN_EPISODE_VIEW_H_

#include <mujoco/mujoco.h>

#include <memory>
#include <vector>

#include "assets/api/aro_api.h"
#include "core/codegen/read_only_guard.h"
#include "core/common/result.h"
#include "core/sim/episode.h"
#include "core/sim/step_data_builder.h"

namespace aro {

class EpisodeView {
 public:
  // `model` must outlive the view; dt <= 0 takes episode.dt.
  static Result<std::unique_ptr<EpisodeView>> Create(const mjModel* model,
                                                     const RecordedEpisode& episode,
                                                     double dt = 0);
  EpisodeView(const EpisodeView&) = delete;
  EpisodeView& operator=(const EpisodeView&) = delete;

  const Episode& episode() const { return episode_; }
  int length() const { return static_cast<int>(steps_.size()); }
  const StepData& step(int i) const { return steps_[i]; }
  // names asked for by the evaluation code that the model lacks
  NameLookup* lookup() { return lookup_.get(); }
  // the first out-of-range index the evaluation code read, or null
  const BadAccess* bad_access() const { return FirstBadAccess(&bad_access_); }
  // Adds everything the evaluation code reads through the view (its
  // buffers, its step records, the model) to `guard`.
  void Watch(ReadOnlyGuard* guard) const;

 private:
  EpisodeView() : episode_(nullptr, 0) {}
  // sizes the buffers for `states` states and states - 1 actions
  void Allocate(const mjModel* model, size_t states);
  // fills the per-state buffers by replaying every state through the kinematics
  void Replay(const mjModel* model, const RecordedEpisode& episode, double dt);
  // one StepData per step: `base` with its pointers into the buffers
  void PointSteps(const mjModel* model, const StepData& base, int num_steps, double dt);

  const mjModel* model_ = nullptr;
  std::unique_ptr<NameLookup> lookup_;
  BadAccess bad_access_;  // every step points here
  // per state (T+1), flattened
  std::vector<double> qpos_, qvel_, xpos_, xquat_, xipos_, cvel_, subtree_com_;
  std::vector<double> action_, low_, high_;
  std::vector<int> contacts_;
  std::vector<size_t> contact_begin_;  // per state, into contacts_
  std::vector<StepData> steps_;
  Episode episode_;
};

}  // namespace aro

#endif  // ARO_CORE_CODEGEN_EPISODE_VIEW_H_
