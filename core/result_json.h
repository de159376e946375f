// JSON documents of the task results of a gain-table job (task_results.h):
// what workers send, what the coordinator stores and what `gtgen local`
// writes beside its table. Every result states its system (`"system":
// "constant_weight" | "variable_mass"`, system.h); its vectors have that
// system's dimension, checked on reading. Documents written before the field
// existed still load: a nominal by its `variable_mass` flag, a neighbor
// result by the system its job names (the caller's `system_if_unstated`).
// Readers return INVALID_ARGUMENT naming the field; they never throw.
// Thread-safe: pure functions.
#ifndef GTGEN_CORE_RESULT_JSON_H_
#define GTGEN_CORE_RESULT_JSON_H_

#include <optional>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "core/shooting.h"
#include "core/heading_lattice.h"
#include "core/system.h"
#include "core/task_results.h"

namespace gtgen::core {

nlohmann::json ToJson(const SolveReport& report);
// Fields absent from older documents take their defaults.
SolveReport SolveReportFromJson(const nlohmann::json& j);

// {"node_times_s": [...], "nodes": [[...], ...]}.
template <int N>
nlohmann::json ToJson(const ShootingSolutionT<N>& solution) {
  nlohmann::json nodes = nlohmann::json::array();
  for (const auto& y : solution.nodes) {
    nodes.push_back(std::vector<double>(y.data(), y.data() + y.size()));
  }
  return {{"node_times_s", solution.node_times_s}, {"nodes", nodes}};
}
// `dimension`: the components of every node (-1: any, the same for all).
absl::StatusOr<AnySolution> AnySolutionFromJson(const nlohmann::json& j, int dimension);

nlohmann::json ToJson(const NominalResult& nominal);
absl::StatusOr<NominalResult> NominalResultFromJson(const nlohmann::json& j);
nlohmann::json ToJson(const NeighborTask& task);
absl::StatusOr<NeighborTask> NeighborTaskFromJson(const nlohmann::json& j);
nlohmann::json ToJson(const NeighborResult& result);
// A document with a `system` other than `system_if_unstated` (when given) is
// refused (except "turning" in a constant-weight job: the 3-D lattice's); one without it needs `system_if_unstated`.
// A document without `solution` (a converged result as the coordinator
// stores it, ConvergedNeighborRecord) reads with an empty solution.
absl::StatusOr<NeighborResult> NeighborResultFromJson(
    const nlohmann::json& j, std::optional<SystemKind> system_if_unstated = std::nullopt);

// A neighbor result's document as a table reduction reads it: as
// NeighborResultFromJson, but its `solution` (node times and nodes, most of
// the document) is skipped unparsed and left empty: the
// reductions (table_reduction.h) use a neighbor result's task, report,
// attempts, start lift and exact gains, not its nodes. A document without
// `solution` (ConvergedNeighborRecord) reads the same. INVALID_ARGUMENT for
// text that is not a JSON object.
absl::StatusOr<NeighborResult> NeighborResultForReduction(
    std::string_view text, std::optional<SystemKind> system_if_unstated = std::nullopt);

// The document of a converged neighbor result as the coordinator stores it
// (and as a worker may send it, RegisterWorkerResponse
// .converged_results_without_solution): `text` without its top-level
// `solution` (node times and nodes: 7.3 of the 8.3 kB of a default F-4 result),
// which nothing reads after the solve: the reductions read the other fields
// (NeighborResultForReduction, or the result's reduction record), and no
// later task starts from a neighbor result's path. A failed result keeps its
// solution (its diagnostics); so does a heading chain's document (its
// members' paths start their tasks). `text` unchanged if it has no top-level
// `solution` or is not a JSON object. Cost: one scan of `text`, no parse.
std::string ConvergedNeighborRecord(std::string_view text);

// `text` (a JSON object) without its top-level member `key`, found and
// skipped unparsed (following strings, escapes and nesting; the rest is not
// checked); nullopt if `text` is not an object or has no such member.
std::optional<std::string> WithoutTopLevelMember(std::string_view text, std::string_view key);

// The 3-D lattice's chain results and members (heading_lattice.h). A
// member's path is written only when it converged.
nlohmann::json ToJson(const HeadingMember& member);
absl::StatusOr<HeadingMember> HeadingMemberFromJson(const nlohmann::json& j);
nlohmann::json ToJson(const HeadingChainResult& chain);
absl::StatusOr<HeadingChainResult> HeadingChainResultFromJson(const nlohmann::json& j);
// True for a document written by ToJson(HeadingChainResult).
bool IsHeadingChainResult(const nlohmann::json& j);

}  // namespace gtgen::core

#endif  // GTGEN_CORE_RESULT_JSON_H_
