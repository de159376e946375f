// The energy grid of a gain table along a converged nominal path (report
// §2.8.2): where the table ends (energy must rise along the path and stay
// below the dash energy), and the grid points from lift-off to that end:
// error-controlled (ProblemOptions::grid_points = 0, grid_refinement.h), or a
// fixed number uniform in ln(energy-to-go), each located on the path by Newton
// on E(t) = E_k.
// Thread-safe: reentrant (the solver is the caller's).
#ifndef GTGEN_CORE_ENERGY_GRID_H_
#define GTGEN_CORE_ENERGY_GRID_H_

#include <string>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "core/gain_table.h"
#include "core/grid_refinement.h"
#include "core/problem_options.h"
#include "core/shooting.h"

namespace gtgen::core {

inline constexpr double kTableEndMarginS = 10.0;  // table end before the energy-to-go limit
inline constexpr double kMinEnergyToGoFt = 0.1;   // smallest tabulated energy-to-go
inline constexpr int kGridTimeNewtonIterations = 20;  // E(t) = E_k, quadratic from a linear guess
inline constexpr double kGridTimeRelTol = 1e-12;      // of the Newton step on t [s], relative

// The grid along `solution`.
struct EnergyGrid {
  double table_end_energy_to_go_ft = 0.0;
  std::string table_end_reason;
  std::vector<GridPoint> points;  // without gains
  std::vector<Eigen::VectorXd> states;  // y on the nominal at each point
  EnergyGridReport report;        // the rule and, error-controlled, its errors
};

// `solver`: of the converged `solution` (its options those of the nominal);
// `transitions`: the solution's arc transition matrices; `samples`: every
// integration step of the solution (ShootingSolverT::Trajectory); `x0`: the
// solution's initial state; `dash_energy_ft`: E_d; the rule from `options`
// (grid_points, table_tolerance, max_grid_points). INTERNAL if the path leaves
// no valid energy-to-go range. Explicitly instantiated for StateEulerSystem
// and VariableMassSystem.
template <class System>
absl::StatusOr<EnergyGrid> PlaceEnergyGrid(
    const System& system, ShootingSolverT<System>& solver,
    const ShootingSolutionT<System::kDim>& solution,
    const std::vector<typename ShootingSolverT<System>::Mat>& transitions,
    const std::vector<std::pair<double, typename ShootingSolverT<System>::Vec>>& samples,
    const Eigen::Matrix<double, System::kStates, 1>& x0, double liftoff_energy_ft,
    double dash_energy_ft, const ProblemOptions& options);

}  // namespace gtgen::core

#endif  // GTGEN_CORE_ENERGY_GRID_H_
