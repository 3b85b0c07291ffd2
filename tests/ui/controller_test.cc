// A pause command from the GUI reaches a real loop at its next safe point:
// a tiny run (hopper, rules provider, 2000 steps, 1 candidate, 1 iteration)
// started through the Workbench as the New run panel's Start does; Pause is
// the toolbar's action; the loop publishes kPaused, stops its workers and
// waits; Resume and Cancel then end it cleanly.
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <thread>

#include <unistd.h>

#include "core/common/fs.h"
#include "core/loop/loop.h"
#include "tests/support/test_support.h"
#include "tests/support/fixture_run.h"
#include "ui/workbench.h"

namespace aro {
namespace {

bool Saw(const EventLog& log, EventType type, uint64_t after = 0) {
  for (const Event& e : log.Since(after))
    if (e.type == type) return true;
  return false;
}

// ticks the workbench until `done` or the timeout (seconds)
template <typename F>
bool TickUntil(Workbench& bench, F done, double timeout) {
  auto start = std::chrono::steady_clock::now();
  while (std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() <
         timeout) {
    bench.Tick(
        std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count());
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

// the New run panel's Start for a tiny hopper run with the rules provider
UiAction TinyStart(const std::string& run_dir, long long steps) {
  UiAction start{ActionType::kStartRun};
  start.config.robot = "hopper";
  start.config.task = "Stand still and keep balance without falling.";
  start.config.iterations = 1;
  start.config.candidates = 1;
  start.config.jobs = 1;
  start.config.steps = steps;
  start.config.eval_episodes = 1;
  start.config.render = false;
  start.llm.provider = "rules";
  start.path = run_dir;
  return start;
}

TEST(LoopControllerTest, PauseFromTheGuiReachesTheLoopAtItsNextSafePoint) {
  std::string dir = testing::MakeTempDir("aro_ui_pause");
  WorkbenchOptions options;
  options.aro_program = testing::AroExecutable();
  options.scratch_dir = dir + "/scratch";
  Workbench bench(options);
  UiAction start = TinyStart(dir + "/run", 2000);
  bench.state().Push(start);
  bench.Tick(0);
  LoopController& controller = bench.controller();
  ASSERT_TRUE(controller.has_loop()) << bench.state().notice;
  ASSERT_NE(controller.log(), nullptr);
  const EventLog& log = *controller.log();
  ASSERT_TRUE(TickUntil(
      bench, [&] { return bench.state().loop_running || !controller.running(); }, 10));

  // the toolbar's Pause: a kPause command into the loop's queue
  uint64_t before = log.last_seq();
  bench.state().Push({ActionType::kPause});
  ASSERT_TRUE(TickUntil(
      bench, [&] { return Saw(log, EventType::kPaused, before); }, 60))
      << "no kPaused; run status " << bench.state().run.status_name();
  EXPECT_TRUE(controller.paused());
  EXPECT_TRUE(controller.running()) << "the loop waits at the safe point, it does not end";
  EXPECT_TRUE(TickUntil(
      bench, [&] { return bench.state().run.paused; }, 5));
  // paused: no stage starts while it waits
  uint64_t paused_at = log.last_seq();
  TickUntil(
      bench, [] { return false; }, 0.5);
  for (const Event& e : log.Since(paused_at)) EXPECT_NE(e.type, EventType::kStageStarted);

  bench.state().Push({ActionType::kResume});
  ASSERT_TRUE(TickUntil(
      bench, [&] { return Saw(log, EventType::kResumed, paused_at); }, 30));
  EXPECT_FALSE(controller.paused());
  bench.state().Push({ActionType::kCancel});
  ASSERT_TRUE(TickUntil(
      bench, [&] { return !controller.running(); }, 60));
  auto summary = controller.summary();
  ASSERT_TRUE(summary.has_value());
  // cancelled, or finished if the tiny run beat the cancel to the end
  EXPECT_NE(summary->status, RunStatus::kRunning);
  EXPECT_NE(summary->status, RunStatus::kFailed) << summary->message;
  EXPECT_TRUE(Saw(log, EventType::kRunFinished));
  // the finished loop still holds the run's lock: that is this window, not a
  // process to follow
  TickUntil(bench, [] { return false; }, 0.6);  // past a poll
  EXPECT_FALSE(bench.state().following());
  EXPECT_FALSE(bench.state().steerable());
  auto run = ReadJson(dir + "/run/run.json");
  ASSERT_TRUE(run.ok());
  EXPECT_NE(run->value("status", ""), "running");
  std::filesystem::remove_all(dir);
}

TEST(LoopControllerTest, ControlsWithoutALoopAreRefusedWithANotice) {
  Workbench bench;
  bench.state().Push({ActionType::kPause});
  bench.Tick(0);
  EXPECT_NE(bench.state().notice.find("no loop"), std::string::npos);
  EXPECT_FALSE(bench.controller().has_loop());
  UiAction bad{ActionType::kStartRun};
  bad.config.robot = "no-such-robot";
  bad.config.task = "x";
  std::string dir = testing::MakeTempDir("aro_ui_bad");
  bad.path = dir + "/run";
  bench.state().Push(bad);
  bench.Tick(0.1);
  EXPECT_NE(bench.state().notice.find("cannot start"), std::string::npos);
  std::filesystem::remove_all(dir);
}

// the override notice says what will happen until the verdict used it, then
// what happened (or nothing, when the PE already agreed)
TEST(LoopControllerTest, TheOverrideNoticeGoesOnceTheVerdictUsedIt) {
  std::string dir = testing::MakeTempDir("aro_ui_override");
  WorkbenchOptions options;
  options.aro_program = testing::AroExecutable();
  options.scratch_dir = dir + "/scratch";
  Workbench bench(options);
  UiAction start = TinyStart(dir + "/run", 1500);
  start.config.sac_overrides = {"learning_starts=1000", "batch_size=64", "hidden_size=32"};
  bench.state().Push(start);
  bench.Tick(0);
  LoopController& controller = bench.controller();
  ASSERT_TRUE(controller.has_loop()) << bench.state().notice;
  ASSERT_TRUE(TickUntil(
      bench, [&] { return bench.state().loop_running || !controller.running(); }, 10));
  UiAction reject{ActionType::kOverrideVerdict};
  reject.flag = false;
  bench.state().Push(reject);
  bench.Tick(1);
  EXPECT_NE(bench.state().notice.find("will be overridden"), std::string::npos) << bench.state().notice;
  ASSERT_TRUE(TickUntil(bench, [&] { return !controller.running(); }, 120));
  // the last verdict is on disk; a few polls for the model to read it
  TickUntil(bench, [&] { return bench.state().notice.find("will be") == std::string::npos; }, 5);
  EXPECT_EQ(bench.state().notice.find("will be overridden"), std::string::npos) << bench.state().notice;
  auto verdict = RunStore(dir + "/run").ReadVerdict(0);
  ASSERT_TRUE(verdict.has_value());
  EXPECT_FALSE(verdict->satisfied);
  if (verdict->overridden)
    EXPECT_NE(bench.state().notice.find("overridden (rejected)"), std::string::npos) << bench.state().notice;
  std::filesystem::remove_all(dir);
}

// the export path follows the selected candidate, lies in the run folder,
// and an existing file is overwritten only on a second Export
TEST(WorkbenchExportTest, ThePathFollowsTheSelectionAndOverwritingIsConfirmed) {
  const std::string root = testing::MakeTempDir("aro_export");
  const std::string run = root + "/run";
  ASSERT_TRUE(testing::WriteFixtureRun(run).ok());
  WorkbenchOptions options;
  options.aro_program = testing::AroExecutable();
  options.scratch_dir = root + "/scratch";
  Workbench bench(options);
  UiAction open{ActionType::kOpenRun};
  open.path = run;
  bench.state().Push(open);
  bench.state().follow_latest = false;
  bench.Tick(0);
  bench.state().follow_latest = false;
  bench.state().sel_iteration = 0;
  bench.state().sel_candidate = 0;
  bench.Tick(1);
  EXPECT_EQ(bench.state().rollout.export_path, run + "/export_iter00_cand00.mp4");
  bench.state().rollout.export_path = root + "/mine.mp4";  // typed by the user
  bench.state().sel_candidate = 1;
  bench.Tick(2);
  EXPECT_EQ(bench.state().rollout.export_path, run + "/export_iter00_cand01.mp4")
      << "a path typed for candidate 0 must not receive candidate 1's video";

  bench.state().sel_candidate = 0;
  bench.Tick(3);
  const std::string out = bench.state().rollout.export_path;
  ASSERT_TRUE(WriteFileAtomic(out, "an earlier export").ok());
  UiAction exp{ActionType::kExportVideo};
  exp.iteration = 0;
  exp.candidate = 0;
  exp.path = out;
  bench.state().Push(exp);
  bench.Tick(4);
  EXPECT_NE(bench.state().rollout.export_message.find("Export again to overwrite"), std::string::npos)
      << bench.state().rollout.export_message;
  EXPECT_EQ(ReadFile(out).value(), "an earlier export");
  bench.state().Push(exp);  // confirmed
  ASSERT_TRUE(TickUntil(
      bench, [&] { return bench.state().rollout.export_state == JobState::kDone ||
                          bench.state().rollout.export_state == JobState::kFailed; }, 120));
  EXPECT_EQ(bench.state().rollout.export_state, JobState::kDone) << bench.state().rollout.export_message;
  EXPECT_NE(ReadFile(out).value(), "an earlier export");
}

// opening a folder that is not a run keeps the open run and says why; a
// good open clears the old message
TEST(WorkbenchOpenTest, AFolderThatIsNotARunKeepsTheOpenRun) {
  const std::string root = testing::MakeTempDir("aro_open");
  ASSERT_TRUE(testing::WriteFixtureRun(root + "/run").ok());
  Workbench bench;
  UiAction open{ActionType::kOpenRun};
  open.path = root + "/run";
  bench.state().Push(open);
  bench.Tick(0);
  ASSERT_TRUE(bench.state().run.loaded) << bench.state().notice;
  UiAction open_other{ActionType::kOpenRun};
  open_other.path = root;  // a folder, but not a run
  bench.state().Push(open_other);
  bench.Tick(0);
  EXPECT_TRUE(bench.state().run.loaded);
  EXPECT_EQ(bench.state().run.dir, root + "/run");
  EXPECT_NE(bench.state().notice.find("not a run directory"), std::string::npos) << bench.state().notice;
  EXPECT_NE(bench.state().notice.find("still showing"), std::string::npos) << bench.state().notice;
  UiAction reopen{ActionType::kOpenRun};
  reopen.path = root + "/run";
  bench.state().Push(reopen);
  bench.Tick(0);
  EXPECT_TRUE(bench.state().notice.empty()) << bench.state().notice;
}

// A run another process drives (here: a loop on a thread of this process,
// holding the run's lock as `aro run` would): the workbench says who drives
// it and follows it, shows training progress from the files, and its Pause,
// Space, edits and Cancel go through the command file, each shown as sent,
// then taken or refused from the loop's acknowledgements
TEST(WorkbenchFollowTest, SteersARunDrivenElsewhereThroughTheCommandFile) {
  std::string dir = testing::MakeTempDir("aro_ui_follow");
  RunConfig config;
  config.robot = "hopper";
  config.task = "Stand still and keep balance without falling.";
  config.iterations = 1;
  config.candidates = 1;
  config.jobs = 1;
  config.steps = 200000;
  config.stop_after_successes = 0;  // still training when the test acts
  config.eval_episodes = 1;
  config.render = false;
  config.sac_overrides = {"learning_starts=1000", "batch_size=64", "hidden_size=32"};
  LlmSettings llm;
  llm.provider = "rules";
  auto loop = AroLoop::Create(dir + "/run", config, llm);
  ASSERT_TRUE(loop.ok()) << loop.error();
  RunSummary summary;
  std::thread driver([&] { summary = (*loop)->Run(); });

  WorkbenchOptions options;
  options.poll_s = 0.05;
  Workbench bench(options);
  WorkbenchState& s = bench.state();
  bench.Open(dir + "/run");
  ASSERT_TRUE(TickUntil(bench, [&] { return s.following(); }, 10));
  EXPECT_EQ(s.driver->pid, getpid());
  EXPECT_FALSE(s.loop_running);
  EXPECT_TRUE(s.steerable());
  // "Continue here" starts no second loop: it says who drives the run
  UiAction here{ActionType::kContinueRun};
  here.path = dir + "/run";
  s.Push(here);
  bench.Tick(100);
  EXPECT_NE(s.notice.find("driven by pid " + std::to_string(getpid())), std::string::npos)
      << s.notice;
  EXPECT_FALSE(bench.controller().has_loop());
  // per-candidate progress from train.jsonl, without progress events
  ASSERT_TRUE(TickUntil(bench, [&] {
    const CandidateView* c = s.run.candidate(0, 0);
    return c != nullptr && c->status == CandidateStatus::kTraining && c->progress_step > 0;
  }, 60));
  EXPECT_EQ(s.run.candidate(0, 0)->progress_total, 200000);

  s.Push({ActionType::kPause});
  bench.Tick(200);
  ASSERT_EQ(s.sent.size(), 1u);
  EXPECT_EQ(s.sent[0].Describe(), "pause: sent");
  EXPECT_TRUE(s.pause_requested);
  ASSERT_TRUE(TickUntil(bench, [&] { return s.run.paused; }, 30));
  ASSERT_TRUE(TickUntil(bench, [&] { return s.sent[0].state != SentCommand::State::kSent; }, 10));
  EXPECT_EQ(s.sent[0].Describe(), "pause: taken");
  EXPECT_TRUE((*loop)->paused());
  // an empty task is refused, and the window says why
  UiAction blank{ActionType::kEditTask};
  blank.text = " ";
  s.Push(blank);
  bench.Tick(300);
  ASSERT_TRUE(TickUntil(bench, [&] { return s.sent.back().state != SentCommand::State::kSent; }, 10));
  EXPECT_EQ(s.sent.back().Describe(), "task: refused (the task is empty)");
  // Space while paused: resume, through the same file
  PressSpace(s);
  bench.Tick(400);
  ASSERT_TRUE(TickUntil(bench, [&] { return !s.run.paused; }, 30));
  EXPECT_EQ(s.sent.back().type, CommandType::kResume);
  ASSERT_TRUE(TickUntil(bench, [&] { return s.sent.back().state == SentCommand::State::kTaken; }, 10));
  s.Push({ActionType::kCancel});
  bench.Tick(500);
  driver.join();
  EXPECT_EQ(summary.status, RunStatus::kCancelled);
  loop->reset();  // the driving "process" lets go of the run
  ASSERT_TRUE(TickUntil(bench, [&] { return !s.following(); }, 10));
  EXPECT_EQ(s.sent.back().Describe(), "cancel: taken");
  EXPECT_FALSE(s.steerable());
  // nothing to steer now: Space says so instead of doing nothing
  PressSpace(s);
  EXPECT_TRUE(s.actions.empty());
  EXPECT_NE(s.notice.find("read-only here"), std::string::npos) << s.notice;
  s.Push({ActionType::kPause});
  bench.Tick(1e6);
  EXPECT_NE(s.notice.find("no loop"), std::string::npos) << s.notice;
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace aro
