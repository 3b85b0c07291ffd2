// Test helpers shared by every test executable.
#ifndef ARO_TESTS_SUPPORT_TEST_SUPPORT_H_
#define ARO_TESTS_SUPPORT_TEST_SUPPORT_H_

#include <mujoco/mujoco.h>

#include <sys/types.h>

#include <functional>
#include <string>
#include <vector>

namespace aro::testing {

// Compiles an MJCF string (through a temp file: 2.2's VFS is clumsy); fails
// the current test with MuJoCo's message on error. A compiler warning (2.2
// returns the model and puts the warning in the error buffer) counts as a
// MuJoCo warning (see InstallMujocoGuard). Caller owns the model.
mjModel* LoadModelFromString(const std::string& xml);

// A 1-D point mass on a slide joint "x" (timestep 0.02, damping 1, one
// motor of gear 2, ctrl in [-1, 1]): the small model of the trainer and
// rollout tests.
extern const char kPointMassXml[];

// A fresh temporary directory, removed by the caller if wanted.
std::string MakeTempDir(const std::string& prefix = "aro_test");

// Path of the built aro executable (for tests that spawn it).
std::string AroExecutable();

// Polls `done` every 10 ms until it holds or `timeout_s` passed; its last
// value. Tests wait on state with a deadline this way, never on a sleep.
bool WaitFor(const std::function<bool()>& done, double timeout_s = 60);
// The live processes whose parent is `parent` (from /proc).
std::vector<pid_t> ChildProcesses(pid_t parent);
// A process's state letter in /proc/PID/stat ('R' running, 'S' sleeping,
// 'T' stopped by a signal, ...), or 0 when there is no such process.
char ProcessState(pid_t pid);

// MuJoCo warnings and errors fail the test that is running, as in MuJoCo's
// own test fixture. Every test main calls this once, before
// InitGoogleTest (tests/support/test_main.cc, or a binary's own main): it
// installs the product's handlers (for the version check), then handlers
// that record each message, and a gtest listener that fails each test with
// the messages recorded while it ran. A message that arrives between tests
// (a late worker thread) fails the next one.
//
// An unexpected MuJoCo error is also printed at once, since MuJoCo 2.2
// continues after the handler returns and may crash; the product's handler
// exits instead. A forked child (a fork-mode worker) keeps the product's
// behaviour: an error ends it with exit code 3.
//
// Threads: the handlers may run on any thread.
void InstallMujocoGuard();

enum class MujocoMessageKind { kWarning, kError };

// Declares that the scope provokes a MuJoCo warning (or error) whose text
// contains `substring`: such messages are kept here instead of failing the
// test, and the test fails if none arrives before the guard ends. Other
// messages still fail the test. One guard at a time, on the test's thread.
class ExpectMujocoMessage {
 public:
  ExpectMujocoMessage(MujocoMessageKind kind, std::string substring);
  ~ExpectMujocoMessage();
  ExpectMujocoMessage(const ExpectMujocoMessage&) = delete;
  ExpectMujocoMessage& operator=(const ExpectMujocoMessage&) = delete;

  // the matching messages so far
  std::vector<std::string> messages() const;

 private:
  MujocoMessageKind kind_;
  std::string substring_;
  bool active_ = false;  // false: a nested guard, already failed
};

}  // namespace aro::testing

#endif  // ARO_TESTS_SUPPORT_TEST_SUPPORT_H_
