#include "core/energy_grid.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_format.h"
#include "core/dynamics.h"
#include "core/system.h"

namespace gtgen::core {

namespace {

// The table end: energy-to-go is a valid index while energy rises and stays
// below E_d; the table ends kTableEndMarginS before that limit (report §2.8.2
// ended at the start of its last panel, 12 s before t_f), at most at
// kMinEnergyToGoFt. Returns the index of the last monotone sample.
template <class Vec>
size_t MonotoneEnd(const std::vector<std::pair<double, Vec>>& samples, double dash_energy_ft) {
  for (size_t k = 1; k < samples.size(); ++k) {
    if (!(samples[k].second[kEnergy] > samples[k - 1].second[kEnergy]) ||
        samples[k].second[kEnergy] >= dash_energy_ft) {
      return k - 1;
    }
  }
  return samples.size() - 1;
}

}  // namespace

template <class System>
absl::StatusOr<EnergyGrid> PlaceEnergyGrid(
    const System& sys, ShootingSolverT<System>& solver,
    const ShootingSolutionT<System::kDim>& solution,
    const std::vector<typename ShootingSolverT<System>::Mat>& transitions,
    const std::vector<std::pair<double, typename ShootingSolverT<System>::Vec>>& samples,
    const Eigen::Matrix<double, System::kStates, 1>& x0, double liftoff_energy_ft,
    double dash_energy_ft, const ProblemOptions& options) {
  using Vec = typename ShootingSolverT<System>::Vec;
  EnergyGrid out;
  const size_t mono_end = MonotoneEnd(samples, dash_energy_ft);
  const double t_limit = samples[mono_end].first;
  if (mono_end + 1 < samples.size()) {
    out.table_end_reason = samples[mono_end + 1].second[kEnergy] >= dash_energy_ft
                               ? absl::StrFormat("energy reaches E_d at t = %.3f s (overshoot)",
                                                 t_limit)
                               : absl::StrFormat("energy stops rising at t = %.3f s", t_limit);
  } else {
    out.table_end_reason = "energy rises monotonically to the final time";
  }
  double t_end = std::max(0.0, t_limit - kTableEndMarginS);
  auto y_end = solver.StateAt(solution, t_end);
  if (!y_end.ok()) return y_end.status();
  const double e_d = dash_energy_ft;
  const double delta_max = e_d - liftoff_energy_ft;
  double delta_min = e_d - (*y_end)[kEnergy];
  if (delta_min < kMinEnergyToGoFt) {
    delta_min = kMinEnergyToGoFt;
    out.table_end_reason += absl::StrFormat("; table ends at energy-to-go %.3g ft", delta_min);
  } else {
    out.table_end_reason += absl::StrFormat("; table ends %.1f s earlier, t = %.3f s",
                                            kTableEndMarginS, t_end);
  }
  if (!(delta_min > 0.0) || !(delta_min < delta_max)) {
    return absl::InternalError(absl::StrFormat(
        "nominal: no valid energy-to-go range (end %.6g ft, start %.6g ft): %s", delta_min,
        delta_max, out.table_end_reason));
  }
  out.table_end_energy_to_go_ft = delta_min;
  if (options.grid_points == 0) {  // error-controlled (grid_refinement.h)
    std::vector<Vec> states;
    if (absl::Status st = ChooseRefinedGrid(
            sys, solution, x0, transitions, solver.options(), samples, mono_end, e_d, delta_min,
            delta_max, options.table_tolerance, options.max_grid_points, &out.points, &states,
            &out.report);
        !st.ok()) {
      return st;
    }
    out.states = ConvertAll<Eigen::VectorXd>(states);
    return out;
  }
  out.report.points = options.grid_points;
  // Grid uniform in ln(energy-to-go); times by Newton on E(t) = E_k.
  const int n = options.grid_points;
  double t_prev = 0.0;
  size_t k_sample = 0;
  for (int k = 0; k < n; ++k) {
    const double s = std::log(delta_max) + (std::log(delta_min) - std::log(delta_max)) * k / (n - 1);
    const double e_k = (k == 0) ? liftoff_energy_ft : e_d - std::exp(s);
    double t = (k == 0) ? 0.0 : t_prev;
    Vec y = solution.nodes[0];
    y.template head<System::kStates>() = x0;
    if (k > 0) {
      while (k_sample + 1 <= mono_end && samples[k_sample + 1].second[kEnergy] < e_k) ++k_sample;
      // Linear guess inside the bracketing step, then Newton with E' = V (T - D)/W.
      const auto& a = samples[k_sample];
      const auto& b = samples[std::min(k_sample + 1, mono_end)];
      t = a.first;
      if (b.second[kEnergy] > a.second[kEnergy]) {
        t += (b.first - a.first) * (e_k - a.second[kEnergy]) /
             (b.second[kEnergy] - a.second[kEnergy]);
      }
      for (int it = 0; it < kGridTimeNewtonIterations; ++it) {
        auto yt = solver.StateAt(solution, t);
        if (!yt.ok()) return yt.status();
        y = *yt;
        const double edot = sys.Rhs(y)[kEnergy];
        const double dt = (e_k - y[kEnergy]) / edot;
        t += dt;
        if (std::abs(dt) < kGridTimeRelTol * std::max(1.0, t)) {
          auto yf = solver.StateAt(solution, t);
          if (!yf.ok()) return yf.status();
          y = *yf;
          break;
        }
      }
    }
    t_prev = t;
    GridPoint g;
    g.index = k;
    g.energy_ft = y[kEnergy];
    g.energy_to_go_ft = e_d - y[kEnergy];
    g.time_s = t;
    g.h_ft = y[kAltitude];
    g.gamma_rad = y[kPathAngle];
    g.cl = sys.Cl(y);
    out.points.push_back(g);
    out.states.emplace_back(y);
  }
  return out;
}

#define GTGEN_INSTANTIATE_ENERGY_GRID(System)                                               \
  template absl::StatusOr<EnergyGrid> PlaceEnergyGrid<System>(                              \
      const System&, ShootingSolverT<System>&, const ShootingSolutionT<System::kDim>&,      \
      const std::vector<typename ShootingSolverT<System>::Mat>&,                            \
      const std::vector<std::pair<double, typename ShootingSolverT<System>::Vec>>&,         \
      const Eigen::Matrix<double, System::kStates, 1>&, double, double, const ProblemOptions&);
GTGEN_INSTANTIATE_ENERGY_GRID(StateEulerSystem)
GTGEN_INSTANTIATE_ENERGY_GRID(VariableMassSystem)
#undef GTGEN_INSTANTIATE_ENERGY_GRID

}  // namespace gtgen::core
