#include "worker/core_solver.h"

#include <algorithm>
#include <iostream>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "common/log.h"
#include "common/status_macros.h"
#include "core/cancellation.h"
#include "core/neighbor_solve.h"
#include "core/nominal_solve.h"
#include "core/result_json.h"
#include "core/task_documents.h"
#include "proto/conversion.h"

namespace gtgen::worker {
namespace {

constexpr size_t kMaxCachedJobs = 8;

absl::StatusOr<nlohmann::json> ParseJson(const std::string& text, const std::string& what) {
  nlohmann::json j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return absl::InvalidArgumentError(absl::StrCat(what, ": not valid JSON"));
  return j;
}

}  // namespace

absl::StatusOr<std::shared_ptr<CoreSolver::JobModel>> CoreSolver::Model(
    const v1::JobContext& context, bool need_nominal) {
  std::shared_ptr<JobModel> model;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (auto it = models_.find(context.job_id()); it != models_.end()) {
      model = it->second.model;
      it->second.last_used = ++uses_;
    }
  }
  if (!model) {
    auto aircraft = core::Aircraft::FromDocument(proto::FromProto(context.aircraft()));
    if (!aircraft.ok()) {
      return absl::Status(aircraft.status().code(),
                          absl::StrCat("job ", context.job_id(), ": aircraft: ",
                                       std::string(aircraft.status().message())));
    }
    GTGEN_ASSIGN_OR_RETURN(nlohmann::json oj, ParseJson(context.options_json(), "options_json"));
    GTGEN_ASSIGN_OR_RETURN(core::ProblemOptions options, core::ProblemOptionsFromJson(oj));
    model = std::make_shared<JobModel>(JobModel{std::move(*aircraft), std::move(options), nullptr});
  }
  if (need_nominal && !model->nominal) {
    if (context.nominal_result_json().empty()) {
      return absl::FailedPreconditionError(
          absl::StrCat("job ", context.job_id(), ": neighbor task without the nominal result"));
    }
    GTGEN_ASSIGN_OR_RETURN(nlohmann::json nj,
                           ParseJson(context.nominal_result_json(), "nominal_result_json"));
    GTGEN_ASSIGN_OR_RETURN(core::NominalResult nominal, core::NominalResultFromJson(nj));
    auto updated = std::make_shared<JobModel>(*model);
    updated->nominal = std::make_shared<const core::NominalResult>(std::move(nominal));
    model = updated;
  }
  std::lock_guard<std::mutex> lock(mu_);
  auto it = models_.find(context.job_id());
  if (it == models_.end()) {
    if (models_.size() >= kMaxCachedJobs) {
      // The job used least recently (not the smallest id: ids are text here,
      // and "10" < "9").
      models_.erase(std::min_element(models_.begin(), models_.end(),
                                     [](const auto& a, const auto& b) {
                                       return a.second.last_used < b.second.last_used;
                                     }));
    }
    it = models_.emplace(context.job_id(), CachedModel{}).first;
  }
  CachedModel& slot = it->second;
  if (!slot.model || (model->nominal && !slot.model->nominal)) slot.model = model;
  slot.last_used = ++uses_;
  return model;
}

absl::StatusOr<core::NominalResult> CoreSolver::ReuseStoredNominal(
    const JobModel& model, const v1::JobContext& context) const {
  GTGEN_ASSIGN_OR_RETURN(nlohmann::json nj,
                         ParseJson(context.reusable_nominal_json(), "reusable_nominal_json"));
  GTGEN_ASSIGN_OR_RETURN(core::NominalResult earlier, core::NominalResultFromJson(nj));
  GTGEN_ASSIGN_OR_RETURN(nlohmann::json oj, ParseJson(context.reusable_nominal_options_json(),
                                                      "reusable_nominal_options_json"));
  GTGEN_ASSIGN_OR_RETURN(core::ProblemOptions earlier_options, core::ProblemOptionsFromJson(oj));
  return core::ReuseNominal(model.aircraft, model.options, earlier_options, earlier,
                            absl::StrCat("job ", context.reusable_nominal_job_id()),
                            nominal_threads_);
}

absl::StatusOr<std::string> CoreSolver::Solve(const v1::Task& task, const v1::JobContext& context) {
  absl::StatusOr<std::string> result = SolveTask(task, context);
  // A solve stopped by its flag (core/cancellation.h) ends in whatever error
  // or unconverged result the numerics met first: report it as what it is.
  if (core::IsCancelled(core::CurrentCancellation())) {
    return core::CancelledError(absl::StrCat("job ", task.job_id(), " task ", task.task_id()).c_str());
  }
  return result;
}

absl::StatusOr<std::string> CoreSolver::SolveTask(const v1::Task& task,
                                                  const v1::JobContext& context) {
  const bool neighbor = task.kind() == v1::TASK_KIND_NEIGHBOR;
  if (!neighbor && task.kind() != v1::TASK_KIND_NOMINAL) {
    return absl::InvalidArgumentError(absl::StrCat("task ", task.task_id(), ": kind=",
                                                   task.kind(), " not known to this worker"));
  }
  GTGEN_ASSIGN_OR_RETURN(std::shared_ptr<JobModel> model, Model(context, neighbor));
  if (!neighbor) {
    if (!context.reusable_nominal_json().empty() && model->options.reuse_nominal) {
      // A stored nominal offered by the coordinator: checked and completed
      // for this job's grid; if it does not fit, solved from cold below.
      auto reused = ReuseStoredNominal(*model, context);
      if (reused.ok()) return core::ToJson(*reused).dump();
      GTGEN_LOG(warn) << "job " << context.job_id() << ": stored nominal of job "
                << context.reusable_nominal_job_id() << " not used ("
                << reused.status().message() << "); solving from cold\n";
    }
    GTGEN_ASSIGN_OR_RETURN(core::NominalResult nominal,
                           core::SolveNominal(model->aircraft, model->options, nullptr,
                                              nominal_threads_));
    return core::ToJson(nominal).dump();
  }
  GTGEN_ASSIGN_OR_RETURN(nlohmann::json pj, ParseJson(task.payload_json(), "payload_json"));
  GTGEN_ASSIGN_OR_RETURN(nlohmann::json result,
                         core::SolveTaskPayload(model->aircraft, model->options, *model->nominal,
                                                pj, model->transitions.get()));
  return result.dump();
}

}  // namespace gtgen::worker
