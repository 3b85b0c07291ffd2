#include "core/run/records.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "core/protocol/json_fields.h"

namespace aro {
namespace {

constexpr EnumName<RunStatus> kRunStatusNames[] = {
    {RunStatus::kRunning, "running"},   {RunStatus::kSatisfied, "satisfied"},
    {RunStatus::kNotSatisfied, "not_satisfied"}, {RunStatus::kFailed, "failed"},
    {RunStatus::kCancelled, "cancelled"}, {RunStatus::kStopped, "stopped"}};

constexpr EnumName<CandidateStatus> kCandidateStatusNames[] = {
    {CandidateStatus::kPending, "pending"},     {CandidateStatus::kTraining, "training"},
    {CandidateStatus::kInterrupted, "interrupted"}, {CandidateStatus::kTrained, "trained"},
    {CandidateStatus::kEvaluated, "evaluated"}, {CandidateStatus::kFailed, "failed"}};

constexpr EnumName<WarmStartMode> kWarmStartModeNames[] = {{WarmStartMode::kBest, "best"},
                                                          {WarmStartMode::kNone, "none"}};
constexpr EnumName<JudgedPolicy> kJudgedPolicyNames[] = {{JudgedPolicy::kBest, "best"},
                                                        {JudgedPolicy::kLast, "last"}};
constexpr EnumName<AgentKind> kAgentKindNames[] = {
    {AgentKind::kUnknown, ""}, {AgentKind::kBest, "best"}, {AgentKind::kLast, "last"}};

// an enum stored under `key` of `j` by its name; *out stays when the key is
// missing or names no value (a newer aro's)
template <typename Enum, size_t N>
void GetEnum(const nlohmann::json& j, const char* key, const EnumName<Enum> (&names)[N], Enum* out) {
  std::string name;
  Get(j, key, &name);
  if (auto value = ParseName(names, name)) *out = *value;
}

constexpr EnumName<CommandType> kCommandTypeNames[] = {
    {CommandType::kPause, "pause"},
    {CommandType::kResume, "resume"},
    {CommandType::kCancel, "cancel"},
    {CommandType::kReplaceReward, "reward"},
    {CommandType::kEditTask, "task"},
    {CommandType::kEditSuggestions, "suggestions"},
    {CommandType::kOverrideVerdict, "verdict"}};

}  // namespace

const char* RunStatusName(RunStatus status) { return NameOf(kRunStatusNames, status); }
std::optional<RunStatus> ParseRunStatus(std::string_view name) {
  return ParseName(kRunStatusNames, name);
}

const char* CandidateStatusName(CandidateStatus status) {
  return NameOf(kCandidateStatusNames, status);
}
std::optional<CandidateStatus> ParseCandidateStatus(std::string_view name) {
  return ParseName(kCandidateStatusNames, name);
}
bool IsFinal(CandidateStatus s) {
  return s == CandidateStatus::kTrained || s == CandidateStatus::kEvaluated ||
         s == CandidateStatus::kFailed;
}

LlmModule CodeModule(CodeKind kind) {
  return kind == CodeKind::kReward ? LlmModule::kRfg : LlmModule::kEfg;
}
const char* CodeFileName(CodeKind kind) {
  return kind == CodeKind::kReward ? "reward.cpp" : "eval.cpp";
}

//-----------------------------------------------------------------------------
// run.json
//-----------------------------------------------------------------------------

const char* WorkerBackendName(WorkerBackend backend) {
  return backend == WorkerBackend::kSlurm ? "slurm" : "local";
}

const char* WarmStartModeName(WarmStartMode mode) { return NameOf(kWarmStartModeNames, mode); }
std::optional<WarmStartMode> ParseWarmStartMode(std::string_view name) {
  return ParseName(kWarmStartModeNames, name);
}
const char* JudgedPolicyName(JudgedPolicy policy) { return NameOf(kJudgedPolicyNames, policy); }
std::optional<JudgedPolicy> ParseJudgedPolicy(std::string_view name) {
  return ParseName(kJudgedPolicyNames, name);
}
const char* AgentKindName(AgentKind kind) { return NameOf(kAgentKindNames, kind); }
std::optional<AgentKind> ParseAgentKind(std::string_view name) { return ParseName(kAgentKindNames, name); }

std::optional<WorkerBackend> ParseWorkerBackend(std::string_view name) {
  if (name == "local") return WorkerBackend::kLocal;
  if (name == "slurm") return WorkerBackend::kSlurm;
  return std::nullopt;
}

nlohmann::json SlurmSettings::ToJson() const {
  return {{"partition", partition}, {"account", account}, {"qos", qos},
          {"sbatch_args", sbatch_args}, {"retries", retries}, {"worker", worker}};
}

SlurmSettings SlurmSettings::FromJson(const nlohmann::json& j) {
  SlurmSettings s;
  Get(j, "partition", &s.partition);
  Get(j, "account", &s.account);
  Get(j, "qos", &s.qos);
  Get(j, "sbatch_args", &s.sbatch_args);
  Get(j, "retries", &s.retries);
  Get(j, "worker", &s.worker);
  return s;
}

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
          {"best_checkpoint", best_checkpoint},
          {"stop_after_successes", stop_after_successes},
          {"warm_start", WarmStartModeName(warm_start)},
          {"refine_steps", refine_steps},
          {"fresh_candidates", fresh_candidates},
          {"cut_patience", cut_patience},
          {"cut_margin", cut_margin},
          {"backend", WorkerBackendName(backend)},
          {"slurm", slurm.ToJson()}};
}

RunConfig RunConfig::FromJson(const nlohmann::json& j) {
  RunConfig c;
  Get(j, "robot", &c.robot);
  Get(j, "task", &c.task);
  Get(j, "iterations", &c.iterations);
  Get(j, "steps", &c.steps);
  Get(j, "candidates", &c.candidates);
  Get(j, "jobs", &c.jobs);
  Get(j, "eval_episodes", &c.eval_episodes);
  Get(j, "repair_attempts", &c.repair_attempts);
  Get(j, "seed", &c.seed);
  Get(j, "sac_overrides", &c.sac_overrides);
  Get(j, "train_timeout_s", &c.train_timeout_s);
  Get(j, "render", &c.render);
  Get(j, "render_quality", &c.render_quality);
  Get(j, "keyframes_to_pe", &c.keyframes_to_pe);
  // runs made before the option existed evaluated the last policy
  c.best_checkpoint = false;
  Get(j, "best_checkpoint", &c.best_checkpoint);
  Get(j, "stop_after_successes", &c.stop_after_successes);
  // runs made before warm starts existed trained every candidate from scratch
  c.warm_start = WarmStartMode::kNone;
  GetEnum(j, "warm_start", kWarmStartModeNames, &c.warm_start);
  Get(j, "refine_steps", &c.refine_steps);
  Get(j, "fresh_candidates", &c.fresh_candidates);
  // runs made before the cut rule existed trained every candidate to the end
  c.cut_patience = 0;
  Get(j, "cut_patience", &c.cut_patience);
  Get(j, "cut_margin", &c.cut_margin);
  std::string backend;
  Get(j, "backend", &backend);
  c.backend = ParseWorkerBackend(backend).value_or(WorkerBackend::kLocal);
  if (j.is_object() && j.contains("slurm")) c.slurm = SlurmSettings::FromJson(j["slurm"]);
  return c;
}

nlohmann::json RunRecord::ToJson() const {
  nlohmann::json j{{"format", format},
                   {"created", created},
                   {"status", RunStatusName(status)},
                   {"config", config.ToJson()},
                   {"llm", LlmSettingsToJson(llm)},
                   {"task", task},
                   {"robot", robot},
                   {"wall_s", wall_s},
                   {"tokens", {{"prompt", prompt_tokens}, {"completion", completion_tokens}}}};
  if (!updated.empty()) j["updated"] = updated;
  if (!message.empty()) j["message"] = message;
  return j;
}

RunRecord RunRecord::FromJson(const nlohmann::json& j) {
  RunRecord r;
  Get(j, "format", &r.format);
  Get(j, "created", &r.created);
  Get(j, "updated", &r.updated);
  std::string status;
  Get(j, "status", &status);
  r.status = ParseRunStatus(status).value_or(RunStatus::kRunning);
  if (j.is_object() && j.contains("config")) r.config = RunConfig::FromJson(j["config"]);
  if (j.is_object() && j.contains("llm")) r.llm = LlmSettingsFromJson(j["llm"]);
  r.task = r.config.task;
  Get(j, "task", &r.task);
  r.robot = r.config.robot;
  Get(j, "robot", &r.robot);
  Get(j, "wall_s", &r.wall_s);
  if (j.is_object() && j.contains("tokens")) {
    Get(j["tokens"], "prompt", &r.prompt_tokens);
    Get(j["tokens"], "completion", &r.completion_tokens);
  }
  Get(j, "message", &r.message);
  return r;
}

//-----------------------------------------------------------------------------
// candidate files
//-----------------------------------------------------------------------------

nlohmann::json CandidateState::ToJson() const {
  nlohmann::json j{{"status", CandidateStatusName(status)}, {"reason", reason}, {"time", time}};
  if (task_score >= 0) j["task_score"] = task_score;
  if (stopped_early) j["stopped_early"] = stopped_early->ToJson();
  return j;
}

CandidateState CandidateState::FromJson(const nlohmann::json& j) {
  CandidateState s;
  std::string status;
  Get(j, "status", &status);
  s.status = ParseCandidateStatus(status).value_or(CandidateStatus::kPending);
  Get(j, "reason", &s.reason);
  Get(j, "task_score", &s.task_score);
  Get(j, "time", &s.time);
  if (j.contains("stopped_early") && j["stopped_early"].is_object()) {
    s.stopped_early = EarlyStop::FromJson(j["stopped_early"]);
  }
  return s;
}

nlohmann::json CheckRecord::ToJson() const {
  return {{"ok", ok},           {"stage", CheckStageName(stage)}, {"message", message},
          {"library", library}, {"diagnostics", DiagnosticsToJson(diagnostics)}};
}

CheckRecord CheckRecord::FromJson(const nlohmann::json& j) {
  CheckRecord c;
  Get(j, "ok", &c.ok);
  std::string stage;
  Get(j, "stage", &stage);
  // a stage this aro does not know failed somewhere past the compiler
  c.stage = ParseCheckStage(stage).value_or(c.ok ? CheckStage::kOk : CheckStage::kRun);
  Get(j, "message", &c.message);
  Get(j, "library", &c.library);
  if (j.is_object() && j.contains("diagnostics")) c.diagnostics = DiagnosticsFromJson(j["diagnostics"]);
  return c;
}

std::string WarmStartRecord::Describe() const {
  const WarmStartOutcome& o = outcome;
  if (!o.error.empty()) return "no warm start, trains from scratch: " + o.error;
  const std::string from = source + (agent_kind == AgentKind::kLast ? " (its last agent)" : "");
  if (o.transitions < 0) return "warm-starting from " + from;
  std::string line = fmt::format("warm-started from {}: {} transitions relabeled in {:.1f} s", from,
                                 o.transitions, o.relabel_s);
  if (o.critic_updates >= 0) line += fmt::format(", {} critic-only updates", o.critic_updates);
  if (o.learning_rate > 0) line += fmt::format(", Adam step {:g}", o.learning_rate);
  return line;
}

nlohmann::json WarmStartRecord::ToJson() const {
  nlohmann::json j = {{"source", source},
                      {"checkpoint", checkpoint},
                      {"agent", agent},
                      {"agent_kind", AgentKindName(agent_kind)},
                      {"fallback_steps", fallback_steps}};
  outcome.AddTo(&j);
  return j;
}

WarmStartRecord WarmStartRecord::FromJson(const nlohmann::json& j) {
  WarmStartRecord r;
  Get(j, "source", &r.source);
  Get(j, "checkpoint", &r.checkpoint);
  Get(j, "agent", &r.agent);
  GetEnum(j, "agent_kind", kAgentKindNames, &r.agent_kind);
  Get(j, "fallback_steps", &r.fallback_steps);
  r.outcome = WarmStartOutcome::FromJson(j);
  return r;
}

nlohmann::json TrainControlRecord::ToJson() const { return {{"cut", cut}, {"threads", threads}}; }

TrainControlRecord TrainControlRecord::FromJson(const nlohmann::json& j) {
  TrainControlRecord r;
  Get(j, "cut", &r.cut);
  Get(j, "threads", &r.threads);
  return r;
}

nlohmann::json JobRecord::ToJson() const {
  nlohmann::json j = {{"robot", robot},   {"robot_hash", robot_hash}, {"reward_library", reward_library}, {"steps", steps},
          {"seed", seed},     {"sac_overrides", sac_overrides},   {"eval_episodes", eval_episodes},
          {"policy", JudgedPolicyName(policy)}, {"threads", threads}, {"backend", WorkerBackendName(backend)}, {"slurm_jobs", slurm_jobs},
          {"eval_library", eval_library}, {"stop_after_successes", stop_after_successes}};
  if (warm_start) j["warm_start"] = warm_start->ToJson();
  return j;
}

JobRecord JobRecord::FromJson(const nlohmann::json& j) {
  JobRecord r;
  Get(j, "robot", &r.robot);
  Get(j, "robot_hash", &r.robot_hash);
  Get(j, "reward_library", &r.reward_library);
  Get(j, "steps", &r.steps);
  Get(j, "seed", &r.seed);
  Get(j, "sac_overrides", &r.sac_overrides);
  Get(j, "eval_episodes", &r.eval_episodes);
  GetEnum(j, "policy", kJudgedPolicyNames, &r.policy);
  Get(j, "threads", &r.threads);
  std::string backend;
  Get(j, "backend", &backend);
  if (auto b = ParseWorkerBackend(backend)) r.backend = *b;
  Get(j, "slurm_jobs", &r.slurm_jobs);
  Get(j, "eval_library", &r.eval_library);
  Get(j, "stop_after_successes", &r.stop_after_successes);
  if (j.is_object() && j.contains("warm_start") && j["warm_start"].is_object())
    r.warm_start = WarmStartRecord::FromJson(j["warm_start"]);
  return r;
}

nlohmann::json EvaluatedPolicyRecord::ToJson() const {
  return {{"policy", policy},
          {"best_eval_step", best_eval_step},
          {"best_eval_return", best_eval_return && std::isfinite(*best_eval_return)
                                   ? nlohmann::json(*best_eval_return)
                                   : nlohmann::json(nullptr)},
          {"steps", steps}};
}

EvaluatedPolicyRecord EvaluatedPolicyRecord::FromJson(const nlohmann::json& j) {
  EvaluatedPolicyRecord r;
  Get(j, "policy", &r.policy);
  Get(j, "best_eval_step", &r.best_eval_step);
  double ret = 0;
  if (j.is_object() && j.contains("best_eval_return") && j["best_eval_return"].is_number()) {
    Get(j, "best_eval_return", &ret);
    r.best_eval_return = ret;
  }
  Get(j, "steps", &r.steps);
  return r;
}

//-----------------------------------------------------------------------------
// metrics.json
//-----------------------------------------------------------------------------

nlohmann::json RewardTermHistory::ToJson() const {
  nlohmann::json t = nlohmann::json::object();
  for (const auto& [name, values] : terms) t[name] = values;
  return {{"checkpoints", checkpoints}, {"terms", t}};
}

RewardTermHistory RewardTermHistory::FromJson(const nlohmann::json& j) {
  RewardTermHistory h;
  Get(j, "checkpoints", &h.checkpoints);
  if (j.is_object() && j.contains("terms") && j["terms"].is_object())
    for (auto& [name, values] : j["terms"].items())
      if (values.is_array())
        for (const auto& v : values) h.terms[name].push_back(v.is_number() ? v.get<double>() : 0.0);
  return h;
}

std::map<std::string, MetricStats> AggregateMetrics(
    const std::vector<std::map<std::string, double>>& episodes) {
  std::map<std::string, std::vector<double>> values;
  for (const auto& ep : episodes)
    for (const auto& [name, v] : ep) values[name].push_back(v);
  std::map<std::string, MetricStats> out;
  for (const auto& [name, xs] : values) {
    MetricStats s;
    s.n = static_cast<int>(xs.size());
    s.min = *std::min_element(xs.begin(), xs.end());
    s.max = *std::max_element(xs.begin(), xs.end());
    for (double x : xs) s.mean += x;
    s.mean /= xs.size();
    double var = 0;
    for (double x : xs) var += (x - s.mean) * (x - s.mean);
    s.std = std::sqrt(var / xs.size());
    out[name] = s;
  }
  return out;
}

double MetricsRecord::task_score() const {
  auto it = metrics.find("task_score");
  return it == metrics.end() ? 0.0 : it->second.mean;
}

nlohmann::json MetricsRecord::MetricsJson() const {
  nlohmann::json m = nlohmann::json::object();
  for (const auto& [name, s] : metrics)
    m[name] = {{"mean", s.mean}, {"std", s.std}, {"min", s.min}, {"max", s.max}, {"n", s.n}};
  return m;
}

nlohmann::json MetricsRecord::ToJson() const {
  nlohmann::json eps = nlohmann::json::array();
  for (const auto& ep : episodes) eps.push_back(ep);
  nlohmann::json j{
      {"episodes", eps}, {"metrics", MetricsJson()}, {"reward_terms", reward_terms.ToJson()}};
  if (physics_facts) j["physics_facts"] = physics_facts->ToJson();
  return j;
}

MetricsRecord MetricsRecord::FromJson(const nlohmann::json& j) {
  MetricsRecord r;
  if (!j.is_object()) return r;
  if (j.contains("physics_facts") && j["physics_facts"].is_object())
    r.physics_facts = PhysicsFacts::FromJson(j["physics_facts"]);
  if (j.contains("episodes") && j["episodes"].is_array())
    for (const auto& ep : j["episodes"]) {
      std::map<std::string, double> row;
      if (ep.is_object())
        for (auto& [name, v] : ep.items())
          if (v.is_number()) row[name] = v.get<double>();
      r.episodes.push_back(std::move(row));
    }
  if (j.contains("metrics") && j["metrics"].is_object())
    for (auto& [name, a] : j["metrics"].items()) {
      MetricStats s;
      Get(a, "mean", &s.mean);
      Get(a, "std", &s.std);
      Get(a, "min", &s.min);
      Get(a, "max", &s.max);
      Get(a, "n", &s.n);
      r.metrics[name] = s;
    }
  if (j.contains("reward_terms")) r.reward_terms = RewardTermHistory::FromJson(j["reward_terms"]);
  return r;
}

//-----------------------------------------------------------------------------
// verdict.json, best.json
//-----------------------------------------------------------------------------

nlohmann::json VerdictRecord::ToJson() const {
  nlohmann::json j{{"satisfied", satisfied},
                   {"analysis", analysis},
                   {"suggestions", suggestions},
                   {"best_candidate", best_candidate},
                   {"task_score", task_score},
                   {"reward_reflection", reward_reflection},
                   {"wall_s", wall_s},
                   {"fresh_start", fresh_start}};
  if (overridden) {
    j["overridden"] = true;
    j["pe_satisfied"] = pe_satisfied.value_or(false);
  }
  return j;
}

std::string ScoreText(double task_score) {
  return task_score < 0 ? "-" : fmt::format("{:.3f}", task_score);
}

nlohmann::json SuggestionsRecord::ToJson() const {
  return {{"judge", judge}, {"user", user}, {"user_replaces", user_replaces}, {"used", used}};
}

SuggestionsRecord SuggestionsRecord::FromJson(const nlohmann::json& j) {
  SuggestionsRecord r;
  Get(j, "judge", &r.judge);
  Get(j, "user", &r.user);
  Get(j, "user_replaces", &r.user_replaces);
  Get(j, "used", &r.used);
  return r;
}

SuggestionsRecord SuggestionsRecord::Combine(std::vector<std::string> judge, std::vector<std::string> user,
                                             bool user_replaces) {
  SuggestionsRecord r;
  r.judge = std::move(judge);
  r.user = std::move(user);
  r.user_replaces = user_replaces && !r.user.empty();
  if (!r.user_replaces) r.used = r.judge;
  r.used.insert(r.used.end(), r.user.begin(), r.user.end());
  return r;
}

VerdictRecord VerdictRecord::FromJson(const nlohmann::json& j) {
  VerdictRecord v;
  Get(j, "satisfied", &v.satisfied);
  Get(j, "analysis", &v.analysis);
  Get(j, "suggestions", &v.suggestions);
  Get(j, "best_candidate", &v.best_candidate);
  Get(j, "task_score", &v.task_score);
  Get(j, "reward_reflection", &v.reward_reflection);
  Get(j, "wall_s", &v.wall_s);
  Get(j, "fresh_start", &v.fresh_start);
  Get(j, "overridden", &v.overridden);
  if (v.overridden) {
    bool pe = false;
    Get(j, "pe_satisfied", &pe);
    v.pe_satisfied = pe;
  }
  return v;
}

nlohmann::json BestRecord::ToJson() const {
  return {{"iteration", iteration}, {"candidate", candidate}, {"task_score", task_score},
          {"satisfied", satisfied}, {"dir", dir},             {"policy", policy}};
}

BestRecord BestRecord::FromJson(const nlohmann::json& j) {
  BestRecord b;
  Get(j, "iteration", &b.iteration);
  Get(j, "candidate", &b.candidate);
  Get(j, "task_score", &b.task_score);
  Get(j, "satisfied", &b.satisfied);
  Get(j, "dir", &b.dir);
  Get(j, "policy", &b.policy);
  return b;
}

const char* CommandTypeName(CommandType type) { return NameOf(kCommandTypeNames, type); }
std::optional<CommandType> ParseCommandType(std::string_view name) {
  return ParseName(kCommandTypeNames, name);
}

bool IsLoopControl(CommandType type) {
  return type == CommandType::kPause || type == CommandType::kResume ||
         type == CommandType::kCancel;
}

nlohmann::json Command::ToJson() const {
  nlohmann::json j{{"id", id}, {"type", CommandTypeName(type)}, {"time", time}, {"origin", origin}};
  switch (type) {
    case CommandType::kReplaceReward:
    case CommandType::kEditTask:
      j["text"] = text;
      break;
    case CommandType::kEditSuggestions:
      j["lines"] = lines;
      j["replace"] = flag;
      if (clear) j["clear"] = true;
      break;
    case CommandType::kOverrideVerdict:
      j["accept"] = flag;
      break;
    default:
      break;
  }
  return j;
}

std::optional<Command> Command::FromJson(const nlohmann::json& j) {
  if (!j.is_object() || !j.contains("type") || !j["type"].is_string()) return std::nullopt;
  auto type = ParseCommandType(j["type"].get<std::string>());
  if (!type) return std::nullopt;
  Command c;
  c.type = *type;
  Get(j, "id", &c.id);
  Get(j, "origin", &c.origin);
  Get(j, "time", &c.time);
  Get(j, "text", &c.text);
  Get(j, "lines", &c.lines);
  Get(j, "clear", &c.clear);
  Get(j, c.type == CommandType::kEditSuggestions ? "replace" : "accept", &c.flag);
  // an edit without its content is no command (a reject by mistake would be worse)
  if ((c.type == CommandType::kReplaceReward || c.type == CommandType::kEditTask) &&
      !j.contains("text"))
    return std::nullopt;
  if (c.type == CommandType::kOverrideVerdict && !(j.contains("accept") && j["accept"].is_boolean()))
    return std::nullopt;
  return c;
}

nlohmann::json CommandAck::ToJson() const {
  nlohmann::json j{{"id", id}, {"command", command}, {"taken", taken}, {"offset", offset}};
  if (!reason.empty()) j["reason"] = reason;
  if (pending) j["pending"] = pending->ToJson();
  return j;
}

CommandAck CommandAck::FromJson(const nlohmann::json& j) {
  CommandAck a;
  Get(j, "id", &a.id);
  Get(j, "command", &a.command);
  Get(j, "taken", &a.taken);
  Get(j, "reason", &a.reason);
  Get(j, "offset", &a.offset);
  if (j.contains("pending") && j["pending"].is_object())
    a.pending = PendingSuggestions::FromJson(j["pending"]);
  return a;
}

nlohmann::json PendingSuggestions::ToJson() const {
  return {{"lines", lines}, {"replace", replace}};
}

PendingSuggestions PendingSuggestions::FromJson(const nlohmann::json& j) {
  PendingSuggestions p;
  Get(j, "lines", &p.lines);
  Get(j, "replace", &p.replace);
  return p;
}

}  // namespace aro
