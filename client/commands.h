// Sub-commands of the `gtgen` executable. Each is a Command: its name, a
// one-line summary, and Setup, which adds its flags to a CLI11 App and
// returns the function that runs it once they are parsed; that function
// returns the process exit code (common/cli.h) and prints errors as one line
// on stderr.
//   local_commands.cc:      local, envelope, simulate, bench (in-process, no server)
//   accuracy_command.cc:    accuracy
//   climb_command.cc:       climb
//   table_check_command.cc: check-table
//   service_commands.cc:    submit, watch, status, jobs, cancel, query, export
#ifndef GTGEN_CLIENT_COMMANDS_H_
#define GTGEN_CLIENT_COMMANDS_H_

#include <functional>
#include <string>
#include <vector>

#include "common/cli.h"

namespace gtgen::client {

using CommandMain = std::function<int()>;

struct Command {
  std::string name;
  std::string summary;
  std::function<CommandMain(CLI::App*)> setup;
};

// The in-process commands (local, check-table, envelope, simulate, bench,
// accuracy, climb) and the service commands (empty when built without the
// service), in the order `gtgen --help` lists them.
std::vector<Command> InProcessCommands();
std::vector<Command> ServiceCommands();
// Each file's commands (InProcessCommands joins them).
Command LocalCommand();
Command EnvelopeCommand();
Command SimulateCommand();
Command BenchCommand();
Command AccuracyCommand();
Command ClimbCommand();
Command CheckTableCommand();

// The App of `command`, named "gtgen NAME", with its flags added; *main is
// set to its run function.
std::unique_ptr<CLI::App> CommandApp(const Command& command, CommandMain* main);
// Parses `args` (after the sub-command name) and runs `command`: its exit code.
int RunCommand(const Command& command, const std::vector<std::string>& args);
// The service command `name` run with `args`; -1 if there is no such command.
int RunServiceCommand(const std::string& name, const std::vector<std::string>& args);

}  // namespace gtgen::client

#endif  // GTGEN_CLIENT_COMMANDS_H_
