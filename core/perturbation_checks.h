// Checks of a job's perturbations against the solves' noise (issue 19, item
// 6): the floor below which a neighbor quotient is dominated by the solve's
// accuracy (refused before anything is solved), and the flag on gain points
// whose one-sided quotients agree to fewer than kMinAgreementDigits digits
// (recorded in the table's metadata). Thread-safe: pure functions.
//
// The noise model: a neighbor solve's initial control carries an error of
// about rtol_solve x scale_x in the perturbed state x, so a quotient
// (u(x + delta) - u(x - delta)) / (2 delta) carries a relative error of about
// rtol_solve x scale_x / delta. rtol_solve is kChordRtol = 1e-15, the
// tolerance of the neighbor solves' residual integrations, whatever the job's
// integration_rtol (which sets only their Jacobians: docs/accuracy.md, where
// the rtol sweep 1e-12 .. 1e-7 leaves the quotients' accuracy unchanged and
// the Delta-h sweep's error grows as 1 / delta below 5e-4 ft); scale_x is the
// shooting scale of the state (nominal.h ShootingScale: max(dash altitude,
// 1e4 ft) for h, 1 rad for gamma and psi). The floor is where that error
// reaches 10^-kMinAgreementDigits:
//   floor_x = 10^kMinAgreementDigits x kChordRtol x scale_x.
// On the F-4 (altitude scale 2.35e4 ft): delta_h_ft >= 2.3e-9 ft,
// delta_gamma_rad and delta_psi_rad >= 1e-13 rad. The 5e-324 ft and
// 1e-12 ft (its quotients off by 100x, as the model predicts) are refused;
// the defaults (0.05 ft, 1e-7 rad, 3e-6 rad) are 7 orders above.
#ifndef GTGEN_CORE_PERTURBATION_CHECKS_H_
#define GTGEN_CORE_PERTURBATION_CHECKS_H_

#include <vector>

#include <nlohmann/json.hpp>

#include "absl/status/status.h"
#include "core/aircraft.h"
#include "core/gain_lattice.h"
#include "core/gain_table.h"
#include "core/problem_options.h"

namespace gtgen::core {

// Digits the one-sided quotients of a gain point should agree to at least;
// also the accuracy the noise floor leaves a quotient.
inline constexpr double kMinAgreementDigits = 2.0;

struct PerturbationNoiseFloor {
  double delta_h_ft = 0.0;
  double delta_gamma_rad = 0.0;
  double delta_psi_rad = 0.0;
};
// The floors of the file comment for `aircraft` (its dash point gives the
// altitude scale). Errors: those of FindDashPoint.
absl::StatusOr<PerturbationNoiseFloor> PerturbationNoiseFloorFor(const Aircraft& aircraft);

// INVALID_ARGUMENT naming the field, its floor and the noise floor's rule if
// delta_h_ft, delta_gamma_rad or (for a 3-D job) delta_psi_rad is below its
// floor.
absl::Status ValidatePerturbationsFor(const Aircraft& aircraft, const ProblemOptions& options);

// The gain points whose one-sided quotients agree to fewer than
// kMinAgreementDigits digits: {"min_digits": 2, "count": N, "points":
// [{"grid_index", "heading_index" (lattice only), "energy_to_go_ft",
// "perturbation" ("h", "gamma", "psi"), "digits"}, ...]}; null if there is
// none (a table without the key has none). NaN digits (not applicable) are
// not flagged.
nlohmann::json LowAgreementPoints(const std::vector<GridPoint>& points);
nlohmann::json LowAgreementPoints(const std::vector<LatticePoint>& points);

}  // namespace gtgen::core

#endif  // GTGEN_CORE_PERTURBATION_CHECKS_H_
