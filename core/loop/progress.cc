#include "core/loop/progress.h"

#include <algorithm>

namespace aro {

void TrainingProgress::Start(long long steps_per_candidate, int candidates) {
  steps_per_candidate_ = steps_per_candidate;
  candidates_ = candidates;
  by_candidate_.clear();
}

void TrainingProgress::Start(long long steps_per_candidate, const Event& e) {
  const nlohmann::json none = nlohmann::json::array();
  auto array = [&](const char* key) -> const nlohmann::json& {
    return e.data.is_object() && e.data.contains(key) && e.data[key].is_array() ? e.data[key] : none;
  };
  const nlohmann::json& candidates = array("candidates");
  const nlohmann::json& budgets = array("budgets");
  Start(steps_per_candidate, static_cast<int>(candidates.size()));
  for (size_t i = 0; i < candidates.size() && i < budgets.size(); ++i)
    if (candidates[i].is_number_integer() && budgets[i].is_number_integer() && budgets[i] > 0)
      by_candidate_[candidates[i].get<int>()].total = budgets[i].get<long long>();
}

void TrainingProgress::Update(const Event& e) {
  Candidate& c = by_candidate_[e.candidate];
  c.step = e.data.value("step", 0LL);
  c.rate = e.data.value("steps_per_s", 0.0);
  c.time = e.time;
  now_ = std::max(now_, e.time);
  if (long long total = e.data.value("total", 0LL); total > 0) c.total = total;
}

long long TrainingProgress::done() const {
  long long sum = 0;
  for (const auto& [id, c] : by_candidate_)
    sum += std::min(c.step, c.total > 0 ? c.total : steps_per_candidate_);
  return sum;
}

long long TrainingProgress::total() const {
  long long sum = 0;
  for (const auto& [id, c] : by_candidate_) sum += c.total > 0 ? c.total : steps_per_candidate_;
  // candidates that have not reported yet
  const long long silent = std::max<long long>(0, candidates_ - static_cast<long long>(by_candidate_.size()));
  sum += silent * steps_per_candidate_;
  return by_candidate_.empty() && candidates_ == 0 ? steps_per_candidate_ : sum;
}

double TrainingProgress::steps_per_s() const {
  double rate = 0;
  // a finished or silent worker no longer adds speed
  for (const auto& [id, c] : by_candidate_)
    if (c.step < (c.total > 0 ? c.total : steps_per_candidate_) && now_ - c.time < 60) rate += c.rate;
  return rate;
}

std::optional<double> TrainingProgress::eta_s() const {
  double rate = steps_per_s();
  if (rate <= 0) return std::nullopt;
  return (total() - done()) / rate;
}

}  // namespace aro
