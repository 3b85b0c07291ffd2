#include "core/loop/cut_rule.h"

#include <gtest/gtest.h>

#include <vector>

namespace aro {
namespace {

// a candidate with evaluations every `every` steps and these task scores
CandidateCurve Curve(int candidate, int64_t budget, int64_t every, const std::vector<double>& scores) {
  CandidateCurve c;
  c.candidate = candidate;
  c.budget = budget;
  for (size_t i = 0; i < scores.size(); ++i) c.Add(static_cast<int64_t>(i + 1) * every, scores[i]);
  return c;
}

TEST(CutRuleTest, AStalledCandidateBehindAClearLeaderIsCut) {
  CutRule rule;  // patience 0.3, margin 0.2
  // candidate 0 peaked at step 2000 and is stale for 3000 of 10000 steps
  std::vector<CandidateCurve> curves{Curve(0, 10000, 1000, {0.1, 0.3, 0.25, 0.28, 0.3}),
                                     Curve(1, 10000, 1000, {0.2, 0.4, 0.5, 0.6, 0.7})};
  auto cut = FindCandidateToCut(curves, rule);
  ASSERT_TRUE(cut.has_value());
  EXPECT_EQ(cut->candidate, 0);
  EXPECT_EQ(cut->ahead, 1);
  EXPECT_NE(cut->reason.find("3000 steps"), std::string::npos) << cut->reason;
  EXPECT_NE(cut->reason.find("candidate 1 reached 0.700"), std::string::npos) << cut->reason;
}

TEST(CutRuleTest, PatienceMarginAndStateEachHoldTheCutBack) {
  CutRule rule;
  const auto leader = Curve(1, 10000, 1000, {0.2, 0.4, 0.5, 0.6, 0.7});
  // stale for 2000 steps only: 20% < 30% of the budget
  EXPECT_FALSE(FindCandidateToCut({Curve(0, 10000, 1000, {0.1, 0.2, 0.3, 0.3, 0.3}), leader}, rule));
  // stale long enough, but the other leads by 0.15 < 0.2
  EXPECT_FALSE(FindCandidateToCut({Curve(0, 10000, 1000, {0.55, 0.5, 0.5, 0.5, 0.5}), leader}, rule));
  // still improving, however far behind
  EXPECT_FALSE(FindCandidateToCut({Curve(0, 10000, 1000, {0.0, 0.01, 0.02, 0.03, 0.04}), leader}, rule));
  // no task scores at all: nothing to judge by
  CandidateCurve silent;
  silent.candidate = 0;
  silent.budget = 10000;
  silent.last_step = 9000;
  EXPECT_FALSE(FindCandidateToCut({silent, leader}, rule));
  // a candidate that already ended is not cut
  auto ended = Curve(0, 10000, 1000, {0.1, 0.3, 0.25, 0.28, 0.3});
  ended.training = false;
  EXPECT_FALSE(FindCandidateToCut({ended, leader}, rule));
  // patience 0 turns the rule off
  CutRule off;
  off.patience = 0;
  EXPECT_FALSE(FindCandidateToCut({Curve(0, 10000, 1000, {0.1, 0.3, 0.25, 0.28, 0.3}), leader}, off));
}

TEST(CutRuleTest, TheLeaderIsNeverCutAndAPlateauIsNoImprovement) {
  CutRule rule;
  // both flat; the leader is stale too but nobody is ahead of it
  std::vector<CandidateCurve> curves{Curve(0, 10000, 1000, {0.9, 0.9, 0.9, 0.9, 0.9}),
                                     Curve(1, 10000, 1000, {0.5, 0.5, 0.5, 0.5, 0.5})};
  auto cut = FindCandidateToCut(curves, rule);
  ASSERT_TRUE(cut.has_value());
  EXPECT_EQ(cut->candidate, 1);  // its best stayed at step 1000
  // a warm-started candidate's smaller budget makes it stale sooner
  std::vector<CandidateCurve> mixed{Curve(0, 30000, 1000, {0.9, 0.95}),
                                    Curve(1, 3000, 500, {0.3, 0.3, 0.3})};
  cut = FindCandidateToCut(mixed, rule);
  ASSERT_TRUE(cut.has_value());
  EXPECT_EQ(cut->candidate, 1);
}

// Candidate 1 climbs while candidate 0 stalls behind it; fed in turn to a
// watcher, the default rule cuts candidate 0 at its fifth evaluation.
const std::vector<double> kLagging = {0.1, 0.3, 0.25, 0.28, 0.3};
const std::vector<double> kLeading = {0.2, 0.4, 0.5, 0.6, 0.7};
std::vector<ControlOrder> LeaderAndLaggard(CutWatcher& watcher) {
  std::vector<ControlOrder> orders;
  for (int i = 0; i < 5; ++i) {
    for (const ControlOrder& o : watcher.Evaluated(1, (i + 1) * 1000, kLeading[i])) orders.push_back(o);
    for (const ControlOrder& o : watcher.Evaluated(0, (i + 1) * 1000, kLagging[i])) orders.push_back(o);
  }
  return orders;
}

// A watcher on two pool slots with default rules, candidates 0 and 1 started
CutWatcher FirstTwoStarted(const std::vector<std::pair<int, int64_t>>& budgets) {
  CutWatcher watcher(CutRule(), /*slots=*/2, budgets);
  watcher.Started(0);
  watcher.Started(1);
  return watcher;
}

// The watcher over one iteration: nothing is cut before its worker starts;
// a cut comes once; the freed core goes to the one still training only when
// no candidate waits for the slot.
TEST(CutWatcherTest, CutsOnceAndGivesTheFreedCoreAwayWhenNobodyWaits) {
  CutWatcher watcher = FirstTwoStarted({{0, 10000}, {1, 10000}});
  const std::vector<ControlOrder> orders = LeaderAndLaggard(watcher);
  ASSERT_EQ(orders.size(), 2u);
  EXPECT_EQ(orders[0].candidate, 0);
  EXPECT_FALSE(orders[0].cut.empty());
  EXPECT_EQ(orders[0].ahead, 1);
  EXPECT_EQ(orders[1].candidate, 1);
  EXPECT_TRUE(orders[1].cut.empty());
  EXPECT_EQ(orders[1].threads, 2);
  // more stale evaluations of the cut candidate cut nothing more
  EXPECT_TRUE(watcher.Evaluated(0, 6000, 0.3).empty());

  // three candidates on two slots: the third waits, so a cut frees its slot
  // for it and nobody gets more threads
  CutWatcher queued = FirstTwoStarted({{0, 10000}, {1, 10000}, {2, 10000}});
  const std::vector<ControlOrder> q = LeaderAndLaggard(queued);
  ASSERT_EQ(q.size(), 1u);
  EXPECT_EQ(q[0].candidate, 0);
  EXPECT_EQ(q[0].threads, 0);

  // a leader that failed leads nobody
  CutWatcher failed = FirstTwoStarted({{0, 10000}, {1, 10000}});
  for (int i = 0; i < 4; ++i) (void)failed.Evaluated(1, (i + 1) * 1000, kLeading[i]);
  failed.Ended(1, /*ok=*/false);
  for (int i = 0; i < 5; ++i) EXPECT_TRUE(failed.Evaluated(0, (i + 1) * 1000, kLagging[i]).empty());
}

// A candidate that ends (its budget spent, stopped early, failed) frees its
// core like a cut: to those still training unless a candidate waits for the
// slot, and each candidate is told once.
TEST(CutWatcherTest, ACandidateThatEndsGivesItsCoreToThoseStillTraining) {
  CutWatcher two = FirstTwoStarted({{0, 300000}, {1, 100000}});
  std::vector<ControlOrder> orders = two.Ended(1, /*ok=*/true);
  ASSERT_EQ(orders.size(), 1u);
  EXPECT_EQ(orders[0].candidate, 0);
  EXPECT_TRUE(orders[0].cut.empty());
  EXPECT_EQ(orders[0].threads, 2);
  EXPECT_TRUE(two.Ended(1, true).empty());   // a second report of the same end
  EXPECT_TRUE(two.Ended(0, true).empty());   // the last one frees nothing for anybody

  CutWatcher three = FirstTwoStarted({{0, 10000}, {1, 10000}, {2, 10000}});
  EXPECT_TRUE(three.Ended(0, true).empty());  // candidate 2 takes the slot
  three.Started(2);
  orders = three.Ended(1, /*ok=*/false);  // a failed one frees its core too
  ASSERT_EQ(orders.size(), 1u);
  EXPECT_EQ(orders[0].candidate, 2);
  EXPECT_EQ(orders[0].threads, 2);

  // after a cut gave the leader both cores, the cut worker's exit tells
  // nobody anything again
  CutWatcher cut = FirstTwoStarted({{0, 10000}, {1, 10000}});
  int threads_orders = 0;
  for (const ControlOrder& o : LeaderAndLaggard(cut)) threads_orders += o.threads > 0;
  EXPECT_EQ(threads_orders, 1);
  EXPECT_TRUE(cut.Ended(0, true).empty());
}

// With --cut-margin 0 a tie is not a lead: two candidates stuck at the
// same score are both left to train, and any strict lead still cuts.
TEST(CutRuleTest, AMarginOfZeroCutsNoTie) {
  CutRule rule;
  rule.margin = 0;
  const std::vector<CandidateCurve> tied{Curve(0, 10000, 1000, {0, 0, 0, 0, 0}),
                                         Curve(1, 10000, 1000, {0, 0, 0, 0, 0})};
  EXPECT_FALSE(FindCandidateToCut(tied, rule));
  const std::vector<CandidateCurve> led{Curve(0, 10000, 1000, {0, 0, 0, 0, 0}),
                                        Curve(1, 10000, 1000, {0, 0, 0, 0, 0.05})};
  auto cut = FindCandidateToCut(led, rule);
  ASSERT_TRUE(cut.has_value());
  EXPECT_EQ(cut->candidate, 0);
}

// A resumed iteration: candidate 1 finished before the resume with 0.7,
// candidate 0 was interrupted after stalling at 0.3. The history makes the
// finished leader count and the staleness go on, so candidate 0's first
// evaluation after the resume cuts it; the finished one is never cut.
TEST(CutWatcherTest, ScoresFromBeforeAResumeCount) {
  CutWatcher watcher(CutRule(), /*slots=*/2, {{0, 10000}});
  for (int i = 0; i < 5; ++i) watcher.Recorded(1, (i + 1) * 1000, kLeading[i]);
  for (int i = 0; i < 4; ++i) watcher.Recorded(0, (i + 1) * 1000, kLagging[i]);
  watcher.Started(0);
  const std::vector<ControlOrder> orders = watcher.Evaluated(0, 5000, kLagging[4]);
  ASSERT_EQ(orders.size(), 1u);
  EXPECT_EQ(orders[0].candidate, 0);
  EXPECT_EQ(orders[0].ahead, 1);
  EXPECT_NE(orders[0].cut.find("3000 steps"), std::string::npos) << orders[0].cut;
  // without the history the same evaluation is a first one: nothing to cut
  CutWatcher forgetful(CutRule(), /*slots=*/2, {{0, 10000}});
  forgetful.Started(0);
  EXPECT_TRUE(forgetful.Evaluated(0, 5000, kLagging[4]).empty());
}

// A warm start that failed trains from scratch with the full budget: the
// inherited policy's step-0 score goes, and patience counts against the
// new budget.
TEST(CutWatcherTest, ARestartedCandidateStartsItsCurveOver) {
  CutWatcher watcher = FirstTwoStarted({{0, 3000}, {1, 10000}});
  EXPECT_TRUE(watcher.Evaluated(0, 0, 0.9).empty());  // the inherited policy
  watcher.Restarted(0, 10000);
  for (int i = 0; i < 3; ++i) (void)watcher.Evaluated(1, (i + 1) * 1000, 0.5);
  // 0.1 from step 1000 to 3000: stale for 20% of 10000, not (as of the old
  // budget) 67% of 3000; and candidate 1's 0.5 leads it, not the other way
  for (int i = 0; i < 3; ++i) EXPECT_TRUE(watcher.Evaluated(0, (i + 1) * 1000, 0.1).empty()) << i;
  const std::vector<ControlOrder> orders = watcher.Evaluated(0, 4000, 0.1);
  ASSERT_EQ(orders.size(), 2u);  // the cut, then its core for candidate 1
  EXPECT_EQ(orders[0].candidate, 0);
  EXPECT_EQ(orders[0].ahead, 1);
  EXPECT_EQ(orders[1].candidate, 1);
  EXPECT_EQ(orders[1].threads, 2);
}

}  // namespace
}  // namespace aro
