// The guard every test main installs (tests/support): a MuJoCo warning or
// error fails the test that provokes it unless the test declared it. The
// failing cases run in a child process, since they must fail.
#include <gtest/gtest-spi.h>
#include <gtest/gtest.h>
#include <mujoco/mujoco.h>
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <thread>

#include "tests/support/test_support.h"

namespace aro {
namespace {

using testing::ExpectMujocoMessage;
using testing::MujocoMessageKind;

TEST(MujocoGuard, DeclaredWarningAndErrorAreKept) {
  {
    ExpectMujocoMessage expect(MujocoMessageKind::kWarning, "declared");
    mju_warning("a declared warning");
    EXPECT_EQ(expect.messages(), std::vector<std::string>{"a declared warning"});
  }
  ExpectMujocoMessage expect(MujocoMessageKind::kError, "declared");
  mju_error("a declared error");
  EXPECT_EQ(expect.messages(), std::vector<std::string>{"a declared error"});
}

TEST(MujocoGuard, DeclaredMessageThatNeverComesFails) {
  EXPECT_NONFATAL_FAILURE({ ExpectMujocoMessage expect(MujocoMessageKind::kWarning, "never"); },
                          "expected a MuJoCo warning containing \"never\"; none came");
}

// run by UndeclaredMessagesFailTheTest in a child (ctest leaves them out)
TEST(MujocoGuard, DISABLED_UndeclaredWarning) { mju_warning("stray warning"); }
TEST(MujocoGuard, DISABLED_UndeclaredWarningOnAnotherThread) {
  std::thread([] { mju_warning("stray thread warning"); }).join();
}
TEST(MujocoGuard, DISABLED_OtherTextThanDeclared) {
  ExpectMujocoMessage expect(MujocoMessageKind::kWarning, "declared");
  mju_warning("declared");
  mju_warning("another warning");
}
TEST(MujocoGuard, DISABLED_ErrorWhereAWarningWasDeclared) {
  ExpectMujocoMessage expect(MujocoMessageKind::kWarning, "declared");
  mju_warning("declared");
  mju_error("declared");
}
// runs one disabled test above in a child; its exit status and output
struct Child {
  int status = -1;
  std::string output;
};
Child RunChild(const std::string& test) {
  std::string self = std::filesystem::read_symlink("/proc/self/exe").string();
  std::string command =
      "'" + self + "' --gtest_also_run_disabled_tests --gtest_filter=MujocoGuard." + test + " 2>&1";
  Child child;
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return child;
  char buf[512];
  while (fgets(buf, sizeof(buf), pipe) != nullptr) child.output += buf;
  child.status = pclose(pipe);
  return child;
}

TEST(MujocoGuard, UndeclaredMessagesFailTheTest) {
  struct Case {
    const char* test;
    const char* reported;
  } cases[] = {
      {"DISABLED_UndeclaredWarning", "MuJoCo warning: stray warning"},
      {"DISABLED_UndeclaredWarningOnAnotherThread", "MuJoCo warning: stray thread warning"},
      {"DISABLED_OtherTextThanDeclared", "MuJoCo warning: another warning"},
      {"DISABLED_ErrorWhereAWarningWasDeclared", "MuJoCo error: declared"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.test);
    Child child = RunChild(c.test);
    ASSERT_TRUE(WIFEXITED(child.status)) << child.output;
    EXPECT_EQ(WEXITSTATUS(child.status), 1) << child.output;
    EXPECT_NE(child.output.find(c.reported), std::string::npos) << child.output;
    EXPECT_NE(child.output.find("[  FAILED  ] MujocoGuard." + std::string(c.test)),
              std::string::npos)
        << child.output;
  }
}

}  // namespace
}  // namespace aro
