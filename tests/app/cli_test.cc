// The `aro` command line over the loop: exit codes, kill -9 and Ctrl-C of
// `aro run` then `aro resume`, and `aro bench tasks` tables. Budgets are
// tiny: these tests check the plumbing, not learning quality.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <functional>
#include <sstream>
#include <thread>
#include <vector>

#include "core/common/fs.h"
#include "core/common/paths.h"
#include "core/llm/transcript.h"
#include "core/loop/loop.h"
#include "core/protocol/training_records.h"
#include "core/run/run_paths.h"
#include "core/run/run_store.h"
#include "core/sim/episode.h"
#include "tests/support/test_support.h"
#include "tests/support/tiny_run.h"

namespace aro {
namespace {

namespace fs = std::filesystem;

// workers run aro_worker next to the real aro executable, not this binary
struct UseBuiltAro {
  UseBuiltAro() { setenv("ARO_EXE", testing::AroExecutable().c_str(), /*overwrite=*/0); }
} g_use_built_aro;

std::string Exe() { return testing::AroExecutable(); }

// a file's text, or "" (for failure messages)
std::string TextOf(const std::string& path) {
  auto text = ReadFile(path);
  return text.ok() ? *text : std::string();
}

int RunCommand(const std::string& cmd) {
  int status = std::system(cmd.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// Starts `aro run` (hopper standing, a tiny network) as its own process
// group in the background, output in DIR.log; returns its pid or -1.
pid_t StartTinyStandRun(const std::string& dir, int steps, int checkpoint_interval,
                        bool ignore_file_size_signal = false) {
  std::string cmd =
      Exe() + " run --no-gui --quiet --no-render --robot hopper --task 'Stand still' --out " + dir +
      " --iterations 1 --candidates 1 --jobs 1 --eval-episodes 1 --steps " + std::to_string(steps) +
      " --sac learning_starts=1000 --sac batch_size=64 --sac hidden_size=32"
      // these tests count steps: no early stop
      " --stop-after-successes 0 --sac checkpoint_interval=" +
      std::to_string(checkpoint_interval) + " > " + dir + ".log 2>&1";
  pid_t pid = fork();
  if (pid == 0) {
    setpgid(0, 0);
    // an ignored signal stays ignored across exec: a write past the
    // file-size limit then fails with EFBIG, as one on a full disk does
    if (ignore_file_size_signal) signal(SIGXFSZ, SIG_IGN);
    execl("/bin/sh", "sh", "-c", ("exec " + cmd).c_str(), (char*)nullptr);
    _exit(127);
  }
  return pid;
}

// polls `done` every 100 ms for up to two minutes
bool WaitUntil(const std::function<bool()>& done) {
  for (int i = 0; i < 1200; ++i) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return done();
}

// kill -9 during training, then resume without redoing finished stages
TEST(CliTest, KillDuringTrainingThenResume) {
  std::string dir = testing::MakeTempDir("aro_run") + "/run";
  // long enough that the resumed worker trains for seconds, as its rate is
  // reported only after one second of its own
  pid_t pid = StartTinyStandRun(dir, 12000, 1500);
  ASSERT_GE(pid, 0);
  RunPaths p(dir);
  // wait for a training checkpoint
  bool checkpointed = WaitUntil([&] { return FileExists(p.train_dir(0, 0) + "/agent.ckpt"); });
  ASSERT_TRUE(checkpointed) << ReadFile(dir + ".log").value();
  ::kill(pid, SIGKILL);  // the parent only: its worker must not outlive it
  int wstatus = 0;
  waitpid(pid, &wstatus, 0);
  // what a kill in the middle of writing a checkpoint leaves
  const std::string half_checkpoint =
      p.train_dir(0, 0) + "/agent.ckpt.tmp." + std::to_string(pid) + ".0";
  ASSERT_TRUE(WriteFileAtomic(half_checkpoint, "half").ok());
  auto reward_before = ReadFile(p.reward(0, 0));
  ASSERT_TRUE(reward_before.ok());
  auto transcript_before = ReadTranscript(p.transcript());
  ASSERT_TRUE(transcript_before.ok());
  size_t rfg_before = 0;
  for (const auto& e : *transcript_before) rfg_before += e.tag.module == LlmModule::kRfg;

  // resumed in process (what `aro resume` does) to watch its progress events
  auto resumed = AroLoop::Open(dir);
  ASSERT_TRUE(resumed.ok()) << resumed.error();
  struct Seen {
    long long step;
    double rate, time;
  };
  std::vector<Seen> progress;
  (*resumed)->events().Subscribe([&](const Event& e) {
    if (e.type == EventType::kTrainingProgress)
      progress.push_back({e.data.value("step", 0LL), e.data.value("steps_per_s", -1.0), e.time});
  });
  RunSummary summary = (*resumed)->Run();
  EXPECT_TRUE(summary.status == RunStatus::kSatisfied || summary.status == RunStatus::kNotSatisfied)
      << summary.message;
  resumed->reset();  // this process lets go of the run, so `aro resume` may drive it
  ASSERT_FALSE(progress.empty());
  EXPECT_FALSE(FileExists(half_checkpoint));
  EXPECT_GE(progress.front().step, 1500);  // from the checkpoint, not from 0
  // the reported speed counts the resumed process's steps only: counting from
  // step 0 would claim (checkpoint + made) / elapsed
  bool measured = false;
  for (const Seen& seen : progress) {
    double elapsed = seen.time - progress.front().time;
    if (elapsed < 1.2 || seen.rate <= 0) continue;
    measured = true;
    double made_per_s = (seen.step - progress.front().step) / elapsed;
    EXPECT_LE(seen.rate, 1.2 * made_per_s + 50) << "at step " << seen.step;
    EXPECT_GE(seen.rate, 0.8 * made_per_s - 50) << "at step " << seen.step;
  }
  std::string seen_text;
  for (const Seen& seen : progress)
    seen_text += fmt::format("step {} rate {:.0f} at {:.2f} s\n", seen.step, seen.rate,
                             seen.time - progress.front().time);
  EXPECT_TRUE(measured) << seen_text;
  // `aro resume` of a finished run redoes nothing and prints its summary
  int rc = RunCommand(Exe() + " resume " + dir + " > " + dir + ".resume.log 2>&1");
  EXPECT_EQ(rc, summary.status == RunStatus::kSatisfied ? 0 : 1)
      << ReadFile(dir + ".resume.log").value();
  EXPECT_NE(ReadFile(dir + ".resume.log").value().find("best policy"), std::string::npos)
      << ReadFile(dir + ".resume.log").value();
  EXPECT_EQ(ReadFile(p.reward(0, 0)).value(), *reward_before);
  auto transcript_after = ReadTranscript(p.transcript());
  size_t rfg_after = 0;
  for (const auto& e : *transcript_after) rfg_after += e.tag.module == LlmModule::kRfg;
  EXPECT_EQ(rfg_after, rfg_before);  // RFG was not asked again
  EXPECT_TRUE(FileExists(p.verdict(0)));
  // training continued from the checkpoint rather than from step 0
  auto train = ReadFile(p.train_dir(0, 0) + "/train.jsonl");
  ASSERT_TRUE(train.ok());
  EXPECT_NE(train->find("\"type\":\"eval\""), std::string::npos);
}

// Lowers `pid`'s soft file-size limit to `bytes`, keeping the hard one (so
// the workers it starts may raise theirs): from then on every write that
// grows one of its files past `bytes` fails with EFBIG.
bool LimitFileSize(pid_t pid, rlim_t bytes) {
  struct rlimit limit {};
  if (prlimit(pid, RLIMIT_FSIZE, nullptr, &limit) != 0) return false;
  limit.rlim_cur = bytes;
  return prlimit(pid, RLIMIT_FSIZE, &limit, nullptr) == 0;
}

// What a stopped run may claim: every candidate marked evaluated has its
// metrics, every verdict and best.json can be read, best.json names an
// evaluated candidate.
void ExpectNothingDoneThatWasNotWritten(const std::string& dir, const std::string& when) {
  RunStore store(dir);
  RunPaths p(dir);
  for (int it = 0; fs::exists(p.iter(it)); ++it) {
    for (int c = 0; fs::exists(p.cand(it, c)); ++c) {
      if (store.ReadCandidate(it, c).status == CandidateStatus::kEvaluated)
        EXPECT_TRUE(store.ReadMetrics(it, c).has_value()) << when << ": evaluated without metrics";
    }
    if (FileExists(p.verdict(it))) EXPECT_TRUE(store.ReadVerdict(it).has_value()) << when;
  }
  if (FileExists(p.best())) {
    auto best = ReadJson(p.best());
    ASSERT_TRUE(best.ok()) << when << ": " << best.error();
    const int it = best->value("iteration", -1), c = best->value("candidate", -1);
    if (c >= 0)
      EXPECT_EQ(store.ReadCandidate(it, c).status, CandidateStatus::kEvaluated) << when;
  }
}

// A write that fails partway through a run (here a file-size limit, which
// fails writes as a full disk does) stops it: exit 3, run.json names the
// file and the OS error, nothing is marked done that was not written, and
// `aro resume` after the cause is gone completes the run (with the
// undisturbed run's result when the training had finished). During
// training the limit lands while the loop is paused at a safe point, so the
// first write after it (the resume's acknowledgement) is the one that
// fails, once with room for run.json and once without; after training it
// lands between the training and the evaluation.
TEST(CliTest, AFailedWriteStopsTheRunAndResumeCompletesIt) {
  const std::string parent = testing::MakeTempDir("aro_full");
  const int steps = 6000;
  const std::string reference = parent + "/reference";
  {
    pid_t pid = StartTinyStandRun(reference, steps, 100000);
    ASSERT_GE(pid, 0);
    int wstatus = 0;
    waitpid(pid, &wstatus, 0);
    ASSERT_TRUE(WIFEXITED(wstatus) && WEXITSTATUS(wstatus) <= 1) << TextOf(reference + ".log");
  }
  const int reference_rc = RunStore(reference).ReadRun()->status == RunStatus::kSatisfied ? 0 : 1;
  const MetricsRecord reference_metrics = RunStore(reference).ReadMetrics(0, 0).value();

  struct Moment {
    const char* name;
    CandidateStatus at;   // the candidate's status when the limit lands
    bool below_run_json;  // a limit too low for run.json too
  };
  for (const Moment& moment : {Moment{"while training", CandidateStatus::kTraining, false},
                               Moment{"while training, no room", CandidateStatus::kTraining, true},
                               Moment{"after training, small files only", CandidateStatus::kTrained,
                                      true}}) {
    SCOPED_TRACE(moment.name);
    std::string name = moment.name;
    for (char& ch : name) ch = std::isalnum(static_cast<unsigned char>(ch)) ? ch : '_';
    const std::string dir = parent + "/" + name;
    RunPaths p(dir);
    pid_t pid = StartTinyStandRun(dir, steps, 100000, /*ignore_file_size_signal=*/true);
    ASSERT_GE(pid, 0);
    auto reached = [&] {
      return FileExists(p.status(0, 0)) && RunStore(dir).ReadCandidate(0, 0).status == moment.at;
    };
    const rlim_t no_room = 1;
    if (moment.at == CandidateStatus::kTraining) {
      // paused at a safe point, the limit lands; the acknowledgement of the
      // resume is then the first write that fails
      ASSERT_TRUE(WaitUntil(reached)) << TextOf(dir + ".log");
      const std::string log = dir + ".control.log";
      ASSERT_EQ(RunCommand(Exe() + " control " + dir + " pause > " + log + " 2>&1"), 0) << TextOf(log);
      ASSERT_TRUE(LimitFileSize(pid, moment.below_run_json ? no_room : fs::file_size(p.events()) + 1))
          << std::strerror(errno);
      Command resume;
      resume.type = CommandType::kResume;
      ASSERT_TRUE(RunStore(dir).AppendCommand(resume).ok());
    } else {
      // the evaluation worker takes a few hundred milliseconds to start:
      // the loop is stopped in between, and then has room for status.json
      // (115 bytes) but not for metrics.json (2.7 kB) or run.json
      const auto deadline = std::chrono::steady_clock::now() + std::chrono::minutes(2);
      while (!reached() && std::chrono::steady_clock::now() < deadline)
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
      ASSERT_EQ(::kill(pid, SIGSTOP), 0);
      ASSERT_TRUE(reached()) << TextOf(dir + ".log");
      ASSERT_TRUE(LimitFileSize(pid, 1000)) << std::strerror(errno);
      ASSERT_EQ(::kill(pid, SIGCONT), 0);
    }
    int wstatus = 0;
    ASSERT_EQ(waitpid(pid, &wstatus, 0), pid);
    ASSERT_TRUE(WIFEXITED(wstatus));
    EXPECT_EQ(WEXITSTATUS(wstatus), 3) << TextOf(dir + ".log");

    auto run = RunStore(dir).ReadRun();
    ASSERT_TRUE(run.ok()) << run.error();
    if (moment.below_run_json) {
      // run.json could not say so: it still says running, which a report
      // of a run with no process shows as stopped (resumable)
      EXPECT_EQ(run->status, RunStatus::kRunning);
      ASSERT_EQ(RunCommand(Exe() + " report " + dir + " > " + dir + ".report 2>&1"), 0);
      EXPECT_NE(TextOf(dir + ".report").find("stopped"), std::string::npos) << TextOf(dir + ".report");
    } else {
      EXPECT_EQ(run->status, RunStatus::kFailed);
      EXPECT_NE(run->message.find(p.events() + ": File too large"), std::string::npos)
          << run->message;
    }
    ExpectNothingDoneThatWasNotWritten(dir, "after the failed write");
    EXPECT_FALSE(FileExists(p.verdict(0))) << "the iteration was judged although the run stopped";
    if (moment.at == CandidateStatus::kTrained) {
      EXPECT_EQ(RunStore(dir).ReadCandidate(0, 0).status, CandidateStatus::kTrained);
      EXPECT_FALSE(RunStore(dir).ReadMetrics(0, 0).has_value());
    }

    const std::string resumed_log = dir + ".resume.log";
    const int resumed_rc = RunCommand(Exe() + " resume " + dir + " > " + resumed_log + " 2>&1");
    // a training stopped partway resumes from its checkpoint, mid-episode,
    // which is a valid run but not the same one (docs/sac.md): its verdict
    // may differ; a finished training is judged as the undisturbed one was
    if (moment.at == CandidateStatus::kTrained)
      EXPECT_EQ(resumed_rc, reference_rc) << TextOf(resumed_log);
    else
      EXPECT_TRUE(resumed_rc == 0 || resumed_rc == 1) << TextOf(resumed_log);
    ExpectNothingDoneThatWasNotWritten(dir, "after resume");
    RunStore store(dir);
    EXPECT_EQ(store.ReadCandidate(0, 0).status, CandidateStatus::kEvaluated);
    EXPECT_TRUE(store.ReadVerdict(0).has_value());
    EXPECT_TRUE(FileExists(p.best()));
    auto metrics = store.ReadMetrics(0, 0);
    ASSERT_TRUE(metrics.has_value());
    // a training that had finished is evaluated as the undisturbed one was
    if (moment.at == CandidateStatus::kTrained)
      EXPECT_EQ(metrics->task_score(), reference_metrics.task_score());
  }
  fs::remove_all(parent);
}

// Ctrl-C during training: the worker checkpoints before it exits (there is
// no periodic checkpoint here), and resume continues from that step
TEST(CliTest, CtrlCCheckpointsTrainingThenResume) {
  std::string dir = testing::MakeTempDir("aro_run") + "/run";
  pid_t pid = StartTinyStandRun(dir, 8000, 0);
  ASSERT_GE(pid, 0);
  RunPaths p(dir);
  // wait until training is past its random prefill
  bool learning = WaitUntil([&] {
    auto log = ReadFile(p.train_dir(0, 0) + "/train.jsonl");
    return log.ok() && log->find("\"step\":2") != std::string::npos;
  });
  ASSERT_TRUE(learning) << TextOf(dir + ".log");
  ASSERT_FALSE(FileExists(p.train_dir(0, 0) + "/agent.ckpt"));
  ::kill(pid, SIGINT);
  int wstatus = 0;
  waitpid(pid, &wstatus, 0);
  ASSERT_TRUE(WIFEXITED(wstatus)) << TextOf(dir + ".log");
  EXPECT_NE(TextOf(dir + ".log").find("aro resume"), std::string::npos);
  auto run = ReadJson(p.run_json());
  ASSERT_TRUE(run.ok());
  EXPECT_EQ((*run)["status"], "stopped");
  ASSERT_TRUE(FileExists(p.train_dir(0, 0) + "/agent.ckpt"));
  // interrupted, as docs/run-format.md says: resume trains it on
  auto status = ReadJson(p.status(0, 0));
  ASSERT_TRUE(status.ok());
  EXPECT_EQ((*status)["status"], "interrupted") << status->dump();

  // more steps for the candidate that is still training
  int rc =
      RunCommand(Exe() + " resume --quiet --steps 9000 " + dir + " > " + dir + ".resume.log 2>&1");
  EXPECT_TRUE(rc == 0 || rc == 1) << rc << TextOf(dir + ".resume.log");
  auto done = ReadJson(p.status(0, 0));
  ASSERT_TRUE(done.ok());
  EXPECT_EQ((*done)["status"], "evaluated") << done->dump();
  EXPECT_EQ(ReadJson(p.run_json()).value()["config"]["steps"], 9000);
  auto used = ReadJson(p.cand(0, 0) + "/eval/policy.json");
  ASSERT_TRUE(used.ok());
  EXPECT_EQ((*used)["steps"], 9000) << used->dump();
}

// `aro resume` while `aro run` drives the run: refused with exit 2, naming
// the holder; once the driver is killed, `aro report` says it is not running
TEST(CliTest, OneProcessDrivesARun) {
  std::string dir = testing::MakeTempDir("aro_run") + "/run";
  pid_t pid = StartTinyStandRun(dir, 20000, 0);
  ASSERT_GE(pid, 0);
  RunPaths p(dir);
  ASSERT_TRUE(WaitUntil([&] { return FileExists(p.train_dir(0, 0) + "/train.jsonl"); }))
      << TextOf(dir + ".log");
  EXPECT_EQ(RunCommand(Exe() + " resume --quiet " + dir + " > " + dir + ".second.log 2>&1"), 2);
  const std::string second = TextOf(dir + ".second.log");
  EXPECT_NE(second.find("being driven by another process: pid " + std::to_string(pid)),
            std::string::npos)
      << second;
  ::kill(pid, SIGKILL);
  waitpid(pid, nullptr, 0);
  EXPECT_EQ(RunCommand(Exe() + " report --json " + dir + " > " + dir + ".report.json 2>&1"), 0);
  auto report = ReadJson(dir + ".report.json");
  ASSERT_TRUE(report.ok()) << TextOf(dir + ".report.json");
  EXPECT_EQ((*report)["status"], "stopped") << report->dump();
  EXPECT_NE((*report)["message"].get<std::string>().find("aro resume"), std::string::npos);
  // one run_started in the event stream: the refused process wrote nothing
  int started = 0;
  for (const Event& e : RunStore(dir).ReadEvents()) started += e.type == EventType::kRunStarted;
  EXPECT_EQ(started, 1);
}

// output of a command and its exit code
struct Ran {
  int rc;
  std::string out;
};
Ran RunCaptured(const std::string& cmd, const std::string& log) {
  int rc = RunCommand(cmd + " > " + log + " 2>&1");
  return {rc, TextOf(log)};
}

// suspend and resume through a command from outside: a background `aro run
// --no-gui` is paused, resumed and cancelled with `aro control`, each taken
// and acknowledged in events.jsonl; the cancelled run is resumable, a pause
// without a driver is refused, and an edit sent then waits for `aro resume`
TEST(CliTest, ControlPausesResumesAndCancelsABatchRun) {
  std::string dir = testing::MakeTempDir("aro_run") + "/run";
  pid_t pid = StartTinyStandRun(dir, 8000, 0);
  ASSERT_GE(pid, 0);
  RunPaths p(dir);
  ASSERT_TRUE(WaitUntil([&] { return FileExists(p.train_dir(0, 0) + "/train.jsonl"); }))
      << TextOf(dir + ".log");
  const std::string control = Exe() + " control " + dir + " ";
  Ran paused = RunCaptured(control + "pause", dir + ".c1");
  EXPECT_EQ(paused.rc, 0) << paused.out;
  EXPECT_NE(paused.out.find("sent to pid " + std::to_string(pid)), std::string::npos) << paused.out;
  EXPECT_NE(paused.out.find("taken"), std::string::npos) << paused.out;
  Ran again = RunCaptured(control + "pause", dir + ".c2");
  EXPECT_EQ(again.rc, 1) << again.out;
  EXPECT_NE(again.out.find("refused: already paused"), std::string::npos) << again.out;
  Ran status = RunCaptured(control + "status", dir + ".c3");
  EXPECT_EQ(status.rc, 0);
  EXPECT_NE(status.out.find("running (paused)"), std::string::npos) << status.out;
  EXPECT_NE(status.out.find("driven by:  pid " + std::to_string(pid)), std::string::npos)
      << status.out;
  // suggestions sent one by one accumulate, and each answer lists them
  Ran first = RunCaptured(control + "suggestions 'stress suggestion 1'", dir + ".s1");
  Ran second = RunCaptured(control + "suggestions 'stress suggestion 2'", dir + ".s2");
  EXPECT_EQ(first.rc, 0) << first.out;
  EXPECT_EQ(second.rc, 0) << second.out;
  EXPECT_NE(second.out.find("2 suggestion(s) for the next iteration, after the judge's:\n"
                            "  - stress suggestion 1\n  - stress suggestion 2"),
            std::string::npos)
      << second.out;
  Ran cleared = RunCaptured(control + "suggestions --clear --replace 'only this'", dir + ".s3");
  EXPECT_NE(cleared.out.find("1 suggestion(s) for the next iteration, in place of the judge's:\n"
                             "  - only this\n"),
            std::string::npos)
      << cleared.out;
  // paused: the run's training worker is stopped (SIGSTOP), so it makes no
  // progress
  EXPECT_TRUE(testing::WaitFor([&] {
    const std::vector<pid_t> workers = testing::ChildProcesses(pid);
    return !workers.empty() &&
           std::all_of(workers.begin(), workers.end(),
                       [](pid_t w) { return testing::ProcessState(w) == 'T'; });
  })) << "the paused run's worker is not stopped";
  Ran resumed = RunCaptured(control + "resume", dir + ".c4");
  EXPECT_EQ(resumed.rc, 0) << resumed.out;
  Ran cancelled = RunCaptured(control + "cancel", dir + ".c5");
  EXPECT_EQ(cancelled.rc, 0) << cancelled.out;
  int wstatus = 0;
  waitpid(pid, &wstatus, 0);
  ASSERT_TRUE(WIFEXITED(wstatus));
  EXPECT_EQ(WEXITSTATUS(wstatus), 1) << TextOf(dir + ".log");  // stopped, resumable
  // no iteration took the suggestions: they wait for the resume
  EXPECT_EQ(RunStore(dir).ReadPendingSuggestions().lines, std::vector<std::string>{"only this"});
  EXPECT_NE(TextOf(dir + ".log").find("aro resume"), std::string::npos);
  EXPECT_EQ(ReadJson(p.run_json()).value()["status"], "cancelled");
  // the acknowledgements, in order, with the pause and resume they caused
  std::vector<std::string> seen;
  for (const Event& e : RunStore(dir).ReadEvents()) {
    if (e.type == EventType::kCommandTaken) {
      seen.push_back("taken " + e.data.value("command", ""));
      EXPECT_NE(e.text.find("from aro control, pid"), std::string::npos) << e.text;
    }
    if (e.type == EventType::kCommandRefused) seen.push_back("refused " + e.data.value("command", ""));
    if (e.type == EventType::kPaused) seen.push_back("paused");
    if (e.type == EventType::kResumed) seen.push_back("resumed");
  }
  EXPECT_EQ(seen,
            (std::vector<std::string>{"paused", "taken pause", "refused pause", "taken suggestions",
                                      "taken suggestions", "taken suggestions", "resumed",
                                      "taken resume", "taken cancel"}));

  // nothing drives it now: pause is refused at once, an edit is queued
  Ran orphan = RunCaptured(control + "pause", dir + ".c6");
  EXPECT_EQ(orphan.rc, 2) << orphan.out;
  EXPECT_NE(orphan.out.find("no process drives"), std::string::npos) << orphan.out;
  Ran queued = RunCaptured(control + "task 'Stand still on the spot'", dir + ".c7");
  EXPECT_EQ(queued.rc, 0) << queued.out;
  EXPECT_NE(queued.out.find("queued"), std::string::npos) << queued.out;
  EXPECT_NE(RunCaptured(control + "status", dir + ".c8").out.find("1 command(s) not yet taken"),
            std::string::npos);
  EXPECT_EQ(RunCommand(control + "verdict maybe > /dev/null 2>&1"), 2);
  EXPECT_EQ(RunCommand(control + "reward /no/such/reward.cpp > /dev/null 2>&1"), 2);
  // resumed: the edit is taken, the task changes
  Ran resume = RunCaptured(Exe() + " resume --quiet " + dir, dir + ".resume.log");
  EXPECT_TRUE(resume.rc == 0 || resume.rc == 1) << resume.out;
  int taken_task = 0;
  for (const Event& e : RunStore(dir).ReadEvents())
    taken_task += e.type == EventType::kCommandTaken && e.data.value("command", "") == "task";
  EXPECT_EQ(taken_task, 1);
  EXPECT_EQ(RunStore(dir).ReadRun()->task, "Stand still on the spot");
}

// a finished tiny run through `aro report --json`, `aro resume` and `aro runs`
TEST(CliTest, ReportResumeAndRunsOfAFinishedRun) {
  std::string parent = testing::MakeTempDir("aro_runs");
  std::string dir = parent + "/run";
  RunSummary s;
  {
    auto loop = AroLoop::Create(dir, testing::TinyRunConfig("hopper", "Stand still"), testing::RulesLlm());
    ASSERT_TRUE(loop.ok()) << loop.error();
    s = (*loop)->Run();
  }
  ASSERT_NE(s.status, RunStatus::kFailed) << s.message;
  const double recorded_wall_s = RunStore(dir).ReadRun()->wall_s;
  EXPECT_DOUBLE_EQ(s.wall_s, recorded_wall_s) << "the run's summary counts every session";

  ASSERT_EQ(RunCommand(Exe() + " report --json " + dir + " > " + dir + ".json 2>&1"), 0);
  auto report = ReadJson(dir + ".json");
  ASSERT_TRUE(report.ok()) << TextOf(dir + ".json");
  EXPECT_EQ((*report)["budget"]["steps"], 1500);
  EXPECT_EQ((*report)["robot"], "hopper");
  EXPECT_DOUBLE_EQ((*report)["wall_s"].get<double>(), recorded_wall_s);
  EXPECT_TRUE((*report)["iterations"][0]["candidates"][0]["metrics"].contains("task_score"))
      << report->dump();

  const size_t events_before = RunStore(dir).ReadEvents().size();
  // --no-gui as `aro run` takes it (resume is batch anyway)
  int rc =
      RunCommand(Exe() + " resume --no-gui --steps 5000 " + dir + " > " + dir + ".resume.log 2>&1");
  EXPECT_EQ(rc, s.status == RunStatus::kSatisfied ? 0 : 1);
  const std::string said = TextOf(dir + ".resume.log");
  EXPECT_NE(said.find("nothing left to do"), std::string::npos) << said;
  EXPECT_NE(said.find("--steps applies"), std::string::npos) << said;
  if (s.status == RunStatus::kNotSatisfied)
    EXPECT_NE(said.find("--iterations 2"), std::string::npos) << said;
  EXPECT_EQ(RunStore(dir).ReadEvents().size(), events_before) << "nothing ran";
  EXPECT_EQ(RunStore(dir).ReadRun()->config.steps, 1500);

  ASSERT_EQ(RunCommand(Exe() + " runs " + parent + " > " + dir + ".runs 2>&1"), 0);
  const std::string runs = TextOf(dir + ".runs");
  EXPECT_NE(runs.find(dir), std::string::npos) << runs;
  EXPECT_NE(runs.find("hopper"), std::string::npos) << runs;
  EXPECT_NE(runs.find("Stand still"), std::string::npos) << runs;
  EXPECT_NE(runs.find(RunStatusName(s.status)), std::string::npos) << runs;
  // a run two folders down is listed too (a bench table's rows are)
  RunRecord nested;
  nested.config.robot = "half_cheetah";
  nested.task = "NESTED-RUN-TASK";
  ASSERT_TRUE(RunStore::Create(parent + "/table/row", nested).ok());
  ASSERT_EQ(RunCommand(Exe() + " runs " + parent + " > " + dir + ".runs2 2>&1"), 0);
  const std::string deeper = TextOf(dir + ".runs2");
  EXPECT_NE(deeper.find("NESTED-RUN-TASK"), std::string::npos) << deeper;
  EXPECT_NE(deeper.find(dir), std::string::npos) << deeper;
}

// help texts show defaults and no CLI11 artefacts such as `{false}`
TEST(CliTest, HelpShowsDefaults) {
  std::string out = testing::MakeTempDir("aro_help") + "/help.txt";
  for (const char* cmd : {"run", "resume", "bench basic", "bench tasks", "train", "eval", "runs"}) {
    ASSERT_EQ(RunCommand(Exe() + " " + cmd + " --help > " + out + " 2>&1"), 0) << cmd;
    const std::string help = TextOf(out);
    EXPECT_EQ(help.find("{false}"), std::string::npos) << cmd << ":\n" << help;
    EXPECT_EQ(help.find("{true}"), std::string::npos) << cmd << ":\n" << help;
  }
  ASSERT_EQ(RunCommand(Exe() + " run --help > " + out + " 2>&1"), 0);
  EXPECT_NE(TextOf(out).find("=30000"), std::string::npos) << TextOf(out);  // --steps default
}

// `aro codegen check` without --dir leaves no temporary folder behind
TEST(CliTest, CodegenCheckCleansUpItsTemporaryFolder) {
  const std::string out = testing::MakeTempDir("aro_check") + "/check.json";
  const std::string example = std::string(ARO_SOURCE_DIR) + "/assets/examples/hopper_reward.cpp";
  ASSERT_EQ(RunCommand(Exe() + " codegen check " + example + " --robot hopper > " + out + " 2>/dev/null"), 0)
      << TextOf(out);
  auto j = ReadJson(out);
  ASSERT_TRUE(j.ok()) << TextOf(out);
  EXPECT_TRUE((*j)["candidate_dir"].is_null()) << j->dump();
  int left = 0;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(fs::temp_directory_path(), ec))
    left += e.path().filename().string().rfind("aro_candidate_", 0) == 0 &&
            fs::last_write_time(e.path(), ec) > fs::file_time_type::clock::now() - std::chrono::seconds(30);
  EXPECT_EQ(left, 0);
  // --keep keeps it, and says where
  ASSERT_EQ(RunCommand(Exe() + " codegen check " + example + " --keep > " + out + " 2>/dev/null"), 0);
  auto kept = ReadJson(out);
  ASSERT_TRUE(kept.ok() && (*kept)["candidate_dir"].is_string()) << TextOf(out);
  EXPECT_TRUE(fs::is_directory((*kept)["candidate_dir"].get<std::string>()));
  fs::remove_all((*kept)["candidate_dir"].get<std::string>(), ec);
}

TEST(CliTest, ExitCodes) {
  EXPECT_EQ(RunCommand(Exe() + " run --robot hopper >/dev/null 2>&1"), 2);  // --task missing
  EXPECT_EQ(RunCommand(Exe() + " run --robot walker9 --task 'Move forward' --no-gui --out " +
                       testing::MakeTempDir("aro_run") + "/x >/dev/null 2>&1"),
            2);
  EXPECT_EQ(RunCommand(Exe() + " run --robot hopper --task '' --no-gui --out " + testing::MakeTempDir("aro_run") +
                       "/y >/dev/null 2>&1"),
            2);
  EXPECT_EQ(RunCommand(Exe() + " report /nonexistent/run >/dev/null 2>&1"), 2);
  // refused before anything is made: a task the provider cannot read, a bad --sac
  const std::string refused = testing::MakeTempDir("aro_run") + "/refused";
  EXPECT_EQ(RunCommand(Exe() + " run --robot hopper --task \"don't move forward\" --no-gui --out " +
                       refused + " >/dev/null 2>&1"),
            2);
  EXPECT_EQ(RunCommand(Exe() + " run --robot hopper --task 'Stand still' --sac nonsense=1 --no-gui --out " +
                       refused + " >/dev/null 2>&1"),
            2);
  EXPECT_FALSE(fs::exists(refused));
  EXPECT_EQ(RunCommand(Exe() + " env rollout walker9 >/dev/null 2>&1"), 2);
}

// `aro llm interpret` takes a robot as `aro run` does (FindRobot), and says
// what the rules provider makes of the sentence or why it refuses it
TEST(CliTest, LlmInterpretTakesTheRobotAsRunDoes) {
  const std::string dir = testing::MakeTempDir("aro_llm_cli");
  // runs `aro llm interpret ARGS`: its exit code, and whether it printed `text`
  auto expect = [&](const std::string& args, int exit_code, const std::string& text) {
    SCOPED_TRACE(args);
    const std::string out = dir + "/out.txt";
    EXPECT_EQ(RunCommand(Exe() + " llm interpret " + args + " > " + out + " 2>&1"), exit_code);
    EXPECT_NE(TextOf(out).find(text), std::string::npos) << TextOf(out);
  };
  // a registry name in another case is that robot (users type "Hopper")
  expect("--robot Hopper 'Move forward'", 0, "understood: move forward");
  expect("--robot Walker9 'Move forward'", 2, "unknown robot 'Walker9'");
  // an alias is the registered robot, with its own targets
  expect("--robot halfcheetah 'Move forward'", 0, "target speed: 1 m/s");
  expect("--robot hopper 'hop in place'", 0, "understood: hop in place");
  expect("--robot hopper 'make the Hopper hop forward'", 0, "note: the hopper moves by hopping");
  expect("--robot hopper 'Move forward at 100 m/s'", 1, "far beyond");
  fs::remove_all(dir);
}

// `aro llm render-prompt` shows what the loop's first iteration sends: the
// environment description and the example code, not "(none)"
TEST(CliTest, RenderPromptCarriesTheDescriptionAndTheExamples) {
  const std::string dir = testing::MakeTempDir("aro_llm_cli");
  const std::string generic = dir + "/ball.xml";
  ASSERT_TRUE(WriteFileAtomic(generic,
                              "<mujoco><worldbody><body name=\"ball\" pos=\"0 0 0.1\">"
                              "<joint type=\"slide\" axis=\"1 0 0\"/><geom size=\"0.1\"/>"
                              "</body></worldbody></mujoco>")
                  .ok());
  struct Case {
    std::string module, robot, example;  // example: the file the prompt must carry
  };
  const Case kCases[] = {{"rfg", "hopper", "hopper_reward.cpp"},
                         {"efg", "hopper", "hopper_eval.cpp"},
                         {"rfg", "humanoid", "humanoid_reward.cpp"},
                         {"pe", "half_cheetah", "half_cheetah_reward.cpp"},
                         {"rfg", generic, "hopper_reward.cpp"}};
  for (const Case& c : kCases) {
    SCOPED_TRACE(c.module + " " + c.robot);
    ASSERT_EQ(RunCommand(Exe() + " llm render-prompt " + c.module + " --robot " + c.robot +
                         " --task 'Move forward' > " + dir + "/prompt.txt 2>&1"),
              0)
        << TextOf(dir + "/prompt.txt");
    ASSERT_EQ(RunCommand(Exe() + " env describe " + c.robot + " > " + dir + "/describe.md"), 0);
    const std::string prompt = TextOf(dir + "/prompt.txt");
    const std::string description = TextOf(dir + "/describe.md");
    const std::string example = TextOf(AssetPath("examples/" + c.example));
    ASSERT_FALSE(description.empty());
    ASSERT_FALSE(example.empty());
    EXPECT_NE(prompt.find(description), std::string::npos) << prompt;
    EXPECT_NE(prompt.find(example), std::string::npos) << prompt;
    EXPECT_EQ(prompt.find("BEGIN DESCRIPTION -----\n(none)"), std::string::npos) << prompt;
  }
  // the EE gets the MJCF file and the description
  ASSERT_EQ(RunCommand(Exe() + " llm render-prompt ee --robot hopper > " + dir + "/ee.txt 2>&1"),
            0);
  EXPECT_NE(TextOf(dir + "/ee.txt").find(TextOf(AssetPath("robots/hopper.xml"))),
            std::string::npos);
  EXPECT_EQ(RunCommand(Exe() + " llm render-prompt rfg --robot walker9 > /dev/null 2>&1"), 2);
  fs::remove_all(dir);
}

TEST(CliTest, BenchTasksRunsReportsAndResumes) {
  std::string dir = testing::MakeTempDir("aro_bench");
  std::string table = dir + "/table.tsv";
  ASSERT_TRUE(WriteFileAtomic(table,
                              "robot\ttask\n"
                              "hopper\tStand still and keep balance without falling\n"
                              "half_cheetah\tMove forward\n")
                  .ok());
  std::string out = dir + "/out";
  std::string budget =
      " --iterations 1 --candidates 1 --jobs 1 --steps 1500 --eval-episodes 1 --no-render --quiet"
      " --sac learning_starts=1000 --sac batch_size=64 --sac hidden_size=32";
  // only the hopper row runs; exit 1 because the table is not all satisfied
  EXPECT_EQ(RunCommand(Exe() + " bench tasks " + table + " --out " + out + " --robot hopper" +
                       budget + " >" + dir + "/stdout.txt 2>" + dir + "/stderr.txt"),
            1);
  auto report = ReadJson(out + "/report.json");
  ASSERT_TRUE(report.ok()) << report.error();
  ASSERT_EQ((*report)["rows"].size(), 2u) << report->dump();
  const auto& hopper = (*report)["rows"][0];
  EXPECT_TRUE(hopper.contains("status")) << hopper.dump();
  EXPECT_TRUE(hopper.contains("started") && hopper.contains("finished")) << hopper.dump();
  EXPECT_GE((*report)["elapsed_s"].get<double>(), 0.0) << report->dump();
  EXPECT_EQ(hopper["budget"]["steps"], 1500);
  EXPECT_EQ(hopper["iterations"], 1);
  EXPECT_TRUE(hopper["first_iteration"].is_object()) << hopper.dump();
  EXPECT_EQ((*report)["rows"][1]["error"], "not run");
  auto md = ReadFile(out + "/report.md");
  ASSERT_TRUE(md.ok());
  EXPECT_NE(md->find("| hopper | Stand still and keep balance without falling |"),
            std::string::npos)
      << *md;
  EXPECT_NE(md->find("| 1 x 1 x 1k |"), std::string::npos) << *md;

  // a second call reuses the finished run (same result, nothing retrained)
  const std::string run = hopper["run"];
  auto mtime = fs::last_write_time(run + "/run.json");
  EXPECT_EQ(RunCommand(Exe() + " bench tasks " + table + " --out " + out +
                       " --report-only >/dev/null 2>&1"),
            1);
  auto again = ReadJson(out + "/report.json");
  ASSERT_TRUE(again.ok());
  EXPECT_EQ((*again)["rows"][0]["final"], hopper["final"]);
  EXPECT_EQ(fs::last_write_time(run + "/run.json"), mtime);
}

// More iterations for a run that ended not satisfied: `aro bench tasks
// --iterations` and `aro resume --iterations` go on from its last verdict
// and keep what was done
TEST(CliTest, MoreIterationsContinueAnUnsatisfiedRun) {
  std::string dir = testing::MakeTempDir("aro_bench");
  std::string table = dir + "/table.tsv";
  ASSERT_TRUE(WriteFileAtomic(table, "hopper\tMove forward\n").ok());  // not met in 1500 steps
  std::string out = dir + "/out";
  std::string budget =
      " --candidates 1 --jobs 1 --steps 1500 --eval-episodes 1 --no-render --quiet"
      " --sac learning_starts=1000 --sac batch_size=64 --sac hidden_size=32";
  EXPECT_EQ(RunCommand(Exe() + " bench tasks " + table + " --out " + out + " --iterations 1" +
                       budget + " >/dev/null 2>" + dir + "/stderr.txt"),
            1)
      << TextOf(dir + "/stderr.txt");
  auto report = ReadJson(out + "/report.json");
  ASSERT_TRUE(report.ok()) << report.error();
  ASSERT_EQ((*report)["rows"][0]["status"], "not_satisfied") << report->dump();
  const std::string run = (*report)["rows"][0]["run"];
  RunPaths p(run);
  auto first_reward = ReadFile(p.reward(0, 0));
  ASSERT_TRUE(first_reward.ok());
  const double first_wall_s = ReadJson(p.run_json()).value().value("wall_s", 0.0);
  EXPECT_GT(first_wall_s, 0);

  const auto second_start = std::chrono::steady_clock::now();
  EXPECT_EQ(RunCommand(Exe() + " bench tasks " + table + " --out " + out + " --iterations 2" +
                       budget + " >/dev/null 2>" + dir + "/stderr.txt"),
            1)
      << TextOf(dir + "/stderr.txt");
  const double second_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - second_start).count();
  // run.json's wall time adds the second session once (it is also brought up
  // to date after each iteration, which must not count twice)
  const double both_wall_s = ReadJson(p.run_json()).value().value("wall_s", 0.0);
  EXPECT_GT(both_wall_s, first_wall_s);
  EXPECT_LE(both_wall_s, first_wall_s + second_s);
  auto extended = ReadJson(out + "/report.json");
  ASSERT_TRUE(extended.ok());
  EXPECT_EQ((*extended)["rows"][0]["iterations"], 2) << extended->dump();
  EXPECT_EQ((*extended)["rows"][0]["budget"]["iterations"], 2) << extended->dump();
  EXPECT_TRUE(FileExists(p.verdict(1)));
  EXPECT_EQ(ReadFile(p.reward(0, 0)).value(), *first_reward);  // iteration 1 was kept
  // the second RFG built on the first verdict's suggestions
  auto verdict = ReadJson(p.verdict(0));
  ASSERT_TRUE(verdict.ok());
  EXPECT_FALSE((*verdict)["suggestions"].empty()) << verdict->dump();

  EXPECT_EQ(RunCommand(Exe() + " resume --quiet " + run + " --iterations 3 >/dev/null 2>&1"), 1);
  auto run_json = ReadJson(p.run_json());
  ASSERT_TRUE(run_json.ok());
  EXPECT_EQ((*run_json)["config"]["iterations"], 3);
  EXPECT_EQ((*run_json)["status"], "not_satisfied");
  EXPECT_TRUE(FileExists(p.verdict(2)));
  // asking for fewer iterations than were run changes nothing
  EXPECT_EQ(RunCommand(Exe() + " resume --quiet " + run + " --iterations 1 >/dev/null 2>&1"), 1);
  EXPECT_EQ(ReadJson(p.run_json()).value()["config"]["iterations"], 3);

  // a run stopped while its third iteration trains (no verdict yet) is
  // reported with what it has judged: iteration 1's result and the best
  // score so far
  auto stopped = ReadJson(p.run_json()).value();
  stopped["status"] = "stopped";
  ASSERT_TRUE(WriteJsonAtomic(p.run_json(), stopped).ok());
  ASSERT_TRUE(fs::remove(p.verdict(2)));
  EXPECT_EQ(RunCommand(Exe() + " bench tasks " + table + " --out " + out +
                       " --report-only >/dev/null 2>&1"),
            1);
  auto partial = ReadJson(out + "/report.json");
  ASSERT_TRUE(partial.ok());
  const auto& row = (*partial)["rows"][0];
  EXPECT_EQ(row["iterations"], 2) << row.dump();
  ASSERT_TRUE(row["first_iteration"].is_object()) << row.dump();
  EXPECT_EQ(row["first_iteration"]["satisfied"], false);
  EXPECT_EQ(row["error"].get<std::string>().rfind("unfinished (resumable); best so far ", 0), 0u)
      << row.dump();
  auto md = ReadFile(out + "/report.md");
  ASSERT_TRUE(md.ok());
  EXPECT_NE(md->find("| hopper | Move forward | no ("), std::string::npos) << *md;
}

//-----------------------------------------------------------------------------
// aro train, aro eval, aro rollout
//-----------------------------------------------------------------------------

constexpr char kTinySac[] =
    " --sac learning_starts=1000 --sac batch_size=64 --sac hidden_size=32";

// a command's exit code, with its stdout in *out
int RunCapture(const std::string& cmd, std::string* out) {
  out->clear();
  FILE* pipe = popen(cmd.c_str(), "r");
  if (pipe == nullptr) return -1;
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, pipe)) > 0) out->append(buf, n);
  int status = pclose(pipe);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// the number after `key` in `text` (NaN when absent)
double NumberAfter(const std::string& text, const std::string& key) {
  size_t at = text.find(key);
  if (at == std::string::npos) return std::nan("");
  return std::strtod(text.c_str() + at + key.size(), nullptr);
}

// the eval records of a train.jsonl
std::vector<EvalRecord> EvalRecords(const std::string& train_jsonl) {
  std::vector<EvalRecord> out;
  std::istringstream in(TextOf(train_jsonl));
  std::string line;
  while (std::getline(in, line))
    if (auto record = RecordFromJson(nlohmann::json::parse(line, nullptr, false)))
      if (const auto* eval = std::get_if<EvalRecord>(&*record)) out.push_back(*eval);
  return out;
}

std::string TinyTrain(const std::string& robot, const std::string& out, int steps = 2000) {
  return Exe() + " train " + robot + " --steps " + std::to_string(steps) + " --out " + out + kTinySac;
}

// Loose ends a new user met: a relative MJCF path for `aro codegen check`
// (it was looked for in the temporary candidate folder), a robot name in
// another case, a training shorter than its warm-up that learned nothing
// without a word, and `aro run` and `aro train` writing into each other's
// folders.
TEST(CliTest, RelativePathsCaseWarmUpAndForeignFoldersAreHandled) {
  const std::string dir = testing::MakeTempDir("aro_loose");
  fs::copy_file(AssetPath("robots/hopper.xml"), dir + "/my_robot.xml");
  ASSERT_TRUE(WriteFileAtomic(dir + "/alive.cpp",
                              "#include \"aro_api.h\"\nextern \"C\" void aro_reward(const "
                              "aro::StepView& s, aro::RewardTerms& r) { r.add(\"alive\", 1.0); }\n")
                  .ok());
  std::string out;
  EXPECT_EQ(RunCapture(
                "cd " + dir + " && " + Exe() + " codegen check alive.cpp --robot my_robot.xml 2>&1",
                &out),
            0)
      << out;
  EXPECT_NE(out.find("OK"), std::string::npos) << out;

  // "Hopper" is the hopper; 3000 steps train past a scaled warm-up
  const std::string t = dir + "/t";
  ASSERT_EQ(RunCapture(Exe() + " train Hopper --steps 3000 --out " + t +
                           " --sac batch_size=64 --sac hidden_size=32 -q 2>&1",
                       &out),
            0)
      << out;
  EXPECT_NE(out.find("learning_starts is 1000 for this run"), std::string::npos) << out;
  EXPECT_EQ(out.find(" 0 updates"), std::string::npos) << out;

  // a run into the training's folder, and a training into a run's
  EXPECT_EQ(
      RunCapture(Exe() + " run --robot hopper --task 'Stand still' --no-gui --out " + t + " 2>&1",
                 &out),
      2)
      << out;
  EXPECT_NE(out.find("holds an `aro train` training"), std::string::npos) << out;
  const std::string run = dir + "/run";
  ASSERT_TRUE(RunStore::Create(run, RunRecord()).ok());
  EXPECT_EQ(RunCapture(TinyTrain("hopper", run) + " -q 2>&1", &out), 2) << out;
  EXPECT_NE(out.find("is a run folder (run.json)"), std::string::npos) << out;
  EXPECT_EQ(RunCapture(TinyTrain("hopper", run) + " -q --force 2>&1", &out), 2) << out;
  fs::remove_all(dir);
}

// `aro control RUN reward FILE` checks the reward before sending it: one
// that fails is refused with its diagnostics and never reaches the command
// file (it used to be "queued" and then fail the next iteration's candidate)
TEST(CliTest, ControlRefusesAnEditedRewardThatFailsItsCheck) {
  const std::string dir = testing::MakeTempDir("aro_control_reward");
  const std::string run = dir + "/run";
  RunRecord record;
  record.config.robot = "hopper";
  ASSERT_TRUE(RunStore::Create(run, record).ok());
  const std::string head =
      "#include \"aro_api.h\"\nextern \"C\" void aro_reward(const aro::StepView& s, "
      "aro::RewardTerms& r) {\n";
  ASSERT_TRUE(WriteFileAtomic(dir + "/broken.cpp", head + "  r.add(\"x\", 1.0)\n}\n").ok());
  ASSERT_TRUE(WriteFileAtomic(dir + "/good.cpp", head + "  r.add(\"x\", 1.0);\n}\n").ok());
  std::string out;
  EXPECT_EQ(RunCapture(Exe() + " control " + run + " reward " + dir + "/broken.cpp 2>&1", &out), 1)
      << out;
  EXPECT_NE(out.find("reward refused before sending"), std::string::npos) << out;
  EXPECT_NE(out.find("reward.cpp:3:"), std::string::npos) << out;  // the line of the error
  EXPECT_TRUE(RunStore(run).ReadCommands(0).empty());
  EXPECT_EQ(RunCapture(Exe() + " control " + run + " reward " + dir + "/good.cpp 2>&1", &out), 0)
      << out;
  EXPECT_NE(out.find("queued"), std::string::npos) << out;
  EXPECT_EQ(RunStore(run).ReadCommands(0).size(), 1u);
  fs::remove_all(dir);
}

// a short training evaluates its final policy, reports that evaluation, and
// its progress line says warm-up instead of "eval nan" and a bogus ETA
TEST(CliTest, ShortTrainingReportsItsFinalEvaluation) {
  std::string dir = testing::MakeTempDir("aro_train");
  std::string out;
  ASSERT_EQ(RunCapture(TinyTrain("hopper", dir + "/t") + " 2>" + dir + "/stderr.txt", &out), 0)
      << TextOf(dir + "/stderr.txt");
  std::string progress = TextOf(dir + "/stderr.txt");
  EXPECT_EQ(progress.find("nan"), std::string::npos) << progress;
  EXPECT_NE(progress.find("1000/2000 steps"), std::string::npos) << progress;
  EXPECT_NE(progress.find("warm-up"), std::string::npos) << progress;
  auto evals = EvalRecords(dir + "/t/train.jsonl");
  ASSERT_FALSE(evals.empty());
  EXPECT_EQ(evals.back().step, 2000);
  EXPECT_NEAR(NumberAfter(out, "last eval return "), evals.back().mean_return, 0.01) << out;
  auto best = ReadJson(dir + "/t/best_eval.json");
  ASSERT_TRUE(best.ok()) << best.error();
  double best_return = -1e300;
  for (const auto& e : evals) best_return = std::max(best_return, e.mean_return);
  EXPECT_DOUBLE_EQ((*best)["mean_return"].get<double>(), best_return);
}

// --out holding a training is not overwritten without --force; an
// unfinished one points to --resume
TEST(CliTest, TrainRefusesToOverwriteATraining) {
  std::string dir = testing::MakeTempDir("aro_train");
  const std::string t = dir + "/t";
  ASSERT_EQ(RunCommand(TinyTrain("hopper", t) + " -q >/dev/null 2>&1"), 0);
  auto best_before = ReadJson(t + "/best_eval.json");
  ASSERT_TRUE(best_before.ok());
  EXPECT_EQ(RunCommand(TinyTrain("hopper", t, 1500) + " -q >/dev/null 2>" + dir + "/again.txt"), 2);
  std::string again = TextOf(dir + "/again.txt");
  EXPECT_NE(again.find("finished training"), std::string::npos) << again;
  EXPECT_NE(again.find("--force"), std::string::npos) << again;
  EXPECT_TRUE(FileExists(t + "/policy.bin"));
  EXPECT_TRUE(FileExists(t + "/policy_best.bin"));
  EXPECT_EQ(ReadJson(t + "/best_eval.json").value(), *best_before);

  // killed after its first checkpoint: unfinished
  const std::string u = dir + "/u";
  pid_t pid = fork();
  if (pid == 0) {
    setpgid(0, 0);
    std::string cmd = "exec " + TinyTrain("hopper", u, 200000) +
                      " --sac checkpoint_interval=1000 -q >/dev/null 2>&1";
    execl("/bin/sh", "sh", "-c", cmd.c_str(), (char*)nullptr);
    _exit(127);
  }
  ASSERT_GT(pid, 0);
  bool saved = WaitUntil([&] { return FileExists(u + "/agent.ckpt"); });
  kill(-pid, SIGKILL);
  waitpid(pid, nullptr, 0);
  ASSERT_TRUE(saved);
  EXPECT_EQ(RunCommand(TinyTrain("hopper", u) + " -q >/dev/null 2>" + dir + "/unfinished.txt"), 2);
  std::string unfinished = TextOf(dir + "/unfinished.txt");
  EXPECT_NE(unfinished.find("unfinished training"), std::string::npos) << unfinished;
  EXPECT_NE(unfinished.find("--resume"), std::string::npos) << unfinished;

  // --force starts over
  EXPECT_EQ(RunCommand(TinyTrain("hopper", u) + " -q --force >/dev/null 2>&1"), 0);
  auto config = ReadJson(u + "/config.json");
  ASSERT_TRUE(config.ok());
  EXPECT_EQ((*config)["sac"]["total_steps"], 2000);
  EXPECT_EQ(EvalRecords(u + "/train.jsonl").back().step, 2000);
}

// `aro train MJCF --reward FILE`: a generic robot learns from a reward file
// that is checked and run in the sandboxed training worker
TEST(CliTest, TrainWithARewardFile) {
  std::string dir = testing::MakeTempDir("aro_train");
  // a generic robot: the hopper's MJCF under another name
  fs::copy_file(AssetPath("robots/hopper.xml"), dir + "/my_robot.xml");
  ASSERT_TRUE(WriteFileAtomic(dir + "/alive.cpp",
                              "#include \"aro_api.h\"\n"
                              "extern \"C\" void aro_reward(const aro::StepView& s, aro::RewardTerms& r) {\n"
                              "  r.add(\"alive\", 1.0);\n"
                              "}\n")
                  .ok());
  const std::string t = dir + "/t";
  std::string out;
  ASSERT_EQ(RunCapture(TinyTrain(dir + "/my_robot.xml", t) + " --sac eval_episodes=2 -q --reward " +
                           dir + "/alive.cpp 2>" + dir + "/stderr.txt",
                       &out),
            0)
      << TextOf(dir + "/stderr.txt");
  auto job = ReadJson(CandidatePaths(t).job());
  ASSERT_TRUE(job.ok()) << job.error();
  EXPECT_EQ(JobRecord::FromJson(*job).robot, dir + "/my_robot.xml");
  // a reward of 1 per step: every evaluation return is its length
  auto evals = EvalRecords(CandidatePaths(t).train_log());
  ASSERT_FALSE(evals.empty());
  EXPECT_EQ(evals.back().step, 2000);
  for (const auto& e : evals) EXPECT_DOUBLE_EQ(e.mean_return, e.mean_length) << e.step;
  EXPECT_TRUE(FileExists(CandidatePaths(t).episode(0)));
  EXPECT_NE(out.find("last eval return"), std::string::npos) << out;
  // the folder now holds a training
  EXPECT_EQ(RunCommand(TinyTrain(dir + "/my_robot.xml", t) + " -q --reward " + dir +
                       "/alive.cpp >/dev/null 2>&1"),
            2);

  // a reward that does not compile trains nothing
  ASSERT_TRUE(WriteFileAtomic(dir + "/broken.cpp",
                              "#include \"aro_api.h\"\n"
                              "extern \"C\" void aro_reward(const aro::StepView& s, aro::RewardTerms& r) {\n"
                              "  r.add(\"alive\", no_such_name);\n"
                              "}\n")
                  .ok());
  EXPECT_EQ(RunCommand(TinyTrain("hopper", dir + "/b") + " -q --reward " + dir +
                       "/broken.cpp >/dev/null 2>" + dir + "/broken.txt"),
            2);
  EXPECT_NE(TextOf(dir + "/broken.txt").find("FAILED at compile"), std::string::npos)
      << TextOf(dir + "/broken.txt");
  EXPECT_FALSE(fs::exists(dir + "/b/train"));
}

// `aro rollout`: the same deterministic episodes as `aro eval`, recorded
// and rendered
TEST(CliTest, RolloutRecordsAndRendersEpisodes) {
  std::string dir = testing::MakeTempDir("aro_rollout");
  const std::string t = dir + "/t";
  ASSERT_EQ(RunCommand(TinyTrain("hopper", t) + " -q >/dev/null 2>&1"), 0);
  std::string rolled, evaluated;
  // the folder's policy is its best evaluation's, as the training's summary says
  ASSERT_TRUE(fs::exists(t + "/policy_best.bin"));
  ASSERT_EQ(
      RunCapture(Exe() + " rollout " + t + "/policy_best.bin --episodes 2 --seed 3 --record " +
                     dir + "/episodes --video " + dir + "/first.mp4 2>" + dir + "/stderr.txt",
                 &rolled),
      0)
      << rolled << TextOf(dir + "/stderr.txt");
  ASSERT_EQ(RunCapture(Exe() + " eval " + t + " --episodes 2 --seed 3 2>" + dir + "/eval_err.txt",
                       &evaluated),
            0);
  EXPECT_NE(
      TextOf(dir + "/eval_err.txt").find("policy_best.bin (the best periodic evaluation's policy"),
      std::string::npos)
      << TextOf(dir + "/eval_err.txt");
  EXPECT_NE(rolled.find("episode 1 return"), std::string::npos) << rolled;
  EXPECT_DOUBLE_EQ(NumberAfter(rolled, "mean_return="), NumberAfter(evaluated, "mean_return="))
      << rolled << evaluated;
  for (int e : {0, 1}) {
    auto ep = LoadEpisode(dir + "/episodes/episode_00" + std::to_string(e) + ".json");
    ASSERT_TRUE(ep.ok()) << ep.error();
    EXPECT_GT(ep->length(), 0);
  }
  EXPECT_GT(fs::file_size(dir + "/first.mp4"), 0u);
  EXPECT_FALSE(fs::exists(dir + "/episodes/episode_002.json"));
}

// `aro eval` and `aro rollout` on a run folder take its best candidate,
// and on a candidate folder its evaluated policy
TEST(CliTest, EvalAndRolloutOfARun) {
  std::string run = testing::MakeTempDir("aro_run") + "/run";
  int rc = RunCommand(Exe() + " run --no-gui --quiet --no-render --robot hopper --task 'Stand still' --out " +
                      run + " --iterations 1 --candidates 1 --jobs 1 --eval-episodes 1 --steps 1500" +
                      kTinySac + " >" + run + ".log 2>&1");
  ASSERT_TRUE(rc == 0 || rc == 1) << TextOf(run + ".log");
  ASSERT_TRUE(RunStore(run).ReadBest().has_value()) << TextOf(run + ".log");
  std::string out;
  EXPECT_EQ(RunCapture(Exe() + " eval " + run + " --episodes 2 2>/dev/null", &out), 0) << out;
  EXPECT_NE(out.find("mean_return="), std::string::npos) << out;
  EXPECT_EQ(RunCapture(Exe() + " eval " + RunPaths(run).cand(0, 0) + " --episodes 1 2>/dev/null", &out), 0)
      << out;
  EXPECT_EQ(RunCapture(Exe() + " rollout " + run + " --episodes 1 2>/dev/null", &out), 0) << out;
  EXPECT_NE(out.find("episode 0 return"), std::string::npos) << out;
  EXPECT_EQ(RunCommand(Exe() + " eval " + RunPaths(run).iter(0) + " >/dev/null 2>&1"), 2);
  EXPECT_EQ(RunCommand(Exe() + " rollout /nonexistent/policy.bin >/dev/null 2>&1"), 2);

  // `aro export` takes the same addresses: the run's best candidate's and a
  // candidate's evaluated policy (tests/app/export_test.cc runs the file)
  const BestRecord best = *RunStore(run).ReadBest();
  for (const std::string& source : {run, RunPaths(run).cand(0, 0)}) {
    const std::string pt = run + ".export/policy.pt";
    ASSERT_EQ(RunCapture(Exe() + " export " + source + " --out " + pt + " 2>/dev/null", &out), 0) << out;
    EXPECT_NE(out.find(best.policy), std::string::npos) << out;
    EXPECT_GT(fs::file_size(pt), 0u);
    auto meta = ReadJson(run + ".export/policy.json");
    ASSERT_TRUE(meta.ok()) << meta.error();
    EXPECT_EQ((*meta)["robot"], "hopper");
    EXPECT_EQ((*meta)["source"], (fs::path(run) / best.policy).string());
    fs::remove_all(run + ".export");
  }
  EXPECT_EQ(RunCommand(Exe() + " export " + RunPaths(run).iter(0) + " --out " + run +
                       ".x.pt >/dev/null 2>&1"),
            2);
}

}  // namespace
}  // namespace aro
