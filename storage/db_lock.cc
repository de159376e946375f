#include "storage/db_lock.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "absl/strings/strip.h"

namespace gtgen::storage {
namespace {

// What the holder wrote (at most this much is read back into an error).
constexpr size_t kMaxHolderBytes = 512;

// "pid 123\nlisten 127.0.0.1:50051\n" -> "pid 123, listening on 127.0.0.1:50051".
std::string DescribeHolder(const std::string& text) {
  std::istringstream in(text);
  std::string line, pid, listen;
  while (std::getline(in, line)) {
    absl::string_view rest = line;
    if (absl::ConsumePrefix(&rest, "pid ")) pid = std::string(rest);
    if (absl::ConsumePrefix(&rest, "listen ")) listen = std::string(rest);
  }
  if (pid.empty()) return "pid unknown: it has not written the lock file yet";
  return absl::StrCat("pid ", pid, ", listening on ", listen.empty() ? "an unknown address" : listen);
}

}  // namespace

std::string DatabaseLock::LockPathFor(const std::string& db_path) {
  std::error_code ignored;
  std::filesystem::path p = std::filesystem::weakly_canonical(db_path, ignored);
  if (p.empty()) p = db_path;
  return p.string() + ".lock";
}

absl::StatusOr<std::unique_ptr<DatabaseLock>> DatabaseLock::Acquire(const std::string& db_path,
                                                                    const std::string& listen) {
  const std::string path = LockPathFor(db_path);
  const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) {
    return absl::InternalError(
        absl::StrCat("lock file '", path, "': cannot open: ", std::strerror(errno)));
  }
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    const int error = errno;
    std::string holder(kMaxHolderBytes, '\0');
    const ssize_t n = ::pread(fd, holder.data(), holder.size(), 0);
    holder.resize(n > 0 ? static_cast<size_t>(n) : 0);
    ::close(fd);
    if (error == EWOULDBLOCK) {
      return absl::FailedPreconditionError(absl::StrCat(
          "db '", db_path, "' is in use by another gtgen-coordinator (", DescribeHolder(holder),
          "; lock file ", path, "): one coordinator per database; stop that one or give another --db"));
    }
    return absl::InternalError(
        absl::StrCat("lock file '", path, "': cannot lock: ", std::strerror(error)));
  }
  std::unique_ptr<DatabaseLock> lock(new DatabaseLock(fd, path));
  if (absl::Status s = lock->WriteHolder(listen); !s.ok()) return s;
  return lock;
}

DatabaseLock::~DatabaseLock() {
  if (fd_ >= 0) {
    ::flock(fd_, LOCK_UN);
    ::close(fd_);
  }
}

absl::Status DatabaseLock::SetListen(const std::string& listen) { return WriteHolder(listen); }

absl::Status DatabaseLock::WriteHolder(const std::string& listen) {
  const std::string text = absl::StrCat("pid ", ::getpid(), "\nlisten ", listen, "\n");
  if (::ftruncate(fd_, 0) != 0 ||
      ::pwrite(fd_, text.data(), text.size(), 0) != static_cast<ssize_t>(text.size())) {
    return absl::InternalError(
        absl::StrCat("lock file '", path_, "': cannot write: ", std::strerror(errno)));
  }
  return absl::OkStatus();
}

}  // namespace gtgen::storage
