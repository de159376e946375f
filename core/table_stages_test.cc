// End-to-end checks of the numerical core on the F-4 default: the nominal
// path, the gains and the closed loop (issue "numerical core", Done means).
#include "core/neighbor_solve.h"
#include "core/nominal_solve.h"
#include "core/problem_options.h"
#include "core/result_json.h"
#include "core/run_local.h"
#include "core/table_reduction.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <memory>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "absl/strings/str_format.h"
#include "core/envelope.h"
#include "core/nominal.h"

namespace gtgen::core {
namespace {

constexpr int kGridPoints = 16;                 // small grid: the test budget
constexpr double kTerminalRelTol = 1e-8;        // terminal conditions (issue)
constexpr double kHamiltonianRelTol = 1e-8;     // constancy of H (issue)
constexpr double kFinalLoadFactorTol = 0.01;    // |n(t_f) - 1| (issue)
constexpr double kLiftoffLoadFactorTol = 1e-6;  // |n(0) - 1| at the lift-off energy
constexpr double kMinAgreementDigits = 4.0;     // one-sided quotients (issue)
constexpr double kMinExactDigits = 6.0;         // central vs implicit-function gain (issue)
constexpr double kFractionOfPoints = 0.9;       // "at least 90% of grid points"

struct Fixture {
  Aircraft aircraft;
  ProblemOptions options;
  NominalResult nominal;
  std::vector<NeighborResult> results;
  GainTable table;
};

const Fixture& F4() {
  static const Fixture* fixture = [] {
    auto* f = new Fixture;
    auto ac = Aircraft::Load("f4");
    EXPECT_TRUE(ac.ok()) << ac.status();
    f->aircraft = *ac;
    f->options.grid_points = kGridPoints;
    auto nominal = SolveNominal(f->aircraft, f->options);
    EXPECT_TRUE(nominal.ok()) << nominal.status();
    f->nominal = *nominal;
    for (const NeighborTask& t : PlanNeighborTasks(f->nominal)) {
      f->results.push_back(SolveNeighbor(f->aircraft, f->options, f->nominal, t));
    }
    auto table = ReduceToGainTable(f->aircraft, f->options, f->nominal, f->results);
    EXPECT_TRUE(table.ok()) << table.status();
    f->table = *table;
    return f;
  }();
  return *fixture;
}

double Digits(double a, double b) { return -std::log10(std::abs(a - b) / std::abs(b)); }

// The initial-state homotopy (stage 2) takes more than one step: capped at
// one, ComputeNominal fails naming the cap.
TEST(Nominal, HomotopyStopsAtMaxContinuationSteps) {
  auto aircraft = Aircraft::Load("f4");
  ASSERT_TRUE(aircraft.ok()) << aircraft.status();
  auto dash = FindDashPoint(*aircraft);
  ASSERT_TRUE(dash.ok()) << dash.status();
  StateEulerSystem sys(*aircraft);
  NominalOptions o;
  o.max_continuation_steps = 1;
  auto path = ComputeNominal(sys, *dash, o);
  ASSERT_FALSE(path.ok());
  EXPECT_EQ(path.status().code(), absl::StatusCode::kInternal);
  EXPECT_NE(path.status().message().find("max_continuation_steps"), std::string::npos)
      << path.status();
}

TEST(Nominal, MeetsTerminalConditionsAndKeepsHamiltonianConstant) {
  const Fixture& f = F4();
  StateEulerSystem sys(f.aircraft);
  ShootingOptions so;
  so.scale = ShootingScale(f.nominal.dash);
  auto solver = ShootingSolver::Create(sys, so);
  ASSERT_TRUE(solver.ok());
  const ShootingSolution s = ToFixedSolution<6>(f.nominal.solution);
  // Integrate every arc independently and check continuity and the end.
  Vec6 y0 = s.nodes[0];
  y0.head<3>() = Eigen::Vector3d(f.nominal.liftoff_energy_ft, 0.0, 0.0);
  const double h0 = sys.Hamiltonian(y0);
  for (int j = 0; j < s.arcs(); ++j) {
    Vec6 start = (j == 0) ? y0 : s.nodes[j];
    Vec6 end;
    ASSERT_TRUE((*solver)->IntegrateArc(s.node_times_s[j], start, s.node_times_s[j + 1], &end,
                                        nullptr)
                    .ok());
    EXPECT_LT(std::abs(sys.Hamiltonian(start) - h0), kHamiltonianRelTol * std::abs(h0));
    if (j + 1 < s.arcs()) continue;
    EXPECT_LT(std::abs(end[kEnergy] - f.nominal.dash.energy_ft),
              kTerminalRelTol * f.nominal.dash.energy_ft);
    EXPECT_LT(std::abs(end[kAltitude] - f.nominal.dash.altitude_ft),
              kTerminalRelTol * f.nominal.dash.altitude_ft);
    EXPECT_LT(std::abs(end[kPathAngle]), kTerminalRelTol);
    EXPECT_LT(std::abs(sys.LoadFactor(end) - 1.0), kFinalLoadFactorTol);
  }
  EXPECT_LT(f.nominal.hamiltonian_drift, kHamiltonianRelTol);
  EXPECT_LT(std::abs(sys.LoadFactor(y0) - 1.0), kLiftoffLoadFactorTol);
  EXPECT_LT(std::abs(f.nominal.final_load_factor - 1.0), kFinalLoadFactorTol);
}

TEST(Nominal, RangeExceedsDashSpeedTimesTimeLessClimbLoss) {
  const Fixture& f = F4();
  // The range is at most V_d t_f (the dash speed is the highest sustained
  // speed) and, since the climb is slower, clearly less.
  EXPECT_LT(f.nominal.range_ft, f.nominal.dash.speed_ft_s * f.nominal.final_time_s);
  EXPECT_GT(f.nominal.range_ft, 0.5 * f.nominal.dash.speed_ft_s * f.nominal.final_time_s);
}

TEST(Gains, OneSidedQuotientsAgreeAndCentralMatchesExact) {
  const Fixture& f = F4();
  int good = 0;
  for (const GridPoint& g : f.table.points()) {
    const bool agree = g.agreement_digits_h >= kMinAgreementDigits &&
                       g.agreement_digits_gamma >= kMinAgreementDigits;
    const bool exact = Digits(g.dcl_dh_per_ft, g.exact_dcl_dh_per_ft) >= kMinExactDigits &&
                       Digits(g.dcl_dgamma_per_rad, g.exact_dcl_dgamma_per_rad) >= kMinExactDigits;
    if (agree && exact) ++good;
  }
  EXPECT_GE(good, kFractionOfPoints * f.table.points().size());
}

// The centre task's exact gains take the tail's arcs after the first from the
// nominal's transition matrices (only the first arc is integrated): they equal
// the gains from a full sensitivity integration at the converged solution to
// the shooting tolerance (1e-10 scaled; observed 3.3e-10 relative, bound 1e-8).
TEST(Gains, ExactGainsFromTheNominalsMatricesEqualAFullSensitivityIntegration) {
  constexpr double kExactGainRelTol = 1e-8;
  const Fixture& f = F4();
  StateEulerSystem sys(f.aircraft);
  ShootingOptions so;
  so.rtol = f.options.integration_rtol;
  so.scale = ShootingScale(f.nominal.dash);
  auto solver = ShootingSolver::Create(sys, so);
  ASSERT_TRUE(solver.ok());
  int centres = 0;
  for (const NeighborResult& r : f.results) {
    if (r.task.perturbation != Perturbation::kCenter) continue;
    ++centres;
    const int k = r.task.grid_index;
    ShootingProblem problem;
    problem.x0 = f.nominal.grid_states[k].head<3>();
    problem.xf = Eigen::Vector3d(f.nominal.dash.energy_ft, f.nominal.dash.altitude_ft, 0.0);
    auto dl = (*solver)->CostateSensitivity(problem, ToFixedSolution<6>(r.solution));  // every arc integrated
    ASSERT_TRUE(dl.ok()) << dl.status();
    Vec6 y0 = r.solution.nodes[0];
    y0.head<3>() = problem.x0;
    const Vec6 grad = sys.ClGradient(y0);
    const Eigen::Vector3d dcl_dl = grad.tail<3>();
    const double dh = grad[kAltitude] + dcl_dl.dot(dl->col(1));
    const double dgamma = grad[kPathAngle] + dcl_dl.dot(dl->col(2));
    EXPECT_NEAR(r.exact_dcl_dh_per_ft, dh, kExactGainRelTol * std::abs(dh)) << "grid point " << k;
    EXPECT_NEAR(r.exact_dcl_dgamma_per_rad, dgamma, kExactGainRelTol * std::abs(dgamma))
        << "grid point " << k;
  }
  EXPECT_EQ(centres, static_cast<int>(f.nominal.grid.size()));
}

TEST(Gains, GridIsUniformInLogEnergyToGoAndEndsBeforeOvershoot) {
  const Fixture& f = F4();
  const auto& p = f.table.points();
  ASSERT_EQ(p.size(), static_cast<size_t>(kGridPoints));
  const double step = std::log(p[1].energy_to_go_ft) - std::log(p[0].energy_to_go_ft);
  for (size_t k = 1; k < p.size(); ++k) {
    EXPECT_NEAR(std::log(p[k].energy_to_go_ft) - std::log(p[k - 1].energy_to_go_ft), step,
                1e-6 * std::abs(step));
    EXPECT_GT(p[k].time_s, p[k - 1].time_s);
  }
  EXPECT_NEAR(p.front().energy_ft, f.nominal.liftoff_energy_ft, 1e-9 * p.front().energy_ft);
  EXPECT_NEAR(p.back().energy_to_go_ft, f.nominal.table_end_energy_to_go_ft, 1e-6);
  EXPECT_GT(p.back().energy_to_go_ft, 0.0);
}

TEST(GainTable, JsonRoundTripGivesTheSameQueries) {
  const Fixture& f = F4();
  auto back = GainTable::FromJson(f.table.ToJson());
  ASSERT_TRUE(back.ok()) << back.status();
  for (double frac : {0.0, 0.13, 0.5, 0.77, 1.0}) {
    const double lo = f.table.min_energy_to_go_ft(), hi = f.table.max_energy_to_go_ft();
    const double e = frac == 0.0   ? lo
                     : frac == 1.0 ? hi
                                   : std::exp(std::log(lo) + frac * (std::log(hi) - std::log(lo)));
    auto a = f.table.Query(e);
    auto b = back->Query(e);
    ASSERT_TRUE(a.ok() && b.ok());
    EXPECT_DOUBLE_EQ(a->cl, b->cl);
    EXPECT_DOUBLE_EQ(a->dcl_dh_per_ft, b->dcl_dh_per_ft);
    EXPECT_DOUBLE_EQ(a->dcl_dgamma_per_rad, b->dcl_dgamma_per_rad);
  }
  auto out = f.table.Query(0.5 * f.table.min_energy_to_go_ft());
  EXPECT_EQ(out.status().code(), absl::StatusCode::kOutOfRange);
  EXPECT_NE(out.status().message().find("range"), std::string::npos);
}

TEST(Pipeline, NeighborResultsSurviveJsonRoundTrip) {
  const Fixture& f = F4();
  auto nominal = NominalResultFromJson(ToJson(f.nominal));
  ASSERT_TRUE(nominal.ok()) << nominal.status();
  std::vector<NeighborResult> results;
  for (const NeighborResult& r : f.results) {
    auto back = NeighborResultFromJson(ToJson(r));
    ASSERT_TRUE(back.ok()) << back.status();
    results.push_back(*back);
  }
  auto table = ReduceToGainTable(f.aircraft, f.options, *nominal, results);
  ASSERT_TRUE(table.ok()) << table.status();
  for (size_t k = 0; k < table->points().size(); ++k) {
    EXPECT_EQ(table->points()[k].dcl_dh_per_ft, f.table.points()[k].dcl_dh_per_ft);
    EXPECT_EQ(table->points()[k].exact_dcl_dgamma_per_rad,
              f.table.points()[k].exact_dcl_dgamma_per_rad);
  }
}

// A task's wall time covers the whole task: the attempts, and for the centre
// task the exact gains' sensitivity integration after them.
TEST(Pipeline, NeighborWallTimeCoversTheAttemptsAndTheExactGains) {
  const Fixture& f = F4();
  int centres = 0;
  for (const NeighborResult& r : f.results) {
    double attempts = 0.0;
    for (const NeighborAttempt& a : r.attempts) attempts += a.report.wall_s;
    ASSERT_GT(attempts, 0.0);
    EXPECT_GT(r.wall_s, attempts) << "grid point " << r.task.grid_index;
    EXPECT_EQ(NeighborWallSeconds(r), r.wall_s);
    if (r.task.perturbation == Perturbation::kCenter) ++centres;
    auto back = NeighborResultFromJson(nlohmann::json::parse(ToJson(r).dump()));
    ASSERT_TRUE(back.ok()) << back.status();
    EXPECT_EQ(back->wall_s, r.wall_s);
    // A result written before the task's time was recorded: its attempts'.
    nlohmann::json old = ToJson(r);
    old.erase("wall_s");
    auto earlier = NeighborResultFromJson(old);
    ASSERT_TRUE(earlier.ok()) << earlier.status();
    EXPECT_EQ(NeighborWallSeconds(*earlier), attempts);
  }
  EXPECT_GT(centres, 0);
  nlohmann::json bad = ToJson(f.results[0]);
  bad["wall_s"] = -1.0;
  auto refused = NeighborResultFromJson(bad);
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(refused.status().message().find("wall_s = -1"), std::string::npos)
      << refused.status().message();
}

// The nominal document without what differs between a solved and a reused
// nominal (the statistics of the stage that produced it, and the provenance).
nlohmann::json PathPart(const NominalResult& n) {
  nlohmann::json j = ToJson(n);
  j.erase("statistics");
  j.erase("reused_from");
  return j;
}

// A stored nominal (through its JSON document, as the service keeps it)
// serves a later job bit for bit: on the same grid it gives the same
// document, and on another grid the document a cold solve of that grid gives.
TEST(NominalReuse, StoredPathGivesTheColdSolveBitForBit) {
  const Fixture& f = F4();
  auto stored = NominalResultFromJson(nlohmann::json::parse(ToJson(f.nominal).dump()));
  ASSERT_TRUE(stored.ok()) << stored.status();
  auto same = ReuseNominal(f.aircraft, f.options, f.options, *stored, "job 1");
  ASSERT_TRUE(same.ok()) << same.status();
  EXPECT_EQ(same->reused_from, "job 1");
  EXPECT_EQ(same->statistics.solves, 0);
  EXPECT_TRUE(PathPart(*same) == PathPart(f.nominal));

  ProblemOptions other = f.options;
  other.grid_points = 6;
  other.delta_h_ft = 0.1;  // the perturbations do not enter the nominal either
  auto reused = ReuseNominal(f.aircraft, other, f.options, *stored, "job 1", 2);
  ASSERT_TRUE(reused.ok()) << reused.status();
  auto cold = SolveNominal(f.aircraft, other, nullptr, 2);
  ASSERT_TRUE(cold.ok()) << cold.status();
  ASSERT_EQ(reused->grid.size(), 6u);
  EXPECT_TRUE(PathPart(*reused) == PathPart(*cold));
  std::printf("reused nominal: %.3f s against %.3f s for the cold solve (2 threads)\n",
              reused->statistics.wall_s, cold->statistics.wall_s);
}

// With the weight as a state the stored 8-vector path is checked against
// its own terminal point (the arriving aircraft's dash point) and initial
// weight, and reproduces the solved nominal bit for bit.
TEST(NominalReuse, VariableMassPathIsReusedBitForBit) {
  const Fixture& f = F4();
  ProblemOptions mass = f.options;
  mass.grid_points = 6;
  mass.variable_mass = true;
  auto solved = SolveNominal(f.aircraft, mass, nullptr, 2);
  ASSERT_TRUE(solved.ok()) << solved.status();
  auto stored = NominalResultFromJson(nlohmann::json::parse(ToJson(*solved).dump()));
  ASSERT_TRUE(stored.ok()) << stored.status();
  auto reused = ReuseNominal(f.aircraft, mass, mass, *stored, "job 2", 2);
  ASSERT_TRUE(reused.ok()) << reused.status();
  EXPECT_TRUE(reused->variable_mass());
  EXPECT_TRUE(PathPart(*reused) == PathPart(*solved));
  // Not for constant weight, nor for a heavier aircraft.
  EXPECT_EQ(ReuseNominal(f.aircraft, f.options, mass, *stored, "job 2").status().code(),
            absl::StatusCode::kFailedPrecondition);
  const Aircraft heavier = f.aircraft.WithWeight(1.01 * f.aircraft.weight_lbf());
  auto wrong = ReuseNominal(heavier, mass, mass, *stored, "job 2");
  EXPECT_EQ(wrong.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(wrong.status().message().find("initial weight"), std::string::npos) << wrong.status();
}

TEST(NominalReuse, RefusesAnotherProblemOrAnotherAircraft) {
  const Fixture& f = F4();
  ProblemOptions finer = f.options;
  finer.integration_rtol = 1e-12;
  auto r = ReuseNominal(f.aircraft, finer, f.options, f.nominal, "job 1");
  EXPECT_EQ(r.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(r.status().message().find("integration_rtol"), std::string::npos) << r.status();

  ProblemOptions fixed = f.options;
  fixed.final_time_s = 400.0;
  r = ReuseNominal(f.aircraft, fixed, f.options, f.nominal, "job 1");
  EXPECT_EQ(r.status().code(), absl::StatusCode::kFailedPrecondition) << r.status();

  // Same options, an aircraft 1 % lighter: the stored path is not its
  // extremal, and the residual check says so.
  const Aircraft lighter = f.aircraft.WithWeight(0.99 * f.aircraft.weight_lbf());
  r = ReuseNominal(lighter, f.options, f.options, f.nominal, "job 1");
  EXPECT_EQ(r.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(r.status().message().find("shooting residual"), std::string::npos) << r.status();
  EXPECT_TRUE(SameNominalProblem(f.options, f.options));
  EXPECT_FALSE(SameNominalProblem(f.options, finer));
}

TEST(NominalReuse, ProblemKeysAreEqualExactlyForTheSameNominalProblem) {
  std::vector<ProblemOptions> variants(7);
  variants[1].integration_rtol = 1e-12;
  variants[2].integration_rtol = std::nextafter(1e-11, 1.0);  // one ulp apart
  variants[3].final_time_s = 400.0;
  variants[4].variable_mass = true;
  variants[5].grid_points = 12;  // not part of the nominal problem
  variants[5].delta_h_ft = 0.5;
  variants[5].reuse_nominal = false;
  variants[6].final_time_s = -0.0;  // equal to the default 0 (automatic)
  for (const ProblemOptions& a : variants) {
    for (const ProblemOptions& b : variants) {
      EXPECT_EQ(NominalProblemKey(a) == NominalProblemKey(b), SameNominalProblem(a, b))
          << NominalProblemKey(a) << " vs " << NominalProblemKey(b);
    }
  }
  EXPECT_NE(NominalProblemKey(variants[0]), NominalProblemKey(variants[2]));
  EXPECT_EQ(NominalProblemKey(variants[0]), NominalProblemKey(variants[5]));
  EXPECT_EQ(NominalProblemKey(variants[0]), NominalProblemKey(variants[6]));
}

TEST(Pipeline, NominalArcTransitionsSurviveJsonAndSpeedUpTheNeighborWithoutChangingIt) {
  const Fixture& f = F4();
  ASSERT_EQ(static_cast<int>(f.nominal.arc_transitions.size()), f.nominal.solution.arcs());
  auto back = NominalResultFromJson(ToJson(f.nominal));
  ASSERT_TRUE(back.ok()) << back.status();
  ASSERT_EQ(back->arc_transitions.size(), f.nominal.arc_transitions.size());
  for (size_t j = 0; j < f.nominal.arc_transitions.size(); ++j) {
    EXPECT_EQ(back->arc_transitions[j], f.nominal.arc_transitions[j]) << "arc " << j;
  }
  // A nominal without them (an older document): the neighbor integrates its
  // first Jacobian and converges to the same control.
  NominalResult without = f.nominal;
  without.arc_transitions.clear();
  nlohmann::json j = ToJson(f.nominal);
  j.erase("arc_transitions");
  ASSERT_TRUE(NominalResultFromJson(j).ok());
  const NeighborTask task{kGridPoints / 2, Perturbation::kPlusH};
  const NeighborResult a = SolveNeighbor(f.aircraft, f.options, f.nominal, task);
  const NeighborResult b = SolveNeighbor(f.aircraft, f.options, without, task);
  ASSERT_TRUE(a.report.converged() && b.report.converged());
  EXPECT_LT(a.report.jacobian_evaluations, b.report.jacobian_evaluations);
  EXPECT_NEAR(a.cl0, b.cl0, 1e-10 * std::abs(b.cl0));
  // A wrong count is refused.
  j = ToJson(f.nominal);
  j["arc_transitions"].erase(0);
  EXPECT_FALSE(NominalResultFromJson(j).ok());
}

TEST(Pipeline, ReduceRefusesAnUnconvergedSolve) {
  const Fixture& f = F4();
  std::vector<NeighborResult> results = f.results;
  results[3].report.termination = Termination::kMaxIterations;
  auto table = ReduceToGainTable(f.aircraft, f.options, f.nominal, results);
  EXPECT_EQ(table.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(table.status().message().find("grid point"), std::string::npos);
}

// ---- Retry ladder of SolveNeighbor (issue 4).

constexpr double kRetryGainRelTol = 1e-8;  // C_L(t_k) of two converged solves of one problem

// The nominal's tail from grid point k: the guess SolveNeighbor starts from.
ShootingSolution NominalTail(const NominalResult& nominal, int k) {
  const GridPoint& g = nominal.grid[k];
  ShootingSolution tail;
  tail.node_times_s.push_back(0.0);
  tail.nodes.push_back(nominal.grid_states[k]);
  const auto& nt = nominal.solution.node_times_s;
  for (size_t j = 1; j + 1 < nt.size(); ++j) {
    if (nt[j] - g.time_s < 0.25 || nominal.final_time_s - nt[j] < 0.25) continue;
    tail.node_times_s.push_back(nt[j] - g.time_s);
    tail.nodes.push_back(nominal.solution.nodes[j]);
  }
  tail.node_times_s.push_back(nominal.final_time_s - g.time_s);
  return tail;
}

TEST(NeighborRetry, ConvergedFirstAttemptIsTheOnlyAttempt) {
  const Fixture& f = F4();
  for (const NeighborResult& r : f.results) {
    ASSERT_EQ(r.attempts.size(), 1u);
    EXPECT_EQ(r.attempts[0].strategy, "chord");
    EXPECT_EQ(r.attempts[0].report.iterations, r.report.iterations);
    EXPECT_EQ(r.attempts[0].report.residual_norm, r.report.residual_norm);
  }
}

// kRetryGridIndex, kRetryDeltaHFt: found by experiment on the 16-point grid
// (the fixture's; energy-to-go 28.9 ft, 6000 ft above the nominal): the
// first attempt from the nominal's tail fails there (chord steps, and damped
// Newton alike: line search at iteration 17, an arc leaves the valid state
// region), the continuation in the perturbation converges in 4 solves.
constexpr int kRetryGridIndex = 12;
constexpr double kRetryDeltaHFt = 6000.0;

TEST(NeighborRetry, ContinuationConvergesWhereNewtonFailsAndMatchesManualContinuation) {
  const Fixture& f = F4();
  ProblemOptions options = f.options;
  options.delta_h_ft = kRetryDeltaHFt;  // far outside ValidateOptions: a stress case
  const NeighborTask task{kRetryGridIndex, Perturbation::kPlusH};
  const NeighborResult r = SolveNeighbor(f.aircraft, options, f.nominal, task);
  ASSERT_GT(r.attempts.size(), 1u);
  EXPECT_FALSE(r.attempts[0].report.converged());
  EXPECT_EQ(r.attempts[0].strategy, "chord");
  ASSERT_TRUE(r.report.converged()) << r.report.message;
  EXPECT_TRUE(r.attempts.back().report.converged());
  EXPECT_EQ(r.attempts.back().fraction_reached, 1.0);
  EXPECT_EQ(r.report.iterations, r.attempts.back().report.iterations);
  for (size_t a = 0; a + 1 < r.attempts.size(); ++a) {
    EXPECT_FALSE(r.attempts[a].report.converged()) << a;
  }

  // The same problem by a continuation of a different schedule, outside the
  // ladder: eighths of the perturbation from the nominal's tail.
  StateEulerSystem sys(f.aircraft);
  ShootingOptions so;
  so.rtol = options.integration_rtol;
  so.scale = ShootingScale(f.nominal.dash);
  auto solver = ShootingSolver::Create(sys, so);
  ASSERT_TRUE(solver.ok());
  ShootingSolution s = NominalTail(f.nominal, kRetryGridIndex);
  ShootingProblem problem;
  problem.xf = Eigen::Vector3d(f.nominal.dash.energy_ft, f.nominal.dash.altitude_ft, 0.0);
  for (int step = 1; step <= 8; ++step) {
    problem.x0 = f.nominal.grid_states[kRetryGridIndex].head<3>();
    problem.x0[kAltitude] += kRetryDeltaHFt * step / 8.0;
    const SolveReport rep = (*solver)->Solve(problem, &s);
    ASSERT_TRUE(rep.converged()) << "step " << step << ": " << rep.message;
  }
  Vec6 y0 = s.nodes[0];
  y0.head<3>() = problem.x0;
  const double cl0 = sys.Cl(y0);
  EXPECT_NEAR(r.cl0, cl0, kRetryGainRelTol * std::abs(cl0));
  // ... and the one-sided gain from it differs from the nominal's C_L.
  EXPECT_GT(std::abs(r.cl0 - f.nominal.grid[kRetryGridIndex].cl), 1e3 * kRetryGainRelTol);

  // The attempts survive the JSON round trip.
  auto back = NeighborResultFromJson(ToJson(r));
  ASSERT_TRUE(back.ok()) << back.status();
  ASSERT_EQ(back->attempts.size(), r.attempts.size());
  for (size_t a = 0; a < r.attempts.size(); ++a) {
    EXPECT_EQ(back->attempts[a].strategy, r.attempts[a].strategy);
    EXPECT_EQ(back->attempts[a].solves, r.attempts[a].solves);
    EXPECT_EQ(back->attempts[a].report.termination, r.attempts[a].report.termination);
    EXPECT_EQ(back->attempts[a].report.iterations, r.attempts[a].report.iterations);
  }
}

TEST(NeighborRetry, EveryAttemptFailingFailsTheJobWithTheLastDiagnostics) {
  const Fixture& f = F4();
  // At the last grid point (energy-to-go ~4 ft) no neighbor extremal exists
  // 1000 ft below the nominal (the continuation stalls near 280 ft), and a
  // one-iteration Newton limit keeps the test fast.
  const int k = static_cast<int>(f.nominal.grid.size()) - 1;
  ProblemOptions options = f.options;
  options.delta_h_ft = 1000.0;
  NeighborSolveOptions solve_options;
  solve_options.max_iterations = 1;
  const NeighborResult r =
      SolveNeighbor(f.aircraft, options, f.nominal, {k, Perturbation::kMinusH}, solve_options);
  EXPECT_FALSE(r.report.converged());
  ASSERT_EQ(r.attempts.size(), static_cast<size_t>(kMaxNeighborAttempts));
  EXPECT_EQ(r.attempts[0].strategy, "chord");
  EXPECT_EQ(r.attempts[1].strategy, "perturbation_continuation");
  EXPECT_EQ(r.attempts[2].strategy, "dense_mesh_continuation");
  for (const NeighborAttempt& a : r.attempts) {
    EXPECT_FALSE(a.report.converged()) << a.strategy;
    EXPECT_LT(a.fraction_reached, 1.0) << a.strategy;
    EXPECT_GE(a.solves, 1) << a.strategy;
  }
  EXPECT_EQ(r.report.iterations, r.attempts.back().report.iterations);
  EXPECT_EQ(r.report.residual_norm, r.attempts.back().report.residual_norm);
  // The dense-mesh attempt ran on twice the arcs.
  EXPECT_EQ(r.solution.arcs(), 2 * NominalTail(f.nominal, k).arcs());

  std::vector<NeighborResult> results = f.results;
  for (NeighborResult& x : results) {
    if (x.task.grid_index == k && x.task.perturbation == Perturbation::kMinusH) x = r;
  }
  auto table = ReduceToGainTable(f.aircraft, f.options, f.nominal, results);
  ASSERT_EQ(table.status().code(), absl::StatusCode::kFailedPrecondition);
  const std::string message(table.status().message());
  for (const std::string& part :
       {absl::StrFormat("grid point %d ", k), std::string("minus_h"),
        absl::StrFormat("after %d attempts", kMaxNeighborAttempts),
        std::string("dense_mesh_continuation"),
        absl::StrFormat("after %d iterations", r.report.iterations),
        absl::StrFormat("residual %.3e", r.report.residual_norm),
        absl::StrFormat("worst node %d", r.report.worst_node)}) {
    EXPECT_NE(message.find(part), std::string::npos) << "'" << part << "' not in: " << message;
  }
}

TEST(NeighborRetry, ResultWithoutAttemptsReadsAsOneNewtonAttempt) {
  const Fixture& f = F4();
  nlohmann::json j = ToJson(f.results[3]);
  j.erase("attempts");
  j["report"]["termination"] = "max_iterations";
  auto r = NeighborResultFromJson(j);
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_EQ(r->attempts.size(), 1u);
  EXPECT_EQ(r->attempts[0].strategy, "newton");
  EXPECT_FALSE(r->report.converged());
  std::vector<NeighborResult> results = f.results;
  results[3] = *r;
  auto table = ReduceToGainTable(f.aircraft, f.options, f.nominal, results);
  EXPECT_EQ(table.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(table.status().message().find("after 1 attempt (newton)"), std::string::npos)
      << table.status().message();
}

TEST(Options, BadValuesNameTheField) {
  ProblemOptions o;
  o.grid_points = 1;
  EXPECT_NE(ValidateOptions(o).message().find("grid_points"), std::string::npos);
  o = ProblemOptions();
  o.delta_h_ft = 0.0;
  EXPECT_NE(ValidateOptions(o).message().find("delta_h_ft"), std::string::npos);
  o = ProblemOptions();
  o.delta_gamma_rad = -1e-7;
  EXPECT_NE(ValidateOptions(o).message().find("delta_gamma_rad"), std::string::npos);
  o = ProblemOptions();
  o.final_time_s = std::nan("");
  EXPECT_NE(ValidateOptions(o).message().find("final_time_s"), std::string::npos);
}

// The tables' chord-step neighbor solves (the fixture's) against damped
// Newton (NeighborSolveOptions::chord off) on the shared nominal. Every task
// reaches the same root: the two are roots of residuals integrated
// differently (plain at kChordRtol = 1e-15 against sensitivity-
// controlled at rtol 1e-11), so they differ by Newton's integration error
// amplified through the shooting system, ~1e-9 relative in C_L(t_0) on the
// long tails. Chord steps need under a quarter of Newton's Jacobian
// evaluations (counts, not times), and their central quotients are at least
// as close to the exact gains: at every grid point to kMinExactDigits, where
// Newton's leave one point short (its Delta-gamma quotient at the longest
// tail, 7e-6: docs/benchmarks.md).
TEST(Gains, ChordSolvesReachNewtonsRootWithAQuarterOfItsJacobiansAndExactGains) {
  constexpr double kSameRootRelTol = 1e-9;
  const Fixture& f = F4();
  NeighborSolveOptions newton;
  newton.chord = false;
  long chord_jac = 0, newton_jac = 0;
  double worst = 0.0;
  std::vector<std::array<double, 5>> newton_cl(f.nominal.grid.size());
  for (const NeighborResult& c : f.results) {
    ASSERT_EQ(c.attempts[0].strategy, "chord");
    if (c.task.perturbation == Perturbation::kCenter) continue;
    const NeighborResult r = SolveNeighbor(f.aircraft, f.options, f.nominal, c.task, newton);
    ASSERT_TRUE(r.report.converged()) << r.task.grid_index << " " << r.report.message;
    EXPECT_EQ(r.attempts[0].strategy, "newton");
    EXPECT_NEAR(r.cl0, c.cl0, kSameRootRelTol * std::abs(c.cl0))
        << "grid point " << r.task.grid_index << ", " << PerturbationName(r.task.perturbation);
    worst = std::max(worst, std::abs(r.cl0 - c.cl0) / std::abs(c.cl0));
    chord_jac += c.report.jacobian_evaluations;
    newton_jac += r.report.jacobian_evaluations;
    newton_cl[c.task.grid_index][static_cast<int>(c.task.perturbation)] = r.cl0;
  }
  EXPECT_LT(chord_jac, newton_jac / 4);
  double chord_max = 0.0, newton_max = 0.0;
  for (const GridPoint& g : f.table.points()) {
    EXPECT_GE(Digits(g.dcl_dh_per_ft, g.exact_dcl_dh_per_ft), kMinExactDigits) << g.index;
    EXPECT_GE(Digits(g.dcl_dgamma_per_rad, g.exact_dcl_dgamma_per_rad), kMinExactDigits)
        << g.index;
    const auto& q = newton_cl[g.index];
    const double nh = (q[1] - q[2]) / (2.0 * f.options.delta_h_ft);
    const double ng = (q[3] - q[4]) / (2.0 * f.options.delta_gamma_rad);
    chord_max = std::max({chord_max,
                          std::abs(g.dcl_dh_per_ft / g.exact_dcl_dh_per_ft - 1.0),
                          std::abs(g.dcl_dgamma_per_rad / g.exact_dcl_dgamma_per_rad - 1.0)});
    newton_max = std::max({newton_max, std::abs(nh / g.exact_dcl_dh_per_ft - 1.0),
                           std::abs(ng / g.exact_dcl_dgamma_per_rad - 1.0)});
  }
  EXPECT_LE(chord_max, newton_max);
  std::printf("chord vs Newton C_L(t_0): worst %.2e relative; Jacobian evaluations %ld vs %ld; "
              "central quotients vs exact gains, worst: chord %.2e, Newton %.2e\n",
              worst, chord_jac, newton_jac, chord_max, newton_max);
}

// The variable-mass nominal and neighbor results (8-vectors) survive JSON
// bit for bit and state their system; a document whose vectors do not match
// its system is refused naming the component count; documents written before
// the `system` field load by their variable_mass flag (a nominal) or by the
// job's system (a neighbor result). Synthetic values: no solve needed.
TEST(VariableMassJson, NominalAndNeighborRoundTrip) {
  NominalResult n;
  n.dash.energy_ft = 73000.0;
  n.dash.altitude_ft = 23000.0;
  n.dash.lambda_e = -0.8;
  n.system = SystemKind::kVariableMass;
  n.initial_weight_lbf = 42000.0;
  n.final_weight_lbf = 32000.5;
  n.liftoff_energy_ft = 10882.1;
  n.final_time_s = 20.0;
  ShootingSolution8 mass_solution;
  mass_solution.node_times_s = {0.0, 10.0, 20.0};
  for (int j = 0; j < 2; ++j) mass_solution.nodes.push_back(Vec8::Random());
  n.solution = ToAnySolution(mass_solution);
  n.arc_transitions = {Mat8::Random(), Mat8::Random()};
  GridPoint g;
  g.energy_ft = 10882.1;
  n.grid.push_back(g);
  n.grid_states.push_back(Vec8::Random());
  const nlohmann::json j = ToJson(n);
  EXPECT_EQ(j.at("system"), "variable_mass");
  auto back = NominalResultFromJson(nlohmann::json::parse(j.dump()));
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->system, SystemKind::kVariableMass);
  EXPECT_EQ(back->initial_weight_lbf, n.initial_weight_lbf);
  EXPECT_EQ(back->final_weight_lbf, n.final_weight_lbf);
  ASSERT_EQ(back->solution.nodes.size(), 2u);
  for (int k = 0; k < 2; ++k) {
    EXPECT_EQ(back->solution.nodes[k], n.solution.nodes[k]);
    EXPECT_EQ(back->arc_transitions[k], n.arc_transitions[k]);
  }
  ASSERT_EQ(back->grid_states.size(), 1u);
  EXPECT_EQ(back->grid_states[0], n.grid_states[0]);
  // A 6-vector grid state in a variable-mass document.
  nlohmann::json bad = j;
  bad["grid"][0]["state"] = {1, 2, 3, 4, 5, 6};
  auto refused = NominalResultFromJson(bad);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("6 components, not 8"), std::string::npos)
      << refused.status();
  // Written before `system`: the variable_mass flag says it.
  nlohmann::json before_system = j;
  before_system.erase("system");
  auto old_mass = NominalResultFromJson(before_system);
  ASSERT_TRUE(old_mass.ok()) << old_mass.status();
  EXPECT_EQ(old_mass->system, SystemKind::kVariableMass);
  // Written before variable mass: constant weight, and these are not 6-vectors.
  before_system.erase("variable_mass");
  EXPECT_FALSE(NominalResultFromJson(before_system).ok());
  // An unknown system is refused naming the field.
  nlohmann::json unknown = j;
  unknown["system"] = "warp_drive";
  auto refused_system = NominalResultFromJson(unknown);
  ASSERT_FALSE(refused_system.ok());
  EXPECT_NE(refused_system.status().message().find("system"), std::string::npos);

  NeighborResult r;
  r.task = {0, Perturbation::kPlusH};
  r.system = SystemKind::kVariableMass;
  r.report.termination = Termination::kConverged;
  r.solution = n.solution;
  r.cl0 = 0.1;
  const nlohmann::json rj = nlohmann::json::parse(ToJson(r).dump());
  auto rback = NeighborResultFromJson(rj);
  ASSERT_TRUE(rback.ok()) << rback.status();
  EXPECT_EQ(rback->system, SystemKind::kVariableMass);
  ASSERT_EQ(rback->solution.nodes.size(), 2u);
  EXPECT_EQ(rback->solution.nodes[1], n.solution.nodes[1]);
  // Of another system than the job's: refused.
  EXPECT_FALSE(NeighborResultFromJson(rj, SystemKind::kConstantWeight).ok());
  // Written before `system`: read in the job's system, refused without one.
  nlohmann::json old = rj;
  old.erase("system");
  EXPECT_FALSE(NeighborResultFromJson(old).ok());
  auto old_back = NeighborResultFromJson(old, SystemKind::kVariableMass);
  ASSERT_TRUE(old_back.ok()) << old_back.status();
  EXPECT_EQ(old_back->solution.nodes[0], n.solution.nodes[0]);
  EXPECT_FALSE(NeighborResultFromJson(old, SystemKind::kConstantWeight).ok());
}

// A neighbor task whose options disagree with the nominal about variable mass
// fails with a message saying so (never silently solves the other system).
TEST(VariableMassJson, NeighborRefusesMismatchedNominal) {
  auto ac = Aircraft::Load("f4");
  ASSERT_TRUE(ac.ok());
  NominalResult n;  // constant weight
  ProblemOptions o;
  o.variable_mass = true;
  const NeighborResult r = SolveNeighbor(*ac, o, n, {0, Perturbation::kCenter});
  EXPECT_FALSE(r.report.converged());
  EXPECT_NE(r.report.message.find("variable_mass"), std::string::npos) << r.report.message;
}

}  // namespace
}  // namespace gtgen::core
