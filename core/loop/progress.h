// Training progress of one iteration, summed over its reward candidates, for
// status lines: steps done, steps/s and the time left. Fed from
// kTrainingProgress events; the rate is the workers' own, which counts only
// the steps each worker process made, so it stays right after a resume.
#ifndef ARO_CORE_LOOP_PROGRESS_H_
#define ARO_CORE_LOOP_PROGRESS_H_

#include <map>
#include <optional>

#include "core/loop/events.h"

namespace aro {

class TrainingProgress {
 public:
  // steps_per_candidate: a candidate's budget until its worker reports its
  // own (warm-started candidates have a smaller one); candidates: how many
  // train in this stage (0: as many as have reported)
  void Start(long long steps_per_candidate, int candidates);
  // Start from the train stage's kStageStarted event: its candidates and
  // their own budgets ("budgets"; older runs' events have none)
  void Start(long long steps_per_candidate, const Event& train_started);
  void Update(const Event& progress_event);

  long long done() const;
  long long total() const;
  double steps_per_s() const;  // of the workers that reported in the last minute
  std::optional<double> eta_s() const;

 private:
  struct Candidate {
    long long step = 0;
    long long total = 0;  // 0: not reported
    double rate = 0;
    double time = 0;
  };
  long long steps_per_candidate_ = 0;
  int candidates_ = 0;
  double now_ = 0;
  std::map<int, Candidate> by_candidate_;
};

}  // namespace aro

#endif  // ARO_CORE_LOOP_PROGRESS_H_
