#include "storage/sqlite.h"

#include <gtest/gtest.h>

#include <string>

namespace gtgen::storage {
namespace {

std::unique_ptr<Database> OpenWithTable() {
  auto db = Database::Open(":memory:");
  EXPECT_TRUE(db.ok()) << db.status();
  EXPECT_TRUE((*db)->Exec("CREATE TABLE t (k INTEGER PRIMARY KEY, v TEXT)").ok());
  return std::move(*db);
}

absl::StatusOr<std::string> ValueOf(Database* db, int64_t key) {
  auto st = db->Prepare("SELECT v FROM t WHERE k = ?");
  if (!st.ok()) return st.status();
  st->Bind(1, key);
  auto row = st->Step();
  if (!row.ok()) return row.status();
  if (!*row) return std::string("<none>");
  return st->ColumnIsNull(0) ? std::string("<null>") : st->ColumnText(0);
}

TEST(StatementCache, ATextIsCompiledOnceAndReusedResetWithItsBindingsCleared) {
  auto db = OpenWithTable();
  for (int k = 1; k <= 3; ++k) {
    auto st = db->Prepare("INSERT INTO t (k, v) VALUES (?, ?)");
    ASSERT_TRUE(st.ok()) << st.status();
    if (k < 3) {
      st->Bind(1, k).Bind(2, "v" + std::to_string(k));
    } else {
      st->Bind(1, k);  // v unbound: the earlier binding must not leak in
    }
    ASSERT_TRUE(st->Run().ok());
  }
  EXPECT_EQ(db->statements_compiled(), 1);
  EXPECT_EQ(*ValueOf(db.get(), 1), "v1");
  EXPECT_EQ(*ValueOf(db.get(), 2), "v2");
  EXPECT_EQ(*ValueOf(db.get(), 3), "<null>");
  EXPECT_EQ(*ValueOf(db.get(), 4), "<none>");
  EXPECT_EQ(db->statements_compiled(), 2);  // one INSERT, one SELECT
}

TEST(StatementCache, AStatementLeftMidResultIsResetBeforeItsReuse) {
  auto db = OpenWithTable();
  ASSERT_TRUE(db->Exec("INSERT INTO t VALUES (1, 'a'), (2, 'b'), (3, 'c')").ok());
  const char* sql = "SELECT v FROM t ORDER BY k";
  {
    auto st = db->Prepare(sql);
    ASSERT_TRUE(st.ok());
    ASSERT_TRUE(*st->Step());
    EXPECT_EQ(st->ColumnText(0), "a");  // two rows left unread
  }
  auto st = db->Prepare(sql);
  ASSERT_TRUE(st.ok());
  ASSERT_TRUE(*st->Step());
  EXPECT_EQ(st->ColumnText(0), "a");  // from the start again
  EXPECT_EQ(db->statements_compiled(), 1);
}

TEST(StatementCache, TheSameTextTwiceAtOnceGivesTwoIndependentStatements) {
  auto db = OpenWithTable();
  ASSERT_TRUE(db->Exec("INSERT INTO t VALUES (1, 'a'), (2, 'b')").ok());
  const char* sql = "SELECT v FROM t WHERE k = ?";
  {
    auto outer = db->Prepare(sql);
    ASSERT_TRUE(outer.ok());
    outer->Bind(1, 1);
    ASSERT_TRUE(*outer->Step());
    {
      auto inner = db->Prepare(sql);  // the cached one is in use
      ASSERT_TRUE(inner.ok());
      inner->Bind(1, 2);
      ASSERT_TRUE(*inner->Step());
      EXPECT_EQ(inner->ColumnText(0), "b");
    }
    EXPECT_EQ(outer->ColumnText(0), "a");  // untouched by the inner one
    EXPECT_EQ(db->statements_compiled(), 2);
  }
  EXPECT_EQ(*ValueOf(db.get(), 2), "b");  // the cached one again, no new compile
  EXPECT_EQ(db->statements_compiled(), 2);
}

TEST(StatementCache, AFailedStepLeavesTheCachedStatementUsable) {
  auto db = OpenWithTable();
  const char* sql = "INSERT INTO t (k, v) VALUES (?, ?)";
  {
    auto st = db->Prepare(sql);
    st->Bind(1, 1).Bind(2, "a");
    ASSERT_TRUE(st->Run().ok());
  }
  {
    auto st = db->Prepare(sql);
    st->Bind(1, 1).Bind(2, "again");
    const absl::Status s = st->Run();
    EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition) << s;  // primary key
    EXPECT_NE(s.message().find("step 'INSERT INTO t"), std::string_view::npos) << s;
  }
  {
    auto st = db->Prepare(sql);
    st->Bind(1, 2).Bind(2, "b");
    EXPECT_TRUE(st->Run().ok());
  }
  EXPECT_EQ(*ValueOf(db.get(), 2), "b");
  EXPECT_EQ(db->statements_compiled(), 2);
}

TEST(StatementCache, CachedStatementsFollowASchemaChange) {
  auto db = OpenWithTable();
  ASSERT_TRUE(db->Exec("INSERT INTO t VALUES (1, 'a')").ok());
  const char* sql = "SELECT * FROM t";
  {
    auto st = db->Prepare(sql);
    ASSERT_TRUE(*st->Step());
    EXPECT_EQ(st->ColumnText(1), "a");
  }
  ASSERT_TRUE(db->Exec("ALTER TABLE t ADD COLUMN w TEXT DEFAULT 'x'").ok());
  auto st = db->Prepare(sql);
  ASSERT_TRUE(*st->Step());
  EXPECT_EQ(st->ColumnText(2), "x");  // SQLite re-compiles it for the new schema
}

TEST(StatementCache, AMovedOneOffStatementNamesItsTextInErrors) {
  auto db = OpenWithTable();
  ASSERT_TRUE(db->Exec("INSERT INTO t VALUES (5, 'a')").ok());
  const char* sql = "INSERT INTO t (k) VALUES (?)";
  auto cached = db->Prepare(sql);
  auto one_off = db->Prepare(sql);  // the cached one is in use
  ASSERT_TRUE(cached.ok() && one_off.ok());
  Statement moved(std::move(*one_off));
  moved.Bind(1, 5);
  const absl::Status s = moved.Run();
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition) << s;
  EXPECT_NE(s.message().find("step 'INSERT INTO t (k) VALUES"), std::string_view::npos) << s;
}

}  // namespace
}  // namespace gtgen::storage
