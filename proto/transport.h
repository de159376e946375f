// The transport shared by the coordinator, the workers and the client, each
// part written once:
//  - security: the bearer token (`authorization: Bearer <token>` metadata on
//    every call) and TLS credentials, both read from files named by flags;
//  - the message-size limit of both ends (kMaxMessageBytes);
//  - the channel of the worker and the client (MakeClientChannel) with gRPC's
//    own retry policy, and the call policy on top of it (CallPolicy,
//    CallWithRetry) that waits out a coordinator outage.
#ifndef GTGEN_PROTO_TRANSPORT_H_
#define GTGEN_PROTO_TRANSPORT_H_

#include <grpcpp/grpcpp.h>

#include <chrono>
#include <functional>
#include <memory>
#include <string>

#include "absl/status/statusor.h"

namespace gtgen::proto {

// The largest message the coordinator, a worker or the client sends or
// accepts: 256 MiB, on both ends (server/service.cc, MakeClientChannel).
// gRPC's default receive limit, 4 MiB, is below what the service legitimately
// carries in one message: a LeaseTask reply with the JobContext (the
// aircraft's tables and the nominal result with its arc transition matrices),
// a CompleteTasks batch of neighbor results, an exported table of a fine grid.
// The limit only guards against nonsense; the coordinator bounds what users
// submit far lower (kMaxSubmitBytes, 16 MiB, server/coordinator.cc).
inline constexpr int kMaxMessageBytes = 256 << 20;

// The metadata key and value prefix of the token.
inline constexpr char kAuthorizationKey[] = "authorization";
inline constexpr char kBearerPrefix[] = "Bearer ";

// The whole text of `path`; NOT_FOUND naming `flag` and the path if it cannot be read.
absl::StatusOr<std::string> ReadFileText(const std::string& flag, const std::string& path);
// The token in `path`, surrounding white space removed; INVALID_ARGUMENT if
// empty or if it holds characters not allowed in a metadata value. Logs
// TokenFileWarning's warning, if any.
absl::StatusOr<std::string> ReadTokenFile(const std::string& flag, const std::string& path);
// "--<flag> '<path>' is readable by every user (mode 0644): ..." if the file
// grants read permission to others; empty otherwise (or if it cannot be
// examined: reading it reports that).
std::string TokenFileWarning(const std::string& flag, const std::string& path);

// Client and worker side: which files to use (empty = not used).
struct ClientTransportOptions {
  std::string token_file;  // --token-file (or $GTGEN_TOKEN_FILE)
  std::string tls_ca;      // --tls-ca: PEM roots that verify the coordinator; set = TLS
  std::string tls_cert;    // --tls-cert: PEM client certificate chain (mutual TLS)
  std::string tls_key;     // --tls-key: PEM private key of tls_cert
};

// True for targets on this machine: localhost, 127.0.0.0/8, ::1, unix: sockets.
bool IsLoopbackTarget(const std::string& target);
// A warning if `options` send a token without TLS to a target that is not on
// this machine (anyone on the path can read it); empty otherwise.
// MakeClientChannel logs it.
std::string PlaintextTokenWarning(const std::string& target, const ClientTransportOptions& options);

// The channel of a worker or the client to the coordinator at `target`, the
// one place its policy is set:
//  - TLS if options.tls_ca is set (insecure otherwise); the token attached to
//    every call if options.token_file is set;
//  - messages up to kMaxMessageBytes both ways;
//  - gRPC's retry policy (service config `retryPolicy`, every method of
//    GainTableService and WorkerService): a call answered UNAVAILABLE
//    (coordinator draining, SQLITE_BUSY) or failed on a broken connection
//    before any reply is sent again, at most kGrpcMaxAttempts attempts in all,
//    with jittered exponential backoff from 100 ms up to 1 s; within the
//    call's deadline;
//  - after a lost connection, reconnection attempts at most
//    kMaxReconnectBackoffMs apart (gRPC's default grows to 120 s), so that a
//    call waiting for the channel (CallPolicy::wait_for_ready) proceeds within
//    seconds of the coordinator's return.
// gRPC's policy spans a hiccup, not an outage: callers that must outlast one
// call through CallWithRetry. INVALID_ARGUMENT / NOT_FOUND naming the flag if
// a file is missing or bad.
absl::StatusOr<std::shared_ptr<grpc::Channel>> MakeClientChannel(
    const std::string& target, const ClientTransportOptions& options);

// gRPC caps maxAttempts at 5 (A6-client-retries).
inline constexpr int kGrpcMaxAttempts = 5;
inline constexpr int kMaxReconnectBackoffMs = 3000;

// How one caller calls the coordinator (CallWithRetry): the deadline of each
// attempt, whether it waits for an unreachable coordinator, and how long it
// keeps retrying what gRPC's channel policy gave up on. The policies of every
// caller are below, side by side.
struct CallPolicy {
  // Deadline of each attempt; zero: none (a stream that lasts as long as
  // its job).
  std::chrono::milliseconds attempt_timeout{0};
  // true: an attempt waits for the channel to (re)connect, up to its
  // deadline (gRPC wait-for-ready). false: it fails UNAVAILABLE on an
  // unreachable coordinator once the channel's own attempts are spent
  // (within about 1.5 s).
  bool wait_for_ready = false;
  // UNAVAILABLE and ABORTED are retried (ABORTED: a lost race on task state,
  // STYLE.md §5); DEADLINE_EXCEEDED too if set (an attempt that waited out
  // its deadline for an unreachable or stopped coordinator).
  bool retry_deadline_exceeded = false;
  // No retry starts later than this after the first attempt began; max():
  // no limit (until the caller's sleep function says stop).
  std::chrono::milliseconds retry_for{0};
  // Sleep before retry n (n = 0, 1, ...): initial_backoff * 2^n, at most
  // max_backoff.
  std::chrono::milliseconds initial_backoff{100};
  std::chrono::milliseconds max_backoff{3000};
};

// The client commands (issue 20): a person is waiting. One attempt with the
// command's deadline (`timeout`, its --timeout), not waiting for an
// unreachable coordinator, not retried by hand: gRPC's channel policy (up to
// kGrpcMaxAttempts attempts, 0.1 s .. 1 s apart) spans a hiccup, and a
// coordinator that is not there is reported UNAVAILABLE within about 1.5 s.
// (The loop this replaces retried for 13 s: `gtgen jobs` was silent 12.7 s.)
CallPolicy ClientCallPolicy(std::chrono::milliseconds timeout);
// The default deadlines of the client commands: reads (status, jobs,
// query) and writes (submit, cancel, export).
inline constexpr std::chrono::seconds kClientReadTimeout{5};
inline constexpr std::chrono::seconds kClientWriteTimeout{30};
// `gtgen watch`: no deadline (the stream lasts as long as the job); a stream
// that breaks after delivering statuses starts a round of retries, 0.2 s ..
// 6.4 s apart, none later than 13 s after it broke (a coordinator restarting
// mid-job). The first stream is not retried (ClientCallPolicy's rule).
inline constexpr CallPolicy kClientWatchPolicy = {
    std::chrono::milliseconds(0), /*wait_for_ready=*/false, /*retry_deadline_exceeded=*/false,
    std::chrono::milliseconds(13000), std::chrono::milliseconds(200),
    std::chrono::milliseconds(6400)};
// A worker's registration and leases: retried until they succeed or the
// worker stops (a worker may start before its coordinator, and outlives its
// restarts), 0.1 s .. 3 s apart; each attempt fails fast on an unreachable
// coordinator (so the worker says so within a second or two) and lasts at
// most 30 s (plus the long-poll of a LeaseTask).
inline constexpr CallPolicy kWorkerCallPolicy = {
    std::chrono::seconds(30), /*wait_for_ready=*/false, /*retry_deadline_exceeded=*/true,
    std::chrono::milliseconds::max(), std::chrono::milliseconds(100),
    std::chrono::milliseconds(3000)};
// A worker's report of a finished result (CompleteTask, CompleteTasks,
// FailTask): it waits for a coordinator that is down or stopped at least 60 s
// (attempts of 30 s each, retried for 60 s) before it drops the result and
// leaves the task to its lease's expiry. (The loops this replaces gave up
// after 8 retries, 12 s of backoff, against a refusing coordinator and after
// one 30-s deadline against a stopped one.) A result the coordinator already
// stored is answered as a duplicate, so a retry never stores it twice.
inline constexpr CallPolicy kWorkerReportPolicy = {
    std::chrono::seconds(30), /*wait_for_ready=*/true, /*retry_deadline_exceeded=*/true,
    std::chrono::milliseconds(60000), std::chrono::milliseconds(100),
    std::chrono::milliseconds(3000)};

// Sets `ctx`'s deadline (policy.attempt_timeout from now, unless zero) and
// wait-for-ready. For calls made without CallWithRetry (long-polls, heartbeats).
void PrepareCall(const CallPolicy& policy, grpc::ClientContext* ctx,
                 std::chrono::milliseconds extra_timeout = std::chrono::milliseconds(0));
// The sleep before retry `retry` (0-based) under `policy`.
std::chrono::milliseconds RetryBackoff(const CallPolicy& policy, int retry);
// True if `policy` retries a call that ended with `code`.
bool IsRetryable(const CallPolicy& policy, grpc::StatusCode code);

// Called before each retry with the failed attempt's status and the backoff;
// sleeps it and returns true, or returns false to give up (a stopping worker).
using RetrySleep = std::function<bool(const grpc::Status& failed, std::chrono::milliseconds)>;
// Sleeps the backoff on this thread; never gives up early.
bool SleepAndRetry(const grpc::Status& failed, std::chrono::milliseconds backoff);

// Calls `rpc` with a fresh ClientContext per attempt (PrepareCall) until it
// succeeds, fails with a code `policy` does not retry, `policy.retry_for` has
// passed since the first attempt, or `sleep` returns false; returns the last
// attempt's status. `rpc` is called again after a failure that may have
// reached the coordinator (a lost reply): a repeated completion is answered as
// a duplicate and stores nothing; a repeated registration or submission makes
// a second worker id or job, as the hand-written loops before this did.
// Thread-safe if `rpc` and `sleep` are.
grpc::Status CallWithRetry(const CallPolicy& policy,
                           const std::function<grpc::Status(grpc::ClientContext*)>& rpc,
                           const RetrySleep& sleep = SleepAndRetry);

// Coordinator side.
struct ServerTransportOptions {
  // --token-file: require this bearer token on every call; with
  // worker_token_file set, on GainTableService calls only (the clients').
  std::string token_file;
  // --worker-token-file: require this bearer token on WorkerService calls
  // (the workers'), in place of token_file's. Empty: token_file's (one token
  // for both services, as before this option).
  std::string worker_token_file;
  std::string tls_cert;       // --tls-cert: PEM server certificate chain; set = TLS
  std::string tls_key;        // --tls-key
  std::string tls_client_ca;  // --tls-client-ca: require client certificates signed by it
};

absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> MakeServerCredentials(
    const ServerTransportOptions& options);

}  // namespace gtgen::proto

#endif  // GTGEN_PROTO_TRANSPORT_H_
