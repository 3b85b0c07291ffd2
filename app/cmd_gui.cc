// `aro gui [RUN_DIR]`: the workbench (also what `aro` alone opens). Built
// only with the GUI (ARO_HAVE_GUI); without it there is no gui subcommand
// and `aro` prints its help.
#ifdef ARO_HAVE_GUI

#include <string>

#include "app/command.h"
#include "ui/app.h"

namespace aro {
namespace {

void SetUpGui(CLI::App& root, CommandContext& context) {
  auto* opt = new GuiOptions();
  auto* cmd = root.add_subcommand(
      "gui", "Open the workbench (GLFW + Dear ImGui): start, watch, pause and correct runs");
  cmd->add_option("run_dir", opt->run_dir,
                  "Run folder to open (finished: read-only; being written: followed live)");
  cmd->add_option("--screenshot-dir", opt->screenshot_dir,
                  "Test mode: after --frames frames, write one PNG per panel here and exit");
  cmd->add_option("--state-file", opt->state_file,
                  "Write what the window shows (panel, notice, run, popups, where the main buttons are) "
                  "as JSON to FILE a few times a second, for scripts and GUI tests");
  cmd->add_flag("--continue", opt->run_loop,
                "Drive the run's loop in this window (as New run > Continue here): resume a stopped run");
  cmd->add_option("--frames", opt->frames, "Frames to render before the screenshots")
      ->check(CLI::Range(1, 100000));
  cmd->add_option("--width", opt->width, "Window width (default: the saved size, else 1280)")
      ->check(CLI::Range(320, 8192));
  cmd->add_option("--height", opt->height, "Window height (default: the saved size, else 800)")
      ->check(CLI::Range(240, 8192));
  cmd->callback([&context, opt] { context.exit_code = RunGui(*opt); });
}

ARO_REGISTER_COMMAND(900, SetUpGui);

}  // namespace
}  // namespace aro

#endif  // ARO_HAVE_GUI
