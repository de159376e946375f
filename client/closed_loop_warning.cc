#include "client/closed_loop_warning.h"

#include "absl/strings/str_format.h"
#include "core/closed_loop.h"

namespace gtgen::client {
namespace {

constexpr double kPercent = 100.0;

// How to make `table` finer, by the rule of its energy grid.
std::string FinerTableAdvice(const core::GainTable& table) {
  const nlohmann::json& meta = table.metadata();
  const nlohmann::json grid = meta.is_object() && meta.contains("energy_grid")
                                  ? meta["energy_grid"]
                                  : nlohmann::json::object();
  if (grid.value("rule", std::string("fixed")) != "tolerance") {
    return absl::StrFormat(
        "make the table on the default error-controlled grid (gtgen local without --grid) or "
        "on more than its %d fixed --grid points",
        static_cast<int>(table.points().size()));
  }
  if (!grid.value("tolerance_met", true)) {
    return "allow the grid more points (--max-grid-points: the cap stopped it before its "
           "--table-tolerance was met)";
  }
  return "make the table with a tighter --table-tolerance (e.g. gain=0.0005) or a finer --grid";
}

}  // namespace

RangeDeficitCheck CheckRangeDeficit(const core::GainTable& table, double range_deficit_ft,
                                    double optimal_range_ft) {
  RangeDeficitCheck c;
  c.deficit_fraction = range_deficit_ft / optimal_range_ft;
  c.large = c.deficit_fraction > core::kLargeRangeDeficitFraction;
  if (c.large) c.advice = FinerTableAdvice(table);
  return c;
}

void AddRangeDeficitFields(const RangeDeficitCheck& check, nlohmann::json* out) {
  (*out)["range_deficit_large"] = check.large;
  (*out)["range_deficit_threshold_fraction"] = core::kLargeRangeDeficitFraction;
}

std::string RangeDeficitWarning(const std::string& prefix, const std::string& start,
                                const RangeDeficitCheck& check, double range_deficit_ft,
                                double optimal_range_ft) {
  return absl::StrFormat(
      "%s: warning: the closed loop from %s falls short of the optimal range by %.3g %% "
      "(%.0f ft of %.0f ft), more than the %.3g %% a table made to the default tolerance "
      "stays within; %s. If a finer table does not reduce it, the start is beyond the linear "
      "law's reach (the deficit is the law's, not the table's)",
      prefix, start, kPercent * check.deficit_fraction, range_deficit_ft, optimal_range_ft,
      kPercent * core::kLargeRangeDeficitFraction, check.advice);
}

}  // namespace gtgen::client
