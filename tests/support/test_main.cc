// gtest main of the test executables that need no main of their own: MuJoCo
// warnings and errors fail the test that provokes them.
#include <gtest/gtest.h>

#include "tests/support/test_support.h"

int main(int argc, char** argv) {
  aro::testing::InstallMujocoGuard();
  ::testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
