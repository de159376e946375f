// Fakes of the numerical core for service tests: a JobNumerics whose
// "results" are small JSON documents, so the task state machine, the gRPC
// plumbing and the worker loop run without the numerics.
//   nominal result: {"grid_points": N}        -> 5 N neighbor tasks
//   neighbor result: {"converged": bool}       (default true)
//   table: answers energy_to_go_ft in [1, 100] with cl = 2 * energy_to_go_ft
#ifndef GTGEN_TESTS_TESTING_FAKE_JOB_NUMERICS_H_
#define GTGEN_TESTS_TESTING_FAKE_JOB_NUMERICS_H_

#include <atomic>
#include <memory>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "server/job_numerics.h"

namespace gtgen::testing {

using server::JobNumerics;
using server::PlannedNeighbors;
using server::ReducedTable;
using server::TableView;
using server::ValidatedJob;

class FakeTable : public TableView {
 public:
  absl::StatusOr<core::GainQuery> Query(double e, double chi) const override {
    if (e < 1.0 || e > 100.0 || chi != 0.0) {
      return absl::OutOfRangeError(
          absl::StrCat("energy_to_go_ft=", e, " outside the table's [1, 100] ft"));
    }
    core::GainQuery q;
    q.energy_to_go_ft = e;
    q.cl = 2.0 * e;
    q.dcl_dh_per_ft = -1e-4 * e;
    return q;
  }
  std::string ToCsv() const override { return "energy_to_go_ft,cl\n1,2\n"; }
};

class FakeJobNumerics : public JobNumerics {
 public:
  absl::StatusOr<ValidatedJob> Validate(const std::optional<std::string>& builtin,
                                        const core::AircraftDocument* document,
                                        const core::ProblemOptions& options) override {
    if (options.grid_points < 2) {
      return absl::InvalidArgumentError(
          absl::StrCat("grid_points=", options.grid_points, ": must be >= 2"));
    }
    ValidatedJob job;
    if (builtin) {
      if (*builtin != "f4") {
        return absl::NotFoundError(absl::StrCat("aircraft.builtin_name: '", *builtin, "' unknown"));
      }
      job.aircraft = {"f4", "{\"name\": \"f4\"}", {{"cd0.csv", "mach,cd0\n"}}};
    } else {
      job.aircraft = {"custom", document->json, document->files};
    }
    job.options_json = nlohmann::json{{"grid_points", options.grid_points}}.dump();
    job.tasks_planned = 1 + 5 * options.grid_points;
    storage::NewTask nominal;
    nominal.payload_json = "{\"heading_to_go_deg\": 0}";
    job.initial_tasks.push_back(nominal);
    return job;
  }
  absl::StatusOr<core::ProblemOptions> ParseOptions(const std::string& json) override {
    core::ProblemOptions o;
    o.grid_points = nlohmann::json::parse(json).at("grid_points").get<int>();
    return o;
  }
  // A neighbor result may say which task it solves, as the core's do:
  // {"task": {"grid_index": g, "perturbation": "plus_h"}}; if it does, both
  // must be the task's (INVALID_ARGUMENT naming the field otherwise).
  absl::StatusOr<storage::SolutionRecord> Summarize(const storage::TaskRecord& task,
                                                    const std::string& json) override {
    const nlohmann::json j = nlohmann::json::parse(json, nullptr, false);
    if (!j.is_object()) return absl::InvalidArgumentError("not a result document");
    if (task.kind == storage::TaskKind::kNeighbor && j.contains("task")) {
      const nlohmann::json& t = j.at("task");
      if (t.value("grid_index", -1) != task.grid_index) {
        return absl::InvalidArgumentError(absl::StrCat(
            "task.grid_index=", t.value("grid_index", -1), " in the result, but task ", task.id,
            " is grid point ", task.grid_index));
      }
      if (t.value("perturbation", std::string()) != task.perturbation) {
        return absl::InvalidArgumentError(
            absl::StrCat("task.perturbation='", t.value("perturbation", std::string()),
                         "' in the result, but task ", task.id, " is '", task.perturbation, "'"));
      }
    }
    storage::SolutionRecord s;
    s.converged = j.value("converged", true);
    s.termination = s.converged ? "converged" : "max_iterations";
    s.iterations = 3;
    s.wall_s = 0.5;
    return s;
  }
  absl::StatusOr<PlannedNeighbors> PlanNeighbors(const storage::TaskRecord& task,
                                                 const std::string& json,
                                                 const std::string& /*options_json*/) override {
    const int n = nlohmann::json::parse(json).at("grid_points").get<int>();
    PlannedNeighbors plan;
    const char* names[] = {"center", "plus_h", "minus_h", "plus_gamma", "minus_gamma"};
    nlohmann::json energies = nlohmann::json::array();
    for (int g = 0; g < n; ++g) {
      energies.push_back(100.0 / (g + 1));
      for (const char* p : names) {
        storage::NewTask t;
        t.kind = storage::TaskKind::kNeighbor;
        t.heading_index = task.heading_index;
        t.grid_index = g;
        t.perturbation = p;
        t.payload_json = nlohmann::json{{"grid_index", g}, {"perturbation", p}}.dump();
        plan.tasks.push_back(t);
      }
    }
    plan.grid_json = nlohmann::json{{"energy_to_go_ft", energies}, {"heading_to_go_deg", {0.0}}}.dump();
    return plan;
  }
  absl::StatusOr<ReducedTable> BuildTable(const storage::JobInputs& in) override {
    ++reductions;
    for (size_t i = 0; i < in.neighbor_result_json.size(); ++i) {
      // Empty: a converged result with its reduction record, not read.
      if (in.neighbor_result_json[i].empty() ? !in.neighbor_converged[i]
                                             : !nlohmann::json::parse(in.neighbor_result_json[i])
                                                    .value("converged", true)) {
        return absl::FailedPreconditionError(absl::StrCat(
            "grid point ", in.neighbor_tasks[i].grid_index, ", ",
            in.neighbor_tasks[i].perturbation, ": did not converge"));
      }
    }
    ReducedTable t;
    t.table_json = nlohmann::json{{"table", "fake"}, {"neighbors", in.neighbor_result_json.size()}}.dump();
    storage::GainPointRecord p;
    p.energy_to_go_ft = 100.0;
    t.points.push_back(p);
    return t;
  }
  absl::StatusOr<std::shared_ptr<const TableView>> LoadTable(const std::string&) override {
    return std::shared_ptr<const TableView>(std::make_shared<FakeTable>());
  }
  std::atomic<int> reductions{0};
};

}  // namespace gtgen::testing

#endif  // GTGEN_TESTS_TESTING_FAKE_JOB_NUMERICS_H_
