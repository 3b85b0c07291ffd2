#include "core/loop/cut_rule.h"

#include <fmt/format.h>

namespace aro {

void CandidateCurve::Add(int64_t step, double task_score) {
  last_step = std::max(last_step, step);
  // strictly better: a plateau at the same score is no improvement
  if (task_score > best_score + 1e-9) {
    best_score = task_score;
    best_step = step;
  }
}

std::optional<CutDecision> FindCandidateToCut(const std::vector<CandidateCurve>& curves,
                                              const CutRule& rule) {
  if (rule.patience <= 0) return std::nullopt;
  for (const CandidateCurve& a : curves) {
    if (!a.training || a.best_score < 0 || a.budget <= 0) continue;
    const int64_t stale = a.last_step - a.best_step;
    if (static_cast<double>(stale) < rule.patience * static_cast<double>(a.budget)) continue;
    const CandidateCurve* ahead = nullptr;
    for (const CandidateCurve& b : curves)
      if (b.candidate != a.candidate && b.best_score >= a.best_score + rule.margin &&
          (ahead == nullptr || b.best_score > ahead->best_score))
        ahead = &b;
    if (ahead == nullptr) continue;
    CutDecision d;
    d.candidate = a.candidate;
    d.ahead = ahead->candidate;
    d.reason = fmt::format(
        "cut: task_score {:.3f} has not improved for {} steps ({:.0f}% of its budget) while "
        "candidate {} reached {:.3f}",
        a.best_score, stale, 100.0 * stale / a.budget, ahead->candidate, ahead->best_score);
    return d;
  }
  return std::nullopt;
}

}  // namespace aro
