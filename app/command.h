// Subcommands of the `aro` executable. Each cmd_*.cc file registers its
// subcommands with ARO_REGISTER_COMMAND; main() builds the CLI11 tree in
// registration order. A command's callback stores its exit code in
// CommandContext::exit_code (0 ok, 1 a negative result, 2 usage or input
// error, 3 internal failure).
#ifndef ARO_APP_COMMAND_H_
#define ARO_APP_COMMAND_H_

#include <string>

#include <CLI/CLI.hpp>

namespace aro {

struct CommandContext {
  int exit_code = 0;
  bool verbose = false;
};

using CommandSetup = void (*)(CLI::App& root, CommandContext& context);

// Adds a setup function; `order` sorts the --help listing.
int RegisterCommand(int order, CommandSetup setup);

// Returns the subcommand `name` of `parent`, creating it if needed, so that
// several files can add to one group such as `aro bench` or `aro env`.
inline CLI::App* FindSubcommand(CLI::App& parent, const std::string& name) {
  auto found = parent.get_subcommands([&name](CLI::App* a) { return a->get_name() == name; });
  return found.empty() ? nullptr : found.front();
}

inline CLI::App* GetOrAddGroup(CLI::App& parent, const std::string& name,
                               const std::string& description) {
  if (auto* existing = FindSubcommand(parent, name)) return existing;
  auto* group = parent.add_subcommand(name, description);
  group->require_subcommand(1);
  return group;
}

// Runs every registered setup on `root`.
void SetUpCommands(CLI::App& root, CommandContext& context);

}  // namespace aro

#define ARO_CONCAT_INNER(a, b) a##b
#define ARO_CONCAT(a, b) ARO_CONCAT_INNER(a, b)
#define ARO_REGISTER_COMMAND(order, fn) \
  static const int ARO_CONCAT(aro_command_, __LINE__) = ::aro::RegisterCommand(order, fn)

#endif  // ARO_APP_COMMAND_H_
