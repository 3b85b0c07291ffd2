// Training curves of one candidate, as train/train.jsonl records them
// (core/protocol/training_records.h): the workbench's Training panel and the HTML report
// draw the same series from the same reader.
#ifndef ARO_CORE_REPORT_TRAINING_CURVES_H_
#define ARO_CORE_REPORT_TRAINING_CURVES_H_

#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/protocol/training_records.h"

namespace aro {

// one curve: x in env steps (or iterations)
struct Series {
  std::vector<double> x, y;
  void Add(double xv, double yv) {
    x.push_back(xv);
    y.push_back(yv);
  }
  bool empty() const { return x.empty(); }
};

// what train.jsonl holds, as curves
struct TrainingCurves {
  Series episode_return, episode_length;
  std::map<std::string, Series> terms;    // per named reward term, per episode
  Series eval_return;                     // mean return of each evaluation
  Series eval_task_score;                 // mean task_score of each evaluation, once recorded
  std::map<std::string, Series> scalars;  // critic_loss, actor_loss, ent_coef, ...
  long long last_step = 0;
  int records = 0;
  int bad_lines = 0;
};

// Adds one training record to the curves.
void AddTrainingRecord(const TrainingRecord& record, TrainingCurves* curves);
// The same from a train.jsonl line (JSON, the worker's format); a line that
// is no training record counts in bad_lines.
void AddTrainingLine(const nlohmann::json& line, TrainingCurves* curves);

}  // namespace aro

#endif  // ARO_CORE_REPORT_TRAINING_CURVES_H_
