// What the tasks of a gain-table job produce, for every system (system.h):
//   1. the nominal task: dash point, lift-off energy, final time, the nominal
//      path and the grid of energies along it (nominal_solve.h, energy_grid.h);
//   2. one task per grid point and perturbation: kCenter (the unperturbed tail
//      problem, which gives the exact implicit-function gains), kPlusH,
//      kMinusH, kPlusGamma, kMinusGamma (neighbor_solve.h);
//   3. the reduction of all task results into the gain table (table_reduction.h).
// Every stage is a pure function of its inputs, so `gtgen local` (run_local.h)
// and the coordinator (workers over gRPC) produce the same table by
// construction. Results serialize to JSON (result_json.h); the service treats
// them as opaque documents.
#ifndef GTGEN_CORE_TASK_RESULTS_H_
#define GTGEN_CORE_TASK_RESULTS_H_

#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "core/envelope.h"
#include "core/gain_table.h"
#include "core/grid_refinement.h"
#include "core/shooting.h"
#include "core/system.h"

namespace gtgen::core {

// kCenter..kMinusGamma: the symmetric tasks of every grid point. A 3-D
// lattice (heading_lattice.h) adds, per lattice point, +-delta_psi in
// heading-to-go, and per grid point one kHeadingChain task: the chain of
// centre solves over the lattice's headings.
enum class Perturbation {
  kCenter = 0,
  kPlusH = 1,
  kMinusH = 2,
  kPlusGamma = 3,
  kMinusGamma = 4,
  kPlusPsi = 5,
  kMinusPsi = 6,
  kHeadingChain = 7,
};
inline constexpr int kPerturbationCount = 8;
// "center", "plus_h", ..., "plus_psi", "minus_psi", "heading_chain".
const char* PerturbationName(Perturbation p);
// The perturbation PerturbationName gives `name`; nullopt for any other.
std::optional<Perturbation> PerturbationFromName(std::string_view name);

struct NeighborTask {
  int grid_index = 0;
  Perturbation perturbation = Perturbation::kCenter;
  // The lattice heading (options.heading_to_go_deg index) of a 3-D task: a
  // +-h, +-gamma or +-psi solve from that member of the family; 0 for the
  // symmetric tasks and the heading chains.
  int heading_index = 0;
};

// Result of the nominal task, of the system `system`: `solution` is the
// converged nominal, `grid` the grid points (energy, time and state on the
// nominal), every vector with SystemDimension(system) components.
struct NominalResult {
  SystemKind system = SystemKind::kConstantWeight;
  // With variable mass the dash point of the arriving aircraft (final_weight_lbf).
  DashPoint dash;
  double liftoff_energy_ft = 0.0;
  double final_time_s = 0.0;
  double final_load_factor = 0.0;
  double range_ft = 0.0;
  double hamiltonian_drift = 0.0;    // max |H - H(0)| / |H(0)| along the nominal
  double table_end_energy_to_go_ft = 0.0;  // smallest valid energy-to-go (monotone energy)
  std::string table_end_reason;
  AnySolution solution;
  std::vector<GridPoint> grid;       // without gains (filled by ReduceToGainTable)
  std::vector<Eigen::VectorXd> grid_states;  // y = (x, lambda) on the nominal at each grid point
  // d y(t_{j+1}) / d y(t_j) of every arc of `solution` at the converged
  // nominal (CVODES sensitivities, error control on). The neighbor solves
  // take their first Jacobian from these instead of integrating it again.
  // Empty in documents written before they existed (then integrated).
  std::vector<Eigen::MatrixXd> arc_transitions;
  SolveStatistics statistics;        // of the whole nominal stage (continuation)
  double initial_weight_lbf = 0.0;
  double final_weight_lbf = 0.0;     // W(t_f) (the initial weight at constant weight)
  // How the grid was chosen: the rule, the splines' variable and, for the
  // error-controlled grid, its tolerance, check points and errors.
  EnergyGridReport energy_grid;
  // Set when the path was taken from an earlier result (ReuseNominal): where
  // it came from, e.g. "job 12". Empty: solved here.
  std::string reused_from;

  bool variable_mass() const { return system == SystemKind::kVariableMass; }
};

// Diagnostics of one attempt of the neighbor solve's retry ladder (neighbor_solve.h). `report` is of the attempt as a
// whole: iterations, wall time and evaluation counts summed over its solves;
// termination, residual, residual history and worst node of its last solve;
// the message names the strategy's progress.
struct NeighborAttempt {
  std::string strategy;           // "chord" or "newton", "perturbation_continuation", ...
  SolveReport report;
  int solves = 0;                 // shooting solves made by this attempt
  double fraction_reached = 0.0;  // of the perturbation, at its last converged solve (1: done)
};

struct NeighborResult {
  NeighborTask task;
  SystemKind system = SystemKind::kConstantWeight;  // of `solution`
  SolveReport report;                // of the converged attempt, else of the last attempt
  std::vector<NeighborAttempt> attempts;  // in order; the last one gave `report`
  AnySolution solution;              // converged (or last) solution of this solve
  double cl0 = 0.0;                  // C_L at the start of the solve (|u| in 3-D)
  // A 3-D (turning) solve: the lift vector (u_v, u_h) at its start.
  double u_v0 = 0.0;
  double u_h0 = 0.0;
  // Wall time of the whole task [s]: the solver's setup, every attempt and,
  // for kCenter, the exact gains' sensitivity integration. 0 in results
  // written before it was recorded (NeighborWallSeconds then sums the attempts).
  double wall_s = 0.0;
  // kCenter only: exact gains from the implicit-function theorem.
  double exact_dcl_dh_per_ft = 0.0;
  double exact_dcl_dgamma_per_rad = 0.0;
  // kCenter with variable mass: the exact weight gain dC_L/dW [1/lbf] (0 otherwise).
  double exact_dcl_dw_per_lbf = 0.0;
};

using ProgressFn = std::function<void(const std::string& stage, double fraction)>;

}  // namespace gtgen::core

#endif  // GTGEN_CORE_TASK_RESULTS_H_
