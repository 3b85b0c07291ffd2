// Where each file of a run directory lives (docs/run-format.md). Only the
// run store (core/run/run_store.h) and the worker, which owns its candidate
// folder, use these paths; everything else reads and writes through the
// store.
//
//   RUN/run.json                      config, status, best pointer
//   RUN/transcript.jsonl              every LLM exchange
//   RUN/events.jsonl                  the event stream (for attaching GUIs)
//   RUN/commands.jsonl                commands from other processes (aro control)
//   RUN/best.json                     the best candidate over all iterations
//   RUN/iter_II/env_description.md    EE output
//   RUN/iter_II/cand_CC/rfg/attempt_AA/{reward.cpp,check.json}
//   RUN/iter_II/cand_CC/reward.cpp    the reward that trains (done marker of RFG)
//   RUN/iter_II/cand_CC/job.json      what the training worker runs
//   RUN/iter_II/cand_CC/train/...     train.jsonl, checkpoints, policy
//   RUN/iter_II/cand_CC/eval/episode_EEE.json  recorded evaluation episodes
//   RUN/iter_II/cand_CC/metrics.json  evaluation metrics over episodes
//   RUN/iter_II/cand_CC/status.json   CandidateStatus (+reason)
//   RUN/iter_II/cand_CC/video.mp4, keyframes.png
//   RUN/iter_II/efg/attempt_AA/{eval.cpp,check.json}, RUN/iter_II/eval.cpp
//   RUN/pending_suggestions.json      a person's, waiting for the next iteration
//   RUN/iter_II/suggestions.json      the suggestions the iteration was given
//   RUN/iter_II/verdict.json          PE verdict (done marker of the iteration)
#ifndef ARO_CORE_RUN_RUN_PATHS_H_
#define ARO_CORE_RUN_RUN_PATHS_H_

#include <string>
#include <utility>

#include <fmt/format.h>

namespace aro {

// Recorded episode `e` in `dir`: DIR/episode_EEE.json (evaluation episodes,
// `aro rollout --record`).
inline std::string EpisodePath(const std::string& dir, int e) {
  return fmt::format("{}/episode_{:03d}.json", dir, e);
}

// The files of one candidate folder: the loop's side and the training
// worker's side (which knows only its folder) share these names.
class CandidatePaths {
 public:
  explicit CandidatePaths(std::string dir) : dir_(std::move(dir)) {}
  const std::string& dir() const { return dir_; }
  std::string reward() const { return dir_ + "/reward.cpp"; }
  std::string reward_library() const { return dir_ + "/reward.json"; }
  std::string job() const { return dir_ + "/job.json"; }
  std::string train_dir() const { return dir_ + "/train"; }
  std::string train_log() const { return train_dir() + "/train.jsonl"; }
  std::string train_control() const { return train_dir() + "/control.json"; }
  std::string eval_dir() const { return dir_ + "/eval"; }
  std::string episode(int e) const { return EpisodePath(eval_dir(), e); }
  std::string evaluated_policy() const { return eval_dir() + "/policy.json"; }
  std::string metrics() const { return dir_ + "/metrics.json"; }
  std::string status() const { return dir_ + "/status.json"; }
  std::string video() const { return dir_ + "/video.mp4"; }
  std::string keyframes() const { return dir_ + "/keyframes.png"; }
  std::string worker_stderr() const { return dir_ + "/worker_stderr.txt"; }

 private:
  std::string dir_;
};

class RunPaths {
 public:
  explicit RunPaths(std::string root) : root_(std::move(root)) {}
  const std::string& root() const { return root_; }
  std::string run_json() const { return root_ + "/run.json"; }
  std::string transcript() const { return root_ + "/transcript.jsonl"; }
  std::string events() const { return root_ + "/events.jsonl"; }
  std::string commands() const { return root_ + "/commands.jsonl"; }
  std::string pending_suggestions() const { return root_ + "/pending_suggestions.json"; }
  std::string best() const { return root_ + "/best.json"; }
  std::string iter(int i) const { return fmt::format("{}/iter_{:02d}", root_, i); }
  std::string env_description(int i) const { return iter(i) + "/env_description.md"; }
  std::string cand(int i, int c) const { return fmt::format("{}/cand_{:02d}", iter(i), c); }
  std::string rfg_attempt(int i, int c, int a) const {
    return fmt::format("{}/rfg/attempt_{:02d}", cand(i, c), a);
  }
  CandidatePaths candidate(int i, int c) const { return CandidatePaths(cand(i, c)); }
  std::string reward(int i, int c) const { return candidate(i, c).reward(); }
  std::string job(int i, int c) const { return candidate(i, c).job(); }
  std::string train_dir(int i, int c) const { return candidate(i, c).train_dir(); }
  std::string eval_dir(int i, int c) const { return candidate(i, c).eval_dir(); }
  std::string episode(int i, int c, int e) const { return candidate(i, c).episode(e); }
  std::string metrics(int i, int c) const { return candidate(i, c).metrics(); }
  std::string status(int i, int c) const { return candidate(i, c).status(); }
  std::string video(int i, int c) const { return candidate(i, c).video(); }
  std::string keyframes(int i, int c) const { return candidate(i, c).keyframes(); }
  std::string efg_attempt(int i, int a) const {
    return fmt::format("{}/efg/attempt_{:02d}", iter(i), a);
  }
  std::string eval_code(int i) const { return iter(i) + "/eval.cpp"; }
  std::string eval_library(int i) const { return iter(i) + "/eval.json"; }
  std::string verdict(int i) const { return iter(i) + "/verdict.json"; }
  std::string suggestions(int i) const { return iter(i) + "/suggestions.json"; }

 private:
  std::string root_;
};

}  // namespace aro

#endif  // ARO_CORE_RUN_RUN_PATHS_H_
