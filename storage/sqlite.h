// A thin RAII layer over the SQLite C API: a connection, prepared statements
// and transactions, with every error as an absl::Status that names the call:
//   SQLITE_BUSY / SQLITE_LOCKED          -> UNAVAILABLE (retry the same call)
//   SQLITE_CORRUPT / SQLITE_NOTADB       -> DATA_LOSS
//   SQLITE_CONSTRAINT                    -> FAILED_PRECONDITION
//   anything else                        -> INTERNAL
// Not thread-safe: one Database is used by one thread at a time (Store holds
// a mutex around it). A Statement must not outlive its Database.
#ifndef GTGEN_STORAGE_SQLITE_H_
#define GTGEN_STORAGE_SQLITE_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>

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

  // true: a row is available; false: done.
  absl::StatusOr<bool> Step();
  // Steps to the end (for statements without rows).
  absl::Status Run();

  // Columns are 0-based, as in SQLite.
  int64_t ColumnInt(int column) const;
  double ColumnDouble(int column) const;
  std::string ColumnText(int column) const;
  bool ColumnIsNull(int column) const;

 private:
  friend class Database;
  Statement(Database* db, sqlite3_stmt* stmt, std::string sql);
  Database* db_;
  sqlite3_stmt* stmt_;
  std::string sql_;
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
  explicit Database(sqlite3* db) : db_(db) {}
  sqlite3* db_;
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
