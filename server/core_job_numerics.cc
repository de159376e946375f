#include "server/core_job_numerics.h"

#include <numeric>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "common/status_macros.h"
#include "core/neighbor_solve.h"
#include "core/result_json.h"
#include "core/task_documents.h"
#include "core/table_reduction.h"
#include "proto/conversion.h"
#include "server/gain_points.h"

namespace gtgen::server {
namespace {

absl::StatusOr<nlohmann::json> ParseJson(const std::string& text, const char* what) {
  nlohmann::json j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return absl::InvalidArgumentError(absl::StrCat(what, ": not valid JSON"));
  return j;
}

}  // namespace

absl::Status CheckStoredNeighborResult(const storage::TaskRecord& task, bool stored_converged,
                                       const core::NeighborResult& result, std::string_view what) {
  const std::string where =
      absl::StrCat("job ", task.job_id, ", task ", task.id, ": ", std::string(what), ": ");
  if (result.task.grid_index != task.grid_index) {
    return absl::InvalidArgumentError(absl::StrCat(where, "task.grid_index=",
                                                   result.task.grid_index,
                                                   ", but the task is grid point ", task.grid_index));
  }
  if (result.task.heading_index != task.heading_index) {
    return absl::InvalidArgumentError(absl::StrCat(where, "task.heading_index=",
                                                   result.task.heading_index,
                                                   ", but the task is heading index ",
                                                   task.heading_index));
  }
  const std::string perturbation = core::PerturbationName(result.task.perturbation);
  if (perturbation != task.perturbation) {
    return absl::InvalidArgumentError(absl::StrCat(where, "task.perturbation='", perturbation,
                                                   "', but the task is '", task.perturbation, "'"));
  }
  if (result.report.converged() != stored_converged) {
    return absl::InvalidArgumentError(absl::StrCat(
        where, "report.termination='", core::TerminationName(result.report.termination),
        "', but it was stored as ", stored_converged ? "converged" : "not converged",
        " (its summary)"));
  }
  return absl::OkStatus();
}

namespace {

absl::Status Prefixed(const absl::Status& s, std::string_view prefix) {
  return absl::Status(s.code(), absl::StrCat(std::string(prefix), std::string(s.message())));
}

// The system a neighbor result states; for one written before results stated
// it (by a worker older than the field), the system whose dimension its nodes
// have: only the summary reads it so, the reduction takes the job's system.
std::optional<core::SystemKind> ResultSystem(const nlohmann::json& j) {
  if (j.contains("system")) return std::nullopt;
  auto any = core::AnySolutionFromJson(j.value("solution", nlohmann::json::object()), -1);
  if (any.ok() && !any->nodes.empty() &&
      any->nodes[0].size() == core::SystemDimension(core::SystemKind::kVariableMass)) {
    return core::SystemKind::kVariableMass;
  }
  return core::SystemKind::kConstantWeight;
}

class CoreTableView : public TableView {
 public:
  explicit CoreTableView(core::GainTable table) : table_(std::move(table)) {}
  absl::StatusOr<core::GainQuery> Query(double energy_to_go_ft,
                                        double heading_to_go_deg) const override {
    return table_.Query(energy_to_go_ft, heading_to_go_deg);
  }
  std::string ToCsv() const override { return table_.ToCsv(); }

 private:
  core::GainTable table_;
};

// The file a table of the document comes from ("tables.cd0" if not a string).
std::string TableFile(const core::AircraftDocument& doc, const char* key) {
  const nlohmann::json j = nlohmann::json::parse(doc.json, nullptr, /*allow_exceptions=*/false);
  if (j.is_object() && j.contains("tables") && j["tables"].is_object() &&
      j["tables"].contains(key) && j["tables"][key].is_string()) {
    return j["tables"][key].get<std::string>();
  }
  return absl::StrCat("tables.", key);
}

// Signs the core's parser does not check (it does check cdcl2 and cl_max):
// cd0 and thrust may not be negative.
absl::Status CheckCoefficients(const core::Aircraft& aircraft, const core::AircraftDocument& doc) {
  const core::CubicSpline& cd0 = aircraft.cd0_spline();
  for (size_t i = 0; i < cd0.y().size(); ++i) {
    if (!(cd0.y()[i] >= 0.0)) {
      return absl::InvalidArgumentError(absl::StrCat("aircraft: ", TableFile(doc, "cd0"),
                                                     ": cd0 = ", cd0.y()[i], " at mach ",
                                                     cd0.x()[i], ": must be non-negative"));
    }
  }
  const core::BicubicSpline& thrust = aircraft.thrust_lattice();
  for (const double mach : thrust.x()) {
    for (const double h : thrust.y()) {
      const double v = thrust(mach, h);
      if (!(v >= 0.0)) {
        return absl::InvalidArgumentError(
            absl::StrCat("aircraft: ", TableFile(doc, "thrust_lb"), ": thrust = ", v,
                         " lbf at mach ", mach, ", altitude_ft ", h, ": must be non-negative"));
      }
    }
  }
  return absl::OkStatus();
}

}  // namespace

namespace {

// The solutions-table row of a nominal result.
storage::SolutionRecord NominalSummary(const core::NominalResult& nominal) {
  storage::SolutionRecord out;
  // SolveNominal returns a result only when the nominal converged.
  out.converged = true;
  out.termination = core::TerminationName(core::Termination::kConverged);
  out.iterations = std::accumulate(nominal.statistics.newton_iterations.begin(),
                                   nominal.statistics.newton_iterations.end(), 0);
  out.residual_norm = 0.0;  // not reported by the continuation; see result_json
  out.wall_s = nominal.statistics.wall_s;
  return out;
}

}  // namespace

absl::StatusOr<ValidatedJob> CoreJobNumerics::Validate(const std::optional<std::string>& builtin_name,
                                                    const core::AircraftDocument* document,
                                                    const core::ProblemOptions& options) {
  GTGEN_RETURN_IF_ERROR(core::ValidateOptions(options));
  core::AircraftDocument doc;
  if (builtin_name) {
    auto builtin = core::Aircraft::BuiltinDocument(*builtin_name);
    if (!builtin.ok()) return Prefixed(builtin.status(), "aircraft.builtin_name: ");
    doc = std::move(*builtin);
  } else if (document) {
    doc = *document;
  } else {
    return absl::InvalidArgumentError("aircraft: missing");
  }
  auto aircraft = core::Aircraft::FromDocument(doc);
  if (!aircraft.ok()) return Prefixed(aircraft.status(), "aircraft: ");
  GTGEN_RETURN_IF_ERROR(CheckCoefficients(*aircraft, doc));
  GTGEN_RETURN_IF_ERROR(core::ValidateOptionsFor(*aircraft, options));

  ValidatedJob job;
  job.aircraft.name = aircraft->name();
  job.aircraft.document_json = doc.json;
  job.aircraft.files = doc.files;
  job.options_json = core::ToJson(options).dump();
  const int headings = static_cast<int>(options.heading_to_go_deg.size());
  // The error-controlled grid's points are known once the nominal is: its cap.
  const int points = options.grid_points > 0 ? options.grid_points : options.max_grid_points;
  // One nominal; per grid point the 5 symmetric tasks and, for a 3-D job,
  // its chain, +-psi at heading 0 and 6 per further heading (fewer where the
  // lattice is clipped).
  job.tasks_planned = core::IsLatticeJob(options) ? 1 + points * (5 + 3 + 6 * (headings - 1))
                                                  : 1 + 5 * points;
  storage::NewTask nominal;
  nominal.kind = storage::TaskKind::kNominal;
  nominal.heading_index = 0;
  nominal.payload_json = nlohmann::json{{"heading_index", 0}, {"heading_to_go_deg", 0.0}}.dump();
  job.initial_tasks.push_back(std::move(nominal));
  return job;
}

absl::StatusOr<core::ProblemOptions> CoreJobNumerics::ParseOptions(const std::string& options_json) {
  GTGEN_ASSIGN_OR_RETURN(nlohmann::json j, ParseJson(options_json, "options_json"));
  return core::ProblemOptionsFromJson(j);
}

absl::StatusOr<storage::SolutionRecord> CoreJobNumerics::Summarize(const storage::TaskRecord& task,
                                                                const std::string& result_json) {
  GTGEN_ASSIGN_OR_RETURN(nlohmann::json j, ParseJson(result_json, "result_json"));
  storage::SolutionRecord out;
  if (task.kind == storage::TaskKind::kNominal) {
    GTGEN_ASSIGN_OR_RETURN(core::NominalResult nominal, core::NominalResultFromJson(j));
    out = NominalSummary(nominal);
  } else if (core::IsHeadingChainResult(j)) {
    GTGEN_ASSIGN_OR_RETURN(core::HeadingChainResult chain, core::HeadingChainResultFromJson(j));
    if (!PlansAfter(task) || chain.grid_index != task.grid_index) {
      return absl::InvalidArgumentError(absl::StrCat(
          "task.perturbation='heading_chain' at grid_index=", chain.grid_index,
          " in the result, but task ", task.id, " is '", task.perturbation, "' at grid point ",
          task.grid_index));
    }
    // The task is done when its members are (converged, clipped or failed
    // with their diagnostics: the reduction lists them); the summary is that
    // of its last converged member.
    out.converged = !chain.members.empty() && chain.members[0].converged;
    out.termination = core::TerminationName(out.converged ? core::Termination::kConverged
                                                          : chain.members[0].report.termination);
    out.iterations = chain.solves;
    for (const core::HeadingMember& m : chain.members) {
      if (!m.converged) continue;
      out.residual_norm = m.report.residual_norm;
    }
    out.wall_s = chain.wall_s;
  } else {
    // The summary needs no system: the result's own vectors are copied (the
    // job's reduction checks them against its system).
    GTGEN_ASSIGN_OR_RETURN(core::NeighborResult result,
                           core::NeighborResultFromJson(j, ResultSystem(j)));
    // The result must be of the task it is reported for: the reduction reads
    // the grid point and perturbation from the result itself.
    if (result.task.grid_index != task.grid_index) {
      return absl::InvalidArgumentError(absl::StrCat(
          "task.grid_index=", result.task.grid_index, " in the result, but task ", task.id,
          " is grid point ", task.grid_index));
    }
    if (result.task.heading_index != task.heading_index) {
      return absl::InvalidArgumentError(absl::StrCat(
          "task.heading_index=", result.task.heading_index, " in the result, but task ", task.id,
          " is heading index ", task.heading_index));
    }
    const std::string perturbation = core::PerturbationName(result.task.perturbation);
    if (perturbation != task.perturbation) {
      return absl::InvalidArgumentError(absl::StrCat("task.perturbation='", perturbation,
                                                     "' in the result, but task ", task.id,
                                                     " is '", task.perturbation, "'"));
    }
    out.converged = result.report.converged();
    out.termination = core::TerminationName(result.report.termination);
    out.iterations = result.report.iterations;
    out.residual_norm = result.report.residual_norm;
    out.wall_s = core::NeighborWallSeconds(result);  // of all attempts
  }
  return out;
}

namespace {

storage::NewTask NewNeighborTask(const core::NeighborTask& t, const nlohmann::json& payload) {
  storage::NewTask task;
  task.kind = storage::TaskKind::kNeighbor;
  task.heading_index = t.heading_index;
  task.grid_index = t.grid_index;
  task.perturbation = core::PerturbationName(t.perturbation);
  task.payload_json = payload.dump();
  return task;
}

}  // namespace

absl::StatusOr<PlannedNeighbors> CoreJobNumerics::PlanNeighbors(const storage::TaskRecord& nominal_task,
                                                             const std::string& nominal_json,
                                                             const std::string& options_json) {
  (void)nominal_task;
  GTGEN_ASSIGN_OR_RETURN(nlohmann::json j, ParseJson(nominal_json, "nominal result"));
  GTGEN_ASSIGN_OR_RETURN(core::NominalResult nominal, core::NominalResultFromJson(j));
  return PlanAfter(nominal, options_json);
}

absl::StatusOr<NominalCompletion> CoreJobNumerics::SummarizeNominal(
    const storage::TaskRecord& task, const std::string& result_json,
    const std::string& options_json) {
  if (task.kind != storage::TaskKind::kNominal) {
    return absl::InvalidArgumentError(absl::StrCat("task ", task.id, " is not a nominal task"));
  }
  // One reading of the document for the summary and the plan.
  GTGEN_ASSIGN_OR_RETURN(nlohmann::json j, ParseJson(result_json, "result_json"));
  GTGEN_ASSIGN_OR_RETURN(core::NominalResult nominal, core::NominalResultFromJson(j));
  NominalCompletion out;
  out.summary = NominalSummary(nominal);
  if (out.summary.converged) out.plan = PlanAfter(nominal, options_json);
  return out;
}

absl::StatusOr<PlannedNeighbors> CoreJobNumerics::PlanAfter(const core::NominalResult& nominal,
                                                            const std::string& options_json) {
  GTGEN_ASSIGN_OR_RETURN(core::ProblemOptions options, ParseOptions(options_json));
  PlannedNeighbors plan;
  for (const core::NeighborTask& t : core::PlanTasksAfterNominal(options, nominal)) {
    plan.tasks.push_back(NewNeighborTask(t, core::TaskPayload(t)));
  }
  nlohmann::json energies = nlohmann::json::array();
  for (const core::GridPoint& p : nominal.grid) energies.push_back(p.energy_to_go_ft);
  plan.grid_json = nlohmann::json{{"energy_to_go_ft", energies},
                                  {"heading_to_go_deg", options.heading_to_go_deg}}
                       .dump();
  return plan;
}

bool CoreJobNumerics::PlansAfter(const storage::TaskRecord& task) const {
  return task.kind == storage::TaskKind::kNeighbor &&
         task.perturbation == core::PerturbationName(core::Perturbation::kHeadingChain);
}

absl::StatusOr<std::vector<storage::NewTask>> CoreJobNumerics::PlanAfterTask(
    const storage::TaskRecord& task, const std::string& result_json) {
  std::vector<storage::NewTask> out;
  if (!PlansAfter(task)) return out;
  GTGEN_ASSIGN_OR_RETURN(nlohmann::json j, ParseJson(result_json, "heading chain result"));
  GTGEN_ASSIGN_OR_RETURN(core::HeadingChainResult chain, core::HeadingChainResultFromJson(j));
  if (chain.grid_index != task.grid_index) {
    return absl::InvalidArgumentError(absl::StrCat(
        "heading chain result: grid_index ", chain.grid_index, " but the task's is ",
        task.grid_index));
  }
  // The chain task's payload says whether +-psi at heading 0 follow it.
  GTGEN_ASSIGN_OR_RETURN(nlohmann::json chain_payload,
                         ParseJson(task.payload_json, "heading chain task payload_json"));
  for (const auto& [t, payload] : core::PayloadsAfterChain(chain, chain_payload)) {
    out.push_back(NewNeighborTask(t, payload));
  }
  return out;
}

absl::StatusOr<ReducedTable> CoreJobNumerics::BuildTable(const storage::JobInputs& inputs) {
  core::AircraftDocument doc{inputs.aircraft.document_json, inputs.aircraft.files};
  auto aircraft = core::Aircraft::FromDocument(doc);
  if (!aircraft.ok()) return Prefixed(aircraft.status(), "stored aircraft: ");
  GTGEN_ASSIGN_OR_RETURN(core::ProblemOptions options, ParseOptions(inputs.options_json));
  if (inputs.nominal_result_json.empty() || inputs.nominal_result_json[0].empty()) {
    return absl::FailedPreconditionError(absl::StrCat("job ", inputs.job_id, ": no nominal result"));
  }
  GTGEN_ASSIGN_OR_RETURN(nlohmann::json nj, ParseJson(inputs.nominal_result_json[0], "nominal result"));
  GTGEN_ASSIGN_OR_RETURN(core::NominalResult nominal, core::NominalResultFromJson(nj));
  std::vector<core::NeighborResult> results;
  std::vector<core::HeadingChainResult> chains;
  results.reserve(inputs.neighbor_result_json.size());
  if (inputs.neighbor_tasks.size() != inputs.neighbor_result_json.size() ||
      inputs.neighbor_converged.size() != inputs.neighbor_result_json.size()) {
    return absl::InternalError(absl::StrCat("job ", inputs.job_id, ": ",
                                            inputs.neighbor_tasks.size(), " neighbor tasks but ",
                                            inputs.neighbor_result_json.size(), " results"));
  }
  const bool records = !inputs.neighbor_reduction_record.empty();
  if (records && inputs.neighbor_reduction_record.size() != inputs.neighbor_result_json.size()) {
    return absl::InternalError(absl::StrCat("job ", inputs.job_id, ": ",
                                            inputs.neighbor_result_json.size(), " results but ",
                                            inputs.neighbor_reduction_record.size(),
                                            " reduction records"));
  }
  const core::SystemKind job_system = core::SystemOf(options);
  for (size_t i = 0; i < inputs.neighbor_result_json.size(); ++i) {
    const storage::TaskRecord& task = inputs.neighbor_tasks[i];
    if (records && !inputs.neighbor_reduction_record[i].empty() && inputs.neighbor_converged[i] &&
        !PlansAfter(task)) {
      // Stored with its reduction fields (ResultSummary.reduction): read
      // those, not the document (about 100 bytes against 8 KB).
      const std::string where =
          absl::StrCat("job ", task.job_id, ", task ", task.id, ": reduction record: ");
      v1::ResultSummary summary;
      if (!summary.ParseFromString(inputs.neighbor_reduction_record[i])) {
        return absl::InvalidArgumentError(absl::StrCat(where, "not a ResultSummary"));
      }
      absl::StatusOr<core::NeighborResult> r = proto::NeighborResultOfSummary(summary);
      if (!r.ok()) return Prefixed(r.status(), where);
      // As NeighborResultFromJson checks a document's system: the job's, or
      // a 3-D lattice's turning solve in a constant-weight job.
      if (r->system != job_system && !(r->system == core::SystemKind::kTurning &&
                                       job_system == core::SystemKind::kConstantWeight)) {
        return absl::InvalidArgumentError(absl::StrCat(
            where, "summary.reduction.system='", core::SystemName(r->system), "', but the job's is '",
            core::SystemName(job_system), "'"));
      }
      GTGEN_RETURN_IF_ERROR(
          CheckStoredNeighborResult(task, inputs.neighbor_converged[i], *r, "reduction record"));
      results.push_back(*std::move(r));
      continue;
    }
    if (PlansAfter(task)) {
      // A heading chain (its members' paths are used): read whole.
      GTGEN_ASSIGN_OR_RETURN(nlohmann::json rj,
                             ParseJson(inputs.neighbor_result_json[i], "heading chain result"));
      GTGEN_ASSIGN_OR_RETURN(core::HeadingChainResult c, core::HeadingChainResultFromJson(rj));
      chains.push_back(std::move(c));
      continue;
    }
    // The reductions do not use a neighbor result's nodes: read without them.
    absl::StatusOr<core::NeighborResult> r =
        core::NeighborResultForReduction(inputs.neighbor_result_json[i], job_system);
    if (!r.ok()) {
      return Prefixed(r.status(), absl::StrCat("job ", task.job_id, ", task ", task.id,
                                               ": result_json: "));
    }
    GTGEN_RETURN_IF_ERROR(CheckStoredNeighborResult(task, inputs.neighbor_converged[i], *r));
    results.push_back(*std::move(r));
  }
  const bool lattice = core::IsLatticeJob(options);
  GTGEN_ASSIGN_OR_RETURN(
      core::GainTable table,
      lattice ? core::ReduceToLatticeTable(*aircraft, options, nominal, results, chains)
              : core::ReduceToGainTable(*aircraft, options, nominal, results));
  ReducedTable out;
  out.table_json = table.ToJson().dump();
  // Points flagged by the reduction (core/perturbation_checks.h).
  const nlohmann::json& meta = table.metadata();
  for (const nlohmann::json* low :
       {meta.contains("low_agreement") ? &meta.at("low_agreement") : nullptr,
        meta.contains("lattice") && meta.at("lattice").contains("low_agreement")
            ? &meta.at("lattice").at("low_agreement")
            : nullptr}) {
    if (low != nullptr) out.low_agreement_points += low->value("count", 0);
  }
  // As the table's `gains` entries: a 3-D job's lattice points with their
  // lattice fields.
  out.points = GainPointRecords(table);
  return out;
}

absl::StatusOr<std::shared_ptr<const TableView>> CoreJobNumerics::LoadTable(
    const std::string& table_json) {
  GTGEN_ASSIGN_OR_RETURN(nlohmann::json j, ParseJson(table_json, "stored table"));
  GTGEN_ASSIGN_OR_RETURN(core::GainTable table, core::GainTable::FromJson(j));
  return std::shared_ptr<const TableView>(std::make_shared<CoreTableView>(std::move(table)));
}

}  // namespace gtgen::server
