// Tests of the multiple-shooting solver (core/shooting.h) on the F-4
// state-Euler system, with the scales and node times of core/nominal.h:
//  (a) known answer: dash point to dash point over 30 s is solved by the
//      constant equilibrium (costates of FindDashPoint);
//  (b) manufactured solution: the end state of a 40-s forward integration from
//      a perturbed dash state is the target; the solver must recover the
//      initial costates of that integration;
//  (c) CostateSensitivity (implicit-function theorem) against central
//      differences of re-solved initial costates;
//  (d) hopeless guesses end in a non-converged report, not a crash;
//  (e) the arc cache, known transition matrices and chord steps give the
//      same answers as plain Newton (bit for bit for the cache);
//  (f) free parameters (core/climb.h ClimbShootingSystem: a time-scaled arc,
//      a level run before it, boundary rows): the solver's Jacobian, every
//      column and the parameter rows, against central differences.
#include "core/shooting.h"

#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/aircraft.h"
#include "core/climb.h"
#include "core/dynamics.h"
#include "core/envelope.h"
#include "core/nominal.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace gtgen::core {
namespace {

using ::testing::HasSubstr;

// (a) Horizon [s], longest arc [s] and relative costate perturbation of the
// guess (lambda_h, zero at the dash, gets this fraction of |lambda_E|).
constexpr double kDashHorizon_s = 30.0;
constexpr double kMaxArc_s = 10.0;
constexpr double kDashGuessPerturbation = 0.01;
// Converged nodes vs the equilibrium, per component relative to the shooting
// scale: Newton stops at a scaled residual of 1e-10 (observed 4e-13).
constexpr double kEquilibriumTolerance = 1e-9;
// (b) Manufactured problem: energy offset below the dash point [ft], costate
// offsets of the true initial vector, horizon [s], arcs, and the relative
// perturbation of all guessed costates.
constexpr double kManufacturedEnergyOffset_ft = -300.0;
constexpr double kManufacturedCostateOffset = 5e-4;
constexpr double kManufacturedHorizon_s = 40.0;
constexpr int kManufacturedArcs = 4;
constexpr double kManufacturedGuessPerturbation = 0.005;
// Recovered lambda(0) vs the truth, relative to the shooting scale: Newton
// tolerance 1e-10 times the conditioning of the 40-s problem (observed 2e-9).
constexpr double kRecoveredCostateTolerance = 1e-7;
// The same for the interior nodes (states and costates).
constexpr double kRecoveredNodeTolerance = 1e-7;
// Newton from a 0.5% guess: the report says 3-4 iterations; allow margin.
constexpr int kMaxNewtonIterations = 8;
// |H(t_j) - H(t_0)| / max(1, |H|) over the nodes: integration at rtol 1e-11.
constexpr double kHamiltonianDriftTolerance = 1e-8;
// (c) Central-difference steps of x0 = (E [ft], h [ft], gamma [rad]): the
// quotient's truncation is ~1e-7 relative at these steps, ~1e-5 at 10x larger;
// re-solves converge to a scaled residual ~1e-11, whose noise in the quotient
// is ~1e-6 of the scaled entries.
constexpr double kSensitivityStepEnergy_ft = 1.0;
constexpr double kSensitivityStepAltitude_ft = 1.0;
constexpr double kSensitivityStepPathAngle_rad = 1e-4;
// Scaled sensitivity entries (diag(1/s_lambda) S diag(s_x)) vs the quotients,
// relative to the largest scaled entry (~27; observed error <= 1.2e-6).
constexpr double kSensitivityTolerance = 1e-5;
// d lambda0 / d x0 is the Hessian of the optimal return function, so it is
// symmetric; relative to the largest unscaled entry: solve accuracy only.
constexpr double kSymmetryTolerance = 1e-8;
// (f) Parametric system: rtol of the residuals being differenced, the
// central-difference step in scaled unknowns (integration noise ~1e-12 /
// 1e-4), and the agreement asked for per column relative to its max-norm:
// every column (observed 7e-6, the quotient's truncation on the steepest
// state columns) and the parameter columns (observed 4e-7).
constexpr double kParamCheckRtol = 1e-12;
constexpr double kParamCheckStep = 1e-4;
constexpr double kJacobianColumnTolerance = 1e-4;
constexpr double kParamJacobianTolerance = 1e-5;

class ShootingTest : public ::testing::Test {
 protected:
  void SetUp() override {
    absl::StatusOr<Aircraft> aircraft = Aircraft::Load("f4");
    ASSERT_TRUE(aircraft.ok()) << aircraft.status();
    aircraft_ = std::make_unique<Aircraft>(*aircraft);
    absl::StatusOr<DashPoint> dash = FindDashPoint(*aircraft_);
    ASSERT_TRUE(dash.ok()) << dash.status();
    dash_ = *dash;
    system_ = std::make_unique<StateEulerSystem>(*aircraft_);
    options_.scale = ShootingScale(dash_);
    ASSERT_NO_FATAL_FAILURE(MakeSolver(options_, &solver_));
    equilibrium_ << dash_.energy_ft, dash_.altitude_ft, 0.0, dash_.lambda_e, dash_.lambda_h,
        dash_.lambda_gamma;
  }

  void MakeSolver(const ShootingOptions& options, std::unique_ptr<ShootingSolver>* out) {
    absl::StatusOr<std::unique_ptr<ShootingSolver>> solver =
        ShootingSolver::Create(*system_, options);
    ASSERT_TRUE(solver.ok()) << solver.status();
    *out = std::move(*solver);
  }

  // The manufactured problem of (b): the true initial vector, the true node
  // vectors at UniformNodeTimes, the problem and the perturbed guess.
  void MakeManufactured(Vec6* y0, ShootingSolution* truth, ShootingProblem* problem,
                        ShootingSolution* guess) {
    *y0 = equilibrium_;
    (*y0)[kEnergy] += kManufacturedEnergyOffset_ft;
    (*y0)[kLambdaE] *= 1.0 + kManufacturedCostateOffset;
    (*y0)[kLambdaH] = kManufacturedCostateOffset * std::abs(dash_.lambda_e);
    (*y0)[kLambdaGamma] *= 1.0 - kManufacturedCostateOffset;
    truth->node_times_s =
        UniformNodeTimes(0.0, kManufacturedHorizon_s, kManufacturedHorizon_s / kManufacturedArcs);
    ASSERT_EQ(truth->arcs(), kManufacturedArcs);
    truth->nodes.clear();
    Vec6 y = *y0;
    for (int j = 0; j < truth->arcs(); ++j) {
      truth->nodes.push_back(y);
      Vec6 y1;
      ASSERT_TRUE(
          solver_->IntegrateArc(truth->node_times_s[j], y, truth->node_times_s[j + 1], &y1, nullptr)
              .ok());
      y = y1;
    }
    problem->x0 = y0->head<3>();
    problem->xf = y.head<3>();
    *guess = *truth;
    for (Vec6& node : guess->nodes) node.tail<3>() *= 1.0 + kManufacturedGuessPerturbation;
  }

  // The neighbor pattern: the manufactured problem solved (`converged`), its
  // arcs' transition matrices with the first one unknown (it starts at the
  // perturbed state: integrated), and the problem with x0 moved by 0.05 ft.
  // The manufactured problem and its guess, with the transition matrices of a
  // guess three times as far off (a stale Jacobian, as a heading chain's
  // last member is a step away).
  void MakeStaleJacobian(Vec6* y0, ShootingSolution* guess, ShootingProblem* problem,
                         std::vector<Mat6>* stale) {
    ShootingSolution truth;
    ASSERT_NO_FATAL_FAILURE(MakeManufactured(y0, &truth, problem, guess));
    ShootingSolution far = truth;
    for (Vec6& node : far.nodes) node.tail<3>() *= 1.0 + 3.0 * kManufacturedGuessPerturbation;
    ASSERT_TRUE(solver_->ArcTransitions(*problem, far, stale).ok());
  }
  void MakeNeighborPattern(ShootingSolution* converged, std::vector<Mat6>* phis,
                           ShootingProblem* problem, ShootingProblem* perturbed) {
    Vec6 y0;
    ShootingSolution truth;
    ASSERT_NO_FATAL_FAILURE(MakeManufactured(&y0, &truth, problem, converged));
    ASSERT_TRUE(solver_->Solve(*problem, converged).converged());
    ASSERT_TRUE(solver_->ArcTransitions(*problem, *converged, phis).ok());
    (*phis)[0].setZero();
    *perturbed = *problem;
    perturbed->x0[kAltitude] += 0.05;
  }

  std::unique_ptr<Aircraft> aircraft_;
  DashPoint dash_;
  std::unique_ptr<StateEulerSystem> system_;
  ShootingOptions options_;
  std::unique_ptr<ShootingSolver> solver_;
  Vec6 equilibrium_;
};

void ExpectReportFilled(const SolveReport& report, int arcs) {
  EXPECT_FALSE(report.message.empty());
  EXPECT_EQ(static_cast<int>(report.residual_history.size()), report.iterations + 1);
  if (!report.residual_history.empty()) {
    EXPECT_EQ(report.residual_norm, report.residual_history.back());
  }
  EXPECT_GE(report.worst_node, 1);
  EXPECT_LE(report.worst_node, arcs);
  EXPECT_GT(report.integration_steps, 0);
  EXPECT_GT(report.rhs_evaluations, 0);
  EXPECT_GE(report.wall_s, 0.0);
}

TEST_F(ShootingTest, DashToDashConvergesToTheConstantEquilibrium) {
  ShootingProblem problem;
  problem.x0 = equilibrium_.head<3>();
  problem.xf = equilibrium_.head<3>();
  ShootingSolution solution;
  solution.node_times_s = UniformNodeTimes(0.0, kDashHorizon_s, kMaxArc_s);
  Vec6 guess = equilibrium_;
  guess[kLambdaE] *= 1.0 + kDashGuessPerturbation;
  guess[kLambdaH] = kDashGuessPerturbation * std::abs(dash_.lambda_e);
  guess[kLambdaGamma] *= 1.0 + kDashGuessPerturbation;
  solution.nodes.assign(solution.arcs(), guess);
  const SolveReport report = solver_->Solve(problem, &solution);
  ASSERT_TRUE(report.converged()) << TerminationName(report.termination) << ": " << report.message;
  EXPECT_LE(report.iterations, kMaxNewtonIterations);
  EXPECT_LE(report.residual_norm, options_.tolerance);
  const Vec6& s = options_.scale;
  for (int j = 0; j < solution.arcs(); ++j) {
    for (int i = 0; i < 6; ++i) {
      EXPECT_NEAR(solution.nodes[j][i] / s[i], equilibrium_[i] / s[i], kEquilibriumTolerance)
          << "node " << j << ", component " << i;
    }
  }
  EXPECT_LT(report.hamiltonian_drift, kHamiltonianDriftTolerance);
  Vec6 y0 = solution.nodes[0];
  EXPECT_NEAR(system_->Hamiltonian(y0), -dash_.speed_ft_s,
              kEquilibriumTolerance * dash_.speed_ft_s);
}

TEST_F(ShootingTest, ManufacturedProblemRecoversTheInitialCostates) {
  Vec6 y0;
  ShootingSolution truth, solution;
  ShootingProblem problem;
  ASSERT_NO_FATAL_FAILURE(MakeManufactured(&y0, &truth, &problem, &solution));
  const SolveReport report = solver_->Solve(problem, &solution);
  ASSERT_TRUE(report.converged()) << TerminationName(report.termination) << ": " << report.message;
  EXPECT_LE(report.iterations, kMaxNewtonIterations);
  EXPECT_LE(report.residual_norm, options_.tolerance);
  EXPECT_EQ(static_cast<int>(report.residual_history.size()), report.iterations + 1);
  EXPECT_LT(report.hamiltonian_drift, kHamiltonianDriftTolerance);
  const Vec6& s = options_.scale;
  // Node 0: the state is x0 exactly, the costates are recovered.
  for (int i = 0; i < 3; ++i) EXPECT_EQ(solution.nodes[0][i], y0[i]) << "component " << i;
  for (int i = 3; i < 6; ++i) {
    EXPECT_NEAR(solution.nodes[0][i] / s[i], y0[i] / s[i], kRecoveredCostateTolerance)
        << "lambda component " << i;
  }
  for (int j = 1; j < solution.arcs(); ++j) {
    for (int i = 0; i < 6; ++i) {
      EXPECT_NEAR(solution.nodes[j][i] / s[i], truth.nodes[j][i] / s[i], kRecoveredNodeTolerance)
          << "node " << j << ", component " << i;
    }
  }
}

TEST_F(ShootingTest, CostateSensitivityMatchesCentralDifferencesOfResolvedCostates) {
  Vec6 y0;
  ShootingSolution truth, solution;
  ShootingProblem problem;
  ASSERT_NO_FATAL_FAILURE(MakeManufactured(&y0, &truth, &problem, &solution));
  const SolveReport report = solver_->Solve(problem, &solution);
  ASSERT_TRUE(report.converged()) << report.message;
  const absl::StatusOr<Eigen::Matrix3d> sens = solver_->CostateSensitivity(problem, solution);
  ASSERT_TRUE(sens.ok()) << sens.status();
  const double steps[3] = {kSensitivityStepEnergy_ft, kSensitivityStepAltitude_ft,
                           kSensitivityStepPathAngle_rad};
  Eigen::Matrix3d fd;
  for (int c = 0; c < 3; ++c) {
    ShootingProblem plus = problem, minus = problem;
    plus.x0[c] += steps[c];
    minus.x0[c] -= steps[c];
    ShootingSolution solution_plus = solution, solution_minus = solution;
    const SolveReport report_plus = solver_->Solve(plus, &solution_plus);
    const SolveReport report_minus = solver_->Solve(minus, &solution_minus);
    ASSERT_TRUE(report_plus.converged()) << "x0[" << c << "] + step: " << report_plus.message;
    ASSERT_TRUE(report_minus.converged()) << "x0[" << c << "] - step: " << report_minus.message;
    fd.col(c) =
        (solution_plus.nodes[0].tail<3>() - solution_minus.nodes[0].tail<3>()) / (2.0 * steps[c]);
  }
  const Vec6& s = options_.scale;
  const Eigen::Matrix3d row_scale = s.tail<3>().cwiseInverse().asDiagonal();
  const Eigen::Matrix3d col_scale = s.head<3>().asDiagonal();
  const Eigen::Matrix3d scaled = row_scale * (*sens) * col_scale;
  const Eigen::Matrix3d scaled_fd = row_scale * fd * col_scale;
  const double largest = scaled.cwiseAbs().maxCoeff();
  ASSERT_GT(largest, 0.0);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(scaled(r, c), scaled_fd(r, c), kSensitivityTolerance * largest)
          << "d lambda_" << r << "(0) / d x0_" << c;
    }
  }
  const double size = sens->cwiseAbs().maxCoeff();
  for (int r = 0; r < 3; ++r) {
    for (int c = r + 1; c < 3; ++c) {
      EXPECT_NEAR((*sens)(r, c), (*sens)(c, r), kSymmetryTolerance * size)
          << "entries (" << r << ", " << c << ") and (" << c << ", " << r << ")";
    }
  }
}

// UnknownsSensitivity, the tangent of the heading chains' predictor: every
// unknown's derivative (the costates at node 0 and every interior node)
// against central differences of re-solved solutions; CostateSensitivity is
// its first rows, bit for bit.
TEST_F(ShootingTest, UnknownsSensitivityMatchesCentralDifferencesOfResolvedSolutions) {
  Vec6 y0;
  ShootingSolution truth, solution;
  ShootingProblem problem;
  ASSERT_NO_FATAL_FAILURE(MakeManufactured(&y0, &truth, &problem, &solution));
  ASSERT_TRUE(solver_->Solve(problem, &solution).converged());
  const absl::StatusOr<Eigen::MatrixXd> dz = solver_->UnknownsSensitivity(problem, solution);
  ASSERT_TRUE(dz.ok()) << dz.status();
  const Eigen::VectorXd z = solver_->Unknowns(solution);
  ASSERT_EQ(dz->rows(), z.size());
  ASSERT_EQ(dz->cols(), 3);
  const double steps[3] = {kSensitivityStepEnergy_ft, kSensitivityStepAltitude_ft,
                           kSensitivityStepPathAngle_rad};
  const Vec6& sc = options_.scale;
  const double largest = dz->cwiseAbs().maxCoeff();
  ASSERT_GT(largest, 0.0);
  for (int c = 0; c < 3; ++c) {
    ShootingProblem plus = problem, minus = problem;
    plus.x0[c] += steps[c];
    minus.x0[c] -= steps[c];
    ShootingSolution solution_plus = solution, solution_minus = solution;
    ASSERT_TRUE(solver_->Solve(plus, &solution_plus).converged()) << "x0[" << c << "] + step";
    ASSERT_TRUE(solver_->Solve(minus, &solution_minus).converged()) << "x0[" << c << "] - step";
    // Column c is per unit of x0[c] / scale[c].
    const Eigen::VectorXd fd = (solver_->Unknowns(solution_plus) - solver_->Unknowns(solution_minus)) /
                               (2.0 * steps[c] / sc[c]);
    for (int r = 0; r < z.size(); ++r) {
      EXPECT_NEAR((*dz)(r, c), fd[r], kSensitivityTolerance * largest)
          << "d z_" << r << " / d x0_" << c;
    }
  }
  const absl::StatusOr<Eigen::Matrix3d> costates = solver_->CostateSensitivity(problem, solution);
  ASSERT_TRUE(costates.ok()) << costates.status();
  EXPECT_EQ(solver_->CostateSensitivityOf(*dz), *costates);
}

TEST_F(ShootingTest, ArcCacheGivesBitIdenticalSensitivitiesWithoutIntegrating) {
  Vec6 y0;
  ShootingSolution truth, solution;
  ShootingProblem problem;
  ASSERT_NO_FATAL_FAILURE(MakeManufactured(&y0, &truth, &problem, &solution));
  ASSERT_TRUE(solver_->Solve(problem, &solution).converged());
  // Right after the solve every arc is the last Jacobian evaluation's.
  const long hits0 = solver_->arc_cache_hits();
  const long steps0 = solver_->integrator_stats().steps;
  auto cached = solver_->CostateSensitivity(problem, solution);
  ASSERT_TRUE(cached.ok()) << cached.status();
  EXPECT_EQ(solver_->arc_cache_hits() - hits0, solution.arcs());
  EXPECT_EQ(solver_->integrator_stats().steps, steps0);
  // A fresh solver integrates everything and must give the same bits.
  std::unique_ptr<ShootingSolver> fresh;
  ASSERT_NO_FATAL_FAILURE(MakeSolver(options_, &fresh));
  auto integrated = fresh->CostateSensitivity(problem, solution);
  ASSERT_TRUE(integrated.ok()) << integrated.status();
  EXPECT_EQ(fresh->arc_cache_hits(), 0);
  EXPECT_GT(fresh->integrator_stats().steps, 0);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) EXPECT_EQ((*cached)(r, c), (*integrated)(r, c)) << r << "," << c;
  }
}

TEST_F(ShootingTest, KnownTransitionMatricesReplaceTheFirstJacobianIntegration) {
  Vec6 y0;
  ShootingSolution truth, guess;
  ShootingProblem problem;
  ASSERT_NO_FATAL_FAILURE(MakeManufactured(&y0, &truth, &problem, &guess));
  // The transition matrices of the guess's arcs, from another solver.
  std::unique_ptr<ShootingSolver> other;
  ASSERT_NO_FATAL_FAILURE(MakeSolver(options_, &other));
  std::vector<Mat6> phis;
  ASSERT_TRUE(other->ArcTransitions(problem, guess, &phis).ok());
  ASSERT_EQ(static_cast<int>(phis.size()), guess.arcs());
  // Each is d y(t_{j+1}) / d y(t_j): check one column against central differences.
  {
    const int j = 1, c = kLambdaE;
    const double d = 1e-6 * std::abs(guess.nodes[j][c]);
    Vec6 yp = guess.nodes[j], ym = guess.nodes[j], y1p, y1m;
    yp[c] += d;
    ym[c] -= d;
    ASSERT_TRUE(other->IntegrateArc(guess.node_times_s[j], yp, guess.node_times_s[j + 1], &y1p,
                                    nullptr).ok());
    ASSERT_TRUE(other->IntegrateArc(guess.node_times_s[j], ym, guess.node_times_s[j + 1], &y1m,
                                    nullptr).ok());
    const Vec6 col = (y1p - y1m) / (2 * d);
    for (int r = 0; r < 6; ++r) {
      EXPECT_NEAR(phis[j](r, c), col[r], 1e-5 * col.cwiseAbs().maxCoeff()) << "row " << r;
    }
  }
  ShootingSolution with_known = guess, without = guess;
  const SolveReport a = solver_->Solve(problem, &with_known, &phis);
  std::unique_ptr<ShootingSolver> plain;
  ASSERT_NO_FATAL_FAILURE(MakeSolver(options_, &plain));
  const SolveReport b = plain->Solve(problem, &without);
  ASSERT_TRUE(a.converged()) << a.message;
  ASSERT_TRUE(b.converged()) << b.message;
  EXPECT_EQ(a.iterations, b.iterations);
  EXPECT_LT(a.jacobian_evaluations, b.jacobian_evaluations);  // the first Jacobian was given
  const Vec6& sc = options_.scale;
  for (int i = 3; i < 6; ++i) {
    EXPECT_NEAR(with_known.nodes[0][i] / sc[i], without.nodes[0][i] / sc[i], 1e-9) << i;
  }
}

TEST_F(ShootingTest, ChordStepsConvergeToTheNewtonSolution) {
  Vec6 y0;
  ShootingSolution truth, guess;
  ShootingProblem problem;
  ASSERT_NO_FATAL_FAILURE(MakeManufactured(&y0, &truth, &problem, &guess));
  ShootingOptions chord_options = options_;
  chord_options.reuse_jacobian = true;
  std::unique_ptr<ShootingSolver> chord;
  ASSERT_NO_FATAL_FAILURE(MakeSolver(chord_options, &chord));
  ShootingSolution c = guess, n = guess;
  const SolveReport rc = chord->Solve(problem, &c);
  const SolveReport rn = solver_->Solve(problem, &n);
  ASSERT_TRUE(rc.converged()) << rc.message;
  ASSERT_TRUE(rn.converged()) << rn.message;
  EXPECT_LT(rc.jacobian_evaluations, rn.jacobian_evaluations);
  const Vec6& sc = options_.scale;
  for (int i = 3; i < 6; ++i) {
    EXPECT_NEAR(c.nodes[0][i] / sc[i], y0[i] / sc[i], kRecoveredCostateTolerance) << i;
  }
}

// Broyden updates (ShootingOptions::broyden) from a stale Jacobian: the
// transition matrices of a guess three times as far off as the one solved
// from, the heading chain's situation (the last member's matrices, a step
// away). Plain chord steps contract poorly there and renew the Jacobian
// (sensitivity integrations); the Broyden-updated steps learn it from the
// steps they take and reach the same root with fewer Jacobian evaluations.
TEST_F(ShootingTest, BroydenUpdatesReachTheChordRootFromAStaleJacobian) {
  Vec6 y0;
  ShootingSolution guess;
  ShootingProblem problem;
  std::vector<Mat6> stale;
  ASSERT_NO_FATAL_FAILURE(MakeStaleJacobian(&y0, &guess, &problem, &stale));
  ShootingOptions chord_options = options_;
  chord_options.reuse_jacobian = true;
  ShootingOptions broyden_options = chord_options;
  broyden_options.broyden = true;
  std::unique_ptr<ShootingSolver> chord, broyden;
  ASSERT_NO_FATAL_FAILURE(MakeSolver(chord_options, &chord));
  ASSERT_NO_FATAL_FAILURE(MakeSolver(broyden_options, &broyden));
  ShootingSolution c = guess, b = guess;
  const SolveReport rc = chord->Solve(problem, &c, &stale);
  const SolveReport rb = broyden->Solve(problem, &b, &stale);
  ASSERT_TRUE(rc.converged()) << rc.message;
  ASSERT_TRUE(rb.converged()) << rb.message;
  ExpectReportFilled(rb, guess.arcs());
  EXPECT_LT(rb.jacobian_evaluations, rc.jacobian_evaluations)
      << "Broyden " << rb.iterations << " iterations, chord " << rc.iterations;
  const Vec6& sc = options_.scale;
  for (int i = 3; i < 6; ++i) {
    EXPECT_NEAR(b.nodes[0][i] / sc[i], y0[i] / sc[i], kRecoveredCostateTolerance) << i;
    EXPECT_NEAR(b.nodes[0][i] / sc[i], c.nodes[0][i] / sc[i], kRecoveredCostateTolerance) << i;
  }
}

// Options::coarse_rtol: from a distant start, the trials far from the root
// are integrated at the coarse rtol. The solve reaches the chord_rtol root
// (within the chord error tolerance of the solve without them) with fewer
// right-hand-side evaluations (each root is within its estimated error,
// chord_error_tolerance, of the chord_rtol residuals' root).
TEST_F(ShootingTest, CoarseChordTrialsReachTheSameRootWithFewerEvaluations) {
  Vec6 y0;
  ShootingSolution guess;
  ShootingProblem problem;
  std::vector<Mat6> stale;
  ASSERT_NO_FATAL_FAILURE(MakeStaleJacobian(&y0, &guess, &problem, &stale));
  ShootingOptions fine_options = options_;
  fine_options.reuse_jacobian = true;
  fine_options.broyden = true;
  ShootingOptions coarse_options = fine_options;
  coarse_options.coarse_rtol = options_.rtol;
  std::unique_ptr<ShootingSolver> fine, coarse;
  ASSERT_NO_FATAL_FAILURE(MakeSolver(fine_options, &fine));
  ASSERT_NO_FATAL_FAILURE(MakeSolver(coarse_options, &coarse));
  ShootingSolution f = guess, c = guess;
  const SolveReport rf = fine->Solve(problem, &f, &stale);
  const SolveReport rc = coarse->Solve(problem, &c, &stale);
  ASSERT_TRUE(rf.converged()) << rf.message;
  ASSERT_TRUE(rc.converged()) << rc.message;
  ExpectReportFilled(rc, guess.arcs());
  // The test is only meaningful if some trials were far from the root.
  ASSERT_GT(rc.residual_history.size(), 2u);
  ASSERT_GT(rc.residual_history[1], kCoarseChordResidual);
  EXPECT_LT(rc.rhs_evaluations, rf.rhs_evaluations)
      << "coarse " << rc.iterations << " iterations, fine " << rf.iterations;
  const Eigen::VectorXd zf = fine->Unknowns(f), zc = coarse->Unknowns(c);
  EXPECT_LE((zf - zc).lpNorm<Eigen::Infinity>(), 2.0 * fine_options.chord_error_tolerance);
  EXPECT_LE(rc.residual_norm, options_.tolerance);
}

// The neighbor pattern: a converged solution, its arcs' transition matrices,
// and a perturbed initial state. Taking the known arcs as converged at the
// first evaluation (known_arcs_converged) integrates only the first arc
// there: the initial residual is that arc's alone, and the chord solve
// reaches the same root with fewer right-hand-side evaluations.
TEST_F(ShootingTest, KnownConvergedArcsAreNotIntegratedAtTheFirstEvaluation) {
  ShootingSolution converged;
  std::vector<Mat6> phis;
  ShootingProblem problem, perturbed;
  ASSERT_NO_FATAL_FAILURE(MakeNeighborPattern(&converged, &phis, &problem, &perturbed));
  ShootingOptions chord_options = options_;
  chord_options.reuse_jacobian = true;
  const Vec6& sc = options_.scale;
  SolveReport reports[2];
  ShootingSolution roots[2];
  for (const bool skip : {false, true}) {
    std::unique_ptr<ShootingSolver> chord;
    ASSERT_NO_FATAL_FAILURE(MakeSolver(chord_options, &chord));
    roots[skip] = converged;
    reports[skip] = chord->Solve(perturbed, &roots[skip], &phis, skip);
    ASSERT_TRUE(reports[skip].converged()) << skip << ": " << reports[skip].message;
  }
  // The first residual: only arc 0's rows (continuity at node 1) are nonzero.
  Eigen::VectorXd f0;
  {
    std::unique_ptr<ShootingSolver> plain;
    ASSERT_NO_FATAL_FAILURE(MakeSolver(options_, &plain));
    ShootingSolution at = converged;
    at.nodes[0].head<3>() = perturbed.x0;
    Vec6 y1;
    Mat6 phi;  // integrated with sensitivities, as the solver's first arc
    ASSERT_TRUE(plain->IntegrateArc(at.node_times_s[0], at.nodes[0], at.node_times_s[1], &y1,
                                    &phi).ok());
    f0 = (y1 - at.nodes[1]).cwiseQuotient(sc);
  }
  EXPECT_NEAR(reports[true].residual_history[0], f0.lpNorm<Eigen::Infinity>(),
              1e-12 * f0.lpNorm<Eigen::Infinity>());
  EXPECT_LT(reports[true].rhs_evaluations, reports[false].rhs_evaluations);
  for (int i = 3; i < 6; ++i) {
    EXPECT_NEAR(roots[true].nodes[0][i] / sc[i], roots[false].nodes[0][i] / sc[i], 1e-9) << i;
  }
}

// ShootingOptions::apply_last_correction on the neighbor pattern (a converged
// solution's matrices, a perturbed start): the solve stops with the last
// chord correction applied instead of integrating the iterate it gives, so it
// integrates once less and reaches the same root to within the chord error
// tolerance.
TEST_F(ShootingTest, TheLastChordCorrectionIsAppliedWithoutIntegratingIt) {
  ShootingSolution converged;
  std::vector<Mat6> phis;
  ShootingProblem problem, perturbed;
  ASSERT_NO_FATAL_FAILURE(MakeNeighborPattern(&converged, &phis, &problem, &perturbed));
  ShootingOptions chord_options = options_;
  chord_options.reuse_jacobian = true;
  SolveReport reports[2];
  ShootingSolution roots[2];
  for (const bool apply : {false, true}) {
    chord_options.apply_last_correction = apply;
    std::unique_ptr<ShootingSolver> chord;
    ASSERT_NO_FATAL_FAILURE(MakeSolver(chord_options, &chord));
    roots[apply] = converged;
    reports[apply] = chord->Solve(perturbed, &roots[apply], &phis, true);
    ASSERT_TRUE(reports[apply].converged()) << apply << ": " << reports[apply].message;
    ExpectReportFilled(reports[apply], converged.arcs());
  }
  EXPECT_THAT(reports[true].message, ::testing::HasSubstr("last correction"));
  EXPECT_LT(reports[true].iterations, reports[false].iterations);
  EXPECT_LT(reports[true].rhs_evaluations, reports[false].rhs_evaluations);
  const Eigen::VectorXd za = solver_->Unknowns(roots[true]), zb = solver_->Unknowns(roots[false]);
  EXPECT_LE((za - zb).lpNorm<Eigen::Infinity>(), chord_options.chord_error_tolerance);
}

// Arcs integrated on several threads: the same iterates, residuals and
// evaluation counts as on one thread, bit for bit (each arc is a fresh CVODES
// start from its own vector), for Newton and for chord steps; the thread
// count is bounded.
TEST_F(ShootingTest, ThreadedArcsGiveBitIdenticalSolves) {
  Vec6 y0;
  ShootingSolution truth, guess;
  ShootingProblem problem;
  ASSERT_NO_FATAL_FAILURE(MakeManufactured(&y0, &truth, &problem, &guess));
  for (const bool chord : {false, true}) {
    ShootingOptions one = options_, three = options_;
    one.reuse_jacobian = three.reuse_jacobian = chord;
    three.threads = 3;
    std::unique_ptr<ShootingSolver> s1, s3;
    ASSERT_NO_FATAL_FAILURE(MakeSolver(one, &s1));
    ASSERT_NO_FATAL_FAILURE(MakeSolver(three, &s3));
    ShootingSolution a = guess, b = guess;
    const SolveReport ra = s1->Solve(problem, &a);
    const SolveReport rb = s3->Solve(problem, &b);
    ASSERT_TRUE(ra.converged()) << ra.message;
    ASSERT_TRUE(rb.converged()) << rb.message;
    EXPECT_EQ(ra.iterations, rb.iterations) << "chord " << chord;
    EXPECT_EQ(ra.residual_history, rb.residual_history) << "chord " << chord;
    EXPECT_EQ(ra.rhs_evaluations, rb.rhs_evaluations) << "chord " << chord;
    EXPECT_EQ(ra.jacobian_evaluations, rb.jacobian_evaluations) << "chord " << chord;
    for (int j = 0; j < a.arcs(); ++j) {
      EXPECT_TRUE(a.nodes[j] == b.nodes[j]) << "chord " << chord << ", node " << j;
    }
    auto ka = s1->CostateSensitivity(problem, a);
    auto kb = s3->CostateSensitivity(problem, b);
    ASSERT_TRUE(ka.ok() && kb.ok());
    EXPECT_TRUE(*ka == *kb) << "chord " << chord;
  }
  for (const int bad : {0, kMaxShootingThreads + 1}) {
    ShootingOptions o = options_;
    o.threads = bad;
    auto s = ShootingSolver::Create(*system_, o);
    EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument) << bad;
    EXPECT_NE(s.status().message().find("threads"), std::string::npos) << s.status();
  }
}

TEST_F(ShootingTest, OneIterationFromAPerturbedGuessReportsMaxIterationsWithDiagnostics) {
  Vec6 y0;
  ShootingSolution truth, solution;
  ShootingProblem problem;
  ASSERT_NO_FATAL_FAILURE(MakeManufactured(&y0, &truth, &problem, &solution));
  ShootingOptions options = options_;
  options.max_iterations = 1;
  std::unique_ptr<ShootingSolver> solver;
  ASSERT_NO_FATAL_FAILURE(MakeSolver(options, &solver));
  const SolveReport report = solver->Solve(problem, &solution);
  EXPECT_FALSE(report.converged());
  EXPECT_EQ(report.termination, Termination::kMaxIterations) << report.message;
  EXPECT_EQ(report.iterations, 1);
  ASSERT_EQ(report.residual_history.size(), 2u);
  EXPECT_LT(report.residual_history[1], report.residual_history[0]);
  EXPECT_GT(report.residual_norm, options.tolerance);
  ExpectReportFilled(report, solution.arcs());
}

TEST_F(ShootingTest, WrongSignLambdaEGuessIsRefusedAtOnceAsInfeasible) {
  // lambda_E > 0 everywhere: C_L would maximize H instead of minimizing it.
  // The solver refuses such a guess before integrating (default options: no
  // line search grinding through arcs on which the clamped C_L jumps).
  ShootingProblem problem;
  problem.x0 = equilibrium_.head<3>();
  problem.xf = equilibrium_.head<3>();
  ShootingSolution solution;
  solution.node_times_s = UniformNodeTimes(0.0, kDashHorizon_s, kMaxArc_s);
  Vec6 guess = equilibrium_;
  guess[kLambdaE] = -guess[kLambdaE];
  solution.nodes.assign(solution.arcs(), guess);
  const SolveReport report = solver_->Solve(problem, &solution);
  EXPECT_FALSE(report.converged());
  EXPECT_EQ(report.termination, Termination::kInfeasible) << report.message;
  EXPECT_THAT(report.message, HasSubstr("lambda_E"));
  EXPECT_EQ(report.iterations, 0);
  EXPECT_FALSE(report.residual_norm <= options_.tolerance);
  EXPECT_GE(report.worst_node, 1);
  EXPECT_LT(report.wall_s, 1.0);
}

TEST_F(ShootingTest, GuessThatCannotBeIntegratedGivesIntegratorFailureNamingTheArc) {
  Vec6 y0;
  ShootingSolution truth, solution;
  ShootingProblem problem;
  ASSERT_NO_FATAL_FAILURE(MakeManufactured(&y0, &truth, &problem, &solution));
  // Node 1 below its own energy height: V is not defined there (E < h).
  solution.nodes[1][kAltitude] = solution.nodes[1][kEnergy] + 1000.0;
  const SolveReport report = solver_->Solve(problem, &solution);
  EXPECT_FALSE(report.converged());
  EXPECT_EQ(report.termination, Termination::kIntegratorFailure) << report.message;
  EXPECT_THAT(report.message, HasSubstr("arc 1"));
  EXPECT_EQ(report.iterations, 0);
  // No residual could be computed: it must not read as a small one, and the
  // failing arc's end node is the worst.
  EXPECT_FALSE(report.residual_norm <= options_.tolerance)
      << "residual_norm " << report.residual_norm << " after an integrator failure";
  EXPECT_EQ(report.worst_node, 2);
}

// (f) A three-arc climb from level flight at sea level: 5 s on the terrain,
// then 30 s of free arc toward a typical climb state, with energy-state-like
// costates (the residuals need not vanish for a derivative check).
void ExpectParametricJacobianMatchesCentralDifferences(const Aircraft& aircraft, bool terrain) {
  const ClimbSystem climb(aircraft, /*variable_mass=*/true);
  ClimbVec scale;
  scale << 1e4, 1e3, 0.3, 1e4, 4e-3, 0.11, 8.0, 6e-3;
  auto shooting = ClimbShootingSystem::Create(climb, terrain, kParamCheckRtol, scale);
  ASSERT_TRUE(shooting.ok()) << shooting.status();
  ShootingOptionsT<kClimbStates> options;
  options.rtol = kParamCheckRtol;
  options.scale = scale;
  auto solver = ShootingSolverT<ClimbShootingSystem>::Create(**shooting, options);
  ASSERT_TRUE(solver.ok()) << solver.status();
  ShootingProblemT<4> problem;
  problem.x0 << 0.0, 424.26, 0.0, 42000.0;
  problem.xf << 3000.0, 700.0, 0.1, 0.0;
  ShootingSolverT<ClimbShootingSystem>::Solution solution;
  solution.node_times_s = {0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0};
  ClimbVec y;
  y << 0.0, 430.0, 0.0, 41900.0, -4e-3, -0.11, -8.0, 6e-3;
  for (int j = 0; j < 3; ++j) {
    y[kClimbAltitude] = 1000.0 * j;
    y[kClimbSpeed] = 430.0 + 90.0 * j;
    y[kClimbPathAngle] = 0.05 * j;
    solution.nodes.push_back(y);
  }
  solution.params << 30.0, terrain ? 5.0 : 0.0;
  auto error = ShootingJacobianError(**solver, problem, solution, kParamCheckStep);
  ASSERT_TRUE(error.ok()) << error.status();
  EXPECT_LT(*error, kJacobianColumnTolerance);
  // The parameter columns alone (the last two), for a sharper message.
  const int params = static_cast<int>((*solver)->Unknowns(solution).size()) - 2;
  auto param_error = ShootingJacobianError(**solver, problem, solution, kParamCheckStep, params);
  ASSERT_TRUE(param_error.ok()) << param_error.status();
  EXPECT_LT(*param_error, kParamJacobianTolerance);
}

TEST_F(ShootingTest, FreeParameterDerivativesMatchCentralDifferencesWithTheTerrainRun) {
  ExpectParametricJacobianMatchesCentralDifferences(*aircraft_, /*terrain=*/true);
}

TEST_F(ShootingTest, FreeParameterDerivativesMatchCentralDifferencesWithoutTheTerrainRun) {
  ExpectParametricJacobianMatchesCentralDifferences(*aircraft_, /*terrain=*/false);
}

}  // namespace
}  // namespace gtgen::core
