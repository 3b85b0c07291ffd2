// `aro eval` and `aro rollout`: deterministic episodes of a trained policy,
// named by a policy file, a training folder (`aro train --out`), a run
// folder (its best candidate) or a run's candidate folder.
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "app/command.h"
#include "app/policy_source.h"
#include "core/common/fs.h"
#include "core/loop/worker_pool.h"
#include "core/rl/policy.h"
#include "core/rl/trainer.h"
#include "core/run/run_paths.h"
#include "core/run/run_store.h"
#include "core/sim/env.h"
#include "core/sim/episode.h"
#include "core/sim/rollout.h"

namespace aro {
namespace {

namespace fs = std::filesystem;

struct PolicyArgs {
  std::string policy;
  int episodes = 5;
  uint64_t seed = 0;
  std::string record_dir, video;
};

void AddPolicyOptions(CLI::App* cmd, PolicyArgs* a) {
  cmd->add_option("policy", a->policy,
                  "policy.bin / policy_best.bin, a training folder, a run folder (its best "
                  "candidate) or a run's candidate folder")
      ->required();
  cmd->add_option("--episodes", a->episodes, "Episodes")->check(CLI::PositiveNumber)->capture_default_str();
  cmd->add_option("--seed", a->seed, "Seed of the reset noise")->capture_default_str();
}

// The policy `a` names and an env of its robot; null, with the message
// printed and exit code 2, when there is none.
std::unique_ptr<Env> PolicyEnv(const char* command, const PolicyArgs& a, PolicySource* source,
                               CommandContext& context) {
  auto resolved = ResolvePolicy(a.policy);
  std::string error = resolved ? "" : resolved.error();
  if (resolved) {
    if (resolved->trained_on_other_reward)
      std::fprintf(stderr,
                   "note: returns below are under %s's standard reward; the candidate's own "
                   "reward runs only in its sandboxed worker\n",
                   resolved->robot.c_str());
    auto env = Env::Create(resolved->robot);
    if (env) {
      *source = *resolved;
      return std::move(*env);
    }
    error = env.error();
  }
  std::fprintf(stderr, "aro %s: %s\n", command, error.c_str());
  context.exit_code = 2;
  return nullptr;
}

void SetUpEval(CLI::App& root, CommandContext& context) {
  auto* a = new PolicyArgs();
  auto* cmd = root.add_subcommand(
      "eval", "Deterministic returns of a trained policy (a training, run or candidate folder)");
  AddPolicyOptions(cmd, a);
  cmd->callback([&context, a] {
    PolicySource source;
    auto env = PolicyEnv("eval", *a, &source, context);
    if (!env) return;
    auto returns = EvaluatePolicyFile(source.file, *env, a->episodes, a->seed);
    if (!returns) {
      std::fprintf(stderr, "aro eval: %s\n", returns.error().c_str());
      context.exit_code = 2;
      return;
    }
    double mean = 0;
    for (size_t i = 0; i < returns->size(); ++i) {
      std::printf("episode %zu return %.3f\n", i, (*returns)[i]);
      mean += (*returns)[i];
    }
    mean /= returns->size();
    double var = 0;
    for (double r : *returns) var += (r - mean) * (r - mean);
    std::printf("mean_return=%.3f\nstd_return=%.3f\n", mean, std::sqrt(var / returns->size()));
  });
}

void SetUpRollout(CLI::App& root, CommandContext& context) {
  auto* a = new PolicyArgs();
  auto* cmd = root.add_subcommand(
      "rollout", "Deterministic episodes of a trained policy: returns, recorded episodes, a video");
  AddPolicyOptions(cmd, a);
  cmd->add_option("--record", a->record_dir, "Write each episode to DIR/episode_EEE.json");
  cmd->add_option("--video", a->video, "Render the first episode to FILE.mp4 (headless)");
  cmd->callback([&context, a] {
    PolicySource source;
    auto env = PolicyEnv("rollout", *a, &source, context);
    if (!env) return;
    // the first episode goes to a temp folder when only the video wants it
    std::string dir = a->record_dir;
    std::string temp;
    if (dir.empty() && !a->video.empty()) {
      temp = (fs::temp_directory_path() / fmt::format("aro_rollout_{}", getpid())).string();
      dir = temp;
    }
    if (!dir.empty()) {
      if (Status s = MakeDirs(dir); !s) {
        std::fprintf(stderr, "aro rollout: %s\n", s.error().c_str());
        context.exit_code = 2;
        return;
      }
    }
    EpisodeRecorder recorder;
    auto save = [&](int k, const RolloutResult&) -> Status {
      if (dir.empty() || (!temp.empty() && k > 0)) return Status::Ok();
      return SaveEpisode(EpisodePath(dir, k), recorder.episode());
    };
    auto results = RolloutPolicyFile(source.file, *env, a->episodes, a->seed, save,
                                     dir.empty() ? nullptr : &recorder);
    if (!results) {
      std::fprintf(stderr, "aro rollout: %s\n", results.error().c_str());
      context.exit_code = 2;
      return;
    }
    std::printf("policy %s on %s\n", source.file.c_str(), source.robot.c_str());
    double mean = 0, mean_length = 0;
    for (size_t k = 0; k < results->size(); ++k) {
      const RolloutResult& r = (*results)[k];
      std::printf("episode %zu return %.3f length %d %s\n", k, r.ret, r.length,
                  r.terminated ? "terminated" : "truncated");
      mean += r.ret / results->size();
      mean_length += static_cast<double>(r.length) / results->size();
    }
    std::printf("mean_return=%.3f\nmean_length=%.1f\n", mean, mean_length);
    if (!a->record_dir.empty())
      std::printf("episodes: %s/episode_000.json ...\n", a->record_dir.c_str());
    if (!a->video.empty()) {
      LocalLauncher launcher;
      Status s = RenderInWorker(launcher, EpisodePath(dir, 0), a->video);
      if (s.ok()) std::printf("video: %s\n", a->video.c_str());
      else std::fprintf(stderr, "aro rollout: %s\n", s.error().c_str()), context.exit_code = 3;
    }
    std::error_code ec;
    if (!temp.empty()) fs::remove_all(temp, ec);
  });
}

}  // namespace

ARO_REGISTER_COMMAND(41, SetUpEval);
ARO_REGISTER_COMMAND(42, SetUpRollout);

}  // namespace aro
