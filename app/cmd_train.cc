// `aro train`, `aro eval` and `aro bench sac`: SAC from the command line.
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "app/command.h"
#include "core/common/fs.h"
#include "core/rl/policy.h"
#include "core/rl/records.h"
#include "core/rl/sac_agent.h"
#include "core/rl/sac_config.h"
#include "core/rl/trainer.h"
#include "core/sim/env.h"

namespace aro {
namespace {

// A trainer sharing the cores with others must not spin: OpenMP's default
// active wait collapsed SAC updates from ~104/s to 1-3/s here. libgomp
// reads OMP_WAIT_POLICY when it loads, so set it (and OPENBLAS_NUM_THREADS)
// and re-execute once, before anything runs. ARO_WORKER_ENV=0 opts out.
void EnsureWorkerEnvironment(int threads) {
  const char* done = std::getenv("ARO_WORKER_ENV");
  if (done != nullptr) return;
  bool change = false;
  if (std::getenv("OMP_WAIT_POLICY") == nullptr) setenv("OMP_WAIT_POLICY", "PASSIVE", 1), change = true;
  if (threads == 1 && std::getenv("OPENBLAS_NUM_THREADS") == nullptr)
    setenv("OPENBLAS_NUM_THREADS", "1", 1), change = true;
  setenv("ARO_WORKER_ENV", "1", 1);
  if (!change) return;
  std::ifstream in("/proc/self/cmdline", std::ios::binary);
  std::vector<std::string> args;
  std::string arg;
  while (std::getline(in, arg, '\0')) args.push_back(arg);
  if (args.empty()) return;
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  execv("/proc/self/exe", argv.data());
  // exec failed: carry on in this process
}

std::string Duration(double s) {
  if (!std::isfinite(s) || s < 0) return "?";
  int t = static_cast<int>(s + 0.5);
  char buf[32];
  if (t >= 3600)
    std::snprintf(buf, sizeof buf, "%dh%02dm", t / 3600, (t / 60) % 60);
  else
    std::snprintf(buf, sizeof buf, "%dm%02ds", t / 60, t % 60);
  return buf;
}

struct TrainArgs {
  std::string robot, out;
  int64_t steps = 0;
  uint64_t seed = 0;
  int threads = 1;
  bool resume = false;
  bool quiet = false;
  std::vector<std::string> config;
};

void SetUpTrain(CLI::App& root, CommandContext& context) {
  auto* a = new TrainArgs();
  auto* cmd = root.add_subcommand("train", "Train SAC on a robot with its standard reward");
  cmd->add_option("robot", a->robot, "Registry name or MJCF path")->required();
  cmd->add_option("--steps", a->steps, "Env steps (default: config total_steps)");
  cmd->add_option("--seed", a->seed, "Seed");
  cmd->add_option("--out", a->out, "Run directory (train.jsonl, config.json, policy.bin, agent.ckpt)")
      ->required();
  cmd->add_option("--config", a->config, "SAC setting key=value (repeatable), e.g. learning_starts=1000");
  cmd->add_option("--threads", a->threads, "Intra-op threads (default 1)")->check(CLI::PositiveNumber);
  cmd->add_flag("--resume", a->resume, "Continue from DIR/agent.ckpt if present");
  cmd->add_flag("-q,--quiet", a->quiet, "No progress line");
  cmd->callback([&context, a] {
    EnsureWorkerEnvironment(a->threads);
    SacConfig config;
    config.seed = a->seed;
    config.threads = a->threads;
    if (Status s = config.SetAll(a->config); !s.ok()) {
      std::fprintf(stderr, "aro train: %s\n", s.error().c_str());
      context.exit_code = 2;
      return;
    }
    if (a->steps > 0) config.total_steps = a->steps;
    auto env = Env::Create(a->robot);
    if (!env) {
      std::fprintf(stderr, "aro train: %s\n", env.error().c_str());
      context.exit_code = 2;
      return;
    }
    TrainOptions opt;
    opt.out_dir = a->out;
    opt.resume = a->resume;
    double recent = std::nan(""), rate = 0, last_eval = std::nan("");
    const bool tty = isatty(STDERR_FILENO);
    opt.listener = [&](const Record& r) {
      if (auto* e = std::get_if<EpisodeRecord>(&r)) recent = std::isnan(recent) ? e->ret : 0.9 * recent + 0.1 * e->ret;
      if (auto* v = std::get_if<EvalRecord>(&r)) last_eval = v->mean_return;
      auto* l = std::get_if<LogRecord>(&r);
      if (l == nullptr || a->quiet) return;
      rate = l->env_steps_per_s;
      double frac = static_cast<double>(l->step) / std::max<int64_t>(1, config.total_steps);
      int filled = static_cast<int>(frac * 20);
      std::string bar(filled, '#');
      bar += std::string(20 - filled, '.');
      std::fprintf(stderr, "%s[%s] %lld/%lld steps  %.0f steps/s  return %.1f  eval %.1f  ETA %s   %s",
                   tty ? "\r" : "", bar.c_str(), static_cast<long long>(l->step),
                   static_cast<long long>(config.total_steps), rate, recent, last_eval,
                   Duration((config.total_steps - l->step) / std::max(rate, 1e-9)).c_str(),
                   tty ? "" : "\n");
      std::fflush(stderr);
    };
    auto result = Train(config, **env, opt);
    if (!a->quiet && tty) std::fprintf(stderr, "\n");
    if (!result) {
      std::fprintf(stderr, "aro train: %s\n", result.error().c_str());
      context.exit_code = 3;
      return;
    }
    std::printf("trained %lld steps, %lld episodes, %lld updates in %s; last eval return %.2f\n",
                static_cast<long long>(result->steps), static_cast<long long>(result->episodes),
                static_cast<long long>(result->updates), Duration(result->wall_s).c_str(),
                result->last_eval_return);
    std::printf("run directory: %s\n", a->out.c_str());
  });
}

void SetUpEval(CLI::App& root, CommandContext& context) {
  auto* dir = new std::string();
  auto* episodes = new int(5);
  auto* seed = new uint64_t(0);
  auto* cmd = root.add_subcommand("eval", "Deterministic returns of a trained run's policy.bin");
  cmd->add_option("dir", *dir, "Run directory written by `aro train`")->required();
  cmd->add_option("--episodes", *episodes, "Episodes")->check(CLI::PositiveNumber);
  cmd->add_option("--seed", *seed, "Seed of the reset noise");
  cmd->callback([&context, dir, episodes, seed] {
    auto config = ReadJson(*dir + "/" + kConfigFile);
    if (!config) {
      std::fprintf(stderr, "aro eval: %s\n", config.error().c_str());
      context.exit_code = 2;
      return;
    }
    auto env = Env::Create(config->value("robot", ""));
    if (!env) {
      std::fprintf(stderr, "aro eval: %s\n", env.error().c_str());
      context.exit_code = 2;
      return;
    }
    auto returns = EvaluatePolicyFile(*dir + "/" + kPolicyFile, **env, *episodes, *seed);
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

struct BenchArgs {
  std::string robot = "hopper";
  int64_t steps = 2000;
  int64_t learning_starts = 1000;
  int threads = 1;
  double gemm_seconds = 3;
};

void SetUpBenchSac(CLI::App& root, CommandContext& context) {
  auto* a = new BenchArgs();
  auto* bench = GetOrAddGroup(root, "bench", "Benchmarks (not tests): speed and learning quality");
  auto* cmd = bench->add_subcommand(
      "sac", "SAC training speed after learning_starts, against the GEMM bound");
  cmd->add_option("--robot", a->robot, "Robot (default hopper)");
  cmd->add_option("--steps", a->steps, "Training steps measured after the random prefill")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--prefill", a->learning_starts, "Random steps before training (>= batch)");
  cmd->add_option("--threads", a->threads, "Intra-op threads")->check(CLI::PositiveNumber);
  cmd->callback([&context, a] {
    EnsureWorkerEnvironment(a->threads);
    auto env = Env::Create(a->robot);
    if (!env) {
      std::fprintf(stderr, "aro bench sac: %s\n", env.error().c_str());
      context.exit_code = 2;
      return;
    }
    SacConfig c;
    c.threads = a->threads;
    c.learning_starts = std::max<int64_t>(a->learning_starts, c.batch_size);
    c.log_interval = 250;
    c.total_steps = c.learning_starts + a->steps;
    c.eval_interval = 0;
    c.checkpoint_interval = 0;
    std::string dir = (std::filesystem::temp_directory_path() /
                       ("aro_bench_sac_" + std::to_string(getpid()))).string();
    TrainOptions opt;
    opt.out_dir = dir;
    double steps_sum = 0, secs = 0, update_ms = 0;
    int n_update = 0;
    opt.listener = [&](const Record& r) {
      auto* l = std::get_if<LogRecord>(&r);
      // only intervals that lie wholly after learning_starts
      if (l == nullptr || l->step - c.log_interval < c.learning_starts) return;
      steps_sum += c.log_interval;
      secs += c.log_interval / l->env_steps_per_s;
      update_ms += l->update_ms;
      ++n_update;
    };
    std::printf("SAC on %s, %d thread(s), batch %d, hidden %d: %lld random steps, then %lld training steps\n",
                a->robot.c_str(), c.threads, c.batch_size, c.hidden_size,
                static_cast<long long>(c.learning_starts), static_cast<long long>(a->steps));
    auto result = Train(c, **env, opt);
    if (!result || n_update == 0) {
      std::fprintf(stderr, "aro bench sac: %s\n", result ? "no measurement" : result.error().c_str());
      context.exit_code = 3;
      return;
    }
    double env_rate = steps_sum / secs;
    double update_rate = 1e3 / (update_ms / n_update);
    double bound = GemmBoundUpdatesPerSecond(c, (*env)->obs_dim(), (*env)->act_dim(), a->gemm_seconds);
    double gflop = FlopsPerUpdate(c, (*env)->obs_dim(), (*env)->act_dim()) / 1e9;
    double mm_gflops = MatmulGflops(c.hidden_size, 1.0);
    double load = 0;
    std::ifstream("/proc/loadavg") >> load;
    // rollout latency of the saved policy
    double act_us = std::nan("");
    if (auto policy = Policy::Load(dir + "/" + kPolicyFile)) {
      std::vector<double> obs((*env)->obs_dim(), 0.1), act((*env)->act_dim());
      for (int i = 0; i < 200; ++i) policy->Act(obs.data(), true, act.data());
      auto t0 = std::chrono::steady_clock::now();
      for (int i = 0; i < 5000; ++i) policy->Act(obs.data(), true, act.data());
      act_us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count() / 5000;
    }
    std::error_code ec;
    std::filesystem::remove_all(dir, ec);
    std::printf("full training:       %8.1f env steps/s   (%.0f%% of the GEMM bound)\n", env_rate,
                100 * env_rate / bound);
    std::printf("gradient step alone: %8.1f updates/s     (%.0f%% of the GEMM bound)\n", update_rate,
                100 * update_rate / bound);
    std::printf("GEMM bound:          %8.1f updates/s     (the same matrix products alone)\n", bound);
    std::printf("arithmetic:          %8.3f GFLOP per update; the bound runs them at %.1f GFLOP/s, "
                "a plain %dx%d at::mm at %.1f GFLOP/s (%.0f updates/s)\n",
                gflop, gflop * bound, c.hidden_size, c.hidden_size, mm_gflops, mm_gflops / gflop);
    std::printf("machine load:        %8.2f (1-minute load average; rates scale down when busy)\n", load);
    std::printf("policy act:          %8.1f us per action (deterministic, one observation)\n", act_us);
    std::printf("sac_env_steps_per_s=%.1f\n", env_rate);
    std::printf("sac_updates_per_s=%.1f\n", update_rate);
    std::printf("sac_gemm_bound_updates_per_s=%.1f\n", bound);
    std::printf("sac_env_steps_vs_bound=%.3f\n", env_rate / bound);
    std::printf("sac_updates_vs_bound=%.3f\n", update_rate / bound);
    std::printf("sac_policy_act_us=%.1f\n", act_us);
    std::printf("sac_gflop_per_update=%.3f\n", gflop);
    std::printf("sac_matmul_gflops=%.1f\n", mm_gflops);
    std::printf("load_average=%.2f\n", load);
  });
}

}  // namespace

ARO_REGISTER_COMMAND(40, SetUpTrain);
ARO_REGISTER_COMMAND(41, SetUpEval);
ARO_REGISTER_COMMAND(92, SetUpBenchSac);

}  // namespace aro
