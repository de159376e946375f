// The nominal climb-dash path with the weight as a state (report §2.11.1;
// dynamics.h VariableMassSystem): W(t_0) = the aircraft's weight, lambda_W(t_0)
// free, W(t_f) free so lambda_W(t_f) = 0; the other conditions as for the
// constant-weight nominal (nominal.h): level flight at the terrain at the
// lift-off energy (initial load factor L/W = 1), the dash point's (E, h, gamma)
// at t_f.
//
// Route, from the converged constant-weight nominal (same node times):
//  1. the 8-vector nodes with W = W_0 and lambda_W = 0 at fuel-flow factor
//     phi = 0 (constant weight; the problem is linear in lambda_W then);
//  2. continuation in phi from 0 to 1 at the constant-weight lift-off energy
//     and final time (first step kFirstFuelFlowStep; a failed step is halved,
//     a step solved in <= 4 iterations grows 1.5x);
//  3. the terminal point moved to the dash point of the arriving aircraft:
//     the dash point (envelope.h) at W* = W(t_f), reached by continuation of
//     x_f from the previous one, repeated until W(t_f) moves by less than
//     kArrivalWeightTolLbf (two rounds on the F-4). With the dash point of
//     the initial weight (the report's wording) the lighter aircraft ends in
//     a transient (F-4: n(t_f) = 0.53, energy falling over the last 76 s);
//     at the arrival weight's it fairs into its own equilibrium;
//  4. the lift-off energy again: secant on E_0 until |n(0) - 1| <= 1e-7.
// The final time stays the constant-weight nominal's (n(t_f) is reported,
// not adjusted).
// Non-convergence is an error naming the step and the solve diagnostics.
#ifndef GTGEN_CORE_MASS_NOMINAL_H_
#define GTGEN_CORE_MASS_NOMINAL_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/dynamics.h"
#include "core/envelope.h"
#include "core/nominal.h"
#include "core/shooting.h"

namespace gtgen::core {

inline constexpr double kFirstFuelFlowStep = 0.25;
// Step 3 ends when W(t_f) moves by less than this [lbf]: the dash point moves
// ~1 ft of energy per 1000 lbf, so this leaves it fixed to ~1e-3 ft.
inline constexpr double kArrivalWeightTolLbf = 0.5;

// The variable-mass nominal: `dash` is of the arriving aircraft (weight
// final_weight_lbf, step 3), problem.x0 = (E_0, h_0, gamma_0, W_0),
// problem.xf = (E_d, h_d, 0, 0) of `dash`, dash_weight_lbf within
// kArrivalWeightTolLbf of W(t_f); statistics of steps 1-4.
using MassNominalPath = NominalPathT<VariableMassSystem>;

// Shooting scales of the 8-vector: the constant-weight ones (nominal.h), W_0
// for W, and for lambda_W the range sensitivity |lambda_E| E_d / W_0 [ft/lbf].
Vec8 MassShootingScale(const DashPoint& dash, double initial_weight_lbf);

// FAILED_PRECONDITION naming specific_impulse_s if the aircraft has none.
// `constant_weight` is the converged nominal of the same aircraft (its dash
// point, problem and solution); `rtol` the integration tolerance; `threads`
// the threads of each shooting evaluation (ShootingOptions::threads).
absl::StatusOr<MassNominalPath> ComputeVariableMassNominal(const Aircraft& aircraft,
                                                          const NominalPath& constant_weight,
                                                          double rtol, int threads = 1);

}  // namespace gtgen::core

#endif  // GTGEN_CORE_MASS_NOMINAL_H_
