// [SECTION] config and summaries
// [SECTION] loop state
// [SECTION] safe points and commands
// [SECTION] LLM exchanges
// [SECTION] EE, RFG, EFG
// [SECTION] training workers
// [SECTION] evaluation, rendering, PE
// [SECTION] the iteration driver
#include "core/loop/loop.h"

#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <map>
#include <thread>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "core/codegen/worker.h"
#include "core/common/fs.h"
#include "core/common/paths.h"
#include "core/common/text.h"
#include "core/llm/modules.h"
#include "core/llm/prompts.h"
#include "core/llm/reply_parser.h"
#include "core/llm/transcript.h"
#include "core/loop/backend.h"
#include "core/loop/run_store.h"
#include "core/sim/describe.h"
#include "core/sim/robot.h"

namespace aro {

namespace fs = std::filesystem;

//-----------------------------------------------------------------------------
// [SECTION] config and summaries
//-----------------------------------------------------------------------------

nlohmann::json RunConfig::ToJson() const {
  return {{"robot", robot},
          {"task", task},
          {"iterations", iterations},
          {"steps", steps},
          {"candidates", candidates},
          {"jobs", jobs},
          {"eval_episodes", eval_episodes},
          {"repair_attempts", repair_attempts},
          {"seed", seed},
          {"sac_overrides", sac_overrides},
          {"train_timeout_s", train_timeout_s},
          {"render", render},
          {"render_quality", render_quality},
          {"keyframes_to_pe", keyframes_to_pe},
          {"best_checkpoint", best_checkpoint}};
}

RunConfig RunConfig::FromJson(const nlohmann::json& j) {
  RunConfig c;
  c.robot = j.value("robot", "");
  c.task = j.value("task", "");
  c.iterations = j.value("iterations", c.iterations);
  c.steps = j.value("steps", c.steps);
  c.candidates = j.value("candidates", c.candidates);
  c.jobs = j.value("jobs", c.jobs);
  c.eval_episodes = j.value("eval_episodes", c.eval_episodes);
  c.repair_attempts = j.value("repair_attempts", c.repair_attempts);
  c.seed = j.value("seed", c.seed);
  c.sac_overrides = j.value("sac_overrides", std::vector<std::string>{});
  c.train_timeout_s = j.value("train_timeout_s", 0.0);
  c.render = j.value("render", true);
  c.render_quality = j.value("render_quality", std::string("fast"));
  c.keyframes_to_pe = j.value("keyframes_to_pe", true);
  // runs made before the option existed evaluated the last policy
  c.best_checkpoint = j.value("best_checkpoint", false);
  return c;
}

const char* RunStatusName(RunStatus s) {
  switch (s) {
    case RunStatus::kRunning: return "running";
    case RunStatus::kSatisfied: return "satisfied";
    case RunStatus::kNotSatisfied: return "not_satisfied";
    case RunStatus::kFailed: return "failed";
    case RunStatus::kCancelled: return "cancelled";
  }
  return "?";
}

int PickBestIteration(const std::vector<IterationSummary>& iterations) {
  int best = -1;
  for (int i = 0; i < static_cast<int>(iterations.size()); ++i) {
    const auto& it = iterations[i];
    if (it.best_candidate < 0 || it.best_score < 0) continue;
    if (best < 0) {
      best = i;
      continue;
    }
    const auto& b = iterations[best];
    if (it.best_score > b.best_score + 1e-9) best = i;
    else if (std::fabs(it.best_score - b.best_score) <= 1e-9 && it.satisfied && !b.satisfied) best = i;
  }
  return best;
}

namespace {

// how long stopped training workers get to write their checkpoint
constexpr int kStopGraceSeconds = 120;

// the replay buffer of a whole run, in MB: a stored transition holds obs and
// next obs, the action (at most obs_dim values for our robots), reward and
// done as floats, and the buffer never holds more transitions than steps
double ReplayBufferMb(int obs_dim, int64_t steps) {
  const double transition_bytes = (3.0 * std::max(obs_dim, 1) + 2) * sizeof(float);
  return std::max<int64_t>(steps, 0) * transition_bytes / (1 << 20);
}

}  // namespace

int64_t TrainingFileLimitMb(int obs_dim, int64_t steps) {
  // twice the buffer, plus the networks and optimiser state, with room to spare
  return std::max<int64_t>(512, static_cast<int64_t>(2 * ReplayBufferMb(obs_dim, steps)) + 256);
}

int64_t TrainingMemoryLimitMb(int obs_dim, int64_t steps) {
  // LibTorch reserves a lot of address space, which RLIMIT_AS counts; a
  // resume holds the buffer twice while it loads the checkpoint
  return 8192 + static_cast<int64_t>(2 * ReplayBufferMb(obs_dim, steps));
}

namespace {

std::string NowIso() {
  std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return buf;
}

nlohmann::json LlmToJson(const LlmSettings& s) {
  // never the key: only the name of the variable that holds it
  return {{"provider", s.provider},   {"base_url", s.base_url},       {"model", s.model},
          {"api_key_env", s.api_key_env}, {"temperature", s.temperature}, {"max_tokens", s.max_tokens},
          {"timeout_s", s.timeout_s}, {"prompt_dir", s.prompt_dir},   {"transcript", s.transcript}};
}

LlmSettings LlmFromJson(const nlohmann::json& j) {
  LlmSettings s;
  s.provider = j.value("provider", s.provider);
  s.base_url = j.value("base_url", s.base_url);
  s.model = j.value("model", s.model);
  s.api_key_env = j.value("api_key_env", s.api_key_env);
  s.temperature = j.value("temperature", s.temperature);
  s.max_tokens = j.value("max_tokens", s.max_tokens);
  s.timeout_s = j.value("timeout_s", s.timeout_s);
  s.prompt_dir = j.value("prompt_dir", s.prompt_dir);
  s.transcript = j.value("transcript", s.transcript);
  return s;
}

std::string ReadOr(const std::string& path, const std::string& fallback = "") {
  auto r = ReadFile(path);
  return r ? *r : fallback;
}

nlohmann::json ReadJsonOr(const std::string& path) {
  auto r = ReadJson(path);
  return r ? *r : nlohmann::json();
}

// the policy file a candidate's evaluation episodes came from, relative to
// the candidate folder (eval/policy.json; older runs: the last policy)
std::string EvaluatedPolicy(const std::string& cand_dir) {
  nlohmann::json used = ReadJsonOr(cand_dir + "/eval/policy.json");
  return used.is_object() ? used.value("policy", std::string("train/policy.bin"))
                          : std::string("train/policy.bin");
}

// Fills the best-candidate fields of `summary` from its iterations.
void SetBest(const RunPaths& paths, RunSummary* summary) {
  int b = PickBestIteration(summary->iterations);
  if (b < 0) return;
  summary->best_iteration = summary->iterations[b].iteration;
  summary->best_candidate = summary->iterations[b].best_candidate;
  summary->best_score = summary->iterations[b].best_score;
  summary->best_dir = paths.cand(summary->best_iteration, summary->best_candidate);
  summary->best_policy = summary->best_dir + "/" + EvaluatedPolicy(summary->best_dir);
}

// RunRfg/RunEfg say "the reply could not be used" when even the follow-up
// gave no usable code: a failed attempt, unlike a provider error
bool IsParseFailure(const std::string& error) {
  return error.find("could not be used") != std::string::npos;
}

// One iteration's outcome as recorded on disk.
IterationSummary ReadIteration(const RunPaths& paths, int it, int candidates) {
  IterationSummary s;
  s.iteration = it;
  for (int c = 0; c < candidates; ++c) {
    CandidateSummary cs;
    cs.iteration = it;
    cs.candidate = c;
    cs.dir = paths.cand(it, c);
    auto st = ReadJsonOr(paths.status(it, c));
    cs.status = st.is_object() ? st.value("status", "pending") : "pending";
    cs.reason = st.is_object() ? st.value("reason", "") : "";
    cs.task_score = st.is_object() ? st.value("task_score", -1.0) : -1.0;
    if (cs.status == "evaluated" && cs.task_score > s.best_score) {
      s.best_score = cs.task_score;
      s.best_candidate = c;
    }
    s.candidates.push_back(cs);
  }
  auto v = ReadJsonOr(paths.verdict(it));
  if (v.is_object()) {
    s.judged = true;
    s.satisfied = v.value("satisfied", false);
    s.analysis = v.value("analysis", "");
    s.suggestions = v.value("suggestions", std::vector<std::string>{});
    s.wall_s = v.value("wall_s", 0.0);
  }
  return s;
}

}  // namespace

//-----------------------------------------------------------------------------
// [SECTION] loop state
//-----------------------------------------------------------------------------

struct AroLoop::Impl {
  AroLoop* self;
  RunPaths paths;
  std::unique_ptr<LlmProvider> provider;
  std::unique_ptr<TranscriptWriter> transcript;
  UsageMeter usage;
  std::unique_ptr<RecordingProvider> recording;
  std::unique_ptr<PromptLibrary> prompts;
  RobotSpec robot;
  std::string programmatic_description;
  std::string environment_code;
  std::string task;
  std::vector<std::string> suggestions;
  std::string reward_reflection;
  std::string previous_reward;           // the reward the last PE judged
  std::string user_reward;               // replaces the next training's reward
  std::optional<bool> verdict_override;  // applies to the next verdict
  std::vector<IterationSummary> done;
  std::vector<Worker*> live_workers;
  CancelToken cancel;
  int event_listener = 0;

  Impl(AroLoop* s, const std::string& root) : self(s), paths(root) {}

  void Emit(EventType type, int iteration, int candidate, const std::string& stage,
            const std::string& text = "", nlohmann::json data = nullptr) {
    Event e;
    e.type = type;
    e.iteration = iteration;
    e.candidate = candidate;
    e.stage = stage;
    e.text = text;
    e.data = std::move(data);
    self->events_.Publish(std::move(e));
  }

  bool Stopping() const { return self->stop_requested_.load(); }

  //---------------------------------------------------------------------------
  // [SECTION] safe points and commands
  //---------------------------------------------------------------------------

  void Apply(const Command& c) {
    switch (c.type) {
      case CommandType::kPause:
        if (!self->paused_.exchange(true)) {
          for (Worker* w : live_workers) ::kill(-w->pid(), SIGSTOP);
          Emit(EventType::kPaused, -1, -1, "");
        }
        break;
      case CommandType::kResume:
        if (self->paused_.exchange(false)) {
          for (Worker* w : live_workers) ::kill(-w->pid(), SIGCONT);
          Emit(EventType::kResumed, -1, -1, "");
        }
        break;
      case CommandType::kCancel:
        self->stop_requested_.store(true);
        break;
      case CommandType::kReplaceReward:
        user_reward = c.text;
        spdlog::info("user-edited reward queued for the next training");
        break;
      case CommandType::kEditTask:
        task = c.text;
        spdlog::info("task changed to: {}", task);
        break;
      case CommandType::kEditSuggestions:
        suggestions = c.lines;
        break;
      case CommandType::kOverrideVerdict:
        verdict_override = c.flag;
        break;
    }
  }

  // Drains commands; while paused, waits here (workers are stopped).
  void SafePoint() {
    while (true) {
      while (auto c = self->commands_.TryPop()) Apply(*c);
      if (!self->paused_.load() || Stopping()) return;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  }

  //---------------------------------------------------------------------------
  // [SECTION] LLM exchanges
  //---------------------------------------------------------------------------

  // A module call through the recording provider (transcript and usage),
  // streaming deltas as events.
  ModuleCall Call(const std::string& module, int it, int cand, int attempt) {
    ModuleCall call;
    call.provider = recording.get();
    call.prompts = prompts.get();
    call.tag = RequestTag{module, it, std::max(cand, 0), attempt, 0};
    call.cancel = &cancel;
    call.on_delta = [this, it, cand, module](const std::string& d) {
      Emit(EventType::kLlmDelta, it, cand, module, d);
    };
    return call;
  }

  template <typename T>
  Result<T> Exchanged(Result<T> r, const std::string& module, int it, int cand, int attempt) {
    Emit(EventType::kLlmExchange, it, cand, module, "",
         {{"module", module}, {"attempt", attempt}, {"ok", r.ok()}, {"error", r.ok() ? "" : r.error()}});
    return r;
  }

  //---------------------------------------------------------------------------
  // [SECTION] EE, RFG, EFG
  //---------------------------------------------------------------------------

  Result<std::string> EnvironmentDescription(int it) {
    std::string path = paths.env_description(it);
    if (FileExists(path)) return ReadOr(path);
    Emit(EventType::kStageStarted, it, -1, "ee");
    EeInputs in;
    in.robot = robot.name;
    in.task = task;
    in.environment_code = environment_code;
    in.programmatic_description = programmatic_description;
    in.suggestions = suggestions;
    SafePoint();
    if (Stopping()) return MakeError("stopped");
    auto description = Exchanged(RunEe(Call("ee", it, -1, 0), in), "ee", it, -1, 0);
    if (!description) return MakeError("EE: " + description.error());
    std::string text = *description;
    if (auto s = WriteFileAtomic(path, text); !s) return MakeError(s.error());
    Emit(EventType::kStageFinished, it, -1, "ee", "", {{"ok", true}});
    return text;
  }

  // Generates code with repair: ask, extract, check; on failure ask again
  // with the code and its errors. Returns the accepted code or the last error.
  struct Generated {
    std::string code;
    std::string library;
  };

  Result<Generated> GenerateWithRepair(int it, int cand, const std::string& kind,
                                       const std::string& description,
                                       const std::function<std::string(int)>& attempt_dir) {
    const bool reward = kind == "reward";
    const std::string module = reward ? "rfg" : "efg";
    const std::string function = reward ? kRewardFunction : kEvaluateFunction;
    const std::string file = reward ? "reward.cpp" : "eval.cpp";
    std::string example = ReadOr(AssetPath("examples/" + robot.name + (reward ? "_reward.cpp" : "_eval.cpp")),
                                 ReadOr(AssetPath(std::string("examples/hopper") + (reward ? "_reward.cpp" : "_eval.cpp"))));
    std::string last_code, errors;
    std::string last_error = "no attempt made";
    for (int a = 0; a < config().repair_attempts; ++a) {
      if (Stopping()) return MakeError("stopped");
      std::string dir = attempt_dir(a);
      // a finished attempt on disk (resume): reuse its outcome
      auto recorded = ReadJsonOr(dir + "/check.json");
      std::string code;
      CodeCheckOutcome check;
      if (recorded.is_object() && FileExists(dir + "/" + file)) {
        code = ReadOr(dir + "/" + file);
        check.ok = recorded.value("ok", false);
        check.stage = recorded.value("stage", "");
        check.message = recorded.value("message", "");
        check.library = recorded.value("library", "");
        if (check.ok && !FileExists(check.library)) check = CheckGeneratedCode(code, kind, robot.name, dir);
      } else {
        SafePoint();
        if (Stopping()) return MakeError("stopped");
        Result<CodeResult> extracted = MakeError("");
        if (reward) {
          RfgInputs in;
          in.robot = robot.name;
          in.task = task;
          in.environment_description = description;
          in.example_code = example;
          in.suggestions = suggestions;
          in.reward_reflection = reward_reflection;
          in.previous_code = previous_reward;
          in.last_code = last_code;
          in.errors = errors;
          extracted = Exchanged(RunRfg(Call(module, it, cand, a), in), module, it, cand, a);
        } else {
          EfgInputs in;
          in.robot = robot.name;
          in.task = task;
          in.environment_description = description;
          in.example_code = example;
          in.suggestions = suggestions;
          in.last_code = last_code;
          in.errors = errors;
          extracted = Exchanged(RunEfg(Call(module, it, cand, a), in), module, it, cand, a);
        }
        // a provider error (network, key, rules cannot read the task) ends the run;
        // a reply without usable code counts as a failed attempt
        if (!extracted && !IsParseFailure(extracted.error())) return MakeError(module + ": " + extracted.error());
        if (auto s = MakeDirs(dir); !s) return MakeError(s.error());
        if (!extracted) {
          check.ok = false;
          check.stage = "parse";
          check.message = extracted.error();
          code = "";
        } else {
          code = extracted->code;
          if (auto s = WriteFileAtomic(dir + "/" + file, code); !s) return MakeError(s.error());
          Emit(EventType::kStageStarted, it, cand, module + "_check");
          check = CheckGeneratedCode(code, kind, robot.name, dir);
        }
        if (auto s = WriteJsonAtomic(dir + "/check.json", check.ToJson()); !s) return MakeError(s.error());
      }
      Emit(EventType::kCodeChecked, it, cand, module, check.message,
           {{"kind", kind}, {"attempt", a}, {"ok", check.ok}, {"stage", check.stage}});
      if (check.ok) return Generated{code, check.library};
      last_code = code;
      errors = fmt::format("stage: {}\n{}", check.stage, check.message);
      last_error = errors;
    }
    return MakeError(fmt::format("{} failed after {} attempts; last error: {}", module,
                                 config().repair_attempts, last_error));
  }

  const RunConfig& config() const { return self->config_; }

  //---------------------------------------------------------------------------
  // [SECTION] training workers
  //---------------------------------------------------------------------------

  void WriteStatus(int it, int c, const std::string& status, const std::string& reason,
                   double score = -1) {
    nlohmann::json j{{"status", status}, {"reason", reason}, {"time", NowIso()}};
    if (score >= 0) j["task_score"] = score;
    (void)WriteJsonAtomic(paths.status(it, c), j);
    Emit(EventType::kCandidateStatus, it, c, "", reason, j);
  }

  std::string StatusOf(int it, int c) {
    auto j = ReadJsonOr(paths.status(it, c));
    return j.is_object() ? j.value("status", "") : "";
  }

  double TrainTimeout() const {
    if (config().train_timeout_s > 0) return config().train_timeout_s;
    // generous: two workers share two cores at roughly 60-130 steps/s each
    return 600.0 + static_cast<double>(config().steps) / 15.0;
  }

  // Trains every candidate that has a reward and no final status, at most
  // `jobs` at once. Returns false when stopped.
  bool TrainCandidates(int it, const std::vector<int>& cands) {
    std::vector<int> queue;
    for (int c : cands) {
      std::string s = StatusOf(it, c);
      if (s == "trained" || s == "evaluated" || s == "failed") continue;
      queue.push_back(c);
    }
    if (queue.empty()) return true;
    Emit(EventType::kStageStarted, it, -1, "train", "", {{"candidates", queue}});
    struct Running {
      int cand;
      std::unique_ptr<Worker> worker;
      long long last_step = 0;
      bool nan = false;
      std::string error;
    };
    std::vector<std::unique_ptr<Running>> running;
    size_t next = 0;
    int jobs = std::max(1, config().jobs);
    while (next < queue.size() || !running.empty()) {
      SafePoint();
      if (Stopping()) {
        // ask first: a worker that gets SIGTERM checkpoints before it exits,
        // so the resumed run repeats no steps (a humanoid checkpoint interval
        // is many minutes of training); kill whatever is still there after
        // the grace period
        for (auto& r : running) r->worker->Terminate();
        auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(kStopGraceSeconds);
        for (bool any = true; any && std::chrono::steady_clock::now() < deadline;) {
          any = false;
          for (auto& r : running)
            if (r->worker->running()) {
              r->worker->Poll(20);
              any = true;
            }
        }
        for (auto& r : running) r->worker->Kill();
        for (auto& r : running) r->worker->Wait();
        live_workers.clear();
        return false;
      }
      while (next < queue.size() && static_cast<int>(running.size()) < jobs) {
        int c = queue[next++];
        auto r = std::make_unique<Running>();
        r->cand = c;
        nlohmann::json job{
            {"robot", robot.name},
            {"reward_library", ReadJsonOr(paths.cand(it, c) + "/reward.json").value("library", "")},
            {"steps", config().steps},
            {"seed", config().seed + 1000ull * it + c},
            {"sac_overrides", config().sac_overrides},
            {"eval_episodes", config().eval_episodes},
            {"policy", config().best_checkpoint ? "best" : "last"},
            {"threads", 1}};
        (void)WriteJsonAtomic(paths.job(it, c), job);
        WorkerSpec spec;
        spec.args = {"worker", "train", "--dir", fs::absolute(paths.cand(it, c)).string()};
        spec.sandbox = true;
        spec.sandbox_options.writable_dir = fs::absolute(paths.cand(it, c)).string();
        // one intra-op thread: CPU time stays below wall time; LibTorch
        // reserves a lot of address space, which RLIMIT_AS counts
        spec.sandbox_options.cpu_seconds = TrainTimeout();
        spec.sandbox_options.memory_mb = TrainingMemoryLimitMb(robot.obs_dim, config().steps);
        // the checkpoint holds the replay buffer, which the default 512 MB
        // file limit cannot: a humanoid checkpoint passes it at ~170k steps
        spec.sandbox_options.file_size_mb = TrainingFileLimitMb(robot.obs_dim, config().steps);
        spec.timeout_s = TrainTimeout();
        spec.env = {{"OMP_NUM_THREADS", "1"}, {"OPENBLAS_NUM_THREADS", "1"}, {"OMP_WAIT_POLICY", "PASSIVE"}};
        Running* raw = r.get();
        auto worker = Worker::Start(spec, [this, it, raw](const nlohmann::json& m) {
          std::string type = m.value("type", "");
          if (type == "progress") {
            raw->last_step = m.value("step", 0LL);
            Emit(EventType::kTrainingProgress, it, raw->cand, "train", "", m);
          } else if (type == "error") {
            raw->error = m.value("message", "");
            raw->nan = raw->nan || m.value("nan", false);
          } else if (type != "text") {
            Emit(EventType::kTrainingRecord, it, raw->cand, "train", "", m);
          }
        });
        if (!worker) {
          WriteStatus(it, c, "failed", "could not start the training worker: " + worker.error());
          continue;
        }
        r->worker = std::move(worker).value();
        live_workers.push_back(r->worker.get());
        WriteStatus(it, c, "training", "");
        running.push_back(std::move(r));
      }
      for (auto& r : running) r->worker->Poll(running.size() > 1 ? 20 : 50);
      for (auto it_r = running.begin(); it_r != running.end();) {
        Running& r = **it_r;
        if (r.worker->running()) {
          ++it_r;
          continue;
        }
        const WorkerExit& exit = r.worker->exit();
        live_workers.erase(std::remove(live_workers.begin(), live_workers.end(), r.worker.get()),
                           live_workers.end());
        if (exit.ok()) {
          WriteStatus(it, r.cand, "trained", "");
        } else if (Stopping()) {
          // interrupted, not failed: resume retrains it from its checkpoint
          WriteStatus(it, r.cand, "interrupted", "stopped by the user");
        } else {
          std::string reason = !r.error.empty() ? r.error : exit.Describe();
          if (!exit.violation.empty()) reason = exit.violation;
          std::string tail;
          for (const auto& l : exit.stderr_tail) tail += l + "\n";
          (void)WriteFileAtomic(paths.cand(it, r.cand) + "/worker_stderr.txt", tail);
          WriteStatus(it, r.cand, "failed", reason);
          spdlog::warn("iteration {} candidate {} failed: {}", it, r.cand, reason);
        }
        it_r = running.erase(it_r);
      }
    }
    Emit(EventType::kStageFinished, it, -1, "train", "", {{"ok", true}});
    return true;
  }

  //---------------------------------------------------------------------------
  // [SECTION] evaluation, rendering, PE
  //---------------------------------------------------------------------------

  std::vector<std::string> EpisodeFiles(int it, int c) {
    std::vector<std::string> files;
    std::error_code ec;
    for (auto& e : fs::directory_iterator(paths.eval_dir(it, c), ec))
      if (e.path().extension() == ".json" && e.path().filename().string().rfind("episode_", 0) == 0)
        files.push_back(e.path().string());
    std::sort(files.begin(), files.end());
    return files;
  }

  // per-term reward statistics over training, from train.jsonl eval records
  nlohmann::json RewardTermStats(int it, int c) {
    nlohmann::json terms = nlohmann::json::object();
    nlohmann::json steps = nlohmann::json::array();
    auto text = ReadFile(paths.train_dir(it, c) + "/train.jsonl");
    if (!text) return {{"checkpoints", steps}, {"terms", terms}};
    for (const std::string& line : SplitLines(*text)) {
      auto j = nlohmann::json::parse(line, nullptr, false);
      if (!j.is_object() || j.value("type", "") != "eval") continue;
      steps.push_back(j.value("step", 0));
      if (j.contains("terms") && j["terms"].is_object())
        for (auto& [name, v] : j["terms"].items()) {
          double value = v.is_number() ? v.get<double>() : (v.is_object() ? v.value("mean", 0.0) : 0.0);
          terms[name].push_back(value);
        }
      if (j.contains("mean_return")) terms["(return)"].push_back(j["mean_return"]);
    }
    return {{"checkpoints", steps}, {"terms", terms}};
  }

  std::string FormatReflection(const nlohmann::json& stats, const nlohmann::json& metrics) {
    std::string out = "Per-term reward, mean per episode at each evaluation checkpoint (env steps ";
    out += stats["checkpoints"].dump() + "):\n";
    for (auto& [name, values] : stats["terms"].items()) out += "- " + name + ": " + values.dump() + "\n";
    out += "Evaluation metrics of the trained policy (mean over episodes):\n";
    if (metrics.is_object())
      for (auto& [name, agg] : metrics.items())
        out += fmt::format("- {}: {:.4g}\n", name, agg.value("mean", 0.0));
    return out;
  }

  void EvaluateCandidates(int it, const std::vector<int>& cands, const std::string& eval_library) {
    Emit(EventType::kStageStarted, it, -1, "evaluate");
    for (int c : cands) {
      if (Stopping()) return;
      if (StatusOf(it, c) != "trained") continue;
      auto files = EpisodeFiles(it, c);
      if (files.empty()) {
        WriteStatus(it, c, "failed", "training finished without evaluation episodes");
        continue;
      }
      auto result = EvaluateEpisodes(eval_library, robot.name, files, paths.cand(it, c));
      if (!result) {
        WriteStatus(it, c, "failed", "evaluation function failed: " + result.error());
        continue;
      }
      nlohmann::json metrics = *result;
      metrics["reward_terms"] = RewardTermStats(it, c);
      (void)WriteJsonAtomic(paths.metrics(it, c), metrics);
      double score = metrics["metrics"].contains("task_score")
                         ? metrics["metrics"]["task_score"].value("mean", 0.0)
                         : 0.0;
      Emit(EventType::kMetrics, it, c, "evaluate", "", metrics["metrics"]);
      WriteStatus(it, c, "evaluated", "", score);
    }
    Emit(EventType::kStageFinished, it, -1, "evaluate", "", {{"ok", true}});
  }

  void RenderCandidates(int it, const std::vector<int>& cands) {
    if (!config().render) return;
    for (int c : cands) {
      if (Stopping()) return;
      if (StatusOf(it, c) != "evaluated" || FileExists(paths.video(it, c))) continue;
      auto files = EpisodeFiles(it, c);
      if (files.empty()) continue;
      Emit(EventType::kStageStarted, it, c, "render");
      Status s = RenderCandidate(files.front(), robot.name, paths.video(it, c), paths.keyframes(it, c),
                                 config().render_quality);
      if (!s) {
        // a failed video never fails the run
        spdlog::warn("rendering iteration {} candidate {}: {}", it, c, s.error());
        Emit(EventType::kError, it, c, "render", s.error());
      }
      Emit(EventType::kStageFinished, it, c, "render", "", {{"ok", s.ok()}});
    }
  }

  IterationSummary Summarize(int it) { return ReadIteration(paths, it, config().candidates); }

  Status JudgePerformance(int it, const std::string& description, const std::string& eval_code,
                          double iteration_start) {
    IterationSummary s = Summarize(it);
    nlohmann::json verdict;
    if (s.best_candidate < 0) {
      // nothing trained: the next iteration gets the failure reasons
      std::vector<std::string> reasons;
      for (auto& c : s.candidates)
        reasons.push_back(fmt::format("candidate {} {}: {}", c.candidate, c.status, c.reason));
      verdict = {{"satisfied", false},
                 {"analysis", "no candidate finished training and evaluation"},
                 {"suggestions", reasons},
                 {"best_candidate", -1},
                 {"task_score", -1}};
    } else {
      Emit(EventType::kStageStarted, it, s.best_candidate, "pe");
      int c = s.best_candidate;
      auto metrics = ReadJsonOr(paths.metrics(it, c));
      PeInputs in;
      in.robot = robot.name;
      in.task = task;
      in.environment_description = description;
      in.example_code = ReadOr(AssetPath("examples/" + robot.name + "_reward.cpp"));
      in.reward_code = ReadOr(paths.reward(it, c));
      in.evaluation_code = eval_code;
      in.performance = {{"episodes", metrics.value("episodes", nlohmann::json::array()).size()},
                        {"metrics", metrics.value("metrics", nlohmann::json::object())},
                        {"reward_terms", metrics.value("reward_terms", nlohmann::json::object())},
                        {"training", {{"steps", config().steps}}},
                        {"candidate", c},
                        {"iteration", it}};
      if (config().keyframes_to_pe && FileExists(paths.keyframes(it, c))) {
        if (auto png = ReadFile(paths.keyframes(it, c))) in.keyframes_png.push_back(*png);
      }
      SafePoint();
      if (Stopping()) return Status(MakeError("stopped"));
      auto parsed = Exchanged(RunPe(Call("pe", it, c, 0), in), "pe", it, c, 0);
      if (!parsed) return Status(MakeError("PE: " + parsed.error()));
      verdict = {{"satisfied", parsed->satisfied},
                 {"analysis", parsed->analysis},
                 {"suggestions", parsed->suggestions},
                 {"best_candidate", c},
                 {"task_score", s.best_score}};
      reward_reflection = FormatReflection(metrics.value("reward_terms", nlohmann::json::object()),
                                           metrics.value("metrics", nlohmann::json::object()));
      previous_reward = ReadOr(paths.reward(it, c));
    }
    SafePoint();
    if (verdict_override) {
      verdict["overridden"] = true;
      verdict["pe_satisfied"] = verdict["satisfied"];
      verdict["satisfied"] = *verdict_override;
      verdict_override.reset();
    }
    verdict["reward_reflection"] = reward_reflection;
    verdict["wall_s"] = MonotonicSeconds() - iteration_start;
    if (auto st = WriteJsonAtomic(paths.verdict(it), verdict); !st) return st;
    Emit(EventType::kVerdict, it, verdict.value("best_candidate", -1), "pe", verdict.value("analysis", ""), verdict);
    return Status::Ok();
  }

  void UpdateBest() {
    int b = PickBestIteration(done);
    if (b < 0) return;
    const auto& it = done[b];
    std::string dir = paths.cand(it.iteration, it.best_candidate);
    nlohmann::json best{
        {"iteration", it.iteration},
        {"candidate", it.best_candidate},
        {"task_score", it.best_score},
        {"satisfied", it.satisfied},
        {"dir", fs::relative(dir, paths.root()).string()},
        {"policy", fs::relative(dir + "/" + EvaluatedPolicy(dir), paths.root()).string()}};
    (void)WriteJsonAtomic(paths.best(), best);
  }

  //---------------------------------------------------------------------------
  // [SECTION] the iteration driver
  //---------------------------------------------------------------------------

  // Runs iteration `it`; false when stopped or failed (summary.message says).
  bool RunIteration(int it, RunSummary* summary) {
    double start = MonotonicSeconds();
    (void)MakeDirs(paths.iter(it));
    auto description = EnvironmentDescription(it);
    if (!description) {
      summary->message = description.error();
      return false;
    }
    // RFG: K candidates
    Emit(EventType::kStageStarted, it, -1, "rfg");
    std::vector<int> cands;
    for (int c = 0; c < config().candidates; ++c) {
      SafePoint();
      if (Stopping()) return false;
      std::string reward_path = paths.reward(it, c);
      if (FileExists(reward_path) && FileExists(paths.cand(it, c) + "/reward.json")) {
        cands.push_back(c);
        continue;
      }
      if (StatusOf(it, c) == "failed") continue;  // RFG gave up on it earlier
      Result<Generated> gen = MakeError("");
      if (c == 0 && !user_reward.empty()) {
        // the person's edited reward trains as candidate 0, checked like any other
        std::string dir = paths.rfg_attempt(it, c, 0) + "_user";
        (void)MakeDirs(dir);
        (void)WriteFileAtomic(dir + "/reward.cpp", user_reward);
        CodeCheckOutcome check = CheckGeneratedCode(user_reward, "reward", robot.name, dir);
        (void)WriteJsonAtomic(dir + "/check.json", check.ToJson());
        Emit(EventType::kCodeChecked, it, c, "rfg", check.message,
             {{"kind", "reward"}, {"attempt", 0}, {"ok", check.ok}, {"stage", check.stage}, {"user", true}});
        if (check.ok) gen = Generated{user_reward, check.library};
        else gen = MakeError("the edited reward did not pass its check: " + check.message);
        user_reward.clear();
      } else {
        gen = GenerateWithRepair(it, c, "reward", *description,
                                 [&](int a) { return paths.rfg_attempt(it, c, a); });
      }
      if (Stopping()) return false;
      if (!gen) {
        (void)MakeDirs(paths.cand(it, c));
        WriteStatus(it, c, "failed", gen.error());
        continue;
      }
      (void)WriteJsonAtomic(paths.cand(it, c) + "/reward.json", {{"library", gen->library}});
      (void)WriteFileAtomic(reward_path, gen->code);
      cands.push_back(c);
    }
    Emit(EventType::kStageFinished, it, -1, "rfg", "", {{"ok", !cands.empty()}, {"candidates", cands}});

    if (!TrainCandidates(it, cands)) return false;

    // EFG once per iteration (all candidates are judged by the same function)
    std::string eval_code, eval_library;
    bool any_trained = false;
    for (int c : cands) any_trained = any_trained || StatusOf(it, c) == "trained";
    if (any_trained) {
      auto lib_json = ReadJsonOr(paths.iter(it) + "/eval.json");
      if (FileExists(paths.eval_code(it)) && lib_json.is_object() &&
          FileExists(lib_json.value("library", ""))) {
        eval_code = ReadOr(paths.eval_code(it));
        eval_library = lib_json.value("library", "");
      } else {
        Emit(EventType::kStageStarted, it, -1, "efg");
        auto gen = GenerateWithRepair(it, -1, "eval", *description,
                                      [&](int a) { return paths.efg_attempt(it, a); });
        if (Stopping()) return false;
        if (!gen) {
          for (int c : cands)
            if (StatusOf(it, c) == "trained") WriteStatus(it, c, "failed", "no evaluation function: " + gen.error());
        } else {
          eval_code = gen->code;
          eval_library = gen->library;
          (void)WriteFileAtomic(paths.eval_code(it), eval_code);
          (void)WriteJsonAtomic(paths.iter(it) + "/eval.json", {{"library", eval_library}});
        }
        Emit(EventType::kStageFinished, it, -1, "efg", "", {{"ok", gen.ok()}});
      }
      if (!eval_library.empty()) EvaluateCandidates(it, cands, eval_library);
      RenderCandidates(it, cands);
    }
    if (Stopping()) return false;
    if (auto s = JudgePerformance(it, *description, eval_code, start); !s) {
      summary->message = s.error();
      return false;
    }
    return true;
  }
};

//-----------------------------------------------------------------------------
// AroLoop
//-----------------------------------------------------------------------------

AroLoop::~AroLoop() = default;

Result<std::unique_ptr<AroLoop>> AroLoop::Create(const std::string& run_dir, const RunConfig& config,
                                                 const LlmSettings& llm) {
  if (config.task.find_first_not_of(" \t\n") == std::string::npos)
    return MakeError("the task is empty: say in a sentence what the robot should do");
  auto robot = FindRobot(config.robot);
  if (!robot) return MakeError(robot.error());
  if (FileExists(run_dir + "/run.json"))
    return MakeError("a run already exists in " + run_dir + ": use `aro resume " + run_dir + "`");
  if (auto s = MakeDirs(run_dir); !s) return MakeError(s.error());
  nlohmann::json run{{"format", 1},
                     {"created", NowIso()},
                     {"status", "running"},
                     {"config", config.ToJson()},
                     {"llm", LlmToJson(llm)},
                     {"task", config.task},
                     {"robot", config.robot}};
  if (auto s = WriteJsonAtomic(run_dir + "/run.json", run); !s) return MakeError(s.error());
  return Open(run_dir, &llm);
}

Result<std::unique_ptr<AroLoop>> AroLoop::Open(const std::string& run_dir,
                                               const LlmSettings* llm_override) {
  auto run = ReadJson(run_dir + "/run.json");
  if (!run) return MakeError("not a run directory (no readable run.json): " + run_dir);
  std::unique_ptr<AroLoop> loop(new AroLoop());
  loop->run_dir_ = run_dir;
  loop->config_ = RunConfig::FromJson((*run)["config"]);
  loop->llm_ = llm_override ? *llm_override : LlmFromJson(run->value("llm", nlohmann::json::object()));
  // absolute: workers run with the candidate folder as their working directory
  auto impl = std::make_unique<Impl>(loop.get(), fs::absolute(run_dir).lexically_normal().string());
  auto robot = FindRobot(loop->config_.robot);
  if (!robot) return MakeError(robot.error());
  impl->robot = *robot;
  auto model = LoadModel(robot->mjcf_path);
  if (!model) return MakeError(model.error());
  impl->programmatic_description = DescribeEnvironment(*robot, *model);
  mj_deleteModel(*model);
  impl->environment_code = ReadOr(robot->mjcf_path);
  impl->task = run->value("task", loop->config_.task);
  auto provider = MakeProvider(loop->llm_);
  if (!provider) return MakeError(provider.error());
  impl->provider = std::move(provider).value();
  impl->transcript = std::make_unique<TranscriptWriter>(impl->paths.transcript());
  impl->usage.SetPrices(loop->llm_.price_input_per_mtok, loop->llm_.price_output_per_mtok);
  impl->recording = std::make_unique<RecordingProvider>(impl->provider.get(), impl->transcript.get(), &impl->usage);
  impl->prompts = std::make_unique<PromptLibrary>(loop->llm_.prompt_dir);
  loop->impl_ = std::move(impl);
  return loop;
}

Status AroLoop::ExtendIterations(int iterations) {
  if (iterations <= config_.iterations) return Status::Ok();
  RunConfig raised = config_;
  raised.iterations = iterations;
  return RecordConfig(raised);
}

Status AroLoop::ExtendSteps(int64_t steps) {
  if (steps <= config_.steps) return Status::Ok();
  RunConfig raised = config_;
  raised.steps = steps;
  return RecordConfig(raised);
}

Status AroLoop::RecordConfig(const RunConfig& config) {
  auto run = ReadJson(impl_->paths.run_json());
  if (!run) return MakeError(run.error());
  (*run)["config"] = config.ToJson();
  if (Status s = WriteJsonAtomic(impl_->paths.run_json(), *run); !s) return s;
  config_ = config;
  return Status::Ok();
}

RunSummary AroLoop::Run() {
  Impl& m = *impl_;
  RunSummary summary;
  double start = MonotonicSeconds();
  // the event stream is kept on disk so a GUI can attach to a batch run
  int sub = events_.Subscribe([this](const Event& e) {
    if (e.type == EventType::kLlmDelta || e.type == EventType::kTrainingProgress) return;
    (void)AppendLine(impl_->paths.events(), e.ToJson().dump());
  });
  m.Emit(EventType::kRunStarted, -1, -1, "", m.task, config_.ToJson());
  // a killed run can leave half-written checkpoints of hundreds of MB
  if (int stale = RemoveStaleTemporaries(run_dir_); stale > 0)
    spdlog::info("removed {} temporary file(s) of interrupted writes", stale);
  // run.json's wall_s covers every session of the run; it is brought up to
  // date after each iteration, so a report on a run that is still going (or
  // was killed) counts its finished iterations
  const nlohmann::json run_at_start = ReadJsonOr(m.paths.run_json());
  const double earlier_wall_s =
      run_at_start.is_object() ? run_at_start.value("wall_s", 0.0) : 0.0;
  auto record_progress = [&] {
    auto run = ReadJsonOr(m.paths.run_json());
    if (!run.is_object()) return;
    run["status"] = RunStatusName(RunStatus::kRunning);
    run["updated"] = NowIso();
    run["wall_s"] = earlier_wall_s + (MonotonicSeconds() - start);
    (void)WriteJsonAtomic(m.paths.run_json(), run);
  };
  record_progress();
  auto finish = [&](RunStatus status) {
    summary.status = status;
    summary.wall_s = MonotonicSeconds() - start;
    UsageTotals usage = m.usage.Total();
    summary.prompt_tokens = static_cast<int>(usage.prompt_tokens);
    summary.completion_tokens = static_cast<int>(usage.completion_tokens);
    summary.cost_usd = usage.cost_usd;
    summary.config = config_;
    summary.iterations = m.done;
    SetBest(m.paths, &summary);
    auto run = ReadJsonOr(m.paths.run_json());
    run["status"] = RunStatusName(status);
    run["task"] = m.task;
    run["updated"] = NowIso();
    run["wall_s"] = earlier_wall_s + summary.wall_s;
    run["tokens"] = {{"prompt", run.value("tokens", nlohmann::json::object()).value("prompt", 0) + summary.prompt_tokens},
                     {"completion", run.value("tokens", nlohmann::json::object()).value("completion", 0) + summary.completion_tokens}};
    if (!summary.message.empty()) run["message"] = summary.message;
    (void)WriteJsonAtomic(m.paths.run_json(), run);
    m.Emit(EventType::kRunFinished, -1, -1, "", summary.message,
           {{"status", RunStatusName(status)}, {"best_score", summary.best_score}});
    events_.Unsubscribe(sub);
    return summary;
  };

  for (int it = 0; it < config_.iterations; ++it) {
    if (FileExists(m.paths.verdict(it))) {
      // finished earlier (resume): take its outcome and suggestions
      IterationSummary s = m.Summarize(it);
      m.done.push_back(s);
      m.suggestions = s.suggestions;
      const nlohmann::json verdict = ReadJsonOr(m.paths.verdict(it));
      m.reward_reflection = verdict.value("reward_reflection", "");
      if (int c = verdict.value("best_candidate", -1); c >= 0)
        m.previous_reward = ReadOr(m.paths.reward(it, c));
      if (s.satisfied) return finish(RunStatus::kSatisfied);
      continue;
    }
    m.SafePoint();
    if (m.Stopping()) return finish(RunStatus::kCancelled);
    bool ok = m.RunIteration(it, &summary);
    if (!ok) {
      if (m.Stopping()) return finish(RunStatus::kCancelled);
      m.Emit(EventType::kError, it, -1, "", summary.message);
      return finish(RunStatus::kFailed);
    }
    IterationSummary s = m.Summarize(it);
    m.done.push_back(s);
    m.UpdateBest();
    if (s.satisfied) return finish(RunStatus::kSatisfied);
    record_progress();
    if (!s.suggestions.empty() || m.suggestions.empty()) m.suggestions = s.suggestions;
  }
  return finish(RunStatus::kNotSatisfied);
}

Result<RunSummary> ReadRunSummary(const std::string& run_dir) {
  auto run = ReadJson(run_dir + "/run.json");
  if (!run) return MakeError("not a run directory (no readable run.json): " + run_dir);
  RunConfig config = RunConfig::FromJson((*run)["config"]);
  RunPaths paths(run_dir);
  RunSummary summary;
  summary.config = config;
  std::string status = run->value("status", "running");
  for (RunStatus s : {RunStatus::kRunning, RunStatus::kSatisfied, RunStatus::kNotSatisfied,
                      RunStatus::kFailed, RunStatus::kCancelled})
    if (status == RunStatusName(s)) summary.status = s;
  summary.wall_s = run->value("wall_s", 0.0);
  summary.message = run->value("message", "");
  auto tokens = run->value("tokens", nlohmann::json::object());
  summary.prompt_tokens = tokens.value("prompt", 0);
  summary.completion_tokens = tokens.value("completion", 0);
  for (int it = 0; it < config.iterations && FileExists(paths.iter(it)); ++it)
    summary.iterations.push_back(ReadIteration(paths, it, config.candidates));
  SetBest(paths, &summary);
  return summary;
}

}  // namespace aro
