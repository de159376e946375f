// Sub-commands of the `gtgen` executable. Each returns the process exit code
// and prints errors as one line on stderr.
//   local_commands.cc:   local, envelope, simulate (in-process, no server)
//   service_commands.cc: submit, watch, status, jobs, cancel, query, export
#ifndef GTGEN_CLIENT_COMMANDS_H_
#define GTGEN_CLIENT_COMMANDS_H_

#include <string>
#include <vector>

namespace gtgen::client {

// args exclude the program name and the sub-command.
int RunLocal(const std::vector<std::string>& args);
int RunEnvelope(const std::vector<std::string>& args);
int RunSimulate(const std::vector<std::string>& args);
int RunBench(const std::vector<std::string>& args);
// accuracy_command.cc: accuracy (gain accuracy versus delta_h, delta_gamma, rtol).
int RunAccuracy(const std::vector<std::string>& args);
// climb_command.cc: climb --min-time (Bryson's F-4 minimum-time climb).
int RunClimb(const std::vector<std::string>& args);

// table_check_command.cc: check-table (a table's splines against the exact
// values of its nominal at energies between the knots; issue 15).
int RunCheckTable(const std::vector<std::string>& args);

// Returns -1 if `command` is not a service command.
int RunServiceCommand(const std::string& command, const std::vector<std::string>& args);
// Usage lines of the service commands (empty when built without the service).
std::string ServiceUsage();

}  // namespace gtgen::client

#endif  // GTGEN_CLIENT_COMMANDS_H_
