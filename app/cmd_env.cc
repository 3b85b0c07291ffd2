// `aro robots`, `aro env describe`, `aro env rollout`, `aro bench env`.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "app/command.h"
#include "core/sim/describe.h"
#include "core/sim/env.h"
#include "core/sim/rollout.h"

namespace aro {
namespace {

void SetUpRobots(CLI::App& root, CommandContext& context) {
  auto* cmd = root.add_subcommand("robots", "List the registered robots");
  cmd->callback([&context] {
    for (const auto& name : RobotNames()) {
      auto spec = FindRobot(name);
      if (!spec) {
        std::fprintf(stderr, "aro robots: %s\n", spec.error().c_str());
        context.exit_code = 3;
        return;
      }
      std::printf("%-13s obs %-4d %s\n", name.c_str(), spec->obs_dim, spec->summary.c_str());
    }
    std::printf("Any MJCF file also works as a generic robot: pass its path where a robot is asked.\n");
  });
}

struct RolloutOptions {
  std::string robot;
  std::string policy = "random";
  int episodes = 3;
  uint64_t seed = 0;
};

void SetUpEnv(CLI::App& root, CommandContext& context) {
  auto* env = GetOrAddGroup(root, "env", "Inspect and run robot environments");

  auto* describe = env->add_subcommand("describe", "Print the environment description (Markdown) of ROBOT or FILE.xml");
  auto* describe_robot = new std::string();
  describe->add_option("robot", *describe_robot, "Registered robot name or MJCF file")->required();
  describe->callback([&context, describe_robot] {
    auto spec = FindRobot(*describe_robot);
    if (!spec) {
      std::fprintf(stderr, "aro env describe: %s\n", spec.error().c_str());
      context.exit_code = 2;
      return;
    }
    auto model = LoadModel(spec->mjcf_path);
    if (!model) {
      std::fprintf(stderr, "aro env describe: %s\n", model.error().c_str());
      context.exit_code = 2;
      return;
    }
    std::printf("%s", DescribeEnvironment(*spec, model->get()).c_str());
  });

  auto* rollout = env->add_subcommand("rollout", "Roll out a fixed policy and print episode returns and lengths");
  auto* opt = new RolloutOptions();
  rollout->add_option("robot", opt->robot, "Registered robot name or MJCF file")->required();
  rollout->add_option("--policy", opt->policy, "random or zero")->check(CLI::IsMember({"random", "zero"}));
  rollout->add_option("--episodes", opt->episodes, "Number of episodes")->check(CLI::Range(1, 1000000));
  rollout->add_option("--seed", opt->seed, "Seed for reset noise and random actions");
  rollout->callback([&context, opt] {
    auto env = Env::Create(opt->robot);
    if (!env) {
      std::fprintf(stderr, "aro env rollout: %s\n", env.error().c_str());
      context.exit_code = 2;
      return;
    }
    Env& e = **env;
    Rng rng(opt->seed + 1);
    ActionSource policy =
        opt->policy == "random" ? UniformRandomActions(e, &rng) : ZeroActions(e.act_dim());
    std::printf("episode  return      length  terminated\n");
    for (int ep = 0; ep < opt->episodes; ++ep) {
      RolloutResult r = Rollout(e, policy, EpisodeSeed(opt->seed, ep));
      std::printf("%-8d %-11.3f %-7d %s\n", ep, r.ret, r.length, r.terminated ? "yes" : "no");
    }
  });
}

// env steps/s of our Env next to a raw frame-skip mj_step loop on the same model
void SetUpBenchEnv(CLI::App& root, CommandContext& context) {
  auto* bench = GetOrAddGroup(root, "bench", "Benchmarks (not tests): speed and learning quality");
  auto* cmd = bench->add_subcommand("env", "Env steps per second against a raw mj_step loop, per robot");
  auto* steps = new int(20000);
  cmd->add_option("--steps", *steps, "Env steps per measurement")->check(CLI::Range(100, 100000000));
  cmd->callback([&context, steps] {
    std::vector<std::string> lines;
    std::printf("%-13s %14s %14s %8s\n", "robot", "env steps/s", "raw steps/s", "env/raw");
    for (const auto& name : RobotNames()) {
      auto env = Env::Create(name);
      if (!env) {
        std::fprintf(stderr, "aro bench env: %s\n", env.error().c_str());
        context.exit_code = 3;
        return;
      }
      Env& e = **env;
      // the same pre-drawn actions for both loops, so contact counts match
      std::mt19937_64 rng(0);
      int n = *steps, nu = e.act_dim();
      std::vector<double> actions(static_cast<size_t>(n) * nu);
      for (int i = 0; i < n * nu; ++i) {
        std::uniform_real_distribution<double> u(e.action_low()[i % nu], e.action_high()[i % nu]);
        actions[i] = u(rng);
      }
      auto time_it = [](auto&& fn) {
        auto t0 = std::chrono::steady_clock::now();
        fn();
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      };
      // both loops reset on the same rule (the env's termination), so the
      // states visited are alike; best of three to damp noise
      double best_env = 1e30, best_raw = 1e30;
      for (int rep = 0; rep < 3; ++rep) {
        EpisodeStepper stepper(e);
        best_env = std::min(best_env, time_it([&] {
          uint64_t episode = 0;
          stepper.Begin(EpisodeSeed(0, episode++));
          for (int i = 0; i < n; ++i) {
            stepper.Step(&actions[static_cast<size_t>(i) * nu]);
            if (stepper.done()) stepper.Begin(EpisodeSeed(0, episode++));
          }
        }));
        const mjModel* m = e.model();
        DataPtr d(mj_makeData(m));
        best_raw = std::min(best_raw, time_it([&] {
          mj_resetData(m, d.get());
          mj_forward(m, d.get());
          int t = 0;
          for (int i = 0; i < n; ++i) {
            for (int k = 0; k < nu; ++k) d->ctrl[k] = actions[static_cast<size_t>(i) * nu + k];
            for (int k = 0; k < e.spec().frame_skip; ++k) mj_step(m, d.get());
            ++t;
            bool unhealthy = e.spec().is_healthy && !e.spec().is_healthy(m, d.get());
            if (unhealthy || t >= 1000) {
              mj_resetData(m, d.get());
              mj_forward(m, d.get());
              t = 0;
            }
          }
        }));
      }
      double env_rate = n / best_env, raw_rate = n / best_raw;
      double ratio = raw_rate / env_rate;  // cost of our env relative to the raw loop
      std::printf("%-13s %14.0f %14.0f %8.3f\n", name.c_str(), env_rate, raw_rate, ratio);
      lines.push_back(name + "_env_steps_per_s=" + std::to_string(env_rate));
      lines.push_back(name + "_raw_steps_per_s=" + std::to_string(raw_rate));
      lines.push_back(name + "_env_over_raw=" + std::to_string(ratio));
    }
    std::printf("(env_over_raw = env time / raw time; target <= 1.10)\n");
    for (const auto& l : lines) std::printf("%s\n", l.c_str());
  });
}

ARO_REGISTER_COMMAND(10, SetUpRobots);
ARO_REGISTER_COMMAND(11, SetUpEnv);
ARO_REGISTER_COMMAND(90, SetUpBenchEnv);

}  // namespace
}  // namespace aro
