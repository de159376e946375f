#include "client/table_export.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "client/c_export.h"
#include "client/flags.h"

namespace gtgen::client {
namespace {

constexpr const char* kCsvFormatLine = "# format gtgen-gain-table-csv 1";

absl::Status WriteFile(const std::string& path, const std::string& content) {
  std::ofstream file(path, std::ios::binary);
  file << content;
  if (!file) return WriteError("--out", path);
  return absl::OkStatus();
}

std::string Dump(const nlohmann::json& j) { return j.is_null() ? "null" : j.dump(); }

}  // namespace

std::string CsvMetadata(const TableFile& file, const std::string& job_id) {
  const core::GainTable& t = file.table;
  const nlohmann::json& m = t.metadata();
  const nlohmann::json grid = m.value("energy_grid", nlohmann::json::object());
  std::string out = std::string(kCsvFormatLine) + "\n";
  out += "# aircraft " + file.aircraft.name() + "\n";
  out += "# job_id " + (job_id.empty() ? std::string("-") : job_id) + "\n";
  out += "# options " + Dump(m.value("options", nlohmann::json())) + "\n";
  out += "# dash " + core::DashPointToJson(t.dash()).dump() + "\n";
  out += "# spline_variable " + t.axis().Describe() + "\n";
  out += "# valid_energy_to_go_ft " +
         nlohmann::json({t.min_energy_to_go_ft(), t.max_energy_to_go_ft()}).dump() + "\n";
  out += "# table_rule " + grid.value("rule", std::string("fixed")) + "\n";
  out += "# interpolation_error " +
         (grid.contains("interpolation_error") ? grid["interpolation_error"].dump()
                                               : std::string("not estimated (fixed grid)")) +
         "\n";
  return out;
}

absl::StatusOr<std::string> WriteTableExport(const TableFile& file, const std::string& format,
                                             const std::string& out, const std::string& job_id) {
  if (format == "c") {
    if (out == "-") {
      return absl::InvalidArgumentError(
          "--out: --format c writes two files; give a folder (--out DIR)");
    }
    auto c = ExportC(file, job_id);
    if (!c.ok()) return c.status();
    std::error_code ec;
    std::filesystem::create_directories(out, ec);
    const std::string h = (std::filesystem::path(out) / "gtgen_table.h").string();
    const std::string s = (std::filesystem::path(out) / "gtgen_table.c").string();
    if (absl::Status st = WriteFile(h, c->header); !st.ok()) return st;
    if (absl::Status st = WriteFile(s, c->source); !st.ok()) return st;
    return absl::StrCat("wrote ", h, " and ", s, " (C99, ", file.table.points().size(),
                        " knots)");
  }
  std::string content;
  if (format == "json") {
    content = file.table.ToJson().dump(1) + "\n";
  } else if (format == "csv") {
    content = CsvMetadata(file, job_id) + file.table.ToCsv();
  } else {
    return absl::InvalidArgumentError(
        absl::StrCat("--format ", format, ": give json, csv or c"));
  }
  return WriteExportText(content, format, out);
}

absl::StatusOr<std::string> WriteExportText(const std::string& content, const std::string& format,
                                            const std::string& out) {
  if (out == "-") {
    std::cout << content;
    return std::string();
  }
  if (absl::Status st = WriteFile(out, content); !st.ok()) return st;
  return absl::StrCat("wrote ", out, " (", format, ", ", content.size(), " bytes)");
}

absl::StatusOr<core::GainQuery> QueryTable(const core::GainTable& table, double energy_to_go_ft,
                                           double heading_to_go_deg, bool clamp, bool* clamped) {
  *clamped = false;
  if (clamp && std::isfinite(energy_to_go_ft) && std::isfinite(heading_to_go_deg)) {
    const double e =
        std::clamp(energy_to_go_ft, table.min_energy_to_go_ft(), table.max_energy_to_go_ft());
    const double covered = table.lattice() ? table.lattice()->CoveredHeadingDeg(e) : 0.0;
    const double psi = std::clamp(heading_to_go_deg, -covered, covered);
    *clamped = e != energy_to_go_ft || psi != heading_to_go_deg;
    energy_to_go_ft = e;
    heading_to_go_deg = psi;
  }
  return table.Query(energy_to_go_ft, heading_to_go_deg);
}

}  // namespace gtgen::client
