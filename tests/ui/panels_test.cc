// Every panel drawn in a headless ImGui frame (no display, no GL) from the
// fixture run.
//
// How an ImGui assertion fails the test: Debian's libimgui.a is compiled
// with assertions on (it calls __assert_fail), and this test is compiled
// with -UNDEBUG so the IM_ASSERTs inlined from imgui.h stay on too. A
// mismatched Begin/End, a bad ID stack or a broken table aborts the
// process, which gtest reports as a failure. After each frame the test also
// checks that the window and ID stacks are back to empty.
#include <gtest/gtest.h>
#include <imgui.h>
#include <imgui_internal.h>

#include <cmath>
#include <filesystem>
#include <set>

#include "tests/support/test_support.h"
#include "tests/support/fixture_run.h"
#include "ui/app.h"
#include "ui/workbench.h"

namespace aro {
namespace {

// an ImGui context as a headless frame needs it: display size, no ini file,
// a built font atlas (no GL)
void CreateHeadlessContext() {
  ImGui::CreateContext();
  ImGuiIO& io = ImGui::GetIO();
  io.DisplaySize = ImVec2(1280, 800);
  io.IniFilename = nullptr;
  io.DeltaTime = 1.0f / 60.0f;
  unsigned char* pixels = nullptr;
  int w = 0, h = 0;
  io.Fonts->GetTexDataAsRGBA32(&pixels, &w, &h);
  io.Fonts->SetTexID(reinterpret_cast<ImTextureID>(1));
}

class HeadlessFrameTest : public ::testing::Test {
 protected:
  void SetUp() override {
    CreateHeadlessContext();
    dir_ = testing::MakeTempDir("aro_ui_panels");
    run_ = dir_ + "/run";
    Status s = testing::WriteFixtureRun(run_);
    ASSERT_TRUE(s.ok()) << s.error();
  }
  void TearDown() override {
    ImGui::DestroyContext();
    std::filesystem::remove_all(dir_);
  }

  // one frame: tick, draw everything, render; returns the vertex count
  int Frame(Workbench& bench, double t) {
    bench.Tick(t);
    ImGui::NewFrame();
    ShowWorkbench(bench.state());
    ImGui::Render();
    ImGuiContext& g = *ImGui::GetCurrentContext();
    EXPECT_EQ(g.CurrentWindowStack.Size, 0);
    EXPECT_EQ(g.BeginPopupStack.Size, 0);
    ImDrawData* data = ImGui::GetDrawData();
    EXPECT_TRUE(data != nullptr && data->Valid);
    return data != nullptr ? data->TotalVtxCount : 0;
  }

  std::string dir_, run_;
};

TEST_F(HeadlessFrameTest, DrawsEveryPanelFromTheFixtureRun) {
  WorkbenchOptions options;
  options.scratch_dir = dir_ + "/scratch";
  Workbench bench(options);
  bench.Open(run_);
  WorkbenchState& s = bench.state();
  ASSERT_TRUE(s.run.loaded) << s.run.error;
  // the newest iteration is selected first
  double t = 0;
  Frame(bench, t);
  EXPECT_EQ(s.sel_iteration, 1);
  // then the evaluated candidate with an episode
  s.follow_latest = false;
  s.sel_iteration = 0;
  s.sel_candidate = 0;
  std::set<int> sizes;
  for (int i = 0; i < kPanelCount; ++i) {
    Panel p = static_cast<Panel>(i);
    s.request_tab = p;
    int vertices = 0;
    for (int f = 0; f < 3; ++f) vertices = Frame(bench, t += 0.016);
    EXPECT_EQ(s.tab, p) << PanelTitle(p);
    EXPECT_GT(vertices, 1000) << PanelTitle(p);
    sizes.insert(vertices);
  }
  // every panel drew something of its own
  EXPECT_EQ(sizes.size(), static_cast<size_t>(kPanelCount));
  EXPECT_TRUE(s.rollout.loaded) << s.rollout.error;
  EXPECT_EQ(s.rollout.episode.length(), 50);
  EXPECT_EQ(s.rollout.keyframes_image.width, 480);
  EXPECT_GT(s.rollout.cursor, 0);  // playing
}

TEST_F(HeadlessFrameTest, DrawsVariantsPopOutsAndHelp) {
  Workbench bench;
  bench.Open(run_);
  WorkbenchState& s = bench.state();
  double t = 0;
  Frame(bench, t);
  s.follow_latest = false;
  // the failed candidate: diagnostics under their lines
  s.sel_iteration = 0;
  s.sel_candidate = 1;
  s.request_tab = Panel::kCode;
  for (int f = 0; f < 2; ++f) Frame(bench, t += 0.016);
  // diff of iteration 1's reward against iteration 0's
  s.sel_iteration = 1;
  s.sel_candidate = 0;
  s.code.show_diff = true;
  for (int f = 0; f < 2; ++f) Frame(bench, t += 0.016);
  EXPECT_FALSE(s.code.diff.empty());
  // the editor with check notes, a streaming reply, a fake rendered frame
  s.code.editing = true;
  s.code.text = testing::kFixtureRewardB;
  s.code.check_notes = {{3, "error", "expected ';'"}, {0, "screen", "whole file"}};
  s.code.check_summary = "FAILED at compile";
  s.run.streams.push_back({"pe", 1, 0, "The hopper", false});
  s.rollout.frame.id = reinterpret_cast<ImTextureID>(2);
  s.rollout.keyframes.id = reinterpret_cast<ImTextureID>(3);
  s.rollout.keyframes.width = 480;
  s.rollout.keyframes.height = 60;
  for (bool& open : s.pop_out) open = true;
  s.show_help = true;
  s.close_requested = true;
  for (int i = 0; i < kPanelCount; ++i) {
    s.request_tab = static_cast<Panel>(i);
    for (int f = 0; f < 2; ++f) Frame(bench, t += 0.016);
  }
  // the live controls, drawn without a Tick (which would reset loop_running)
  s.close_requested = false;
  for (int i = 0; i < kPanelCount; ++i) {
    s.request_tab = static_cast<Panel>(i);
    for (int f = 0; f < 2; ++f) {
      s.loop_running = true;
      s.run.paused = f == 1;
      bool open = true;
      ImGui::NewFrame();
      ShowWorkbench(s);
      ShowIterationsWindow(s, &open);
      ImGui::Render();
      EXPECT_EQ(ImGui::GetCurrentContext()->CurrentWindowStack.Size, 0);
    }
  }
  // following a run another process drives: the same controls, who drives
  // it, and what became of the last command sent to it
  RunLockHolder holder;
  holder.pid = 4242;
  holder.host = "node7";
  holder.command = "aro run --no-gui";
  for (int i = 0; i < kPanelCount; ++i) {
    s.request_tab = static_cast<Panel>(i);
    for (int f = 0; f < 3; ++f) {
      s.loop_running = false;
      s.driver = holder;
      s.run.paused = f == 1;
      s.sent.clear();
      if (f > 0) s.sent.push_back({"a", CommandType::kPause, SentCommand::State::kTaken, ""});
      if (f > 1)
        s.sent.push_back(
            {"b", CommandType::kEditTask, SentCommand::State::kRefused, "the task is empty"});
      ImGui::NewFrame();
      ShowWorkbench(s);
      ImGui::Render();
      EXPECT_EQ(ImGui::GetCurrentContext()->CurrentWindowStack.Size, 0);
    }
  }
  EXPECT_EQ(s.sent.back().Describe(), "task: refused (the task is empty)");
  s.driver.reset();
  s.sent.clear();
  // the actions were only queued; applied without a loop they are refused
  s.Push({ActionType::kPause});
  bench.Tick(t += 0.016);
  EXPECT_NE(s.notice.find("no loop"), std::string::npos);
}

TEST_F(HeadlessFrameTest, DrawsWithNoRunOpen) {
  Workbench bench;
  WorkbenchState& s = bench.state();
  double t = 0;
  for (int i = 0; i < kPanelCount; ++i) {
    s.request_tab = static_cast<Panel>(i);
    for (int f = 0; f < 2; ++f) EXPECT_GT(Frame(bench, t += 0.016), 100);
  }
  // an unreadable folder is a notice, not a crash
  bench.Open(dir_ + "/missing");
  Frame(bench, t += 0.016);
  EXPECT_FALSE(s.run.loaded);
  EXPECT_FALSE(s.notice.empty());
}

// the tool bar's Pause button, clicked with simulated mouse input, queues
// the kPause action that LoopControllerTest follows into the loop
TEST_F(HeadlessFrameTest, PauseButtonQueuesThePauseAction) {
  WorkbenchState s;
  s.run.loaded = true;
  s.loop_running = true;
  ImGuiIO& io = ImGui::GetIO();
  auto frame = [&](bool down) {
    io.MousePos = ImVec2(20, 15);  // the first button of the bar
    io.MouseDown[0] = down;
    ImGui::NewFrame();
    ImGui::SetNextWindowPos(ImVec2(0, 0));
    ImGui::SetNextWindowSize(ImVec2(1280, 60));
    ImGui::Begin("bar", nullptr, ImGuiWindowFlags_NoDecoration);
    DrawToolbar(s);
    ImGui::End();
    ImGui::Render();
  };
  frame(false);
  frame(true);
  EXPECT_TRUE(s.actions.empty());
  frame(false);  // released over the button: clicked
  ASSERT_EQ(s.actions.size(), 1u);
  EXPECT_EQ(s.actions[0].type, ActionType::kPause);
  // paused: the same place is Resume
  s.actions.clear();
  s.run.paused = true;
  frame(false);
  frame(true);
  frame(false);
  ASSERT_EQ(s.actions.size(), 1u);
  EXPECT_EQ(s.actions[0].type, ActionType::kResume);
  // following a run another process drives: the button is there too
  s.actions.clear();
  s.loop_running = false;
  s.run.paused = false;
  s.driver = RunLockHolder{4242, "node7", "aro run", ""};
  frame(false);
  frame(true);
  frame(false);
  ASSERT_EQ(s.actions.size(), 1u);
  EXPECT_EQ(s.actions[0].type, ActionType::kPause);
}

// exclusions work in any position ("cand 1,-render" once kept render lines)
TEST(LogFilter, ExclusionsWinWhereverTheyStand) {
  const std::string render = "iter 0 cand 1 render: video written";
  const std::string train = "iter 0 cand 1 train: step 2000";
  const std::string other = "iter 0 cand 0 train: step 2000";
  EXPECT_FALSE(LogLinePasses("cand 1,-render", render));
  EXPECT_FALSE(LogLinePasses("-render,cand 1", render));
  EXPECT_TRUE(LogLinePasses("cand 1,-render", train));
  EXPECT_FALSE(LogLinePasses("cand 1,-render", other));
  EXPECT_TRUE(LogLinePasses(" -render ", other));
  EXPECT_TRUE(LogLinePasses("", render));
  EXPECT_TRUE(LogLinePasses("cand 0, cand 1", render));
  EXPECT_TRUE(LogLinePasses("-", render));
}

// one plot alone in a window, hovered (the tooltip path) for two frames
struct PlotFrame {
  int vertices = 0;
  bool all_finite = true;  // every vertex position and uv
  bool tooltip = false;
};

PlotFrame DrawHoveredPlot(const std::vector<PlotLine>& lines) {
  ImGui::CreateContext();
  ImGuiIO& io = ImGui::GetIO();
  io.DisplaySize = ImVec2(800, 600);
  io.IniFilename = nullptr;
  unsigned char* pixels = nullptr;
  int w = 0, h = 0;
  io.Fonts->GetTexDataAsRGBA32(&pixels, &w, &h);
  // inside the plot: below the title bar and the title line
  io.MousePos = ImVec2(150, 90);
  PlotFrame out;
  for (int f = 0; f < 2; ++f) {
    ImGui::NewFrame();
    ImGui::SetNextWindowPos(ImVec2(0, 0));
    ImGui::SetNextWindowSize(ImVec2(400, 300));
    ImGui::Begin("plots");
    PlotCurves("plot", lines, ImVec2(300, 100));
    ImGui::End();
    ImGui::Render();
  }
  ImGuiWindow* tooltip = ImGui::FindWindowByName("##Tooltip_00");
  out.tooltip = tooltip != nullptr && tooltip->Active;
  ImDrawData* data = ImGui::GetDrawData();
  for (int l = 0; data != nullptr && l < data->CmdListsCount; ++l) {
    for (const ImDrawVert& v : data->CmdLists[l]->VtxBuffer) {
      out.all_finite &= std::isfinite(v.pos.x) && std::isfinite(v.pos.y) && std::isfinite(v.uv.x) &&
                        std::isfinite(v.uv.y);
    }
    out.vertices += data->CmdLists[l]->VtxBuffer.Size;
  }
  ImGui::DestroyContext();
  return out;
}

TEST(PlotCurves, HandlesEmptySingleAndFlatSeries) {
  const ImU32 c = IM_COL32_WHITE;
  Series empty, one, flat;
  one.Add(10, 1);
  for (int i = 0; i < 5000; ++i) flat.Add(i, 3.0);
  // empty: a "no data yet" note and no tooltip
  PlotFrame e = DrawHoveredPlot({{&empty, "e", c}});
  EXPECT_TRUE(e.all_finite);
  EXPECT_FALSE(e.tooltip);
  // a single point (a dot) and a flat line (5000 points, thinned to the
  // plot's width): finite geometry, the hover tooltip, more drawn than empty
  PlotFrame o = DrawHoveredPlot({{&one, "o", c}, {nullptr, "none", c}});
  EXPECT_TRUE(o.all_finite);
  EXPECT_TRUE(o.tooltip);
  EXPECT_GT(o.vertices, e.vertices);
  PlotFrame f = DrawHoveredPlot({{&flat, "f", c}});
  EXPECT_TRUE(f.all_finite);
  EXPECT_TRUE(f.tooltip);
  EXPECT_GT(f.vertices, e.vertices);
}


class CancelConfirmTest : public ::testing::Test {
 protected:
  void SetUp() override {
    CreateHeadlessContext();
    ImGui::GetIO().KeyMap[ImGuiKey_Escape] = 27;  // as a platform backend maps it
    s_.run.loaded = true;
    s_.loop_running = true;
  }
  void TearDown() override { ImGui::DestroyContext(); }
  void Frame() {
    ImGui::NewFrame();
    ShowWorkbench(s_);
    ImGui::Render();
  }
  // a press and release at (x, y), as a person clicks
  void Click(float x, float y) {
    ImGuiIO& io = ImGui::GetIO();
    io.MousePos = ImVec2(x, y);
    Frame();
    io.MouseDown[0] = true;
    Frame();
    io.MouseDown[0] = false;
    Frame();
  }
  bool CancelQueued() const {
    for (const UiAction& a : s_.actions)
      if (a.type == ActionType::kCancel) return true;
    return false;
  }
  WorkbenchState s_;
};

// "Cancel run..." on the tool bar asks first; Escape keeps the run going,
// and only the dialog's "Cancel the run" queues the cancel
TEST_F(CancelConfirmTest, CancelRunAsksFirst) {
  Frame();
  const float bar_y = ImGui::GetFrameHeight() + ImGui::GetStyle().WindowPadding.y + 8;
  for (float x = 4; x < 500 && !s_.cancel_confirm; x += 6) {
    Click(x, bar_y);
    s_.actions.erase(std::remove_if(s_.actions.begin(), s_.actions.end(),
                                    [](const UiAction& a) { return a.type == ActionType::kPause; }),
                     s_.actions.end());
  }
  ASSERT_TRUE(s_.cancel_confirm) << "no Cancel run... button on the tool bar";
  EXPECT_FALSE(CancelQueued());
  Frame();
  ImGuiWindow* dialog = ImGui::FindWindowByName("Cancel the run?");
  ASSERT_NE(dialog, nullptr);
  EXPECT_TRUE(dialog->Active);

  ImGuiIO& io = ImGui::GetIO();
  io.KeysDown[ImGui::GetKeyIndex(ImGuiKey_Escape)] = true;
  Frame();
  io.KeysDown[ImGui::GetKeyIndex(ImGuiKey_Escape)] = false;
  Frame();
  EXPECT_FALSE(s_.cancel_confirm);
  EXPECT_FALSE(CancelQueued());

  // asked again, and confirmed: the leftmost button of the dialog
  s_.cancel_confirm = true;
  Frame();
  Frame();
  dialog = ImGui::FindWindowByName("Cancel the run?");
  ASSERT_NE(dialog, nullptr);
  const ImVec2 at = dialog->Pos, size = dialog->Size;
  for (float y = at.y + ImGui::GetFrameHeight(); y < at.y + size.y && !CancelQueued() && s_.cancel_confirm; y += 4)
    for (float x = at.x + 4; x < at.x + size.x * 0.3f && !CancelQueued() && s_.cancel_confirm; x += 8) Click(x, y);
  EXPECT_TRUE(CancelQueued());
  EXPECT_FALSE(s_.cancel_confirm);
}

// following a run another process drives: the dialog asks and confirms the
// same way (the cancel then goes through the command file)
TEST_F(CancelConfirmTest, CancelOfAFollowedRunAsksToo) {
  s_.loop_running = false;
  s_.driver = RunLockHolder{4242, "node7", "aro run", ""};
  s_.cancel_confirm = true;
  Frame();
  Frame();
  ImGuiWindow* dialog = ImGui::FindWindowByName("Cancel the run?");
  ASSERT_NE(dialog, nullptr);
  EXPECT_TRUE(dialog->Active);
  EXPECT_TRUE(s_.cancel_confirm) << "the dialog closed itself: no loop in this window";
  const ImVec2 at = dialog->Pos, size = dialog->Size;
  for (float y = at.y + ImGui::GetFrameHeight(); y < at.y + size.y && !CancelQueued() && s_.cancel_confirm; y += 4)
    for (float x = at.x + 4; x < at.x + size.x * 0.3f && !CancelQueued() && s_.cancel_confirm; x += 8) Click(x, y);
  EXPECT_TRUE(CancelQueued());
}


// the editor's line numbers follow its scroll: a 40-line reward scrolled by
// 10.5 lines in a 12-line field shows lines 11 to 23, the first one half up
TEST(RewardEditor, LineNumbersFollowTheScroll) {
  ImGui::CreateContext();
  const float h = 10;
  VisibleLines v = LinesInView(0, h, 12 * h, 40);
  EXPECT_EQ(v.first, 1);
  EXPECT_EQ(v.last, 13);
  v = LinesInView(10.5f * h, h, 12 * h, 40);
  EXPECT_EQ(v.first, 11);
  EXPECT_EQ(v.last, 23);
  EXPECT_NEAR(v.offset_y, ImGui::GetStyle().FramePadding.y - 0.5f * h, 1e-4);
  v = LinesInView(35 * h, h, 12 * h, 40);
  EXPECT_EQ(v.last, 40);
  EXPECT_GT(LinesInView(0, h, 100, 0).first, LinesInView(0, h, 100, 0).last);  // none
  ImGui::DestroyContext();
}

// the workbench's font has the glyphs GCC quotes with (U+2018, U+2019) and
// the dashes LLM replies use, not only ImGui's Latin-1 default
TEST(WorkbenchFont, LoadsTypographicQuotes) {
  if (!std::filesystem::exists(TextFontPath())) GTEST_FAIL() << "fonts-dejavu-core is in scripts/packages.txt";
  ImGui::CreateContext();
  ImFontAtlas* atlas = ImGui::GetIO().Fonts;
  ImFont* font = atlas->AddFontFromFileTTF(TextFontPath(), 15.0f, nullptr, TextGlyphRanges());
  ASSERT_NE(font, nullptr);
  unsigned char* pixels = nullptr;
  int w = 0, hgt = 0;
  atlas->GetTexDataAsRGBA32(&pixels, &w, &hgt);
  for (ImWchar c : {ImWchar(0x2018), ImWchar(0x2019), ImWchar(0x2014), ImWchar(0x03B1), ImWchar('a')})
    EXPECT_NE(font->FindGlyphNoFallback(c), nullptr) << std::hex << int(c);
  ImGui::DestroyContext();
}


// the New run form comes back with what was started last, in a new session
TEST(NewRunFormTest, KeepsItsValuesBetweenSessions) {
  const std::string config = testing::MakeTempDir("aro_ui_config");
  {
    WorkbenchOptions o;
    o.config_dir = config;
    Workbench bench(o);
    NewRunForm& f = bench.state().new_run;
    ASSERT_GT(f.robots.size(), 1u);
    f.robot_index = 1;
    f.config.task = "Walk backward slowly";
    f.config.steps = 12345;
    f.config.candidates = 3;
    f.config.warm_start = WarmStartMode::kNone;
    f.config.refine_steps = 4000;
    f.config.fresh_candidates = 1;
    f.config.cut_patience = 0.5;
    f.config.render_quality = "high";  // a setting the form shows no widget for
    UiAction start{ActionType::kStartRun};
    start.path = config + "/runs/r";
    start.config.robot = "no-such-robot";  // the start fails: the values are kept anyway
    start.config.task = f.config.task;
    bench.state().Push(start);
    bench.Tick(0);
  }
  WorkbenchOptions o;
  o.config_dir = config;
  Workbench again(o);
  const NewRunForm& f = again.state().new_run;
  EXPECT_EQ(f.robot_index, 1);
  EXPECT_EQ(f.config.task, "Walk backward slowly");
  EXPECT_EQ(f.config.steps, 12345);
  EXPECT_EQ(f.config.candidates, 3);
  EXPECT_EQ(f.config.warm_start, WarmStartMode::kNone);
  EXPECT_EQ(f.config.refine_steps, 4000);
  EXPECT_EQ(f.config.fresh_candidates, 1);
  EXPECT_DOUBLE_EQ(f.config.cut_patience, 0.5);
  EXPECT_EQ(f.config.render_quality, "high");
  Workbench without;  // no config folder: the defaults, which are `aro run`'s
  EXPECT_NE(without.state().new_run.config.task, "Walk backward slowly");
  EXPECT_EQ(without.state().new_run.config.ToJson().dump(), [] {
    RunConfig c;
    c.task = NewRunForm::InitialConfig().task;
    return c.ToJson().dump();
  }());
  std::filesystem::remove_all(config);
}


// a long notice is shown whole: wrapped inside the window, not cut at its edge
TEST(ToolbarNotice, ALongNoticeWrapsInsideTheWindow) {
  ImGui::CreateContext();
  ImGuiIO& io = ImGui::GetIO();
  io.DisplaySize = ImVec2(800, 300);
  io.IniFilename = nullptr;
  unsigned char* pixels = nullptr;
  int w = 0, h = 0;
  io.Fonts->GetTexDataAsRGBA32(&pixels, &w, &h);
  WorkbenchState s;
  s.notice = "/tmp/some/long/folder/name/that/is/not/a/run: no readable run.json in it; still showing "
             "/home/user/runs/gui-20261215-123456 with its three iterations and six candidates";
  float right = 0, limit = 0, height = 0;
  for (int f = 0; f < 2; ++f) {
    ImGui::NewFrame();
    ImGui::SetNextWindowPos(ImVec2(0, 0));
    ImGui::SetNextWindowSize(ImVec2(600, 200));
    ImGui::Begin("bar", nullptr, ImGuiWindowFlags_NoDecoration);
    DrawToolbar(s);
    right = ImGui::GetItemRectMax().x;
    height = ImGui::GetItemRectSize().y;
    limit = ImGui::GetWindowPos().x + ImGui::GetWindowContentRegionMax().x;
    ImGui::End();
    ImGui::Render();
  }
  EXPECT_LE(right, limit + 1);
  EXPECT_GT(height, ImGui::GetTextLineHeight() * 1.5f) << "the notice should wrap onto a second line";
  ImGui::DestroyContext();
}

// pop-out, help and popup windows hide what lies behind them
TEST(WorkbenchStyle, WindowsAndPopupsAreOpaque) {
  ImGui::CreateContext();
  ApplyWorkbenchStyle(1.0f);
  EXPECT_EQ(ImGui::GetStyle().Colors[ImGuiCol_WindowBg].w, 1.0f);
  EXPECT_EQ(ImGui::GetStyle().Colors[ImGuiCol_PopupBg].w, 1.0f);
  ImGui::DestroyContext();
}

// the rollout header follows the frame on screen, not the cursor ahead of it
TEST(RolloutHeader, DescribesTheFrameOnScreen) {
  RolloutState r;
  r.episode.qpos.assign(50, std::vector<double>(3, 0.0));
  EXPECT_EQ(ShownState(r, 9), 9);  // no frame yet: the cursor
  r.frame.id = reinterpret_cast<ImTextureID>(1);
  r.frame_state = 5;
  EXPECT_EQ(ShownState(r, 9), 5);
  r.frame_state = 80;  // a frame of a longer episode that was open before
  EXPECT_EQ(ShownState(r, 9), 49);
}

// the tree marks the run's best candidate, and only it
TEST(IterationsTree, MarksTheRunsBestCandidate) {
  RunView run;
  run.best_iteration = 1;
  run.best_candidate = 0;
  EXPECT_NE(CandidateLabel(run, 1, 0).find("best"), std::string::npos);
  EXPECT_EQ(CandidateLabel(run, 1, 1).find("best"), std::string::npos);
  EXPECT_EQ(CandidateLabel(run, 0, 0).find("best"), std::string::npos);
}


// reward terms during training as the Verdict panel's table: a header of
// checkpoint steps, a row per term, 4 significant digits instead of JSON's 17
TEST(RewardTermsTable, ATermPerRowACheckpointPerColumn) {
  RewardTermHistory terms;
  terms.checkpoints = {2000, 4000, 6000};
  terms.terms["forward"] = {0.12345678901234567, -1234567.891, 2.0};
  terms.terms["ctrl"] = {-0.001};  // a term that came late has fewer values
  const auto rows = RewardTermRows(terms);
  ASSERT_EQ(rows.size(), 3u);
  EXPECT_EQ(rows[0], (std::vector<std::string>{"term (mean per episode) at step", "2000", "4000", "6000"}));
  EXPECT_EQ(rows[1], (std::vector<std::string>{"ctrl", "-0.001", "-", "-"}));
  EXPECT_EQ(rows[2], (std::vector<std::string>{"forward", "0.1235", "-1.235e+06", "2"}));
  EXPECT_EQ(RewardTermRows(RewardTermHistory()).size(), 1u);  // only the header
}

// what the fonts lack in a text on screen: nothing with the workbench's
// ranges, U+2018/U+2019 with ImGui's Latin-1 default
TEST(WorkbenchFont, MissingGlyphsNamesWhatWouldShowAsQuestionMarks) {
  if (!std::filesystem::exists(TextFontPath())) GTEST_FAIL() << "fonts-dejavu-core is in scripts/packages.txt";
  const std::vector<std::string> gcc = {"expected \u2018;\u2019 before \u2018}\u2019 token"};
  ImGui::CreateContext();
  ImGui::GetIO().Fonts->AddFontFromFileTTF(TextFontPath(), 15.0f, nullptr, TextGlyphRanges());
  ImGui::GetIO().Fonts->Build();
  EXPECT_TRUE(MissingGlyphs(gcc, nullptr).empty());
  ImGui::DestroyContext();
  ImGui::CreateContext();
  ImGui::GetIO().Fonts->AddFontDefault();
  ImGui::GetIO().Fonts->Build();
  EXPECT_EQ(MissingGlyphs(gcc, nullptr), (std::vector<unsigned>{0x2018, 0x2019}));
  ImGui::DestroyContext();
}
}  // namespace
}  // namespace aro
