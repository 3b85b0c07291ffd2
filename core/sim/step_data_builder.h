// StepDataBuilder fills the plain aro::StepData that reward and evaluation
// code read, straight from a live mjData (pointers, no copies, except the
// "before" state and the contact list). Names are resolved through a small
// cache keyed by the string literal's address, so each call site in the
// generated code costs one pointer comparison after its first call.
#ifndef ARO_CORE_SIM_STEP_DATA_BUILDER_H_
#define ARO_CORE_SIM_STEP_DATA_BUILDER_H_

#include <mujoco/mujoco.h>

#include <memory>
#include <string>
#include <vector>

#include "assets/api/aro_api.h"

namespace aro {

// Resolves body/joint/geom names for one model; counts unknown names.
class NameLookup {
 public:
  explicit NameLookup(const mjModel* model) : model_(model) {}
  int Find(int kind, const char* name);
  static int Trampoline(void* ctx, int kind, const char* name);
  // names asked for that do not exist in the model, for error messages
  const std::vector<std::string>& unknown_names() const { return unknown_; }

 private:
  struct Entry {
    const char* ptr;
    int kind;
    int id;
  };
  const mjModel* model_;
  std::vector<Entry> cache_;
  std::vector<std::string> unknown_;
};

class StepDataBuilder {
 public:
  StepDataBuilder() = default;
  void Init(const mjModel* model, double dt);
  // call before stepping: remembers qpos, qvel and xipos as "before"
  void CaptureBefore(const mjData* data);
  // the same from stored values (a replayed step): nq, nv and 3 x nbody
  void SetBefore(const double* qpos, const double* qvel, const double* xipos);
  const std::vector<double>& qpos_before() const { return qpos_prev_; }
  const std::vector<double>& qvel_before() const { return qvel_prev_; }
  const std::vector<double>& xipos_before() const { return xipos_prev_; }
  // call after stepping: points the StepData at the live data
  void Fill(const mjData* data, const double* action, int step);
  const StepData& data() const { return sd_; }
  StepData* mutable_data() { return &sd_; }
  NameLookup* lookup() { return lookup_.get(); }

 private:
  const mjModel* model_ = nullptr;
  StepData sd_{};
  std::unique_ptr<NameLookup> lookup_;
  // on the heap, like the lookup: sd_ points at it and the builder may move
  std::unique_ptr<BadAccess> bad_access_;
  std::vector<double> qpos_prev_, qvel_prev_, xipos_prev_, action_, low_, high_;
  std::vector<int> contacts_;
  double dt_ = 0;
};

// Geom id of the ground plane: the first plane geom on the world body, or -1.
int FindFloorGeom(const mjModel* model);

// Control range of each actuator; +-infinity where it is not limited.
void CtrlLimits(const mjModel* model, std::vector<double>* low, std::vector<double>* high);

// A StepData with what the model fixes (sizes, model arrays, control range,
// total mass, floor, name lookup); per-step pointers stay null. The limits
// and the lookup must outlive every copy.
StepData ModelStepData(const mjModel* model, double dt, const double* ctrl_low,
                       const double* ctrl_high, NameLookup* lookup);

// `record` (a StepData::bad_access) if generated code read an index out of
// range through it, else null (also for a null record).
const BadAccess* FirstBadAccess(const BadAccess* record);

// What to tell the author of `file` (e.g. "reward.cpp") about `access`:
// "reward.cpp reads qpos(57) at step 0 but the hopper has nq = 6 (valid
// 0..5); ...", with a hint on how to stay in range.
std::string DescribeBadAccess(const BadAccess& access, const std::string& file,
                              const std::string& robot);

}  // namespace aro

#endif  // ARO_CORE_SIM_STEP_DATA_BUILDER_H_
