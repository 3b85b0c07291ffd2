// The GUI's background jobs through the Workbench, as the buttons use them:
// Check (screen, compile, smoke test) shows compile errors with their
// lines; Export video writes an MP4 with `aro render` in a child process.
// The GUI thread only ticks meanwhile.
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

template <typename F>
bool TickUntil(Workbench& bench, F done, double timeout) {
  auto start = std::chrono::steady_clock::now();
  double t = 0;
  while (std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() <
         timeout) {
    auto tick = std::chrono::steady_clock::now();
    bench.Tick(t += 0.02);
    // a frame never waits on a job
    EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - tick).count(), 0.5);
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

class JobsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::MakeTempDir("aro_ui_jobs");
    Status s = testing::WriteFixtureRun(dir_ + "/run");
    ASSERT_TRUE(s.ok()) << s.error();
    options_.aro_program = testing::AroExecutable();
    options_.scratch_dir = dir_ + "/scratch";
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string dir_;
  WorkbenchOptions options_;
};

TEST_F(JobsTest, CheckShowsCompileErrorsOnTheirLines) {
  Workbench bench(options_);
  bench.Open(dir_ + "/run");
  WorkbenchState& s = bench.state();
  std::string code = testing::kFixtureRewardA;
  // line 5 loses its semicolon
  code.replace(code.find("1.0);"), 5, "1.0)");
  UiAction check{ActionType::kCheckReward};
  check.text = code;
  s.Push(check);
  ASSERT_TRUE(TickUntil(
      bench, [&] { return s.code.check_state == JobState::kRunning; }, 5));
  ASSERT_TRUE(TickUntil(
      bench, [&] { return s.code.check_state != JobState::kRunning; }, 120));
  EXPECT_EQ(s.code.check_state, JobState::kFailed) << s.code.check_summary;
  EXPECT_NE(s.code.check_summary.find("compile"), std::string::npos) << s.code.check_summary;
  bool on_line = false;
  for (const CodeNote& n : s.code.check_notes) on_line = on_line || (n.line == 5 || n.line == 6);
  EXPECT_TRUE(on_line) << s.code.check_summary;
}

TEST_F(JobsTest, ExportWritesTheCandidatesVideo) {
  Workbench bench(options_);
  bench.Open(dir_ + "/run");
  WorkbenchState& s = bench.state();
  UiAction exp{ActionType::kExportVideo};
  exp.iteration = 0;
  exp.candidate = 0;
  exp.path = dir_ + "/out/video.mp4";
  s.Push(exp);
  ASSERT_TRUE(TickUntil(
      bench, [&] { return s.rollout.export_state == JobState::kRunning; }, 5));
  ASSERT_TRUE(TickUntil(
      bench, [&] { return s.rollout.export_state != JobState::kRunning; }, 180));
  EXPECT_EQ(s.rollout.export_state, JobState::kDone) << s.rollout.export_message;
  ASSERT_TRUE(FileExists(exp.path));
  EXPECT_GT(std::filesystem::file_size(exp.path), 1000u);
  // a candidate without episodes is refused with a notice
  UiAction none{ActionType::kExportVideo};
  none.iteration = 1;
  none.candidate = 1;
  none.path = dir_ + "/out/none.mp4";
  s.Push(none);
  bench.Tick(100);
  EXPECT_NE(s.notice.find("no recorded episode"), std::string::npos);
}

}  // namespace
}  // namespace aro
