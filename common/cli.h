// The command-line conventions of gtgen, gtgen-coordinator and gtgen-worker,
// written once (issue 20), over CLI11:
//  - exit codes (ExitCode, ExitCodeFor): one convention whichever side caught
//    the mistake, the client or the coordinator;
//  - the version (Version(): CMake's project version and the git revision,
//    written at build time by cmake/version.cmake);
//  - an App (NewApp) whose --help goes to stdout with each option's unit,
//    default and environment variable, and Parse, which refuses unknown flags
//    and stray positional arguments with exit code 2 and one line naming them;
//  - validators for numbers (Integer, Number, PositiveNumber) with one
//    message style, "--flag: 'text': not an integer in [1, 64]".
// Adding a flag to a program is one add_option/add_flag line.
#ifndef GTGEN_COMMON_CLI_H_
#define GTGEN_COMMON_CLI_H_

#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "absl/status/status.h"

namespace gtgen::cli {

// The exit codes of all three programs (docs/cli.md).
enum ExitCode : int {
  kExitOk = 0,           // success
  kExitFailed = 1,       // the operation failed: job FAILED, no convergence, internal error
  kExitUsage = 2,        // bad usage or bad input: unknown flag, bad value, INVALID_ARGUMENT
  kExitNotFound = 3,     // NOT_FOUND or OUT_OF_RANGE: no such job or file, energy outside a table
  kExitUnreachable = 4,  // the coordinator unreachable (UNAVAILABLE) or a deadline passed
  kExitDenied = 5,       // UNAUTHENTICATED or PERMISSION_DENIED
};

// The exit code of a command that ended with `code` (OK -> 0).
int ExitCodeFor(absl::StatusCode code);

// The exit-code table as help text (the footer of every --help).
std::string ExitCodeHelp();

// "0.1.0 (git 0123456789ab)"; "(git unknown)" outside a git checkout.
std::string Version();

// An App named `name` (as it appears in the usage line, e.g. "gtgen local")
// with `description`, the gtgen help layout, --help and, if `with_version`,
// --version. Extras are collected so that Parse can name them.
std::unique_ptr<CLI::App> NewApp(const std::string& name, const std::string& description,
                                 bool with_version = false);

// Parses `args` (without the program and sub-command names) into `app`.
// nullopt: go on and run the command. Otherwise the exit code to return at
// once: 0 after --help or --version (printed on stdout), 2 after a usage
// error (one line "NAME: message (see NAME --help)" on stderr), naming an
// unknown flag ("unknown flag --bogus") or a stray argument ("unexpected
// argument 'extra'").
std::optional<int> Parse(CLI::App* app, std::vector<std::string> args);
std::optional<int> Parse(CLI::App* app, int argc, const char* const* argv);

// Validators, checked on the text before CLI11 converts it.
// An integer in [lo, hi].
CLI::Validator Integer(long lo, long hi);
// A finite number (rejects nan, inf and trailing text).
CLI::Validator Number();
// A finite number > 0.
CLI::Validator PositiveNumber();
// A comma-separated list of finite numbers > 0 (e.g. --delta-h-list 5,0.5).
CLI::Validator PositiveList();
// A comma-separated list of finite numbers (e.g. --heading-to-go-deg 0,15,30).
CLI::Validator NumberList();
// `text` as such a list (after PositiveList or NumberList accepted it).
std::vector<double> ParseList(const std::string& text);

// The help footer lines naming an environment variable (and a blank line).
std::string EnvironmentHelp(const std::vector<std::pair<std::string, std::string>>& variables);

}  // namespace gtgen::cli

#endif  // GTGEN_COMMON_CLI_H_
