// CoordinatorMain: flags, signals, and the production numerics (CoreJobNumerics).
#include <signal.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <string>

#include "absl/strings/str_cat.h"
#include "common/cli.h"
#include "common/log.h"
#include "server/core_job_numerics.h"
#include "server/service.h"

namespace gtgen::server {

namespace {

struct MainFlags {
  ServerConfig config;
  std::string port_file;
  int drain_ms = 0;
};

// After the stop signal: leases nothing more and waits until no task is
// leased (the workers stopping with it finish or give back theirs), or
// `drain_ms` have passed, or SIGINT comes.
void Drain(CoordinatorServer* server, int drain_ms, const sigset_t& stop_signals) {
  server->coordinator()->BeginDrain();
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(drain_ms);
  int64_t leased = -1;
  while (std::chrono::steady_clock::now() < deadline) {
    absl::StatusOr<int64_t> n = server->store()->CountLeasedTasks();
    if (!n.ok()) {
      GTGEN_LOG(warn) << "drain: " << n.status();
      break;
    }
    leased = *n;
    if (leased == 0) break;
    timespec poll = {0, 50 * 1000 * 1000};
    // SIGINT (a second Ctrl-C) ends the drain; a repeated SIGTERM does not
    // (Slurm may send more than one).
    if (sigtimedwait(&stop_signals, nullptr, &poll) == SIGINT) {
      GTGEN_LOG(info) << "SIGINT: not waiting for the " << leased << " leased tasks";
      return;
    }
  }
  if (leased == 0) {
    GTGEN_LOG(info) << "drained: no task leased";
  } else {
    GTGEN_LOG(warn) << "drain: " << leased << " tasks still leased after " << drain_ms
                    << " ms (they go back to the queue when their leases expire)";
  }
}

}  // namespace

int CoordinatorMain(int argc, char** argv) {
  MainFlags flags;
  CoordinatorOptions& c = flags.config.coordinator;
  auto app = cli::NewApp("gtgen-coordinator",
                         "the gtgen coordinator: keeps jobs in SQLite, splits them into tasks, "
                         "leases them to gtgen-worker processes over gRPC",
                         /*with_version=*/true);
  app->add_option("--db", flags.config.db_path, "the SQLite database (created if absent)")
      ->type_name("FILE")->required();
  app->add_option("--listen", flags.config.listen, "address to serve on; port 0: any free port")
      ->type_name("HOST:PORT")->capture_default_str();
  app->add_option("--port-file", flags.port_file, "write the bound port to FILE once serving")
      ->type_name("FILE");
  app->add_option("--lease-ms", c.lease_ms, "a lease not renewed for this long expires [ms]")
      ->type_name("MS")->check(cli::Integer(100, 3600000))->capture_default_str();
  app->add_option("--heartbeat-ms", c.heartbeat_interval_ms,
                  "heartbeat interval told to workers [ms] (at most a third of --lease-ms)")
      ->type_name("MS")->check(cli::Integer(10, 600000))->capture_default_str();
  app->add_option("--max-attempts", c.max_attempts, "leases per task before its job fails")
      ->type_name("N")->check(cli::Integer(1, 100))->capture_default_str();
  const std::string security = "Security";
  app->add_option("--token-file", flags.config.transport.token_file,
                  "require the bearer token in FILE on every call")
      ->type_name("FILE")->group(security);
  app->add_option("--worker-token-file", flags.config.transport.worker_token_file,
                  "workers' own token in FILE (then --token-file is the clients' only); "
                  "default: workers use --token-file")
      ->type_name("FILE")->group(security);
  app->add_option("--tls-cert", flags.config.transport.tls_cert,
                  "TLS: PEM server certificate chain (default: plaintext)")
      ->type_name("FILE")->group(security);
  app->add_option("--tls-key", flags.config.transport.tls_key, "TLS: PEM private key")
      ->type_name("FILE")->group(security);
  app->add_option("--tls-client-ca", flags.config.transport.tls_client_ca,
                  "TLS: require client certificates signed by this CA")
      ->type_name("FILE")->group(security);
  app->add_option("--drain-ms", flags.drain_ms,
                  "on SIGTERM/SIGINT lease nothing more and wait up to MS for the leased tasks "
                  "to be completed or given back before stopping [ms]; 0: stop at once")
      ->type_name("MS")->check(cli::Integer(0, 3600000))->capture_default_str();
  size_t cache_mib = kDefaultCacheBudgetBytes >> 20;
  app->add_option("--cache-mib", cache_mib,
                  "byte budget of the in-memory caches of job contexts and tables [MiB]")
      ->type_name("N")->check(cli::Integer(1, 65536))->capture_default_str();
  app->add_option("--max-watches", flags.config.max_watch_streams,
                  "WatchJob streams open at once (each holds a thread); more are refused")
      ->type_name("N")->check(cli::Integer(1, 10000))->capture_default_str();
  app->add_flag("--reflection", flags.config.reflection,
                "serve gRPC server reflection (answers without the token; default off)")
      ->group(security);
  std::string log_level = "info";
  app->add_option("--log-level", log_level, "trace, debug, info, warn, error or off")
      ->type_name("LEVEL")->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "off"}))
      ->capture_default_str();
  if (std::optional<int> rc = cli::Parse(app.get(), argc, argv)) return *rc;
  c.cache_budget_bytes = cache_mib << 20;
  if (absl::Status st = logging::Init("gtgen-coordinator", log_level); !st.ok()) {
    std::cerr << "gtgen-coordinator: " << st.message() << "\n";
    return cli::kExitUsage;
  }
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
    GTGEN_LOG(err) << absl::StatusCodeToString(server.status().code()) << ": "
                     << server.status().message();
    // A bad flag's file: its code (INVALID_ARGUMENT 2, NOT_FOUND 3); the
    // address taken (UNAVAILABLE) is a failure to start, not an unreachable
    // coordinator.
    const absl::StatusCode code = server.status().code();
    return code == absl::StatusCode::kUnavailable ? cli::kExitFailed : cli::ExitCodeFor(code);
  }
  GTGEN_LOG(info) << "listening on " << (*server)->address() << " (db "
            << flags.config.db_path
            << (flags.config.transport.tls_cert.empty() ? ", plaintext" : ", TLS")
            << (flags.config.transport.tls_client_ca.empty() ? "" : " with client certificates")
            << (flags.config.transport.token_file.empty() ? "" : ", token required")
            << (flags.config.transport.worker_token_file.empty() ? "" : ", workers' own token")
            << "), " << cli::Version();
  if (!flags.port_file.empty()) {
    const std::string tmp = flags.port_file + ".tmp";
    std::ofstream(tmp) << (*server)->port() << "\n";
    std::rename(tmp.c_str(), flags.port_file.c_str());
  }
  int signal_number = 0;
  sigwait(&stop_signals, &signal_number);
  GTGEN_LOG(info) << "signal " << signal_number << ", shutting down";
  if (flags.drain_ms > 0) Drain(server->get(), flags.drain_ms, stop_signals);
  (*server)->Shutdown();
  return 0;
}

}  // namespace gtgen::server
