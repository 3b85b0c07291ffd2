// The workbench application: a GLFW window with an OpenGL context, Dear
// ImGui's GLFW and OpenGL3 backends, the Workbench, the rollout renderer and
// the textures they show. `aro gui` calls RunGui.
//
// Threading: RunGui runs on the main thread and returns when the window
// closes; the loop, checks, exports and MuJoCo rendering run on job threads.
#ifndef ARO_UI_APP_H_
#define ARO_UI_APP_H_

#include <imgui.h>

#include <string>

namespace aro {

struct GuiOptions {
  std::string run_dir;  // open this run at start (may be empty)
  bool run_loop = false;  // continue the run's loop in this window (aro run without --no-gui)
  // test mode: render `frames` frames, then one PNG per panel into this
  // folder (glReadPixels), then exit; the user's imgui.ini is not touched
  std::string screenshot_dir;
  int frames = 10;
  int width = 0, height = 0;  // 0: the saved size, else 1280x800
  std::string aro_program;    // for smoke tests and exports (empty: this executable)
  // writes what the window shows as JSON (WindowStateJson) a few times a
  // second, for scripts and the GUI tests that drive the window
  std::string state_file;
};

// Returns the process exit code (0 ok, 3 no window could be opened, 1 a
// screenshot could not be written).
int RunGui(const GuiOptions& options);

// The glyphs the workbench's fonts load (ImGui's default has Latin-1 only, so
// a compiler's U+2018 quote was drawn as '?'), and the text font's file.
const ImWchar* TextGlyphRanges();
const char* TextFontPath();

// The workbench's style on the current ImGui context: dark, opaque windows
// and popups, sizes times the monitor's content scale.
void ApplyWorkbenchStyle(float scale);

// $XDG_CONFIG_HOME/aro, else ~/.config/aro (created).
std::string GuiConfigDir();

}  // namespace aro

#endif  // ARO_UI_APP_H_
