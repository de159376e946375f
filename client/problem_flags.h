// The problem-option flags shared by `gtgen local` and `gtgen submit`, read
// in one place: --final-time S, --grid N, --table-tolerance LIST,
// --max-grid-points N, --delta-h FT, --delta-gamma RAD, --rtol R,
// --heading-to-go-deg LIST (comma-separated degrees: a 3-D lattice), --delta-psi RAD, --variable-mass, and --no-reuse-nominal (submit only; a local run
// has no stored nominal to reuse). Thread-safe: pure functions.
#ifndef GTGEN_CLIENT_PROBLEM_FLAGS_H_
#define GTGEN_CLIENT_PROBLEM_FLAGS_H_

#include <optional>
#include <set>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "client/flags.h"
#include "core/problem_options.h"

namespace gtgen::client {

// The names of the value flags above, for Flags::Parse.
extern const std::set<std::string> kProblemValueFlags;

// The problem-option flags a command was given; unset: not given.
struct ProblemFlags {
  std::optional<double> final_time_s;      // --final-time [s]
  std::optional<int> grid_points;          // --grid
  std::optional<core::TableTolerance> table_tolerance;  // --table-tolerance h=FT,gamma=RAD,cl=C,gain=F
  std::optional<int> max_grid_points;      // --max-grid-points
  std::optional<double> delta_h_ft;        // --delta-h [ft]
  std::optional<double> delta_gamma_rad;   // --delta-gamma [rad]
  std::optional<double> integration_rtol;  // --rtol (CVODES relative tolerance)
  std::optional<std::vector<double>> heading_to_go_deg;  // --heading-to-go-deg 0,15,30 [deg]
  std::optional<double> delta_psi_rad;     // --delta-psi [rad]
  bool variable_mass = false;              // --variable-mass
  bool no_reuse_nominal = false;           // --no-reuse-nominal

  // `options` with each flag given written over it.
  core::ProblemOptions ApplyTo(core::ProblemOptions options) const;
};

// The flags of `flags` above. INVALID_ARGUMENT naming the flag if a value is
// not a number; nothing else is checked here (core::ValidateOptions and the
// coordinator do that).
absl::StatusOr<ProblemFlags> ParseProblemFlags(const Flags& flags);

// `a` and `b` together.
std::set<std::string> FlagNames(std::set<std::string> a, const std::set<std::string>& b);

}  // namespace gtgen::client

#endif  // GTGEN_CLIENT_PROBLEM_FLAGS_H_
