// `aro bench slurm`: what the Slurm backend costs on the cluster at hand
// (scripts/bench runs it on scripts/slurm-local): the submit-to-running
// latency of a job, and the wall time of the same tiny run with local
// workers and with jobs, per candidate.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "app/command.h"
#include "core/codegen/worker.h"
#include "core/loop/loop.h"
#include "core/loop/slurm.h"

namespace aro {
namespace {

namespace fs = std::filesystem;

struct SlurmBenchOptions {
  int jobs = 5;
  int candidates = 2;
  long long steps = 1000;
};

// seconds from sbatch to RUNNING in squeue, for one small job
Result<double> SubmitToRunning() {
  const double t0 = MonotonicSeconds();
  CommandOutput out =
      RunCommand({"sbatch", "--parsable", "--job-name=aro-bench-latency", "--mem=64", "--time=2",
                  "--output=/dev/null", "--chdir=/", "--wrap=sleep 5"});
  std::string id = out.out.substr(0, out.out.find_first_of(";\n"));
  if (out.code != 0 || id.empty()) return MakeError("sbatch failed: " + out.out);
  double latency = -1;
  while (MonotonicSeconds() - t0 < 60) {
    std::string state = RunCommand({"squeue", "-h", "-j", id, "-o", "%T"}).out;
    if (state.rfind("RUNNING", 0) == 0 || state.empty()) {
      latency = MonotonicSeconds() - t0;
      break;
    }
    usleep(20000);
  }
  RunCommand({"scancel", id});
  if (latency < 0) return MakeError("job " + id + " did not start within 60 s");
  return latency;
}

// the wall time of a tiny run whose workers run on `backend`
Result<double> TinyRun(const std::string& dir, WorkerBackend backend, const SlurmBenchOptions& o) {
  RunConfig c;
  c.robot = "hopper";
  c.task = "Stand still and keep balance without falling";
  c.iterations = 1;
  c.candidates = o.candidates;
  c.jobs = o.candidates;
  c.steps = o.steps;
  c.eval_episodes = 1;
  c.render = false;
  c.sac_overrides = {"learning_starts=500", "batch_size=64", "hidden_size=32"};
  c.backend = backend;
  LlmSettings llm;
  llm.provider = "rules";
  const double t0 = MonotonicSeconds();
  auto loop = AroLoop::Create(dir, c, llm);
  if (!loop) return MakeError(loop.error());
  RunSummary s = (*loop)->Run();
  if (s.status == RunStatus::kFailed) return MakeError(s.message);
  return MonotonicSeconds() - t0;
}

void SetUpBenchSlurm(CLI::App& root, CommandContext& context) {
  auto* bench = GetOrAddGroup(root, "bench", "Benchmarks (not tests): speed and learning quality");
  auto* cmd = bench->add_subcommand(
      "slurm", "Slurm backend overhead: submit-to-running latency and a tiny run, local vs jobs");
  auto* o = new SlurmBenchOptions();
  cmd->add_option("--jobs", o->jobs, "Jobs whose start latency is measured")->capture_default_str();
  cmd->add_option("--candidates", o->candidates, "Candidates of the tiny run")
      ->capture_default_str();
  cmd->add_option("--steps", o->steps, "SAC steps per candidate of the tiny run")
      ->capture_default_str();
  cmd->footer("Needs a running Slurm, e.g. scripts/slurm-local start.");
  cmd->callback([&context, o] {
    std::vector<double> latencies;
    for (int i = 0; i < o->jobs; ++i) {
      auto l = SubmitToRunning();
      if (!l) {
        std::fprintf(stderr, "aro bench slurm: %s\n", l.error().c_str());
        context.exit_code = 2;
        return;
      }
      latencies.push_back(*l);
    }
    std::sort(latencies.begin(), latencies.end());
    double mean = 0;
    for (double l : latencies) mean += l / latencies.size();
    const std::string dir =
        (fs::temp_directory_path() / ("aro_bench_slurm_" + std::to_string(getpid()))).string();
    auto local = TinyRun(dir + "/local", WorkerBackend::kLocal, *o);
    auto slurm = local ? TinyRun(dir + "/slurm", WorkerBackend::kSlurm, *o) : local;
    std::error_code ec;
    fs::remove_all(dir, ec);
    if (!slurm) {
      std::fprintf(stderr, "aro bench slurm: %s\n", slurm.error().c_str());
      context.exit_code = 3;
      return;
    }
    const double per_candidate = (*slurm - *local) / o->candidates;
    std::printf("slurm_submit_to_running_s_mean=%.3f\n", mean);
    std::printf("slurm_submit_to_running_s_max=%.3f\n", latencies.back());
    std::printf("slurm_tiny_run_candidates=%d\nslurm_tiny_run_steps=%lld\n", o->candidates,
                o->steps);
    std::printf("slurm_tiny_run_local_s=%.2f\nslurm_tiny_run_slurm_s=%.2f\n", *local, *slurm);
    std::printf("slurm_overhead_per_candidate_s=%.2f\n", per_candidate);
    std::printf("slurm_overhead_target_s=5\nslurm_overhead_within_target=%d\n",
                per_candidate < 5 ? 1 : 0);
  });
}

ARO_REGISTER_COMMAND(96, SetUpBenchSlurm);

}  // namespace
}  // namespace aro
