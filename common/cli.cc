#include "common/cli.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <iostream>
#include <sstream>

namespace gtgen::cli {

// Defined in the file cmake/version.cmake writes at build time.
const char* VersionText();

namespace {

// --help layout: "  --grid N      a fixed grid of N points (default: 40)"; the
// type name carries the unit (FT, RAD, S, N), the description the default,
// "required" and the environment variable read when the flag is not given.
class Formatter : public CLI::Formatter {
 public:
  Formatter() { column_width(28); }
  std::string make_option_opts(const CLI::Option* opt) const override {
    if (opt->get_type_size() == 0 || opt->get_type_name().empty()) return "";
    return " " + opt->get_type_name();
  }
  std::string make_option_desc(const CLI::Option* opt) const override {
    std::string d = opt->get_description();
    if (opt->get_required()) d += " (required)";
    if (opt->get_type_size() != 0 && !opt->get_default_str().empty()) {
      d += " (default: " + opt->get_default_str() + ")";
    }
    if (!opt->get_envname().empty()) d += " (env " + opt->get_envname() + ")";
    return d;
  }
};

std::string Quote(const std::string& s) { return "'" + s + "'"; }

bool ParseLong(const std::string& text, long* out) {
  if (text.empty()) return false;
  char* end = nullptr;
  errno = 0;
  const long v = std::strtol(text.c_str(), &end, 10);
  if (*end != '\0' || errno == ERANGE) return false;
  *out = v;
  return true;
}

bool ParseFinite(const std::string& text, double* out) {
  if (text.empty()) return false;
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(text.c_str(), &end);
  if (*end != '\0' || errno == ERANGE || !std::isfinite(v)) return false;
  *out = v;
  return true;
}

// A command-line word that names a flag (not a negative number).
bool LooksLikeFlag(const std::string& arg) {
  if (arg.size() < 2 || arg[0] != '-') return false;
  double ignored;
  return !ParseFinite(arg, &ignored);
}

int UsageError(const CLI::App* app, const std::string& message) {
  std::cerr << app->get_name() << ": " << message << " (see " << app->get_name() << " --help)\n";
  return kExitUsage;
}

}  // namespace

int ExitCodeFor(absl::StatusCode code) {
  switch (code) {
    case absl::StatusCode::kOk:
      return kExitOk;
    case absl::StatusCode::kInvalidArgument:
      return kExitUsage;
    case absl::StatusCode::kNotFound:
    case absl::StatusCode::kOutOfRange:
      return kExitNotFound;
    case absl::StatusCode::kUnavailable:
    case absl::StatusCode::kDeadlineExceeded:
      return kExitUnreachable;
    case absl::StatusCode::kUnauthenticated:
    case absl::StatusCode::kPermissionDenied:
      return kExitDenied;
    default:
      return kExitFailed;
  }
}

std::string ExitCodeHelp() {
  return "Exit status: 0 success; 1 the operation failed (job FAILED, no convergence, internal\n"
         "error); 2 bad usage or bad input (INVALID_ARGUMENT); 3 not found or out of range;\n"
         "4 the coordinator unreachable or a deadline passed; 5 not authenticated or not\n"
         "permitted. See docs/cli.md.";
}

std::string Version() { return VersionText(); }

std::unique_ptr<CLI::App> NewApp(const std::string& name, const std::string& description,
                                 bool with_version) {
  auto app = std::make_unique<CLI::App>(description, name);
  app->formatter(std::make_shared<Formatter>());
  app->allow_extras(true);  // named by Parse
  // A flag given twice: the last one counts (as with the parsers this replaces).
  app->option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  app->set_help_flag("-h,--help", "print this help on stdout and exit");
  if (with_version) app->set_version_flag("--version", Version(), "print the version and exit");
  app->footer(ExitCodeHelp());
  return app;
}

std::optional<int> Parse(CLI::App* app, std::vector<std::string> args) {
  std::reverse(args.begin(), args.end());  // CLI11 takes them last first
  try {
    app->parse(args);
  } catch (const CLI::CallForHelp&) {
    std::cout << app->help();
    return kExitOk;
  } catch (const CLI::CallForAllHelp&) {
    std::cout << app->help("", CLI::AppFormatMode::All);
    return kExitOk;
  } catch (const CLI::CallForVersion& e) {
    std::cout << app->get_name() << " " << e.what() << "\n";
    return kExitOk;
  } catch (const CLI::ParseError& e) {
    return UsageError(app, e.what());
  }
  const std::vector<std::string> extras = app->remaining();
  if (!extras.empty()) {
    const std::string& first = extras.front();
    if (LooksLikeFlag(first)) return UsageError(app, "unknown flag " + first.substr(0, first.find('=')));
    return UsageError(app, "unexpected argument " + Quote(first));
  }
  return std::nullopt;
}

std::optional<int> Parse(CLI::App* app, int argc, const char* const* argv) {
  return Parse(app, std::vector<std::string>(argv + std::min(argc, 1), argv + argc));
}

CLI::Validator Integer(long lo, long hi) {
  return CLI::Validator(
      [lo, hi](std::string& text) -> std::string {
        long v = 0;
        if (ParseLong(text, &v) && v >= lo && v <= hi) return "";
        if (lo <= -1000000000L && hi >= 1000000000L) return Quote(text) + ": not an integer";
        std::ostringstream m;
        m << Quote(text) << ": expected an integer in [" << lo << ", " << hi << "]";
        return m.str();
      },
      "", "integer");
}

CLI::Validator Number() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        double v = 0;
        return ParseFinite(text, &v) ? "" : Quote(text) + ": not a finite number";
      },
      "", "number");
}

CLI::Validator PositiveNumber() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        double v = 0;
        return ParseFinite(text, &v) && v > 0 ? "" : Quote(text) + ": not a number > 0";
      },
      "", "positive");
}

CLI::Validator PositiveList() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        std::stringstream in(text);
        std::string item;
        int n = 0;
        while (std::getline(in, item, ',')) {
          double v = 0;
          if (!ParseFinite(item, &v) || v <= 0) {
            return Quote(text) + ": " + Quote(item) + " is not a positive number";
          }
          ++n;
        }
        return n > 0 ? "" : Quote(text) + ": empty list";
      },
      "", "list");
}

CLI::Validator NumberList() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        std::stringstream in(text);
        std::string item;
        int n = 0;
        while (std::getline(in, item, ',')) {
          double v = 0;
          // Spaces around an entry are allowed ("0, 15, 30").
          const size_t a = item.find_first_not_of(' '), b = item.find_last_not_of(' ');
          if (a == std::string::npos || !ParseFinite(item.substr(a, b - a + 1), &v)) {
            return Quote(text) + ": " + Quote(item) +
                   " is not a number (give numbers separated by commas, e.g. 0,15,30)";
          }
          ++n;
        }
        return n > 0 ? "" : Quote(text) + ": empty list";
      },
      "", "numbers");
}

std::vector<double> ParseList(const std::string& text) {
  std::vector<double> out;
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) out.push_back(std::strtod(item.c_str(), nullptr));
  return out;
}

std::string EnvironmentHelp(const std::vector<std::pair<std::string, std::string>>& variables) {
  std::string out = "Environment:\n";
  for (const auto& [name, what] : variables) {
    out += "  " + name + std::string(name.size() < 20 ? 20 - name.size() : 1, ' ') + what + "\n";
  }
  return out + "\n";
}

}  // namespace gtgen::cli
