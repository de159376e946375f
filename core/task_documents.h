// The neighbor phase's tasks as the documents the service passes: a task's
// payload (core::ToJson(NeighborTask), and for a 3-D lattice neighbor its
// centre member, heading_lattice.h) and the result a worker sends back
// (a NeighborResult or a HeadingChainResult document). One function solves
// any payload, so a worker needs to know no task kind but this.
// Thread-safe: reentrant.
#ifndef GTGEN_CORE_TASK_DOCUMENTS_H_
#define GTGEN_CORE_TASK_DOCUMENTS_H_

#include <vector>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "core/aircraft.h"
#include "core/heading_lattice.h"
#include "core/problem_options.h"
#include "core/task_results.h"

namespace gtgen::core {

// The payload of `task`; `centre` (a 3-D lattice neighbor's member) goes with
// it. A heading chain's payload says (kPlansHeadingZeroPsi: true) that its
// member at heading 0 is the start of +-psi there, planned after it; a chain
// payload of a job planned before that (+-psi at heading 0 planned with the
// nominal, solved from its tail) has no such field.
nlohmann::json TaskPayload(const NeighborTask& task, const HeadingMember* centre = nullptr);
inline constexpr char kPlansHeadingZeroPsi[] = "plans_heading_zero_psi";
// The tasks planned after the nominal: the symmetric ones, and for a 3-D job
// the chains.
std::vector<NeighborTask> PlanTasksAfterNominal(const ProblemOptions& options,
                                                const NominalResult& nominal);
// The payloads planned after a finished chain (PlanMemberTasks, each with
// its member), `chain_payload` the chain task's (kPlansHeadingZeroPsi).
std::vector<std::pair<NeighborTask, nlohmann::json>> PayloadsAfterChain(
    const HeadingChainResult& chain, const nlohmann::json& chain_payload);
// Solves the task of `payload` and returns its result document.
// INVALID_ARGUMENT for a payload that is not a task of this job;
// non-convergence is in the result. `transitions` (optional, this job's):
// the lattice neighbor tasks' cache of their centres' arc matrices
// (SolveLatticeNeighbor), into which a heading chain task puts its members';
// the result is the same without it.
absl::StatusOr<nlohmann::json> SolveTaskPayload(const Aircraft& aircraft,
                                                const ProblemOptions& options,
                                                const NominalResult& nominal,
                                                const nlohmann::json& payload,
                                                MemberTransitionCache* transitions = nullptr);
// True if the task is solved in the 3-D system (SolveLatticeNeighbor).
bool IsLatticeNeighbor(const ProblemOptions& options, const NeighborTask& task);

}  // namespace gtgen::core

#endif  // GTGEN_CORE_TASK_DOCUMENTS_H_
