// The nominal climb-dash path (DESIGN.md §4, report §2.5-2.7): the
// range-optimal path at fixed final time from level flight at the terrain
// altitude and the lift-off energy to the dash point.
//
// Route (every solve warm-started from the last):
//  1. a short problem from a state just below the dash point along the slow
//     stable eigenvector of the linearized state-Euler system, with the linear
//     boundary-value solution as guess; its horizon is lengthened until the
//     final load factor is within `final_load_factor_tolerance` of 1;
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

struct NominalOptions {
  double rtol = 1e-11;
  double max_arc_s = 10.0;                    // longest shooting arc
  double initial_energy_deficit_ft = 200.0;   // start of step 1 below E_d
  double initial_horizon_s = 40.0;
  double final_load_factor_tolerance = 0.01;  // |n(t_f) - 1|
  double fixed_final_time_s = 0.0;            // > 0: use this t_f instead of the n(t_f) rule
  int max_continuation_steps = 400;
  bool adjust_final_time = true;              // stage 4 (off: keep the horizon)
  int threads = 1;  // arcs of each shooting evaluation on this many threads (bit-identical)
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
