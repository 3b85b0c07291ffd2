#include "app/policy_source.h"

#include <cstdio>
#include <filesystem>

#include "core/common/fs.h"
#include "core/rl/policy.h"
#include "core/rl/trainer.h"
#include "core/run/run_paths.h"
#include "core/run/run_store.h"

namespace aro {
namespace {

namespace fs = std::filesystem;

// RUN/iter_II/cand_CC: the run folder and the two numbers, when `dir` is one
bool ParseCandidateDir(const fs::path& dir, std::string* run, int* it, int* cand) {
  const std::string c = dir.filename().string(), i = dir.parent_path().filename().string();
  if (std::sscanf(c.c_str(), "cand_%d", cand) != 1 || std::sscanf(i.c_str(), "iter_%d", it) != 1)
    return false;
  *run = dir.parent_path().parent_path().string();
  return FileExists(RunPaths(*run).run_json());
}

}  // namespace

Result<PolicySource> ResolvePolicy(const std::string& path) {
  PolicySource source;
  std::error_code ec;
  const fs::path dir = fs::absolute(path, ec).lexically_normal();
  const fs::path clean = dir.filename().empty() ? dir.parent_path() : dir;
  std::string run;
  int it = -1, cand = -1;
  if (!fs::exists(clean, ec)) return MakeError(path + " does not exist");
  if (!fs::is_directory(clean, ec)) {
    source.file = clean.string();
  } else if (FileExists(RunPaths(clean.string()).run_json())) {
    auto store = RunStore::Open(clean.string());
    if (!store) return Error{store.error()};
    auto best = store->ReadBest();
    if (!best || best->policy.empty())
      return MakeError(path + " has no evaluated candidate yet (no best.json)");
    std::fprintf(stderr, "run %s: best candidate, iteration %d candidate %d (task_score %.3f)\n",
                 path.c_str(), best->iteration, best->candidate, best->task_score);
    source.file = (clean / best->policy).string();
    source.trained_on_other_reward = true;
  } else if (ParseCandidateDir(clean, &run, &it, &cand)) {
    source.file = (clean / RunStore(run).EvaluatedPolicy(it, cand)).string();
    source.trained_on_other_reward = true;
  } else if (FileExists(CandidatePaths(clean.string()).job())) {
    // a candidate folder outside a run: `aro train --reward`'s
    source.file = CandidatePaths(clean.string()).train_dir() + "/" + kPolicyFile;
    source.trained_on_other_reward = true;
  } else {
    source.file = (clean / kPolicyFile).string();
  }
  auto policy = Policy::Load(source.file);
  if (!policy) return MakeError(policy.error() + " (is " + path + " a finished training?)");
  source.robot = policy->info().robot;
  return source;
}

}  // namespace aro
