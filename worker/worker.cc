#include "worker/worker.h"

#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <exception>
#include <iostream>
#include <optional>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/log.h"
#include "core/result_json.h"
#include "proto/conversion.h"
#include "proto/transport.h"

namespace gtgen::worker {
namespace {

constexpr size_t kMaxCachedContexts = 8;
// A batch's solved results are sent when the batch is done, or before the
// next solve once the first of them has waited this long (slow solves).
constexpr int kMaxResultHoldMs = 1000;
// Deadline of the one attempt to give a lease back (Release).
constexpr std::chrono::seconds kReleaseTimeout{5};

// The coordinator's limits (server/request_limits.h): a longer failure
// message is cut here rather than refused there.
constexpr size_t kMaxFailMessageBytes = 4096;
constexpr size_t kMaxHostnameBytes = 255;

// `text` cut to `limit` bytes (with a note of its length), NUL bytes as
// spaces: a FailTask message the coordinator accepts.
std::string FailMessage(std::string text) {
  for (char& c : text) {
    if (c == '\0') c = ' ';
  }
  if (text.size() <= kMaxFailMessageBytes) return text;
  const std::string note = absl::StrCat("... (", text.size(), " bytes)");
  text.resize(kMaxFailMessageBytes - note.size());
  return text + note;
}

bool PermanentSolveError(absl::StatusCode code) {
  return !(code == absl::StatusCode::kUnavailable || code == absl::StatusCode::kResourceExhausted ||
           code == absl::StatusCode::kAborted || code == absl::StatusCode::kDeadlineExceeded);
}

std::string CodeName(const grpc::Status& s) {
  return absl::StatusCodeToString(static_cast<absl::StatusCode>(s.error_code()));
}

std::string Describe(const v1::Task& t) {
  return absl::StrCat("job ", t.job_id(), " task ", t.task_id(), " (",
                      t.kind() == v1::TASK_KIND_NOMINAL ? "nominal" : "neighbor", ", attempt ",
                      t.attempt(), ")");
}

// Why the coordinator took `task` back, as the worker's log says it.
std::string LossText(v1::TaskLossReason why, const v1::Task& task) {
  switch (why) {
    case v1::TASK_LOSS_REASON_JOB_CANCELLED:
      return absl::StrCat("job ", task.job_id(), " cancelled");
    case v1::TASK_LOSS_REASON_JOB_FAILED:
      return absl::StrCat("job ", task.job_id(), " FAILED");
    case v1::TASK_LOSS_REASON_LEASE_EXPIRED:
      return "lease expired, task requeued";
    default:  // a coordinator that does not say why
      return "no longer leased to this worker (job cancelled, or lease expired and requeued)";
  }
}

// One log line for a task the coordinator took back: "worker-1: job 3 task 12
// (neighbor, attempt 1): solve stopped after 0.4 s: job 3 cancelled". A
// cancelled or failed job is no fault of this worker's (info); a lease that
// expired while the worker held it is one (warn: heartbeats did not arrive).
void LogLoss(v1::TaskLossReason why, const std::string& worker_id, const v1::Task& task,
             const std::string& what) {
  const std::string line =
      absl::StrCat("worker ", worker_id, ": ", Describe(task), ": ", what, ": ", LossText(why, task));
  if (why == v1::TASK_LOSS_REASON_LEASE_EXPIRED) {
    GTGEN_LOG(warn) << line;
  } else {
    GTGEN_LOG(info) << line;
  }
}

std::string Hostname() {
  char buf[256] = {0};
  if (gethostname(buf, sizeof(buf) - 1) != 0) return "unknown";
  return buf;
}

}  // namespace

Worker::Worker(std::shared_ptr<grpc::Channel> channel, TaskSolver* solver, WorkerOptions options)
    : stub_(v1::WorkerService::NewStub(std::move(channel))),
      solver_(solver),
      options_(std::move(options)) {
  if (options_.threads < 1) options_.threads = 1;
  if (options_.hostname.empty()) options_.hostname = Hostname();
  if (options_.hostname.size() > kMaxHostnameBytes) options_.hostname.resize(kMaxHostnameBytes);
}

Worker::~Worker() { Stop(); }

std::string Worker::worker_id() const {
  std::lock_guard<std::mutex> lock(mu_);
  return worker_id_;
}

proto::CallPolicy Worker::ReportPolicy() const {
  proto::CallPolicy policy = proto::kWorkerReportPolicy;
  std::lock_guard<std::mutex> lock(mu_);
  // Through an outage of at least twice the lease: the coordinator renews
  // the leases it finds at its restart (Coordinator::Recover), so a result
  // is worth sending for that long.
  policy.retry_for = std::max(policy.retry_for, std::chrono::milliseconds(2 * lease_duration_ms_));
  return policy;
}

std::string Worker::WorkerSecret() const {
  std::lock_guard<std::mutex> lock(mu_);
  return worker_secret_;
}

void Worker::Stop() {
  std::lock_guard<std::mutex> lock(mu_);
  stopping_ = true;
  for (grpc::ClientContext* ctx : pending_) ctx->TryCancel();
  stop_cv_.notify_all();
}

void Worker::Fail(const absl::Status& error) {
  std::lock_guard<std::mutex> lock(mu_);
  if (failure_.ok()) {
    failure_ = error;
    std::cerr << "gtgen-worker: " << absl::StatusCodeToString(error.code()) << ": "
              << error.message() << "; stopping\n";
  }
  stopping_ = true;
  for (grpc::ClientContext* ctx : pending_) ctx->TryCancel();
  stop_cv_.notify_all();
}

bool Worker::CredentialsRefused(const grpc::Status& s, const std::string& call) {
  if (s.error_code() == grpc::StatusCode::UNAUTHENTICATED) {
    Fail(absl::UnauthenticatedError(absl::StrCat(
        call, ": the coordinator refused this worker's token (give gtgen-worker --token-file "
              "the coordinator's --worker-token-file, or its --token-file if it has one token): ",
        s.error_message())));
    return true;
  }
  if (s.error_code() == grpc::StatusCode::PERMISSION_DENIED) {
    bool confirmed;
    {
      std::lock_guard<std::mutex> lock(mu_);
      confirmed = identity_confirmed_;
    }
    if (!confirmed) {
      Fail(absl::PermissionDeniedError(absl::StrCat(
          call, ": the coordinator refused this worker's identity right after registering it: ",
          s.error_message())));
    }
    return true;
  }
  return false;
}

bool Worker::Stopping() const {
  std::lock_guard<std::mutex> lock(mu_);
  return stopping_;
}

bool Worker::SleepUnlessStopping(std::chrono::milliseconds ms) {
  std::unique_lock<std::mutex> lock(mu_);
  stop_cv_.wait_for(lock, ms, [this] { return stopping_; });
  return !stopping_;
}

proto::RetrySleep Worker::Retrying(std::string what) {
  return [this, what = std::move(what), logged = false](
             const grpc::Status& failed, std::chrono::milliseconds backoff) mutable {
    if (!logged) {
      logged = true;
      GTGEN_LOG(warn) << what << ": " << CodeName(failed) << ": "
                << failed.error_message() << "; retrying\n";
    }
    return SleepUnlessStopping(backoff);
  };
}

absl::Status Worker::Register() {
  v1::RegisterWorkerRequest request;
  request.set_hostname(options_.hostname);
  request.set_pid(static_cast<int32_t>(getpid()));
  request.set_threads(options_.threads);
  request.set_version("gtgen-worker 0.1");
  v1::RegisterWorkerResponse response;
  const grpc::Status s = proto::CallWithRetry(
      proto::kWorkerCallPolicy,
      [&](grpc::ClientContext* ctx) { return stub_->RegisterWorker(ctx, request, &response); },
      Retrying("coordinator unavailable: RegisterWorker"));
  std::lock_guard<std::mutex> lock(mu_);
  if (!s.ok()) {
    if (stopping_) return absl::CancelledError("stopped before registering");
    return proto::FromGrpcStatus(s);
  }
  worker_id_ = response.worker_id();
  worker_secret_ = response.worker_secret();
  identity_confirmed_ = false;
  heartbeat_interval_ms_ = std::max(50, response.heartbeat_interval_ms());
  lease_duration_ms_ = std::max(0, response.lease_duration_ms());
  send_converged_without_solution_ = response.converged_results_without_solution();
  GTGEN_LOG(info) << "registered as " << worker_id_ << " (" << options_.threads
            << " thread" << (options_.threads == 1 ? "" : "s") << ")\n";
  return absl::OkStatus();
}

absl::Status Worker::Run() {
  if (absl::Status s = Register(); !s.ok()) {
    if (s.code() == absl::StatusCode::kCancelled) return absl::OkStatus();
    if (s.code() == absl::StatusCode::kUnauthenticated) {
      return absl::UnauthenticatedError(absl::StrCat(
          "RegisterWorker: the coordinator refused this worker's token (give gtgen-worker "
          "--token-file the coordinator's --worker-token-file, or its --token-file if it has one "
          "token): ",
          s.message()));
    }
    return s;
  }
  last_work_.store(std::chrono::steady_clock::now());
  std::vector<std::thread> threads;
  for (int i = 0; i < options_.threads; ++i) threads.emplace_back([this, i] { SolveLoop(i); });
  std::thread heartbeat([this] { HeartbeatLoop(); });
  for (auto& t : threads) t.join();
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopping_ = true;
    stop_cv_.notify_all();
  }
  heartbeat.join();
  std::lock_guard<std::mutex> lock(mu_);
  return failure_;
}

std::vector<std::string> Worker::CachedJobIds() {
  std::lock_guard<std::mutex> lock(mu_);
  return {context_order_.begin(), context_order_.end()};
}

void Worker::CacheContext(const v1::JobContext& context) {
  if (context.nominal_result_json().empty()) return;
  std::lock_guard<std::mutex> lock(mu_);
  if (contexts_.count(context.job_id())) return;
  contexts_[context.job_id()] = context;
  context_order_.push_back(context.job_id());
  while (context_order_.size() > kMaxCachedContexts) {
    contexts_.erase(context_order_.front());
    context_order_.pop_front();
  }
}

void Worker::FillLeaseRequest(v1::LeaseTaskRequest* request) {
  for (const std::string& id : CachedJobIds()) request->add_cached_job_ids(id);
  if (options_.max_tasks_per_lease > 1) request->set_max_tasks(options_.max_tasks_per_lease);
}

void Worker::SolveLoop(int thread_index) {
  (void)thread_index;
  int attempt = 0;
  std::deque<v1::Task> queue;      // leased, not yet solved
  std::vector<Finished> finished;  // solved neighbor results waiting for their batch
  std::chrono::steady_clock::time_point finished_since;  // when finished's first was solved
  auto batching = [this] {
    return options_.max_tasks_per_lease > 1 && !no_complete_tasks_rpc_.load();
  };
  // New leases join the queue; a context they carry is cached at once (the
  // batch's first task carries it for the others).
  auto take = [this, &queue](std::vector<v1::Task> tasks) {
    if (!tasks.empty()) last_work_.store(std::chrono::steady_clock::now());
    for (const v1::Task& t : tasks) {
      if (t.has_context()) CacheContext(t.context());
    }
    std::lock_guard<std::mutex> lock(mu_);
    for (v1::Task& t : tasks) {
      active_[t.task_id()] = t.attempt();
      waiting_[t.task_id()] = t.attempt();
      queue.push_back(std::move(t));
    }
  };
  while (true) {
    if (queue.empty()) {
      v1::LeaseTaskRequest request;
      {
        std::lock_guard<std::mutex> lock(mu_);
        if (stopping_) return;
        request.set_worker_id(worker_id_);
        request.set_worker_secret(worker_secret_);
      }
      request.set_wait_ms(options_.lease_wait_ms);
      FillLeaseRequest(&request);
      grpc::ClientContext ctx;
      proto::PrepareCall(proto::kWorkerCallPolicy, &ctx,
                         std::chrono::milliseconds(options_.lease_wait_ms));
      {
        std::lock_guard<std::mutex> lock(mu_);
        if (stopping_) return;
        pending_.insert(&ctx);
      }
      v1::LeaseTaskResponse response;
      const grpc::Status s = stub_->LeaseTask(&ctx, request, &response);
      {
        std::lock_guard<std::mutex> lock(mu_);
        pending_.erase(&ctx);
        if (stopping_ && !(s.ok() && response.has_task())) return;
      }
      if (!s.ok()) {
        if (worker_id() != request.worker_id()) continue;  // another thread registered again
        if (s.error_code() == grpc::StatusCode::NOT_FOUND ||
            s.error_code() == grpc::StatusCode::PERMISSION_DENIED) {
          if (CredentialsRefused(s, "LeaseTask") && Stopping()) return;
          GTGEN_LOG(warn) << s.error_message() << "; registering again";
          if (absl::Status r = Register(); !r.ok()) {
            if (r.code() != absl::StatusCode::kCancelled) Fail(r);
            return;
          }
          continue;
        }
        if (CredentialsRefused(s, "LeaseTask")) return;
        // Every other failure is retried: leasing is what this loop is for.
        if (attempt == 0) {
          GTGEN_LOG(warn) << "LeaseTask: " << CodeName(s) << ": " << s.error_message()
                    << "; retrying\n";
        }
        if (!SleepUnlessStopping(proto::RetryBackoff(proto::kWorkerCallPolicy, attempt++))) return;
        continue;
      }
      attempt = 0;
      {
        std::lock_guard<std::mutex> lock(mu_);
        if (worker_id_ == request.worker_id()) identity_confirmed_ = true;
      }
      if (!response.has_task()) {
        if (options_.idle_exit_ms > 0 &&
            std::chrono::steady_clock::now() - last_work_.load() >
                std::chrono::milliseconds(options_.idle_exit_ms)) {
          GTGEN_LOG(info) << "worker " << worker_id() << ": no task for "
                          << options_.idle_exit_ms << " ms; stopping";
          Stop();
          return;
        }
        continue;
      }
      std::vector<v1::Task> leased;
      leased.push_back(std::move(*response.mutable_task()));
      for (v1::Task& t : *response.mutable_more_tasks()) leased.push_back(std::move(t));
      take(std::move(leased));
    }
    v1::Task task = std::move(queue.front());
    queue.pop_front();
    {
      std::lock_guard<std::mutex> lock(mu_);
      waiting_.erase(task.task_id());
      if (given_back_.erase(task.task_id()) > 0) {
        task.clear_task_id();  // the heartbeat thread gave it back (Stop())
      } else if (std::optional<v1::TaskLossReason> why = TakeLostLocked(task.task_id())) {
        // Cancelled or expired while it waited in this batch.
        active_.erase(task.task_id());
        LogLoss(*why, worker_id_, task, "skipped, not solved");
        task.clear_task_id();
      }
    }
    if (task.task_id() != 0 && options_.release_on_stop && Stopping()) {
      // Stopping: a task not started yet goes back to the queue now, not
      // after the solves ahead of it (nor when its lease expires).
      Release(task, "not started before the worker stopped");
      task.clear_task_id();
    }
    if (task.task_id() != 0) {
      v1::JobContext context;
      if (task.has_context()) {
        context = task.context();
      } else {
        std::lock_guard<std::mutex> lock(mu_);
        auto it = contexts_.find(task.job_id());
        if (it != contexts_.end()) context = it->second;
      }
      const auto start = std::chrono::steady_clock::now();
      absl::StatusOr<std::string> result;
      core::Cancellation cancel;
      {
        std::lock_guard<std::mutex> lock(mu_);
        solving_[task.task_id()] = &cancel;
        // Lost between the check above and now: stop at once.
        if (lost_.count(task.task_id())) cancel.Cancel();
      }
      try {
        core::ScopedCancellation scope(&cancel);
        if (context.job_id().empty()) {
          result = absl::InternalError(absl::StrCat("no context for job ", task.job_id()));
        } else {
          result = solver_->Solve(task, context);
        }
      } catch (const std::exception& e) {
        result = absl::ResourceExhaustedError(absl::StrCat("exception in solve: ", e.what()));
      }
      {
        std::lock_guard<std::mutex> lock(mu_);
        solving_.erase(task.task_id());
      }
      const double wall_s =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      if (cancel.cancelled()) {
        // Lost while solving: the solve stopped; nothing to report (the
        // coordinator has cancelled the job or requeued the task).
        ++tasks_cancelled_;
        std::lock_guard<std::mutex> lock(mu_);
        const v1::TaskLossReason why =
            TakeLostLocked(task.task_id()).value_or(v1::TASK_LOSS_REASON_UNSPECIFIED);
        active_.erase(task.task_id());
        LogLoss(why, worker_id_, task, absl::StrFormat("solve stopped after %.2f s", wall_s));
        task.clear_task_id();
      }
      if (task.task_id() == 0) {
        // Cancelled above.
      } else if (batching() && result.ok() && task.kind() == v1::TASK_KIND_NEIGHBOR) {
        if (finished.empty()) finished_since = std::chrono::steady_clock::now();
        finished.push_back(Finished{std::move(task), std::move(*result), wall_s});
      } else {
        // A nominal result or a failure: reported at once, on its own.
        take(Report(task, result, wall_s, queue.empty() && finished.empty()));
      }
    }
    if (!finished.empty() &&
        (queue.empty() || std::chrono::steady_clock::now() - finished_since >
                              std::chrono::milliseconds(kMaxResultHoldMs))) {
      // The batch is solved (then the next one is leased with its results),
      // or its first results have waited long enough behind slow solves.
      const bool lease_next = queue.empty();
      take(ReportBatch(std::move(finished), lease_next));
      finished.clear();
    }
  }
}

template <typename Request, typename Response>
grpc::Status Worker::SendCompletion(
    grpc::Status (v1::WorkerService::Stub::*method)(grpc::ClientContext*, const Request&,
                                                    Response*),
    const std::string& what, bool lease_next, Request* request, Response* response) {
  if (lease_next && options_.lease_with_completion && !Stopping()) {
    // The next tasks in the same round trip (none while stopping).
    request->mutable_lease_next()->set_worker_id(request->worker_id());
    FillLeaseRequest(request->mutable_lease_next());
  }
  const grpc::Status s = proto::CallWithRetry(
      ReportPolicy(),
      [&](grpc::ClientContext* ctx) {
        if (Stopping()) request->clear_lease_next();  // no new work once stopping
        response->Clear();
        return (stub_.get()->*method)(ctx, *request, response);
      },
      Retrying(what));
  if (s.error_code() == grpc::StatusCode::UNAUTHENTICATED) CredentialsRefused(s, what);
  return s;
}

std::vector<v1::Task> Worker::ReportBatch(std::vector<Finished> finished, bool lease_next) {
  std::string worker_id;
  {
    std::lock_guard<std::mutex> lock(mu_);
    worker_id = worker_id_;
    std::vector<Finished> kept;
    for (Finished& f : finished) {
      if (std::optional<v1::TaskLossReason> why = TakeLostLocked(f.task.task_id())) {
        active_.erase(f.task.task_id());
        LogLoss(*why, worker_id, f.task, "result discarded");
      } else {
        kept.push_back(std::move(f));
      }
    }
    finished = std::move(kept);
  }
  if (finished.empty()) return {};
  auto release = [this, &finished] {
    std::lock_guard<std::mutex> lock(mu_);
    for (const Finished& f : finished) active_.erase(f.task.task_id());
  };
  v1::CompleteTasksRequest request;
  request.set_worker_id(worker_id);
  request.set_worker_secret(WorkerSecret());
  for (const Finished& f : finished) {
    v1::TaskResult* r = request.add_results();
    r->set_task_id(f.task.task_id());
    r->set_attempt(f.task.attempt());
    r->set_wall_s(f.wall_s);
    std::optional<v1::ResultSummary> summary = solver_->Summarize(f.task, f.result_json);
    // A coordinator that stores a converged result without its solution
    // (most of its bytes) is not sent it; the summary is what it reads.
    if (summary && summary->converged() && summary->has_reduction() &&
        send_converged_without_solution_.load()) {
      r->set_result_json(core::ConvergedNeighborRecord(f.result_json));
    } else {
      r->set_result_json(f.result_json);
    }
    if (summary) *r->mutable_summary() = *std::move(summary);
  }
  v1::CompleteTasksResponse response;
  const grpc::Status s =
      SendCompletion(&v1::WorkerService::Stub::CompleteTasks,
                     absl::StrCat("CompleteTasks of ", finished.size(), " results"), lease_next,
                     &request, &response);
  if (s.error_code() == grpc::StatusCode::UNIMPLEMENTED) {
    // A coordinator older than CompleteTasks: one result per call from now
    // on (it ignores max_tasks, so it leases one task at a time too).
    if (!no_complete_tasks_rpc_.exchange(true)) {
      GTGEN_LOG(info) << "worker " << worker_id
                << ": the coordinator has no CompleteTasks (an older version); reporting one "
                   "result per call\n";
    }
    std::vector<v1::Task> next;
    for (size_t i = 0; i < finished.size(); ++i) {
      const bool last = i + 1 == finished.size();
      std::vector<v1::Task> leased = Report(finished[i].task, finished[i].result_json,
                                            finished[i].wall_s, lease_next && last);
      for (v1::Task& t : leased) next.push_back(std::move(t));
    }
    return next;
  }
  release();
  if (!s.ok()) {
    GTGEN_LOG(warn) << "worker " << worker_id << ": " << finished.size() << " results (first "
              << Describe(finished.front().task) << "): report refused: " << CodeName(s) << ": "
              << s.error_message() << "\n";
    return {};
  }
  for (int i = 0; i < response.outcomes_size() && i < static_cast<int>(finished.size()); ++i) {
    const v1::TaskResultOutcome& o = response.outcomes(i);
    const Finished& f = finished[i];
    if (o.error_code() == 0) {
      ++tasks_completed_;
      if (options_.verbose) {
        GTGEN_LOG(info) << "worker " << worker_id << ": " << Describe(f.task) << " done in "
                  << f.wall_s << " s" << (o.accepted() ? "" : " (duplicate, ignored)") << "\n";
      }
    } else if (o.error_code() == static_cast<int32_t>(absl::StatusCode::kInvalidArgument)) {
      // The coordinator could not read the result: report it as a failure.
      {
        std::lock_guard<std::mutex> lock(mu_);
        active_[f.task.task_id()] = f.task.attempt();
      }
      Report(f.task, absl::InternalError(absl::StrCat("result refused: ", o.error_message())),
             f.wall_s, false);
    } else if (o.loss_reason() != v1::TASK_LOSS_REASON_UNSPECIFIED) {
      // Taken back after the last heartbeat: the coordinator says why.
      LogLoss(o.loss_reason(), worker_id, f.task, "result discarded");
    } else {
      GTGEN_LOG(warn) << "worker " << worker_id << ": " << Describe(f.task)
                << ": report refused: "
                << absl::StatusCodeToString(static_cast<absl::StatusCode>(o.error_code())) << ": "
                << o.error_message() << "\n";
    }
  }
  return {response.mutable_next_tasks()->begin(), response.mutable_next_tasks()->end()};
}

std::vector<v1::Task> Worker::Report(const v1::Task& task,
                                     const absl::StatusOr<std::string>& result, double wall_s,
                                     bool lease_next) {
  std::optional<v1::TaskLossReason> lost;
  std::string worker_id;
  {
    std::lock_guard<std::mutex> lock(mu_);
    lost = TakeLostLocked(task.task_id());
    active_.erase(task.task_id());
    worker_id = worker_id_;
  }
  if (lost) {
    LogLoss(*lost, worker_id, task, "result discarded");
    return {};
  }
  if (!result.ok()) return ReportFailure(task, result.status(), wall_s, worker_id);
  v1::CompleteTaskRequest request;
  request.set_worker_id(worker_id);
  request.set_worker_secret(WorkerSecret());
  request.set_task_id(task.task_id());
  request.set_attempt(task.attempt());
  request.set_result_json(*result);
  request.set_wall_s(wall_s);
  v1::CompleteTaskResponse response;
  const grpc::Status s =
      SendCompletion(&v1::WorkerService::Stub::CompleteTask,
                     absl::StrCat("CompleteTask of ", Describe(task)), lease_next, &request,
                     &response);
  if (s.ok()) {
    ++tasks_completed_;
    if (options_.verbose) {
      GTGEN_LOG(info) << "worker " << worker_id << ": " << Describe(task) << " done in " << wall_s
                << " s" << (response.accepted() ? "" : " (duplicate, ignored)") << "\n";
    }
    std::vector<v1::Task> next;
    if (response.has_next_task()) {
      next.push_back(std::move(*response.mutable_next_task()));
      for (v1::Task& t : *response.mutable_more_next_tasks()) next.push_back(std::move(t));
    }
    return next;
  }
  if (s.error_code() == grpc::StatusCode::INVALID_ARGUMENT) {
    // The coordinator could not read the result: report it as a failure.
    return ReportFailure(task, absl::InternalError(absl::StrCat("result refused: ", s.error_message())),
                         wall_s, worker_id);
  }
  if (s.error_code() == grpc::StatusCode::FAILED_PRECONDITION) {
    // Taken back since the last heartbeat; the coordinator's message says why
    // ("job 3 is CANCELLED: ...", "... lease lost"): no fault of this worker's.
    GTGEN_LOG(info) << "worker " << worker_id << ": " << Describe(task)
                    << ": result discarded: " << s.error_message();
    return {};
  }
  GTGEN_LOG(warn) << "worker " << worker_id << ": " << Describe(task)
            << ": report refused: " << CodeName(s) << ": " << s.error_message() << "\n";
  return {};
}

std::vector<v1::Task> Worker::ReportFailure(const v1::Task& task, const absl::Status& error,
                                            double wall_s, const std::string& worker_id) {
  v1::FailTaskRequest request;
  request.set_worker_id(worker_id);
  request.set_worker_secret(WorkerSecret());
  request.set_task_id(task.task_id());
  request.set_attempt(task.attempt());
  request.set_message(FailMessage(std::string(error.message())));
  request.set_diagnostics_json(absl::StrCat("{\"code\": \"", absl::StatusCodeToString(error.code()),
                                            "\", \"wall_s\": ", wall_s, "}"));
  request.set_permanent(PermanentSolveError(error.code()));
  v1::FailTaskResponse response;
  const grpc::Status s = proto::CallWithRetry(
      ReportPolicy(),
      [&](grpc::ClientContext* ctx) {
        response.Clear();
        return stub_->FailTask(ctx, request, &response);
      },
      Retrying(absl::StrCat("FailTask of ", Describe(task))));
  if (s.error_code() == grpc::StatusCode::UNAUTHENTICATED) {
    CredentialsRefused(s, absl::StrCat("FailTask of ", Describe(task)));
  }
  if (s.ok()) {
    ++tasks_failed_;
    GTGEN_LOG(warn) << "worker " << worker_id << ": " << Describe(task) << " failed: " << error
              << (response.requeued() ? " (requeued)" : "") << "\n";
  } else {
    GTGEN_LOG(warn) << "worker " << worker_id << ": " << Describe(task)
              << ": report refused: " << CodeName(s) << ": " << s.error_message() << "\n";
  }
  return {};
}

bool Worker::Release(const v1::Task& task, const std::string& why) {
  std::string worker_id;
  {
    std::lock_guard<std::mutex> lock(mu_);
    active_.erase(task.task_id());
    if (lost_.erase(task.task_id()) > 0) return false;  // not ours any more
    worker_id = worker_id_;
  }
  v1::FailTaskRequest request;
  request.set_worker_id(worker_id);
  request.set_worker_secret(WorkerSecret());
  request.set_task_id(task.task_id());
  request.set_attempt(task.attempt());
  request.set_message(absl::StrCat("lease given back unsolved: ", why));
  request.set_released(true);
  // One attempt, failing fast: a stopping worker does not wait for an
  // unreachable coordinator (the lease then expires as before).
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + kReleaseTimeout);
  v1::FailTaskResponse response;
  const grpc::Status s = stub_->FailTask(&ctx, request, &response);
  const std::string what = absl::StrCat("task ", task.task_id(), " (attempt ", task.attempt(), ")");
  if (s.ok()) {
    GTGEN_LOG(info) << "worker " << worker_id << ": " << what << ": given back (" << why << ")";
    return true;
  }
  GTGEN_LOG(warn) << "worker " << worker_id << ": " << what << ": not given back: " << CodeName(s) << ": " << s.error_message()
                  << " (it returns to the queue when its lease expires)";
  return false;
}

int Worker::ReleaseActive(const std::string& why) {
  std::vector<v1::Task> held;
  {
    std::lock_guard<std::mutex> lock(mu_);
    for (const auto& [id, attempt] : active_) {
      v1::Task t;
      t.set_task_id(id);
      t.set_attempt(attempt);
      held.push_back(std::move(t));
    }
  }
  int given_back = 0;
  for (const v1::Task& t : held) given_back += Release(t, why) ? 1 : 0;
  return given_back;
}

void Worker::HeartbeatLoop() {
  bool stop_seen = false;  // woken by Stop() once; then beats at the interval again
  while (true) {
    v1::HeartbeatRequest request;
    int interval_ms;
    std::vector<v1::Task> give_back;
    {
      std::unique_lock<std::mutex> lock(mu_);
      interval_ms = heartbeat_interval_ms_;
      stop_cv_.wait_for(lock, std::chrono::milliseconds(interval_ms), [&] {
        return stopping_ && (!stop_seen || active_.empty());
      });
      if (stopping_) stop_seen = true;
      if (stopping_ && options_.release_on_stop) {
        // The tasks waiting behind running solves go back now (the solve
        // loops skip them).
        for (const auto& [id, attempt] : waiting_) {
          v1::Task t;
          t.set_task_id(id);
          t.set_attempt(attempt);
          give_back.push_back(std::move(t));
          given_back_.insert(id);
        }
        waiting_.clear();
      }
      if (give_back.empty()) {
        if (stopping_ && active_.empty()) return;
        request.set_worker_id(worker_id_);
        request.set_worker_secret(worker_secret_);
        for (const auto& [id, attempt] : active_) request.add_task_ids(id);
      }
    }
    if (!give_back.empty()) {
      for (const v1::Task& t : give_back) Release(t, "not started before the worker stopped");
      continue;
    }
    if (request.task_ids_size() == 0) continue;
    // One attempt, failing fast: the next beat retries; the lease has slack.
    proto::CallPolicy beat = proto::kWorkerCallPolicy;
    beat.attempt_timeout = std::chrono::milliseconds(std::max(interval_ms, 1000));
    grpc::ClientContext ctx;
    proto::PrepareCall(beat, &ctx);
    v1::HeartbeatResponse response;
    const grpc::Status s = stub_->Heartbeat(&ctx, request, &response);
    if (s.error_code() == grpc::StatusCode::UNAUTHENTICATED) {
      CredentialsRefused(s, "Heartbeat");
      return;
    }
    if (!s.ok()) continue;
    if (response.lost_task_ids_size() > 0) {
      // Why each was lost (UNSPECIFIED from a coordinator that does not say).
      std::map<int64_t, v1::TaskLossReason> why;
      for (const v1::LostTask& t : response.lost_tasks()) why[t.task_id()] = t.reason();
      std::lock_guard<std::mutex> lock(mu_);
      for (int64_t id : response.lost_task_ids()) {
        if (active_.count(id)) lost_[id] = why.count(id) ? why[id] : v1::TASK_LOSS_REASON_UNSPECIFIED;
        if (auto it = solving_.find(id); it != solving_.end()) it->second->Cancel();
      }
    }
  }
}

std::optional<v1::TaskLossReason> Worker::TakeLostLocked(int64_t task_id) {
  auto it = lost_.find(task_id);
  if (it == lost_.end()) return std::nullopt;
  const v1::TaskLossReason why = it->second;
  lost_.erase(it);
  return why;
}

}  // namespace gtgen::worker
