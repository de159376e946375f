// Conversions between the wire messages (proto/gtgen.proto) and the types of
// the numerical core and of absl, used by server/, worker/ and client/.
// Thread-safe: pure functions.
#ifndef GTGEN_PROTO_CONVERSION_H_
#define GTGEN_PROTO_CONVERSION_H_

#include <optional>
#include <string>
#include <string_view>

#include <grpcpp/support/status.h>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/gain_table.h"
#include "core/problem_options.h"
#include "core/task_results.h"
#include "proto/gtgen.pb.h"

namespace gtgen::proto {

// absl and gRPC share the canonical codes; the message is kept as is.
grpc::Status ToGrpcStatus(const absl::Status& status);
absl::Status FromGrpcStatus(const grpc::Status& status);

// Wire options -> core options; unset fields keep the core's defaults. No
// validation here (core::ValidateOptions does that).
core::ProblemOptions FromProto(const v1::ProblemOptions& options);
// Core options -> wire options with every field set.
v1::TableTolerance ToProto(const core::TableTolerance& tolerance);
v1::ProblemOptions ToProto(const core::ProblemOptions& options);

// A query answer of the table (core::GainTable::Query) -> the wire's
// GainPoint, field for field (same names, units and values).
v1::GainPoint ToProto(const core::GainQuery& query);

// What a neighbor result says of itself (TaskResult.summary): its task's
// labels, termination, iterations, residual and wall time of all attempts,
// and the values the table reduction reads (ResultSummary.reduction).
v1::ResultSummary ToResultSummary(const core::NeighborResult& result);
// The summary of a result document (core::ToJson of a NeighborResult that
// states its system): parsed, then ToResultSummary. nullopt for anything else
// (a nominal result, a heading chain, an unreadable document): such results
// are sent without a summary, and the coordinator reads them whole.
std::optional<v1::ResultSummary> ResultSummaryOfDocument(const std::string& result_json);
// A neighbor result as the table reductions read it (core/table_reduction.h),
// from a summary with its reduction fields: task labels, system, report
// (termination, iterations, residual), wall time of all attempts, start lift
// and exact gains; no attempts, no solution. INVALID_ARGUMENT naming the
// field ("summary.reduction.cl0=nan: not a finite number", an unknown
// perturbation, system or termination, no `reduction`) otherwise. The
// coordinator checks a summary so when it stores it, and its reduction reads
// the stored summary so.
absl::StatusOr<core::NeighborResult> NeighborResultOfSummary(const v1::ResultSummary& summary);

core::AircraftDocument FromProto(const v1::AircraftDocument& document);
v1::AircraftDocument ToProto(const core::AircraftDocument& document);

// "QUEUED", "RUNNING", "DONE", "FAILED", "CANCELLED" (the names of `gtgen
// status --json`); "UNSPECIFIED" otherwise.
std::string JobStateName(v1::JobState state);
// Inverse of JobStateName; INVALID_ARGUMENT for any other text.
absl::StatusOr<v1::JobState> JobStateFromName(std::string_view name);
bool IsTerminal(v1::JobState state);

}  // namespace gtgen::proto

#endif  // GTGEN_PROTO_CONVERSION_H_
