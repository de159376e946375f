#include "client/flags.h"

#include <filesystem>
#include <iostream>

#include "absl/strings/str_cat.h"

namespace gtgen::client {

int Fail(const absl::Status& status) {
  std::cerr << "gtgen: " << status.message() << "\n";
  return cli::ExitCodeFor(status.code());
}

CLI::Option* AddAircraftFlag(CLI::App* app, std::string* aircraft) {
  *aircraft = "f4";
  return app
      ->add_option("--aircraft", *aircraft,
                   "a built-in aircraft (f4, seed-interceptor) or an aircraft.json (or its folder)")
      ->type_name("f4|PATH")
      ->capture_default_str();
}

CLI::Option* AddJsonFlag(CLI::App* app, bool* json, const std::string& what) {
  return app->add_flag("--json", *json, what.empty() ? "print JSON on stdout" : what)
      ->disable_flag_override();
}

CLI::Option* AddThreadsFlag(CLI::App* app, int* threads, const std::string& what) {
  return app->add_option("--threads", *threads, what)
      ->type_name("N")
      ->check(cli::Integer(1, 256))
      ->capture_default_str();
}

absl::Status WriteError(const std::string& flag, const std::string& path) {
  const std::filesystem::path p(path);
  const std::filesystem::path folder = p.has_parent_path() ? p.parent_path() : ".";
  std::error_code ec;
  if (!std::filesystem::is_directory(folder, ec)) {
    return absl::NotFoundError(
        absl::StrCat(flag, " ", path, ": the folder ", folder.string(), " does not exist"));
  }
  return absl::PermissionDeniedError(absl::StrCat(flag, " ", path, ": cannot write the file"));
}

}  // namespace gtgen::client
