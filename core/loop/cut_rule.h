// The cut rule: a candidate whose task_score has stopped improving while
// another candidate of the same iteration is clearly ahead is cut, so the
// iteration's compute goes where it helps. It is judged on the periodic
// evaluations each candidate reports during training.
//
//   cut A when  steps A trained since its best evaluation >= patience * A's budget
//          and  some other candidate's best task_score >= A's best + margin
//
// Only candidates still training can be cut, one at a time; the best one
// never is (nobody is ahead of it). Pure logic: the train stage feeds it and
// acts on what it says.
#ifndef ARO_CORE_LOOP_CUT_RULE_H_
#define ARO_CORE_LOOP_CUT_RULE_H_

#include <cstdint>
#include <optional>
#include <string>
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

}  // namespace aro

#endif  // ARO_CORE_LOOP_CUT_RULE_H_
