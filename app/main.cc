// aro: the ARO Workbench executable. With no subcommand it opens the
// workbench GUI where one is built, otherwise it prints help.
#include <algorithm>
#include <cstdio>
#include <utility>
#include <vector>

#include "app/command.h"
#include "core/common/log.h"
#include "core/common/mujoco_handlers.h"

namespace aro {
namespace {

std::vector<std::pair<int, CommandSetup>>& Registry() {
  static auto* registry = new std::vector<std::pair<int, CommandSetup>>();
  return *registry;
}

}  // namespace

int RegisterCommand(int order, CommandSetup setup) {
  Registry().emplace_back(order, setup);
  return 0;
}

void SetUpCommands(CLI::App& root, CommandContext& context) {
  auto commands = Registry();
  std::stable_sort(commands.begin(), commands.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  for (auto& [order, setup] : commands) setup(root, context);
}

}  // namespace aro

int main(int argc, char** argv) {
  // first: MuJoCo's default error handler would wait for Enter
  if (!aro::InstallMujocoHandlers()) return 3;
  aro::InitLogging();

  CLI::App app{"ARO Workbench: from one sentence to a trained robot skill.\n"
               "Run `aro SUBCOMMAND --help` for the options of each subcommand."};
  app.set_version_flag("--version", "aro 0.1.0");
  aro::CommandContext context;
  app.add_flag("-v,--verbose", context.verbose, "Debug logging");
  app.parse_complete_callback([&] { aro::InitLogging(context.verbose); });
  aro::SetUpCommands(app, context);
  app.require_subcommand(0, 1);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    int code = app.exit(e);
    // usage errors exit 2, as documented; --help and --version exit 0
    return code == 0 ? 0 : 2;
  }
  if (app.get_subcommands().empty()) {
    // `aro` alone opens the workbench when it is built
    auto* gui = aro::FindSubcommand(app, "gui");
    if (gui != nullptr) {
      return app.parse(std::vector<std::string>{"gui"}), context.exit_code;
    }
    std::printf("%s", app.help().c_str());
    return 0;
  }
  return context.exit_code;
}
