#include "core/task_documents.h"

#include <utility>

#include "absl/strings/str_format.h"
#include "core/neighbor_solve.h"
#include "core/result_json.h"

namespace gtgen::core {

nlohmann::json TaskPayload(const NeighborTask& task, const HeadingMember* centre) {
  nlohmann::json j = ToJson(task);
  if (centre != nullptr) j["centre"] = ToJson(*centre);
  return j;
}

std::vector<NeighborTask> PlanTasksAfterNominal(const ProblemOptions& options,
                                                const NominalResult& nominal) {
  return IsLatticeJob(options) ? PlanLatticeTasks(nominal) : PlanNeighborTasks(nominal);
}

std::vector<std::pair<NeighborTask, nlohmann::json>> PayloadsAfterChain(
    const HeadingChainResult& chain) {
  std::vector<std::pair<NeighborTask, nlohmann::json>> out;
  for (const NeighborTask& t : PlanMemberTasks(chain)) {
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
    return ToJson(*chain);
  }
  if (!IsLatticeNeighbor(options, *task)) {
    return ToJson(SolveNeighbor(aircraft, options, nominal, *task));
  }
  HeadingMember centre;
  if (task->heading_index > 0) {
    if (!payload.contains("centre")) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "task: %s at heading index %d without its centre member", PerturbationName(
              task->perturbation), task->heading_index));
    }
    auto m = HeadingMemberFromJson(payload.at("centre"));
    if (!m.ok()) return m.status();
    centre = *std::move(m);
  }
  return ToJson(SolveLatticeNeighbor(aircraft, options, nominal,
                                     task->heading_index > 0 ? &centre : nullptr, *task, {},
                                     transitions));
}

}  // namespace gtgen::core
