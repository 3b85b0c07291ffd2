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

// A training folder's policy: its best periodic evaluation's
// (policy_best.bin), as a run judges its candidates and as the training's
// summary names it, else the last one; said on stderr, so nobody wonders
// which one a number is about.
std::string TrainingPolicy(const fs::path& train_dir, const std::string& path) {
  const fs::path best = train_dir / kBestPolicyFile;
  const bool has_best = FileExists(best.string());
  const fs::path file = has_best ? best : train_dir / kPolicyFile;
  std::fprintf(stderr, "training %s: %s (%s; name a policy file to use another)\n", path.c_str(),
               file.string().c_str(),
               has_best ? "the best periodic evaluation's policy" : "the last policy");
  return file.string();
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
    source.file = TrainingPolicy(CandidatePaths(clean.string()).train_dir(), path);
    source.trained_on_other_reward = true;
  } else {
    source.file = TrainingPolicy(clean, path);
  }
  auto policy = Policy::Load(source.file);
  if (!policy) return MakeError(policy.error() + " (is " + path + " a finished training?)");
  source.robot = policy->info().robot;
  return source;
}

}  // namespace aro
