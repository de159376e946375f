# gtgen::server — the coordinator: job/task state machine, gRPC services.
find_package(OpenSSL REQUIRED)  # SHA-256 of the worker secrets
add_library(gtgen_server
  coordinator.cc core_job_numerics.cc gain_points.cc service.cc coordinator_cli.cc
  request_limits.cc service_guards.cc task_loss.cc)
add_library(gtgen::server ALIAS gtgen_server)
target_compile_features(gtgen_server PUBLIC cxx_std_17)
target_include_directories(gtgen_server PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(gtgen_server
  PUBLIC gtgen::proto gtgen::storage gtgen::core gRPC::grpc++ absl::core_headers
  PRIVATE gtgen::common gtgen::cli gtgen::log gRPC::grpc++_reflection absl::strings nlohmann_json::nlohmann_json Threads::Threads
          OpenSSL::Crypto)

add_executable(gtgen-coordinator coordinator_main.cc)
target_link_libraries(gtgen-coordinator PRIVATE gtgen::server)

gtgen_add_test(NAME server_coordinator_test SOURCES coordinator_test.cc LABELS unit
               DEPS gtgen::server gtgen::testing)
gtgen_add_test(NAME server_byte_budget_cache_test SOURCES byte_budget_cache_test.cc LABELS unit
               DEPS gtgen::server)
gtgen_add_test(NAME server_gain_points_test SOURCES gain_points_test.cc LABELS unit
               DEPS gtgen::server)
# Reductions from the results' reduction records (the schema-2 database of tests/data/legacy).
gtgen_add_test(NAME server_core_job_numerics_test SOURCES core_job_numerics_test.cc LABELS unit
               DEPS gtgen::server gtgen::testing)
