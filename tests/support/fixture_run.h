// A small run directory written through the run store (core/run), so the
// GUI tests see the format the loop writes without training anything: two
// iterations, an evaluated candidate with training records, a recorded
// hopper episode (50 zero-action steps) and keyframes, a candidate whose
// reward failed to compile, and an iteration still training. Its code is
// real code against assets/api/aro_api.h (a test compiles it).
#ifndef ARO_TESTS_SUPPORT_FIXTURE_RUN_H_
#define ARO_TESTS_SUPPORT_FIXTURE_RUN_H_

#include <string>

#include "core/common/result.h"

namespace aro::testing {

// the two rewards: iteration 1's differs from iteration 0's in two lines
extern const char* const kFixtureRewardA;
extern const char* const kFixtureRewardB;
// candidate 1's reward, which misses a ';'
extern const char* const kFixtureBrokenReward;
extern const char* const kFixtureEvalCode;
// line of the compile error in candidate 1's reward
constexpr int kFixtureErrorLine = 5;

Status WriteFixtureRun(const std::string& run_dir);

}  // namespace aro::testing

#endif  // ARO_TESTS_SUPPORT_FIXTURE_RUN_H_
