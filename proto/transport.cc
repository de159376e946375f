#include "proto/transport.h"

#include <grpcpp/support/client_interceptor.h>
#include <sys/stat.h>

#include <algorithm>
#include <fstream>
#include <sstream>
#include <thread>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/match.h"
#include "common/log.h"

namespace gtgen::proto {
namespace {

// Adds `authorization: Bearer <token>` to the initial metadata of every call.
class BearerInterceptor : public grpc::experimental::Interceptor {
 public:
  explicit BearerInterceptor(const std::string* value) : value_(value) {}
  void Intercept(grpc::experimental::InterceptorBatchMethods* methods) override {
    if (methods->QueryInterceptionHookPoint(
            grpc::experimental::InterceptionHookPoints::PRE_SEND_INITIAL_METADATA)) {
      methods->GetSendInitialMetadata()->insert({kAuthorizationKey, *value_});
    }
    methods->Proceed();
  }

 private:
  const std::string* value_;
};

class BearerInterceptorFactory : public grpc::experimental::ClientInterceptorFactoryInterface {
 public:
  explicit BearerInterceptorFactory(const std::string& token)
      : value_(absl::StrCat(kBearerPrefix, token)) {}
  grpc::experimental::Interceptor* CreateClientInterceptor(
      grpc::experimental::ClientRpcInfo*) override {
    return new BearerInterceptor(&value_);
  }

 private:
  const std::string value_;  // the factory lives as long as the channel
};

// gRPC's retry policy for every method of both services (MakeClientChannel).
std::string ServiceConfigJson() {
  return absl::StrCat(R"json({"methodConfig": [{
    "name": [{"service": "gtgen.v1.GainTableService"}, {"service": "gtgen.v1.WorkerService"}],
    "retryPolicy": {
      "maxAttempts": )json",
                      kGrpcMaxAttempts, R"json(,
      "initialBackoff": "0.1s",
      "maxBackoff": "1s",
      "backoffMultiplier": 2,
      "retryableStatusCodes": ["UNAVAILABLE"]
    }
  }]})json");
}

grpc::ChannelArguments ClientChannelArguments() {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(kMaxMessageBytes);
  args.SetMaxSendMessageSize(kMaxMessageBytes);
  args.SetServiceConfigJSON(ServiceConfigJson());
  args.SetInt(GRPC_ARG_ENABLE_RETRIES, 1);  // the default since gRPC 1.40; said, not assumed
  args.SetInt(GRPC_ARG_MAX_RECONNECT_BACKOFF_MS, kMaxReconnectBackoffMs);
  return args;
}

}  // namespace

void PrepareCall(const CallPolicy& policy, grpc::ClientContext* ctx,
                 std::chrono::milliseconds extra_timeout) {
  if (policy.attempt_timeout.count() > 0) {
    ctx->set_deadline(std::chrono::system_clock::now() + policy.attempt_timeout + extra_timeout);
  }
  ctx->set_wait_for_ready(policy.wait_for_ready);
}

CallPolicy ClientCallPolicy(std::chrono::milliseconds timeout) {
  CallPolicy policy;
  policy.attempt_timeout = timeout;
  policy.wait_for_ready = false;
  policy.retry_deadline_exceeded = false;
  policy.retry_for = std::chrono::milliseconds(0);
  return policy;
}

std::chrono::milliseconds RetryBackoff(const CallPolicy& policy, int retry) {
  std::chrono::milliseconds backoff = policy.initial_backoff;
  for (int i = 0; i < retry && backoff < policy.max_backoff; ++i) backoff *= 2;
  return std::min(backoff, policy.max_backoff);
}

bool IsRetryable(const CallPolicy& policy, grpc::StatusCode code) {
  return code == grpc::StatusCode::UNAVAILABLE || code == grpc::StatusCode::ABORTED ||
         (policy.retry_deadline_exceeded && code == grpc::StatusCode::DEADLINE_EXCEEDED);
}

bool SleepAndRetry(const grpc::Status&, std::chrono::milliseconds backoff) {
  std::this_thread::sleep_for(backoff);
  return true;
}

grpc::Status CallWithRetry(const CallPolicy& policy,
                           const std::function<grpc::Status(grpc::ClientContext*)>& rpc,
                           const RetrySleep& sleep) {
  const auto first = std::chrono::steady_clock::now();
  for (int retry = 0;; ++retry) {
    grpc::ClientContext ctx;
    PrepareCall(policy, &ctx);
    const grpc::Status s = rpc(&ctx);
    if (s.ok() || !IsRetryable(policy, s.error_code())) return s;
    const std::chrono::milliseconds backoff = RetryBackoff(policy, retry);
    if (policy.retry_for != std::chrono::milliseconds::max() &&
        std::chrono::steady_clock::now() + backoff - first > policy.retry_for) {
      return s;
    }
    if (!sleep(s, backoff)) return s;
  }
}

absl::StatusOr<std::string> ReadFileText(const std::string& flag, const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat("--", flag, " '", path, "': cannot open"));
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) return absl::NotFoundError(absl::StrCat("--", flag, " '", path, "': cannot read"));
  return text.str();
}

std::string TokenFileWarning(const std::string& flag, const std::string& path) {
  struct stat st;
  if (stat(path.c_str(), &st) != 0 || (st.st_mode & S_IROTH) == 0) return "";
  return absl::StrFormat(
      "--%s '%s' is readable by every user (mode %04o): anyone on this machine can use the "
      "token; chmod 600 it",
      flag, path, st.st_mode & 07777);
}

bool IsLoopbackTarget(const std::string& target) {
  std::string t = target;
  if (absl::StartsWith(t, "unix:") || absl::StartsWith(t, "unix-abstract:")) return true;
  if (absl::StartsWith(t, "dns:///")) t = t.substr(7);
  if (absl::StartsWith(t, "ipv4:") || absl::StartsWith(t, "ipv6:")) t = t.substr(5);
  std::string host;
  if (!t.empty() && t[0] == '[') {
    host = t.substr(1, t.find(']') == std::string::npos ? std::string::npos : t.find(']') - 1);
  } else {
    host = t.substr(0, t.rfind(':'));
  }
  return host == "localhost" || host == "::1" || absl::StartsWith(host, "127.");
}

std::string PlaintextTokenWarning(const std::string& target,
                                  const ClientTransportOptions& options) {
  if (options.token_file.empty() || !options.tls_ca.empty() || IsLoopbackTarget(target)) {
    return "";
  }
  return absl::StrCat("the token of --token-file goes in plaintext to ", target,
                      " (not this machine): anyone on the path can read it; give --tls-ca (the "
                      "coordinator's --tls-cert) for TLS");
}

absl::StatusOr<std::string> ReadTokenFile(const std::string& flag, const std::string& path) {
  absl::StatusOr<std::string> text = ReadFileText(flag, path);
  if (!text.ok()) return text.status();
  if (const std::string warning = TokenFileWarning(flag, path); !warning.empty()) {
    GTGEN_LOG(warn) << warning;
  }
  const std::string token(absl::StripAsciiWhitespace(*text));
  if (token.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat("--", flag, " '", path, "': the token is empty"));
  }
  for (const char c : token) {
    if (c < 0x20 || c > 0x7e) {
      return absl::InvalidArgumentError(
          absl::StrCat("--", flag, " '", path, "': the token must be printable ASCII on one line"));
    }
  }
  return token;
}

absl::StatusOr<std::shared_ptr<grpc::Channel>> MakeClientChannel(
    const std::string& target, const ClientTransportOptions& options) {
  const grpc::ChannelArguments args = ClientChannelArguments();
  std::shared_ptr<grpc::ChannelCredentials> credentials;
  if (!options.tls_ca.empty()) {
    grpc::SslCredentialsOptions ssl;
    absl::StatusOr<std::string> ca = ReadFileText("tls-ca", options.tls_ca);
    if (!ca.ok()) return ca.status();
    ssl.pem_root_certs = *ca;
    if (options.tls_cert.empty() != options.tls_key.empty()) {
      return absl::InvalidArgumentError("--tls-cert and --tls-key: give both or neither");
    }
    if (!options.tls_cert.empty()) {
      absl::StatusOr<std::string> cert = ReadFileText("tls-cert", options.tls_cert);
      if (!cert.ok()) return cert.status();
      absl::StatusOr<std::string> key = ReadFileText("tls-key", options.tls_key);
      if (!key.ok()) return key.status();
      ssl.pem_cert_chain = *cert;
      ssl.pem_private_key = *key;
    }
    credentials = grpc::SslCredentials(ssl);
  } else {
    if (!options.tls_cert.empty() || !options.tls_key.empty()) {
      return absl::InvalidArgumentError("--tls-cert/--tls-key: need --tls-ca as well");
    }
    credentials = grpc::InsecureChannelCredentials();
  }
  if (options.token_file.empty()) return grpc::CreateCustomChannel(target, credentials, args);
  if (const std::string warning = PlaintextTokenWarning(target, options); !warning.empty()) {
    GTGEN_LOG(warn) << warning;
  }
  absl::StatusOr<std::string> token = ReadTokenFile("token-file", options.token_file);
  if (!token.ok()) return token.status();
  std::vector<std::unique_ptr<grpc::experimental::ClientInterceptorFactoryInterface>> factories;
  factories.push_back(std::make_unique<BearerInterceptorFactory>(*token));
  return grpc::experimental::CreateCustomChannelWithInterceptors(target, credentials, args,
                                                                 std::move(factories));
}

absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> MakeServerCredentials(
    const ServerTransportOptions& options) {
  if (options.tls_cert.empty() && options.tls_key.empty()) {
    if (!options.tls_client_ca.empty()) {
      return absl::InvalidArgumentError("--tls-client-ca: needs --tls-cert and --tls-key");
    }
    return grpc::InsecureServerCredentials();
  }
  if (options.tls_cert.empty() || options.tls_key.empty()) {
    return absl::InvalidArgumentError("--tls-cert and --tls-key: give both");
  }
  absl::StatusOr<std::string> cert = ReadFileText("tls-cert", options.tls_cert);
  if (!cert.ok()) return cert.status();
  absl::StatusOr<std::string> key = ReadFileText("tls-key", options.tls_key);
  if (!key.ok()) return key.status();
  grpc::SslServerCredentialsOptions ssl;
  ssl.pem_key_cert_pairs.push_back({*key, *cert});
  if (!options.tls_client_ca.empty()) {
    absl::StatusOr<std::string> ca = ReadFileText("tls-client-ca", options.tls_client_ca);
    if (!ca.ok()) return ca.status();
    ssl.pem_root_certs = *ca;
    ssl.client_certificate_request = GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY;
  }
  return grpc::SslServerCredentials(ssl);
}

}  // namespace gtgen::proto
