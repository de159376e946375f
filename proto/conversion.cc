#include "proto/conversion.h"

#include <cmath>
#include <utility>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "core/neighbor_solve.h"
#include "core/result_json.h"

namespace gtgen::proto {

grpc::Status ToGrpcStatus(const absl::Status& status) {
  if (status.ok()) return grpc::Status::OK;
  return grpc::Status(static_cast<grpc::StatusCode>(status.code()), std::string(status.message()));
}

absl::Status FromGrpcStatus(const grpc::Status& status) {
  if (status.ok()) return absl::OkStatus();
  return absl::Status(static_cast<absl::StatusCode>(status.error_code()), status.error_message());
}

v1::ResultSummary ToResultSummary(const core::NeighborResult& result) {
  v1::ResultSummary s;
  s.set_grid_index(result.task.grid_index);
  s.set_heading_index(result.task.heading_index);
  s.set_perturbation(core::PerturbationName(result.task.perturbation));
  s.set_converged(result.report.converged());
  s.set_termination(core::TerminationName(result.report.termination));
  s.set_iterations(result.report.iterations);
  s.set_residual_norm(result.report.residual_norm);
  s.set_solve_wall_s(core::NeighborWallSeconds(result));
  v1::ReductionFields* r = s.mutable_reduction();
  r->set_system(core::SystemName(result.system));
  r->set_cl0(result.cl0);
  r->set_u_v0(result.u_v0);
  r->set_u_h0(result.u_h0);
  r->set_exact_dcl_dh_per_ft(result.exact_dcl_dh_per_ft);
  r->set_exact_dcl_dgamma_per_rad(result.exact_dcl_dgamma_per_rad);
  r->set_exact_dcl_dw_per_lbf(result.exact_dcl_dw_per_lbf);
  return s;
}

std::optional<v1::ResultSummary> ResultSummaryOfDocument(const std::string& result_json) {
  const nlohmann::json j = nlohmann::json::parse(result_json, nullptr, /*allow_exceptions=*/false);
  if (!j.is_object() || !j.contains("system") || core::IsHeadingChainResult(j)) {
    return std::nullopt;
  }
  auto result = core::NeighborResultFromJson(j, std::nullopt);
  if (!result.ok()) return std::nullopt;
  return ToResultSummary(*result);
}

absl::StatusOr<core::NeighborResult> NeighborResultOfSummary(const v1::ResultSummary& summary) {
  if (!summary.has_reduction()) {
    return absl::InvalidArgumentError("summary.reduction: missing (the reduction's fields)");
  }
  const v1::ReductionFields& f = summary.reduction();
  core::NeighborResult r;
  r.task.grid_index = summary.grid_index();
  r.task.heading_index = summary.heading_index();
  const std::optional<core::Perturbation> perturbation =
      core::PerturbationFromName(summary.perturbation());
  if (!perturbation) {
    return absl::InvalidArgumentError(absl::StrCat("summary.perturbation: unknown perturbation '",
                                                   summary.perturbation().substr(0, 64), "'"));
  }
  r.task.perturbation = *perturbation;
  auto system = core::SystemKindFromName(f.system());
  if (!system.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("summary.reduction.system: unknown system '",
                                                   f.system().substr(0, 64), "'"));
  }
  r.system = *system;
  const std::optional<core::Termination> termination =
      core::TerminationFromName(summary.termination());
  if (!termination) {
    return absl::InvalidArgumentError(absl::StrCat("summary.termination: unknown termination '",
                                                   summary.termination().substr(0, 64), "'"));
  }
  r.report.termination = *termination;
  if (r.report.converged() != summary.converged()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "summary.converged=", summary.converged() ? "true" : "false", ", but summary.termination='",
        summary.termination(), "'"));
  }
  r.report.iterations = summary.iterations();
  r.report.residual_norm = summary.residual_norm();
  // The wall time of all attempts (core::NeighborWallSeconds of the result):
  // the same for this result, which has no attempts.
  r.wall_s = summary.solve_wall_s();
  r.report.wall_s = summary.solve_wall_s();
  if (!std::isfinite(r.wall_s) || r.wall_s < 0.0) {
    return absl::InvalidArgumentError(absl::StrCat(
        "summary.solve_wall_s=", r.wall_s, ": must be a finite time >= 0 s"));
  }
  const std::pair<const char*, double*> numbers[] = {
      {"residual_norm", &r.report.residual_norm},
      {"reduction.cl0", &r.cl0},
      {"reduction.u_v0", &r.u_v0},
      {"reduction.u_h0", &r.u_h0},
      {"reduction.exact_dcl_dh_per_ft", &r.exact_dcl_dh_per_ft},
      {"reduction.exact_dcl_dgamma_per_rad", &r.exact_dcl_dgamma_per_rad},
      {"reduction.exact_dcl_dw_per_lbf", &r.exact_dcl_dw_per_lbf}};
  r.cl0 = f.cl0();
  r.u_v0 = f.u_v0();
  r.u_h0 = f.u_h0();
  r.exact_dcl_dh_per_ft = f.exact_dcl_dh_per_ft();
  r.exact_dcl_dgamma_per_rad = f.exact_dcl_dgamma_per_rad();
  r.exact_dcl_dw_per_lbf = f.exact_dcl_dw_per_lbf();
  for (const auto& [name, value] : numbers) {
    if (!std::isfinite(*value)) {
      return absl::InvalidArgumentError(
          absl::StrCat("summary.", name, "=", *value, ": not a finite number"));
    }
  }
  return r;
}

core::ProblemOptions FromProto(const v1::ProblemOptions& options) {
  core::ProblemOptions o;
  if (options.has_final_time_s()) o.final_time_s = options.final_time_s();
  if (options.has_grid_points()) o.grid_points = options.grid_points();
  if (options.has_delta_h_ft()) o.delta_h_ft = options.delta_h_ft();
  if (options.has_delta_gamma_rad()) o.delta_gamma_rad = options.delta_gamma_rad();
  if (options.has_integration_rtol()) o.integration_rtol = options.integration_rtol();
  if (options.has_variable_mass()) o.variable_mass = options.variable_mass();
  if (options.has_reuse_nominal()) o.reuse_nominal = options.reuse_nominal();
  if (options.has_delta_psi_rad()) o.delta_psi_rad = options.delta_psi_rad();
  if (options.has_start_rule()) {
    // An unknown name leaves the default; the coordinator refuses it first
    // (ValidateSubmitOptions).
    auto rule = core::StartRuleFromName(options.start_rule());
    if (rule.ok()) o.start_rule = *rule;
  }
  if (options.has_max_grid_points()) o.max_grid_points = options.max_grid_points();
  if (options.has_table_tolerance()) {
    const v1::TableTolerance& t = options.table_tolerance();
    if (t.has_h_ft()) o.table_tolerance.h_ft = t.h_ft();
    if (t.has_gamma_rad()) o.table_tolerance.gamma_rad = t.gamma_rad();
    if (t.has_cl()) o.table_tolerance.cl = t.cl();
    if (t.has_gain_fraction()) o.table_tolerance.gain_fraction = t.gain_fraction();
  }
  if (options.heading_to_go_deg_size() > 0) {
    o.heading_to_go_deg.assign(options.heading_to_go_deg().begin(),
                               options.heading_to_go_deg().end());
  }
  return o;
}

v1::TableTolerance ToProto(const core::TableTolerance& tolerance) {
  v1::TableTolerance t;
  t.set_h_ft(tolerance.h_ft);
  t.set_gamma_rad(tolerance.gamma_rad);
  t.set_cl(tolerance.cl);
  t.set_gain_fraction(tolerance.gain_fraction);
  return t;
}

v1::ProblemOptions ToProto(const core::ProblemOptions& options) {
  v1::ProblemOptions o;
  o.set_final_time_s(options.final_time_s);
  o.set_grid_points(options.grid_points);
  o.set_delta_h_ft(options.delta_h_ft);
  o.set_delta_gamma_rad(options.delta_gamma_rad);
  o.set_integration_rtol(options.integration_rtol);
  o.set_variable_mass(options.variable_mass);
  o.set_reuse_nominal(options.reuse_nominal);
  o.set_max_grid_points(options.max_grid_points);
  *o.mutable_table_tolerance() = ToProto(options.table_tolerance);
  for (double h : options.heading_to_go_deg) o.add_heading_to_go_deg(h);
  if (options.heading_to_go_deg.size() > 1) {
    o.set_delta_psi_rad(options.delta_psi_rad);
    o.set_start_rule(core::StartRuleName(options.start_rule));
  }
  return o;
}

v1::GainPoint ToProto(const core::GainQuery& q) {
  v1::GainPoint p;
  p.set_energy_to_go_ft(q.energy_to_go_ft);
  p.set_heading_to_go_deg(q.heading_to_go_deg);
  p.set_energy_ft(q.energy_ft);
  p.set_h_ft(q.h_ft);
  p.set_gamma_rad(q.gamma_rad);
  p.set_cl(q.cl);
  p.set_dcl_dh_per_ft(q.dcl_dh_per_ft);
  p.set_dcl_dgamma_per_rad(q.dcl_dgamma_per_rad);
  p.set_agreement_digits_h(q.agreement_digits_h);
  p.set_agreement_digits_gamma(q.agreement_digits_gamma);
  p.set_exact_dcl_dh_per_ft(q.exact_dcl_dh_per_ft);
  p.set_exact_dcl_dgamma_per_rad(q.exact_dcl_dgamma_per_rad);
  if (q.lattice) {
    p.set_lattice(true);
    p.set_u_v(q.u_v);
    p.set_u_h(q.u_h);
    p.set_mu_rad(q.mu_rad);
    p.set_dcl_dpsi_per_rad(q.dcl_dpsi_per_rad);
    p.set_dmu_dh_rad_per_ft(q.dmu_dh_rad_per_ft);
    p.set_dmu_dgamma_rad_per_rad(q.dmu_dgamma_rad_per_rad);
    p.set_dmu_dpsi_rad_per_rad(q.dmu_dpsi_rad_per_rad);
    p.set_exact_dcl_dpsi_per_rad(q.exact_dcl_dpsi_per_rad);
    p.set_exact_dmu_dh_rad_per_ft(q.exact_dmu_dh_rad_per_ft);
    p.set_exact_dmu_dgamma_rad_per_rad(q.exact_dmu_dgamma_rad_per_rad);
    p.set_exact_dmu_dpsi_rad_per_rad(q.exact_dmu_dpsi_rad_per_rad);
    p.set_agreement_digits_psi(q.agreement_digits_psi);
  }
  return p;
}

core::AircraftDocument FromProto(const v1::AircraftDocument& document) {
  core::AircraftDocument d;
  d.json = document.aircraft_json();
  for (const auto& [name, text] : document.files()) d.files[name] = text;
  return d;
}

v1::AircraftDocument ToProto(const core::AircraftDocument& document) {
  v1::AircraftDocument d;
  d.set_aircraft_json(document.json);
  for (const auto& [name, text] : document.files) (*d.mutable_files())[name] = text;
  return d;
}

std::string JobStateName(v1::JobState state) {
  switch (state) {
    case v1::JOB_STATE_QUEUED: return "QUEUED";
    case v1::JOB_STATE_RUNNING: return "RUNNING";
    case v1::JOB_STATE_DONE: return "DONE";
    case v1::JOB_STATE_FAILED: return "FAILED";
    case v1::JOB_STATE_CANCELLED: return "CANCELLED";
    default: return "UNSPECIFIED";
  }
}

absl::StatusOr<v1::JobState> JobStateFromName(std::string_view name) {
  for (v1::JobState s : {v1::JOB_STATE_QUEUED, v1::JOB_STATE_RUNNING, v1::JOB_STATE_DONE,
                         v1::JOB_STATE_FAILED, v1::JOB_STATE_CANCELLED}) {
    if (JobStateName(s) == name) return s;
  }
  return absl::InvalidArgumentError(absl::StrCat("job state '", std::string(name), "': not a job state"));
}

bool IsTerminal(v1::JobState state) {
  return state == v1::JOB_STATE_DONE || state == v1::JOB_STATE_FAILED ||
         state == v1::JOB_STATE_CANCELLED;
}

}  // namespace gtgen::proto
