// `aro codegen check FILE.cpp --robot ROBOT --kind reward|eval`, `aro bench
// codegen`, and the hidden worker entries `aro worker smoke REQUEST` and
// `aro worker ping` that the sandboxed child processes run.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "app/command.h"
#include "core/codegen/compiler.h"
#include "core/codegen/loader.h"
#include "core/codegen/sandbox.h"
#include "core/codegen/smoke.h"
#include "core/codegen/worker.h"
#include "core/common/fs.h"
#include "core/common/paths.h"
#include "core/sim/env.h"
#include "core/sim/robot.h"
#include "core/sim/step_data_builder.h"

namespace aro {
namespace {

namespace fs = std::filesystem;

struct CheckArgs {
  std::string file, robot = "hopper", kind = "reward", dir, cache;
  int steps = 0, max_errors = 5;
  bool fork_only = false, pretty = true, keep = false;
};

void SetUpCheck(CLI::App& root, CommandContext& context) {
  auto* group = GetOrAddGroup(root, "codegen", "Generated reward/evaluation code: check and compile");
  auto* cmd = group->add_subcommand(
      "check", "Screen, compile and smoke-test FILE.cpp in the sandbox; prints the structured result");
  auto* a = new CheckArgs();
  cmd->add_option("file", a->file, "Reward or evaluation source (C++ against aro_api.h)")->required();
  cmd->add_option("--robot", a->robot, "Robot name or MJCF path")->capture_default_str();
  cmd->add_option("--kind", a->kind, "reward or eval")->check(CLI::IsMember({"reward", "eval"}))->capture_default_str();
  cmd->add_option("--dir", a->dir, "Candidate folder for the .cpp/.so (default: a new temp folder)");
  cmd->add_option("--cache", a->cache, "Compile cache folder, or 'none'");
  cmd->add_option("--steps", a->steps, "Smoke-test steps (default 300 reward, 200 per eval episode)");
  cmd->add_option("--max-errors", a->max_errors, "Compiler errors shown")->capture_default_str();
  cmd->add_flag("--fork", a->fork_only, "Fork the worker without exec (faster start)");
  cmd->add_flag("--keep", a->keep, "Keep the temporary candidate folder (without --dir it is removed)");
  cmd->callback([&context, a] {
    auto source = ReadFile(a->file);
    if (!source) {
      std::fprintf(stderr, "aro codegen check: %s\n", source.error().c_str());
      context.exit_code = 2;
      return;
    }
    CodeKind kind;
    ParseCodeKind(a->kind, &kind);
    std::string dir = a->dir.empty() ? MakeUniqueTempDir("aro_candidate") : a->dir;
    CheckOptions o;
    o.compile.max_errors = a->max_errors;
    o.compile.cache_dir = a->cache;
    o.smoke.fork_only = a->fork_only;
    o.smoke.steps = a->steps > 0 ? a->steps : (kind == CodeKind::kReward ? 300 : 200);
    CheckResult r = CheckCandidate(*source, kind, a->robot, dir, o);
    nlohmann::json j = r.ToJson();
    // a folder of our own making goes away unless asked to keep it
    const bool remove = a->dir.empty() && !a->keep;
    j["candidate_dir"] = remove ? nlohmann::json(nullptr) : nlohmann::json(dir);
    std::printf("%s\n", j.dump(2).c_str());
    std::fprintf(stderr, "%s\n", r.Summary().c_str());
    if (remove) {
      std::error_code ec;
      fs::remove_all(dir, ec);
    }
    context.exit_code = r.ok ? 0 : 1;
  });
}

// hidden: the child side of sandboxed workers
void SetUpWorker(CLI::App& root, CommandContext& context) {
  auto* group = GetOrAddGroup(root, "worker", "Internal: child processes of ARO (not for direct use)");
  group->group("");  // hidden from --help
  auto* smoke = group->add_subcommand("smoke", "Smoke-test a compiled candidate (JSON request)");
  auto* request = new std::string();
  smoke->add_option("request", *request, "JSON request")->required();
  smoke->callback([&context, request] {
    std::string a0 = "aro", a1 = "worker", a2 = "smoke";
    char* argv[] = {a0.data(), a1.data(), a2.data(), request->data(), nullptr};
    context.exit_code = SmokeWorkerMain(4, argv);
  });
  auto* ping = group->add_subcommand("ping", "Enter the sandbox and answer (start-up probe)");
  ping->callback([&context] {
    std::string a0 = "aro", a1 = "worker", a2 = "ping";
    char* argv[] = {a0.data(), a1.data(), a2.data(), nullptr};
    context.exit_code = SmokeWorkerMain(3, argv);
  });
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// measures one worker start: spawn to first message
double WorkerStartMs(bool fork_only, const std::string& dir, const std::string& program = "") {
  WorkerSpec spec;
  spec.sandbox = true;
  spec.sandbox_options.writable_dir = dir;
  spec.timeout_s = 20;
  if (fork_only) {
    spec.entry = [](ChildChannel& ch) {
      ch.Send({{"type", "ready"}});
      return 0;
    };
  } else {
    spec.program = program;
    spec.args = {"worker", "ping"};
  }
  double t0 = MonotonicSeconds(), ready = -1;
  auto w = Worker::Start(std::move(spec), [&](const nlohmann::json&) {
    if (ready < 0) ready = MonotonicSeconds();
  });
  if (!w) return -1;
  (*w)->Wait();
  return ready < 0 ? -1 : 1e3 * (ready - t0);
}

// Compile (cache off) and load time of every shipped example.
struct ExampleTimes {
  double compile_max = 0, compile_sum = 0, load_max = 0;
  int count = 0;
  bool all_compiled = true;
};

ExampleTimes TimeExamples(const std::string& dir, const CompileOptions& co) {
  ExampleTimes t;
  std::printf("%-28s %10s %10s\n", "example", "compile_s", "load_ms");
  for (const auto& robot : RobotNames()) {
    for (const char* kind : {"reward", "eval"}) {
      std::string name = robot + "_" + kind;
      auto source = ReadFile(AssetPath("examples/" + name + ".cpp"));
      if (!source) {
        std::fprintf(stderr, "aro bench codegen: %s\n", source.error().c_str());
        continue;
      }
      CompileResult c = CompileCandidate(*source, dir, name, co);
      if (!c.ok) {
        std::fprintf(stderr, "aro bench codegen: %s does not compile:\n%s", name.c_str(), c.condensed.c_str());
        t.all_compiled = false;
        continue;
      }
      CodeKind k;
      ParseCodeKind(kind, &k);
      double t0 = MonotonicSeconds();
      auto code = GeneratedCode::Load(c.library_path, k, /*trusted=*/true);
      double load_ms = 1e3 * (MonotonicSeconds() - t0);
      std::printf("%-28s %10.3f %10.3f\n", name.c_str(), c.seconds, load_ms);
      t.compile_max = std::max(t.compile_max, c.seconds);
      t.compile_sum += c.seconds;
      t.load_max = std::max(t.load_max, load_ms);
      ++t.count;
    }
  }
  return t;
}

// Microseconds per step of view construction (before-capture, fill) plus a
// call of `fn`, on `robot`'s live data at rest; the best of three rounds.
double RewardStepUs(const std::string& robot, const RewardFunction& fn, int calls) {
  auto env = Env::Create(robot);
  if (!env) return -1;
  StepDataBuilder builder;
  builder.Init((*env)->model(), (*env)->dt());
  StepView view(&builder.data());
  RewardTerms terms;
  std::vector<double> action((*env)->act_dim(), 0.1);
  double best = 1e30;
  for (int rep = 0; rep < 3; ++rep) {
    double t0 = MonotonicSeconds();
    for (int i = 0; i < calls; ++i) {
      builder.CaptureBefore((*env)->data());
      builder.Fill((*env)->data(), action.data(), i);
      terms.clear();
      fn(view, terms);
    }
    best = std::min(best, (MonotonicSeconds() - t0) / calls);
  }
  return 1e6 * best;
}

// The reward call's cost: an empty reward in a .so, hopper's example, and
// the empty one under the read-only guard (as training calls it).
struct RewardCallTimes {
  double overhead_us = -1, example_us = -1;
  std::vector<std::pair<std::string, double>> guarded_us;
};

RewardCallTimes TimeRewardCalls(const std::string& dir, const CompileOptions& co, int calls) {
  RewardCallTimes t;
  auto empty = CompileCandidate(
      "#include \"aro_api.h\"\nextern \"C\" void aro_reward(const aro::StepView&, aro::RewardTerms&) {}\n",
      dir, "empty_reward", co);
  auto hopper = ReadFile(AssetPath("examples/hopper_reward.cpp"));
  if (!empty.ok || !hopper) return t;
  auto code = GeneratedCode::Load(empty.library_path, CodeKind::kReward, true);
  auto ex = CompileCandidate(*hopper, dir, "hopper_reward", co);
  auto excode = GeneratedCode::Load(ex.library_path, CodeKind::kReward, true);
  auto bare = [](RewardEntry fn) {
    return RewardFunction([fn](const StepView& s, RewardTerms& r) { fn(s, r); });
  };
  if (code) t.overhead_us = RewardStepUs("hopper", bare((*code)->reward()), calls);
  if (excode) t.example_us = RewardStepUs("hopper", bare((*excode)->reward()), calls);
  if (code) {
    RewardFunction guarded = (*code)->AsRewardFunction([](const StateWrite&, int) {});
    for (const char* robot : {"hopper", "humanoid"})
      t.guarded_us.push_back({robot, RewardStepUs(robot, guarded, calls)});
  }
  return t;
}

void SetUpBench(CLI::App& root, CommandContext& context) {
  auto* bench = GetOrAddGroup(root, "bench", "Benchmarks (not tests): speed and learning quality");
  auto* cmd = bench->add_subcommand(
      "codegen", "Compile and load time of the examples, reward call overhead, worker start-up");
  auto* calls = new int(2000000);
  cmd->add_option("--calls", *calls, "Reward calls for the overhead measurement")->check(CLI::PositiveNumber);
  cmd->callback([&context, calls] {
    std::string dir = MakeUniqueTempDir("aro_bench_codegen");
    CompileOptions co;
    co.cache_dir = "none";
    // warm-up: the compiler version probe and the page cache
    (void)CompileCandidate("#include \"aro_api.h\"\n", dir, "warmup", co);
    const ExampleTimes examples = TimeExamples(dir, co);
    if (!examples.all_compiled) context.exit_code = 1;
    const RewardCallTimes reward = TimeRewardCalls(dir, co, *calls);
    std::printf("reward step (view + empty .so call): %.4f us; with hopper's example reward: %.4f us\n",
                reward.overhead_us, reward.example_us);
    for (const auto& [robot, us] : reward.guarded_us)
      std::printf("reward step under the read-only guard (%s, empty reward): %.4f us\n", robot.c_str(), us);

    // the smoke-test child (lean when built), the aro executable, a bare fork
    std::vector<double> exec_ms, aro_ms, fork_ms;
    for (int i = 0; i < 5; ++i)
      exec_ms.push_back(WorkerStartMs(false, dir, DefaultSmokeWorkerProgram()));
    for (int i = 0; i < 3; ++i) aro_ms.push_back(WorkerStartMs(false, dir, SelfExecutable()));
    for (int i = 0; i < 5; ++i) fork_ms.push_back(WorkerStartMs(true, dir));
    std::printf("sandbox support: %s\n", DescribeSandboxSupport().c_str());
    std::error_code ec;
    fs::remove_all(dir, ec);

    std::printf("compile_s=%.3f\n", examples.compile_max);
    std::printf("compile_mean_s=%.3f\n", examples.count ? examples.compile_sum / examples.count : 0.0);
    std::printf("load_ms=%.3f\n", examples.load_max);
    std::printf("reward_call_overhead_us=%.4f\n", reward.overhead_us);
    std::printf("example_reward_step_us=%.4f\n", reward.example_us);
    for (const auto& [robot, us] : reward.guarded_us)
      std::printf("guarded_reward_step_us_%s=%.4f\n", robot.c_str(), us);
    std::printf("worker_start_ms=%.2f\n", Median(exec_ms));
    std::printf("worker_aro_start_ms=%.2f\n", Median(aro_ms));
    std::printf("worker_fork_start_ms=%.2f\n", Median(fork_ms));
    std::printf("landlock_abi=%d\n", LandlockAbi());
  });
}

void SetUpCodegen(CLI::App& root, CommandContext& context) {
  SetUpCheck(root, context);
  SetUpWorker(root, context);
  SetUpBench(root, context);
}

}  // namespace

ARO_REGISTER_COMMAND(40, SetUpCodegen);

}  // namespace aro
