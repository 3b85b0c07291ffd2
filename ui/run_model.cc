// [SECTION] views
// [SECTION] incremental files
// [SECTION] records, events, checks
// [SECTION] reading the run directory
// [SECTION] live events
#include "ui/run_model.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <utility>

#include <fmt/format.h>

#include "core/common/fs.h"

namespace aro {

namespace fs = std::filesystem;

namespace {

// notable events kept for the log panel and the timeline
constexpr size_t kMaxEvents = 5000;

// the Training panel's line on how a candidate's training started
std::string WarmStartNote(const JobRecord& job) { return job.warm_start ? job.warm_start->Describe() : ""; }

// and on how it ended before its budget
std::string StoppedEarlyNote(const CandidateState& state) {
  if (!state.stopped_early) return "";
  return fmt::format("stopped early at step {}: {}", state.stopped_early->step, state.stopped_early->reason);
}
}  // namespace

//-----------------------------------------------------------------------------
// [SECTION] views
//-----------------------------------------------------------------------------

const IterationView* RunView::iteration(int i) const {
  for (const auto& it : iterations)
    if (it.index == i) return &it;
  return nullptr;
}

const CandidateView* RunView::candidate(int i, int c) const {
  const IterationView* it = iteration(i);
  if (it == nullptr) return nullptr;
  for (const auto& cand : it->candidates)
    if (cand.candidate == c) return &cand;
  return nullptr;
}

//-----------------------------------------------------------------------------
// [SECTION] incremental files
//-----------------------------------------------------------------------------

std::vector<std::string> JsonlTail::ReadNew() {
  std::vector<std::string> lines;
  std::error_code ec;
  auto size = fs::file_size(path_, ec);
  if (ec) return lines;
  if (size < offset_) {
    // rewritten from the start: read it again
    offset_ = 0;
    partial_.clear();
  }
  if (size == offset_) return lines;
  std::ifstream in(path_, std::ios::binary);
  if (!in) return lines;
  in.seekg(static_cast<std::streamoff>(offset_));
  std::string chunk(size - offset_, '\0');
  in.read(chunk.data(), static_cast<std::streamsize>(chunk.size()));
  chunk.resize(static_cast<size_t>(in.gcount()));
  offset_ += chunk.size();
  partial_ += chunk;
  size_t start = 0;
  for (size_t nl; (nl = partial_.find('\n', start)) != std::string::npos; start = nl + 1) {
    if (nl > start) lines.push_back(partial_.substr(start, nl - start));
  }
  partial_.erase(0, start);
  return lines;
}

//-----------------------------------------------------------------------------
// [SECTION] records, events, checks
//-----------------------------------------------------------------------------

std::vector<CodeNote> NotesFromCheck(const nlohmann::json& check) {
  std::vector<CodeNote> notes;
  if (!check.is_object() || !check.contains("diagnostics")) return notes;
  // an attempt's check.json and `aro codegen check`'s result carry the same
  // diagnostics; a check without them is shown by its message alone
  for (const CodeDiagnostic& d : DiagnosticsFromJson(check["diagnostics"]))
    notes.push_back({d.line, d.severity.empty() ? "error" : d.severity, d.text});
  std::stable_sort(notes.begin(), notes.end(),
                   [](const CodeNote& a, const CodeNote& b) { return a.line < b.line; });
  return notes;
}

//-----------------------------------------------------------------------------
// [SECTION] reading the run directory
//-----------------------------------------------------------------------------

void RunModel::Open(const std::string& run_dir, RunView* view) {
  *view = RunView();
  dir_ = run_dir;
  view->dir = run_dir;
  const RunPaths paths(run_dir);
  events_tail_ = JsonlTail(paths.events());
  transcript_tail_ = JsonlTail(paths.transcript());
  train_tails_.clear();
  live_ = nullptr;
  cursor_ = 0;
  last_poll_ = -1e300;
  Rescan(view);
}

void RunModel::SetLiveLog(const EventLog* log) {
  live_ = log;
  cursor_ = 0;
}

void RunModel::Update(RunView* view, double now_s, bool force) {
  if (live_ != nullptr) {
    view->live = true;
    for (const Event& e : live_->Since(cursor_)) {
      cursor_ = e.seq;
      ApplyEvent(e, view);
    }
  }
  if (!force && now_s - last_poll_ < poll_s_) return;
  last_poll_ = now_s;
  Rescan(view);
}

void RunModel::Rescan(RunView* view) {
  if (dir_.empty()) return;
  const RunStore store(dir_);
  ++view->generation;
  auto run = store.ReadRun();
  if (!run) {
    view->loaded = false;
    view->error = fs::is_directory(dir_) ? run.error() : "no such folder: " + dir_;
    return;
  }
  view->loaded = true;
  view->error.clear();
  view->run = *run;
  view->config = run->config;
  // a live loop's own events are fresher than the file
  // a run whose process is gone reads as stopped, not running
  std::string why;
  if (!view->live || !view->status) view->status = store.LiveStatus(*run, &why);
  view->task = run->task;
  if (!run->message.empty()) view->message = run->message;
  else if (!why.empty() && !view->live) view->message = why;
  view->prompt_tokens = static_cast<int>(run->prompt_tokens);
  view->completion_tokens = static_cast<int>(run->completion_tokens);

  for (int i = 0; store.HasIteration(i); ++i) ReadIteration(i, view);
  view->pending_suggestions = store.ReadPendingSuggestions();
  const auto best = store.ReadBest();
  view->best_iteration = best ? best->iteration : -1;
  view->best_candidate = best ? best->candidate : -1;

  for (const std::string& line : transcript_tail_.ReadNew()) {
    auto j = nlohmann::json::parse(line, nullptr, /*allow_exceptions=*/false);
    if (j.is_discarded()) continue;
    auto entry = EntryFromJson(j);
    if (entry.ok()) view->transcript.push_back(std::move(entry).value());
  }
  if (live_ == nullptr) {
    for (const std::string& line : events_tail_.ReadNew()) {
      auto j = nlohmann::json::parse(line, nullptr, false);
      if (auto e = Event::FromJson(j)) ApplyEvent(*e, view);
    }
  }
}

void RunModel::ReadIteration(int index, RunView* view) {
  const RunStore store(dir_);
  if (static_cast<int>(view->iterations.size()) <= index) view->iterations.resize(index + 1);
  IterationView& it = view->iterations[index];
  it.index = index;
  it.env_description = store.ReadEnvDescription(index).value_or("");
  auto eval = store.ReadAccepted(CodeKind::kEval, index, -1);
  it.eval_code = eval ? eval->code : "";
  std::vector<int> efg = store.AttemptNumbers(CodeKind::kEval, index, -1);
  it.eval_notes.clear();
  if (!efg.empty()) {
    CodeAttempt attempt =
        store.ReadAttempt(store.AttemptDir(CodeKind::kEval, index, -1, efg.back()), CodeKind::kEval);
    if (it.eval_code.empty()) it.eval_code = attempt.code;
    it.eval_notes = NotesFromCheck(attempt.check_details);
  }
  it.verdict = store.ReadVerdict(index);
  it.suggestions = store.ReadSuggestions(index);

  std::vector<int> cands = store.CandidateNumbers(index);
  int count = std::max(view->config.candidates, cands.empty() ? 0 : cands.back() + 1);
  if (static_cast<int>(it.candidates.size()) < count) it.candidates.resize(count);
  for (int c = 0; c < static_cast<int>(it.candidates.size()); ++c) {
    CandidateView& cand = it.candidates[c];
    cand.iteration = index;
    cand.candidate = c;
    cand.dir = store.paths().cand(index, c);
    ReadCandidate(store, view->config.steps, &cand);
  }
}

void RunModel::ReadCandidate(const RunStore& store, long long steps, CandidateView* c) {
  const RunPaths& paths = store.paths();
  const int i = c->iteration, k = c->candidate;
  if (FileExists(paths.status(i, k))) {
    CandidateState state = store.ReadCandidate(i, k);
    c->status = state.status;
    c->reason = state.reason;
    c->score = state.task_score;
    c->training_end = StoppedEarlyNote(state);
  }
  if (auto job = store.ReadJob(i, k)) {
    c->budget = job->steps;
    c->training_start = WarmStartNote(*job);
  }
  std::vector<int> attempts = store.AttemptNumbers(CodeKind::kReward, i, k);
  c->attempts = static_cast<int>(attempts.size());
  c->notes.clear();
  c->check_message.clear();
  c->check_ok = false;
  std::string last_attempt =
      attempts.empty() ? "" : store.AttemptDir(CodeKind::kReward, i, k, attempts.back());
  CodeAttempt attempt;
  if (!last_attempt.empty()) {
    attempt = store.ReadAttempt(last_attempt, CodeKind::kReward);
    c->notes = NotesFromCheck(attempt.check_details);
    if (attempt.check) {
      c->check_ok = attempt.check->ok;
      c->check_message = attempt.check->message;
    }
  }
  // the reward that trains, else the latest attempt's
  if (auto accepted = store.ReadAccepted(CodeKind::kReward, i, k)) {
    c->reward_origin = paths.reward(i, k);
    c->reward_code = accepted->code;
  } else if (!attempt.code.empty()) {
    c->reward_origin = last_attempt + "/" + CodeFileName(CodeKind::kReward);
    c->reward_code = attempt.code;
  } else {
    c->reward_origin.clear();
    c->reward_code.clear();
  }
  c->metrics = store.ReadMetrics(i, k);

  std::string train = paths.candidate(i, k).train_log();
  auto tail = train_tails_.find(train);
  if (tail == train_tails_.end()) tail = train_tails_.emplace(train, JsonlTail(train)).first;
  for (const std::string& line : tail->second.ReadNew()) {
    auto j = nlohmann::json::parse(line, nullptr, false);
    if (j.is_discarded()) {
      ++c->curves.bad_lines;
      continue;
    }
    AddTrainingLine(j, &c->curves);
  }
  // events.jsonl leaves training progress out, so a followed run has none:
  // train.jsonl says how far each candidate got
  if (c->status == CandidateStatus::kTraining && c->curves.last_step > c->progress_step) {
    c->progress_step = c->curves.last_step;
    c->progress_total = std::max(c->progress_total, steps);
    auto rate = c->curves.scalars.find("env_steps_per_s");
    if (rate != c->curves.scalars.end() && !rate->second.empty())
      c->steps_per_s = rate->second.y.back();
  }

  c->episodes = store.EpisodeFiles(i, k);
  c->keyframes = FileExists(paths.keyframes(i, k)) ? paths.keyframes(i, k) : "";
  c->video = FileExists(paths.video(i, k)) ? paths.video(i, k) : "";
}

//-----------------------------------------------------------------------------
// [SECTION] live events
//-----------------------------------------------------------------------------

namespace {

// the views an event points at, to update in place
IterationView* MutableIteration(RunView* view, int i) {
  return const_cast<IterationView*>(std::as_const(*view).iteration(i));
}
CandidateView* MutableCandidate(RunView* view, int i, int c) {
  return const_cast<CandidateView*>(std::as_const(*view).candidate(i, c));
}

// kLlmDelta: appends to the open stream of its module, iteration and candidate
void AppendToStream(const Event& e, RunView* view) {
  LiveStream* stream = nullptr;
  for (auto& s : view->streams)
    if (!s.done && s.module == e.stage && s.iteration == e.iteration && s.candidate == e.candidate)
      stream = &s;
  if (stream == nullptr) {
    view->streams.push_back({e.stage, e.iteration, e.candidate, "", false});
    stream = &view->streams.back();
  }
  stream->text += e.text;
}

// kLlmExchange: the transcript now holds the full exchange, so its stream goes
void DropStream(const Event& e, RunView* view) {
  std::string module = e.data.is_object() ? e.data.value("module", e.stage) : e.stage;
  view->streams.erase(std::remove_if(view->streams.begin(), view->streams.end(),
                                     [&](const LiveStream& s) {
                                       return s.module == module && s.iteration == e.iteration &&
                                              s.candidate == e.candidate;
                                     }),
                      view->streams.end());
}

void SetTrainingProgress(const Event& e, RunView* view) {
  if (CandidateView* c = MutableCandidate(view, e.iteration, e.candidate);
      c != nullptr && e.data.is_object()) {
    c->progress_step = e.data.value("step", 0LL);
    c->progress_total = e.data.value("total", 0LL);
    c->steps_per_s = e.data.value("steps_per_s", 0.0);
  }
}

void SetCandidateStatus(const Event& e, RunView* view) {
  if (CandidateView* c = MutableCandidate(view, e.iteration, e.candidate);
      c != nullptr && e.data.is_object()) {
    CandidateState state = CandidateState::FromJson(e.data);
    c->status = state.status;
    c->reason = state.reason;
    c->score = state.task_score;
    c->training_end = StoppedEarlyNote(state);
  }
}

void SetWorkerJob(const Event& e, RunView* view) {
  if (CandidateView* c = MutableCandidate(view, e.iteration, e.candidate);
      c != nullptr && e.data.is_object()) {
    const std::string reason = e.data.value("reason", "");
    c->job_state = e.data.value("state", "");
    c->job = fmt::format("{} job {} {}{}", e.data.value("backend", ""), e.data.value("job_id", ""),
                         c->job_state, reason.empty() ? "" : " (" + reason + ")");
  }
}

// an event the log keeps; returns whether the files should be re-read now
bool ApplyNotableEvent(const Event& e, RunView* view) {
  switch (e.type) {
    case EventType::kRunStarted:
      view->status = RunStatus::kRunning;
      if (!e.text.empty()) view->task = e.text;
      return false;
    case EventType::kStageStarted:
      view->stage = e.stage;
      view->stage_iteration = e.iteration;
      if (IterationView* it = MutableIteration(view, e.iteration)) it->stage = e.stage;
      return true;
    case EventType::kStageFinished:
      if (IterationView* it = MutableIteration(view, e.iteration);
          it != nullptr && it->stage == e.stage)
        it->stage.clear();
      if (view->stage == e.stage) view->stage.clear();
      return true;
    case EventType::kLlmExchange:
      DropStream(e, view);
      return true;
    case EventType::kCandidateStatus:
      SetCandidateStatus(e, view);
      return true;
    case EventType::kWorkerJob:
      SetWorkerJob(e, view);
      return false;
    case EventType::kPaused:
      view->paused = true;
      return false;
    case EventType::kResumed:
      view->paused = false;
      return false;
    case EventType::kRunFinished:
      // its status is in its data (an event without one leaves the status
      // to run.json, which the files' re-read brings)
      if (auto status = ParseRunStatus(e.data.is_object() && e.data.contains("status") &&
                                               e.data["status"].is_string()
                                           ? e.data["status"].get<std::string>()
                                           : std::string()))
        view->status = *status;
      else
        view->status.reset();
      view->message = e.text;
      view->paused = false;
      view->stage.clear();
      // nothing runs any more: no stage or progress outlives the loop (the
      // rescan reads each candidate's final status)
      for (IterationView& it : view->iterations) {
        it.stage.clear();
        for (CandidateView& c : it.candidates) c.progress_step = c.progress_total = 0, c.steps_per_s = 0;
      }
      return true;
    case EventType::kError:
      if (e.iteration < 0 || e.stage.empty()) view->message = e.text;
      return false;
    case EventType::kCommandTaken:
    case EventType::kCommandRefused: {
      CommandAck ack = CommandAck::FromJson(e.data);
      view->command_acks[ack.id] = ack;
      return false;
    }
    default:
      return true;
  }
}

}  // namespace

void RunModel::ApplyEvent(const Event& e, RunView* view) {
  // streamed text and progress change the view only; the log does not keep them
  switch (e.type) {
    case EventType::kLlmDelta:
      AppendToStream(e, view);
      return;
    case EventType::kTrainingProgress:
      SetTrainingProgress(e, view);
      return;
    case EventType::kTrainingRecord:
      return;  // train.jsonl has them too; the poll reads it
    default:
      break;
  }
  bool rescan = ApplyNotableEvent(e, view);
  view->events.push_back(e);
  if (view->events.size() > kMaxEvents)
    view->events.erase(view->events.begin(), view->events.begin() + kMaxEvents / 10);
  if (rescan) last_poll_ = -1e300;
}

}  // namespace aro
