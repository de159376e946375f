// Exact gains anywhere on the nominal (exact_gains.h): against the kCenter
// task's implicit-function gains at grid points, and against central
// differences of neighbor solves (the ±Δh, ±Δγ tasks) at times inside arcs,
// for both systems.
#include "core/exact_gains.h"

#include <cmath>

#include <gtest/gtest.h>

#include "core/mass_nominal.h"
#include "core/nominal.h"
#include "core/neighbor_solve.h"
#include "core/nominal_solve.h"
#include "core/problem_options.h"
#include "core/result_json.h"
#include "core/run_local.h"
#include "core/table_reduction.h"

namespace gtgen::core {
namespace {

// Significant digits of agreement claimed (measured, then rounded down; see
// the figures in each test's comment). Never lowered to make a test pass.
constexpr double kMinDigitsVsCenterTask = 9.0;      // same linear system, other sweep
constexpr double kMinDigitsVsNeighborQuotients = 6.0;  // central quotients (Δh 0.05 ft, Δγ 1e-7)
constexpr double kMinDigitsCostateQuotients = 5.0;  // d lambda(t)/dx against re-solved lambda(t)
constexpr double kOrthonormalTol = 1e-12;
constexpr int kGridPoints = 6;

double Digits(double a, double b) {
  const double ref = std::max(std::abs(a), std::abs(b));
  if (a == b) return 16.0;
  return -std::log10(std::abs(a - b) / ref);
}

struct Fixture {
  Aircraft aircraft;
  ProblemOptions options;
  NominalResult nominal;
};

const Fixture& F4(bool variable_mass) {
  static Fixture* fixtures[2] = {nullptr, nullptr};
  Fixture*& f = fixtures[variable_mass ? 1 : 0];
  if (f == nullptr) {
    f = new Fixture;
    auto ac = Aircraft::Load("f4");
    EXPECT_TRUE(ac.ok()) << ac.status();
    f->aircraft = *ac;
    f->options.grid_points = kGridPoints;
    f->options.variable_mass = variable_mass;
    auto nominal = SolveNominal(f->aircraft, f->options, nullptr, 2);
    EXPECT_TRUE(nominal.ok()) << nominal.status();
    f->nominal = *nominal;
  }
  return *f;
}

std::unique_ptr<NominalGains> GainsOf(const Fixture& f, const StateEulerSystem& sys) {
  ShootingOptions so;
  so.rtol = f.options.integration_rtol;
  so.scale = ShootingScale(f.nominal.dash);
  auto g = NominalGains::Create(sys, ToFixedSolution<6>(f.nominal.solution),
                                Eigen::Vector3d(f.nominal.liftoff_energy_ft,
                                                f.aircraft.limits().terrain_altitude_ft, 0.0),
                                ConvertAll<Mat6>(f.nominal.arc_transitions), so);
  EXPECT_TRUE(g.ok()) << g.status();
  return std::move(*g);
}

std::unique_ptr<MassNominalGains> MassGainsOf(const Fixture& f, const VariableMassSystem& sys) {
  ShootingOptions8 so;
  so.rtol = f.options.integration_rtol;
  so.scale = MassShootingScale(f.nominal.dash, f.nominal.initial_weight_lbf);
  auto g = MassNominalGains::Create(
      sys, ToFixedSolution<8>(f.nominal.solution),
      Eigen::Vector4d(f.nominal.liftoff_energy_ft, f.aircraft.limits().terrain_altitude_ft, 0.0,
                      f.nominal.initial_weight_lbf),
      ConvertAll<Mat8>(f.nominal.arc_transitions), so);
  EXPECT_TRUE(g.ok()) << g.status();
  return std::move(*g);
}

// The nominal with a one-point grid at (t, y): the neighbor tasks then solve
// the tail problems from y(t) (SolveNeighbor needs a grid point).
template <class Vec>
NominalResult WithGridPoint(const NominalResult& nominal, double t_s, const Vec& y,
                            double cl) {
  NominalResult n = nominal;
  GridPoint g;
  g.index = 0;
  g.time_s = t_s;
  g.energy_ft = y[kEnergy];
  g.energy_to_go_ft = nominal.dash.energy_ft - y[kEnergy];
  g.h_ft = y[kAltitude];
  g.gamma_rad = y[kPathAngle];
  g.cl = cl;
  n.grid = {g};
  n.grid_states = {Eigen::VectorXd(y)};
  return n;
}

// Times inside arcs (not nodes, not grid points): early in the climb, in the
// middle, and 30 s before the table end.
std::vector<double> InteriorTimes(const std::vector<double>& node_times, double t_end) {
  auto inside = [&](double t) {
    for (size_t j = 0; j + 1 < node_times.size(); ++j) {
      if (node_times[j] <= t && t < node_times[j + 1]) {
        // 37 % of the way into the arc: off the node and off its midpoint.
        return node_times[j] + 0.37 * (node_times[j + 1] - node_times[j]);
      }
    }
    return t;
  };
  return {inside(15.0), inside(0.5 * t_end), inside(t_end - 30.0)};
}

template <class Gains>
void ExpectOrthonormalSweep(const Gains& gains) {
  for (const auto& m : gains.node_constraints()) {
    const auto mmt = m * m.transpose();
    EXPECT_LT((mmt - decltype(mmt)::Identity()).cwiseAbs().maxCoeff(), kOrthonormalTol);
  }
}

// Measured on the F-4 (6-point grid, rtol 1e-11): 9.9-12.9 digits (h gain),
// 10.0-12.4 (gamma gain) against the kCenter task's CostateSensitivity;
// variable mass 10.6-11.3. Against the neighbor quotients inside arcs:
// 8.4-9.4 (h), 6.7-10.2 (gamma); variable mass 7.7-10.4 and 7.1-8.0.
TEST(NominalGains, AgreeWithCenterTaskAtGridPoints) {
  const Fixture& f = F4(false);
  const StateEulerSystem sys(f.aircraft);
  auto gains = GainsOf(f, sys);
  ExpectOrthonormalSweep(*gains);
  for (const GridPoint& g : f.nominal.grid) {
    const NeighborResult c =
        SolveNeighbor(f.aircraft, f.options, f.nominal, {g.index, Perturbation::kCenter});
    ASSERT_TRUE(c.report.converged()) << DescribeSolve(c.report);
    auto p = gains->At(g.time_s);
    ASSERT_TRUE(p.ok()) << p.status();
    EXPECT_EQ(p->cl, g.cl);
    EXPECT_EQ(p->y[kAltitude], g.h_ft);
    const double dh = Digits(p->dcl_dh_per_ft, c.exact_dcl_dh_per_ft);
    const double dg = Digits(p->dcl_dgamma_per_rad, c.exact_dcl_dgamma_per_rad);
    std::printf("grid %d (t = %.2f s): dC_L/dh %.9e vs %.9e (%.1f digits), dC_L/dgamma %.9e vs "
                "%.9e (%.1f digits)\n",
                g.index, g.time_s, p->dcl_dh_per_ft, c.exact_dcl_dh_per_ft, dh,
                p->dcl_dgamma_per_rad, c.exact_dcl_dgamma_per_rad, dg);
    EXPECT_GE(dh, kMinDigitsVsCenterTask) << "grid point " << g.index;
    EXPECT_GE(dg, kMinDigitsVsCenterTask) << "grid point " << g.index;
  }
}

// The derivatives themselves: at times inside arcs, the exact gains and
// d lambda/dx against central differences of the ±Δh, ±Δγ neighbor solves
// from the nominal's state there.
template <class System, class Gains>
void ExpectGainsMatchNeighborQuotients(const Fixture& f, const System& sys, Gains& gains,
                                       const std::vector<double>& node_times) {
  constexpr int n = System::kStates;
  for (double t : InteriorTimes(node_times, f.nominal.grid.back().time_s)) {
    auto p = gains.At(t);
    ASSERT_TRUE(p.ok()) << p.status();
    const NominalResult nom = WithGridPoint(f.nominal, t, p->y, p->cl);
    auto solve = [&](Perturbation q) {
      const NeighborResult r = SolveNeighbor(f.aircraft, f.options, nom, {0, q});
      EXPECT_TRUE(r.report.converged()) << DescribeSolve(r.report);
      return r;
    };
    const NeighborResult ph = solve(Perturbation::kPlusH), mh = solve(Perturbation::kMinusH);
    const NeighborResult pg = solve(Perturbation::kPlusGamma), mg = solve(Perturbation::kMinusGamma);
    const double qh = (ph.cl0 - mh.cl0) / (2.0 * f.options.delta_h_ft);
    const double qg = (pg.cl0 - mg.cl0) / (2.0 * f.options.delta_gamma_rad);
    std::printf("t = %.3f s: dC_L/dh exact %.9e quotient %.9e (%.1f digits); dC_L/dgamma %.9e "
                "%.9e (%.1f digits)\n",
                t, p->dcl_dh_per_ft, qh, Digits(p->dcl_dh_per_ft, qh), p->dcl_dgamma_per_rad,
                qg, Digits(p->dcl_dgamma_per_rad, qg));
    EXPECT_GE(Digits(p->dcl_dh_per_ft, qh), kMinDigitsVsNeighborQuotients) << "t = " << t;
    EXPECT_GE(Digits(p->dcl_dgamma_per_rad, qg), kMinDigitsVsNeighborQuotients) << "t = " << t;
    // d lambda(t)/dh and d lambda(t)/dgamma: lambda(t) of the re-solved tails.
    auto lambda0 = [&](const NeighborResult& r) -> Eigen::Matrix<double, n, 1> {
      return r.solution.nodes[0].template tail<n>();
    };
    const Eigen::Matrix<double, n, 1> sh =
        (lambda0(ph) - lambda0(mh)) / (2.0 * f.options.delta_h_ft);
    const Eigen::Matrix<double, n, 1> sg =
        (lambda0(pg) - lambda0(mg)) / (2.0 * f.options.delta_gamma_rad);
    for (int r = 0; r < n; ++r) {
      // Components near zero (lambda_h's column where it is tiny) by the column's norm.
      const double ah = (p->dlambda_dx(r, kAltitude) - sh[r]) / sh.cwiseAbs().maxCoeff();
      const double ag = (p->dlambda_dx(r, kPathAngle) - sg[r]) / sg.cwiseAbs().maxCoeff();
      EXPECT_LT(std::abs(ah), std::pow(10.0, -kMinDigitsCostateQuotients))
          << "t = " << t << ", d lambda_" << r << "/dh " << p->dlambda_dx(r, kAltitude)
          << " vs " << sh[r];
      EXPECT_LT(std::abs(ag), std::pow(10.0, -kMinDigitsCostateQuotients))
          << "t = " << t << ", d lambda_" << r << "/dgamma " << p->dlambda_dx(r, kPathAngle)
          << " vs " << sg[r];
    }
    (void)sys;
  }
}

TEST(NominalGains, MatchNeighborQuotientsInsideArcs) {
  const Fixture& f = F4(false);
  const StateEulerSystem sys(f.aircraft);
  auto gains = GainsOf(f, sys);
  ExpectGainsMatchNeighborQuotients(f, sys, *gains, f.nominal.solution.node_times_s);
  EXPECT_EQ(gains->partial_arc_integrations(), 3);
}

// Without transition matrices the sweep integrates them: the same numbers.
TEST(NominalGains, IntegratedTransitionsGiveTheSameGains) {
  const Fixture& f = F4(false);
  const StateEulerSystem sys(f.aircraft);
  auto given = GainsOf(f, sys);
  ShootingOptions so;
  so.rtol = f.options.integration_rtol;
  so.scale = ShootingScale(f.nominal.dash);
  auto integrated = NominalGains::Create(
      sys, ToFixedSolution<6>(f.nominal.solution),
      Eigen::Vector3d(f.nominal.liftoff_energy_ft, f.aircraft.limits().terrain_altitude_ft, 0.0),
      {}, so);
  ASSERT_TRUE(integrated.ok()) << integrated.status();
  const double t = 0.5 * f.nominal.grid.back().time_s + 0.123;
  auto a = given->At(t);
  auto b = (*integrated)->At(t);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->dcl_dh_per_ft, b->dcl_dh_per_ft);
  EXPECT_EQ(a->dcl_dgamma_per_rad, b->dcl_dgamma_per_rad);
  EXPECT_FALSE(given->At(f.nominal.final_time_s).ok());  // t_N: outside [t_0, t_N)
  EXPECT_FALSE(given->At(-1.0).ok());
}

TEST(MassNominalGains, AgreeWithCenterTaskAndNeighborQuotients) {
  const Fixture& f = F4(true);
  const VariableMassSystem sys(f.aircraft);
  auto gains = MassGainsOf(f, sys);
  ExpectOrthonormalSweep(*gains);
  for (int k : {1, kGridPoints - 2}) {
    const GridPoint& g = f.nominal.grid[k];
    const NeighborResult c =
        SolveNeighbor(f.aircraft, f.options, f.nominal, {k, Perturbation::kCenter});
    ASSERT_TRUE(c.report.converged()) << DescribeSolve(c.report);
    auto p = gains->At(g.time_s);
    ASSERT_TRUE(p.ok()) << p.status();
    std::printf("mass grid %d: %.1f and %.1f digits\n", k,
                Digits(p->dcl_dh_per_ft, c.exact_dcl_dh_per_ft),
                Digits(p->dcl_dgamma_per_rad, c.exact_dcl_dgamma_per_rad));
    EXPECT_GE(Digits(p->dcl_dh_per_ft, c.exact_dcl_dh_per_ft), kMinDigitsVsCenterTask);
    EXPECT_GE(Digits(p->dcl_dgamma_per_rad, c.exact_dcl_dgamma_per_rad), kMinDigitsVsCenterTask);
  }
  ExpectGainsMatchNeighborQuotients(f, sys, *gains, f.nominal.solution.node_times_s);
}

}  // namespace
}  // namespace gtgen::core
