#include "server/coordinator.h"

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <iostream>
#include <optional>
#include <set>

#include <openssl/evp.h>
#include <sys/random.h>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "common/log.h"
#include "core/problem_options.h"
#include "core/result_json.h"
#include "common/status_macros.h"
#include "proto/conversion.h"
#include "proto/transport.h"
#include "server/request_limits.h"
#include "server/task_loss.h"

namespace gtgen::server {
namespace {

int64_t SystemNowMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

v1::JobState ToProtoState(storage::JobState s) {
  switch (s) {
    case storage::JobState::kQueued: return v1::JOB_STATE_QUEUED;
    case storage::JobState::kRunning: return v1::JOB_STATE_RUNNING;
    case storage::JobState::kDone: return v1::JOB_STATE_DONE;
    case storage::JobState::kFailed: return v1::JOB_STATE_FAILED;
    case storage::JobState::kCancelled: return v1::JOB_STATE_CANCELLED;
  }
  return v1::JOB_STATE_UNSPECIFIED;
}

v1::TaskKind ToProtoKind(storage::TaskKind k) {
  return k == storage::TaskKind::kNominal ? v1::TASK_KIND_NOMINAL : v1::TASK_KIND_NEIGHBOR;
}

absl::Status CheckFinite(const char* field, double value) {
  if (!std::isfinite(value)) {
    return absl::InvalidArgumentError(absl::StrCat(field, "=", value, ": not a finite number"));
  }
  return absl::OkStatus();
}

// Bounds on a submission, checked before the numerics look at it. gRPC itself
// accepts messages up to proto::kMaxMessageBytes; a job needs far less.
constexpr size_t kMaxSubmitBytes = 16u << 20;       // the whole SubmitJobRequest
constexpr size_t kMaxAircraftJsonBytes = 1u << 20;  // aircraft.document.aircraft_json
constexpr size_t kMaxAircraftFileBytes = 4u << 20;  // each aircraft.document.files entry
constexpr int kMaxAircraftFiles = 32;
constexpr int kMaxHeadings = 360;
// Stored nominals of the same aircraft examined for a new job's nominal task.
constexpr int kReuseCandidates = 16;

std::string Hex(const unsigned char* bytes, size_t n) {
  static const char kDigits[] = "0123456789abcdef";
  std::string out;
  out.reserve(2 * n);
  for (size_t i = 0; i < n; ++i) {
    out.push_back(kDigits[bytes[i] >> 4]);
    out.push_back(kDigits[bytes[i] & 15]);
  }
  return out;
}

std::string Sha256Hex(const std::string& text) {
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int n = 0;
  if (EVP_Digest(text.data(), text.size(), digest, &n, EVP_sha256(), nullptr) != 1) return "";
  return Hex(digest, n);
}

// kWorkerSecretBytes from the kernel's random source, as hex.
absl::StatusOr<std::string> NewWorkerSecret() {
  unsigned char bytes[kWorkerSecretBytes];
  size_t got = 0;
  while (got < sizeof(bytes)) {
    const ssize_t n = getrandom(bytes + got, sizeof(bytes) - got, 0);
    if (n < 0) {
      if (errno == EINTR) continue;
      return absl::InternalError("getrandom failed: no worker secret could be made");
    }
    got += static_cast<size_t>(n);
  }
  return Hex(bytes, sizeof(bytes));
}

// Compares in time independent of where the strings differ.
bool ConstantTimeEquals(const std::string& a, const std::string& b) {
  unsigned char diff = a.size() == b.size() ? 0 : 1;
  const std::string& c = a.size() == b.size() ? b : a;
  for (size_t i = 0; i < a.size(); ++i) diff |= static_cast<unsigned char>(a[i] ^ c[i]);
  return diff == 0;
}

// A result's attempt must be that of a lease of its task: >= 1 and not later
// than the task's attempts (an earlier one is stale: FAILED_PRECONDITION from
// the store).
absl::Status CheckAttempt(const storage::TaskRecord& task, int attempt, const char* what) {
  if (attempt < 1 || attempt > task.attempts) {
    return absl::InvalidArgumentError(absl::StrCat(
        "job ", task.job_id, ", task ", task.id, ": attempt=", attempt, ": not an attempt of this ",
        what, "'s lease (Task.attempt, 1 to ", task.attempts, ")"));
  }
  return absl::OkStatus();
}

// A result's result_json within the limit of its task's kind.
absl::Status CheckResultSize(const storage::TaskRecord& task, const std::string& result_json) {
  const bool nominal = task.kind == storage::TaskKind::kNominal;
  const size_t limit = nominal ? kMaxNominalResultBytes : kMaxNeighborResultBytes;
  if (result_json.size() <= limit) return absl::OkStatus();
  return absl::InvalidArgumentError(absl::StrCat(
      "job ", task.job_id, ", task ", task.id, ": result_json: ", result_json.size(),
      " bytes exceeds the limit of ", limit, " bytes for a ", nominal ? "nominal" : "neighbor",
      " result"));
}

// References to aircraft files: the string values of aircraft_json's "tables"
// object. nullopt if the JSON is not an object with such an object (the
// numerics report what is wrong with it).
std::optional<std::set<std::string>> ReferencedFiles(const std::string& aircraft_json) {
  const nlohmann::json j = nlohmann::json::parse(aircraft_json, nullptr, false);
  if (!j.is_object()) return std::nullopt;
  const auto tables = j.find("tables");
  if (tables == j.end() || !tables->is_object()) return std::nullopt;
  std::set<std::string> names;
  for (const auto& [key, value] : tables->items()) {
    if (value.is_string()) names.insert(value.get<std::string>());
  }
  return names;
}

// What the numerics do not check: sizes, and options the wire can express
// but the core reads differently (an explicit final_time_s of 0 is "auto" to
// the core, an error on the wire, as for `gtgen local --final-time 0`).
absl::Status CheckSubmission(const v1::SubmitJobRequest& request) {
  const size_t bytes = request.ByteSizeLong();
  if (bytes > kMaxSubmitBytes) {
    return absl::InvalidArgumentError(
        absl::StrCat("request: ", bytes, " bytes exceeds the limit of ", kMaxSubmitBytes,
                     " bytes"));
  }
  if (request.aircraft().has_builtin_name() && request.aircraft().builtin_name().empty()) {
    return absl::InvalidArgumentError("aircraft.builtin_name: empty");
  }
  if (request.aircraft().has_document()) {
    const v1::AircraftDocument& d = request.aircraft().document();
    if (d.aircraft_json().empty()) {
      return absl::InvalidArgumentError("aircraft.document.aircraft_json: empty");
    }
    if (d.aircraft_json().size() > kMaxAircraftJsonBytes) {
      return absl::InvalidArgumentError(
          absl::StrCat("aircraft.document.aircraft_json: ", d.aircraft_json().size(),
                       " bytes exceeds the limit of ", kMaxAircraftJsonBytes, " bytes"));
    }
    if (d.files_size() > kMaxAircraftFiles) {
      return absl::InvalidArgumentError(absl::StrCat("aircraft.document.files: ", d.files_size(),
                                                     " files exceeds the limit of ",
                                                     kMaxAircraftFiles));
    }
    for (const auto& [name, text] : d.files()) {
      if (name.empty() || name.size() > 255 || name.find('/') != std::string::npos ||
          name.find('\0') != std::string::npos || name == "." || name == "..") {
        return absl::InvalidArgumentError(absl::StrCat(
            "aircraft.document.files: name '", Quote(name),
            "' must be a plain file name of 1 to 255 characters"));
      }
      if (text.size() > kMaxAircraftFileBytes) {
        return absl::InvalidArgumentError(
            absl::StrCat("aircraft.document.files[", Quote(name), "]: ", text.size(),
                         " bytes exceeds the limit of ", kMaxAircraftFileBytes, " bytes"));
      }
    }
    // Every file must be one the aircraft reads: anything else would only be
    // stored, cached and sent to every worker.
    if (auto referenced = ReferencedFiles(d.aircraft_json())) {
      for (const auto& [name, text] : d.files()) {
        if (!referenced->count(name)) {
          return absl::InvalidArgumentError(absl::StrCat(
              "aircraft.document.files[", Quote(name),
              "]: not referenced by aircraft_json (its \"tables\" name ", referenced->size(),
              " files); remove it"));
        }
      }
    }
  }
  const v1::ProblemOptions& o = request.options();
  if (o.has_final_time_s() && !(std::isfinite(o.final_time_s()) && o.final_time_s() > 0.0)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "options.final_time_s=", o.final_time_s(),
        " s: must be > 0 (omit it to choose it from the final load factor)"));
  }
  if (o.heading_to_go_deg_size() > kMaxHeadings) {
    return absl::InvalidArgumentError(absl::StrCat("options.heading_to_go_deg: ",
                                                   o.heading_to_go_deg_size(),
                                                   " entries exceeds the limit of ", kMaxHeadings));
  }
  for (int i = 0; i < o.heading_to_go_deg_size(); ++i) {
    if (!std::isfinite(o.heading_to_go_deg(i))) {
      return absl::InvalidArgumentError(absl::StrCat("options.heading_to_go_deg[", i,
                                                     "]=", o.heading_to_go_deg(i),
                                                     ": not a finite number"));
    }
  }
  if (o.has_start_rule()) {
    if (absl::Status st = core::StartRuleFromName(o.start_rule()).status(); !st.ok()) {
      return absl::InvalidArgumentError(absl::StrCat("options.", st.message()));
    }
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<int64_t> ParseJobId(const std::string& job_id) {
  return ParseStrictJobId(job_id);
}

Coordinator::Coordinator(storage::Store* store, JobNumerics* numerics, CoordinatorOptions options)
    : store_(store),
      numerics_(numerics),
      options_(std::move(options)),
      cache_(options_.cache_budget_bytes) {
  if (!options_.clock) options_.clock = SystemNowMs;
}

Coordinator::CacheStats Coordinator::cache_stats() {
  std::lock_guard<std::mutex> lock(mu_);
  return CacheStats{cache_.bytes(), cache_.size(), cache_.evictions()};
}

Coordinator::~Coordinator() { Stop(); }

int64_t Coordinator::Now() const { return options_.clock(); }

void Coordinator::NotifyChange(bool job_may_have_ended) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    ++generation_;
    if (job_may_have_ended) ++ended_;
  }
  changed_.notify_all();
}

void Coordinator::Start() {
  std::lock_guard<std::mutex> lock(mu_);
  if (reaper_.joinable()) return;
  stopping_ = false;
  reaper_ = std::thread([this] {
    std::unique_lock<std::mutex> lock(mu_);
    auto last_pass = std::chrono::steady_clock::now();
    while (!stopping_) {
      changed_.wait_for(lock, std::chrono::milliseconds(options_.reaper_interval_ms),
                        [this] { return stopping_; });
      if (stopping_) break;
      lock.unlock();
      // A pass much later than planned: this process was stopped or starved
      // (SIGSTOP, swapping) and the workers' heartbeats went unanswered.
      // That outage is the coordinator's: leases get one period from now
      // instead of expiring (and counting toward max_attempts).
      const auto now = std::chrono::steady_clock::now();
      const auto gap = std::chrono::duration_cast<std::chrono::milliseconds>(now - last_pass);
      last_pass = now;
      if (gap.count() > options_.reaper_interval_ms + options_.heartbeat_interval_ms) {
        if (auto extended = store_->ExtendLeases(Now() + options_.lease_ms); !extended.ok()) {
          GTGEN_LOG(err) << "lease reaper: " << extended.status();
        } else if (*extended > 0) {
          GTGEN_LOG(warn) << "lease reaper: no pass for " << gap.count() << " ms (coordinator "
                          << "stopped or starved); " << *extended << " leases renewed for "
                          << options_.lease_ms << " ms";
        }
      }
      if (absl::Status s = ExpireLeases(); !s.ok()) {
        GTGEN_LOG(err) << "lease reaper: " << s << "\n";
      }
      lock.lock();
    }
  });
}

void Coordinator::BeginDrain() {
  draining_.store(true);
  NotifyChange();  // waiting long-polls return (nothing leased)
}

void Coordinator::Stop() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopping_ = true;
  }
  changed_.notify_all();
  if (reaper_.joinable()) reaper_.join();
}

namespace {
// After a coordinator restart a worker's channel, broken by the outage,
// reconnects on gRPC's backoff: attempts at most proto::kMaxReconnectBackoffMs
// apart, jittered by up to 20 %. Its finished result can therefore arrive that
// long after the restart plus the report's own retry backoff; twice the cap
// (6 s) covers both. Without it, a lease shorter than the reconnect gap
// expired before the result came (seen with a 1.5 s lease under load).
constexpr int64_t kReconnectAllowanceMs = 2 * proto::kMaxReconnectBackoffMs;
}  // namespace

absl::Status Coordinator::Recover() {
  // The leases held when the previous process stopped get one lease period
  // (plus the workers' reconnect allowance) from now: the outage was the
  // coordinator's, not the workers' (their finished results are still
  // coming), so it neither expires them nor counts toward max_attempts. A
  // worker that died meanwhile loses its lease that long after this start.
  const int64_t renewal_ms = options_.lease_ms + kReconnectAllowanceMs;
  GTGEN_ASSIGN_OR_RETURN(int64_t extended, store_->ExtendLeases(Now() + renewal_ms));
  if (extended > 0) {
    GTGEN_LOG(info) << extended << " leases of the previous run renewed for " << renewal_ms
                    << " ms (the lease and the workers' reconnect allowance; a coordinator "
                    << "outage does not expire them)";
  }
  GTGEN_RETURN_IF_ERROR(ExpireLeases());
  GTGEN_ASSIGN_OR_RETURN(std::vector<int64_t> jobs, store_->JobsAwaitingReduce());
  for (int64_t job_id : jobs) GTGEN_RETURN_IF_ERROR(ReduceJob(job_id));
  return absl::OkStatus();
}

absl::Status Coordinator::ExpireLeases() {
  GTGEN_ASSIGN_OR_RETURN(std::vector<storage::ExpiredLease> expired,
                         store_->ExpireLeases(Now(), options_.max_attempts));
  for (const auto& e : expired) {
    GTGEN_LOG(warn) << "job " << e.job_id << ", task " << e.task_id << ": lease of "
              << e.worker_id << " expired; " << (e.requeued ? "requeued" : "job failed") << "\n";
  }
  if (!expired.empty()) NotifyChange(/*job_may_have_ended=*/true);
  return absl::OkStatus();
}

absl::StatusOr<v1::JobStatus> Coordinator::ToStatus(const storage::JobRecord& job) {
  v1::JobStatus s;
  s.set_job_id(std::to_string(job.id));
  s.set_state(ToProtoState(job.state));
  s.set_reason(ShownReason(job.reason));
  s.set_aircraft_name(job.aircraft_name);
  if (auto options = numerics_->ParseOptions(job.options_json); options.ok()) {
    *s.mutable_options() = proto::ToProto(*options);
  }
  s.set_tasks_total(job.tasks_total);
  s.set_tasks_done(job.tasks_done);
  s.set_tasks_failed(job.tasks_failed);
  s.set_tasks_running(job.tasks_running);
  s.set_created_unix_ms(job.created_unix_ms);
  s.set_started_unix_ms(job.started_unix_ms);
  s.set_finished_unix_ms(job.finished_unix_ms);
  s.set_nominals_done_unix_ms(job.nominals_done_unix_ms);
  if (job.waiting_for_nominal_of_job != 0) {
    s.set_waiting_for_nominal_of_job_id(std::to_string(job.waiting_for_nominal_of_job));
  }
  s.set_solve_wall_s(job.solve_wall_s);
  if (!job.grid_json.empty()) {
    const nlohmann::json grid = nlohmann::json::parse(job.grid_json, nullptr, false);
    if (grid.is_object()) {
      for (const auto& e : grid.value("energy_to_go_ft", nlohmann::json::array())) {
        if (e.is_number()) s.mutable_grid()->add_energy_to_go_ft(e.get<double>());
      }
      for (const auto& h : grid.value("heading_to_go_deg", nlohmann::json::array())) {
        if (h.is_number()) s.mutable_grid()->add_heading_to_go_deg(h.get<double>());
      }
    }
  }
  for (const auto& w : job.workers) {
    v1::WorkerShare* share = s.add_workers();
    share->set_worker_id(w.worker_id);
    share->set_hostname(w.hostname.size() <= kMaxHostnameBytes ? w.hostname : Quote(w.hostname));
    share->set_tasks_done(w.tasks_done);
  }
  return s;
}

absl::StatusOr<v1::SubmitJobResponse> Coordinator::SubmitJob(const v1::SubmitJobRequest& request) {
  GTGEN_RETURN_IF_ERROR(CheckSubmission(request));
  std::optional<std::string> builtin;
  core::AircraftDocument document;
  const core::AircraftDocument* document_ptr = nullptr;
  switch (request.aircraft().source_case()) {
    case v1::AircraftSpec::kBuiltinName:
      builtin = request.aircraft().builtin_name();
      break;
    case v1::AircraftSpec::kDocument:
      document = proto::FromProto(request.aircraft().document());
      document_ptr = &document;
      break;
    default:
      return absl::InvalidArgumentError(
          "aircraft: missing (give aircraft.builtin_name or aircraft.document)");
  }
  const core::ProblemOptions options = proto::FromProto(request.options());
  absl::StatusOr<ValidatedJob> validated = numerics_->Validate(builtin, document_ptr, options);
  if (!validated.ok()) {
    // A submission is self-contained: an unknown built-in aircraft or a table
    // file missing from the document is bad input, not a missing resource.
    if (validated.status().code() == absl::StatusCode::kNotFound) {
      return absl::InvalidArgumentError(validated.status().message());
    }
    return validated.status();
  }
  ValidatedJob job = std::move(*validated);
  // A job that may reuse a stored nominal lets its nominal task wait while
  // another job's nominal of the same problem is being solved, and then
  // reuses that one instead of solving it a second time at the same time.
  storage::NominalSharing sharing;
  if (auto parsed = numerics_->ParseOptions(job.options_json); parsed.ok()) {
    sharing.nominal_key = core::NominalProblemKey(*parsed);
    sharing.waits_for_nominal = parsed->reuse_nominal;
  }
  GTGEN_ASSIGN_OR_RETURN(int64_t job_id,
                         store_->CreateJob(job.aircraft, job.options_json, job.tasks_planned,
                                           job.initial_tasks, Now(), sharing));
  NotifyChange();
  GTGEN_ASSIGN_OR_RETURN(storage::JobRecord record, store_->GetJob(job_id));
  GTGEN_LOG(info) << "job " << job_id << " submitted: " << record.aircraft_name << ", "
                  << job.tasks_planned << " tasks planned, options " << job.options_json;
  v1::SubmitJobResponse response;
  response.set_job_id(std::to_string(job_id));
  GTGEN_ASSIGN_OR_RETURN(*response.mutable_status(), ToStatus(record));
  return response;
}

absl::StatusOr<v1::JobStatus> Coordinator::GetJob(const std::string& job_id) {
  GTGEN_ASSIGN_OR_RETURN(int64_t id, ParseJobId(job_id));
  GTGEN_ASSIGN_OR_RETURN(storage::JobRecord record, store_->GetJob(id));
  return ToStatus(record);
}

absl::Status Coordinator::WatchJob(const std::string& job_id,
                                   const std::function<bool(const v1::JobStatus&)>& send,
                                   const std::function<bool()>& cancelled) {
  std::string last;
  const auto min_interval = std::chrono::milliseconds(std::max(0, options_.watch_min_interval_ms));
  while (true) {
    uint64_t seen, seen_ended;
    {
      std::lock_guard<std::mutex> lock(mu_);
      seen = generation_;
      seen_ended = ended_;
    }
    const auto read_at = std::chrono::steady_clock::now();
    GTGEN_ASSIGN_OR_RETURN(v1::JobStatus status, GetJob(job_id));
    std::string bytes = status.SerializeAsString();
    if (bytes != last) {
      if (!send(status)) return absl::CancelledError("watch: client went away");
      last = std::move(bytes);
    }
    if (proto::IsTerminal(status.state())) return absl::OkStatus();
    std::unique_lock<std::mutex> lock(mu_);
    changed_.wait_for(lock, std::chrono::milliseconds(options_.watch_poll_ms),
                      [&] { return generation_ != seen || stopping_; });
    // Coalesce the changes of the next min_interval into one read, unless the
    // job may have ended.
    changed_.wait_until(lock, read_at + min_interval,
                        [&] { return ended_ != seen_ended || stopping_; });
    if (stopping_) return absl::UnavailableError("coordinator shutting down");
    if (cancelled && cancelled()) return absl::CancelledError("watch cancelled by the client");
  }
}

absl::StatusOr<v1::JobStatus> Coordinator::CancelJob(const std::string& job_id) {
  GTGEN_ASSIGN_OR_RETURN(int64_t id, ParseJobId(job_id));
  GTGEN_ASSIGN_OR_RETURN(storage::JobRecord record, store_->CancelJob(id, Now()));
  GTGEN_LOG(info) << "job " << id << " cancelled (" << record.tasks_done << "/"
                  << record.tasks_total << " tasks were done)";
  NotifyChange(/*job_may_have_ended=*/true);
  return ToStatus(record);
}

absl::StatusOr<v1::ListJobsResponse> Coordinator::ListJobs(const v1::ListJobsRequest& request) {
  if (request.limit() < 0) {
    return absl::InvalidArgumentError(absl::StrCat("limit=", request.limit(), ": must be >= 0"));
  }
  GTGEN_ASSIGN_OR_RETURN(std::vector<storage::JobRecord> jobs, store_->ListJobs(request.limit()));
  v1::ListJobsResponse response;
  for (const auto& job : jobs) {
    GTGEN_ASSIGN_OR_RETURN(*response.add_jobs(), ToStatus(job));
  }
  return response;
}

absl::StatusOr<std::shared_ptr<const TableView>> Coordinator::Table(int64_t job_id) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (const CacheValue* v = cache_.Get({CacheKind::kTable, job_id})) {
      return std::get<std::shared_ptr<const TableView>>(*v);
    }
  }
  GTGEN_ASSIGN_OR_RETURN(storage::JobRecord job, store_->GetJob(job_id));
  if (job.state != storage::JobState::kDone) {
    return absl::FailedPreconditionError(absl::StrCat(
        "job ", job_id, " is ", storage::JobStateName(job.state), ": no table yet (",
        job.tasks_done, " of ", job.tasks_total, " tasks done)",
        job.reason.empty() ? "" : ": " + job.reason));
  }
  GTGEN_ASSIGN_OR_RETURN(std::string json, store_->GetTable(job_id));
  GTGEN_ASSIGN_OR_RETURN(std::shared_ptr<const TableView> table, numerics_->LoadTable(json));
  // Charged as its document's size (the parsed table is not larger).
  std::lock_guard<std::mutex> lock(mu_);
  cache_.Put({CacheKind::kTable, job_id}, table, json.size());
  return table;
}

absl::StatusOr<v1::GainPoint> Coordinator::QueryGains(const v1::QueryGainsRequest& request) {
  GTGEN_ASSIGN_OR_RETURN(int64_t id, ParseJobId(request.job_id()));
  GTGEN_RETURN_IF_ERROR(CheckFinite("energy_to_go_ft", request.energy_to_go_ft()));
  GTGEN_RETURN_IF_ERROR(CheckFinite("heading_to_go_deg", request.heading_to_go_deg()));
  GTGEN_ASSIGN_OR_RETURN(std::shared_ptr<const TableView> table, Table(id));
  GTGEN_ASSIGN_OR_RETURN(core::GainQuery q,
                         table->Query(request.energy_to_go_ft(), request.heading_to_go_deg()));
  return proto::ToProto(q);
}

absl::StatusOr<v1::ExportTableResponse> Coordinator::ExportTable(
    const v1::ExportTableRequest& request) {
  GTGEN_ASSIGN_OR_RETURN(int64_t id, ParseJobId(request.job_id()));
  if (request.format() != v1::EXPORT_FORMAT_CSV && request.format() != v1::EXPORT_FORMAT_JSON) {
    return absl::InvalidArgumentError(absl::StrCat(
        "format=", request.format(), ": give EXPORT_FORMAT_CSV or EXPORT_FORMAT_JSON"));
  }
  GTGEN_ASSIGN_OR_RETURN(std::shared_ptr<const TableView> table, Table(id));
  v1::ExportTableResponse response;
  if (request.format() == v1::EXPORT_FORMAT_CSV) {
    response.set_content(table->ToCsv());
    response.set_media_type("text/csv");
  } else {
    GTGEN_ASSIGN_OR_RETURN(std::string json, store_->GetTable(id));
    response.set_content(std::move(json));
    response.set_media_type("application/json");
  }
  return response;
}

absl::StatusOr<v1::RegisterWorkerResponse> Coordinator::RegisterWorker(
    const v1::RegisterWorkerRequest& request) {
  if (request.threads() < 0) {
    return absl::InvalidArgumentError(absl::StrCat("threads=", request.threads(), ": must be >= 0"));
  }
  GTGEN_RETURN_IF_ERROR(CheckPrintableField("hostname", request.hostname(), kMaxHostnameBytes));
  GTGEN_RETURN_IF_ERROR(CheckPrintableField("version", request.version(), kMaxVersionBytes));
  GTGEN_ASSIGN_OR_RETURN(std::string secret, NewWorkerSecret());
  GTGEN_ASSIGN_OR_RETURN(std::string id,
                         store_->RegisterWorker(request.hostname(), request.pid(),
                                                request.threads(), Now(), Sha256Hex(secret)));
  {
    std::lock_guard<std::mutex> lock(secrets_mu_);
    secret_sha256_[id] = Sha256Hex(secret);
  }
  GTGEN_LOG(info) << "registered " << id << " (" << request.hostname() << ", pid "
            << request.pid() << ", " << request.threads() << " threads)\n";
  v1::RegisterWorkerResponse response;
  response.set_worker_id(id);
  response.set_worker_secret(secret);
  response.set_heartbeat_interval_ms(options_.heartbeat_interval_ms);
  response.set_lease_duration_ms(static_cast<int32_t>(options_.lease_ms));
  response.set_converged_results_without_solution(true);
  return response;
}

absl::Status Coordinator::CheckWorker(const std::string& worker_id, const std::string& secret) {
  GTGEN_RETURN_IF_ERROR(CheckFieldSize("worker_id", worker_id, kMaxWorkerIdBytes));
  GTGEN_RETURN_IF_ERROR(CheckFieldSize("worker_secret", secret, kMaxWorkerSecretBytes));
  GTGEN_ASSIGN_OR_RETURN(std::optional<std::string> stored, WorkerSecretSha256(worker_id));
  const std::string quoted = Quote(worker_id);
  if (!stored) {
    return absl::NotFoundError(
        absl::StrCat("worker '", quoted, "' not registered (call RegisterWorker)"));
  }
  if (stored->empty()) {
    return absl::NotFoundError(absl::StrCat(
        "worker '", quoted,
        "' was registered without a secret (by an older coordinator): call RegisterWorker"));
  }
  if (secret.empty()) {
    return absl::PermissionDeniedError(absl::StrCat(
        "worker_secret: missing for worker '", quoted,
        "' (every worker call carries the secret RegisterWorker returned)"));
  }
  if (!ConstantTimeEquals(Sha256Hex(secret), *stored)) {
    return absl::PermissionDeniedError(absl::StrCat(
        "worker_secret: not the secret issued to worker '", quoted,
        "' (a worker speaks only for itself, with the secret RegisterWorker returned to it)"));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::optional<std::string>> Coordinator::WorkerSecretSha256(
    const std::string& worker_id) {
  {
    std::lock_guard<std::mutex> lock(secrets_mu_);
    auto it = secret_sha256_.find(worker_id);
    if (it != secret_sha256_.end()) return std::optional<std::string>(it->second);
  }
  GTGEN_ASSIGN_OR_RETURN(std::optional<std::string> stored, store_->WorkerSecretSha256(worker_id));
  // An unknown id is not kept: it may be registered later.
  if (stored) {
    std::lock_guard<std::mutex> lock(secrets_mu_);
    secret_sha256_.emplace(worker_id, *stored);
  }
  return stored;
}

absl::StatusOr<v1::JobContext> Coordinator::Context(int64_t job_id, bool need_nominal) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (const CacheValue* v = cache_.Get({CacheKind::kContext, job_id})) {
      return *std::get<std::shared_ptr<const v1::JobContext>>(*v);
    }
  }
  GTGEN_ASSIGN_OR_RETURN(storage::JobInputs in, store_->LoadJobContext(job_id));
  v1::JobContext context;
  context.set_job_id(std::to_string(job_id));
  context.mutable_aircraft()->set_aircraft_json(in.aircraft.document_json);
  for (const auto& [name, text] : in.aircraft.files) {
    (*context.mutable_aircraft()->mutable_files())[name] = text;
  }
  context.set_options_json(in.options_json);
  if (!in.nominal_result_json.empty()) context.set_nominal_result_json(in.nominal_result_json[0]);
  if (need_nominal && context.nominal_result_json().empty()) {
    return absl::InternalError(absl::StrCat("job ", job_id, ": neighbor task leased before the nominal result was stored"));
  }
  if (!need_nominal && context.nominal_result_json().empty()) {
    // The nominal task: offer the most recent stored nominal of the same
    // aircraft and nominal problem (the worker checks and completes it,
    // core::ReuseNominal, or solves from cold if it does not fit).
    auto options = numerics_->ParseOptions(in.options_json);
    if (options.ok() && options->reuse_nominal) {
      // Reuse only saves time: a failed lookup leaves the task to a cold solve.
      auto stored = store_->StoredNominalLike(
          job_id, kReuseCandidates, [&](const std::string& options_json) {
            auto earlier = numerics_->ParseOptions(options_json);
            return earlier.ok() && core::SameNominalProblem(*options, *earlier);
          });
      if (!stored.ok()) {
        GTGEN_LOG(warn) << "job " << job_id
                  << ": no stored nominal offered (lookup failed: " << stored.status().message()
                  << ")\n";
      } else if (stored->has_value()) {
        const storage::StoredNominal& s = **stored;
        context.set_reusable_nominal_json(s.result_json);
        context.set_reusable_nominal_options_json(s.options_json);
        context.set_reusable_nominal_job_id(std::to_string(s.job_id));
      }
    }
  }
  if (!context.nominal_result_json().empty()) {
    const size_t bytes = context.ByteSizeLong();
    auto shared = std::make_shared<const v1::JobContext>(context);
    std::lock_guard<std::mutex> lock(mu_);
    cache_.Put({CacheKind::kContext, job_id}, std::move(shared), bytes);
  }
  return context;
}

absl::Status Coordinator::CheckLeaseRequest(const v1::LeaseTaskRequest& request) const {
  if (request.wait_ms() < 0) {
    return absl::InvalidArgumentError(absl::StrCat("wait_ms=", request.wait_ms(), ": must be >= 0"));
  }
  if (request.max_tasks() < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("max_tasks=", request.max_tasks(), ": must be >= 0 (0 or 1: one task)"));
  }
  if (request.cached_job_ids_size() > kMaxCachedJobIds) {
    return absl::InvalidArgumentError(absl::StrCat("cached_job_ids: ", request.cached_job_ids_size(),
                                                   " ids exceeds the limit of ", kMaxCachedJobIds));
  }
  for (const std::string& id : request.cached_job_ids()) {
    GTGEN_RETURN_IF_ERROR(CheckFieldSize("cached_job_ids[]", id, kMaxJobIdBytes));
  }
  return absl::OkStatus();
}

absl::Status Coordinator::LeaseUnavailable() {
  std::lock_guard<std::mutex> lock(mu_);
  if (stopping_) return absl::UnavailableError("coordinator shutting down");
  if (draining_.load()) return absl::UnavailableError("coordinator draining: no new leases");
  return absl::OkStatus();
}

int Coordinator::LeaseMaxTasks(const v1::LeaseTaskRequest& request) const {
  return std::clamp(request.max_tasks(), 1, std::max(1, options_.max_tasks_per_lease));
}

absl::StatusOr<v1::LeaseTaskResponse> Coordinator::LeaseResponse(
    const std::vector<storage::TaskRecord>& tasks, const v1::LeaseTaskRequest& request) {
  v1::LeaseTaskResponse response;
  for (size_t i = 0; i < tasks.size(); ++i) {
    const storage::TaskRecord& task = tasks[i];
    v1::Task* t = i == 0 ? response.mutable_task() : response.add_more_tasks();
    t->set_task_id(task.id);
    t->set_job_id(std::to_string(task.job_id));
    t->set_kind(ToProtoKind(task.kind));
    t->set_attempt(task.attempts);
    t->set_payload_json(task.payload_json);
    t->set_lease_deadline_unix_ms(task.lease_deadline_unix_ms);
    if (i > 0) continue;  // same job: the first one carries the context
    const bool neighbor = task.kind == storage::TaskKind::kNeighbor;
    bool cached = false;
    for (const auto& id : request.cached_job_ids()) cached |= id == t->job_id();
    if (!(neighbor && cached)) {
      GTGEN_ASSIGN_OR_RETURN(*t->mutable_context(), Context(task.job_id, neighbor));
    }
  }
  return response;
}

absl::StatusOr<v1::LeaseTaskResponse> Coordinator::LeaseTask(
    const v1::LeaseTaskRequest& request, const std::function<bool()>& cancelled) {
  GTGEN_RETURN_IF_ERROR(CheckWorker(request.worker_id(), request.worker_secret()));
  GTGEN_RETURN_IF_ERROR(CheckLeaseRequest(request));
  const int wait_ms = std::min(request.wait_ms(), options_.max_lease_wait_ms);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(wait_ms);
  while (true) {
    uint64_t seen;
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (stopping_) return absl::UnavailableError("coordinator shutting down");
      if (draining_.load()) return absl::UnavailableError("coordinator draining: no new leases");
      seen = generation_;
    }
    GTGEN_ASSIGN_OR_RETURN(std::vector<storage::TaskRecord> tasks,
                           store_->LeaseTasks(request.worker_id(), Now(), options_.lease_ms,
                                              LeaseMaxTasks(request)));
    if (!tasks.empty()) {
      NotifyChange();
      return LeaseResponse(tasks, request);
    }
    std::unique_lock<std::mutex> lock(mu_);
    const bool woke = changed_.wait_until(lock, deadline,
                                          [&] { return generation_ != seen || stopping_; });
    if (!woke) return v1::LeaseTaskResponse();
    if (cancelled && cancelled()) return absl::CancelledError("lease request cancelled");
  }
}

absl::StatusOr<v1::HeartbeatResponse> Coordinator::Heartbeat(const v1::HeartbeatRequest& request) {
  GTGEN_RETURN_IF_ERROR(CheckWorker(request.worker_id(), request.worker_secret()));
  if (request.task_ids_size() > kMaxHeartbeatTasks) {
    return absl::InvalidArgumentError(absl::StrCat("task_ids: ", request.task_ids_size(),
                                                   " ids exceeds the limit of ", kMaxHeartbeatTasks));
  }
  const int64_t now = Now();
  std::vector<int64_t> ids(request.task_ids().begin(), request.task_ids().end());
  GTGEN_ASSIGN_OR_RETURN(std::vector<int64_t> lost,
                         store_->RenewLeases(request.worker_id(), ids, now, options_.lease_ms));
  v1::HeartbeatResponse response;
  for (int64_t id : lost) {
    response.add_lost_task_ids(id);
    v1::LostTask* why = response.add_lost_tasks();  // for the worker's log
    why->set_task_id(id);
    why->set_reason(TaskLossReasonOf(store_, id));
  }
  response.set_lease_deadline_unix_ms(now + options_.lease_ms);
  return response;
}

absl::StatusOr<v1::CompleteTaskResponse> Coordinator::CompleteTask(
    const v1::CompleteTaskRequest& request) {
  GTGEN_RETURN_IF_ERROR(CheckWorker(request.worker_id(), request.worker_secret()));
  GTGEN_ASSIGN_OR_RETURN(storage::TaskRecord task, store_->GetTask(request.task_id()));
  v1::CompleteTaskResponse response;
  if (task.state == storage::TaskState::kDone) {
    response.set_accepted(false);  // duplicate: ignored
    return response;
  }
  GTGEN_RETURN_IF_ERROR(CheckAttempt(task, request.attempt(), "result"));
  GTGEN_RETURN_IF_ERROR(CheckResultSize(task, request.result_json()));
  // Also checks that the result is of this task (grid index, perturbation).
  // A nominal's document (about 1 MB) is read once for its summary and its
  // plan.
  std::optional<absl::StatusOr<PlannedNeighbors>> plan;
  absl::StatusOr<storage::SolutionRecord> summary;
  if (task.kind == storage::TaskKind::kNominal) {
    GTGEN_ASSIGN_OR_RETURN(storage::JobRecord job, store_->GetJob(task.job_id));
    absl::StatusOr<NominalCompletion> nominal =
        numerics_->SummarizeNominal(task, request.result_json(), job.options_json);
    if (nominal.ok()) {
      summary = std::move(nominal->summary);
      plan = std::move(nominal->plan);
    } else {
      summary = nominal.status();
    }
  } else {
    summary = numerics_->Summarize(task, request.result_json());
  }
  if (!summary.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("job ", task.job_id, ", task ", task.id,
                                                   ": result_json: ", summary.status().message()));
  }
  storage::SolutionRecord solution = std::move(*summary);
  solution.result_json = StoredDocument(task, solution.converged, request.result_json());
  if (solution.wall_s <= 0.0) solution.wall_s = request.wall_s();

  storage::CompletionEffects effects;
  std::string failure;  // why the job cannot go on after this completion
  if (task.kind == storage::TaskKind::kNominal) {
    if (!solution.converged) {
      failure = absl::StrCat("nominal (task ", task.id, ") did not converge: ", solution.termination);
    } else if (!plan) {
      return absl::InternalError(absl::StrCat("task ", task.id, ": a converged nominal not planned"));
    } else if (plan->ok()) {
      effects.new_tasks = std::move((*plan)->tasks);
      effects.grid_json = std::move((*plan)->grid_json);
      if (effects.new_tasks.empty()) failure = "planning the neighbor tasks gave no task";
    } else {
      failure = absl::StrCat("planning the neighbor tasks: ", plan->status().message());
    }
  } else if (numerics_->PlansAfter(task)) {
    // A 3-D job's heading chain: its members' neighbor tasks, stored with it.
    if (auto more = numerics_->PlanAfterTask(task, request.result_json()); more.ok()) {
      effects.new_tasks = std::move(*more);
    } else {
      failure = absl::StrCat("planning the tasks after ", task.perturbation, " of grid point ",
                             task.grid_index, ": ", more.status().message());
    }
  }
  GTGEN_ASSIGN_OR_RETURN(storage::CompleteResult result,
                         store_->CompleteTask(request.worker_id(), task.id, solution, effects,
                                              Now(), request.attempt()));
  response.set_accepted(result.outcome == storage::CompleteOutcome::kAccepted);
  if (response.accepted() && !failure.empty()) {
    GTGEN_RETURN_IF_ERROR(store_->FailJob(task.job_id, failure, Now()));
  } else if (response.accepted() && result.job_ready_to_reduce) {
    NotifyChange();
    GTGEN_RETURN_IF_ERROR(ReduceJob(task.job_id));
  }
  NotifyChange(/*job_may_have_ended=*/response.accepted() && !failure.empty());
  if (request.has_lease_next()) {
    v1::LeaseTaskResponse next =
        LeaseNext(request.lease_next(), request.worker_id(), request.worker_secret(),
                  absl::StrCat("the completion of task ", task.id));
    if (next.has_task()) {
      *response.mutable_next_task() = std::move(*next.mutable_task());
      for (v1::Task& more : *next.mutable_more_tasks()) {
        *response.add_more_next_tasks() = std::move(more);
      }
    }
  }
  return response;
}

void Coordinator::GiveBack(const std::string& worker_id,
                           const std::vector<storage::TaskRecord>& tasks, const std::string& why) {
  for (const storage::TaskRecord& t : tasks) {
    auto released = store_->FailTask(worker_id, t.id,
                                     absl::StrCat("leased with a batch, not sent: ", why), false,
                                     options_.max_attempts, Now(), t.attempts, /*released=*/true);
    if (!released.ok()) {
      GTGEN_LOG(warn) << "task " << t.id << " leased to " << worker_id << " and not sent (" << why
                      << ") not given back (its lease expires): " << released.status();
    }
  }
  if (!tasks.empty()) NotifyChange();
}

v1::LeaseTaskResponse Coordinator::LeaseNext(const v1::LeaseTaskRequest& lease_next,
                                             const std::string& worker_id,
                                             const std::string& secret,
                                             const std::string& with) {
  // The completion is stored whatever happens here: a failed lease leaves the
  // worker to call LeaseTask.
  v1::LeaseTaskRequest next = lease_next;
  next.set_worker_id(worker_id);
  next.set_worker_secret(secret);
  next.set_wait_ms(0);
  auto leased = LeaseTask(next, nullptr);
  if (!leased.ok()) {
    GTGEN_LOG(warn) << "next tasks for " << worker_id << " not leased with " << with
              << ": " << leased.status() << "\n";
    return v1::LeaseTaskResponse();
  }
  return std::move(*leased);
}

absl::StatusOr<v1::CompleteTasksResponse> Coordinator::CompleteTasks(
    const v1::CompleteTasksRequest& request) {
  GTGEN_RETURN_IF_ERROR(CheckWorker(request.worker_id(), request.worker_secret()));
  if (request.results_size() == 0) {
    return absl::InvalidArgumentError("results: empty (nothing to complete)");
  }
  if (request.results_size() > kMaxResultsPerCall) {
    return absl::InvalidArgumentError(absl::StrCat("results: ", request.results_size(),
                                                   " in one call, at most ", kMaxResultsPerCall));
  }
  v1::CompleteTasksResponse response;
  // A result refused because the task is no longer this worker's: why (the
  // worker's log).
  auto explain = [this](v1::TaskResultOutcome* outcome) {
    if (outcome->error_code() == static_cast<int32_t>(absl::StatusCode::kFailedPrecondition)) {
      outcome->set_loss_reason(TaskLossReasonOf(store_, outcome->task_id()));
    }
  };
  // Neighbor results go to the store in one transaction; a nominal result
  // (it plans the job's tasks) goes through CompleteTask on its own.
  std::vector<storage::TaskCompletion> batch;
  std::vector<int> batch_index;      // outcome slot of each batch entry
  for (const v1::TaskResult& r : request.results()) {
    v1::TaskResultOutcome* outcome = response.add_outcomes();
    outcome->set_task_id(r.task_id());
    auto fail = [outcome, &explain](const absl::Status& s) {
      outcome->set_accepted(false);
      outcome->set_error_code(static_cast<int32_t>(s.code()));
      outcome->set_error_message(std::string(s.message()));
      explain(outcome);
    };
    if (r.has_summary()) {
      // Checked and stored in the store's transaction, reading the task once;
      // result_json is not parsed here.
      storage::TaskCompletion c;
      c.task_id = r.task_id();
      c.attempt = r.attempt();
      c.check = [this, &r](const storage::TaskRecord& task, storage::SolutionRecord* solution) {
        return CheckSummarizedResult(task, r, solution);
      };
      batch.push_back(std::move(c));
      batch_index.push_back(response.outcomes_size() - 1);
      continue;
    }
    absl::StatusOr<storage::TaskRecord> task = store_->GetTask(r.task_id());
    if (!task.ok()) {
      if (task.status().code() != absl::StatusCode::kNotFound) return task.status();
      fail(task.status());
      continue;
    }
    if (task->state == storage::TaskState::kDone) {
      outcome->set_accepted(false);  // duplicate: ignored
      continue;
    }
    if (task->kind == storage::TaskKind::kNominal || numerics_->PlansAfter(*task)) {
      // It plans tasks: on its own, through CompleteTask.
      v1::CompleteTaskRequest single;
      single.set_worker_id(request.worker_id());
      single.set_worker_secret(request.worker_secret());
      single.set_task_id(r.task_id());
      single.set_attempt(r.attempt());
      single.set_result_json(r.result_json());
      single.set_wall_s(r.wall_s());
      absl::StatusOr<v1::CompleteTaskResponse> done = CompleteTask(single);
      if (done.ok()) {
        outcome->set_accepted(done->accepted());
      } else {
        fail(done.status());
      }
      continue;
    }
    if (absl::Status a = CheckAttempt(*task, r.attempt(), "result"); !a.ok()) {
      fail(a);
      continue;
    }
    if (absl::Status a = CheckResultSize(*task, r.result_json()); !a.ok()) {
      fail(a);
      continue;
    }
    auto summary = numerics_->Summarize(*task, r.result_json());
    if (!summary.ok()) {
      fail(absl::InvalidArgumentError(absl::StrCat("job ", task->job_id, ", task ", task->id,
                                                   ": result_json: ",
                                                   summary.status().message())));
      continue;
    }
    storage::TaskCompletion c;
    c.task_id = r.task_id();
    c.attempt = r.attempt();
    c.solution = std::move(*summary);
    c.solution.result_json = StoredDocument(*task, c.solution.converged, r.result_json());
    if (c.solution.wall_s <= 0.0) c.solution.wall_s = r.wall_s();
    batch.push_back(std::move(c));
    batch_index.push_back(response.outcomes_size() - 1);
  }
  std::set<int64_t> ready;  // jobs whose every task is done now
  // The next tasks are leased in the batch's transaction (one commit for
  // both) when the request for them is valid and leases are handed out now;
  // otherwise as before, after the batch (LeaseNext, which logs why not).
  storage::LeaseAfterBatch lease;
  bool lease_with_batch = false;
  if (!batch.empty() && request.has_lease_next() && CheckLeaseRequest(request.lease_next()).ok() &&
      LeaseUnavailable().ok()) {
    lease.lease_ms = options_.lease_ms;
    lease.max_tasks = LeaseMaxTasks(request.lease_next());
    lease_with_batch = true;
  }
  if (!batch.empty()) {
    GTGEN_ASSIGN_OR_RETURN(std::vector<absl::StatusOr<storage::CompleteResult>> results,
                           store_->CompleteTasks(request.worker_id(), std::move(batch), Now(),
                                                 lease_with_batch ? &lease : nullptr));
    for (size_t i = 0; i < results.size(); ++i) {
      v1::TaskResultOutcome* outcome = response.mutable_outcomes(batch_index[i]);
      if (!results[i].ok()) {
        outcome->set_accepted(false);
        outcome->set_error_code(static_cast<int32_t>(results[i].status().code()));
        outcome->set_error_message(std::string(results[i].status().message()));
        explain(outcome);
        continue;
      }
      outcome->set_accepted(results[i]->outcome == storage::CompleteOutcome::kAccepted);
      if (outcome->accepted() && results[i]->job_ready_to_reduce) ready.insert(results[i]->job_id);
    }
  }
  if (!ready.empty()) NotifyChange();
  for (int64_t job_id : ready) {
    if (absl::Status reduced = ReduceJob(job_id); !reduced.ok()) {
      GiveBack(request.worker_id(), lease.tasks, "the CompleteTasks call failed");
      return reduced;
    }
  }
  NotifyChange();
  if (lease_with_batch) {
    const std::string with = absl::StrCat("a batch of ", request.results_size(), " completions");
    if (!lease.status.ok()) {
      GTGEN_LOG(warn) << "next tasks for " << request.worker_id() << " not leased with " << with
                      << ": " << lease.status << "\n";
    } else if (!lease.tasks.empty()) {
      absl::StatusOr<v1::LeaseTaskResponse> next = LeaseResponse(lease.tasks, request.lease_next());
      if (!next.ok()) {
        GTGEN_LOG(warn) << "next tasks for " << request.worker_id() << " leased with " << with
                        << " but not sent: " << next.status() << "\n";
        GiveBack(request.worker_id(), lease.tasks, "their context could not be read");
      } else {
        *response.add_next_tasks() = std::move(*next->mutable_task());
        for (v1::Task& more : *next->mutable_more_tasks()) {
          *response.add_next_tasks() = std::move(more);
        }
      }
    }
  } else if (request.has_lease_next()) {
    v1::LeaseTaskResponse next =
        LeaseNext(request.lease_next(), request.worker_id(), request.worker_secret(),
                  absl::StrCat("a batch of ", request.results_size(), " completions"));
    if (next.has_task()) {
      *response.add_next_tasks() = std::move(*next.mutable_task());
      for (v1::Task& more : *next.mutable_more_tasks()) *response.add_next_tasks() = std::move(more);
    }
  }
  return response;
}

absl::Status Coordinator::CheckSummarizedResult(const storage::TaskRecord& task,
                                                const v1::TaskResult& result,
                                                storage::SolutionRecord* solution) const {
  const std::string where = absl::StrCat("job ", task.job_id, ", task ", task.id, ": ");
  if (task.kind == storage::TaskKind::kNominal || numerics_->PlansAfter(task)) {
    return absl::InvalidArgumentError(absl::StrCat(
        where, "summary: given for a ",
        task.kind == storage::TaskKind::kNominal ? "nominal" : task.perturbation,
        " task, whose result plans tasks and is sent without one"));
  }
  GTGEN_RETURN_IF_ERROR(CheckAttempt(task, result.attempt(), "result"));
  GTGEN_RETURN_IF_ERROR(CheckResultSize(task, result.result_json()));
  const v1::ResultSummary& summary = result.summary();
  if (summary.grid_index() != task.grid_index) {
    return absl::InvalidArgumentError(absl::StrCat(where, "summary.grid_index=",
                                                   summary.grid_index(), ", but the task is grid point ",
                                                   task.grid_index));
  }
  if (summary.heading_index() != task.heading_index) {
    return absl::InvalidArgumentError(absl::StrCat(where, "summary.heading_index=",
                                                   summary.heading_index(),
                                                   ", but the task is heading index ",
                                                   task.heading_index));
  }
  if (summary.perturbation() != task.perturbation) {
    return absl::InvalidArgumentError(absl::StrCat(where, "summary.perturbation='",
                                                   Quote(summary.perturbation()),
                                                   "', but the task is '", task.perturbation, "'"));
  }
  GTGEN_RETURN_IF_ERROR(
      CheckPrintableField("summary.termination", summary.termination(), kMaxTerminationBytes));
  if (!std::isfinite(summary.residual_norm()) || !std::isfinite(summary.solve_wall_s())) {
    return absl::InvalidArgumentError(absl::StrCat(
        where, "summary.residual_norm=", summary.residual_norm(), ", summary.solve_wall_s=",
        summary.solve_wall_s(), " s: not finite numbers"));
  }
  if (summary.has_reduction()) {
    // What the job's reduction will read of this result instead of
    // result_json: checked now, stored apart from it (reduction_records).
    absl::StatusOr<core::NeighborResult> reduced = proto::NeighborResultOfSummary(summary);
    if (!reduced.ok()) {
      return absl::InvalidArgumentError(absl::StrCat(where, reduced.status().message()));
    }
    solution->reduction_record = summary.SerializeAsString();
  }
  solution->converged = summary.converged();
  solution->termination = summary.termination();
  solution->iterations = summary.iterations();
  solution->residual_norm = summary.residual_norm();
  solution->wall_s = summary.solve_wall_s() > 0.0 ? summary.solve_wall_s() : result.wall_s();
  solution->result_json = StoredDocument(task, solution->converged, result.result_json());
  return absl::OkStatus();
}

std::string Coordinator::StoredDocument(const storage::TaskRecord& task, bool converged,
                                        const std::string& result_json) const {
  if (task.kind != storage::TaskKind::kNeighbor || numerics_->PlansAfter(task) || !converged) {
    return result_json;
  }
  return core::ConvergedNeighborRecord(result_json);
}

absl::Status Coordinator::ReduceJob(int64_t job_id) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (!reducing_.insert(job_id).second) return absl::OkStatus();  // another thread does it
  }
  struct Done {
    Coordinator* c;
    int64_t id;
    ~Done() {
      std::lock_guard<std::mutex> lock(c->mu_);
      c->reducing_.erase(id);
    }
  } done{this, job_id};

  GTGEN_ASSIGN_OR_RETURN(storage::JobInputs inputs, store_->LoadJobInputs(job_id));
  const auto start = std::chrono::steady_clock::now();
  absl::StatusOr<ReducedTable> table = numerics_->BuildTable(inputs);
  const double reduce_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  absl::Status stored;
  if (table.ok()) {
    stored = store_->FinishJob(job_id, table->table_json, table->points, Now());
    if (stored.code() == absl::StatusCode::kFailedPrecondition) stored = absl::OkStatus();  // cancelled meanwhile
    GTGEN_LOG(info) << "job " << job_id << ": DONE: reduced " << inputs.neighbor_tasks.size()
              << " neighbor results into " << table->points.size() << " grid points in "
              << reduce_s << " s\n";
    if (table->low_agreement_points > 0) {
      GTGEN_LOG(warn) << "job " << job_id << ": " << table->low_agreement_points
                      << " gain points whose one-sided quotients agree to fewer than 2 digits "
                         "(the table's low_agreement; a larger perturbation may help)";
    }
  } else {
    GTGEN_LOG(err) << "job " << job_id << ": FAILED: reduction failed: " << table.status()
              << "\n";
    stored = store_->FailJob(job_id, absl::StrCat("reduction: ", table.status().message()), Now());
  }
  NotifyChange(/*job_may_have_ended=*/true);
  return stored;
}

absl::StatusOr<v1::FailTaskResponse> Coordinator::FailTask(const v1::FailTaskRequest& request) {
  GTGEN_RETURN_IF_ERROR(CheckWorker(request.worker_id(), request.worker_secret()));
  if (request.message().empty()) {
    return absl::InvalidArgumentError("message: empty (say what failed)");
  }
  GTGEN_RETURN_IF_ERROR(CheckFieldSize("message", request.message(), kMaxFailMessageBytes));
  if (request.message().find('\0') != std::string::npos) {
    return absl::InvalidArgumentError("message: contains a NUL byte (one line of text)");
  }
  GTGEN_RETURN_IF_ERROR(
      CheckFieldSize("diagnostics_json", request.diagnostics_json(), kMaxDiagnosticsJsonBytes));
  {
    GTGEN_ASSIGN_OR_RETURN(storage::TaskRecord task, store_->GetTask(request.task_id()));
    GTGEN_RETURN_IF_ERROR(CheckAttempt(task, request.attempt(), "failure"));
  }
  GTGEN_ASSIGN_OR_RETURN(bool requeued,
                         store_->FailTask(request.worker_id(), request.task_id(), request.message(),
                                          request.permanent(), options_.max_attempts, Now(),
                                          request.attempt(), request.released()));
  if (request.released()) {
    GTGEN_LOG(info) << "task " << request.task_id() << " given back by " << request.worker_id()
                    << ": " << request.message() << " (requeued)";
  } else {
    GTGEN_LOG(warn) << "task " << request.task_id() << " failed on "
              << request.worker_id() << ": " << request.message()
              << (requeued ? " (requeued)" : " (job failed)") << "\n";
  }
  NotifyChange(/*job_may_have_ended=*/!requeued);
  v1::FailTaskResponse response;
  response.set_requeued(requeued);
  return response;
}

}  // namespace gtgen::server
