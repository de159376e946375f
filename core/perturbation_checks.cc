#include "core/perturbation_checks.h"

#include <cmath>

#include "absl/strings/str_format.h"
#include "core/envelope.h"
#include "core/nominal.h"
#include "core/shooting.h"

namespace gtgen::core {
namespace {

double FloorOf(double scale) {
  return std::pow(10.0, kMinAgreementDigits) * kChordRtol * scale;
}

absl::Status CheckFloor(const char* field, const char* unit, double value, double floor,
                        double scale, const char* scale_unit) {
  if (value >= floor) return absl::OkStatus();
  return absl::InvalidArgumentError(absl::StrFormat(
      "%s = %g %s: below the noise floor %.3g %s (10^%g x the neighbor solves' rtol %g x the "
      "state's scale %.6g %s: a smaller step's quotient would be the solves' noise, with fewer "
      "than %g digits)",
      field, value, unit, floor, unit, kMinAgreementDigits, kChordRtol, scale, scale_unit,
      kMinAgreementDigits));
}

void Flag(nlohmann::json* list, const nlohmann::json& where, const char* perturbation,
          double digits) {
  if (std::isnan(digits) || digits >= kMinAgreementDigits) return;
  nlohmann::json p = where;
  p["perturbation"] = perturbation;
  p["digits"] = digits;
  list->push_back(std::move(p));
}

nlohmann::json Summary(nlohmann::json list) {
  if (list.empty()) return nullptr;
  const size_t n = list.size();
  return {{"min_digits", kMinAgreementDigits}, {"count", n}, {"points", std::move(list)}};
}

}  // namespace

absl::StatusOr<PerturbationNoiseFloor> PerturbationNoiseFloorFor(const Aircraft& aircraft) {
  absl::StatusOr<DashPoint> dash = FindDashPoint(aircraft);
  if (!dash.ok()) return dash.status();
  const Vec6 scale = ShootingScale(*dash);
  PerturbationNoiseFloor f;
  f.delta_h_ft = FloorOf(scale[1]);
  f.delta_gamma_rad = FloorOf(scale[2]);
  f.delta_psi_rad = FloorOf(1.0);  // heading [rad], scaled as gamma
  return f;
}

absl::Status ValidatePerturbationsFor(const Aircraft& aircraft, const ProblemOptions& options) {
  absl::StatusOr<PerturbationNoiseFloor> f = PerturbationNoiseFloorFor(aircraft);
  if (!f.ok()) return f.status();
  const double scale_h = f->delta_h_ft / FloorOf(1.0);
  if (absl::Status st = CheckFloor("delta_h_ft", "ft", options.delta_h_ft, f->delta_h_ft, scale_h,
                                   "ft");
      !st.ok()) {
    return st;
  }
  if (absl::Status st = CheckFloor("delta_gamma_rad", "rad", options.delta_gamma_rad,
                                   f->delta_gamma_rad, 1.0, "rad");
      !st.ok()) {
    return st;
  }
  if (options.heading_to_go_deg.size() > 1) {
    return CheckFloor("delta_psi_rad", "rad", options.delta_psi_rad, f->delta_psi_rad, 1.0, "rad");
  }
  return absl::OkStatus();
}

nlohmann::json LowAgreementPoints(const std::vector<GridPoint>& points) {
  nlohmann::json list = nlohmann::json::array();
  for (const GridPoint& p : points) {
    const nlohmann::json where = {{"grid_index", p.index}, {"energy_to_go_ft", p.energy_to_go_ft}};
    Flag(&list, where, "h", p.agreement_digits_h);
    Flag(&list, where, "gamma", p.agreement_digits_gamma);
  }
  return Summary(std::move(list));
}

nlohmann::json LowAgreementPoints(const std::vector<LatticePoint>& points) {
  nlohmann::json list = nlohmann::json::array();
  for (const LatticePoint& p : points) {
    const nlohmann::json where = {{"grid_index", p.grid_index},
                                  {"heading_index", p.heading_index},
                                  {"energy_to_go_ft", p.energy_to_go_ft}};
    Flag(&list, where, "h", p.agreement_digits_h);
    Flag(&list, where, "gamma", p.agreement_digits_gamma);
    Flag(&list, where, "psi", p.agreement_digits_psi);
  }
  return Summary(std::move(list));
}

}  // namespace gtgen::core
