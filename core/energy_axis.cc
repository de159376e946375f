#include "core/energy_axis.h"

#include <cmath>
#include <limits>

#include "absl/strings/str_format.h"

namespace gtgen::core {

double EnergyAxis::Coordinate(double delta_ft) const {
  if (!(delta_ft > 0.0)) return std::numeric_limits<double>::quiet_NaN();
  if (kind == Kind::kLnEnergyToGo) return std::log(delta_ft);
  return std::log(delta_ft) + delta_ft / delta_c_ft;
}

double EnergyAxis::EnergyToGo(double x) const {
  if (kind == Kind::kLnEnergyToGo) return std::exp(x);
  // Newton in u = ln(Delta) on f(u) = u + e^u / Delta_c - x, f' = 1 + e^u / Delta_c
  // (convex, increasing). Both u0 = x and, for Delta_c x > 1, u0 = ln(Delta_c x)
  // have f(u0) >= 0, so Newton from the smaller converges monotonically.
  double u = x;
  if (delta_c_ft * x > 1.0) u = std::min(x, std::log(delta_c_ft * x));
  for (int it = 0; it < 100; ++it) {
    const double e = std::exp(u) / delta_c_ft;
    const double du = (u + e - x) / (1.0 + e);
    u -= du;
    if (std::abs(du) <= 4.0 * std::numeric_limits<double>::epsilon() * std::max(1.0, std::abs(u))) {
      break;
    }
  }
  return std::exp(u);
}

std::string EnergyAxis::Describe() const {
  if (kind == Kind::kLnEnergyToGo) return "s = ln(energy_to_go_ft)";
  return absl::StrFormat("sigma = ln(energy_to_go_ft) + energy_to_go_ft / %.17g", delta_c_ft);
}

nlohmann::json EnergyAxis::ToJson() const {
  nlohmann::json j = {{"kind", kind == Kind::kLnEnergyToGo ? "ln" : "log_linear"},
                      {"variable", Describe()}};
  if (kind == Kind::kLogLinear) j["delta_c_ft"] = delta_c_ft;
  return j;
}

absl::StatusOr<EnergyAxis> EnergyAxis::FromJson(const nlohmann::json& j) {
  try {
    const std::string kind = j.at("kind").get<std::string>();
    if (kind == "ln") return Ln();
    if (kind != "log_linear") {
      return absl::InvalidArgumentError(
          absl::StrFormat("energy_axis: kind '%s' is not 'ln' or 'log_linear'", kind));
    }
    const double c = j.at("delta_c_ft").get<double>();
    if (!std::isfinite(c) || !(c > 0.0)) {
      return absl::InvalidArgumentError(
          absl::StrFormat("energy_axis: delta_c_ft = %g must be finite and > 0 ft", c));
    }
    return LogLinear(c);
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(absl::StrFormat("energy_axis: %s", e.what()));
  }
}

}  // namespace gtgen::core
