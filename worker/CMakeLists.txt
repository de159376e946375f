# gtgen::worker — leases tasks from the coordinator and solves them with the core.
add_library(gtgen_worker worker.cc core_solver.cc worker_cli.cc)
add_library(gtgen::worker ALIAS gtgen_worker)
target_compile_features(gtgen_worker PUBLIC cxx_std_17)
target_include_directories(gtgen_worker PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(gtgen_worker
  PUBLIC gtgen::proto gtgen::core gRPC::grpc++ absl::core_headers
  PRIVATE gtgen::common gtgen::cli gtgen::log absl::strings absl::str_format nlohmann_json::nlohmann_json Threads::Threads)

add_executable(gtgen-worker worker_main.cc)
target_link_libraries(gtgen-worker PRIVATE gtgen::worker)

gtgen_add_test(NAME worker_core_solver_test SOURCES core_solver_test.cc LABELS unit
               DEPS gtgen::worker nlohmann_json::nlohmann_json)
