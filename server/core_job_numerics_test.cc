#include "server/core_job_numerics.h"

#include <unistd.h>

#include <filesystem>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/result_json.h"
#include "proto/conversion.h"
#include "storage/store.h"

namespace gtgen::server {
namespace {

using ::testing::HasSubstr;

// The schema-2 database of tests/data/legacy (commit 7c418a3): a
// constant-weight job (1) and a variable-mass job (2) of real F-4 results,
// 6 grid points x 5 neighbor results each, copied to a temporary file.
class CoordinatorReductionTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("gtgen_reduction_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(dir_);
    const std::string db = (dir_ / "gtgen.db").string();
    std::filesystem::copy_file(
        std::string(GTGEN_SOURCE_DIR) + "/tests/data/legacy/schema2_f4_two_jobs.db", db);
    auto store = storage::Store::Open(db);
    ASSERT_TRUE(store.ok()) << store.status();
    store_ = std::move(*store);
  }
  void TearDown() override {
    store_.reset();
    std::filesystem::remove_all(dir_);
  }

  // The job's inputs as stored (its rows have no reduction records: they
  // were stored before schema 6), and the same with each neighbor result's
  // record as a worker sends it today (proto::ToResultSummary of the
  // document) in place of its document.
  void Inputs(int64_t job, storage::JobInputs* documents, storage::JobInputs* records) {
    auto in = store_->LoadJobInputs(job);
    ASSERT_TRUE(in.ok()) << in.status();
    *documents = *in;
    ASSERT_EQ(documents->neighbor_reduction_record.size(), documents->neighbor_result_json.size());
    for (const std::string& r : documents->neighbor_reduction_record) ASSERT_TRUE(r.empty());
    auto options = numerics_.ParseOptions(documents->options_json);
    ASSERT_TRUE(options.ok()) << options.status();
    *records = *documents;
    for (size_t i = 0; i < records->neighbor_result_json.size(); ++i) {
      auto result = core::NeighborResultFromJson(
          nlohmann::json::parse(documents->neighbor_result_json[i]), core::SystemOf(*options));
      ASSERT_TRUE(result.ok()) << result.status();
      records->neighbor_reduction_record[i] = proto::ToResultSummary(*result).SerializeAsString();
      records->neighbor_result_json[i] = "";  // not read
    }
  }

  std::filesystem::path dir_;
  std::unique_ptr<storage::Store> store_;
  CoreJobNumerics numerics_;
};

// A job reduced from its results' reduction records (ResultSummary.reduction,
// stored apart from result_json) gives the table its documents give, byte for
// byte, and the same gain points.
TEST_F(CoordinatorReductionTest, RecordsGiveTheTableTheDocumentsGiveByteForByte) {
  for (int64_t job : {1, 2}) {
    SCOPED_TRACE("job " + std::to_string(job));
    storage::JobInputs documents, records;
    Inputs(job, &documents, &records);
    ASSERT_EQ(records.neighbor_result_json.size(), 30u);
    auto from_documents = numerics_.BuildTable(documents);
    ASSERT_TRUE(from_documents.ok()) << from_documents.status();
    auto from_records = numerics_.BuildTable(records);
    ASSERT_TRUE(from_records.ok()) << from_records.status();
    EXPECT_EQ(from_records->table_json, from_documents->table_json);
    ASSERT_EQ(from_records->points.size(), from_documents->points.size());
    for (size_t k = 0; k < from_records->points.size(); ++k) {
      EXPECT_EQ(storage::GainPointColumnValues(from_records->points[k]),
                storage::GainPointColumnValues(from_documents->points[k]));
    }
    // Some results with a record, the others without (stored before schema
    // 6, or by an older worker): the same table.
    storage::JobInputs mixed = records;
    for (size_t i = 0; i < mixed.neighbor_result_json.size(); i += 2) {
      mixed.neighbor_reduction_record[i] = "";
      mixed.neighbor_result_json[i] = documents.neighbor_result_json[i];
    }
    auto from_mixed = numerics_.BuildTable(mixed);
    ASSERT_TRUE(from_mixed.ok()) << from_mixed.status();
    EXPECT_EQ(from_mixed->table_json, from_documents->table_json);
    // The documents as the coordinator stores converged results now, without
    // their solution (core::ConvergedNeighborRecord), read by the reduction
    // where a result has no record: the same table.
    storage::JobInputs without_solution = documents;
    size_t bytes_before = 0, bytes_after = 0;
    for (size_t i = 0; i < without_solution.neighbor_result_json.size(); ++i) {
      if (!documents.neighbor_converged[i]) continue;  // kept whole
      without_solution.neighbor_result_json[i] =
          core::ConvergedNeighborRecord(documents.neighbor_result_json[i]);
      EXPECT_FALSE(
          nlohmann::json::parse(without_solution.neighbor_result_json[i]).contains("solution"));
      bytes_before += documents.neighbor_result_json[i].size();
      bytes_after += without_solution.neighbor_result_json[i].size();
    }
    EXPECT_LT(bytes_after * 4, bytes_before);
    auto from_without = numerics_.BuildTable(without_solution);
    ASSERT_TRUE(from_without.ok()) << from_without.status();
    EXPECT_EQ(from_without->table_json, from_documents->table_json);
    for (size_t i = 1; i < mixed.neighbor_result_json.size(); i += 2) {
      mixed.neighbor_result_json[i] = without_solution.neighbor_result_json[i];
      mixed.neighbor_reduction_record[i] = "";
    }
    from_mixed = numerics_.BuildTable(mixed);
    ASSERT_TRUE(from_mixed.ok()) << from_mixed.status();
    EXPECT_EQ(from_mixed->table_json, from_documents->table_json);
  }
}

// A record that does not fit its task or its job fails the reduction naming
// the task and the field.
TEST_F(CoordinatorReductionTest, ARecordThatDoesNotFitIsFoundNamingTheField) {
  storage::JobInputs documents, records;
  Inputs(1, &documents, &records);
  const storage::TaskRecord& task = records.neighbor_tasks[3];
  const std::string where = "job 1, task " + std::to_string(task.id) + ": reduction record: ";
  v1::ResultSummary summary;
  ASSERT_TRUE(summary.ParseFromString(records.neighbor_reduction_record[3]));
  struct Case {
    std::string name;
    std::function<void(v1::ResultSummary*)> change;
    std::string field;
  };
  const std::vector<Case> cases = {
      {"grid point", [](v1::ResultSummary* s) { s->set_grid_index(s->grid_index() + 1); },
       "task.grid_index="},
      {"perturbation",
       [](v1::ResultSummary* s) {
         s->set_perturbation(s->perturbation() == "plus_h" ? "minus_h" : "plus_h");
       },
       "task.perturbation="},
      {"system", [](v1::ResultSummary* s) { s->mutable_reduction()->set_system("variable_mass"); },
       "summary.reduction.system='variable_mass', but the job's is 'constant_weight'"},
      {"unknown system", [](v1::ResultSummary* s) { s->mutable_reduction()->set_system("x"); },
       "summary.reduction.system: unknown system 'x'"},
      {"not finite",
       [](v1::ResultSummary* s) {
         s->mutable_reduction()->set_cl0(std::numeric_limits<double>::quiet_NaN());
       },
       "summary.reduction.cl0=nan: not a finite number"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    storage::JobInputs bad = records;
    v1::ResultSummary changed = summary;
    c.change(&changed);
    bad.neighbor_reduction_record[3] = changed.SerializeAsString();
    auto table = numerics_.BuildTable(bad);
    EXPECT_EQ(table.status().code(), absl::StatusCode::kInvalidArgument) << table.status();
    EXPECT_THAT(std::string(table.status().message()), HasSubstr(where));
    EXPECT_THAT(std::string(table.status().message()), HasSubstr(c.field));
  }
  storage::JobInputs unreadable = records;
  unreadable.neighbor_reduction_record[3] = "\xff\xff\xff";
  auto table = numerics_.BuildTable(unreadable);
  EXPECT_EQ(table.status().code(), absl::StatusCode::kInvalidArgument) << table.status();
  EXPECT_THAT(std::string(table.status().message()), HasSubstr(where + "not a ResultSummary"));
}

// A result stored as not converged is read from its document even with a
// record (the reduction reports its attempts from it).
TEST_F(CoordinatorReductionTest, AnUnconvergedResultIsReadFromItsDocument) {
  storage::JobInputs documents, records;
  Inputs(1, &documents, &records);
  records.neighbor_converged[5] = false;
  records.neighbor_result_json[5] = documents.neighbor_result_json[5];
  auto table = numerics_.BuildTable(records);
  // Its document says it converged: the stored convergence does not fit.
  EXPECT_EQ(table.status().code(), absl::StatusCode::kInvalidArgument) << table.status();
  EXPECT_THAT(std::string(table.status().message()), HasSubstr(": result_json: "));
  EXPECT_THAT(std::string(table.status().message()), HasSubstr("stored as not converged"));
}

}  // namespace
}  // namespace gtgen::server
