#include "client/commands.h"

namespace gtgen::client {

std::vector<Command> InProcessCommands() {
  return {LocalCommand(),    CheckTableCommand(), SimulateCommand(), EnvelopeCommand(),
          ClimbCommand(),    AccuracyCommand(),   BenchCommand()};
}

std::unique_ptr<CLI::App> CommandApp(const Command& command, CommandMain* main) {
  auto app = cli::NewApp("gtgen " + command.name, command.summary);
  *main = command.setup(app.get());
  return app;
}

int RunCommand(const Command& command, const std::vector<std::string>& args) {
  CommandMain main;
  auto app = CommandApp(command, &main);
  if (std::optional<int> rc = cli::Parse(app.get(), args)) return *rc;
  return main();
}

int RunServiceCommand(const std::string& name, const std::vector<std::string>& args) {
  for (const Command& c : ServiceCommands()) {
    if (c.name == name) return RunCommand(c, args);
  }
  return -1;
}

}  // namespace gtgen::client
