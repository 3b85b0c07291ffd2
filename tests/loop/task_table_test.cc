// Task tables (core/loop/task_table.h) with a stand-in for the loop: which
// rows run, which are reused or continued, what the report says.
#include "core/loop/task_table.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "core/common/fs.h"
#include "tests/support/test_support.h"

namespace aro {
namespace {

namespace fs = std::filesystem;

class TaskTableTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = testing::MakeTempDir("aro_task_table");
    options_.out = root_ + "/out";
    options_.budget.iterations = 1;
    options_.budget.candidates = 1;
    options_.budget.steps = 1000;
    llm_.provider = "rules";
  }
  void TearDown() override { fs::remove_all(root_); }

  // stands in for the loop: ends the run with `status` and counts the calls
  RunRowFunction Finish(RunStatus status) {
    return [this, status](AroLoop& loop) {
      ++calls_;
      iterations_seen_ = loop.config().iterations;
      RunStore store(loop.run_dir());
      (void)store.UpdateRun([&](RunRecord& r) {
        r.status = status;
        r.wall_s += 10;
      });
      auto s = store.Summarize();
      return s.ok() ? *s : RunSummary();
    };
  }

  std::string root_;
  TaskTableOptions options_;
  LlmSettings llm_;
  int calls_ = 0;
  int iterations_seen_ = 0;
  const std::vector<TaskRow> rows_ = {{"hopper", "Stand still"}, {"half_cheetah", "Move forward"}};
};

TEST_F(TaskTableTest, ReadsRowsSkippingHeaderAndComments) {
  const std::string path = root_ + "/t.tsv";
  ASSERT_TRUE(WriteFileAtomic(path, "robot\ttask\n# a comment\nhopper\tStand still\textra\n\n").ok());
  auto rows = ReadTaskTable(path);
  ASSERT_TRUE(rows.ok()) << rows.error();
  ASSERT_EQ(rows->size(), 1u);
  EXPECT_EQ((*rows)[0].robot, "hopper");
  EXPECT_EQ((*rows)[0].task, "Stand still");
  ASSERT_TRUE(WriteFileAtomic(path, "hopper stand still\n").ok());
  EXPECT_FALSE(ReadTaskTable(path).ok());
}

TEST_F(TaskTableTest, RunsEachRowOnceThenReusesFinishedRuns) {
  auto first = RunTaskTable(rows_, options_, llm_, Finish(RunStatus::kSatisfied));
  EXPECT_EQ(calls_, 2);
  ASSERT_EQ(first.size(), 2u);
  EXPECT_TRUE(first[0]["success"].get<bool>()) << first.dump();
  EXPECT_EQ(first[0]["run"], options_.out + "/00-hopper-stand-still");
  EXPECT_DOUBLE_EQ(first[0]["wall_s"].get<double>(), 10.0);

  auto again = RunTaskTable(rows_, options_, llm_, Finish(RunStatus::kSatisfied));
  EXPECT_EQ(calls_, 2) << "finished runs are reused";
  EXPECT_EQ(again, first);
  std::string md = TaskMarkdown(again);
  EXPECT_NE(md.find("2 of 2 tasks succeeded"), std::string::npos) << md;
  EXPECT_NE(BasicTableMarkdown(again).find("| Stand still | - | yes"), std::string::npos)
      << BasicTableMarkdown(again);
}

TEST_F(TaskTableTest, ReportOnlyAndSelectedRobotsStartNothingElse) {
  options_.report_only = true;
  auto report = RunTaskTable(rows_, options_, llm_, Finish(RunStatus::kSatisfied));
  EXPECT_EQ(calls_, 0);
  EXPECT_EQ(report[0]["error"], "not run");
  options_.report_only = false;
  options_.only_robots = {"half_cheetah"};
  report = RunTaskTable(rows_, options_, llm_, Finish(RunStatus::kSatisfied));
  EXPECT_EQ(calls_, 1);
  EXPECT_EQ(report[0]["error"], "not run");
  EXPECT_TRUE(report[1]["success"].get<bool>());
}

TEST_F(TaskTableTest, MoreIterationsContinueAnUnsatisfiedRun) {
  RunTaskTable({rows_[0]}, options_, llm_, Finish(RunStatus::kNotSatisfied));
  EXPECT_EQ(calls_, 1);
  // asked again with the same budget: reused
  RunTaskTable({rows_[0]}, options_, llm_, Finish(RunStatus::kNotSatisfied));
  EXPECT_EQ(calls_, 1);
  options_.budget.iterations = 3;
  auto report = RunTaskTable({rows_[0]}, options_, llm_, Finish(RunStatus::kSatisfied));
  EXPECT_EQ(calls_, 2);
  EXPECT_EQ(iterations_seen_, 3);
  EXPECT_EQ(report[0]["budget"]["iterations"], 3);
  EXPECT_DOUBLE_EQ(report[0]["wall_s"].get<double>(), 20.0) << "wall time of both sessions";
}

TEST_F(TaskTableTest, AStoppedRowLeavesTheRestUnstarted) {
  auto report = RunTaskTable(rows_, options_, llm_, Finish(RunStatus::kStopped));
  EXPECT_EQ(calls_, 1);
  EXPECT_EQ(report[0]["error"], "stopped (resumable)");
  EXPECT_EQ(report[1]["error"], "not run");
  // the same command resumes the stopped row and runs the next
  report = RunTaskTable(rows_, options_, llm_, Finish(RunStatus::kSatisfied));
  EXPECT_EQ(calls_, 3);
  EXPECT_TRUE(report[1]["success"].get<bool>());
}

// A failed row (an LLM outage, a full disk) is not a result to keep: the
// next run of the table resumes it, as `aro resume` would; --report-only
// and an unselected robot leave it as it is.
TEST_F(TaskTableTest, AFailedRowIsResumedTheNextTime) {
  auto report = RunTaskTable({rows_[0]}, options_, llm_, Finish(RunStatus::kFailed));
  EXPECT_EQ(calls_, 1);
  EXPECT_FALSE(report[0]["success"].get<bool>());
  options_.report_only = true;
  RunTaskTable({rows_[0]}, options_, llm_, Finish(RunStatus::kSatisfied));
  options_.report_only = false;
  options_.only_robots = {"half_cheetah"};
  RunTaskTable({rows_[0]}, options_, llm_, Finish(RunStatus::kSatisfied));
  EXPECT_EQ(calls_, 1);
  options_.only_robots.clear();
  report = RunTaskTable({rows_[0]}, options_, llm_, Finish(RunStatus::kSatisfied));
  EXPECT_EQ(calls_, 2);
  EXPECT_TRUE(report[0]["success"].get<bool>()) << report.dump();
  EXPECT_DOUBLE_EQ(report[0]["wall_s"].get<double>(), 20.0) << "wall time of both sessions";
}

// elapsed_s: from the first run's start to the last one's finish, however
// the rows overlapped; rows without times do not count
TEST(TaskTableElapsedTest, SpansTheFirstStartToTheLastFinish) {
  const nlohmann::json rows = nlohmann::json::parse(R"([
    {"started": "2026-12-15T10:00:00Z", "finished": "2026-12-15T10:30:00Z", "error": "stopped"},
    {"started": "2026-12-15T10:10:00Z", "finished": "2026-12-15T11:00:05Z", "error": "stopped"},
    {"error": "not run"}])");
  EXPECT_DOUBLE_EQ(TableElapsedSeconds(rows), 3605);
  EXPECT_DOUBLE_EQ(TableElapsedSeconds(nlohmann::json::array()), 0);
  EXPECT_NE(TaskMarkdown(rows).find("finish 3605 s (1.0 h)"), std::string::npos) << TaskMarkdown(rows);
}

}  // namespace
}  // namespace aro
