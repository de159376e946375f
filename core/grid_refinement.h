// The error-controlled energy grid of a gain table (issue 15).
//
// The five stored functions h*, gamma*, C_L*, dC_L/dh, dC_L/dgamma are natural
// cubic splines in the coordinate sigma of energy_axis.h. The grid is chosen so
// that, interpolated, they meet a tolerance between the knots:
//   1. kInitialIntervals intervals uniform in sigma between the table's ends
//      (lift-off, Delta_max; the table end, Delta_min);
//   2. at every knot and at the check points of every interval (fractions
//      kCheckFractions of its width in sigma, none a knot) the exact values:
//      h*, gamma*, C_L* on the nominal, the gains by the implicit-function
//      theorem (exact_gains.h), at the time where the nominal's energy is
//      E_d - Delta (Newton on E(t));
//   3. the splines through the knots (not-a-knot ends); an interval fails where a spline misses
//      an exact value at one of its check points by more than the tolerance
//      (TableTolerance; a gain's error is relative to the gain's magnitude
//      there, the largest |value| at the interval's knots and check points, so
//      that a gain crossing zero is still judged);
//   4. every failing interval is bisected in sigma (its midpoint, a check point
//      already evaluated, becomes a knot; its quarter points become the new
//      intervals' midpoints), and 3-4 repeat, every interval judged again (a
//      knot changes a natural spline everywhere) until none fails, or until the
//      next pass would exceed `max_points` knots: then the worst intervals are
//      bisected up to the cap, judged once more, and the result says the
//      tolerance was not met.
// The ±Delta neighbor solves then run at the chosen knots as on a fixed grid.
//
// The reported interpolation error is the largest error at the final grid's
// check points (never knots); RecordForTable re-measures it for the table's own
// splines (whose gains are the neighbor solves' central quotients).
//
// Not thread-safe (uses the NominalGainsT it is given).
#ifndef GTGEN_CORE_GRID_REFINEMENT_H_
#define GTGEN_CORE_GRID_REFINEMENT_H_

#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "core/aircraft.h"
#include "core/energy_axis.h"
#include "core/exact_gains.h"
#include "core/gain_table.h"

namespace gtgen::core {

// Interpolation tolerance of a table, per quantity in the table's units.
struct TableTolerance {
  double h_ft = 5.0;            // h*
  double gamma_rad = 2e-4;      // gamma*
  double cl = 1e-4;             // C_L*
  double gain_fraction = 2e-3;  // of each gain (0.2 %)
};
// INVALID_ARGUMENT naming the field (table_tolerance.h_ft, ...) unless every
// value is finite and > 0.
absl::Status ValidateTableTolerance(const TableTolerance& tolerance);
nlohmann::json ToJson(const TableTolerance& tolerance);
// Missing fields keep their defaults; INVALID_ARGUMENT for a non-number.
absl::StatusOr<TableTolerance> TableToleranceFromJson(const nlohmann::json& j);
// "h=5,gamma=2e-4,cl=1e-4,gain=0.002" (any subset, the rest the defaults):
// the --table-tolerance flag. INVALID_ARGUMENT naming the bad item.
absl::StatusOr<TableTolerance> ParseTableTolerance(const std::string& text);

inline constexpr int kInitialIntervals = 8;
inline constexpr double kCheckFractions[] = {0.25, 0.5, 0.75};
inline constexpr int kMaxRefinementPasses = 40;
// Delta_c of the log-linear coordinate as a fraction of the table's largest
// energy-to-go (energy_axis.h).
inline constexpr double kLogLinearScaleFraction = 0.1;

// The largest interpolation errors found, per quantity: |spline - exact| in
// the table's units for h*, gamma*, C_L*; as a fraction of the gain for the
// gains. Where each was largest (energy-to-go [ft]).
struct InterpolationError {
  double h_ft = 0.0, gamma_rad = 0.0, cl = 0.0;
  double dcl_dh_fraction = 0.0, dcl_dgamma_fraction = 0.0;
  double at_energy_to_go_ft[5] = {0, 0, 0, 0, 0};
  // Largest error / tolerance over the quantities (<= 1: within tolerance).
  double WorstRatio(const TableTolerance& t) const;
};

// The exact values at one energy-to-go (a knot or a check point).
struct GridSample {
  double energy_to_go_ft = 0.0;
  double coordinate = 0.0;  // sigma
  double time_s = 0.0;
  double h_ft = 0.0, gamma_rad = 0.0, cl = 0.0, dcl_dh_per_ft = 0.0, dcl_dgamma_per_rad = 0.0;
};

// What the refinement did (NominalResult::energy_grid; the table's
// "energy_grid" record).
struct EnergyGridReport {
  std::string rule = "fixed";  // "fixed" (ProblemOptions::grid_points > 0) or "tolerance"
  EnergyAxis axis;             // of the table's splines
  // Their end conditions: natural on a fixed grid (as before issue 15);
  // not-a-knot on the error-controlled grid (spline.h: the natural ends would
  // cost O(h^2) at lift-off, where C_L*, gamma* have curvature).
  SplineEnds spline_ends = SplineEnds::kNatural;
  TableTolerance tolerance;
  int max_points = 0;
  int points = 0;
  int passes = 0;
  int evaluations = 0;         // exact evaluations (knots and check points)
  bool tolerance_met = false;
  InterpolationError interpolation_error;  // at `checks`, splines through exact knot values
  std::vector<GridSample> checks;          // the final grid's check points (no knot among them)
  std::string message;
};
nlohmann::json ToJson(const EnergyGridReport& report, bool with_checks = true);
absl::StatusOr<EnergyGridReport> EnergyGridReportFromJson(const nlohmann::json& j);

// The largest errors of cubic splines (ends `ends`) in axis.Coordinate(Delta)
// through `points` (the five stored functions; the gains the central
// quotients, or with `exact_gains` the points' exact ones) at `checks`.
// INVALID_ARGUMENT if the splines cannot be built (fewer than 3 points).
absl::StatusOr<InterpolationError> MeasureInterpolationError(
    const EnergyAxis& axis, SplineEnds ends, const std::vector<GridPoint>& points,
    const std::vector<GridSample>& checks, bool exact_gains = false);
// "natural" / "not_a_knot" (the table's energy_grid.spline_ends).
const char* SplineEndsName(SplineEnds ends);
absl::StatusOr<SplineEnds> SplineEndsFromName(const std::string& name);

// The table document's record of the grid rule: `report` without its check
// samples, its interpolation error re-measured for the table's splines through
// `points` (central-quotient gains), and tolerance_met from that measurement.
absl::StatusOr<nlohmann::json> RecordForTable(const EnergyGridReport& report,
                                              const std::vector<GridPoint>& points);

// One knot of the chosen grid: time on the nominal and y there.
template <int N>
struct GridKnot {
  double time_s = 0.0;
  Eigen::Matrix<double, N, 1> y;
};

// The refinement above on the nominal of `gains`. `samples`: the nominal's
// integration steps (Solver::Trajectory), energy strictly rising over the
// first `mono_end` + 1 of them, which bracket the energies of the table;
// `dash_energy_ft` E_d; the table spans [delta_min_ft, delta_max_ft], the
// first knot at t = 0 (Delta_max, the lift-off state). Knots in grid order
// (Delta decreasing). Errors: the integrator's or Newton's on E(t) (INTERNAL
// naming the energy) -- never for a tolerance not met (that is in `report`).
template <class System>
absl::Status RefineEnergyGrid(
    NominalGainsT<System>& gains,
    const std::vector<std::pair<double, typename NominalGainsT<System>::Vec>>& samples,
    size_t mono_end, double dash_energy_ft, double delta_min_ft, double delta_max_ft,
    const TableTolerance& tolerance, int max_points,
    std::vector<GridKnot<System::kDim>>* knots, EnergyGridReport* report);

// The pipeline's hook (CompleteNominal): NominalGainsT of the converged
// nominal `solution` (node 0's state x0, its arcs' `transitions`, the solver
// options `so` of the nominal), RefineEnergyGrid, and the grid points and
// states of the knots (GridPoint without gains, as on a fixed grid).
template <class System>
absl::Status ChooseRefinedGrid(
    const System& sys, const ShootingSolutionT<System::kDim>& solution,
    const Eigen::Matrix<double, System::kStates, 1>& x0,
    const std::vector<typename ShootingSolverT<System>::Mat>& transitions,
    const typename ShootingSolverT<System>::Options& so,
    const std::vector<std::pair<double, typename ShootingSolverT<System>::Vec>>& samples,
    size_t mono_end, double dash_energy_ft, double delta_min_ft, double delta_max_ft,
    const TableTolerance& tolerance, int max_points, std::vector<GridPoint>* grid,
    std::vector<typename ShootingSolverT<System>::Vec>* grid_states, EnergyGridReport* report);

// Independent check of a finished table (the CLI's `gtgen check-table`): the
// nominal rebuilt from the table document (its stored solution, the
// aircraft, the options' rtol), its exact values at `count` energies-to-go
// uniform in the table's coordinate strictly between its ends and away from
// every knot (by 1e-6 of the local interval), against the table's splines.
// The samples are returned in `checks` (optional).
absl::StatusOr<InterpolationError> CheckTableAgainstNominal(const Aircraft& aircraft,
                                                            const GainTable& table, int count,
                                                            std::vector<GridSample>* checks);

}  // namespace gtgen::core

#endif  // GTGEN_CORE_GRID_REFINEMENT_H_
