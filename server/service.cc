#include "server/service.h"

#include <chrono>
#include <cstdlib>
#include <exception>
#include <fstream>
#include <iostream>
#include <set>
#include <vector>

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/health_check_service_interface.h>

#include "absl/strings/str_cat.h"
#include "common/log.h"
#include "proto/conversion.h"
#include "proto/transport.h"
#include "server/request_limits.h"
#include "server/service_guards.h"

namespace gtgen::server {
namespace {

// The method's request-size limit (request_limits.h) as a gRPC status.
grpc::Status Limit(const google::protobuf::Message& request, size_t limit, const char* method) {
  return proto::ToGrpcStatus(CheckRequestSize(request, limit, method));
}

// Runs `fn` (returning absl::StatusOr<Response>), copies the response and
// turns a stray exception into INTERNAL (STYLE.md §5).
template <typename Response, typename Fn>
grpc::Status Handle(Response* out, Fn&& fn) {
  try {
    absl::StatusOr<Response> result = fn();
    if (!result.ok()) return proto::ToGrpcStatus(result.status());
    *out = std::move(*result);
    return grpc::Status::OK;
  } catch (const std::exception& e) {
    return grpc::Status(grpc::StatusCode::INTERNAL, absl::StrCat("internal error: ", e.what()));
  } catch (...) {
    return grpc::Status(grpc::StatusCode::INTERNAL, "internal error");
  }
}

grpc::Status Authorize(const TokenCheck* auth, const grpc::ServerContext* ctx) {
  return auth ? auth->Check(ctx) : grpc::Status::OK;
}

// Compares in time independent of where the strings differ.
bool ConstantTimeEquals(const std::string& a, const std::string& b) {
  unsigned char diff = a.size() == b.size() ? 0 : 1;
  const std::string& c = a.size() == b.size() ? b : a;
  for (size_t i = 0; i < a.size(); ++i) diff |= static_cast<unsigned char>(a[i] ^ c[i]);
  return diff == 0;
}

}  // namespace

grpc::Status TokenCheck::Check(const grpc::ServerContext* ctx) const {
  if (token_.empty()) return grpc::Status::OK;
  const auto& metadata = ctx->client_metadata();
  const auto it = metadata.find(proto::kAuthorizationKey);
  if (it == metadata.end()) {
    return grpc::Status(grpc::StatusCode::UNAUTHENTICATED,
                        absl::StrCat("missing authorization metadata (give the client the token of "
                                     "the coordinator's --", flag_, ")"));
  }
  const std::string value(it->second.data(), it->second.size());
  const std::string prefix = proto::kBearerPrefix;
  if (value.compare(0, prefix.size(), prefix) != 0 ||
      !ConstantTimeEquals(value.substr(prefix.size()), token_)) {
    return grpc::Status(grpc::StatusCode::UNAUTHENTICATED,
                        absl::StrCat("authorization: wrong bearer token (not the coordinator's --",
                                     flag_, ")"));
  }
  return grpc::Status::OK;
}

grpc::Status GainTableServiceImpl::SubmitJob(grpc::ServerContext* ctx,
                                             const v1::SubmitJobRequest* req,
                                             v1::SubmitJobResponse* resp) {
  if (grpc::Status a = Authorize(auth_, ctx); !a.ok()) return a;
  if (grpc::Status l = Limit(*req, kMaxSubmitRequestBytes, "SubmitJob"); !l.ok()) return l;
  return Handle(resp, [&] { return coordinator_->SubmitJob(*req); });
}

grpc::Status GainTableServiceImpl::GetJob(grpc::ServerContext* ctx, const v1::GetJobRequest* req,
                                          v1::JobStatus* resp) {
  if (grpc::Status a = Authorize(auth_, ctx); !a.ok()) return a;
  if (grpc::Status l = Limit(*req, kMaxSmallRequestBytes, "GetJob"); !l.ok()) return l;
  return Handle(resp, [&] { return coordinator_->GetJob(req->job_id()); });
}

grpc::Status GainTableServiceImpl::WatchJob(grpc::ServerContext* ctx,
                                            const v1::WatchJobRequest* req,
                                            grpc::ServerWriter<v1::JobStatus>* writer) {
  if (grpc::Status a = Authorize(auth_, ctx); !a.ok()) return a;
  if (grpc::Status l = Limit(*req, kMaxSmallRequestBytes, "WatchJob"); !l.ok()) return l;
  // Each stream holds a server thread: at most max_watch_streams_ at once.
  struct Slot {
    std::atomic<int>* open;
    ~Slot() { open->fetch_sub(1); }
  } slot{&watch_streams_};
  if (const int open = watch_streams_.fetch_add(1) + 1; open > max_watch_streams_) {
    return grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                        absl::StrCat("WatchJob: ", max_watch_streams_,
                                     " streams are open, the coordinator's limit (--max-watches); "
                                     "retry later or poll GetJob (gtgen status)"));
  }
  try {
    return proto::ToGrpcStatus(coordinator_->WatchJob(
        req->job_id(), [&](const v1::JobStatus& s) { return writer->Write(s); },
        [&] { return ctx->IsCancelled(); }));
  } catch (const std::exception& e) {
    return grpc::Status(grpc::StatusCode::INTERNAL, absl::StrCat("internal error: ", e.what()));
  }
}

grpc::Status GainTableServiceImpl::CancelJob(grpc::ServerContext* ctx,
                                             const v1::CancelJobRequest* req,
                                             v1::JobStatus* resp) {
  if (grpc::Status a = Authorize(auth_, ctx); !a.ok()) return a;
  if (grpc::Status l = Limit(*req, kMaxSmallRequestBytes, "CancelJob"); !l.ok()) return l;
  return Handle(resp, [&] { return coordinator_->CancelJob(req->job_id()); });
}

grpc::Status GainTableServiceImpl::ListJobs(grpc::ServerContext* ctx,
                                            const v1::ListJobsRequest* req,
                                            v1::ListJobsResponse* resp) {
  if (grpc::Status a = Authorize(auth_, ctx); !a.ok()) return a;
  if (grpc::Status l = Limit(*req, kMaxSmallRequestBytes, "ListJobs"); !l.ok()) return l;
  return Handle(resp, [&] { return coordinator_->ListJobs(*req); });
}

grpc::Status GainTableServiceImpl::QueryGains(grpc::ServerContext* ctx,
                                              const v1::QueryGainsRequest* req,
                                              v1::GainPoint* resp) {
  if (grpc::Status a = Authorize(auth_, ctx); !a.ok()) return a;
  if (grpc::Status l = Limit(*req, kMaxSmallRequestBytes, "QueryGains"); !l.ok()) return l;
  return Handle(resp, [&] { return coordinator_->QueryGains(*req); });
}

grpc::Status GainTableServiceImpl::ExportTable(grpc::ServerContext* ctx,
                                               const v1::ExportTableRequest* req,
                                               v1::ExportTableResponse* resp) {
  if (grpc::Status a = Authorize(auth_, ctx); !a.ok()) return a;
  if (grpc::Status l = Limit(*req, kMaxSmallRequestBytes, "ExportTable"); !l.ok()) return l;
  return Handle(resp, [&] { return coordinator_->ExportTable(*req); });
}

grpc::Status WorkerServiceImpl::RegisterWorker(grpc::ServerContext* ctx,
                                               const v1::RegisterWorkerRequest* req,
                                               v1::RegisterWorkerResponse* resp) {
  if (grpc::Status a = Authorize(auth_, ctx); !a.ok()) return a;
  if (grpc::Status l = Limit(*req, kMaxSmallRequestBytes, "RegisterWorker"); !l.ok()) return l;
  return Handle(resp, [&] { return coordinator_->RegisterWorker(*req); });
}

grpc::Status WorkerServiceImpl::LeaseTask(grpc::ServerContext* ctx,
                                          const v1::LeaseTaskRequest* req,
                                          v1::LeaseTaskResponse* resp) {
  if (grpc::Status a = Authorize(auth_, ctx); !a.ok()) return a;
  if (grpc::Status l = Limit(*req, kMaxSmallRequestBytes, "LeaseTask"); !l.ok()) return l;
  return Handle(resp, [&] { return coordinator_->LeaseTask(*req, [ctx] { return ctx->IsCancelled(); }); });
}

grpc::Status WorkerServiceImpl::Heartbeat(grpc::ServerContext* ctx, const v1::HeartbeatRequest* req,
                                          v1::HeartbeatResponse* resp) {
  if (grpc::Status a = Authorize(auth_, ctx); !a.ok()) return a;
  if (grpc::Status l = Limit(*req, kMaxSmallRequestBytes, "Heartbeat"); !l.ok()) return l;
  return Handle(resp, [&] { return coordinator_->Heartbeat(*req); });
}

grpc::Status WorkerServiceImpl::CompleteTask(grpc::ServerContext* ctx,
                                             const v1::CompleteTaskRequest* req,
                                             v1::CompleteTaskResponse* resp) {
  if (grpc::Status a = Authorize(auth_, ctx); !a.ok()) return a;
  if (grpc::Status l = Limit(*req, kMaxCompleteTaskBytes, "CompleteTask"); !l.ok()) return l;
  return Handle(resp, [&] { return coordinator_->CompleteTask(*req); });
}

grpc::Status WorkerServiceImpl::CompleteTasks(grpc::ServerContext* ctx,
                                              const v1::CompleteTasksRequest* req,
                                              v1::CompleteTasksResponse* resp) {
  if (grpc::Status a = Authorize(auth_, ctx); !a.ok()) return a;
  if (grpc::Status l = Limit(*req, kMaxCompleteTasksBytes, "CompleteTasks"); !l.ok()) return l;
  return Handle(resp, [&] { return coordinator_->CompleteTasks(*req); });
}

grpc::Status WorkerServiceImpl::FailTask(grpc::ServerContext* ctx, const v1::FailTaskRequest* req,
                                         v1::FailTaskResponse* resp) {
  if (grpc::Status a = Authorize(auth_, ctx); !a.ok()) return a;
  if (grpc::Status l = Limit(*req, kMaxFailTaskBytes, "FailTask"); !l.ok()) return l;
  return Handle(resp, [&] { return coordinator_->FailTask(*req); });
}

absl::StatusOr<std::unique_ptr<CoordinatorServer>> CoordinatorServer::Start(
    const ServerConfig& config, std::unique_ptr<JobNumerics> numerics) {
  std::unique_ptr<CoordinatorServer> s(new CoordinatorServer());
  const size_t colon = config.listen.rfind(':');
  if (colon == std::string::npos || colon + 1 >= config.listen.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat("listen='", config.listen, "': expected HOST:PORT"));
  }
  s->host_ = config.listen.substr(0, colon);
  // Transport files first: a bad flag is reported before the database is touched.
  std::string token, worker_token;
  if (!config.transport.token_file.empty()) {
    auto read = proto::ReadTokenFile("token-file", config.transport.token_file);
    if (!read.ok()) return read.status();
    token = std::move(*read);
  }
  // One token for both services unless the workers have their own.
  std::string worker_flag = "token-file";
  worker_token = token;
  if (!config.transport.worker_token_file.empty()) {
    auto read = proto::ReadTokenFile("worker-token-file", config.transport.worker_token_file);
    if (!read.ok()) return read.status();
    worker_token = std::move(*read);
    worker_flag = "worker-token-file";
    if (worker_token == token) {
      return absl::InvalidArgumentError(
          "--worker-token-file: the same token as --token-file (give the workers their own, "
          "or omit --worker-token-file for one token)");
    }
  }
  auto credentials = proto::MakeServerCredentials(config.transport);
  if (!credentials.ok()) return credentials.status();
  // One coordinator per database: the lock before anything reads or writes it.
  if (config.db_path != ":memory:" && !config.db_path.empty()) {
    auto lock = storage::DatabaseLock::Acquire(config.db_path, config.listen);
    if (!lock.ok()) return lock.status();
    s->db_lock_ = std::move(*lock);
  }
  auto store = storage::Store::Open(config.db_path);
  if (!store.ok()) {
    return absl::Status(store.status().code(), absl::StrCat("db '", config.db_path, "': ",
                                                            std::string(store.status().message())));
  }
  s->store_ = std::move(*store);
  s->numerics_ = std::move(numerics);
  s->coordinator_ = std::make_unique<Coordinator>(s->store_.get(), s->numerics_.get(), config.coordinator);
  if (absl::Status r = s->coordinator_->Recover(); !r.ok()) return r;
  s->auth_ = std::make_unique<TokenCheck>(std::move(token), "token-file");
  s->worker_auth_ = std::make_unique<TokenCheck>(std::move(worker_token), worker_flag);
  s->client_service_ = std::make_unique<GainTableServiceImpl>(
      s->coordinator_.get(), s->auth_.get(), config.max_watch_streams);
  s->worker_service_ =
      std::make_unique<WorkerServiceImpl>(s->coordinator_.get(), s->worker_auth_.get());

  grpc::EnableDefaultHealthCheckService(true);
  // Reflection answers without the token: only when asked for.
  if (config.reflection) {
    grpc::reflection::InitProtoReflectionServerBuilderPlugin();
    if (s->auth_->enabled()) {
      GTGEN_LOG(warn) << "--reflection: server reflection answers without the token (it "
                         "describes the services to anyone who can connect)";
    }
  }
  grpc::ServerBuilder builder;
  // gRPC sets SO_REUSEPORT by default: a second coordinator on the same port
  // would bind too and the kernel would split the clients between the two.
  builder.AddChannelArgument(GRPC_ARG_ALLOW_REUSEPORT, 0);
  if (!config.reflection) builder.SetOption(NewWithoutReflectionOption());
  builder.AddListeningPort(config.listen, *credentials, &s->port_);
  // The largest request of any method (request_limits.h); each method checks
  // its own, smaller limit.
  builder.SetMaxReceiveMessageSize(kMaxReceiveBytes);
  {
    std::vector<std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface>> guards;
    guards.push_back(NewBadRequestInterceptorFactory());
    builder.experimental().SetInterceptorCreators(std::move(guards));
  }
  builder.SetMaxSendMessageSize(proto::kMaxMessageBytes);
  builder.RegisterService(s->client_service_.get());
  builder.RegisterService(s->worker_service_.get());
  s->server_ = builder.BuildAndStart();
  if (!s->server_ || s->port_ == 0) {
    return absl::UnavailableError(absl::StrCat(
        "listen='", config.listen, "': cannot bind (is another process listening on it?)"));
  }
  if (s->db_lock_) {
    if (absl::Status w = s->db_lock_->SetListen(s->address()); !w.ok()) return w;
  }
  if (auto* health = s->server_->GetHealthCheckService()) {
    health->SetServingStatus(true);
    health->SetServingStatus("gtgen.v1.GainTableService", true);
    health->SetServingStatus("gtgen.v1.WorkerService", true);
  }
  s->coordinator_->Start();
  return s;
}

CoordinatorServer::~CoordinatorServer() { Shutdown(); }

std::string CoordinatorServer::address() const {
  return absl::StrCat(host_.empty() || host_ == "0.0.0.0" || host_ == "[::]" ? "127.0.0.1" : host_,
                      ":", port_);
}

void CoordinatorServer::Shutdown() {
  if (shut_down_) return;
  shut_down_ = true;
  if (server_) {
    if (auto* health = server_->GetHealthCheckService()) health->SetServingStatus(false);
  }
  if (coordinator_) coordinator_->Stop();
  if (server_) {
    server_->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(5));
    server_->Wait();
  }
  db_lock_.reset();  // nothing writes the database any more
}

}  // namespace gtgen::server
