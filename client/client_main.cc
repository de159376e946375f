// gtgen: the command-line client. Thin: parses the sub-command and dispatches.
#include <iostream>
#include <string>
#include <vector>

#include "client/commands.h"

namespace {

void PrintUsage() {
  std::cerr << "usage: gtgen COMMAND [options]\n"
               "  local     --aircraft f4|PATH [--final-time S] [--grid N] [--threads N]\n"
               "            [--table-tolerance h=FT,gamma=RAD,cl=C,gain=FRACTION]\n"
               "            [--max-grid-points N]\n"
               "            [--delta-h FT] [--delta-gamma RAD] [--rtol R] [--variable-mass]\n"
               "            [--out table.json] [--json]\n"
               "            (without --grid: error-controlled grid, default tolerance h=5,\n"
               "            gamma=2e-4, cl=1e-4, gain=0.002; --grid N: fixed, uniform in ln)\n"
               "  check-table --table table.json [--points N] [--json]\n"
               "            (splines against the exact nominal values between the knots)\n"
               "  envelope  --aircraft f4|PATH --json\n"
               "  simulate  --table table.json --altitude-offset FT [--gamma-offset RAD]\n"
               "            [--energy FT] --json\n"
               "  bench     [--aircraft f4|PATH] [--grid N] [--threads N] [--json]\n"
               "  accuracy  [--aircraft f4|PATH] [--grid N] [--threads N] [--delta-h-list FT,...]\n"
               "            [--delta-gamma-list RAD,...] [--rtol-list R,...] [--own-nominal] [--json]\n"
            << "  climb     --min-time [--aircraft f4|PATH] [--nodes N] [--rtol R] [--constant-mass]\n"
               "            [--no-terrain-arc] [--path-every K] [--json]\n"
            << gtgen::client::ServiceUsage();
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    PrintUsage();
    return 2;
  }
  const std::string command = argv[1];
  const std::vector<std::string> args(argv + 2, argv + argc);
  if (command == "local") return gtgen::client::RunLocal(args);
  if (command == "envelope") return gtgen::client::RunEnvelope(args);
  if (command == "simulate") return gtgen::client::RunSimulate(args);
  if (command == "bench") return gtgen::client::RunBench(args);
  if (command == "accuracy") return gtgen::client::RunAccuracy(args);
  if (command == "climb") return gtgen::client::RunClimb(args);
  if (command == "check-table") return gtgen::client::RunCheckTable(args);
  if (command == "--help" || command == "-h" || command == "help") {
    PrintUsage();
    return 0;
  }
  const int rc = gtgen::client::RunServiceCommand(command, args);
  if (rc >= 0) return rc;
  std::cerr << "gtgen: unknown command '" << command << "'\n";
  PrintUsage();
  return 2;
}
