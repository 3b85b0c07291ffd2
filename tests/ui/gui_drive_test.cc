// The real workbench under Xvfb, driven like a person with xdotool: clicks
// held about 150 ms, keys, the window's own dialogs. The window says what it
// shows through `aro gui --state-file` (WindowStateJson), which is also
// where it says its buttons are; run.json says what the loop did.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <string>
#include <thread>
#include <vector>

#include "core/common/fs.h"
#include "core/llm/transcript.h"
#include "core/loop/loop.h"
#include "core/run/run_store.h"
#include "tests/support/fixture_run.h"
#include "tests/support/test_support.h"
#include "tests/support/tiny_run.h"

namespace aro {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// Starts `argv` with extra environment; returns its pid.
pid_t Spawn(const std::vector<std::string>& argv, const std::vector<std::string>& env,
            const std::string& log) {
  pid_t pid = fork();
  if (pid == 0) {
    setpgid(0, 0);
    for (const std::string& e : env) putenv(const_cast<char*>(e.c_str()));
    FILE* out = freopen(log.c_str(), "w", stdout);
    (void)out;
    dup2(1, 2);
    std::vector<char*> args;
    for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    execvp(args[0], args.data());
    _exit(127);
  }
  return pid;
}

// One X display (Xvfb), the workbench on it, and xdotool to drive it.
class GuiSession {
 public:
  bool Start(const std::vector<std::string>& gui_args, std::string* why) {
    if (!fs::exists("/usr/bin/Xvfb") || !fs::exists("/usr/bin/xdotool")) {
      *why = "Xvfb or xdotool is missing (packages xvfb and xdotool are in scripts/packages.txt)";
      return false;
    }
    tmp_ = testing::MakeTempDir("aro_gui_drive");
    for (display_ = 70 + getpid() % 20; fs::exists("/tmp/.X11-unix/X" + std::to_string(display_)); ++display_) {
    }
    const std::string d = ":" + std::to_string(display_);
    xvfb_ = Spawn({"Xvfb", d, "-screen", "0", "1280x800x24", "-nolisten", "tcp"}, {}, tmp_ + "/xvfb.log");
    if (!WaitFor([&] { return fs::exists("/tmp/.X11-unix/X" + std::to_string(display_)); }, 20)) {
      *why = "Xvfb did not start";
      return false;
    }
    state_file_ = tmp_ + "/state.json";
    return Launch(gui_args, why);
  }
  // the window again on the same display and config folder, once the last
  // one has closed (a new session)
  bool Launch(const std::vector<std::string>& gui_args, std::string* why) {
    std::error_code ec;
    fs::remove(state_file_, ec);
    std::vector<std::string> argv = {testing::AroExecutable(), "gui"};
    argv.insert(argv.end(), gui_args.begin(), gui_args.end());
    argv.insert(argv.end(), {"--state-file", state_file_, "--width", "1280", "--height", "800"});
    gui_ = Spawn(argv, {"DISPLAY=:" + std::to_string(display_), "XDG_CONFIG_HOME=" + tmp_ + "/config"},
                 tmp_ + "/gui.log");
    if (!WaitFor([&] { return State().contains("panel"); }, 30)) {
      auto log = ReadFile(tmp_ + "/gui.log");
      *why = "the workbench wrote no state: " + (log.ok() ? *log : std::string());
      return false;
    }
    return true;
  }
  // the window drives `run`'s loop (`aro gui RUN --continue`), and it runs
  bool StartDriving(const std::string& run, std::string* why) {
    if (!Start({run, "--continue"}, why)) return false;
    if (StateSays([](const nlohmann::json& s) { return s.value("loop_running", false); }, 60)) return true;
    *why = "the window's loop did not start: " + State().dump();
    return false;
  }
  ~GuiSession() {
    if (gui_ > 0) {
      kill(-gui_, SIGKILL);
      waitpid(gui_, nullptr, 0);
    }
    // SIGTERM: Xvfb removes its socket and lock file on the way out
    if (xvfb_ > 0) {
      kill(xvfb_, SIGTERM);
      waitpid(xvfb_, nullptr, 0);
    }
    if (!tmp_.empty()) fs::remove_all(tmp_);
  }

  nlohmann::json State() const {
    auto j = ReadJson(state_file_);
    return j.ok() && j->is_object() ? *j : nlohmann::json::object();
  }
  static bool WaitFor(const std::function<bool()>& done, double seconds) {
    const auto end = Clock::now() + std::chrono::duration<double>(seconds);
    while (Clock::now() < end) {
      if (done()) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    return done();
  }
  bool StateSays(const std::function<bool(const nlohmann::json&)>& test, double seconds = 20) const {
    return WaitFor([&] { return test(State()); }, seconds);
  }
  int Xdotool(const std::string& args) const {
    const std::string cmd = "DISPLAY=:" + std::to_string(display_) + " xdotool " + args + " >/dev/null 2>&1";
    const int rc = std::system(cmd.c_str());
    if (std::getenv("ARO_GUI_DEBUG")) std::fprintf(stderr, "%s -> %d\n", cmd.c_str(), rc);
    return rc;
  }
  // a press held 150 ms and a release, as a person clicks
  void Click(float x, float y) const {
    // --sync waits for the pointer to move: not when it is there already
    // (xdotool then gives up after about 15 s)
    if (int(x) != pointer_x_ || int(y) != pointer_y_)
      Xdotool("mousemove --sync " + std::to_string(int(x)) + " " + std::to_string(int(y)));
    pointer_x_ = int(x);
    pointer_y_ = int(y);
    Xdotool("mousedown 1");
    std::this_thread::sleep_for(std::chrono::milliseconds(150));
    Xdotool("mouseup 1");
  }
  // the middle of a button the window reported
  bool ClickButton(const std::string& name, double wait_s = 20) const {
    if (!StateSays([&](const nlohmann::json& s) { return s["buttons"].contains(name); }, wait_s)) return false;
    // a dialog that just opened sizes itself over its first frames: take the
    // place once it holds still
    nlohmann::json box = State()["buttons"][name];
    for (int i = 0; i < 20; ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(300));
      nlohmann::json now = State()["buttons"].value(name, nlohmann::json());
      if (now == box) break;
      box = now;
    }
    if (!box.is_array()) return false;
    if (std::getenv("ARO_GUI_DEBUG")) std::fprintf(stderr, "click %s at %s\n", name.c_str(), box.dump().c_str());
    Click((box[0].get<float>() + box[2].get<float>()) / 2, (box[1].get<float>() + box[3].get<float>()) / 2);
    return true;
  }
  void Key(const std::string& key) const { Xdotool("key --delay 150 " + key); }
  // a chord with no delay: down and up within one frame
  void QuickKey(const std::string& key) const { Xdotool("key --delay 0 " + key); }
  // "--": a text that starts with '-' is no option of xdotool's
  void Type(const std::string& text) const { Xdotool("type --delay 20 -- '" + text + "'"); }
  // what the window drew under `name` this frame (WindowStateJson's texts)
  std::string Text(const std::string& name) const { return State()["texts"].value(name, std::string()); }
  // a screenshot of the window into build/screenshots/gui_NAME.png (the
  // window writes it when it next writes its state)
  bool Screenshot(const std::string& name) const {
    std::error_code ec;
    fs::create_directories(ARO_SCREENSHOT_DIR, ec);
    const std::string path = std::string(ARO_SCREENSHOT_DIR) + "/gui_" + name + ".png";
    fs::remove(path, ec);
    if (!WriteFileAtomic(state_file_ + ".shot", path).ok()) return false;
    return WaitFor([&] { return fs::exists(path) && !fs::exists(state_file_ + ".shot"); }, 10);
  }
  bool GuiExited(double seconds) {
    return WaitFor([&] { return waitpid(gui_, nullptr, WNOHANG) == gui_ ? (gui_ = -1, true) : gui_ < 0; }, seconds);
  }
  const std::string& tmp() const { return tmp_; }

 private:
  std::string tmp_, state_file_;
  int display_ = 0;
  pid_t xvfb_ = -1, gui_ = -1;
  mutable int pointer_x_ = -1, pointer_y_ = -1;
};

// A run folder with run.json only, whose single candidate trains far longer
// than the test: the loop is busy whenever the test acts.
std::string LongRun(const std::string& root) {
  const std::string dir = root + "/live";
  RunConfig c = testing::TinyRunConfig("hopper", "Stand still");
  c.steps = 500000;
  c.stop_after_successes = 0;  // still training whenever the test acts
  auto loop = AroLoop::Create(dir, c, testing::RulesLlm());
  EXPECT_TRUE(loop.ok()) << loop.error();
  return dir;
}

bool Has(const nlohmann::json& list, const std::string& text) {
  for (const auto& item : list)
    if (item.is_string() && item.get<std::string>().find(text) != std::string::npos) return true;
  return false;
}

// a finished run, read-only: Escape closes an open menu, and Space says why
// it does nothing instead of nothing
TEST(GuiDrive, EscapeClosesAMenuAndSpaceOnAReadOnlyRunSaysWhy) {
  const std::string root = testing::MakeTempDir("aro_gui_fixture");
  ASSERT_TRUE(testing::WriteFixtureRun(root + "/run").ok());
  GuiSession gui;
  std::string why;
  if (!gui.Start({root + "/run"}, &why)) GTEST_FAIL() << why;
  ASSERT_TRUE(gui.StateSays([](const nlohmann::json& s) { return !s.value("run", "").empty(); }));
  gui.Click(63, 10);  // the menu bar's "Run"
  ASSERT_TRUE(gui.StateSays([](const nlohmann::json& s) { return Has(s["popups"], "##Menu"); }))
      << gui.State().dump();
  gui.Key("Escape");
  EXPECT_TRUE(gui.StateSays([](const nlohmann::json& s) { return s["popups"].empty(); })) << gui.State().dump();
  gui.Key("space");
  EXPECT_TRUE(gui.StateSays([](const nlohmann::json& s) {
    return s.value("notice", "").find("Space pauses a loop this window drives") != std::string::npos;
  })) << gui.State().dump();
  fs::remove_all(root);
}

// Pause with the tool bar, then Cancel run: it asks first; confirmed, the
// loop ends at once (workers continued and stopped) and run.json says
// cancelled
TEST(GuiDrive, PauseThenCancelAsksAndEndsCancelled) {
  const std::string root = testing::MakeTempDir("aro_gui_live");
  const std::string run = LongRun(root);
  GuiSession gui;
  std::string why;
  if (!gui.StartDriving(run, &why)) GTEST_FAIL() << why;
  ASSERT_TRUE(gui.ClickButton("toolbar.pause"));
  ASSERT_TRUE(gui.StateSays([](const nlohmann::json& s) { return s.value("paused", false); }, 60))
      << gui.State().dump();
  ASSERT_TRUE(gui.ClickButton("toolbar.cancel"));
  ASSERT_TRUE(gui.StateSays([](const nlohmann::json& s) { return s.value("cancel_confirm", false); }));
  EXPECT_TRUE(gui.State().value("loop_running", false)) << "asking must not cancel";
  const auto asked = Clock::now();
  ASSERT_TRUE(gui.ClickButton("cancel_dialog.confirm"));
  EXPECT_TRUE(gui.StateSays([](const nlohmann::json& s) { return !s.value("loop_running", true); }, 30))
      << gui.State().dump();
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - asked).count(), 15.0);
  EXPECT_EQ(RunStore(run).ReadRun()->status, RunStatus::kCancelled);
  fs::remove_all(root);
}

// Paused, then Ctrl+Q: the window asks; "Stop and keep resumable" returns
// within seconds (the paused worker is continued and checkpoints) and the run
// is stopped, resumable
TEST(GuiDrive, QuitWhilePausedStopsPromptlyAndStaysResumable) {
  const std::string root = testing::MakeTempDir("aro_gui_live");
  const std::string run = LongRun(root);
  GuiSession gui;
  std::string why;
  if (!gui.StartDriving(run, &why)) GTEST_FAIL() << why;
  // training has begun before the pause, so there is a worker to stop
  ASSERT_TRUE(GuiSession::WaitFor([&] { return fs::exists(RunStore(run).paths().train_dir(0, 0) + "/train.jsonl"); }, 60));
  gui.Key("space");
  ASSERT_TRUE(gui.StateSays([](const nlohmann::json& s) { return s.value("paused", false); }, 60))
      << gui.State().dump();
  gui.Key("ctrl+q");
  ASSERT_TRUE(gui.StateSays([](const nlohmann::json& s) { return s.value("close_requested", false); }));
  const auto asked = Clock::now();
  ASSERT_TRUE(gui.ClickButton("close_dialog.stop"));
  EXPECT_TRUE(gui.GuiExited(30)) << "the window did not close";
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - asked).count(), 15.0);
  EXPECT_EQ(RunStore(run).ReadRun()->status, RunStatus::kStopped);
  EXPECT_EQ(RunStore(run).ReadCandidate(0, 0).status, CandidateStatus::kInterrupted);
  fs::remove_all(root);
}

// A run a batch process drives, opened in the window: it says who drives it,
// Space pauses the batch loop through the command file (taken, and the
// loop's pause shows), Space again resumes it
TEST(GuiDrive, SpaceSteersABatchRunTheWindowFollows) {
  const std::string root = testing::MakeTempDir("aro_gui_follow");
  const std::string run = root + "/batch";
  const pid_t batch = Spawn({testing::AroExecutable(), "run", "--no-gui", "--robot", "hopper", "--task", "Stand still",
                             "--iterations", "1", "--candidates", "1", "--jobs", "1", "--steps", "500000",
                             "--eval-episodes", "1", "--sac", "hidden_size=32", "--stop-after-successes", "0",
                             "--out", run},
                            {}, root + "/batch.log");
  ASSERT_TRUE(GuiSession::WaitFor([&] { return fs::exists(RunStore(run).paths().train_dir(0, 0) + "/train.jsonl"); }, 90))
      << "the batch run did not start training";
  GuiSession gui;
  std::string why;
  if (!gui.Start({run}, &why)) GTEST_FAIL() << why;
  ASSERT_TRUE(gui.StateSays([&](const nlohmann::json& s) {
    return s.value("driven_by", "").find("pid " + std::to_string(batch)) != std::string::npos;
  })) << gui.State().dump();
  gui.Key("space");
  EXPECT_TRUE(gui.StateSays([](const nlohmann::json& s) { return Has(s["sent"], "pause: taken"); }, 30))
      << gui.State().dump();
  EXPECT_TRUE(gui.StateSays([](const nlohmann::json& s) { return s.value("paused", false); }, 30))
      << gui.State().dump();
  gui.Key("space");
  EXPECT_TRUE(gui.StateSays([](const nlohmann::json& s) { return Has(s["sent"], "resume: taken"); }, 30))
      << gui.State().dump();
  EXPECT_TRUE(gui.StateSays([](const nlohmann::json& s) { return !s.value("paused", true); }, 30));
  kill(batch, SIGINT);
  waitpid(batch, nullptr, 0);
  fs::remove_all(root);
}

// Steering in the window: Reject next verdict, Set suggestions and an edited
// reward (Train as next candidate) while iteration 0 trains, paused;
// iteration 1 gets the typed suggestion after the judge's and trains the
// edit as its candidate 0, and the messages follow what happened: paused
// shows "paused" where the rate was, the override notice gives way once the
// verdict used it (a reject of a verdict that was "not satisfied" anyway is
// no override), the editor's "queued" gives way to where the edit trains
TEST(GuiDrive, SuggestionsAVerdictOverrideAndAnEditTypedInTheWindowReachTheNextIteration) {
  const std::string root = testing::MakeTempDir("aro_gui_steer");
  const std::string run = root + "/live";
  RunConfig c = testing::TinyRunConfig("hopper", "Move forward");
  c.iterations = 2;
  c.steps = 6000;
  ASSERT_TRUE(AroLoop::Create(run, c, testing::RulesLlm()).ok());
  GuiSession gui;
  std::string why;
  if (!gui.StartDriving(run, &why)) GTEST_FAIL() << why;
  // paused while iteration 0 trains, so the edits land before iteration 1
  ASSERT_TRUE(gui.StateSays([](const nlohmann::json& s) { return s["texts"].contains("toolbar.progress"); }, 60))
      << "no training progress in the tool bar: " << gui.State().dump();
  gui.Key("space");
  ASSERT_TRUE(gui.StateSays([](const nlohmann::json& s) { return s.value("paused", false); }, 60));
  ASSERT_FALSE(fs::exists(RunStore(run).paths().iter(1))) << "iteration 0 ended before the pause";
  EXPECT_TRUE(gui.StateSays([](const nlohmann::json& s) {
    const std::string progress = s["texts"].value("toolbar.progress", "");
    return progress.find(", paused") != std::string::npos && progress.find("/s") == std::string::npos;
  })) << "a paused run shows a rate: " << gui.State()["texts"].dump(1);
  gui.Key("ctrl+4");  // Training: "paused" where the rate was
  EXPECT_TRUE(gui.StateSays([](const nlohmann::json& s) { return s["texts"].value("training.rate", "") == "paused"; }))
      << gui.State()["texts"].dump(1);

  // the reward, edited: first broken, which Train as next candidate checks
  // and refuses to send; then a comment line on top, trained as the next
  // candidate
  gui.Key("ctrl+3");
  ASSERT_TRUE(gui.ClickButton("code.edit"));
  ASSERT_TRUE(gui.ClickButton("code.editor"));
  gui.Key("ctrl+Home");
  gui.Type("int broken_edit = 1 +;");
  gui.Key("Return");
  ASSERT_TRUE(gui.ClickButton("code.train"));
  ASSERT_TRUE(gui.StateSays(
      [](const nlohmann::json& s) {
        return s["texts"]
                   .value("code.notice", "")
                   .find(
                       "not sent: the edited reward does not pass its "
                       "check (FAILED at compile") != std::string::npos;
      },
      60))
      << gui.State()["texts"].dump(1);
  ASSERT_TRUE(gui.ClickButton("code.editor"));
  gui.Key("ctrl+Home");
  gui.Key("shift+End");
  gui.Key("Delete");
  gui.Type("// WINDOW-EDIT");
  ASSERT_TRUE(gui.ClickButton("code.train"));
  ASSERT_TRUE(gui.StateSays(
      [](const nlohmann::json& s) {
        return s["texts"].value("code.notice", "").find("queued") != std::string::npos;
      },
      60))
      << gui.State()["texts"].dump(1);
  gui.Key("ctrl+6");  // the Verdict panel
  ASSERT_TRUE(gui.ClickButton("verdict.reject"));
  ASSERT_TRUE(gui.StateSays([](const nlohmann::json& s) {
    return s.value("notice", "").find("will be overridden: reject") != std::string::npos;
  })) << gui.State().dump();
  ASSERT_TRUE(gui.ClickButton("verdict.suggestions"));
  gui.Key("ctrl+a");
  gui.Xdotool("type --delay 20 'WINDOW-HINT keep the torso upright'");
  ASSERT_TRUE(gui.ClickButton("verdict.set_suggestions"));
  ASSERT_TRUE(gui.StateSays([](const nlohmann::json& s) {
    return s["texts"].value("verdict.pending", "") == "WINDOW-HINT keep the torso upright";
  })) << gui.State().dump();
  // a second thought is added to the first, not in its place
  ASSERT_TRUE(gui.ClickButton("verdict.suggestions"));
  gui.Key("ctrl+a");
  gui.Xdotool("type --delay 20 'WINDOW-HINT-2 land softly'");
  ASSERT_TRUE(gui.ClickButton("verdict.set_suggestions"));
  ASSERT_TRUE(gui.StateSays([](const nlohmann::json& s) {
    return s["texts"].value("verdict.pending", "") ==
           "WINDOW-HINT keep the torso upright\nWINDOW-HINT-2 land softly";
  })) << gui.State()["texts"].dump(1);
  gui.Key("space");  // resume
  ASSERT_TRUE(gui.StateSays([](const nlohmann::json& s) { return !s.value("loop_running", true); }, 180))
      << gui.State().dump();
  RunStore store(run);
  ASSERT_TRUE(store.ReadSuggestions(0).has_value());
  EXPECT_TRUE(store.ReadSuggestions(0)->user.empty());
  auto next = store.ReadSuggestions(1);
  ASSERT_TRUE(next.has_value()) << "iteration 1 did not start";
  EXPECT_EQ(next->user, (std::vector<std::string>{"WINDOW-HINT keep the torso upright",
                                                  "WINDOW-HINT-2 land softly"}));
  EXPECT_EQ(next->used.back(), "WINDOW-HINT-2 land softly");
  EXPECT_FALSE(gui.State()["texts"].contains("verdict.pending"))
      << "taken, but still listed as pending";
  EXPECT_FALSE(store.ReadVerdict(0)->satisfied);
  EXPECT_EQ(gui.State().value("notice", "").find("will be overridden"), std::string::npos)
      << "the override notice outlived the override";
  // the rules judge finds 6000 steps of hopper training not satisfying: the
  // reject changed nothing, and nothing says it was overridden
  EXPECT_FALSE(store.ReadVerdict(0)->overridden);
  EXPECT_EQ(gui.State().value("notice", "").find("overridden"), std::string::npos) << gui.State()["notice"];
  EXPECT_EQ(gui.Text("tree.iter0"), "not satisfied");
  auto edited = store.ReadAccepted(CodeKind::kReward, 1, 0);
  ASSERT_TRUE(edited.has_value());
  EXPECT_NE(edited->code.find("// WINDOW-EDIT"), std::string::npos) << edited->code;
  gui.Key("ctrl+3");  // the editor, still open, says where the edit trained
  EXPECT_TRUE(gui.StateSays([](const nlohmann::json& s) {
    return s["texts"].value("code.notice", "") == "your reward trains as iteration 1, candidate 0";
  })) << gui.State()["texts"].dump(1);
  fs::remove_all(root);
}

// Opening a folder that is no run keeps the open run and says so; the export
// path follows the selected candidate into the run folder
TEST(GuiDrive, ANonRunFolderKeepsTheRunAndTheExportPathFollowsTheSelection) {
  const std::string root = testing::MakeTempDir("aro_gui_open");
  const std::string run = root + "/run";
  ASSERT_TRUE(testing::WriteFixtureRun(run).ok());
  GuiSession gui;
  std::string why;
  if (!gui.Start({run}, &why)) GTEST_FAIL() << why;
  ASSERT_TRUE(gui.StateSays([](const nlohmann::json& s) { return !s.value("run", "").empty(); }));
  gui.Key("ctrl+1");  // New run, with the Open field
  ASSERT_TRUE(gui.ClickButton("new_run.open_path"));
  gui.Xdotool("type --delay 20 '" + root + "'");
  ASSERT_TRUE(gui.ClickButton("new_run.open"));
  EXPECT_TRUE(gui.StateSays([&](const nlohmann::json& s) {
    return s.value("notice", "").find("still showing " + run) != std::string::npos && s.value("run", "") == run;
  })) << gui.State().dump();

  gui.Key("ctrl+5");  // Rollout
  ASSERT_TRUE(gui.ClickButton("tree.iter0.cand0"));
  EXPECT_TRUE(gui.StateSays([&](const nlohmann::json& s) {
    return s.value("export_path", "") == run + "/export_iter00_cand00.mp4";
  })) << gui.State().dump();
  ASSERT_TRUE(gui.ClickButton("tree.iter1.cand0"));
  EXPECT_TRUE(gui.StateSays([&](const nlohmann::json& s) {
    return s.value("export_path", "") == run + "/export_iter01_cand00.mp4";
  })) << gui.State().dump();
  fs::remove_all(root);
}


// appends loop events to a run's events.jsonl (as its loop would)
void AppendEvents(const RunStore& store, std::vector<Event> events) {
  uint64_t seq = store.ReadEvents().size();
  for (Event& e : events) {
    e.seq = ++seq;
    e.time = 2.0 + seq;
    ASSERT_TRUE(store.AppendEvent(e).ok());
  }
}

Event StageEvent(int iteration, int candidate, const std::string& stage) {
  Event e;
  e.type = EventType::kStageStarted;
  e.iteration = iteration;
  e.candidate = candidate;
  e.stage = stage;
  return e;
}

// The Log panel's filter typed as a person types it: "cand 1,-render" shows
// candidate 1's lines but none about rendering, and so does the exclusion
// typed first. The panel is chosen with xdotool's own short tap of Ctrl+7,
// shorter than a frame (ImGui 1.86 would miss it without the app's key latch).
TEST(GuiDrive, TheLogFilterTypedInTheWindowHidesExcludedLinesWhereverTheyStand) {
  const std::string root = testing::MakeTempDir("aro_gui_log");
  const std::string run = root + "/run";
  ASSERT_TRUE(testing::WriteFixtureRun(run).ok());
  AppendEvents(RunStore(run), {StageEvent(1, 0, "train"), StageEvent(1, 0, "render"), StageEvent(1, 1, "train"),
                               StageEvent(1, 1, "render")});
  GuiSession gui;
  std::string why;
  if (!gui.Start({run}, &why)) GTEST_FAIL() << why;
  ASSERT_TRUE(gui.StateSays([](const nlohmann::json& s) { return !s.value("run", "").empty(); }));
  for (const char* key : {"ctrl+3", "ctrl+7"}) {
    gui.QuickKey(key);
    const std::string panel = key == std::string("ctrl+3") ? "code" : "log";
    EXPECT_TRUE(gui.StateSays([&](const nlohmann::json& s) { return s.value("panel", "") == panel; }, 5))
        << key << " was lost: " << gui.State()["panel"];
  }
  ASSERT_TRUE(gui.StateSays([](const nlohmann::json& s) { return s.value("panel", "") == "log"; }));
  auto shows_cand1_without_render = [](const nlohmann::json& s) {
    const nlohmann::json& lines = s["log_lines"];
    return Has(lines, "stage_started it 1 cand 1 train") && !Has(lines, "render") && !Has(lines, "cand 0");
  };
  for (const std::string filter : {"cand 1,-render", "-render,cand 1"}) {
    ASSERT_TRUE(gui.ClickButton("log.filter"));
    gui.Key("ctrl+a");
    gui.Type(filter);
    EXPECT_TRUE(gui.StateSays([&](const nlohmann::json& s) { return s.value("log_filter", "") == filter; }))
        << "the typed filter did not arrive: " << gui.State()["log_filter"];
    EXPECT_TRUE(gui.StateSays(shows_cand1_without_render)) << filter << ": " << gui.State()["log_lines"].dump(1);
  }
  // a plain exclusion keeps everything else, candidate 0's training included
  ASSERT_TRUE(gui.ClickButton("log.filter"));
  gui.Key("ctrl+a");
  gui.Type("-render");
  EXPECT_TRUE(gui.StateSays([](const nlohmann::json& s) {
    return Has(s["log_lines"], "it 1 cand 0 train") && Has(s["log_lines"], "it 1 cand 1 train") &&
           !Has(s["log_lines"], "render");
  })) << gui.State()["log_lines"].dump(1);
  fs::remove_all(root);
}

// A run whose compile log quotes as GCC does in a UTF-8 locale (U+2018 and
// U+2019, as runs from before the compiler ran with LC_ALL=C have them): the
// Code panel and the Log show the quotes, every glyph on screen is in the
// fonts (none drawn as '?'). The editor numbers its lines, and a broken edit
// checked with Ctrl+R shows the compiler's message whole in the strip under
// it. The help window (F1) is opaque over the panel, and the tree marks the
// run's best candidate.
TEST(GuiDrive, CompilerQuotesLineNumbersAndWholeMessagesInTheCodePanel) {
  const std::string root = testing::MakeTempDir("aro_gui_code");
  const std::string run = root + "/run";
  ASSERT_TRUE(testing::WriteFixtureRun(run).ok());
  RunStore store(run);
  const std::string quoted = "expected \u2018;\u2019 before \u2018}\u2019 token";
  const std::string failed_dir = store.AttemptDir(CodeKind::kReward, 0, 1, 0);
  auto check = ReadJson(failed_dir + "/check.json");
  ASSERT_TRUE(check.ok());
  (*check)["message"] = "reward.cpp:5:24: error: " + quoted;
  (*check)["diagnostics"][0]["text"] = quoted;
  ASSERT_TRUE(WriteJsonAtomic(failed_dir + "/check.json", *check).ok());
  Event checked;
  checked.type = EventType::kCodeChecked;
  checked.iteration = 0;
  checked.candidate = 1;
  checked.stage = "rfg";
  checked.text = "compile: reward.cpp:5:24: error: " + quoted;
  AppendEvents(store, {checked});
  // the repair prompt that quotes it, the iteration's latest exchange
  TranscriptEntry repair;
  repair.tag = RequestTag{LlmModule::kRfg, 0, 1, 2, 0};
  repair.provider = "rules";
  repair.messages = nlohmann::json::array({{{"role", "user"}, {"content", "Your code failed to compile: " + quoted}}});
  repair.reply = "Fixed: the \u2018;\u2019 after r.add(\u201chealthy\u201d, 1.0) \u2014 see below.";
  ASSERT_TRUE(TranscriptWriter(store.paths().transcript()).Append(repair).ok());
  ASSERT_TRUE(store.WriteBest({store.SummarizeIteration(0, 2)}).ok());

  GuiSession gui;
  std::string why;
  if (!gui.Start({run}, &why)) GTEST_FAIL() << why;
  ASSERT_TRUE(gui.StateSays([](const nlohmann::json& s) { return !s.value("run", "").empty(); }));
  EXPECT_TRUE(gui.StateSays([](const nlohmann::json& s) {
    return s["texts"].value("tree.iter0.cand0", "").find("best") != std::string::npos &&
           s["texts"].value("tree.iter0.cand1", "").find("best") == std::string::npos;
  })) << gui.State()["texts"].dump(1);
  ASSERT_TRUE(gui.ClickButton("tree.iter0.cand1"));
  gui.Key("ctrl+3");
  EXPECT_TRUE(gui.StateSays([&](const nlohmann::json& s) {
    return s["texts"].value("code.notes", "").find(quoted) != std::string::npos &&
           s["texts"].value("code.check_message", "").find(quoted) != std::string::npos;
  })) << gui.State()["texts"].dump(1);
  EXPECT_TRUE(gui.State()["glyphs_missing"].empty()) << gui.State()["glyphs_missing"];
  EXPECT_TRUE(gui.Screenshot("code_quotes"));
  gui.Key("ctrl+2");
  EXPECT_TRUE(gui.StateSays([&](const nlohmann::json& s) {
    return s["texts"].value("prompts.messages", "").find(quoted) != std::string::npos &&
           s["texts"].value("prompts.reply", "").find("\u2014") != std::string::npos;
  })) << gui.State()["texts"].dump(1);
  EXPECT_TRUE(gui.State()["glyphs_missing"].empty()) << gui.State()["glyphs_missing"];
  gui.Key("ctrl+7");
  EXPECT_TRUE(gui.StateSays([&](const nlohmann::json& s) { return Has(s["log_lines"], quoted); }));
  EXPECT_TRUE(gui.State()["glyphs_missing"].empty()) << gui.State()["glyphs_missing"];

  // the editor: line numbers from 1, a broken line added at the end, Ctrl+R
  ASSERT_TRUE(gui.ClickButton("tree.iter0.cand0"));
  gui.Key("ctrl+3");
  ASSERT_TRUE(gui.ClickButton("code.edit"));
  ASSERT_TRUE(gui.StateSays([](const nlohmann::json& s) { return s["texts"].contains("editor.lines"); }))
      << gui.State()["texts"].dump(1);
  const std::string lines = gui.Text("editor.lines");
  EXPECT_EQ(lines.substr(0, 2), "1-") << lines;
  EXPECT_GE(std::stoi(lines.substr(2)), 6) << "the gutter numbers the reward's lines: " << lines;
  ASSERT_TRUE(gui.ClickButton("code.editor"));
  gui.Key("ctrl+End");
  gui.Type("int broken_total = 1 +;");
  gui.Key("ctrl+r");
  const std::string message = "expected primary-expression before ';' token";
  EXPECT_TRUE(gui.StateSays([&](const nlohmann::json& s) {
    return s["texts"].value("editor.check_notes", "").find(message) != std::string::npos;
  }, 60)) << gui.State()["texts"].dump(1);
  const nlohmann::json strip = gui.State()["buttons"].value("editor.check_notes", nlohmann::json());
  ASSERT_TRUE(strip.is_array());
  EXPECT_LE(strip[2].get<float>(), 1280.0f) << "the diagnostics strip runs off the window";
  EXPECT_TRUE(gui.State()["glyphs_missing"].empty()) << gui.State()["glyphs_missing"];
  EXPECT_TRUE(gui.Screenshot("editor_check"));
  // frames later, so the strip has measured its content
  EXPECT_FALSE(gui.State()["texts"].contains("editor.check_notes_scroll")) << "one note does not fit its strip";

  gui.Key("F1");
  EXPECT_TRUE(gui.StateSays([](const nlohmann::json& s) {
    return s.value("help", false) && s["buttons"].contains("help.window");
  })) << gui.State().dump();
  EXPECT_EQ(gui.State().value("window_bg_alpha", 0.0), 1.0) << "the help window lets the panel show through";
  EXPECT_EQ(gui.State().value("popup_bg_alpha", 0.0), 1.0);
  EXPECT_TRUE(gui.Screenshot("help_over_code"));
  fs::remove_all(root);
}

// The Verdict panel's reward terms during training, opened with a click: a
// table of terms by checkpoint, not JSON; the candidate's physics facts
// beside its metrics.
TEST(GuiDrive, RewardTermsDuringTrainingAreATable) {
  const std::string root = testing::MakeTempDir("aro_gui_terms");
  const std::string run = root + "/run";
  ASSERT_TRUE(testing::WriteFixtureRun(run).ok());
  RunStore store(run);
  MetricsRecord m = *store.ReadMetrics(0, 0);
  m.reward_terms.terms["healthy"] = {0.98765432109876543, 123456.789012345};
  PhysicsFacts facts;
  facts.episodes = 10;
  facts.root_body = "torso";
  facts.upside_down_fraction = 0.83;
  facts.fallen_episodes = 9;
  facts.mean_fall_time_s = 1.5;
  facts.foot_contact_fraction["foot"] = 0.4;
  m.physics_facts = facts;
  ASSERT_TRUE(store.WriteMetrics(0, 0, m).ok());
  GuiSession gui;
  std::string why;
  if (!gui.Start({run}, &why)) GTEST_FAIL() << why;
  ASSERT_TRUE(gui.ClickButton("tree.iter0.cand0"));
  gui.Key("ctrl+6");
  // the physics facts beside the metrics
  EXPECT_TRUE(gui.StateSays([](const nlohmann::json& s) {
    const std::string facts = s["texts"].value("verdict.physics_facts", "");
    return facts.find("upside down (over 120 deg) 83%") != std::string::npos &&
           facts.find("falls: 9 of 10 episodes") != std::string::npos &&
           facts.find("foot on the ground 40%") != std::string::npos;
  })) << gui.State()["texts"].dump(1);
  EXPECT_TRUE(gui.Screenshot("verdict_physics_facts"));
  ASSERT_TRUE(gui.ClickButton("verdict.reward_terms"));
  EXPECT_TRUE(gui.StateSays([](const nlohmann::json& s) {
    return s["texts"].value("verdict.reward_terms", "") == "forward | 1 | 2\nhealthy | 0.9877 | 1.235e+05";
  })) << gui.State()["texts"].dump(1);
  fs::remove_all(root);
}

// New run: a folder that is no run, opened with none open, says so; the
// message goes once a run is opened. A task typed into the form is still
// there in the next session.
TEST(GuiDrive, ANoRunMessageGoesWithTheNextRunAndTheFormKeepsATypedTask) {
  const std::string root = testing::MakeTempDir("aro_gui_newrun");
  const std::string run = root + "/run";
  ASSERT_TRUE(testing::WriteFixtureRun(run).ok());
  GuiSession gui;
  std::string why;
  if (!gui.Start({}, &why)) GTEST_FAIL() << why;
  gui.Key("ctrl+1");
  ASSERT_TRUE(gui.ClickButton("new_run.open_path"));
  gui.Type(root);
  ASSERT_TRUE(gui.ClickButton("new_run.open"));
  EXPECT_TRUE(gui.StateSays([](const nlohmann::json& s) {
    return s.value("notice", "").find("no readable run.json") != std::string::npos;
  })) << gui.State().dump();
  ASSERT_TRUE(gui.ClickButton("new_run.open_path"));
  gui.Key("ctrl+a");
  gui.Type(run);
  ASSERT_TRUE(gui.ClickButton("new_run.open"));
  EXPECT_TRUE(gui.StateSays([&](const nlohmann::json& s) {
    return s.value("run", "") == run && s.value("notice", "x").empty();
  })) << gui.State().dump();

  gui.Key("ctrl+1");
  ASSERT_TRUE(gui.ClickButton("new_run.task"));
  gui.Key("ctrl+a");
  gui.Type("WINDOW-TASK hop backward");
  ASSERT_TRUE(gui.StateSays([](const nlohmann::json& s) {
    return s["new_run"].value("task", "") == "WINDOW-TASK hop backward";
  })) << gui.State()["new_run"];
  gui.Key("ctrl+q");
  ASSERT_TRUE(gui.GuiExited(15));
  if (!gui.Launch({}, &why)) GTEST_FAIL() << why;
  EXPECT_EQ(gui.State()["new_run"].value("task", ""), "WINDOW-TASK hop backward");
  fs::remove_all(root);
}
}  // namespace
}  // namespace aro
