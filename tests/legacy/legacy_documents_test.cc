// What users stored with earlier versions still loads (tests/data/legacy):
// a schema-2 coordinator database (commit 7c418a3) with a constant-weight and
// a variable-mass job, and a table exported then. Today's code opens the
// database (migrating it), reads every stored result document (written before
// results stated their system), reduces each job again from its stored task
// results to the same table, and answers the stored queries with the same
// numbers; the exported table file loads and answers them too.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/gain_table.h"
#include "core/result_json.h"
#include "server/core_job_numerics.h"
#include "storage/store.h"

namespace gtgen {
namespace {

// Queries of a stored table agree exactly: the same spline, the same numbers.
const char* const kQueryFields[] = {"energy_ft",        "h_ft",
                                    "gamma_rad",        "cl",
                                    "dcl_dh_per_ft",    "dcl_dgamma_per_rad",
                                    "exact_dcl_dh_per_ft", "exact_dcl_dgamma_per_rad"};
const double kQueryEnergiesToGoFt[] = {100.0, 1000.0, 20000.0};

std::string LegacyPath(const std::string& name) {
  return std::string(GTGEN_SOURCE_DIR) + "/tests/data/legacy/" + name;
}

std::vector<nlohmann::json> StoredQueries() {
  std::ifstream in(LegacyPath("schema2_queries.jsonl"));
  std::string all((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  // The answers were printed pretty, one after the other.
  std::vector<nlohmann::json> out;
  size_t pos = 0;
  while ((pos = all.find('{', pos)) != std::string::npos) {
    int depth = 0;
    size_t end = pos;
    for (; end < all.size(); ++end) {
      if (all[end] == '{') ++depth;
      if (all[end] == '}' && --depth == 0) break;
    }
    out.push_back(nlohmann::json::parse(all.substr(pos, end - pos + 1)));
    pos = end + 1;
  }
  return out;
}

void ExpectAnswers(const server::TableView& table, const std::vector<nlohmann::json>& want,
                   size_t first) {
  for (size_t q = 0; q < 3; ++q) {
    auto got = table.Query(kQueryEnergiesToGoFt[q], 0.0);
    ASSERT_TRUE(got.ok()) << got.status();
    const nlohmann::json& w = want.at(first + q);
    const double values[] = {got->energy_ft,        got->h_ft,
                             got->gamma_rad,        got->cl,
                             got->dcl_dh_per_ft,    got->dcl_dgamma_per_rad,
                             got->exact_dcl_dh_per_ft, got->exact_dcl_dgamma_per_rad};
    for (size_t f = 0; f < std::size(kQueryFields); ++f) {
      EXPECT_EQ(values[f], w.at(kQueryFields[f]).get<double>())
          << kQueryFields[f] << " at energy-to-go " << kQueryEnergiesToGoFt[q];
    }
  }
}

class LegacyDatabase : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("gtgen_legacy_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(dir_);
    db_ = (dir_ / "gtgen.db").string();
    std::filesystem::copy_file(LegacyPath("schema2_f4_two_jobs.db"), db_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::filesystem::path dir_;
  std::string db_;
};

TEST_F(LegacyDatabase, StoredJobsReduceAgainToTheSameTablesAndAnswers) {
  auto store = storage::Store::Open(db_);
  ASSERT_TRUE(store.ok()) << store.status();
  auto version = (*store)->SchemaVersion();
  ASSERT_TRUE(version.ok());
  EXPECT_GE(*version, 2);
  server::CoreJobNumerics numerics;
  const std::vector<nlohmann::json> queries = StoredQueries();
  ASSERT_EQ(queries.size(), 6u);
  for (int64_t job : {1, 2}) {
    SCOPED_TRACE("job " + std::to_string(job));
    auto inputs = (*store)->LoadJobInputs(job);
    ASSERT_TRUE(inputs.ok()) << inputs.status();
    ASSERT_EQ(inputs->neighbor_result_json.size(), 30u);  // 6 grid points x 5
    for (const std::string& r : inputs->neighbor_result_json) {
      ASSERT_FALSE(nlohmann::json::parse(r).contains("system"));  // written before the field
    }
    // The stored table answers as it did.
    auto stored_json = (*store)->GetTable(job);
    ASSERT_TRUE(stored_json.ok()) << stored_json.status();
    auto stored = numerics.LoadTable(*stored_json);
    ASSERT_TRUE(stored.ok()) << stored.status();
    ExpectAnswers(**stored, queries, 3 * (job - 1));
    // Reduced again by today's code from the stored documents: the same table.
    auto reduced = numerics.BuildTable(*inputs);
    ASSERT_TRUE(reduced.ok()) << reduced.status();
    auto again = numerics.LoadTable(reduced->table_json);
    ASSERT_TRUE(again.ok()) << again.status();
    ExpectAnswers(**again, queries, 3 * (job - 1));
    // The stored nominal reads in its system.
    auto nominal = core::NominalResultFromJson(nlohmann::json::parse(inputs->nominal_result_json[0]));
    ASSERT_TRUE(nominal.ok()) << nominal.status();
    EXPECT_EQ(nominal->system,
              job == 2 ? core::SystemKind::kVariableMass : core::SystemKind::kConstantWeight);
    EXPECT_EQ(nominal->solution.nodes.at(0).size(), job == 2 ? 8 : 6);
  }
}

TEST(LegacyTableFile, ExportedTableLoadsAndAnswersAsStored) {
  std::ifstream in(LegacyPath("table_format_v1_f4_grid6.json"));
  auto table = core::GainTable::FromJson(nlohmann::json::parse(in));
  ASSERT_TRUE(table.ok()) << table.status();
  const std::vector<nlohmann::json> queries = StoredQueries();
  for (size_t q = 0; q < 3; ++q) {
    auto got = table->Query(kQueryEnergiesToGoFt[q]);
    ASSERT_TRUE(got.ok()) << got.status();
    EXPECT_EQ(got->cl, queries.at(q).at("cl").get<double>());
    EXPECT_EQ(got->dcl_dh_per_ft, queries.at(q).at("dcl_dh_per_ft").get<double>());
    EXPECT_EQ(got->dcl_dgamma_per_rad, queries.at(q).at("dcl_dgamma_per_rad").get<double>());
  }
}

}  // namespace
}  // namespace gtgen
