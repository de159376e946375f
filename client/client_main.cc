// gtgen: the command-line client. Thin: finds the sub-command and runs it
// (client/commands.h); `gtgen --help` lists them, `gtgen COMMAND --help`
// gives a command's flags.
#include <iostream>
#include <string>
#include <vector>

#include "client/commands.h"
#include "common/cli.h"

namespace {

using gtgen::client::Command;

void PrintUsage(std::ostream& out, const std::vector<Command>& local,
                const std::vector<Command>& service) {
  out << "gtgen " << gtgen::cli::Version()
      << ": neighboring-optimal guidance gain tables for climb-dash energy management\n"
         "Usage: gtgen COMMAND [OPTIONS]     gtgen COMMAND --help: the command's options\n"
         "       gtgen --version\n\n"
         "In-process commands (no server):\n";
  auto list = [&](const std::vector<Command>& commands) {
    for (const Command& c : commands) {
      out << "  " << c.name << std::string(c.name.size() < 13 ? 13 - c.name.size() : 1, ' ')
          << c.summary << "\n";
    }
  };
  list(local);
  if (!service.empty()) {
    out << "\nService commands (talk to a gtgen-coordinator over gRPC):\n";
    list(service);
    out << "\n"
        << gtgen::cli::EnvironmentHelp(
               {{"GTGEN_COORDINATOR", "the coordinator's HOST:PORT when --coordinator is not "
                                      "given (else 127.0.0.1:50051)"},
                {"GTGEN_TOKEN_FILE", "the bearer-token file when --token-file is not given"}});
  } else {
    out << "\n";
  }
  out << gtgen::cli::ExitCodeHelp() << "\n";
}

}  // namespace

int main(int argc, char** argv) {
  const std::vector<Command> local = gtgen::client::InProcessCommands();
  const std::vector<Command> service = gtgen::client::ServiceCommands();
  if (argc < 2) {
    PrintUsage(std::cerr, local, service);
    return gtgen::cli::kExitUsage;
  }
  const std::string first = argv[1];
  std::vector<std::string> args(argv + 2, argv + argc);
  if (first == "--help" || first == "-h" || first == "help") {
    if (first == "help" && !args.empty()) {  // gtgen help COMMAND
      std::vector<std::string> help = {"--help"};
      args.swap(help);
      const std::string name = help[0];
      for (const auto* commands : {&local, &service}) {
        for (const Command& c : *commands) {
          if (c.name == name) return gtgen::client::RunCommand(c, args);
        }
      }
      std::cerr << "gtgen: unknown command '" << name << "' (see gtgen --help)\n";
      return gtgen::cli::kExitUsage;
    }
    PrintUsage(std::cout, local, service);
    return gtgen::cli::kExitOk;
  }
  if (first == "--version") {
    if (!args.empty()) {
      std::cerr << "gtgen: unexpected argument '" << args[0] << "' (see gtgen --help)\n";
      return gtgen::cli::kExitUsage;
    }
    std::cout << "gtgen " << gtgen::cli::Version() << "\n";
    return gtgen::cli::kExitOk;
  }
  for (const auto* commands : {&local, &service}) {
    for (const Command& c : *commands) {
      if (c.name == first) return gtgen::client::RunCommand(c, args);
    }
  }
  if (first.rfind("-", 0) == 0) {
    std::cerr << "gtgen: unknown flag " << first << " before the command (see gtgen --help)\n";
  } else {
    std::cerr << "gtgen: unknown command '" << first << "' (see gtgen --help)\n";
  }
  return gtgen::cli::kExitUsage;
}
