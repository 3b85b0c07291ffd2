// UsageMeter: token usage, latency and cost summed over a run. Any thread.
#ifndef ARO_CORE_LLM_USAGE_METER_H_
#define ARO_CORE_LLM_USAGE_METER_H_

#include <map>
#include <mutex>
#include <string>

#include "core/llm/provider.h"

namespace aro {

struct UsageTotals {
  int calls = 0;
  long long prompt_tokens = 0;
  long long completion_tokens = 0;
  double latency_s = 0;
  double cost_usd = 0;
};

class UsageMeter {
 public:
  UsageMeter(double price_input_per_mtok = 0, double price_output_per_mtok = 0)
      : price_in_(price_input_per_mtok), price_out_(price_output_per_mtok) {}
  void SetPrices(double input_per_mtok, double output_per_mtok);
  // cost of one reply at the configured prices
  double Cost(const ChatReply& reply) const;
  // one call, unless the reply is a later choice of an n request (its call
  // and latency were counted with choice 0)
  void Add(const std::string& module, const ChatReply& reply);
  UsageTotals Total() const;
  std::map<std::string, UsageTotals> ByModule() const;
  // e.g. "12 calls, 34,567 prompt + 8,901 completion tokens, $0.12, 45.6 s"
  std::string Summary() const;

 private:
  mutable std::mutex mutex_;
  double price_in_, price_out_;
  UsageTotals total_;
  std::map<std::string, UsageTotals> by_module_;
};

}  // namespace aro

#endif  // ARO_CORE_LLM_USAGE_METER_H_
