#include "core/loop/cut_rule.h"

#include <algorithm>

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
          b.best_score > a.best_score + 1e-9 &&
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

CutWatcher::CutWatcher(const CutRule& rule, int slots,
                       const std::vector<std::pair<int, int64_t>>& budgets)
    : rule_(rule),
      slots_(std::max(1, slots)),
      queued_(static_cast<int>(budgets.size())),
      waiting_(static_cast<int>(budgets.size())) {
  for (const auto& [candidate, budget] : budgets) {
    CandidateCurve curve;
    curve.candidate = candidate;
    curve.budget = budget;
    curve.training = false;  // until its worker starts
    curves_.push_back(curve);
  }
}

CandidateCurve* CutWatcher::Find(int candidate) {
  for (CandidateCurve& curve : curves_)
    if (curve.candidate == candidate) return &curve;
  return nullptr;
}

void CutWatcher::Started(int candidate) {
  if (CandidateCurve* curve = Find(candidate)) curve->training = true;
  waiting_ = std::max(0, waiting_ - 1);
}

std::vector<ControlOrder> CutWatcher::Ended(int candidate, bool ok) {
  std::vector<ControlOrder> orders;
  CandidateCurve* curve = Find(candidate);
  if (curve == nullptr) return orders;
  if (!ok) curve->best_score = -1;
  if (!curve->training) return orders;  // a cut already shared its core
  curve->training = false;
  ShareFreedSlots(&orders);
  return orders;
}

std::vector<ControlOrder> CutWatcher::Evaluated(int candidate, int64_t step, double task_score) {
  std::vector<ControlOrder> orders;
  CandidateCurve* curve = Find(candidate);
  if (curve == nullptr) return orders;
  curve->Add(step, task_score);
  auto cut = FindCandidateToCut(curves_, rule_);
  if (!cut) return orders;
  Find(cut->candidate)->training = false;
  orders.push_back(ControlOrder{cut->candidate, cut->reason, cut->ahead, 0});
  ShareFreedSlots(&orders);
  return orders;
}

void CutWatcher::Recorded(int candidate, int64_t step, double task_score) {
  CandidateCurve* curve = Find(candidate);
  if (curve == nullptr) {
    CandidateCurve finished;
    finished.candidate = candidate;
    finished.training = false;
    curves_.push_back(finished);
    curve = &curves_.back();
  }
  curve->Add(step, task_score);
}

void CutWatcher::Restarted(int candidate, int64_t budget) {
  CandidateCurve* curve = Find(candidate);
  if (curve == nullptr) return;
  const bool training = curve->training;
  *curve = CandidateCurve{};
  curve->candidate = candidate;
  curve->budget = budget;
  curve->training = training;
}

void CutWatcher::ShareFreedSlots(std::vector<ControlOrder>* orders) {
  // a waiting candidate takes the freed slot in the pool; otherwise the
  // freed core goes to those still training
  if (waiting_ > 0) return;
  int training = 0;
  for (const CandidateCurve& c : curves_) training += c.training;
  const int slots = std::min(slots_, queued_);
  if (training == 0 || slots / training <= 1) return;
  // each slot is freed once and the share only grows; a worker ignores an
  // offer of no more threads than it has
  for (const CandidateCurve& c : curves_)
    if (c.training) orders->push_back(ControlOrder{c.candidate, "", -1, slots / training});
}

}  // namespace aro
