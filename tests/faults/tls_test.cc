// TLS: the test makes a CA, a server certificate for 127.0.0.1/localhost
// (subjectAltName), a client certificate, and a second "rogue" CA with its
// own client certificate, with the `openssl` command in a temp dir. It checks
// a TLS round trip (client calls and a worker finishing a job), mutual TLS
// (no or untrusted client certificate refused), and that plaintext to a TLS
// server, TLS to a plaintext server and TLS with the wrong CA fail with
// UNAVAILABLE.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdlib>
#include <thread>

#include "client/commands.h"
#include "proto/transport.h"
#include "server/service.h"
#include "tests/faults/faults_testing.h"
#include "tests/testing/fake_job_numerics.h"
#include "worker/worker.h"

namespace gtgen::faults {
namespace {

using ::testing::HasSubstr;

bool Run(const std::string& command) {
  const int rc = std::system((command + " >/dev/null 2>&1").c_str());
  EXPECT_EQ(rc, 0) << command;
  return rc == 0;
}

// Writes DIR/NAME.key and DIR/NAME.pem, signed by CA (empty: self-signed CA).
bool MakeCert(const TempDir& dir, const std::string& name, const std::string& ca,
              const std::string& subject, const std::string& extensions) {
  const std::string key = dir.Path(name + ".key"), pem = dir.Path(name + ".pem");
  const std::string newkey = "-newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes";
  if (ca.empty()) {
    return Run("openssl req -x509 " + newkey + " -keyout " + key + " -out " + pem +
               " -days 2 -subj '" + subject +
               "' -addext basicConstraints=critical,CA:TRUE"
               " -addext keyUsage=critical,keyCertSign,cRLSign");
  }
  const std::string csr = dir.Path(name + ".csr"), ext = dir.Write(name + ".ext", extensions);
  return Run("openssl req " + newkey + " -keyout " + key + " -out " + csr + " -subj '" + subject +
             "'") &&
         Run("openssl x509 -req -in " + csr + " -CA " + dir.Path(ca + ".pem") + " -CAkey " +
             dir.Path(ca + ".key") + " -CAcreateserial -out " + pem + " -days 2 -extfile " + ext);
}

class TlsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (std::system("openssl version >/dev/null 2>&1") != 0) GTEST_SKIP() << "no openssl";
    const std::string leaf = "basicConstraints=CA:FALSE\nkeyUsage=critical,digitalSignature\n";
    ASSERT_TRUE(MakeCert(dir_, "ca", "", "/CN=gtgen test CA", ""));
    ASSERT_TRUE(MakeCert(dir_, "server", "ca", "/CN=localhost",
                         leaf + "extendedKeyUsage=serverAuth\n"
                                "subjectAltName=IP:127.0.0.1,DNS:localhost\n"));
    ASSERT_TRUE(
        MakeCert(dir_, "client", "ca", "/CN=gtgen-worker", leaf + "extendedKeyUsage=clientAuth\n"));
    ASSERT_TRUE(MakeCert(dir_, "rogue-ca", "", "/CN=rogue CA", ""));
    ASSERT_TRUE(
        MakeCert(dir_, "rogue", "rogue-ca", "/CN=rogue", leaf + "extendedKeyUsage=clientAuth\n"));
  }
  void TearDown() override {
    if (server_) server_->Shutdown();
  }

  void StartServer(bool tls, bool client_ca, const std::string& token_file = "") {
    server::ServerConfig config;
    config.db_path = dir_.Path("gtgen.db");
    config.listen = "127.0.0.1:0";
    config.coordinator.lease_ms = 2000;
    config.coordinator.heartbeat_interval_ms = 500;
    config.coordinator.reaper_interval_ms = 50;
    config.coordinator.watch_poll_ms = 100;
    if (tls) {
      config.transport.tls_cert = dir_.Path("server.pem");
      config.transport.tls_key = dir_.Path("server.key");
    }
    if (client_ca) config.transport.tls_client_ca = dir_.Path("ca.pem");
    config.transport.token_file = token_file;
    auto server =
        server::CoordinatorServer::Start(config, std::make_unique<testing::FakeJobNumerics>());
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = std::move(*server);
  }

  // ca/cert: file stems in dir_ ("" = not given).
  std::shared_ptr<grpc::Channel> Channel(const std::string& ca, const std::string& cert = "") {
    proto::ClientTransportOptions transport;
    if (!ca.empty()) transport.tls_ca = dir_.Path(ca + ".pem");
    if (!cert.empty()) {
      transport.tls_cert = dir_.Path(cert + ".pem");
      transport.tls_key = dir_.Path(cert + ".key");
    }
    auto channel = proto::MakeClientChannel(server_->address(), transport);
    EXPECT_TRUE(channel.ok()) << channel.status();
    return *channel;
  }

  grpc::Status ListJobs(const std::shared_ptr<grpc::Channel>& channel, int* jobs = nullptr) {
    v1::ListJobsResponse out;
    grpc::ClientContext c;
    SetDeadline(&c, 5000);
    const grpc::Status s =
        v1::GainTableService::NewStub(channel)->ListJobs(&c, v1::ListJobsRequest(), &out);
    if (jobs) *jobs = out.jobs_size();
    return s;
  }

  TempDir dir_;
  std::unique_ptr<server::CoordinatorServer> server_;
};

TEST_F(TlsTest, RoundTripOverTlsWithAWorker) {
  StartServer(/*tls=*/true, /*client_ca=*/false);
  auto channel = Channel("ca");
  EXPECT_TRUE(ListJobs(channel).ok());

  FakeSolver solver;
  worker::WorkerOptions options;
  options.lease_wait_ms = 300;
  options.verbose = false;
  worker::Worker worker(Channel("ca"), &solver, options);
  std::thread run([&] { EXPECT_TRUE(worker.Run().ok()); });
  auto stub = v1::GainTableService::NewStub(channel);
  v1::SubmitJobRequest r;
  r.mutable_aircraft()->set_builtin_name("f4");
  r.mutable_options()->set_grid_points(2);
  v1::SubmitJobResponse submitted;
  {
    grpc::ClientContext c;
    SetDeadline(&c);
    ASSERT_TRUE(stub->SubmitJob(&c, r, &submitted).ok());
  }
  v1::WatchJobRequest w;
  w.set_job_id(submitted.job_id());
  grpc::ClientContext c;
  SetDeadline(&c, 60000);
  auto reader = stub->WatchJob(&c, w);
  v1::JobStatus status, last;
  while (reader->Read(&status)) last = status;
  EXPECT_TRUE(reader->Finish().ok());
  worker.Stop();
  run.join();
  EXPECT_EQ(last.state(), v1::JOB_STATE_DONE);
  EXPECT_EQ(solver.solves.load(), 1 + 5 * 2);
}

TEST_F(TlsTest, PlaintextClientToTlsServerIsUnavailable) {
  StartServer(/*tls=*/true, /*client_ca=*/false);
  const grpc::Status s = ListJobs(Channel(""));
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAVAILABLE) << s.error_message();
}

TEST_F(TlsTest, TlsClientToPlaintextServerIsUnavailable) {
  StartServer(/*tls=*/false, /*client_ca=*/false);
  EXPECT_EQ(ListJobs(Channel("ca")).error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_TRUE(ListJobs(Channel("")).ok());  // the default stays plaintext
}

TEST_F(TlsTest, ServerCertificateNotSignedByTheGivenCaIsRefused) {
  StartServer(/*tls=*/true, /*client_ca=*/false);
  EXPECT_EQ(ListJobs(Channel("rogue-ca")).error_code(), grpc::StatusCode::UNAVAILABLE);
}

TEST_F(TlsTest, MutualTlsNeedsAClientCertificateFromTheClientCa) {
  StartServer(/*tls=*/true, /*client_ca=*/true);
  EXPECT_TRUE(ListJobs(Channel("ca", "client")).ok());
  EXPECT_EQ(ListJobs(Channel("ca")).error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_EQ(ListJobs(Channel("ca", "rogue")).error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_EQ(ListJobs(Channel("")).error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_EQ(DbFingerprint(dir_.Path("gtgen.db")).at("jobs"), 0);
}

TEST_F(TlsTest, ClientCommandsWithTlsAndToken) {
  const std::string token = dir_.Write("token", "tls-and-token\n");
  StartServer(/*tls=*/true, /*client_ca=*/true, token);
  const std::string address = server_->address();
  const std::vector<std::string> tls = {"--coordinator", address,
                                        "--tls-ca",      dir_.Path("ca.pem"),
                                        "--tls-cert",    dir_.Path("client.pem"),
                                        "--tls-key",     dir_.Path("client.key")};
  std::vector<std::string> args = tls;
  args.insert(args.end(), {"--grid", "2", "--json", "--token-file", token});
  ::testing::internal::CaptureStdout();
  int rc = client::RunServiceCommand("submit", args);
  const std::string out = ::testing::internal::GetCapturedStdout();
  EXPECT_EQ(rc, 0);
  EXPECT_EQ(out, "{\"job_id\":\"1\"}\n");

  // TLS alone is not enough when the coordinator wants the token.
  args = tls;
  args.insert(args.end(), {"--json"});
  ::testing::internal::CaptureStderr();
  rc = client::RunServiceCommand("jobs", args);
  const std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(rc, cli::kExitDenied);
  EXPECT_THAT(err, HasSubstr("UNAUTHENTICATED"));
}

TEST(TlsConfigTest, IncompleteFlagsAreErrors) {
  TempDir dir;
  server::ServerConfig config;
  config.db_path = dir.Path("gtgen.db");
  config.listen = "127.0.0.1:0";
  config.transport.tls_cert = dir.Write("cert.pem", "x");
  auto server = server::CoordinatorServer::Start(config, std::make_unique<testing::FakeJobNumerics>());
  ASSERT_FALSE(server.ok());
  EXPECT_THAT(std::string(server.status().message()), HasSubstr("--tls-key"));
  config.transport = {};
  config.transport.tls_client_ca = dir.Write("ca.pem", "x");
  server = server::CoordinatorServer::Start(config, std::make_unique<testing::FakeJobNumerics>());
  ASSERT_FALSE(server.ok());
  EXPECT_THAT(std::string(server.status().message()), HasSubstr("--tls-client-ca"));

  proto::ClientTransportOptions client;
  client.tls_cert = dir.Path("cert.pem");
  EXPECT_FALSE(proto::MakeClientChannel("127.0.0.1:1", client).ok());
  client.tls_ca = dir.Path("missing.pem");
  auto channel = proto::MakeClientChannel("127.0.0.1:1", client);
  ASSERT_FALSE(channel.ok());
  EXPECT_THAT(std::string(channel.status().message()), HasSubstr("--tls-ca"));
}

}  // namespace
}  // namespace gtgen::faults
