// The workbench: its state, its panels, and the logic between them.
//
// Immediate mode, as Dear ImGui wants it: WorkbenchState holds everything
// the panels show and edit; each panel is a drawing function over it
// (DrawXxxPanel into the current window, ShowXxxWindow(state, p_open) as a
// window of its own). Panels never call the loop: buttons append UiActions
// to state.actions, which Workbench::Tick applies on the next frame, as
// MuJoCo's simulate applies pending GUI actions before it updates the scene.
// Panels need no GL: textures are ids the app fills in (0 draws a
// placeholder), so tests draw every panel in a headless ImGui frame.
//
// Frame order (GUI thread): Workbench::Tick (new events and files, job
// results, actions), ShowWorkbench(state), render. Nothing here blocks: the
// loop, the reward check and the video export run in jobs.
#ifndef ARO_UI_WORKBENCH_H_
#define ARO_UI_WORKBENCH_H_

#include <imgui.h>

#include <array>
#include <map>
#include <memory>
#include <optional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/llm/settings.h"
#include "core/loop/loop.h"
#include "core/report/plot_scale.h"
#include "core/report/text_diff.h"
#include "core/run/run_lock.h"
#include "core/sim/episode.h"
#include "core/video/image.h"
#include "ui/jobs.h"
#include "ui/loop_controller.h"
#include "ui/run_model.h"

namespace aro {

//-----------------------------------------------------------------------------
// state
//-----------------------------------------------------------------------------

enum class Panel { kNewRun, kPrompts, kCode, kTraining, kRollout, kVerdict, kLog, kCount };
constexpr int kPanelCount = static_cast<int>(Panel::kCount);
const char* PanelTitle(Panel panel);  // "New run"
const char* PanelSlug(Panel panel);   // "new_run" (screenshot file names)

enum class ActionType {
  kStartRun,     // config, llm, path
  kOpenRun,      // path
  kContinueRun,  // path: resume a stopped run in this process
  kPause,
  kResume,
  kCancel,
  kStopAndQuit,      // RequestStop, leave resumable, then close the window
  kCheckReward,      // text: the edited reward
  kTrainReward,      // text: the edited reward, as the next candidate
  kEditTask,         // text
  kEditSuggestions,  // lines
  kOverrideVerdict,  // flag: accept
  kExportVideo,      // iteration, candidate, path
};

struct UiAction {
  ActionType type = ActionType::kPause;
  std::string text;
  std::vector<std::string> lines;
  bool flag = false;
  int iteration = -1, candidate = -1;
  std::string path;
  RunConfig config;
  LlmSettings llm;
};

struct TextureRef {
  ImTextureID id = nullptr;  // null: nothing uploaded (headless)
  int width = 0, height = 0;
};

// The New run form edits a RunConfig (its defaults are `aro run`'s): a new
// run setting is a field there and, where the form offers it, one widget;
// the form is saved through RunConfig's JSON.
struct NewRunForm {
  std::vector<std::string> robots;  // RobotNames()
  int robot_index = 0;
  bool use_file = false;
  std::string mjcf_path;
  RunConfig config = InitialConfig();  // its robot is set from the choice above at Start
  LlmSettings llm;
  std::string run_dir;   // where Start creates the run
  std::string open_dir;  // Open / Continue
  static RunConfig InitialConfig() {
    RunConfig c;
    c.task = "Hop forward as fast as possible without falling.";
    return c;
  }
};

struct CodeEditorState {
  int tab = 0;  // 0 reward, 1 evaluation, 2 environment description
  bool show_diff = false;
  bool editing = false;
  std::string text;  // the edited reward
  int origin_iteration = -1, origin_candidate = -1;
  JobState check_state = JobState::kIdle;
  std::string check_summary;
  std::vector<CodeNote> check_notes;
  std::string notice;  // e.g. "queued for the next training"
  // diff cache: recomputed when the key changes
  std::string diff_key;
  std::vector<DiffLine> diff;
  int diff_against_iteration = -1, diff_against_candidate = -1;
};

struct RolloutState {
  int episode_index = 0;
  std::string loaded_path;  // the episode in `episode`
  RecordedEpisode episode;
  bool loaded = false;
  std::string error;
  bool playing = true;
  double cursor = 0;    // state index (fractional while playing)
  int speed_index = 2;  // into kRolloutSpeeds
  float azimuth = 90, elevation = -15, zoom = 1;
  bool camera_changed = true;
  int view_width = 640, view_height = 480;  // what the panel has room for
  TextureRef frame;                         // the rendered state (app)
  int frame_state = -1;                     // the state index shown in `frame`
  std::string renderer_status;
  std::string keyframes_path;  // loaded into keyframes_image
  Image keyframes_image;
  bool keyframes_dirty = false;  // the app uploads, then clears it
  TextureRef keyframes;
  std::string export_path;
  std::string export_for;      // the candidate export_path was made for ("dir")
  std::string export_confirm;  // an existing file the next Export overwrites
  JobState export_state = JobState::kIdle;
  std::string export_message;
};

constexpr float kRolloutSpeeds[] = {0.25f, 0.5f, 1.0f, 2.0f, 4.0f};

struct LogPanelState {
  ImGuiTextFilter filter;
  bool auto_scroll = true;
  bool show_events = true;
  struct Line {
    int level;  // spdlog level; -1 for loop events
    std::string text;
  };
  std::vector<Line> lines;
  uint64_t log_cursor = 0;
  size_t events_seen = 0;
  uint64_t events_generation = 0;
};

struct VerdictEdits {
  std::string task;
  std::string suggestions;  // one per line
  bool suggestions_replace = false;  // instead of the judge's, not after them
  int loaded_for = -2;      // iteration the fields were filled from
};

// a command this window sent through the run's command file, and what the
// loop said of it (its acknowledgement in events.jsonl)
struct SentCommand {
  enum class State { kSent, kTaken, kRefused };
  std::string id;
  CommandType type = CommandType::kPause;
  State state = State::kSent;
  std::string reason;  // why it was refused
  std::string Describe() const;  // "pause: sent", "task: refused (the task is empty)"
};

struct WorkbenchState {
  RunView run;
  int sel_iteration = -1, sel_candidate = -1;
  bool follow_latest = true;
  int prompt_index = -1;  // selected transcript entry (-1: latest)
  Panel tab = Panel::kNewRun;
  Panel request_tab = Panel::kCount;  // select this tab next frame
  bool pop_out[kPanelCount] = {};
  bool show_help = false;
  float left_width = 0;  // Iterations column (0: default), dragged by the splitter
  NewRunForm new_run;
  CodeEditorState code;
  RolloutState rollout;
  LogPanelState log;
  VerdictEdits edits;
  bool live = false;  // an in-process loop owns this run
  bool loop_running = false;
  // the process driving the open run when it is not this window's loop: the
  // window follows it and steers it through the run's command file
  std::optional<RunLockHolder> driver;
  std::vector<SentCommand> sent;  // oldest first, the last few
  bool pause_requested = false;
  bool stopping = false;         // Stop and keep resumable: waiting for the loop
  bool cancel_confirm = false;   // "Cancel run" asked: the confirmation is up
  bool close_requested = false;  // the window asked to close while running
  bool quit = false;             // the app should close now
  std::string notice;            // last error or hint, shown in the status bar
  std::vector<UiAction> actions;
  // screen rectangles {x0, y0, x1, y1} of the main buttons drawn this frame,
  // by name ("toolbar.pause", "cancel_dialog.confirm", ...): WindowStateJson
  // tells scripts and the GUI tests where to click
  std::map<std::string, std::array<float, 4>> buttons;
  // texts drawn this frame, by name ("toolbar.progress", "code.notes",
  // "tree.iter0.cand1", ...): what WindowStateJson says the window shows
  std::map<std::string, std::string> texts;
  ImFont* mono = nullptr;  // code font (null: ImGui's default)
  double now = 0;

  const IterationView* selected_iteration() const { return run.iteration(sel_iteration); }
  const CandidateView* selected_candidate() const {
    return run.candidate(sel_iteration, sel_candidate);
  }
  void Push(UiAction action) { actions.push_back(std::move(action)); }
  bool following() const { return driver.has_value(); }
  // pause, resume, cancel and the edits reach a loop: this window's, or the
  // driving process's through the command file
  bool steerable() const { return loop_running || following(); }
};

// Space: pause or resume the loop that can be steered; without one, a notice
// says why nothing happens.
void PressSpace(WorkbenchState& state);

//-----------------------------------------------------------------------------
// panels (drawing functions over the state; GUI thread, inside a frame)
//-----------------------------------------------------------------------------

// the whole workbench in one window filling the display: menu, tool bar,
// Iterations on the left, the other panels as tabs on the right
void ShowWorkbench(WorkbenchState& state);

void DrawToolbar(WorkbenchState& state);
void DrawNewRunPanel(WorkbenchState& state);
void DrawIterationsPanel(WorkbenchState& state);
void DrawPromptsPanel(WorkbenchState& state);
void DrawCodePanel(WorkbenchState& state);
void DrawTrainingPanel(WorkbenchState& state);
void DrawRolloutPanel(WorkbenchState& state);
void DrawVerdictPanel(WorkbenchState& state);
void DrawLogPanel(WorkbenchState& state);
void DrawPanel(Panel panel, WorkbenchState& state);

// each panel as a window of its own (View menu: pop out)
void ShowIterationsWindow(WorkbenchState& state, bool* p_open);
void ShowPanelWindow(Panel panel, WorkbenchState& state, bool* p_open);
void ShowHelpWindow(WorkbenchState& state, bool* p_open);

// Line plot of curves (x in env steps, or iterations with AxisUnit::kCount),
// hover values; the axes, ticks and label places come from
// core/report/plot_scale.h, as in the HTML report: tick labels in the margins,
// a light grid, and a legend when several lines share the plot.
void PlotCurves(const char* title, const std::vector<PlotLine>& lines, ImVec2 size,
                AxisUnit x_unit = AxisUnit::kSteps);

// What the window shows, for scripts and the tests that drive it: the panel,
// the notice, the run and its status, the selection, the open popups and
// menus by name, dialogs waiting for an answer. Call after a frame.
nlohmann::json WindowStateJson(const WorkbenchState& state);

// The state the Rollout panel's header describes: the rendered frame's once
// one is on screen (the renderer runs behind a playing cursor), else the
// cursor's.
int ShownState(const RolloutState& rollout, int cursor_state);

// The codepoints of `texts` that the text font (the first in the atlas) or
// `mono` has no glyph for, sorted: ImGui would draw them as '?'. Empty with
// no ImGui context.
std::vector<unsigned> MissingGlyphs(const std::vector<std::string>& texts, const ImFont* mono);

// The Verdict panel's table of reward terms during training: a header row
// (the term column, then each checkpoint's step), then a row per term with
// its mean per episode at each checkpoint, 4 significant digits ("-" where
// a term has no value).
std::vector<std::vector<std::string>> RewardTermRows(const RewardTermHistory& terms);

// The Iterations tree's label of a candidate; the run's best says so.
std::string CandidateLabel(const RunView& run, int iteration, int candidate);

// The reward editor's line numbers: the 1-based lines a field scrolled by
// `scroll_y` shows in `height` pixels, and where the first one sits below
// the field's top (in the field's frame padding).
struct VisibleLines {
  int first = 1, last = 0;  // last < first: none
  float offset_y = 0;
};
VisibleLines LinesInView(float scroll_y, float line_h, float height, int total);

// The log filter, "inc,-exc" (comma-separated, blanks trimmed, case-
// sensitive): a line passes when it contains no excluded term and, if there
// are included terms, at least one of them. Exclusions win wherever they
// stand (ImGuiTextFilter lets an earlier include win: "cand 1,-render" kept
// render lines).
bool LogLinePasses(const std::string& filter, const std::string& line);

//-----------------------------------------------------------------------------
// the logic between state, model, loop and jobs
//-----------------------------------------------------------------------------

struct WorkbenchOptions {
  // program for smoke tests and video export (empty: this executable)
  std::string aro_program;
  // where the reward check writes its files (empty: $TMPDIR/aro-gui-<pid>)
  std::string scratch_dir;
  double poll_s = 0.5;
  // where the New run form keeps its values between runs and sessions
  // (new_run.json; empty: nowhere)
  std::string config_dir;
};

class Workbench {
 public:
  explicit Workbench(WorkbenchOptions options = {});
  ~Workbench();

  // Opens a run directory: read-only if finished, followed if a batch
  // process is still writing it.
  void Open(const std::string& run_dir);
  // GUI thread, once per frame before drawing.
  void Tick(double now_s);

  WorkbenchState& state() { return state_; }
  LoopController& controller() { return controller_; }

 private:
  void Apply(const UiAction& action);
  // Apply's longer cases
  // sends `command` to this window's loop, else through the command file to
  // the process driving the run; false, with a notice, when neither exists
  bool Steer(Command command, const char* what);
  // the lock holder of the open run (at most every poll_s), and what became
  // of the commands sent to it
  void UpdateDriver(double now_s, bool same_run);
  void AttachLive(const std::string& dir);
  void StartRun(const UiAction& action);
  void ContinueRun(const std::string& dir);
  void StartRewardCheck(const std::string& source);
  void StartVideoExport(int iteration, int candidate, const std::string& out);
  void FollowSelection();
  void UpdateLog();
  void UpdateRollout();
  void UpdateJobs();
  std::string ScratchDir();

  void SaveNewRunForm() const;
  void LoadNewRunForm();

  WorkbenchOptions options_;
  WorkbenchState state_;
  RunModel model_;
  LoopController controller_;
  BackgroundJob check_job_;
  BackgroundJob export_job_;
  bool attached_live_ = false;
  double driver_checked_ = -1e300;
  // verdicts on disk when an override was queued (-1: none pending), so its
  // notice goes once the next verdict has used it
  int verdicts_at_override_ = -1;
  // the source the reward check ran on, and the edit waiting for that check
  // to pass before it is sent (Train as next candidate checks first)
  std::string checked_source_;
  std::optional<std::string> train_after_check_;
  // sends an edited reward that passed its check to the loop
  void SendEditedReward(const std::string& code);
  // the edited reward sent to the loop, until a candidate trains it
  std::string queued_reward_;
  int queued_from_iteration_ = 0;  // the first iteration that can train it
};

}  // namespace aro

#endif  // ARO_UI_WORKBENCH_H_
