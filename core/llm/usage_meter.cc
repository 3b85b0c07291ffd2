#include "core/llm/usage_meter.h"

#include <fmt/format.h>

namespace aro {

void UsageMeter::SetPrices(double input_per_mtok, double output_per_mtok) {
  std::lock_guard<std::mutex> lock(mutex_);
  price_in_ = input_per_mtok;
  price_out_ = output_per_mtok;
}

double UsageMeter::Cost(const ChatReply& reply) const {
  std::lock_guard<std::mutex> lock(mutex_);
  return reply.prompt_tokens * price_in_ / 1e6 +
         reply.completion_tokens * price_out_ / 1e6;
}

void UsageMeter::Add(const std::string& module, const ChatReply& reply) {
  double cost = Cost(reply);
  std::lock_guard<std::mutex> lock(mutex_);
  // a later choice of an n request came with choice 0's call (and its tokens)
  const bool same_call = reply.choice > 0;
  for (UsageTotals* t : {&total_, &by_module_[module]}) {
    t->calls += same_call ? 0 : 1;
    t->prompt_tokens += reply.prompt_tokens;
    t->completion_tokens += reply.completion_tokens;
    t->latency_s += same_call ? 0 : reply.latency_s;
    t->cost_usd += cost;
  }
}

UsageTotals UsageMeter::Total() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return total_;
}

std::map<std::string, UsageTotals> UsageMeter::ByModule() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return by_module_;
}

std::string UsageMeter::Summary() const {
  UsageTotals t = Total();
  std::string s = fmt::format("{} LLM call{}, {} prompt + {} completion tokens",
                              t.calls, t.calls == 1 ? "" : "s", t.prompt_tokens,
                              t.completion_tokens);
  if (t.cost_usd > 0) s += fmt::format(", ${:.4f}", t.cost_usd);
  s += fmt::format(", {:.1f} s", t.latency_s);
  return s;
}

}  // namespace aro
