// gtest main of aro_ui_test. The loop and the reward check start workers
// with this executable's own path (`SELF worker ...`); those calls are
// handed to the real aro executable, so a test binary never runs its tests
// again in a child. MuJoCo warnings and errors fail the test that provokes
// them (InstallMujocoGuard).
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "tests/support/test_support.h"

int main(int argc, char** argv) {
  if (argc >= 2 && std::strcmp(argv[1], "worker") == 0) {
    std::string aro = aro::testing::AroExecutable();
    std::vector<char*> args(argv, argv + argc);
    args[0] = aro.data();
    args.push_back(nullptr);
    ::execv(aro.c_str(), args.data());
    std::perror("aro_ui_test: exec aro");
    return 3;
  }
  aro::testing::InstallMujocoGuard();
  ::testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
