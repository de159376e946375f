#include "core/table_reduction.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <string>
#include <tuple>

#include <nlohmann/json.hpp>

#include "absl/strings/str_format.h"
#include "core/neighbor_solve.h"
#include "core/perturbation_checks.h"
#include "core/result_json.h"

namespace gtgen::core {

namespace {

constexpr double kMaxAgreementDigits = 16.0;

double Digits(double a, double b) {
  const double ref = std::max(std::abs(a), std::abs(b));
  const double diff = std::abs(a - b);
  if (ref == 0.0) return 0.0;
  if (diff == 0.0) return kMaxAgreementDigits;
  return std::clamp(-std::log10(diff / ref), 0.0, kMaxAgreementDigits);
}

double Median(std::vector<int> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

absl::StatusOr<GainTable> ReduceToGainTable(const Aircraft& aircraft, const ProblemOptions& options,
                                 const NominalResult& nominal,
                                 const std::vector<NeighborResult>& results) {
  const int n = static_cast<int>(nominal.grid.size());
  std::vector<std::array<const NeighborResult*, 5>> by_point(n);
  for (auto& a : by_point) a.fill(nullptr);
  std::vector<int> iterations = nominal.statistics.newton_iterations;
  double wall = nominal.statistics.wall_s;
  for (const NeighborResult& r : results) {
    const int k = r.task.grid_index;
    const int p = static_cast<int>(r.task.perturbation);
    if (k < 0 || k >= n || p < 0 || p > 4) {
      return absl::InvalidArgumentError(
          absl::StrFormat("task result for grid point %d, perturbation %d is outside the plan", k, p));
    }
    by_point[k][p] = &r;
    iterations.push_back(r.report.iterations);
    wall += NeighborWallSeconds(r);
  }
  std::vector<GridPoint> points;
  for (int k = 0; k < n; ++k) {
    for (int p = 0; p < 5; ++p) {
      const NeighborResult* r = by_point[k][p];
      if (r == nullptr) {
        return absl::FailedPreconditionError(absl::StrFormat(
            "grid point %d, %s: no result", k, PerturbationName(static_cast<Perturbation>(p))));
      }
      if (!r->report.converged()) {
        // Results without attempts (older workers, setup failures) made one.
        std::string strategies;
        for (const NeighborAttempt& a : r->attempts) {
          strategies += (strategies.empty() ? "" : ", ") + a.strategy;
        }
        const int attempts = std::max<int>(1, r->attempts.size());
        const std::string last =
            r->attempts.empty() ? std::string() : " (" + r->attempts.back().strategy + ")";
        return absl::FailedPreconditionError(absl::StrFormat(
            "grid point %d (energy-to-go %.6g ft), %s: not converged after %d attempt%s%s; "
            "last attempt%s: %s after %d iterations, residual %.3e, worst node %d: %s",
            k, nominal.grid[k].energy_to_go_ft, PerturbationName(static_cast<Perturbation>(p)),
            attempts, attempts == 1 ? "" : "s", strategies.empty() ? "" : " (" + strategies + ")",
            last, TerminationName(r->report.termination), r->report.iterations,
            r->report.residual_norm, r->report.worst_node, r->report.message));
      }
    }
    GridPoint g = nominal.grid[k];
    const double c0 = by_point[k][0]->cl0;
    const double ph = by_point[k][1]->cl0, mh = by_point[k][2]->cl0;
    const double pg = by_point[k][3]->cl0, mg = by_point[k][4]->cl0;
    g.cl = c0;
    g.dcl_dh_per_ft = (ph - mh) / (2.0 * options.delta_h_ft);
    g.dcl_dgamma_per_rad = (pg - mg) / (2.0 * options.delta_gamma_rad);
    g.agreement_digits_h = Digits((ph - c0) / options.delta_h_ft, (c0 - mh) / options.delta_h_ft);
    g.agreement_digits_gamma =
        Digits((pg - c0) / options.delta_gamma_rad, (c0 - mg) / options.delta_gamma_rad);
    g.exact_dcl_dh_per_ft = by_point[k][0]->exact_dcl_dh_per_ft;
    g.exact_dcl_dgamma_per_rad = by_point[k][0]->exact_dcl_dgamma_per_rad;
    points.push_back(g);
  }
  nlohmann::json meta;
  meta["aircraft"] = {{"name", aircraft.name()},
                      {"json", aircraft.document().json},
                      {"files", aircraft.document().files}};
  meta["options"] = ToJson(options);
  meta["liftoff_energy_ft"] = nominal.liftoff_energy_ft;
  meta["final_time_s"] = nominal.final_time_s;
  meta["final_load_factor"] = nominal.final_load_factor;
  meta["range_ft"] = nominal.range_ft;
  meta["hamiltonian_drift"] = nominal.hamiltonian_drift;
  meta["table_end"] = {{"energy_to_go_ft", nominal.table_end_energy_to_go_ft},
                       {"reason", nominal.table_end_reason}};
  // The grid rule, the splines' variable and the interpolation error of these
  // splines at the check points.
  {
    auto grid_record = RecordForTable(nominal.energy_grid, points);
    if (!grid_record.ok()) return grid_record.status();
    meta["energy_grid"] = *grid_record;
  }
  meta["system"] = SystemName(nominal.system);
  meta["variable_mass"] = nominal.variable_mass();
  meta["initial_weight_lbf"] = nominal.initial_weight_lbf;
  meta["final_weight_lbf"] = nominal.final_weight_lbf;
  if (nominal.variable_mass()) {
    // The nominal's weight at each gain point (the weight the gains are for).
    std::vector<double> w;
    for (const Eigen::VectorXd& y : nominal.grid_states) w.push_back(y[kMassWeight]);
    meta["gain_point_weight_lbf"] = w;
    // The exact weight gain at each gain point (implicit-function theorem on
    // the centre task, like exact_dcl_dh_per_ft): for a weight off the
    // nominal's, dC_L = dC_L/dW (W - W*).
    std::vector<double> gw;
    for (int k = 0; k < n; ++k) gw.push_back(by_point[k][0]->exact_dcl_dw_per_lbf);
    meta["gain_point_exact_dcl_dw_per_lbf"] = gw;
  }
  meta["nominal"] = {{"solution", ToJson(nominal.solution)},
                     {"solves", nominal.statistics.solves},
                     {"wall_s", nominal.statistics.wall_s},
                     {"reused_from", nominal.reused_from}};
  meta["solves"] = {{"count", static_cast<int>(iterations.size())},
                    {"newton_iterations_median", Median(iterations)},
                    {"wall_s", wall},
                    {"neighbor_tasks", static_cast<int>(results.size())}};
  // Points whose one-sided quotients agree to < 2 digits (issue 19; absent: none).
  if (nlohmann::json low = LowAgreementPoints(points); !low.is_null()) meta["low_agreement"] = low;
  return GainTable::Create(nominal.dash, std::move(points), std::move(meta));
}

}  // namespace gtgen::core

namespace gtgen::core {

namespace {

// Worst agreement digits of the one-sided quotients over both lift
// components of one perturbation (NaN: both zero by symmetry).
double WorstDigits(const std::array<double, 2>& plus, const std::array<double, 2>& centre,
                   const std::array<double, 2>& minus, double delta) {
  double worst = std::numeric_limits<double>::quiet_NaN();
  for (int c = 0; c < 2; ++c) {
    const double qp = (plus[c] - centre[c]) / delta, qm = (centre[c] - minus[c]) / delta;
    if (qp == 0.0 && qm == 0.0) continue;
    // A gain zero by symmetry has equal and opposite one-sided quotients
    // (an even function of the perturbation): not applicable.
    if (qp == -qm) continue;
    const double d = Digits(qp, qm);
    worst = std::isnan(worst) ? d : std::min(worst, d);
  }
  return worst;
}

std::string Diagnostics(const NeighborResult& r) {
  return absl::StrFormat("%s after %d iterations, residual %.3e, worst node %d: %s",
                         TerminationName(r.report.termination), r.report.iterations,
                         r.report.residual_norm, r.report.worst_node, r.report.message);
}

// The lattice's share of the job's statistics: fraction of the unclipped
// points whose quotients agree to >= 4 digits per perturbation, and whose
// central quotients agree with the exact gains to >= 6 digits per gain.
nlohmann::json AgreementSummary(const std::vector<LatticePoint>& points) {
  nlohmann::json out;
  const char* per[3] = {"h", "gamma", "psi"};
  for (int k = 0; k < 3; ++k) {
    int n = 0, ok = 0;
    for (const LatticePoint& p : points) {
      const double d = k == 0 ? p.agreement_digits_h
                              : (k == 1 ? p.agreement_digits_gamma : p.agreement_digits_psi);
      if (std::isnan(d)) continue;
      ++n;
      if (d >= 4.0) ++ok;
    }
    out[std::string("quotients_4_digits_") + per[k]] = {{"points", n}, {"fraction", n ? 1.0 * ok / n : 0.0}};
  }
  for (int g = 0; g < 6; ++g) {
    int n = 0, ok = 0;
    for (const LatticePoint& p : points) {
      const double q = p.values[kLatDuvDh + g], e = p.values[kLatExactDuvDh + g];
      if (q == 0.0 && e == 0.0) continue;
      ++n;
      if (Digits(q, e) >= 6.0) ++ok;
    }
    out[std::string("exact_6_digits_") + LatticeFunctionName(kLatDuvDh + g)] = {
        {"points", n}, {"fraction", n ? 1.0 * ok / n : 0.0}};
  }
  // The same against the size of the perturbation's gain vector
  // |d(u_v, u_h)/dx| (DESIGN-3D.md: a gain small by symmetry is judged by its
  // size against the others and the noise floor, not by its relative digits).
  for (int k = 0; k < 3; ++k) {
    int n = 0, ok = 0;
    for (const LatticePoint& p : points) {
      const double ev = p.values[kLatExactDuvDh + k], eh = p.values[kLatExactDuhDh + k];
      const double size = std::hypot(ev, eh);
      if (size == 0.0) continue;
      const double err = std::max(std::abs(p.values[kLatDuvDh + k] - ev),
                                  std::abs(p.values[kLatDuhDh + k] - eh));
      ++n;
      if (err == 0.0 || -std::log10(err / size) >= 6.0) ++ok;
    }
    out[std::string("exact_6_digits_of_gain_vector_") + per[k]] = {
        {"points", n}, {"fraction", n ? 1.0 * ok / n : 0.0}};
  }
  return out;
}

}  // namespace

absl::StatusOr<GainTable> ReduceToLatticeTable(const Aircraft& aircraft,
                                               const ProblemOptions& options,
                                               const NominalResult& nominal,
                                               const std::vector<NeighborResult>& results,
                                               const std::vector<HeadingChainResult>& chains) {
  const int ng = static_cast<int>(nominal.grid.size());
  const int nh = static_cast<int>(options.heading_to_go_deg.size());
  std::vector<NeighborResult> symmetric;
  // by (grid, heading, perturbation)
  std::map<std::tuple<int, int, int>, const NeighborResult*> lattice;
  for (const NeighborResult& r : results) {
    const int p = static_cast<int>(r.task.perturbation);
    if (r.system != SystemKind::kTurning) {
      symmetric.push_back(r);
      continue;
    }
    if (r.task.grid_index < 0 || r.task.grid_index >= ng || r.task.heading_index < 0 ||
        r.task.heading_index >= nh || p < 1 || p > static_cast<int>(Perturbation::kMinusPsi)) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "3-D task result for grid point %d, heading %d, %s is outside the plan",
          r.task.grid_index, r.task.heading_index, PerturbationName(r.task.perturbation)));
    }
    lattice[{r.task.grid_index, r.task.heading_index, p}] = &r;
  }
  auto table = ReduceToGainTable(aircraft, options, nominal, symmetric);
  if (!table.ok()) return table.status();
  std::vector<const HeadingChainResult*> chain_of(ng, nullptr);
  for (const HeadingChainResult& c : chains) {
    if (c.grid_index < 0 || c.grid_index >= ng || static_cast<int>(c.members.size()) != nh) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "heading chain of grid point %d with %d members is outside the plan (%d grid points, "
          "%d headings)", c.grid_index, c.members.size(), ng, nh));
    }
    chain_of[c.grid_index] = &c;
  }
  std::vector<LatticePoint> points;
  nlohmann::json clipped = nlohmann::json::array(), failed = nlohmann::json::array();
  std::vector<double> psi_max(ng, 0.0);
  std::vector<std::string> psi_max_reason(ng);
  int chain_solves = 0, lattice_solves = 0;
  double max_drift = 0.0;  // of H along the converged members
  double chain_wall = 0.0, lattice_wall = 0.0;
  auto result = [&](int i, int j, Perturbation p) -> const NeighborResult* {
    auto it = lattice.find({i, j, static_cast<int>(p)});
    return it == lattice.end() ? nullptr : it->second;
  };
  for (const auto& [key, r] : lattice) {
    ++lattice_solves;
    lattice_wall += NeighborWallSeconds(*r);
  }
  for (int j = 0; j < nh; ++j) {
    for (int i = 0; i < ng; ++i) {
      const HeadingChainResult* chain = chain_of[i];
      const GridPoint& g = table->points()[i];
      nlohmann::json where = {{"grid_index", i},
                              {"heading_index", j},
                              {"energy_to_go_ft", g.energy_to_go_ft},
                              {"heading_to_go_deg", options.heading_to_go_deg[j]}};
      if (chain == nullptr) {
        where["diagnostics"] = "no heading chain result";
        failed.push_back(where);
        continue;
      }
      if (j == 0) {
        psi_max[i] = chain->psi_max_deg;
        psi_max_reason[i] = chain->psi_max_reason;
        chain_solves += chain->solves;
        chain_wall += chain->wall_s;
      }
      const HeadingMember& m = chain->members[j];
      if (m.converged) max_drift = std::max(max_drift, m.hamiltonian_drift);
      if (m.clipped) {
        where["reason"] = m.note;
        clipped.push_back(where);
        continue;
      }
      if (!m.converged) {
        where["diagnostics"] = absl::StrFormat("centre: %s; %s", m.note, DescribeSolve(m.report));
        failed.push_back(where);
        continue;
      }
      std::vector<Perturbation> needed = {Perturbation::kPlusPsi, Perturbation::kMinusPsi};
      if (j > 0) {
        needed.insert(needed.begin(), {Perturbation::kPlusH, Perturbation::kMinusH,
                                       Perturbation::kPlusGamma, Perturbation::kMinusGamma});
      }
      std::string missing;
      for (Perturbation p : needed) {
        const NeighborResult* r = result(i, j, p);
        if (r == nullptr) {
          missing = absl::StrFormat("%s: no result", PerturbationName(p));
        } else if (!r->report.converged()) {
          missing = absl::StrFormat("%s: not converged after %d attempt(s): %s",
                                    PerturbationName(p), r->attempts.size(), Diagnostics(*r));
        }
        if (!missing.empty()) break;
      }
      if (!missing.empty()) {
        where["diagnostics"] = missing;
        failed.push_back(where);
        continue;
      }
      auto lift = [&](Perturbation p) {
        const NeighborResult* r = result(i, j, p);
        return std::array<double, 2>{r->u_v0, r->u_h0};
      };
      LatticePoint lp;
      lp.grid_index = i;
      lp.heading_index = j;
      lp.heading_to_go_deg = options.heading_to_go_deg[j];
      lp.energy_ft = g.energy_ft;
      lp.energy_to_go_ft = g.energy_to_go_ft;
      lp.time_s = g.time_s;
      auto& v = lp.values;
      // The member's start (the start rule's altitude; h*(e) under
      // symmetric_nominal and at heading 0).
      v[kLatH] = j > 0 && options.start_rule == StartRule::kEnergyTurn &&
                         std::isfinite(m.start_altitude_ft)
                     ? m.start_altitude_ft
                     : g.h_ft;
      v[kLatGamma] = g.gamma_rad;
      const std::array<double, 2> pp = lift(Perturbation::kPlusPsi),
                                  mp = lift(Perturbation::kMinusPsi);
      const double dpsi = options.delta_psi_rad;
      std::array<double, 2> centre;
      if (j == 0) {
        // The symmetric table's values, and the lateral gains of the 3-D solves.
        centre = {g.cl, 0.0};
        v[kLatDuvDh] = g.dcl_dh_per_ft;
        v[kLatDuvDgamma] = g.dcl_dgamma_per_rad;
        v[kLatDuhDh] = 0.0;
        v[kLatDuhDgamma] = 0.0;
        lp.agreement_digits_h = g.agreement_digits_h;
        lp.agreement_digits_gamma = g.agreement_digits_gamma;
        v[kLatExactDuvDh] = g.exact_dcl_dh_per_ft;
        v[kLatExactDuvDgamma] = g.exact_dcl_dgamma_per_rad;
        v[kLatExactDuhDh] = m.exact_lift_gains(1, 0);
        v[kLatExactDuhDgamma] = m.exact_lift_gains(1, 1);
      } else {
        centre = {m.u_v, m.u_h};
        const std::array<double, 2> ph = lift(Perturbation::kPlusH),
                                    mh = lift(Perturbation::kMinusH),
                                    pg = lift(Perturbation::kPlusGamma),
                                    mg = lift(Perturbation::kMinusGamma);
        const double dh = options.delta_h_ft, dg = options.delta_gamma_rad;
        v[kLatDuvDh] = (ph[0] - mh[0]) / (2.0 * dh);
        v[kLatDuhDh] = (ph[1] - mh[1]) / (2.0 * dh);
        v[kLatDuvDgamma] = (pg[0] - mg[0]) / (2.0 * dg);
        v[kLatDuhDgamma] = (pg[1] - mg[1]) / (2.0 * dg);
        lp.agreement_digits_h = WorstDigits(ph, centre, mh, dh);
        lp.agreement_digits_gamma = WorstDigits(pg, centre, mg, dg);
        v[kLatExactDuvDh] = m.exact_lift_gains(0, 0);
        v[kLatExactDuvDgamma] = m.exact_lift_gains(0, 1);
        v[kLatExactDuhDh] = m.exact_lift_gains(1, 0);
        v[kLatExactDuhDgamma] = m.exact_lift_gains(1, 1);
      }
      v[kLatUv] = centre[0];
      v[kLatUh] = centre[1];
      v[kLatDuvDpsi] = (pp[0] - mp[0]) / (2.0 * dpsi);
      v[kLatDuhDpsi] = (pp[1] - mp[1]) / (2.0 * dpsi);
      // At psi = 0 the centre's u_h is 0 and u_h(+-dpsi) odd: the 3-D
      // member's own u_v (the embedded nominal's) is the centre of the psi
      // quotients there.
      std::array<double, 2> psi_centre = centre;
      if (j == 0) psi_centre = {m.u_v, m.u_h};
      lp.agreement_digits_psi = WorstDigits(pp, psi_centre, mp, dpsi);
      v[kLatExactDuvDpsi] = m.exact_lift_gains(0, 2);
      v[kLatExactDuhDpsi] = m.exact_lift_gains(1, 2);
      points.push_back(lp);
    }
  }
  nlohmann::json meta = table->metadata();
  nlohmann::json lat = {
      {"headings_deg", options.heading_to_go_deg},
      {"start_rule", StartRuleName(options.start_rule)},
      {"delta_psi_rad", options.delta_psi_rad},
      {"psi_max_deg", psi_max},
      {"psi_max_reason", psi_max_reason},
      {"points", {{"lattice", ng * nh},
                  {"converged", points.size()},
                  {"clipped", clipped.size()},
                  {"failed", failed.size()}}},
      {"clipped", clipped},
      {"failed", failed},
      {"agreement", AgreementSummary(points)},
      {"max_hamiltonian_drift", max_drift},
      {"chains", {{"solves", chain_solves}, {"wall_s", chain_wall}}},
      {"neighbor_solves", {{"count", lattice_solves}, {"wall_s", lattice_wall}}}};
  if (nlohmann::json low = LowAgreementPoints(points); !low.is_null()) lat["low_agreement"] = low;
  meta["lattice"] = lat;
  meta["solves"]["wall_s"] = meta["solves"]["wall_s"].get<double>() + chain_wall + lattice_wall;
  meta["solves"]["lattice_tasks"] = lattice_solves + static_cast<int>(chains.size());
  std::vector<GridPoint> sym_points = table->points();
  return GainTable::CreateWithLattice(table->dash(), std::move(sym_points), std::move(meta),
                                      std::move(points));
}

}  // namespace gtgen::core
