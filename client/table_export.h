// The output formats of `gtgen export` (docs/formats.md), written from a
// table document whether it came from the coordinator (JOB) or a file
// (--table), and the clamped query of `gtgen query --clamp`.
//   json: the table document (GainTable::ToJson: gains, splines with their
//         knots, values, first and second derivatives, metadata);
//   csv:  '#' metadata lines (CsvMetadata) then GainTable::ToCsv;
//   c:    gtgen_table.h / gtgen_table.c in a folder (c_export.h).
// Thread-safe: pure functions (WriteTableExport writes files).
#ifndef GTGEN_CLIENT_TABLE_EXPORT_H_
#define GTGEN_CLIENT_TABLE_EXPORT_H_

#include <string>

#include "absl/status/statusor.h"
#include "client/table_file.h"
#include "core/gain_table.h"

namespace gtgen::client {

// The '#' lines before the CSV header: format, aircraft, job id ("-" for a
// local table), options, dash point, spline variable, valid range, the
// energy grid's rule and its interpolation error.
std::string CsvMetadata(const TableFile& file, const std::string& job_id);

// Writes `file` as `format` (json, csv, c) to `out` ("-": stdout, for json
// and csv; for c a folder, created if missing). Returns a one-line summary
// of what was written ("wrote DIR/gtgen_table.h, DIR/gtgen_table.c").
// INVALID_ARGUMENT for an unknown format or c to stdout; NOT_FOUND /
// PERMISSION_DENIED naming --out when it cannot be written.
absl::StatusOr<std::string> WriteTableExport(const TableFile& file, const std::string& format,
                                             const std::string& out, const std::string& job_id);

// Writes `content` (a json or csv export) to `out` ("-": stdout); the summary
// line as WriteTableExport's (empty for stdout).
absl::StatusOr<std::string> WriteExportText(const std::string& content, const std::string& format,
                                            const std::string& out);

// The table's answer at (energy-to-go, heading-to-go); with `clamp` a point
// outside the table's range is moved to the nearest end (energy-to-go first,
// then the heading-to-go covered there) and *clamped says so.
absl::StatusOr<core::GainQuery> QueryTable(const core::GainTable& table, double energy_to_go_ft,
                                           double heading_to_go_deg, bool clamp, bool* clamped);

}  // namespace gtgen::client

#endif  // GTGEN_CLIENT_TABLE_EXPORT_H_
