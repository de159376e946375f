// gtgen climb: the minimum-time climb (Bryson's F-4 problem by default) by
// indirect multiple shooting with free final time (core/climb.h).
#include <iostream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/commands.h"
#include "client/flags.h"
#include "core/aircraft.h"
#include "core/climb.h"
#include "core/result_json.h"
#include "core/units.h"

namespace gtgen::client {

int RunClimb(const std::vector<std::string>& args) {
  auto flags = Flags::Parse(args,
                            {"aircraft", "nodes", "rtol", "initial-altitude", "initial-speed",
                             "initial-weight", "final-altitude", "final-speed", "path-every"},
                            {"min-time", "json", "constant-mass", "no-terrain-arc"});
  if (!flags.ok()) return Fail(flags.status());
  if (!flags->Has("min-time")) {
    return Fail(absl::InvalidArgumentError(
        "--min-time: required (the minimum-time climb is the only climb problem so far)"));
  }
  auto aircraft = core::Aircraft::Load(flags->Get("aircraft").value_or("f4"));
  if (!aircraft.ok()) return Fail(aircraft.status());
  core::ClimbProblem p = core::BrysonMinTimeClimb();
  p.initial_weight_lbf = aircraft->weight_lbf();
  struct DoubleFlag {
    const char* name;
    double* field;
  };
  for (const DoubleFlag& f : {DoubleFlag{"initial-altitude", &p.initial_altitude_ft},
                              DoubleFlag{"initial-speed", &p.initial_speed_ft_s},
                              DoubleFlag{"initial-weight", &p.initial_weight_lbf},
                              DoubleFlag{"final-altitude", &p.final_altitude_ft},
                              DoubleFlag{"final-speed", &p.final_speed_ft_s}}) {
    auto v = flags->GetDouble(f.name, *f.field);
    if (!v.ok()) return Fail(v.status());
    *f.field = *v;
  }
  p.variable_mass = !flags->Has("constant-mass");
  p.terrain_arc = !flags->Has("no-terrain-arc");
  core::ClimbOptions o;
  auto nodes = flags->GetInt("nodes", o.nodes);
  if (!nodes.ok()) return Fail(nodes.status());
  o.nodes = *nodes;
  auto rtol = flags->GetDouble("rtol", o.rtol);
  if (!rtol.ok()) return Fail(rtol.status());
  if (!(*rtol >= 1e-14 && *rtol <= 1e-6)) {
    return Fail(absl::InvalidArgumentError(
        absl::StrCat("--rtol = ", *flags->Get("rtol"), ": must be in [1e-14, 1e-6]")));
  }
  o.rtol = *rtol;
  auto every = flags->GetInt("path-every", 1);
  if (!every.ok()) return Fail(every.status());
  if (*every < 1) return Fail(absl::InvalidArgumentError("--path-every: must be >= 1"));

  auto r = core::SolveMinTimeClimb(*aircraft, p, o);
  if (!r.ok()) return Fail(r.status());
  nlohmann::json j;
  j["aircraft"] = aircraft->name();
  j["problem"] = {{"initial_altitude_ft", p.initial_altitude_ft},
                  {"initial_speed_ft_s", p.initial_speed_ft_s},
                  {"initial_path_angle_rad", p.initial_path_angle_rad},
                  {"initial_weight_lbf", p.initial_weight_lbf},
                  {"final_altitude_ft", p.final_altitude_ft},
                  {"final_speed_ft_s", p.final_speed_ft_s},
                  {"final_path_angle_rad", p.final_path_angle_rad},
                  {"variable_mass", p.variable_mass},
                  {"terrain_arc", p.terrain_arc},
                  {"model", "point mass, flat earth, g 32.174 ft/s^2, thrust along the path, "
                            "C_L bounded by C_Lmax, US 1976 atmosphere, no Mach fairing"}};
  j["converged"] = r->converged;
  j["message"] = r->message;
  j["final_time_s"] = r->final_time_s;
  j["terrain_run_s"] = r->terrain_run_s;
  j["final_weight_lbf"] = r->final_weight_lbf;
  j["fuel_used_lbf"] = p.initial_weight_lbf - r->final_weight_lbf;
  j["energy_state_time_s"] = r->energy_state_time_s;
  j["guess_time_s"] = r->guess_time_s;
  // A stage's shooting solve: the report of the tables' documents
  // (core/result_json.h) and the line search's record.
  auto report_json = [](const core::SolveReport& report) {
    nlohmann::json out = core::ToJson(report);
    out["worst_residual"] = report.worst_residual;
    out["damping_history"] = report.damping_history;
    out["step_history"] = report.step_history;
    out["rejected_trials"] = report.rejected_trials;
    return out;
  };
  nlohmann::json stages = nlohmann::json::array();
  for (const core::ClimbStage& st : r->stages) {
    stages.push_back({{"name", st.name},
                      {"iterations", st.iterations},
                      {"residual_norm", st.residual_norm},
                      {"converged", st.converged},
                      {"note", st.note},
                      {"report", report_json(st.report)}});
  }
  nlohmann::json effects = nlohmann::json::array();
  for (const auto& [name, dt] : r->model_effects) {
    effects.push_back({{"variant", name}, {"delta_final_time_s", dt}});
  }
  j["model_effects_first_order"] = effects;
  j["sensitivities"] = {{"dtf_dv0_s_per_ft_s", r->initial_lambda_speed},
                        {"dtf_dw0_s_per_lbf", r->initial_lambda_weight}};
  j["checks"] = {{"hamiltonian_max_deviation", r->hamiltonian_max_deviation},
                 {"min_altitude_ft", r->min_altitude_ft},
                 {"max_altitude_ft", r->max_altitude_ft},
                 {"max_speed_ft_s", r->max_speed_ft_s},
                 {"max_mach", r->max_mach},
                 {"min_cl", r->min_cl},
                 {"max_cl", r->max_cl}};
  j["solve"] = {{"nodes", o.nodes},
                {"stages", stages},
                {"rtol", o.rtol},
                {"tolerance", o.tolerance},
                {"iterations", r->iterations},
                {"residual_norm", r->residual_norm},
                {"residual_history", r->residual_history},
                {"worst_residual", r->worst_residual},
                {"rhs_evaluations", r->rhs_evaluations},
                {"jacobian_evaluations", r->jacobian_evaluations},
                {"integration_steps", r->integration_steps},
                {"wall_s", r->wall_s},
                {"report", report_json(r->report)}};
  nlohmann::json path = nlohmann::json::array();
  for (size_t i = 0; i < r->path.size(); ++i) {
    if (i % *every != 0 && i + 1 != r->path.size()) continue;
    const core::ClimbSample& s = r->path[i];
    path.push_back({{"t_s", s.time_s},
                    {"h_ft", s.altitude_ft},
                    {"v_ft_s", s.speed_ft_s},
                    {"gamma_rad", s.path_angle_rad},
                    {"w_lbf", s.weight_lbf},
                    {"mach", s.mach},
                    {"cl", s.cl},
                    {"load_factor", s.load_factor}});
  }
  j["path"] = path;
  if (flags->Has("json")) {
    std::cout << j.dump(1) << "\n";
  } else {
    std::cout << absl::StrFormat(
        "%s: minimum-time climb %s\n  final time %.4f s (level run %.2f s; energy-state "
        "approximation %.1f s)\n  fuel %.1f lb; max Mach %.3f; altitude %.0f..%.0f ft; |H + 1| <= %.2g\n  "
        "%d iterations, residual %.2g, %.2f s\n",
        aircraft->name(), r->message, r->final_time_s, r->terrain_run_s, r->energy_state_time_s,
        p.initial_weight_lbf - r->final_weight_lbf, r->max_mach, r->min_altitude_ft,
        r->max_altitude_ft, r->hamiltonian_max_deviation, r->iterations, r->residual_norm,
        r->wall_s);
    for (const auto& [name, dt] : r->model_effects) {
      std::cout << absl::StrFormat("  first-order effect on t_f: %+.3f s  %s\n", dt, name);
    }
  }
  return r->converged ? 0 : 3;
}

}  // namespace gtgen::client
