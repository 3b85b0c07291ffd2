// The run store: every record reads back what was written, every LLM
// setting survives run.json, directories of the current and earlier layout
// open, a newer format is refused, and docs/run-format.md names every file
// and key the store writes.
#include "core/run/run_store.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <set>

#include "core/common/fs.h"
#include "core/common/paths.h"
#include "core/rl/event_file.h"
#include "core/rl/trainer.h"
#include "core/run/run_lock.h"
#include "tests/support/test_support.h"
#include "tests/support/tiny_run.h"

namespace aro {
namespace {

namespace fs = std::filesystem;

class RunStoreTest : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = testing::MakeTempDir("aro_run_store") + "/run"; }
  void TearDown() override { fs::remove_all(fs::path(dir_).parent_path()); }
  std::string dir_;
};

LlmSettings UnusualLlmSettings() { return testing::LlmSettingsAwayFromDefaults(); }

void ExpectSameLlm(const LlmSettings& a, const LlmSettings& b) {
  EXPECT_EQ(a.provider, b.provider);
  EXPECT_EQ(a.base_url, b.base_url);
  EXPECT_EQ(a.model, b.model);
  EXPECT_EQ(a.api_key_env, b.api_key_env);
  EXPECT_EQ(a.temperature, b.temperature);
  EXPECT_EQ(a.max_tokens, b.max_tokens);
  EXPECT_EQ(a.timeout_s, b.timeout_s);
  EXPECT_EQ(a.max_retries, b.max_retries);
  EXPECT_EQ(a.initial_backoff_s, b.initial_backoff_s);
  EXPECT_EQ(a.max_backoff_s, b.max_backoff_s);
  EXPECT_EQ(a.stream, b.stream);
  EXPECT_EQ(a.stream_usage, b.stream_usage);
  EXPECT_EQ(a.price_input_per_mtok, b.price_input_per_mtok);
  EXPECT_EQ(a.price_output_per_mtok, b.price_output_per_mtok);
  EXPECT_EQ(a.transcript, b.transcript);
  EXPECT_EQ(a.prompt_dir, b.prompt_dir);
}

TEST(RecordsTest, LlmSettingsKeepEveryField) {
  LlmSettings s = UnusualLlmSettings();
  ExpectSameLlm(LlmSettingsFromJson(LlmSettingsToJson(s)), s);
  // one key per field: a field added to the struct but not to the visitor
  // would leave its key out (the count is the struct's field count)
  EXPECT_EQ(LlmSettingsToJson(s).size(), 16u);
}

TEST(RecordsTest, StatusNamesRoundTrip) {
  for (auto s : {CandidateStatus::kPending, CandidateStatus::kTraining,
                 CandidateStatus::kInterrupted, CandidateStatus::kTrained,
                 CandidateStatus::kEvaluated, CandidateStatus::kFailed})
    EXPECT_EQ(ParseCandidateStatus(CandidateStatusName(s)), s);
  for (auto s : {RunStatus::kRunning, RunStatus::kSatisfied, RunStatus::kNotSatisfied,
                 RunStatus::kFailed, RunStatus::kCancelled, RunStatus::kStopped})
    EXPECT_EQ(ParseRunStatus(RunStatusName(s)), s);
  EXPECT_FALSE(ParseCandidateStatus("score").has_value());
  EXPECT_TRUE(IsFinal(CandidateStatus::kFailed));
  EXPECT_FALSE(IsFinal(CandidateStatus::kInterrupted));
}

TEST(RecordsTest, RecordsReadBackWhatWasWritten) {
  VerdictRecord v;
  v.satisfied = true;
  v.analysis = "hops";
  v.suggestions = {"a", "b"};
  v.best_candidate = 1;
  v.task_score = 0.75;
  v.reward_reflection = "terms";
  v.wall_s = 3.5;
  v.overridden = true;
  v.pe_satisfied = false;
  v.fresh_start = true;
  EXPECT_EQ(v.ToJson()["fresh_start"], true);
  EXPECT_EQ(VerdictRecord::FromJson(v.ToJson()).ToJson(), v.ToJson());
  EXPECT_TRUE(VerdictRecord::FromJson(v.ToJson()).fresh_start);
  // a verdict written before the key: no fresh start
  EXPECT_FALSE(VerdictRecord::FromJson({{"satisfied", false}}).fresh_start);

  MetricsRecord m;
  m.episodes = {{{"task_score", 0.5}, {"return", 10}}, {{"task_score", 1.0}, {"return", 30}}};
  m.metrics = AggregateMetrics(m.episodes);
  m.reward_terms.checkpoints = {1000, 2000};
  m.reward_terms.terms["forward"] = {0.5, 1.5};
  MetricsRecord back = MetricsRecord::FromJson(m.ToJson());
  EXPECT_EQ(back.ToJson(), m.ToJson());
  EXPECT_DOUBLE_EQ(back.task_score(), 0.75);

  JobRecord job;
  job.robot = "/abs/robot.xml";
  job.steps = 1234;
  job.seed = 99;
  job.sac_overrides = {"batch_size=64"};
  job.policy = JudgedPolicy::kLast;
  EXPECT_EQ(JobRecord::FromJson(job.ToJson()).ToJson(), job.ToJson());

  RunRecord run;
  run.config.robot = "hopper";
  run.config.sac_overrides = {"gamma=0.9"};
  run.config.best_checkpoint = true;
  run.llm = UnusualLlmSettings();
  run.status = RunStatus::kNotSatisfied;
  run.prompt_tokens = 5;
  run.message = "why";
  RunRecord run_back = RunRecord::FromJson(run.ToJson());
  EXPECT_EQ(run_back.ToJson(), run.ToJson());
  ExpectSameLlm(run_back.llm, run.llm);
}

// one description for the status line and the Training panel, from the
// worker's message (the CLI) or job.json (the workbench)
TEST(RecordsTest, AWarmStartDescribesItselfAtEachStage) {
  WarmStartRecord w;
  w.source = "iter_00/cand_01";
  EXPECT_EQ(w.Describe(), "warm-starting from iter_00/cand_01");  // not reported yet
  w.agent_kind = AgentKind::kLast;
  w.outcome.transitions = 300000;
  w.outcome.relabel_s = 20.96;
  EXPECT_EQ(w.Describe(),
            "warm-started from iter_00/cand_01 (its last agent): 300000 transitions relabeled in "
            "21.0 s");
  const nlohmann::json message = {{"type", "warm_start"}, {"source", "iter_00/cand_01"},
                                  {"transitions", 300000}, {"relabel_s", 20.96},
                                  {"critic_updates", 2000}, {"learning_rate", 1e-4},
                                  {"source_step", 300000}};
  EXPECT_EQ(WarmStartRecord::FromJson(message).Describe(),
            "warm-started from iter_00/cand_01: 300000 transitions relabeled in 21.0 s, 2000 "
            "critic-only updates, Adam step 0.0001");
  w.outcome.error = "the replay buffer does not fit this robot";
  EXPECT_EQ(w.Describe(), "no warm start, trains from scratch: the replay buffer does not fit this robot");
}

TEST(RecordsTest, WrongTypesKeepDefaultsInsteadOfThrowing) {
  auto c = CandidateState::FromJson({{"status", 3}, {"task_score", "high"}});
  EXPECT_EQ(c.status, CandidateStatus::kPending);
  EXPECT_EQ(c.task_score, -1);
  auto r = RunRecord::FromJson({{"config", {{"steps", "many"}}}, {"llm", {{"max_retries", "x"}}}});
  EXPECT_EQ(r.config.steps, RunConfig().steps);
  EXPECT_EQ(r.llm.max_retries, LlmSettings().max_retries);
}

TEST_F(RunStoreTest, CreateRefusesAnExistingRunAndOpenRefusesANewerFormat) {
  RunRecord run;
  run.config.robot = "hopper";
  ASSERT_TRUE(RunStore::Create(dir_, run).ok());
  auto again = RunStore::Create(dir_, run);
  ASSERT_FALSE(again.ok());
  EXPECT_NE(again.error().find("aro resume"), std::string::npos) << again.error();

  auto j = ReadJson(dir_ + "/run.json").value();
  j["format"] = kRunFormatVersion + 1;
  ASSERT_TRUE(WriteJsonAtomic(dir_ + "/run.json", j).ok());
  auto opened = RunStore::Open(dir_);
  ASSERT_FALSE(opened.ok());
  EXPECT_NE(opened.error().find("newer"), std::string::npos) << opened.error();

  auto missing = RunStore::Open(dir_ + "/nope");
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.error().find("no readable run.json"), std::string::npos);
}

// the layout the loop wrote before the store existed: hand-written keys, no
// llm object, statuses without time, no eval/policy.json
TEST_F(RunStoreTest, OpensADirectoryOfTheEarlierLayout) {
  ASSERT_TRUE(MakeDirs(dir_ + "/iter_00/cand_00/train").ok());
  ASSERT_TRUE(WriteJsonAtomic(dir_ + "/run.json",
                              {{"format", 1},
                               {"status", "not_satisfied"},
                               {"config", {{"robot", "hopper"}, {"iterations", 2}, {"candidates", 1}}},
                               {"task", "Stand still"},
                               {"wall_s", 12.5}})
                  .ok());
  ASSERT_TRUE(WriteJsonAtomic(dir_ + "/iter_00/cand_00/status.json",
                              {{"status", "evaluated"}, {"reason", ""}, {"task_score", 0.6}})
                  .ok());
  ASSERT_TRUE(WriteJsonAtomic(dir_ + "/iter_00/verdict.json",
                              {{"satisfied", false}, {"analysis", "ok"}, {"suggestions", {"more"}},
                               {"best_candidate", 0}, {"task_score", 0.6}})
                  .ok());
  auto summary = ReadRunSummary(dir_);
  ASSERT_TRUE(summary.ok()) << summary.error();
  EXPECT_EQ(summary->status, RunStatus::kNotSatisfied);
  EXPECT_FALSE(summary->config.best_checkpoint);  // older runs evaluated the last policy
  ASSERT_EQ(summary->iterations.size(), 1u);
  EXPECT_TRUE(summary->iterations[0].judged);
  EXPECT_EQ(summary->best_iteration, 0);
  EXPECT_DOUBLE_EQ(summary->best_score, 0.6);
  EXPECT_EQ(summary->best_policy, RunStore(dir_).paths().cand(0, 0) + "/train/policy.bin");
  EXPECT_EQ(RunStore(dir_).ReadRun()->llm.provider, "rules");
}

TEST_F(RunStoreTest, AcceptedCodeNeedsItsLibraryRecordAndBestFollowsTheRule) {
  RunRecord run;
  run.config.candidates = 2;
  auto store = RunStore::Create(dir_, run);
  ASSERT_TRUE(store.ok());
  EXPECT_FALSE(store->ReadAccepted(CodeKind::kReward, 0, 0).has_value());
  ASSERT_TRUE(MakeDirs(store->paths().cand(0, 0)).ok());
  ASSERT_TRUE(WriteFileAtomic(store->paths().reward(0, 0), "code").ok());
  EXPECT_FALSE(store->ReadAccepted(CodeKind::kReward, 0, 0).has_value());  // no reward.json yet
  ASSERT_TRUE(store->WriteAccepted(CodeKind::kReward, 0, 0, {"code", "/x.so"}).ok());
  auto accepted = store->ReadAccepted(CodeKind::kReward, 0, 0);
  ASSERT_TRUE(accepted.has_value());
  EXPECT_EQ(accepted->library, "/x.so");

  CandidateState evaluated;
  evaluated.status = CandidateStatus::kEvaluated;
  evaluated.task_score = 0.4;
  ASSERT_TRUE(store->WriteCandidate(0, 0, evaluated).ok());
  evaluated.task_score = 0.9;
  ASSERT_TRUE(store->WriteCandidate(0, 1, evaluated).ok());
  IterationSummary it = store->SummarizeIteration(0, 2);
  EXPECT_EQ(it.best_candidate, 1);
  ASSERT_TRUE(store->WriteBest({it}).ok());
  auto best = store->ReadBest();
  ASSERT_TRUE(best.has_value());
  EXPECT_EQ(best->candidate, 1);
  EXPECT_EQ(best->dir, "iter_00/cand_01");
  EXPECT_EQ(best->policy, "iter_00/cand_01/train/policy.bin");
}

// Two candidates at a saturated task_score: the one the physics facts show
// less upside down and less fallen is the best (the issue's half_cheetah
// tie went to the one that fell more); without facts the first stays best.
TEST_F(RunStoreTest, ATieAtTheSameScoreGoesToTheBetterPosture) {
  RunRecord run;
  run.config.candidates = 3;
  auto store = RunStore::Create(dir_, run);
  ASSERT_TRUE(store.ok()) << store.error();
  CandidateState evaluated;
  evaluated.status = CandidateStatus::kEvaluated;
  evaluated.task_score = 1.0;
  for (int c = 0; c < 3; ++c) ASSERT_TRUE(store->WriteCandidate(0, c, evaluated).ok());
  EXPECT_EQ(store->SummarizeIteration(0, 3).best_candidate, 0);
  for (int c = 0; c < 3; ++c) {
    MetricsRecord metrics;
    PhysicsFacts facts;
    facts.episodes = 10;
    facts.upside_down_fraction = c == 1 ? 0.1 : 0.8;
    facts.fallen_episodes = c == 2 ? 10 : 6;
    metrics.physics_facts = facts;
    ASSERT_TRUE(store->WriteMetrics(0, c, metrics).ok());
  }
  IterationSummary it = store->SummarizeIteration(0, 3);
  EXPECT_EQ(it.best_candidate, 1);
  EXPECT_DOUBLE_EQ(it.best_score, 1.0);
  // a higher score still wins over a better posture
  evaluated.task_score = 1.0 + 1e-6;
  ASSERT_TRUE(store->WriteCandidate(0, 2, evaluated).ok());
  EXPECT_EQ(store->SummarizeIteration(0, 3).best_candidate, 2);
}

// The summary (aro report, the bench table) names the candidate best.json
// does: an iteration evaluated but not yet judged (a run stopped before its
// verdict) does not count once an earlier one was judged.
TEST_F(RunStoreTest, TheSummarysBestIsAmongTheJudgedIterations) {
  RunRecord run;
  run.config.iterations = 3;
  run.config.candidates = 1;
  auto store = RunStore::Create(dir_, run);
  ASSERT_TRUE(store.ok());
  CandidateState evaluated;
  evaluated.status = CandidateStatus::kEvaluated;
  evaluated.task_score = 0.9;
  ASSERT_TRUE(store->WriteCandidate(0, 0, evaluated).ok());  // no verdict yet
  auto summary = store->Summarize();
  ASSERT_TRUE(summary.ok()) << summary.error();
  EXPECT_EQ(summary->best_iteration, 0) << "before any verdict: the best so far";

  ASSERT_TRUE(store->WriteVerdict(0, VerdictRecord{}).ok());
  evaluated.task_score = 0.4;
  ASSERT_TRUE(store->WriteCandidate(0, 0, evaluated).ok());
  evaluated.task_score = 0.95;
  ASSERT_TRUE(store->WriteCandidate(1, 0, evaluated).ok());  // iteration 1: not judged
  summary = store->Summarize();
  ASSERT_TRUE(summary.ok()) << summary.error();
  ASSERT_EQ(summary->iterations.size(), 2u);
  EXPECT_EQ(summary->best_iteration, 0);
  EXPECT_DOUBLE_EQ(summary->best_score, 0.4);
  std::vector<IterationSummary> finished{summary->iterations[0]};
  ASSERT_TRUE(store->WriteBest(finished).ok());
  EXPECT_EQ(store->ReadBest()->iteration, summary->best_iteration);
}

TEST_F(RunStoreTest, EventsReadBackInOrder) {
  auto store = RunStore::Create(dir_, RunRecord());
  ASSERT_TRUE(store.ok());
  for (int i = 0; i < 3; ++i) {
    Event e;
    e.seq = i + 1;
    e.type = i == 0 ? EventType::kRunStarted : EventType::kCandidateStatus;
    e.iteration = i;
    e.data = {{"status", "trained"}};
    ASSERT_TRUE(store->AppendEvent(e).ok());
  }
  ASSERT_TRUE(AppendLine(store->paths().events(), "{not json").ok());  // a torn line
  auto events = store->ReadEvents();
  ASSERT_EQ(events.size(), 3u);
  EXPECT_EQ(events[0].type, EventType::kRunStarted);
  EXPECT_EQ(events[2].iteration, 2);
  EXPECT_EQ(events[2].data.value("status", ""), "trained");
}

// docs/run-format.md must name every file and every key the store writes
TEST(RunFormatDocTest, NamesEveryFileAndKey) {
  auto doc = ReadFile(std::string(ARO_SOURCE_DIR) + "/docs/run-format.md");
  ASSERT_TRUE(doc.ok()) << doc.error();
  std::set<std::string> keys;
  auto add_keys = [&](const nlohmann::json& j) {
    for (auto& [k, v] : j.items()) keys.insert(k);
  };
  VerdictRecord verdict;
  verdict.overridden = true;
  add_keys(verdict.ToJson());
  add_keys(CandidateState{CandidateStatus::kEvaluated, "", 0.5, "t"}.ToJson());
  add_keys(CheckRecord().ToJson());
  add_keys(JobRecord().ToJson());
  add_keys(EvaluatedPolicyRecord().ToJson());
  add_keys(BestRecord().ToJson());
  add_keys(SuggestionsRecord().ToJson());
  MetricsRecord m;
  m.episodes = {{{"task_score", 1}}};
  m.metrics = AggregateMetrics(m.episodes);
  add_keys(m.ToJson());
  add_keys(m.MetricsJson()["task_score"]);
  add_keys(m.reward_terms.ToJson());
  RunRecord run;
  run.updated = "t";
  run.message = "m";
  add_keys(run.ToJson());
  for (CommandType type : {CommandType::kReplaceReward, CommandType::kEditSuggestions,
                           CommandType::kOverrideVerdict})
    add_keys(Command{type}.ToJson());
  CommandAck ack;
  ack.reason = "r";
  add_keys(ack.ToJson());
  for (CommandType type : {CommandType::kPause, CommandType::kResume, CommandType::kCancel,
                           CommandType::kReplaceReward, CommandType::kEditTask,
                           CommandType::kEditSuggestions, CommandType::kOverrideVerdict})
    EXPECT_NE(doc->find(std::string("`") + CommandTypeName(type) + "`"), std::string::npos)
        << "undocumented command: " << CommandTypeName(type);
  for (EventType type : {EventType::kCommandTaken, EventType::kCommandRefused})
    EXPECT_NE(doc->find(EventTypeName(type)), std::string::npos) << EventTypeName(type);
  add_keys(run.config.ToJson());
  add_keys(run.config.slurm.ToJson());
  add_keys(LlmSettingsToJson(LlmSettings()));
  for (const auto& k : keys) EXPECT_NE(doc->find(k), std::string::npos) << "undocumented key: " << k;
  for (const char* name : {"status", "reason", "task_score"})
    EXPECT_NE(doc->find(name), std::string::npos);
  for (auto s : {CandidateStatus::kPending, CandidateStatus::kTraining,
                 CandidateStatus::kInterrupted, CandidateStatus::kTrained,
                 CandidateStatus::kEvaluated, CandidateStatus::kFailed})
    EXPECT_NE(doc->find(CandidateStatusName(s)), std::string::npos) << CandidateStatusName(s);

  // every file name the paths build
  RunPaths paths("RUN");
  CandidatePaths cand = paths.candidate(0, 0);
  for (const std::string& path :
       {paths.run_json(), paths.transcript(), paths.events(), paths.best(), paths.root() + "/lock",
        paths.commands(),
        paths.env_description(0), paths.eval_code(0), paths.eval_library(0), paths.verdict(0),
        cand.reward(), cand.reward_library(), cand.job(), cand.train_log(), cand.episode(0),
        cand.evaluated_policy(), cand.metrics(), cand.status(), cand.video(), cand.keyframes(),
        cand.worker_stderr()}) {
    std::string name = fs::path(path).filename().string();
    EXPECT_NE(doc->find(name), std::string::npos) << "undocumented file: " << name;
  }
  // and every file the trainer writes into train/
  for (const char* name : {kConfigFile, kRecordsFile, kPolicyFile, kBestPolicyFile, kBestEvalFile,
                           kAgentFile, kEventFilePrefix})
    EXPECT_NE(doc->find(name), std::string::npos) << "undocumented file: " << name;
}

}  // namespace
}  // namespace aro

namespace aro {
namespace {

TEST_F(RunStoreTest, OneProcessHoldsARunAndADeadHolderLeavesNoLock) {
  ASSERT_TRUE(RunStore::Create(dir_, RunRecord()).ok());
  EXPECT_FALSE(RunLock::Holder(dir_).has_value());
  {
    auto first = RunLock::Acquire(dir_, "aro run --out x");
    ASSERT_TRUE(first.ok()) << first.error();
    auto holder = RunLock::Holder(dir_);
    ASSERT_TRUE(holder.has_value());
    EXPECT_EQ(holder->pid, getpid());
    EXPECT_EQ(holder->command, "aro run --out x");
    auto second = RunLock::Acquire(dir_, "aro resume x");
    ASSERT_FALSE(second.ok());
    EXPECT_EQ(second.code(), ErrorCode::kBusy);
    EXPECT_NE(second.error().find("pid " + std::to_string(getpid())), std::string::npos)
        << second.error();
    EXPECT_NE(second.error().find("aro run --out x"), std::string::npos) << second.error();
  }
  EXPECT_FALSE(RunLock::Holder(dir_).has_value());  // released with its owner
  // a holder killed with SIGKILL: the kernel drops its lock
  pid_t child = fork();
  if (child == 0) {
    auto held = RunLock::Acquire(dir_, "child");
    if (!held.ok()) _exit(1);
    pause();
    _exit(0);
  }
  bool held = false;
  for (int i = 0; i < 200 && !held; ++i) {
    held = RunLock::Holder(dir_).has_value();
    if (!held) usleep(10000);
  }
  ASSERT_TRUE(held);
  EXPECT_EQ(RunLock::Holder(dir_)->pid, child);
  kill(child, SIGKILL);
  waitpid(child, nullptr, 0);
  EXPECT_FALSE(RunLock::Holder(dir_).has_value());
  EXPECT_TRUE(RunLock::Acquire(dir_, "after").ok());
}

TEST_F(RunStoreTest, ARunningRunWithoutItsProcessReadsAsStopped) {
  RunRecord run;
  run.status = RunStatus::kRunning;
  auto store = RunStore::Create(dir_, run);
  ASSERT_TRUE(store.ok());
  {
    auto lock = RunLock::Acquire(dir_, "aro run");
    ASSERT_TRUE(lock.ok());
    EXPECT_EQ(store->Summarize()->status, RunStatus::kRunning);
  }
  auto summary = store->Summarize();
  ASSERT_TRUE(summary.ok());
  EXPECT_EQ(summary->status, RunStatus::kStopped);
  EXPECT_NE(summary->message.find("aro resume"), std::string::npos) << summary->message;
  EXPECT_EQ(store->ReadRun()->status, RunStatus::kRunning);  // the file is left as it is
}

TEST(RecordsTest, CommandsRoundTripAndAnEditNeedsItsContent) {
  Command c{CommandType::kEditSuggestions};
  c.lines = {"a", "b"};
  c.flag = true;  // in place of the judge's
  c.id = "abc";
  c.origin = "test";
  c.time = "t";
  auto back = Command::FromJson(c.ToJson());
  ASSERT_TRUE(back.has_value());
  EXPECT_EQ(back->type, CommandType::kEditSuggestions);
  EXPECT_EQ(back->lines, c.lines);
  EXPECT_TRUE(back->flag);
  EXPECT_EQ(back->id, "abc");
  EXPECT_EQ(back->origin, "test");
  Command v{CommandType::kOverrideVerdict};
  v.flag = true;
  EXPECT_TRUE(Command::FromJson(v.ToJson())->flag);
  // a verdict without its answer, a task without text: no command
  EXPECT_FALSE(Command::FromJson({{"type", "verdict"}}).has_value());
  EXPECT_FALSE(Command::FromJson({{"type", "task"}}).has_value());
  EXPECT_FALSE(Command::FromJson({{"type", "explode"}}).has_value());
  EXPECT_FALSE(Command::FromJson(nlohmann::json::array()).has_value());
  CommandAck ack{"abc", "pause", false, "already paused", 42};
  CommandAck ack_back = CommandAck::FromJson(ack.ToJson());
  EXPECT_EQ(ack_back.id, "abc");
  EXPECT_FALSE(ack_back.taken);
  EXPECT_EQ(ack_back.reason, "already paused");
  EXPECT_EQ(ack_back.offset, 42u);
}

// senders in several processes at once: every line whole, every id unique;
// a line still being written waits for its newline; the drained offset is
// the end of the last acknowledged line
TEST_F(RunStoreTest, CommandsAppendWholeLinesAndDrainFromAnOffset) {
  auto store = RunStore::Create(dir_, RunRecord());
  ASSERT_TRUE(store.ok());
  constexpr int kSenders = 4, kEach = 40;
  // the parent's id generator is in use before it forks: children must not repeat it
  Command first{CommandType::kCancel};
  ASSERT_TRUE(store->AppendCommand(first).ok());
  const uint64_t start = store->CommandsSize();
  std::vector<pid_t> children;
  for (int k = 0; k < kSenders; ++k) {
    pid_t child = fork();
    if (child == 0) {
      Command c{CommandType::kReplaceReward};
      c.text = std::string(3000, static_cast<char>('a' + k));  // long lines tear first
      for (int i = 0; i < kEach; ++i)
        if (!store->AppendCommand(c).ok()) _exit(1);
      _exit(0);
    }
    children.push_back(child);
  }
  for (pid_t child : children) {
    int status = 0;
    waitpid(child, &status, 0);
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  }
  auto lines = store->ReadCommands(start);
  ASSERT_EQ(lines.size(), static_cast<size_t>(kSenders * kEach));
  std::set<std::string> ids{store->ReadCommands(0).front().id};
  uint64_t last_end = start;
  for (const QueuedCommand& q : lines) {
    ASSERT_TRUE(q.command.has_value()) << q.error;
    EXPECT_EQ(q.command->text.size(), 3000u);
    EXPECT_EQ(q.command->text.find_first_not_of(q.command->text[0]), std::string::npos);
    ids.insert(q.id);
    EXPECT_GT(q.end, last_end);
    last_end = q.end;
  }
  EXPECT_EQ(ids.size(), lines.size() + 1);
  EXPECT_EQ(last_end, store->CommandsSize());

  // half a line: not read until its newline arrives
  {
    std::ofstream out(store->paths().commands(), std::ios::app);
    out << R"({"id":"half","type":"pau)";
  }
  EXPECT_TRUE(store->ReadCommands(last_end).empty());
  {
    std::ofstream out(store->paths().commands(), std::ios::app);
    out << "se\"}\n{oops\n";
  }
  auto more = store->ReadCommands(last_end);
  ASSERT_EQ(more.size(), 2u);
  ASSERT_TRUE(more[0].command.has_value());
  EXPECT_EQ(more[0].command->type, CommandType::kPause);
  EXPECT_EQ(more[0].id, "half");
  EXPECT_FALSE(more[1].command.has_value());
  EXPECT_NE(more[1].error.find("not a JSON object"), std::string::npos) << more[1].error;

  EXPECT_EQ(store->DrainedCommandOffset(), 0u);
  Event taken;
  taken.type = EventType::kCommandTaken;
  taken.data = CommandAck{"half", "pause", true, "", more[0].end}.ToJson();
  ASSERT_TRUE(store->AppendEvent(taken).ok());
  EXPECT_EQ(store->DrainedCommandOffset(), more[0].end);
  ASSERT_EQ(store->ReadCommands(store->DrainedCommandOffset()).size(), 1u);
  uint64_t end = 0;
  auto events = store->ReadEventsFrom(0, &end);
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(end, store->EventsSize());
  EXPECT_TRUE(store->ReadEventsFrom(end, &end).empty());
}

}  // namespace
}  // namespace aro
