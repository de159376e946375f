// The neighbor tasks of a gain-table job, for every system (system.h): at
// each grid point the unperturbed tail problem (kCenter, which also gives the
// exact implicit-function gains) and the four perturbed ones (+-delta_h,
// +-delta_gamma), each solved from the nominal's tail by the retry ladder
// below.
// Thread-safe: reentrant; each solve owns its CVODES memory.
#ifndef GTGEN_CORE_NEIGHBOR_SOLVE_H_
#define GTGEN_CORE_NEIGHBOR_SOLVE_H_

#include <vector>

#include "core/aircraft.h"
#include "core/problem_options.h"
#include "core/task_results.h"

namespace gtgen::core {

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
// The strategy of attempt 1 with NeighborSolveOptions::chord off, and of
// results written before the ladder existed.
inline constexpr char kStrategyNewton[] = "newton";
inline constexpr int kMaxContinuationSolves = 16;      // solves of one continuation attempt
inline constexpr double kMinContinuationStep = 1.0 / 64.0;  // of the perturbation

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

std::vector<NeighborTask> PlanNeighborTasks(const NominalResult& nominal);
// Solves one neighbor task by the retry ladder above (kMaxNeighborAttempts),
// in the nominal's system. Never fails with a Status for non-convergence:
// that is in result.report, each attempt's diagnostics in result.attempts. A
// task the solver cannot even be set up for (grid index outside the nominal,
// options of another system than the nominal's) has no attempts and a report
// of kIntegratorFailure.
NeighborResult SolveNeighbor(const Aircraft& aircraft, const ProblemOptions& options,
                             const NominalResult& nominal, const NeighborTask& task,
                             const NeighborSolveOptions& solve_options = {});
// The task's wall time [s]: result.wall_s, or the sum of its attempts' solve
// times for a result without it (its report's for a result without attempts).
double NeighborWallSeconds(const NeighborResult& result);

}  // namespace gtgen::core

#endif  // GTGEN_CORE_NEIGHBOR_SOLVE_H_
