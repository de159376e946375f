// The coordinator process: gRPC services (thin wrappers over Coordinator),
// the standard health service and (with ServerConfig::reflection) server
// reflection, and the runner used by gtgen-coordinator and by the
// integration tests. Each method refuses a request above its size limit
// (request_limits.h) before it is looked at, and gRPC's receive limit is the
// largest of them (kMaxReceiveBytes, 64 MiB); a request that does not parse
// is INVALID_ARGUMENT (service_guards.h).
#ifndef GTGEN_SERVER_SERVICE_H_
#define GTGEN_SERVER_SERVICE_H_

#include <atomic>
#include <memory>
#include <string>

#include <grpcpp/grpcpp.h>

#include "absl/status/statusor.h"
#include "proto/gtgen.grpc.pb.h"
#include "proto/transport.h"
#include "server/coordinator.h"
#include "server/job_numerics.h"
#include "storage/db_lock.h"
#include "storage/store.h"

namespace gtgen::server {

// The bearer-token check at the top of every handler of a service (the
// standard health service stays open for probes). An empty token admits
// every call. `flag` names the coordinator's flag of the token in messages
// ("token-file", "worker-token-file"). Thread-safe: immutable.
class TokenCheck {
 public:
  explicit TokenCheck(std::string token = "", std::string flag = "token-file")
      : token_(std::move(token)), flag_(std::move(flag)) {}
  // OK, or UNAUTHENTICATED if the call lacks `authorization: Bearer <token>`.
  grpc::Status Check(const grpc::ServerContext* ctx) const;
  bool enabled() const { return !token_.empty(); }

 private:
  std::string token_;
  std::string flag_;
};

// WatchJob streams open at once by default (each holds a server thread);
// one more is refused with RESOURCE_EXHAUSTED.
inline constexpr int kDefaultMaxWatchStreams = 128;

// Client-facing service. `coordinator` must outlive it. At most
// `max_watch_streams` WatchJob streams at once.
class GainTableServiceImpl final : public v1::GainTableService::Service {
 public:
  explicit GainTableServiceImpl(Coordinator* coordinator, const TokenCheck* auth = nullptr,
                                int max_watch_streams = kDefaultMaxWatchStreams)
      : coordinator_(coordinator), auth_(auth), max_watch_streams_(max_watch_streams) {}
  grpc::Status SubmitJob(grpc::ServerContext*, const v1::SubmitJobRequest*,
                         v1::SubmitJobResponse*) override;
  grpc::Status GetJob(grpc::ServerContext*, const v1::GetJobRequest*, v1::JobStatus*) override;
  grpc::Status WatchJob(grpc::ServerContext*, const v1::WatchJobRequest*,
                        grpc::ServerWriter<v1::JobStatus>*) override;
  grpc::Status CancelJob(grpc::ServerContext*, const v1::CancelJobRequest*,
                         v1::JobStatus*) override;
  grpc::Status ListJobs(grpc::ServerContext*, const v1::ListJobsRequest*,
                        v1::ListJobsResponse*) override;
  grpc::Status QueryGains(grpc::ServerContext*, const v1::QueryGainsRequest*,
                          v1::GainPoint*) override;
  grpc::Status ExportTable(grpc::ServerContext*, const v1::ExportTableRequest*,
                           v1::ExportTableResponse*) override;

 private:
  Coordinator* coordinator_;
  const TokenCheck* auth_;  // may be null: no check
  const int max_watch_streams_;
  std::atomic<int> watch_streams_{0};
};

// Worker-facing service. `coordinator` must outlive it.
class WorkerServiceImpl final : public v1::WorkerService::Service {
 public:
  explicit WorkerServiceImpl(Coordinator* coordinator, const TokenCheck* auth = nullptr)
      : coordinator_(coordinator), auth_(auth) {}
  grpc::Status RegisterWorker(grpc::ServerContext*, const v1::RegisterWorkerRequest*,
                              v1::RegisterWorkerResponse*) override;
  grpc::Status LeaseTask(grpc::ServerContext*, const v1::LeaseTaskRequest*,
                         v1::LeaseTaskResponse*) override;
  grpc::Status Heartbeat(grpc::ServerContext*, const v1::HeartbeatRequest*,
                         v1::HeartbeatResponse*) override;
  grpc::Status CompleteTask(grpc::ServerContext*, const v1::CompleteTaskRequest*,
                            v1::CompleteTaskResponse*) override;
  grpc::Status CompleteTasks(grpc::ServerContext*, const v1::CompleteTasksRequest*,
                             v1::CompleteTasksResponse*) override;
  grpc::Status FailTask(grpc::ServerContext*, const v1::FailTaskRequest*,
                        v1::FailTaskResponse*) override;

 private:
  Coordinator* coordinator_;
  const TokenCheck* auth_;  // may be null: no check
};

struct ServerConfig {
  std::string db_path;                     // SQLite file (":memory:" for tests)
  std::string listen = "127.0.0.1:50051";  // HOST:PORT; port 0 = chosen by the OS
  CoordinatorOptions coordinator;
  // --token-file, --worker-token-file, --tls-cert, --tls-key, --tls-client-ca
  // (empty = off).
  proto::ServerTransportOptions transport;
  // WatchJob streams open at once (--max-watches).
  int max_watch_streams = kDefaultMaxWatchStreams;
  // gRPC server reflection (--reflection): off by default, since it answers
  // without the token (the services' descriptors to anyone who connects).
  bool reflection = false;
};

// A running coordinator: store, coordinator, gRPC server. Thread-safe.
class CoordinatorServer {
 public:
  // Locks the database (storage::DatabaseLock: FAILED_PRECONDITION naming
  // the pid and address of the coordinator that holds it), opens the store,
  // recovers the previous run's state, binds and serves. UNAVAILABLE if the
  // address cannot be bound, also when another process listens on it (the
  // port is bound without SO_REUSEPORT).
  static absl::StatusOr<std::unique_ptr<CoordinatorServer>> Start(
      const ServerConfig& config, std::unique_ptr<JobNumerics> numerics);
  ~CoordinatorServer();

  int port() const { return port_; }
  // "127.0.0.1:PORT" with the bound port.
  std::string address() const;
  Coordinator* coordinator() { return coordinator_.get(); }
  storage::Store* store() { return store_.get(); }
  // Stops serving: wakes long-polls and watches, waits for handlers
  // (bounded), then releases the database lock.
  void Shutdown();

 private:
  CoordinatorServer() = default;
  std::string host_;
  int port_ = 0;
  std::unique_ptr<storage::DatabaseLock> db_lock_;  // null for ":memory:"
  std::unique_ptr<storage::Store> store_;
  std::unique_ptr<JobNumerics> numerics_;
  std::unique_ptr<Coordinator> coordinator_;
  std::unique_ptr<TokenCheck> auth_;         // GainTableService
  std::unique_ptr<TokenCheck> worker_auth_;  // WorkerService
  std::unique_ptr<GainTableServiceImpl> client_service_;
  std::unique_ptr<WorkerServiceImpl> worker_service_;
  std::unique_ptr<grpc::Server> server_;
  bool shut_down_ = false;
};

// gtgen-coordinator --db FILE [--listen HOST:PORT] [--port-file FILE]
//   [--lease-ms MS] [--heartbeat-ms MS] [--max-attempts N] [--token-file FILE]
//   [--worker-token-file FILE] [--cache-mib N] [--drain-ms MS] [--max-watches N]
//   [--reflection]
//   [--tls-cert FILE --tls-key FILE [--tls-client-ca FILE]]
// Serves until SIGINT/SIGTERM. Returns the process exit code.
int CoordinatorMain(int argc, char** argv);

}  // namespace gtgen::server

#endif  // GTGEN_SERVER_SERVICE_H_
