// Helpers of the gtgen sub-commands over common/cli.h: the error path and the
// flags several commands share.
#ifndef GTGEN_CLIENT_FLAGS_H_
#define GTGEN_CLIENT_FLAGS_H_

#include <string>

#include "absl/status/status.h"
#include "common/cli.h"

namespace gtgen::client {

// Prints "gtgen: MESSAGE" on stderr and returns the exit code of the
// status's code (cli::ExitCodeFor: INVALID_ARGUMENT 2, NOT_FOUND 3, ...).
int Fail(const absl::Status& status);

// --aircraft f4|PATH (default f4) into *aircraft.
CLI::Option* AddAircraftFlag(CLI::App* app, std::string* aircraft);
// --json into *json.
CLI::Option* AddJsonFlag(CLI::App* app, bool* json, const std::string& what = "");
// --threads N in [1, 256] into *threads (its value is the default shown).
CLI::Option* AddThreadsFlag(CLI::App* app, int* threads, const std::string& what);

// NOT_FOUND naming `flag` if the folder `path` is to be written in does not
// exist, PERMISSION_DENIED if the file cannot be written otherwise; checked
// after a failed write.
absl::Status WriteError(const std::string& flag, const std::string& path);

}  // namespace gtgen::client

#endif  // GTGEN_CLIENT_FLAGS_H_
