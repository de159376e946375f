// Load driver of deploy/coordinator-capacity.sh (issue 18; not a ctest test):
// N simulated workers against one running gtgen-coordinator, to measure what
// the coordinator sustains. Each simulated worker is the real worker loop
// (worker::Worker: leases of up to --batch neighbor tasks, their results sent
// together with the next lease, heartbeats), on its own gRPC channel, with a
// solver that sleeps --solve-ms per neighbor task and returns a valid result
// of that task. The results are a real neighbor result (solved once by the
// core, cached in --cache-dir) relabelled with each task's grid point and
// perturbation, so that the coordinator parses, checks and stores each as it
// would a real one; the nominal is a real one (solved once, cached).
//
// The driver submits --jobs F-4 jobs of --grid points (5 neighbor tasks per
// point), waits until neighbor tasks flow, lets --warmup-s pass, then
// measures for --seconds: completions (tasks the coordinator accepted), the
// coordinator's CPU time (utime + stime of --coordinator-pid from /proc),
// the latency of every call that handed out tasks (LeaseTask returning a
// task, CompleteTasks returning next tasks), and the driver's own CPU. It
// then cancels its jobs and prints one JSON line:
//   {"simulated_workers": N, "tasks_per_s": ..., "coordinator_cpu_us_per_task": ...,
//    "lease_latency_p99_ms": ..., ...}
//
//   gtgen-capacity-driver --coordinator HOST:PORT --coordinator-pid PID --workers N
//       [--solve-ms 2.7] [--batch 16] [--seconds 5] [--warmup-s 1] [--grid 2000]
//       [--jobs 0 (enough for the window)] [--cache-dir DIR]
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <memory>
#include <mutex>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <grpcpp/grpcpp.h>
#include <grpcpp/support/client_interceptor.h>
#include <nlohmann/json.hpp>

#include "common/log.h"
#include "proto/conversion.h"
#include "proto/gtgen.grpc.pb.h"
#include "worker/core_solver.h"
#include "worker/solver.h"
#include "worker/worker.h"

namespace {

using Clock = std::chrono::steady_clock;
namespace gx = grpc::experimental;

// Latencies [ms] of calls that handed out tasks, while recording.
struct LeaseTimes {
  std::atomic<bool> recording{false};
  std::mutex mu;
  std::vector<double> ms;
  void Add(double v) {
    std::lock_guard<std::mutex> lock(mu);
    ms.push_back(v);
  }
};

class TimingInterceptor : public gx::Interceptor {
 public:
  TimingInterceptor(gx::ClientRpcInfo* info, LeaseTimes* times)
      : method_(info->method()), times_(times) {}
  void Intercept(gx::InterceptorBatchMethods* m) override {
    if (m->QueryInterceptionHookPoint(gx::InterceptionHookPoints::PRE_SEND_INITIAL_METADATA)) {
      start_ = Clock::now();
    }
    if (m->QueryInterceptionHookPoint(gx::InterceptionHookPoints::POST_RECV_MESSAGE)) {
      void* msg = m->GetRecvMessage();
      if (msg != nullptr && method_ == "/gtgen.v1.WorkerService/LeaseTask") {
        leased_ = static_cast<gtgen::v1::LeaseTaskResponse*>(msg)->has_task();
      } else if (msg != nullptr && method_ == "/gtgen.v1.WorkerService/CompleteTasks") {
        leased_ = static_cast<gtgen::v1::CompleteTasksResponse*>(msg)->next_tasks_size() > 0;
      }
    }
    if (m->QueryInterceptionHookPoint(gx::InterceptionHookPoints::POST_RECV_STATUS)) {
      if (leased_ && times_->recording.load()) {
        times_->Add(std::chrono::duration<double, std::milli>(Clock::now() - start_).count());
      }
    }
    m->Proceed();
  }

 private:
  std::string method_;
  LeaseTimes* times_;
  Clock::time_point start_;
  bool leased_ = false;
};

class TimingFactory : public gx::ClientInterceptorFactoryInterface {
 public:
  explicit TimingFactory(LeaseTimes* times) : times_(times) {}
  gx::Interceptor* CreateClientInterceptor(gx::ClientRpcInfo* info) override {
    return new TimingInterceptor(info, times_);
  }

 private:
  LeaseTimes* times_;
};

std::shared_ptr<grpc::Channel> Channel(const std::string& address, int index, LeaseTimes* times) {
  grpc::ChannelArguments args;
  args.SetInt("gtgen.capacity_worker", index);  // own connection per simulated worker
  args.SetMaxReceiveMessageSize(256 << 20);
  args.SetMaxSendMessageSize(256 << 20);
  std::vector<std::unique_ptr<gx::ClientInterceptorFactoryInterface>> creators;
  if (times != nullptr) creators.push_back(std::make_unique<TimingFactory>(times));
  return gx::CreateCustomChannelWithInterceptors(address, grpc::InsecureChannelCredentials(), args,
                                                 std::move(creators));
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) return "";
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void WriteFile(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  std::ofstream(tmp) << text;
  std::rename(tmp.c_str(), path.c_str());
}

// The sleeping solver: a real nominal (cached) and, per neighbor task, a real
// neighbor result (one solved, cached) relabelled with the task's own
// grid point and perturbation after --solve-ms of sleep.
class SleepingSolver : public gtgen::worker::TaskSolver {
 public:
  SleepingSolver(double solve_ms, std::string cache_dir)
      : solve_ms_(solve_ms), cache_dir_(std::move(cache_dir)), core_(2) {
    nominal_ = ReadFile(cache_dir_ + "/nominal.json");
    const std::string neighbor = ReadFile(cache_dir_ + "/neighbor.json");
    if (!neighbor.empty()) template_ = nlohmann::json::parse(neighbor);
  }

  absl::StatusOr<std::string> Solve(const gtgen::v1::Task& task,
                                    const gtgen::v1::JobContext& context) override {
    if (task.kind() == gtgen::v1::TASK_KIND_NOMINAL) {
      std::lock_guard<std::mutex> lock(mu_);
      if (nominal_.empty()) {
        auto r = core_.Solve(task, context);
        if (!r.ok()) return r.status();
        nominal_ = *r;
        WriteFile(cache_dir_ + "/nominal.json", nominal_);
      }
      return nominal_;
    }
    nlohmann::json result;
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (template_.is_null()) {
        auto r = core_.Solve(task, context);
        if (!r.ok()) return r.status();
        template_ = nlohmann::json::parse(*r);
        WriteFile(cache_dir_ + "/neighbor.json", *r);
        return *r;
      }
      result = template_;
    }
    std::this_thread::sleep_for(std::chrono::duration<double, std::milli>(solve_ms_));
    result["task"] = nlohmann::json::parse(task.payload_json());
    neighbor_results_.fetch_add(1);
    return result.dump();
  }

  // The template's summary with the task's own labels (the document is the
  // template relabelled): what the real worker reads from its result, without
  // parsing each relabelled copy on the driver's cores.
  std::optional<gtgen::v1::ResultSummary> Summarize(const gtgen::v1::Task& task,
                                                    const std::string& result_json) override {
    if (task.kind() != gtgen::v1::TASK_KIND_NEIGHBOR) return std::nullopt;
    std::optional<gtgen::v1::ResultSummary> summary;
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (!template_summary_) template_summary_ = gtgen::proto::ResultSummaryOfDocument(result_json);
      summary = template_summary_;
    }
    if (!summary) return std::nullopt;
    const nlohmann::json t = nlohmann::json::parse(task.payload_json());
    summary->set_grid_index(t.at("grid_index").get<int>());
    summary->set_heading_index(t.value("heading_index", 0));
    summary->set_perturbation(t.at("perturbation").get<std::string>());
    return summary;
  }

  int64_t neighbor_results() const { return neighbor_results_.load(); }

 private:
  const double solve_ms_;
  const std::string cache_dir_;
  gtgen::worker::CoreSolver core_;
  std::mutex mu_;
  std::string nominal_;
  nlohmann::json template_;
  std::optional<gtgen::v1::ResultSummary> template_summary_;  // of the first relabelled copy
  std::atomic<int64_t> neighbor_results_{0};
};

// utime + stime of `pid` [s], from /proc/PID/stat; negative if unreadable.
double ProcessCpuSeconds(int pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  std::string line;
  if (!std::getline(in, line)) return -1.0;
  const size_t close = line.rfind(')');  // the command may hold spaces
  if (close == std::string::npos) return -1.0;
  std::istringstream fields(line.substr(close + 2));
  std::string f;
  long long utime = 0, stime = 0;
  for (int i = 3; i <= 15 && fields >> f; ++i) {
    if (i == 14) utime = std::atoll(f.c_str());
    if (i == 15) stime = std::atoll(f.c_str());
  }
  return static_cast<double>(utime + stime) / static_cast<double>(sysconf(_SC_CLK_TCK));
}

double SelfCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t i = std::min(v.size() - 1, static_cast<size_t>(p * (v.size() - 1) + 0.5));
  return v[i];
}

int Usage(const std::string& why) {
  std::cerr << "gtgen-capacity-driver: " << why
            << "\nusage: gtgen-capacity-driver --coordinator HOST:PORT --coordinator-pid PID "
               "--workers N [--solve-ms MS] [--batch N] [--seconds S] [--warmup-s S] "
               "[--grid N] [--jobs N] [--cache-dir DIR]\n";
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  std::string address, cache_dir = ".";
  int pid = 0, workers = 0, batch = 16, grid = 2000, jobs = 0;
  double solve_ms = 2.7, seconds = 5.0, warmup_s = 1.0;
  for (int i = 1; i < argc; i += 2) {
    const std::string flag = argv[i];
    if (i + 1 >= argc) return Usage(flag + ": no value");
    const std::string value = argv[i + 1];
    if (flag == "--coordinator") address = value;
    else if (flag == "--coordinator-pid") pid = std::atoi(value.c_str());
    else if (flag == "--workers") workers = std::atoi(value.c_str());
    else if (flag == "--solve-ms") solve_ms = std::atof(value.c_str());
    else if (flag == "--batch") batch = std::atoi(value.c_str());
    else if (flag == "--seconds") seconds = std::atof(value.c_str());
    else if (flag == "--warmup-s") warmup_s = std::atof(value.c_str());
    else if (flag == "--grid") grid = std::atoi(value.c_str());
    else if (flag == "--jobs") jobs = std::atoi(value.c_str());
    else if (flag == "--cache-dir") cache_dir = value;
    else return Usage("unknown flag " + flag);
  }
  if (address.empty()) return Usage("--coordinator: required");
  if (pid <= 0 || ProcessCpuSeconds(pid) < 0) return Usage("--coordinator-pid: not a running process");
  if (workers < 1 || workers > 1024) return Usage("--workers: must be in [1, 1024]");
  if (batch < 1 || batch > 64) return Usage("--batch: must be in [1, 64]");
  if (!(solve_ms >= 0 && solve_ms <= 10000)) return Usage("--solve-ms: must be in [0, 10000]");
  if (!(seconds > 0 && seconds <= 600)) return Usage("--seconds: must be in (0, 600]");
  if (grid < 2 || grid > 2000) return Usage("--grid: must be in [2, 2000]");
  (void)gtgen::logging::Init("gtgen-capacity-driver", "error");

  // Enough jobs for the window at up to 30 000 tasks/s (each job: 5 * grid
  // neighbor tasks), unless given.
  if (jobs <= 0) {
    jobs = static_cast<int>(std::ceil(30000.0 * (seconds + warmup_s + 2.0) / (5.0 * grid)));
    jobs = std::clamp(jobs, 1, 100);
  }
  auto client = gtgen::v1::GainTableService::NewStub(Channel(address, -1, nullptr));
  std::vector<std::string> job_ids;
  for (int j = 0; j < jobs; ++j) {
    gtgen::v1::SubmitJobRequest request;
    request.mutable_aircraft()->set_builtin_name("f4");
    request.mutable_options()->set_grid_points(grid);
    gtgen::v1::SubmitJobResponse response;
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    const grpc::Status s = client->SubmitJob(&ctx, request, &response);
    if (!s.ok()) {
      std::cerr << "gtgen-capacity-driver: SubmitJob: " << s.error_message() << "\n";
      return 1;
    }
    job_ids.push_back(response.job_id());
  }

  LeaseTimes times;
  SleepingSolver solver(solve_ms, cache_dir);
  std::vector<std::unique_ptr<gtgen::worker::Worker>> sim;
  std::vector<std::thread> runs;
  for (int w = 0; w < workers; ++w) {
    gtgen::worker::WorkerOptions options;
    options.threads = 1;
    options.max_tasks_per_lease = batch;
    options.verbose = false;
    options.hostname = "capacity-" + std::to_string(w);
    sim.push_back(std::make_unique<gtgen::worker::Worker>(Channel(address, w, &times), &solver,
                                                          options));
  }
  for (auto& w : sim) runs.emplace_back([&w] { (void)w->Run(); });

  auto completed = [&] {
    int64_t n = 0;
    for (auto& w : sim) n += w->tasks_completed();
    return n;
  };
  // Neighbor results flowing (the nominal and the template solved).
  const auto flow_deadline = Clock::now() + std::chrono::seconds(120);
  while (solver.neighbor_results() < 1 && Clock::now() < flow_deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  int rc = 0;
  nlohmann::json out;
  if (solver.neighbor_results() < 1) {
    std::cerr << "gtgen-capacity-driver: no neighbor task within 120 s\n";
    rc = 1;
  } else {
    std::this_thread::sleep_for(std::chrono::duration<double>(warmup_s));
    const int64_t done0 = completed();
    const double cpu0 = ProcessCpuSeconds(pid), self0 = SelfCpuSeconds();
    const auto t0 = Clock::now();
    times.recording = true;
    std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
    times.recording = false;
    const int64_t done1 = completed();
    const double cpu1 = ProcessCpuSeconds(pid), self1 = SelfCpuSeconds();
    const double wall_s = std::chrono::duration<double>(Clock::now() - t0).count();
    const double tasks = static_cast<double>(done1 - done0);
    std::vector<double> lease_ms;
    {
      std::lock_guard<std::mutex> lock(times.mu);
      lease_ms = times.ms;
    }
    out = {
        {"simulated_workers", workers},
        {"tasks_per_s", tasks / wall_s},
        {"coordinator_cpu_us_per_task", tasks > 0 ? 1e6 * (cpu1 - cpu0) / tasks : 0.0},
        {"lease_latency_p99_ms", Percentile(lease_ms, 0.99)},
        {"lease_latency_median_ms", Percentile(lease_ms, 0.5)},
        {"leases", lease_ms.size()},
        {"tasks", done1 - done0},
        {"window_s", wall_s},
        {"coordinator_cpu_fraction", (cpu1 - cpu0) / wall_s},
        {"driver_cpu_fraction", (self1 - self0) / wall_s},
        {"solve_ms", solve_ms},
        {"batch", batch},
        {"demand_tasks_per_s", solve_ms > 0 ? workers * 1000.0 / solve_ms : 0.0},
    };
    if (done1 == done0) rc = 1;  // nothing completed in the window: not a measurement
  }
  // Cancel the jobs (the workers' leases end with them), stop the workers.
  for (const std::string& id : job_ids) {
    gtgen::v1::CancelJobRequest request;
    request.set_job_id(id);
    gtgen::v1::JobStatus status;
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    (void)client->CancelJob(&ctx, request, &status);
  }
  for (auto& w : sim) w->Stop();
  for (auto& t : runs) t.join();
  if (!out.is_null()) std::cout << out.dump() << std::endl;
  return rc;
}
