#include "tests/support/fixture_run.h"

#include <cmath>
#include <memory>
#include <nlohmann/json.hpp>

#include "core/common/fs.h"
#include "core/llm/transcript.h"
#include "core/loop/events.h"
#include "core/loop/loop.h"
#include "core/run/run_store.h"
#include "core/protocol/training_records.h"
#include "core/sim/env.h"
#include "core/sim/episode.h"
#include "core/sim/rollout.h"
#include "core/video/image.h"

namespace aro::testing {

const char* const kFixtureRewardA = R"(#include "aro_api.h"
// forward progress with a healthy bonus
extern "C" void aro_reward(const aro::StepView& s, aro::RewardTerms& r) {
  r.add("forward", (s.qpos(0) - s.qpos_before(0)) / s.dt());
  r.add("healthy", 1.0);
  r.add("ctrl", -0.001 * s.action_squared_norm());
}
)";

const char* const kFixtureRewardB = R"(#include "aro_api.h"
// forward progress with a healthy bonus
extern "C" void aro_reward(const aro::StepView& s, aro::RewardTerms& r) {
  r.add("forward", 1.5 * (s.qpos(0) - s.qpos_before(0)) / s.dt());
  r.add("healthy", 0.5);
  r.add("ctrl", -0.001 * s.action_squared_norm());
  r.add("upright", -0.1 * s.qpos(2) * s.qpos(2));
}
)";

const char* const kFixtureBrokenReward = R"(#include "aro_api.h"
extern "C" void aro_reward(const aro::StepView& s, aro::RewardTerms& r) {
  double v = (s.qpos(0) - s.qpos_before(0)) / s.dt();
  r.add("forward", v);
  r.add("healthy", 1.0)
}
)";

const char* const kFixtureEvalCode = R"(#include "aro_api.h"
extern "C" void aro_evaluate(const aro::Episode& e, aro::Metrics& m) {
  m.set("task_score", e.length() / 1000.0);
}
)";

namespace {

Status WriteTranscript(const RunPaths& paths) {
  auto entry = [](const std::string& module, int it, int cand, int attempt, const std::string& user,
                  const std::string& reply, const std::string& error) {
    TranscriptEntry e;
    e.time = "2024-05-01T12:00:00Z";
    e.tag = RequestTag{ParseLlmModule(module).value_or(LlmModule::kPing), it, cand, attempt, 0};
    e.provider = "rules";
    e.model = "rules-v1";
    e.messages = nlohmann::json::array(
        {{{"role", "system"}, {"content", "You write reward functions in C++."}},
         {{"role", "user"}, {"content", user}}});
    e.reply = reply;
    e.prompt_tokens = 800 + 10 * attempt;
    e.completion_tokens = error.empty() ? 200 : 0;
    e.latency_s = 1.25;
    e.error = error;
    return e;
  };
  TranscriptEntry entries[] = {
      entry("ee", 0, 0, 0, "Describe the hopper for the task: hop forward.",
            "The hopper has 3 actuated joints...", ""),
      entry("rfg", 0, 0, 0, "Write a reward for: hop forward.",
            std::string("```cpp\n") + kFixtureRewardA + "```", ""),
      entry("rfg", 0, 1, 0, "Write a reward for: hop forward.",
            std::string("```cpp\n") + kFixtureBrokenReward + "```", ""),
      entry("rfg", 0, 1, 1, "Your code failed to compile: ...", "", "provider error: timeout"),
      entry("pe", 0, 0, 0, "Judge this policy.",
            "Not yet: it falls after 50 steps. Suggest a posture term.", ""),
      entry("rfg", 1, 0, 0, "Write a reward, with suggestions.",
            std::string("```cpp\n") + kFixtureRewardB + "```", ""),
  };
  TranscriptWriter writer(paths.transcript());
  for (const auto& e : entries)
    if (Status s = writer.Append(e); !s.ok()) return s;
  return Status::Ok();
}

Status WriteTraining(const std::string& train_dir, int episodes, bool with_eval) {
  if (Status s = MakeDirs(train_dir); !s.ok()) return s;
  std::string path = train_dir + "/train.jsonl";
  for (int k = 0; k < episodes; ++k) {
    EpisodeRecord e;
    e.step = 200 * (k + 1);
    e.episode = k;
    e.ret = 10.0 + 5.0 * k + 3.0 * std::sin(k);
    e.length = 40 + 3 * k;
    e.terms = {{"forward", 0.5 * k}, {"healthy", 1.0 * e.length}, {"ctrl", -0.01 * k}};
    e.wall_s = 0.1 * k;
    if (Status s = AppendLine(path, RecordToJson(e).dump()); !s.ok()) return s;
    if (k % 4 == 3) {
      LogRecord l;
      l.step = e.step;
      l.updates = e.step - 100;
      l.critic_loss = 5.0 / (k + 1);
      l.actor_loss = -1.0 - 0.2 * k;
      l.ent_coef = 0.2 * std::exp(-0.1 * k);
      l.entropy = 2.0 - 0.05 * k;
      l.env_steps_per_s = 150 + k;
      l.recent_return = e.ret;
      if (Status s = AppendLine(path, RecordToJson(l).dump()); !s.ok()) return s;
    }
    if (with_eval && k % 10 == 9) {
      EvalRecord ev;
      ev.step = e.step;
      ev.returns = {e.ret, e.ret + 1};
      ev.lengths = {e.length, e.length};
      ev.mean_return = e.ret + 0.5;
      ev.std_return = 0.5;
      ev.mean_length = e.length;
      ev.terms = {{"forward", 0.5 * k}};
      if (Status s = AppendLine(path, RecordToJson(ev).dump()); !s.ok()) return s;
    }
  }
  return Status::Ok();
}

Result<RecordedEpisode> ZeroActionEpisode(int steps) {
  auto env = Env::Create("hopper");
  if (!env.ok()) return MakeError(env.error());
  EpisodeRecorder recorder;
  RolloutLimits limits;
  limits.max_steps = steps;
  Rollout(**env, ZeroActions((*env)->act_dim()), /*seed=*/7, &recorder, limits);
  return recorder.TakeEpisode();
}

Image Keyframes() {
  // six 80x60 tiles of different colours, so the strip is not blank
  Image img;
  img.width = 480;
  img.height = 60;
  img.rgb.resize(static_cast<size_t>(img.width) * img.height * 3);
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      int tile = x / 80;
      uint8_t* p = &img.rgb[(static_cast<size_t>(y) * img.width + x) * 3];
      p[0] = static_cast<uint8_t>(40 * tile + y);
      p[1] = static_cast<uint8_t>(200 - 30 * tile);
      p[2] = static_cast<uint8_t>((x % 80) * 3);
    }
  return img;
}

// a candidate's status.json (through the store, as the loop writes it)
Status SetStatus(const RunStore& store, int it, int c, CandidateStatus status,
                 const std::string& reason = "", double score = -1) {
  CandidateState state;
  state.status = status;
  state.reason = reason;
  state.task_score = score;
  state.time = "2024-05-01T12:00:00Z";
  return store.WriteCandidate(it, c, state);
}

// an attempt folder with its code and check, as the loop writes them
Status WriteAttempt(const RunStore& store, CodeKind kind, int it, int c, int a,
                    const std::string& code, const CheckRecord& check) {
  const std::string dir = store.AttemptDir(kind, it, c, a);
  if (Status s = store.WriteAttemptCode(dir, kind, code); !s.ok()) return s;
  return store.WriteAttemptCheck(dir, check);
}

Status WriteEvents(const RunStore& store, const std::string& task) {
  // events a batch process would have written
  std::vector<Event> events(3);
  events[0].type = EventType::kRunStarted;
  events[0].text = task;
  events[1].type = EventType::kStageStarted;
  events[1].iteration = 1;
  events[1].stage = "train";
  events[2].type = EventType::kCandidateStatus;
  events[2].iteration = 1;
  events[2].candidate = 0;
  CandidateState training;
  training.status = CandidateStatus::kTraining;
  events[2].data = training.ToJson();
  for (size_t i = 0; i < events.size(); ++i) {
    events[i].seq = i + 1;
    events[i].time = 1.5 * i;
    if (Status s = store.AppendEvent(events[i]); !s.ok()) return s;
  }
  return Status::Ok();
}

MetricsRecord FixtureMetrics() {
  MetricsRecord m;
  m.episodes = {{{"task_score", 0.42}}};
  m.metrics["task_score"] = {0.42, 0.05, 0.37, 0.47, 1};
  m.metrics["forward_velocity"] = {0.8, 0.1, 0.7, 0.9, 1};
  m.metrics["episode_length"] = {48, 0, 48, 48, 1};
  m.reward_terms.checkpoints = {2000, 4000};
  m.reward_terms.terms["forward"] = {1.0, 2.0};
  return m;
}

// iteration 0: evaluated candidate 0, failed candidate 1, a verdict
Status WriteIteration0(const RunStore& store) {
  const RunPaths& paths = store.paths();
  CheckRecord ok{true, CheckStage::kOk, "OK", ""};
  Status s = store.WriteEnvDescription(0, "# Hopper\nA one-legged robot with 3 actuators.\n");
  if (s.ok()) s = WriteAttempt(store, CodeKind::kEval, 0, -1, 0, kFixtureEvalCode, ok);
  if (s.ok()) s = store.WriteAccepted(CodeKind::kEval, 0, -1, {kFixtureEvalCode, ""});
  if (s.ok()) s = WriteAttempt(store, CodeKind::kReward, 0, 0, 0, kFixtureRewardA, ok);
  if (s.ok()) s = store.WriteAccepted(CodeKind::kReward, 0, 0, {kFixtureRewardA, ""});
  if (s.ok()) s = SetStatus(store, 0, 0, CandidateStatus::kEvaluated, "", 0.42);
  if (s.ok()) s = store.WriteMetrics(0, 0, FixtureMetrics());
  if (s.ok()) s = WriteTraining(paths.train_dir(0, 0), 20, /*with_eval=*/true);
  if (!s.ok()) return s;
  auto episode = ZeroActionEpisode(50);
  if (!episode.ok()) return Status(MakeError(episode.error()));
  if (Status t = MakeDirs(paths.eval_dir(0, 0)); !t.ok()) return t;
  if (Status t = SaveEpisode(paths.episode(0, 0, 0), *episode); !t.ok()) return t;
  if (Status t = WritePng(paths.keyframes(0, 0), Keyframes()); !t.ok()) return t;

  // the failed compile, with its diagnostic, as the loop records it
  CheckRecord check;
  check.stage = CheckStage::kCompile;
  check.message = "reward.cpp:5:24: error: expected ';' before '}' token";
  check.diagnostics = {
      {"reward.cpp", kFixtureErrorLine, 24, "error", "expected ';' before '}' token"}};
  s = WriteAttempt(store, CodeKind::kReward, 0, 1, 0, kFixtureBrokenReward, check);
  if (s.ok())
    s = SetStatus(store, 0, 1, CandidateStatus::kFailed, "rfg failed after 1 attempt: compile");
  VerdictRecord verdict;
  verdict.analysis = "The hopper stands, then falls forward after 50 steps.";
  verdict.suggestions = {"Reward an upright torso.", "Lower the healthy bonus."};
  verdict.best_candidate = 0;
  verdict.task_score = 0.42;
  verdict.wall_s = 12.5;
  if (s.ok()) s = store.WriteVerdict(0, verdict);
  return s;
}

// iteration 1: candidate 0 training, candidate 1 pending
Status WriteIteration1(const RunStore& store) {
  const RunPaths& paths = store.paths();
  Status s = store.WriteEnvDescription(1, "# Hopper\nA one-legged robot with 3 actuators.\n");
  if (s.ok()) s = store.WriteAttemptCode(store.AttemptDir(CodeKind::kReward, 1, 0, 0),
                                         CodeKind::kReward, kFixtureRewardB);
  if (s.ok()) s = store.WriteAccepted(CodeKind::kReward, 1, 0, {kFixtureRewardB, ""});
  if (s.ok()) s = SetStatus(store, 1, 0, CandidateStatus::kTraining);
  if (s.ok()) s = MakeDirs(paths.cand(1, 1));
  if (!s.ok()) return s;
  return WriteTraining(paths.train_dir(1, 0), 5, /*with_eval=*/false);
}

}  // namespace

Status WriteFixtureRun(const std::string& run_dir) {
  RunRecord run;
  run.config.robot = "hopper";
  run.config.task = "Hop forward as fast as possible without falling.";
  run.config.iterations = 2;
  run.config.candidates = 2;
  run.config.steps = 4000;
  run.config.eval_episodes = 1;
  run.robot = run.config.robot;
  run.task = run.config.task;
  run.prompt_tokens = 4810;
  run.completion_tokens = 1000;
  run.created = "2024-05-01T12:00:00Z";
  auto store = RunStore::Create(run_dir, run);
  if (!store.ok()) return Status(MakeError(store.error()));
  if (Status s = WriteTranscript(store->paths()); !s.ok()) return s;
  if (Status s = WriteEvents(*store, run.task); !s.ok()) return s;
  if (Status s = WriteIteration0(*store); !s.ok()) return s;
  return WriteIteration1(*store);
}

}  // namespace aro::testing
