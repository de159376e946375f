// WorkerMain: flags, signals, and the production solver (CoreSolver).
#include <signal.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <iostream>
#include <string>
#include <thread>

#include "absl/strings/str_cat.h"
#include "proto/transport.h"
#include "worker/core_solver.h"
#include "worker/worker.h"

namespace gtgen::worker {
namespace {

int Usage(const std::string& error) {
  if (!error.empty()) std::cerr << "gtgen-worker: " << error << "\n";
  std::cerr << "usage: gtgen-worker --coordinator HOST:PORT (default $GTGEN_COORDINATOR or "
               "127.0.0.1:50051) [--threads N]\n"
               "         [--nominal-threads N (default: this machine's cores, at most 64)]\n"
               "         [--token-file FILE (default $GTGEN_TOKEN_FILE)]\n"
               "         [--separate-lease (lease each task by its own call, not with the\n"
               "          previous task's completion)]\n"
               "         [--batch N (neighbor tasks leased and reported together, default 16;\n"
               "          1: one at a time)]\n"
               "         [--tls-ca FILE [--tls-cert FILE --tls-key FILE]]\n";
  return 2;
}

// An integer in [lo, hi] into *out; false (and *out unchanged) otherwise.
bool ParseInt(const std::string& value, long lo, long hi, int* out) {
  char* end = nullptr;
  const long n = std::strtol(value.c_str(), &end, 10);
  if (value.empty() || *end != '\0' || n < lo || n > hi) return false;
  *out = static_cast<int>(n);
  return true;
}

int BadInt(const std::string& name, const std::string& value, long lo, long hi) {
  return Usage(absl::StrCat(name, "='", value, "': expected an integer in [", lo, ", ", hi, "]"));
}

}  // namespace

int WorkerMain(int argc, char** argv) {
  const char* env = std::getenv("GTGEN_COORDINATOR");
  std::string coordinator = env && *env ? env : "127.0.0.1:50051";
  WorkerOptions options;
  // Threads of a nominal task's arc integrations (core_solver.h).
  int nominal_threads =
      std::clamp(static_cast<int>(std::thread::hardware_concurrency()), 1, 64);
  proto::ClientTransportOptions transport;
  const char* token_env = std::getenv("GTGEN_TOKEN_FILE");
  if (token_env && *token_env) transport.token_file = token_env;
  for (int i = 1; i < argc; ++i) {
    std::string arg = argv[i];
    if (arg == "--help" || arg == "-h") return Usage(""), 0;
    std::string name = arg, value;
    if (const size_t eq = arg.find('='); eq != std::string::npos) {
      name = arg.substr(0, eq);
      value = arg.substr(eq + 1);
    } else if (name == "--coordinator" || name == "--threads" || name == "--nominal-threads" ||
               name == "--hostname" || name == "--batch" ||
               name == "--token-file" || name == "--tls-ca" || name == "--tls-cert" ||
               name == "--tls-key") {
      if (i + 1 >= argc) return Usage(name + ": missing value");
      value = argv[++i];
    }
    if (name == "--separate-lease") {
      if (!value.empty()) return Usage("--separate-lease takes no value");
      options.lease_with_completion = false;
    } else if (name == "--coordinator") {
      coordinator = value;
    } else if (name == "--token-file") {
      transport.token_file = value;
    } else if (name == "--tls-ca") {
      transport.tls_ca = value;
    } else if (name == "--tls-cert") {
      transport.tls_cert = value;
    } else if (name == "--tls-key") {
      transport.tls_key = value;
    } else if (name == "--hostname") {
      options.hostname = value;
    } else if (name == "--threads") {
      if (!ParseInt(value, 1, 256, &options.threads)) return BadInt(name, value, 1, 256);
    } else if (name == "--batch") {
      if (!ParseInt(value, 1, 64, &options.max_tasks_per_lease)) return BadInt(name, value, 1, 64);
    } else if (name == "--nominal-threads") {
      if (!ParseInt(value, 1, 64, &nominal_threads)) return BadInt(name, value, 1, 64);
    } else {
      return Usage("unknown flag " + name);
    }
  }

  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGINT);
  sigaddset(&stop_signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);

  auto channel = proto::MakeClientChannel(coordinator, transport);
  if (!channel.ok()) {
    std::cerr << "gtgen-worker: " << absl::StatusCodeToString(channel.status().code()) << ": "
              << channel.status().message() << "\n";
    return 2;
  }
  CoreSolver solver(nominal_threads);
  Worker worker(*channel, &solver, options);
  std::cerr << "gtgen-worker: coordinator " << coordinator << ", nominal tasks on "
            << nominal_threads << " thread" << (nominal_threads == 1 ? "" : "s") << "\n";

  std::thread signals([&] {
    int signal_number = 0;
    sigwait(&stop_signals, &signal_number);
    std::cerr << "gtgen-worker: signal " << signal_number << ", stopping\n";
    worker.Stop();
    // Solves cannot be interrupted; do not hold the process for them. The
    // coordinator re-queues their leases when they expire.
    std::this_thread::sleep_for(std::chrono::seconds(2));
    std::_Exit(0);
  });
  signals.detach();
  const absl::Status s = worker.Run();
  if (!s.ok()) {
    std::cerr << "gtgen-worker: " << absl::StatusCodeToString(s.code()) << ": " << s.message()
              << "\n";
    return 1;
  }
  return 0;
}

}  // namespace gtgen::worker
