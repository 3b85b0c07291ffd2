#include "core/run/run_store.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <random>

#include <fmt/format.h>
#include <unistd.h>

#include "core/common/fs.h"
#include "core/common/text.h"
#include "core/run/run_lock.h"

namespace aro {

namespace fs = std::filesystem;

namespace {

std::optional<nlohmann::json> ReadJsonIfPresent(const std::string& path) {
  if (!FileExists(path)) return std::nullopt;
  auto j = ReadJson(path);
  if (!j) return std::nullopt;
  return *j;
}

std::optional<std::string> ReadIfPresent(const std::string& path) {
  if (!FileExists(path)) return std::nullopt;
  auto text = ReadFile(path);
  if (!text) return std::nullopt;
  return *text;
}

// PREFIXNN folders under `dir` (e.g. attempt_00), in increasing order
std::vector<int> NumberedDirs(const std::string& dir, const std::string& prefix) {
  std::vector<int> out;
  std::error_code ec;
  for (auto& e : fs::directory_iterator(dir, ec)) {
    std::string name = e.path().filename().string();
    if (!e.is_directory() || name.rfind(prefix, 0) != 0) continue;
    std::string digits = name.substr(prefix.size());
    if (digits.empty() || digits.size() > 6 ||
        !std::all_of(digits.begin(), digits.end(), [](unsigned char ch) { return std::isdigit(ch); }))
      continue;
    out.push_back(std::stoi(digits));
  }
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace

std::string NowIso() {
  std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return buf;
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
    // the judge's verdict first: a satisfied iteration is the run's output
    // even if an unsatisfied one scored higher on the evaluation function
    if (it.satisfied != b.satisfied) {
      if (it.satisfied) best = i;
    } else if (it.best_score > b.best_score + 1e-9) {
      best = i;
    }
  }
  return best;
}

//-----------------------------------------------------------------------------
// run.json
//-----------------------------------------------------------------------------

Result<RunStore> RunStore::Create(const std::string& dir, const RunRecord& record) {
  RunStore store(dir);
  if (FileExists(store.paths().run_json()))
    return MakeError("a run already exists in " + dir + ": use `aro resume " + dir + "`");
  // an `aro train` folder (with or without --reward): the run's files would
  // mix with the training's
  for (const char* file : {"train.jsonl", "job.json", "train/train.jsonl"})
    if (FileExists(dir + "/" + file))
      return MakeError(dir + " holds an `aro train` training (" + file +
                       "), not a run: choose another --out for the run");
  if (auto s = MakeDirs(dir); !s) return MakeError(s.error());
  RunRecord r = record;
  r.format = kRunFormatVersion;
  if (r.created.empty()) r.created = NowIso();
  if (auto s = store.WriteRun(r); !s) return MakeError(s.error());
  return store;
}

Result<RunStore> RunStore::Open(const std::string& dir) {
  RunStore store(dir);
  auto run = store.ReadRun();
  if (!run) return MakeError(run.error());
  return store;
}

Result<RunRecord> RunStore::ReadRun() const {
  auto j = ReadJson(paths_.run_json());
  if (!j || !j->is_object())
    return MakeError("not a run directory (no readable run.json): " + root());
  RunRecord r = RunRecord::FromJson(*j);
  if (r.format > kRunFormatVersion)
    return MakeError("run.json of " + root() + " has format " + std::to_string(r.format) +
                     ", newer than this aro reads (" + std::to_string(kRunFormatVersion) +
                     "): update aro");
  return r;
}

Status RunStore::WriteRun(const RunRecord& record) const {
  return WriteJsonAtomic(paths_.run_json(), record.ToJson());
}

Status RunStore::UpdateRun(const std::function<void(RunRecord&)>& edit) const {
  auto r = ReadRun();
  if (!r) return Status(MakeError(r.error()));
  edit(*r);
  return WriteRun(*r);
}

//-----------------------------------------------------------------------------
// EE and generated code
//-----------------------------------------------------------------------------

std::optional<std::string> RunStore::ReadEnvDescription(int it) const {
  return ReadIfPresent(paths_.env_description(it));
}

Status RunStore::WriteEnvDescription(int it, const std::string& text) const {
  return WriteFileAtomic(paths_.env_description(it), text);
}

std::string RunStore::AttemptDir(CodeKind kind, int it, int cand, int attempt) const {
  return kind == CodeKind::kReward ? paths_.rfg_attempt(it, cand, attempt)
                                   : paths_.efg_attempt(it, attempt);
}

std::string RunStore::UserAttemptDir(int it, int cand) const {
  return paths_.rfg_attempt(it, cand, 0) + "_user";
}

std::vector<int> RunStore::AttemptNumbers(CodeKind kind, int it, int cand) const {
  std::string dir = kind == CodeKind::kReward ? paths_.cand(it, cand) + "/rfg" : paths_.iter(it) + "/efg";
  return NumberedDirs(dir, "attempt_");
}

CodeAttempt RunStore::ReadAttempt(const std::string& attempt_dir, CodeKind kind) const {
  CodeAttempt a;
  a.dir = attempt_dir;
  a.code = ReadIfPresent(attempt_dir + "/" + CodeFileName(kind)).value_or("");
  if (auto check = ReadJsonIfPresent(attempt_dir + "/check.json"); check && check->is_object()) {
    a.check = CheckRecord::FromJson(*check);
    a.check_details = *check;
  }
  return a;
}

Status RunStore::WriteAttemptCode(const std::string& attempt_dir, CodeKind kind,
                                  const std::string& code) const {
  if (auto s = MakeDirs(attempt_dir); !s) return s;
  return WriteFileAtomic(attempt_dir + "/" + CodeFileName(kind), code);
}

Status RunStore::WriteAttemptCheck(const std::string& attempt_dir, const CheckRecord& check) const {
  if (auto s = MakeDirs(attempt_dir); !s) return s;
  return WriteJsonAtomic(attempt_dir + "/check.json", check.ToJson());
}

std::optional<AcceptedCode> RunStore::ReadAccepted(CodeKind kind, int it, int cand) const {
  const bool reward = kind == CodeKind::kReward;
  std::string code_path = reward ? paths_.reward(it, cand) : paths_.eval_code(it);
  std::string library_path =
      reward ? paths_.candidate(it, cand).reward_library() : paths_.eval_library(it);
  auto code = ReadIfPresent(code_path);
  auto library = ReadJsonIfPresent(library_path);
  if (!code || !library || !library->is_object()) return std::nullopt;
  return AcceptedCode{*code, library->value("library", "")};
}

Status RunStore::WriteAccepted(CodeKind kind, int it, int cand, const AcceptedCode& code) const {
  const bool reward = kind == CodeKind::kReward;
  std::string dir = reward ? paths_.cand(it, cand) : paths_.iter(it);
  if (auto s = MakeDirs(dir); !s) return s;
  // the library record first: the code file is the done marker
  std::string library_path =
      reward ? paths_.candidate(it, cand).reward_library() : paths_.eval_library(it);
  if (auto s = WriteJsonAtomic(library_path, {{"library", code.library}}); !s) return s;
  return WriteFileAtomic(reward ? paths_.reward(it, cand) : paths_.eval_code(it), code.code);
}

//-----------------------------------------------------------------------------
// candidates
//-----------------------------------------------------------------------------

std::vector<int> RunStore::CandidateNumbers(int it) const {
  return NumberedDirs(paths_.iter(it), "cand_");
}

CandidateState RunStore::ReadCandidate(int it, int cand) const {
  auto j = ReadJsonIfPresent(paths_.status(it, cand));
  return j ? CandidateState::FromJson(*j) : CandidateState();
}

Status RunStore::WriteCandidate(int it, int cand, const CandidateState& state) const {
  if (auto s = MakeDirs(paths_.cand(it, cand)); !s) return s;
  CandidateState st = state;
  if (st.time.empty()) st.time = NowIso();
  return WriteJsonAtomic(paths_.status(it, cand), st.ToJson());
}

Status RunStore::WriteJob(int it, int cand, const JobRecord& job) const {
  return WriteJsonAtomic(paths_.job(it, cand), job.ToJson());
}

Status RunStore::WriteTrainControl(int it, int cand, const TrainControlRecord& control) const {
  return WriteJsonAtomic(paths_.candidate(it, cand).train_control(), control.ToJson());
}

Status RunStore::ClearTrainControl(int it, int cand) const {
  const std::string path = paths_.candidate(it, cand).train_control();
  std::error_code ec;
  // a stale cut order would cut the new training at its first log record
  if (!std::filesystem::remove(path, ec) && ec)
    return MakeError("cannot remove " + path + ": " + ec.message());
  return Status::Ok();
}

std::optional<JobRecord> RunStore::ReadJob(int it, int cand) const {
  auto j = ReadJsonIfPresent(paths_.job(it, cand));
  if (!j || !j->is_object()) return std::nullopt;
  return JobRecord::FromJson(*j);
}

std::optional<MetricsRecord> RunStore::ReadMetrics(int it, int cand) const {
  auto j = ReadJsonIfPresent(paths_.metrics(it, cand));
  if (!j || !j->is_object()) return std::nullopt;
  return MetricsRecord::FromJson(*j);
}

Status RunStore::WriteMetrics(int it, int cand, const MetricsRecord& metrics) const {
  return WriteJsonAtomic(paths_.metrics(it, cand), metrics.ToJson());
}

std::vector<std::string> RunStore::EpisodeFiles(int it, int cand) const {
  std::vector<std::string> files;
  std::error_code ec;
  for (auto& e : fs::directory_iterator(paths_.eval_dir(it, cand), ec)) {
    std::string name = e.path().filename().string();
    if (name.rfind("episode_", 0) == 0 && e.path().extension() == ".json")
      files.push_back(e.path().string());
  }
  std::sort(files.begin(), files.end());
  return files;
}

std::optional<EvaluatedPolicyRecord> RunStore::ReadEvaluatedPolicy(int it, int cand) const {
  auto j = ReadJsonIfPresent(paths_.candidate(it, cand).evaluated_policy());
  if (!j || !j->is_object()) return std::nullopt;
  return EvaluatedPolicyRecord::FromJson(*j);
}

std::string RunStore::EvaluatedPolicy(int it, int cand) const {
  return ReadEvaluatedPolicy(it, cand).value_or(EvaluatedPolicyRecord()).policy;
}

TrainLog RunStore::ReadTrainLog(int it, int cand) const {
  TrainLog log;
  auto text = ReadIfPresent(paths_.candidate(it, cand).train_log());
  if (!text) return log;
  for (const std::string& line : SplitLines(*text)) {
    if (line.empty()) continue;
    auto record = RecordFromJson(nlohmann::json::parse(line, nullptr, /*allow_exceptions=*/false));
    if (record)
      log.records.push_back(std::move(record).value());
    else
      ++log.unreadable;
  }
  return log;
}

RewardTermHistory RunStore::ReadRewardTerms(int it, int cand) const {
  RewardTermHistory h;
  for (const TrainingRecord& record : ReadTrainLog(it, cand)) {
    const auto* eval = std::get_if<EvalRecord>(&record);
    if (eval == nullptr) continue;
    h.checkpoints.push_back(eval->step);
    for (const auto& [name, value] : eval->terms) h.terms[name].push_back(value);
    if (std::isfinite(eval->mean_return)) h.terms["(return)"].push_back(eval->mean_return);
  }
  return h;
}

Status RunStore::WriteWorkerStderr(int it, int cand, const std::string& text) const {
  return WriteFileAtomic(paths_.candidate(it, cand).worker_stderr(), text);
}

//-----------------------------------------------------------------------------
// iterations, best, events
//-----------------------------------------------------------------------------

bool RunStore::HasIteration(int it) const { return fs::is_directory(paths_.iter(it)); }

std::optional<VerdictRecord> RunStore::ReadVerdict(int it) const {
  auto j = ReadJsonIfPresent(paths_.verdict(it));
  if (!j || !j->is_object()) return std::nullopt;
  return VerdictRecord::FromJson(*j);
}

Status RunStore::WriteVerdict(int it, const VerdictRecord& verdict) const {
  return WriteJsonAtomic(paths_.verdict(it), verdict.ToJson());
}

std::optional<SuggestionsRecord> RunStore::ReadSuggestions(int it) const {
  auto j = ReadJsonIfPresent(paths_.suggestions(it));
  if (!j || !j->is_object()) return std::nullopt;
  return SuggestionsRecord::FromJson(*j);
}

Status RunStore::WriteSuggestions(int it, const SuggestionsRecord& record) const {
  return WriteJsonAtomic(paths_.suggestions(it), record.ToJson());
}

PendingSuggestions RunStore::ReadPendingSuggestions() const {
  auto j = ReadJsonIfPresent(paths_.pending_suggestions());
  if (!j || !j->is_object()) return PendingSuggestions();
  return PendingSuggestions::FromJson(*j);
}

Status RunStore::WritePendingSuggestions(const PendingSuggestions& pending) const {
  if (!pending.lines.empty() || pending.replace)
    return WriteJsonAtomic(paths_.pending_suggestions(), pending.ToJson());
  std::error_code ec;
  std::filesystem::remove(paths_.pending_suggestions(), ec);
  if (ec) return MakeError("cannot remove " + paths_.pending_suggestions() + ": " + ec.message());
  return Status::Ok();
}

std::optional<BestRecord> RunStore::ReadBest() const {
  auto j = ReadJsonIfPresent(paths_.best());
  if (!j || !j->is_object()) return std::nullopt;
  return BestRecord::FromJson(*j);
}

Status RunStore::WriteBest(const std::vector<IterationSummary>& iterations) const {
  int b = PickBestIteration(iterations);
  if (b < 0) return Status::Ok();
  const IterationSummary& it = iterations[b];
  std::string dir = paths_.cand(it.iteration, it.best_candidate);
  BestRecord best;
  best.iteration = it.iteration;
  best.candidate = it.best_candidate;
  best.task_score = it.best_score;
  best.satisfied = it.satisfied;
  best.dir = fs::relative(dir, root()).string();
  best.policy =
      fs::relative(dir + "/" + EvaluatedPolicy(it.iteration, it.best_candidate), root()).string();
  return WriteJsonAtomic(paths_.best(), best.ToJson());
}

Status RunStore::AppendEvent(const Event& event) const {
  return AppendLine(paths_.events(), event.ToJson().dump());
}

namespace {

uint64_t SizeOf(const std::string& path) {
  std::error_code ec;
  auto size = fs::file_size(path, ec);
  return ec ? 0 : static_cast<uint64_t>(size);
}

// the complete lines of `path` from byte `offset` on, each with the offset
// just past it
std::vector<std::pair<std::string, uint64_t>> LinesFrom(const std::string& path, uint64_t offset) {
  std::vector<std::pair<std::string, uint64_t>> lines;
  const uint64_t size = SizeOf(path);
  if (size <= offset) return lines;
  std::ifstream in(path, std::ios::binary);
  if (!in) return lines;
  in.seekg(static_cast<std::streamoff>(offset));
  std::string chunk(size - offset, '\0');
  in.read(chunk.data(), static_cast<std::streamsize>(chunk.size()));
  chunk.resize(static_cast<size_t>(in.gcount()));
  size_t start = 0;
  for (size_t nl; (nl = chunk.find('\n', start)) != std::string::npos; start = nl + 1)
    if (nl > start) lines.emplace_back(chunk.substr(start, nl - start), offset + nl + 1);
  return lines;
}

// 16 hex digits, unique enough across the processes and hosts of one run;
// seeded again in a forked child, which would otherwise repeat its parent
std::string NewCommandId() {
  static std::mutex mutex;
  static std::mt19937_64 rng;
  static pid_t seeded_for = 0;
  std::lock_guard<std::mutex> lock(mutex);
  if (seeded_for != ::getpid()) {
    seeded_for = ::getpid();
    std::random_device device;
    rng.seed((static_cast<uint64_t>(device()) << 32) ^ device() ^
             (static_cast<uint64_t>(seeded_for) << 20) ^ static_cast<uint64_t>(std::time(nullptr)));
  }
  return fmt::format("{:016x}", rng());
}

}  // namespace

std::vector<Event> RunStore::ReadEventsFrom(uint64_t offset, uint64_t* end) const {
  std::vector<Event> events;
  if (end != nullptr) *end = offset;
  for (auto& [line, after] : LinesFrom(paths_.events(), offset)) {
    auto j = nlohmann::json::parse(line, nullptr, /*allow_exceptions=*/false);
    if (auto e = Event::FromJson(j)) events.push_back(std::move(*e));
    if (end != nullptr) *end = after;
  }
  return events;
}

uint64_t RunStore::EventsSize() const { return SizeOf(paths_.events()); }

Result<Command> RunStore::AppendCommand(Command command) const {
  if (command.id.empty()) command.id = NewCommandId();
  if (command.time.empty()) command.time = NowIso();
  if (Status s = AppendLine(paths_.commands(), command.ToJson().dump()); !s)
    return MakeError(s.error());
  return command;
}

std::vector<QueuedCommand> RunStore::ReadCommands(uint64_t offset) const {
  std::vector<QueuedCommand> out;
  for (auto& [line, after] : LinesFrom(paths_.commands(), offset)) {
    QueuedCommand q;
    q.end = after;
    auto j = nlohmann::json::parse(line, nullptr, /*allow_exceptions=*/false);
    if (j.is_object() && j.contains("id") && j["id"].is_string()) q.id = j["id"];
    q.command = Command::FromJson(j);
    if (!q.command)
      q.error = j.is_object() ? "not a command this aro knows: " + line.substr(0, 120)
                              : "not a JSON object: " + line.substr(0, 120);
    out.push_back(std::move(q));
  }
  return out;
}

uint64_t RunStore::CommandsSize() const { return SizeOf(paths_.commands()); }

std::vector<CommandAck> RunStore::ReadCommandAcks() const {
  std::vector<CommandAck> acks;
  for (const Event& e : ReadEvents())
    if (e.type == EventType::kCommandTaken || e.type == EventType::kCommandRefused)
      acks.push_back(CommandAck::FromJson(e.data));
  return acks;
}

uint64_t RunStore::DrainedCommandOffset() const {
  uint64_t drained = 0;
  for (const CommandAck& a : ReadCommandAcks()) drained = std::max(drained, a.offset);
  return drained;
}

std::vector<Event> RunStore::ReadEvents() const {
  std::vector<Event> events;
  auto text = ReadIfPresent(paths_.events());
  if (!text) return events;
  for (const std::string& line : SplitLines(*text)) {
    auto j = nlohmann::json::parse(line, nullptr, /*allow_exceptions=*/false);
    if (auto e = Event::FromJson(j)) events.push_back(std::move(*e));
  }
  return events;
}

//-----------------------------------------------------------------------------
// summaries
//-----------------------------------------------------------------------------

IterationSummary RunStore::SummarizeIteration(int it, int candidates) const {
  IterationSummary s;
  s.iteration = it;
  // a task_score saturates (every candidate past the target speed scores 1):
  // a tie goes to the candidate the physics facts show less upside down and
  // less fallen (no facts: none)
  auto posture_cost = [&](int c) {
    auto metrics = ReadMetrics(it, c);
    if (!metrics || !metrics->physics_facts) return 0.0;
    return metrics->physics_facts->upside_down_fraction + metrics->physics_facts->fallen_fraction();
  };
  for (int c = 0; c < candidates; ++c) {
    CandidateState state = ReadCandidate(it, c);
    CandidateSummary cs;
    cs.iteration = it;
    cs.candidate = c;
    cs.dir = paths_.cand(it, c);
    cs.status = state.status;
    cs.reason = state.reason;
    cs.task_score = state.task_score;
    const bool tie = s.best_candidate >= 0 && std::fabs(cs.task_score - s.best_score) < 1e-9;
    if (cs.status == CandidateStatus::kEvaluated &&
        (tie ? posture_cost(c) < posture_cost(s.best_candidate) : cs.task_score > s.best_score)) {
      s.best_score = cs.task_score;
      s.best_candidate = c;
    }
    s.candidates.push_back(cs);
  }
  if (auto v = ReadVerdict(it)) {
    s.judged = true;
    s.satisfied = v->satisfied;
    s.fresh_start = v->fresh_start;
    s.analysis = v->analysis;
    s.suggestions = v->suggestions;
    s.wall_s = v->wall_s;
  }
  return s;
}

void RunStore::FillBest(RunSummary* summary) const {
  // best.json's choice: over the judged iterations; before the first
  // verdict, the best evaluated so far
  std::vector<IterationSummary> judged;
  for (const IterationSummary& it : summary->iterations)
    if (it.judged) judged.push_back(it);
  const std::vector<IterationSummary>& from = judged.empty() ? summary->iterations : judged;
  int b = PickBestIteration(from);
  if (b < 0) return;
  const IterationSummary& it = from[b];
  summary->best_iteration = it.iteration;
  summary->best_candidate = it.best_candidate;
  summary->best_score = it.best_score;
  summary->best_dir = paths_.cand(it.iteration, it.best_candidate);
  summary->best_policy = summary->best_dir + "/" + EvaluatedPolicy(it.iteration, it.best_candidate);
}

RunStatus RunStore::LiveStatus(const RunRecord& run, std::string* why) const {
  if (run.status != RunStatus::kRunning || RunLock::Holder(root())) return run.status;
  if (why != nullptr)
    *why = "the process that ran it is gone (killed or crashed); continue with `aro resume " +
           root() + "`";
  return RunStatus::kStopped;
}

Result<RunSummary> RunStore::Summarize() const {
  auto run = ReadRun();
  if (!run) return MakeError(run.error());
  RunSummary summary;
  summary.config = run->config;
  summary.message = run->message;
  summary.status = LiveStatus(*run, &summary.message);
  summary.wall_s = run->wall_s;
  summary.prompt_tokens = run->prompt_tokens;
  summary.completion_tokens = run->completion_tokens;
  for (int it = 0; it < run->config.iterations && HasIteration(it); ++it)
    summary.iterations.push_back(SummarizeIteration(it, run->config.candidates));
  FillBest(&summary);
  return summary;
}

Result<RunSummary> ReadRunSummary(const std::string& run_dir) {
  return RunStore(run_dir).Summarize();
}

}  // namespace aro
