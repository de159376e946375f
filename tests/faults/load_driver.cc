// Load driver of deploy/load-test.sh (issue 4; not a ctest test): N concurrent
// clients, each on its own gRPC channel, for a bounded time and a bounded
// number of calls. Every client loops: QueryGains of a finished job at a
// pseudo-random energy-to-go inside its table, then every 4th round GetJob of
// the running job. Clients with index % 5 == 0 also hold a WatchJob stream on
// the running job for the whole run (reopened if it ends). Prints one JSON
// line: query latency median / p99 / max, calls, errors by code.
//
//   gtgen-load-driver --coordinator HOST:PORT --query-job ID --watch-job ID
//                     [--clients 50] [--seconds 30] [--max-calls-per-client 20000]
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <iostream>
#include <map>
#include <mutex>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <grpcpp/grpcpp.h>
#include <nlohmann/json.hpp>

#include "proto/gtgen.grpc.pb.h"

namespace {

using Clock = std::chrono::steady_clock;

struct Results {
  std::mutex mu;
  std::vector<double> query_ms;
  std::vector<double> status_ms;
  std::map<std::string, int64_t> errors;  // "Method CODE" -> count
  int64_t watch_updates = 0;
  int64_t watch_streams = 0;
};

void Error(Results* r, const std::string& method, const grpc::Status& s) {
  std::lock_guard<std::mutex> lock(r->mu);
  ++r->errors[method + " " + std::to_string(static_cast<int>(s.error_code())) + " " +
              s.error_message().substr(0, 80)];
}

std::shared_ptr<grpc::Channel> Channel(const std::string& address, int index) {
  grpc::ChannelArguments args;
  args.SetInt("gtgen.load_client", index);  // a distinct channel (own connection) per client
  args.SetMaxReceiveMessageSize(64 << 20);
  return grpc::CreateCustomChannel(address, grpc::InsecureChannelCredentials(), args);
}

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t i = std::min(v.size() - 1, static_cast<size_t>(p * (v.size() - 1) + 0.5));
  return v[i];
}

}  // namespace

int main(int argc, char** argv) {
  std::string address, query_job, watch_job;
  int clients = 50, seconds = 30;
  long max_calls = 20000;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string flag = argv[i], value = argv[i + 1];
    if (flag == "--coordinator") address = value;
    else if (flag == "--query-job") query_job = value;
    else if (flag == "--watch-job") watch_job = value;
    else if (flag == "--clients") clients = std::atoi(value.c_str());
    else if (flag == "--seconds") seconds = std::atoi(value.c_str());
    else if (flag == "--max-calls-per-client") max_calls = std::atol(value.c_str());
    else {
      std::cerr << "gtgen-load-driver: unknown flag " << flag << "\n";
      return 2;
    }
  }
  if (address.empty() || query_job.empty() || watch_job.empty() || clients < 1 || clients > 500 ||
      seconds < 1 || seconds > 600) {
    std::cerr << "usage: gtgen-load-driver --coordinator HOST:PORT --query-job ID --watch-job ID "
                 "[--clients 1..500] [--seconds 1..600] [--max-calls-per-client N]\n";
    return 2;
  }

  // The finished job's energy-to-go range.
  double lo = 0, hi = 0;
  {
    auto stub = gtgen::v1::GainTableService::NewStub(Channel(address, -1));
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
    gtgen::v1::GetJobRequest request;
    request.set_job_id(query_job);
    gtgen::v1::JobStatus status;
    const grpc::Status s = stub->GetJob(&ctx, request, &status);
    if (!s.ok() || status.state() != gtgen::v1::JOB_STATE_DONE ||
        status.grid().energy_to_go_ft_size() < 2) {
      std::cerr << "gtgen-load-driver: job " << query_job << " is not a finished table: "
                << s.error_message() << " " << status.ShortDebugString() << "\n";
      return 1;
    }
    const auto& e = status.grid().energy_to_go_ft();
    lo = *std::min_element(e.begin(), e.end());
    hi = *std::max_element(e.begin(), e.end());
  }

  Results results;
  const auto end = Clock::now() + std::chrono::seconds(seconds);
  std::unique_ptr<std::atomic<bool>[]> stops(new std::atomic<bool>[clients]);
  for (int c = 0; c < clients; ++c) stops[c] = false;
  std::vector<std::thread> threads;
  std::vector<std::unique_ptr<grpc::ClientContext>> watch_contexts(clients);
  std::mutex watch_mu;
  for (int c = 0; c < clients; ++c) {
    threads.emplace_back([&, c] {
      auto channel = Channel(address, c);
      auto stub = gtgen::v1::GainTableService::NewStub(channel);
      std::thread watcher;
      if (c % 5 == 0) {
        watcher = std::thread([&, c] {
          std::atomic<bool>& stop = stops[c];
          auto watch_stub = gtgen::v1::GainTableService::NewStub(channel);
          while (!stop && Clock::now() < end) {
            grpc::ClientContext* ctx;
            {
              std::lock_guard<std::mutex> lock(watch_mu);
              watch_contexts[c] = std::make_unique<grpc::ClientContext>();
              ctx = watch_contexts[c].get();
            }
            ctx->set_deadline(std::chrono::system_clock::now() +
                              std::chrono::duration_cast<std::chrono::milliseconds>(end - Clock::now()) +
                              std::chrono::seconds(1));
            gtgen::v1::WatchJobRequest request;
            request.set_job_id(watch_job);
            auto reader = watch_stub->WatchJob(ctx, request);
            gtgen::v1::JobStatus status;
            int64_t n = 0;
            while (reader->Read(&status)) ++n;
            const grpc::Status s = reader->Finish();
            {
              std::lock_guard<std::mutex> lock(results.mu);
              results.watch_updates += n;
              ++results.watch_streams;
            }
            // Ended by our own cancel or deadline at the end of the run: not an error.
            if (!s.ok() && !(stop || Clock::now() >= end)) Error(&results, "WatchJob", s);
            if (s.ok() || stop || Clock::now() >= end) break;  // job ended or run over
            std::this_thread::sleep_for(std::chrono::milliseconds(100));
          }
        });
      }
      std::mt19937_64 rng(1234 + c);
      std::uniform_real_distribution<double> f(0.0, 1.0);
      std::vector<double> q_ms, s_ms;
      for (long i = 0; i < max_calls && Clock::now() < end; ++i) {
        {
          gtgen::v1::QueryGainsRequest request;
          request.set_job_id(query_job);
          request.set_energy_to_go_ft(lo * std::pow(hi / lo, f(rng)));
          gtgen::v1::GainPoint point;
          grpc::ClientContext ctx;
          ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
          const auto t0 = Clock::now();
          const grpc::Status s = stub->QueryGains(&ctx, request, &point);
          const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
          if (s.ok()) q_ms.push_back(ms);
          else Error(&results, "QueryGains", s);
        }
        if (i % 4 == 3) {
          gtgen::v1::GetJobRequest request;
          request.set_job_id(watch_job);
          gtgen::v1::JobStatus status;
          grpc::ClientContext ctx;
          ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
          const auto t0 = Clock::now();
          const grpc::Status s = stub->GetJob(&ctx, request, &status);
          const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
          if (s.ok()) s_ms.push_back(ms);
          else Error(&results, "GetJob", s);
        }
      }
      if (watcher.joinable()) {
        {
          std::lock_guard<std::mutex> lock(watch_mu);
          stops[c] = true;
          if (watch_contexts[c]) watch_contexts[c]->TryCancel();
        }
        watcher.join();
      }
      std::lock_guard<std::mutex> lock(results.mu);
      results.query_ms.insert(results.query_ms.end(), q_ms.begin(), q_ms.end());
      results.status_ms.insert(results.status_ms.end(), s_ms.begin(), s_ms.end());
    });
  }
  const auto start = Clock::now();
  for (auto& t : threads) t.join();
  const double wall_s = std::chrono::duration<double>(Clock::now() - start).count();

  int64_t error_count = 0;
  nlohmann::json errors = nlohmann::json::object();
  for (const auto& [k, v] : results.errors) {
    errors[k] = v;
    error_count += v;
  }
  const nlohmann::json out = {
      {"clients", clients},
      {"seconds", seconds},
      {"wall_s", wall_s},
      {"queries", results.query_ms.size()},
      {"queries_per_s", results.query_ms.size() / wall_s},
      {"query_ms_median", Percentile(results.query_ms, 0.5)},
      {"query_ms_p99", Percentile(results.query_ms, 0.99)},
      {"query_ms_max", Percentile(results.query_ms, 1.0)},
      {"status_calls", results.status_ms.size()},
      {"status_ms_median", Percentile(results.status_ms, 0.5)},
      {"status_ms_p99", Percentile(results.status_ms, 0.99)},
      {"watch_streams", results.watch_streams},
      {"watch_updates", results.watch_updates},
      {"errors", error_count},
      {"errors_by_call", errors},
  };
  std::cout << out.dump() << "\n";
  return error_count == 0 ? 0 : 1;
}
