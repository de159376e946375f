// The service commands of gtgen: submit, watch, status, jobs, cancel, query,
// export. Each talks to the coordinator over gRPC (GainTableService), prints
// a person's view or, with --json, a machine's, and exits non-zero on error
// after one line "gtgen CMD: CODE: message" on stderr. UNAVAILABLE and
// ABORTED are retried with exponential backoff; nothing else is
// (proto::kClientCallPolicy).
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
#include "core/aircraft.h"
#include "proto/conversion.h"
#include "proto/gtgen.grpc.pb.h"
#include "proto/transport.h"

namespace gtgen::client {
namespace {

constexpr const char* kDefaultCoordinator = "127.0.0.1:50051";

using Clock = std::chrono::steady_clock;

struct Context {
  explicit Context(std::string name) : command(std::move(name)) {}
  std::string command;
  std::string coordinator;
  bool json = false;
  std::unique_ptr<v1::GainTableService::Stub> stub;
};

int Fail(const std::string& command, const absl::Status& status, int exit_code = 1) {
  std::cerr << "gtgen " << command << ": " << absl::StatusCodeToString(status.code()) << ": "
            << status.message() << "\n";
  return exit_code;
}

int Fail(const std::string& command, const grpc::Status& status) {
  return Fail(command, proto::FromGrpcStatus(status));
}

// A unary call under the client's policy.
grpc::Status CallWithRetry(const std::function<grpc::Status(grpc::ClientContext*)>& rpc) {
  return proto::CallWithRetry(proto::kClientCallPolicy, rpc);
}

// Parses the flags of a command plus the common --coordinator, --json,
// --token-file (default $GTGEN_TOKEN_FILE) and --tls-ca/--tls-cert/--tls-key.
absl::StatusOr<Flags> ParseFlags(const std::vector<std::string>& args, std::set<std::string> values,
                                 std::set<std::string> booleans, Context* ctx) {
  values.insert({"coordinator", "token-file", "tls-ca", "tls-cert", "tls-key"});
  booleans.insert("json");
  auto flags = Flags::Parse(args, values, booleans);
  if (!flags.ok()) return flags.status();
  const char* env = std::getenv("GTGEN_COORDINATOR");
  ctx->coordinator = flags->Get("coordinator").value_or(env && *env ? env : kDefaultCoordinator);
  ctx->json = flags->Has("json");
  proto::ClientTransportOptions transport;
  const char* token_env = std::getenv("GTGEN_TOKEN_FILE");
  transport.token_file = flags->Get("token-file").value_or(token_env ? token_env : "");
  transport.tls_ca = flags->Get("tls-ca").value_or("");
  transport.tls_cert = flags->Get("tls-cert").value_or("");
  transport.tls_key = flags->Get("tls-key").value_or("");
  auto channel = proto::MakeClientChannel(ctx->coordinator, transport);
  if (!channel.ok()) return channel.status();
  ctx->stub = v1::GainTableService::NewStub(*channel);
  return flags;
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
  return o;
}

absl::StatusOr<std::string> OneJobId(const Flags& flags) {
  if (flags.positional().size() != 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("expected one JOB id, got ", flags.positional().size(), " arguments"));
  }
  return flags.positional()[0];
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

int Submit(const std::vector<std::string>& args) {
  Context ctx("submit");
  auto flags = ParseFlags(args, FlagNames(kProblemValueFlags, {"aircraft"}),
                          {"variable-mass", "no-reuse-nominal"}, &ctx);
  if (!flags.ok()) return Fail(ctx.command, flags.status(), 2);
  if (!flags->positional().empty()) {
    return Fail(ctx.command,
                absl::InvalidArgumentError(
                    absl::StrCat("unexpected argument '", flags->positional()[0], "'")),
                2);
  }
  v1::SubmitJobRequest request;
  const std::string aircraft = flags->Get("aircraft").value_or("f4");
  const std::vector<std::string> builtins = core::Aircraft::BuiltinNames();
  if (std::find(builtins.begin(), builtins.end(), aircraft) != builtins.end()) {
    request.mutable_aircraft()->set_builtin_name(aircraft);
  } else {
    std::string path = aircraft;
    if (std::filesystem::is_directory(path)) path = (std::filesystem::path(path) / "aircraft.json").string();
    auto loaded = core::Aircraft::Load(path);
    if (!loaded.ok()) return Fail(ctx.command, loaded.status(), 2);
    *request.mutable_aircraft()->mutable_document() = proto::ToProto(loaded->document());
  }
  auto given = ParseProblemFlags(*flags);
  if (!given.ok()) return Fail(ctx.command, given.status(), 2);
  *request.mutable_options() = WireOptions(*given);
  v1::SubmitJobResponse response;
  const grpc::Status s = CallWithRetry(
      [&](grpc::ClientContext* c) { return ctx.stub->SubmitJob(c, request, &response); });
  if (!s.ok()) return Fail(ctx.command, s);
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

int Status(const std::vector<std::string>& args) {
  Context ctx("status");
  auto flags = ParseFlags(args, {}, {}, &ctx);
  if (!flags.ok()) return Fail(ctx.command, flags.status(), 2);
  auto job_id = OneJobId(*flags);
  if (!job_id.ok()) return Fail(ctx.command, job_id.status(), 2);
  v1::GetJobRequest request;
  request.set_job_id(*job_id);
  v1::JobStatus status;
  const grpc::Status s =
      CallWithRetry([&](grpc::ClientContext* c) { return ctx.stub->GetJob(c, request, &status); });
  if (!s.ok()) return Fail(ctx.command, s);
  if (ctx.json) {
    std::cout << StatusJson(status).dump(2) << "\n";
  } else {
    PrintStatus(status);
  }
  return 0;
}

int Jobs(const std::vector<std::string>& args) {
  Context ctx("jobs");
  auto flags = ParseFlags(args, {"limit"}, {}, &ctx);
  if (!flags.ok()) return Fail(ctx.command, flags.status(), 2);
  auto limit = flags->GetInt("limit", 50);
  if (!limit.ok()) return Fail(ctx.command, limit.status(), 2);
  v1::ListJobsRequest request;
  request.set_limit(*limit);
  v1::ListJobsResponse response;
  const grpc::Status s = CallWithRetry(
      [&](grpc::ClientContext* c) { return ctx.stub->ListJobs(c, request, &response); });
  if (!s.ok()) return Fail(ctx.command, s);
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

int Cancel(const std::vector<std::string>& args) {
  Context ctx("cancel");
  auto flags = ParseFlags(args, {}, {}, &ctx);
  if (!flags.ok()) return Fail(ctx.command, flags.status(), 2);
  auto job_id = OneJobId(*flags);
  if (!job_id.ok()) return Fail(ctx.command, job_id.status(), 2);
  v1::CancelJobRequest request;
  request.set_job_id(*job_id);
  v1::JobStatus status;
  const grpc::Status s = CallWithRetry(
      [&](grpc::ClientContext* c) { return ctx.stub->CancelJob(c, request, &status); });
  if (!s.ok()) return Fail(ctx.command, s);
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
  std::snprintf(buf, sizeof(buf), "%d/%d tasks, %d failed, %.1f solves/s, ETA %s",
                s.tasks_done(), s.tasks_total(), s.tasks_failed(), rate, eta.c_str());
  line += buf;
  if (!s.waiting_for_nominal_of_job_id().empty()) {
    line += absl::StrCat(", waiting for job ", s.waiting_for_nominal_of_job_id(), "'s nominal");
  }
  return line;
}

int Watch(const std::vector<std::string>& args) {
  Context ctx("watch");
  auto flags = ParseFlags(args, {}, {}, &ctx);
  if (!flags.ok()) return Fail(ctx.command, flags.status(), 2);
  auto job_id = OneJobId(*flags);
  if (!job_id.ok()) return Fail(ctx.command, job_id.status(), 2);
  const bool tty = !ctx.json && isatty(STDOUT_FILENO);
  v1::WatchJobRequest request;
  request.set_job_id(*job_id);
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
  while (true) {
    delivered = false;
    const grpc::Status s = proto::CallWithRetry(proto::kClientWatchPolicy, stream);
    if (s.ok()) break;
    // A stream that delivered before it broke: a fresh round of retries.
    if (delivered && proto::IsRetryable(proto::kClientWatchPolicy, s.error_code())) continue;
    if (tty) std::cout << "\n";
    return Fail(ctx.command, s);
  }
  if (tty) std::cout << "\n";
  if (!have_last) return Fail(ctx.command, absl::UnknownError("stream ended without a status"));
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

int Query(const std::vector<std::string>& args) {
  Context ctx("query");
  auto flags = ParseFlags(args, {"energy-to-go", "heading-to-go-deg"}, {}, &ctx);
  if (!flags.ok()) return Fail(ctx.command, flags.status(), 2);
  auto job_id = OneJobId(*flags);
  if (!job_id.ok()) return Fail(ctx.command, job_id.status(), 2);
  if (!flags->Has("energy-to-go")) {
    return Fail(ctx.command, absl::InvalidArgumentError("--energy-to-go FT is required"), 2);
  }
  auto energy = flags->GetDouble("energy-to-go", 0.0);
  if (!energy.ok()) return Fail(ctx.command, energy.status(), 2);
  auto heading = flags->GetDouble("heading-to-go-deg", 0.0);
  if (!heading.ok()) return Fail(ctx.command, heading.status(), 2);
  v1::QueryGainsRequest request;
  request.set_job_id(*job_id);
  request.set_energy_to_go_ft(*energy);
  request.set_heading_to_go_deg(*heading);
  v1::GainPoint p;
  const grpc::Status s =
      CallWithRetry([&](grpc::ClientContext* c) { return ctx.stub->QueryGains(c, request, &p); });
  if (!s.ok()) return Fail(ctx.command, s);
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
  if (ctx.json) {
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  std::printf("job %s at energy-to-go %.6g ft, heading-to-go %g deg\n", job_id->c_str(),
              p.energy_to_go_ft(), p.heading_to_go_deg());
  std::printf("  energy_ft                 %.10g\n", p.energy_ft());
  std::printf("  h_ft                      %.10g\n", p.h_ft());
  std::printf("  gamma_rad                 %.10g\n", p.gamma_rad());
  std::printf("  cl                        %.10g\n", p.cl());
  std::printf("  dcl_dh_per_ft             %.10g   (exact %.10g, %.1f digits agree)\n",
              p.dcl_dh_per_ft(), p.exact_dcl_dh_per_ft(), p.agreement_digits_h());
  std::printf("  dcl_dgamma_per_rad        %.10g   (exact %.10g, %.1f digits agree)\n",
              p.dcl_dgamma_per_rad(), p.exact_dcl_dgamma_per_rad(), p.agreement_digits_gamma());
  if (p.lattice()) {
    std::printf("  u_v, u_h                  %.10g, %.10g\n", p.u_v(), p.u_h());
    std::printf("  mu_rad                    %.10g\n", p.mu_rad());
    std::printf("  dcl_dpsi_per_rad          %.10g   (exact %.10g, %.1f digits agree)\n",
                p.dcl_dpsi_per_rad(), p.exact_dcl_dpsi_per_rad(), p.agreement_digits_psi());
    std::printf("  dmu_dh_rad_per_ft         %.10g   (exact %.10g)\n", p.dmu_dh_rad_per_ft(),
                p.exact_dmu_dh_rad_per_ft());
    std::printf("  dmu_dgamma_rad_per_rad    %.10g   (exact %.10g)\n",
                p.dmu_dgamma_rad_per_rad(), p.exact_dmu_dgamma_rad_per_rad());
    std::printf("  dmu_dpsi_rad_per_rad      %.10g   (exact %.10g)\n", p.dmu_dpsi_rad_per_rad(),
                p.exact_dmu_dpsi_rad_per_rad());
  }
  return 0;
}

int Export(const std::vector<std::string>& args) {
  Context ctx("export");
  auto flags = ParseFlags(args, {"format", "out"}, {}, &ctx);
  if (!flags.ok()) return Fail(ctx.command, flags.status(), 2);
  auto job_id = OneJobId(*flags);
  if (!job_id.ok()) return Fail(ctx.command, job_id.status(), 2);
  const std::string format = flags->Get("format").value_or("json");
  v1::ExportTableRequest request;
  request.set_job_id(*job_id);
  if (format == "csv") {
    request.set_format(v1::EXPORT_FORMAT_CSV);
  } else if (format == "json") {
    request.set_format(v1::EXPORT_FORMAT_JSON);
  } else {
    return Fail(ctx.command,
                absl::InvalidArgumentError(absl::StrCat("--format '", format, "': give csv or json")),
                2);
  }
  v1::ExportTableResponse response;
  const grpc::Status s = CallWithRetry(
      [&](grpc::ClientContext* c) { return ctx.stub->ExportTable(c, request, &response); });
  if (!s.ok()) return Fail(ctx.command, s);
  std::string content = response.content();
  if (format == "json") {
    // The stored document, laid out as `gtgen local --out` writes it.
    const nlohmann::json doc = nlohmann::json::parse(content, nullptr, false);
    if (doc.is_discarded()) {
      return Fail(ctx.command, absl::DataLossError("stored table is not valid JSON"));
    }
    content = doc.dump(1) + "\n";
  }
  const std::string out = flags->Get("out").value_or("-");
  if (out == "-") {
    std::cout << content;
    return 0;
  }
  {
    std::ofstream file(out, std::ios::binary);
    file << content;
    if (!file) {
      return Fail(ctx.command, absl::PermissionDeniedError(absl::StrCat("cannot write '", out, "'")));
    }
  }
  if (ctx.json) {
    std::cout << nlohmann::json{{"job_id", *job_id}, {"format", format}, {"out", out},
                                {"bytes", content.size()}}
                     .dump()
              << "\n";
  } else {
    std::cerr << "wrote " << out << " (" << format << ", " << content.size() << " bytes)\n";
  }
  return 0;
}

}  // namespace

int RunServiceCommand(const std::string& command, const std::vector<std::string>& args) {
  if (command == "submit") return Submit(args);
  if (command == "watch") return Watch(args);
  if (command == "status") return Status(args);
  if (command == "jobs") return Jobs(args);
  if (command == "cancel") return Cancel(args);
  if (command == "query") return Query(args);
  if (command == "export") return Export(args);
  return -1;
}

std::string ServiceUsage() {
  return "  submit    [--aircraft f4|PATH] [--final-time S] [--grid N] [--delta-h FT]\n"
         "            [--delta-gamma RAD] [--rtol R] [--variable-mass] [--no-reuse-nominal]\n"
         "            [--json]                               prints the job id; the nominal\n"
         "                                                   path of an earlier job of the same\n"
         "                                                   aircraft, rtol, final time and mass\n"
         "                                                   model is reused unless told not to\n"
         "  watch     JOB [--json]                            progress until the job ends\n"
         "  status    JOB [--json]\n"
         "  jobs      [--limit N] [--json]\n"
         "  cancel    JOB [--json]\n"
         "  query     JOB --energy-to-go FT [--heading-to-go-deg DEG] [--json]\n"
         "  export    JOB --format csv|json [--out FILE] [--json]\n"
         "  (service commands: --coordinator HOST:PORT, default $GTGEN_COORDINATOR or "
         "127.0.0.1:50051;\n"
         "   --token-file FILE, default $GTGEN_TOKEN_FILE; --tls-ca FILE [--tls-cert FILE "
         "--tls-key FILE])\n";
}

}  // namespace gtgen::client
