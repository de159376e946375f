// The problem-option flags shared by `gtgen local` and `gtgen submit`,
// defined in one place (AddProblemFlags): --final-time S, --grid N,
// --table-tolerance LIST, --max-grid-points N, --delta-h FT, --delta-gamma
// RAD, --rtol R, --heading-to-go-deg LIST (comma-separated degrees: a 3-D
// lattice), --delta-psi RAD, --variable-mass, and --no-reuse-nominal (submit only; a
// local run has no stored nominal to reuse). A new problem flag is one line
// in AddProblemFlags (and its field below). Thread-safe: pure functions.
#ifndef GTGEN_CLIENT_PROBLEM_FLAGS_H_
#define GTGEN_CLIENT_PROBLEM_FLAGS_H_

#include <optional>
#include <string>
#include <vector>

#include "common/cli.h"
#include "core/problem_options.h"

namespace gtgen::client {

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
  std::optional<std::string> start_rule;   // --start-rule
  bool variable_mass = false;              // --variable-mass
  bool no_reuse_nominal = false;           // --no-reuse-nominal

  // `options` with each flag given written over it.
  core::ProblemOptions ApplyTo(core::ProblemOptions options) const;
  // True if any problem flag was given.
  bool Any() const;
};

// Adds the problem flags to `app` (group "Problem options"), parsed into
// *given, which must outlive the parse. A value that is not a number (or a
// tolerance list that does not parse) is a usage error naming the flag;
// nothing else is checked here (core::ValidateOptions and the coordinator do
// that). `with_reuse_nominal`: add --no-reuse-nominal (submit).
void AddProblemFlags(CLI::App* app, ProblemFlags* given, bool with_reuse_nominal);

}  // namespace gtgen::client

#endif  // GTGEN_CLIENT_PROBLEM_FLAGS_H_
