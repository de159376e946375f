// The service commands of gtgen: submit, watch, status, jobs, cancel, query,
// export. Each talks to the coordinator over gRPC (GainTableService), prints
// a person's view or, with --json, a machine's, and exits non-zero on error
// after one line "gtgen CMD: CODE: message" on stderr, the exit code that of
// the status (cli::ExitCodeFor), whether the client or the coordinator found
// the mistake. Each call has a deadline (--timeout) and is not retried by
// hand: gRPC's channel policy spans a hiccup (proto::ClientCallPolicy), and an
// unreachable coordinator is reported within seconds, with its address and
// how to start one.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <grpcpp/grpcpp.h>
#include <nlohmann/json.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "client/commands.h"
#include "client/flags.h"
#include "client/problem_flags.h"
#include "client/report.h"
#include "client/table_export.h"
#include "client/table_file.h"
#include "core/aircraft.h"
#include "core/closed_loop.h"
#include "proto/conversion.h"
#include "proto/gtgen.grpc.pb.h"
#include "proto/transport.h"

namespace gtgen::client {
namespace {

constexpr const char* kDefaultCoordinator = "127.0.0.1:50051";

using Clock = std::chrono::steady_clock;

// The flags of every service command (AddServiceFlags).
struct ServiceFlags {
  std::string coordinator = kDefaultCoordinator;  // --coordinator, $GTGEN_COORDINATOR
  proto::ClientTransportOptions transport;        // --token-file ($GTGEN_TOKEN_FILE), --tls-*
  double timeout_s = 0;                           // --timeout; 0: none (watch)
  bool json = false;                              // --json
};

// Adds the flags above; `timeout_s` > 0 adds --timeout with that default.
void AddServiceFlags(CLI::App* app, ServiceFlags* f, double timeout_s) {
  const std::string g = "Connection";
  app->add_option("--coordinator", f->coordinator, "the coordinator's address")
      ->type_name("HOST:PORT")->envname("GTGEN_COORDINATOR")->capture_default_str()->group(g);
  app->add_option("--token-file", f->transport.token_file,
                  "send the bearer token in FILE with every call")
      ->type_name("FILE")->envname("GTGEN_TOKEN_FILE")->group(g);
  app->add_option("--tls-ca", f->transport.tls_ca,
                  "TLS: PEM roots that verify the coordinator (default: plaintext)")
      ->type_name("FILE")->group(g);
  app->add_option("--tls-cert", f->transport.tls_cert, "TLS: PEM client certificate (mutual TLS)")
      ->type_name("FILE")->group(g);
  app->add_option("--tls-key", f->transport.tls_key, "TLS: PEM private key of --tls-cert")
      ->type_name("FILE")->group(g);
  if (timeout_s > 0) {
    f->timeout_s = timeout_s;
    app->add_option("--timeout", f->timeout_s,
                    "deadline of the call to the coordinator [s]; an unreachable coordinator "
                    "is reported sooner")
        ->type_name("S")->check(cli::PositiveNumber())->capture_default_str()->group(g);
  }
  AddJsonFlag(app, &f->json, "print JSON on stdout (for scripts)");
  app->footer(cli::EnvironmentHelp(
                  {{"GTGEN_COORDINATOR", "the coordinator's HOST:PORT when --coordinator is "
                                         "not given (else " + std::string(kDefaultCoordinator) +
                                         ")"},
                   {"GTGEN_TOKEN_FILE", "the token file when --token-file is not given"}}) +
              cli::ExitCodeHelp());
}

struct Context {
  std::string command;
  std::string coordinator;
  bool json = false;
  proto::CallPolicy policy;
  std::unique_ptr<v1::GainTableService::Stub> stub;
};

// One line "gtgen CMD: CODE: message" on stderr, and for an unreachable
// coordinator or a passed deadline a second line: the address tried and how
// to start a coordinator. Returns the status's exit code.
int Fail(const Context& ctx, const absl::Status& status) {
  std::cerr << "gtgen " << ctx.command << ": " << absl::StatusCodeToString(status.code()) << ": "
            << status.message() << "\n";
  if (status.code() == absl::StatusCode::kUnavailable ||
      status.code() == absl::StatusCode::kDeadlineExceeded) {
    std::cerr << "gtgen " << ctx.command << ": no answer from a coordinator at "
              << ctx.coordinator << "; start one with `gtgen-coordinator --db gtgen.db --listen "
              << ctx.coordinator << "` (or deploy/local-cluster.sh start), or give its address "
              << "with --coordinator or GTGEN_COORDINATOR\n";
  }
  return cli::ExitCodeFor(status.code());
}

int Fail(const Context& ctx, const grpc::Status& status) {
  return Fail(ctx, proto::FromGrpcStatus(status));
}

// The channel to the coordinator of `flags`, for command `name`.
absl::Status Connect(const std::string& name, const ServiceFlags& flags, Context* ctx) {
  ctx->command = name;
  ctx->coordinator = flags.coordinator;
  ctx->json = flags.json;
  ctx->policy = proto::ClientCallPolicy(std::chrono::milliseconds(
      static_cast<std::int64_t>(std::ceil(flags.timeout_s * 1000.0))));
  auto channel = proto::MakeClientChannel(ctx->coordinator, flags.transport);
  if (!channel.ok()) return channel.status();
  ctx->stub = v1::GainTableService::NewStub(*channel);
  return absl::OkStatus();
}

// A unary call under the command's policy.
grpc::Status Call(const Context& ctx,
                  const std::function<grpc::Status(grpc::ClientContext*)>& rpc) {
  return proto::CallWithRetry(ctx.policy, rpc);
}

// The problem flags given, and only those: the coordinator's defaults fill
// in the rest, and it checks every value (an explicit --final-time 0 is its
// INVALID_ARGUMENT to report, as for `gtgen local`).
v1::ProblemOptions WireOptions(const ProblemFlags& given) {
  v1::ProblemOptions o;
  if (given.final_time_s) o.set_final_time_s(*given.final_time_s);
  if (given.grid_points) o.set_grid_points(*given.grid_points);
  if (given.table_tolerance) *o.mutable_table_tolerance() = proto::ToProto(*given.table_tolerance);
  if (given.max_grid_points) o.set_max_grid_points(*given.max_grid_points);
  if (given.delta_h_ft) o.set_delta_h_ft(*given.delta_h_ft);
  if (given.delta_gamma_rad) o.set_delta_gamma_rad(*given.delta_gamma_rad);
  if (given.integration_rtol) o.set_integration_rtol(*given.integration_rtol);
  if (given.variable_mass) o.set_variable_mass(true);
  if (given.no_reuse_nominal) o.set_reuse_nominal(false);
  if (given.heading_to_go_deg) {
    for (double h : *given.heading_to_go_deg) o.add_heading_to_go_deg(h);
  }
  if (given.delta_psi_rad) o.set_delta_psi_rad(*given.delta_psi_rad);
  if (given.start_rule) o.set_start_rule(*given.start_rule);
  return o;
}

// The JOB argument of status, watch, cancel, query and export.
void AddJobArgument(CLI::App* app, std::string* job_id) {
  app->add_option("JOB", *job_id, "the job id (gtgen submit prints it; gtgen jobs lists them)")
      ->type_name("ID")->required();
}

// The JOB argument or --table FILE (issue 17: query, export, report), one of them.
void AddJobOrTable(CLI::App* app, std::string* job_id, std::string* table) {
  app->add_option("JOB", *job_id, "the job id (gtgen submit prints it; gtgen jobs lists them)")
      ->type_name("ID");
  app->add_option("--table", *table, "a table file (gtgen local --out) instead of JOB: no coordinator")
      ->type_name("FILE");
}

absl::Status CheckJobOrTable(const std::string& job_id, const std::string& table) {
  if (job_id.empty() == table.empty()) {
    return absl::InvalidArgumentError("JOB / --table: give a job id or --table FILE, one of them");
  }
  return absl::OkStatus();
}

// A DONE job's stored table document (ExportTable as JSON).
absl::StatusOr<nlohmann::json> FetchDocument(const Context& ctx, const std::string& job_id) {
  v1::ExportTableRequest request;
  request.set_job_id(job_id);
  request.set_format(v1::EXPORT_FORMAT_JSON);
  v1::ExportTableResponse response;
  const grpc::Status s = Call(
      ctx, [&](grpc::ClientContext* c) { return ctx.stub->ExportTable(c, request, &response); });
  if (!s.ok()) return proto::FromGrpcStatus(s);
  const nlohmann::json doc = nlohmann::json::parse(response.content(), nullptr, false);
  if (doc.is_discarded()) return absl::DataLossError("stored table is not valid JSON");
  return doc;
}

absl::StatusOr<TableFile> FetchTable(const Context& ctx, const std::string& job_id) {
  auto doc = FetchDocument(ctx, job_id);
  if (!doc.ok()) return doc.status();
  return TableFromDocument(*doc, "job " + job_id);
}

// The table of JOB (from the coordinator) or of --table FILE.
absl::StatusOr<TableFile> JobOrTableFile(const std::string& command, const ServiceFlags& service,
                                         const std::string& job_id, const std::string& table,
                                         Context* ctx) {
  ctx->command = command;
  ctx->coordinator = service.coordinator;
  if (absl::Status st = CheckJobOrTable(job_id, table); !st.ok()) return st;
  if (!table.empty()) return ReadTableFile(table);
  if (absl::Status st = Connect(command, service, ctx); !st.ok()) return st;
  return FetchTable(*ctx, job_id);
}

nlohmann::json StatusJson(const v1::JobStatus& s) {
  nlohmann::json workers = nlohmann::json::array();
  for (const auto& w : s.workers()) {
    workers.push_back({{"worker_id", w.worker_id()}, {"hostname", w.hostname()},
                       {"tasks_done", w.tasks_done()}});
  }
  nlohmann::json j = {
      {"job_id", s.job_id()},
      {"state", proto::JobStateName(s.state())},
      {"reason", s.reason()},
      {"aircraft", s.aircraft_name()},
      {"tasks_total", s.tasks_total()},
      {"tasks_done", s.tasks_done()},
      {"tasks_failed", s.tasks_failed()},
      {"tasks_running", s.tasks_running()},
      {"created_unix_ms", s.created_unix_ms()},
      {"started_unix_ms", s.started_unix_ms()},
      {"finished_unix_ms", s.finished_unix_ms()},
      {"nominals_done_unix_ms", s.nominals_done_unix_ms()},
      {"waiting_for_nominal_of_job_id", s.waiting_for_nominal_of_job_id()},
      {"solve_wall_s", s.solve_wall_s()},
      {"workers", workers},
  };
  if (s.has_options()) {
    const auto& o = s.options();
    j["options"] = {{"final_time_s", o.final_time_s()},
                    {"grid_points", o.grid_points()},
                    {"delta_h_ft", o.delta_h_ft()},
                    {"delta_gamma_rad", o.delta_gamma_rad()},
                    {"integration_rtol", o.integration_rtol()},
                    {"variable_mass", o.variable_mass()},
                    {"heading_to_go_deg", std::vector<double>(o.heading_to_go_deg().begin(),
                                                              o.heading_to_go_deg().end())}};
  }
  j["grid"] = {{"energy_to_go_ft", std::vector<double>(s.grid().energy_to_go_ft().begin(),
                                                       s.grid().energy_to_go_ft().end())},
               {"heading_to_go_deg", std::vector<double>(s.grid().heading_to_go_deg().begin(),
                                                         s.grid().heading_to_go_deg().end())}};
  return j;
}

std::string Seconds(double s) {
  char buf[32];
  if (s < 120) {
    std::snprintf(buf, sizeof(buf), "%.0f s", s);
  } else {
    std::snprintf(buf, sizeof(buf), "%dm%02ds", static_cast<int>(s) / 60, static_cast<int>(s) % 60);
  }
  return buf;
}

double ElapsedS(const v1::JobStatus& s) {
  if (s.started_unix_ms() == 0) return 0.0;
  const int64_t end = s.finished_unix_ms() ? s.finished_unix_ms()
                                           : std::chrono::duration_cast<std::chrono::milliseconds>(
                                                 std::chrono::system_clock::now().time_since_epoch())
                                                 .count();
  return std::max<int64_t>(0, end - s.started_unix_ms()) / 1000.0;
}

void PrintStatus(const v1::JobStatus& s) {
  std::printf("job %s: %s\n", s.job_id().c_str(), proto::JobStateName(s.state()).c_str());
  if (!s.reason().empty()) std::printf("  reason:   %s\n", s.reason().c_str());
  std::printf("  aircraft: %s\n", s.aircraft_name().c_str());
  if (s.has_options()) {
    std::printf("  options:  final time %g s%s, grid %d, delta_h %g ft, delta_gamma %g rad%s\n",
                s.options().final_time_s(), s.options().final_time_s() == 0 ? " (auto)" : "",
                s.options().grid_points(), s.options().delta_h_ft(), s.options().delta_gamma_rad(),
                s.options().variable_mass() ? ", variable mass" : "");
  }
  std::printf("  tasks:    %d/%d done, %d failed, %d running\n", s.tasks_done(), s.tasks_total(),
              s.tasks_failed(), s.tasks_running());
  if (!s.waiting_for_nominal_of_job_id().empty()) {
    std::printf("  waiting:  for job %s's nominal (same aircraft and problem, being solved; "
                "it will be reused)\n",
                s.waiting_for_nominal_of_job_id().c_str());
  }
  if (s.started_unix_ms()) std::printf("  elapsed:  %s\n", Seconds(ElapsedS(s)).c_str());
  if (s.started_unix_ms() && s.nominals_done_unix_ms()) {
    std::printf("  nominal:  done after %s\n",
                Seconds(std::max<int64_t>(0, s.nominals_done_unix_ms() - s.started_unix_ms()) /
                        1000.0)
                    .c_str());
  }
  for (const auto& w : s.workers()) {
    std::printf("  worker:   %s (%s) solved %d\n", w.worker_id().c_str(), w.hostname().c_str(),
                w.tasks_done());
  }
}

// ---------------------------------------------------------------------------

struct SubmitFlags {
  ServiceFlags service;
  std::string aircraft;
  CLI::Option* aircraft_option = nullptr;
  ProblemFlags problem;
};

int Submit(const SubmitFlags& flags) {
  Context ctx;
  if (absl::Status st = Connect("submit", flags.service, &ctx); !st.ok()) return Fail(ctx, st);
  // No job without a word of what job: `gtgen submit` alone used to start a
  // full default F-4 job.
  if (flags.aircraft_option->count() == 0 && !flags.problem.Any()) {
    return Fail(ctx, absl::InvalidArgumentError(
                         "say which job: --aircraft f4|PATH and any problem options (the "
                         "default F-4 job: gtgen submit --aircraft f4; see gtgen submit --help)"));
  }
  v1::SubmitJobRequest request;
  const std::string& aircraft = flags.aircraft;
  const std::vector<std::string> builtins = core::Aircraft::BuiltinNames();
  if (std::find(builtins.begin(), builtins.end(), aircraft) != builtins.end()) {
    request.mutable_aircraft()->set_builtin_name(aircraft);
  } else {
    std::string path = aircraft;
    if (std::filesystem::is_directory(path)) path = (std::filesystem::path(path) / "aircraft.json").string();
    auto loaded = core::Aircraft::Load(path);
    if (!loaded.ok()) return Fail(ctx, loaded.status());
    *request.mutable_aircraft()->mutable_document() = proto::ToProto(loaded->document());
  }
  *request.mutable_options() = WireOptions(flags.problem);
  v1::SubmitJobResponse response;
  const grpc::Status s =
      Call(ctx, [&](grpc::ClientContext* c) { return ctx.stub->SubmitJob(c, request, &response); });
  if (!s.ok()) return Fail(ctx, s);
  if (ctx.json) {
    std::cout << nlohmann::json{{"job_id", response.job_id()}}.dump() << "\n";
  } else {
    std::cout << response.job_id() << "\n";
    std::cerr << "submitted job " << response.job_id() << " (" << response.status().aircraft_name()
              << ", " << response.status().tasks_total() << " tasks planned) to "
              << ctx.coordinator << "; follow it with: gtgen watch " << response.job_id() << "\n";
  }
  return 0;
}

struct JobFlags {
  ServiceFlags service;
  std::string job_id;
};

int Status(const JobFlags& flags) {
  Context ctx;
  if (absl::Status st = Connect("status", flags.service, &ctx); !st.ok()) return Fail(ctx, st);
  v1::GetJobRequest request;
  request.set_job_id(flags.job_id);
  v1::JobStatus status;
  const grpc::Status s =
      Call(ctx, [&](grpc::ClientContext* c) { return ctx.stub->GetJob(c, request, &status); });
  if (!s.ok()) return Fail(ctx, s);
  if (ctx.json) {
    std::cout << StatusJson(status).dump(2) << "\n";
  } else {
    PrintStatus(status);
  }
  return 0;
}

struct JobsFlags {
  ServiceFlags service;
  int limit = 50;
};

int Jobs(const JobsFlags& flags) {
  Context ctx;
  if (absl::Status st = Connect("jobs", flags.service, &ctx); !st.ok()) return Fail(ctx, st);
  v1::ListJobsRequest request;
  request.set_limit(flags.limit);
  v1::ListJobsResponse response;
  const grpc::Status s =
      Call(ctx, [&](grpc::ClientContext* c) { return ctx.stub->ListJobs(c, request, &response); });
  if (!s.ok()) return Fail(ctx, s);
  if (ctx.json) {
    nlohmann::json jobs = nlohmann::json::array();
    for (const auto& j : response.jobs()) jobs.push_back(StatusJson(j));
    std::cout << nlohmann::json{{"jobs", jobs}}.dump(2) << "\n";
    return 0;
  }
  std::printf("%-6s %-10s %-18s %-11s %-7s %s\n", "JOB", "STATE", "AIRCRAFT", "TASKS", "FAILED",
              "ELAPSED");
  for (const auto& j : response.jobs()) {
    const std::string tasks = absl::StrCat(j.tasks_done(), "/", j.tasks_total());
    std::printf("%-6s %-10s %-18s %-11s %-7d %s\n", j.job_id().c_str(),
                proto::JobStateName(j.state()).c_str(), j.aircraft_name().c_str(), tasks.c_str(),
                j.tasks_failed(), j.started_unix_ms() ? Seconds(ElapsedS(j)).c_str() : "-");
  }
  return 0;
}

int Cancel(const JobFlags& flags) {
  Context ctx;
  if (absl::Status st = Connect("cancel", flags.service, &ctx); !st.ok()) return Fail(ctx, st);
  v1::CancelJobRequest request;
  request.set_job_id(flags.job_id);
  v1::JobStatus status;
  const grpc::Status s =
      Call(ctx, [&](grpc::ClientContext* c) { return ctx.stub->CancelJob(c, request, &status); });
  if (!s.ok()) return Fail(ctx, s);
  if (ctx.json) {
    std::cout << StatusJson(status).dump(2) << "\n";
  } else {
    std::printf("job %s %s (%d/%d tasks were done)\n", status.job_id().c_str(),
                proto::JobStateName(status.state()).c_str(), status.tasks_done(),
                status.tasks_total());
  }
  return 0;
}

// Solves per second over the last ~5 s of updates (fed once the job's nominal
// phase is over).
class RateMeter {
 public:
  void Add(int done) {
    const auto now = Clock::now();
    samples_.push_back({now, done});
    while (samples_.size() > 2 && now - samples_.front().first > std::chrono::seconds(5)) {
      samples_.pop_front();
    }
  }
  double PerSecond() const {
    if (samples_.size() < 2) return 0.0;
    const double dt =
        std::chrono::duration<double>(samples_.back().first - samples_.front().first).count();
    if (dt < 0.5) return 0.0;
    return (samples_.back().second - samples_.front().second) / dt;
  }

 private:
  std::deque<std::pair<Clock::time_point, int>> samples_;
};

std::string ProgressLine(const v1::JobStatus& s, double rate, bool bar) {
  const int total = std::max(1, s.tasks_total());
  std::string line = absl::StrCat("job ", s.job_id(), " ", proto::JobStateName(s.state()), " ");
  if (bar) {
    constexpr int kWidth = 30;
    const int filled = static_cast<int>(std::lround(kWidth * double(s.tasks_done()) / total));
    line += "[" + std::string(filled, '#') + std::string(kWidth - filled, '.') + "] ";
  }
  char buf[160];
  const int remaining = s.tasks_total() - s.tasks_done();
  std::string eta = "-";
  if (rate > 0.0 && remaining > 0) eta = Seconds(remaining / rate);
  if (remaining == 0 && s.tasks_total() > 0) eta = Seconds(0);
  if (proto::IsTerminal(s.state())) {  // no rate or ETA for a job that has ended
    std::snprintf(buf, sizeof(buf), "%d/%d tasks, %d failed", s.tasks_done(), s.tasks_total(),
                  s.tasks_failed());
  } else {
    std::snprintf(buf, sizeof(buf), "%d/%d tasks, %d failed, %.1f solves/s, ETA %s",
                  s.tasks_done(), s.tasks_total(), s.tasks_failed(), rate, eta.c_str());
  }
  line += buf;
  if (!s.waiting_for_nominal_of_job_id().empty()) {
    line += absl::StrCat(", waiting for job ", s.waiting_for_nominal_of_job_id(), "'s nominal");
  }
  return line;
}

int Watch(const JobFlags& flags) {
  Context ctx;
  if (absl::Status st = Connect("watch", flags.service, &ctx); !st.ok()) return Fail(ctx, st);
  const bool tty = !ctx.json && isatty(STDOUT_FILENO);
  v1::WatchJobRequest request;
  request.set_job_id(flags.job_id);
  RateMeter meter;
  v1::JobStatus last;
  bool have_last = false;
  auto last_print = Clock::now() - std::chrono::hours(1);
  std::string last_state;
  // One stream: prints each status as it comes; returns how the stream ended.
  bool delivered = false;
  auto stream = [&](grpc::ClientContext* rpc) {
    auto reader = ctx.stub->WatchJob(rpc, request);
    v1::JobStatus status;
    while (reader->Read(&status)) {
      delivered = true;
      // The rate of the neighbor phase: the nominal's tasks are few and long,
      // and would make the first ETA minutes too long (until then ETA "-").
      if (status.nominals_done_unix_ms() != 0) meter.Add(status.tasks_done());
      last = status;
      have_last = true;
      const std::string state = proto::JobStateName(status.state());
      if (ctx.json) {
        std::cout << StatusJson(status).dump() << std::endl;
      } else if (tty) {
        std::cout << "\r\033[K" << ProgressLine(status, meter.PerSecond(), true) << std::flush;
      } else if (state != last_state || proto::IsTerminal(status.state()) ||
                 Clock::now() - last_print > std::chrono::seconds(2)) {
        std::cout << ProgressLine(status, meter.PerSecond(), false) << std::endl;
        last_print = Clock::now();
      }
      last_state = state;
    }
    return reader->Finish();
  };
  // The first stream is not retried by hand (a coordinator that never
  // answered is reported at once); one that delivered before it broke gets a
  // fresh round of retries (a coordinator restarting mid-job).
  proto::CallPolicy policy = proto::kClientWatchPolicy;
  policy.retry_for = std::chrono::milliseconds(0);
  while (true) {
    delivered = false;
    const grpc::Status s = proto::CallWithRetry(policy, stream);
    if (s.ok()) break;
    if (delivered && proto::IsRetryable(proto::kClientWatchPolicy, s.error_code())) {
      policy = proto::kClientWatchPolicy;
      continue;
    }
    if (tty) std::cout << "\n";
    return Fail(ctx, s);
  }
  if (tty) std::cout << "\n";
  if (!have_last) return Fail(ctx, absl::UnknownError("stream ended without a status"));
  if (!ctx.json) {
    if (last.state() == v1::JOB_STATE_DONE) {
      std::printf("job %s DONE in %s: %d tasks on %d worker%s (%.1f s of solving)\n",
                  last.job_id().c_str(), Seconds(ElapsedS(last)).c_str(), last.tasks_done(),
                  last.workers_size(), last.workers_size() == 1 ? "" : "s", last.solve_wall_s());
    } else {
      std::printf("job %s %s: %s\n", last.job_id().c_str(),
                  proto::JobStateName(last.state()).c_str(), last.reason().c_str());
    }
  }
  return last.state() == v1::JOB_STATE_DONE ? 0 : 1;
}

struct QueryFlags {
  ServiceFlags service;
  std::string job_id;
  std::string table;
  double energy_to_go_ft = 0;
  double heading_to_go_deg = 0;
  bool clamp = false;
};

int Query(const QueryFlags& flags) {
  Context ctx;
  v1::GainPoint p;
  bool clamped = false;
  if (!flags.table.empty() || flags.clamp) {
    // Answered here from the table (a file, or the job's document).
    auto file = JobOrTableFile("query", flags.service, flags.job_id, flags.table, &ctx);
    if (!file.ok()) return Fail(ctx, file.status());
    auto q = QueryTable(file->table, flags.energy_to_go_ft, flags.heading_to_go_deg, flags.clamp,
                        &clamped);
    if (!q.ok()) return Fail(ctx, q.status());
    p = proto::ToProto(*q);
  } else {
    if (absl::Status st = CheckJobOrTable(flags.job_id, flags.table); !st.ok()) {
      ctx.command = "query";
      return Fail(ctx, st);
    }
    if (absl::Status st = Connect("query", flags.service, &ctx); !st.ok()) return Fail(ctx, st);
    v1::QueryGainsRequest request;
    request.set_job_id(flags.job_id);
    request.set_energy_to_go_ft(flags.energy_to_go_ft);
    request.set_heading_to_go_deg(flags.heading_to_go_deg);
    const grpc::Status s =
        Call(ctx, [&](grpc::ClientContext* c) { return ctx.stub->QueryGains(c, request, &p); });
    if (!s.ok()) return Fail(ctx, s);
  }
  const std::string source = flags.table.empty() ? "job " + flags.job_id : flags.table;
  // The keys of a `gains` entry of `gtgen local --json`.
  nlohmann::json j = {
      {"heading_to_go_deg", p.heading_to_go_deg()},
      {"energy_ft", p.energy_ft()},
      {"energy_to_go_ft", p.energy_to_go_ft()},
      {"h_ft", p.h_ft()},
      {"gamma_rad", p.gamma_rad()},
      {"cl", p.cl()},
      {"dcl_dh_per_ft", p.dcl_dh_per_ft()},
      {"dcl_dgamma_per_rad", p.dcl_dgamma_per_rad()},
      {"agreement_digits_h", p.agreement_digits_h()},
      {"agreement_digits_gamma", p.agreement_digits_gamma()},
      {"exact_dcl_dh_per_ft", p.exact_dcl_dh_per_ft()},
      {"exact_dcl_dgamma_per_rad", p.exact_dcl_dgamma_per_rad()},
  };
  if (p.lattice()) {
    // A 3-D table: the keys of a lattice `gains` entry.
    j["u_v"] = p.u_v();
    j["u_h"] = p.u_h();
    j["mu_rad"] = p.mu_rad();
    j["dcl_dpsi_per_rad"] = p.dcl_dpsi_per_rad();
    j["dmu_dh_rad_per_ft"] = p.dmu_dh_rad_per_ft();
    j["dmu_dgamma_rad_per_rad"] = p.dmu_dgamma_rad_per_rad();
    j["dmu_dpsi_rad_per_rad"] = p.dmu_dpsi_rad_per_rad();
    j["exact_dcl_dpsi_per_rad"] = p.exact_dcl_dpsi_per_rad();
    j["exact_dmu_dh_rad_per_ft"] = p.exact_dmu_dh_rad_per_ft();
    j["exact_dmu_dgamma_rad_per_rad"] = p.exact_dmu_dgamma_rad_per_rad();
    j["exact_dmu_dpsi_rad_per_rad"] = p.exact_dmu_dpsi_rad_per_rad();
    j["agreement_digits_psi"] = std::isnan(p.agreement_digits_psi())
                                    ? nlohmann::json()
                                    : nlohmann::json(p.agreement_digits_psi());
  }
  if (flags.clamp) {
    j["clamped"] = clamped;
    j["requested_energy_to_go_ft"] = flags.energy_to_go_ft;
    j["requested_heading_to_go_deg"] = flags.heading_to_go_deg;
  }
  if (flags.service.json) {
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  std::printf("%s at energy-to-go %.6g ft, heading-to-go %g deg\n", source.c_str(),
              p.energy_to_go_ft(), p.heading_to_go_deg());
  if (clamped) {
    std::printf("  clamped: the request (energy-to-go %.6g ft, heading-to-go %g deg) is outside "
                "the table; the values at the nearest end\n",
                flags.energy_to_go_ft, flags.heading_to_go_deg);
  }
  std::printf("  energy_ft            %18.10g\n", p.energy_ft());
  std::printf("  h_ft                 %18.10g\n", p.h_ft());
  std::printf("  gamma_rad            %18.10g\n", p.gamma_rad());
  std::printf("  cl                   %18.10g\n", p.cl());
  std::printf("  dcl_dh_per_ft        %18.10g   (exact %.10g, %.1f digits agree)\n",
              p.dcl_dh_per_ft(), p.exact_dcl_dh_per_ft(), p.agreement_digits_h());
  std::printf("  dcl_dgamma_per_rad   %18.10g   (exact %.10g, %.1f digits agree)\n",
              p.dcl_dgamma_per_rad(), p.exact_dcl_dgamma_per_rad(), p.agreement_digits_gamma());
  if (p.lattice()) {
    std::printf("  u_v                  %18.10g\n", p.u_v());
    std::printf("  u_h                  %18.10g\n", p.u_h());
    std::printf("  mu_rad               %18.10g\n", p.mu_rad());
    std::printf("  dcl_dpsi_per_rad     %18.10g   (exact %.10g, %.1f digits agree)\n",
                p.dcl_dpsi_per_rad(), p.exact_dcl_dpsi_per_rad(), p.agreement_digits_psi());
    std::printf("  dmu_dh_rad_per_ft    %18.10g   (exact %.10g)\n", p.dmu_dh_rad_per_ft(),
                p.exact_dmu_dh_rad_per_ft());
    std::printf("  dmu_dgamma_rad_per_rad %16.10g   (exact %.10g)\n",
                p.dmu_dgamma_rad_per_rad(), p.exact_dmu_dgamma_rad_per_rad());
    std::printf("  dmu_dpsi_rad_per_rad %18.10g   (exact %.10g)\n", p.dmu_dpsi_rad_per_rad(),
                p.exact_dmu_dpsi_rad_per_rad());
  }
  return 0;
}

struct ExportFlags {
  ServiceFlags service;
  std::string job_id;
  std::string table;
  std::string format = "json";
  std::string out = "-";
};

// Issue 17: every format written here from the table document (table_export.h).
// A job's JSON is the stored document as it is (laid out as `gtgen local
// --out` writes it); the other formats and --table read the table first.
absl::StatusOr<std::string> WriteExport(const ExportFlags& flags, Context* ctx) {
  if (flags.format == "json" && !flags.job_id.empty() && flags.table.empty()) {
    if (absl::Status st = Connect("export", flags.service, ctx); !st.ok()) return st;
    auto doc = FetchDocument(*ctx, flags.job_id);
    if (!doc.ok()) return doc.status();
    return WriteExportText(doc->dump(1) + "\n", flags.format, flags.out);
  }
  auto file = JobOrTableFile("export", flags.service, flags.job_id, flags.table, ctx);
  if (!file.ok()) return file.status();
  return WriteTableExport(*file, flags.format, flags.out, flags.job_id);
}

int Export(const ExportFlags& flags) {
  Context ctx;
  ctx.command = "export";
  auto written = WriteExport(flags, &ctx);
  if (!written.ok()) return Fail(ctx, written.status());
  if (flags.service.json && flags.out != "-") {
    std::cout << nlohmann::json{{"job_id", flags.job_id}, {"table", flags.table},
                                {"format", flags.format}, {"out", flags.out}}
                     .dump()
              << "\n";
  } else if (!written->empty()) {
    std::cerr << *written << "\n";
  }
  return 0;
}

struct ReportFlags {
  ServiceFlags service;
  std::string job_id;
  std::string table;
  std::string out;
  ReportOptions report;
};

// Issue 20: the report's closed-loop runs with a large range deficit, each
// warned about on stderr (whatever the output format); their --json entries.
nlohmann::json WarnLargeDeficits(const ReportFindings& findings) {
  nlohmann::json large = nlohmann::json::array();
  for (const ReportFindings::LargeDeficit& d : findings.large_range_deficits) {
    std::cerr << d.warning << "\n";
    large.push_back({{"altitude_offset_ft", d.altitude_offset_ft},
                     {"range_deficit_fraction", d.deficit_fraction}});
  }
  return large;
}

// Issue 17: the HTML report of JOB (a failed one's failure too) or of --table FILE.
int Report(const ReportFlags& flags) {
  Context ctx;
  ctx.command = "report";
  if (absl::Status st = CheckJobOrTable(flags.job_id, flags.table); !st.ok()) return Fail(ctx, st);
  ReportInput input;
  absl::StatusOr<TableFile> file = absl::UnknownError("no table");
  if (!flags.table.empty()) {
    input.title = "gtgen report: table " + flags.table;
    file = ReadTableFile(flags.table);
    if (!file.ok()) return Fail(ctx, file.status());
  } else {
    input.title = "gtgen report: job " + flags.job_id;
    if (absl::Status st = Connect("report", flags.service, &ctx); !st.ok()) return Fail(ctx, st);
    v1::GetJobRequest request;
    request.set_job_id(flags.job_id);
    v1::JobStatus status;
    const grpc::Status s =
        Call(ctx, [&](grpc::ClientContext* c) { return ctx.stub->GetJob(c, request, &status); });
    if (!s.ok()) return Fail(ctx, s);
    input.job = StatusJson(status);
    if (status.state() == v1::JOB_STATE_DONE) {
      file = FetchTable(ctx, flags.job_id);
      if (!file.ok()) return Fail(ctx, file.status());
    } else {
      input.failure = absl::StrCat("job ", flags.job_id, " is ", proto::JobStateName(status.state()),
                                   status.reason().empty() ? "" : ": " + status.reason());
    }
  }
  if (file.ok()) input.table = &*file;
  ReportFindings findings;
  if (absl::Status st = WriteReport(flags.out, RenderReport(input, flags.report, &findings));
      !st.ok()) {
    return Fail(ctx, st);
  }
  const nlohmann::json large = WarnLargeDeficits(findings);
  const std::string page = flags.out + "/index.html";
  if (flags.service.json) {
    std::cout << nlohmann::json{{"job_id", flags.job_id},
                                {"table", flags.table},
                                {"out", page},
                                {"has_table", input.table != nullptr},
                                {"large_range_deficits", large},
                                {"range_deficit_threshold_fraction",
                                 core::kLargeRangeDeficitFraction}}
                     .dump()
              << "\n";
  } else {
    std::cerr << "wrote " << page << (input.table ? "" : " (no table: the job's state and failure)")
              << "\n";
  }
  return 0;
}

}  // namespace

std::vector<Command> ServiceCommands() {
  constexpr double kRead = std::chrono::duration<double>(proto::kClientReadTimeout).count();
  constexpr double kWrite = std::chrono::duration<double>(proto::kClientWriteTimeout).count();
  return {
      {"submit", "submit a gain-table job; prints its id",
       [](CLI::App* app) -> CommandMain {
         auto f = std::make_shared<SubmitFlags>();
         f->aircraft_option = AddAircraftFlag(app, &f->aircraft);
         AddProblemFlags(app, &f->problem, /*with_reuse_nominal=*/true);
         AddServiceFlags(app, &f->service, kWrite);
         app->description(
             "submit a gain-table job; prints its id. Give at least --aircraft (the default "
             "F-4 job: gtgen submit --aircraft f4). The nominal path of an earlier job of the "
             "same aircraft, rtol, final time and mass model is reused unless "
             "--no-reuse-nominal.");
         return [f] { return Submit(*f); };
       }},
      {"watch", "follow a job's progress until it ends (exit 0 if DONE)",
       [](CLI::App* app) -> CommandMain {
         auto f = std::make_shared<JobFlags>();
         AddJobArgument(app, &f->job_id);
         AddServiceFlags(app, &f->service, 0);
         return [f] { return Watch(*f); };
       }},
      {"status", "a job's state, tasks, workers and options",
       [](CLI::App* app) -> CommandMain {
         auto f = std::make_shared<JobFlags>();
         AddJobArgument(app, &f->job_id);
         AddServiceFlags(app, &f->service, kRead);
         return [f] { return Status(*f); };
       }},
      {"jobs", "list the jobs, newest first",
       [](CLI::App* app) -> CommandMain {
         auto f = std::make_shared<JobsFlags>();
         app->add_option("--limit", f->limit, "at most N jobs")
             ->type_name("N")->check(cli::Integer(0, 1000000000L))->capture_default_str();
         AddServiceFlags(app, &f->service, kRead);
         return [f] { return Jobs(*f); };
       }},
      {"cancel", "cancel a job (its running tasks are dropped by their workers)",
       [](CLI::App* app) -> CommandMain {
         auto f = std::make_shared<JobFlags>();
         AddJobArgument(app, &f->job_id);
         AddServiceFlags(app, &f->service, kWrite);
         return [f] { return Cancel(*f); };
       }},
      {"query", "a DONE job's gains at an energy-to-go (spline interpolation)",
       [](CLI::App* app) -> CommandMain {
         auto f = std::make_shared<QueryFlags>();
         AddJobOrTable(app, &f->job_id, &f->table);
         app->add_option("--energy-to-go", f->energy_to_go_ft, "energy-to-go E_dash - E [ft]")
             ->type_name("FT")->check(cli::Number())->required();
         app->add_option("--heading-to-go-deg", f->heading_to_go_deg,
                         "heading-to-go [deg] (symmetric flight: 0)")
             ->type_name("DEG")->check(cli::Number())->capture_default_str();
         app->add_flag("--clamp", f->clamp,
                       "outside the table's range answer at the nearest end (said so in the "
                       "output) instead of OUT_OF_RANGE");
         AddServiceFlags(app, &f->service, kRead);
         return [f] { return Query(*f); };
       }},
      {"export", "a DONE job's table (or --table FILE) as JSON, CSV or C99 (docs/formats.md)",
       [](CLI::App* app) -> CommandMain {
         auto f = std::make_shared<ExportFlags>();
         AddJobOrTable(app, &f->job_id, &f->table);
         app->add_option("--format", f->format,
                         "json, csv (with '#' metadata lines) or c (gtgen_table.h/.c in --out DIR)")
             ->type_name("FORMAT")->check(CLI::IsMember({"json", "csv", "c"}))
             ->capture_default_str();
         app->add_option("--out", f->out, "write to FILE (a folder DIR for c); -: stdout")
             ->type_name("FILE")->capture_default_str();
         AddServiceFlags(app, &f->service, kWrite);
         return [f] { return Export(*f); };
       }},
      {"report", "an HTML report of a job (or --table FILE): plots, closed loop, statistics",
       [](CLI::App* app) -> CommandMain {
         auto f = std::make_shared<ReportFlags>();
         AddJobOrTable(app, &f->job_id, &f->table);
         app->add_option("--out", f->out, "write DIR/index.html (DIR created if missing)")
             ->type_name("DIR")->required();
         app->add_option("--altitude-offsets", f->report.altitude_offsets_ft,
                         "closed-loop starts: altitude offsets from the nominal [ft]")
             ->type_name("FT,...")->delimiter(',')->capture_default_str();
         AddServiceFlags(app, &f->service, kRead);
         return [f] { return Report(*f); };
       }},
  };
}

}  // namespace gtgen::client
