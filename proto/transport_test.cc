// The channel and call policy of proto/transport.h: gRPC's retry policy on
// MakeClientChannel's channels, wait-for-ready, and CallWithRetry's schedule.
// A real in-process server on a loopback port where the network matters.
#include "proto/transport.h"

#include <atomic>
#include <chrono>
#include <memory>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "proto/gtgen.grpc.pb.h"

namespace gtgen::proto {
namespace {

using std::chrono::milliseconds;

// RegisterWorker answers UNAVAILABLE `failures` times, then OK.
class FlakyWorkerService : public v1::WorkerService::Service {
 public:
  explicit FlakyWorkerService(int failures) : failures_(failures) {}
  grpc::Status RegisterWorker(grpc::ServerContext*, const v1::RegisterWorkerRequest*,
                              v1::RegisterWorkerResponse* response) override {
    if (calls.fetch_add(1) < failures_) {
      return grpc::Status(grpc::StatusCode::UNAVAILABLE, "draining");
    }
    response->set_worker_id("w-1");
    return grpc::Status::OK;
  }
  std::atomic<int> calls{0};

 private:
  const int failures_;
};

// A server on 127.0.0.1:`port` (0: any free port).
std::unique_ptr<grpc::Server> Serve(grpc::Service* service, int* port) {
  grpc::ServerBuilder builder;
  const int wanted = *port;
  builder.AddListeningPort("127.0.0.1:" + std::to_string(wanted), grpc::InsecureServerCredentials(),
                           port);
  builder.RegisterService(service);
  return builder.BuildAndStart();
}

std::shared_ptr<grpc::Channel> Channel(int port) {
  auto channel = MakeClientChannel("127.0.0.1:" + std::to_string(port), ClientTransportOptions{});
  EXPECT_TRUE(channel.ok()) << channel.status();
  return *channel;
}

grpc::Status Register(const std::shared_ptr<grpc::Channel>& channel, const CallPolicy& policy) {
  auto stub = v1::WorkerService::NewStub(channel);
  grpc::ClientContext ctx;
  PrepareCall(policy, &ctx);
  v1::RegisterWorkerResponse response;
  return stub->RegisterWorker(&ctx, v1::RegisterWorkerRequest(), &response);
}

// Ten seconds: room for gRPC's own retries (backoff up to 0.1 + 0.2 + 0.4 +
// 0.8 s, jittered) within one call.
constexpr CallPolicy kTenSeconds = {milliseconds(10000), /*wait_for_ready=*/false,
                                    /*retry_deadline_exceeded=*/false, milliseconds(0),
                                    milliseconds(100), milliseconds(3000)};

TEST(MakeClientChannel, RetriesUnavailableWithinOneCall) {
  FlakyWorkerService service(kGrpcMaxAttempts - 1);
  int port = 0;
  auto server = Serve(&service, &port);
  ASSERT_NE(server, nullptr);
  const grpc::Status s = Register(Channel(port), kTenSeconds);
  EXPECT_TRUE(s.ok()) << s.error_message();
  EXPECT_EQ(service.calls.load(), kGrpcMaxAttempts);
  server->Shutdown();
}

TEST(MakeClientChannel, GivesUpAfterItsAttempts) {
  FlakyWorkerService service(kGrpcMaxAttempts);
  int port = 0;
  auto server = Serve(&service, &port);
  ASSERT_NE(server, nullptr);
  EXPECT_EQ(Register(Channel(port), kTenSeconds).error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_EQ(service.calls.load(), kGrpcMaxAttempts);
  server->Shutdown();
}

TEST(MakeClientChannel, APlainChannelDoesNotRetry) {
  // What the policy adds: the same server, a channel without it.
  FlakyWorkerService service(1);
  int port = 0;
  auto server = Serve(&service, &port);
  ASSERT_NE(server, nullptr);
  const auto plain =
      grpc::CreateChannel("127.0.0.1:" + std::to_string(port), grpc::InsecureChannelCredentials());
  EXPECT_EQ(Register(plain, kTenSeconds).error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_EQ(service.calls.load(), 1);
  server->Shutdown();
}

// A free loopback port with nothing listening on it.
int FreePort() {
  FlakyWorkerService service(0);
  int port = 0;
  auto server = Serve(&service, &port);
  EXPECT_NE(server, nullptr);
  server->Shutdown();
  return port;
}

TEST(PrepareCall, FailFastIsUnavailableAndWaitForReadyWaitsForTheDeadline) {
  const int port = FreePort();
  const auto channel = Channel(port);
  // Fail fast: UNAVAILABLE once gRPC's attempts are spent, long before the
  // deadline.
  auto start = std::chrono::steady_clock::now();
  EXPECT_EQ(Register(channel, kTenSeconds).error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_LT(std::chrono::steady_clock::now() - start, milliseconds(5000));
  // Wait for ready: the whole deadline, then DEADLINE_EXCEEDED.
  CallPolicy policy = kTenSeconds;
  policy.attempt_timeout = milliseconds(300);
  policy.wait_for_ready = true;
  start = std::chrono::steady_clock::now();
  EXPECT_EQ(Register(channel, policy).error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
  EXPECT_GE(std::chrono::steady_clock::now() - start, milliseconds(250));
}

TEST(PrepareCall, AWaitForReadyCallReachesACoordinatorThatStartsLate) {
  int port = FreePort();
  const auto channel = Channel(port);
  FlakyWorkerService service(0);
  std::unique_ptr<grpc::Server> server;
  std::thread late([&] {
    std::this_thread::sleep_for(milliseconds(500));
    server = Serve(&service, &port);
  });
  CallPolicy policy = kTenSeconds;
  policy.attempt_timeout = milliseconds(20000);
  policy.wait_for_ready = true;
  const grpc::Status s = Register(channel, policy);
  late.join();
  EXPECT_TRUE(s.ok()) << s.error_message();
  ASSERT_NE(server, nullptr);
  server->Shutdown();
}

// CallWithRetry without a network: `codes` are the attempts' answers in turn
// (OK after the last); the sleeps it asked for are recorded, none is slept.
struct Script {
  explicit Script(std::vector<grpc::StatusCode> answers) : codes(std::move(answers)) {}
  std::vector<grpc::StatusCode> codes;
  int calls = 0;
  std::vector<milliseconds> sleeps;
  grpc::Status Run(const CallPolicy& policy, bool keep_going = true) {
    return CallWithRetry(
        policy,
        [this](grpc::ClientContext*) {
          const size_t i = static_cast<size_t>(calls++);
          if (i < codes.size()) return grpc::Status(codes[i], "scripted");
          return grpc::Status::OK;
        },
        [this, keep_going](const grpc::Status&, milliseconds backoff) {
          sleeps.push_back(backoff);
          return keep_going;
        });
  }
};

constexpr CallPolicy kForever = {milliseconds(0), /*wait_for_ready=*/false,
                                 /*retry_deadline_exceeded=*/false, milliseconds::max(),
                                 milliseconds(100), milliseconds(3000)};

TEST(CallWithRetry, RetriesUnavailableAndAbortedWithDoublingBackoff) {
  Script script{{grpc::StatusCode::UNAVAILABLE, grpc::StatusCode::ABORTED,
                 grpc::StatusCode::UNAVAILABLE, grpc::StatusCode::UNAVAILABLE,
                 grpc::StatusCode::UNAVAILABLE, grpc::StatusCode::UNAVAILABLE,
                 grpc::StatusCode::UNAVAILABLE}};
  EXPECT_TRUE(script.Run(kForever).ok());
  EXPECT_EQ(script.calls, 8);
  const std::vector<milliseconds> expected = {milliseconds(100),  milliseconds(200),
                                              milliseconds(400),  milliseconds(800),
                                              milliseconds(1600), milliseconds(3000),
                                              milliseconds(3000)};
  EXPECT_EQ(script.sleeps, expected);
}

TEST(CallWithRetry, ReturnsOtherCodesAtOnce) {
  for (const grpc::StatusCode code :
       {grpc::StatusCode::NOT_FOUND, grpc::StatusCode::INVALID_ARGUMENT,
        grpc::StatusCode::UNIMPLEMENTED, grpc::StatusCode::CANCELLED,
        grpc::StatusCode::DEADLINE_EXCEEDED}) {
    Script script{{code}};
    EXPECT_EQ(script.Run(kForever).error_code(), code);
    EXPECT_EQ(script.calls, 1) << code;
  }
}

TEST(CallWithRetry, RetriesDeadlineExceededWhenThePolicySaysSo) {
  CallPolicy policy = kForever;
  policy.retry_deadline_exceeded = true;
  Script script{{grpc::StatusCode::DEADLINE_EXCEEDED, grpc::StatusCode::DEADLINE_EXCEEDED}};
  EXPECT_TRUE(script.Run(policy).ok());
  EXPECT_EQ(script.calls, 3);
}

TEST(CallWithRetry, StartsNoRetryAfterRetryFor) {
  // The sleeps do not pass, so only the backoffs count: 100 + 200 + 400 + 800
  // ms start within 1 s, a 1.6 s backoff would not.
  CallPolicy policy = kForever;
  policy.retry_for = milliseconds(1000);
  Script script{std::vector<grpc::StatusCode>(10, grpc::StatusCode::UNAVAILABLE)};
  EXPECT_EQ(script.Run(policy).error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_EQ(script.calls, 5);
  EXPECT_EQ(script.sleeps.size(), 4u);
}

TEST(CallWithRetry, StopsWhenTheSleepSaysStop) {
  Script script{{grpc::StatusCode::UNAVAILABLE, grpc::StatusCode::UNAVAILABLE}};
  EXPECT_EQ(script.Run(kForever, /*keep_going=*/false).error_code(),
            grpc::StatusCode::UNAVAILABLE);
  EXPECT_EQ(script.calls, 1);
}

// The retries `policy` makes against a coordinator that refuses every
// attempt at once, and the backoff slept in all (the rule of CallWithRetry:
// no retry starts later than retry_for after the first attempt).
std::pair<int, milliseconds> RetriesAgainstARefusingCoordinator(const CallPolicy& policy) {
  int retries = 0;
  milliseconds slept{0};
  while (slept + RetryBackoff(policy, retries) <= policy.retry_for) {
    slept += RetryBackoff(policy, retries++);
  }
  return {retries, slept};
}

TEST(CallPolicies, TheClientFailsFastAndTheWorkersWaitAsLongAsTheLoopsTheyReplaced) {
  // The client commands (issue 20): no retries by hand (gRPC's channel policy
  // only), so that an unreachable coordinator is reported within seconds;
  // `gtgen watch` retries a stream that broke, 6 retries 0.2 s .. 6.4 s apart.
  const auto client = RetriesAgainstARefusingCoordinator(ClientCallPolicy(milliseconds(5000)));
  EXPECT_EQ(client.first, 0);
  EXPECT_EQ(ClientCallPolicy(milliseconds(5000)).attempt_timeout, milliseconds(5000));
  EXPECT_FALSE(ClientCallPolicy(milliseconds(5000)).wait_for_ready);
  const auto watch = RetriesAgainstARefusingCoordinator(kClientWatchPolicy);
  EXPECT_EQ(watch.first, 6);
  EXPECT_EQ(watch.second, milliseconds(12600));
  // A worker's report: before, 8 retries (12.1 s of backoff) against a
  // refusing coordinator and one 30-s attempt against a stopped one.
  const auto report = RetriesAgainstARefusingCoordinator(kWorkerReportPolicy);
  EXPECT_GE(report.first, 8);
  EXPECT_GE(report.second, milliseconds(12100));
  EXPECT_GE(kWorkerReportPolicy.retry_for, milliseconds(60000));
  EXPECT_GE(kWorkerReportPolicy.attempt_timeout, milliseconds(30000));
  EXPECT_TRUE(kWorkerReportPolicy.wait_for_ready);
  EXPECT_TRUE(kWorkerReportPolicy.retry_deadline_exceeded);
  // Registration and leases: no limit, as before.
  EXPECT_EQ(kWorkerCallPolicy.retry_for, milliseconds::max());
  EXPECT_TRUE(kWorkerCallPolicy.retry_deadline_exceeded);
}

}  // namespace
}  // namespace gtgen::proto
