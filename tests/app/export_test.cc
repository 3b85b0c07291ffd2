// `aro export`: the TorchScript file runs in Debian's python3-torch and acts
// as our C++ Policy does (the actions `aro eval` takes) on the same
// observations, to 1e-5; its JSON describes robot, observation and actions.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/common/fs.h"
#include "core/rl/policy.h"
#include "core/sim/env.h"
#include "core/sim/rollout.h"
#include "tests/support/test_support.h"

namespace aro {
namespace {

namespace fs = std::filesystem;

int RunCommand(const std::string& cmd) {
  int status = std::system(cmd.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string TextOf(const std::string& path) {
  auto text = ReadFile(path);
  return text.ok() ? *text : std::string();
}

// Debian's interpreter, where python3-torch installs (a python3 earlier on
// PATH, such as pyenv's, does not see it)
std::string Python() { return fs::exists("/usr/bin/python3") ? "/usr/bin/python3" : "python3"; }

double MaxAbsDiff(const std::vector<std::vector<double>>& a, const nlohmann::json& b) {
  double worst = 0;
  EXPECT_EQ(a.size(), b.size());
  for (size_t i = 0; i < std::min<size_t>(a.size(), b.size()); ++i) {
    EXPECT_EQ(a[i].size(), b[i].size());
    for (size_t j = 0; j < std::min<size_t>(a[i].size(), b[i].size()); ++j)
      worst = std::max(worst, std::fabs(a[i][j] - b[i][j].get<double>()));
  }
  return worst;
}

TEST(ExportTest, TorchScriptActsAsThePolicyInPython) {
  if (RunCommand(Python() + " -c 'import torch' >/dev/null 2>&1") != 0)
    GTEST_SKIP() << "python3-torch is missing (scripts/packages.txt lists it)";
  const std::string dir = testing::MakeTempDir("aro_export");
  const std::string exe = testing::AroExecutable();
  const std::string train = dir + "/t";
  ASSERT_EQ(RunCommand(exe + " train hopper --steps 2000 --out " + train +
                       " --sac learning_starts=1000 --sac batch_size=64 --sac hidden_size=32 -q"
                       " >" +
                       dir + "/train.log 2>&1"),
            0)
      << TextOf(dir + "/train.log");
  ASSERT_EQ(RunCommand(exe + " export " + train + " --out " + dir + "/out/policy.pt >" + dir +
                       "/export.log 2>&1"),
            0)
      << TextOf(dir + "/export.log");

  // the observations and actions of deterministic episodes, as `aro eval`
  // runs them, plus the same observations pushed far out of distribution
  auto policy = Policy::Load(train + "/policy_best.bin");  // the folder's, as `aro export` takes it
  ASSERT_TRUE(policy.ok()) << policy.error();
  auto env = Env::Create("hopper");
  ASSERT_TRUE(env.ok()) << env.error();
  std::vector<std::vector<double>> observations, actions;
  ActionSource actor = [&](const double* obs, double* action) {
    policy->Act(obs, /*deterministic=*/true, action);
    observations.emplace_back(obs, obs + policy->obs_dim());
    actions.emplace_back(action, action + policy->act_dim());
  };
  for (uint64_t seed : {1, 2, 3}) Rollout(**env, actor, seed, nullptr);
  const size_t n = observations.size();
  std::vector<double> a(policy->act_dim());
  for (size_t i = 0; i < n; i += 4) {
    std::vector<double> far = observations[i];
    for (double& x : far) x *= 5;
    policy->Act(far.data(), true, a.data());
    observations.push_back(far);
    actions.push_back(a);
  }
  ASSERT_GE(observations.size(), 30u);
  {
    std::ofstream obs_file(dir + "/obs.txt");
    char buf[32];
    for (const auto& o : observations) {
      for (double x : o) std::snprintf(buf, sizeof buf, "%.17g ", x), obs_file << buf;
      obs_file << "\n";
    }
  }

  const std::string script = std::string(ARO_SOURCE_DIR) + "/tests/app/torchscript_policy.py";
  ASSERT_EQ(RunCommand(Python() + " " + script + " " + dir + "/out/policy.pt " + dir + "/obs.txt " +
                       dir + "/python.json >" + dir + "/python.log 2>&1"),
            0)
      << TextOf(dir + "/python.log");
  auto py = ReadJson(dir + "/python.json");
  ASSERT_TRUE(py.ok()) << py.error();
  const double batch = MaxAbsDiff(actions, (*py)["batch"]);
  std::printf(
      "%zu observations: max |python - C++| %.3g (batch), %.3g (one by one), %.3g (float32)\n",
      observations.size(), batch, MaxAbsDiff(actions, (*py)["single"]),
      MaxAbsDiff(actions, (*py)["batch32"]));
  EXPECT_LT(batch, 1e-5);
  EXPECT_LT(MaxAbsDiff(actions, (*py)["single"]), 1e-5);
  EXPECT_LT(MaxAbsDiff(actions, (*py)["batch32"]), 1e-5);
  EXPECT_EQ((*py)["dtype"], "torch.float64");
  EXPECT_EQ((*py)["dtype32"], "torch.float32");
  EXPECT_EQ((*py)["shape"], nlohmann::json({observations.size(), 3}));
  EXPECT_EQ((*py)["single_shape"], nlohmann::json({3}));
  EXPECT_NE((*py)["wrong_size"].get<std::string>().find("observations of 11 values, got 10"),
            std::string::npos)
      << (*py)["wrong_size"];
  // the actions are not all alike: the comparison means something
  EXPECT_GT(std::fabs(actions.front()[0] - actions[n / 2][0]) +
                std::fabs(actions.front()[1] - actions[n / 2][1]),
            1e-3);

  // the JSON beside it, also inside the archive
  auto meta = ReadJson(dir + "/out/policy.json");
  ASSERT_TRUE(meta.ok()) << meta.error();
  EXPECT_EQ((*py)["metadata"], *meta);
  EXPECT_EQ((*meta)["robot"], "hopper");
  EXPECT_EQ((*meta)["gym_id"], "Hopper-v4");
  EXPECT_EQ((*meta)["obs_dim"], 11);
  EXPECT_EQ((*meta)["act_dim"], 3);
  ASSERT_EQ((*meta)["observation"].size(), 11u);
  EXPECT_EQ((*meta)["observation"][0], (*env)->spec().obs_labels[0]);
  EXPECT_EQ((*meta)["actions"], nlohmann::json({"thigh_joint", "leg_joint", "foot_joint"}));
  EXPECT_EQ((*meta)["action_low"].get<std::vector<double>>(), (*env)->action_low());
  EXPECT_EQ((*meta)["action_high"].get<std::vector<double>>(), (*env)->action_high());
  EXPECT_EQ((*meta)["step"], 2000);

  // nothing to export
  EXPECT_EQ(RunCommand(exe + " export " + dir + "/nothing --out " + dir + "/x.pt >/dev/null 2>&1"),
            2);
  EXPECT_FALSE(fs::exists(dir + "/x.pt"));
  fs::remove_all(dir);
}

}  // namespace
}  // namespace aro
