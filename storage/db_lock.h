// One coordinator per database: an exclusive lock on a lock file beside the
// SQLite file (`<db>.lock`, flock(2), released by the kernel when the holder
// exits or dies, so a SIGKILLed coordinator leaves no stale lock). The file
// holds the holder's pid and listen address, for the error a second
// coordinator gets. The lock file itself is never removed (removing it
// would let two processes lock two different files of one name).
#ifndef GTGEN_STORAGE_DB_LOCK_H_
#define GTGEN_STORAGE_DB_LOCK_H_

#include <memory>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace gtgen::storage {

class DatabaseLock {
 public:
  // The lock file of `db_path`: its absolute, symlink-resolved path + ".lock".
  static std::string LockPathFor(const std::string& db_path);
  // Takes the lock of `db_path` and writes `pid <this pid>` and `listen
  // <listen>` into it. FAILED_PRECONDITION naming the holder's pid and
  // address (as it wrote them) if another process, or another DatabaseLock
  // of this process, holds it; INTERNAL if the lock file cannot be opened.
  static absl::StatusOr<std::unique_ptr<DatabaseLock>> Acquire(const std::string& db_path,
                                                               const std::string& listen);
  ~DatabaseLock();  // releases the lock
  DatabaseLock(const DatabaseLock&) = delete;
  DatabaseLock& operator=(const DatabaseLock&) = delete;

  // Rewrites the holder's address (once the port is bound).
  absl::Status SetListen(const std::string& listen);
  const std::string& path() const { return path_; }

 private:
  DatabaseLock(int fd, std::string path) : fd_(fd), path_(std::move(path)) {}
  absl::Status WriteHolder(const std::string& listen);
  int fd_ = -1;
  std::string path_;
};

}  // namespace gtgen::storage

#endif  // GTGEN_STORAGE_DB_LOCK_H_
