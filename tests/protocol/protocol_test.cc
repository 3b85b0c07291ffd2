// The message library: every type survives its own JSON, a type a reader
// does not know is an error that names it, and the JSON keeps the keys the
// other side (older runs' files, the GUI following events.jsonl) reads.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "core/protocol/code_check.h"
#include "core/protocol/smoke_messages.h"
#include "core/protocol/training_records.h"
#include "core/protocol/worker_messages.h"

namespace aro {
namespace {

// a message through its JSON and back, as the channel carries it
WorkerMessage RoundTrip(const WorkerMessage& m) {
  auto back = MessageFromJson(nlohmann::json::parse(MessageToJson(m).dump()));
  EXPECT_TRUE(back.ok()) << back.error();
  return back.ok() ? *back : WorkerMessage(TextMessage{});
}

TEST(ProtocolTest, TrainingRecordsRoundTrip) {
  EpisodeRecord e{1200, 7, 345.5, 210, true, {{"forward", 1.5}, {"ctrl", -0.25}}, 3.5};
  auto back = std::get<EpisodeRecord>(RoundTrip(e));
  EXPECT_EQ(back.step, 1200);
  EXPECT_EQ(back.episode, 7);
  EXPECT_DOUBLE_EQ(back.ret, 345.5);
  EXPECT_EQ(back.length, 210);
  EXPECT_TRUE(back.terminated);
  // terms are a JSON object: by name, not in the order added
  NamedValues sorted = e.terms;
  std::sort(sorted.begin(), sorted.end());
  EXPECT_EQ(back.terms, sorted);

  LogRecord l;
  l.step = 5000;
  l.updates = 4000;
  l.critic_loss = 0.5;
  l.recent_return = std::nan("");  // no episode yet: JSON null, NaN again
  auto log = std::get<LogRecord>(RoundTrip(l));
  EXPECT_EQ(log.updates, 4000);
  EXPECT_DOUBLE_EQ(log.critic_loss, 0.5);
  EXPECT_TRUE(std::isnan(log.recent_return));

  EvalRecord v;
  v.step = 20000;
  v.returns = {10, 20};
  v.lengths = {1000, 999};
  v.mean_return = 15;
  v.terms = {{"forward", 3}};
  v.task_score = 0.75;
  v.successes = 1;
  v.confirmed = true;
  auto eval = std::get<EvalRecord>(RoundTrip(v));
  EXPECT_EQ(eval.returns, v.returns);
  EXPECT_EQ(eval.lengths, v.lengths);
  EXPECT_DOUBLE_EQ(eval.task_score, 0.75);
  EXPECT_EQ(eval.successes, 1);
  EXPECT_TRUE(eval.confirmed);
  // an unscored round says so by leaving the keys out
  EvalRecord unscored;
  const nlohmann::json j = RecordToJson(unscored);
  EXPECT_FALSE(j.contains("task_score")) << j.dump();
  EXPECT_FALSE(j.contains("successes")) << j.dump();
  EXPECT_TRUE(std::isnan(std::get<EvalRecord>(RoundTrip(unscored)).task_score));
}

TEST(ProtocolTest, WorkerMessagesRoundTrip) {
  auto progress = std::get<ProgressMessage>(RoundTrip(ProgressMessage{3000, 10000, 217.5}));
  EXPECT_EQ(progress.step, 3000);
  EXPECT_EQ(progress.total, 10000);
  EXPECT_DOUBLE_EQ(progress.steps_per_s, 217.5);

  WarmStartMessage w;
  w.source_step = 300000;
  w.best_agent = true;
  w.critic_s = 12.5;
  w.steps = 100000;
  w.outcome = {800000, 58.2, 0, 12, 2000, 1e-4, "the buffer does not fit"};
  auto warm = std::get<WarmStartMessage>(RoundTrip(w));
  EXPECT_EQ(warm.source_step, 300000);
  EXPECT_TRUE(warm.best_agent);
  EXPECT_DOUBLE_EQ(warm.critic_s, 12.5);
  EXPECT_EQ(warm.steps, 100000);
  EXPECT_EQ(warm.outcome.transitions, 800000);
  EXPECT_DOUBLE_EQ(warm.outcome.relabel_s, 58.2);
  EXPECT_EQ(warm.outcome.mismatched_obs, 0);
  EXPECT_EQ(warm.outcome.changed_done, 12);
  EXPECT_EQ(warm.outcome.critic_updates, 2000);
  EXPECT_DOUBLE_EQ(warm.outcome.learning_rate, 1e-4);
  EXPECT_EQ(warm.outcome.error, "the buffer does not fit");

  EXPECT_EQ(std::get<StoppedMessage>(RoundTrip(StoppedMessage{4321})).steps, 4321);

  DoneMessage d;
  d.steps = 20000;
  d.wall_s = 93.5;
  d.threads = 2;
  d.checkpoints = 3;
  d.checkpoint_s = 1.25;
  d.stopped_early = EarlyStop{"every episode succeeded in two evaluations", 18000};
  d.scoring_error = "eval.cpp failed";
  auto done = std::get<DoneMessage>(RoundTrip(d));
  EXPECT_EQ(done.steps, 20000);
  EXPECT_DOUBLE_EQ(done.wall_s, 93.5);
  EXPECT_EQ(done.threads, 2);
  EXPECT_EQ(done.checkpoints, 3);
  EXPECT_DOUBLE_EQ(done.checkpoint_s, 1.25);
  ASSERT_TRUE(done.stopped_early.has_value());
  EXPECT_EQ(done.stopped_early->reason, d.stopped_early->reason);
  EXPECT_EQ(done.stopped_early->step, 18000);
  EXPECT_EQ(done.scoring_error, "eval.cpp failed");
  EXPECT_FALSE(std::get<DoneMessage>(RoundTrip(DoneMessage{})).stopped_early.has_value());

  auto error = std::get<ErrorMessage>(RoundTrip(ErrorMessage{"the reward returned NaN", true}));
  EXPECT_EQ(error.message, "the reward returned NaN");
  EXPECT_TRUE(error.nan);
  EXPECT_EQ(std::get<TextMessage>(RoundTrip(TextMessage{"a line"})).text, "a line");
}

TEST(ProtocolTest, EvaluationRequestsAndResultsRoundTrip) {
  const EvaluateRequest request{"hopper", "/run/iter_00/eval.so", {"a.json", "b.json"}};
  const EvaluateRequest back = EvaluateRequest::FromJson(nlohmann::json::parse(request.ToJson().dump()));
  EXPECT_EQ(back.robot, "hopper");
  EXPECT_EQ(back.library, request.library);
  EXPECT_EQ(back.episodes, request.episodes);
  EpisodeMetricsMessage m;
  m.episodes = {{{"task_score", 0.5}, {"return", 100}}, {{"task_score", 1.0}, {"return", 300}}};
  auto result = std::get<EpisodeMetricsMessage>(RoundTrip(m));
  EXPECT_EQ(result.episodes, m.episodes);
}

// what the worker sends and job.json keeps are the same keys
TEST(ProtocolTest, AWarmStartOutcomeWritesTheKeysJobJsonKeeps) {
  nlohmann::json j = nlohmann::json::object();
  WarmStartOutcome{1500, 0.5, 0, 3, 200, 1e-4, ""}.AddTo(&j);
  EXPECT_EQ(j, (nlohmann::json{{"transitions", 1500}, {"relabel_s", 0.5}, {"mismatched_obs", 0},
                               {"changed_done", 3}, {"critic_updates", 200}, {"learning_rate", 1e-4}}));
  EXPECT_EQ(WarmStartOutcome::FromJson(j).critic_updates, 200);
}

TEST(ProtocolTest, TrainingEventsCarryCutsAndMessages) {
  auto cut = TrainingEventFromJson(TrainingEventToJson(CutNotice{"cut: stalled", 0.25}));
  ASSERT_TRUE(cut.ok()) << cut.error();
  EXPECT_EQ(std::get<CutNotice>(*cut).reason, "cut: stalled");
  EXPECT_DOUBLE_EQ(std::get<CutNotice>(*cut).ahead, 0.25);
  EvalRecord v;
  v.step = 9;
  auto eval = TrainingEventFromJson(TrainingEventToJson(WorkerMessage(v)));
  ASSERT_TRUE(eval.ok()) << eval.error();
  EXPECT_EQ(std::get<EvalRecord>(std::get<WorkerMessage>(*eval)).step, 9);
}

TEST(ProtocolTest, UnknownAndMalformedMessagesAreErrorsThatSayWhy) {
  auto unknown = MessageFromJson({{"type", "telemetry"}});
  ASSERT_FALSE(unknown.ok());
  EXPECT_EQ(unknown.error(), "unknown worker message type 'telemetry'");
  EXPECT_FALSE(MessageFromJson(nlohmann::json::array()).ok());
  EXPECT_FALSE(MessageFromJson({{"step", 3}}).ok());
  EXPECT_FALSE(MessageFromJson({{"type", 7}}).ok());
  EXPECT_FALSE(TrainingEventFromJson({{"type", 7}}).ok()) << "a number is no type";
  EXPECT_FALSE(RecordFromJson({{"type", "progress"}}).ok()) << "a progress line is no training record";
  // wrong kinds of values keep the defaults instead of throwing
  auto odd = MessageFromJson({{"type", "done"}, {"steps", "many"}, {"stopped_early", 3}});
  ASSERT_TRUE(odd.ok());
  EXPECT_EQ(std::get<DoneMessage>(*odd).steps, 0);
  EXPECT_FALSE(std::get<DoneMessage>(*odd).stopped_early.has_value());
}

TEST(ProtocolTest, OlderLogsWithTermStatisticsStillRead) {
  auto old = RecordFromJson(
      {{"type", "eval"}, {"step", 10}, {"terms", {{"forward", {{"mean", 2.5}, {"min", 1}}}}}});
  ASSERT_TRUE(old.ok());
  const auto& terms = std::get<EvalRecord>(*old).terms;
  ASSERT_EQ(terms.size(), 1u);
  EXPECT_EQ(terms[0].first, "forward");
  EXPECT_DOUBLE_EQ(terms[0].second, 2.5);
}

TEST(ProtocolTest, CheckStagesAndDiagnosticsRoundTrip) {
  for (CheckStage stage : {CheckStage::kOk, CheckStage::kParse, CheckStage::kScreen,
                           CheckStage::kCompile, CheckStage::kLoad, CheckStage::kRun})
    EXPECT_EQ(ParseCheckStage(CheckStageName(stage)), stage);
  EXPECT_FALSE(ParseCheckStage("linking").has_value());
  const std::vector<CodeDiagnostic> d = {{"reward.cpp", 5, 24, "error", "expected ';'"},
                                         {"", 2, 0, "screen", "#include <fstream>: no file access"}};
  auto back = DiagnosticsFromJson(nlohmann::json::parse(DiagnosticsToJson(d).dump()));
  ASSERT_EQ(back.size(), 2u);
  EXPECT_EQ(back[0].file, "reward.cpp");
  EXPECT_EQ(back[0].line, 5);
  EXPECT_EQ(back[0].column, 24);
  EXPECT_EQ(back[0].severity, "error");
  EXPECT_EQ(back[0].text, "expected ';'");
  EXPECT_EQ(back[1].severity, "screen");
  EXPECT_TRUE(DiagnosticsFromJson(nlohmann::json::object()).empty());
}

// The smoke test's request and each of its child's messages come back as
// they went; a result keeps what it measured beside its outcome, and the
// violation line the seccomp handler writes by hand (core/codegen/sandbox.cc)
// parses as one.
TEST(ProtocolTest, SmokeRequestsAndMessagesRoundTrip) {
  SmokeRequest req;
  req.kind = "eval";
  req.robot = "/abs/cart.xml";
  req.library = "/abs/eval.so";
  req.steps = 50;
  req.episodes = 3;
  req.seed = 9;
  req.reward_call_ms = 5;
  req.eval_call_ms = 7;
  req.episode_files = {"a.json", "b.json"};
  req.unsandboxed = true;
  const SmokeRequest back = SmokeRequest::FromJson(req.ToJson());
  EXPECT_EQ(back.ToJson(), req.ToJson());
  EXPECT_EQ(back.episode_files, req.episode_files);
  EXPECT_TRUE(back.unsandboxed);

  SmokeResultMessage result{false, "run", "metric \"x\" is NaN", {{"episodes", 2}}};
  auto parsed = SmokeMessageFromJson(SmokeMessageToJson(result));
  ASSERT_TRUE(parsed.ok()) << parsed.error();
  const auto* r = std::get_if<SmokeResultMessage>(&*parsed);
  ASSERT_NE(r, nullptr);
  EXPECT_FALSE(r->ok);
  EXPECT_EQ(r->stage, "run");
  EXPECT_EQ(r->message, result.message);
  EXPECT_EQ(r->measured, (nlohmann::json{{"episodes", 2}}));
  for (const SmokeMessage& m :
       {SmokeMessage(SmokeSandboxMessage{{{"seccomp", true}}}), SmokeMessage(SmokeLoadedMessage{}),
        SmokeMessage(SmokeReadyMessage{true, {{"seccomp", true}}}),
        SmokeMessage(ViolationMessage{"socket", "open a network socket"})}) {
    auto again = SmokeMessageFromJson(SmokeMessageToJson(m));
    ASSERT_TRUE(again.ok()) << again.error();
    EXPECT_EQ(again->index(), m.index());
    EXPECT_EQ(SmokeMessageToJson(*again), SmokeMessageToJson(m));
  }
  auto violation = ParseViolation(nlohmann::json::parse(
      R"({"type":"violation","syscall":"socket","message":"tried to open a network socket"})"));
  ASSERT_TRUE(violation.has_value());
  EXPECT_EQ(violation->syscall, "socket");
  EXPECT_FALSE(ParseViolation(nlohmann::json{{"type", "text"}}).has_value());
  EXPECT_FALSE(SmokeMessageFromJson(nlohmann::json{{"type", "explode"}}).ok());
}

}  // namespace
}  // namespace aro
