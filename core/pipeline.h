// The one planner of a gain-table job (issue: "one planner, two executors").
//
// A job is split into tasks:
//   1. the nominal task: dash point, lift-off energy, final time, the nominal
//      path (indirect multiple shooting with continuation) and the grid of
//      energies along it;
//   2. one task per grid point and perturbation: kCenter (the unperturbed tail
//      problem, which gives the exact implicit-function gains), kPlusH,
//      kMinusH, kPlusGamma, kMinusGamma (the neighbor solves);
//   3. the reduction of all task results into the gain table and its splines.
// Every stage is a pure function of its inputs, so `gtgen local` (threads in
// one process) and the coordinator (workers over gRPC) produce the same table
// by construction. Results serialize to JSON (ToJson/FromJson below); the
// service treats them as opaque documents.
// Thread-safe: all functions are reentrant; each solve owns its CVODES memory.
#ifndef GTGEN_CORE_PIPELINE_H_
#define GTGEN_CORE_PIPELINE_H_

#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/aircraft.h"
#include "core/gain_table.h"
#include "core/grid_refinement.h"
#include "core/shooting.h"

namespace gtgen::core {

// Cap on the points of an error-controlled grid (issue 15: the default F-4
// table needs at most 60).
inline constexpr int kDefaultMaxGridPoints = 80;

// Options of a generation job (the flags of `gtgen local` / `gtgen submit`).
struct ProblemOptions {
  double final_time_s = 0.0;        // 0: chosen so that the final load factor is within 1% of 1
  // Issue 15 -- the energy grid. grid_points > 0: a fixed grid of that many
  // points uniform in ln(E_d - E), splines in ln(E_d - E) (the rule before
  // issue 15, `--grid N`; 40 in documents that predate the rule). 0 (the
  // default): the error-controlled grid of grid_refinement.h, at most
  // max_grid_points points, chosen so that the splines meet table_tolerance
  // between the knots.
  int grid_points = 0;
  TableTolerance table_tolerance;
  int max_grid_points = kDefaultMaxGridPoints;
  double delta_h_ft = 0.05;         // altitude perturbation of the neighbor solves
  double delta_gamma_rad = 1e-7;    // path-angle perturbation of the neighbor solves
  double integration_rtol = 1e-11;  // CVODES relative tolerance of every arc
  std::vector<double> heading_to_go_deg = {0.0};  // symmetric flight: one value, 0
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
// integration_rtol outside [1e-14, 1e-6], heading_to_go_deg other than {0}.
absl::Status ValidateOptions(const ProblemOptions& options);
// ValidateOptions, and for variable_mass an aircraft with specific_impulse_s.
absl::Status ValidateOptionsFor(const Aircraft& aircraft, const ProblemOptions& options);

enum class Perturbation { kCenter = 0, kPlusH = 1, kMinusH = 2, kPlusGamma = 3, kMinusGamma = 4 };
const char* PerturbationName(Perturbation p);

struct NeighborTask {
  int grid_index = 0;
  Perturbation perturbation = Perturbation::kCenter;
};

// Result of the nominal task. `solution` is the converged nominal; `grid`
// holds the grid points (energy, time and state on the nominal).
struct NominalResult {
  DashPoint dash;
  double liftoff_energy_ft = 0.0;
  double final_time_s = 0.0;
  double final_load_factor = 0.0;
  double range_ft = 0.0;
  double hamiltonian_drift = 0.0;    // max |H - H(0)| / |H(0)| along the nominal
  double table_end_energy_to_go_ft = 0.0;  // smallest valid energy-to-go (monotone energy)
  std::string table_end_reason;
  ShootingSolution solution;
  std::vector<GridPoint> grid;       // without gains (filled by Reduce)
  std::vector<Vec6> grid_states;     // y = (x, lambda) on the nominal at each grid point
  // d y(t_{j+1}) / d y(t_j) of every arc of `solution` at the converged
  // nominal (CVODES sensitivities, error control on). The neighbor solves
  // take their first Jacobian from these instead of integrating it again.
  // Empty in documents written before they existed (then integrated).
  std::vector<Mat6> arc_transitions;
  SolveStatistics statistics;        // of the whole nominal stage (continuation)
  // With ProblemOptions::variable_mass: the nominal with the weight as a state
  // (mass_nominal.h), whose 8-vectors replace `solution`, `grid_states` and
  // `arc_transitions` (then empty); the grid and the other fields are of it,
  // and `dash` is the dash point of the arriving aircraft (final_weight_lbf).
  bool variable_mass = false;
  double initial_weight_lbf = 0.0;
  double final_weight_lbf = 0.0;     // W(t_f) (the initial weight without variable mass)
  ShootingSolution8 mass_solution;
  std::vector<Vec8> mass_grid_states;
  std::vector<Mat8> mass_arc_transitions;
  // How the grid was chosen (issue 15): the rule, the splines' variable and,
  // for the error-controlled grid, its tolerance, check points and errors.
  EnergyGridReport energy_grid;
  // Set when the path was taken from an earlier result (ReuseNominal): where
  // it came from, e.g. "job 12". Empty: solved here.
  std::string reused_from;
};

// Retry ladder of SolveNeighbor (issue 4). A solve is deterministic, so a
// plain retry would repeat its failure; each retry changes the strategy:
//   1. "chord" (or "newton" with NeighborSolveOptions::chord off): chord steps
//      from the nominal's tail at the full perturbation, the first Jacobian
//      from the nominal's transition matrices and renewed only when a step
//      contracts poorly (the only attempt when it converges: the usual path);
//   2. "perturbation_continuation": the same problem with the perturbation
//      scaled by s, s = 1/4 first, each solve warm-started from the last
//      converged one, starting at s = 0 from the nominal's tail (which solves
//      the unperturbed problem); a failed step is halved, a step converging in
//      <= 4 iterations grows 1.5x (the rule of the nominal's homotopy, nominal.h
//      stage 2); it gives up below a step of kMinContinuationStep or after
//      kMaxContinuationSolves solves;
//   3. "dense_mesh_continuation": the furthest converged iterate of attempt 2
//      (fraction s of the perturbation, or the nominal's tail if none) moved to
//      twice the nodes (each arc halved: the shooting sensitivities grow half
//      as much along each arc, which widens Newton's region of convergence),
//      twice the Newton iterations per solve, and the continuation resumed from
//      s with a step of 1/8.
// At most kMaxNeighborAttempts attempts in total. A kCenter task has no
// perturbation to continue in (every fraction would repeat attempt 1), so it
// skips attempt 2 and its attempt 3 is one solve on the denser mesh: at most
// kMaxNeighborAttempts - 1 attempts. The iterate at the first converged
// attempt is the result; a converged attempt 1 gives exactly the solve of a
// ladder-less SolveNeighbor.
inline constexpr int kMaxNeighborAttempts = 3;
inline constexpr int kMaxContinuationSolves = 16;      // solves of one continuation attempt
inline constexpr double kMinContinuationStep = 1.0 / 64.0;  // of the perturbation

// Diagnostics of one attempt of the ladder. `report` is of the attempt as a
// whole: iterations, wall time and evaluation counts summed over its solves;
// termination, residual, residual history and worst node of its last solve;
// the message names the strategy's progress.
struct NeighborAttempt {
  std::string strategy;           // "chord" or "newton", "perturbation_continuation", ...
  SolveReport report;
  int solves = 0;                 // shooting solves made by this attempt
  double fraction_reached = 0.0;  // of the perturbation, at its last converged solve (1: done)
};

// Knobs of SolveNeighbor for tests; the service and `gtgen local` use the
// defaults.
struct NeighborSolveOptions {
  int max_attempts = kMaxNeighborAttempts;  // clamped to [1, kMaxNeighborAttempts]
  int max_iterations = 0;  // > 0: iteration limit of attempts 1-2 (3 doubles it)
  // Chord steps (ShootingOptions::reuse_jacobian; the default of the gain
  // tables): the first Jacobian, from the nominal's transition matrices, is
  // kept while it contracts, and the trials are plain integrations at
  // kChordRtol = 1e-15 whatever the rtol. Off: damped Newton, every trial
  // integrated with sensitivities at rtol (about 5x the cost, and no more
  // accurate: docs/benchmarks.md); `gtgen bench` measures both.
  bool chord = true;
};

struct NeighborResult {
  NeighborTask task;
  SolveReport report;                // of the converged attempt, else of the last attempt
  std::vector<NeighborAttempt> attempts;  // in order; the last one gave `report`
  ShootingSolution solution;         // converged (or last) solution of this solve
  ShootingSolution8 mass_solution;   // the same with variable mass (`solution` empty then)
  double cl0 = 0.0;                  // C_L at the start of the solve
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

// `threads`: the threads of each of the nominal's shooting evaluations (its
// arcs are integrated in parallel; the result is bit-identical for any count).
absl::StatusOr<NominalResult> SolveNominal(const Aircraft& aircraft, const ProblemOptions& options,
                                           const ProgressFn& progress = nullptr,
                                           int threads = 1);
// The nominal of `options` from an earlier result of the same aircraft:
// its converged path is checked (its shooting residual, re-integrated for
// this aircraft at these options, within kReuseResidualTolerance, the
// acceptance of the solve that produced it) and completed for this job's grid
// (range, arc transition matrices, grid states), as SolveNominal completes a
// fresh path. For the same aircraft the result equals SolveNominal's bit for
// bit except `statistics` (of this check) and `reused_from`. FAILED_PRECONDITION
// naming the option or the residual if `earlier` is not this problem's
// nominal.
absl::StatusOr<NominalResult> ReuseNominal(const Aircraft& aircraft, const ProblemOptions& options,
                                           const ProblemOptions& earlier_options,
                                           const NominalResult& earlier,
                                           const std::string& reused_from, int threads = 1);
// Scaled residual max-norm up to which a stored nominal path is accepted: the
// shooting tolerance 1e-10 times the noise-floor factor 50 of a converged solve.
inline constexpr double kReuseResidualTolerance = 5e-9;
std::vector<NeighborTask> PlanNeighborTasks(const NominalResult& nominal);
// Solves one neighbor task by the retry ladder above (kMaxNeighborAttempts).
// Never fails with a Status for non-convergence: that is in result.report,
// each attempt's diagnostics in result.attempts. A task the solver cannot even
// be set up for (grid index outside the nominal) has no attempts and a report
// of kIntegratorFailure.
NeighborResult SolveNeighbor(const Aircraft& aircraft, const ProblemOptions& options,
                             const NominalResult& nominal, const NeighborTask& task,
                             const NeighborSolveOptions& solve_options = {});
// Wall time [s] of all attempts of a result (its report's for a result without
// attempts).
// The task's wall time: result.wall_s, or the sum of its attempts' solve
// times for a result without it.
double NeighborWallSeconds(const NeighborResult& result);
// FAILED_PRECONDITION if a task result is missing or did not converge (the
// message names the grid point and perturbation, says how many attempts were
// made with which strategies and gives the last attempt's diagnostics:
// termination, iterations, residual, worst node). No gain is computed then.
absl::StatusOr<GainTable> Reduce(const Aircraft& aircraft, const ProblemOptions& options,
                                 const NominalResult& nominal,
                                 const std::vector<NeighborResult>& results);

// The in-process executor: all stages on `threads` threads.
absl::StatusOr<GainTable> RunLocal(const Aircraft& aircraft, const ProblemOptions& options,
                                   int threads, const ProgressFn& progress = nullptr);

// Range [ft] x_r(t_N) - x_r(t_0) along a solution: x_r' = V cos(gamma)
// integrated beside the state-Euler system, arc by arc (CVODES, rtol).
absl::StatusOr<double> RangeAlong(const StateEulerSystem& system, const ShootingSolution& solution,
                                  const Eigen::Vector3d& x0, double rtol, const Vec6& scale);
// The same along a variable-mass solution (x0 = (E, h, gamma, W)).
absl::StatusOr<double> RangeAlong(const VariableMassSystem& system,
                                  const ShootingSolution8& solution, const Eigen::Vector4d& x0,
                                  double rtol, const Vec8& scale);

nlohmann::json ToJson(const SolveReport& report);
nlohmann::json ToJson(const ShootingSolution& solution);
nlohmann::json ToJson(const ShootingSolution8& solution);
absl::StatusOr<ShootingSolution> ShootingSolutionFromJson(const nlohmann::json& j);
absl::StatusOr<ShootingSolution8> MassShootingSolutionFromJson(const nlohmann::json& j);
nlohmann::json ToJson(const ProblemOptions& options);
absl::StatusOr<ProblemOptions> ProblemOptionsFromJson(const nlohmann::json& j);
nlohmann::json ToJson(const NominalResult& nominal);
absl::StatusOr<NominalResult> NominalResultFromJson(const nlohmann::json& j);
nlohmann::json ToJson(const NeighborTask& task);
absl::StatusOr<NeighborTask> NeighborTaskFromJson(const nlohmann::json& j);
nlohmann::json ToJson(const NeighborResult& result);
absl::StatusOr<NeighborResult> NeighborResultFromJson(const nlohmann::json& j);

}  // namespace gtgen::core

#endif  // GTGEN_CORE_PIPELINE_H_
