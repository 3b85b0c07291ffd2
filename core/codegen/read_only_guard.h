// ReadOnlyGuard: generated code reads the simulation through const pointers,
// but C++ lets it cast the const away or write through the raw mj_model and
// mj_data pointers, and then the reward would move the robot by its own hand
// (a "forward" term that writes qpos) and the recorded episodes, the
// evaluation function and the judge would all reward motion no physics made.
// The guard proves after each call that nothing the code was shown changed:
// it copies that memory before the call, compares after, and on a difference
// restores the copy (so physics never sees the write) and names the first
// value that changed, which fails the candidate with a reason the LLM can use.
//
// What it covers: every array and scalar of the live mjData except the
// constraint solver's and the collision's scratch (the efc_ arrays and the
// contact list, sized by njmax and nconmax: 3 MB that every step recomputes
// before anything reads them); every array of the mjModel except textures
// and skins (drawn, never simulated), and its record (sizes, options such as
// gravity and timestep); the host's copies behind the StepView (the state
// before the step, the action, the control range, the contact list) and the
// StepData record itself; for an evaluation, every buffer of the episode
// view. Not covered, because generated code writes them legitimately through
// the API's inline accessors: the name-lookup cache and the BadAccess record.
//
// Cost: one copy and one compare of those bytes per call (for the humanoid
// about 60 kB, a few microseconds), small beside a training step.
//
// Threading: a guard belongs to one thread.
#ifndef ARO_CORE_CODEGEN_READ_ONLY_GUARD_H_
#define ARO_CORE_CODEGEN_READ_ONLY_GUARD_H_

#include <mujoco/mujoco.h>

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "assets/api/aro_api.h"

namespace aro {

// The first value that generated code changed in memory it may only read.
struct StateWrite {
  std::string where;   // "mjData.qpos[0]", "mjModel.opt.gravity[2]", "the step's qpos_before[1]"
  std::string before;  // the value before the call, as text
  std::string after;   // what the call left there
};

// What to tell the author of `file` (e.g. "reward.cpp"): "reward.cpp wrote
// mjData.qpos[0] (1.25 -> 1.26) in aro_reward at step 3, ...", with why that
// is refused and how to compute instead. step < 0 leaves the step out.
std::string DescribeStateWrite(const StateWrite& write, const std::string& file,
                               const std::string& entry, int step);

class ReadOnlyGuard {
 public:
  // Element type of a region, for naming the changed value.
  enum class Values { kDoubles, kFloats, kInts, kBytes };

  // Forgets every region but the simulation's, which WatchStep keeps while
  // the model and data are the same (building them is most of the cost).
  void Clear();
  // Everything a StepView over `step` reaches: the live mjData when it has
  // one, the model, the host's arrays and the record itself.
  void WatchStep(const StepData& step);
  // The model an episode points at: arrays, options, sizes.
  void WatchModel(const mjModel* model);
  // A host-owned array; `name` (a literal) names it in the report.
  void WatchRegion(const char* name, const void* begin, size_t bytes, Values values);

  // Copies every watched region; call right before the generated code.
  void Snapshot();
  // Clear, WatchStep and Snapshot: what a call over one StepView needs.
  void SnapshotStep(const StepData& step) {
    Clear();
    WatchStep(step);
    Snapshot();
  }
  // Compares every region with its copy. On a difference, restores every
  // region and returns the first changed value.
  std::optional<StateWrite> RestoreIfWritten();

 private:
  // kPlain: an array; kScalar: one value; kModelStruct: mjModel's record
  // (sizes and options), named field by field
  enum class Kind { kPlain, kScalar, kModelStruct };
  struct Region {
    Kind kind;
    const char* name;
    const unsigned char* begin;
    size_t bytes;
    Values values;
    const mjModel* model;
  };
  // Regions, and the contiguous spans over them that are copied (MuJoCo's
  // arrays lie next to each other, so a few hundred fields make few spans).
  struct Watched {
    std::vector<Region> regions;
    std::vector<std::pair<const unsigned char*, size_t>> spans;
    void Add(const Region& region);
    void Clear() { regions.clear(), spans.clear(); }
    size_t bytes() const;
  };
  static void AddData(const mjModel* model, const mjData* data, Watched* out);
  static void AddModel(const mjModel* model, Watched* out);
  StateWrite Describe(const unsigned char* address, const unsigned char* copy_of_address) const;

  // the simulation's regions, and what they were built for
  Watched simulation_;
  const void* simulation_model_ = nullptr;
  const void* simulation_data_ = nullptr;
  std::vector<int> simulation_sizes_;
  Watched other_;
  std::vector<unsigned char> copy_;
};

}  // namespace aro

#endif  // ARO_CORE_CODEGEN_READ_ONLY_GUARD_H_
