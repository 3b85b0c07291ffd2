// [SECTION] names
// [SECTION] construction and opening
// [SECTION] the frame tick
// [SECTION] actions
#include "ui/workbench.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <algorithm>
#include <ctime>
#include <filesystem>

#include "core/common/fs.h"
#include "core/common/log.h"
#include "core/sim/robot.h"

namespace aro {

namespace fs = std::filesystem;

//-----------------------------------------------------------------------------
// [SECTION] names
//-----------------------------------------------------------------------------

const char* PanelTitle(Panel panel) {
  switch (panel) {
    case Panel::kNewRun:
      return "New run";
    case Panel::kPrompts:
      return "Prompts";
    case Panel::kCode:
      return "Code";
    case Panel::kTraining:
      return "Training";
    case Panel::kRollout:
      return "Rollout";
    case Panel::kVerdict:
      return "Verdict";
    case Panel::kLog:
      return "Log";
    case Panel::kCount:
      break;
  }
  return "?";
}

const char* PanelSlug(Panel panel) {
  switch (panel) {
    case Panel::kNewRun:
      return "new_run";
    case Panel::kPrompts:
      return "prompts";
    case Panel::kCode:
      return "code";
    case Panel::kTraining:
      return "training";
    case Panel::kRollout:
      return "rollout";
    case Panel::kVerdict:
      return "verdict";
    case Panel::kLog:
      return "log";
    case Panel::kCount:
      break;
  }
  return "unknown";
}

std::string SentCommand::Describe() const {
  switch (state) {
    case State::kSent:
      return fmt::format("{}: sent", CommandTypeName(type));
    case State::kTaken:
      return fmt::format("{}: taken", CommandTypeName(type));
    case State::kRefused:
      return fmt::format("{}: refused ({})", CommandTypeName(type), reason);
  }
  return "?";
}

void PressSpace(WorkbenchState& s) {
  if (s.steerable())
    s.Push({s.run.paused ? ActionType::kResume : ActionType::kPause});
  else
    s.notice = s.run.loaded ? "Space pauses a loop this window drives or follows; " + s.run.dir +
                                  " is " + s.run.status_name() +
                                  " and read-only here (New run > Continue here drives it)"
                            : "Space pauses a running loop: open or start a run first";
}

namespace {

std::string Timestamp() {
  std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y%m%d-%H%M%S", std::localtime(&t));
  return buf;
}

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> out;
  for (auto& line : SplitLines(text))
    if (line.find_first_not_of(" \t-*") != std::string::npos) out.push_back(line);
  return out;
}

}  // namespace

//-----------------------------------------------------------------------------
// [SECTION] construction and opening
//-----------------------------------------------------------------------------

Workbench::Workbench(WorkbenchOptions options)
    : options_(std::move(options)), model_(options_.poll_s) {
  state_.new_run.robots = RobotNames();
  auto llm = ResolveLlmSettings(LlmOverrides{});
  if (llm.ok())
    state_.new_run.llm = *llm;
  else
    spdlog::warn("LLM settings: {} (using defaults)", llm.error());
  state_.new_run.run_dir = (fs::current_path() / "runs" / ("gui-" + Timestamp())).string();
  LoadNewRunForm();
}

// The form's choices, not its LLM settings (those come from the config file
// and the environment, as for `aro run`) nor its run folder (a fresh one each time).
void Workbench::SaveNewRunForm() const {
  if (options_.config_dir.empty()) return;
  const NewRunForm& f = state_.new_run;
  nlohmann::json j{{"robot", f.robot_index >= 0 && f.robot_index < static_cast<int>(f.robots.size())
                                 ? f.robots[f.robot_index]
                                 : ""},
                   {"use_file", f.use_file},
                   {"mjcf_path", f.mjcf_path},
                   {"config", f.config.ToJson()}};
  if (Status s = WriteJsonAtomic(options_.config_dir + "/new_run.json", j); !s)
    spdlog::warn("new_run.json: {}", s.error());
}

void Workbench::LoadNewRunForm() {
  if (options_.config_dir.empty()) return;
  auto j = ReadJson(options_.config_dir + "/new_run.json");
  if (!j.ok() || !j->is_object()) return;
  NewRunForm& f = state_.new_run;
  auto robot = std::find(f.robots.begin(), f.robots.end(), j->value("robot", ""));
  if (robot != f.robots.end()) f.robot_index = static_cast<int>(robot - f.robots.begin());
  f.use_file = j->value("use_file", f.use_file);
  f.mjcf_path = j->value("mjcf_path", f.mjcf_path);
  // a form saved before it kept a RunConfig has the same keys at the top
  const nlohmann::json& saved = j->contains("config") ? (*j)["config"] : *j;
  f.config = RunConfig::FromJson(saved);
  if (f.config.task.empty()) f.config.task = NewRunForm::InitialConfig().task;
}

// a task typed and never started is kept for the next session too
Workbench::~Workbench() { SaveNewRunForm(); }

void Workbench::Open(const std::string& run_dir) {
  model_.Open(run_dir, &state_.run);
  attached_live_ = false;
  state_.sel_iteration = state_.sel_candidate = -1;
  state_.follow_latest = true;
  state_.prompt_index = -1;
  state_.code = CodeEditorState();
  state_.edits = VerdictEdits();
  state_.rollout.loaded_path.clear();
  state_.rollout.loaded = false;
  state_.rollout.episode_index = 0;
  state_.new_run.open_dir = run_dir;
  state_.driver.reset();
  state_.sent.clear();
  driver_checked_ = -1e300;
  if (!state_.run.loaded) {
    state_.notice = state_.run.error;
  } else {
    // a message about an earlier folder is no longer true
    state_.notice.clear();
    if (state_.tab == Panel::kNewRun) state_.request_tab = Panel::kTraining;
  }
  FollowSelection();
}

std::string Workbench::ScratchDir() {
  if (!options_.scratch_dir.empty()) return options_.scratch_dir;
  const char* tmp = std::getenv("TMPDIR");
  return fmt::format("{}/aro-gui-{}", tmp != nullptr && *tmp ? tmp : "/tmp", ::getpid());
}

//-----------------------------------------------------------------------------
// [SECTION] the frame tick
//-----------------------------------------------------------------------------

namespace {

int JudgedIterations(const RunView& run) {
  int n = 0;
  for (const IterationView& it : run.iterations) n += it.verdict ? 1 : 0;
  return n;
}

}  // namespace

void Workbench::Tick(double now_s) {
  state_.now = now_s;
  bool same_run = controller_.has_loop() && !model_.dir().empty() &&
                  fs::weakly_canonical(controller_.run_dir()) == fs::weakly_canonical(model_.dir());
  if (same_run && !attached_live_) {
    model_.SetLiveLog(controller_.log());
    attached_live_ = true;
  }
  model_.Update(&state_.run, now_s);
  UpdateDriver(now_s, same_run);
  if (verdicts_at_override_ >= 0 && JudgedIterations(state_.run) > verdicts_at_override_) {
    // the override was used: say what it did instead of what it will do
    const IterationView* last = nullptr;
    for (const IterationView& it : state_.run.iterations)
      if (it.verdict) last = &it;
    state_.notice = last != nullptr && last->verdict->overridden
                        ? fmt::format("iteration {}: the PE's verdict was overridden ({})", last->index,
                                      last->verdict->satisfied ? "accepted" : "rejected")
                        : std::string();
    verdicts_at_override_ = -1;
  }
  if (!queued_reward_.empty()) {
    // the edit reached a candidate: say which, instead of "queued"
    // only a later iteration trains it: the candidate the edit started from
    // has the same code when it was sent unchanged
    for (const IterationView& it : state_.run.iterations)
      for (const CandidateView& c : it.candidates)
        if (it.index >= queued_from_iteration_ && c.reward_code == queued_reward_ &&
            c.status != CandidateStatus::kPending) {
          state_.code.notice = fmt::format("your reward trains as iteration {}, candidate {}", it.index, c.candidate);
          queued_reward_.clear();
        }
  }
  state_.live = same_run;
  state_.loop_running = same_run && controller_.running();
  if (state_.run.paused || !state_.steerable()) state_.pause_requested = false;
  if (state_.stopping && !controller_.running()) {
    controller_.Join();
    state_.quit = true;
  }

  // actions of the last frame, then what they changed
  std::vector<UiAction> actions;
  actions.swap(state_.actions);
  for (const UiAction& a : actions) Apply(a);

  UpdateJobs();
  FollowSelection();
  UpdateLog();
  UpdateRollout();
}

void Workbench::UpdateDriver(double now_s, bool same_run) {
  if (now_s - driver_checked_ >= options_.poll_s) {
    driver_checked_ = now_s;
    const bool was_following = state_.following();
    // this window's own loop holds the lock too, running or finished: that
    // one is steered in process
    if (state_.run.loaded && !(same_run && controller_.has_loop()))
      state_.driver = RunLock::Holder(state_.run.dir);
    else
      state_.driver.reset();
    // a driver that died paused says nothing more: the run is not paused now
    if (was_following && !state_.following() && !state_.loop_running) state_.run.paused = false;
  }
  for (SentCommand& c : state_.sent) {
    if (c.state != SentCommand::State::kSent) continue;
    auto ack = state_.run.command_acks.find(c.id);
    if (ack == state_.run.command_acks.end()) continue;
    c.state = ack->second.taken ? SentCommand::State::kTaken : SentCommand::State::kRefused;
    c.reason = ack->second.reason;
    if (c.type == CommandType::kPause && !ack->second.taken) state_.pause_requested = false;
  }
}

void Workbench::FollowSelection() {
  const RunView& run = state_.run;
  if (run.iterations.empty()) return;
  if (state_.follow_latest || state_.run.iteration(state_.sel_iteration) == nullptr) {
    const IterationView& last = run.iterations.back();
    state_.sel_iteration = last.index;
    int pick = -1;
    if (last.verdict) pick = last.verdict->best_candidate;
    if (pick < 0) {
      // the candidate furthest along: most training records
      int most = -1;
      for (const auto& c : last.candidates)
        if (c.curves.records > most) {
          most = c.curves.records;
          pick = c.candidate;
        }
    }
    if (state_.follow_latest || run.candidate(last.index, state_.sel_candidate) == nullptr)
      state_.sel_candidate = std::max(pick, 0);
  }
  if (state_.run.candidate(state_.sel_iteration, state_.sel_candidate) == nullptr) {
    const IterationView* it = state_.run.iteration(state_.sel_iteration);
    state_.sel_candidate =
        it != nullptr && !it->candidates.empty() ? it->candidates.front().candidate : -1;
  }
}

void Workbench::UpdateLog() {
  LogPanelState& log = state_.log;
  for (auto& line : RecentLogLines(log.log_cursor)) {
    log.log_cursor = line.seq;
    log.lines.push_back({line.level, line.text});
  }
  const auto& events = state_.run.events;
  if (log.events_seen > events.size()) log.events_seen = 0;
  for (; log.events_seen < events.size(); ++log.events_seen) {
    const Event& e = events[log.events_seen];
    std::string where;
    if (e.iteration >= 0) where += fmt::format(" it {}", e.iteration);
    if (e.candidate >= 0) where += fmt::format(" cand {}", e.candidate);
    if (!e.stage.empty()) where += " " + e.stage;
    std::string text = e.text.size() > 300 ? e.text.substr(0, 300) + "..." : e.text;
    log.lines.push_back(
        {-1, fmt::format("[{:8.1f}s] {}{} {}", e.time, EventTypeName(e.type), where, text)});
  }
  constexpr size_t kMaxLines = 20000;
  if (log.lines.size() > kMaxLines)
    log.lines.erase(log.lines.begin(), log.lines.begin() + kMaxLines / 10);
}

void Workbench::UpdateRollout() {
  RolloutState& r = state_.rollout;
  const CandidateView* c = state_.selected_candidate();
  std::string path;
  if (c != nullptr && !c->episodes.empty()) {
    r.episode_index = std::clamp(r.episode_index, 0, static_cast<int>(c->episodes.size()) - 1);
    path = c->episodes[r.episode_index];
  }
  if (path != r.loaded_path) {
    r.loaded_path = path;
    r.loaded = false;
    r.error.clear();
    r.cursor = 0;
    r.frame_state = -1;
    if (!path.empty()) {
      auto episode = LoadEpisode(path);
      if (episode.ok()) {
        r.episode = std::move(episode).value();
        r.loaded = !r.episode.qpos.empty();
        if (!r.loaded) r.error = path + ": no states";
      } else {
        r.error = episode.error();
      }
    }
  }
  std::string keyframes = c != nullptr ? c->keyframes : "";
  if (keyframes != r.keyframes_path) {
    r.keyframes_path = keyframes;
    r.keyframes_image = Image();
    if (!keyframes.empty()) {
      auto image = ReadPng(keyframes);
      if (image.ok()) r.keyframes_image = std::move(image).value();
    }
    r.keyframes_dirty = true;
  }
  // the export path follows the selection: a path typed for one candidate
  // must not receive another's video; the default lies in the run folder
  const std::string selected = c != nullptr ? c->dir : "";
  if (selected != r.export_for) {
    r.export_for = selected;
    r.export_confirm.clear();
    r.export_path = c == nullptr ? ""
                                 : (fs::path(state_.run.dir) /
                                    fmt::format("export_iter{:02d}_cand{:02d}.mp4", c->iteration,
                                                c->candidate))
                                       .string();
  }
}

void Workbench::UpdateJobs() {
  CodeEditorState& code = state_.code;
  JobState check = check_job_.state();
  if (check != code.check_state) {
    code.check_state = check;
    if (check == JobState::kDone || check == JobState::kFailed) {
      nlohmann::json result = check_job_.result();
      code.check_summary = result.value("summary", result.value("message", std::string("?")));
      code.check_notes = NotesFromCheck(result);
      if (check == JobState::kDone)
        code.check_notes.erase(
            std::remove_if(code.check_notes.begin(), code.check_notes.end(),
                           [](const CodeNote& n) { return n.severity != "warning"; }),
            code.check_notes.end());
    } else if (check == JobState::kRunning) {
      code.check_summary = "checking: screen, compile, smoke test...";
      code.check_notes.clear();
    }
    // Train as next candidate was waiting for this check
    if (train_after_check_ && (check == JobState::kDone || check == JobState::kFailed)) {
      const std::string edit = *train_after_check_;
      train_after_check_.reset();
      if (check == JobState::kDone && edit == checked_source_)
        SendEditedReward(edit);
      else
        code.notice = "not sent: the edited reward does not pass its check (" + code.check_summary +
                      "); fix it and Train again";
    }
  }
  RolloutState& r = state_.rollout;
  JobState exp = export_job_.state();
  if (exp != r.export_state) {
    r.export_state = exp;
    if (exp == JobState::kRunning)
      r.export_message = "rendering the video...";
    else if (exp != JobState::kIdle)
      r.export_message = export_job_.result().value("message", "");
  }
}

//-----------------------------------------------------------------------------
// [SECTION] actions
//-----------------------------------------------------------------------------

bool Workbench::Steer(Command command, const char* what) {
  if (state_.loop_running) {
    controller_.Send(std::move(command));
    return true;
  }
  if (!state_.following()) {
    state_.notice = std::string(what) +
                    ": no loop runs in this window and no process drives this run (read-only)";
    return false;
  }
  command.origin = "workbench, " + ThisProcessName();
  auto sent = RunStore(state_.run.dir).AppendCommand(std::move(command));
  if (!sent) {
    state_.notice = std::string(what) + ": cannot send: " + sent.error();
    return false;
  }
  SentCommand c;
  c.id = sent->id;
  c.type = sent->type;
  state_.sent.push_back(c);
  constexpr size_t kKeep = 20;
  if (state_.sent.size() > kKeep) state_.sent.erase(state_.sent.begin());
  return true;
}

void Workbench::AttachLive(const std::string& dir) {
  Open(dir);
  model_.SetLiveLog(controller_.log());
  attached_live_ = true;
}

void Workbench::StartRun(const UiAction& a) {
  SaveNewRunForm();
  std::string dir = a.path.empty() ? state_.new_run.run_dir : a.path;
  Status s = controller_.Start(dir, a.config, a.llm);
  if (!s.ok()) {
    state_.notice = "cannot start: " + s.error();
    return;
  }
  AttachLive(dir);
  state_.notice = "started " + dir;
  state_.request_tab = Panel::kPrompts;
  // a fresh default for the next run
  state_.new_run.run_dir = (fs::path(dir).parent_path() / ("gui-" + Timestamp() + "-2")).string();
}

void Workbench::ContinueRun(const std::string& dir) {
  Status s = controller_.Continue(dir);
  if (!s.ok()) {
    if (auto holder = RunLock::Holder(dir)) {
      // a second loop is refused; following the first one is what can be done
      if (model_.dir() != dir || !state_.run.loaded) Open(dir);
      state_.notice = fmt::format(
          "driven by pid {} on {}: following it here; Pause, Resume, Cancel and the edits go "
          "to it through the run's command file",
          holder->pid, holder->host.empty() ? "?" : holder->host);
      return;
    }
    state_.notice = "cannot continue: " + s.error();
    return;
  }
  AttachLive(dir);
}

void Workbench::SendEditedReward(const std::string& code) {
  Command c{CommandType::kReplaceReward};
  c.text = code;
  if (!Steer(std::move(c), "train edited reward")) return;
  queued_reward_ = code;
  queued_from_iteration_ =
      state_.run.iterations.empty() ? 0 : state_.run.iterations.back().index + 1;
  state_.code.notice = state_.loop_running
                           ? "queued: the loop trains it as candidate 0 of the next iteration"
                           : "sent to the driving process: it trains it as candidate 0 of the "
                             "next iteration once taken (see the tool bar)";
}

void Workbench::StartRewardCheck(const std::string& source) {
  checked_source_ = source;
  std::string robot = state_.run.config.robot;
  if (robot.empty()) {
    state_.notice = "check: open a run first (the check needs its robot)";
    return;
  }
  std::string dir = fmt::format("{}/check-{}", ScratchDir(), Timestamp());
  std::string program = options_.aro_program;
  if (!check_job_.Start("check reward", [source, robot, dir, program](const std::atomic<bool>&) {
        return CheckRewardWork(source, robot, dir, program);
      })) {
    state_.notice = "a check is already running";
  }
}

void Workbench::StartVideoExport(int iteration, int candidate, const std::string& out) {
  const CandidateView* c = state_.run.candidate(iteration, candidate);
  if (c == nullptr || c->episodes.empty()) {
    state_.notice = "export: this candidate has no recorded episode";
    return;
  }
  // ask before overwriting: the first Export onto an existing file says so,
  // the second one (same path) goes ahead
  RolloutState& r = state_.rollout;
  if (FileExists(out) && r.export_confirm != out) {
    r.export_confirm = out;
    r.export_message = out + " exists: Export again to overwrite it";
    return;
  }
  r.export_confirm.clear();
  std::string program = options_.aro_program, dir = c->dir;
  if (!export_job_.Start("export video", [program, dir, out](const std::atomic<bool>& stop) {
        return ExportVideoWork(program, dir, out, stop);
      })) {
    state_.notice = "an export is already running";
  }
}

void Workbench::Apply(const UiAction& a) {
  switch (a.type) {
    case ActionType::kStartRun:
      StartRun(a);
      return;
    case ActionType::kOpenRun:
      // a folder that is not a run leaves the open run where it is
      if (state_.run.loaded) {
        if (auto target = RunStore::Open(a.path); !target) {
          state_.notice = target.error() + "; still showing " + state_.run.dir;
          return;
        }
      }
      Open(a.path);
      return;
    case ActionType::kContinueRun:
      ContinueRun(a.path);
      return;
    case ActionType::kPause:
      if (Steer({CommandType::kPause}, "pause")) state_.pause_requested = true;
      return;
    case ActionType::kResume:
      Steer({CommandType::kResume}, "resume");
      return;
    case ActionType::kCancel:
      Steer({CommandType::kCancel}, "cancel");
      return;
    case ActionType::kStopAndQuit:
      if (controller_.running()) {
        controller_.RequestStop();
        state_.stopping = true;
      } else {
        state_.quit = true;
      }
      return;
    case ActionType::kCheckReward:
      StartRewardCheck(a.text);
      return;
    case ActionType::kTrainReward:
      // an edit is checked before it is sent: one that fails never reaches
      // the loop (it would fail the next iteration's candidate there)
      if (checked_source_ == a.text && state_.code.check_state == JobState::kDone) {
        SendEditedReward(a.text);
        return;
      }
      if (checked_source_ == a.text && state_.code.check_state == JobState::kFailed) {
        state_.code.notice = "not sent: the edited reward does not pass its check (" +
                             state_.code.check_summary + "); fix it and Train again";
        return;
      }
      if (state_.code.check_state == JobState::kRunning) {
        state_.code.notice = "a check is running: Train again once it passes";
        return;
      }
      train_after_check_ = a.text;
      StartRewardCheck(a.text);
      if (!check_job_.running()) {  // no run open, or no robot: StartRewardCheck said why
        train_after_check_.reset();
        return;
      }
      state_.code.notice = "checking the edit before sending it (screen, compile, smoke test)";
      return;
    case ActionType::kEditTask: {
      Command c{CommandType::kEditTask};
      c.text = a.text;
      if (!Steer(std::move(c), "edit task")) return;
      state_.notice = "task change queued for the next iteration";
      return;
    }
    case ActionType::kEditSuggestions: {
      Command c{CommandType::kEditSuggestions};
      c.lines = a.lines.empty() ? Lines(a.text) : a.lines;
      c.flag = a.flag;
      const bool clearing = c.lines.empty();
      if (!Steer(std::move(c), "edit suggestions")) return;
      state_.notice =
          clearing ? "clearing the pending suggestions (the list changes once the loop takes it)"
                   : "suggestions added to those pending for the next iteration "
                     "(listed under the steering controls once the loop takes them)";
      return;
    }
    case ActionType::kOverrideVerdict: {
      Command c{CommandType::kOverrideVerdict};
      c.flag = a.flag;
      if (!Steer(std::move(c), "override verdict")) return;
      verdicts_at_override_ = JudgedIterations(state_.run);
      state_.notice = a.flag ? "the next PE verdict will be overridden: accept"
                             : "the next PE verdict will be overridden: reject";
      return;
    }
    case ActionType::kExportVideo:
      StartVideoExport(a.iteration, a.candidate, a.path);
      return;
  }
}

}  // namespace aro
