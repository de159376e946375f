#include "client/problem_flags.h"

#include <type_traits>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "common/status_macros.h"

namespace gtgen::client {

const std::set<std::string> kProblemValueFlags = {
    "final-time", "grid", "table-tolerance", "max-grid-points", "delta-h", "delta-gamma", "rtol",
    "heading-to-go-deg", "delta-psi"};

core::ProblemOptions ProblemFlags::ApplyTo(core::ProblemOptions options) const {
  if (final_time_s) options.final_time_s = *final_time_s;
  if (grid_points) options.grid_points = *grid_points;
  if (table_tolerance) options.table_tolerance = *table_tolerance;
  if (max_grid_points) options.max_grid_points = *max_grid_points;
  if (delta_h_ft) options.delta_h_ft = *delta_h_ft;
  if (delta_gamma_rad) options.delta_gamma_rad = *delta_gamma_rad;
  if (integration_rtol) options.integration_rtol = *integration_rtol;
  if (heading_to_go_deg) options.heading_to_go_deg = *heading_to_go_deg;
  if (delta_psi_rad) options.delta_psi_rad = *delta_psi_rad;
  if (variable_mass) options.variable_mass = true;
  if (no_reuse_nominal) options.reuse_nominal = false;
  return options;
}

namespace {

// The value of --name into *out if given.
template <typename T>
absl::Status Read(const Flags& flags, const std::string& name, std::optional<T>* out) {
  if (!flags.Has(name)) return absl::OkStatus();
  if constexpr (std::is_same_v<T, int>) {
    GTGEN_ASSIGN_OR_RETURN(*out, flags.GetInt(name, 0));
  } else {
    GTGEN_ASSIGN_OR_RETURN(*out, flags.GetDouble(name, 0.0));
  }
  return absl::OkStatus();
}

// "0,15,30" -> {0, 15, 30}; INVALID_ARGUMENT naming the flag and the entry.
absl::StatusOr<std::vector<double>> ParseDegreeList(const std::string& text) {
  std::vector<double> out;
  for (absl::string_view part : absl::StrSplit(text, ',')) {
    double v = 0.0;
    if (!absl::SimpleAtod(absl::StripAsciiWhitespace(part), &v)) {
      return absl::InvalidArgumentError(absl::StrCat(
          "--heading-to-go-deg: '", part.substr(0, 32),
          "' is not a number (give degrees separated by commas, e.g. 0,15,30)"));
    }
    out.push_back(v);
  }
  return out;
}

}  // namespace

absl::StatusOr<ProblemFlags> ParseProblemFlags(const Flags& flags) {
  ProblemFlags given;
  GTGEN_RETURN_IF_ERROR(Read(flags, "final-time", &given.final_time_s));
  GTGEN_RETURN_IF_ERROR(Read(flags, "grid", &given.grid_points));
  if (auto text = flags.Get("table-tolerance")) {
    GTGEN_ASSIGN_OR_RETURN(given.table_tolerance, core::ParseTableTolerance(*text));
  }
  GTGEN_RETURN_IF_ERROR(Read(flags, "max-grid-points", &given.max_grid_points));
  GTGEN_RETURN_IF_ERROR(Read(flags, "delta-h", &given.delta_h_ft));
  GTGEN_RETURN_IF_ERROR(Read(flags, "delta-gamma", &given.delta_gamma_rad));
  GTGEN_RETURN_IF_ERROR(Read(flags, "rtol", &given.integration_rtol));
  if (auto text = flags.Get("heading-to-go-deg")) {
    GTGEN_ASSIGN_OR_RETURN(given.heading_to_go_deg, ParseDegreeList(*text));
  }
  GTGEN_RETURN_IF_ERROR(Read(flags, "delta-psi", &given.delta_psi_rad));
  given.variable_mass = flags.Has("variable-mass");
  given.no_reuse_nominal = flags.Has("no-reuse-nominal");
  return given;
}

std::set<std::string> FlagNames(std::set<std::string> a, const std::set<std::string>& b) {
  a.insert(b.begin(), b.end());
  return a;
}

}  // namespace gtgen::client
