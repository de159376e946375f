// CoordinatorMain: flags, signals, and the production numerics (CoreJobNumerics).
#include <signal.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <set>
#include <string>

#include "absl/strings/str_cat.h"
#include "server/core_job_numerics.h"
#include "server/service.h"

namespace gtgen::server {

namespace {

struct MainFlags {
  ServerConfig config;
  std::string port_file;
};

int Usage(const std::string& error) {
  if (!error.empty()) std::cerr << "gtgen-coordinator: " << error << "\n";
  std::cerr << "usage: gtgen-coordinator --db FILE [--listen HOST:PORT (default 127.0.0.1:50051)]\n"
               "         [--port-file FILE] [--lease-ms MS] [--heartbeat-ms MS] [--max-attempts N]\n"
               "         [--token-file FILE (clients'; also workers' without --worker-token-file)]\n"
               "         [--worker-token-file FILE (workers')] [--cache-mib N (default "
            << (kDefaultCacheBudgetBytes >> 20) << ")]\n"
               "         [--tls-cert FILE --tls-key FILE [--tls-client-ca FILE]]\n";
  return 2;
}

bool ParseInt(const std::string& flag, const std::string& text, long min, long max, long* out) {
  char* end = nullptr;
  const long v = std::strtol(text.c_str(), &end, 10);
  if (text.empty() || *end != '\0' || v < min || v > max) {
    std::cerr << "gtgen-coordinator: --" << flag << "='" << text << "': expected an integer in ["
              << min << ", " << max << "]\n";
    return false;
  }
  *out = v;
  return true;
}

}  // namespace

int CoordinatorMain(int argc, char** argv) {
  MainFlags flags;
  const std::set<std::string> with_value = {"db", "listen", "port-file", "lease-ms",
                                            "heartbeat-ms", "max-attempts", "token-file",
                                            "worker-token-file", "cache-mib",
                                            "tls-cert", "tls-key", "tls-client-ca"};
  for (int i = 1; i < argc; ++i) {
    std::string arg = argv[i];
    if (arg == "--help" || arg == "-h") return Usage(""), 0;
    if (arg.rfind("--", 0) != 0) return Usage("unexpected argument '" + arg + "'");
    std::string name = arg.substr(2), value;
    if (const size_t eq = name.find('='); eq != std::string::npos) {
      value = name.substr(eq + 1);
      name = name.substr(0, eq);
    } else if (with_value.count(name)) {
      if (i + 1 >= argc) return Usage("--" + name + ": missing value");
      value = argv[++i];
    }
    if (!with_value.count(name)) return Usage("unknown flag --" + name);
    long n = 0;
    if (name == "db") flags.config.db_path = value;
    else if (name == "listen") flags.config.listen = value;
    else if (name == "port-file") flags.port_file = value;
    else if (name == "token-file") flags.config.transport.token_file = value;
    else if (name == "worker-token-file") flags.config.transport.worker_token_file = value;
    else if (name == "tls-cert") flags.config.transport.tls_cert = value;
    else if (name == "tls-key") flags.config.transport.tls_key = value;
    else if (name == "tls-client-ca") flags.config.transport.tls_client_ca = value;
    else if (name == "lease-ms") {
      if (!ParseInt(name, value, 100, 3600000, &n)) return 2;
      flags.config.coordinator.lease_ms = n;
    } else if (name == "heartbeat-ms") {
      if (!ParseInt(name, value, 10, 600000, &n)) return 2;
      flags.config.coordinator.heartbeat_interval_ms = static_cast<int>(n);
    } else if (name == "max-attempts") {
      if (!ParseInt(name, value, 1, 100, &n)) return 2;
      flags.config.coordinator.max_attempts = static_cast<int>(n);
    } else if (name == "cache-mib") {
      if (!ParseInt(name, value, 1, 65536, &n)) return 2;
      flags.config.coordinator.cache_budget_bytes = static_cast<size_t>(n) << 20;
    }
  }
  if (flags.config.db_path.empty()) return Usage("--db FILE is required");
  if (flags.config.coordinator.heartbeat_interval_ms * 2 > flags.config.coordinator.lease_ms) {
    flags.config.coordinator.heartbeat_interval_ms =
        static_cast<int>(flags.config.coordinator.lease_ms / 3);
  }

  // Block the stop signals in every thread; the main thread waits for them.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGINT);
  sigaddset(&stop_signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);

  auto server = CoordinatorServer::Start(flags.config, std::make_unique<CoreJobNumerics>());
  if (!server.ok()) {
    std::cerr << "gtgen-coordinator: " << absl::StatusCodeToString(server.status().code()) << ": "
              << server.status().message() << "\n";
    return 1;
  }
  std::cerr << "gtgen-coordinator: listening on " << (*server)->address() << " (db "
            << flags.config.db_path
            << (flags.config.transport.tls_cert.empty() ? ", plaintext" : ", TLS")
            << (flags.config.transport.tls_client_ca.empty() ? "" : " with client certificates")
            << (flags.config.transport.token_file.empty() ? "" : ", token required")
            << (flags.config.transport.worker_token_file.empty() ? "" : ", workers' own token")
            << ")\n";
  if (!flags.port_file.empty()) {
    const std::string tmp = flags.port_file + ".tmp";
    std::ofstream(tmp) << (*server)->port() << "\n";
    std::rename(tmp.c_str(), flags.port_file.c_str());
  }
  int signal_number = 0;
  sigwait(&stop_signals, &signal_number);
  std::cerr << "gtgen-coordinator: signal " << signal_number << ", shutting down\n";
  (*server)->Shutdown();
  return 0;
}

}  // namespace gtgen::server
