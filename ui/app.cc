// [SECTION] config folder and window size
// [SECTION] textures
// [SECTION] keys
// [SECTION] shortcuts
// [SECTION] rollout frames
// [SECTION] screenshots
// [SECTION] the main loop
#include "ui/app.h"

#include <GLFW/glfw3.h>
#include <backends/imgui_impl_glfw.h>
#include <backends/imgui_impl_opengl3.h>
#include <imgui.h>
#include <imgui_internal.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <vector>

#include "core/common/fs.h"
#include "core/video/image.h"
#include "ui/input_trickle.h"
#include "ui/rollout_renderer.h"
#include "ui/workbench.h"

namespace aro {

namespace fs = std::filesystem;

//-----------------------------------------------------------------------------
// [SECTION] config folder and window size
//-----------------------------------------------------------------------------

std::string GuiConfigDir() {
  const char* xdg = std::getenv("XDG_CONFIG_HOME");
  const char* home = std::getenv("HOME");
  fs::path dir = xdg != nullptr && *xdg
                     ? fs::path(xdg) / "aro"
                     : fs::path(home != nullptr && *home ? home : "/tmp") / ".config" / "aro";
  std::error_code ec;
  fs::create_directories(dir, ec);
  return dir.string();
}

namespace {

constexpr int kDefaultWidth = 1280, kDefaultHeight = 800;
const char* kFont = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";
const char* kMonoFont = "/usr/share/fonts/truetype/dejavu/DejaVuSansMono.ttf";

}  // namespace

const ImWchar* TextGlyphRanges() {
  // Latin-1 (ImGui's default) and what compilers, LLM replies and metric
  // names bring: typographic quotes and dashes (GCC quotes with U+2018/2019
  // in a UTF-8 locale), Greek letters, arrows, maths, box drawing
  static const ImWchar kRanges[] = {0x0020, 0x00FF, 0x0100, 0x017F, 0x0370, 0x03FF, 0x2000, 0x206F,
                                    0x2190, 0x21FF, 0x2200, 0x22FF, 0x2500, 0x257F, 0};
  return kRanges;
}

const char* TextFontPath() { return kFont; }

void ApplyWorkbenchStyle(float scale) {
  ImGui::StyleColorsDark();
  ImGuiStyle& style = ImGui::GetStyle();
  style.FrameRounding = 3;
  style.ScaleAllSizes(scale);
  // opaque: a pop-out or help window over the main one must not let its
  // text show through (the dark style's are 94% and 94% opaque)
  style.Colors[ImGuiCol_WindowBg].w = 1.0f;
  style.Colors[ImGuiCol_PopupBg].w = 1.0f;
}

namespace {

void GlfwError(int code, const char* message) { spdlog::warn("glfw error {}: {}", code, message); }

//-----------------------------------------------------------------------------
// [SECTION] textures
//-----------------------------------------------------------------------------

// RGB bytes into a texture (made on first use); returns its ImGui id
ImTextureID UploadRgb(ImTextureID id, int width, int height, const uint8_t* rgb) {
  GLuint tex = static_cast<GLuint>(reinterpret_cast<intptr_t>(id));
  if (tex == 0) glGenTextures(1, &tex);
  glBindTexture(GL_TEXTURE_2D, tex);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glTexImage2D(GL_TEXTURE_2D, 0, GL_RGB, width, height, 0, GL_RGB, GL_UNSIGNED_BYTE, rgb);
  return reinterpret_cast<ImTextureID>(static_cast<intptr_t>(tex));
}

void FreeTexture(TextureRef* t) {
  GLuint tex = static_cast<GLuint>(reinterpret_cast<intptr_t>(t->id));
  if (tex != 0) glDeleteTextures(1, &tex);
  *t = TextureRef();
}

//-----------------------------------------------------------------------------
// [SECTION] keys
//-----------------------------------------------------------------------------

// Keys and characters reach ImGui through an InputTrickle (why: its header),
// which the window's user pointer holds.
InputTrickle* Trickle(GLFWwindow* window) {
  return static_cast<InputTrickle*>(glfwGetWindowUserPointer(window));
}

void TrickledKeyCallback(GLFWwindow* window, int key, int scancode, int action, int mods) {
  InputTrickle* trickle = Trickle(window);
  if (trickle == nullptr) return ImGui_ImplGlfw_KeyCallback(window, key, scancode, action, mods);
  InputEvent e;
  e.type = action == GLFW_PRESS     ? InputEvent::Type::kPress
           : action == GLFW_RELEASE ? InputEvent::Type::kRelease
                                    : InputEvent::Type::kRepeat;
  e.key = key;
  e.scancode = scancode;
  e.mods = mods;
  trickle->Offer(e);
}

void TrickledCharCallback(GLFWwindow* window, unsigned int codepoint) {
  InputTrickle* trickle = Trickle(window);
  if (trickle == nullptr) return ImGui_ImplGlfw_CharCallback(window, codepoint);
  InputEvent e;
  e.type = InputEvent::Type::kCharacter;
  e.codepoint = codepoint;
  trickle->Offer(e);
}

void TrickledMouseButtonCallback(GLFWwindow* window, int button, int action, int mods) {
  InputTrickle* trickle = Trickle(window);
  if (trickle == nullptr) return ImGui_ImplGlfw_MouseButtonCallback(window, button, action, mods);
  InputEvent e;
  e.type = action == GLFW_PRESS ? InputEvent::Type::kMousePress : InputEvent::Type::kMouseRelease;
  e.button = button;
  e.mods = mods;
  trickle->Offer(e);
}

void DeliverToImGui(GLFWwindow* window, const InputEvent& e) {
  switch (e.type) {
    case InputEvent::Type::kMousePress:
      return ImGui_ImplGlfw_MouseButtonCallback(window, e.button, GLFW_PRESS, e.mods);
    case InputEvent::Type::kMouseRelease:
      return ImGui_ImplGlfw_MouseButtonCallback(window, e.button, GLFW_RELEASE, e.mods);
    case InputEvent::Type::kCharacter:
      return ImGui_ImplGlfw_CharCallback(window, e.codepoint);
    case InputEvent::Type::kPress:
      return ImGui_ImplGlfw_KeyCallback(window, e.key, e.scancode, GLFW_PRESS, e.mods);
    case InputEvent::Type::kRelease:
      return ImGui_ImplGlfw_KeyCallback(window, e.key, e.scancode, GLFW_RELEASE, e.mods);
    case InputEvent::Type::kRepeat:
      return ImGui_ImplGlfw_KeyCallback(window, e.key, e.scancode, GLFW_REPEAT, e.mods);
  }
}

// The backend polls the buttons as they are now: one whose press the trickle
// holds stays up in this frame, as the event order has it.
void KeepHeldMouseButtonsUp(GLFWwindow* window) {
  InputTrickle* trickle = Trickle(window);
  if (trickle == nullptr) return;
  ImGuiIO& io = ImGui::GetIO();
  for (int b = 0; b < IM_ARRAYSIZE(io.MouseDown); ++b)
    if (trickle->HoldsMousePress(b)) io.MouseDown[b] = false;
}

// after a frame: the held events reach ImGui before the next one
void TrickleAfterFrame(GLFWwindow* window) {
  if (InputTrickle* trickle = Trickle(window)) trickle->FrameDone();
}

//-----------------------------------------------------------------------------
// [SECTION] shortcuts
//-----------------------------------------------------------------------------

void HandleShortcuts(WorkbenchState& s) {
  ImGuiIO& io = ImGui::GetIO();
  if (ImGui::IsKeyPressed(GLFW_KEY_F1, false)) s.show_help = !s.show_help;
  // Space only when no text field takes the key
  if (!io.WantTextInput && !io.KeyCtrl && ImGui::IsKeyPressed(GLFW_KEY_SPACE, false))
    PressSpace(s);
  // Escape closes an open menu (modal dialogs handle it themselves)
  ImGuiContext& g = *ImGui::GetCurrentContext();
  if (ImGui::IsKeyPressed(GLFW_KEY_ESCAPE, false) && !g.OpenPopupStack.empty() &&
      g.OpenPopupStack.back().Window != nullptr &&
      !(g.OpenPopupStack.back().Window->Flags & ImGuiWindowFlags_Modal))
    ImGui::ClosePopupToLevel(0, true);
  if (!io.KeyCtrl) return;
  // Ctrl+Q: as File > Quit (a running loop asks first)
  if (ImGui::IsKeyPressed(GLFW_KEY_Q, false)) {
    if (s.loop_running)
      s.close_requested = true;
    else
      s.quit = true;
  }
  if (ImGui::IsKeyPressed(GLFW_KEY_R, false) && s.code.editing &&
      s.code.check_state != JobState::kRunning) {
    UiAction a{ActionType::kCheckReward};
    a.text = s.code.text;
    s.Push(a);
  }
  if (ImGui::IsKeyPressed(GLFW_KEY_E, false)) {
    const CandidateView* c = s.selected_candidate();
    if (c != nullptr && !c->episodes.empty() && s.rollout.export_state != JobState::kRunning) {
      UiAction a{ActionType::kExportVideo};
      a.iteration = c->iteration;
      a.candidate = c->candidate;
      a.path = s.rollout.export_path;
      s.Push(a);
    }
  }
  for (int i = 0; i < kPanelCount; ++i)
    if (ImGui::IsKeyPressed(GLFW_KEY_1 + i, false)) s.request_tab = static_cast<Panel>(i);
}

//-----------------------------------------------------------------------------
// [SECTION] rollout frames
//-----------------------------------------------------------------------------

// what was last asked of the renderer, to ask only when something changed
struct RolloutAsked {
  std::string path;
  int state = -1, width = 0, height = 0;
};

void UpdateRolloutTextures(WorkbenchState& s, RolloutRenderer* renderer, RolloutAsked* asked) {
  RolloutState& r = s.rollout;
  bool visible = s.tab == Panel::kRollout || s.pop_out[static_cast<int>(Panel::kRollout)];
  if (r.loaded && visible) {
    int states = static_cast<int>(r.episode.qpos.size());
    int state = std::clamp(static_cast<int>(r.cursor), 0, states - 1);
    if (state != asked->state || r.loaded_path != asked->path || r.camera_changed ||
        r.view_width != asked->width || r.view_height != asked->height) {
      RolloutRequest req;
      req.robot = r.episode.robot;
      req.qpos = r.episode.qpos[state];
      req.qvel = state < static_cast<int>(r.episode.qvel.size())
                     ? r.episode.qvel[state]
                     : std::vector<double>(r.episode.nv, 0.0);
      req.state = state;
      req.width = r.view_width;
      req.height = r.view_height;
      req.azimuth = r.azimuth;
      req.elevation = r.elevation;
      req.zoom = r.zoom;
      req.time = state * r.episode.dt;
      req.has_reward = state > 0 && state <= static_cast<int>(r.episode.reward.size());
      if (req.has_reward) {
        req.reward = r.episode.reward[state - 1];
        for (int i = 0; i < state; ++i) req.total += r.episode.reward[i];
      }
      renderer->Request(std::move(req));
      asked->state = state;
      asked->path = r.loaded_path;
      asked->width = r.view_width;
      asked->height = r.view_height;
      r.camera_changed = false;
    }
  }
  if (!r.loaded && r.frame.id != nullptr) FreeTexture(&r.frame);
  RolloutFrame frame;
  if (renderer->TakeFrame(&frame) && r.loaded && !frame.rgb.empty()) {
    r.frame.id = UploadRgb(r.frame.id, frame.width, frame.height, frame.rgb.data());
    r.frame.width = frame.width;
    r.frame.height = frame.height;
    r.frame_state = frame.state;
  }
  r.renderer_status = renderer->status();
  if (r.keyframes_dirty) {
    r.keyframes_dirty = false;
    if (r.keyframes_image.empty()) {
      FreeTexture(&r.keyframes);
    } else {
      r.keyframes.id = UploadRgb(r.keyframes.id, r.keyframes_image.width, r.keyframes_image.height,
                                 r.keyframes_image.rgb.data());
      r.keyframes.width = r.keyframes_image.width;
      r.keyframes.height = r.keyframes_image.height;
    }
  }
}

//-----------------------------------------------------------------------------
// [SECTION] screenshots
//-----------------------------------------------------------------------------

Status SaveScreenshot(GLFWwindow* window, const std::string& path) {
  int w = 0, h = 0;
  glfwGetFramebufferSize(window, &w, &h);
  std::vector<uint8_t> rgb(static_cast<size_t>(w) * h * 3);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadBuffer(GL_BACK);
  glReadPixels(0, 0, w, h, GL_RGB, GL_UNSIGNED_BYTE, rgb.data());
  return WritePng(path, MakeImage(rgb.data(), w, h, /*bottom_up=*/true));
}

// screenshot mode: a schedule of panels, each shown for some frames first
struct ShotPlan {
  std::vector<std::pair<std::string, int>> shots;  // name, panel (-1: help)
  size_t next = 0;
  int frames_on_current = 0;
  double shown_since = 0;
  bool rollout_rendered = false;  // a shot of the rollout showed a MuJoCo frame
  bool failed = false;            // a screenshot could not be written
};

// the candidate a person would want to see first: the newest with episodes
void SelectForScreenshots(WorkbenchState& s) {
  for (auto it = s.run.iterations.rbegin(); it != s.run.iterations.rend(); ++it)
    for (const auto& c : it->candidates)
      if (!c.episodes.empty()) {
        s.sel_iteration = c.iteration;
        s.sel_candidate = c.candidate;
        s.follow_latest = false;
        return;
      }
}

//-----------------------------------------------------------------------------
// [SECTION] the main loop
//-----------------------------------------------------------------------------

// the window with its GL context current (null, with a message, when there is none)
GLFWwindow* OpenWindow(int width, int height, bool shots) {
  glfwSetErrorCallback(GlfwError);
  if (!glfwInit()) {
    std::fprintf(
        stderr, "aro gui: cannot open a window (no display? set DISPLAY, or run under xvfb-run)\n");
    return nullptr;
  }
  glfwWindowHint(GLFW_VISIBLE, GLFW_TRUE);
  GLFWwindow* window = glfwCreateWindow(width, height, "ARO Workbench", nullptr, nullptr);
  if (window == nullptr) {
    std::fprintf(stderr, "aro gui: cannot create an OpenGL window\n");
    glfwTerminate();
    return nullptr;
  }
  glfwMakeContextCurrent(window);
  glfwSwapInterval(shots ? 0 : 1);
  return window;
}

// ImGui with style and fonts scaled to the monitor; returns the code font (may be null)
ImFont* StartImGui(GLFWwindow* window, const char* ini_path) {
  float scale_x = 1, scale_y = 1;
  glfwGetWindowContentScale(window, &scale_x, &scale_y);
  float scale = std::clamp(std::max(scale_x, scale_y), 1.0f, 4.0f);
  spdlog::info("gui: OpenGL {} on {}, content scale {:.2f}",
               reinterpret_cast<const char*>(glGetString(GL_VERSION)),
               reinterpret_cast<const char*>(glGetString(GL_RENDERER)), scale);

  IMGUI_CHECKVERSION();
  ImGui::CreateContext();
  ImGuiIO& io = ImGui::GetIO();
  io.IniFilename = ini_path;
  // no keyboard navigation: its Space would also press the focused button
  ApplyWorkbenchStyle(scale);
  ImFont* mono = nullptr;
  if (FileExists(kFont))
    io.Fonts->AddFontFromFileTTF(kFont, 15.0f * scale, nullptr, TextGlyphRanges());
  else
    io.Fonts->AddFontDefault();
  if (FileExists(kMonoFont))
    mono = io.Fonts->AddFontFromFileTTF(kMonoFont, 14.0f * scale, nullptr, TextGlyphRanges());
  ImGui_ImplGlfw_InitForOpenGL(window, true);
  // in place of the backend's key, character and button callbacks, which
  // they call
  glfwSetKeyCallback(window, TrickledKeyCallback);
  glfwSetCharCallback(window, TrickledCharCallback);
  glfwSetMouseButtonCallback(window, TrickledMouseButtonCallback);
  ImGui_ImplOpenGL3_Init("#version 130");
  return mono;
}

void StopImGui(GLFWwindow* window) {
  ImGui_ImplOpenGL3_Shutdown();
  ImGui_ImplGlfw_Shutdown();
  ImGui::DestroyContext();
  glfwDestroyWindow(window);
  glfwTerminate();
}

// the last session's column and panel, then the run the command line names
void RestoreSession(const GuiOptions& options, const nlohmann::json& saved, Workbench& bench) {
  WorkbenchState& s = bench.state();
  s.left_width = saved.value("left_width", 0.0f);
  int tab = saved.value("tab", 0);
  if (tab > 0 && tab < kPanelCount) s.request_tab = static_cast<Panel>(tab);
  if (options.run_dir.empty()) return;
  if (options.run_loop) {
    UiAction go;
    go.type = ActionType::kContinueRun;
    go.path = options.run_dir;
    s.Push(go);
  } else {
    bench.Open(options.run_dir);
  }
}

// every panel, then the help window
ShotPlan MakeShotPlan(const std::string& dir, WorkbenchState& s) {
  ShotPlan plan;
  std::error_code ec;
  fs::create_directories(dir, ec);
  SelectForScreenshots(s);
  for (int i = 0; i < kPanelCount; ++i)
    plan.shots.emplace_back(PanelSlug(static_cast<Panel>(i)), i);
  plan.shots.emplace_back("help", -1);
  return plan;
}

// closing while a loop runs asks first (the close dialog); true: leave the main loop
bool ShouldLeave(GLFWwindow* window, WorkbenchState& s) {
  if (!glfwWindowShouldClose(window)) return false;
  if (s.loop_running && !s.stopping) {
    glfwSetWindowShouldClose(window, GLFW_FALSE);
    s.close_requested = true;
    return false;
  }
  return !s.stopping;
}

// one frame into the back buffer; returns whether a rollout frame was shown in it
bool DrawFrame(GLFWwindow* window, WorkbenchState& s, RolloutRenderer* renderer,
               RolloutAsked* asked) {
  ImGui_ImplOpenGL3_NewFrame();
  ImGui_ImplGlfw_NewFrame();
  KeepHeldMouseButtonsUp(window);
  ImGui::NewFrame();
  HandleShortcuts(s);
  ShowWorkbench(s);
  ImGui::Render();
  TrickleAfterFrame(window);
  bool frame_drawn = s.rollout.frame.id != nullptr;
  UpdateRolloutTextures(s, renderer, asked);
  int fb_w = 0, fb_h = 0;
  glfwGetFramebufferSize(window, &fb_w, &fb_h);
  glViewport(0, 0, fb_w, fb_h);
  glClearColor(0.10f, 0.11f, 0.13f, 1.0f);
  glClear(GL_COLOR_BUFFER_BIT);
  ImGui_ImplOpenGL3_RenderDrawData(ImGui::GetDrawData());
  return frame_drawn;
}

// screenshot mode, once a frame: shows the next panel and shoots it a few
// frames later; false when every shot is taken
bool StepShots(GLFWwindow* window, const std::string& dir, bool frame_drawn, WorkbenchState& s,
               ShotPlan* plan) {
  if (plan->next >= plan->shots.size()) return false;
  auto& [name, panel] = plan->shots[plan->next];
  if (plan->frames_on_current == 0) {
    if (panel >= 0) s.request_tab = static_cast<Panel>(panel);
    s.show_help = panel < 0;
    plan->shown_since = glfwGetTime();
  }
  ++plan->frames_on_current;
  bool rollout = panel == static_cast<int>(Panel::kRollout);
  // the rollout waits (up to 20 s) for its first MuJoCo frame
  bool ready = plan->frames_on_current >= 4 &&
               (!rollout || !s.rollout.loaded || frame_drawn ||
                !s.rollout.renderer_status.empty() || glfwGetTime() - plan->shown_since > 20);
  if (ready && rollout && frame_drawn) plan->rollout_rendered = true;
  if (!ready) return true;
  std::string path = (fs::path(dir) / (name + ".png")).string();
  Status st = SaveScreenshot(window, path);
  if (!st.ok()) {
    std::fprintf(stderr, "aro gui: %s\n", st.error().c_str());
    plan->failed = true;
  } else {
    std::printf("screenshot %s\n", path.c_str());
  }
  ++plan->next;
  plan->frames_on_current = 0;
  return true;
}

// with --state-file: FILE.shot holding a path asks for a screenshot of this
// frame there (tests look at what the window drew)
void ShootOnRequest(GLFWwindow* window, const std::string& state_file) {
  const std::string request = state_file + ".shot";
  if (!FileExists(request)) return;
  auto path = ReadFile(request);
  std::error_code ec;
  fs::remove(request, ec);
  if (!path.ok()) return;
  std::string target = *path;
  while (!target.empty() && std::isspace(static_cast<unsigned char>(target.back()))) target.pop_back();
  Status st = SaveScreenshot(window, target);
  if (!st.ok()) spdlog::warn("gui: screenshot {}: {}", target, st.error());
}

void PrintRolloutOutcome(const WorkbenchState& s, const ShotPlan& plan) {
  std::printf(
      "rollout frame: %s\n",
      plan.rollout_rendered
          ? "rendered"
          : ("none (" +
             (s.rollout.renderer_status.empty() ? s.rollout.error : s.rollout.renderer_status) +
             ")")
                .c_str());
}

void SaveLayout(GLFWwindow* window, const std::string& path, const WorkbenchState& s) {
  int w = 0, h = 0;
  glfwGetWindowSize(window, &w, &h);
  Status saved = WriteJsonAtomic(path, {{"width", w},
                                        {"height", h},
                                        {"left_width", s.left_width},
                                        {"tab", static_cast<int>(s.tab)}});
  // the next window opens at its default size: worth a line, not a dialog
  if (!saved) spdlog::warn("the window layout was not saved: {}", saved.error());
}

// the workbench in the open window until it closes; returns the exit code
int RunWorkbench(GLFWwindow* window, const GuiOptions& options, const nlohmann::json& saved,
                 ImFont* mono, const std::string& size_path) {
  bool shots = !options.screenshot_dir.empty();
  WorkbenchOptions wopts;
  wopts.aro_program = options.aro_program;
  // screenshots show the defaults, never a person's last choices
  if (!shots) wopts.config_dir = fs::path(size_path).parent_path().string();
  Workbench bench(wopts);
  WorkbenchState& s = bench.state();
  s.mono = mono;
  RestoreSession(options, saved, bench);
  auto renderer = std::make_unique<RolloutRenderer>();
  RolloutAsked asked;
  ShotPlan plan;
  if (shots) plan = MakeShotPlan(options.screenshot_dir, s);
  int frame = 0;
  double state_written_s = -1;
  while (!ShouldLeave(window, s)) {
    if (shots)
      glfwPollEvents();
    else
      glfwWaitEventsTimeout(1.0 / 60.0);
    bench.Tick(glfwGetTime());
    if (s.quit) break;
    bool frame_drawn = DrawFrame(window, s, renderer.get(), &asked);
    if (!options.state_file.empty() && glfwGetTime() - state_written_s > 0.2) {
      if (Status saved = WriteJsonAtomic(options.state_file, WindowStateJson(s)); !saved)
        spdlog::warn("window state for the test driver: {}", saved.error());
      ShootOnRequest(window, options.state_file);
      state_written_s = glfwGetTime();
    }
    if (shots && ++frame > options.frames &&
        !StepShots(window, options.screenshot_dir, frame_drawn, s, &plan))
      break;
    glfwSwapBuffers(window);
  }
  if (shots)
    PrintRolloutOutcome(s, plan);
  else
    SaveLayout(window, size_path, s);
  FreeTexture(&s.rollout.frame);
  FreeTexture(&s.rollout.keyframes);
  renderer.reset();
  // the Workbench's destructor stops a loop that still runs (resumable)
  return plan.failed ? 1 : 0;
}

}  // namespace

int RunGui(const GuiOptions& options) {
  bool shots = !options.screenshot_dir.empty();
  std::string config_dir = GuiConfigDir();
  std::string ini_path = (fs::path(config_dir) / "imgui.ini").string();
  std::string size_path = (fs::path(config_dir) / "window.json").string();
  int width = options.width > 0 ? options.width : kDefaultWidth;
  int height = options.height > 0 ? options.height : kDefaultHeight;
  // window size, the Iterations column and the last panel, between sessions
  nlohmann::json saved = nlohmann::json::object();
  if (!shots) {
    auto read = ReadJson(size_path);
    if (read.ok() && read->is_object()) saved = *read;
  }
  if (options.width <= 0) width = std::clamp(saved.value("width", width), 640, 8192);
  if (options.height <= 0) height = std::clamp(saved.value("height", height), 400, 8192);

  GLFWwindow* window = OpenWindow(width, height, shots);
  if (window == nullptr) return 3;
  // ImGui keeps the ini path's pointer: ini_path outlives the context
  InputTrickle keys([window](const InputEvent& e) { DeliverToImGui(window, e); });
  glfwSetWindowUserPointer(window, &keys);
  ImFont* mono = StartImGui(window, shots ? nullptr : ini_path.c_str());
  int exit_code = RunWorkbench(window, options, saved, mono, size_path);
  StopImGui(window);
  return exit_code;
}

}  // namespace aro
