#include "server/gain_points.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/gain_lattice.h"

namespace gtgen::server {
namespace {

constexpr double kNotApplicable = std::numeric_limits<double>::quiet_NaN();
constexpr int kGridPoints = 3;
const std::vector<double> kHeadingsDeg = {0.0, 10.0};

TEST(GainPoints, AGridPointBecomesItsRowFieldForField) {
  core::GridPoint p;
  p.index = 7;
  p.energy_ft = 1;
  p.energy_to_go_ft = 2;
  p.time_s = 3;
  p.h_ft = 4;
  p.gamma_rad = 5;
  p.cl = 6;
  p.dcl_dh_per_ft = 7;
  p.dcl_dgamma_per_rad = 8;
  p.agreement_digits_h = 9;
  p.agreement_digits_gamma = 10;
  p.exact_dcl_dh_per_ft = 11;
  p.exact_dcl_dgamma_per_rad = 12;
  const storage::GainPointRecord g = ToGainPointRecord(p, /*heading_index=*/2, 30.0);
  EXPECT_EQ(g.heading_index, 2);
  EXPECT_EQ(g.grid_index, 7);
  EXPECT_EQ(g.heading_to_go_deg, 30.0);
  EXPECT_EQ(g.energy_ft, 1);
  EXPECT_EQ(g.energy_to_go_ft, 2);
  EXPECT_EQ(g.time_s, 3);
  EXPECT_EQ(g.h_ft, 4);
  EXPECT_EQ(g.gamma_rad, 5);
  EXPECT_EQ(g.cl, 6);
  EXPECT_EQ(g.dcl_dh_per_ft, 7);
  EXPECT_EQ(g.dcl_dgamma_per_rad, 8);
  EXPECT_EQ(g.agreement_digits_h, 9);
  EXPECT_EQ(g.agreement_digits_gamma, 10);
  EXPECT_EQ(g.exact_dcl_dh_per_ft, 11);
  EXPECT_EQ(g.exact_dcl_dgamma_per_rad, 12);
  EXPECT_FALSE(g.lattice.has_value());
}

// A 3 x 2 lattice table whose every stored value is its own number; the
// symmetric table (heading 0) has values of its own too, and one point at
// heading 10 has no applicable h digits.
core::GainTable SmallLatticeTable() {
  std::vector<core::GridPoint> grid;
  std::vector<core::LatticePoint> lattice;
  double next = 1.0;
  for (int i = 0; i < kGridPoints; ++i) {
    core::GridPoint g;
    g.index = i;
    g.energy_to_go_ft = 1000.0 / (i + 1);
    g.energy_ft = 60000.0 - g.energy_to_go_ft;
    g.time_s = 10.0 * i;
    g.h_ft = 20000.0 + 100 * i;
    g.gamma_rad = 0.01 * (i + 1);
    g.cl = 0.3 + 0.01 * i;
    g.dcl_dh_per_ft = -1e-5 * (i + 1);
    g.dcl_dgamma_per_rad = -0.2 * (i + 1);
    g.agreement_digits_h = 5.0 + i;
    g.agreement_digits_gamma = 6.0 + i;
    g.exact_dcl_dh_per_ft = -1.1e-5 * (i + 1);
    g.exact_dcl_dgamma_per_rad = -0.21 * (i + 1);
    grid.push_back(g);
    for (int j = 0; j < static_cast<int>(kHeadingsDeg.size()); ++j) {
      core::LatticePoint p;
      p.grid_index = i;
      p.heading_index = j;
      p.heading_to_go_deg = kHeadingsDeg[j];
      p.energy_ft = g.energy_ft;
      p.energy_to_go_ft = g.energy_to_go_ft;
      p.time_s = g.time_s;
      for (double& v : p.values) v = (next += 0.125);
      p.agreement_digits_h = (i == 1 && j == 1) ? kNotApplicable : 4.5 + i;
      p.agreement_digits_gamma = 5.5 + j;
      p.agreement_digits_psi = j == 0 ? kNotApplicable : 3.25 + i;
      lattice.push_back(p);
    }
  }
  const nlohmann::json metadata = {
      {"lattice", {{"headings_deg", kHeadingsDeg}, {"points", lattice.size()}}}};
  auto table = core::GainTable::CreateWithLattice(core::DashPoint{}, grid, metadata, lattice);
  EXPECT_TRUE(table.ok()) << table.status();
  return *table;
}

// Every column of `row` is the field of the same name of `entry` (its
// `index` is the row's grid_index), a NULL column a null field, and every
// field of `entry` is a column.
void ExpectRowIsEntry(const storage::GainPointRecord& row, const nlohmann::json& entry,
                      const std::string& where) {
  std::set<std::string> columns;
  for (const auto& [name, value] : storage::GainPointColumnValues(row)) {
    columns.insert(name);
    ASSERT_TRUE(entry.contains(name)) << where << ": column " << name << " not in the entry";
    const nlohmann::json& field = entry.at(name);
    if (!value) {
      EXPECT_TRUE(field.is_null()) << where << ": " << name << " NULL, entry " << field;
    } else {
      ASSERT_TRUE(field.is_number()) << where << ": " << name << " = " << *value << ", entry "
                                     << field;
      EXPECT_EQ(*value, field.get<double>()) << where << ": " << name;
    }
  }
  for (const auto& [key, field] : entry.items()) {
    EXPECT_TRUE(columns.count(key == "index" ? "grid_index" : key) > 0)
        << where << ": entry field " << key << " has no column";
  }
}

TEST(GainPoints, ALatticeTablesRowsAreItsGainsEntriesFieldForField) {
  const core::GainTable table = SmallLatticeTable();
  const nlohmann::json gains = table.ToJson().at("gains");
  const std::vector<storage::GainPointRecord> rows = GainPointRecords(table);
  ASSERT_EQ(rows.size(), gains.size());
  ASSERT_EQ(rows.size(), kGridPoints * kHeadingsDeg.size());
  for (size_t k = 0; k < rows.size(); ++k) {
    ASSERT_TRUE(rows[k].lattice.has_value()) << "row " << k;
    ExpectRowIsEntry(rows[k], gains[k], "row " + std::to_string(k));
  }
  // Heading 0 has no psi digits; the point without h digits has none either.
  EXPECT_TRUE(std::isnan(rows[0].lattice->agreement_digits_psi));
  EXPECT_TRUE(std::isnan(rows[3].agreement_digits_h));
  EXPECT_EQ(rows[3].heading_index, 1);
  EXPECT_EQ(rows[3].grid_index, 1);
}

TEST(GainPoints, ASymmetricTablesRowsHaveNoLatticeFields) {
  const core::GainTable lattice = SmallLatticeTable();
  auto table = core::GainTable::Create(core::DashPoint{}, lattice.points(), nlohmann::json::object());
  ASSERT_TRUE(table.ok()) << table.status();
  const nlohmann::json gains = table->ToJson().at("gains");
  const std::vector<storage::GainPointRecord> rows = GainPointRecords(*table);
  ASSERT_EQ(rows.size(), static_cast<size_t>(kGridPoints));
  for (size_t k = 0; k < rows.size(); ++k) {
    EXPECT_FALSE(rows[k].lattice.has_value());
    // The entry has only the symmetric fields: the lattice columns are NULL.
    for (const auto& [name, value] : storage::GainPointColumnValues(rows[k])) {
      if (gains[k].contains(name) || name == "grid_index" || name == "heading_index" ||
          name == "heading_to_go_deg") {
        ASSERT_TRUE(value.has_value()) << name;
        if (gains[k].contains(name)) {
          EXPECT_EQ(*value, gains[k].at(name).get<double>()) << name;
        }
      } else {
        EXPECT_FALSE(value.has_value()) << name << " of a symmetric point";
      }
    }
  }
}

// Stored and read back, a 3-D job's rows are still its gains entries.
TEST(GainPoints, StoredLatticeRowsReadBackAsTheGainsEntries) {
  auto store = storage::Store::Open(":memory:");
  ASSERT_TRUE(store.ok()) << store.status();
  storage::NewTask nominal;
  auto job = (*store)->CreateJob({"jet", "{}", {}}, "{}", 1, {nominal}, 1000);
  ASSERT_TRUE(job.ok()) << job.status();
  auto worker = (*store)->RegisterWorker("host", 1, 1, 1000);
  ASSERT_TRUE(worker.ok());
  ASSERT_TRUE((*store)->LeaseTask(*worker, 1000, 1000).ok());  // the job RUNNING
  const core::GainTable table = SmallLatticeTable();
  ASSERT_TRUE((*store)->FinishJob(*job, "{}", GainPointRecords(table), 2000).ok());
  auto rows = (*store)->GetGainPoints(*job);
  ASSERT_TRUE(rows.ok()) << rows.status();
  const nlohmann::json gains = table.ToJson().at("gains");
  ASSERT_EQ(rows->size(), gains.size());
  for (const nlohmann::json& entry : gains) {
    const auto row = std::find_if(rows->begin(), rows->end(), [&](const auto& r) {
      return r.heading_index == entry.at("heading_index").get<int>() &&
             r.grid_index == entry.at("grid_index").get<int>();
    });
    ASSERT_NE(row, rows->end()) << entry.dump();
    ExpectRowIsEntry(*row, entry, entry.at("grid_index").dump() + "/" +
                                      entry.at("heading_index").dump());
  }
}

}  // namespace
}  // namespace gtgen::server
