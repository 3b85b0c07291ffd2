// The ARO loop end to end: real compile, sandboxed training workers,
// evaluation and PE, with the offline rules provider and with an
// OpenAI-compatible server on loopback. Budgets are tiny: these tests check
// the plumbing, not learning quality (that is `aro bench basic`).
#include "core/loop/loop.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <thread>

#include "core/codegen/compiler.h"
#include "core/common/fs.h"
#include "core/common/paths.h"
#include "core/llm/prompts.h"
#include "core/llm/rules_provider.h"
#include "core/llm/transcript.h"
#include "core/loop/loop_context.h"
#include "core/loop/progress.h"
#include "core/loop/stages.h"
#include "core/loop/worker_pool.h"
#include "core/loop/workers.h"
#include "core/rl/replay_buffer.h"
#include "core/rl/sac_config.h"
#include "core/rl/trainer.h"
#include "core/run/run_store.h"
#include "core/sim/env.h"
#include "core/sim/episode.h"
#include "core/sim/rollout.h"
#include "tests/llm/fake_server.h"
#include "tests/support/test_support.h"
#include "tests/support/tiny_run.h"

namespace aro {
namespace {

namespace fs = std::filesystem;

RunConfig TinyConfig(const std::string& robot, const std::string& task) {
  return testing::TinyRunConfig(robot, task);
}

LlmSettings Rules() { return testing::RulesLlm(); }

// a PE-satisfied iteration ranks above every unsatisfied one, so the run's
// status and its best pointer agree; among equals the higher task_score,
// then the earlier iteration
TEST(BestIterationTest, SatisfiedFirstThenTheHigherScoreThenTheEarlier) {
  auto make = [](int it, double score, bool satisfied) {
    IterationSummary s;
    s.iteration = it;
    s.best_candidate = score >= 0 ? 0 : -1;
    s.best_score = score;
    s.satisfied = satisfied;
    return s;
  };
  EXPECT_EQ(PickBestIteration({}), -1);
  EXPECT_EQ(PickBestIteration({make(0, -1, false)}), -1);
  // a worse later iteration never replaces the best
  EXPECT_EQ(PickBestIteration({make(0, 0.8, false), make(1, 0.5, false)}), 0);
  EXPECT_EQ(PickBestIteration({make(0, 0.5, false), make(1, 0.8, false)}), 1);
  EXPECT_EQ(PickBestIteration({make(0, 0.7, false), make(1, 0.7, true)}), 1);
  EXPECT_EQ(PickBestIteration({make(0, 0.7, true), make(1, 0.7, true)}), 0);
  EXPECT_EQ(PickBestIteration({make(0, -1, false), make(1, 0.1, false), make(2, -1, false)}), 1);
  // satisfied first: the run's status and its best pointer must agree
  EXPECT_EQ(PickBestIteration({make(0, 0.9, false), make(1, 0.6, true)}), 1);
  EXPECT_EQ(PickBestIteration({make(0, 0.6, true), make(1, 0.9, false)}), 0);
  EXPECT_EQ(PickBestIteration({make(0, 0.6, true), make(1, 0.8, true)}), 1);
}

// the reward reflection the next RFG prompt gets: four significant digits,
// at most ten checkpoints of a long training (first and last kept)
TEST(ReflectionTest, RoundsValuesAndCapsLongSeries) {
  RewardTermHistory terms;
  for (int k = 1; k <= 25; ++k) {
    terms.checkpoints.push_back(1000LL * k);
    terms.terms["forward"].push_back(558.7016670388211 + k);
  }
  MetricsRecord metrics;
  metrics.metrics["task_score"] = {0.123456789, 0, 0, 0, 1};
  const std::string text = FormatReflection(terms, metrics);
  EXPECT_NE(text.find("[559.7, "), std::string::npos) << text;
  EXPECT_NE(text.find(", 583.7]"), std::string::npos) << text;  // the last checkpoint
  EXPECT_NE(text.find("10 of 25 checkpoints"), std::string::npos) << text;
  EXPECT_EQ(text.find("558.70166"), std::string::npos) << text;
  EXPECT_NE(text.find("task_score: 0.1235"), std::string::npos) << text;
  EXPECT_NE(text.find("(env steps [1000, "), std::string::npos) << text;
  // steps are whole numbers, not "1e+04" or "2.5e+04"
  EXPECT_NE(text.find(", 25000]"), std::string::npos) << text;
  EXPECT_EQ(text.find("e+0"), std::string::npos) << text;
}

TEST(AggregateTest, MeanStdMinMax) {
  auto agg = AggregateMetrics({{{"a", 1.0}}, {{"a", 3.0}}});
  EXPECT_DOUBLE_EQ(agg["a"].mean, 2.0);
  EXPECT_DOUBLE_EQ(agg["a"].std, 1.0);
  EXPECT_DOUBLE_EQ(agg["a"].min, 1.0);
  EXPECT_DOUBLE_EQ(agg["a"].max, 3.0);
  EXPECT_EQ(agg["a"].n, 2);
}

TEST(CheckpointSpaceTest, GrowthOfEachCheckpointPlusTheCopiesBeingWritten) {
  const int64_t gb = 1000000000;
  // two fresh candidates of 3 GB and a resumed one at 1 of its 2 GB
  std::vector<CheckpointPlan> plans = {{3 * gb, 0}, {3 * gb, 0}, {2 * gb, 1 * gb}};
  // growth 3 + 3 + 1; two jobs rewrite the two largest at once
  EXPECT_EQ(CheckpointDiskNeed(plans, 2), 7 * gb + 6 * gb);
  EXPECT_EQ(CheckpointDiskNeed(plans, 1), 7 * gb + 3 * gb);
  EXPECT_EQ(CheckpointDiskNeed(plans, 8), 7 * gb + 8 * gb);
  EXPECT_EQ(CheckpointDiskNeed({}, 2), 0);
  EXPECT_TRUE(CheckCheckpointSpace(13 * gb, 13 * gb, "/runs/r").ok());
  Status refused = CheckCheckpointSpace(13 * gb, 5 * gb, "/runs/r");
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.error().find("13.0 GB more"), std::string::npos) << refused.error();
  EXPECT_NE(refused.error().find("5.0 GB are free"), std::string::npos) << refused.error();
  EXPECT_NE(refused.error().find("aro resume /runs/r"), std::string::npos) << refused.error();
}

// Bytes per transition of a saved replay buffer of `env`'s size, full of
// n transitions
double SavedBytesPerTransition(const Env& env, int64_t n) {
  const int obs = env.obs_dim(), act = env.act_dim(), state = env.replay_state_size();
  ReplayBuffer buffer(n, obs, act, state);
  std::vector<double> o(obs, 0.5), physics(state, 0.25);
  std::vector<float> a(act, 0.1f);
  for (int64_t i = 0; i < n; ++i) buffer.Add(o.data(), o.data(), a.data(), 1.0, false, physics.data());
  std::ostringstream saved;
  buffer.Save(saved);
  return static_cast<double>(saved.str().size()) / n;
}

// TransitionBytes is what a saved checkpoint's buffer takes per transition
TEST(CheckpointSpaceTest, TransitionBytesMatchASavedBuffer) {
  for (const char* robot : {"hopper", "humanoid"}) {
    auto env = Env::Create(robot);
    ASSERT_TRUE(env) << env.error();
    const int64_t bytes = TransitionBytes((*env)->obs_dim(), (*env)->act_dim(), (*env)->replay_state_size());
    EXPECT_NEAR(SavedBytesPerTransition(**env, 1000) / bytes, 1.0, 0.02) << robot;
  }
}

// A training whose checkpoints cannot fit on the disk is refused before it
// starts, with the figures, and the run stays resumable.
TEST(LoopTest, TrainingThatCannotCheckpointIsRefusedBeforeItStarts) {
  const std::string dir = testing::MakeTempDir("aro_run") + "/run";
  RunConfig config = TinyConfig("humanoid", "Stand still");
  // buffers of 1e8 Humanoid transitions, about 437 GB each: four candidates
  // and their copies being written need 3.5 TB
  config.steps = 100000000;
  config.sac_overrides.push_back("buffer_size=100000000");
  config.candidates = 4;
  config.jobs = 4;
  fs::create_directories(dir);
  if (fs::space(dir).available > 3400000000000LL) GTEST_SKIP() << "this disk has more than 3.4 TB free";
  auto loop = AroLoop::Create(dir, config, Rules());
  ASSERT_TRUE(loop.ok()) << loop.error();
  RunSummary s = (*loop)->Run();
  EXPECT_EQ(s.status, RunStatus::kFailed);
  EXPECT_NE(s.message.find("not enough disk space for the training checkpoints"), std::string::npos)
      << s.message;
  EXPECT_NE(s.message.find("aro resume"), std::string::npos) << s.message;
  RunStore store(dir);
  EXPECT_EQ(store.ReadRun()->status, RunStatus::kFailed);
  // the reward was written and kept; no training started
  EXPECT_TRUE(store.ReadAccepted(CodeKind::kReward, 0, 0).has_value());
  EXPECT_FALSE(fs::exists(store.paths().train_dir(0, 0) + "/" + kAgentFile));
  EXPECT_EQ(store.ReadCandidate(0, 0).status, CandidateStatus::kPending)
      << CandidateStatusName(store.ReadCandidate(0, 0).status);
  loop->reset();
  EXPECT_TRUE(AroLoop::Open(dir).ok());
}

TEST(LoopTest, BadInputGivesClearErrors) {
  std::string dir = testing::MakeTempDir("aro_run");
  auto empty = AroLoop::Create(dir + "/a", TinyConfig("hopper", "   "), Rules());
  ASSERT_FALSE(empty.ok());
  EXPECT_NE(empty.error().find("task is empty"), std::string::npos);
  auto robot = AroLoop::Create(dir + "/b", TinyConfig("walker9", "Move forward"), Rules());
  ASSERT_FALSE(robot.ok());
  EXPECT_NE(robot.error().find("unknown robot"), std::string::npos);
  EXPECT_FALSE(FileExists(dir + "/b/run.json"));
  // a SAC setting the worker would reject is caught before the run exists
  RunConfig bad_sac = TinyConfig("hopper", "Stand still");
  bad_sac.sac_overrides = {"nonsense=1"};
  auto sac = AroLoop::Create(dir + "/c", bad_sac, Rules());
  ASSERT_FALSE(sac.ok());
  EXPECT_EQ(sac.code(), ErrorCode::kInvalidInput);
  EXPECT_NE(sac.error().find("nonsense"), std::string::npos) << sac.error();
  EXPECT_FALSE(fs::exists(dir + "/c"));
  // a task the provider refuses is refused here, with its whole message
  auto refused = AroLoop::Create(dir + "/d", TinyConfig("hopper", "don't move forward"), Rules());
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.code(), ErrorCode::kInvalidInput);
  EXPECT_EQ(refused.error().find("rfg:"), std::string::npos) << refused.error();
  EXPECT_NE(refused.error().find("negation"), std::string::npos) << refused.error();
  EXPECT_FALSE(fs::exists(dir + "/d"));
}

// run.json keeps every LLM setting, and a resume without LLM flags uses them
// (an earlier writer dropped max_retries, streaming and prices)
TEST(LoopTest, ResumeKeepsEveryLlmSetting) {
  std::string dir = testing::MakeTempDir("aro_run") + "/run";
  // every setting away from its default, on the offline provider with its
  // own prompts, which the loop must be able to run
  LlmSettings llm = testing::LlmSettingsAwayFromDefaults();
  llm.provider = "rules";
  llm.prompt_dir = "";
  ASSERT_TRUE(AroLoop::Create(dir, TinyConfig("hopper", "Stand still"), llm).ok());
  auto reopened = AroLoop::Open(dir);
  ASSERT_TRUE(reopened.ok()) << reopened.error();
  EXPECT_EQ(LlmSettingsToJson((*reopened)->llm()), LlmSettingsToJson(llm));
  EXPECT_EQ((*reopened)->llm().max_retries, 9);
  EXPECT_FALSE((*reopened)->llm().stream);
  EXPECT_EQ((*reopened)->llm().price_output_per_mtok, 6.25);
}

// a second loop on a run that one drives is refused and told who drives it
TEST(LoopTest, ASecondLoopOnTheSameRunIsRefused) {
  std::string dir = testing::MakeTempDir("aro_run") + "/run";
  auto first = AroLoop::Create(dir, TinyConfig("hopper", "Stand still"), Rules());
  ASSERT_TRUE(first.ok()) << first.error();
  auto second = AroLoop::Open(dir);
  ASSERT_FALSE(second.ok());
  EXPECT_EQ(second.code(), ErrorCode::kBusy);
  EXPECT_NE(second.error().find("pid " + std::to_string(getpid())), std::string::npos)
      << second.error();
  first->reset();
  EXPECT_TRUE(AroLoop::Open(dir).ok());
}

// a hopper run whose candidates are still training when a test acts;
// `training` turns true once they have taken a few hundred steps
Result<std::unique_ptr<AroLoop>> StillTrainingLoop(const std::string& dir, std::atomic<bool>* training) {
  RunConfig config = TinyConfig("hopper", "Stand still");
  config.steps = 200000;
  config.stop_after_successes = 0;
  auto loop = AroLoop::Create(dir, config, Rules());
  if (loop.ok())
    (*loop)->events().Subscribe([training](const Event& e) {
      if (e.type == EventType::kTrainingProgress && e.data.value("step", 0) > 200) *training = true;
    });
  return loop;
}

// Stop while paused: the stopped (SIGSTOP) worker is continued so it can
// checkpoint and exit at once, instead of the loop waiting out its grace
// period; the candidate is recorded interrupted
TEST(LoopTest, StopWhilePausedEndsPromptly) {
  std::string dir = testing::MakeTempDir("aro_run") + "/run";
  std::atomic<bool> training{false}, paused{false};
  auto loop = StillTrainingLoop(dir, &training);
  ASSERT_TRUE(loop.ok()) << loop.error();
  (*loop)->events().Subscribe([&](const Event& e) {
    if (e.type == EventType::kPaused) paused = true;
  });
  RunSummary summary;
  std::thread runner([&] { summary = (*loop)->Run(); });
  auto wait = [](const std::atomic<bool>& flag) {
    for (int i = 0; i < 1200 && !flag; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    return flag.load();
  };
  ASSERT_TRUE(wait(training));
  (*loop)->commands().Push({CommandType::kPause});
  ASSERT_TRUE(wait(paused));
  // the pool stops its worker (SIGSTOP) as it pauses: wait until it is
  ASSERT_TRUE(testing::WaitFor([] {
    const std::vector<pid_t> workers = testing::ChildProcesses(getpid());
    return !workers.empty() &&
           std::all_of(workers.begin(), workers.end(),
                       [](pid_t w) { return testing::ProcessState(w) == 'T'; });
  })) << "the paused loop's worker is not stopped";
  const auto asked = std::chrono::steady_clock::now();
  (*loop)->RequestStop();
  runner.join();
  const double took_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - asked).count();
  EXPECT_LT(took_s, 30.0) << "the loop waited for a stopped worker";
  EXPECT_EQ(summary.status, RunStatus::kStopped);
  EXPECT_EQ(RunStore(dir).ReadCandidate(0, 0).status, CandidateStatus::kInterrupted);
  EXPECT_TRUE(FileExists(RunStore(dir).paths().train_dir(0, 0) + "/agent.ckpt"))
      << "the worker checkpointed before it exited";
}

// run.json's wall_s keeps up while candidates train, not only after each
// iteration: a process killed in an hour-long humanoid iteration would
// otherwise leave none of that hour in the run's (and a bench row's) time
TEST(LoopTest, WallTimeIsRecordedWhileCandidatesTrain) {
  std::string dir = testing::MakeTempDir("aro_run") + "/run";
  std::atomic<bool> training{false};
  auto loop = StillTrainingLoop(dir, &training);
  ASSERT_TRUE(loop.ok()) << loop.error();
  (*loop)->SetWallTimeInterval(0.2);
  const auto started = std::chrono::steady_clock::now();
  std::thread runner([&] { (*loop)->Run(); });
  ASSERT_TRUE(testing::WaitFor([&] { return training.load(); }));
  // while the one iteration still trains, run.json's wall time grows past
  // two seconds: it was brought up to date during training, not after it
  Result<RunRecord> run = MakeError("not read");
  const bool kept_up = testing::WaitFor([&] {
    run = RunStore(dir).ReadRun();
    return run.ok() && run->wall_s >= 2.0;
  });
  const double ran_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  const bool judged = FileExists(RunStore(dir).paths().verdict(0));
  (*loop)->RequestStop();
  runner.join();
  ASSERT_TRUE(run.ok()) << run.error();
  EXPECT_TRUE(kept_up) << "run.json has " << run->wall_s << " s after " << ran_s << " s";
  EXPECT_FALSE(judged) << "the iteration ended: the wall time may have come after it";
  EXPECT_EQ(run->status, RunStatus::kRunning);
  EXPECT_LE(run->wall_s, ran_s);
}

// Commands through RUN/commands.jsonl, as `aro control` sends them: taken
// at safe points and acknowledged once each; a refused one says why; a
// cancel leaves the run resumable; the resumed loop applies nothing twice,
// refuses a pause sent while no loop ran, and takes an edit sent then
TEST(LoopTest, CommandsFromTheFileAreTakenOnceAndAcknowledged) {
  std::string dir = testing::MakeTempDir("aro_run") + "/run";
  RunConfig config = TinyConfig("hopper", "Stand still");
  config.steps = 200000;
  config.stop_after_successes = 0;  // still training when the test acts
  auto loop = AroLoop::Create(dir, config, Rules());
  ASSERT_TRUE(loop.ok()) << loop.error();
  const RunStore store(dir);
  std::atomic<bool> training{false};
  (*loop)->events().Subscribe([&](const Event& e) {
    if (e.type == EventType::kTrainingProgress && e.data.value("step", 0) > 200) training = true;
  });
  RunSummary summary;
  std::thread runner([&] { summary = (*loop)->Run(); });
  auto wait = [](const std::function<bool()>& done) {
    for (int i = 0; i < 1200 && !done(); ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    return done();
  };
  auto ack_of = [&](const std::string& id) -> std::optional<CommandAck> {
    for (const CommandAck& a : store.ReadCommandAcks())
      if (a.id == id) return a;
    return std::nullopt;
  };
  auto send = [&](Command c) {
    auto sent = store.AppendCommand(std::move(c));
    EXPECT_TRUE(sent.ok()) << sent.error();
    return sent.ok() ? sent->id : std::string();
  };
  ASSERT_TRUE(wait([&] { return training.load(); }));
  const std::string pause = send({CommandType::kPause});
  ASSERT_TRUE(wait([&] { return ack_of(pause).has_value(); }));
  EXPECT_TRUE(ack_of(pause)->taken);
  EXPECT_TRUE((*loop)->paused());
  const std::string again = send({CommandType::kPause});
  Command empty_task{CommandType::kEditTask};
  const std::string bad = send(empty_task);
  ASSERT_TRUE(AppendLine(store.paths().commands(), R"({"id":"junk","type":"explode"})").ok());
  ASSERT_TRUE(wait([&] { return ack_of("junk").has_value(); }));
  EXPECT_EQ(ack_of(again)->reason, "already paused");
  EXPECT_FALSE(ack_of(bad)->taken);
  EXPECT_NE(ack_of("junk")->reason.find("not a command"), std::string::npos);
  const std::string resume = send({CommandType::kResume});
  ASSERT_TRUE(wait([&] { return ack_of(resume).has_value(); }));
  EXPECT_TRUE(ack_of(resume)->taken);
  EXPECT_FALSE((*loop)->paused());
  const std::string cancel = send({CommandType::kCancel});
  runner.join();
  EXPECT_EQ(summary.status, RunStatus::kCancelled);
  ASSERT_TRUE(ack_of(cancel).has_value());
  EXPECT_TRUE(ack_of(cancel)->taken);
  // the paused/resumed events follow the commands in the stream
  bool paused_event = false, resumed_event = false;
  for (const Event& e : store.ReadEvents()) {
    paused_event |= e.type == EventType::kPaused;
    resumed_event |= e.type == EventType::kResumed;
  }
  EXPECT_TRUE(paused_event && resumed_event);
  loop->reset();

  // sent while no loop drives the run, then resumed
  const std::string stale = send({CommandType::kPause});
  Command suggestions{CommandType::kEditSuggestions};
  suggestions.lines = {"keep the torso upright"};
  const std::string edit = send(suggestions);
  auto resumed = AroLoop::Open(dir);
  ASSERT_TRUE(resumed.ok()) << resumed.error();
  AroLoop* raw = resumed->get();
  (*resumed)->events().Subscribe([raw, &edit](const Event& e) {
    if (e.type == EventType::kCommandTaken && e.data.value("id", "") == edit) raw->RequestStop();
  });
  RunSummary second = (*resumed)->Run();
  EXPECT_EQ(second.status, RunStatus::kStopped);
  ASSERT_TRUE(ack_of(stale).has_value());
  EXPECT_FALSE(ack_of(stale)->taken);
  EXPECT_NE(ack_of(stale)->reason.find("before this loop"), std::string::npos);
  ASSERT_TRUE(ack_of(edit).has_value());
  EXPECT_TRUE(ack_of(edit)->taken);
  // every line acknowledged exactly once over both sessions
  std::map<std::string, int> count;
  for (const CommandAck& a : store.ReadCommandAcks()) ++count[a.id];
  EXPECT_EQ(count.size(), store.ReadCommands(0).size());
  for (const auto& [id, n] : count) EXPECT_EQ(n, 1) << id;
  EXPECT_EQ(store.DrainedCommandOffset(), store.CommandsSize());
}

// a verdict override that agrees with the PE is no override: one of the two
// runs below agrees with the PE, whatever the PE says
TEST(LoopTest, AnOverrideThatAgreesWithThePeIsNotRecordedAsOne) {
  for (bool accept : {true, false}) {
    std::string dir = testing::MakeTempDir("aro_run") + "/run";
    auto loop = AroLoop::Create(dir, TinyConfig("hopper", "Stand still"), Rules());
    ASSERT_TRUE(loop.ok()) << loop.error();
    Command c{CommandType::kOverrideVerdict};
    c.flag = accept;
    (*loop)->commands().Push(c);
    RunSummary s = (*loop)->Run();
    ASSERT_NE(s.status, RunStatus::kFailed) << s.message;
    auto v = RunStore(dir).ReadVerdict(0);
    ASSERT_TRUE(v.has_value());
    EXPECT_EQ(v->satisfied, accept);
    if (v->overridden) {
      ASSERT_TRUE(v->pe_satisfied.has_value());
      EXPECT_NE(*v->pe_satisfied, v->satisfied) << "recorded as overridden, but the PE agreed";
    }
  }
}

// A launcher that sees every worker the loop starts, then starts it.
class RecordingLauncher : public WorkerLauncher {
 public:
  explicit RecordingLauncher(std::vector<std::string>* launched) : launched_(launched) {}
  Result<std::unique_ptr<Worker>> Launch(WorkerSpec spec, Worker::MessageCallback cb) override {
    std::string program = spec.program.empty() ? WorkerProgram() : spec.program;
    launched_->push_back(fs::path(program).filename().string() + " " +
                         (spec.args.empty() ? "" : spec.args[0]));
    return local_.Launch(std::move(spec), std::move(cb));
  }

 private:
  std::vector<std::string>* launched_;
  LocalLauncher local_;
};

// every worker goes through the launcher and is aro_worker; what the loop
// wrote reads back through the store as typed records
TEST(LoopTest, WorkersStartThroughTheLauncherAndTheStoreReadsTheRun) {
  std::string dir = testing::MakeTempDir("aro_run") + "/run";
  RunConfig config = TinyConfig("hopper", "Stand still and keep balance without falling");
  config.render = true;
  auto loop = AroLoop::Create(dir, config, Rules());
  ASSERT_TRUE(loop.ok()) << loop.error();
  std::vector<std::string> launched;
  (*loop)->SetLauncher(std::make_unique<RecordingLauncher>(&launched));
  RunSummary s = (*loop)->Run();
  ASSERT_NE(s.status, RunStatus::kFailed) << s.message;
  EXPECT_EQ(launched, (std::vector<std::string>{"aro_worker train", "aro_worker evaluate",
                                                "aro_worker render"}));
  RunStore store(dir);
  auto run = store.ReadRun();
  ASSERT_TRUE(run.ok()) << run.error();
  EXPECT_EQ(run->format, kRunFormatVersion);
  EXPECT_EQ(run->status, s.status);
  EXPECT_EQ(store.ReadCandidate(0, 0).status, CandidateStatus::kEvaluated);
  auto metrics = store.ReadMetrics(0, 0);
  ASSERT_TRUE(metrics.has_value());
  EXPECT_EQ(metrics->episodes.size(), 1u);
  EXPECT_FALSE(metrics->reward_terms.checkpoints.empty());
  EXPECT_DOUBLE_EQ(metrics->task_score(), store.ReadCandidate(0, 0).task_score);
  auto verdict = store.ReadVerdict(0);
  ASSERT_TRUE(verdict.has_value());
  EXPECT_EQ(verdict->best_candidate, 0);
  EXPECT_FALSE(verdict->reward_reflection.empty() && !verdict->satisfied);
  EXPECT_TRUE(store.ReadAccepted(CodeKind::kReward, 0, 0).has_value());
  EXPECT_TRUE(store.ReadAccepted(CodeKind::kEval, 0, -1).has_value());
  EXPECT_EQ(store.EpisodeFiles(0, 0).size(), 1u);
  EXPECT_TRUE(FileExists(store.paths().video(0, 0)));
  auto events = store.ReadEvents();
  ASSERT_FALSE(events.empty());
  EXPECT_EQ(events.front().type, EventType::kRunStarted);
  EXPECT_EQ(events.back().type, EventType::kRunFinished);
  for (const Event& e : events)
    if (e.type == EventType::kCandidateStatus)
      EXPECT_TRUE(ParseCandidateStatus(e.data.value("status", "")).has_value()) << e.data.dump();
}

// A generic MJCF robot through the whole loop. The file is called
// hopper.xml on purpose: a robot that travelled by its file stem would train
// the registered Hopper instead (obs 11, act 3) while the LLM saw this file.
TEST(LoopTest, GenericMjcfRobotTrainsItself) {
  std::string root = testing::MakeTempDir("aro_run");
  const std::string mjcf = root + "/hopper.xml";
  ASSERT_TRUE(WriteFileAtomic(mjcf, R"(<mujoco model="cart">
  <option timestep="0.01"/>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1"/>
    <body name="cart" pos="0 0 0.1">
      <joint name="slide" type="slide" axis="1 0 0" damping="0.5"/>
      <geom name="box" type="box" size="0.1 0.05 0.05" mass="1"/>
      <body name="pole" pos="0 0 0.05">
        <joint name="hinge" type="hinge" axis="0 1 0" damping="0.05"/>
        <geom name="stick" type="capsule" fromto="0 0 0 0 0 0.4" size="0.02" mass="0.1"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="slide" ctrlrange="-1 1" ctrllimited="true" gear="5"/>
  </actuator>
</mujoco>
)").ok());
  RunConfig config = TinyConfig(mjcf, "Stand still");
  auto loop = AroLoop::Create(root + "/run", config, Rules());
  ASSERT_TRUE(loop.ok()) << loop.error();
  RunSummary s = (*loop)->Run();
  ASSERT_NE(s.status, RunStatus::kFailed) << s.message;
  RunStore store(root + "/run");
  EXPECT_EQ(store.ReadRun()->config.robot, fs::absolute(mjcf).string());
  auto job = ReadJson(store.paths().job(0, 0));
  ASSERT_TRUE(job.ok());
  EXPECT_EQ((*job)["robot"], fs::absolute(mjcf).string()) << job->dump();
  EXPECT_EQ((*job)["robot_hash"].get<std::string>().size(), 16u);
  EXPECT_EQ(store.ReadCandidate(0, 0).status, CandidateStatus::kEvaluated)
      << store.ReadCandidate(0, 0).reason;
  // the recorded episodes are of this model: nq 2, nu 1
  auto files = store.EpisodeFiles(0, 0);
  ASSERT_EQ(files.size(), 1u);
  auto episode = LoadEpisode(files[0]);
  ASSERT_TRUE(episode.ok()) << episode.error();
  EXPECT_EQ(episode->nq, 2);
  EXPECT_EQ(episode->nu, 1);
  EXPECT_EQ(episode->robot, fs::absolute(mjcf).string());
}

// the whole loop on a tiny budget with the rules provider
TEST(LoopTest, RulesProviderEndToEnd) {
  // a relative run directory, as `aro run --out runs/x` gives: workers run
  // elsewhere, so every path they get must still resolve
  std::string parent = testing::MakeTempDir("aro_run");
  std::string cwd = fs::current_path().string();
  fs::current_path(parent);
  struct Back {
    std::string to;
    ~Back() { fs::current_path(to); }
  } restore_cwd{cwd};
  std::string dir = "runs/run";
  auto loop = AroLoop::Create(dir, TinyConfig("hopper", "Stand still and keep balance without falling"), Rules());
  ASSERT_TRUE(loop.ok()) << loop.error();
  int verdicts = 0, stages = 0;
  (*loop)->events().Subscribe([&](const Event& e) {
    verdicts += e.type == EventType::kVerdict;
    stages += e.type == EventType::kStageStarted;
  });
  RunSummary s = (*loop)->Run();
  ASSERT_TRUE(s.status == RunStatus::kSatisfied || s.status == RunStatus::kNotSatisfied)
      << RunStatusName(s.status) << ": " << s.message;
  EXPECT_EQ(verdicts, 1);
  EXPECT_GE(stages, 5);
  RunPaths p(dir);
  for (const std::string& f :
       {p.run_json(), p.transcript(), p.events(), p.env_description(0), p.reward(0, 0),
        p.train_dir(0, 0) + "/train.jsonl", p.train_dir(0, 0) + "/policy.bin", p.episode(0, 0, 0),
        p.metrics(0, 0), p.eval_code(0), p.verdict(0), p.best()})
    EXPECT_TRUE(FileExists(f)) << f;
  auto status = ReadJson(p.status(0, 0));
  ASSERT_TRUE(status.ok());
  EXPECT_EQ((*status)["status"], "evaluated") << status->dump();
  // the evaluation used the candidate's best periodic-evaluation policy, and
  // best.json points at the file that was evaluated
  auto used = ReadJson(p.cand(0, 0) + "/eval/policy.json");
  ASSERT_TRUE(used.ok()) << used.error();
  EXPECT_EQ((*used)["policy"], "train/policy_best.bin") << used->dump();
  auto best = ReadJson(p.best());
  ASSERT_TRUE(best.ok());
  EXPECT_EQ((*best)["policy"], "iter_00/cand_00/train/policy_best.bin") << best->dump();
  auto metrics = ReadJson(p.metrics(0, 0));
  ASSERT_TRUE(metrics.ok());
  double score = (*metrics)["metrics"]["task_score"]["mean"];
  EXPECT_GE(score, 0.0);
  EXPECT_LE(score, 1.0);
  EXPECT_EQ(s.best_iteration, 0);
  auto transcript = ReadTranscript(p.transcript());
  ASSERT_TRUE(transcript.ok());
  EXPECT_GE(transcript->size(), 4u);  // EE, RFG, EFG, PE
  // the report reads the same run back
  auto back = ReadRunSummary(dir);
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(back->iterations.size(), 1u);
  EXPECT_EQ(back->status, s.status);
  EXPECT_EQ(back->config.steps, 1500);
  EXPECT_EQ(back->best_policy, back->best_dir + "/train/policy_best.bin");
  EXPECT_EQ(s.best_policy, s.best_dir + "/train/policy_best.bin");
  // a run evaluated before eval/policy.json existed used the last policy
  fs::remove(p.cand(0, 0) + "/eval/policy.json");
  auto older = ReadRunSummary(dir);
  ASSERT_TRUE(older.ok()) << older.error();
  EXPECT_EQ(older->best_policy, older->best_dir + "/train/policy.bin");
}

// The second iteration's RFG prompt carries the reward the first PE judged,
// and the rules provider builds on its constants.
TEST(LoopTest, NextIterationStartsFromTheJudgedReward) {
  std::string dir = testing::MakeTempDir("aro_run") + "/run";
  RunConfig c = TinyConfig("hopper", "Move forward");  // not met after 1500 steps
  c.iterations = 2;
  auto loop = AroLoop::Create(dir, c, Rules());
  ASSERT_TRUE(loop.ok()) << loop.error();
  RunSummary s = (*loop)->Run();
  ASSERT_EQ(s.status, RunStatus::kNotSatisfied) << s.message;
  ASSERT_EQ(s.iterations.size(), 2u);
  RunPaths p(dir);
  auto first = ReadFile(p.reward(0, 0));
  ASSERT_TRUE(first.ok());
  auto transcript = ReadTranscript(p.transcript());
  ASSERT_TRUE(transcript.ok());
  int checked = 0;
  for (const auto& e : *transcript) {
    if (e.tag.module != LlmModule::kRfg) continue;
    std::string prompt = e.messages.dump();
    bool carries = prompt.find("kForwardWeight") != std::string::npos &&
                   prompt.find("BEGIN PREVIOUS REWARD -----\\n(none)") == std::string::npos;
    EXPECT_EQ(carries, e.tag.iteration == 1) << "iteration " << e.tag.iteration;
    ++checked;
  }
  EXPECT_EQ(checked, 2);
  // the verdict's suggestions were applied on top of the first reward
  auto verdict = ReadJson(p.verdict(0));
  ASSERT_TRUE(verdict.ok());
  ASSERT_FALSE((*verdict)["suggestions"].empty()) << verdict->dump();
  auto second = ReadFile(p.reward(1, 0));
  ASSERT_TRUE(second.ok());
  EXPECT_NE(*second, *first);
}

// the workbench's "train as next candidate": a person's reward replaces the
// next RFG reply, checked like any other, and trains as candidate 0
TEST(LoopTest, UserEditedRewardTrainsAsTheNextCandidate) {
  std::string dir = testing::MakeTempDir("aro_run") + "/run";
  auto loop = AroLoop::Create(dir, TinyConfig("hopper", "Stand still"), Rules());
  ASSERT_TRUE(loop.ok()) << loop.error();
  const std::string edited =
      "#include \"aro_api.h\"\n"
      "extern \"C\" void aro_reward(const aro::StepView& s, aro::RewardTerms& r) {\n"
      "  r.add(\"edited_by_hand\", 1.0 - 0.01 * s.action_squared_norm());\n"
      "}\n";
  (*loop)->commands().Push(Command{CommandType::kReplaceReward, edited, {}, false});
  (*loop)->commands().Push(Command{CommandType::kEditTask, "Stand still and keep balance", {}, false});
  RunSummary s = (*loop)->Run();
  ASSERT_NE(s.status, RunStatus::kFailed) << s.message;
  RunPaths p(dir);
  EXPECT_EQ(ReadFile(p.reward(0, 0)).value(), edited);
  auto train = ReadFile(p.train_dir(0, 0) + "/train.jsonl");
  ASSERT_TRUE(train.ok());
  EXPECT_NE(train->find("edited_by_hand"), std::string::npos);  // its term was recorded in training
  auto run = ReadJson(p.run_json());
  ASSERT_TRUE(run.ok());
  EXPECT_EQ((*run)["task"], "Stand still and keep balance");
}

// An edited reward that fails its check when its iteration comes (sent
// while it passed, or by a sender that did not check) leaves no iteration
// without a trained candidate: RFG writes candidate 0 instead; the edit's
// failed check stays in its user folder.
TEST(LoopTest, AnEditedRewardThatFailsItsCheckLeavesTheCandidateToRfg) {
  std::string dir = testing::MakeTempDir("aro_run") + "/run";
  auto loop = AroLoop::Create(dir, TinyConfig("hopper", "Stand still"), Rules());
  ASSERT_TRUE(loop.ok()) << loop.error();
  const std::string broken =
      "#include \"aro_api.h\"\n"
      "extern \"C\" void aro_reward(const aro::StepView& s, aro::RewardTerms& r) {\n"
      "  r.add(\"broken\", 1.0)\n"
      "}\n";
  (*loop)->commands().Push(Command{CommandType::kReplaceReward, broken, {}, false});
  RunSummary s = (*loop)->Run();
  ASSERT_NE(s.status, RunStatus::kFailed) << s.message;
  RunStore store(dir);
  EXPECT_EQ(store.ReadCandidate(0, 0).status, CandidateStatus::kEvaluated)
      << store.ReadCandidate(0, 0).reason;
  auto accepted = store.ReadAccepted(CodeKind::kReward, 0, 0);
  ASSERT_TRUE(accepted.has_value());
  EXPECT_EQ(accepted->code.find("broken"), std::string::npos) << "the failed edit was trained";
  CodeAttempt edit = store.ReadAttempt(store.UserAttemptDir(0, 0), CodeKind::kReward);
  EXPECT_EQ(edit.code, broken);
  ASSERT_TRUE(edit.check.has_value());
  EXPECT_FALSE(edit.check->ok);
  EXPECT_EQ(edit.check->stage, CheckStage::kCompile);
}

// An OpenAI-compatible server on loopback: the first reward does not
// compile, the repair does; a second candidate's reward crashes in training.
class ScriptedLlm {
 public:
  ScriptedLlm()
      : server_([this](int, const httplib::Request& req, httplib::Response& res) {
          Handle(req, res);
        }) {}
  std::string base_url() const { return server_.base_url(); }
  // the provider settings that talk to this server
  LlmSettings settings() const {
    LlmSettings s;
    s.provider = "openai";
    s.base_url = base_url();
    s.model = "scripted";
    s.api_key_env = "ARO_TEST_NO_SUCH_KEY";
    s.max_retries = 0;
    s.stream = false;
    s.timeout_s = 30;
    return s;
  }
  // the run both scripted-server tests make
  static RunConfig TwoCandidates() {
    RunConfig config = TinyConfig("hopper", "Stand still");
    config.candidates = 2;
    config.jobs = 2;
    return config;
  }
  std::atomic<int> rfg_calls{0};
  int first_rfg_n = 0;  // the "n" of the first RFG request
  std::function<void()> on_repair;  // called as the repair request comes in

 private:
  static std::string Fence(const std::string& code) { return "Here is the code.\n```cpp\n" + code + "\n```\n"; }
  void Handle(const httplib::Request& req, httplib::Response& res) {
    auto body = nlohmann::json::parse(req.body);
    std::string prompt;
    for (auto& m : body["messages"]) prompt += m["content"].is_string() ? m["content"].get<std::string>() : m["content"].dump();
    std::string reply;
    if (prompt.find("Module: EE") != std::string::npos) {
      reply = "The hopper is a planar one-legged robot; x is forward; qpos[1] is the torso height.";
    } else if (prompt.find("Module: RFG") != std::string::npos) {
      // the loop asks for both candidates' first attempts in one request
      // (n=2): 0 does not compile, 1 passes the short smoke test and then
      // crashes the training worker; then for 0's repair
      int call = rfg_calls++;
      if (call == 0) {
        first_rfg_n = body.value("n", 1);
        res.set_content(testing::Completions({
            Fence("#include \"aro_api.h\"\nextern \"C\" void aro_reward(const aro::StepView& s, aro::RewardTerms& r) {\n  r.add(\"healthy\", 1.0)\n}"),
            Fence("#include \"aro_api.h\"\nstatic int calls = 0;\nextern \"C\" void aro_reward(const aro::StepView& s, aro::RewardTerms& r) {\n  if (++calls > 1200) { volatile int* p = nullptr; *p = 1; }\n  r.add(\"healthy\", 1.0);\n}")}),
            "application/json");
        return;
      }
      if (on_repair) on_repair();
      reply = Fence("#include \"aro_api.h\"\nextern \"C\" void aro_reward(const aro::StepView& s, aro::RewardTerms& r) {\n  r.add(\"healthy\", 1.0);\n  r.add(\"ctrl\", -1e-3 * s.action_squared_norm());\n}");
    } else if (prompt.find("Module: EFG") != std::string::npos) {
      reply = Fence("#include \"aro_api.h\"\nextern \"C\" void aro_evaluate(const aro::Episode& ep, aro::Metrics& m) {\n  m.set(\"length\", ep.length());\n  m.set(\"task_score\", aro::clamp01(ep.length() / 1000.0));\n}");
    } else if (prompt.find("Module: PE") != std::string::npos) {
      reply = "```json\n{\"satisfied\": true, \"analysis\": \"it stands\", \"suggestions\": [], \"fresh_start\": true}\n```";
    } else {
      reply = "hello";
    }
    res.set_content(testing::Completion(reply), "application/json");
  }
  testing::FakeServer server_;
};

TEST(LoopTest, OpenAiServerRepairAndCrashingCandidate) {
  ScriptedLlm llm;
  const LlmSettings s = llm.settings();
  std::string dir = testing::MakeTempDir("aro_run") + "/run";
  const RunConfig config = ScriptedLlm::TwoCandidates();
  auto loop = AroLoop::Create(dir, config, s);
  ASSERT_TRUE(loop.ok()) << loop.error();
  RunSummary summary = (*loop)->Run();
  EXPECT_EQ(summary.status, RunStatus::kSatisfied) << summary.message;
  // one request for both first attempts, then the repair
  EXPECT_EQ(llm.first_rfg_n, 2);
  EXPECT_EQ(llm.rfg_calls, 2);
  RunPaths p(dir);
  // the repair path: attempt 0 failed to compile, attempt 1 passed
  auto a0 = ReadJson(p.rfg_attempt(0, 0, 0) + "/check.json");
  auto a1 = ReadJson(p.rfg_attempt(0, 0, 1) + "/check.json");
  ASSERT_TRUE(a0.ok() && a1.ok());
  EXPECT_EQ((*a0)["stage"], "compile") << a0->dump();
  // the stage is not repeated inside the message
  EXPECT_EQ((*a0)["message"].get<std::string>().find("FAILED at"), std::string::npos) << a0->dump();
  EXPECT_EQ((*a1)["ok"], true) << a1->dump();
  auto transcript = ReadTranscript(p.transcript());
  ASSERT_TRUE(transcript.ok());
  int rfg_attempt1 = 0;
  for (const auto& e : *transcript)
    if (e.tag.module == LlmModule::kRfg && e.tag.candidate == 0 && e.tag.attempt == 1) {
      ++rfg_attempt1;
      EXPECT_NE(e.messages.dump().find("expected"), std::string::npos);  // the compiler error went back
    }
  EXPECT_EQ(rfg_attempt1, 1);
  // the crashing candidate failed with a reason; the other one was evaluated
  auto st0 = ReadJson(p.status(0, 0));
  auto st1 = ReadJson(p.status(0, 1));
  ASSERT_TRUE(st0.ok() && st1.ok());
  EXPECT_EQ((*st0)["status"], "evaluated") << st0->dump();
  EXPECT_EQ((*st1)["status"], "failed") << st1->dump();
  EXPECT_NE((*st1)["reason"].get<std::string>().find("SIGSEGV"), std::string::npos) << st1->dump();
  EXPECT_EQ(summary.best_candidate, 0);
  // what the PE asked of the next iteration is in verdict.json
  auto verdict = ReadJson(p.verdict(0));
  ASSERT_TRUE(verdict.ok());
  EXPECT_EQ((*verdict)["fresh_start"], true) << verdict->dump();
}

// Both first drafts come in one n=2 reply, and candidate 0 is repaired
// first: a stop during that repair keeps candidate 1's draft, so the
// resumed run checks it instead of paying for it again
TEST(LoopTest, AStopDuringARepairKeepsTheOtherCandidatesDraft) {
  ScriptedLlm llm;
  const LlmSettings s = llm.settings();
  std::string dir = testing::MakeTempDir("aro_run") + "/run";
  const RunConfig config = ScriptedLlm::TwoCandidates();
  RunPaths p(dir);
  {
    auto loop = AroLoop::Create(dir, config, s);
    ASSERT_TRUE(loop.ok()) << loop.error();
    AroLoop* raw = loop->get();
    llm.on_repair = [raw] { raw->RequestStop(); };
    RunSummary stopped = raw->Run();
    EXPECT_EQ(stopped.status, RunStatus::kStopped) << stopped.message;
  }
  ASSERT_EQ(llm.rfg_calls.load(), 2);  // both drafts, then 0's repair
  auto text = [](const std::string& path) {
    auto read = ReadFile(path);
    return read.ok() ? *read : std::string();
  };
  const std::string draft = text(p.rfg_attempt(0, 1, 0) + "/reward.cpp");
  EXPECT_NE(draft.find("++calls > 1200"), std::string::npos) << "candidate 1's draft was not kept";
  llm.on_repair = nullptr;
  auto again = AroLoop::Open(dir);
  ASSERT_TRUE(again.ok()) << again.error();
  RunSummary summary = (*again)->Run();
  EXPECT_EQ(summary.status, RunStatus::kSatisfied) << summary.message;
  EXPECT_EQ(llm.rfg_calls.load(), 2) << "the resumed run asked for a reward again";
  EXPECT_EQ(text(p.reward(0, 1)), draft);
  // candidate 1 trained the kept draft (which crashes the worker)
  auto st1 = ReadJson(p.status(0, 1));
  ASSERT_TRUE(st1.ok());
  EXPECT_EQ((*st1)["status"], "failed") << st1->dump();
}

// Runs aro_worker with `args` sandboxed in `dir`; the message of its error.
std::string WorkerError(std::vector<std::string> args, const std::string& dir, int* exit_code) {
  WorkerLimits limits;
  limits.timeout_s = 120;
  LocalLauncher launcher;
  auto worker = launcher.Launch(SandboxedWorkerSpec(std::move(args), dir, limits), nullptr);
  EXPECT_TRUE(worker.ok()) << worker.error();
  if (!worker.ok()) return "";
  WorkerExit exit = (*worker)->Wait();
  *exit_code = exit.exit_code;
  for (const auto& m : (*worker)->messages())
    if (auto message = MessageFromJson(m))
      if (const auto* error = std::get_if<ErrorMessage>(&*message)) return error->message;
  return "";
}

std::string CompileIn(const std::string& dir, const std::string& name, const std::string& source) {
  CompileOptions co;
  co.cache_dir = "none";
  CompileResult c = CompileCandidate(source, dir, name, co);
  EXPECT_TRUE(c.ok) << c.condensed;
  return c.library_path;
}

// A small Hopper training job in `dir`: one evaluation episode, a reward for
// forward speed.
JobRecord ForwardHopperJob(const std::string& dir, int64_t steps,
                           std::vector<std::string> sac_overrides) {
  JobRecord job;
  job.robot = "hopper";
  job.steps = steps;
  job.eval_episodes = 1;
  job.sac_overrides = std::move(sac_overrides);
  job.reward_library = CompileIn(dir, "reward",
                                 "#include \"aro_api.h\"\nextern \"C\" void aro_reward(const "
                                 "aro::StepView& s, aro::RewardTerms& r) {\n  r.add(\"x\", "
                                 "s.qvel(0));\n}\n");
  return job;
}

// job.json, and a train/control.json waiting for the worker's first log record
void WriteJobAndControl(const std::string& dir, const JobRecord& job,
                        const TrainControlRecord& control) {
  ASSERT_TRUE(WriteJsonAtomic(CandidatePaths(dir).job(), job.ToJson()).ok());
  ASSERT_TRUE(MakeDirs(CandidatePaths(dir).train_dir()).ok());
  ASSERT_TRUE(WriteJsonAtomic(CandidatePaths(dir).train_control(), control.ToJson()).ok());
}

// A 20-step random hopper episode saved in `dir`; its path ("" on failure).
std::string RandomHopperEpisode(const std::string& dir) {
  auto env = Env::Create("hopper");
  if (!env.ok()) return "";
  Rng rng(3);
  EpisodeRecorder recorder;
  RolloutLimits limits;
  limits.max_steps = 20;
  Rollout(**env, UniformRandomActions(**env, &rng), 3, &recorder, limits);
  const std::string episode = dir + "/episode.json";
  return SaveEpisode(episode, recorder.episode()).ok() ? episode : "";
}

// Trains a 2000-step hopper job in `dir` whose reward is `body` (inside
// aro_reward(s, r)) in aro_worker; the worker's error message.
std::string TrainHopperWith(const std::string& dir, const std::string& body, int* exit_code) {
  JobRecord job;
  job.robot = "hopper";
  job.steps = 2000;
  job.reward_library = CompileIn(dir, "reward",
                                 "#include \"aro_api.h\"\nextern \"C\" void aro_reward(const "
                                 "aro::StepView& s, aro::RewardTerms& r) {\n  " + body + "\n}\n");
  EXPECT_TRUE(WriteJsonAtomic(CandidatePaths(dir).job(), job.ToJson()).ok());
  return WorkerError({"train", "--dir", dir}, dir, exit_code);
}

// Runs the evaluation function `body` (inside aro_evaluate(ep, m)) over
// `episode` in aro_worker; its error message.
std::string EvaluateWith(const std::string& dir, const std::string& episode,
                         const std::string& body, int* exit_code) {
  nlohmann::json request = {
      {"robot", "hopper"},
      {"episodes", {episode}},
      {"library", CompileIn(dir, "eval",
                            "#include \"aro_api.h\"\nextern \"C\" void aro_evaluate(const "
                            "aro::Episode& ep, aro::Metrics& m) {\n  " + body + "\n}\n")}};
  return WorkerError({"evaluate", request.dump()}, dir, exit_code);
}

// A score says how much of the task was done: the rules evaluation of "walk
// backwards slowly" on the hopper (0.15 m/s) gave 0.528 to a hopper moving
// back at 0.022 m/s; it now scores the share of the target speed reached.
TEST(WorkersTest, ARulesSpeedScoreIsTheShareOfTheTargetReached) {
  const std::string dir = testing::MakeTempDir("aro_eval");
  auto spec = FindRobot("hopper");
  ASSERT_TRUE(spec.ok()) << spec.error();
  auto model = LoadModel(spec->mjcf_path);
  ASSERT_TRUE(model.ok()) << model.error();
  const mjModel* m = model->get();
  auto task = InterpretTask("walk backwards slowly", "hopper");
  ASSERT_TRUE(task.ok()) << task.error();
  ASSERT_TRUE(task->target_speed.has_value());
  const double dt = m->opt.timestep * spec->frame_skip;
  std::vector<std::string> episodes;
  for (double speed : {0.022, *task->target_speed}) {
    RecordedEpisode ep;
    ep.robot = "hopper";
    ep.dt = dt;
    ep.nq = m->nq, ep.nv = m->nv, ep.nu = m->nu;
    for (int step = 0; step <= 250; ++step) {
      std::vector<double> q(m->qpos0, m->qpos0 + m->nq);
      q[0] -= speed * dt * step;
      ep.qpos.push_back(q);
      ep.qvel.push_back(std::vector<double>(m->nv, 0.0));
      if (step < 250) ep.action.push_back(std::vector<double>(m->nu, 0.0)), ep.reward.push_back(0);
    }
    episodes.push_back(fmt::format("{}/episode_{}.json", dir, episodes.size()));
    ASSERT_TRUE(SaveEpisode(episodes.back(), ep).ok());
  }
  EvaluateRequest request{"hopper", CompileIn(dir, "eval", RulesEvaluationCode(*task, "hopper")),
                          episodes};
  WorkerLimits limits;
  limits.timeout_s = 120;
  LocalLauncher launcher;
  auto worker = launcher.Launch(
      SandboxedWorkerSpec({"evaluate", request.ToJson().dump()}, dir, limits), nullptr);
  ASSERT_TRUE(worker.ok()) << worker.error();
  (*worker)->Wait();
  std::vector<double> scores;
  for (const auto& line : (*worker)->messages())
    if (auto message = MessageFromJson(line))
      if (const auto* result = std::get_if<EpisodeMetricsMessage>(&*message))
        for (const auto& metrics : result->episodes) scores.push_back(metrics.at("task_score"));
  ASSERT_EQ(scores.size(), 2u);
  EXPECT_NEAR(scores[0], 0.022 / *task->target_speed, 0.02);
  EXPECT_NEAR(scores[1], 1.0, 0.02);
  fs::remove_all(dir);
}

// An out-of-range read gives NaN: the workers' non-finite errors name it.
TEST(WorkersTest, NonFiniteValuesFromAnOutOfRangeReadNameTheRead) {
  std::string dir = testing::MakeTempDir("aro_cand");
  int code = -1;
  std::string train = TrainHopperWith(dir, "r.add(\"x\", s.qpos(57));", &code);
  EXPECT_EQ(code, 4) << train;
  EXPECT_NE(train.find("non-finite value at step 0"), std::string::npos) << train;
  EXPECT_NE(train.find("reward.cpp reads qpos(57) at step 0 but the hopper has nq = 6 (valid 0..5)"),
            std::string::npos)
      << train;

  const std::string episode = RandomHopperEpisode(dir);
  ASSERT_FALSE(episode.empty());
  std::string eval = EvaluateWith(
      dir, episode, "m.set(\"v\", ep.last().qvel(-1));\n  m.set(\"task_score\", 0.5);", &code);
  EXPECT_EQ(code, 5) << eval;
  EXPECT_NE(eval.find("metric 'v' is not finite"), std::string::npos) << eval;
  EXPECT_NE(eval.find("eval.cpp reads qvel(-1) at step"), std::string::npos) << eval;
  EXPECT_NE(eval.find("the hopper has nv = 6 (valid 0..5)"), std::string::npos) << eval;
  fs::remove_all(dir);
}

// A reward that moves the robot by writing its state (qpos[0] += 0.01 per
// step: 1.25 m/s of "motion" no physics made) fails its training at the
// first step, naming the write; an evaluation function that writes what it
// reads fails the evaluation the same way.
TEST(WorkersTest, GeneratedCodeThatWritesTheStateFailsNamingTheWrite) {
  std::string dir = testing::MakeTempDir("aro_cand");
  int code = -1;
  std::string train = TrainHopperWith(
      dir,
      "double* q = const_cast<double*>(s.raw().qpos);\n  q[0] += 0.01;\n"
      "  r.add(\"forward\", (s.qpos(0) - s.qpos_before(0)) / s.dt());",
      &code);
  EXPECT_EQ(code, 4) << train;
  EXPECT_NE(train.find("reward.cpp wrote mjData.qpos[0] ("), std::string::npos) << train;
  EXPECT_NE(train.find("in aro_reward at step 0"), std::string::npos) << train;
  EXPECT_FALSE(fs::exists(CandidatePaths(dir).eval_dir() + "/episode_000.json"))
      << "episodes were recorded under a reward that writes the state";

  const std::string episode = RandomHopperEpisode(dir);
  ASSERT_FALSE(episode.empty());
  std::string eval = EvaluateWith(
      dir, episode,
      "const_cast<double*>(ep.last().raw().qvel)[0] = 5;\n  m.set(\"task_score\", 0.5);", &code);
  EXPECT_EQ(code, 5) << eval;
  EXPECT_NE(eval.find("eval.cpp wrote the episode's qvel["), std::string::npos) << eval;
  fs::remove_all(dir);
}

// Runs `aro_worker train` on the candidate folder `dir` (expecting a clean
// exit); the last message of each type it sent.
// what a training worker said last of each kind the tests look at
struct TrainWorkerOutput {
  std::optional<DoneMessage> done;
  std::optional<WarmStartMessage> warm_start;
};

TrainWorkerOutput TrainWorkerMessages(const std::string& dir) {
  WorkerLimits limits;
  limits.timeout_s = 120;
  LocalLauncher launcher;
  auto worker = launcher.Launch(SandboxedWorkerSpec({"train", "--dir", dir}, dir, limits), nullptr);
  EXPECT_TRUE(worker.ok()) << worker.error();
  TrainWorkerOutput out;
  if (!worker.ok()) return out;
  WorkerExit exit = (*worker)->Wait();
  EXPECT_TRUE(exit.ok()) << exit.Describe();
  for (const auto& m : (*worker)->messages()) {
    auto message = MessageFromJson(m);
    if (!message) continue;
    if (const auto* done = std::get_if<DoneMessage>(&*message)) out.done = *done;
    if (const auto* warm = std::get_if<WarmStartMessage>(&*message)) out.warm_start = *warm;
  }
  EXPECT_TRUE(out.done.has_value()) << "the worker sent no done message";
  return out;
}

// The cut rule reaches a training worker through train/control.json: it
// stops at its next log record, is evaluated like a finished candidate and
// says why it stopped early.
TEST(WorkersTest, ACutFromTheControlFileEndsTrainingAndTheCandidateIsStillEvaluated) {
  std::string dir = testing::MakeTempDir("aro_cand");
  TrainControlRecord control;
  control.cut = "cut: a test asked for it";
  control.threads = 2;
  WriteJobAndControl(dir,
                     ForwardHopperJob(dir, 6000,
                                      {"learning_starts=500", "batch_size=32", "hidden_size=32",
                                       "log_interval=500"}),
                     control);
  const DoneMessage done = TrainWorkerMessages(dir).done.value_or(DoneMessage());
  ASSERT_TRUE(done.stopped_early.has_value());
  EXPECT_EQ(done.stopped_early->reason, control.cut);
  EXPECT_EQ(done.stopped_early->step, 500);
  EXPECT_TRUE(fs::exists(CandidatePaths(dir).episode(0)));
  fs::remove_all(dir);
}

// A freed core offered through train/control.json is taken with fp32
// products and declined with bf16 ones, which ran slower on two threads.
TEST(WorkersTest, OfferedThreadsAreTakenOnlyWithFp32Products) {
  for (const std::string matmul : {"fp32", "bf16"}) {
    std::string dir = testing::MakeTempDir("aro_cand");
    TrainControlRecord control;
    control.threads = 2;
    WriteJobAndControl(dir,
                       ForwardHopperJob(dir, 1500,
                                        {"learning_starts=500", "batch_size=32", "hidden_size=32",
                                         "log_interval=500", "matmul=" + matmul}),
                       control);
    const DoneMessage done = TrainWorkerMessages(dir).done.value_or(DoneMessage());
    EXPECT_EQ(done.steps, 1500) << matmul;
    EXPECT_EQ(done.threads, matmul == "fp32" ? 2 : 1) << matmul;
    fs::remove_all(dir);
  }
}

// Where a warm start comes from, and when there is none: the first
// iteration, --warm-start none, the fresh candidates, a verdict asking for
// a fresh start, a best candidate without a checkpoint.
TEST(WarmStartSourceTest, TheBestFinishedCandidateUnlessAFreshStartIsAsked) {
  const std::string dir = testing::MakeTempDir("aro_run");
  RunStore store(dir);
  RunConfig config = TinyConfig("hopper", "Move forward");
  config.candidates = 3;
  config.fresh_candidates = 1;
  LoopContext ctx(LoopServices{store, &config});
  IterationSummary it0;
  it0.iteration = 0;
  it0.best_candidate = 2;
  it0.best_score = 0.4;
  it0.judged = true;
  ctx.carried.done.push_back(it0);
  VerdictRecord verdict;
  verdict.best_candidate = 2;
  ASSERT_TRUE(store.WriteVerdict(0, verdict).ok());
  // no checkpoint yet: nothing to start from
  EXPECT_FALSE(WarmStartSource(ctx, 1, 1).has_value());
  ASSERT_TRUE(MakeDirs(store.paths().train_dir(0, 2)).ok());
  ASSERT_TRUE(WriteFileAtomic(store.paths().train_dir(0, 2) + "/agent.ckpt", "x").ok());
  auto source = WarmStartSource(ctx, 1, 1);
  ASSERT_TRUE(source.has_value());
  EXPECT_EQ(source->source, "iter_00/cand_02");
  EXPECT_EQ(source->checkpoint, "../../iter_00/cand_02/train/agent.ckpt");
  EXPECT_TRUE(source->agent.empty());  // no agent_best.bin
  EXPECT_EQ(source->agent_kind, AgentKind::kLast);
  ASSERT_TRUE(WriteFileAtomic(store.paths().train_dir(0, 2) + "/agent_best.bin", "x").ok());
  ASSERT_TRUE(WriteJsonAtomic(store.paths().train_dir(0, 2) + "/best_eval.json",
                              {{"step", 4000}, {"task_score", 0.4}})
                  .ok());
  source = WarmStartSource(ctx, 1, 1);
  ASSERT_TRUE(source.has_value());
  EXPECT_EQ(source->agent, "../../iter_00/cand_02/train/agent_best.bin");
  EXPECT_EQ(source->agent_kind, AgentKind::kBest);
  // a source that was warm-started itself and whose best is still the agent
  // it inherited (step 0): its last agent, which carries its training on
  JobRecord warm_job;
  warm_job.warm_start = WarmStartRecord{};
  ASSERT_TRUE(store.WriteJob(0, 2, warm_job).ok());
  EXPECT_EQ(WarmStartSource(ctx, 1, 1)->agent_kind, AgentKind::kBest);  // its best is at step 4000
  ASSERT_TRUE(WriteJsonAtomic(store.paths().train_dir(0, 2) + "/best_eval.json",
                              {{"step", 0}, {"task_score", 0.4}})
                  .ok());
  source = WarmStartSource(ctx, 1, 1);
  ASSERT_TRUE(source.has_value());
  EXPECT_TRUE(source->agent.empty());
  EXPECT_EQ(source->agent_kind, AgentKind::kLast);
  EXPECT_EQ(source->checkpoint, "../../iter_00/cand_02/train/agent.ckpt");
  EXPECT_FALSE(WarmStartSource(ctx, 0, 1).has_value());  // the first iteration
  EXPECT_FALSE(WarmStartSource(ctx, 1, 0).has_value());  // a fresh candidate
  config.warm_start = WarmStartMode::kNone;
  EXPECT_FALSE(WarmStartSource(ctx, 1, 1).has_value());
  config.warm_start = WarmStartMode::kBest;
  verdict.fresh_start = true;
  ASSERT_TRUE(store.WriteVerdict(0, verdict).ok());
  EXPECT_FALSE(WarmStartSource(ctx, 1, 1).has_value());
  EXPECT_EQ(RefineSteps(config), 500);  // a third of 1500
  config.refine_steps = 321;
  EXPECT_EQ(RefineSteps(config), 321);
  fs::remove_all(dir);
}

// HISTORY marks the verdicts that asked for a fresh start, from what the
// store read of verdict.json, so the rules PE counts a stall after one
TEST(HistoryTest, MarksTheVerdictsThatAskedForAFreshStart) {
  const std::string dir = testing::MakeTempDir("aro_run");
  RunStore store(dir);
  RunConfig config = TinyConfig("hopper", "Move forward");
  config.candidates = 1;
  LoopContext ctx(LoopServices{store, &config});
  for (int it = 0; it < 2; ++it) {
    CandidateState evaluated;
    evaluated.status = CandidateStatus::kEvaluated;
    evaluated.task_score = 0.25 + 0.5 * it;
    ASSERT_TRUE(store.WriteCandidate(it, 0, evaluated).ok());
    VerdictRecord verdict;
    verdict.best_candidate = 0;
    verdict.fresh_start = it == 0;
    ASSERT_TRUE(store.WriteVerdict(it, verdict).ok());
    ctx.carried.done.push_back(store.SummarizeIteration(it, 1));
  }
  const std::string history = ctx.History();
  EXPECT_NE(history.find("| 0 | 0 | 0.250 | not satisfied, fresh start asked |"), std::string::npos)
      << history;
  EXPECT_NE(history.find("| 1 (best so far) | 0 | 0.750 | not satisfied |"), std::string::npos)
      << history;
  fs::remove_all(dir);
}

// The cut rule end to end: candidate 0's reward (a person's edit) pays for
// lowering the torso, so the hopper falls and its task score stays flat;
// the rules provider's candidate 1 learns to stand. Candidate 0 is cut long
// before its budget, is still evaluated, and status.json says why.
TEST(LoopTest, AHopelessCandidateIsCutWhileAnotherIsClearlyAhead) {
  const std::string dir = testing::MakeTempDir("aro_run") + "/run";
  RunConfig c = TinyConfig("hopper", "Stand still and keep balance without falling");
  c.candidates = 2;
  c.jobs = 2;
  c.steps = 6000;
  c.stop_after_successes = 0;
  // evaluations every 600 steps, and a network large enough that training
  // takes tens of seconds: the cut must reach a worker that is still running
  for (const char* o : {"eval_interval=600", "hidden_size=128", "batch_size=128"}) c.sac_overrides.push_back(o);
  auto loop = AroLoop::Create(dir, c, Rules());
  ASSERT_TRUE(loop.ok()) << loop.error();
  const std::string falling =
      "#include \"aro_api.h\"\n"
      "extern \"C\" void aro_reward(const aro::StepView& s, aro::RewardTerms& r) {\n"
      "  r.add(\"lower_torso\", -s.qpos(1));\n"
      "}\n";
  (*loop)->commands().Push(Command{CommandType::kReplaceReward, falling, {}, false});
  RunSummary s = (*loop)->Run();
  ASSERT_NE(s.status, RunStatus::kFailed) << s.message;
  RunStore store(dir);
  const CandidateState cut = store.ReadCandidate(0, 0);
  ASSERT_TRUE(cut.stopped_early.has_value()) << cut.ToJson().dump();
  EXPECT_EQ(cut.stopped_early->reason.rfind("cut: ", 0), 0u) << cut.stopped_early->reason;
  EXPECT_NE(cut.stopped_early->reason.find("while candidate 1 reached"), std::string::npos);
  EXPECT_LT(cut.stopped_early->step, 6000);
  EXPECT_EQ(cut.status, CandidateStatus::kEvaluated);  // judged like any other
  EXPECT_FALSE(store.ReadCandidate(0, 1).stopped_early.has_value());  // the leader trains on
  fs::remove_all(fs::path(dir).parent_path());
}

// A resumed candidate keeps its warm start's budget, except where the warm
// start failed: that worker trained from scratch with the full budget (its
// job.json says so), and its checkpoint goes on with it.
TEST(MakeTrainingJobTest, AResumedCandidateWhoseWarmStartFailedKeepsTheFullBudget) {
  const std::string dir = testing::MakeTempDir("aro_run");
  RunStore store(dir);
  RunConfig config = TinyConfig("hopper", "Move forward");
  config.steps = 3000;
  LoopContext ctx(LoopServices{store, &config});
  JobRecord earlier;
  earlier.warm_start = WarmStartRecord{};
  earlier.warm_start->source = "iter_00/cand_00";
  earlier.warm_start->outcome.error = "cannot read the source checkpoint";
  earlier.steps = 3000;
  ASSERT_TRUE(store.WriteJob(1, 1, earlier).ok());
  JobRecord job = MakeTrainingJob(ctx, 1, 1);
  ASSERT_TRUE(job.warm_start.has_value());
  EXPECT_EQ(job.warm_start->source, "iter_00/cand_00");
  EXPECT_EQ(job.steps, 3000);
  // one that worked refines with the smaller budget
  earlier.warm_start->outcome.error.clear();
  earlier.steps = RefineSteps(config);
  ASSERT_TRUE(store.WriteJob(1, 1, earlier).ok());
  EXPECT_EQ(MakeTrainingJob(ctx, 1, 1).steps, 1000);
  fs::remove_all(dir);
}

// A warm start that cannot start (here: no source checkpoint) trains the
// candidate from scratch with the run's full budget, and says why.
TEST(WorkersTest, AFailedWarmStartTrainsFromScratchWithTheFullBudget) {
  std::string dir = testing::MakeTempDir("aro_cand");
  // 600: the refinement budget
  JobRecord job = ForwardHopperJob(dir, 600, {"learning_starts=200", "batch_size=32", "hidden_size=32"});
  WarmStartRecord warm;
  warm.source = "iter_00/cand_00";
  warm.checkpoint = "../missing/agent.ckpt";
  warm.fallback_steps = 1500;
  job.warm_start = warm;
  ASSERT_TRUE(WriteJsonAtomic(CandidatePaths(dir).job(), job.ToJson()).ok());
  TrainWorkerOutput messages = TrainWorkerMessages(dir);
  ASSERT_TRUE(messages.warm_start.has_value());
  EXPECT_FALSE(messages.warm_start->outcome.error.empty());
  EXPECT_EQ(messages.warm_start->steps, 1500);
  EXPECT_EQ(messages.done.value_or(DoneMessage()).steps, 1500);
  fs::remove_all(dir);
}

// The file limit of a training worker must fit its checkpoint, whose bulk is
// the replay buffer (a humanoid worker died with SIGXFSZ at 512 MB).
TEST(TrainingFileLimitTest, FitsTheReplayBufferOfTheWholeRun) {
  auto env = Env::Create("humanoid");
  ASSERT_TRUE(env) << env.error();
  const int obs = (*env)->obs_dim(), act = (*env)->act_dim(), state = (*env)->replay_state_size();
  const double bytes_per_transition = SavedBytesPerTransition(**env, 2000);
  for (int64_t steps : {100000LL, 300000LL, 1000000LL, 3000000LL}) {
    const double buffer_mb = steps * bytes_per_transition / (1 << 20);
    EXPECT_GT(TrainingFileLimitMb(TransitionBytes(obs, act, state), steps), buffer_mb * 1.5) << steps;
  }
  // never below the sandbox default
  EXPECT_GE(TrainingFileLimitMb(TransitionBytes(11, 3, 46), 1000), 512);
}

TEST(TrainingProgressTest, SumsCandidatesAndUsesTheWorkersRates) {
  TrainingProgress p;
  p.Start(1000, 2);
  auto progress = [](int cand, long long step, double rate, double time) {
    Event e;
    e.type = EventType::kTrainingProgress;
    e.candidate = cand;
    e.time = time;
    e.data = {{"step", step}, {"total", 1000}, {"steps_per_s", rate}};
    return e;
  };
  EXPECT_EQ(p.total(), 2000);
  EXPECT_FALSE(p.eta_s().has_value());
  // a resumed candidate: 600 steps done before, 100 steps/s now
  p.Update(progress(0, 600, 100, 10));
  EXPECT_EQ(p.done(), 600);
  EXPECT_DOUBLE_EQ(p.steps_per_s(), 100);
  ASSERT_TRUE(p.eta_s().has_value());
  EXPECT_DOUBLE_EQ(*p.eta_s(), (2000 - 600) / 100.0);
  p.Update(progress(1, 200, 50, 11));
  EXPECT_EQ(p.done(), 800);
  EXPECT_DOUBLE_EQ(p.steps_per_s(), 150);
  // a finished candidate and one silent for a minute add no speed
  p.Update(progress(0, 1000, 100, 20));
  EXPECT_DOUBLE_EQ(p.steps_per_s(), 50);
  p.Update(progress(0, 1000, 100, 80));
  EXPECT_DOUBLE_EQ(p.steps_per_s(), 0);
  EXPECT_FALSE(p.eta_s().has_value());
}

// warm-started candidates train a smaller budget: the stage's start says so,
// and the total does not jump when their workers first report
TEST(TrainingProgressTest, TheStagesStartGivesEachCandidatesOwnBudget) {
  Event started;
  started.type = EventType::kStageStarted;
  started.stage = "train";
  started.data = {{"candidates", {0, 1}}, {"budgets", {300, 1000}}};
  TrainingProgress p;
  p.Start(1000, started);
  EXPECT_EQ(p.total(), 1300);
  Event report;
  report.type = EventType::kTrainingProgress;
  report.candidate = 0;
  report.time = 1;
  report.data = {{"step", 100}, {"total", 300}, {"steps_per_s", 50.0}};
  p.Update(report);
  EXPECT_EQ(p.total(), 1300);
  EXPECT_EQ(p.done(), 100);
  // an event of an older run, without budgets: every candidate the full budget
  started.data = {{"candidates", {0, 1}}};
  p.Start(1000, started);
  EXPECT_EQ(p.total(), 2000);
}

// Queues a person's suggestions when the first training starts, as the
// workbench's "Add suggestions" does while iteration 0 trains, and then
// `separate` more, one command each, through commands.jsonl (as twenty
// `aro control RUN suggestions TEXT` would).
class SuggestingLauncher : public WorkerLauncher {
 public:
  SuggestingLauncher(CommandQueue* commands, std::vector<std::string> lines,
                     RunStore* store = nullptr, int separate = 0)
      : commands_(commands), lines_(std::move(lines)), store_(store), separate_(separate) {}
  Result<std::unique_ptr<Worker>> Launch(WorkerSpec spec, Worker::MessageCallback cb) override {
    if (!sent_ && !spec.args.empty() && spec.args[0] == "train") {
      commands_->Push(Command{CommandType::kEditSuggestions, "", lines_, false});
      for (int i = 0; i < separate_; ++i) {
        Command c{CommandType::kEditSuggestions};
        c.lines = {fmt::format("stress suggestion {}", i)};
        EXPECT_TRUE(store_->AppendCommand(c).ok());
      }
      sent_ = true;
    }
    return local_.Launch(std::move(spec), std::move(cb));
  }

 private:
  CommandQueue* commands_;
  std::vector<std::string> lines_;
  RunStore* store_;
  int separate_;
  bool sent_ = false;
  LocalLauncher local_;
};

std::string PromptText(const TranscriptEntry& e) { return e.messages.dump(); }

// Suggestions set while iteration 0 trains are not iteration 0's (its EFG
// comes later): iteration 1's EE, RFG and EFG get them, after the judge's.
TEST(LoopTest, SuggestionsSetDuringAnIterationGoToTheNextOne) {
  const std::string dir = testing::MakeTempDir("aro_run") + "/run";
  RunConfig config = TinyConfig("hopper", "Move forward");
  config.iterations = 2;
  auto loop = AroLoop::Create(dir, config, Rules());
  ASSERT_TRUE(loop.ok()) << loop.error();
  const std::string hint = "USER-HINT-7: keep the torso upright";
  RunStore store(dir);
  (*loop)->SetLauncher(std::make_unique<SuggestingLauncher>(
      &(*loop)->commands(), std::vector<std::string>{hint}, &store, /*separate=*/20));
  Command reject{CommandType::kOverrideVerdict};
  reject.flag = false;  // iteration 0 is not the end, whatever the PE says
  (*loop)->commands().Push(reject);
  RunSummary s = (*loop)->Run();
  ASSERT_NE(s.status, RunStatus::kFailed) << s.message;
  ASSERT_EQ(s.iterations.size(), 2u);

  auto first = store.ReadSuggestions(0), second = store.ReadSuggestions(1);
  ASSERT_TRUE(first && second);
  EXPECT_TRUE(first->user.empty());
  // none of the separately sent ones replaced another: all, in the order sent
  std::vector<std::string> sent{hint};
  for (int i = 0; i < 20; ++i) sent.push_back(fmt::format("stress suggestion {}", i));
  EXPECT_EQ(second->user, sent);
  const auto judge = store.ReadVerdict(0)->suggestions;
  EXPECT_EQ(second->judge, judge);
  ASSERT_EQ(second->used.size(), judge.size() + sent.size());
  EXPECT_EQ(second->used[judge.size()], hint);
  // each acknowledgement says what was pending after it: one more each time
  std::vector<size_t> pending_after;
  for (const CommandAck& a : store.ReadCommandAcks())
    if (a.pending) pending_after.push_back(a.pending->lines.size());
  std::vector<size_t> expected;
  for (size_t n = 2; n <= sent.size(); ++n) expected.push_back(n);
  EXPECT_EQ(pending_after, expected);
  // taken by iteration 1: nothing is pending any more
  EXPECT_FALSE(FileExists(store.paths().pending_suggestions()));
  int pending_events = 0;
  for (const Event& e : store.ReadEvents())
    pending_events += e.type == EventType::kSuggestionsPending;
  EXPECT_EQ(pending_events, 22);  // 21 additions and the take

  auto transcript = ReadTranscript(store.paths().transcript());
  ASSERT_TRUE(transcript.ok()) << transcript.error();
  std::set<std::string> given;
  for (const TranscriptEntry& e : *transcript) {
    const bool has_hint = PromptText(e).find("USER-HINT-7") != std::string::npos;
    if (e.tag.iteration == 0 && e.tag.module != LlmModule::kPe)
      EXPECT_FALSE(has_hint) << LlmModuleName(e.tag.module) << " of iteration 0";
    if (e.tag.iteration == 1 && has_hint) given.insert(LlmModuleName(e.tag.module));
    // iteration 1's RFG and PE see iteration 0 in the history table
    if (e.tag.iteration == 1 &&
        (e.tag.module == LlmModule::kRfg || e.tag.module == LlmModule::kPe) && e.tag.attempt == 0)
      EXPECT_NE(PromptText(e).find("| 0 (best so far) |"), std::string::npos)
          << LlmModuleName(e.tag.module);
    if (e.tag.iteration == 0 && e.tag.module == LlmModule::kRfg)
      EXPECT_EQ(PromptText(e).find("(best so far)"), std::string::npos) << "iteration 0 has no history";
  }
  EXPECT_EQ(given, (std::set<std::string>{"ee", "rfg", "efg"}));
}

// Pending suggestions: each command adds; --clear starts the list again;
// --replace puts it in place of the judge's; a command without lines
// clears. What is pending is on disk, so a later session's iteration takes it.
TEST(PendingSuggestionsTest, AddClearReplaceAndTakenByALaterSession) {
  const std::string dir = testing::MakeTempDir("aro_run");
  RunStore store(dir);
  RunConfig config = TinyConfig("hopper", "Move forward");
  EventBus events;
  CommandQueue queue;
  std::atomic<bool> stop{false}, cancel{false}, paused{false};
  std::vector<CommandAck> acks;  // the loop's run writes them to events.jsonl
  events.Subscribe([&](const Event& e) {
    if (e.type == EventType::kCommandTaken) acks.push_back(CommandAck::FromJson(e.data));
  });
  auto context = [&] {
    return LoopContext(LoopServices{store, &config, RobotSpec(), "", "", 0, nullptr, nullptr,
                                    &events, &queue, &stop, &cancel, &paused});
  };
  auto send = [&](std::vector<std::string> lines, bool clear, bool replace) {
    Command c{CommandType::kEditSuggestions};
    c.lines = std::move(lines);
    c.clear = clear;
    c.flag = replace;
    auto sent = store.AppendCommand(c);
    EXPECT_TRUE(sent.ok());
  };
  {
    LoopContext ctx = context();
    send({"a"}, false, false);
    send({"b", "c"}, false, false);
    ctx.SafePoint();
    EXPECT_EQ(ctx.edits.suggestions().lines, (std::vector<std::string>{"a", "b", "c"}));
    send({}, false, false);  // no lines: clear
    ctx.SafePoint();
    EXPECT_TRUE(ctx.edits.suggestions().lines.empty());
    EXPECT_FALSE(FileExists(store.paths().pending_suggestions()));
    send({"d"}, false, true);
    send({"e"}, true, false);  // clear first: "d" and its replace go
    send({"f"}, false, true);
    ctx.SafePoint();
    EXPECT_EQ(ctx.edits.suggestions().lines, (std::vector<std::string>{"e", "f"}));
    EXPECT_TRUE(ctx.edits.suggestions().replace);
    ASSERT_EQ(acks.size(), 6u);
    ASSERT_TRUE(acks.back().pending.has_value());
    EXPECT_EQ(acks.back().pending->lines, (std::vector<std::string>{"e", "f"}));
  }
  // the session ended before an iteration took them: the next one's does
  const PendingSuggestions kept = store.ReadPendingSuggestions();
  EXPECT_EQ(kept.lines, (std::vector<std::string>{"e", "f"}));
  EXPECT_TRUE(kept.replace);
  LoopContext later = context();
  later.edits.RestoreSuggestions(kept);
  later.carried.judge_suggestions = {"judge's"};
  EXPECT_EQ(later.StartSuggestions(0), (std::vector<std::string>{"e", "f"}));
  EXPECT_TRUE(later.edits.suggestions().lines.empty());
  EXPECT_FALSE(FileExists(store.paths().pending_suggestions()));
  auto record = store.ReadSuggestions(0);
  ASSERT_TRUE(record.has_value());
  EXPECT_TRUE(record->user_replaces);
  EXPECT_EQ(record->judge, std::vector<std::string>{"judge's"});
}

// Cancel (a person ends the run) and Stop (to go on later) end under their
// own names; both stay resumable
TEST(LoopTest, CancelEndsCancelledAndStopEndsStopped) {
  const std::string dir = testing::MakeTempDir("aro_run") + "/run";
  auto loop = AroLoop::Create(dir, TinyConfig("hopper", "Stand still"), Rules());
  ASSERT_TRUE(loop.ok()) << loop.error();
  (*loop)->commands().Push(Command{CommandType::kCancel});
  EXPECT_EQ((*loop)->Run().status, RunStatus::kCancelled);
  EXPECT_EQ(RunStore(dir).ReadRun()->status, RunStatus::kCancelled);
  loop->reset();
  auto again = AroLoop::Open(dir);
  ASSERT_TRUE(again.ok()) << again.error();
  (*again)->RequestStop();
  EXPECT_EQ((*again)->Run().status, RunStatus::kStopped);
  EXPECT_EQ(RunStore(dir).ReadRun()->status, RunStatus::kStopped);
}


// EFG runs before training, and every periodic evaluation during training
// carries the task's score (the rules provider's evaluation sets success too)
TEST(LoopTest, TheEvaluationFunctionScoresTrainingAsItGoes) {
  const std::string dir = testing::MakeTempDir("aro_run") + "/run";
  auto loop = AroLoop::Create(dir, TinyConfig("hopper", "Stand still"), Rules());
  ASSERT_TRUE(loop.ok()) << loop.error();
  // each worker message is one event: progress is progress, not also a record
  int progress = 0, progress_as_record = 0;
  (*loop)->events().Subscribe([&](const Event& e) {
    progress += e.type == EventType::kTrainingProgress;
    if (e.type != EventType::kTrainingRecord) return;
    auto data = TrainingEventFromJson(e.data);
    const auto* message = data ? std::get_if<WorkerMessage>(&*data) : nullptr;
    progress_as_record += message != nullptr && std::holds_alternative<ProgressMessage>(*message);
  });
  RunSummary s = (*loop)->Run();
  EXPECT_GT(progress, 0);
  EXPECT_EQ(progress_as_record, 0);
  ASSERT_NE(s.status, RunStatus::kFailed) << s.message;
  RunStore store(dir);
  std::vector<std::string> stages;
  for (const Event& e : store.ReadEvents())
    if (e.type == EventType::kStageStarted && e.stage.find('_') == std::string::npos) stages.push_back(e.stage);
  ASSERT_GE(stages.size(), 4u);
  EXPECT_EQ(std::vector<std::string>(stages.begin(), stages.begin() + 4),
            (std::vector<std::string>{"ee", "rfg", "efg", "train"}));
  auto job = ReadJson(store.paths().job(0, 0));
  ASSERT_TRUE(job.ok());
  EXPECT_EQ((*job)["eval_library"], store.ReadAccepted(CodeKind::kEval, 0, -1)->library);
  int scored = 0;
  for (const TrainingRecord& r : store.ReadTrainLog(0, 0))
    if (const auto* eval = std::get_if<EvalRecord>(&r)) {
      EXPECT_TRUE(std::isfinite(eval->task_score)) << RecordToJson(r).dump();
      EXPECT_GE(eval->successes, 0) << RecordToJson(r).dump();
      ++scored;
    }
  EXPECT_GE(scored, 1);
  EXPECT_NE(store.ReadAccepted(CodeKind::kEval, 0, -1)->code.find("m.set(\"success\""), std::string::npos);
  // beside the evaluation function's metrics, the loop's own physics facts
  // of the same episodes, which the PE is given in their own section
  auto metrics = store.ReadMetrics(0, 0);
  ASSERT_TRUE(metrics.has_value());
  ASSERT_TRUE(metrics->physics_facts.has_value());
  EXPECT_EQ(metrics->physics_facts->episodes, static_cast<int>(metrics->episodes.size()));
  EXPECT_EQ(metrics->physics_facts->root_body, "torso");
  EXPECT_TRUE(metrics->physics_facts->foot_contact_fraction.count("foot"));
  auto transcript = ReadTranscript(store.paths().transcript());
  ASSERT_TRUE(transcript.ok()) << transcript.error();
  bool judged_with_facts = false;
  for (const TranscriptEntry& e : *transcript)
    if (e.tag.module == LlmModule::kPe)
      judged_with_facts |= e.messages.dump().find(metrics->physics_facts->Describe().substr(
                               0, 40)) != std::string::npos;
  EXPECT_TRUE(judged_with_facts) << "the PE prompt lacks the candidate's physics facts";
}

// From the second iteration on a candidate starts from the best agent so far
// on its relabeled buffer, with the refinement budget; --fresh-candidates
// keeps the first ones from scratch with the full budget.
// The PERFORMANCE section (a JSON fence) of a recorded PE request's text;
// null when there is none.
nlohmann::json PerformanceSection(const nlohmann::json& messages) {
  std::string text;
  for (const nlohmann::json& m : messages) {
    text += m.value("content", "");
  }
  const std::optional<std::string> section = PromptSection(text, "PERFORMANCE");
  if (!section) return nullptr;
  const size_t open = section->find('{'), close = section->rfind('}');
  if (open == std::string::npos || close == std::string::npos) return nullptr;
  return nlohmann::json::parse(section->substr(open, close - open + 1), nullptr,
                               /*allow_exceptions=*/false);
}

TEST(LoopTest, TheSecondIterationWarmStartsFromTheBestAgentAndRecordsIt) {
  const std::string dir = testing::MakeTempDir("aro_run") + "/run";
  RunConfig c = TinyConfig("hopper", "Move forward");  // not met after 1500 steps
  c.iterations = 2;
  c.candidates = 2;
  c.jobs = 2;
  c.fresh_candidates = 1;
  c.refine_steps = 600;
  c.stop_after_successes = 0;
  auto loop = AroLoop::Create(dir, c, Rules());
  ASSERT_TRUE(loop.ok()) << loop.error();
  RunSummary s = (*loop)->Run();
  ASSERT_EQ(s.iterations.size(), 2u) << s.message;
  RunStore store(dir);
  const int best0 = s.iterations[0].best_candidate;
  ASSERT_GE(best0, 0);

  auto fresh = store.ReadJob(1, 0);
  ASSERT_TRUE(fresh.has_value());
  EXPECT_FALSE(fresh->warm_start.has_value());
  EXPECT_EQ(fresh->steps, 1500);

  auto warm = store.ReadJob(1, 1);
  ASSERT_TRUE(warm.has_value());
  ASSERT_TRUE(warm->warm_start.has_value());
  EXPECT_EQ(warm->steps, 600);
  EXPECT_EQ(warm->warm_start->source, fmt::format("iter_00/cand_{:02d}", best0));
  EXPECT_TRUE(warm->warm_start->outcome.error.empty()) << warm->warm_start->outcome.error;
  EXPECT_EQ(warm->warm_start->outcome.transitions, 1500);  // the source's whole buffer
  EXPECT_EQ(warm->warm_start->outcome.mismatched_obs, 0);
  EXPECT_DOUBLE_EQ(warm->warm_start->outcome.learning_rate, SacConfig().warm_learning_rate);
  EXPECT_FALSE(warm->warm_start->agent.empty());  // its best evaluation's agent
  long long last_step = 0;
  for (const TrainingRecord& r : store.ReadTrainLog(1, 1)) last_step = std::max<long long>(last_step, RecordStep(r));
  EXPECT_EQ(last_step, 600);
  // the first iteration has nothing to start from
  for (int cand = 0; cand < 2; ++cand) EXPECT_FALSE(store.ReadJob(0, cand)->warm_start.has_value());

  // the judge is told each candidate's own training, not the run's --steps
  const nlohmann::json fresh_training = JudgedTraining(store, 1, 0);
  EXPECT_EQ(fresh_training.value("budget", 0LL), 1500) << fresh_training.dump();
  EXPECT_EQ(fresh_training.value("steps", 0LL), 1500) << fresh_training.dump();
  EXPECT_FALSE(fresh_training.contains("warm_start")) << fresh_training.dump();
  const nlohmann::json warm_training = JudgedTraining(store, 1, 1);
  EXPECT_EQ(warm_training.value("budget", 0LL), 600) << warm_training.dump();
  EXPECT_EQ(warm_training.value("steps", 0LL), 600) << warm_training.dump();
  EXPECT_EQ(warm_training.value("warm_start", ""), warm->warm_start->source)
      << warm_training.dump();
  // the judged policy is the kept one, from the best periodic evaluation
  auto warm_used = store.ReadEvaluatedPolicy(1, 1);
  ASSERT_TRUE(warm_used.has_value());
  EXPECT_EQ(warm_used->policy, "train/policy_best.bin");
  EXPECT_EQ(warm_training.value("judged_policy_step", -1LL), warm_used->best_eval_step)
      << warm_training.dump();
  // and that is what the PE request of the second iteration carries
  const int judged = s.iterations[1].best_candidate;
  ASSERT_GE(judged, 0);
  auto transcript = ReadTranscript(store.paths().transcript());
  ASSERT_TRUE(transcript.ok()) << transcript.error();
  int pe_requests = 0;
  for (const TranscriptEntry& e : *transcript) {
    if (e.tag.module != LlmModule::kPe || e.tag.iteration != 1) continue;
    ++pe_requests;
    EXPECT_EQ(e.tag.candidate, judged);
    const nlohmann::json performance = PerformanceSection(e.messages);
    ASSERT_TRUE(performance.is_object()) << e.messages.dump();
    EXPECT_EQ(performance["training"], JudgedTraining(store, 1, judged));
  }
  EXPECT_EQ(pe_requests, 1);
  fs::remove_all(fs::path(dir).parent_path());
}

}  // namespace
}  // namespace aro
