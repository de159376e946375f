// The options of a gain-table job (the flags of `gtgen local` / `gtgen submit`),
// their validation and their JSON form. Thread-safe: plain values and pure
// functions.
#ifndef GTGEN_CORE_PROBLEM_OPTIONS_H_
#define GTGEN_CORE_PROBLEM_OPTIONS_H_

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/aircraft.h"
#include "core/grid_refinement.h"

namespace gtgen::core {

// Cap on the points of an error-controlled grid (issue 15: the default F-4
// table needs 60, the variable-mass F-4 58; the seed-interceptor 106, its
// gains' 0.2 % through its fast pull-up and transonic climb: 75 without the
// gains' tolerance; docs/numerical-results.md). A bound on a job's size, not
// part of the accuracy: a grid that reaches it says the tolerance was not met.
inline constexpr int kDefaultMaxGridPoints = 160;
// The grid of documents written before the error-controlled grid existed:
// fixed, 40 points.
inline constexpr int kLegacyGridPoints = 40;

// Headings-to-go of a 3-D lattice: below a reversal [deg], at most this many.
inline constexpr double kMaxHeadingToGoDeg = 180.0;
inline constexpr int kMaxLatticeHeadings = 64;

// How a 3-D lattice member's start altitude is chosen (DESIGN-3D.md "The
// family of reference paths"; heading_lattice.h):
//   kSymmetricNominal: the symmetric nominal's h*(e) at every heading;
//   kEnergyTurn: h*(e) shifted by the energy-turn model's altitude change
//     h_ET(e, psi) - h_ET(e, 0) at the member's own lambda_E, lambda_chi
//     (energy_turn.h), so that heading 0 stays the symmetric table.
// The default is kSymmetricNominal: in the closed loop kEnergyTurn was no
// better (worse from two of seven starts), failed 12 of the default lattice's
// points and cost 4.6x the CPU (docs/numerical-results.md).
enum class StartRule { kSymmetricNominal, kEnergyTurn };
// "symmetric_nominal", "energy_turn".
const char* StartRuleName(StartRule rule);
// INVALID_ARGUMENT naming the field for any other name.
absl::StatusOr<StartRule> StartRuleFromName(const std::string& name);

struct ProblemOptions {
  double final_time_s = 0.0;        // 0: chosen so that the final load factor is within 1% of 1
  // The energy grid. grid_points > 0: a fixed grid of that many points
  // uniform in ln(E_d - E), splines in ln(E_d - E) (`--grid N`, the rule
  // before the error-controlled grid). 0 (the default): the error-controlled
  // grid of grid_refinement.h, at most max_grid_points points, chosen so that
  // the splines meet table_tolerance between the knots.
  int grid_points = 0;
  TableTolerance table_tolerance;
  int max_grid_points = kDefaultMaxGridPoints;
  double delta_h_ft = 0.05;         // altitude perturbation of the neighbor solves
  double delta_gamma_rad = 1e-7;    // path-angle perturbation of the neighbor solves
  double integration_rtol = 1e-11;  // CVODES relative tolerance of every arc
  // The lattice's headings-to-go [deg]: {0} is symmetric flight (the
  // default); a longer list makes a 3-D job (heading_lattice.h): strictly
  // increasing from 0, below kMaxHeadingToGoDeg, at most kMaxLatticeHeadings.
  std::vector<double> heading_to_go_deg = {0.0};
  // Heading-to-go perturbation of a 3-D job's neighbor solves [rad]. On the
  // F-4 (headings 0, 5, 10 deg, grid 8): 1e-7 gives du_v/dpsi (~1e-3 at 5 deg)
  // only 5 digits against the exact gain (43 % of the points reach 6) and
  // 1e-4 costs the one-sided quotients their 4 digits (53 %); 3e-6 gives 100 %
  // and 86 % (docs/numerical-results.md).
  double delta_psi_rad = 3e-6;
  // The start altitude of a 3-D lattice member (heading_lattice.h; the path
  // angle is the symmetric nominal's gamma*(e) under both rules).
  StartRule start_rule = StartRule::kSymmetricNominal;
  // Weight as a state (report §2.11.1, mass_nominal.h): dW/dt = -T/Isp with
  // the aircraft's specific_impulse_s, lambda_W(t_f) = 0. Off: constant weight.
  bool variable_mass = false;
  // The service may take the nominal path from an earlier job of the same
  // aircraft and nominal problem (SameNominalProblem; ReuseNominal) instead
  // of solving it again. The table is bit-identical either way.
  bool reuse_nominal = true;
};

// True if nominals solved under `a` and `b` are the same path: the options
// the nominal depends on (integration_rtol, final_time_s, variable_mass) are
// equal. The grid, the perturbations and reuse_nominal do not enter it.
bool SameNominalProblem(const ProblemOptions& a, const ProblemOptions& b);
// A text equal for two options exactly when SameNominalProblem is true (the
// doubles in hexadecimal, so that equal values give equal text).
std::string NominalProblemKey(const ProblemOptions& options);

// INVALID_ARGUMENT naming the field: grid_points < 0, 1 or > 2000,
// max_grid_points outside [kInitialIntervals + 1, 2000], a table_tolerance
// field not finite and > 0 (ValidateTableTolerance), delta_h_ft or
// delta_gamma_rad not finite or <= 0, final_time_s < 0 or not finite (0 = auto),
// integration_rtol outside [1e-14, 1e-6], heading_to_go_deg not {0} or a
// strictly increasing list from 0 below kMaxHeadingToGoDeg (at most
// kMaxLatticeHeadings), delta_psi_rad not finite or outside (0, 0.1], a 3-D
// lattice with variable_mass (the 3-D system has constant weight).
absl::Status ValidateOptions(const ProblemOptions& options);
// ValidateOptions; final_time_s within what the aircraft can fly
// (ValidateFinalTimeFor, core/final_time_bound.h); the perturbations above
// the solves' noise floor (ValidatePerturbationsFor,
// core/perturbation_checks.h); for variable_mass an
// aircraft with specific_impulse_s.
absl::Status ValidateOptionsFor(const Aircraft& aircraft, const ProblemOptions& options);

nlohmann::json ToJson(const ProblemOptions& options);
// Absent fields take their defaults; the result is validated (ValidateOptions).
absl::StatusOr<ProblemOptions> ProblemOptionsFromJson(const nlohmann::json& j);

}  // namespace gtgen::core

#endif  // GTGEN_CORE_PROBLEM_OPTIONS_H_
