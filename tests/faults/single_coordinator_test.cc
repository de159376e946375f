// Issue 19, item 1: one coordinator per database and per port. A second
// coordinator on the database of a running one is refused before it touches
// the file, with an error naming the holder (pid, address); a second one on
// the port of a running one cannot bind (gRPC's SO_REUSEPORT is off), so the
// kernel never splits the clients between two databases. The process-level
// checks (exit status, a SIGKILLed holder) are in crash_test.cc.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

#include "absl/strings/str_cat.h"
#include "server/service.h"
#include "storage/db_lock.h"
#include "tests/faults/faults_testing.h"
#include "tests/testing/fake_job_numerics.h"

namespace gtgen::faults {
namespace {

using ::testing::HasSubstr;

absl::StatusOr<std::unique_ptr<server::CoordinatorServer>> StartOn(const std::string& db,
                                                                   const std::string& listen) {
  server::ServerConfig config;
  config.db_path = db;
  config.listen = listen;
  return server::CoordinatorServer::Start(config, std::make_unique<testing::FakeJobNumerics>());
}

grpc::Status SubmitTo(const std::string& address, v1::SubmitJobResponse* out) {
  auto stub = v1::GainTableService::NewStub(
      grpc::CreateChannel(address, grpc::InsecureChannelCredentials()));
  v1::SubmitJobRequest r;
  r.mutable_aircraft()->set_builtin_name("f4");
  r.mutable_options()->set_grid_points(2);
  grpc::ClientContext c;
  SetDeadline(&c);
  return stub->SubmitJob(&c, r, out);
}

TEST(OneCoordinatorPerDatabase, ASecondOnTheSameDatabaseIsRefusedNamingTheHolder) {
  TempDir dir;
  const std::string db = dir.Path("gtgen.db");
  auto first = StartOn(db, "127.0.0.1:0");
  ASSERT_TRUE(first.ok()) << first.status();
  v1::SubmitJobResponse job;
  ASSERT_TRUE(SubmitTo((*first)->address(), &job).ok());
  const auto before = DbFingerprint(db);

  auto second = StartOn(db, "127.0.0.1:0");
  ASSERT_FALSE(second.ok()) << "two coordinators serve one database";
  EXPECT_EQ(second.status().code(), absl::StatusCode::kFailedPrecondition);
  const std::string message(second.status().message());
  EXPECT_THAT(message, HasSubstr("in use by another gtgen-coordinator"));
  EXPECT_THAT(message, HasSubstr(absl::StrCat("pid ", getpid())));
  EXPECT_THAT(message, HasSubstr("listening on " + (*first)->address()));
  EXPECT_THAT(message, HasSubstr(db));
  EXPECT_EQ(DbFingerprint(db), before);  // refused before it recovered anything

  // The same file under another name (a symlink) is the same database.
  std::filesystem::create_symlink(db, dir.Path("alias.db"));
  auto aliased = StartOn(dir.Path("alias.db"), "127.0.0.1:0");
  ASSERT_FALSE(aliased.ok());
  EXPECT_EQ(aliased.status().code(), absl::StatusCode::kFailedPrecondition);

  // Once the first has shut down, the database is free again.
  (*first)->Shutdown();
  auto third = StartOn(db, "127.0.0.1:0");
  ASSERT_TRUE(third.ok()) << third.status();
  auto status = (*third)->coordinator()->GetJob(job.job_id());
  EXPECT_TRUE(status.ok()) << status.status();
  (*third)->Shutdown();
}

TEST(OneCoordinatorPerPort, ASecondOnTheSamePortCannotBindAndEveryClientReachesTheFirst) {
  TempDir dir;
  auto first = StartOn(dir.Path("a.db"), "127.0.0.1:0");
  ASSERT_TRUE(first.ok()) << first.status();
  const std::string address = (*first)->address();

  auto second = StartOn(dir.Path("b.db"), address);
  ASSERT_FALSE(second.ok()) << "two coordinators listen on " << address;
  EXPECT_EQ(second.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(std::string(second.status().message()), HasSubstr("cannot bind"));
  EXPECT_THAT(std::string(second.status().message()), HasSubstr(address));

  // Twenty clients on fresh connections: every job lands in the first database.
  constexpr int kClients = 20;
  for (int i = 0; i < kClients; ++i) {
    v1::SubmitJobResponse out;
    ASSERT_TRUE(SubmitTo(address, &out).ok());
  }
  EXPECT_EQ(DbFingerprint(dir.Path("a.db")).at("jobs"), kClients);
  // The refused one released its database: a coordinator may use it now.
  auto on_b = StartOn(dir.Path("b.db"), "127.0.0.1:0");
  ASSERT_TRUE(on_b.ok()) << on_b.status();
  EXPECT_EQ(DbFingerprint(dir.Path("b.db")).at("jobs"), 0);
  (*on_b)->Shutdown();
  (*first)->Shutdown();
}

TEST(DatabaseLock, NamesThePidAndAddressItWasGiven) {
  TempDir dir;
  const std::string db = dir.Path("x.db");
  auto lock = storage::DatabaseLock::Acquire(db, "127.0.0.1:0");
  ASSERT_TRUE(lock.ok()) << lock.status();
  ASSERT_TRUE((*lock)->SetListen("127.0.0.1:4242").ok());
  EXPECT_EQ((*lock)->path(), storage::DatabaseLock::LockPathFor(db));
  auto again = storage::DatabaseLock::Acquire(db, "127.0.0.1:0");
  ASSERT_FALSE(again.ok());
  EXPECT_THAT(std::string(again.status().message()),
              HasSubstr(absl::StrCat("pid ", getpid(), ", listening on 127.0.0.1:4242")));
  lock->reset();
  EXPECT_TRUE(storage::DatabaseLock::Acquire(db, "127.0.0.1:0").ok());
}

}  // namespace
}  // namespace gtgen::faults
