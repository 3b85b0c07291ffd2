// The cut rule: a candidate whose task_score has stopped improving while
// another candidate of the same iteration is clearly ahead is cut, so the
// iteration's compute goes where it helps. It is judged on the periodic
// evaluations each candidate reports during training.
//
//   cut A when  steps A trained since its best evaluation >= patience * A's budget
//          and  some other candidate's best task_score >= A's best + margin
//          and  that best is strictly higher than A's (so margin 0 cuts no tie)
//
// Only candidates still training can be cut, one at a time; the best one
// never is (nobody is ahead of it). Pure logic: the train stage feeds it and
// acts on what it says.
#ifndef ARO_CORE_LOOP_CUT_RULE_H_
#define ARO_CORE_LOOP_CUT_RULE_H_

#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace aro {

struct CutRule {
  double patience = 0.3;  // share of a candidate's budget without improvement; 0: never cut
  double margin = 0.2;    // task_score lead of another candidate that counts as clearly ahead
};

struct CandidateCurve {
  int candidate = 0;
  int64_t budget = 0;      // env steps it may train
  bool training = true;    // still running (only those can be cut)
  int64_t last_step = 0;   // of its latest evaluation
  double best_score = -1;  // best task_score so far; < 0: none yet
  int64_t best_step = 0;   // the step of that evaluation
  // one periodic evaluation's task_score
  void Add(int64_t step, double task_score);
};

struct CutDecision {
  int candidate = 0;
  int ahead = 0;  // the candidate that is clearly ahead
  std::string reason;
};

std::optional<CutDecision> FindCandidateToCut(const std::vector<CandidateCurve>& curves,
                                              const CutRule& rule);

// What the loop tells a running training worker (train/control.json).
struct ControlOrder {
  int candidate = 0;
  std::string cut;  // non-empty: stop training (the reason)
  int ahead = -1;   // with a cut: the candidate that is clearly ahead
  int threads = 0;  // > 0: intra-op threads from now on
};

// One iteration's training under the cut rule, fed with what its workers
// report: when they start and end, and each periodic evaluation's
// task_score. Each evaluation may lead to orders: a cut, then more threads
// for those still training when no candidate waits for the freed pool slot
// (`slots`: workers at once). A candidate that ends (its budget spent,
// stopped early, failed) frees its slot the same way. Cuts one candidate at
// a time, each once.
class CutWatcher {
 public:
  // budgets: each queued candidate and the env steps it may train
  CutWatcher(const CutRule& rule, int slots, const std::vector<std::pair<int, int64_t>>& budgets);
  void Started(int candidate);
  // a candidate that failed leads nobody: its scores no longer count; the
  // orders give its core to those still training (none when one waits)
  std::vector<ControlOrder> Ended(int candidate, bool ok);
  std::vector<ControlOrder> Evaluated(int candidate, int64_t step, double task_score);
  // A resumed iteration's evaluations from before the resume: of a queued
  // candidate (its curve goes on from them) or of one that already
  // finished (it can lead, never be cut). Decides nothing by itself.
  void Recorded(int candidate, int64_t step, double task_score);
  // A candidate's worker dropped what it had (a warm start that failed
  // trains from scratch): its curve starts over with this budget.
  void Restarted(int candidate, int64_t budget);

 private:
  CandidateCurve* Find(int candidate);
  void ShareFreedSlots(std::vector<ControlOrder>* orders);
  CutRule rule_;
  int slots_;
  int queued_;  // candidates this watcher's pool trains (not those that finished before)
  int waiting_;
  std::vector<CandidateCurve> curves_;
};

}  // namespace aro

#endif  // ARO_CORE_LOOP_CUT_RULE_H_
