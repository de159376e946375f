// A thin RAII layer over the SQLite C API: a connection, prepared statements
// and transactions, with every error as an absl::Status that names the call:
//   SQLITE_BUSY / SQLITE_LOCKED          -> UNAVAILABLE (retry the same call)
//   SQLITE_CORRUPT / SQLITE_NOTADB       -> DATA_LOSS
//   SQLITE_CONSTRAINT                    -> FAILED_PRECONDITION
//   anything else                        -> INTERNAL
// Not thread-safe: one Database is used by one thread at a time (Store holds
// a mutex around it). A Statement must not outlive its Database.
//
// Prepared statements are cached by their SQL text: Prepare() hands out the
// cached statement when it is not in use (compiled once per connection), and a
// Statement returns it to the cache, reset and with its bindings cleared, when
// it is destroyed. A second Statement of the same text while the first is
// alive is prepared afresh and finalized after use.
#ifndef GTGEN_STORAGE_SQLITE_H_
#define GTGEN_STORAGE_SQLITE_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <unordered_map>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

struct sqlite3;
struct sqlite3_stmt;

namespace gtgen::storage {

class Database;

class Statement {
 public:
  Statement(Statement&& other) noexcept;
  Statement& operator=(Statement&&) = delete;
  Statement(const Statement&) = delete;
  ~Statement();

  // Parameters are 1-based, as in SQLite.
  Statement& Bind(int index, int64_t value);
  Statement& Bind(int index, int value) { return Bind(index, static_cast<int64_t>(value)); }
  Statement& Bind(int index, double value);
  Statement& Bind(int index, std::string_view text);
  Statement& Bind(int index, const char* text) { return Bind(index, std::string_view(text)); }
  Statement& Bind(int index, const std::string& text) { return Bind(index, std::string_view(text)); }
  Statement& BindNull(int index);
  // Bytes as a BLOB (may hold NULs; no text encoding).
  Statement& BindBlob(int index, std::string_view bytes);
  // As Bind(index, text), without copying: `text` must stay unchanged and
  // alive until this Statement is destroyed (for large values).
  Statement& BindUnowned(int index, std::string_view text);

  // true: a row is available; false: done.
  absl::StatusOr<bool> Step();
  // Steps to the end (for statements without rows).
  absl::Status Run();

  // Columns are 0-based, as in SQLite.
  int64_t ColumnInt(int column) const;
  double ColumnDouble(int column) const;
  std::string ColumnText(int column) const;
  std::string ColumnBlob(int column) const;  // "" for NULL
  bool ColumnIsNull(int column) const;

 private:
  friend class Database;
  Statement(Database* db, sqlite3_stmt* stmt, const std::string* sql, bool* in_use);
  Database* db_;
  sqlite3_stmt* stmt_;
  const std::string* sql_;  // the cache entry's text, or owned_sql_
  std::string owned_sql_;   // for a statement outside the cache
  bool* in_use_;            // the cache entry's flag; nullptr outside the cache
  absl::Status bind_status_;
};

class Database {
 public:
  // `path` is a file name or ":memory:". Creates the file if missing.
  static absl::StatusOr<std::unique_ptr<Database>> Open(const std::string& path);
  ~Database();
  Database(const Database&) = delete;
  Database& operator=(const Database&) = delete;

  absl::Status Exec(std::string_view sql);
  absl::StatusOr<Statement> Prepare(std::string_view sql);
  int64_t LastInsertRowId() const;
  // Statements compiled by sqlite3_prepare (cache misses and uncached
  // duplicates), for tests of the cache.
  int64_t statements_compiled() const { return statements_compiled_; }
  int Changes() const;

  // Fault injection for tests: when set, it is called before every statement
  // step and Exec with the SQL text; a non-OK status is returned instead of
  // running it (as if SQLite had failed there).
  void SetFaultInjector(std::function<absl::Status(std::string_view sql)> injector) {
    fault_injector_ = std::move(injector);
  }

  // The error status for SQLite result code `rc` at `what`.
  absl::Status Error(int rc, std::string_view what) const;

 private:
  friend class Statement;
  struct CachedStatement {
    std::string sql;
    sqlite3_stmt* stmt = nullptr;
    bool in_use = false;
  };
  explicit Database(sqlite3* db) : db_(db) {}
  sqlite3* db_;
  // Node-based: entries keep their addresses while Statements point at them.
  std::unordered_map<std::string, std::unique_ptr<CachedStatement>> cache_;
  int64_t statements_compiled_ = 0;
  std::function<absl::Status(std::string_view)> fault_injector_;
};

// BEGIN IMMEDIATE on construction (check status()); ROLLBACK in the destructor
// unless Commit() succeeded. One Transaction per state change.
class Transaction {
 public:
  explicit Transaction(Database* db);
  ~Transaction();
  Transaction(const Transaction&) = delete;
  Transaction& operator=(const Transaction&) = delete;
  const absl::Status& status() const { return status_; }
  absl::Status Commit();

 private:
  Database* db_;
  absl::Status status_;
  bool done_ = false;
};

}  // namespace gtgen::storage

#endif  // GTGEN_STORAGE_SQLITE_H_
