// The coordinator's limits on what a caller sends (issue 19, item 5), in one
// place: per-field limits on strings, the largest request each method takes,
// strict job ids, and the quoting of bad input in errors. Every limit is
// checked before anything is stored; a refusal is INVALID_ARGUMENT naming the
// field, its size and the limit (a whole request over its method's limit:
// RESOURCE_EXHAUSTED naming the method). Thread-safe: constants and pure
// functions.
#ifndef GTGEN_SERVER_REQUEST_LIMITS_H_
#define GTGEN_SERVER_REQUEST_LIMITS_H_

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include <google/protobuf/message.h>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace gtgen::server {

// ---- Strings (bytes).
// A job id is a positive decimal int64 without sign, spaces or leading
// zeros: at most 19 digits.
inline constexpr size_t kMaxJobIdBytes = 19;
inline constexpr size_t kMaxWorkerIdBytes = 64;       // "worker-N"
inline constexpr size_t kMaxWorkerSecretBytes = 128;  // 64 hex digits are issued
inline constexpr size_t kMaxHostnameBytes = 255;      // RegisterWorkerRequest.hostname (RFC 1035)
inline constexpr size_t kMaxVersionBytes = 64;        // RegisterWorkerRequest.version
inline constexpr size_t kMaxFailMessageBytes = 4096;  // FailTaskRequest.message (one line)
inline constexpr size_t kMaxDiagnosticsJsonBytes = 64 << 10;  // FailTaskRequest.diagnostics_json
// A job's failure reason as GetJob / ListJobs / WatchJob show it (longer
// ones stored before these limits are cut there, so that `gtgen jobs` stays
// small whatever the database holds).
inline constexpr size_t kMaxShownReasonBytes = 4096;
// result_json of a neighbor-kind result (a neighbor solve, or a 3-D heading
// chain with its members) and of a nominal result. The largest seen in the
// default F-4 job: a nominal 104 kB, a neighbor result 8.6 kB
// (docs/reliability.md); the limits only guard against nonsense.
inline constexpr size_t kMaxNeighborResultBytes = 16 << 20;
inline constexpr size_t kMaxNominalResultBytes = 32 << 20;
// TaskResult.summary.termination (core::TerminationName: at most 20).
inline constexpr size_t kMaxTerminationBytes = 64;
inline constexpr int kMaxCachedJobIds = 64;   // LeaseTaskRequest.cached_job_ids
inline constexpr int kMaxHeartbeatTasks = 4096;  // HeartbeatRequest.task_ids

// ---- Whole requests (serialized bytes), per method. The gRPC server's own
// receive limit is the largest of them, kMaxReceiveBytes; a request above
// its method's limit is refused before it is looked at.
inline constexpr size_t kMaxSmallRequestBytes = 64 << 10;  // GetJob .. QueryGains, Register, Lease, Heartbeat
inline constexpr size_t kMaxFailTaskBytes = 128 << 10;
// SubmitJob: above coordinator.cc's kMaxSubmitBytes (16 MiB), which is
// checked first with a message naming the fields; this one only bounds what
// is read.
inline constexpr size_t kMaxSubmitRequestBytes = 24 << 20;
inline constexpr size_t kMaxCompleteTaskBytes = kMaxNominalResultBytes + (64 << 10);
// A batch: at most kMaxResultsPerCall neighbor results, or one nominal.
inline constexpr size_t kMaxCompleteTasksBytes = 64 << 20;
inline constexpr int kMaxReceiveBytes = static_cast<int>(kMaxCompleteTasksBytes);

// Characters of bad input quoted in an error message.
inline constexpr size_t kMaxQuotedBytes = 32;

// `text` for an error message: at most kMaxQuotedBytes bytes, bytes outside
// printable ASCII (NUL included) as \xNN, and "... (N bytes)" when cut.
std::string Quote(std::string_view text);

// OK if `request` is at most `limit` serialized bytes; RESOURCE_EXHAUSTED
// "<method>: request of N bytes exceeds the method's limit of L bytes".
absl::Status CheckRequestSize(const google::protobuf::Message& request, size_t limit,
                              const char* method);

// OK if `value` is at most `limit` bytes; INVALID_ARGUMENT "<field>: N bytes
// exceeds the limit of L bytes".
absl::Status CheckFieldSize(const char* field, std::string_view value, size_t limit);
// CheckFieldSize, and every byte printable ASCII (hostnames, versions).
absl::Status CheckPrintableField(const char* field, std::string_view value, size_t limit);

// "17" -> 17. Anything else is NOT_FOUND "job '<Quote(text)>' not found (a
// job id is a positive decimal number without sign, spaces or leading
// zeros)": "", " 1", "+1", "01", "1 ", "0", "-1", an id above int64.
absl::StatusOr<int64_t> ParseStrictJobId(std::string_view text);

// `reason` cut to kMaxShownReasonBytes, with "... (N bytes)" when cut.
std::string ShownReason(const std::string& reason);

}  // namespace gtgen::server

#endif  // GTGEN_SERVER_REQUEST_LIMITS_H_
