// The `aro` command line over the loop: exit codes, kill -9 and Ctrl-C of
// `aro run` then `aro resume`, and `aro bench tasks` tables. Budgets are
// tiny: these tests check the plumbing, not learning quality.
#include "core/loop/loop.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <thread>

#include "core/common/fs.h"
#include "core/common/paths.h"
#include "core/llm/transcript.h"
#include "core/run/run_store.h"
#include "tests/support/test_support.h"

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
pid_t StartTinyStandRun(const std::string& dir, int steps, int checkpoint_interval) {
  std::string cmd =
      Exe() + " run --no-gui --quiet --no-render --robot hopper --task 'Stand still' --out " + dir +
      " --iterations 1 --candidates 1 --jobs 1 --eval-episodes 1 --steps " + std::to_string(steps) +
      " --sac learning_starts=1000 --sac batch_size=64 --sac hidden_size=32"
      " --sac checkpoint_interval=" +
      std::to_string(checkpoint_interval) + " > " + dir + ".log 2>&1";
  pid_t pid = fork();
  if (pid == 0) {
    setpgid(0, 0);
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
  for (const auto& e : *transcript_before) rfg_before += e.tag.module == "rfg";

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
  for (const auto& e : *transcript_after) rfg_after += e.tag.module == "rfg";
  EXPECT_EQ(rfg_after, rfg_before);  // RFG was not asked again
  EXPECT_TRUE(FileExists(p.verdict(0)));
  // training continued from the checkpoint rather than from step 0
  auto train = ReadFile(p.train_dir(0, 0) + "/train.jsonl");
  ASSERT_TRUE(train.ok());
  EXPECT_NE(train->find("\"type\":\"eval\""), std::string::npos);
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
  EXPECT_EQ((*run)["status"], "cancelled");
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

TEST(CliTest, ExitCodes) {
  EXPECT_EQ(RunCommand(Exe() + " run --robot hopper >/dev/null 2>&1"), 2);  // --task missing
  EXPECT_EQ(RunCommand(Exe() + " run --robot walker9 --task 'Move forward' --no-gui --out " +
                       testing::MakeTempDir("aro_run") + "/x >/dev/null 2>&1"),
            2);
  EXPECT_EQ(RunCommand(Exe() + " run --robot hopper --task '' --no-gui --out " + testing::MakeTempDir("aro_run") +
                       "/y >/dev/null 2>&1"),
            2);
  EXPECT_EQ(RunCommand(Exe() + " report /nonexistent/run >/dev/null 2>&1"), 2);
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
  expect("--robot Hopper 'Move forward'", 2, "unknown robot 'Hopper'");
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
  ASSERT_EQ(report->size(), 2u) << report->dump();
  const auto& hopper = (*report)[0];
  EXPECT_TRUE(hopper.contains("status")) << hopper.dump();
  EXPECT_EQ(hopper["budget"]["steps"], 1500);
  EXPECT_EQ(hopper["iterations"], 1);
  EXPECT_TRUE(hopper["first_iteration"].is_object()) << hopper.dump();
  EXPECT_EQ((*report)[1]["error"], "not run");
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
  EXPECT_EQ((*again)[0]["final"], hopper["final"]);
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
  ASSERT_EQ((*report)[0]["status"], "not_satisfied") << report->dump();
  const std::string run = (*report)[0]["run"];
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
  EXPECT_EQ((*extended)[0]["iterations"], 2) << extended->dump();
  EXPECT_EQ((*extended)[0]["budget"]["iterations"], 2) << extended->dump();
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
  stopped["status"] = "cancelled";
  ASSERT_TRUE(WriteJsonAtomic(p.run_json(), stopped).ok());
  ASSERT_TRUE(fs::remove(p.verdict(2)));
  EXPECT_EQ(RunCommand(Exe() + " bench tasks " + table + " --out " + out +
                       " --report-only >/dev/null 2>&1"),
            1);
  auto partial = ReadJson(out + "/report.json");
  ASSERT_TRUE(partial.ok());
  const auto& row = (*partial)[0];
  EXPECT_EQ(row["iterations"], 2) << row.dump();
  ASSERT_TRUE(row["first_iteration"].is_object()) << row.dump();
  EXPECT_EQ(row["first_iteration"]["satisfied"], false);
  EXPECT_EQ(row["error"].get<std::string>().rfind("unfinished (resumable); best so far ", 0), 0u)
      << row.dump();
  auto md = ReadFile(out + "/report.md");
  ASSERT_TRUE(md.ok());
  EXPECT_NE(md->find("| hopper | Move forward | no ("), std::string::npos) << *md;
}

}  // namespace
}  // namespace aro
