// The 3-D system (core/turning_dynamics.h) on ShootingSolverT<TurningSystem>
// against the symmetric F-4 nominal (core/nominal_solve.h SolveNominal), the free
// checks of DESIGN-3D.md:
//  1. at zero heading the symmetric nominal, embedded in 8-vectors
//     (chi = lambda_chi = 0), converges at once and reproduces the symmetric
//     path and its range;
//  2. one member of the family of reference paths: from the nominal's state
//     at the middle grid point with heading-to-go psi (chi(0) = -psi,
//     chi(t_f) = 0, y(t_f) free) and the nominal's remaining time, continued
//     in psi from 0 with warm starts to 15 and 30 degrees; along it H and
//     lambda_chi + y are constant, and the range along the final heading falls
//     with psi; the mirrored member (-psi) is the mirror image.
// The suite shares one nominal solve (ONE_PROCESS in core/CMakeLists.txt).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "absl/strings/str_format.h"
#include "core/nominal.h"
#include "core/nominal_solve.h"
#include "core/shooting.h"
#include "core/turning_dynamics.h"

namespace gtgen::core {
namespace {

using TurningSolver = ShootingSolverT<TurningSystem>;

constexpr int kGridPoints = 16;  // the nominal's grid (its middle point starts the member)
// The embedded nominal: converged within this many Newton iterations ("at
// once": one step from a root of the symmetric system whose residual differs
// only by the integration error of the 8-vector) ...
constexpr int kAtOnceIterations = 1;
// ... and its nodes equal the symmetric ones to this (scaled max-norm,
// component i divided by the shooting scale i) and its range to this
// (relative). The integrations differ at rtol (CVODES's error norm has two
// more components), not more.
constexpr double kEmbeddingTolerance = 1e-9;
// H along converged paths: max |H - H(0)| / max(1, |H(0)|) (table_stages_test.cc).
constexpr double kHamiltonianRelTol = 1e-8;
// lambda_chi + y along a converged member, relative to the largest of
// |lambda_chi| and |y| on it.
constexpr double kFirstIntegralRelTol = 1e-8;
// Heading continuation: first step, growth after an easy solve, cap, and the
// smallest step before giving up [deg].
constexpr double kFirstStepDeg = 1.0;
constexpr double kStepGrowth = 1.5;
constexpr double kMaxStepDeg = 5.0;
constexpr double kMinStepDeg = 1.0 / 64.0;
constexpr int kEasySolveIterations = 4;
// Mirror member: equal to the mirror image to this (scaled, as above).
constexpr double kMirrorTolerance = 1e-8;

struct Fixture {
  Aircraft aircraft;
  ProblemOptions options;
  NominalResult nominal;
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
    return f;
  }();
  return *fixture;
}

// Shooting scales: the symmetric ones of the dash point, chi 1 rad and
// lambda_chi [ft/rad] ~ the cross-range still to fly, V_d^2 / g (the radius
// of a turn at one g more than level flight needs).
Vec8 TurnScale(const NominalResult& nominal) {
  const double v = nominal.dash.speed_ft_s;
  return TurningSystem::Scale(ShootingScale(nominal.dash), 1.0, v * v / kGravityFtPerS2);
}

Eigen::Vector4d FinalState(const NominalResult& nominal) {
  return Eigen::Vector4d(nominal.dash.energy_ft, nominal.dash.altitude_ft, 0.0, 0.0);
}

ShootingSolution8 Embedded(const ShootingSolution& s) {
  ShootingSolution8 out;
  out.node_times_s = s.node_times_s;
  for (const Vec6& y : s.nodes) out.nodes.push_back(TurningSystem::Embed(y));
  return out;
}

double ScaledDistance(const ShootingSolution8& a, const ShootingSolution8& b, const Vec8& scale) {
  double d = 0.0;
  for (size_t j = 0; j < a.nodes.size(); ++j) {
    d = std::max(d, (a.nodes[j] - b.nodes[j]).cwiseQuotient(scale).lpNorm<Eigen::Infinity>());
  }
  return d;
}

// Diagnostics along a converged 8-vector solution, integrated arc by arc with
// the ground track (x, y accumulated over the arcs).
struct Track {
  double range_ft = 0.0, cross_range_ft = 0.0;
  double hamiltonian_drift = 0.0;    // max |H - H(0)| / max(1, |H(0)|)
  double first_integral_drift = 0.0;  // max |lambda_chi + y - (lambda_chi + y)(0)| / size
  double max_load_factor = 0.0, max_bank_deg = 0.0, min_energy_rate_ft_s = 1e300;
  double min_energy_gain_ft = 0.0;  // min E(t) - E(0) <= 0 (< 0: energy falls below the start)
  double final_heading_rad = 0.0, lambda_chi0 = 0.0, lambda_chi_f = 0.0;
  int samples = 0;
};

Track TrackOf(const TurningSystem& sys, const ShootingSolution8& s, const Eigen::Vector4d& x0,
              double rtol, const Vec8& scale) {
  Track t;
  double x = 0.0, y = 0.0, h0 = 0.0, c0 = 0.0, size_c = 0.0, drift_c = 0.0, drift_h = 0.0;
  for (int j = 0; j < s.arcs(); ++j) {
    Vec8 start = s.nodes[j];
    if (j == 0) start.head<4>() = x0;
    std::vector<TurningSample> samples;
    auto end = IntegrateWithGroundTrack(sys, s.node_times_s[j], start, s.node_times_s[j + 1], rtol,
                                        scale, &samples);
    EXPECT_TRUE(end.ok()) << end.status();
    if (!end.ok()) return t;
    if (j == 0) {
      h0 = sys.Hamiltonian(start);
      c0 = start[kTurnLambdaChi];
      t.lambda_chi0 = c0;
    }
    for (const TurningSample& p : samples) {
      const double yy = y + p.y_ft;
      drift_h = std::max(drift_h, std::abs(sys.Hamiltonian(p.y) - h0));
      drift_c = std::max(drift_c, std::abs(p.y[kTurnLambdaChi] + yy - c0));
      size_c = std::max({size_c, std::abs(p.y[kTurnLambdaChi]), std::abs(yy)});
      t.max_load_factor = std::max(t.max_load_factor, sys.LoadFactor(p.y));
      t.max_bank_deg = std::max(t.max_bank_deg, std::abs(sys.BankAngle(p.y)) * kDegPerRad);
      t.min_energy_rate_ft_s = std::min(t.min_energy_rate_ft_s, sys.Rhs(p.y)[kTurnEnergy]);
      t.min_energy_gain_ft = std::min(t.min_energy_gain_ft, p.y[kTurnEnergy] - x0[0]);
      ++t.samples;
    }
    x += end->x_ft;
    y += end->y_ft;
    if (j + 1 == s.arcs()) {
      t.final_heading_rad = end->y[kTurnHeading];
      t.lambda_chi_f = end->y[kTurnLambdaChi];
    }
  }
  t.range_ft = x;
  t.cross_range_ft = y;
  t.hamiltonian_drift = drift_h / std::max(1.0, std::abs(h0));
  t.first_integral_drift = size_c > 0.0 ? drift_c / size_c : 0.0;
  return t;
}

TEST(TurningFamily, EmbeddedNominalConvergesAtOnceAndReproducesTheSymmetricPath) {
  const Fixture& f = F4();
  ASSERT_EQ(f.aircraft.limits().max_load_factor, 7.0);  // data/f4/aircraft.json
  const TurningSystem sys(f.aircraft);
  const NominalResult& nom = f.nominal;
  TurningSolver::Options so;
  so.rtol = f.options.integration_rtol;
  so.scale = TurnScale(nom);
  auto solver = TurningSolver::Create(sys, so);
  ASSERT_TRUE(solver.ok()) << solver.status();
  ShootingProblem8 problem;
  problem.x0 = Eigen::Vector4d(nom.solution.nodes[0][kEnergy], nom.solution.nodes[0][kAltitude],
                               nom.solution.nodes[0][kPathAngle], 0.0);
  problem.xf = FinalState(nom);
  const ShootingSolution8 embedded = Embedded(ToFixedSolution<6>(nom.solution));
  ShootingSolution8 s = embedded;
  const SolveReport r = (*solver)->Solve(problem, &s);
  ASSERT_TRUE(r.converged()) << DescribeSolve(r);
  EXPECT_LE(r.iterations, kAtOnceIterations) << DescribeSolve(r);
  const double distance = ScaledDistance(s, embedded, so.scale);
  EXPECT_LE(distance, kEmbeddingTolerance);
  // The lateral pair stays exactly at rest: its residual rows are exact
  // zeros and the shooting Jacobian does not couple it to the rest.
  double lateral = 0.0;
  for (const Vec8& y : s.nodes) {
    lateral = std::max({lateral, std::abs(y[kTurnHeading]), std::abs(y[kTurnLambdaChi])});
  }
  EXPECT_EQ(lateral, 0.0);
  const Track t = TrackOf(sys, s, problem.x0, so.rtol, so.scale);
  EXPECT_NEAR(t.range_ft, nom.range_ft, kEmbeddingTolerance * nom.range_ft);
  EXPECT_EQ(t.cross_range_ft, 0.0);
  EXPECT_LE(t.hamiltonian_drift, kHamiltonianRelTol);
  // The load limit (7) never binds on the symmetric nominal: the embedding
  // is the symmetric system there.
  EXPECT_LT(t.max_load_factor, sys.max_load_factor());
  std::printf("[ embedding ] %d arcs, t_f %.3f s: %d iteration(s), initial residual %.3e, final "
              "%.3e; nodes within %.3e (scaled) of the symmetric nominal; range %.6f ft vs "
              "%.6f ft (rel %.2e); H drift %.2e; max n %.4f\n",
              s.arcs(), nom.final_time_s, r.iterations, r.residual_history.front(),
              r.residual_norm, distance, t.range_ft, nom.range_ft,
              std::abs(t.range_ft - nom.range_ft) / nom.range_ft, t.hamiltonian_drift,
              t.max_load_factor);
}

// The nominal's tail from grid point k, embedded (as SolveNeighbor builds it:
// the nominal's nodes at least 0.25 s from both ends).
ShootingSolution8 EmbeddedTail(const NominalResult& nom, int k) {
  const GridPoint& g = nom.grid[k];
  ShootingSolution8 tail;
  tail.node_times_s.push_back(0.0);
  tail.nodes.push_back(TurningSystem::Embed(nom.grid_states[k]));
  const auto& nt = nom.solution.node_times_s;
  constexpr double kMinArc = 0.25;
  for (size_t j = 1; j + 1 < nt.size(); ++j) {
    if (nt[j] - g.time_s < kMinArc || nom.final_time_s - nt[j] < kMinArc) continue;
    tail.node_times_s.push_back(nt[j] - g.time_s);
    tail.nodes.push_back(TurningSystem::Embed(nom.solution.nodes[j]));
  }
  tail.node_times_s.push_back(nom.final_time_s - g.time_s);
  return tail;
}

ShootingSolution8 Mirrored(const ShootingSolution8& s) {
  ShootingSolution8 m = s;
  for (Vec8& y : m.nodes) {
    y[kTurnHeading] = -y[kTurnHeading];
    y[kTurnLambdaChi] = -y[kTurnLambdaChi];
  }
  return m;
}

TEST(TurningFamily, MemberAtMidTableContinuesInHeadingToGo) {
  const Fixture& f = F4();
  const NominalResult& nom = f.nominal;
  const TurningSystem sys(f.aircraft);
  const int k = static_cast<int>(nom.grid.size()) / 2;
  const GridPoint& g = nom.grid[k];
  TurningSolver::Options so;
  so.rtol = f.options.integration_rtol;
  so.scale = TurnScale(nom);
  auto solver_or = TurningSolver::Create(sys, so);
  ASSERT_TRUE(solver_or.ok()) << solver_or.status();
  TurningSolver& solver = **solver_or;
  const Vec6& yk = nom.grid_states[k];
  ShootingProblem8 problem;
  problem.xf = FinalState(nom);
  auto set_psi = [&](double psi_deg) {
    problem.x0 = Eigen::Vector4d(yk[kEnergy], yk[kAltitude], yk[kPathAngle],
                                 -psi_deg * kRadPerDeg);
  };
  std::printf("[ member ] grid point %d of %d: energy-to-go %.2f ft, E %.1f ft, h %.1f ft, "
              "gamma %.5f rad, remaining time %.3f s\n",
              k, static_cast<int>(nom.grid.size()), g.energy_to_go_ft, g.energy_ft, g.h_ft,
              g.gamma_rad, nom.final_time_s - g.time_s);

  // psi = 0: the nominal's tail solves it at once.
  ShootingSolution8 s = EmbeddedTail(nom, k);
  set_psi(0.0);
  SolveReport r = solver.Solve(problem, &s);
  ASSERT_TRUE(r.converged()) << DescribeSolve(r);
  EXPECT_LE(r.iterations, kAtOnceIterations) << DescribeSolve(r);
  const Track straight = TrackOf(sys, s, problem.x0, so.rtol, so.scale);
  std::printf("[ member ] psi 0: %d iteration(s), range %.3f ft, min dE/dt %.3f ft/s; "
              "V_d %.2f ft/s, lambda_chi scale %.1f ft/rad\n",
              r.iterations, straight.range_ft, straight.min_energy_rate_ft_s, nom.dash.speed_ft_s,
              so.scale[kTurnLambdaChi]);

  // Continuation in psi, warm-started by the secant through the last two
  // converged members (the last alone at the first step).
  const std::vector<double> targets = {15.0, 30.0};
  double psi = 0.0, step = kFirstStepDeg, prev_psi = 0.0;
  ShootingSolution8 prev = s;
  int solves = 0, total_iterations = 0;
  std::vector<Track> at_target;
  std::vector<ShootingSolution8> target_solutions;
  for (double target : targets) {
    while (psi < target) {
      const double next = std::min(psi + step, target);
      ShootingSolution8 guess = s;
      if (psi > 0.0) {
        const double w = (next - psi) / (psi - prev_psi);
        for (size_t j = 0; j < guess.nodes.size(); ++j) {
          guess.nodes[j] = s.nodes[j] + w * (s.nodes[j] - prev.nodes[j]);
        }
      }
      set_psi(next);
      r = solver.Solve(problem, &guess);
      ++solves;
      total_iterations += r.iterations;
      std::printf("[ member ]   psi %7.4f deg (step %.4f): %s\n", next, next - psi,
                  DescribeSolve(r).c_str());
      if (r.converged()) {
        // Whether energy-to-go stays a running variable along this member.
        const Track step_track = TrackOf(sys, guess, problem.x0, so.rtol, so.scale);
        std::printf("[ member ]     min dE/dt %.3f ft/s, min E(t) - E(0) %.3f ft, range loss "
                    "%.3f ft\n",
                    step_track.min_energy_rate_ft_s, step_track.min_energy_gain_ft,
                    straight.range_ft - step_track.range_ft);
        prev = s;
        prev_psi = psi;
        s = guess;
        psi = next;
        if (r.iterations <= kEasySolveIterations) step = std::min(kMaxStepDeg, step * kStepGrowth);
      } else {
        step *= 0.5;
        ASSERT_GE(step, kMinStepDeg) << "continuation stalled at psi " << psi << " deg: "
                                     << DescribeSolve(r);
      }
    }
    const Track t = TrackOf(sys, s, problem.x0, so.rtol, so.scale);
    at_target.push_back(t);
    target_solutions.push_back(s);
    std::printf("[ member ] psi %.0f deg: range %.3f ft (loss %.3f ft against psi 0), cross-range "
                "%.3f ft, H drift %.2e (nodes %.2e), lambda_chi + y drift %.2e, lambda_chi(0) "
                "%.3f, lambda_chi(t_f) %.3e ft/rad, chi(t_f) %.2e rad, max n %.3f, max |mu| %.2f "
                "deg, min dE/dt %.2f ft/s, min E(t) - E(0) %.3f ft, %d samples\n",
                target, t.range_ft, straight.range_ft - t.range_ft, t.cross_range_ft,
                t.hamiltonian_drift, r.hamiltonian_drift, t.first_integral_drift, t.lambda_chi0,
                t.lambda_chi_f, t.final_heading_rad, t.max_load_factor, t.max_bank_deg,
                t.min_energy_rate_ft_s, t.min_energy_gain_ft, t.samples);
    EXPECT_LE(t.hamiltonian_drift, kHamiltonianRelTol);
    EXPECT_LE(t.first_integral_drift, kFirstIntegralRelTol);
    EXPECT_LT(t.range_ft, straight.range_ft);  // turning costs range
  }
  std::printf("[ member ] continuation: %d solves, %d Newton iterations\n", solves,
              total_iterations);
  ASSERT_EQ(at_target.size(), 2u);
  EXPECT_GT(straight.range_ft - at_target[1].range_ft, straight.range_ft - at_target[0].range_ft);

  // psi = -30 deg: the mirror image of the +30 deg member converges at once
  // and stays the mirror image.
  ShootingSolution8 mirror = Mirrored(target_solutions[1]);
  set_psi(-30.0);
  r = solver.Solve(problem, &mirror);
  ASSERT_TRUE(r.converged()) << DescribeSolve(r);
  EXPECT_LE(r.iterations, kAtOnceIterations) << DescribeSolve(r);
  EXPECT_LE(ScaledDistance(mirror, Mirrored(target_solutions[1]), so.scale), kMirrorTolerance);
}

}  // namespace
}  // namespace gtgen::core
