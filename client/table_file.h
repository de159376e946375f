// A gain-table document written by `gtgen local --out` (or `gtgen export`),
// read back with the aircraft it embeds: what `gtgen simulate` and
// `gtgen check-table` fly or check. Thread-safe: pure function.
#ifndef GTGEN_CLIENT_TABLE_FILE_H_
#define GTGEN_CLIENT_TABLE_FILE_H_

#include <string>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "core/aircraft.h"
#include "core/gain_table.h"

namespace gtgen::client {

struct TableFile {
  core::GainTable table;
  core::Aircraft aircraft;
};

// NOT_FOUND if the file cannot be opened; INVALID_ARGUMENT naming `--table
// PATH` if it is not valid JSON, not a table, or its aircraft is unreadable.
absl::StatusOr<TableFile> ReadTableFile(const std::string& path);
// The same from a parsed document; errors name `what` ("--table PATH", "job 7").
absl::StatusOr<TableFile> TableFromDocument(const nlohmann::json& doc, const std::string& what);

}  // namespace gtgen::client

#endif  // GTGEN_CLIENT_TABLE_FILE_H_
