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
#include <regex>

#include "core/common/fs.h"
#include "core/loop/run_store.h"

namespace aro {

namespace fs = std::filesystem;

namespace {

// notable events kept for the log panel and the timeline
constexpr size_t kMaxEvents = 5000;

std::string ReadOr(const std::string& path) {
  auto r = ReadFile(path);
  return r.ok() ? *r : std::string();
}

nlohmann::json ReadJsonOr(const std::string& path) {
  if (!FileExists(path)) return nullptr;
  auto r = ReadJson(path);
  return r.ok() ? *r : nlohmann::json();
}

// NAME_NN folders under `dir` (e.g. attempt_00), highest number last
std::vector<int> NumberedDirs(const std::string& dir, const std::string& prefix) {
  std::vector<int> out;
  std::error_code ec;
  for (auto& e : fs::directory_iterator(dir, ec)) {
    std::string name = e.path().filename().string();
    if (!e.is_directory() || name.rfind(prefix, 0) != 0) continue;
    std::string digits = name.substr(prefix.size());
    if (digits.empty() || !std::all_of(digits.begin(), digits.end(), ::isdigit)) continue;
    out.push_back(std::stoi(digits));
  }
  std::sort(out.begin(), out.end());
  return out;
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

void AddTrainingRecord(const nlohmann::json& r, TrainingCurves* curves) {
  if (!r.is_object()) {
    ++curves->bad_lines;
    return;
  }
  std::string type = r.value("type", "");
  double step = r.value("step", 0.0);
  auto finite = [](const nlohmann::json& v) {
    return v.is_number() && std::isfinite(v.get<double>());
  };
  if (type == "episode") {
    if (finite(r["return"])) curves->episode_return.Add(step, r["return"].get<double>());
    if (finite(r["length"])) curves->episode_length.Add(step, r["length"].get<double>());
    if (r.contains("terms") && r["terms"].is_object())
      for (auto& [name, v] : r["terms"].items())
        if (finite(v)) curves->terms[name].Add(step, v.get<double>());
  } else if (type == "log") {
    for (const char* key : {"critic_loss", "actor_loss", "ent_coef", "ent_coef_loss", "entropy",
                            "env_steps_per_s", "updates_per_s"})
      if (r.contains(key) && finite(r[key])) curves->scalars[key].Add(step, r[key].get<double>());
  } else if (type == "eval") {
    if (r.contains("mean_return") && finite(r["mean_return"]))
      curves->eval_return.Add(step, r["mean_return"].get<double>());
  } else {
    ++curves->bad_lines;
    return;
  }
  curves->last_step = std::max(curves->last_step, static_cast<long long>(step));
  ++curves->records;
}

bool EventFromJson(const nlohmann::json& j, Event* e) {
  if (!j.is_object() || !j.contains("type") || !j["type"].is_string()) return false;
  std::string type = j["type"];
  bool found = false;
  for (int t = 0; t <= static_cast<int>(EventType::kRunFinished); ++t) {
    if (type == EventTypeName(static_cast<EventType>(t))) {
      e->type = static_cast<EventType>(t);
      found = true;
      break;
    }
  }
  if (!found) return false;
  e->seq = j.value("seq", 0ull);
  e->iteration = j.value("iteration", -1);
  e->candidate = j.value("candidate", -1);
  e->stage = j.value("stage", "");
  e->text = j.value("text", "");
  e->data = j.contains("data") ? j["data"] : nlohmann::json();
  e->time = j.value("time", 0.0);
  return true;
}

std::vector<CodeNote> NotesFromCheck(const nlohmann::json& check) {
  std::vector<CodeNote> notes;
  if (!check.is_object()) return notes;
  if (check.contains("screen") && check["screen"].is_array())
    for (auto& i : check["screen"])
      notes.push_back(
          {i.value("line", 0), "screen", i.value("what", "") + ": " + i.value("message", "")});
  if (check.contains("compile") && check["compile"].is_object() &&
      check["compile"].contains("diagnostics"))
    for (auto& d : check["compile"]["diagnostics"])
      notes.push_back({d.value("line", 0), d.value("severity", "error"), d.value("message", "")});
  if (notes.empty() && !check.value("ok", true)) {
    // the loop's short form: pick "reward.cpp:LINE:COL: error: ..." out of the message
    std::string message = check.value("message", "");
    static const std::regex kDiag(
        R"(\.cpp:(\d+):(?:\d+:)? ?(fatal error|error|warning): ([^\n]*))");
    for (std::sregex_iterator m(message.begin(), message.end(), kDiag), end; m != end; ++m)
      notes.push_back({std::stoi((*m)[1]), (*m)[2], (*m)[3]});
    // a message without line numbers is shown as the check's message, not as a note
  }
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
  RunPaths paths(run_dir);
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
  RunPaths paths(dir_);
  ++view->generation;
  nlohmann::json run = ReadJsonOr(paths.run_json());
  if (!run.is_object()) {
    view->loaded = false;
    view->error =
        fs::is_directory(dir_) ? "no readable run.json in " + dir_ : "no such folder: " + dir_;
    return;
  }
  view->loaded = true;
  view->error.clear();
  view->run_json = run;
  if (run.contains("config") && run["config"].is_object())
    view->config = RunConfig::FromJson(run["config"]);
  // a live loop's own events are fresher than the file
  if (!view->live || view->status.empty()) view->status = run.value("status", "running");
  view->task = run.value("task", view->config.task);
  if (run.contains("message") && run["message"].is_string()) view->message = run["message"];
  auto tokens = run.value("tokens", nlohmann::json::object());
  view->prompt_tokens = tokens.value("prompt", 0);
  view->completion_tokens = tokens.value("completion", 0);

  for (int i = 0; fs::is_directory(paths.iter(i)); ++i) ReadIteration(i, view);

  for (const std::string& line : transcript_tail_.ReadNew()) {
    auto j = nlohmann::json::parse(line, nullptr, /*allow_exceptions=*/false);
    if (j.is_discarded()) continue;
    auto entry = EntryFromJson(j);
    if (entry.ok()) view->transcript.push_back(std::move(entry).value());
  }
  if (live_ == nullptr) {
    for (const std::string& line : events_tail_.ReadNew()) {
      auto j = nlohmann::json::parse(line, nullptr, false);
      Event e;
      if (!j.is_discarded() && EventFromJson(j, &e)) ApplyEvent(e, view);
    }
  }
}

void RunModel::ReadIteration(int index, RunView* view) {
  RunPaths paths(dir_);
  if (static_cast<int>(view->iterations.size()) <= index) view->iterations.resize(index + 1);
  IterationView& it = view->iterations[index];
  it.index = index;
  it.env_description = ReadOr(paths.env_description(index));
  it.eval_code = ReadOr(paths.eval_code(index));
  std::vector<int> efg = NumberedDirs(paths.iter(index) + "/efg", "attempt_");
  it.eval_notes.clear();
  if (!efg.empty()) {
    std::string attempt = paths.efg_attempt(index, efg.back());
    if (it.eval_code.empty()) it.eval_code = ReadOr(attempt + "/eval.cpp");
    it.eval_notes = NotesFromCheck(ReadJsonOr(attempt + "/check.json"));
  }
  it.verdict = ReadJsonOr(paths.verdict(index));
  it.has_verdict = it.verdict.is_object();

  std::vector<int> cands = NumberedDirs(paths.iter(index), "cand_");
  int count = std::max(view->config.candidates, cands.empty() ? 0 : cands.back() + 1);
  if (static_cast<int>(it.candidates.size()) < count) it.candidates.resize(count);
  for (int c = 0; c < static_cast<int>(it.candidates.size()); ++c) {
    CandidateView& cand = it.candidates[c];
    cand.iteration = index;
    cand.candidate = c;
    cand.dir = paths.cand(index, c);
    ReadCandidate(&cand);
  }
}

void RunModel::ReadCandidate(CandidateView* c) {
  RunPaths paths(dir_);
  int i = c->iteration, k = c->candidate;
  nlohmann::json st = ReadJsonOr(paths.status(i, k));
  if (st.is_object()) {
    c->status = st.value("status", "pending");
    c->reason = st.value("reason", "");
    c->score = st.value("task_score", -1.0);
  }
  std::vector<int> attempts = NumberedDirs(c->dir + "/rfg", "attempt_");
  c->attempts = static_cast<int>(attempts.size());
  c->notes.clear();
  c->check_message.clear();
  c->check_ok = false;
  std::string last_attempt = attempts.empty() ? "" : paths.rfg_attempt(i, k, attempts.back());
  if (!last_attempt.empty()) {
    nlohmann::json check = ReadJsonOr(last_attempt + "/check.json");
    c->notes = NotesFromCheck(check);
    if (check.is_object()) {
      c->check_ok = check.value("ok", false);
      c->check_message = check.value("message", "");
    }
  }
  if (FileExists(paths.reward(i, k))) {
    c->reward_origin = paths.reward(i, k);
  } else if (!last_attempt.empty() && FileExists(last_attempt + "/reward.cpp")) {
    c->reward_origin = last_attempt + "/reward.cpp";
  } else {
    c->reward_origin.clear();
  }
  c->reward_code = c->reward_origin.empty() ? "" : ReadOr(c->reward_origin);
  c->metrics = ReadJsonOr(paths.metrics(i, k));

  std::string train = paths.train_dir(i, k) + "/train.jsonl";
  auto tail = train_tails_.find(train);
  if (tail == train_tails_.end()) tail = train_tails_.emplace(train, JsonlTail(train)).first;
  for (const std::string& line : tail->second.ReadNew()) {
    auto j = nlohmann::json::parse(line, nullptr, false);
    if (j.is_discarded()) {
      ++c->curves.bad_lines;
      continue;
    }
    AddTrainingRecord(j, &c->curves);
  }

  c->episodes.clear();
  std::error_code ec;
  for (auto& e : fs::directory_iterator(paths.eval_dir(i, k), ec)) {
    std::string name = e.path().filename().string();
    if (name.rfind("episode_", 0) == 0 && e.path().extension() == ".json")
      c->episodes.push_back(e.path().string());
  }
  std::sort(c->episodes.begin(), c->episodes.end());
  c->keyframes = FileExists(paths.keyframes(i, k)) ? paths.keyframes(i, k) : "";
  c->video = FileExists(paths.video(i, k)) ? paths.video(i, k) : "";
}

//-----------------------------------------------------------------------------
// [SECTION] live events
//-----------------------------------------------------------------------------

void RunModel::ApplyEvent(const Event& e, RunView* view) {
  auto iteration = [&](int i) -> IterationView* {
    for (auto& it : view->iterations)
      if (it.index == i) return &it;
    return nullptr;
  };
  auto candidate = [&](int i, int c) -> CandidateView* {
    IterationView* it = iteration(i);
    if (it == nullptr) return nullptr;
    for (auto& cand : it->candidates)
      if (cand.candidate == c) return &cand;
    return nullptr;
  };
  bool rescan = false;
  switch (e.type) {
    case EventType::kRunStarted:
      view->status = "running";
      if (!e.text.empty()) view->task = e.text;
      break;
    case EventType::kStageStarted:
      view->stage = e.stage;
      view->stage_iteration = e.iteration;
      if (IterationView* it = iteration(e.iteration)) it->stage = e.stage;
      rescan = true;
      break;
    case EventType::kStageFinished:
      if (IterationView* it = iteration(e.iteration); it != nullptr && it->stage == e.stage)
        it->stage.clear();
      if (view->stage == e.stage) view->stage.clear();
      rescan = true;
      break;
    case EventType::kLlmDelta: {
      LiveStream* stream = nullptr;
      for (auto& s : view->streams)
        if (!s.done && s.module == e.stage && s.iteration == e.iteration &&
            s.candidate == e.candidate)
          stream = &s;
      if (stream == nullptr) {
        view->streams.push_back({e.stage, e.iteration, e.candidate, "", false});
        stream = &view->streams.back();
      }
      stream->text += e.text;
      return;
    }
    case EventType::kLlmExchange: {
      // the transcript now holds the full exchange
      std::string module = e.data.is_object() ? e.data.value("module", e.stage) : e.stage;
      view->streams.erase(std::remove_if(view->streams.begin(), view->streams.end(),
                                         [&](const LiveStream& s) {
                                           return s.module == module &&
                                                  s.iteration == e.iteration &&
                                                  s.candidate == e.candidate;
                                         }),
                          view->streams.end());
      rescan = true;
      break;
    }
    case EventType::kTrainingProgress:
      if (CandidateView* c = candidate(e.iteration, e.candidate);
          c != nullptr && e.data.is_object()) {
        c->progress_step = e.data.value("step", 0LL);
        c->progress_total = e.data.value("total", 0LL);
        c->steps_per_s = e.data.value("steps_per_s", 0.0);
      }
      return;
    case EventType::kTrainingRecord:
      return;  // train.jsonl has them too; the poll reads it
    case EventType::kCandidateStatus:
      if (CandidateView* c = candidate(e.iteration, e.candidate);
          c != nullptr && e.data.is_object()) {
        c->status = e.data.value("status", c->status);
        c->reason = e.data.value("reason", c->reason);
        c->score = e.data.value("task_score", c->score);
      }
      rescan = true;
      break;
    case EventType::kPaused:
      view->paused = true;
      break;
    case EventType::kResumed:
      view->paused = false;
      break;
    case EventType::kRunFinished:
      view->status = e.data.is_object() ? e.data.value("status", "finished") : "finished";
      view->message = e.text;
      view->paused = false;
      view->stage.clear();
      rescan = true;
      break;
    case EventType::kError:
      if (e.iteration < 0 || e.stage.empty()) view->message = e.text;
      break;
    default:
      rescan = true;
      break;
  }
  view->events.push_back(e);
  if (view->events.size() > kMaxEvents)
    view->events.erase(view->events.begin(), view->events.begin() + kMaxEvents / 10);
  if (rescan) last_poll_ = -1e300;
}

}  // namespace aro
