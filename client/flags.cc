#include "client/flags.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <iostream>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace gtgen::client {

int Fail(const absl::Status& status) {
  std::cerr << "gtgen: " << status.message() << "\n";
  return 1;
}

absl::StatusOr<Flags> Flags::Parse(const std::vector<std::string>& args,
                                   const std::set<std::string>& with_value,
                                   const std::set<std::string>& booleans) {
  Flags flags;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& arg = args[i];
    if (arg.rfind("--", 0) != 0) {
      flags.positional_.push_back(arg);
      continue;
    }
    std::string name = arg.substr(2);
    std::optional<std::string> value;
    if (const size_t eq = name.find('='); eq != std::string::npos) {
      value = name.substr(eq + 1);
      name = name.substr(0, eq);
    }
    if (booleans.count(name)) {
      if (value) return absl::InvalidArgumentError(absl::StrCat("--", name, " takes no value"));
      flags.values_[name] = "true";
    } else if (with_value.count(name)) {
      if (!value) {
        if (i + 1 >= args.size()) {
          return absl::InvalidArgumentError(absl::StrCat("--", name, ": missing value"));
        }
        value = args[++i];
      }
      flags.values_[name] = *value;
    } else {
      return absl::InvalidArgumentError(absl::StrCat("unknown flag --", name));
    }
  }
  return flags;
}

std::optional<std::string> Flags::Get(const std::string& name) const {
  auto it = values_.find(name);
  if (it == values_.end()) return std::nullopt;
  return it->second;
}

absl::StatusOr<double> Flags::GetDouble(const std::string& name, double default_value) const {
  auto v = Get(name);
  if (!v) return default_value;
  char* end = nullptr;
  errno = 0;
  const double d = std::strtod(v->c_str(), &end);
  if (v->empty() || *end != '\0' || errno == ERANGE || !std::isfinite(d)) {
    return absl::InvalidArgumentError(
        absl::StrCat("--", name, " = '", *v, "': not a finite number"));
  }
  return d;
}

absl::StatusOr<int> Flags::GetInt(const std::string& name, int default_value) const {
  auto v = Get(name);
  if (!v) return default_value;
  char* end = nullptr;
  errno = 0;
  const long n = std::strtol(v->c_str(), &end, 10);
  if (v->empty() || *end != '\0' || errno == ERANGE || n < -1000000000L || n > 1000000000L) {
    return absl::InvalidArgumentError(absl::StrCat("--", name, " = '", *v, "': not an integer"));
  }
  return static_cast<int>(n);
}

}  // namespace gtgen::client
