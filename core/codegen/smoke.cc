#include "core/codegen/smoke.h"

#include <signal.h>
#include <sys/time.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <optional>
#include <random>

#include "core/codegen/episode_view.h"
#include "core/codegen/loader.h"
#include "core/codegen/read_only_guard.h"
#include "core/codegen/signal_safe.h"
#include "core/common/fs.h"
#include "core/common/paths.h"
#include "core/protocol/smoke_messages.h"
#include "core/sim/env.h"
#include "core/sim/episode.h"
#include "core/sim/robot.h"
#include "core/sim/rollout.h"

namespace aro {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr int kExitCallTimeout = 71;

// ---------------------------------------------------------------------------
// child side: per-call CPU-time bound

volatile sig_atomic_t g_call_step = 0;
const char* g_call_what = "reward";
double g_call_ms = 0;
int g_msg_fd = -1;

using signal_safe::Append;
using signal_safe::AppendInt;

void OnCallTimeout(int) {
  char msg[300];
  size_t n = 0;
  msg[0] = 0;
  Append(msg, &n, sizeof(msg), "the ");
  Append(msg, &n, sizeof(msg), g_call_what);
  Append(msg, &n, sizeof(msg), " function did not return within ");
  AppendInt(msg, &n, sizeof(msg), static_cast<long>(g_call_ms));
  Append(msg, &n, sizeof(msg), " ms of CPU time (call at step ");
  AppendInt(msg, &n, sizeof(msg), g_call_step);
  Append(msg, &n, sizeof(msg), "): an endless loop? Every loop must be bounded and cheap.");
  char line[500];
  size_t m = 0;
  line[0] = 0;
  Append(line, &m, sizeof(line), "{\"type\":\"result\",\"ok\":false,\"stage\":\"run\",\"message\":\"");
  Append(line, &m, sizeof(line), msg);
  Append(line, &m, sizeof(line), "\"}\n");
  if (g_msg_fd >= 0) (void)!write(g_msg_fd, line, m);
  (void)!write(2, "aro smoke: ", 11);
  (void)!write(2, msg, n);
  (void)!write(2, "\n", 1);
  _exit(kExitCallTimeout);
}

void InstallCallTimer() {
  struct sigaction sa {};
  sa.sa_handler = &OnCallTimeout;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGPROF, &sa, nullptr);
}

// arms the CPU-time bound around one call
class CallBound {
 public:
  CallBound(const char* what, double ms, int step) {
    g_call_what = what;
    g_call_ms = ms;
    g_call_step = step;
    long us = static_cast<long>(ms * 1000);
    itimerval t{};
    t.it_value.tv_sec = us / 1000000;
    t.it_value.tv_usec = us % 1000000;
    setitimer(ITIMER_PROF, &t, nullptr);
  }
  ~CallBound() {
    itimerval zero{};
    setitimer(ITIMER_PROF, &zero, nullptr);
  }
};

std::string Names(const mjModel* m, int type, int count) {
  std::string s;
  int shown = 0;
  for (int i = 0; i < count && shown < 40; ++i) {
    const char* n = mj_id2name(m, type, i);
    if (n == nullptr || *n == 0) continue;
    s += (shown++ ? ", " : "") + std::string(n);
  }
  return s.empty() ? "(none named)" : s;
}

std::string UnknownNamesMessage(const mjModel* m, const std::vector<std::string>& unknown) {
  std::string s = "unknown name";
  s += unknown.size() > 1 ? "s " : " ";
  for (size_t i = 0; i < unknown.size(); ++i) s += (i ? ", \"" : "\"") + unknown[i] + "\"";
  s += ": the robot has bodies " + Names(m, mjOBJ_BODY, m->nbody) + "; joints " +
       Names(m, mjOBJ_JOINT, m->njnt) + "; geoms " + Names(m, mjOBJ_GEOM, m->ngeom) +
       ". Use one of these names exactly.";
  return s;
}

bool ValidName(const char* name, std::string* why) {
  if (name == nullptr || *name == 0) return *why = "an empty name", false;
  size_t len = strnlen(name, 64);
  if (len >= static_cast<size_t>(RewardTerms::kMaxName))
    return *why = "a name longer than 31 characters", false;
  for (size_t i = 0; i < len; ++i)
    if (static_cast<unsigned char>(name[i]) < 32 || static_cast<unsigned char>(name[i]) > 126)
      return *why = "a name with non-printable characters (use string literals)", false;
  return true;
}

struct Stat {
  double sum = 0, min = std::numeric_limits<double>::infinity(),
         max = -std::numeric_limits<double>::infinity();
  int n = 0;
  void Add(double v) {
    sum += v;
    min = std::min(min, v);
    max = std::max(max, v);
    ++n;
  }
  json ToJson() const { return {{"mean", n ? sum / n : 0.0}, {"min", min}, {"max", max}, {"n", n}}; }
};

// the candidate's source file, as the compiler wrote it
std::string SourceFile(CodeKind kind) { return std::string(CodeKindName(kind)) + ".cpp"; }

SmokeResultMessage Fail(const std::string& stage, const std::string& message) {
  return {false, stage, message};
}

double Now() { return MonotonicSeconds(); }

// The reward's and termination's calls during a smoke test: each under the
// read-only guard (the first write is kept, by whom and when) and a CPU-time
// bound, the reward's call times summed.
class SmokeCalls {
 public:
  SmokeCalls(const GeneratedCode& code, double call_ms, const int* step_index)
      : reward_(code.reward()), terminate_(code.terminate()), call_ms_(call_ms), step_(step_index) {}
  // installs the wrappers; the env calls them, checks happen between steps
  void Install(Env& env) {
    env.SetReward([this](const StepView& s, RewardTerms& r) {
      Watch(s);
      {
        CallBound bound("reward", call_ms_, *step_);
        double t0 = Now();
        reward_(s, r);
        double dt = Now() - t0;
        call_s_ += dt;
        call_max_s_ = std::max(call_max_s_, dt);
      }
      Check("aro_reward", s);
    });
    if (terminate_ == nullptr) return;
    env.SetTermination([this](const StepView& s) {
      Watch(s);
      bool done;
      {
        CallBound bound("termination", call_ms_, *step_);
        done = terminate_(s);
      }
      Check("aro_terminate", s);
      return done;
    });
  }
  // the first write to the simulation, described ("" when none)
  std::string WriteProblem() const {
    if (!write_) return "";
    return DescribeStateWrite(*write_, SourceFile(CodeKind::kReward), write_entry_, write_step_);
  }
  bool has_terminate() const { return terminate_ != nullptr; }
  double call_s() const { return call_s_; }
  double call_max_s() const { return call_max_s_; }

 private:
  void Watch(const StepView& s) { guard_.SnapshotStep(s.raw()); }
  void Check(const char* entry, const StepView& s) {
    auto w = guard_.RestoreIfWritten();
    if (w && !write_) write_ = std::move(w), write_entry_ = entry, write_step_ = s.step();
  }

  RewardEntry reward_;
  TerminateEntry terminate_;
  double call_ms_;
  const int* step_;
  double call_s_ = 0, call_max_s_ = 0;
  ReadOnlyGuard guard_;
  std::optional<StateWrite> write_;
  std::string write_entry_;
  int write_step_ = -1;
};

// What is wrong with the reward's step `step_index` ("" when nothing): a
// write to the simulation, an unknown name, an out-of-range read, too many
// or no terms, a bad name or a non-finite value. Valid terms go to `stats`.
std::string RewardStepProblem(const SmokeCalls& calls, const Env& env, int step_index,
                              std::map<std::string, Stat>* stats) {
  if (std::string write = calls.WriteProblem(); !write.empty()) return write;
  const StepData& raw = env.view().raw();
  const auto* lookup = static_cast<const NameLookup*>(raw.lookup_ctx);
  if (!lookup->unknown_names().empty()) return UnknownNamesMessage(env.model(), lookup->unknown_names());
  // before the NaN check: an out-of-range read is the likelier cause of a NaN
  if (const BadAccess* b = FirstBadAccess(raw.bad_access))
    return DescribeBadAccess(*b, SourceFile(CodeKind::kReward), env.spec().name);
  const RewardTerms& t = env.last_terms();
  if (t.overflow())
    return "the reward adds more than " + std::to_string(RewardTerms::kMaxTerms) +
           " distinct terms; merge terms so there are at most 16";
  if (t.count() == 0)
    return "the reward added no terms at step " + std::to_string(step_index) +
           "; call r.add(\"name\", value) for each term on every step";
  for (int i = 0; i < t.count(); ++i) {
    std::string why;
    if (!ValidName(t.name(i), &why))
      return "reward term " + std::to_string(i) + " has " + why +
             "; use short string literals such as r.add(\"forward\", v)";
    double v = t.value(i);
    if (!std::isfinite(v))
      return std::string("reward term \"") + t.name(i) + "\" is " + (std::isnan(v) ? "NaN" : "infinite") +
             " at step " + std::to_string(step_index) + " (episode step " +
             std::to_string(env.episode_step() - 1) +
             "); guard divisions and the arguments of sqrt, log, acos and pow";
    (*stats)[t.name(i)].Add(v);
  }
  return "";
}

SmokeResultMessage RunReward(const SmokeRequest& req, const GeneratedCode& code, Env& env) {
  const int steps = req.steps;
  const uint64_t seed = req.seed;
  int step_index = 0;
  SmokeCalls calls(code, req.reward_call_ms, &step_index);
  calls.Install(env);
  // steps, not episodes, are counted: episodes follow one another until
  // `steps` steps are done, episode k seeded with EpisodeSeed(seed, k)
  Rng rng(seed);
  ActionSource random = UniformRandomActions(env, &rng);
  EpisodeStepper stepper(env);
  const double* obs = stepper.Begin(EpisodeSeed(seed, 0));
  std::map<std::string, Stat> stats;
  Stat total;
  int episodes = 1, terminations = 0;
  std::vector<double> action(env.act_dim());
  for (step_index = 0; step_index < steps; ++step_index) {
    random(obs, action.data());
    StepOutcome out = stepper.Step(action.data());
    obs = env.observation();
    if (std::string problem = RewardStepProblem(calls, env, step_index, &stats); !problem.empty())
      return Fail("run", problem);
    total.Add(out.reward);
    if (stepper.done()) {
      terminations += out.terminated;
      if (step_index + 1 < steps) obs = stepper.Begin(EpisodeSeed(seed, episodes++));
    }
  }
  json terms = json::object();
  for (const auto& [name, s] : stats) terms[name] = s.ToJson();
  return {true,
          "ok",
          "the reward ran " + std::to_string(steps) + " steps, all values finite",
          {{"steps", steps},
           {"episodes", episodes},
           {"terminations", terminations},
           {"has_terminate", calls.has_terminate()},
           {"terms", terms},
           {"reward", total.ToJson()},
           {"call_us_mean", steps > 0 ? 1e6 * calls.call_s() / steps : 0.0},
           {"call_us_max", 1e6 * calls.call_max_s()}}};
}

// random-action episodes of at most max_steps steps, episode k seeded with
// EpisodeSeed(seed, k)
std::vector<RecordedEpisode> RecordRandomEpisodes(Env& env, int episodes, int max_steps,
                                                  uint64_t seed) {
  Rng rng(seed);
  ActionSource random = UniformRandomActions(env, &rng);
  RolloutLimits limits;
  limits.max_steps = max_steps;
  EpisodeRecorder recorder;
  std::vector<RecordedEpisode> out;
  for (int e = 0; e < episodes; ++e) {
    Rollout(env, random, EpisodeSeed(seed, e), &recorder, limits);
    out.push_back(recorder.TakeEpisode());
  }
  return out;
}

SmokeResultMessage RunEval(const SmokeRequest& req, const GeneratedCode& code, Env& env) {
  const int steps = std::max(1, req.steps);
  const int episodes = std::max(1, req.episodes);
  const double call_ms = req.eval_call_ms;
  std::vector<RecordedEpisode> recorded;
  for (const auto& f : req.episode_files) {
    auto ep = LoadEpisode(f);
    if (!ep) return Fail("run", "cannot read the recorded episode " + f + ": " + ep.error());
    recorded.push_back(std::move(*ep));
  }
  for (RecordedEpisode& ep : RecordRandomEpisodes(env, episodes, steps, req.seed))
    recorded.push_back(std::move(ep));

  std::map<std::string, Stat> stats;
  double call_max_s = 0;
  int index = 0;
  for (const RecordedEpisode& ep : recorded) {
    if (ep.length() == 0) continue;
    auto view = EpisodeView::Create(env.model(), ep, env.dt());
    if (!view) return Fail("run", view.error());
    Metrics metrics;
    double t0 = Now();
    Status read_only = Status::Ok();
    {
      CallBound bound("evaluation", call_ms, index);
      read_only = code.Evaluate(**view, metrics, SourceFile(CodeKind::kEval));
    }
    if (!read_only) return Fail("run", read_only.error() + " (episode " + std::to_string(index) + ")");
    call_max_s = std::max(call_max_s, Now() - t0);
    const auto& unknown = (*view)->lookup()->unknown_names();
    if (!unknown.empty()) return Fail("run", UnknownNamesMessage(env.model(), unknown));
    if (const BadAccess* b = (*view)->bad_access())
      return Fail("run", DescribeBadAccess(*b, SourceFile(CodeKind::kEval), env.spec().name) +
                             " (episode " + std::to_string(index) + ")");
    bool has_score = false;
    for (int i = 0; i < metrics.count(); ++i) {
      std::string why;
      if (!ValidName(metrics.name(i), &why))
        return Fail("run", "metric " + std::to_string(i) + " has " + why +
                               "; use short string literals such as m.set(\"distance\", d)");
      double v = metrics.value(i);
      std::string name = metrics.name(i);
      if (!std::isfinite(v))
        return Fail("run", "metric \"" + name + "\" is " + (std::isnan(v) ? "NaN" : "infinite") +
                               " on episode " + std::to_string(index) + " (" +
                               std::to_string(ep.length()) +
                               " steps); guard divisions and the arguments of sqrt, log, acos and pow");
      if (name == "task_score") {
        has_score = true;
        if (v < 0 || v > 1)
          return Fail("run", "task_score is " + std::to_string(v) + " on episode " +
                                 std::to_string(index) +
                                 "; it must lie in [0, 1]: wrap it in aro::clamp01(...)");
      }
      stats[name].Add(v);
    }
    if (!has_score)
      return Fail("run", "the evaluation did not set \"task_score\" on episode " +
                             std::to_string(index) + "; call m.set(\"task_score\", aro::clamp01(...)) on every path");
    ++index;
  }
  json metrics = json::object();
  for (const auto& [name, s] : stats) metrics[name] = s.ToJson();
  return {true,
          "ok",
          "the evaluation ran on " + std::to_string(index) + " episodes, all metrics finite",
          {{"episodes", index}, {"metrics", metrics}, {"call_us_max", 1e6 * call_max_s}}};
}

// the child's messages that are smoke messages, in order
std::vector<SmokeMessage> SmokeMessages(const std::vector<json>& lines) {
  std::vector<SmokeMessage> out;
  for (const json& line : lines)
    if (auto m = SmokeMessageFromJson(line)) out.push_back(std::move(m).value());
  return out;
}

std::string StageOfCrash(const std::vector<SmokeMessage>& messages) {
  for (const auto& m : messages)
    if (std::holds_alternative<SmokeLoadedMessage>(m)) return "run";
  return "load";
}

void Send(ChildChannel& channel, const SmokeMessage& message) {
  channel.Send(SmokeMessageToJson(message));
}

}  // namespace

// ---------------------------------------------------------------------------
// child

int RunSmokeWorker(const SmokeRequest& req, ChildChannel& channel) {
  if (!ActiveSandbox().seccomp) {
    Status s = EnterSandboxFromEnvironment();
    if (!s.ok()) {
      Send(channel, Fail("load", "the sandbox could not be set up: " + s.error()));
      return 3;
    }
  }
  g_msg_fd = channel.out_fd();
  InstallCallTimer();
  Send(channel, SmokeSandboxMessage{ActiveSandbox().ToJson()});
  CodeKind kind;
  if (!ParseCodeKind(req.kind, &kind)) {
    Send(channel, Fail("load", "bad smoke request: kind must be reward or eval"));
    return 2;
  }
  auto env = Env::Create(req.robot);
  if (!env) {
    Send(channel, Fail("run", "cannot create the robot: " + env.error()));
    return 2;
  }
  // trusted only when no sandbox was asked for (the caller's explicit choice)
  auto code = GeneratedCode::Load(req.library, kind, req.unsandboxed);
  if (!code) {
    Send(channel, Fail("load", code.error()));
    return 1;
  }
  Send(channel, SmokeLoadedMessage{});
  SmokeResultMessage result =
      kind == CodeKind::kReward ? RunReward(req, **code, **env) : RunEval(req, **code, **env);
  Send(channel, result);
  return result.ok ? 0 : 1;
}

int SmokeWorkerMain(int argc, char** argv) {
  if (argc < 3 || std::strcmp(argv[1], "worker") != 0) return -1;
  ChildChannel channel = ChildChannel::FromEnvironment();
  if (std::strcmp(argv[2], "ping") == 0) {
    // start-up probe: enter the sandbox and answer
    Status s = EnterSandboxFromEnvironment();
    Send(channel, SmokeReadyMessage{s.ok(), ActiveSandbox().ToJson()});
    return s.ok() ? 0 : 3;
  }
  if (std::strcmp(argv[2], "smoke") != 0 || argc < 4) return -1;
  json req = json::parse(argv[3], nullptr, /*allow_exceptions=*/false);
  if (req.is_discarded()) {
    Send(channel, Fail("load", "bad smoke request (not JSON)"));
    return 2;
  }
  return RunSmokeWorker(SmokeRequest::FromJson(req), channel);
}

// ---------------------------------------------------------------------------
// parent

std::string DefaultSmokeWorkerProgram() {
  std::string self = SelfExecutable();
  std::string lean = (fs::path(self).parent_path() / "aro_smoke_worker").string();
  std::error_code ec;
  return fs::exists(lean, ec) ? lean : self;
}

std::vector<CodeDiagnostic> CheckResult::Diagnostics() const {
  std::vector<CodeDiagnostic> out;
  for (const ScreenIssue& i : screen.issues)
    out.push_back({"", i.line, 0, "screen", i.what + ": " + i.message});
  for (const Diagnostic& d : compile.diagnostics)
    out.push_back({d.file, d.line, d.column, d.severity, d.message});
  return out;
}

json CheckResult::ToJson() const {
  json issues = json::array();
  for (const auto& i : screen.issues)
    issues.push_back({{"line", i.line}, {"what", i.what}, {"message", i.message}});
  json j = {{"ok", ok},           {"stage", stage},
            {"message", message}, {"screen", issues},
            {"diagnostics", DiagnosticsToJson(Diagnostics())}};
  if (!compile.key.empty() || !compile.condensed.empty()) j["compile"] = compile.ToJson();
  if (!run.is_null()) j["run"] = run;
  if (worker.exited || worker.signal || worker.timed_out) j["worker"] = worker.ToJson();
  return j;
}

std::string CheckResult::Summary() const {
  if (ok) return "OK: " + message;
  return "FAILED at " + stage + ": " + message;
}

CheckResult SmokeTest(const std::string& library, CodeKind kind, const std::string& robot,
                      const std::string& candidate_dir, const SmokeOptions& o) {
  CheckResult r;
  std::error_code ec;
  std::string dir = fs::absolute(candidate_dir, ec).string();
  std::string lib = fs::absolute(library, ec).string();
  SmokeRequest req;
  req.kind = CodeKindName(kind);
  req.robot = robot;
  req.library = lib;
  req.steps = o.steps;
  req.episodes = o.episodes;
  req.seed = o.seed;
  req.reward_call_ms = o.reward_call_ms;
  req.eval_call_ms = o.eval_call_ms;
  req.episode_files = o.episode_files;
  WorkerSpec spec;
  spec.sandbox = true;
  spec.sandbox_options = o.sandbox;
  spec.sandbox_options.writable_dir = dir;
  spec.timeout_s = o.timeout_s;
  spec.stderr_lines = 30;
  if (o.fork_only) {
    spec.entry = [req](ChildChannel& channel) { return RunSmokeWorker(req, channel); };
  } else {
    spec.program = o.worker_program.empty() ? DefaultSmokeWorkerProgram() : o.worker_program;
    spec.args = {"worker", "smoke", req.ToJson().dump()};
  }
  auto worker = Worker::Start(std::move(spec));
  if (!worker) {
    r.stage = "load";
    r.message = "cannot start the smoke-test worker: " + worker.error();
    return r;
  }
  r.worker = (*worker)->Wait();
  const std::vector<SmokeMessage> messages = SmokeMessages((*worker)->messages());
  const SmokeResultMessage* result = nullptr;
  const SmokeSandboxMessage* sandbox = nullptr;
  for (const SmokeMessage& m : messages) {
    if (const auto* res = std::get_if<SmokeResultMessage>(&m)) result = res;
    if (const auto* box = std::get_if<SmokeSandboxMessage>(&m)) sandbox = box;
  }
  if (result != nullptr) {
    r.run = SmokeMessageToJson(*result);
    if (sandbox != nullptr) r.run["sandbox"] = sandbox->layers;
    r.ok = result->ok && r.worker.ok();
    r.stage = r.ok ? "ok" : result->stage.empty() ? "run" : result->stage;
    r.message = result->message;
    if (!r.ok && result->ok) {
      r.stage = "run";
      r.message = "the worker " + r.worker.Describe();
    }
    return r;
  }
  // no result: the child died (crash, sandbox kill, timeout)
  r.stage = StageOfCrash(messages);
  std::string when = r.stage == "load" ? "while loading the library" : "while running the code";
  r.message = "the " + std::string(kind == CodeKind::kReward ? "reward" : "evaluation") +
              " code " + r.worker.Describe() + " (" + when + ")";
  // the last stderr lines often say what happened (assertions, bad_alloc)
  std::string tail;
  int shown = 0;
  for (auto it = r.worker.stderr_tail.rbegin(); it != r.worker.stderr_tail.rend() && shown < 5; ++it, ++shown)
    tail = *it + (tail.empty() ? "" : "\n") + tail;
  if (!tail.empty() && r.worker.violation.empty()) r.message += "; last stderr lines:\n" + tail;
  return r;
}

CheckResult CheckCandidate(const std::string& source, CodeKind kind, const std::string& robot,
                           const std::string& candidate_dir, const CheckOptions& o) {
  CheckResult r;
  auto spec = FindRobot(robot);
  if (!spec) {
    r.stage = "run";
    r.message = spec.error();
    return r;
  }
  r.screen = ScreenSource(source, kind);
  if (!r.screen.ok()) {
    r.stage = "screen";
    r.message = "the code was rejected before compiling:\n" + r.screen.Summary();
    return r;
  }
  r.compile = CompileCandidate(source, candidate_dir, CodeKindName(kind), o.compile);
  if (!r.compile.ok) {
    r.stage = "compile";
    r.message = "the code does not compile:\n" + r.compile.condensed;
    return r;
  }
  // the child runs in the candidate folder: a relative MJCF path is the
  // caller's, so it goes as the absolute one (RobotIdentity)
  CheckResult smoke =
      SmokeTest(r.compile.library_path, kind, RobotIdentity(*spec), candidate_dir, o.smoke);
  smoke.screen = r.screen;
  smoke.compile = r.compile;
  return smoke;
}

}  // namespace aro
