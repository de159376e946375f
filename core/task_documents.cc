#include "core/task_documents.h"

#include <utility>

#include "absl/strings/str_format.h"
#include "core/neighbor_solve.h"
#include "core/result_json.h"

namespace gtgen::core {

nlohmann::json TaskPayload(const NeighborTask& task, const HeadingMember* centre) {
  nlohmann::json j = ToJson(task);
  if (centre != nullptr) j["centre"] = ToJson(*centre);
  if (task.perturbation == Perturbation::kHeadingChain) j[kPlansHeadingZeroPsi] = true;
  return j;
}

std::vector<NeighborTask> PlanTasksAfterNominal(const ProblemOptions& options,
                                                const NominalResult& nominal) {
  return IsLatticeJob(options) ? PlanLatticeTasks(nominal) : PlanNeighborTasks(nominal);
}

std::vector<std::pair<NeighborTask, nlohmann::json>> PayloadsAfterChain(
    const HeadingChainResult& chain, const nlohmann::json& chain_payload) {
  const bool heading_zero_psi = chain_payload.is_object() &&
                                chain_payload.value(kPlansHeadingZeroPsi, false) == true;
  std::vector<std::pair<NeighborTask, nlohmann::json>> out;
  for (const NeighborTask& t : PlanMemberTasks(chain, heading_zero_psi)) {
    out.emplace_back(t, TaskPayload(t, &chain.members[t.heading_index]));
  }
  return out;
}

bool IsLatticeNeighbor(const ProblemOptions& options, const NeighborTask& task) {
  return IsLatticeJob(options) && task.perturbation != Perturbation::kHeadingChain &&
         (task.heading_index > 0 || task.perturbation == Perturbation::kPlusPsi ||
          task.perturbation == Perturbation::kMinusPsi);
}

absl::StatusOr<nlohmann::json> SolveTaskPayload(const Aircraft& aircraft,
                                                const ProblemOptions& options,
                                                const NominalResult& nominal,
                                                const nlohmann::json& payload,
                                                MemberTransitionCache* transitions) {
  auto task = NeighborTaskFromJson(payload);
  if (!task.ok()) return task.status();
  const bool lattice_task = task->perturbation == Perturbation::kHeadingChain ||
                            task->heading_index > 0 ||
                            task->perturbation == Perturbation::kPlusPsi ||
                            task->perturbation == Perturbation::kMinusPsi;
  if (lattice_task && !IsLatticeJob(options)) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "task: %s at heading index %d is a 3-D lattice task, but the job's heading_to_go_deg is "
        "{0}", PerturbationName(task->perturbation), task->heading_index));
  }
  if (task->perturbation == Perturbation::kHeadingChain) {
    auto chain = SolveHeadingChain(aircraft, options, nominal, task->grid_index);
    if (!chain.ok()) return chain.status();
    if (transitions != nullptr) {
      // The members come back to this worker in their neighbor tasks' documents
      // (bit for bit: the documents' numbers round-trip), without matrices.
      for (const HeadingMember& m : chain->members) {
        if (m.converged && static_cast<int>(m.arc_transitions.size()) == m.solution.arcs()) {
          transitions->Insert(m, chain->grid_index, m.arc_transitions);
        }
      }
    }
    return ToJson(*chain);
  }
  if (!IsLatticeNeighbor(options, *task)) {
    return ToJson(SolveNeighbor(aircraft, options, nominal, *task));
  }
  // The member to start from; at heading 0 a task planned with the nominal
  // (an older coordinator's) has none and starts from the nominal's tail.
  HeadingMember centre;
  const bool has_centre = payload.contains("centre");
  if (task->heading_index > 0 && !has_centre) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "task: %s at heading index %d without its centre member", PerturbationName(
            task->perturbation), task->heading_index));
  }
  if (has_centre) {
    auto m = HeadingMemberFromJson(payload.at("centre"));
    if (!m.ok()) return m.status();
    centre = *std::move(m);
  }
  return ToJson(SolveLatticeNeighbor(aircraft, options, nominal, has_centre ? &centre : nullptr,
                                     *task, {}, transitions));
}

}  // namespace gtgen::core
