// Tests of the variable-mass nominal (core/mass_nominal.h) and of the 8-state
// multiple shooting (MassShootingSolver, core/shooting.h) on the built-in F-4
// (42000 lbf, specific_impulse_s 1600 s), default NominalOptions, rtol 1e-11:
//  (a) the arc transition matrices (the blocks of the shooting Jacobian)
//      against central differences of IntegrateArc on short arcs of the
//      variable-mass nominal, and CostateSensitivity of a tail problem against
//      central differences of re-solved initial costates;
//  (b) fuel-flow factor 0: the 8-state solution is the constant-weight nominal
//      with W constant and lambda_W(t_f) = 0;
//  (c) the variable-mass nominal: convergence, n(0) = 1, W decreasing to
//      final_weight_lbf, lambda_W(t_f) = 0, H constant, lift-off energy moved;
//  (d) lambda_W(0) = -d range / d W0 by re-solves at W0 +- 100 lbf (J = -range
//      is minimized, H = lambda^T f - V cos(gamma), so lambda(t_0) = dJ/dx0),
//      and the same for lambda_E(0) and lambda_h(0);
//  (e) an aircraft without specific_impulse_s is refused.
// The constant-weight and variable-mass nominals (~5 s + ~2.5 s) are computed
// once per process (F4() below): ~12 s for the whole binary. ctest runs each
// case in its own process (gtest_discover_tests), so there every case but (e)
// pays for them again, unless core/CMakeLists.txt lists this test as
// ONE_PROCESS.
#include "core/mass_nominal.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/aircraft.h"
#include "core/dynamics.h"
#include "core/envelope.h"
#include "core/integrator.h"
#include "core/nominal.h"
#include "core/neighbor_solve.h"
#include "core/nominal_solve.h"
#include "core/problem_options.h"
#include "core/result_json.h"
#include "core/run_local.h"
#include "core/table_reduction.h"
#include "core/shooting.h"
#include "core/units.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace gtgen::core {
namespace {

using ::testing::HasSubstr;
using Vec4 = Eigen::Matrix<double, 4, 1>;
using Mat4 = Eigen::Matrix<double, 4, 4>;

constexpr double kRtol = 1e-11;
constexpr double kF4WeightLbf = 42000.0;

struct Fixture {
  bool ok = false;
  std::unique_ptr<Aircraft> aircraft;
  NominalPath constant_weight;
  MassNominalPath mass;
  Vec8 scale;
  double constant_weight_wall_s = 0.0;
  double mass_wall_s = 0.0;
};

const Fixture& F4() {
  static const Fixture* fixture = [] {
    auto* f = new Fixture;
    absl::StatusOr<Aircraft> ac = Aircraft::Load("f4");
    EXPECT_TRUE(ac.ok()) << ac.status();
    if (!ac.ok()) return f;
    f->aircraft = std::make_unique<Aircraft>(*ac);
    auto t0 = std::chrono::steady_clock::now();
    absl::StatusOr<NominalPath> cw = ComputeNominalForAircraft(*f->aircraft, NominalOptions{});
    EXPECT_TRUE(cw.ok()) << cw.status();
    if (!cw.ok()) return f;
    f->constant_weight = *cw;
    auto t1 = std::chrono::steady_clock::now();
    absl::StatusOr<MassNominalPath> mass =
        ComputeVariableMassNominal(*f->aircraft, f->constant_weight, kRtol);
    EXPECT_TRUE(mass.ok()) << mass.status();
    if (!mass.ok()) return f;
    f->mass = *mass;
    auto t2 = std::chrono::steady_clock::now();
    f->constant_weight_wall_s = std::chrono::duration<double>(t1 - t0).count();
    f->mass_wall_s = std::chrono::duration<double>(t2 - t1).count();
    f->scale = MassShootingScale(f->constant_weight.dash, f->aircraft->weight_lbf());
    f->ok = true;
    return f;
  }();
  return *fixture;
}

std::unique_ptr<MassShootingSolver> MakeSolver(const VariableMassSystem& sys, const Vec8& scale) {
  ShootingOptions8 so;
  so.rtol = kRtol;
  so.scale = scale;
  absl::StatusOr<std::unique_ptr<MassShootingSolver>> solver = MassShootingSolver::Create(sys, so);
  EXPECT_TRUE(solver.ok()) << solver.status();
  return solver.ok() ? std::move(*solver) : nullptr;
}

// ---------------------------------------------------------------------------
// (a) Shooting Jacobian and costate sensitivity.

// Two consecutive arcs of this length [s] from the nominal's middle node.
constexpr double kShortArc_s = 2.0;
// Central-difference step of y0 component i: kArcStep * scale[i] (scales
// E 73173 ft, h 23463 ft, gamma 1 rad, W 42000 lbf, lambda_E = lambda_h 0.477,
// lambda_gamma 1524 ft/rad, lambda_W 0.83 ft/lbf: steps E 0.73 ft, gamma
// 1e-5 rad, W 0.42 lbf, ...). The quotient's truncation is
// ~step^2 of the scaled third derivative: observed 5.1e-7 at 1e-4, 5.1e-9 at
// 1e-5 (of the largest scaled entry).
constexpr double kArcStep = 1e-5;
// The differenced integrations run at this rtol: at the solver's 1e-11 the
// quotients carry a floor of ~3.9e-8 (observed for steps 1e-5 .. 1e-6: the
// noise of the differenced integrations), at 1e-13 the truncation dominates.
// (Computing the transition matrices at 1e-13 as well changes nothing: the
// solver's CVODES sensitivities are accurate beyond 5e-9 here.)
constexpr double kReferenceRtol = 1e-13;
// Scaled transition matrix diag(1/s) Phi diag(s) vs the quotients, relative
// to the largest scaled entry: observed 5.1e-9 (truncation); 20x margin.
constexpr double kArcJacobianTolerance = 1e-7;
// Steps of x0 = (E, h, gamma, W) for the tail problem's re-solves.
constexpr double kSensStepEnergy_ft = 1.0;
constexpr double kSensStepAltitude_ft = 1.0;
constexpr double kSensStepPathAngle_rad = 1e-5;
constexpr double kSensStepWeight_lbf = 10.0;
// Scaled sensitivity entries vs the quotients of re-solved costates, relative
// to the largest scaled entry. The scaled steps are 1.4e-5 (E), 4.3e-5 (h),
// 1e-5 (gamma), 2.4e-4 (W): truncation <= ~1e-7; a re-solve's scaled residual
// (<= 1e-10, in practice ~1e-12 after the quadratic last step) over the step
// is the noise, <= ~1e-7. Observed 5.1e-9 (tail from t = 256.5 s, 26 arcs).
constexpr double kSensitivityTolerance = 1e-6;
// d lambda0/d x0 is the Hessian of the optimal return: symmetric to the solve
// accuracy, relative to the largest entry of diag(s_x) S diag(s_x).
constexpr double kSymmetryTolerance = 1e-8;

TEST(MassShooting, ArcTransitionsMatchCentralDifferencesOfIntegrateArc) {
  const Fixture& f = F4();
  ASSERT_TRUE(f.ok);
  VariableMassSystem sys(*f.aircraft, 1.0);
  std::unique_ptr<MassShootingSolver> solver = MakeSolver(sys, f.scale);
  ASSERT_NE(solver, nullptr);
  const ShootingSolution8& nominal = f.mass.solution;
  const int mid = nominal.arcs() / 2;
  const double t0 = nominal.node_times_s[mid];
  // A two-arc piece of the nominal: its nodes on the nominal, the problem
  // from its start to its (integrated) end.
  ShootingSolution8 piece;
  piece.node_times_s = {t0, t0 + kShortArc_s, t0 + 2.0 * kShortArc_s};
  Vec8 y = nominal.nodes[mid];
  for (int j = 0; j < 2; ++j) {
    piece.nodes.push_back(y);
    Vec8 y1;
    ASSERT_TRUE(solver->IntegrateArc(piece.node_times_s[j], y, piece.node_times_s[j + 1], &y1,
                                     nullptr)
                    .ok());
    y = y1;
  }
  ShootingProblem8 problem;
  problem.x0 = piece.nodes[0].head<4>();
  problem.xf << y[kMassEnergy], y[kMassAltitude], y[kMassPathAngle], y[kMassLambdaW];
  std::vector<Mat8> phis;
  ASSERT_TRUE(solver->ArcTransitions(problem, piece, &phis).ok());
  ShootingOptions8 reference_options;
  reference_options.rtol = kReferenceRtol;
  reference_options.scale = f.scale;
  absl::StatusOr<std::unique_ptr<MassShootingSolver>> reference =
      MassShootingSolver::Create(sys, reference_options);
  ASSERT_TRUE(reference.ok()) << reference.status();
  ASSERT_EQ(phis.size(), 2u);
  const Vec8& s = f.scale;
  double worst = 0.0;
  int worst_arc = -1, worst_r = -1, worst_c = -1;
  for (int j = 0; j < 2; ++j) {
    Mat8 fd;
    for (int c = 0; c < 8; ++c) {
      const double step = kArcStep * s[c];
      Vec8 plus = piece.nodes[j], minus = piece.nodes[j];
      plus[c] += step;
      minus[c] -= step;
      Vec8 y_plus, y_minus;
      ASSERT_TRUE((*reference)->IntegrateArc(piece.node_times_s[j], plus, piece.node_times_s[j + 1],
                                       &y_plus, nullptr)
                      .ok());
      ASSERT_TRUE((*reference)->IntegrateArc(piece.node_times_s[j], minus, piece.node_times_s[j + 1],
                                       &y_minus, nullptr)
                      .ok());
      fd.col(c) = (y_plus - y_minus) / (2.0 * step);
    }
    const Mat8 scaled = s.cwiseInverse().asDiagonal() * phis[j] * s.asDiagonal();
    const Mat8 scaled_fd = s.cwiseInverse().asDiagonal() * fd * s.asDiagonal();
    const double largest = scaled.cwiseAbs().maxCoeff();
    ASSERT_GT(largest, 0.0);
    for (int r = 0; r < 8; ++r) {
      for (int c = 0; c < 8; ++c) {
        const double err = std::abs(scaled(r, c) - scaled_fd(r, c)) / largest;
        if (err > worst) {
          worst = err;
          worst_arc = j;
          worst_r = r;
          worst_c = c;
        }
        EXPECT_LE(err, kArcJacobianTolerance) << "arc " << j << ", d y_" << r << " / d y0_" << c
                                              << ": " << scaled(r, c) << " vs " << scaled_fd(r, c);
      }
    }
    // The one-arc IntegrateArc sensitivity is the same matrix.
    Vec8 y1;
    Mat8 phi;
    ASSERT_TRUE(solver->IntegrateArc(piece.node_times_s[j], piece.nodes[j],
                                     piece.node_times_s[j + 1], &y1, &phi)
                    .ok());
    EXPECT_EQ(phi, phis[j]) << "arc " << j;
  }
  std::printf("[observed] arc Jacobian vs central differences: %.3e of the largest scaled entry "
              "(arc %d, d y_%d / d y0_%d)\n",
              worst, worst_arc, worst_r, worst_c);
}

TEST(MassShooting, CostateSensitivityOfTailProblemMatchesResolves) {
  const Fixture& f = F4();
  ASSERT_TRUE(f.ok);
  VariableMassSystem sys(*f.aircraft, 1.0);
  std::unique_ptr<MassShootingSolver> solver = MakeSolver(sys, f.scale);
  ASSERT_NE(solver, nullptr);
  const ShootingSolution8& nominal = f.mass.solution;
  const int mid = nominal.arcs() / 2;
  ShootingSolution8 tail;
  tail.node_times_s.assign(nominal.node_times_s.begin() + mid, nominal.node_times_s.end());
  tail.nodes.assign(nominal.nodes.begin() + mid, nominal.nodes.end());
  ShootingProblem8 problem;
  problem.x0 = tail.nodes[0].head<4>();
  problem.xf = f.mass.problem.xf;
  EXPECT_EQ(problem.xf, Vec4(f.mass.dash.energy_ft, f.mass.dash.altitude_ft, 0.0, 0.0));
  const SolveReport report = solver->Solve(problem, &tail);
  ASSERT_TRUE(report.converged()) << report.message;
  const absl::StatusOr<Mat4> sens = solver->CostateSensitivity(problem, tail);
  ASSERT_TRUE(sens.ok()) << sens.status();
  const double steps[4] = {kSensStepEnergy_ft, kSensStepAltitude_ft, kSensStepPathAngle_rad,
                           kSensStepWeight_lbf};
  Mat4 fd;
  for (int c = 0; c < 4; ++c) {
    ShootingProblem8 plus = problem, minus = problem;
    plus.x0[c] += steps[c];
    minus.x0[c] -= steps[c];
    ShootingSolution8 sp = tail, sm = tail;
    const SolveReport rp = solver->Solve(plus, &sp);
    const SolveReport rm = solver->Solve(minus, &sm);
    ASSERT_TRUE(rp.converged()) << "x0[" << c << "] + step: " << rp.message;
    ASSERT_TRUE(rm.converged()) << "x0[" << c << "] - step: " << rm.message;
    fd.col(c) = (sp.nodes[0].tail<4>() - sm.nodes[0].tail<4>()) / (2.0 * steps[c]);
  }
  const Vec8& s = f.scale;
  const Mat4 row_scale = s.tail<4>().cwiseInverse().asDiagonal();
  const Mat4 col_scale = s.head<4>().asDiagonal();
  const Mat4 scaled = row_scale * (*sens) * col_scale;
  const Mat4 scaled_fd = row_scale * fd * col_scale;
  const double largest = scaled.cwiseAbs().maxCoeff();
  ASSERT_GT(largest, 0.0);
  double worst = 0.0;
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) {
      const double err = std::abs(scaled(r, c) - scaled_fd(r, c)) / largest;
      worst = std::max(worst, err);
      EXPECT_LE(err, kSensitivityTolerance)
          << "d lambda_" << r << "(t0) / d x0_" << c << ": " << scaled(r, c) << " vs "
          << scaled_fd(r, c);
    }
  }
  // Symmetry of the Hessian, in x0 scaled both ways (observed 3e-13).
  const Mat4 sym = col_scale * (*sens) * col_scale;
  const double size = sym.cwiseAbs().maxCoeff();
  double worst_sym = 0.0;
  for (int r = 0; r < 4; ++r) {
    for (int c = r + 1; c < 4; ++c) {
      const double err = std::abs(sym(r, c) - sym(c, r)) / size;
      worst_sym = std::max(worst_sym, err);
      EXPECT_LE(err, kSymmetryTolerance) << "entries (" << r << ", " << c << ")";
    }
  }
  std::printf("[observed] tail from t = %.1f s (%d arcs): sensitivity vs re-solves %.3e, "
              "asymmetry %.3e (of the largest scaled entry)\n",
              tail.node_times_s[0], tail.arcs(), worst, worst_sym);
}

// ---------------------------------------------------------------------------
// (b) Fuel-flow factor 0.

// (E, h, gamma, lambda) nodes vs the constant-weight nominal, per component
// scaled by MassShootingScale (= ShootingScale there): both solves stop at a
// scaled residual <= 1e-10; the 8-state integration chooses its own steps
// (observed 3.4e-11 after 2 Newton iterations).
constexpr double kZeroFlowNodeTolerance = 1e-8;
// W: dW/dt = 0 exactly, so W is 42000 to rounding (relative; observed 0:
// bit-exact at every node and at t_f).
constexpr double kZeroFlowWeightTolerance = 1e-14;
// lambda_W(t_f) / scale: the terminal residual of the converged solve
// (tolerance 1e-10, or the 50x noise floor of shooting.h). Observed 8e-12 at
// fuel flow 0 and 1.2e-12 for the variable-mass nominal.
constexpr double kTerminalLambdaWTolerance = 5e-9;

TEST(MassNominal, ZeroFuelFlowReproducesTheConstantWeightNominal) {
  const Fixture& f = F4();
  ASSERT_TRUE(f.ok);
  VariableMassSystem sys(*f.aircraft, 0.0);
  std::unique_ptr<MassShootingSolver> solver = MakeSolver(sys, f.scale);
  ASSERT_NE(solver, nullptr);
  const NominalPath& cw = f.constant_weight;
  ShootingProblem8 problem;
  problem.x0 << cw.problem.x0, kF4WeightLbf;
  problem.xf << cw.problem.xf, 0.0;
  ShootingSolution8 solution;
  solution.node_times_s = cw.solution.node_times_s;
  for (const Vec6& y : cw.solution.nodes) {
    solution.nodes.push_back(VariableMassSystem::WithWeight(y, kF4WeightLbf, 0.0));
  }
  const SolveReport report = solver->Solve(problem, &solution);
  ASSERT_TRUE(report.converged()) << report.message;
  const Vec8& s = f.scale;
  double worst = 0.0, worst_w = 0.0;
  for (int j = 0; j < solution.arcs(); ++j) {
    const Vec6 part = VariableMassSystem::ConstantWeightPart(solution.nodes[j]);
    const Vec6 sc = VariableMassSystem::ConstantWeightPart(s);
    for (int i = 0; i < 6; ++i) {
      const double err = std::abs(part[i] - cw.solution.nodes[j][i]) / sc[i];
      worst = std::max(worst, err);
      EXPECT_LE(err, kZeroFlowNodeTolerance) << "node " << j << ", component " << i;
    }
    const double werr = std::abs(solution.nodes[j][kMassWeight] - kF4WeightLbf) / kF4WeightLbf;
    worst_w = std::max(worst_w, werr);
    EXPECT_LE(werr, kZeroFlowWeightTolerance) << "node " << j;
  }
  const absl::StatusOr<Vec8> yf = solver->FinalState(solution);
  ASSERT_TRUE(yf.ok()) << yf.status();
  EXPECT_LE(std::abs((*yf)[kMassWeight] - kF4WeightLbf) / kF4WeightLbf, kZeroFlowWeightTolerance);
  const double lw = std::abs((*yf)[kMassLambdaW]) / s[kMassLambdaW];
  EXPECT_LE(lw, kTerminalLambdaWTolerance);
  std::printf("[observed] fuel flow 0: %d iterations, nodes vs constant weight %.3e (scaled), "
              "W %.3e (relative), |lambda_W(t_f)|/scale %.3e, lambda_W(0) = %.6g ft/lbf\n",
              report.iterations, worst, worst_w, lw, solution.nodes[0][kMassLambdaW]);
}

// ---------------------------------------------------------------------------
// (c) The variable-mass nominal.

constexpr double kLoadFactorTolerance = 1e-7;  // |n(0) - 1| (mass_nominal.cc)
// (E, h, gamma)(t_f) vs the dash point, relative (table_stages_test.cc).
constexpr double kTerminalRelTolerance = 1e-8;
// |H(t) - H(t_0)| / |H(t_0)| over all Trajectory samples (table_stages_test.cc;
// observed 1.5e-10 over 1727 samples).
constexpr double kHamiltonianRelTolerance = 1e-8;
// final_weight_lbf vs W at the end of the last arc, integrated again here with
// the same tolerances: the same CVODES integration, so to rounding (relative).
constexpr double kFinalWeightTolerance = 1e-12;
// Lift-off energies of the two nominals must differ by more than this [ft].
// Observed 10882.12 ft (variable mass) vs 10764.71 ft (constant weight); the
// direction is not asserted: no argument for it is made here.
constexpr double kLiftoffShift_ft = 1.0;

TEST(MassNominal, ConvergesWithDecreasingWeightAndConstantHamiltonian) {
  const Fixture& f = F4();
  ASSERT_TRUE(f.ok);
  const MassNominalPath& m = f.mass;
  EXPECT_TRUE(m.report.converged()) << m.report.message;
  EXPECT_EQ(m.problem.x0[kMassWeight], kF4WeightLbf);
  EXPECT_EQ(m.problem.x0[kMassAltitude], f.constant_weight.problem.x0[kAltitude]);
  EXPECT_EQ(m.problem.x0[kMassPathAngle], 0.0);
  EXPECT_EQ(m.liftoff_energy_ft, m.problem.x0[kMassEnergy]);
  EXPECT_EQ(m.final_time_s, f.constant_weight.final_time_s);
  EXPECT_EQ(m.solution.node_times_s, f.constant_weight.solution.node_times_s);
  VariableMassSystem sys(*f.aircraft, 1.0);
  std::unique_ptr<MassShootingSolver> solver = MakeSolver(sys, f.scale);
  ASSERT_NE(solver, nullptr);
  // n(0) = 1 at the lift-off energy.
  Vec8 y0 = m.solution.nodes[0];
  y0.head<4>() = m.problem.x0;
  EXPECT_EQ(y0, m.solution.nodes[0]);
  EXPECT_LE(std::abs(sys.LoadFactor(y0) - 1.0), kLoadFactorTolerance);
  EXPECT_LE(std::abs(m.initial_load_factor - 1.0), kLoadFactorTolerance);
  // The end of the last arc.
  const absl::StatusOr<Vec8> yf = solver->FinalState(m.solution);
  ASSERT_TRUE(yf.ok()) << yf.status();
  // The terminal point is the dash point of the arriving aircraft: of the
  // aircraft at W(t_f) (to kArrivalWeightTolLbf), recomputed here.
  const DashPoint& dash = m.dash;
  EXPECT_EQ(m.problem.xf, Vec4(dash.energy_ft, dash.altitude_ft, 0.0, 0.0));
  EXPECT_LT(std::abs(m.dash_weight_lbf - m.final_weight_lbf), kArrivalWeightTolLbf);
  const absl::StatusOr<DashPoint> arrival =
      FindDashPoint(f.aircraft->WithWeight(m.dash_weight_lbf));
  ASSERT_TRUE(arrival.ok()) << arrival.status();
  EXPECT_EQ(arrival->energy_ft, dash.energy_ft);
  EXPECT_EQ(arrival->altitude_ft, dash.altitude_ft);
  // It differs from the initial weight's (lighter: the F-4's moves 6.4 ft of
  // energy and 309 ft of altitude down for 9 860 lbf), and the path fairs into
  // it: n(t_f) near 1 (the final time, not re-chosen, leaves 5.6 %), where
  // the initial weight's dash point left n(t_f) = 0.53.
  EXPECT_GT(std::abs(dash.altitude_ft - f.constant_weight.dash.altitude_ft), 100.0);
  EXPECT_LT(std::abs(m.final_load_factor - 1.0), 0.1);
  EXPECT_LE(std::abs((*yf)[kMassEnergy] - dash.energy_ft), kTerminalRelTolerance * dash.energy_ft);
  EXPECT_LE(std::abs((*yf)[kMassAltitude] - dash.altitude_ft),
            kTerminalRelTolerance * dash.altitude_ft);
  EXPECT_LE(std::abs((*yf)[kMassPathAngle]), kTerminalRelTolerance);
  const double lw = std::abs((*yf)[kMassLambdaW]) / f.scale[kMassLambdaW];
  EXPECT_LE(lw, kTerminalLambdaWTolerance);
  EXPECT_NEAR(m.final_weight_lbf, (*yf)[kMassWeight], kFinalWeightTolerance * kF4WeightLbf);
  EXPECT_LT(m.final_weight_lbf, kF4WeightLbf);
  EXPECT_NEAR(m.final_load_factor, sys.LoadFactor(*yf), 1e-12);
  // Along the trajectory: W strictly decreasing (dW/dt = -T/Isp < 0), H
  // constant.
  std::vector<std::pair<double, Vec8>> samples;
  ASSERT_TRUE(solver->Trajectory(m.solution, &samples).ok());
  ASSERT_GT(samples.size(), 100u);
  EXPECT_EQ(samples.front().first, 0.0);
  EXPECT_EQ(samples.front().second[kMassWeight], kF4WeightLbf);
  EXPECT_EQ(samples.back().first, m.final_time_s);
  EXPECT_NEAR(samples.back().second[kMassWeight], m.final_weight_lbf,
              kFinalWeightTolerance * kF4WeightLbf);
  const double h0 = sys.Hamiltonian(samples.front().second);
  double drift = 0.0;
  int increases = 0;
  for (size_t k = 0; k < samples.size(); ++k) {
    drift = std::max(drift, std::abs(sys.Hamiltonian(samples[k].second) - h0) / std::abs(h0));
    if (k > 0 && !(samples[k].second[kMassWeight] < samples[k - 1].second[kMassWeight])) {
      ++increases;
      ADD_FAILURE() << "W not decreasing at t = " << samples[k].first;
    }
  }
  EXPECT_EQ(increases, 0);
  EXPECT_LE(drift, kHamiltonianRelTolerance);
  // The lift-off energy moves with the fuel burn.
  EXPECT_GT(std::abs(m.liftoff_energy_ft - f.constant_weight.liftoff_energy_ft), kLiftoffShift_ft);
  std::printf("[observed] variable-mass nominal: %d arcs, t_f %.3f s, n(0) - 1 = %.3e, "
              "W(t_f) = %.3f lbf, n(t_f) = %.5f, |lambda_W(t_f)|/scale %.3e, H drift %.3e over "
              "%zu samples, lift-off %.4f ft (constant weight %.4f ft); wall: constant weight "
              "%.2f s, variable mass %.2f s\n",
              m.solution.arcs(), m.final_time_s, m.initial_load_factor - 1.0, m.final_weight_lbf,
              m.final_load_factor, lw, drift, samples.size(), m.liftoff_energy_ft,
              f.constant_weight.liftoff_energy_ft, f.constant_weight_wall_s, f.mass_wall_s);
  for (const std::string& line : m.log) std::printf("  log: %s\n", line.c_str());
}

// ---------------------------------------------------------------------------
// (d) lambda(0) = -d range / d x0 by re-solves.

constexpr double kWeightStep_lbf = 100.0;
constexpr double kEnergyStep_ft = 1.0;
constexpr double kAltitudeStep_ft = 1.0;
// Central quotient of re-solved ranges vs -lambda(0), relative. Truncation:
// (step/W0)^2 / 6 ~ 1e-6 for W (relative third derivative of order 1/W0^2),
// (1 ft / E ~ 1e-4)^2 for E and h. Range quadrature: CVODES at rtol 1e-11,
// ~1e-5 ft per range (of 7.65e5 ft), mostly the same in both solves; against
// range differences of 687 ft (W), 3.3 ft (E), 0.94 ft (h) it is <= 1e-5
// relative. Observed 7.8e-7 (W), 1.1e-7 (E), 3.6e-7 (h); for W it is the
// truncation (1.9e-7 at 50 lbf, 3.1e-6 at 200 lbf: quadratic in the step).
constexpr double kRangeGradientTolerance = 1e-5;

TEST(MassNominal, InitialCostatesAreRangeGradientsOfResolvedProblems) {
  const Fixture& f = F4();
  ASSERT_TRUE(f.ok);
  VariableMassSystem sys(*f.aircraft, 1.0);
  std::unique_ptr<MassShootingSolver> solver = MakeSolver(sys, f.scale);
  ASSERT_NE(solver, nullptr);
  const MassNominalPath& m = f.mass;
  const int components[3] = {kMassWeight, kMassEnergy, kMassAltitude};
  const double steps[3] = {kWeightStep_lbf, kEnergyStep_ft, kAltitudeStep_ft};
  const int costates[3] = {kMassLambdaW, kMassLambdaE, kMassLambdaH};
  const char* names[3] = {"W", "E", "h"};
  const absl::StatusOr<double> range0 = RangeAlong(sys, m.solution, m.problem.x0, kRtol, f.scale);
  ASSERT_TRUE(range0.ok()) << range0.status();
  for (int k = 0; k < 3; ++k) {
    double range[2];
    for (int side = 0; side < 2; ++side) {
      ShootingProblem8 p = m.problem;
      p.x0[components[k]] += (side == 0 ? 1.0 : -1.0) * steps[k];
      ShootingSolution8 s = m.solution;
      const SolveReport r = solver->Solve(p, &s);
      ASSERT_TRUE(r.converged()) << names[k] << (side == 0 ? " + " : " - ") << "step: "
                                 << r.message;
      const absl::StatusOr<double> rr = RangeAlong(sys, s, p.x0, kRtol, f.scale);
      ASSERT_TRUE(rr.ok()) << rr.status();
      range[side] = *rr;
    }
    const double gradient = (range[0] - range[1]) / (2.0 * steps[k]);
    const double lambda0 = m.solution.nodes[0][costates[k]];
    const double rel = std::abs(lambda0 + gradient) / std::abs(lambda0);
    EXPECT_LE(rel, kRangeGradientTolerance)
        << "lambda_" << names[k] << "(0) = " << lambda0 << " vs -d range/d " << names[k]
        << "0 = " << -gradient;
    std::printf("[observed] lambda_%s(0) = %.9g, -d range/d %s0 = %.9g (ranges %.4f, %.4f, "
                "nominal %.4f ft): relative error %.3e\n",
                names[k], lambda0, names[k], -gradient, range[0], range[1], *range0, rel);
  }
}

// ---------------------------------------------------------------------------
// (e) An aircraft without specific_impulse_s.

TEST(MassNominal, RefusesAnAircraftWithoutSpecificImpulse) {
  absl::StatusOr<Aircraft> ac = Aircraft::Load("seed-interceptor");
  ASSERT_TRUE(ac.ok()) << ac.status();
  ASSERT_EQ(ac->specific_impulse_s(), 0.0);
  // The check comes before the constant-weight path is read, so an empty one
  // serves (no nominal solve needed).
  const absl::StatusOr<MassNominalPath> m = ComputeVariableMassNominal(*ac, NominalPath{}, kRtol);
  ASSERT_FALSE(m.ok());
  EXPECT_EQ(m.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(m.status().message()), HasSubstr("specific_impulse_s"));
  EXPECT_THAT(std::string(m.status().message()), HasSubstr("seed-interceptor"));
}

}  // namespace
}  // namespace gtgen::core
