// A server interceptor of the coordinator (issue 19, item 7): a request that
// does not parse as its method's message gets INVALID_ARGUMENT naming the
// method, instead of gRPC's INTERNAL with an empty message (protobuf's
// deserialization failure as the generated handlers report it). Every other
// call passes unchanged. Thread-safe.
#ifndef GTGEN_SERVER_SERVICE_GUARDS_H_
#define GTGEN_SERVER_SERVICE_GUARDS_H_

#include <memory>

#include <grpcpp/impl/server_builder_option.h>
#include <grpcpp/support/server_interceptor.h>

namespace gtgen::server {

std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface>
NewBadRequestInterceptorFactory();

// A ServerBuilder option that removes the server-reflection plugin: linking
// libgrpc++_reflection registers it for every server (a static initializer),
// so reflection is off only with this option.
std::unique_ptr<grpc::ServerBuilderOption> NewWithoutReflectionOption();

}  // namespace gtgen::server

#endif  // GTGEN_SERVER_SERVICE_GUARDS_H_
