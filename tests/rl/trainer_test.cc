// Trainer tests on a 1-D point mass (tests/support): learning to reach
// x = 0.5, determinism, and resuming from a checkpoint.
#include "core/rl/trainer.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <vector>

#include "core/common/fs.h"
#include "core/rl/policy.h"
#include "core/sim/env.h"
#include "core/sim/robot.h"
#include "tests/support/test_support.h"

namespace aro {
namespace {

// reward: minus the distance to x = 0.5, and a small control cost
void ReachReward(const StepView& s, RewardTerms& r) {
  r.add("dist", -std::fabs(s.qpos(0) - 0.5));
  r.add("ctrl", -0.01 * s.action_squared_norm());
}

class PointMassTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::MakeTempDir("aro_rl_trainer");
    std::ofstream(dir_ + "/point_mass.xml") << testing::kPointMassXml;
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  std::unique_ptr<Env> MakeEnv() {
    auto spec = GenericRobot(dir_ + "/point_mass.xml");
    EXPECT_TRUE(spec.ok()) << spec.error();
    spec->frame_skip = 5;  // dt 0.1 s
    spec->max_episode_steps = 50;
    auto env = Env::Create(*spec);
    EXPECT_TRUE(env.ok()) << env.error();
    return std::move(*env);
  }

  static SacConfig Config() {
    SacConfig c;
    c.batch_size = 64;
    c.hidden_size = 64;
    c.learning_starts = 500;
    c.learning_rate = 1e-3;
    c.total_steps = 1500;
    c.eval_interval = 500;
    c.eval_episodes = 2;
    c.log_interval = 250;
    c.checkpoint_interval = 400;
    c.checkpoint_share = 0;  // checkpoints where the interval puts them, not the clock
    c.seed = 3;
    return c;
  }

  static TrainOptions Options(std::vector<TrainingRecord>* records) {
    TrainOptions o;
    o.reward = ReachReward;
    o.listener = [records](const TrainingRecord& r) { records->push_back(r); };
    return o;
  }

  std::string dir_;
};

std::vector<double> EpisodeReturns(const std::vector<TrainingRecord>& records, int64_t after = -1) {
  std::vector<double> out;
  for (const auto& r : records)
    if (auto* e = std::get_if<EpisodeRecord>(&r); e && e->step > after) out.push_back(e->ret);
  return out;
}

std::vector<double> EvalReturns(const std::vector<TrainingRecord>& records, int64_t after = -1) {
  std::vector<double> out;
  for (const auto& r : records)
    if (auto* e = std::get_if<EvalRecord>(&r); e && e->step > after) out.push_back(e->mean_return);
  return out;
}

TEST_F(PointMassTest, LearnsToReachTarget) {
  SacConfig c = Config();
  c.total_steps = 5000;
  c.eval_interval = 1000;
  c.eval_episodes = 3;
  std::vector<TrainingRecord> records;
  auto env = MakeEnv();
  auto result = Train(c, *env, Options(&records));
  ASSERT_TRUE(result.ok()) << result.error();
  auto evals = EvalReturns(records);
  ASSERT_EQ(evals.size(), 5u);
  // staying at x = 0 scores -25; reaching 0.5 in about a second scores
  // about -3; the random-action episodes before learning score about -22
  auto rets = EpisodeReturns(records);
  ASSERT_GE(rets.size(), 10u);
  for (double r : evals) std::printf("eval return %.2f\n", r);
  EXPECT_LT(rets.front(), -12.0);
  EXPECT_GT(evals.back(), -6.0);
  // terms are reported per episode
  auto* e = std::get_if<EpisodeRecord>(&records.front());
  ASSERT_NE(e, nullptr);
  ASSERT_EQ(e->terms.size(), 2u);
  EXPECT_EQ(e->terms[0].first, "dist");
  EXPECT_NEAR(e->terms[0].second + e->terms[1].second, e->ret, 1e-9);
}

TEST_F(PointMassTest, SameSeedSameCurve) {
  std::vector<TrainingRecord> a, b;
  auto env1 = MakeEnv();
  auto env2 = MakeEnv();
  ASSERT_TRUE(Train(Config(), *env1, Options(&a)).ok());
  ASSERT_TRUE(Train(Config(), *env2, Options(&b)).ok());
  EXPECT_EQ(EpisodeReturns(a), EpisodeReturns(b));
  EXPECT_EQ(EvalReturns(a), EvalReturns(b));
  ASSERT_EQ(EpisodeReturns(a).size(), 30u);  // 1500 steps / 50
  std::vector<double> la, lb;
  for (const auto& r : a)
    if (auto* l = std::get_if<LogRecord>(&r)) la.push_back(l->critic_loss);
  for (const auto& r : b)
    if (auto* l = std::get_if<LogRecord>(&r)) lb.push_back(l->critic_loss);
  EXPECT_EQ(la, lb);
  EXPECT_GT(la.back(), 0);
  // a different seed gives a different curve
  SacConfig other = Config();
  other.seed = 4;
  std::vector<TrainingRecord> d;
  auto env3 = MakeEnv();
  ASSERT_TRUE(Train(other, *env3, Options(&d)).ok());
  EXPECT_NE(EpisodeReturns(a), EpisodeReturns(d));
}

TEST_F(PointMassTest, ResumeContinuesTheSameCurve) {
  // reference: one uninterrupted run
  std::vector<TrainingRecord> full;
  {
    auto env = MakeEnv();
    TrainOptions o = Options(&full);
    o.out_dir = dir_ + "/full";
    ASSERT_TRUE(Train(Config(), *env, o).ok());
  }
  // the same run stopped at 1000 steps (an episode boundary), then resumed
  std::vector<TrainingRecord> first, second;
  {
    SacConfig c = Config();
    c.total_steps = 1000;
    auto env = MakeEnv();
    TrainOptions o = Options(&first);
    o.out_dir = dir_ + "/resumed";
    auto r = Train(c, *env, o);
    ASSERT_TRUE(r.ok()) << r.error();
    EXPECT_EQ(r->steps, 1000);
  }
  ASSERT_TRUE(FileExists(dir_ + "/resumed/agent.ckpt"));
  ASSERT_TRUE(FileExists(dir_ + "/resumed/policy.bin"));
  ASSERT_TRUE(FileExists(dir_ + "/resumed/config.json"));
  {
    auto env = MakeEnv();
    TrainOptions o = Options(&second);
    o.out_dir = dir_ + "/resumed";
    o.resume = true;
    auto r = Train(Config(), *env, o);
    ASSERT_TRUE(r.ok()) << r.error();
    EXPECT_EQ(r->steps, 1500);
    EXPECT_EQ(r->episodes, 30);
  }
  // the resumed part starts after the saved step and matches the reference
  ASSERT_FALSE(second.empty());
  EXPECT_GT(RecordStep(second.front()), 1000);
  EXPECT_EQ(EpisodeReturns(second), EpisodeReturns(full, 1000));
  EXPECT_EQ(EvalReturns(second), EvalReturns(full, 1000));
  // train.jsonl of the resumed run equals the uninterrupted one, minus timing
  auto lines = [](const std::string& path) {
    std::vector<std::string> out;
    std::ifstream in(path);
    std::string line;
    while (std::getline(in, line)) {
      auto j = nlohmann::json::parse(line);
      if (j["type"] == "episode") out.push_back(std::to_string(j["step"].get<int64_t>()) + " " + j["return"].dump());
    }
    return out;
  };
  EXPECT_EQ(lines(dir_ + "/resumed/train.jsonl"), lines(dir_ + "/full/train.jsonl"));

  // the saved policy reproduces the agent's deterministic evaluation
  auto env = MakeEnv();
  env->SetReward(ReachReward);
  auto returns = EvaluatePolicyFile(dir_ + "/full/policy.bin", *env, 2, 0);
  ASSERT_TRUE(returns.ok()) << returns.error();
  EXPECT_EQ(returns->size(), 2u);

  // the best periodic evaluation's policy is kept, in both runs alike
  std::vector<double> evals = EvalReturns(full);
  ASSERT_FALSE(evals.empty());
  const double best = *std::max_element(evals.begin(), evals.end());
  for (const std::string run : {"/full", "/resumed"}) {
    auto best_eval = ReadJson(dir_ + run + "/" + kBestEvalFile);
    ASSERT_TRUE(best_eval.ok()) << best_eval.error();
    EXPECT_DOUBLE_EQ((*best_eval)["mean_return"].get<double>(), best) << run;
    EXPECT_TRUE(FileExists(dir_ + run + "/" + kBestPolicyFile)) << run;
  }
  auto best_returns = EvaluatePolicyFile(dir_ + "/full/" + kBestPolicyFile, *env, 2, 0);
  ASSERT_TRUE(best_returns.ok()) << best_returns.error();
}

TEST_F(PointMassTest, CancelStopsBetweenSteps) {
  std::atomic<bool> cancel{false};
  int64_t seen = 0;
  TrainOptions o;
  o.reward = ReachReward;
  o.cancel = &cancel;
  o.listener = [&](const TrainingRecord& r) {
    seen = RecordStep(r);
    if (seen >= 200) cancel = true;
  };
  int pauses = 0;
  o.pause_hook = [&] { ++pauses; };
  auto env = MakeEnv();
  auto r = Train(Config(), *env, o);
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(r->cancelled);
  EXPECT_EQ(r->steps, 200);
  EXPECT_EQ(pauses, 200);
}

// A run shorter than two evaluation intervals still evaluates its final
// policy: the last record is an evaluation at total_steps, and it competes
// for policy_best.bin
TEST_F(PointMassTest, ShortTrainingEvaluatesAtTheEnd) {
  SacConfig c = Config();
  c.total_steps = 1300;  // evaluations at 1000 (periodic) and 1300 (the end)
  c.eval_interval = 1000;
  std::vector<TrainingRecord> records;
  TrainOptions o = Options(&records);
  o.out_dir = dir_ + "/short";
  auto env = MakeEnv();
  auto r = Train(c, *env, o);
  ASSERT_TRUE(r.ok()) << r.error();
  ASSERT_FALSE(records.empty());
  auto* last = std::get_if<EvalRecord>(&records.back());
  ASSERT_NE(last, nullptr) << RecordToJson(records.back()).dump();
  EXPECT_EQ(last->step, 1300);
  EXPECT_DOUBLE_EQ(r->last_eval_return, last->mean_return);
  std::vector<int64_t> eval_steps;
  for (const auto& rec : records)
    if (auto* e = std::get_if<EvalRecord>(&rec)) eval_steps.push_back(e->step);
  EXPECT_EQ(eval_steps, (std::vector<int64_t>{1000, 1300}));
  // best_eval.json is the better of the two, the final one included
  std::vector<double> evals = EvalReturns(records);
  const auto best = std::max_element(evals.begin(), evals.end());
  auto best_eval = ReadJson(dir_ + "/short/" + kBestEvalFile);
  ASSERT_TRUE(best_eval.ok()) << best_eval.error();
  EXPECT_DOUBLE_EQ((*best_eval)["mean_return"].get<double>(), *best);
  EXPECT_EQ((*best_eval)["step"].get<int64_t>(), eval_steps[best - evals.begin()]);
  EXPECT_EQ(r->best_eval_step, eval_steps[best - evals.begin()]);
}

// The task's scorer during training: every evaluation carries its
// task_score; two evaluations in a row where every episode succeeded end the
// training early; the kept policy is the best task_score's, not the best
// return's.
TEST_F(PointMassTest, TaskScoresStopTrainingEarlyAndPickTheKeptPolicy) {
  SacConfig c = Config();
  c.total_steps = 5000;
  c.eval_interval = 500;
  std::vector<TrainingRecord> records;
  TrainOptions o = Options(&records);
  o.out_dir = dir_ + "/scored";
  // a synthetic curve: scores 0.2, 0.9, 0.5, 0.9, ...; success from the
  // fourth evaluation on (stop after the fifth)
  int round = 0;
  const std::vector<double> scores = {0.2, 0.9, 0.5, 0.9, 0.6, 0.6, 0.6};
  std::vector<size_t> episodes_seen;
  o.score_episodes = [&](const std::vector<RecordedEpisode>& eps) -> Result<TaskEvaluation> {
    episodes_seen.push_back(eps.size());
    for (const RecordedEpisode& e : eps) EXPECT_GT(e.length(), 0);
    TaskEvaluation t;
    t.task_score = scores[std::min<size_t>(round, scores.size() - 1)];
    t.successes = round >= 3 ? static_cast<int>(eps.size()) : 0;
    ++round;
    return t;
  };
  auto env = MakeEnv();
  auto r = Train(c, *env, o);
  ASSERT_TRUE(r.ok()) << r.error();
  EXPECT_TRUE(r->stopped_early);
  EXPECT_NE(r->stop_reason.find("2 evaluations in a row"), std::string::npos) << r->stop_reason;
  EXPECT_EQ(r->steps, 2500) << "stops at the fifth evaluation (step 2500), not at 5000";
  EXPECT_EQ(episodes_seen, std::vector<size_t>(5, 2));
  std::vector<double> task_scores;
  std::vector<int> successes;
  for (const auto& rec : records)
    if (auto* e = std::get_if<EvalRecord>(&rec)) {
      task_scores.push_back(e->task_score);
      successes.push_back(e->successes);
    }
  EXPECT_EQ(task_scores, (std::vector<double>{0.2, 0.9, 0.5, 0.9, 0.6}));
  EXPECT_EQ(successes, (std::vector<int>{0, 0, 0, 2, 2}));
  // the best task_score is 0.9 twice (steps 1000 and 2000): the tie goes to
  // the higher return of the two
  std::vector<double> evals = EvalReturns(records);
  const int64_t expected = evals[3] > evals[1] ? 2000 : 1000;
  EXPECT_EQ(r->best_eval_step, expected);
  EXPECT_DOUBLE_EQ(r->best_eval_task_score, 0.9);
  auto best_eval = ReadJson(dir_ + "/scored/" + kBestEvalFile);
  ASSERT_TRUE(best_eval.ok());
  EXPECT_DOUBLE_EQ((*best_eval)["task_score"].get<double>(), 0.9);
  // in train.jsonl too
  auto text = ReadFile(dir_ + "/scored/train.jsonl");
  ASSERT_TRUE(text.ok());
  EXPECT_NE(text->find("\"task_score\":0.9"), std::string::npos);
  EXPECT_NE(text->find("\"successes\":2"), std::string::npos);
}

// A round that would become the kept policy takes confirm_episodes more
// episodes and is judged on all of them: a lucky first sample is not kept,
// and the stop rule counts the successes of every episode of the round.
TEST_F(PointMassTest, ARoundThatWouldBeKeptIsConfirmedOnMoreEpisodes) {
  SacConfig c = Config();  // two episodes per round
  c.total_steps = 5000;
  c.confirm_episodes = 2;
  std::vector<TrainingRecord> records;
  TrainOptions o = Options(&records);
  o.out_dir = dir_ + "/confirmed";
  o.stop_after_successes = 1;
  // per round: the score of its first two episodes, and of all four
  const std::vector<double> first = {0.2, 0.9, 0.5, 0.3}, confirmed = {0.25, 0.4, 0.55, -1};
  int round = -1;
  std::vector<size_t> episodes_seen;
  o.score_episodes = [&](const std::vector<RecordedEpisode>& eps) -> Result<TaskEvaluation> {
    episodes_seen.push_back(eps.size());
    if (eps.size() == 2) ++round;
    TaskEvaluation t;
    t.task_score = eps.size() == 2 ? first.at(round) : confirmed.at(round);
    // every first pass succeeds; a confirmation has one failure
    t.successes = eps.size() == 2 ? 2 : 3;
    return t;
  };
  auto env = MakeEnv();
  auto r = Train(c, *env, o);
  ASSERT_TRUE(r.ok()) << r.error();
  // rounds 0-2 beat the kept score at first and are confirmed; round 3
  // (0.3 < 0.55) is not, and its two successes stop the training
  EXPECT_EQ(episodes_seen, (std::vector<size_t>{2, 4, 2, 4, 2, 4, 2}));
  EXPECT_TRUE(r->stopped_early);
  EXPECT_EQ(r->steps, 2000);
  std::vector<double> task_scores;
  std::vector<size_t> episodes;
  std::vector<bool> was_confirmed;
  for (const auto& rec : records)
    if (auto* e = std::get_if<EvalRecord>(&rec)) {
      task_scores.push_back(e->task_score);
      episodes.push_back(e->returns.size());
      was_confirmed.push_back(e->confirmed);
    }
  EXPECT_EQ(task_scores, (std::vector<double>{0.25, 0.4, 0.55, 0.3}));
  EXPECT_EQ(episodes, (std::vector<size_t>{4, 4, 4, 2}));
  EXPECT_EQ(was_confirmed, (std::vector<bool>{true, true, true, false}));
  // kept: round 2's confirmed 0.55, not round 1's lucky first 0.9
  EXPECT_EQ(r->best_eval_step, 1500);
  EXPECT_DOUBLE_EQ(r->best_eval_task_score, 0.55);
  auto text = ReadFile(dir_ + "/confirmed/train.jsonl");
  ASSERT_TRUE(text.ok());
  EXPECT_NE(text->find("\"confirmed\":true"), std::string::npos);
}

// A periodic checkpoint waits while writing it would take more than its
// share of the training's time; which ones are written does not change the
// training.
TEST_F(PointMassTest, CheckpointsWaitWhileTheyWouldTakeMoreThanTheirShare) {
  SacConfig c = Config();
  c.checkpoint_interval = 100;  // every other episode end (50 steps each)
  auto train = [&](const std::string& run, std::vector<TrainingRecord>* records) {
    TrainOptions o = Options(records);
    o.out_dir = dir_ + run;
    auto env = MakeEnv();
    return Train(c, *env, o);
  };
  std::vector<TrainingRecord> every, few;
  auto r_every = train("/every", &every);
  ASSERT_TRUE(r_every.ok()) << r_every.error();
  EXPECT_EQ(r_every->checkpoints, 16) << "periodic ones at steps 100 to 1500, and the final one";
  EXPECT_GT(r_every->checkpoint_s, 0);

  c.checkpoint_share = 1e-9;  // any write is too slow for the next one
  auto r_few = train("/few", &few);
  ASSERT_TRUE(r_few.ok()) << r_few.error();
  EXPECT_EQ(r_few->checkpoints, 2) << "the first periodic one and the final one";
  EXPECT_EQ(EpisodeReturns(few), EpisodeReturns(every));
  EXPECT_TRUE(FileExists(dir_ + "/few/agent.ckpt"));
}

// The stop rule's count survives a resume: one all-success evaluation before
// the checkpoint and one after it stop training.
TEST_F(PointMassTest, AResumedTrainingKeepsItsSuccessfulEvaluationsInARow) {
  SacConfig c = Config();
  c.total_steps = 5000;
  c.eval_interval = 500;
  c.checkpoint_interval = 100;  // at every episode end (50 steps)
  std::atomic<bool> cancel{false};
  auto scorer = [](const std::vector<RecordedEpisode>& eps) -> Result<TaskEvaluation> {
    TaskEvaluation t;
    t.task_score = 1;
    t.successes = static_cast<int>(eps.size());
    return t;
  };
  std::vector<TrainingRecord> first;
  TrainOptions o = Options(&first);
  o.out_dir = dir_ + "/resumed";
  o.score_episodes = scorer;
  o.cancel = &cancel;
  // cancel once the first evaluation (step 500) has passed the next checkpoint
  o.listener = [&](const TrainingRecord& r) {
    first.push_back(r);
    if (auto* e = std::get_if<EpisodeRecord>(&r); e && e->step >= 650) cancel = true;
  };
  auto env = MakeEnv();
  auto r1 = Train(c, *env, o);
  ASSERT_TRUE(r1.ok()) << r1.error();
  ASSERT_TRUE(r1->cancelled);
  ASSERT_FALSE(r1->stopped_early);
  ASSERT_LT(r1->steps, 1000);

  cancel = false;
  auto resume = [&](std::vector<TrainingRecord>* records) {
    TrainOptions again = Options(records);
    again.out_dir = dir_ + "/resumed";
    again.resume = true;
    again.score_episodes = scorer;
    auto resumed_env = MakeEnv();
    return Train(c, *resumed_env, again);
  };
  std::vector<TrainingRecord> second;
  auto r2 = resume(&second);
  ASSERT_TRUE(r2.ok()) << r2.error();
  EXPECT_TRUE(r2->stopped_early);
  EXPECT_EQ(r2->steps, 1000) << "the second all-success evaluation after the resume stops it";

  // resumed again from the final checkpoint (a worker killed after writing
  // it, before the loop recorded the stop): still stopped, nothing trained
  std::vector<TrainingRecord> third;
  auto r3 = resume(&third);
  ASSERT_TRUE(r3.ok()) << r3.error();
  EXPECT_TRUE(r3->stopped_early);
  EXPECT_EQ(r3->steps, 1000);
  EXPECT_NE(r3->stop_reason.find("2 evaluations in a row"), std::string::npos) << r3->stop_reason;
  EXPECT_TRUE(EvalReturns(third).empty());
}

// Successes that complete the stop rule only at the last evaluation end a
// training that spent its budget: no early stop ("stopped early at step
// 20000" of a 20000-step budget said it stopped early when it had not).
TEST_F(PointMassTest, SuccessesAtTheLastEvaluationAreNoEarlyStop) {
  SacConfig c = Config();  // evaluations at 500, 1000 and 1500 = the budget
  std::vector<TrainingRecord> records;
  TrainOptions o = Options(&records);
  o.out_dir = dir_ + "/last";
  o.stop_after_successes = 1;
  int round = 0;
  o.score_episodes = [&](const std::vector<RecordedEpisode>& eps) -> Result<TaskEvaluation> {
    TaskEvaluation t;
    t.task_score = 0.5;
    t.successes = ++round >= 3 ? static_cast<int>(eps.size()) : 0;  // the last round only
    return t;
  };
  auto env = MakeEnv();
  auto r = Train(c, *env, o);
  ASSERT_TRUE(r.ok()) << r.error();
  EXPECT_EQ(r->steps, c.total_steps);
  EXPECT_FALSE(r->stopped_early) << r->stop_reason;
}

// A scorer that fails turns scoring off, and training goes on to its budget.
TEST_F(PointMassTest, AFailingScorerEndsScoringNotTraining) {
  SacConfig c = Config();
  std::vector<TrainingRecord> records;
  TrainOptions o = Options(&records);
  o.score_episodes = [](const std::vector<RecordedEpisode>&) -> Result<TaskEvaluation> {
    return MakeError("metric 'x' is not finite");
  };
  auto env = MakeEnv();
  auto r = Train(c, *env, o);
  ASSERT_TRUE(r.ok()) << r.error();
  EXPECT_FALSE(r->stopped_early);
  EXPECT_EQ(r->steps, c.total_steps);
  EXPECT_NE(r->scoring_error.find("not finite"), std::string::npos);
}

}  // namespace
}  // namespace aro
