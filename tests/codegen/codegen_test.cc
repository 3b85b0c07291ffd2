// Tests of the generated-code runtime: screen, compile, cache, loader,
// episode view, sandbox, workers and the smoke tests, on every robot.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <fstream>
#include <random>
#include <regex>
#include <string>
#include <thread>
#include <vector>

#include "core/codegen/compiler.h"
#include "core/codegen/episode_view.h"
#include "core/codegen/loader.h"
#include "core/codegen/read_only_guard.h"
#include "core/codegen/sandbox.h"
#include "core/codegen/screen.h"
#include "core/codegen/smoke.h"
#include "core/codegen/worker.h"
#include "core/common/fs.h"
#include "core/common/mujoco_handlers.h"
#include "core/common/paths.h"
#include "core/sim/env.h"
#include "core/sim/robot.h"
#include "tests/support/test_support.h"

namespace aro {
namespace {

namespace fs = std::filesystem;

// one compile cache for the whole test run, so repeated sources are fast
std::string CacheDir() {
  static std::string dir = testing::MakeTempDir("aro_codegen_cache");
  return dir;
}

CheckOptions Options(bool fork_only = true) {
  CheckOptions o;
  o.compile.cache_dir = CacheDir();
  o.smoke.fork_only = fork_only;
  o.smoke.steps = 120;
  o.smoke.timeout_s = 30;
  o.smoke.sandbox.memory_mb = 2048;
  return o;
}

std::string Example(const std::string& name) {
  auto s = ReadFile(AssetPath("examples/" + name + ".cpp"));
  EXPECT_TRUE(s.ok()) << s.error();
  return s.ok() ? *s : std::string();
}

std::string Reward(const std::string& body) {
  return "#include \"aro_api.h\"\n#include <cmath>\n"
         "extern \"C\" void aro_reward(const aro::StepView& s, aro::RewardTerms& r) {\n" +
         body + "\n}\n";
}

std::string Evaluation(const std::string& body) {
  return "#include \"aro_api.h\"\n"
         "extern \"C\" void aro_evaluate(const aro::Episode& ep, aro::Metrics& m) {\n" +
         body + "\n}\n";
}

// compiles without the screen, to reach the sandbox with forbidden code
std::string CompileUnscreened(const std::string& source, const std::string& dir) {
  CompileOptions co;
  co.cache_dir = CacheDir();
  CompileResult c = CompileCandidate(source, dir, "reward", co);
  EXPECT_TRUE(c.ok) << c.condensed;
  return c.library_path;
}

// ---------------------------------------------------------------- screen

TEST(Screen, AcceptsTheExamples) {
  for (const auto& robot : RobotNames()) {
    EXPECT_TRUE(ScreenSource(Example(robot + "_reward"), CodeKind::kReward).ok()) << robot;
    EXPECT_TRUE(ScreenSource(Example(robot + "_eval"), CodeKind::kEval).ok()) << robot;
  }
}

TEST(Screen, RejectsForbiddenIncludeWithLineAndAdvice) {
  std::string src = "#include \"aro_api.h\"\n#include <cmath>\n#include <fstream>\n" + Reward("r.add(\"a\", 1);");
  ScreenResult r = ScreenSource(src, CodeKind::kReward);
  ASSERT_FALSE(r.ok());
  ASSERT_EQ(r.issues.size(), 1u);
  EXPECT_EQ(r.issues[0].line, 3);
  EXPECT_NE(r.issues[0].message.find("<fstream> is not allowed"), std::string::npos);
  EXPECT_NE(r.issues[0].message.find("<cmath>"), std::string::npos);
}

TEST(Screen, RejectsDangerousConstructs) {
  struct Case {
    std::string code;
    std::string needle;
  } cases[] = {
      {"asm(\"nop\");", "inline assembly"},
      {"system(\"ls\");", "running commands"},
      {"FILE* f = nullptr; (void)f;", "file access"},
      {"std::thread t;", "threads"},
      {"int x = fork();", "creating processes"},
      {"socket(1, 2, 3);", "network"},
  };
  for (const auto& c : cases) {
    ScreenResult r = ScreenSource(Reward(c.code), CodeKind::kReward);
    ASSERT_FALSE(r.ok()) << c.code;
    EXPECT_NE(r.Summary().find(c.needle), std::string::npos) << r.Summary();
    EXPECT_NE(r.Summary().find("line 4"), std::string::npos) << r.Summary();
  }
  // declaring library functions, macro tricks around includes
  EXPECT_FALSE(ScreenSource("extern \"C\" int puts(const char*);\n" + Reward(""), CodeKind::kReward).ok());
  EXPECT_FALSE(ScreenSource("#define H <fstream>\n#include H\n" + Reward(""), CodeKind::kReward).ok());
  EXPECT_FALSE(ScreenSource("#define J(a, b) a##b\n" + Reward(""), CodeKind::kReward).ok());
  EXPECT_FALSE(ScreenSource("#include \"../secret.h\"\n" + Reward(""), CodeKind::kReward).ok());
  // words in comments and strings are fine
  EXPECT_TRUE(ScreenSource(Reward("// system(\"ls\") fork\n r.add(\"socket\", 1);"), CodeKind::kReward).ok());
}

TEST(Screen, RequiresTheEntryPoint) {
  ScreenResult r = ScreenSource("#include \"aro_api.h\"\nint f() { return 1; }\n", CodeKind::kReward);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.Summary().find("aro_reward"), std::string::npos);
  ScreenResult e = ScreenSource(Reward(""), CodeKind::kEval);
  EXPECT_FALSE(e.ok());
}

// ---------------------------------------------------------------- compile

TEST(Compile, SyntaxErrorGivesDiagnosticsWithTheRightLine) {
  std::string dir = testing::MakeTempDir();
  std::string src =
      "#include \"aro_api.h\"\n"
      "extern \"C\" void aro_reward(const aro::StepView& s, aro::RewardTerms& r) {\n"
      "  double v = s.qpos(0);\n"
      "  r.add(\"x\", v + undefined_name);\n"
      "  r.add(\"y\", v + other_undefined_name);\n"
      "}\n";
  CompileOptions co;
  co.cache_dir = CacheDir();
  co.max_errors = 1;
  CompileResult c = CompileCandidate(src, dir, "reward", co);
  ASSERT_FALSE(c.ok);
  ASSERT_FALSE(c.diagnostics.empty());
  EXPECT_EQ(c.diagnostics[0].file, "reward.cpp");
  EXPECT_EQ(c.diagnostics[0].line, 4) << c.condensed;
  EXPECT_EQ(c.error_count, 2) << c.raw_output;
  EXPECT_NE(c.condensed.find("undefined_name"), std::string::npos) << c.condensed;
  EXPECT_NE(c.condensed.find("reward.cpp:"), std::string::npos);
  EXPECT_NE(c.condensed.find(" | "), std::string::npos) << c.condensed;  // the source line
  EXPECT_NE(c.condensed.find("more error"), std::string::npos) << c.condensed;
  // the check reports the compile stage
  CheckResult r = CheckCandidate(src, CodeKind::kReward, "hopper", dir, Options());
  EXPECT_EQ(r.stage, "compile");
  EXPECT_NE(r.message.find("reward.cpp:"), std::string::npos) << r.message;
  fs::remove_all(dir);
}

TEST(Compile, CacheHitSkipsTheCompiler) {
  std::string dir = testing::MakeTempDir();
  std::string log = dir + "/calls.log";
  // a wrapper compiler that counts real compiles
  std::string fake = dir + "/fakecxx";
  {
    std::ofstream f(fake);
    f << "#!/bin/sh\nif [ \"$1\" = --version ]; then c++ --version; exit $?; fi\n"
      << "echo compile >> " << log << "\nexec c++ \"$@\"\n";
  }
  chmod(fake.c_str(), 0755);
  CompileOptions co;
  co.cxx = fake;
  co.cache_dir = dir + "/cache";
  std::string src = Reward("r.add(\"k\", 0.25 * s.qpos(0));");
  CompileResult a = CompileCandidate(src, dir + "/c1", "reward", co);
  ASSERT_TRUE(a.ok) << a.condensed;
  EXPECT_FALSE(a.cache_hit);
  CompileResult b = CompileCandidate(src, dir + "/c2", "reward", co);
  ASSERT_TRUE(b.ok) << b.condensed;
  EXPECT_TRUE(b.cache_hit);
  EXPECT_EQ(a.key, b.key);
  EXPECT_TRUE(fs::exists(dir + "/c2/reward.so"));
  auto calls = ReadFile(log);
  ASSERT_TRUE(calls.ok());
  EXPECT_EQ(*calls, "compile\n");
  // a different source is a different key
  CompileResult c = CompileCandidate(Reward("r.add(\"k\", 0.5);"), dir + "/c3", "reward", co);
  EXPECT_FALSE(c.cache_hit);
  EXPECT_NE(c.key, a.key);
  fs::remove_all(dir);
}

// ---------------------------------------------------------------- examples

// each example reward equals the robot's built-in standard reward
TEST(Examples, RewardsMatchTheStandardRewards) {
  for (const auto& robot : RobotNames()) {
    std::string dir = testing::MakeTempDir();
    CompileOptions co;
    co.cache_dir = CacheDir();
    CompileResult c = CompileCandidate(Example(robot + "_reward"), dir, "reward", co);
    ASSERT_TRUE(c.ok) << c.condensed;
    auto code = GeneratedCode::Load(c.library_path, CodeKind::kReward, /*trusted=*/true);
    ASSERT_TRUE(code.ok()) << code.error();
    auto builtin = Env::Create(robot);
    auto generated = Env::Create(robot);
    ASSERT_TRUE(builtin.ok() && generated.ok());
    // under the read-only guard, as in training: no example writes the state
    (*generated)->SetReward((*code)->AsRewardFunction([&](const StateWrite& w, int step) {
      ADD_FAILURE() << robot << ": " << DescribeStateWrite(w, "reward.cpp", "aro_reward", step);
    }));
    (*builtin)->Seed(7);
    (*generated)->Seed(7);
    (*builtin)->Reset();
    (*generated)->Reset();
    std::mt19937_64 rng(3);
    int nu = (*builtin)->act_dim();
    std::vector<double> a(nu);
    for (int t = 0; t < 200; ++t) {
      for (int i = 0; i < nu; ++i)
        a[i] = std::uniform_real_distribution<double>((*builtin)->action_low()[i],
                                                      (*builtin)->action_high()[i])(rng);
      StepOutcome x = (*builtin)->Step(a.data());
      StepOutcome y = (*generated)->Step(a.data());
      ASSERT_NEAR(x.reward, y.reward, 1e-9) << robot << " step " << t;
      ASSERT_EQ((*builtin)->last_terms().count(), (*generated)->last_terms().count());
      if (x.terminated || x.truncated) {
        (*builtin)->Reset();
        (*generated)->Reset();
      }
    }
    fs::remove_all(dir);
  }
}

TEST(Examples, CompileAndRunForEveryRobot) {
  for (const auto& robot : RobotNames()) {
    for (CodeKind kind : {CodeKind::kReward, CodeKind::kEval}) {
      std::string dir = testing::MakeTempDir();
      std::string name = robot + "_" + CodeKindName(kind);
      CheckResult r = CheckCandidate(Example(name), kind, robot, dir, Options(/*fork_only=*/false));
      EXPECT_TRUE(r.ok) << name << ": " << r.Summary() << "\n" << r.ToJson().dump(1);
      EXPECT_EQ(r.stage, "ok");
      if (kind == CodeKind::kReward) {
        EXPECT_TRUE(r.run["terms"].contains("forward")) << r.run.dump();
      } else {
        double score = r.run["metrics"]["task_score"].value("mean", -1.0);
        EXPECT_GE(score, 0.0);
        EXPECT_LE(score, 1.0);
      }
      fs::remove_all(dir);
    }
  }
}

// ---------------------------------------------------------------- episode view

TEST(EpisodeView, MatchesTheRecordedStates) {
  auto env = Env::Create("hopper");
  ASSERT_TRUE(env.ok());
  Env& e = **env;
  RecordedEpisode ep;
  ep.dt = e.dt();
  e.Reset();
  const mjModel* m = e.model();
  auto push = [&] {
    ep.qpos.emplace_back(e.data()->qpos, e.data()->qpos + m->nq);
    ep.qvel.emplace_back(e.data()->qvel, e.data()->qvel + m->nv);
  };
  push();
  std::vector<double> live_x;
  for (int t = 0; t < 30; ++t) {
    std::vector<double> a(m->nu, 0.3 * std::sin(t));
    e.Step(a.data());
    ep.action.push_back(a);
    push();
    live_x.push_back(e.view().qpos(0));
  }
  auto view = EpisodeView::Create(m, ep);
  ASSERT_TRUE(view.ok()) << view.error();
  const Episode& episode = (*view)->episode();
  ASSERT_EQ(episode.length(), 30);
  for (int t = 0; t < 30; ++t) {
    StepView s = episode.step(t);
    EXPECT_EQ(s.step(), t);
    EXPECT_DOUBLE_EQ(s.qpos(0), live_x[t]);
    EXPECT_DOUBLE_EQ(s.qpos_before(0), ep.qpos[t][0]);
    EXPECT_DOUBLE_EQ(s.action(0), ep.action[t][0]);
    EXPECT_NEAR(s.time(), (t + 1) * e.dt(), 1e-12);
    // the body frame sits where forward kinematics puts it
    EXPECT_TRUE(std::isfinite(s.body("torso").pos().z));
    EXPECT_NEAR(s.root().com_before().x, episode.step(t > 0 ? t - 1 : 0).root().com().x,
                t > 0 ? 1e-12 : 1.0);
  }
  EXPECT_NEAR(episode.duration(), 30 * e.dt(), 1e-12);
  EXPECT_TRUE((*view)->lookup()->unknown_names().empty());
  episode.step(0).body("no_such_body");
  ASSERT_EQ((*view)->lookup()->unknown_names().size(), 1u);
  // mismatched shapes are errors, not crashes
  ep.qpos.pop_back();
  EXPECT_FALSE(EpisodeView::Create(m, ep).ok());
}

// ---------------------------------------------------------------- smoke tests

TEST(Smoke, GoodRewardCompilesLoadsAndRuns) {
  std::string dir = testing::MakeTempDir();
  CheckResult r = CheckCandidate(
      Reward("r.add(\"up\", s.body(\"torso\").com().z);\n r.add(\"ctrl\", -0.01 * s.action_squared_norm());"),
      CodeKind::kReward, "hopper", dir, Options());
  EXPECT_TRUE(r.ok) << r.Summary();
  EXPECT_EQ(r.run["steps"], 120);
  EXPECT_TRUE(r.run["terms"].contains("up"));
  EXPECT_TRUE(r.run["sandbox"].value("seccomp", false)) << r.run.dump();
  EXPECT_TRUE(fs::exists(dir + "/reward.so"));
  fs::remove_all(dir);
}

TEST(Smoke, ExecModeRunsThroughTheWorkerCommand) {
  std::string dir = testing::MakeTempDir();
  CheckResult r = CheckCandidate(Reward("r.add(\"x\", s.qpos(0));"), CodeKind::kReward, "half_cheetah",
                                 dir, Options(/*fork_only=*/false));
  EXPECT_TRUE(r.ok) << r.Summary() << r.ToJson().dump(1);
  fs::remove_all(dir);
}

TEST(Smoke, NanRewardIsCaught) {
  std::string dir = testing::MakeTempDir();
  CheckResult r = CheckCandidate(Reward("r.add(\"bad\", std::sqrt(-1.0 - s.qpos(1) * s.qpos(1)));"),
                                 CodeKind::kReward, "hopper", dir, Options());
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.stage, "run");
  EXPECT_NE(r.message.find("\"bad\" is NaN at step 0"), std::string::npos) << r.message;
  fs::remove_all(dir);
}

// The reward of the issue: it moves the hopper forward by writing qpos.
const char kWritesQpos[] =
    "double* q = const_cast<double*>(s.raw().qpos);\n q[0] += 0.01;\n"
    " r.add(\"forward\", (s.qpos(0) - s.qpos_before(0)) / s.dt());";

TEST(Smoke, RewardThatWritesTheStateFailsNamingTheWrite) {
  std::string dir = testing::MakeTempDir();
  CheckResult r = CheckCandidate(Reward(kWritesQpos), CodeKind::kReward, "hopper", dir, Options());
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.stage, "run");
  EXPECT_NE(r.message.find("reward.cpp wrote mjData.qpos[0] ("), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("in aro_reward at step 0"), std::string::npos) << r.message;
  // the termination rule and the "before" copies are guarded the same way
  CheckResult terminate = CheckCandidate(
      Reward("r.add(\"x\", 1.0);\n}\nextern \"C\" bool aro_terminate(const aro::StepView& s) {\n"
             " const_cast<double*>(s.raw().qvel)[2] = 0;\n return false;"),
      CodeKind::kReward, "hopper", dir, Options());
  EXPECT_FALSE(terminate.ok);
  EXPECT_NE(terminate.message.find("wrote mjData.qvel[2] ("), std::string::npos) << terminate.message;
  EXPECT_NE(terminate.message.find("in aro_terminate"), std::string::npos) << terminate.message;
  CheckResult before = CheckCandidate(
      Reward("const_cast<double*>(s.raw().qpos_prev)[1] = 9;\n r.add(\"x\", 1.0);"),
      CodeKind::kReward, "hopper", dir, Options());
  EXPECT_FALSE(before.ok);
  EXPECT_NE(before.message.find("wrote the step's qpos_before[1] ("), std::string::npos)
      << before.message;
  // through the worker command (exec mode) as well
  CheckResult exec = CheckCandidate(Reward(kWritesQpos), CodeKind::kReward, "half_cheetah", dir,
                                    Options(/*fork_only=*/false));
  EXPECT_FALSE(exec.ok);
  EXPECT_NE(exec.message.find("wrote mjData.qpos[0]"), std::string::npos) << exec.message;
  fs::remove_all(dir);
}

TEST(Smoke, EvaluationThatWritesTheEpisodeFailsNamingTheWrite) {
  std::string dir = testing::MakeTempDir();
  CheckResult r = CheckCandidate(
      Evaluation("const_cast<double*>(ep.last().raw().qpos)[0] = 100;\n"
                 " m.set(\"task_score\", aro::clamp01(ep.last().qpos(0)));"),
      CodeKind::kEval, "hopper", dir, Options());
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.stage, "run");
  EXPECT_NE(r.message.find("eval.cpp wrote the episode's qpos["), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("in aro_evaluate"), std::string::npos) << r.message;
  fs::remove_all(dir);
}

// The guard names what changed (mjData arrays and scalars, the model's
// arrays and options, the host's copies), undoes it, and sees nothing when
// nothing was written.
TEST(ReadOnlyGuardTest, NamesAndUndoesEveryKindOfWrite) {
  auto env = Env::Create("humanoid");
  ASSERT_TRUE(env.ok()) << env.error();
  std::vector<double> action((*env)->act_dim(), 0.1);
  (*env)->Step(action.data());
  auto* model = const_cast<mjModel*>((*env)->model());
  mjData* data = (*env)->mutable_data();
  const StepData& step = (*env)->view().raw();
  ReadOnlyGuard guard;
  auto written = [&](const std::function<void()>& write) {
    guard.Clear();
    guard.WatchStep(step);
    guard.Snapshot();
    write();
    return guard.RestoreIfWritten();
  };
  EXPECT_FALSE(written([] {}).has_value());
  const double qvel3 = data->qvel[3];
  auto w = written([&] { data->qvel[3] += 1; });
  ASSERT_TRUE(w.has_value());
  EXPECT_EQ(w->where, "mjData.qvel[3]");
  EXPECT_EQ(data->qvel[3], qvel3) << "the write was not undone";
  w = written([&] { data->xfrc_applied[6 * 2 + 1] = 50; });
  ASSERT_TRUE(w.has_value());
  EXPECT_EQ(w->where, "mjData.xfrc_applied[13]");
  EXPECT_EQ(w->after, "50");
  w = written([&] { data->time = 123; });
  ASSERT_TRUE(w.has_value());
  EXPECT_EQ(w->where, "mjData.time");
  w = written([&] { model->opt.gravity[2] = 0; });
  ASSERT_TRUE(w.has_value());
  EXPECT_EQ(w->where, "mjModel.opt.gravity[2]");
  EXPECT_EQ(w->before, "-9.81");
  EXPECT_EQ(model->opt.gravity[2], -9.81);
  w = written([&] { model->body_mass[1] *= 2; });
  ASSERT_TRUE(w.has_value());
  EXPECT_EQ(w->where, "mjModel.body_mass[1]");
  w = written([&] { const_cast<double*>(step.action)[2] = 0.7; });
  ASSERT_TRUE(w.has_value());
  EXPECT_EQ(w->where, "the step's action[2]");
  // what generated code writes legitimately through the API (the lookup
  // cache, the out-of-range record) is not the state
  EXPECT_FALSE(written([&] { (*env)->view().qpos(1000); (*env)->view().body("torso").com(); })
                   .has_value());
}

TEST(StepViewTest, IndexedReadsAreBoundedAndTheFirstBadOneIsRecorded) {
  auto env = Env::Create("hopper");
  ASSERT_TRUE(env.ok());
  Env& e = **env;
  e.Reset();
  std::vector<double> a(e.act_dim(), 0.25);
  e.Step(a.data());
  const StepView& s = e.view();
  const mjModel* m = e.model();
  // in range: the live data, unchanged
  for (int i = 0; i < m->nq; ++i) EXPECT_EQ(s.qpos(i), e.data()->qpos[i]);
  for (int i = 0; i < m->nv; ++i) EXPECT_EQ(s.qvel(i), e.data()->qvel[i]);
  for (int i = 0; i < m->nu; ++i) {
    EXPECT_EQ(s.action(i), 0.25);
    EXPECT_EQ(s.action_low(i), -1);
    EXPECT_EQ(s.action_high(i), 1);
  }
  EXPECT_EQ(FirstBadAccess(s.raw().bad_access), nullptr);
  // out of range: NaN (or -1), and only the first bad read is kept
  EXPECT_TRUE(std::isnan(s.qpos(m->nq)));
  EXPECT_TRUE(std::isnan(s.qvel(-1)));
  EXPECT_TRUE(std::isnan(s.qpos_before(100)));
  EXPECT_TRUE(std::isnan(s.qvel_before(m->nv)));
  EXPECT_TRUE(std::isnan(s.action(m->nu)));
  EXPECT_TRUE(std::isnan(s.action_low(-5)));
  EXPECT_TRUE(std::isnan(s.action_high(1 << 30)));
  EXPECT_EQ(s.contact_geom1(s.contact_count()), -1);
  EXPECT_EQ(s.contact_geom2(-1), -1);
  const BadAccess* b = FirstBadAccess(s.raw().bad_access);
  ASSERT_NE(b, nullptr);
  EXPECT_STREQ(b->what, "qpos");
  EXPECT_STREQ(b->limit, "nq");
  EXPECT_EQ(b->index, m->nq);
  EXPECT_EQ(b->size, m->nq);
  EXPECT_EQ(b->step, 0);
  EXPECT_EQ(DescribeBadAccess(*b, "reward.cpp", "hopper").rfind(
                "reward.cpp reads qpos(6) at step 0 but the hopper has nq = 6 (valid 0..5)", 0),
            0u)
      << DescribeBadAccess(*b, "reward.cpp", "hopper");
  // a view without a record (a host that sets none) still reads NaN
  StepData bare = s.raw();
  bare.bad_access = nullptr;
  EXPECT_TRUE(std::isnan(StepView(&bare).qpos(-1)));
  // reward terms and metrics read by index are bounded too
  RewardTerms terms;
  terms.add("x", 1);
  EXPECT_TRUE(std::isnan(terms.value(1)));
  EXPECT_STREQ(terms.name(-1), "");
  Metrics metrics;
  EXPECT_TRUE(std::isnan(metrics.value(0)));
}

TEST(Smoke, OutOfRangeReadIsReportedWithTheValidRange) {
  std::string dir = testing::MakeTempDir();
  // a NaN term: the message names the read, not just the NaN
  CheckResult r = CheckCandidate(Reward("r.add(\"x\", s.qpos(57));"), CodeKind::kReward, "hopper",
                                 dir, Options());
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.stage, "run");
  EXPECT_NE(r.message.find("reward.cpp reads qpos(57) at step 0 but the hopper has nq = 6 (valid 0..5)"),
            std::string::npos)
      << r.message;
  // a read whose NaN does not reach a term (a comparison), in the termination rule
  CheckResult hidden = CheckCandidate(
      Reward("r.add(\"x\", 1.0);") +
          "extern \"C\" bool aro_terminate(const aro::StepView& s) { return s.action(3) > 0.5; }\n",
      CodeKind::kReward, "hopper", dir, Options());
  EXPECT_FALSE(hidden.ok);
  EXPECT_NE(hidden.message.find("reads action(3) at step 0 but the hopper has nu = 3 (valid 0..2)"),
            std::string::npos)
      << hidden.message;
  // contacts are bounded by the step's contact count
  CheckResult contact = CheckCandidate(Reward("r.add(\"x\", s.contact_geom1(s.contact_count()));"),
                                       CodeKind::kReward, "hopper", dir, Options());
  EXPECT_FALSE(contact.ok);
  EXPECT_NE(contact.message.find("reads contact_geom1("), std::string::npos) << contact.message;
  EXPECT_NE(contact.message.find("but contact_count() is"), std::string::npos) << contact.message;
  // every in-range index is fine
  CheckResult in_range = CheckCandidate(
      Reward("double v = 0;\n for (int i = 0; i < s.nq(); ++i) v += s.qpos(i) - s.qpos_before(i);\n"
             " for (int i = 0; i < s.nv(); ++i) v += s.qvel(i) - s.qvel_before(i);\n"
             " for (int i = 0; i < s.nu(); ++i) v += s.action(i) + s.action_low(i) + s.action_high(i);\n"
             " for (int i = 0; i < s.contact_count(); ++i) v += s.contact_geom1(i) + s.contact_geom2(i);\n"
             " r.add(\"v\", v);"),
      CodeKind::kReward, "hopper", dir, Options());
  EXPECT_TRUE(in_range.ok) << in_range.Summary();
  fs::remove_all(dir);
}

TEST(Smoke, OutOfRangeReadInAnEvaluationIsReported) {
  std::string dir = testing::MakeTempDir();
  auto eval = [](const std::string& body) { return Evaluation(body + "\n m.set(\"task_score\", 0.5);"); };
  // one past the last step: clamped, so the metric is finite, but reported
  CheckResult past = CheckCandidate(eval("m.set(\"x\", ep.step(ep.length()).qpos(0));"),
                                    CodeKind::kEval, "hopper", dir, Options());
  EXPECT_FALSE(past.ok);
  EXPECT_EQ(past.stage, "run");
  std::smatch got;
  ASSERT_TRUE(std::regex_search(
      past.message, got,
      std::regex(R"(eval\.cpp reads ep\.step\((\d+)\) but ep\.length\(\) is (\d+) \(valid 0\.\.(\d+)\))")))
      << past.message;
  EXPECT_EQ(got[1], got[2]);
  EXPECT_EQ(std::stoi(got[3]), std::stoi(got[1]) - 1);
  EXPECT_NE(past.message.find("ep.last()"), std::string::npos) << past.message;
  CheckResult qvel = CheckCandidate(eval("m.set(\"x\", ep.last().qvel(6));"), CodeKind::kEval,
                                    "hopper", dir, Options());
  EXPECT_FALSE(qvel.ok);
  EXPECT_TRUE(std::regex_search(
      qvel.message,
      std::regex(R"(eval\.cpp reads qvel\(6\) at step \d+ but the hopper has nv = 6 \(valid 0\.\.5\))")))
      << qvel.message;
  // the examples stay in range
  CheckResult example = CheckCandidate(Example("hopper_eval"), CodeKind::kEval, "hopper", dir, Options());
  EXPECT_TRUE(example.ok) << example.Summary();
  fs::remove_all(dir);
}

TEST(Smoke, UnknownNameIsReportedByName) {
  std::string dir = testing::MakeTempDir();
  CheckResult r = CheckCandidate(Reward("r.add(\"h\", s.body(\"torsoo\").com().z);"), CodeKind::kReward,
                                 "hopper", dir, Options());
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.stage, "run");
  EXPECT_NE(r.message.find("\"torsoo\""), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("torso"), std::string::npos);
  fs::remove_all(dir);
}

TEST(Smoke, SegfaultAbortAndEndlessLoopAreCaught) {
  struct Case {
    std::string body, signal, needle;
  } cases[] = {
      {"volatile double* p = nullptr; r.add(\"x\", *p);", "SIGSEGV", "invalid memory access"},
      {"__builtin_trap();", "SIGILL", "illegal instruction"},
      {"volatile int z = 0; r.add(\"x\", (s.step() + 7) / z);", "SIGFPE", "arithmetic"},
      {"volatile double x = 0; for (;;) { x = x + s.qpos(0); if (x == -12345.678) break; } r.add(\"x\", x);", "",
       "did not return within"},
  };
  for (const auto& c : cases) {
    std::string dir = testing::MakeTempDir();
    CheckResult r = CheckCandidate(Reward(c.body), CodeKind::kReward, "hopper", dir, Options());
    EXPECT_FALSE(r.ok) << c.body;
    EXPECT_EQ(r.stage, "run") << c.body;
    EXPECT_EQ(r.worker.signal_name, c.signal) << c.body << ": " << r.message;
    EXPECT_NE(r.message.find(c.needle), std::string::npos) << r.message;
    fs::remove_all(dir);
  }
  // abort() is screened out; reach it through std::terminate instead
  std::string dir = testing::MakeTempDir();
  std::string lib = CompileUnscreened(
      "#include \"aro_api.h\"\nnamespace std { [[noreturn]] void terminate() noexcept; }\n"
      "extern \"C\" void aro_reward(const aro::StepView&, aro::RewardTerms&) { std::terminate(); }\n",
      dir);
  CheckResult r = SmokeTest(lib, CodeKind::kReward, "hopper", dir, Options().smoke);
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.worker.signal_name, "SIGABRT") << r.message;
  fs::remove_all(dir);
}

TEST(Smoke, CrashInAGlobalConstructorFailsAtLoad) {
  std::string dir = testing::MakeTempDir();
  std::string lib = CompileUnscreened(
      "#include \"aro_api.h\"\nstatic int Boom() { volatile int* volatile p = nullptr; return *p; }\n"
      "static int g = Boom();\n"
      "extern \"C\" void aro_reward(const aro::StepView&, aro::RewardTerms& r) { r.add(\"g\", g); }\n",
      dir);
  CheckResult r = SmokeTest(lib, CodeKind::kReward, "hopper", dir, Options().smoke);
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.stage, "load") << r.message;
  EXPECT_EQ(r.worker.signal_name, "SIGSEGV");
  fs::remove_all(dir);
}

TEST(Smoke, EvaluationChecks) {
  std::string dir = testing::MakeTempDir();
  const auto eval = Evaluation;
  CheckResult ok = CheckCandidate(eval("m.set(\"task_score\", aro::clamp01(ep.last().qpos(0)));"),
                                  CodeKind::kEval, "hopper", dir, Options());
  EXPECT_TRUE(ok.ok) << ok.Summary();
  CheckResult range = CheckCandidate(eval("m.set(\"task_score\", 2.0 + ep.length());"), CodeKind::kEval,
                                     "hopper", dir, Options());
  EXPECT_EQ(range.stage, "run");
  EXPECT_NE(range.message.find("[0, 1]"), std::string::npos) << range.message;
  CheckResult nan = CheckCandidate(eval("m.set(\"task_score\", 0.5); m.set(\"v\", 0.0 / (ep.length() - ep.length()));"),
                                   CodeKind::kEval, "hopper", dir, Options());
  EXPECT_EQ(nan.stage, "run");
  EXPECT_NE(nan.message.find("\"v\" is NaN"), std::string::npos) << nan.message;
  fs::remove_all(dir);
}

TEST(Smoke, ForbiddenIncludeIsRejectedBeforeCompiling) {
  std::string dir = testing::MakeTempDir();
  CheckResult r = CheckCandidate("#include <cstdlib>\n" + Reward("r.add(\"x\", 1);"), CodeKind::kReward,
                                 "hopper", dir, Options());
  EXPECT_EQ(r.stage, "screen");
  EXPECT_NE(r.message.find("line 1"), std::string::npos);
  EXPECT_FALSE(fs::exists(dir + "/reward.cpp"));  // the compiler never saw it
  fs::remove_all(dir);
}

// ---------------------------------------------------------------- sandbox

TEST(Sandbox, SocketIsBlocked) {
  std::string dir = testing::MakeTempDir();
  std::string lib = CompileUnscreened(
      "#include \"aro_api.h\"\nextern \"C\" int socket(int, int, int);\n"
      "extern \"C\" void aro_reward(const aro::StepView&, aro::RewardTerms& r) { r.add(\"s\", socket(2, 1, 0)); }\n",
      dir);
  CheckResult r = SmokeTest(lib, CodeKind::kReward, "hopper", dir, Options().smoke);
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.worker.signal_name, "SIGSYS");
  EXPECT_NE(r.message.find("generated code tried to open a network socket"), std::string::npos) << r.message;
  fs::remove_all(dir);
}

TEST(Sandbox, ExecveIsBlocked) {
  std::string dir = testing::MakeTempDir();
  std::string lib = CompileUnscreened(
      "#include \"aro_api.h\"\nextern \"C\" int execve(const char*, char* const*, char* const*);\n"
      "extern \"C\" void aro_reward(const aro::StepView&, aro::RewardTerms& r) {\n"
      "  char* argv[] = {nullptr};\n  r.add(\"e\", execve(\"/bin/true\", argv, argv));\n}\n",
      dir);
  CheckResult r = SmokeTest(lib, CodeKind::kReward, "hopper", dir, Options(/*fork_only=*/false).smoke);
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.worker.signal_name, "SIGSYS");
  EXPECT_NE(r.message.find("run another program"), std::string::npos) << r.message;
  fs::remove_all(dir);
}

TEST(Sandbox, ForkIsBlockedButThreadsAreNot) {
  WorkerSpec spec;
  spec.sandbox = true;
  spec.sandbox_options.writable_dir = testing::MakeTempDir();
  spec.timeout_s = 20;
  spec.entry = [](ChildChannel& ch) {
    // a thread through clone(CLONE_THREAD) must work
    std::thread t([] {});
    t.join();
    ch.Send({{"type", "thread_ok"}});
    pid_t p = fork();
    ch.Send({{"type", "forked"}, {"pid", p}});
    return 0;
  };
  auto w = Worker::Start(std::move(spec));
  ASSERT_TRUE(w.ok()) << w.error();
  const WorkerExit& x = (*w)->Wait();
  ASSERT_GE((*w)->messages().size(), 1u);
  EXPECT_EQ((*w)->messages()[0].at("type"), "thread_ok");  // the test's own message
  EXPECT_EQ(x.signal_name, "SIGSYS") << x.Describe();
  EXPECT_NE(x.violation.find("start a new process"), std::string::npos) << x.Describe();
}

TEST(Sandbox, WritesOutsideTheCandidateFolderAreBlocked) {
  if (LandlockAbi() == 0) GTEST_SKIP() << "Landlock is not available on this kernel: " << DescribeSandboxSupport();
  std::string dir = testing::MakeTempDir("aro_candidate");
  std::string outside_dir = testing::MakeTempDir("aro_outside");
  std::string outside = outside_dir + "/escape.txt";
  std::string lib = CompileUnscreened(
      "#include \"aro_api.h\"\nextern \"C\" void* fopen(const char*, const char*);\n"
      "extern \"C\" int fclose(void*);\n"
      "extern \"C\" void aro_reward(const aro::StepView&, aro::RewardTerms& r) {\n"
      "  void* in = fopen(\"inside.txt\", \"w\");\n  if (in) fclose(in);\n"
      "  void* out = fopen(\"" + outside + "\", \"w\");\n  if (out) fclose(out);\n"
      "  r.add(\"inside\", in ? 1 : 0);\n  r.add(\"outside\", out ? 1 : 0);\n}\n",
      dir);
  SmokeOptions so = Options().smoke;
  so.steps = 3;
  CheckResult r = SmokeTest(lib, CodeKind::kReward, "hopper", dir, so);
  ASSERT_TRUE(r.ok) << r.Summary();
  EXPECT_TRUE(r.run["sandbox"].value("landlock", false));
  EXPECT_EQ(r.run["terms"]["inside"].value("min", -1.0), 1.0);
  EXPECT_EQ(r.run["terms"]["outside"].value("max", -1.0), 0.0);
  EXPECT_TRUE(fs::exists(dir + "/inside.txt"));
  EXPECT_FALSE(fs::exists(outside));
  // where Landlock is missing, seccomp denies writes altogether
  so.sandbox.landlock = false;
  CheckResult f = SmokeTest(lib, CodeKind::kReward, "hopper", dir, so);
  EXPECT_FALSE(f.ok);
  EXPECT_EQ(f.worker.signal_name, "SIGSYS");
  EXPECT_NE(f.message.find("write a file"), std::string::npos) << f.message;
  EXPECT_FALSE(fs::exists(outside));
  fs::remove_all(dir);
  fs::remove_all(outside_dir);
}

TEST(Sandbox, LoaderRefusesUntrustedCodeOutsideTheSandbox) {
  auto code = GeneratedCode::Load("/nonexistent.so", CodeKind::kReward);
  ASSERT_FALSE(code.ok());
  EXPECT_NE(code.error().find("outside the sandbox"), std::string::npos);
}

// ---------------------------------------------------------------- workers

TEST(Worker, ExchangesMessagesBothWays) {
  WorkerSpec spec;
  spec.timeout_s = 20;
  spec.entry = [](ChildChannel& ch) {
    std::string line;
    while (ch.ReadLine(&line)) {
      if (line == "quit") break;
      ch.Send({{"type", "echo"}, {"text", line}});
    }
    std::fprintf(stderr, "child done\n");
    return 5;
  };
  std::vector<std::string> got;
  auto w = Worker::Start(std::move(spec), [&](const nlohmann::json& j) { got.push_back(j.value("text", "")); });
  ASSERT_TRUE(w.ok());
  ASSERT_TRUE((*w)->SendLine("hello").ok());
  ASSERT_TRUE((*w)->SendLine("world").ok());
  ASSERT_TRUE((*w)->SendLine("quit").ok());
  const WorkerExit& x = (*w)->Wait();
  EXPECT_TRUE(x.exited);
  EXPECT_EQ(x.exit_code, 5);
  EXPECT_EQ(got, (std::vector<std::string>{"hello", "world"}));
  ASSERT_FALSE(x.stderr_tail.empty());
  EXPECT_EQ(x.stderr_tail.back(), "child done");
  // sending to a finished child is an error, not a SIGPIPE
  EXPECT_FALSE((*w)->SendLine("late").ok());
}

TEST(Worker, TimeoutKillsAnEndlessChild) {
  WorkerSpec spec;
  spec.timeout_s = 0.5;
  spec.entry = [](ChildChannel&) {
    std::fprintf(stderr, "spinning\n");
    for (volatile long i = 0;; ++i) {
    }
    return 0;
  };
  auto w = Worker::Start(std::move(spec));
  ASSERT_TRUE(w.ok());
  const WorkerExit& x = (*w)->Wait();
  EXPECT_TRUE(x.timed_out);
  EXPECT_EQ(x.signal_name, "SIGKILL");
  EXPECT_LT(x.seconds, 5.0);
  EXPECT_NE(x.Describe().find("timed out"), std::string::npos);
  EXPECT_EQ(x.stderr_tail, std::vector<std::string>{"spinning"});
}

TEST(Worker, CpuLimitGivesSigxcpu) {
  WorkerSpec spec;
  spec.sandbox = true;
  spec.sandbox_options.writable_dir = testing::MakeTempDir();
  spec.sandbox_options.cpu_seconds = 1;
  // wall clock far above the CPU limit: on a loaded machine 1 s of CPU can
  // take tens of seconds
  spec.timeout_s = 120;
  spec.entry = [](ChildChannel&) {
    for (volatile long i = 0;; ++i) {
    }
    return 0;
  };
  auto w = Worker::Start(std::move(spec));
  ASSERT_TRUE(w.ok());
  const WorkerExit& x = (*w)->Wait();
  EXPECT_EQ(x.signal_name, "SIGXCPU") << x.Describe();
}

TEST(Worker, MemoryBlowUpIsContained) {
  WorkerSpec spec;
  spec.sandbox = true;
  spec.sandbox_options.writable_dir = testing::MakeTempDir();
  spec.sandbox_options.memory_mb = 512;
  spec.timeout_s = 120;  // touching 512 MB is slow on a loaded machine
  spec.entry = [](ChildChannel&) {
    std::vector<char*> blocks;
    for (;;) {
      char* p = new char[64 << 20];
      for (size_t i = 0; i < (64u << 20); i += 4096) p[i] = 1;
      blocks.push_back(p);
    }
    return 0;
  };
  auto w = Worker::Start(std::move(spec));
  ASSERT_TRUE(w.ok());
  const WorkerExit& x = (*w)->Wait();
  EXPECT_EQ(x.signal_name, "SIGABRT") << x.Describe();
  EXPECT_NE(x.Describe().find("out of memory"), std::string::npos) << x.Describe();
}

TEST(Worker, ExecModeReportsExitAndSandboxLayers) {
  WorkerSpec spec;
  spec.args = {"worker", "ping"};
  spec.sandbox = true;
  spec.sandbox_options.writable_dir = testing::MakeTempDir();
  spec.timeout_s = 20;
  auto w = Worker::Start(std::move(spec));
  ASSERT_TRUE(w.ok());
  const WorkerExit& x = (*w)->Wait();
  EXPECT_TRUE(x.ok()) << x.Describe();
  ASSERT_EQ((*w)->messages().size(), 1u);
  const auto& layers = (*w)->messages()[0]["layers"];
  EXPECT_TRUE(layers.value("seccomp", false));
  EXPECT_EQ(layers.value("landlock", false), LandlockAbi() > 0);
}

TEST(Worker, SignalNames) {
  EXPECT_EQ(SignalName(SIGSEGV), "SIGSEGV");
  EXPECT_EQ(SignalName(SIGXCPU), "SIGXCPU");
  EXPECT_EQ(SignalName(SIGKILL), "SIGKILL");
  EXPECT_EQ(SignalName(SIGFPE), "SIGFPE");
}

}  // namespace
}  // namespace aro

int main(int argc, char** argv) {
  // this binary doubles as the worker executable for exec-mode tests, with
  // the product's MuJoCo handlers there
  if (!aro::InstallMujocoHandlers()) return 3;
  int worker = aro::SmokeWorkerMain(argc, argv);
  if (worker >= 0) return worker;
  aro::testing::InstallMujocoGuard();
  ::testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
