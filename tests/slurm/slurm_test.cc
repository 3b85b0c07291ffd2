// The Slurm backend against a real single-node cluster (scripts/slurm-local,
// started and stopped by the CTest fixture around these tests): a run whose
// workers are jobs, a killed training process resubmitted from its
// checkpoint, pause (suspend) and cancel, two table rows at once, and a run
// directory the jobs cannot see. Budgets are tiny: plumbing, not learning.
#include "core/loop/slurm.h"

#include <gtest/gtest.h>
#include <signal.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <set>
#include <thread>

#include "core/common/fs.h"
#include "core/loop/loop.h"
#include "core/loop/task_table.h"
#include "core/protocol/worker_messages.h"
#include "core/run/run_store.h"
#include "tests/support/test_support.h"
#include "tests/support/tiny_run.h"

namespace aro {
namespace {

namespace fs = std::filesystem;

RunConfig SlurmConfig(int candidates, long long steps) {
  RunConfig c = testing::TinyRunConfig("hopper", "Stand still and keep balance without falling");
  c.candidates = candidates;
  c.jobs = candidates;
  c.steps = steps;
  c.backend = WorkerBackend::kSlurm;
  c.stop_after_successes = 0;  // the tests act while a job trains: it must not end early
  c.sac_overrides = {"learning_starts=500", "batch_size=64", "hidden_size=32",
                     "checkpoint_interval=500"};
  return c;
}

// the run's jobs that Slurm still lists
std::vector<std::string> JobsOfRun(const std::string& run_dir) {
  CommandOutput q = RunCommand({"squeue", "-h", "--me", "-o", "%i|%k"});
  std::vector<std::string> ids;
  std::istringstream in(q.out);
  const std::string comment = "aro:" + fs::absolute(run_dir).lexically_normal().string();
  for (std::string line; std::getline(in, line);)
    if (line.size() > comment.size() && line.substr(line.find('|') + 1) == comment)
      ids.push_back(line.substr(0, line.find('|')));
  return ids;
}

// the Slurm state of the run's first listed job ("" when none)
std::string FirstJobState(const std::string& run_dir) {
  auto ids = JobsOfRun(run_dir);
  if (ids.empty()) return std::string();
  std::string out = RunCommand({"squeue", "-h", "-j", ids[0], "-o", "%T"}).out;
  return out.substr(0, out.find('\n'));
}

// The Slurm states a loop's worker jobs went through (kWorkerJob events),
// as the loop's thread reports them.
class JobStatesSeen {
 public:
  explicit JobStatesSeen(AroLoop& loop) {
    loop.events().Subscribe([this](const Event& e) {
      std::lock_guard<std::mutex> lock(mutex_);
      if (e.type == EventType::kWorkerJob) states_.push_back(e.data.value("state", ""));
    });
  }
  bool Seen(const std::string& state) const {
    std::lock_guard<std::mutex> lock(mutex_);
    return std::find(states_.begin(), states_.end(), state) != states_.end();
  }

 private:
  mutable std::mutex mutex_;
  std::vector<std::string> states_;
};

bool WaitFor(const std::function<bool()>& done, double seconds) {
  auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < deadline) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return done();
}

// files of a run, relative, less the transport files of Slurm jobs and the
// loop's requests to running workers (train/control.json: whether one is
// written depends on which candidate ends first, and on the backend); a
// TensorBoard file's name (its time and host) shortened to its kind
std::set<std::string> Layout(const std::string& run_dir) {
  std::set<std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(run_dir)) {
    std::string name = e.path().filename().string();
    if (name.rfind("slurm-", 0) == 0 || name == "control.json") continue;
    fs::path rel = fs::relative(e.path(), run_dir);
    if (name.rfind("events.out.tfevents.", 0) == 0) rel = rel.parent_path() / "events.out.tfevents";
    out.insert(rel.string());
  }
  return out;
}

// the pid of the training worker process of `cand_dir` (started, through
// Slurm, by this test's loop)
pid_t TrainingProcess(const std::string& cand_dir) {
  for (const auto& e : fs::directory_iterator("/proc")) {
    const std::string pid = e.path().filename().string();
    if (pid.find_first_not_of("0123456789") != std::string::npos) continue;
    std::ifstream in(e.path() / "cmdline", std::ios::binary);
    std::string cmd((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    for (char& ch : cmd) ch = ch == '\0' ? ' ' : ch;
    if (cmd.find("aro_worker train --dir " + cand_dir) != std::string::npos) return std::stoi(pid);
  }
  return -1;
}

// the first and last "progress" steps in a job's output file
std::pair<long long, long long> ProgressSteps(const std::string& out_file) {
  std::ifstream in(out_file);
  long long first = -1, last = -1;
  for (std::string line; std::getline(in, line);) {
    auto message = MessageFromJson(nlohmann::json::parse(line, nullptr, false));
    const auto* progress = message ? std::get_if<ProgressMessage>(&*message) : nullptr;
    if (progress == nullptr) continue;
    if (first < 0) first = progress->step;
    last = progress->step;
  }
  return {first, last};
}

TEST(SlurmUnitTest, SbatchAsksForWhatTheWorkerNeedsAndUserOptionsComeLast) {
  SlurmJobRequest r;
  r.name = "aro-run-i00-c01-train";
  r.dir = "/shared/run/iter_00/cand_01";
  r.memory_mb = 8200;
  r.time_minutes = 13;
  SlurmSettings s;
  s.partition = "gpu";
  s.account = "lab";
  s.qos = "short";
  s.sbatch_args = {"--mem=2G"};
  auto a = SbatchArguments(r, s);
  auto has = [&](const std::string& x) { return std::find(a.begin(), a.end(), x) != a.end(); };
  EXPECT_TRUE(has("--parsable"));
  EXPECT_TRUE(has("--cpus-per-task=1"));
  EXPECT_TRUE(has("--mem=8200"));
  EXPECT_TRUE(has("--time=13"));
  EXPECT_TRUE(has("--output=/shared/run/iter_00/cand_01/slurm-%j.out"));
  EXPECT_TRUE(has("--error=/shared/run/iter_00/cand_01/slurm-%j.err"));
  EXPECT_TRUE(has("--job-name=aro-run-i00-c01-train"));
  EXPECT_TRUE(has("--partition=gpu") && has("--account=lab") && has("--qos=short"));
  EXPECT_EQ(a.back(), "--mem=2G");  // sbatch takes the last: the user's wins
}

TEST(SlurmUnitTest, ScontrolRecordsParse) {
  SlurmJobInfo i = ParseScontrolJob(
      "JobId=7 JobName=x JobState=NODE_FAIL Reason=NodeDown Dependency=(null) ExitCode=0:9 "
      "NodeList=node3");
  EXPECT_EQ(i.state, "NODE_FAIL");
  EXPECT_EQ(i.reason, "NodeDown");
  EXPECT_EQ(i.exit_code, 0);
  EXPECT_EQ(i.exit_signal, 9);
  EXPECT_EQ(i.node, "node3");
}

// two candidates, every worker a job: the run ends as a local one does, with
// the same files, and its records name the backend and the jobs
TEST(SlurmTest, TwoCandidateRunCompletesWithTheLocalLayout) {
  const std::string base = testing::MakeTempDir("aro_slurm");
  RunConfig config = SlurmConfig(2, 1000);
  config.render = true;
  auto loop = AroLoop::Create(base + "/slurm", config, testing::RulesLlm());
  ASSERT_TRUE(loop.ok()) << loop.error();
  std::vector<Event> jobs;
  (*loop)->events().Subscribe([&](const Event& e) {
    if (e.type == EventType::kWorkerJob) jobs.push_back(e);
  });
  RunSummary s = (*loop)->Run();
  ASSERT_NE(s.status, RunStatus::kFailed) << s.message;
  loop->reset();

  config.backend = WorkerBackend::kLocal;
  auto local = AroLoop::Create(base + "/local", config, testing::RulesLlm());
  ASSERT_TRUE(local.ok()) << local.error();
  RunSummary ls = (*local)->Run();
  ASSERT_NE(ls.status, RunStatus::kFailed) << ls.message;
  local->reset();

  EXPECT_EQ(Layout(base + "/slurm"), Layout(base + "/local"));
  RunStore store(base + "/slurm");
  EXPECT_EQ(store.ReadRun()->config.backend, WorkerBackend::kSlurm);
  for (int c = 0; c < 2; ++c) {
    EXPECT_EQ(store.ReadCandidate(0, c).status,
              RunStore(base + "/local").ReadCandidate(0, c).status);
    auto job = store.ReadJob(0, c);
    ASSERT_TRUE(job.has_value());
    EXPECT_EQ(job->backend, WorkerBackend::kSlurm);
    ASSERT_EQ(job->slurm_jobs.size(), 1u);
    // the job's own files lie in the candidate folder
    const std::string cand = store.paths().cand(0, c);
    EXPECT_TRUE(FileExists(cand + "/slurm-" + job->slurm_jobs[0] + ".out"));
    EXPECT_TRUE(FileExists(cand + "/slurm-" + job->slurm_jobs[0] + ".exit.json"));
    // on the node the worker runs in the same sandbox as a local one
    auto spec = ReadJson(cand + "/slurm-train.json");
    ASSERT_TRUE(spec.ok()) << spec.error();
    EXPECT_TRUE((*spec)["sandbox"].get<bool>());
    EXPECT_EQ((*spec)["sandbox_options"].value("writable_dir", ""), fs::absolute(cand).string());
    EXPECT_TRUE((*spec)["sandbox_options"].value("seccomp", false));
  }
  bool running = false;
  for (const Event& e : jobs) running = running || e.data.value("state", "") == "RUNNING";
  EXPECT_TRUE(running) << "no job was seen running";
  EXPECT_TRUE(JobsOfRun(base + "/slurm").empty());
}

// kill -9 of the training process on the node: the loop resubmits the job,
// which resumes from the checkpoint (its steps go on from there)
TEST(SlurmTest, AKilledTrainingProcessIsResubmittedAndResumes) {
  const std::string dir = testing::MakeTempDir("aro_slurm") + "/run";
  RunConfig config = SlurmConfig(1, 3000);
  auto loop = AroLoop::Create(dir, config, testing::RulesLlm());
  ASSERT_TRUE(loop.ok()) << loop.error();
  RunSummary s;
  std::thread runner([&] { s = (*loop)->Run(); });
  RunStore store(dir);
  const std::string cand = fs::absolute(store.paths().cand(0, 0)).string();
  // a checkpoint first, then the kill
  bool checkpointed = WaitFor([&] { return FileExists(cand + "/train/agent.ckpt"); }, 120);
  pid_t pid = checkpointed ? TrainingProcess(cand) : -1;
  if (pid > 0) ::kill(pid, SIGKILL);
  runner.join();
  ASSERT_TRUE(checkpointed);
  ASSERT_GT(pid, 0);
  ASSERT_NE(s.status, RunStatus::kFailed) << s.message;
  EXPECT_EQ(store.ReadCandidate(0, 0).status, CandidateStatus::kEvaluated)
      << store.ReadCandidate(0, 0).reason;
  auto job = store.ReadJob(0, 0);
  ASSERT_TRUE(job.has_value());
  ASSERT_EQ(job->slurm_jobs.size(), 2u);
  auto [first1, last1] = ProgressSteps(cand + "/slurm-" + job->slurm_jobs[0] + ".out");
  auto [first2, last2] = ProgressSteps(cand + "/slurm-" + job->slurm_jobs[1] + ".out");
  // the checkpoint was at 500 steps or later; the first job got that far
  EXPECT_GE(last1, 500);
  EXPECT_GE(first2, 500) << "the second job started from scratch";
  EXPECT_LT(first2, config.steps);
  EXPECT_EQ(last2, config.steps);
}

// a node that fails under a running job: the loop resubmits it, the new job
// waits until the node is back, then the candidate finishes from its checkpoint
TEST(SlurmTest, AJobLostToANodeFailureIsResubmitted) {
  const std::string dir = testing::MakeTempDir("aro_slurm") + "/run";
  RunConfig config = SlurmConfig(1, 6000);
  auto loop = AroLoop::Create(dir, config, testing::RulesLlm());
  ASSERT_TRUE(loop.ok()) << loop.error();
  RunSummary s;
  std::thread runner([&] { s = (*loop)->Run(); });
  RunStore store(dir);
  const std::string cand = store.paths().cand(0, 0);
  bool checkpointed = WaitFor([&] { return FileExists(cand + "/train/agent.ckpt"); }, 120);
  if (checkpointed)
    RunCommand({"scontrol", "update", "nodename=localhost", "state=down", "reason=aro-test"});
  auto submissions = [&] {
    auto job = store.ReadJob(0, 0);
    return job ? job->slurm_jobs.size() : 0u;
  };
  bool resubmitted = checkpointed && WaitFor([&] { return submissions() >= 2; }, 60);
  RunCommand({"scontrol", "update", "nodename=localhost", "state=resume"});
  runner.join();
  ASSERT_TRUE(checkpointed);
  EXPECT_TRUE(resubmitted);
  ASSERT_NE(s.status, RunStatus::kFailed) << s.message;
  EXPECT_EQ(store.ReadCandidate(0, 0).status, CandidateStatus::kEvaluated)
      << store.ReadCandidate(0, 0).reason;
  auto job = store.ReadJob(0, 0);
  ASSERT_TRUE(job.has_value());
  auto [first2, last2] = ProgressSteps(cand + "/slurm-" + job->slurm_jobs.back() + ".out");
  EXPECT_GE(first2, 500) << "the resubmitted job started from scratch";
  EXPECT_EQ(last2, config.steps);
}

// the loop killed with -9 leaves its job running; the next session cancels
// it before it submits its own, so no candidate trains in two jobs
TEST(SlurmTest, ANewSessionCancelsTheJobsAKilledOneLeft) {
  const std::string base = testing::MakeTempDir("aro_slurm");
  const std::string dir = base + "/run";
  const std::string command =
      testing::AroExecutable() +
      " run --robot hopper --task \"Stand still\" --llm rules --no-gui " +
      "--iterations 1 --candidates 1 --steps 200000 --no-render --backend slurm --out " + dir +
      " > " + base + "/out.txt 2>&1 & echo $! > " + base + "/pid";
  ASSERT_EQ(std::system(command.c_str()), 0);
  RunStore store(dir);
  auto first_job = [&] {
    auto job = store.ReadJob(0, 0);
    return job && !job->slurm_jobs.empty() ? job->slurm_jobs.front() : std::string();
  };
  bool running = WaitFor(
      [&] {
        return !first_job().empty() && FileExists(store.paths().cand(0, 0) + "/train/train.jsonl");
      },
      120);
  auto pid = ReadFile(base + "/pid");
  ASSERT_TRUE(pid.ok());
  ::kill(std::stoi(*pid), SIGKILL);
  ASSERT_TRUE(running) << *ReadFile(base + "/out.txt");
  const std::string old_job = first_job();
  // the lock goes with the process
  ASSERT_TRUE(WaitFor([&] { return AroLoop::Open(dir).ok(); }, 10));
  auto ids = JobsOfRun(dir);
  EXPECT_EQ(ids, std::vector<std::string>{old_job}) << "the job should outlive the killed loop";

  auto loop = AroLoop::Open(dir);
  ASSERT_TRUE(loop.ok()) << loop.error();
  RunSummary s;
  std::thread runner([&] { s = (*loop)->Run(); });
  bool second = WaitFor(
      [&] {
        auto job = store.ReadJob(0, 0);
        return job && job->slurm_jobs.size() >= 2;
      },
      60);
  // by the time the new job exists, the old one is gone
  auto now = JobsOfRun(dir);
  (*loop)->RequestStop();
  runner.join();
  EXPECT_TRUE(second);
  EXPECT_EQ(std::count(now.begin(), now.end(), old_job), 0) << "the old job still runs";
  EXPECT_EQ(s.status, RunStatus::kStopped) << s.message;
  EXPECT_TRUE(WaitFor([&] { return JobsOfRun(dir).empty(); }, 15));
}

// pause suspends the running job and resume continues it; cancel stops it,
// leaves no job in the queue, and the candidate is resumable
TEST(SlurmTest, PauseSuspendsAndCancelLeavesNoJob) {
  const std::string dir = testing::MakeTempDir("aro_slurm") + "/run";
  auto loop = AroLoop::Create(dir, SlurmConfig(1, 200000), testing::RulesLlm());
  ASSERT_TRUE(loop.ok()) << loop.error();
  JobStatesSeen states(**loop);
  auto seen = [&](const std::string& state) { return states.Seen(state); };
  RunSummary s;
  std::thread runner([&] { s = (*loop)->Run(); });
  RunStore store(dir);
  auto queue_state = [&] { return FirstJobState(dir); };
  bool ran = WaitFor(
      [&] {
        return seen("RUNNING") && FileExists(store.paths().cand(0, 0) + "/train/train.jsonl");
      },
      120);
  bool suspended = false, continued = false;
  if (ran) {
    (*loop)->commands().Push(Command{CommandType::kPause});
    suspended = WaitFor([&] { return queue_state() == "SUSPENDED"; }, 20);
    (*loop)->commands().Push(Command{CommandType::kResume});
    continued = WaitFor([&] { return queue_state() == "RUNNING"; }, 20);
  }
  (*loop)->RequestStop();
  runner.join();
  EXPECT_TRUE(ran);
  EXPECT_TRUE(suspended);
  EXPECT_TRUE(continued);
  EXPECT_EQ(s.status, RunStatus::kStopped) << s.message;
  EXPECT_EQ(store.ReadCandidate(0, 0).status, CandidateStatus::kInterrupted);
  // SIGTERM reached the worker through scancel: it checkpointed
  EXPECT_TRUE(FileExists(store.paths().cand(0, 0) + "/train/agent.ckpt"));
  EXPECT_TRUE(WaitFor([&] { return JobsOfRun(dir).empty(); }, 15)) << "jobs left in squeue";
}

// Steering from outside: `aro control` in another process pauses the run
// (its training job is suspended in Slurm), resumes it (running again) and
// cancels it (no job left, the run cancelled and resumable)
TEST(SlurmTest, AControlCommandFromOutsideSuspendsResumesAndCancels) {
  const std::string dir = testing::MakeTempDir("aro_slurm") + "/run";
  auto loop = AroLoop::Create(dir, SlurmConfig(1, 200000), testing::RulesLlm());
  ASSERT_TRUE(loop.ok()) << loop.error();
  RunSummary s;
  std::thread runner([&] { s = (*loop)->Run(); });
  RunStore store(dir);
  auto queue_state = [&] { return FirstJobState(dir); };
  auto control = [&](const std::string& action) {
    return RunCommand({testing::AroExecutable(), "control", dir, action, "--wait", "60"});
  };
  const bool ran = WaitFor([&] { return queue_state() == "RUNNING" &&
                                        FileExists(store.paths().cand(0, 0) + "/train/train.jsonl"); },
                           120);
  bool suspended = false, continued = false;
  CommandOutput paused, resumed, cancelled;
  if (ran) {
    paused = control("pause");
    suspended = WaitFor([&] { return queue_state() == "SUSPENDED"; }, 20);
    resumed = control("resume");
    continued = WaitFor([&] { return queue_state() == "RUNNING"; }, 20);
    cancelled = control("cancel");
  }
  if (!ran || cancelled.code != 0) (*loop)->RequestStop();
  runner.join();
  ASSERT_TRUE(ran);
  EXPECT_EQ(paused.code, 0) << paused.out;
  EXPECT_TRUE(suspended);
  EXPECT_EQ(resumed.code, 0) << resumed.out;
  EXPECT_TRUE(continued);
  EXPECT_EQ(cancelled.code, 0) << cancelled.out;
  EXPECT_EQ(s.status, RunStatus::kCancelled) << s.message;
  EXPECT_TRUE(WaitFor([&] { return JobsOfRun(dir).empty(); }, 15)) << "jobs left in squeue";
  int taken = 0;
  for (const Event& e : store.ReadEvents()) taken += e.type == EventType::kCommandTaken;
  EXPECT_EQ(taken, 3);
}

// a stop while the evaluation job waits in the queue (the node drained
// after training started) cancels it; the candidate stays trained, so
// resume evaluates it
TEST(SlurmTest, AStopCancelsAPendingEvaluationJob) {
  const std::string dir = testing::MakeTempDir("aro_slurm") + "/run";
  auto loop = AroLoop::Create(dir, SlurmConfig(1, 3000), testing::RulesLlm());
  ASSERT_TRUE(loop.ok()) << loop.error();
  JobStatesSeen states(**loop);
  RunSummary s;
  std::thread runner([&] { s = (*loop)->Run(); });
  RunStore store(dir);
  bool training = WaitFor(
      [&] { return states.Seen("RUNNING"); },
      120);
  RunCommand({"scontrol", "update", "nodename=localhost", "state=drain", "reason=aro-test"});
  // the evaluation job waits behind the drained node
  bool waiting =
      training &&
      WaitFor(
          [&] {
            if (store.ReadCandidate(0, 0).status != CandidateStatus::kTrained) return false;
            for (const auto& id : JobsOfRun(dir))
              if (RunCommand({"squeue", "-h", "-j", id, "-o", "%T"}).out.rfind("PENDING", 0) == 0)
                return true;
            return false;
          },
          120);
  (*loop)->RequestStop();
  runner.join();
  bool cleared = WaitFor([&] { return JobsOfRun(dir).empty(); }, 15);
  RunCommand({"scontrol", "update", "nodename=localhost", "state=resume"});
  EXPECT_TRUE(training);
  EXPECT_TRUE(waiting);
  EXPECT_TRUE(cleared) << "the pending evaluation job is still queued";
  EXPECT_EQ(s.status, RunStatus::kStopped) << s.message;
  EXPECT_EQ(store.ReadCandidate(0, 0).status, CandidateStatus::kTrained);
}

// two rows of a table at once, each row's workers as jobs
TEST(SlurmTest, TwoTableRowsRunInParallel) {
  TaskTableOptions o;
  o.out = testing::MakeTempDir("aro_slurm") + "/table";
  o.budget = SlurmConfig(1, 1000);
  o.parallel_rows = 2;
  std::vector<TaskRow> rows = {{"hopper", "Stand still"}, {"hopper", "Move forward"}};
  std::mutex mutex;
  int at_once = 0, most = 0;
  auto results = RunTaskTable(rows, o, testing::RulesLlm(), [&](AroLoop& loop) {
    {
      std::lock_guard<std::mutex> lock(mutex);
      most = std::max(most, ++at_once);
    }
    RunSummary s = loop.Run();
    std::lock_guard<std::mutex> lock(mutex);
    --at_once;
    return s;
  });
  ASSERT_EQ(results.size(), 2u);
  EXPECT_EQ(most, 2) << "the rows did not run at once";
  for (const auto& r : results) {
    EXPECT_FALSE(r.contains("error")) << r.dump();
    EXPECT_NE(r.value("status", ""), "failed") << r.dump();
    RunStore store(r.value("run", ""));
    EXPECT_EQ(store.ReadCandidate(0, 0).status, CandidateStatus::kEvaluated)
        << store.ReadCandidate(0, 0).reason;
    auto job = store.ReadJob(0, 0);
    ASSERT_TRUE(job.has_value()) << r.dump();
    EXPECT_EQ(job->slurm_jobs.size(), 1u);
  }
}

// a run directory the node cannot see (here: a tmpfs in a mount namespace
// of the aro process alone) fails the run at once, saying why
TEST(SlurmTest, ARunDirectoryTheJobsCannotSeeIsAClearError) {
  const std::string hidden = testing::MakeTempDir("aro_slurm_hidden");
  const std::string log = testing::MakeTempDir("aro_slurm") + "/out.txt";
  const std::string command =
      "unshare -m sh -c 'mount --make-rprivate / && mount -t tmpfs none " + hidden + " && " +
      testing::AroExecutable() +
      " run --robot hopper --task \"Stand still\" --llm rules --no-gui " +
      "--iterations 1 --candidates 1 --steps 1000 --no-render --backend slurm --out " + hidden +
      "/run' > " + log + " 2>&1";
  int rc = std::system(command.c_str());
  auto out = ReadFile(log);
  ASSERT_TRUE(out.ok());
  EXPECT_EQ(WEXITSTATUS(rc), 3) << *out;
  EXPECT_NE(out->find("cannot see the run directory"), std::string::npos) << *out;
  EXPECT_NE(out->find("storage every node shares"), std::string::npos) << *out;
}

// the config file's "backend" and "slurm" keys choose the backend and reach
// sbatch (a partition the cluster lacks is refused, and the run says so)
TEST(SlurmTest, TheConfigFileChoosesTheBackendAndItsOptions) {
  const std::string base = testing::MakeTempDir("aro_slurm");
  ASSERT_TRUE(
      WriteJsonAtomic(base + "/config.json", {{"llm", {{"provider", "rules"}}},
                                              {"backend", "slurm"},
                                              {"slurm", {{"partition", "nosuchpartition"}}}})
          .ok());
  const std::string command = testing::AroExecutable() +
                              " run --robot hopper --task \"Stand still\" --no-gui --iterations 1 "
                              "--candidates 1 --steps 1000 --no-render --llm-config " +
                              base + "/config.json --out " + base + "/run > " + base +
                              "/out.txt 2>&1";
  int rc = std::system(command.c_str());
  auto out = ReadFile(base + "/out.txt");
  ASSERT_TRUE(out.ok());
  EXPECT_EQ(WEXITSTATUS(rc), 3) << *out;
  EXPECT_NE(out->find("nosuchpartition"), std::string::npos) << *out;
  auto run = RunStore(base + "/run").ReadRun();
  ASSERT_TRUE(run.ok()) << run.error();
  EXPECT_EQ(run->config.backend, WorkerBackend::kSlurm);
  EXPECT_EQ(run->config.slurm.partition, "nosuchpartition");
}

}  // namespace
}  // namespace aro
