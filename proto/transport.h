// Transport security shared by the coordinator, the workers and the client:
// the bearer token (`authorization: Bearer <token>` metadata on every call)
// and TLS credentials, both read from files named by flags.
#ifndef GTGEN_PROTO_TRANSPORT_H_
#define GTGEN_PROTO_TRANSPORT_H_

#include <grpcpp/grpcpp.h>

#include <memory>
#include <string>

#include "absl/status/statusor.h"

namespace gtgen::proto {

// The metadata key and value prefix of the token.
inline constexpr char kAuthorizationKey[] = "authorization";
inline constexpr char kBearerPrefix[] = "Bearer ";

// The whole text of `path`; NOT_FOUND naming `flag` and the path if it cannot be read.
absl::StatusOr<std::string> ReadFileText(const std::string& flag, const std::string& path);
// The token in `path`, surrounding white space removed; INVALID_ARGUMENT if
// empty or if it holds characters not allowed in a metadata value.
absl::StatusOr<std::string> ReadTokenFile(const std::string& flag, const std::string& path);

// Client and worker side: which files to use (empty = not used).
struct ClientTransportOptions {
  std::string token_file;  // --token-file (or $GTGEN_TOKEN_FILE)
  std::string tls_ca;      // --tls-ca: PEM roots that verify the coordinator; set = TLS
  std::string tls_cert;    // --tls-cert: PEM client certificate chain (mutual TLS)
  std::string tls_key;     // --tls-key: PEM private key of tls_cert
};

// A channel to `target`: TLS if options.tls_ca is set (insecure otherwise) and
// the token attached to every call if options.token_file is set.
// INVALID_ARGUMENT / NOT_FOUND naming the flag if a file is missing or bad.
absl::StatusOr<std::shared_ptr<grpc::Channel>> MakeClientChannel(
    const std::string& target, const ClientTransportOptions& options,
    const grpc::ChannelArguments& args);

// Coordinator side.
struct ServerTransportOptions {
  std::string token_file;     // --token-file: require this bearer token on every call
  std::string tls_cert;       // --tls-cert: PEM server certificate chain; set = TLS
  std::string tls_key;        // --tls-key
  std::string tls_client_ca;  // --tls-client-ca: require client certificates signed by it
};

absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> MakeServerCredentials(
    const ServerTransportOptions& options);

}  // namespace gtgen::proto

#endif  // GTGEN_PROTO_TRANSPORT_H_
