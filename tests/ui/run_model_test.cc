// RunModel over the fixture run: what it reads, incremental reads, live
// events; the line diff; check notes.
#include "ui/run_model.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "core/codegen/smoke.h"
#include "core/common/fs.h"
#include "core/run/run_store.h"
#include "tests/support/test_support.h"
#include "tests/support/fixture_run.h"
#include "core/report/text_diff.h"

namespace aro {
namespace {

class RunModelTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::MakeTempDir("aro_ui_model") + "/run";
    Status s = testing::WriteFixtureRun(dir_);
    ASSERT_TRUE(s.ok()) << s.error();
  }
  void TearDown() override {
    std::filesystem::remove_all(std::filesystem::path(dir_).parent_path());
  }
  std::string dir_;
};

TEST_F(RunModelTest, ReadsEveryPartOfTheRun) {
  RunModel model;
  RunView view;
  model.Open(dir_, &view);
  ASSERT_TRUE(view.loaded) << view.error;
  EXPECT_EQ(view.config.robot, "hopper");
  EXPECT_EQ(view.prompt_tokens, 4810);
  ASSERT_EQ(view.iterations.size(), 2u);
  ASSERT_EQ(view.iterations[0].candidates.size(), 2u);

  const CandidateView* c = view.candidate(0, 0);
  ASSERT_NE(c, nullptr);
  EXPECT_EQ(c->status, CandidateStatus::kEvaluated);
  EXPECT_DOUBLE_EQ(c->score, 0.42);
  EXPECT_EQ(c->reward_code, testing::kFixtureRewardA);
  EXPECT_EQ(c->curves.episode_return.x.size(), 20u);
  EXPECT_EQ(c->curves.eval_return.x.size(), 2u);
  EXPECT_EQ(c->curves.terms.at("forward").x.size(), 20u);
  EXPECT_EQ(c->curves.scalars.at("critic_loss").x.size(), 5u);
  EXPECT_EQ(c->curves.scalars.at("ent_coef").x.size(), 5u);
  EXPECT_EQ(c->curves.last_step, 4000);
  // x axis in env steps, increasing
  EXPECT_DOUBLE_EQ(c->curves.episode_return.x.front(), 200);
  EXPECT_EQ(c->episodes.size(), 1u);
  EXPECT_FALSE(c->keyframes.empty());
  ASSERT_TRUE(c->metrics.has_value());
  EXPECT_DOUBLE_EQ(c->metrics->metrics.at("task_score").mean, 0.42);

  // the failed candidate: the attempt's code and its diagnostic line
  const CandidateView* broken = view.candidate(0, 1);
  ASSERT_NE(broken, nullptr);
  EXPECT_EQ(broken->status, CandidateStatus::kFailed);
  EXPECT_NE(broken->reward_origin.find("attempt_00"), std::string::npos);
  ASSERT_EQ(broken->notes.size(), 1u);
  EXPECT_EQ(broken->notes[0].line, testing::kFixtureErrorLine);
  EXPECT_EQ(broken->notes[0].severity, "error");

  ASSERT_TRUE(view.iterations[0].verdict.has_value());
  EXPECT_EQ(view.iterations[0].verdict->suggestions.size(), 2u);
  EXPECT_FALSE(view.iterations[1].verdict.has_value());
  EXPECT_FALSE(view.iterations[0].eval_code.empty());
  EXPECT_EQ(view.transcript.size(), 6u);
  // events.jsonl (no live loop): the stage and status a batch process wrote
  EXPECT_EQ(view.stage, "train");
  EXPECT_EQ(view.iterations[1].stage, "train");
  EXPECT_EQ(view.candidate(1, 0)->status, CandidateStatus::kTraining);
}

// how a candidate's training started and ended reaches the Training panel:
// job.json's warm start and budget, status.json's early stop
TEST_F(RunModelTest, WarmStartsBudgetsAndEarlyStopsAreRead) {
  RunStore store(dir_);
  JobRecord job;
  job.steps = 1234;
  WarmStartRecord w;
  w.source = "iter_00/cand_00";
  w.outcome.transitions = 4000;
  w.outcome.relabel_s = 0.25;
  w.outcome.critic_updates = 2000;
  w.outcome.learning_rate = 1e-4;
  job.warm_start = w;
  ASSERT_TRUE(store.WriteJob(1, 0, job).ok());
  CandidateState state = store.ReadCandidate(0, 0);
  state.stopped_early = EarlyStop{"cut: a test", 800};
  ASSERT_TRUE(WriteJsonAtomic(store.paths().status(0, 0), state.ToJson()).ok());
  RunModel model;
  RunView view;
  model.Open(dir_, &view);
  ASSERT_TRUE(view.loaded) << view.error;
  const CandidateView* warm = view.candidate(1, 0);
  ASSERT_NE(warm, nullptr);
  EXPECT_EQ(warm->budget, 1234);
  EXPECT_EQ(warm->training_start,
            "warm-started from iter_00/cand_00: 4000 transitions relabeled in 0.2 s, 2000 critic-only "
            "updates, Adam step 0.0001");
  EXPECT_EQ(view.candidate(0, 0)->training_end, "stopped early at step 800: cut: a test");
  EXPECT_TRUE(view.candidate(0, 1)->training_start.empty());
}

// the fixture's code is real code against assets/api/aro_api.h: its rewards
// and evaluation pass the loop's own check, and the broken one fails where
// the fixture says
TEST_F(RunModelTest, FixtureCodeCompilesAgainstTheApi) {
  const std::string dir = std::filesystem::path(dir_).parent_path().string() + "/check";
  for (const char* code : {testing::kFixtureRewardA, testing::kFixtureRewardB}) {
    CheckResult r = CheckCandidate(code, CodeKind::kReward, "hopper", dir);
    EXPECT_TRUE(r.ok) << r.Summary();
  }
  CheckResult eval = CheckCandidate(testing::kFixtureEvalCode, CodeKind::kEval, "hopper", dir);
  EXPECT_TRUE(eval.ok) << eval.Summary();
  CheckResult broken = CheckCandidate(testing::kFixtureBrokenReward, CodeKind::kReward, "hopper", dir);
  ASSERT_FALSE(broken.ok);
  EXPECT_EQ(broken.stage, "compile");
  ASSERT_FALSE(broken.compile.diagnostics.empty());
  EXPECT_EQ(broken.compile.diagnostics[0].line, testing::kFixtureErrorLine);
}

TEST_F(RunModelTest, FollowsAppendedTrainingRecordsFromTheirOffset) {
  RunModel model(/*poll_s=*/1000);
  RunView view;
  model.Open(dir_, &view);
  int before = view.candidate(1, 0)->curves.records;
  std::string path = RunPaths(dir_).train_dir(1, 0) + "/train.jsonl";
  std::string line =
      R"({"type":"episode","step":5000,"episode":9,"return":77.0,"length":50,"terminated":true,"terms":{"forward":3.0},"wall_s":1.0})";
  // half a line: nothing new yet
  {
    FILE* f = std::fopen(path.c_str(), "a");
    std::fputs(line.substr(0, 30).c_str(), f);
    std::fclose(f);
  }
  model.Update(&view, 1.0);  // poll interval not reached: no reread
  model.Update(&view, 2.0, /*force=*/true);
  EXPECT_EQ(view.candidate(1, 0)->curves.records, before);
  {
    FILE* f = std::fopen(path.c_str(), "a");
    std::fputs((line.substr(30) + "\n").c_str(), f);
    std::fclose(f);
  }
  model.Update(&view, 3.0, true);
  const CandidateView* c = view.candidate(1, 0);
  EXPECT_EQ(c->curves.records, before + 1);
  EXPECT_DOUBLE_EQ(c->curves.episode_return.y.back(), 77.0);
  EXPECT_EQ(c->curves.bad_lines, 0);
}

TEST_F(RunModelTest, LiveEventsStreamRepliesAndTrackPause) {
  RunModel model;
  RunView view;
  model.Open(dir_, &view);
  EventLog log;
  model.SetLiveLog(&log);
  uint64_t seq = 0;
  auto add = [&](EventType type, const std::string& stage, const std::string& text,
                 nlohmann::json data = nullptr) {
    Event e;
    e.seq = ++seq;
    e.type = type;
    e.iteration = 1;
    e.candidate = 0;
    e.stage = stage;
    e.text = text;
    e.data = std::move(data);
    log.Append(e);
  };
  add(EventType::kLlmDelta, "rfg", "```cpp\nextern");
  add(EventType::kLlmDelta, "rfg", " \"C\"");
  model.Update(&view, 0.0);
  ASSERT_EQ(view.streams.size(), 1u);
  EXPECT_EQ(view.streams[0].text, "```cpp\nextern \"C\"");
  EXPECT_EQ(view.streams[0].module, "rfg");
  add(EventType::kLlmExchange, "rfg", "", {{"module", "rfg"}, {"attempt", 0}, {"ok", true}});
  add(EventType::kPaused, "", "");
  model.Update(&view, 0.1);
  EXPECT_TRUE(view.streams.empty());
  EXPECT_TRUE(view.paused);
  add(EventType::kTrainingProgress, "train", "",
      {{"step", 1500}, {"total", 4000}, {"steps_per_s", 120.0}});
  add(EventType::kResumed, "", "");
  model.Update(&view, 0.2);
  EXPECT_FALSE(view.paused);
  EXPECT_EQ(view.candidate(1, 0)->progress_step, 1500);
  EXPECT_EQ(view.candidate(1, 0)->progress_total, 4000);
}

TEST(RunModel, MissingFolderIsReportedNotFatal) {
  RunModel model;
  RunView view;
  model.Open("/nonexistent/aro/run", &view);
  EXPECT_FALSE(view.loaded);
  EXPECT_NE(view.error.find("no such folder"), std::string::npos);
}

// An attempt's check.json and `aro codegen check`'s result give the lines
// from their diagnostics; a check without any shows its message alone
// (no line is guessed from the text).
TEST(CheckNotes, ComeFromTheCheckDiagnostics) {
  CheckRecord compile;
  compile.stage = CheckStage::kCompile;
  compile.message = "reward.cpp:7:3: error: 'x' was not declared";
  compile.diagnostics = {{"reward.cpp", 7, 3, "error", "'x' was not declared"},
                         {"reward.cpp", 2, 1, "warning", "unused variable 'y'"}};
  auto notes = NotesFromCheck(compile.ToJson());
  ASSERT_EQ(notes.size(), 2u);
  EXPECT_EQ(notes[0].line, 2);  // in line order
  EXPECT_EQ(notes[0].severity, "warning");
  EXPECT_EQ(notes[1].line, 7);
  EXPECT_EQ(notes[1].severity, "error");
  EXPECT_EQ(notes[1].message, "'x' was not declared");
  CheckResult screened;
  screened.stage = "screen";
  screened.screen.issues = {{2, "#include <fstream>", "no file access"}};
  notes = NotesFromCheck(screened.ToJson());
  ASSERT_EQ(notes.size(), 1u);
  EXPECT_EQ(notes[0].line, 2);
  EXPECT_EQ(notes[0].severity, "screen");
  EXPECT_EQ(notes[0].message, "#include <fstream>: no file access");
  EXPECT_TRUE(NotesFromCheck(CheckRecord{true}.ToJson()).empty());
  // an older run's check.json: the message stays the message
  EXPECT_TRUE(NotesFromCheck({{"ok", false}, {"stage", "compile"}, {"message", compile.message}}).empty());
}

TEST(TextDiff, MarksChangedLinesWithBothLineNumbers) {
  auto diff = LineDiff(testing::kFixtureRewardA, testing::kFixtureRewardB);
  int added = 0, removed = 0, same = 0;
  for (const auto& d : diff) {
    if (d.kind == DiffLine::kAdded) ++added;
    if (d.kind == DiffLine::kRemoved) ++removed;
    if (d.kind == DiffLine::kSame) ++same;
  }
  EXPECT_EQ(removed, 2);  // forward and healthy lines
  EXPECT_EQ(added, 3);    // their new versions and the upright term
  EXPECT_EQ(same, static_cast<int>(SplitLines(testing::kFixtureRewardA).size()) - 2);
  for (const auto& d : diff) {
    if (d.kind == DiffLine::kAdded) EXPECT_GT(d.new_line, 0);
    if (d.kind == DiffLine::kRemoved) EXPECT_GT(d.old_line, 0);
  }
  EXPECT_TRUE(LineDiff("", "").empty());
}

}  // namespace
}  // namespace aro
