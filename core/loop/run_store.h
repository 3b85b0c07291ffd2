// The run directory (docs/run-format.md). Every file is written atomically
// (temp file + rename), and each stage's output file doubles as its "done"
// marker, so `aro resume` skips finished stages after a kill -9 anywhere.
//
//   RUN/run.json                      config, status, best pointer
//   RUN/transcript.jsonl              every LLM exchange
//   RUN/events.jsonl                  the event stream (for attaching GUIs)
//   RUN/best.json                     the best candidate over all iterations
//   RUN/iter_II/env_description.md    EE output
//   RUN/iter_II/cand_CC/rfg/attempt_AA/{reward.cpp,check.json}
//   RUN/iter_II/cand_CC/reward.cpp    the reward that trains (done marker of RFG)
//   RUN/iter_II/cand_CC/job.json      what the training worker runs
//   RUN/iter_II/cand_CC/train/...     train.jsonl, checkpoints, policy
//   RUN/iter_II/cand_CC/eval/episode_EEE.json  recorded evaluation episodes
//   RUN/iter_II/cand_CC/metrics.json  evaluation metrics over episodes
//   RUN/iter_II/cand_CC/status.json   pending|trained|evaluated|failed (+reason)
//   RUN/iter_II/cand_CC/video.mp4, keyframes.png
//   RUN/iter_II/efg/attempt_AA/{eval.cpp,check.json}, RUN/iter_II/eval.cpp
//   RUN/iter_II/verdict.json          PE verdict (done marker of the iteration)
#ifndef ARO_CORE_LOOP_RUN_STORE_H_
#define ARO_CORE_LOOP_RUN_STORE_H_

#include <string>

#include <fmt/format.h>

namespace aro {

class RunPaths {
 public:
  explicit RunPaths(std::string root) : root_(std::move(root)) {}
  const std::string& root() const { return root_; }
  std::string run_json() const { return root_ + "/run.json"; }
  std::string transcript() const { return root_ + "/transcript.jsonl"; }
  std::string events() const { return root_ + "/events.jsonl"; }
  std::string best() const { return root_ + "/best.json"; }
  std::string iter(int i) const { return fmt::format("{}/iter_{:02d}", root_, i); }
  std::string env_description(int i) const { return iter(i) + "/env_description.md"; }
  std::string cand(int i, int c) const { return fmt::format("{}/cand_{:02d}", iter(i), c); }
  std::string rfg_attempt(int i, int c, int a) const {
    return fmt::format("{}/rfg/attempt_{:02d}", cand(i, c), a);
  }
  std::string reward(int i, int c) const { return cand(i, c) + "/reward.cpp"; }
  std::string job(int i, int c) const { return cand(i, c) + "/job.json"; }
  std::string train_dir(int i, int c) const { return cand(i, c) + "/train"; }
  std::string eval_dir(int i, int c) const { return cand(i, c) + "/eval"; }
  std::string episode(int i, int c, int e) const {
    return fmt::format("{}/episode_{:03d}.json", eval_dir(i, c), e);
  }
  std::string metrics(int i, int c) const { return cand(i, c) + "/metrics.json"; }
  std::string status(int i, int c) const { return cand(i, c) + "/status.json"; }
  std::string video(int i, int c) const { return cand(i, c) + "/video.mp4"; }
  std::string keyframes(int i, int c) const { return cand(i, c) + "/keyframes.png"; }
  std::string efg_attempt(int i, int a) const {
    return fmt::format("{}/efg/attempt_{:02d}", iter(i), a);
  }
  std::string eval_code(int i) const { return iter(i) + "/eval.cpp"; }
  std::string verdict(int i) const { return iter(i) + "/verdict.json"; }

 private:
  std::string root_;
};

}  // namespace aro

#endif  // ARO_CORE_LOOP_RUN_STORE_H_
