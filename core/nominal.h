// The nominal climb-dash path (DESIGN.md §4, report §2.5-2.7): the
// range-optimal path at fixed final time from level flight at the terrain
// altitude and the lift-off energy to the dash point.
//
// Route (every solve warm-started from the last; the step sizes and limits
// are the fields of NominalContinuationOptions):
//  1. a short problem from a state just below the dash point along the slow
//     stable eigenvector of the linearized state-Euler system, with the linear
//     boundary-value solution as guess; its horizon is lengthened until the
//     final load factor is within half of `final_load_factor_tolerance` of 1;
//  2. homotopy of the initial state at a fixed long horizon (the stage-1
//     approach plus 1.5 x the energy-climb time), on a straight line from the
//     stage-1 start to level flight at the terrain where the energy-climb
//     schedule leaves it (backward integration from the initial node was
//     tried first and diverged: the forward-stable modes grow backwards);
//  3. along level flight at the terrain, the energy is moved until the
//     initial load factor is 1 (the lift-off energy, report §2.7);
//  4. the final time: the shortest horizon (secant on the stretched or
//     compressed tail) with n(t_f) - 1 at 70% of the tolerance; then a polish
//     and the lift-off refinement at the job's tolerance.
// Non-convergence is an error whose message names the stage, the step and the
// solve diagnostics.
#ifndef GTGEN_CORE_NOMINAL_H_
#define GTGEN_CORE_NOMINAL_H_

#include <functional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/dynamics.h"
#include "core/envelope.h"
#include "core/shooting.h"

namespace gtgen::core {

// The tuning of ComputeNominal's continuation (stages 1-4 in the file
// comment). The defaults are the values the golden files were made with;
// changing any of them changes the nominal path (within its tolerances) and
// every table built on it.
struct NominalContinuationOptions {
  // ---- Tolerances.
  // CVODES relative tolerance of stages 1-4 [-] (used when looser than
  // NominalOptions::rtol): the continuation only needs guesses, the polish
  // and the lift-off refinement run at NominalOptions::rtol.
  double coarse_rtol = 1e-9;
  // The coarse Newton tolerance is at least this multiple of the coarse rtol
  // [-]: a scaled residual far below the integration error is not reachable.
  double coarse_tolerance_per_rtol = 10.0;
  // |n(0) - 1| [-] at which the start energy is the lift-off energy
  // (stage 3 and the lift-off refinement).
  double liftoff_load_factor_tolerance = 1e-7;

  // ---- Step control of the homotopy (stage 2) and the energy walk (stage 3).
  // After a rejected step the step is multiplied by this [-].
  double step_cut = 0.5;
  // A solve in at most this many Newton iterations was easy: the next step
  // is multiplied by `step_growth` [-].
  int easy_solve_iterations = 4;
  double step_growth = 1.5;

  // ---- Stage 1: the short problem near the dash point.
  // An eigenvalue of the linearized system with |imaginary part| below this
  // [1/s] is real (a candidate approach direction).
  double real_eigenvalue_tolerance_per_s = 1e-12;
  // The horizon is multiplied by `horizon_growth` [-] at most
  // `max_horizon_lengthenings` times until |n(t_f) - 1| is below
  // `near_dash_load_factor_fraction` x final_load_factor_tolerance [-]
  // (a fraction, to leave room for the rest of the continuation).
  int max_horizon_lengthenings = 60;
  double horizon_growth = 1.25;
  double near_dash_load_factor_fraction = 0.5;

  // ---- Stage 2: the homotopy of the initial state to level flight at the
  // terrain, at the energy where the energy-climb schedule leaves it.
  // The schedule is scanned at `climb_schedule_points` energies from this
  // much above the terrain altitude [ft of energy] to the stage-1 start.
  double climb_schedule_start_above_terrain_ft = 1000.0;
  int climb_schedule_points = 60;
  // Schedule points below terrain + this [ft] count as on the terrain; the
  // last of them is the homotopy's target energy.
  double terrain_band_ft = 100.0;
  // Target energy when no schedule point is on the terrain: the terrain
  // altitude plus this fraction of (E_d - terrain) [-].
  double fallback_target_energy_fraction = 0.2;
  // The homotopy's horizon: the stage-1 horizon plus this multiple of the
  // energy-climb time from the target energy [-] (room for a slower climb).
  double climb_time_factor = 1.5;
  // Homotopy parameter s in [0, 1] [-]: the first step, the largest step,
  // and the step below which the homotopy has stalled (an error).
  double homotopy_initial_step = 0.02;
  double homotopy_max_step = 0.1;
  double homotopy_min_step = 1e-5;

  // ---- Stage 3: the lift-off energy (n(0) = 1 along level flight at the
  // terrain), a walk in energy to a sign change of n(0) - 1, then a secant.
  // The walk's first step: the smaller of this [ft] and
  // `liftoff_step_fraction` x the start energy [-].
  double liftoff_max_first_step_ft = 2000.0;
  double liftoff_step_fraction = 0.05;
  // The secant through the last two walk points replaces the step when it
  // points the same way and is at most this many steps long [-].
  double liftoff_secant_reach = 3.0;
  // The walk has stalled (an error) when the step is below this [ft].
  double liftoff_min_step_ft = 0.1;
  int liftoff_max_walk_steps = 200;
  int liftoff_max_secant_iterations = 60;

  // ---- Stage 4: the final time, a secant in t_f on n(t_f) - 1 = goal.
  // A new horizon re-stretches the last `tail_fraction` x t_f [-] of the
  // path, at most `max_tail_s` [s] (the climb before it is kept).
  double tail_fraction = 0.5;
  double max_tail_s = 150.0;
  // goal = `final_load_factor_goal_fraction` x final_load_factor_tolerance
  // [-] (inside the tolerance, so the polish does not push it out); the
  // secant stops at |n(t_f) - 1 - goal| < `final_time_goal_fraction` x goal.
  double final_load_factor_goal_fraction = 0.7;
  double final_time_goal_fraction = 0.05;
  // The secant's second point is this much [s] longer (n(t_f) - 1 above the
  // goal) or shorter (below) than the stage-3 horizon; every secant step is
  // clamped to `final_time_max_step_s` [s].
  double final_time_first_step_s = 15.0;
  double final_time_max_step_s = 40.0;
  int final_time_max_iterations = 40;

  // ---- Polish: the lift-off refinement at NominalOptions::rtol, Newton on
  // n(0) - 1 with dn(0)/dE0 from a backward difference of this step [ft].
  double refinement_energy_step_ft = 1.0;
  int refinement_max_iterations = 30;
};

// The tuning of ComputeNominalForAircraft's continuation in the fairing gains.
struct NominalFairingOptions {
  // The first model has the aircraft's fairing gains divided by this [-].
  double softening = 3.0;
  // The gains grow by at most this factor per step [-]; after a failed step
  // the factor is replaced by its square root, and the continuation has
  // stalled (an error) when it falls below `min_gain_step` [-].
  double max_gain_step = 1.25;
  double min_gain_step = 1.01;
};

struct NominalOptions {
  double rtol = 1e-11;
  double max_arc_s = 10.0;                    // longest shooting arc
  double initial_energy_deficit_ft = 200.0;   // start of step 1 below E_d
  double initial_horizon_s = 40.0;
  double final_load_factor_tolerance = 0.01;  // |n(t_f) - 1|
  double fixed_final_time_s = 0.0;            // > 0: use this t_f instead of the n(t_f) rule
  // Steps (accepted and rejected) of the initial-state homotopy, stage 2 (the
  // one continuation whose steps have no other cap): more is an error.
  int max_continuation_steps = 400;
  bool adjust_final_time = true;              // stage 4 (off: keep the horizon)
  int threads = 1;  // arcs of each shooting evaluation on this many threads (bit-identical)
  NominalContinuationOptions continuation;    // ComputeNominal's steps and limits
  NominalFairingOptions fairing;              // ComputeNominalForAircraft's gain continuation
};

// A converged nominal path of `System` (StateEulerSystem here,
// VariableMassSystem in mass_nominal.h) and how it was reached.
template <class System>
struct NominalPathT {
  DashPoint dash;                // with variable mass: of the arriving aircraft
  ShootingProblemT<System::kStates> problem;
  ShootingSolutionT<System::kDim> solution;
  SolveReport report;            // of the last solve
  double liftoff_energy_ft = 0.0;
  double final_time_s = 0.0;
  double initial_load_factor = 0.0;
  double final_load_factor = 0.0;
  double final_weight_lbf = 0.0;  // W(t_f): the aircraft's weight at constant weight
  double dash_weight_lbf = 0.0;   // the weight `dash` is for
  SolveStatistics statistics;
  std::vector<std::string> log;  // one line per continuation step
};
using NominalPath = NominalPathT<StateEulerSystem>;

// Shooting scales derived from the dash point (atol = rtol * scale).
Vec6 ShootingScale(const DashPoint& dash);

absl::StatusOr<NominalPath> ComputeNominal(
    const StateEulerSystem& system, const DashPoint& dash, const NominalOptions& options,
    const std::function<void(const std::string&, double)>& progress = nullptr,
    std::vector<std::string>* log = nullptr,  // continuation log, also on failure
    const NominalPath* warm = nullptr);       // skip stages 1-3: start from this path

// ComputeNominal for an aircraft, with a continuation in the fairing gains
// when the direct route fails (a dash point on a steep Mach or dynamic-
// pressure fairing, report §2.5.4-2.5.6): the nominal of the same aircraft
// with fairing gains a third of the given ones is computed first, and the
// gains are raised step by step to their values, each nominal warm-started
// from the last. Returns the dash point used (the aircraft's own).
absl::StatusOr<NominalPath> ComputeNominalForAircraft(
    const Aircraft& aircraft, const NominalOptions& options,
    const std::function<void(const std::string&, double)>& progress = nullptr);

// Node times 0 = t_0 < ... < t_N = t_f with arcs of at most max_arc_s.
std::vector<double> UniformNodeTimes(double t0, double tf, double max_arc_s);

}  // namespace gtgen::core

#endif  // GTGEN_CORE_NOMINAL_H_
