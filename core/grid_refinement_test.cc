// The spline coordinate (energy_axis.h) and the error-controlled grid
// (grid_refinement.h): a small tolerance-driven grid on the F-4, judged
// between its knots at 200 energies against the exact nominal values.
#include "core/grid_refinement.h"

#include <cmath>
#include <fstream>

#include <gtest/gtest.h>

#include "core/nominal.h"
#include "core/neighbor_solve.h"
#include "core/nominal_solve.h"
#include "core/problem_options.h"
#include "core/result_json.h"
#include "core/run_local.h"
#include "core/table_reduction.h"

namespace gtgen::core {
namespace {

constexpr double kRoundTripRelTol = 1e-14;
constexpr int kCheckEnergies = 200;  // the "200 check energies between knots"
// A coarse tolerance so that the grid is small (a unit test): 8x the
// defaults in h, gamma and C_L, 5x in the gains.
TableTolerance CoarseTolerance() {
  TableTolerance t;
  t.h_ft = 40.0;
  t.gamma_rad = 1.6e-3;
  t.cl = 8e-4;
  t.gain_fraction = 1e-2;
  return t;
}

TEST(EnergyAxis, LnIsTheLogarithmBitForBit) {
  const EnergyAxis a = EnergyAxis::Ln();
  for (double d : {0.1, 4.246, 1234.5, 62408.4}) {
    EXPECT_EQ(a.Coordinate(d), std::log(d));
    EXPECT_EQ(a.EnergyToGo(std::log(d)), std::exp(std::log(d)));
  }
  EXPECT_EQ(a.Describe(), "s = ln(energy_to_go_ft)");
}

TEST(EnergyAxis, LogLinearIsMonotoneAndInvertible) {
  const EnergyAxis a = EnergyAxis::LogLinear(6240.8);
  double last = -1e300;
  for (double d = 0.01; d < 1e7; d *= 1.37) {
    const double x = a.Coordinate(d);
    EXPECT_GT(x, last);
    last = x;
    EXPECT_NEAR(a.EnergyToGo(x), d, kRoundTripRelTol * d) << d;
    // The two regimes: ln(Delta) far below Delta_c, Delta / Delta_c far above.
    if (d < 1e-3 * 6240.8) {
      EXPECT_NEAR(x, std::log(d), 2e-3);
    }
  }
  EXPECT_TRUE(std::isnan(a.Coordinate(0.0)));
  auto back = EnergyAxis::FromJson(a.ToJson());
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->kind, EnergyAxis::Kind::kLogLinear);
  EXPECT_EQ(back->delta_c_ft, 6240.8);
  EXPECT_FALSE(EnergyAxis::FromJson({{"kind", "log_linear"}, {"delta_c_ft", -1.0}}).ok());
  EXPECT_FALSE(EnergyAxis::FromJson({{"kind", "cubic"}}).ok());
}

TEST(TableTolerance, ParsesTheFlagAndNamesBadItems) {
  auto t = ParseTableTolerance("h=2.5,gain=0.001");
  ASSERT_TRUE(t.ok()) << t.status();
  EXPECT_EQ(t->h_ft, 2.5);
  EXPECT_EQ(t->gain_fraction, 0.001);
  EXPECT_EQ(t->gamma_rad, TableTolerance().gamma_rad);
  EXPECT_NE(ParseTableTolerance("alt=3").status().message().find("alt"), std::string::npos);
  EXPECT_NE(ParseTableTolerance("h=-1").status().message().find("h_ft"), std::string::npos);
  EXPECT_FALSE(ParseTableTolerance("h").ok());
}

// A table whose splines are in sigma: values linear in sigma are reproduced
// exactly between the knots (a natural spline through a line is that line),
// which they are not in ln(Delta); without the record, ln(Delta) as before.
TEST(GainTableAxis, QueriesUseTheRecordedCoordinate) {
  const EnergyAxis axis = EnergyAxis::LogLinear(1000.0);
  std::vector<GridPoint> points;
  for (double d : {5000.0, 2000.0, 700.0, 100.0, 10.0}) {
    GridPoint p;
    p.index = static_cast<int>(points.size());
    p.energy_to_go_ft = d;
    p.h_ft = 3.0 * axis.Coordinate(d);
    points.push_back(p);
  }
  DashPoint dash;
  dash.energy_ft = 1e5;
  nlohmann::json meta = {{"energy_grid", {{"rule", "tolerance"}, {"axis", axis.ToJson()}}}};
  auto t = GainTable::Create(dash, points, meta);
  ASSERT_TRUE(t.ok()) << t.status();
  EXPECT_EQ(t->axis().kind, EnergyAxis::Kind::kLogLinear);
  auto q = t->Query(1500.0);
  ASSERT_TRUE(q.ok());
  EXPECT_NEAR(q->h_ft, 3.0 * axis.Coordinate(1500.0), 1e-12);
  EXPECT_EQ(t->ToJson()["splines"]["variable"], axis.Describe());
  auto again = GainTable::FromJson(t->ToJson());
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(again->Query(1500.0)->h_ft, q->h_ft);
  auto ln = GainTable::Create(dash, points, nlohmann::json::object());
  ASSERT_TRUE(ln.ok());
  EXPECT_EQ(ln->axis().kind, EnergyAxis::Kind::kLnEnergyToGo);
  EXPECT_GT(std::abs(ln->Query(1500.0)->h_ft - q->h_ft), 1e-3);
}

struct Fixture {
  Aircraft aircraft;
  ProblemOptions options;
  NominalResult nominal;
};

const Fixture& F4Coarse() {
  static const Fixture* fixture = [] {
    auto* f = new Fixture;
    auto ac = Aircraft::Load("f4");
    EXPECT_TRUE(ac.ok()) << ac.status();
    f->aircraft = *ac;
    f->options.grid_points = 0;
    f->options.table_tolerance = CoarseTolerance();
    auto nominal = SolveNominal(f->aircraft, f->options, nullptr, 2);
    EXPECT_TRUE(nominal.ok()) << nominal.status();
    f->nominal = *nominal;
    return f;
  }();
  return *fixture;
}

std::unique_ptr<NominalGains> GainsOf(const Fixture& f) {
  static const StateEulerSystem* sys = new StateEulerSystem(f.aircraft);
  ShootingOptions so;
  so.rtol = f.options.integration_rtol;
  so.scale = ShootingScale(f.nominal.dash);
  auto g = NominalGains::Create(*sys, ToFixedSolution<6>(f.nominal.solution),
                                Eigen::Vector3d(f.nominal.liftoff_energy_ft,
                                                f.aircraft.limits().terrain_altitude_ft, 0.0),
                                ConvertAll<Mat6>(f.nominal.arc_transitions), so);
  EXPECT_TRUE(g.ok()) << g.status();
  return std::move(*g);
}

TEST(EnergyGrid, RefinedGridMeetsItsToleranceAtItsCheckPoints) {
  const Fixture& f = F4Coarse();
  const EnergyGridReport& r = f.nominal.energy_grid;
  EXPECT_EQ(r.rule, "tolerance");
  EXPECT_EQ(r.axis.kind, EnergyAxis::Kind::kLogLinear);
  EXPECT_TRUE(r.tolerance_met) << r.message;
  EXPECT_EQ(r.points, static_cast<int>(f.nominal.grid.size()));
  EXPECT_GT(r.points, kInitialIntervals + 1);  // it did refine
  EXPECT_LE(r.points, f.options.max_grid_points);
  EXPECT_EQ(r.checks.size(), 3u * (r.points - 1));
  EXPECT_LE(r.interpolation_error.WorstRatio(r.tolerance), 1.0);
  std::printf("coarse tolerance: %s\n", r.message.c_str());
  // Ends: lift-off and the table end; energies-to-go decreasing.
  EXPECT_EQ(f.nominal.grid.front().time_s, 0.0);
  EXPECT_EQ(f.nominal.grid.front().energy_ft, f.nominal.liftoff_energy_ft);
  EXPECT_NEAR(f.nominal.grid.back().energy_to_go_ft, f.nominal.table_end_energy_to_go_ft,
              1e-6 * f.nominal.table_end_energy_to_go_ft);
  for (size_t k = 1; k < f.nominal.grid.size(); ++k) {
    EXPECT_LT(f.nominal.grid[k].energy_to_go_ft, f.nominal.grid[k - 1].energy_to_go_ft);
  }
  // No check point is a knot.
  for (const GridSample& c : r.checks) {
    for (const GridPoint& g : f.nominal.grid) {
      EXPECT_GT(std::abs(c.energy_to_go_ft - g.energy_to_go_ft), 1e-9 * g.energy_to_go_ft);
    }
  }
}

// The acceptance check on a small grid: at 200 energies strictly
// between knots (uniform in sigma, none a knot, none a refinement check
// point by construction of the spacing), the splines of h*, gamma*, C_L*
// through the knots against the nominal path, and of both gains (exact at the
// knots) against the exact gains, within the tolerance.
TEST(EnergyGrid, SplinesMeetTheToleranceAt200EnergiesBetweenKnots) {
  const Fixture& f = F4Coarse();
  auto gains = GainsOf(f);
  std::vector<GridPoint> points = f.nominal.grid;
  for (GridPoint& g : points) {
    auto p = gains->At(g.time_s);
    ASSERT_TRUE(p.ok()) << p.status();
    g.exact_dcl_dh_per_ft = p->dcl_dh_per_ft;
    g.exact_dcl_dgamma_per_rad = p->dcl_dgamma_per_rad;
  }
  const EnergyAxis& axis = f.nominal.energy_grid.axis;
  const double x_lo = axis.Coordinate(points.back().energy_to_go_ft);
  const double x_hi = axis.Coordinate(points.front().energy_to_go_ft);
  std::vector<std::pair<double, Vec6>> samples;
  ASSERT_TRUE(gains->Trajectory(&samples).ok());
  std::vector<GridSample> checks;
  for (int i = 0; i < kCheckEnergies; ++i) {
    const double x = x_lo + (x_hi - x_lo) * (i + 0.5) / kCheckEnergies;
    const double delta = axis.EnergyToGo(x);
    for (const GridPoint& g : points) ASSERT_NE(delta, g.energy_to_go_ft);
    // Time of E = E_d - delta: bisection on the integration steps, then Newton.
    const double e = f.nominal.dash.energy_ft - delta;
    size_t k = 0;
    while (k + 1 < samples.size() && samples[k + 1].second[kEnergy] <= e) ++k;
    double t = samples[k].first;
    for (int it = 0; it < 30; ++it) {
      auto y = gains->StateAt(t);
      ASSERT_TRUE(y.ok());
      const double dt = (e - (*y)[kEnergy]) / StateEulerSystem(f.aircraft).Rhs(*y)[kEnergy];
      t += dt;
      if (std::abs(dt) < 1e-12 * std::max(1.0, t)) break;
    }
    auto p = gains->At(t);
    ASSERT_TRUE(p.ok());
    ASSERT_NEAR(p->y[kEnergy], e, 1e-9 * e);
    GridSample s;
    s.energy_to_go_ft = delta;
    s.h_ft = p->y[kAltitude];
    s.gamma_rad = p->y[kPathAngle];
    s.cl = p->cl;
    s.dcl_dh_per_ft = p->dcl_dh_per_ft;
    s.dcl_dgamma_per_rad = p->dcl_dgamma_per_rad;
    checks.push_back(s);
  }
  auto err = MeasureInterpolationError(axis, SplineEnds::kNotAKnot, points, checks, /*exact_gains=*/true);
  ASSERT_TRUE(err.ok()) << err.status();
  const TableTolerance tol = CoarseTolerance();
  std::printf("at %d energies: h %.3g ft, gamma %.3g rad, cl %.3g, gains %.3g %.3g\n",
              kCheckEnergies, err->h_ft, err->gamma_rad, err->cl, err->dcl_dh_fraction,
              err->dcl_dgamma_fraction);
  EXPECT_LE(err->h_ft, tol.h_ft);
  EXPECT_LE(err->gamma_rad, tol.gamma_rad);
  EXPECT_LE(err->cl, tol.cl);
  EXPECT_LE(err->dcl_dh_fraction, tol.gain_fraction);
  EXPECT_LE(err->dcl_dgamma_fraction, tol.gain_fraction);
  // The fixed rule's grid uniform in ln(Delta) with as many points misses it
  // (what the issue is about): the test can fail.
  std::vector<GridPoint> uniform_ln;
  const double l_hi = std::log(points.front().energy_to_go_ft);
  const double l_lo = std::log(points.back().energy_to_go_ft);
  const int n = static_cast<int>(points.size());
  for (int k = 0; k < n; ++k) {
    const double delta = std::exp(l_hi + (l_lo - l_hi) * k / (n - 1));
    const double e = f.nominal.dash.energy_ft - delta;
    size_t j = 0;
    while (j + 1 < samples.size() && samples[j + 1].second[kEnergy] <= e) ++j;
    double t = samples[j].first;
    for (int it = 0; it < 30 && k > 0; ++it) {
      auto y = gains->StateAt(t);
      ASSERT_TRUE(y.ok());
      const double dt = (e - (*y)[kEnergy]) / StateEulerSystem(f.aircraft).Rhs(*y)[kEnergy];
      t += dt;
      if (std::abs(dt) < 1e-12 * std::max(1.0, t)) break;
    }
    auto p = gains->At(k == 0 ? 0.0 : t);
    ASSERT_TRUE(p.ok());
    GridPoint g;
    g.energy_to_go_ft = delta;
    g.h_ft = p->y[kAltitude];
    g.gamma_rad = p->y[kPathAngle];
    g.cl = p->cl;
    g.exact_dcl_dh_per_ft = p->dcl_dh_per_ft;
    g.exact_dcl_dgamma_per_rad = p->dcl_dgamma_per_rad;
    uniform_ln.push_back(g);
  }
  auto ln_err = MeasureInterpolationError(EnergyAxis::Ln(), SplineEnds::kNatural, uniform_ln, checks, true);
  ASSERT_TRUE(ln_err.ok());
  std::printf("uniform in ln with %d points: h %.3g ft (worst ratio %.3g)\n", n, ln_err->h_ft,
              ln_err->WorstRatio(tol));
  EXPECT_GT(ln_err->WorstRatio(tol), 1.0);
}

// Through the pipeline: the table records the rule, the coordinate and the
// interpolation error of its own splines (central-quotient gains), and the
// independent check (CheckTableAgainstNominal) finds it within tolerance.
TEST(EnergyGrid, TableRecordsTheRuleAndPassesTheIndependentCheck) {
  const Fixture& f = F4Coarse();
  std::vector<NeighborResult> results;
  for (const NeighborTask& t : PlanNeighborTasks(f.nominal)) {
    results.push_back(SolveNeighbor(f.aircraft, f.options, f.nominal, t));
  }
  auto table = ReduceToGainTable(f.aircraft, f.options, f.nominal, results);
  ASSERT_TRUE(table.ok()) << table.status();
  const nlohmann::json doc = table->ToJson();
  const nlohmann::json& g = doc.at("energy_grid");
  EXPECT_EQ(g.at("rule"), "tolerance");
  EXPECT_EQ(g.at("axis").at("kind"), "log_linear");
  EXPECT_EQ(doc.at("splines").at("variable"), table->axis().Describe());
  EXPECT_TRUE(g.at("tolerance_met").get<bool>());
  EXPECT_FALSE(g.contains("checks"));  // the samples stay in the nominal result
  EXPECT_LE(g.at("interpolation_error").at("h_ft").get<double>(), CoarseTolerance().h_ft);
  EXPECT_EQ(doc.at("options").at("grid_rule"), "tolerance");
  auto reread = GainTable::FromJson(doc);
  ASSERT_TRUE(reread.ok()) << reread.status();
  EXPECT_EQ(reread->axis().kind, EnergyAxis::Kind::kLogLinear);
  const double mid = 0.5 * (table->points()[1].energy_to_go_ft + table->points()[2].energy_to_go_ft);
  EXPECT_EQ(reread->Query(mid)->h_ft, table->Query(mid)->h_ft);
  auto err = CheckTableAgainstNominal(f.aircraft, *reread, kCheckEnergies, nullptr);
  ASSERT_TRUE(err.ok()) << err.status();
  std::printf("independent check: h %.3g ft, gamma %.3g, cl %.3g, gains %.3g %.3g\n", err->h_ft,
              err->gamma_rad, err->cl, err->dcl_dh_fraction, err->dcl_dgamma_fraction);
  EXPECT_LE(err->WorstRatio(CoarseTolerance()), 1.0);
  // The nominal result's JSON keeps the report (the service's path).
  auto back = NominalResultFromJson(ToJson(f.nominal));
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->energy_grid.rule, "tolerance");
  EXPECT_EQ(back->energy_grid.checks.size(), f.nominal.energy_grid.checks.size());
  EXPECT_EQ(back->energy_grid.axis.delta_c_ft, f.nominal.energy_grid.axis.delta_c_ft);
  auto opts = ProblemOptionsFromJson(ToJson(f.options));
  ASSERT_TRUE(opts.ok()) << opts.status();
  EXPECT_EQ(opts->grid_points, 0);
  EXPECT_EQ(opts->table_tolerance.h_ft, CoarseTolerance().h_ft);
  // Documents before issue 15 (no grid_points): the fixed 40-point rule.
  auto old = ProblemOptionsFromJson(nlohmann::json::object());
  ASSERT_TRUE(old.ok());
  EXPECT_EQ(old->grid_points, 40);
}

// The cap: with the default tolerance and at most 12 points the refinement
// stops at 12 and says the tolerance was not met.
TEST(EnergyGrid, CapStopsTheRefinementAndSaysSo) {
  const Fixture& f = F4Coarse();
  auto gains = GainsOf(f);
  std::vector<std::pair<double, Vec6>> samples;
  ASSERT_TRUE(gains->Trajectory(&samples).ok());
  size_t mono_end = samples.size() - 1;
  for (size_t k = 1; k < samples.size(); ++k) {
    if (!(samples[k].second[kEnergy] > samples[k - 1].second[kEnergy])) {
      mono_end = k - 1;
      break;
    }
  }
  std::vector<GridKnot<6>> knots;
  EnergyGridReport r;
  ASSERT_TRUE(RefineEnergyGrid(*gains, samples, mono_end, f.nominal.dash.energy_ft,
                               f.nominal.table_end_energy_to_go_ft,
                               f.nominal.dash.energy_ft - f.nominal.liftoff_energy_ft,
                               TableTolerance(), 12, &knots, &r)
                  .ok());
  EXPECT_EQ(knots.size(), 12u);
  EXPECT_EQ(r.points, 12);
  EXPECT_FALSE(r.tolerance_met);
  EXPECT_GT(r.interpolation_error.WorstRatio(TableTolerance()), 1.0);
  EXPECT_NE(r.message.find("max_grid_points"), std::string::npos) << r.message;
}

// The seed-interceptor at the default tolerance needs more than the old cap
// of 80 points (its gains' 0.2 % through the fast pull-up from lift-off and
// the transonic climb) and meets it within the default cap. The nominal is
// the golden grid-8 table's stored path (the nominal does not depend on the
// grid; golden_tables_test checks that it is still the solve's), so no
// nominal is solved here; the exact gains integrate each tail (no arc
// transition matrices), a few seconds.
TEST(EnergyGrid, SeedInterceptorMeetsTheDefaultToleranceWithinTheDefaultCap) {
  std::ifstream in(std::string(GTGEN_SOURCE_DIR) +
                   "/tests/data/golden/seed_interceptor_grid8.json");
  ASSERT_TRUE(in.good());
  const nlohmann::json doc = nlohmann::json::parse(in);
  auto aircraft = Aircraft::Load("seed-interceptor");
  ASSERT_TRUE(aircraft.ok()) << aircraft.status();
  auto table = GainTable::FromJson(doc);
  ASSERT_TRUE(table.ok()) << table.status();
  auto any = AnySolutionFromJson(doc.at("nominal").at("solution"), StateEulerSystem::kDim);
  ASSERT_TRUE(any.ok()) << any.status();
  const StateEulerSystem sys(*aircraft);
  ShootingOptions so;
  so.rtol = ProblemOptions().integration_rtol;
  so.scale = ShootingScale(table->dash());
  auto gains = NominalGains::Create(
      sys, ToFixedSolution<6>(*any),
      Eigen::Vector3d(doc.at("liftoff_energy_ft").get<double>(),
                      aircraft->limits().terrain_altitude_ft, 0.0),
      {}, so);
  ASSERT_TRUE(gains.ok()) << gains.status();
  std::vector<std::pair<double, Vec6>> samples;
  ASSERT_TRUE((*gains)->Trajectory(&samples).ok());
  size_t mono_end = samples.size() - 1;
  for (size_t k = 1; k < samples.size(); ++k) {
    if (!(samples[k].second[kEnergy] > samples[k - 1].second[kEnergy])) {
      mono_end = k - 1;
      break;
    }
  }
  const double e_d = table->dash().energy_ft;
  const double delta_max = table->max_energy_to_go_ft(), delta_min = table->min_energy_to_go_ft();
  auto refine = [&](int cap, EnergyGridReport* r) {
    std::vector<GridKnot<6>> knots;
    ASSERT_TRUE(RefineEnergyGrid(**gains, samples, mono_end, e_d, delta_min, delta_max,
                                 TableTolerance(), cap, &knots, r)
                    .ok());
    EXPECT_EQ(static_cast<int>(knots.size()), r->points);
  };
  EnergyGridReport capped, full;
  refine(80, &capped);
  EXPECT_FALSE(capped.tolerance_met) << capped.message;
  refine(kDefaultMaxGridPoints, &full);
  std::printf("seed-interceptor, cap 80: %s\ndefault cap %d: %s\n", capped.message.c_str(),
              kDefaultMaxGridPoints, full.message.c_str());
  EXPECT_TRUE(full.tolerance_met) << full.message;
  EXPECT_GT(full.points, 80);
  EXPECT_LE(full.points, kDefaultMaxGridPoints);
  EXPECT_LE(full.interpolation_error.WorstRatio(TableTolerance()), 1.0);
}

TEST(Options, TableToleranceAndCapAreValidated) {
  ProblemOptions o;
  EXPECT_TRUE(ValidateOptions(o).ok());
  o.max_grid_points = 3;
  EXPECT_NE(ValidateOptions(o).message().find("max_grid_points"), std::string::npos);
  o = ProblemOptions();
  o.table_tolerance.cl = 0.0;
  EXPECT_NE(ValidateOptions(o).message().find("table_tolerance.cl"), std::string::npos);
  o = ProblemOptions();
  o.grid_points = 1;
  EXPECT_NE(ValidateOptions(o).message().find("grid_points"), std::string::npos);
}

}  // namespace
}  // namespace gtgen::core
