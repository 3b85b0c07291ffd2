// A pause command from the GUI reaches a real loop at its next safe point:
// a tiny run (hopper, rules provider, 2000 steps, 1 candidate, 1 iteration)
// started through the Workbench as the New run panel's Start does; Pause is
// the toolbar's action; the loop publishes kPaused, stops its workers and
// waits; Resume and Cancel then end it cleanly.
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <thread>

#include "core/common/fs.h"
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
      << "no kPaused; run status " << bench.state().run.status;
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

}  // namespace
}  // namespace aro
