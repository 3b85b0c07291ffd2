// What the loop needs from code generation, training and rendering, as plain
// functions over files in the run directory. Every one of them runs the
// generated code in a sandboxed child process; the loop's own process never
// loads it.
#ifndef ARO_CORE_LOOP_BACKEND_H_
#define ARO_CORE_LOOP_BACKEND_H_

#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/common/result.h"

namespace aro {

struct CodeCheckOutcome {
  bool ok = false;
  std::string stage;    // "screen", "compile", "load", "run" when failed
  std::string message;  // for the LLM: what failed and where
  std::string library;  // the compiled shared library when ok
  nlohmann::json ToJson() const;
};

// Screens, compiles (into `dir`) and smoke-tests reward or evaluation code
// for `robot` ("reward" or "eval").
CodeCheckOutcome CheckGeneratedCode(const std::string& code, const std::string& kind,
                                    const std::string& robot, const std::string& dir);

// Runs the evaluation library over the recorded episodes in a sandboxed
// child: {"episodes": [{metric: value}...], "metrics": {name: {mean,std,min,max}}}
Result<nlohmann::json> EvaluateEpisodes(const std::string& eval_library, const std::string& robot,
                                        const std::vector<std::string>& episode_files,
                                        const std::string& dir);

// Renders a video and keyframes for one recorded episode (best effort).
Status RenderCandidate(const std::string& episode_file, const std::string& robot,
                       const std::string& video_path, const std::string& keyframes_path,
                       const std::string& quality);

}  // namespace aro

#endif  // ARO_CORE_LOOP_BACKEND_H_
