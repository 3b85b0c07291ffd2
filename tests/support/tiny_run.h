// The smallest loop a test can run end to end: one iteration, one candidate,
// 1500 SAC steps of a tiny network, one evaluation episode, no video; with
// the offline rules provider. It checks plumbing, not learning.
#ifndef ARO_TESTS_SUPPORT_TINY_RUN_H_
#define ARO_TESTS_SUPPORT_TINY_RUN_H_

#include <string>

#include "core/llm/settings.h"
#include "core/run/records.h"

namespace aro::testing {

inline RunConfig TinyRunConfig(const std::string& robot, const std::string& task) {
  RunConfig c;
  c.robot = robot;
  c.task = task;
  c.iterations = 1;
  c.steps = 1500;
  c.candidates = 1;
  c.jobs = 1;
  c.eval_episodes = 1;
  c.render = false;
  c.sac_overrides = {"learning_starts=1000", "batch_size=64", "hidden_size=32"};
  return c;
}

// every LLM setting away from its default, so a field a writer drops shows
inline LlmSettings LlmSettingsAwayFromDefaults() {
  LlmSettings s;
  s.provider = "openai";
  s.base_url = "http://127.0.0.1:9/v1";
  s.model = "local-model";
  s.api_key_env = "MY_KEY";
  s.temperature = 0.25;
  s.max_tokens = 777;
  s.timeout_s = 33;
  s.max_retries = 9;
  s.initial_backoff_s = 0.5;
  s.max_backoff_s = 7;
  s.stream = false;
  s.stream_usage = false;
  s.price_input_per_mtok = 1.5;
  s.price_output_per_mtok = 6.25;
  s.transcript = "/tmp/t.jsonl";
  s.prompt_dir = "/tmp/prompts";
  return s;
}

inline LlmSettings RulesLlm() {
  LlmSettings s;
  s.provider = "rules";
  return s;
}

}  // namespace aro::testing

#endif  // ARO_TESTS_SUPPORT_TINY_RUN_H_
