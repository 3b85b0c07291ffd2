// Test helpers shared by every test executable.
#ifndef ARO_TESTS_SUPPORT_TEST_SUPPORT_H_
#define ARO_TESTS_SUPPORT_TEST_SUPPORT_H_

#include <mujoco/mujoco.h>

#include <string>

namespace aro::testing {

// Compiles an MJCF string (through a temp file: 2.2's VFS is clumsy); fails
// the current test with MuJoCo's message on error. Caller owns the model.
mjModel* LoadModelFromString(const std::string& xml);

// A 1-D point mass on a slide joint "x" (timestep 0.02, damping 1, one
// motor of gear 2, ctrl in [-1, 1]): the small model of the trainer and
// rollout tests.
extern const char kPointMassXml[];

// A fresh temporary directory, removed by the caller if wanted.
std::string MakeTempDir(const std::string& prefix = "aro_test");

// Path of the built aro executable (for tests that spawn it).
std::string AroExecutable();

}  // namespace aro::testing

#endif  // ARO_TESTS_SUPPORT_TEST_SUPPORT_H_
