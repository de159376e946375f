// WorkerMain: flags, signals, and the production solver (CoreSolver).
#include <signal.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdlib>
#include <iostream>
#include <mutex>
#include <string>
#include <thread>

#include "absl/strings/str_cat.h"
#include "common/cli.h"
#include "common/log.h"
#include "proto/transport.h"
#include "worker/core_solver.h"
#include "worker/worker.h"

namespace gtgen::worker {

int WorkerMain(int argc, char** argv) {
  std::string coordinator = "127.0.0.1:50051";
  WorkerOptions options;
  // Threads of a nominal task's arc integrations (core_solver.h).
  int nominal_threads =
      std::clamp(static_cast<int>(std::thread::hardware_concurrency()), 1, 64);
  proto::ClientTransportOptions transport;
  bool separate_lease = false;
  int stop_grace_s = 20;
  int idle_exit_s = 0;
  options.release_on_stop = true;
  auto app = cli::NewApp("gtgen-worker",
                         "a gtgen worker: leases tasks from the coordinator and solves them",
                         /*with_version=*/true);
  app->add_option("--coordinator", coordinator, "the coordinator's address")
      ->type_name("HOST:PORT")->envname("GTGEN_COORDINATOR")->capture_default_str();
  app->add_option("--threads", options.threads, "tasks solved at once")
      ->type_name("N")->check(cli::Integer(1, 256))->capture_default_str();
  app->add_option("--nominal-threads", nominal_threads,
                  "threads of a nominal task's arc integrations (default: this machine's cores, "
                  "at most 64)")
      ->type_name("N")->check(cli::Integer(1, 64));
  app->add_option("--batch", options.max_tasks_per_lease,
                  "neighbor tasks leased and reported together; 1: one at a time")
      ->type_name("N")->check(cli::Integer(1, 64))->capture_default_str();
  app->add_flag("--separate-lease", separate_lease,
                "lease each task by its own call, not with the previous task's completion")
      ->disable_flag_override();
  app->add_option("--stop-grace-s", stop_grace_s,
                  "on SIGTERM/SIGINT: tasks not started are given back at once; running solves "
                  "get this long to finish and be reported, then are given back too [s]")
      ->type_name("S")->check(cli::Integer(0, 3600))->capture_default_str();
  app->add_option("--idle-exit-s", idle_exit_s,
                  "stop (exit 0) after this long without a task [s]; 0: never")
      ->type_name("S")->check(cli::Integer(0, 86400))->capture_default_str();
  app->add_option("--hostname", options.hostname,
                  "the name reported to the coordinator (default: this machine's)")
      ->type_name("NAME");
  const std::string security = "Security";
  app->add_option("--token-file", transport.token_file,
                  "send the bearer token in FILE with every call")
      ->type_name("FILE")->envname("GTGEN_TOKEN_FILE")->group(security);
  app->add_option("--tls-ca", transport.tls_ca,
                  "TLS: PEM roots that verify the coordinator (default: plaintext)")
      ->type_name("FILE")->group(security);
  app->add_option("--tls-cert", transport.tls_cert, "TLS: PEM client certificate (mutual TLS)")
      ->type_name("FILE")->group(security);
  app->add_option("--tls-key", transport.tls_key, "TLS: PEM private key of --tls-cert")
      ->type_name("FILE")->group(security);
  app->footer(cli::EnvironmentHelp(
                  {{"GTGEN_COORDINATOR", "the coordinator's HOST:PORT when --coordinator is "
                                         "not given"},
                   {"GTGEN_TOKEN_FILE", "the token file when --token-file is not given"}}) +
              cli::ExitCodeHelp());
  std::string log_level = "info";
  app->add_option("--log-level", log_level, "trace, debug, info, warn, error or off")
      ->type_name("LEVEL")->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "off"}))
      ->capture_default_str();
  if (std::optional<int> rc = cli::Parse(app.get(), argc, argv)) return *rc;
  if (absl::Status st = logging::Init("gtgen-worker", log_level); !st.ok()) {
    std::cerr << "gtgen-worker: " << st.message() << "\n";
    return cli::kExitUsage;
  }
  if (separate_lease) options.lease_with_completion = false;
  options.idle_exit_ms = idle_exit_s * 1000;

  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGINT);
  sigaddset(&stop_signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);

  auto channel = proto::MakeClientChannel(coordinator, transport);
  if (!channel.ok()) {
    std::cerr << "gtgen-worker: " << absl::StatusCodeToString(channel.status().code()) << ": "
              << channel.status().message() << "\n";
    return cli::ExitCodeFor(channel.status().code());
  }
  CoreSolver solver(nominal_threads);
  Worker worker(*channel, &solver, options);
  GTGEN_LOG(info) << "coordinator " << coordinator << ", nominal tasks on " << nominal_threads
                  << " thread" << (nominal_threads == 1 ? "" : "s") << ", " << cli::Version();

  // Static: the detached signal thread may outlive this frame. exit_mu keeps
  // main from returning (destroying `worker`) while that thread gives back
  // leases; it ends the process itself then.
  static std::atomic<bool> run_returned{false};
  static std::mutex exit_mu;
  std::thread signals([&] {
    int signal_number = 0;
    sigwait(&stop_signals, &signal_number);
    GTGEN_LOG(info) << "signal " << signal_number << ", stopping: giving back the tasks not "
                    << "started, up to " << stop_grace_s << " s for the running solves";
    worker.Stop();
    // Solves cannot be interrupted: wait for them up to the grace period (a
    // SIGINT ends it, as a second Ctrl-C; a repeated SIGTERM does not: Slurm
    // may send one through srun and one itself), then give their leases
    // back and exit.
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(stop_grace_s);
    while (!run_returned.load() && std::chrono::steady_clock::now() < deadline) {
      timespec poll = {0, 50 * 1000 * 1000};
      if (sigtimedwait(&stop_signals, nullptr, &poll) == SIGINT) break;
    }
    std::lock_guard<std::mutex> lock(exit_mu);
    if (run_returned.load()) return;  // main() returns
    const int given_back = worker.ReleaseActive("the worker's stop grace period ran out");
    GTGEN_LOG(warn) << "stopping with solves still running; " << given_back
                    << " leases given back";
    std::_Exit(0);
  });
  signals.detach();
  const absl::Status s = worker.Run();
  {
    std::lock_guard<std::mutex> lock(exit_mu);
    run_returned.store(true);
  }
  if (!s.ok()) {
    GTGEN_LOG(err) << absl::StatusCodeToString(s.code()) << ": " << s.message();
    return cli::ExitCodeFor(s.code());
  }
  return 0;
}

}  // namespace gtgen::worker
