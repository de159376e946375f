#include "core/climb.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

namespace gtgen::core {
namespace {

const Aircraft& F4() {
  static const Aircraft* a = [] {
    auto r = Aircraft::Load("f4");
    EXPECT_TRUE(r.ok()) << r.status();
    return new Aircraft(*r);
  }();
  return *a;
}

// A state on a typical climb: 30 000 ft, 900 ft/s, 5 deg, 40 000 lb, with
// energy-state-like costates.
ClimbVec TypicalState() {
  ClimbVec y;
  y << 30000.0, 900.0, 0.087, 40000.0, -4e-3, -0.11, -8.0, 6e-3;
  return y;
}

TEST(ClimbSystem, RhsIsTheSymplecticGradientOfHByCentralDifferences) {
  for (bool variable_mass : {false, true}) {
    const ClimbSystem sys(F4(), variable_mass);
    const ClimbVec y = TypicalState();
    const ClimbVec f = sys.Rhs(y);
    for (int i = 0; i < kClimbStates; ++i) {
      const double d = 1e-6 * std::max(1e-3, std::abs(y[i]));
      ClimbVec yp = y, ym = y;
      yp[i] += d;
      ym[i] -= d;
      const double dh = (sys.Hamiltonian(yp) - sys.Hamiltonian(ym)) / (2 * d);
      // x' = dH/dlambda, lambda' = -dH/dx.
      const double expected = i < 4 ? -f[i + 4] : f[i - 4];
      EXPECT_NEAR(dh, expected, 1e-6 * std::max(1.0, std::abs(expected))) << "component " << i;
    }
    if (variable_mass) {
      EXPECT_LT(f[kClimbWeight], 0.0);
    } else {
      EXPECT_EQ(f[kClimbWeight], 0.0);
    }
  }
}

TEST(ClimbSystem, JacobianMatchesCentralDifferencesOfTheRhs) {
  const ClimbSystem sys(F4(), true);
  const ClimbVec y = TypicalState();
  ClimbVec f;
  ClimbMat j;
  sys.RhsAndJacobian(y, &f, &j);
  EXPECT_LT((f - sys.Rhs(y)).cwiseAbs().maxCoeff(), 1e-12 * f.cwiseAbs().maxCoeff());
  for (int c = 0; c < kClimbStates; ++c) {
    const double d = 1e-6 * std::max(1e-3, std::abs(y[c]));
    ClimbVec yp = y, ym = y;
    yp[c] += d;
    ym[c] -= d;
    const ClimbVec col = (sys.Rhs(yp) - sys.Rhs(ym)) / (2 * d);
    for (int r = 0; r < kClimbStates; ++r) {
      EXPECT_NEAR(j(r, c), col[r], 1e-5 * std::max(1e-6, std::abs(col[r])) + 1e-10)
          << "row " << r << " col " << c;
    }
  }
}

TEST(ClimbSystem, ClGradientMatchesCentralDifferences) {
  const ClimbSystem sys(F4(), true);
  const ClimbVec y = TypicalState();
  const double cl = sys.Cl(y);
  const ClimbVec g = sys.ClGradient(y);
  for (int i = 0; i < kClimbStates; ++i) {
    const double d = 1e-6 * std::max(1e-3, std::abs(y[i]));
    ClimbVec yp = y, ym = y;
    yp[i] += d;
    ym[i] -= d;
    EXPECT_NEAR(g[i], (sys.Cl(yp) - sys.Cl(ym)) / (2 * d), 1e-6 * std::max(1e-3, std::abs(g[i])));
  }
  // lambda_gamma < 0 with lambda_V < 0: positive lift, below the bound.
  EXPECT_GT(cl, 0.0);
  EXPECT_LT(cl, 1.0);
  // The optimal C_L minimizes H: moving C_L either way raises lambda^T f.
  const Eigen::Vector4d f0 = sys.Rates(y, cl, {});
  for (double dcl : {-0.01, 0.01}) {
    EXPECT_GT(y.tail<4>().dot(sys.Rates(y, cl + dcl, {})), y.tail<4>().dot(f0));
  }
  // Rates() at the optimal C_L is the state part of the RHS.
  EXPECT_LT((f0 - sys.Rhs(y).head<4>()).cwiseAbs().maxCoeff(), 1e-12 * f0.cwiseAbs().maxCoeff());
}

TEST(ClimbShooting, JacobianMatchesCentralDifferencesAtTheSolution) {
  ClimbOptions o;
  o.nodes = 12;
  o.rtol = 1e-12;  // the difference quotients need the residual to 1e-12
  auto err = ClimbShootingJacobianCheck(F4(), BrysonMinTimeClimb(), o);
  ASSERT_TRUE(err.ok()) << err.status();
  EXPECT_LT(*err, 1e-4);
}

const ClimbResult& Bryson() {
  static const ClimbResult* r = [] {
    auto s = SolveMinTimeClimb(F4(), BrysonMinTimeClimb());
    EXPECT_TRUE(s.ok()) << s.status();
    return new ClimbResult(*s);
  }();
  return *r;
}

TEST(MinTimeClimb, BrysonF4WithinOnePercentOfThePublishedTimes) {
  const ClimbResult& r = Bryson();
  ASSERT_TRUE(r.converged) << r.message;
  // Published: 320.45 s (YAPSS), 321.0 s (dymos), 321.1089 s (PSOPT).
  EXPECT_NEAR(r.final_time_s, 321.0, 0.01 * 321.0);
  // H = -1 along the whole path (autonomous system, transversality).
  EXPECT_LT(r.hamiltonian_max_deviation, 1e-6);
  // The terminal state is the one asked for.
  const ClimbSample& end = r.path.back();
  EXPECT_NEAR(end.time_s, r.final_time_s, 1e-9 * r.final_time_s);
  EXPECT_NEAR(end.altitude_ft, 65600.0, 1e-3);
  EXPECT_NEAR(end.speed_ft_s, 968.148, 1e-4);
  EXPECT_NEAR(end.path_angle_rad, 0.0, 1e-7);
  // The terrain: a level run, then a free arc that never goes below it.
  EXPECT_GT(r.terrain_run_s, 5.0);
  EXPECT_GE(r.min_altitude_ft, -1e-6);
  // Fuel: dW/dt = -T/Isp over ~320 s of 10-20 klbf.
  EXPECT_GT(r.final_weight_lbf, 42000.0 - 320.0 * 30000.0 / 1600.0);
  EXPECT_LT(r.final_weight_lbf, 42000.0 - 320.0 * 8000.0 / 1600.0);
  // The path the published solutions describe: a climb to about 31 000 ft,
  // a dive through the transonic drag rise, a zoom from about 1700 ft/s.
  double first_peak = 0.0, dive_bottom = 1e9;
  bool peaked = false;
  for (size_t i = 1; i + 1 < r.path.size(); ++i) {
    const double h = r.path[i].altitude_ft;
    if (!peaked && h > 10000.0 && h > r.path[i + 1].altitude_ft) {
      first_peak = h;
      peaked = true;
    }
    if (peaked && r.path[i].time_s < 250.0) dive_bottom = std::min(dive_bottom, h);
  }
  EXPECT_NEAR(first_peak, 31000.0, 2000.0);
  EXPECT_NEAR(dive_bottom, 26000.0, 2000.0);
  EXPECT_NEAR(r.max_speed_ft_s, 1700.0, 60.0);
  // The energy-state approximation (instantaneous zooms and dives) is faster
  // than the point-mass optimum, but not by much.
  EXPECT_LT(r.energy_state_time_s, r.final_time_s);
  EXPECT_GT(r.energy_state_time_s, 0.75 * r.final_time_s);
}

TEST(MinTimeClimb, InitialCostatesAreTheSensitivitiesOfTheFinalTime) {
  const ClimbResult& r = Bryson();
  ASSERT_TRUE(r.converged) << r.message;
  auto solve = [](double v0, double w0) {
    ClimbProblem p = BrysonMinTimeClimb();
    p.initial_speed_ft_s = v0;
    p.initial_weight_lbf = w0;
    auto s = SolveMinTimeClimb(F4(), p);
    EXPECT_TRUE(s.ok() && s->converged);
    return s.ok() ? s->final_time_s : 0.0;
  };
  const double dw = 100.0, dv = 1.0;
  const double dtf_dw = (solve(424.26, 42000.0 + dw) - solve(424.26, 42000.0 - dw)) / (2 * dw);
  const double dtf_dv = (solve(424.26 + dv, 42000.0) - solve(424.26 - dv, 42000.0)) / (2 * dv);
  EXPECT_NEAR(r.initial_lambda_weight, dtf_dw, 2e-3 * std::abs(dtf_dw));
  EXPECT_NEAR(r.initial_lambda_speed, dtf_dv, 2e-3 * std::abs(dtf_dv));
}

// Plain backtracked trials (the default) follow the Newton path of full
// ones bit for bit, and spare sensitivity integrations: from the guess the
// first iterations backtrack.
TEST(MinTimeClimb, PlainBacktrackingFollowsTheSameNewtonPathAtLessCost) {
  const ClimbResult& plain = Bryson();
  ASSERT_TRUE(plain.converged) << plain.message;
  ClimbOptions o;
  o.plain_backtracking = false;
  auto full = SolveMinTimeClimb(F4(), BrysonMinTimeClimb(), o);
  ASSERT_TRUE(full.ok() && full->converged) << full->message;
  EXPECT_GT(plain.report.rejected_trials, 0);
  EXPECT_LT(plain.report.damping_history.front(), 1.0);
  EXPECT_EQ(plain.report.rejected_trials, full->report.rejected_trials);
  EXPECT_EQ(plain.report.damping_history, full->report.damping_history);
  EXPECT_EQ(plain.report.residual_history, full->report.residual_history);
  EXPECT_EQ(plain.final_time_s, full->final_time_s);
  EXPECT_EQ(plain.initial_lambda_weight, full->initial_lambda_weight);
  EXPECT_LT(plain.jacobian_evaluations, full->jacobian_evaluations);
}

TEST(MinTimeClimb, FinalTimeDoesNotDependOnTheMesh) {
  const ClimbResult& r = Bryson();
  ClimbOptions o;
  o.nodes = 24;
  auto coarse = SolveMinTimeClimb(F4(), BrysonMinTimeClimb(), o);
  ASSERT_TRUE(coarse.ok() && coarse->converged) << coarse->message;
  EXPECT_NEAR(coarse->final_time_s, r.final_time_s, 1e-6);
}

TEST(MinTimeClimb, ConstantWeightIsSlowerAndBurnsNothing) {
  ClimbProblem p = BrysonMinTimeClimb();
  p.variable_mass = false;
  auto s = SolveMinTimeClimb(F4(), p);
  ASSERT_TRUE(s.ok()) << s.status();
  ASSERT_TRUE(s->converged) << s->message;
  EXPECT_EQ(s->final_weight_lbf, 42000.0);
  EXPECT_GT(s->final_time_s, Bryson().final_time_s + 5.0);  // heavier all the way
  EXPECT_GT(s->stages.size(), 1u);                           // reached by continuation
}

TEST(MinTimeClimb, UnconstrainedPathDivesBelowTheTerrainAndIsFaster) {
  ClimbProblem p = BrysonMinTimeClimb();
  p.terrain_arc = false;
  auto s = SolveMinTimeClimb(F4(), p);
  ASSERT_TRUE(s.ok()) << s.status();
  ASSERT_TRUE(s->converged) << s->message;
  EXPECT_LT(s->min_altitude_ft, -1000.0);
  EXPECT_LT(s->final_time_s, Bryson().final_time_s);
}

TEST(MinTimeClimb, BadProblemsNameTheField) {
  struct Case {
    const char* field;
    ClimbProblem p;
  };
  std::vector<Case> cases;
  ClimbProblem p = BrysonMinTimeClimb();
  p.initial_speed_ft_s = std::nan("");
  cases.push_back({"initial_speed_ft_s", p});
  p = BrysonMinTimeClimb();
  p.initial_weight_lbf = -1.0;
  cases.push_back({"initial_weight_lbf", p});
  p = BrysonMinTimeClimb();
  p.final_altitude_ft = 0.0;
  p.final_speed_ft_s = 400.0;
  cases.push_back({"final state", p});
  p = BrysonMinTimeClimb();
  p.final_path_angle_rad = 2.0;
  cases.push_back({"path angle", p});
  for (const Case& c : cases) {
    auto s = SolveMinTimeClimb(F4(), c.p);
    ASSERT_FALSE(s.ok()) << c.field;
    EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_NE(s.status().message().find(c.field), std::string::npos) << s.status();
  }
  ClimbOptions o;
  o.nodes = 1;
  auto s = SolveMinTimeClimb(F4(), BrysonMinTimeClimb(), o);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.status().message().find("nodes"), std::string::npos);
}

}  // namespace
}  // namespace gtgen::core
