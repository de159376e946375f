// Minimal flag parsing for the gtgen sub-commands: --name VALUE, --name=VALUE
// and boolean --name. Unknown flags are errors naming the flag.
#ifndef GTGEN_CLIENT_FLAGS_H_
#define GTGEN_CLIENT_FLAGS_H_

#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace gtgen::client {

// Prints "gtgen: MESSAGE" on stderr and returns exit code 1 (the local
// commands' error path).
int Fail(const absl::Status& status);

class Flags {
 public:
  // `with_value`: flags that take a value; `booleans`: flags without one.
  // Positional arguments are collected in positional().
  static absl::StatusOr<Flags> Parse(const std::vector<std::string>& args,
                                     const std::set<std::string>& with_value,
                                     const std::set<std::string>& booleans);
  bool Has(const std::string& name) const { return values_.count(name) > 0; }
  std::optional<std::string> Get(const std::string& name) const;
  // INVALID_ARGUMENT naming the flag if the value is not a finite number.
  absl::StatusOr<double> GetDouble(const std::string& name, double default_value) const;
  absl::StatusOr<int> GetInt(const std::string& name, int default_value) const;
  const std::vector<std::string>& positional() const { return positional_; }

 private:
  std::map<std::string, std::string> values_;
  std::vector<std::string> positional_;
};

}  // namespace gtgen::client

#endif  // GTGEN_CLIENT_FLAGS_H_
