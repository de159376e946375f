#include "core/problem_options.h"

#include <cmath>

#include "absl/strings/str_format.h"
#include "core/final_time_bound.h"
#include "core/perturbation_checks.h"

namespace gtgen::core {

namespace {

absl::Status ValidateHeadings(const ProblemOptions& o) {
  const std::vector<double>& psi = o.heading_to_go_deg;
  if (psi.empty() || psi.size() > static_cast<size_t>(kMaxLatticeHeadings)) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "heading_to_go_deg: %d values; give 1 to %d (degrees, e.g. 0,15,30)", psi.size(),
        kMaxLatticeHeadings));
  }
  if (psi[0] != 0.0) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "heading_to_go_deg[0] = %g: the lattice starts at 0 deg (the symmetric table; negative "
        "headings are answered by mirror symmetry)", psi[0]));
  }
  for (size_t j = 1; j < psi.size(); ++j) {
    if (!std::isfinite(psi[j]) || !(psi[j] > psi[j - 1]) || !(psi[j] < kMaxHeadingToGoDeg)) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "heading_to_go_deg[%d] = %g: the headings must increase strictly and stay below %g deg",
          j, psi[j], kMaxHeadingToGoDeg));
    }
  }
  if (!std::isfinite(o.delta_psi_rad) || o.delta_psi_rad <= 0.0 || o.delta_psi_rad > 0.1) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "delta_psi_rad = %g: must be > 0 and <= 0.1 rad", o.delta_psi_rad));
  }
  if (psi.size() > 1 && o.variable_mass) {
    return absl::InvalidArgumentError(
        "heading_to_go_deg: a 3-D lattice has constant weight; it cannot be combined with "
        "variable_mass");
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status ValidateOptions(const ProblemOptions& o) {
  if (!std::isfinite(o.final_time_s) || o.final_time_s < 0.0) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "final_time_s = %g: must be > 0 (or omitted to choose it from the final load factor)",
        o.final_time_s));
  }
  if (o.grid_points < 0 || o.grid_points == 1 || o.grid_points > 2000) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "grid_points = %d: must be between 2 and 2000 (or 0: error-controlled grid)",
        o.grid_points));
  }
  if (o.max_grid_points < kInitialIntervals + 1 || o.max_grid_points > 2000) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "max_grid_points = %d: must be between %d and 2000", o.max_grid_points,
        kInitialIntervals + 1));
  }
  if (absl::Status st = ValidateTableTolerance(o.table_tolerance); !st.ok()) return st;
  if (!std::isfinite(o.delta_h_ft) || o.delta_h_ft <= 0.0 || o.delta_h_ft > 1000.0) {
    return absl::InvalidArgumentError(
        absl::StrFormat("delta_h_ft = %g: must be > 0 and <= 1000 ft", o.delta_h_ft));
  }
  if (!std::isfinite(o.delta_gamma_rad) || o.delta_gamma_rad <= 0.0 || o.delta_gamma_rad > 0.1) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "delta_gamma_rad = %g: must be > 0 and <= 0.1 rad", o.delta_gamma_rad));
  }
  if (!std::isfinite(o.integration_rtol) || o.integration_rtol < 1e-14 ||
      o.integration_rtol > 1e-6) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "integration_rtol = %g: must be in [1e-14, 1e-6]", o.integration_rtol));
  }
  if (absl::Status st = ValidateHeadings(o); !st.ok()) return st;
  return absl::OkStatus();
}

absl::Status ValidateOptionsFor(const Aircraft& aircraft, const ProblemOptions& options) {
  if (absl::Status st = ValidateOptions(options); !st.ok()) return st;
  if (absl::Status st = ValidateFinalTimeFor(aircraft, options); !st.ok()) return st;
  if (absl::Status st = ValidatePerturbationsFor(aircraft, options); !st.ok()) return st;
  if (options.variable_mass && !(aircraft.specific_impulse_s() > 0.0)) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "variable_mass: aircraft '%s' has no specific_impulse_s (needed for dW/dt = -T/Isp)",
        aircraft.name()));
  }
  return absl::OkStatus();
}

bool SameNominalProblem(const ProblemOptions& a, const ProblemOptions& b) {
  return a.integration_rtol == b.integration_rtol && a.final_time_s == b.final_time_s &&
         a.variable_mass == b.variable_mass;
}

std::string NominalProblemKey(const ProblemOptions& options) {
  // +0.0 for -0.0: they compare equal but print differently.
  return absl::StrFormat("integration_rtol=%a;final_time_s=%a;variable_mass=%d",
                         options.integration_rtol + 0.0, options.final_time_s + 0.0,
                         options.variable_mass ? 1 : 0);
}

const char* StartRuleName(StartRule rule) {
  return rule == StartRule::kEnergyTurn ? "energy_turn" : "symmetric_nominal";
}

absl::StatusOr<StartRule> StartRuleFromName(const std::string& name) {
  if (name == "symmetric_nominal") return StartRule::kSymmetricNominal;
  if (name == "energy_turn") return StartRule::kEnergyTurn;
  return absl::InvalidArgumentError(absl::StrFormat(
      "start_rule \"%s\": use symmetric_nominal or energy_turn",
      name.substr(0, 40)));
}

nlohmann::json ToJson(const ProblemOptions& o) {
  nlohmann::json j = {{"final_time_s", o.final_time_s},
          {"grid_points", o.grid_points},
          {"grid_rule", o.grid_points > 0 ? "fixed" : "tolerance"},
          {"table_tolerance", ToJson(o.table_tolerance)},
          {"max_grid_points", o.max_grid_points},
          {"delta_h_ft", o.delta_h_ft},
          {"delta_gamma_rad", o.delta_gamma_rad},
          {"integration_rtol", o.integration_rtol},
          {"heading_to_go_deg", o.heading_to_go_deg},
          {"variable_mass", o.variable_mass},
          {"reuse_nominal", o.reuse_nominal}};
  // Only a 3-D job has heading perturbations (symmetric documents unchanged).
  if (o.heading_to_go_deg.size() > 1) {
    j["delta_psi_rad"] = o.delta_psi_rad;
    j["start_rule"] = StartRuleName(o.start_rule);
  }
  return j;
}

absl::StatusOr<ProblemOptions> ProblemOptionsFromJson(const nlohmann::json& j) {
  try {
    ProblemOptions o;  // each absent field keeps its default
    o.final_time_s = j.value("final_time_s", o.final_time_s);
    o.grid_points = j.value("grid_points", kLegacyGridPoints);
    if (j.contains("table_tolerance")) {
      auto tol = TableToleranceFromJson(j.at("table_tolerance"));
      if (!tol.ok()) return tol.status();
      o.table_tolerance = *tol;
    }
    o.max_grid_points = j.value("max_grid_points", o.max_grid_points);
    o.delta_h_ft = j.value("delta_h_ft", o.delta_h_ft);
    o.delta_gamma_rad = j.value("delta_gamma_rad", o.delta_gamma_rad);
    o.integration_rtol = j.value("integration_rtol", o.integration_rtol);
    o.heading_to_go_deg = j.value("heading_to_go_deg", o.heading_to_go_deg);
    o.delta_psi_rad = j.value("delta_psi_rad", o.delta_psi_rad);
    if (j.contains("start_rule")) {
      auto rule = StartRuleFromName(j.at("start_rule").get<std::string>());
      if (!rule.ok()) return rule.status();
      o.start_rule = *rule;
    }
    o.variable_mass = j.value("variable_mass", o.variable_mass);
    o.reuse_nominal = j.value("reuse_nominal", o.reuse_nominal);
    if (absl::Status st = ValidateOptions(o); !st.ok()) return st;
    return o;
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(absl::StrFormat("options: %s", e.what()));
  }
}

}  // namespace gtgen::core
